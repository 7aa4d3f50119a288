#!/usr/bin/env python3
"""Throughput against the number of demons, as an SVG (no dependencies).

    horde bench --json > bench.json
    python3 benches/plot_throughput.py bench.json docs/performance_throughput.svg

Plots every `learner_update` record on the Mountain Car features (or on the
features named by a third argument): demon-updates per second (log scale)
against demons (log scale), one line per learner/layout/precision.
"""
import json
import math
import sys

records = json.load(open(sys.argv[1]))
out = sys.argv[2] if len(sys.argv) > 2 else "throughput.svg"
features = sys.argv[3] if len(sys.argv) > 3 else "mountain_car_10x10x10"
series = {}
for r in records:
    if r["what"] == "learner_update" and r["features"] == features:
        series.setdefault(r["learner"], []).append((r["demons"], r["per_second"]))

W, H, L, R, T, B = 640, 400, 70, 170, 30, 50
xs = [d for s in series.values() for d, _ in s]
ys = [v for s in series.values() for _, v in s]
x0, x1 = math.log10(min(xs)), math.log10(max(xs))
y0, y1 = math.floor(math.log10(min(ys))), math.ceil(math.log10(max(ys)))


def px(d):
    return L + (math.log10(d) - x0) / (x1 - x0) * (W - L - R)


def py(v):
    return T + (y1 - math.log10(v)) / (y1 - y0) * (H - T - B)


colours = {"gq_lambda": "#1f77b4", "gq_lambda/per_demon": "#1f77b4",
           "gq_lambda/f32": "#17becf",
           "tdc": "#d62728", "tdc/per_demon": "#d62728", "tdc/f32": "#ff9896"}
svg = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" '
       f'font-family="sans-serif" font-size="12">',
       f'<rect width="{W}" height="{H}" fill="white"/>']
for e in range(y0, y1 + 1):
    y = py(10 ** e)
    svg.append(f'<line x1="{L}" y1="{y:.1f}" x2="{W - R}" y2="{y:.1f}" stroke="#ddd"/>')
    svg.append(f'<text x="{L - 6}" y="{y + 4:.1f}" text-anchor="end">1e{e}</text>')
for d in sorted(set(xs)):
    x = px(d)
    svg.append(f'<line x1="{x:.1f}" y1="{T}" x2="{x:.1f}" y2="{H - B}" stroke="#eee"/>')
    svg.append(f'<text x="{x:.1f}" y="{H - B + 16}" text-anchor="middle">{d}</text>')
svg.append(f'<text x="{(L + W - R) / 2}" y="{H - 12}" text-anchor="middle">demons</text>')
svg.append(f'<text x="16" y="{(T + H - B) / 2}" text-anchor="middle" '
           f'transform="rotate(-90 16 {(T + H - B) / 2})">demon-updates per second</text>')
for i, (name, pts) in enumerate(sorted(series.items())):
    pts.sort()
    c = colours.get(name, "#555")
    dash = ' stroke-dasharray="5,4"' if "per_demon" in name else ""
    path = " ".join(f"{px(d):.1f},{py(v):.1f}" for d, v in pts)
    svg.append(f'<polyline points="{path}" fill="none" stroke="{c}" stroke-width="2"{dash}/>')
    for d, v in pts:
        svg.append(f'<circle cx="{px(d):.1f}" cy="{py(v):.1f}" r="3" fill="{c}"/>')
    ly = T + 14 + 18 * i
    svg.append(f'<line x1="{W - R + 10}" y1="{ly - 4}" x2="{W - R + 34}" y2="{ly - 4}" '
               f'stroke="{c}" stroke-width="2"{dash}/>')
    svg.append(f'<text x="{W - R + 40}" y="{ly}">{name}</text>')
svg.append("</svg>")
open(out, "w").write("\n".join(svg) + "\n")
