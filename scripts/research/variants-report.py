#!/usr/bin/env python3
"""The exploration protocol's report: for every task under runs/curves/ (folders ENV__VARIANT__SEED made by
scripts/research/variants-protocol.sh), greedy success_hac mean ± std over seeds against training episodes and against
environment steps, as markdown tables on stdout and as SVG plots (mean line, ± 1 std band, one colour per
variant); and coverage of the first 50 training episodes from runs/coverage.tsv.

usage: scripts/research/variants-report.py [OUT_DIR]   (SVGs go to OUT_DIR, default docs/results/img/)
Only finished runs count. Against environment steps, a run's success at S steps is that of its last evaluation
made at or before S training steps."""
import csv, glob, json, os, statistics, sys

out_dir = sys.argv[1] if len(sys.argv) > 1 else "docs/results/img"
COLOURS = {"hac-2l": "#1f77b4", "hac-3l": "#17becf", "hac-e-snn": "#2ca02c", "hac-e-son": "#bcbd22",
           "hac-e-sak": "#d62728", "hac-e-on": "#9467bd", "hac-e-ak": "#ff7f0e"}
ORDER = list(COLOURS)

runs = {}
for d in sorted(glob.glob("runs/curves/*__*__*")):
    env, variant, seed = os.path.basename(d).split("__")
    try:
        if not json.load(open(f"{d}/summary.json")).get("finished"):
            continue
    except FileNotFoundError:
        continue
    rows = list(csv.DictReader(open(f"{d}/metrics.csv")))
    curve = [(int(r["train_episodes"]), int(r["env_steps"]), float(r["success_hac"]),
              float(r["success_final_l2"])) for r in rows]
    runs.setdefault(env, {}).setdefault(variant, []).append((int(seed), curve))


def ms(vals):
    if not vals:
        return None
    if len(vals) == 1:
        return vals[0], 0.0
    return statistics.mean(vals), statistics.stdev(vals)


def fmt(v):
    return "" if v is None else f"{v[0]:.2f} ± {v[1]:.2f}"


def at_steps(curve, s):
    best = None
    for e, st, succ, _ in curve:
        if st <= s:
            best = succ
    return best


def svg(title, xlabel, series, xmax, path):
    W, H, L, R, T, B = 640, 400, 60, 150, 30, 45
    pw, ph = W - L - R, H - T - B
    X = lambda x: L + pw * x / max(xmax, 1e-9)
    Y = lambda y: T + ph * (1 - y)
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="11">',
           f'<rect width="{W}" height="{H}" fill="white"/>',
           f'<text x="{L}" y="18" font-size="13">{title}</text>']
    for k in range(6):
        y = k / 5
        out.append(f'<line x1="{L}" y1="{Y(y):.1f}" x2="{L + pw}" y2="{Y(y):.1f}" stroke="#ddd"/>')
        out.append(f'<text x="{L - 6}" y="{Y(y) + 4:.1f}" text-anchor="end">{y:.1f}</text>')
    for k in range(6):
        x = xmax * k / 5
        lab = f"{x / 1000:.0f}k" if xmax >= 10000 else f"{x:.0f}"
        out.append(f'<text x="{X(x):.1f}" y="{T + ph + 16}" text-anchor="middle">{lab}</text>')
    out.append(f'<text x="{L + pw / 2}" y="{H - 8}" text-anchor="middle">{xlabel}</text>')
    out.append(f'<text x="14" y="{T + ph / 2}" transform="rotate(-90 14 {T + ph / 2})" text-anchor="middle">'
               'greedy success (HAC)</text>')
    out.append(f'<rect x="{L}" y="{T}" width="{pw}" height="{ph}" fill="none" stroke="#888"/>')
    for i, (name, pts, n) in enumerate(series):
        c = COLOURS.get(name, "#444")
        up = [(X(x), Y(min(1, m + s))) for x, m, s in pts]
        lo = [(X(x), Y(max(0, m - s))) for x, m, s in reversed(pts)]
        poly = " ".join(f"{a:.1f},{b:.1f}" for a, b in up + lo)
        out.append(f'<polygon points="{poly}" fill="{c}" fill-opacity="0.12" stroke="none"/>')
        line = " ".join(f"{X(x):.1f},{Y(m):.1f}" for x, m, _ in pts)
        out.append(f'<polyline points="{line}" fill="none" stroke="{c}" stroke-width="1.8"/>')
        ly = T + 12 + 16 * i
        out.append(f'<line x1="{L + pw + 10}" y1="{ly - 4}" x2="{L + pw + 28}" y2="{ly - 4}" stroke="{c}" stroke-width="2"/>')
        out.append(f'<text x="{L + pw + 32}" y="{ly}">{name} (n={n})</text>')
    out.append("</svg>")
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write("\n".join(out) + "\n")
    os.replace(tmp, path)


for env in sorted(runs):
    vs = [v for v in ORDER if v in runs[env]] + sorted(v for v in runs[env] if v not in ORDER)
    eps = sorted({e for v in vs for _, c in runs[env][v] for e, *_ in c})
    marks = [m for i, m in enumerate(eps) if i % 2 == 0 or m == eps[-1]]
    print(f"\n### {env}: greedy success_hac against training episodes (mean ± std over seeds)\n")
    print("| variant | seeds | " + " | ".join(str(m) for m in marks) + " | final success_final_l2 |")
    print("|---|---|" + "---:|" * (len(marks) + 1))
    series_e, series_s = [], []
    max_steps = max(c[-1][1] for v in vs for _, c in runs[env][v])
    step_marks = [round(max_steps * k / 6, -3) for k in range(1, 7)]
    for v in vs:
        rs = runs[env][v]
        cells = [fmt(ms([succ for _, c in rs for e, _, succ, _ in c if e == m])) for m in marks]
        l2 = fmt(ms([c[-1][3] for _, c in rs]))
        print(f"| `{v}` | {','.join(str(s) for s, _ in sorted(rs))} | " + " | ".join(cells) + f" | {l2} |")
        pts = []
        for m in eps:
            vals = [succ for _, c in rs for e, _, succ, _ in c if e == m]
            if len(vals) == len(rs):
                pts.append((m, *ms(vals)))
        series_e.append((v, pts, len(rs)))
        grid = [max_steps * k / 60 for k in range(61)]
        spts = []
        for s in grid:
            vals = [at_steps(c, s) for _, c in rs]
            if all(x is not None for x in vals):
                spts.append((s, *ms(vals)))
        series_s.append((v, spts, len(rs)))
    print(f"\n### {env}: greedy success_hac against training environment steps (mean ± std over seeds)\n")
    print("| variant | " + " | ".join(f"{m / 1000:.0f}k" for m in step_marks) + " | steps at the end |")
    print("|---|" + "---:|" * (len(step_marks) + 1))
    for v in vs:
        rs = runs[env][v]
        cells = [fmt(ms([at_steps(c, s) for _, c in rs if at_steps(c, s) is not None])) for s in step_marks]
        ends = ms([float(c[-1][1]) for _, c in rs])
        print(f"| `{v}` | " + " | ".join(cells) + f" | {ends[0] / 1000:.0f}k ± {ends[1] / 1000:.0f}k |")
    svg(f"{env}: greedy success, mean ± 1 std over seeds", "training episodes", series_e, eps[-1],
        f"{out_dir}/variants-{env}-episodes.svg")
    svg(f"{env}: greedy success, mean ± 1 std over seeds", "training environment steps", series_s, max_steps,
        f"{out_dir}/variants-{env}-steps.svg")

cov = {}
if os.path.exists("runs/coverage.tsv"):
    seen = {}
    for line in open("runs/coverage.tsv"):
        v, seed, c = line.split()
        seen[(v, seed)] = float(c)  # a repeated (variant, seed) is the same deterministic run
    for (v, _), c in sorted(seen.items()):
        cov.setdefault(v, []).append(c)
if cov:
    print("\n### point-four-rooms: coverage of the first 50 training episodes (mean ± std over seeds)\n")
    print("| variant | seeds | coverage |")
    print("|---|---:|---:|")
    for v in [v for v in ORDER if v in cov]:
        m = ms(cov[v])
        print(f"| `{v}` | {len(cov[v])} | {m[0]:.3f} ± {m[1]:.3f} |")
