#!/usr/bin/env python3
"""Forecast cars driving an OpenDRIVE map and draw them.

Uploads an ASAM OpenDRIVE file (``.xodr``) with ``maps.ingest``, reads its
lanes back with ``query_lanes``, puts a car on each of the ``--cars`` longest
lanes that lead somewhere (have a successor), driving its centreline at
``--speed`` m/s for the model's 2 s of history (10 Hz) and arriving
``--before-end`` metres before the lane ends (so the forecast has to choose
among the successors), asks for a forecast and draws lanes, histories and the
modes (opacity by probability) to a PNG, framed on the cars.

    python3 client/python/examples/opendrive_forecast.py --server 127.0.0.1:50051 \\
        --map ../shared/data/opendrive/fabriksgatan.xodr --png docs/images/opendrive_fabriksgatan.png

Needs the lanercnn_client package and matplotlib (Debian: python3-matplotlib).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Optional

import numpy as np

from lanercnn_client import Client, Lane
from lanercnn_client.scene import Actor, Scene, State


def point_at(line: np.ndarray, s: float) -> np.ndarray:
    """The point at arc length ``s`` along a polyline (clamped to its ends)."""
    steps = np.linalg.norm(np.diff(line, axis=0), axis=1)
    along = np.concatenate([[0.0], np.cumsum(steps)])
    s = float(np.clip(s, 0.0, along[-1]))
    return np.array([np.interp(s, along, line[:, 0]), np.interp(s, along, line[:, 1])])


def scene_on_lanes(map_id: str, lanes: list[Lane], cars: int, speed: float,
                   before_end: float) -> Scene:
    """One car per lane, longest lanes with successors first, 20 states at 10 Hz
    ending at t = 1.9 s, ``before_end`` metres before the lane's end."""
    history = 1.9 * speed
    chosen = sorted((lane for lane in lanes
                     if lane.successors and lane.length > history + before_end + 1.0),
                    key=lambda lane: -lane.length)[:cars]
    actors = []
    for lane in chosen:
        start = lane.length - before_end - history
        states = [State(t=0.1 * k, x=float(p[0]), y=float(p[1]))
                  for k in range(20) for p in [point_at(lane.centerline, start + speed * 0.1 * k)]]
        actors.append(Actor(id=f"car-{lane.lane_id}", type="vehicle", states=states))
    return Scene(map_id=map_id, actors=actors, reference_time=1.9)


def main(argv: Optional[list[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--server", default="127.0.0.1:50051")
    parser.add_argument("--token-file", help="bearer token for the upload, when the server has one")
    parser.add_argument("--map", required=True, help="an OpenDRIVE .xodr file")
    parser.add_argument("--cars", type=int, default=6)
    parser.add_argument("--speed", type=float, default=6.0, help="m/s")
    parser.add_argument("--before-end", type=float, default=12.0,
                        help="metres from the present position to the lane's end")
    parser.add_argument("--png", required=True)
    args = parser.parse_args(argv)

    token = Path(args.token_file).read_text().strip() if args.token_file else None
    client = Client(args.server, token=token, timeout=60.0)
    ingested = client.maps.ingest(args.map)
    bounds = ingested.map.bounds
    lanes = client.maps.query_lanes(ingested.map_id, bbox=bounds)
    scene = scene_on_lanes(ingested.map_id, lanes, args.cars, args.speed, args.before_end)
    prediction = client.predict(scene)
    print(f"{ingested.map_id} v{ingested.version}: {ingested.lane_count} lanes; "
          f"{len(prediction.forecasts)} cars forecast by {prediction.model_name} "
          f"v{prediction.model_version}")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 9))
    for lane in lanes:
        ax.plot(lane.centerline[:, 0], lane.centerline[:, 1], color="0.8", lw=1.0, zorder=1)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, actor in enumerate(scene.actors):
        colour = colours[i % len(colours)]
        history = np.array([(s.x, s.y) for s in actor.states])
        ax.plot(history[:, 0], history[:, 1], color="black", lw=2.0, zorder=3)
        ax.plot(*history[-1], "o", color="black", ms=4, zorder=4)
        forecast = prediction.forecasts.get(actor.id)
        if forecast is None:
            continue
        for mode, p in zip(forecast.modes, forecast.probabilities):
            path = np.vstack([history[-1], mode])
            ax.plot(path[:, 0], path[:, 1], color=colour, lw=1.5,
                    alpha=float(0.25 + 0.75 * p / forecast.probabilities.max()), zorder=2)
    drawn = np.vstack([np.array([(s.x, s.y) for s in a.states]) for a in scene.actors] +
                      [f.modes.reshape(-1, 2) for f in prediction.forecasts.values()])
    low, high = drawn.min(axis=0) - 10.0, drawn.max(axis=0) + 10.0
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    ax.set_aspect("equal")
    ax.set_title(f"{ingested.map_id} (OpenDRIVE): {len(scene.actors)} cars, 2 s history, "
                 f"6 modes of 3 s")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    fig.tight_layout()
    fig.savefig(args.png, dpi=90)
    print(f"wrote {args.png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
