#!/usr/bin/env python3
"""One Horde's throughput against its roofline, as an SVG (no dependencies).

    horde bench --scale --json > scale.json
    python3 benches/plot_roofline.py scale.json docs/figures/roofline.svg

Plots every `horde_threads` record: demon-updates per second (log scale)
against demons (log scale), one solid line per precision and thread count,
and dashed the roofline bound of the same row (`per_second / roofline`).
"""
import json
import math
import sys

records = json.load(open(sys.argv[1]))
out = sys.argv[2] if len(sys.argv) > 2 else "roofline.svg"
series, bounds = {}, {}
for r in records:
    if r["what"] == "horde_threads" and r.get("roofline"):
        name = f'{r["learner"]}, {r["threads"]} thread{"s" if r["threads"] > 1 else ""}'
        series.setdefault(name, []).append((r["demons"], r["per_second"]))
        bounds.setdefault(name, []).append((r["demons"], r["per_second"] / r["roofline"]))

W, H, L, R, T, B = 720, 420, 70, 250, 30, 50
xs = [d for s in series.values() for d, _ in s]
ys = [v for s in list(series.values()) + list(bounds.values()) for _, v in s]
x0, x1 = math.log10(min(xs)), math.log10(max(xs))
y0, y1 = math.floor(math.log10(min(ys))), math.ceil(math.log10(max(ys)))


def px(d):
    return L + (math.log10(d) - x0) / (x1 - x0) * (W - L - R)


def py(v):
    return T + (y1 - math.log10(v)) / (y1 - y0) * (H - T - B)


colours = {"gq_lambda, 1 thread": "#1f77b4", "gq_lambda, 2 threads": "#d62728",
           "gq_lambda/f32, 1 thread": "#17becf", "gq_lambda/f32, 2 threads": "#ff7f0e"}
svg = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" '
       f'font-family="sans-serif" font-size="12">',
       f'<rect width="{W}" height="{H}" fill="white"/>']
for e in range(y0, y1 + 1):
    for m in (1, 2, 5):
        v = m * 10 ** e
        if 10 ** y0 <= v <= 10 ** y1:
            y = py(v)
            svg.append(f'<line x1="{L}" y1="{y:.1f}" x2="{W - R}" y2="{y:.1f}" stroke="#ddd"/>')
            svg.append(f'<text x="{L - 6}" y="{y + 4:.1f}" text-anchor="end">{v / 1e6:g} M</text>')
for d in sorted(set(xs)):
    x = px(d)
    svg.append(f'<line x1="{x:.1f}" y1="{T}" x2="{x:.1f}" y2="{H - B}" stroke="#eee"/>')
    svg.append(f'<text x="{x:.1f}" y="{H - B + 16}" text-anchor="middle">{d}</text>')
svg.append(f'<text x="{(L + W - R) / 2}" y="{H - 12}" text-anchor="middle">demons in one Horde</text>')
svg.append(f'<text x="16" y="{(T + H - B) / 2}" text-anchor="middle" '
           f'transform="rotate(-90 16 {(T + H - B) / 2})">GQ(λ) demon-updates per second</text>')
i = 0
for name in sorted(series):
    c = colours.get(name, "#555")
    for pts, dash, label in ((series[name], "", name), (bounds[name], ' stroke-dasharray="5,4"', name + " roofline")):
        pts.sort()
        path = " ".join(f"{px(d):.1f},{py(v):.1f}" for d, v in pts)
        svg.append(f'<polyline points="{path}" fill="none" stroke="{c}" stroke-width="2"{dash}/>')
        if not dash:
            for d, v in pts:
                svg.append(f'<circle cx="{px(d):.1f}" cy="{py(v):.1f}" r="3" fill="{c}"/>')
        ly = T + 14 + 18 * i
        svg.append(f'<line x1="{W - R + 10}" y1="{ly - 4}" x2="{W - R + 34}" y2="{ly - 4}" '
                   f'stroke="{c}" stroke-width="2"{dash}/>')
        svg.append(f'<text x="{W - R + 40}" y="{ly}">{label}</text>')
        i += 1
svg.append("</svg>")
open(out, "w").write("\n".join(svg) + "\n")
