#!/usr/bin/env python3
"""Replay a recorded INTERACTION track file through PredictStream and score it live.

What a fleet engineer does with a recording: play it back at 10 Hz as if it
were a tracker's output, send every tick (the last 2 s of every actor present
at that instant) on one PredictStream, and score each forecast against what
the recording says happened next (minADE / minFDE over the K modes, and the
ADE / FDE of the most probable mode), per tick and as a running mean. At the
end it prints a summary and draws one tick (lanes from QueryLanes, histories,
forecasts, ground truth) and the error over time to a PNG.

    python3 client/python/examples/replay_interaction.py \\
        --server 127.0.0.1:50051 --location DR_USA_Intersection_MA \\
        --file vehicle_tracks_001.csv.gz --duration 20 --png out/replay_ma.png

The map ``interaction/maps/<location>.osm`` is ingested first when the server
does not hold ``<location>`` yet (``--ingest auto``; the server may need a
token: ``--token-file``). Data: ``$LANERCNN_DATA`` (default ``../shared/data``),
laid out as docs/scenes.md describes. Columns read (docs/scenes.md,
scenes/src/interaction_reader.cc): track_id, timestamp_ms, agent_type, x, y
and the optional vx, vy, psi_rad, length, width.

Needs the lanercnn_client package and matplotlib (Debian: python3-matplotlib).
"""

from __future__ import annotations

import argparse
import csv
import gzip
import io
import math
import os
import statistics
import sys
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Optional

import numpy as np

from lanercnn_client import Client, LanercnnError, Prediction, default_target, pb

#: INTERACTION agent_type -> scene actor type (as scenes/src/interaction_reader.cc maps them).
AGENT_TYPES = {
    "car": "vehicle", "van": "vehicle", "truck": "truck", "trailer": "truck", "bus": "bus",
    "pedestrian": "pedestrian", "pedestrian/bicycle": "pedestrian", "bicycle": "cyclist",
    "cyclist": "cyclist", "motorcycle": "motorcyclist", "motorcyclist": "motorcyclist",
}
HISTORY_MS = 1900  # 20 states at 10 Hz ending at the present: the model's 2 s window
TICK_MS = 100  # the recording's (and the replay's) rate: 10 Hz
MISS_THRESHOLD_M = 2.0  # minFDE above this is a miss (the INTERACTION / Argoverse convention)


@dataclass
class Track:
    """One recorded actor: rows keyed by timestamp_ms."""

    actor_type: str
    length: Optional[float]
    width: Optional[float]
    rows: dict[int, tuple[float, float, Optional[float], Optional[float], Optional[float]]] = \
        field(default_factory=dict)  # ms -> (x, y, vx, vy, psi)


def _float(text: str) -> Optional[float]:
    if text is None or text.strip() == "":
        return None
    value = float(text)
    return value if math.isfinite(value) else None


def read_tracks(path: Path) -> dict[str, Track]:
    """Reads an INTERACTION vehicle_tracks_*.csv[.gz] into tracks keyed by track id."""
    raw = path.read_bytes()
    if raw[:2] == b"\x1f\x8b":
        raw = gzip.decompress(raw)
    tracks: dict[str, Track] = {}
    for row in csv.DictReader(io.StringIO(raw.decode("utf-8-sig"))):
        track_id = row["track_id"].strip()
        x, y = _float(row["x"]), _float(row["y"])
        if not track_id or x is None or y is None:
            continue
        track = tracks.get(track_id)
        if track is None:
            track = tracks[track_id] = Track(AGENT_TYPES.get(row["agent_type"].strip().lower(), "unknown"),
                                             _float(row.get("length", "")), _float(row.get("width", "")))
        vx, vy = _float(row.get("vx", "")), _float(row.get("vy", ""))
        if vx is None or vy is None:
            vx = vy = None
        ms = int(round(float(row["timestamp_ms"])))
        track.rows.setdefault(ms, (x, y, vx, vy, _float(row.get("psi_rad", ""))))
    return tracks


def scene_at(tracks: dict[str, Track], map_id: str, now_ms: int, modes: int,
             tick_timeout_ms: Optional[int]) -> tuple[object, list[str]]:
    """The PredictRequest of the instant now_ms: every actor observed at now_ms, with its
    states of the history window. Returns the request and the ids in it."""
    request = pb.PredictRequest(map_id=map_id, reference_time_us=now_ms * 1000, num_modes=modes,
                                request_id=f"replay-{now_ms}")
    if tick_timeout_ms:
        request.timeout_ms = tick_timeout_ms
    ids = []
    for track_id, track in tracks.items():
        if now_ms not in track.rows:
            continue
        actor = request.actors.add(id=track_id, type=pb.ActorType.Value("ACTOR_TYPE_" + track.actor_type.upper()))
        if track.length:
            actor.length = track.length
        if track.width:
            actor.width = track.width
        for ms in range(now_ms - HISTORY_MS, now_ms + 1, TICK_MS):
            row = track.rows.get(ms)
            if row is None:
                continue
            x, y, vx, vy, psi = row
            state = actor.states.add(timestamp_us=ms * 1000, x=x, y=y)
            if vx is not None and vy is not None:
                state.vx, state.vy = vx, vy
            if psi is not None:
                state.heading = psi
        ids.append(track_id)
    return request, ids


@dataclass
class Score:
    """Errors of one forecast actor at one tick, metres."""

    actor_id: str
    min_ade: float
    min_fde: float
    top1_ade: float
    top1_fde: float


def score(prediction: Prediction, tracks: dict[str, Track], now_ms: int) -> list[Score]:
    """minADE/minFDE over K (and of the most probable mode) of every forecast actor whose
    future is in the recording for the whole horizon."""
    scores = []
    for actor_id, forecast in prediction.forecasts.items():
        rows = tracks[actor_id].rows
        future_ms = [now_ms + int(round(t * 1000)) for t in forecast.times]
        if not all(ms in rows for ms in future_ms):
            continue  # the actor leaves the recording before the horizon ends
        truth = np.array([rows[ms][:2] for ms in future_ms])
        dist = np.linalg.norm(forecast.modes - truth[None], axis=2)  # (K, T)
        ade, fde = dist.mean(axis=1), dist[:, -1]
        top = int(np.argmax(forecast.probabilities))
        scores.append(Score(actor_id, float(ade.min()), float(fde.min()), float(ade[top]), float(fde[top])))
    return scores


@dataclass
class TickRecord:
    now_ms: int
    actors: int
    prediction: Optional[Prediction]
    error: Optional[LanercnnError]
    scores: list[Score]
    latency_s: float


def replay(client: Client, tracks: dict[str, Track], map_id: str, start_ms: int, end_ms: int,
           rate_hz: float, modes: int, tick_timeout_ms: Optional[int], max_in_flight: int,
           quiet: bool) -> tuple[list[TickRecord], int]:
    """Streams the ticks from start_ms to end_ms (inclusive) and scores the answers.

    With ``max_in_flight`` > 0 at most that many ticks are unanswered: paced
    (``rate_hz`` > 0), a tick due while the limit is reached is dropped (not
    sent), as a live client does rather than queue stale scenes; unpaced, the
    next tick waits for an answer. 0 sends every tick. Returns the records of
    the sent ticks and the number dropped.
    """
    instants = list(range(start_ms, end_ms + 1, TICK_MS))
    sent: list[tuple[int, float, int]] = []  # by stream sequence: (now_ms, send time, actors)
    answered = 0
    dropped = 0
    lock = threading.Condition()

    def ticks() -> Iterator[object]:
        nonlocal dropped
        wall_start = time.monotonic()
        for i, now_ms in enumerate(instants):
            if rate_hz > 0:  # pace like a live tracker: tick i is due at wall_start + i / rate
                delay = wall_start + i / rate_hz - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            with lock:
                if max_in_flight > 0 and rate_hz > 0 and len(sent) - answered >= max_in_flight:
                    dropped += 1
                    continue
                while max_in_flight > 0 and len(sent) - answered >= max_in_flight:
                    lock.wait()
            request, ids = scene_at(tracks, map_id, now_ms, modes, tick_timeout_ms)
            with lock:
                sent.append((now_ms, time.monotonic(), len(ids)))
            yield request

    records: list[TickRecord] = []
    all_min_ade: list[float] = []
    all_min_fde: list[float] = []
    if not quiet:
        print(f"{'seq':>4} {'t_s':>7} {'actors':>6} {'fcst':>4} {'scored':>6} {'minADE':>7} {'minFDE':>7}"
              f" | {'run_minADE':>10} {'run_minFDE':>10} {'lat_ms':>7}  status")
    for result in client.predict_stream(ticks(), timeout=None):
        with lock:
            now_ms, sent_time, n_actors = sent[result.sequence]
            answered += 1
            lock.notify_all()
        latency = time.monotonic() - sent_time
        scores = score(result.prediction, tracks, now_ms) if result.prediction else []
        all_min_ade += [s.min_ade for s in scores]
        all_min_fde += [s.min_fde for s in scores]
        records.append(TickRecord(now_ms, n_actors, result.prediction, result.error, scores, latency))
        if quiet:
            continue
        n_fcst = len(result.prediction.forecasts) if result.prediction else 0
        tick_ade = f"{statistics.fmean(s.min_ade for s in scores):7.2f}" if scores else f"{'-':>7}"
        tick_fde = f"{statistics.fmean(s.min_fde for s in scores):7.2f}" if scores else f"{'-':>7}"
        run_ade = f"{statistics.fmean(all_min_ade):10.3f}" if all_min_ade else f"{'-':>10}"
        run_fde = f"{statistics.fmean(all_min_fde):10.3f}" if all_min_fde else f"{'-':>10}"
        status = "OK" if result.error is None else f"{result.error.code.name} {result.error.reason or ''}"
        print(f"{result.sequence:4d} {now_ms / 1000:7.1f} {n_actors:6d} {n_fcst:4d} {len(scores):6d} {tick_ade}"
              f" {tick_fde} | {run_ade} {run_fde} {latency * 1000:7.1f}  {status}", flush=True)
    return records, dropped


def summarise(records: list[TickRecord], dropped: int, modes_k: int, wall_s: float) -> str:
    scores = [s for r in records for s in r.scores]
    codes = Counter("OK" if r.error is None else r.error.code.name for r in records)
    latencies = sorted(r.latency_s * 1000 for r in records)
    forecasts = sum(len(r.prediction.forecasts) for r in records if r.prediction)
    lines = [f"ticks sent {len(records)} ({', '.join(f'{c}={n}' for c, n in sorted(codes.items()))}),"
             f" dropped by the client {dropped}, in {wall_s:.1f} s;"
             f" forecasts {forecasts}; scored actor-ticks {len(scores)} (full 3 s future in the recording)"]
    if scores:
        lines.append(
            f"minADE_{modes_k} {statistics.fmean(s.min_ade for s in scores):.3f} m   "
            f"minFDE_{modes_k} {statistics.fmean(s.min_fde for s in scores):.3f} m   "
            f"miss rate (minFDE > {MISS_THRESHOLD_M:g} m) {sum(s.min_fde > MISS_THRESHOLD_M for s in scores) / len(scores):.3f}")
        lines.append(f"most probable mode: ADE {statistics.fmean(s.top1_ade for s in scores):.3f} m   "
                     f"FDE {statistics.fmean(s.top1_fde for s in scores):.3f} m")
    if latencies:
        p = lambda q: latencies[min(len(latencies) - 1, int(q * len(latencies)))]  # noqa: E731
        lines.append(f"tick latency (send to answer) ms: p50 {p(0.5):.1f}  p90 {p(0.9):.1f}  max {latencies[-1]:.1f}")
    return "\n".join(lines)


def draw(path: Path, client: Client, map_id: str, tracks: dict[str, Track], records: list[TickRecord],
         title: str) -> int:
    """Draws the tick with the most scored actors and the error over time; returns that tick's index."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    candidates = [i for i, r in enumerate(records) if r.prediction is not None]
    if not candidates:
        raise SystemExit("replay: no tick succeeded, nothing to draw")
    pick = max(candidates, key=lambda i: (len(records[i].scores), i))
    rec = records[pick]
    assert rec.prediction is not None
    now_ms = rec.now_ms

    fig, (ax, ax_err) = plt.subplots(1, 2, figsize=(13, 6), gridspec_kw={"width_ratios": [1.25, 1]})
    # Scene extent: every forecast, history and ground truth, plus a margin.
    points = [f.modes.reshape(-1, 2) for f in rec.prediction.forecasts.values()]
    for actor_id in rec.prediction.forecasts:
        rows = tracks[actor_id].rows
        points.append(np.array([rows[ms][:2] for ms in range(now_ms - HISTORY_MS, now_ms + 3001, TICK_MS)
                                if ms in rows]))
    allp = np.concatenate(points)
    margin = 10.0
    x0, y0 = allp.min(axis=0) - margin
    x1, y1 = allp.max(axis=0) + margin
    try:
        lanes = client.maps.query_lanes(map_id, bbox=(x0, y0, x1, y1), include_boundaries=True)
    except LanercnnError as e:
        print(f"replay: no lanes drawn ({e.code.name}: {e.message})", file=sys.stderr)
        lanes = []
    for lane in lanes:
        for boundary in (lane.left_boundary, lane.right_boundary):
            if len(boundary):
                ax.plot(boundary[:, 0], boundary[:, 1], color="#b8b8b8", lw=0.6, zorder=1)
        ax.plot(lane.centerline[:, 0], lane.centerline[:, 1], color="#dddddd", lw=0.5, ls="--", zorder=1)

    scored = {s.actor_id for s in rec.scores}
    for actor_id, forecast in rec.prediction.forecasts.items():
        rows = tracks[actor_id].rows
        hist = np.array([rows[ms][:2] for ms in range(now_ms - HISTORY_MS, now_ms + 1, TICK_MS) if ms in rows])
        future = np.array([rows[ms][:2] for ms in range(now_ms + TICK_MS, now_ms + 3001, TICK_MS) if ms in rows])
        ax.plot(hist[:, 0], hist[:, 1], color="black", lw=1.2, zorder=3)
        ax.plot(*hist[-1], "o", color="black", ms=3, zorder=4)
        for k in range(forecast.num_modes):
            prob = float(forecast.probabilities[k])
            ax.plot(forecast.modes[k, :, 0], forecast.modes[k, :, 1], color="tab:blue",
                    alpha=0.15 + 0.7 * prob / float(forecast.probabilities.max()), lw=0.9, zorder=2)
        if len(future):
            ax.plot(future[:, 0], future[:, 1], color="tab:green" if actor_id in scored else "tab:olive",
                    lw=1.6, ls=(0, (2, 1)), zorder=5)
    ax.plot([], [], color="black", label="history (2 s)")
    ax.plot([], [], color="tab:blue", label="forecast modes (opacity ~ probability)")
    ax.plot([], [], color="tab:green", ls=(0, (2, 1)), label="ground truth (3 s; olive: shorter, not scored)")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, map frame)")
    ax.set_ylabel("y (m)")
    tick_ade = statistics.fmean(s.min_ade for s in rec.scores) if rec.scores else float("nan")
    ax.set_title(f"t = {now_ms / 1000:.1f} s: {len(rec.prediction.forecasts)} forecast, "
                 f"{len(rec.scores)} scored, minADE {tick_ade:.2f} m", fontsize=10)
    ax.legend(loc="lower left", fontsize=8, framealpha=0.9)

    t = np.array([r.now_ms / 1000 for r in records])
    ade = np.array([statistics.fmean(s.min_ade for s in r.scores) if r.scores else np.nan for r in records])
    fde = np.array([statistics.fmean(s.min_fde for s in r.scores) if r.scores else np.nan for r in records])
    run_ade, run_fde, sa, sf, n = [], [], 0.0, 0.0, 0
    for r in records:
        sa += sum(s.min_ade for s in r.scores)
        sf += sum(s.min_fde for s in r.scores)
        n += len(r.scores)
        run_ade.append(sa / n if n else np.nan)
        run_fde.append(sf / n if n else np.nan)
    ax_err.plot(t, ade, color="tab:blue", lw=0.8, alpha=0.6, label="minADE per tick")
    ax_err.plot(t, fde, color="tab:red", lw=0.8, alpha=0.6, label="minFDE per tick")
    ax_err.plot(t, run_ade, color="tab:blue", lw=2, label="minADE running mean")
    ax_err.plot(t, run_fde, color="tab:red", lw=2, label="minFDE running mean")
    ax_err.axvline(now_ms / 1000, color="grey", lw=0.8, ls=":")
    ax_err.set_xlabel("recording time (s)")
    ax_err.set_ylabel("error (m)")
    ax_err.set_ylim(bottom=0)
    ax_err.grid(alpha=0.3)
    ax_err.legend(fontsize=8)
    ax_err.set_title("error over the replay (K modes, full-horizon actors)", fontsize=10)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return pick


def main(argv: Optional[list[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--server", default=default_target(), help="gRPC target [$LANERCNN_SERVER or 127.0.0.1:50051]")
    parser.add_argument("--token-file", help="bearer token for the map ingest [$LANERCNN_AUTH_TOKEN]")
    parser.add_argument("--data", default=os.environ.get("LANERCNN_DATA", "../shared/data"),
                        help="data folder with interaction/ [$LANERCNN_DATA or ../shared/data]")
    parser.add_argument("--location", default="DR_USA_Intersection_MA", help="recording location = map id")
    parser.add_argument("--file", default="vehicle_tracks_001.csv.gz", help="track file in the location's folder")
    parser.add_argument("--start", type=float, help="first present time, s on the file's clock "
                        "[first timestamp + 1.9 s]")
    parser.add_argument("--duration", type=float, default=20.0, help="seconds of the recording to replay [20]")
    parser.add_argument("--rate", type=float, default=10.0, help="ticks per wall-clock second; 0: as fast as "
                        "the server answers [10, real time]")
    parser.add_argument("--modes", type=int, default=6, help="K [6]")
    parser.add_argument("--tick-timeout-ms", type=int, default=1000,
                        help="per-tick budget; late ticks come back DEADLINE_EXCEEDED; 0: none [1000]")
    parser.add_argument("--max-in-flight", type=int, default=4,
                        help="at most this many unanswered ticks: paced, drop a tick due while the limit is "
                        "reached (a live client's policy); --rate 0: wait; 0: send every tick and let "
                        "them queue [4]")
    parser.add_argument("--ingest", choices=["auto", "always", "never"], default="auto",
                        help="ingest interaction/maps/<location>.osm: when missing on the server [auto]")
    parser.add_argument("--png", type=Path, default=Path("out/replay_interaction.png"), help="picture to write")
    parser.add_argument("--quiet", action="store_true", help="print only the summary")
    args = parser.parse_args(argv)

    interaction = Path(args.data) / "interaction"
    track_path = interaction / "recorded_trackfiles" / args.location / args.file
    map_path = interaction / "maps" / f"{args.location}.osm"
    if not track_path.is_file():
        print(f"replay: no track file {track_path} (set --data or $LANERCNN_DATA)", file=sys.stderr)
        return 2
    token = Path(args.token_file).read_text().strip() if args.token_file else os.environ.get("LANERCNN_AUTH_TOKEN")

    try:
        return run(args, token, track_path, map_path)
    except LanercnnError as e:
        print(f"replay: {e}", file=sys.stderr)
        return 1


def run(args: argparse.Namespace, token: Optional[str], track_path: Path, map_path: Path) -> int:
    """Ingests the map when needed, replays, prints the summary and draws the PNG."""
    with Client(args.server, token=token, timeout=30.0) as client:
        client.wait_until_serving(60)
        held = {m.map_id: m for m in client.maps.list()}
        if args.ingest == "always" or (args.ingest == "auto" and args.location not in held):
            if not map_path.is_file():
                print(f"replay: the server has no map {args.location} and {map_path} is missing", file=sys.stderr)
                return 2
            result = client.maps.ingest(map_path, map_id=args.location)
            print(f"ingested {result.map_id} v{result.version}: {result.lane_count} lanes from {map_path.name}")
        else:
            print(f"map {args.location} v{held[args.location].version} already on the server")

        tracks = read_tracks(track_path)
        first_ms = min(min(t.rows) for t in tracks.values())
        start_ms = int(round(args.start * 1000)) if args.start is not None else first_ms + HISTORY_MS
        start_ms -= (start_ms - first_ms) % TICK_MS  # on the recording's 10 Hz grid
        end_ms = start_ms + int(round(args.duration * 1000))
        print(f"replaying {track_path.name} ({len(tracks)} tracks) from t = {start_ms / 1000:.1f} s to "
              f"{end_ms / 1000:.1f} s at {'max speed' if args.rate <= 0 else f'{args.rate:g} Hz'}, K = {args.modes}")

        wall0 = time.monotonic()
        records, dropped = replay(client, tracks, args.location, start_ms, end_ms, args.rate, args.modes,
                                  args.tick_timeout_ms or None, args.max_in_flight, args.quiet)
        wall = time.monotonic() - wall0
        print(summarise(records, dropped, args.modes, wall))
        title = (f"{args.location}/{args.file}, {start_ms / 1000:.1f}–{end_ms / 1000:.1f} s, "
                 f"PredictStream {'as fast as answered' if args.rate <= 0 else f'at {args.rate:g} Hz'}, "
                 f"K = {args.modes}")
        pick = draw(args.png, client, args.location, tracks, records, title)
        print(f"wrote {args.png} (tick {pick}, t = {records[pick].now_ms / 1000:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
