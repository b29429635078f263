#!/usr/bin/env python3
"""Training results on a traffic task: for run folders ENV__VARIANT__SEED under RUNS_DIR, the greedy evaluations'
own success (`success_task`, the reward threshold) and mean speed (`task_measure`: the mean speed over the final
100 steps) as mean ± std over seeds against training episodes, as a markdown table on stdout and two SVG plots
(mean line, ± 1 std band, one colour per variant; dashed lines: the hand-designed baselines of
scripts/research/traffic-baselines.py, read from runs/ENV-baselines/ when present).

usage: scripts/research/traffic-report.py ENV RUNS_DIR OUT_PREFIX   (writes OUT_PREFIX-success.svg, OUT_PREFIX-speed.svg)
Only finished runs count."""
import csv, glob, json, math, os, statistics, sys

env, runs_dir, prefix = sys.argv[1:4]
COLOURS = {"hac-2l": "#1f77b4", "hac-3l": "#17becf", "hac-e-snn": "#2ca02c", "hac-e-son": "#bcbd22",
           "hac-e-sak": "#d62728", "hac-e-on": "#9467bd", "hac-e-ak": "#ff7f0e"}
BASE_COLOURS = {"human": "#555555", "follower-stopper": "#8c564b", "hold": "#aaaaaa"}

runs = {}
for d in sorted(glob.glob(f"{runs_dir}/{env}__*__*")):
    _, variant, seed = os.path.basename(d).split("__")
    try:
        if not json.load(open(f"{d}/summary.json")).get("finished"):
            continue
    except FileNotFoundError:
        continue
    rows = list(csv.DictReader(open(f"{d}/metrics.csv")))
    curve = {int(r["train_episodes"]): (float(r["success_task"]), float(r["task_measure"])) for r in rows}
    runs.setdefault(variant, []).append((int(seed), curve))

baselines = {}
for c in BASE_COLOURS:
    files = glob.glob(f"runs/{env}-baselines/*/{c}/summary.json")
    if files:
        rs = [json.load(open(f)) for f in files]
        baselines[c] = (statistics.mean(r["mean_speed_last_100"] for r in rs),
                        statistics.mean(float(r["success"]) for r in rs), len(rs))


def ms(vals):
    vals = [v for v in vals if not math.isnan(v)]
    if not vals:
        return None
    return (vals[0], 0.0) if len(vals) == 1 else (statistics.mean(vals), statistics.stdev(vals))


def svg(title, ylabel, series, hlines, xmax, ymax, path):
    W, H, L, R, T, B = 640, 400, 60, 170, 30, 45
    pw, ph = W - L - R, H - T - B
    X = lambda x: L + pw * x / max(xmax, 1e-9)
    Y = lambda y: T + ph * (1 - y / ymax)
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="11">',
           f'<rect width="{W}" height="{H}" fill="white"/>', f'<text x="{L}" y="18" font-size="13">{title}</text>']
    for k in range(6):
        y = ymax * k / 5
        out.append(f'<line x1="{L}" y1="{Y(y):.1f}" x2="{L + pw}" y2="{Y(y):.1f}" stroke="#ddd"/>')
        out.append(f'<text x="{L - 6}" y="{Y(y) + 4:.1f}" text-anchor="end">{y:.1f}</text>')
    for k in range(6):
        x = xmax * k / 5
        out.append(f'<text x="{X(x):.1f}" y="{T + ph + 16}" text-anchor="middle">{x:.0f}</text>')
    out.append(f'<text x="{L + pw / 2}" y="{H - 8}" text-anchor="middle">training episodes</text>')
    out.append(f'<text x="14" y="{T + ph / 2}" transform="rotate(-90 14 {T + ph / 2})" text-anchor="middle">{ylabel}</text>')
    row = 0
    for name, colour, pts in series:
        if not pts:
            continue
        up = " ".join(f"{X(x):.1f},{Y(min(m + s, ymax)):.1f}" for x, m, s in pts)
        down = " ".join(f"{X(x):.1f},{Y(max(m - s, 0)):.1f}" for x, m, s in reversed(pts))
        out.append(f'<polygon points="{up} {down}" fill="{colour}" fill-opacity="0.15"/>')
        line = " ".join(f"{X(x):.1f},{Y(m):.1f}" for x, m, _ in pts)
        out.append(f'<polyline points="{line}" fill="none" stroke="{colour}" stroke-width="2"/>')
        out.append(f'<line x1="{L + pw + 10}" y1="{T + 10 + 16 * row}" x2="{L + pw + 30}" y2="{T + 10 + 16 * row}" '
                   f'stroke="{colour}" stroke-width="2"/><text x="{L + pw + 34}" y="{T + 14 + 16 * row}">{name}</text>')
        row += 1
    for name, colour, y in hlines:
        out.append(f'<line x1="{L}" y1="{Y(y):.1f}" x2="{L + pw}" y2="{Y(y):.1f}" stroke="{colour}" '
                   'stroke-dasharray="5,4" stroke-width="1.5"/>')
        out.append(f'<line x1="{L + pw + 10}" y1="{T + 10 + 16 * row}" x2="{L + pw + 30}" y2="{T + 10 + 16 * row}" '
                   f'stroke="{colour}" stroke-dasharray="5,4"/><text x="{L + pw + 34}" y="{T + 14 + 16 * row}">{name}</text>')
        row += 1
    out.append("</svg>")
    open(path, "w").write("\n".join(out))


xs = sorted({e for v in runs.values() for _, c in v for e in c})
xmax = max(xs) if xs else 1
series_s, series_v, table = [], [], {}
for variant, rs in sorted(runs.items()):
    ps, pv = [], []
    for e in xs:
        s = ms([c[e][0] for _, c in rs if e in c])
        v = ms([c[e][1] for _, c in rs if e in c])
        if s:
            ps.append((e, *s))
        if v:
            pv.append((e, *v))
        table.setdefault(e, {})[variant] = (s, v)
    name = f"{variant} ({len(rs)} seeds)"
    series_s.append((name, COLOURS.get(variant, "#000"), ps))
    series_v.append((name, COLOURS.get(variant, "#000"), pv))
vmax = max([m + s for _, _, p in series_v for _, m, s in p] + [b[0] for b in baselines.values()] + [1.0])
svg(f"{env}: greedy success (reward threshold), mean ± std over seeds", "success rate", series_s,
    [(f"{c} ({b[2]} ep.)", BASE_COLOURS[c], b[1]) for c, b in baselines.items()], xmax, 1.0, f"{prefix}-success.svg")
svg(f"{env}: mean speed over the final 100 steps (m/s)", "m/s", series_v,
    [(f"{c} ({b[2]} ep.)", BASE_COLOURS[c], b[0]) for c, b in baselines.items()], xmax, math.ceil(vmax),
    f"{prefix}-speed.svg")
variants = sorted(runs)
print("| episodes | " + " | ".join(f"{v}: success | {v}: final-100 speed (m/s)" for v in variants) + " |")
print("|---:|" + "---:|---:|" * len(variants))
for e in xs:
    cells = []
    for v in variants:
        s, sp = table.get(e, {}).get(v, (None, None))
        cells += ["" if s is None else f"{s[0]:.2f} ± {s[1]:.2f}", "" if sp is None else f"{sp[0]:.2f} ± {sp[1]:.2f}"]
    print(f"| {e} | " + " | ".join(cells) + " |")
for c, b in baselines.items():
    print(f"\nbaseline {c}: final-100 mean speed {b[0]:.2f} m/s, success {b[1]:.2f} over {b[2]} episodes")
