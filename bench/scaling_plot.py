#!/usr/bin/env python3
# Usage: bench/scaling_plot.py ENGINE_JSON [--twin TWIN_JSON] [--out-dir docs/images] [--table]
"""Charts (and a ratio table) from Google Benchmark JSON of engine_bench.

Reads the JSON that engine_bench writes with --benchmark_format=json or
--benchmark_out=FILE --benchmark_out_format=json, and writes two SVG charts,
drawn by hand (Python standard library only):
  latency_vs_actors.svg    BM_Engine/<actors>: total latency and its network,
                           decode, features and LaneRoI parts against actors
                           (log-log, with a dashed line of linear growth)
  latency_vs_map_size.svg  BM_PredictFromStore one_map vs all_maps: total and
                           region-load latency, one panel each
With --table it also prints a markdown table of ratios: latency per actor,
one map vs all maps, and with --twin (twin_bench's JSON) the Eigen vs libtorch
forward speed-up and the 32-actor forward GFLOP/s as a fraction of
BM_EigenGemm/rows:8000 at the same thread count.

With repetitions, each benchmark's "mean" aggregate is used (the "stddev" one
draws the whiskers of the bar chart); without, the mean of its runs. Failed or
skipped benchmarks are left out; a chart whose benchmarks are all missing is
not written.
"""

import argparse
import json
import math
import os
import re
import sys
from xml.sax.saxutils import escape

TO_MS = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}
# Fields of an entry that are not user counters.
NOT_COUNTERS = {
    "name", "family_index", "per_family_instance_index", "run_name", "run_type",
    "repetitions", "repetition_index", "threads", "iterations", "real_time", "cpu_time",
    "time_unit", "label", "aggregate_name", "aggregate_unit", "error_occurred",
    "error_message", "big_o", "rms",
}
FONT = "DejaVu Sans, Helvetica, Arial, sans-serif"
INK = "#222222"
GRID = "#e4e4e0"
AXIS = "#888888"
BACKGROUND = "#ffffff"


# ---- Reading -------------------------------------------------------------------


def _values(entry):
    """The entry's real time in ms ("ms") and its counters."""
    v = {k: x for k, x in entry.items() if k not in NOT_COUNTERS and isinstance(x, (int, float))}
    v["ms"] = entry["real_time"] * TO_MS.get(entry.get("time_unit", "ns"), 1e-6)
    return v


def load(path):
    """(context, {run_name: values}, {run_name: stddev values}) of one JSON file.

    A run_name drops the "/real_time" suffix: "BM_Engine/32".
    """
    with open(path, encoding="utf-8") as f:
        data = json.load(f)
    runs, means, stddevs = {}, {}, {}
    for e in data.get("benchmarks", []):
        if e.get("error_occurred") or "real_time" not in e:
            continue
        name = re.sub(r"/real_time$", "", e.get("run_name", e["name"]))
        if e.get("run_type") == "aggregate":
            if e.get("aggregate_name") == "mean":
                means[name] = _values(e)
            elif e.get("aggregate_name") == "stddev":
                stddevs[name] = _values(e)
        else:
            runs.setdefault(name, []).append(_values(e))
    for name, rs in runs.items():
        if name not in means:
            keys = set.intersection(*(set(r) for r in rs))
            means[name] = {k: sum(r[k] for r in rs) / len(rs) for k in keys}
    return data.get("context", {}), means, stddevs


def describe_run(context, means_have_reps):
    parts = []
    if context.get("date"):
        parts.append(context["date"][:16].replace("T", " "))
    if context.get("host_name"):
        parts.append("%s, %s CPUs" % (context["host_name"], context.get("num_cpus", "?")))
    load_avg = context.get("load_avg")
    if load_avg:
        parts.append("load %.1f" % load_avg[0])
    parts.append("mean of repetitions" if means_have_reps else "single run")
    return " · ".join(parts)


# ---- Drawing -------------------------------------------------------------------


class Svg:
    def __init__(self, width, height):
        self.width, self.height = width, height
        self.items = []

    def add(self, s):
        self.items.append(s)

    def line(self, x1, y1, x2, y2, stroke=AXIS, width=1.0, dash=None):
        d = ' stroke-dasharray="%s"' % dash if dash else ""
        self.add('<line x1="%.1f" y1="%.1f" x2="%.1f" y2="%.1f" stroke="%s" stroke-width="%.2g"%s/>'
                 % (x1, y1, x2, y2, stroke, width, d))

    def text(self, x, y, s, size=12, anchor="start", color=INK, weight=None, rotate=None):
        extra = ' font-weight="%s"' % weight if weight else ""
        if rotate is not None:
            extra += ' transform="rotate(%g %.1f %.1f)"' % (rotate, x, y)
        self.add('<text x="%.1f" y="%.1f" font-size="%g" text-anchor="%s" fill="%s"%s>%s</text>'
                 % (x, y, size, anchor, color, extra, escape(s)))

    def polyline(self, points, color, width=2.0, dash=None):
        d = ' stroke-dasharray="%s"' % dash if dash else ""
        pts = " ".join("%.1f,%.1f" % p for p in points)
        self.add('<polyline points="%s" fill="none" stroke="%s" stroke-width="%.2g" '
                 'stroke-linejoin="round" stroke-linecap="round"%s/>' % (pts, color, width, d))

    def circle(self, x, y, r, color):
        self.add('<circle cx="%.1f" cy="%.1f" r="%.1f" fill="%s" stroke="%s" stroke-width="1"/>'
                 % (x, y, r, color, BACKGROUND))

    def rect(self, x, y, w, h, color):
        self.add('<rect x="%.1f" y="%.1f" width="%.1f" height="%.1f" fill="%s"/>' % (x, y, w, h, color))

    def write(self, path):
        head = ('<svg xmlns="http://www.w3.org/2000/svg" width="%d" height="%d" viewBox="0 0 %d %d" '
                'font-family="%s">\n<rect width="%d" height="%d" fill="%s"/>\n'
                % (self.width, self.height, self.width, self.height, FONT, self.width, self.height,
                   BACKGROUND))
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        with open(path, "w", encoding="utf-8") as f:
            f.write(head + "\n".join(self.items) + "\n</svg>\n")


def format_ms(v):
    if v >= 100:
        return "%.0f" % v
    if v >= 10:
        return "%.1f" % v
    if v >= 1:
        return "%.2f" % v
    return "%.3g" % v


def format_count(v):
    if v >= 1e6:
        return "%.2f M" % (v / 1e6)
    if v >= 1e4:
        return "%.0f k" % (v / 1e3)
    return "{:,}".format(int(round(v))).replace(",", " ")


def nice_step(span, ticks=5):
    raw = span / ticks
    mag = 10 ** math.floor(math.log10(raw))
    for m in (1, 2, 5, 10):
        if raw <= m * mag:
            return m * mag
    return 10 * mag


def log_ticks(lo, hi):
    """(bottom, top, labelled ticks, grid-only ticks) of a log axis over [lo, hi].

    The ends are the nearest 1, 2 or 5 x 10^k outside the data; decades (and
    with at most three of them, 2 and 5 too) are labelled.
    """
    seq = [m * 10.0 ** e for e in range(math.floor(math.log10(lo)) - 1,
                                        math.ceil(math.log10(hi)) + 1) for m in (1, 2, 5)]
    bottom = max(v for v in seq if v <= lo * 1.0001)
    top = min(v for v in seq if v >= hi / 1.0001)
    steps = (1, 2, 5) if math.log10(top / bottom) <= 3 else (1,)
    major, minor = [], []
    for e in range(math.floor(math.log10(bottom)), math.ceil(math.log10(top)) + 1):
        for m in range(1, 10):
            v = m * 10.0 ** e
            if bottom / 1.0001 <= v <= top * 1.0001:
                labelled = m in steps or abs(v - bottom) < 1e-12 * v or abs(v - top) < 1e-12 * v
                (major if labelled else minor).append(v)
    return bottom, top, major, minor


def tick_label(v):
    return ("%g" % v) if v >= 0.001 else ("%.0e" % v)


ENGINE_SERIES = [  # (counter, legend, colour, line width)
    ("ms", "total", INK, 2.6),
    ("network_ms", "network", "#0072B2", 2.0),
    ("decode_ms", "decode", "#D55E00", 2.0),
    ("features_ms", "features", "#009E73", 2.0),
    ("laneroi_ms", "LaneRoI", "#CC79A7", 2.0),
]


def plot_latency_vs_actors(context, means, has_reps, path):
    rows = sorted((int(m.group(1)), v) for n, v in means.items()
                  for m in [re.fullmatch(r"BM_Engine/(\d+)", n)] if m)
    if not rows:
        print("scaling_plot: no BM_Engine results; %s not written" % path, file=sys.stderr)
        return False
    actors = [a for a, _ in rows]
    series = [(key, label, color, width, [(a, v[key]) for a, v in rows if v.get(key, 0) > 0])
              for key, label, color, width in ENGINE_SERIES]
    series = [s for s in series if s[4]]
    values = [y for s in series for _, y in s[4]]
    w, h = 760, 470
    left, right, top, bottom = 78, 150, 72, 62
    pw, ph = w - left - right, h - top - bottom
    svg = Svg(w, h)
    svg.text(left, 24, "Engine latency vs actors in the scene", size=16, weight="bold")
    nodes = rows[-1][1].get("nodes")
    svg.text(left, 41, "BM_Engine: one Predict on real tracks of DR_USA_Intersection_MA, region "
             "preloaded%s" % (" (%s stacked nodes at %d actors)" % (format_count(nodes), actors[-1])
                              if nodes else ""), size=11, color="#555555")
    svg.text(left, 55, describe_run(context, has_reps), size=11, color="#555555")

    x_lo, x_hi = min(actors), max(actors)
    if x_lo == x_hi:
        x_lo, x_hi = x_lo / 2, x_hi * 2
    y_lo, y_hi, y_major, y_minor = log_ticks(min(values), max(values))
    lx = lambda a: left + pw * (math.log(a) - math.log(x_lo)) / (math.log(x_hi) - math.log(x_lo))
    ly = lambda v: top + ph * (1 - (math.log(v) - math.log(y_lo)) / (math.log(y_hi) - math.log(y_lo)))

    for v in y_minor:
        svg.line(left, ly(v), left + pw, ly(v), stroke="#f1f1ee")
    labelled = []  # Decades first; a label too close to a drawn one is left out.
    for v in sorted(y_major, key=lambda v: (abs(math.log10(v) - round(math.log10(v))) > 1e-9, v)):
        svg.line(left, ly(v), left + pw, ly(v), stroke=GRID)
        if all(abs(ly(v) - y) >= 28 for y in labelled):
            svg.text(left - 8, ly(v) + 4, tick_label(v), size=11, anchor="end")
            labelled.append(ly(v))
    for a in actors:
        svg.line(lx(a), top, lx(a), top + ph, stroke=GRID)
        svg.text(lx(a), top + ph + 17, str(a), size=11, anchor="middle")
    svg.line(left, top + ph, left + pw, top + ph)
    svg.line(left, top, left, top + ph)
    svg.text(left + pw / 2, h - 18, "actors in the scene (log scale)", size=12, anchor="middle")
    svg.text(22, top + ph / 2, "latency, ms (log scale)", size=12, anchor="middle", rotate=-90)

    # Linear growth from the smallest scene's total, for reading the slopes.
    total = dict(series[0][4]) if series[0][0] == "ms" else {}
    if x_lo in total:
        ref = [(a, total[x_lo] * a / x_lo) for a in (x_lo, x_hi)]
        if ref[-1][1] > y_hi:  # Clip at the top of the plot.
            ref[-1] = (x_lo * y_hi / total[x_lo], y_hi)
        svg.polyline([(lx(a), ly(v)) for a, v in ref], "#aaaaaa", width=1.2, dash="5 4")
    for _, _, color, width, pts in reversed(series):
        svg.polyline([(lx(a), ly(v)) for a, v in pts], color, width=width)
        for a, v in pts:
            svg.circle(lx(a), ly(v), 3.4 if width > 2.2 else 2.9, color)

    lg_x, lg_y = left + pw + 18, top + 8
    for i, (_, label, color, width, _) in enumerate(series):
        y = lg_y + 22 * i
        svg.line(lg_x, y, lg_x + 26, y, stroke=color, width=width)
        svg.circle(lg_x + 13, y, 3, color)
        svg.text(lg_x + 34, y + 4, label, size=12)
    if x_lo in total:
        y = lg_y + 22 * len(series)
        svg.line(lg_x, y, lg_x + 26, y, stroke="#aaaaaa", width=1.2, dash="5 4")
        svg.text(lg_x + 34, y + 4, "linear growth", size=12)
    svg.write(path)
    return True


STORE_CASES = [  # (run name, colour)
    ("BM_PredictFromStore/one_map", "#56B4E9"),
    ("BM_PredictFromStore/all_maps", "#0072B2"),
]


def _store_case_label(name, v):
    """Lines under a bar: what the store holds, its maps, its segments."""
    lines = ["MA map only" if name.endswith("one_map") else "every shared map"]
    if "maps" in v:
        lines.append("%s map%s" % (format_count(v["maps"]), "" if v["maps"] == 1 else "s"))
    if "segments" in v:
        lines.append("%s segments" % format_count(v["segments"]))
    return lines


def plot_latency_vs_map_size(context, means, stddevs, has_reps, path):
    cases = [(n, c) for n, c in STORE_CASES if n in means]
    if not cases:
        print("scaling_plot: no BM_PredictFromStore results; %s not written" % path,
              file=sys.stderr)
        return False
    panels = [("ms", "Predict, total"), ("region_ms", "of which: region load from the store")]
    w, h = 760, 450
    top, bottom, gap = 92, 78, 70
    left0 = 70
    pw = (w - left0 - 30 - gap) / 2
    ph = h - top - bottom
    svg = Svg(w, h)
    svg.text(left0, 24, "Predict latency vs map store size", size=16, weight="bold")
    svg.text(left0, 41, "BM_PredictFromStore: the 32-actor DR_USA_Intersection_MA scene, its region "
             "loaded from the store on every call", size=11, color="#555555")
    svg.text(left0, 55, describe_run(context, has_reps) + (" · whiskers ±1 sd" if stddevs else ""),
             size=11, color="#555555")
    for p, (key, title) in enumerate(panels):
        left = left0 + p * (pw + gap)
        vals = [(n, c, means[n].get(key), stddevs.get(n, {}).get(key, 0.0)) for n, c in cases]
        vals = [x for x in vals if x[2] is not None]
        peak = max([v + sd for _, _, v, sd in vals] + [1e-9])
        step = nice_step(peak * 1.15)
        y_hi = step * math.ceil(peak * 1.15 / step)
        ly = lambda v: top + ph * (1 - v / y_hi)
        svg.text(left + pw / 2, top - 8, title, size=13, anchor="middle", weight="bold")
        t = 0.0
        while t <= y_hi * 1.0001:
            svg.line(left, ly(t), left + pw, ly(t), stroke=GRID)
            svg.text(left - 8, ly(t) + 4, "%g" % round(t, 10), size=11, anchor="end")
            t += step
        svg.line(left, top + ph, left + pw, top + ph)
        svg.line(left, top, left, top + ph)
        svg.text(left - 48, top + ph / 2, "ms", size=12, anchor="middle", rotate=-90)
        slot = pw / max(len(vals), 1)
        bar = min(slot * 0.55, 90)
        for i, (name, color, v, sd) in enumerate(vals):
            cx = left + slot * (i + 0.5)
            svg.rect(cx - bar / 2, ly(v), bar, top + ph - ly(v), color)
            if sd > 0:
                svg.line(cx, ly(v + sd), cx, ly(max(v - sd, 0)), stroke=INK, width=1.2)
                for y in (ly(v + sd), ly(max(v - sd, 0))):
                    svg.line(cx - 6, y, cx + 6, y, stroke=INK, width=1.2)
            svg.text(cx, ly(v + sd) - 7, format_ms(v) + " ms", size=12, anchor="middle",
                     weight="bold")
            for k, text in enumerate(_store_case_label(name, means[name])):
                svg.text(cx, top + ph + 18 + 15 * k, text, size=11, anchor="middle",
                         color=INK if k == 0 else "#555555")
    svg.write(path)
    return True


# ---- Ratios --------------------------------------------------------------------


def print_table(means, twin):
    out = []
    rows = sorted((int(m.group(1)), v) for n, v in means.items()
                  for m in [re.fullmatch(r"BM_Engine/(\d+)", n)] if m)
    if rows:
        out += ["| actors | total ms | ms per actor | network ms per actor |",
                "|---:|---:|---:|---:|"]
        for a, v in rows:
            net = v.get("network_ms")
            out.append("| %d | %s | %s | %s |" % (a, format_ms(v["ms"]), format_ms(v["ms"] / a),
                                                  format_ms(net / a) if net else "–"))
        out.append("")
    one, every = (means.get(n) for n, _ in STORE_CASES)
    if one and every:
        out += ["| store | maps | segments | total ms | region ms |", "|---|---:|---:|---:|---:|"]
        for label, v in (("one map", one), ("all maps", every)):
            out.append("| %s | %s | %s | %s | %s |" % (
                label, format_count(v.get("maps", 0)), format_count(v.get("segments", 0)),
                format_ms(v["ms"]), format_ms(v.get("region_ms", 0))))
        out.append("| all / one | %.0f× | %.0f× | %.2f | %s |" % (
            every.get("maps", 0) / max(one.get("maps", 1), 1),
            every.get("segments", 0) / max(one.get("segments", 1), 1),
            every["ms"] / one["ms"],
            "%.2f" % (every["region_ms"] / one["region_ms"]) if one.get("region_ms") else "–"))
        out.append("")
    if twin:
        pairs = []
        for n, v in twin.items():
            m = re.fullmatch(r"BM_EigenForward/actors:(\d+)/threads:(\d+)", n)
            t = twin.get(n.replace("BM_EigenForward", "BM_TorchForward"))
            if m and t:
                pairs.append((int(m.group(1)), int(m.group(2)), v, t))
        if pairs:
            out += ["| actors | threads | Eigen ms | libtorch ms | Eigen speed-up |",
                    "|---:|---:|---:|---:|---:|"]
            for a, th, e, t in sorted(pairs):
                out.append("| %d | %d | %s | %s | %.2f× |" % (a, th, format_ms(e["ms"]),
                                                             format_ms(t["ms"]), t["ms"] / e["ms"]))
            out.append("")
        gemm = []
        for th in (1, 2):
            f = twin.get("BM_EigenForward/actors:32/threads:%d" % th)
            g = means.get("BM_EigenGemm/rows:8000/threads:%d" % th)
            if f and g and g.get("GFLOPs"):
                gemm.append((th, f.get("GFLOPs", 0), g["GFLOPs"]))
        if gemm:
            out += ["| threads | 32-actor forward GFLOP/s | GEMM 8000 rows GFLOP/s | fraction |",
                    "|---:|---:|---:|---:|"]
            for th, f, g in gemm:
                out.append("| %d | %.0f | %.0f | %.0f %% |" % (th, f, g, 100 * f / g))
            out.append("")
    print("\n".join(out).rstrip())


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("engine_json", help="engine_bench's JSON output")
    ap.add_argument("--twin", help="twin_bench's JSON output (for --table)")
    ap.add_argument("--out-dir", default="docs/images", help="where the SVGs go (docs/images)")
    ap.add_argument("--table", action="store_true", help="print the markdown ratio table")
    args = ap.parse_args()
    context, means, stddevs = load(args.engine_json)
    has_reps = bool(stddevs)
    written = []
    for name, ok in (
            ("latency_vs_actors.svg", lambda p: plot_latency_vs_actors(context, means, has_reps, p)),
            ("latency_vs_map_size.svg",
             lambda p: plot_latency_vs_map_size(context, means, stddevs, has_reps, p))):
        path = os.path.join(args.out_dir, name)
        if ok(path):
            written.append(path)
    if written:
        print("scaling_plot: wrote " + ", ".join(written), file=sys.stderr)
    if args.table:
        twin = load(args.twin)[1] if args.twin else None
        print_table(means, twin)
    return 0 if written else 1


if __name__ == "__main__":
    sys.exit(main())
