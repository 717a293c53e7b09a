#!/usr/bin/env python3
"""Where LaneRCNN's end points are made, from a lanercnn-eval predictions file.

Each map-based mode in `lanercnn-eval run --predictor lanercnn --predictions F.jsonl` carries
`stages` (docs/evaluation.md, "Predictions format"): its goal node's position (`anchor`), the
goal after the residual (`goal`), the proposal's end before refinement (`proposal_end`); its last
point is the end after refinement (`end`). For the top mode and for the best of K modes (the
lowest final error, as minFDE picks it) this prints, per source and speed band, the mean error
of each stage's point against the recorded end, split into along and across the recorded final
heading (as the INTERACTION miss rule splits it). A stage that helps lowers the error of the
stage after it.

Usage: scripts/goal_stages.py PREDICTIONS.jsonl [...] [--k 6] [--by-speed]
Only the standard library is used.
"""

import argparse
import json
import math
import sys
from collections import defaultdict

STAGES = ("anchor", "goal", "proposal_end", "end")
# The INTERACTION miss rule's speed bands (eval/metrics.h).
SPEED_BANDS = ((0.0, 1.4, "< 1.4 m/s"), (1.4, 11.0, "1.4-11 m/s"), (11.0, math.inf, ">= 11 m/s"))


def final_heading(gt, min_displacement=0.1):
    """Direction of travel at the end, as eval's EstimateFinalState takes it."""
    last = gt[-1]
    for p in reversed(gt[:-1]):
        if math.hypot(last[0] - p[0], last[1] - p[1]) >= min_displacement:
            return math.atan2(last[1] - p[1], last[0] - p[0])
    return None


def errors(point, truth, heading):
    dx, dy = point[0] - truth[0], point[1] - truth[1]
    c, s = math.cos(heading), math.sin(heading)
    return math.hypot(dx, dy), abs(c * dx + s * dy), abs(-s * dx + c * dy)


class Sums:
    def __init__(self):
        self.n = 0
        self.total = defaultdict(float)

    def add(self, key, value):
        self.total[key] += value

    def mean(self, key):
        return self.total[key] / self.n if self.n else float("nan")


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("predictions", nargs="+")
    parser.add_argument("--k", type=int, default=6, help="modes the best-of-K row uses")
    parser.add_argument("--by-speed", action="store_true", help="rows per speed band too")
    args = parser.parse_args(argv)

    groups = defaultdict(Sums)
    skipped = 0
    for path in args.predictions:
        with open(path) as f:
            for line in f:
                row = json.loads(line)
                stages = row.get("stages")
                if not stages:
                    skipped += 1
                    continue
                gt = row["gt"]
                heading = final_heading(gt)
                if heading is None:  # A standing actor has no direction to split by.
                    heading = 0.0
                speed = math.hypot(gt[-1][0] - gt[-2][0], gt[-1][1] - gt[-2][1]) / 0.1
                band = next(name for lo, hi, name in SPEED_BANDS if lo <= speed < hi)
                points = [dict(stages[m], end=row["modes"][m][-1]) for m in range(len(stages))]
                used = points[: args.k]
                best = min(range(len(used)),
                           key=lambda m: math.hypot(used[m]["end"][0] - gt[-1][0],
                                                    used[m]["end"][1] - gt[-1][1]))
                keys = [(row["source"], "all")]
                if args.by_speed:
                    keys.append((row["source"], band))
                for key in keys:
                    g = groups[key]
                    g.n += 1
                    for which, mode in (("top", 0), ("best", best)):
                        for stage in STAGES:
                            e, along, across = errors(used[mode][stage], gt[-1], heading)
                            g.add((which, stage, "err"), e)
                            g.add((which, stage, "along"), along)
                            g.add((which, stage, "across"), across)
                    # Could any mode's stage have been that close (the candidate exists)?
                    for stage in STAGES:
                        g.add(("oracle", stage, "err"),
                              min(errors(p[stage], gt[-1], heading)[0] for p in used))

    print(f"targets with stages: {sum(g.n for (s, b), g in groups.items() if b == 'all')}"
          f"; without (kinematic fallback): {skipped}\n")
    header = ("| source | speed | targets | mode | " +
              " | ".join(f"{s} (along / across)" for s in STAGES) + " |")
    print(header)
    print("|" + "---|" * 4 + "---:|" * len(STAGES))
    for (source, band), g in sorted(groups.items()):
        for which in ("top", f"best of {args.k}"):
            key = "top" if which == "top" else "best"
            cells = [f"{g.mean((key, s, 'err')):.3f} ({g.mean((key, s, 'along')):.3f} / "
                     f"{g.mean((key, s, 'across')):.3f})" for s in STAGES]
            print(f"| {source} | {band} | {g.n} | {which} | " + " | ".join(cells) + " |")
        cells = [f"{g.mean(('oracle', s, 'err')):.3f}" for s in STAGES]
        print(f"| {source} | {band} | {g.n} | closest of {args.k} per stage | " +
              " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
