#!/usr/bin/env python3
"""Plots full-retrace time / incremental-update time against the fraction of photon paths
each frame affected, from one or more `raymap bench update --json` outputs, as an SVG.

Usage: docs/scripts/plot_ratio_vs_fraction.py OUT.svg LABEL=update.json [LABEL=update.json ...]
"""
import json
import math
import sys

out = sys.argv[1]
runs = []
for arg in sys.argv[2:]:
    label, path = arg.split("=", 1)
    runs.append((label, json.load(open(path))["frames"]))
colours = ["#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e"]
W, H, L, B, T, R = 720, 360, 60, 45, 30, 200
YMIN, YMAX = 0.25, 64.0
XMAX = 1.0


def px(x):
    return L + min(x, XMAX) / XMAX * (W - L - R)


def py(y):
    y = min(max(y, YMIN), YMAX)
    return H - B - (math.log2(y) - math.log2(YMIN)) / (math.log2(YMAX) - math.log2(YMIN)) * (H - B - T)


svg = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="12">',
       f'<rect width="{W}" height="{H}" fill="white"/>']
y = YMIN
while y <= YMAX:
    svg.append(f'<line x1="{L}" y1="{py(y):.1f}" x2="{W - R}" y2="{py(y):.1f}" stroke="{"#888" if y == 1 else "#eee"}"/>')
    svg.append(f'<text x="{L - 6}" y="{py(y) + 4:.1f}" text-anchor="end">{y:g}×</text>')
    y *= 2
for i in range(0, 11):
    x = i / 10
    svg.append(f'<line x1="{px(x):.1f}" y1="{H - B}" x2="{px(x):.1f}" y2="{T}" stroke="#f4f4f4"/>')
    svg.append(f'<text x="{px(x):.1f}" y="{H - B + 16}" text-anchor="middle">{int(x * 100)} %</text>')
svg.append(f'<text x="{(L + W - R) / 2}" y="{H - 8}" text-anchor="middle">paths affected by the frame\'s edit</text>')
svg.append(f'<text x="14" y="{(T + H - B) / 2}" text-anchor="middle" transform="rotate(-90 14 {(T + H - B) / 2})">full retrace / incremental update</text>')
for k, (label, frames) in enumerate(runs):
    c = colours[k % len(colours)]
    for f in frames:
        x, r = f["affected_fraction"], f["ratio_full_over_incremental"]
        if f.get("retraced_all"):
            svg.append(f'<rect x="{px(x) - 3:.1f}" y="{py(r) - 3:.1f}" width="6" height="6" fill="none" stroke="{c}"/>')
        else:
            svg.append(f'<circle cx="{px(x):.1f}" cy="{py(r):.1f}" r="2.5" fill="{c}"/>')
    svg.append(f'<circle cx="{W - R + 18}" cy="{T + 10 + 18 * k}" r="4" fill="{c}"/>')
    svg.append(f'<text x="{W - R + 28}" y="{T + 14 + 18 * k}">{label}</text>')
n = len(runs)
svg.append(f'<rect x="{W - R + 14}" y="{T + 6 + 18 * n}" width="8" height="8" fill="none" stroke="#444"/>')
svg.append(f'<text x="{W - R + 28}" y="{T + 14 + 18 * n}">every path traced afresh</text>')
svg.append("</svg>")
open(out, "w").write("\n".join(svg) + "\n")
