#!/usr/bin/env python3
# Usage: scripts/learning_curve.py RUN_DIR [--out FILE.svg] [--table] [--rank]
"""The learning curves of one lanercnn-train run, as an SVG chart.

Reads the run folder that `lanercnn-train run` writes: `train.log` (one
progress line per `log_every_steps`: step, windows/s, the loss and its
classification, regression and refinement terms, the learning rate) and
`val.jsonl` (one validation per line: step, windows seen, the metrics of the
mixed validation sample and, under "sources", of each source). Draws, drawn by
hand with the Python standard library only:
  left   the training loss and its three terms against the step (each progress
         line is a mean over its steps; a trailing mean over 5 lines is drawn
         over the raw points), learning-rate changes as vertical lines;
  right  validation minFDE6 against the step, the mixed sample and each source
         with at least 50 targets.
With --table it prints the validations as a markdown table (step, then minFDE6
and MR6 of the mix and of each source). With --rank it ranks the validations
whose weights the run kept (val-step-*.safetensors, keep_validated_weights) on
all six metrics of the mix at once: each metric is divided by its best value
among them, and the mean of the six ratios orders them (1.000 would be best on
every metric). It shortlists checkpoints for the whole-split evaluation.

A resumed run appends to train.log, so a step can appear twice (the lines
logged after the last checkpoint and before a stop are logged again after
resuming); the last line logged for a step wins.
"""

import argparse
import json
import math
import re
import sys
from pathlib import Path

STEP_LINE = re.compile(
    r"step (?P<step>\d+) epoch (?P<epoch>\d+) .*\| loss (?P<loss>[\d.eE+-]+) = cls "
    r"(?P<cls>[\d.eE+-]+) \+ [\d.]+ reg (?P<reg>[\d.eE+-]+) \+ [\d.]+ refine "
    r"(?P<refine>[\d.eE+-]+) \| lr (?P<lr>[\d.eE+-]+)")

COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2",
           "#17becf", "#7f7f7f", "#bcbd22"]
MIN_SOURCE_TARGETS = 50


def read_progress(path):
    by_step = {}
    for line in path.read_text().splitlines():
        m = STEP_LINE.search(line)
        if m:
            by_step[int(m["step"])] = {k: float(m[k]) for k in ("loss", "cls", "reg", "refine", "lr")}
    return sorted(by_step.items())


def read_validations(path):
    by_step = {}
    if path.exists():
        for line in path.read_text().splitlines():
            if line.strip():
                record = json.loads(line)
                by_step[int(record["step"])] = record["metrics"]
    return sorted(by_step.items())


def trailing_mean(values, n):
    out = []
    for i in range(len(values)):
        window = values[max(0, i - n + 1):i + 1]
        out.append(sum(window) / len(window))
    return out


def nice_ticks(lo, hi, count=5):
    if hi <= lo:
        hi = lo + 1
    raw = (hi - lo) / count
    magnitude = 10 ** math.floor(math.log10(raw))
    step = min((m * magnitude for m in (1, 2, 2.5, 5, 10) if m * magnitude >= raw))
    first = math.ceil(lo / step) * step
    ticks = []
    t = first
    while t <= hi + 1e-9 * step:
        ticks.append(round(t, 10))
        t += step
    return ticks


class Panel:
    """One chart in SVG user units: data (x, y) mapped into a box."""

    def __init__(self, left, top, width, height, xs, ys, title, xlabel, ylabel):
        self.left, self.top, self.width, self.height = left, top, width, height
        self.x0, self.x1 = min(xs), max(xs)
        if self.x1 == self.x0:
            self.x1 = self.x0 + 1
        lo, hi = min(ys), max(ys)
        pad = 0.05 * (hi - lo if hi > lo else abs(hi) or 1)
        self.y0, self.y1 = max(0.0, lo - pad), hi + pad
        self.parts = [f'<text x="{left + width / 2}" y="{top - 12}" text-anchor="middle" '
                      f'font-size="14" font-weight="bold">{title}</text>',
                      f'<rect x="{left}" y="{top}" width="{width}" height="{height}" '
                      f'fill="none" stroke="#333"/>',
                      f'<text x="{left + width / 2}" y="{top + height + 36}" text-anchor="middle" '
                      f'font-size="12">{xlabel}</text>',
                      f'<text transform="translate({left - 48},{top + height / 2}) rotate(-90)" '
                      f'text-anchor="middle" font-size="12">{ylabel}</text>']
        for t in nice_ticks(self.x0, self.x1):
            x = self.px(t)
            self.parts.append(f'<line x1="{x}" y1="{top + height}" x2="{x}" y2="{top + height + 4}" '
                              f'stroke="#333"/><text x="{x}" y="{top + height + 18}" '
                              f'text-anchor="middle" font-size="11">{t:g}</text>')
        for t in nice_ticks(self.y0, self.y1):
            y = self.py(t)
            self.parts.append(f'<line x1="{left}" y1="{y}" x2="{left + width}" y2="{y}" '
                              f'stroke="#ddd"/><text x="{left - 6}" y="{y + 4}" text-anchor="end" '
                              f'font-size="11">{t:g}</text>')

    def px(self, x):
        return self.left + (x - self.x0) / (self.x1 - self.x0) * self.width

    def py(self, y):
        return self.top + self.height - (y - self.y0) / (self.y1 - self.y0) * self.height

    def line(self, xs, ys, colour, width=1.5, opacity=1.0, dots=False):
        points = " ".join(f"{self.px(x):.1f},{self.py(y):.1f}" for x, y in zip(xs, ys))
        self.parts.append(f'<polyline points="{points}" fill="none" stroke="{colour}" '
                          f'stroke-width="{width}" stroke-opacity="{opacity}"/>')
        if dots:
            for x, y in zip(xs, ys):
                self.parts.append(f'<circle cx="{self.px(x):.1f}" cy="{self.py(y):.1f}" r="3" '
                                  f'fill="{colour}"/>')

    def vline(self, x, colour="#999"):
        self.parts.append(f'<line x1="{self.px(x):.1f}" y1="{self.top}" x2="{self.px(x):.1f}" '
                          f'y2="{self.top + self.height}" stroke="{colour}" stroke-dasharray="4 3"/>')

    def legend(self, entries):
        for i, (label, colour) in enumerate(entries):
            y = self.top + 16 + 16 * i
            x = self.left + self.width - 190
            self.parts.append(f'<line x1="{x}" y1="{y - 4}" x2="{x + 18}" y2="{y - 4}" '
                              f'stroke="{colour}" stroke-width="2"/><text x="{x + 24}" y="{y}" '
                              f'font-size="11">{label}</text>')


def chart(run_name, progress, validations):
    steps = [s for s, _ in progress]
    parts = []
    terms = [("loss", "total"), ("cls", "classification"), ("reg", "goal regression (unweighted)"),
             ("refine", "refinement (unweighted)")]
    loss_values = [p[key] for _, p in progress for key, _ in terms]
    left = Panel(70, 50, 460, 320, steps, loss_values, f"{run_name}: training loss", "step", "loss")
    for i, (key, _) in enumerate(terms):
        ys = [p[key] for _, p in progress]
        left.line(steps, ys, COLOURS[i], width=1, opacity=0.25)
        left.line(steps, trailing_mean(ys, 5), COLOURS[i], width=1.8)
    for (s0, p0), (s1, p1) in zip(progress, progress[1:]):
        if abs(p1["lr"] - p0["lr"]) > 1e-12 * max(p0["lr"], 1e-30):
            left.vline(s1)
    left.legend([(label, COLOURS[i]) for i, (_, label) in enumerate(terms)])
    parts += left.parts

    if validations:
        vsteps = [s for s, _ in validations]
        series = [("mixed", [m["minFDE6"] for _, m in validations])]
        sources = sorted({name for _, m in validations for name in m.get("sources", {})})
        for name in sources:
            ys = [m.get("sources", {}).get(name) for _, m in validations]
            if all(y is not None and y.get("targets", 0) >= MIN_SOURCE_TARGETS for y in ys):
                series.append((name, [y["minFDE6"] for y in ys]))
        values = [y for _, ys in series for y in ys]
        right = Panel(640, 50, 460, 320, [steps[0]] + vsteps + steps[-1:], values,
                      "validation minFDE6 (m)", "step", "minFDE6 (m)")
        for i, (name, ys) in enumerate(series):
            right.line(vsteps, ys, COLOURS[i], width=2.2 if name == "mixed" else 1.5, dots=True)
        right.legend([(name, COLOURS[i]) for i, (name, _) in enumerate(series)])
        parts += right.parts
    body = "\n".join(parts)
    return (f'<svg xmlns="http://www.w3.org/2000/svg" width="1140" height="430" '
            f'viewBox="0 0 1140 430" font-family="sans-serif">\n'
            f'<rect width="1140" height="430" fill="white"/>\n{body}\n</svg>\n')


def table(validations):
    sources = sorted({name for _, m in validations for name in m.get("sources", {})})
    head = ["step", "mixed minFDE6 / MR6"] + [f"{s} minFDE6 / MR6" for s in sources]
    lines = ["| " + " | ".join(head) + " |", "|" + "---:|" * len(head)]
    for step, m in validations:
        cells = [str(step), f'{m["minFDE6"]:.3f} / {m["MR6"]:.3f}']
        for s in sources:
            v = m.get("sources", {}).get(s)
            cells.append(f'{v["minFDE6"]:.3f} / {v["MR6"]:.3f}' if v else "")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


SIX_METRICS = ("minADE1", "minFDE1", "MR1", "minADE6", "minFDE6", "MR6")


def rank(run_dir, validations):
    kept = [(step, m) for step, m in validations
            if (run_dir / f"val-step-{step:08d}.safetensors").exists()]
    if not kept:
        return "no kept validation weights (val-step-*.safetensors) in " + str(run_dir)
    best = {k: min(m[k] for _, m in kept) for k in SIX_METRICS}
    def score(m):
        return sum(m[k] / best[k] if best[k] > 0 else 1.0 for k in SIX_METRICS) / len(SIX_METRICS)
    head = ["rank", "step", "mean ratio"] + list(SIX_METRICS) + ["INTERACTION MR6"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---:|" * len(head)]
    for i, (step, m) in enumerate(sorted(kept, key=lambda sm: score(sm[1])), 1):
        cells = [str(i), str(step), f"{score(m):.3f}"] + [f"{m[k]:.3f}" for k in SIX_METRICS]
        cells.append(f'{m["interaction_MR6"]:.3f}' if "interaction_MR6" in m else "")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--out", type=Path, help="SVG file (default RUN_DIR/learning_curve.svg)")
    parser.add_argument("--table", action="store_true")
    parser.add_argument("--rank", action="store_true")
    args = parser.parse_args()
    log = args.run_dir / "train.log"
    if not log.exists():
        sys.exit(f"{log}: no such file (is {args.run_dir} a lanercnn-train run folder?)")
    progress = read_progress(log)
    if not progress:
        sys.exit(f"{log}: no progress lines (\"step N epoch E ... | loss ...\")")
    validations = read_validations(args.run_dir / "val.jsonl")
    out = args.out or args.run_dir / "learning_curve.svg"
    out.write_text(chart(args.run_dir.name, progress, validations))
    print(f"wrote {out}: {len(progress)} progress lines, {len(validations)} validations")
    if args.table:
        print(table(validations))
    if args.rank:
        print(rank(args.run_dir, validations))


if __name__ == "__main__":
    main()
