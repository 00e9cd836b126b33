#!/usr/bin/env python3
"""Plots per-frame update times from `raymap bench update --json` as an SVG.

Usage: raymap bench update ... --json > update.json
       docs/scripts/plot_update.py update.json docs/images/update-times.svg
"""
import json
import sys

data = json.load(open(sys.argv[1]))
frames = data["frames"]
W, H, L, B, T, R = 720, 320, 60, 40, 30, 150
xs = [f["frame"] for f in frames]
series = [
    ("incremental update", "#d62728", [f["incremental_ms"] for f in frames]),
    ("  of which ray-map patch", "#ff9896", [f["map_ms"] for f in frames]),
    ("full retrace + new map", "#1f77b4", [f["full_ms"] for f in frames]),
    ("swept-box search", "#2ca02c", [f["search_ms"] for f in frames]),
]
ymax = max(max(v) for _, _, v in series)
ymax = max(1.0, ymax * 1.05)
x0, x1 = min(xs), max(xs)


def px(x):
    return L + (x - x0) / max(1, x1 - x0) * (W - L - R)


def py(y):
    return H - B - y / ymax * (H - B - T)


out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="12">',
       f'<rect width="{W}" height="{H}" fill="white"/>',
       f'<text x="{L}" y="18">{data["scene"]} — {data["animation"]}, {data["photons"]} photon paths: time per frame</text>']
for i in range(6):
    y = ymax * i / 5
    out.append(f'<line x1="{L}" x2="{W - R}" y1="{py(y):.1f}" y2="{py(y):.1f}" stroke="#ddd"/>')
    out.append(f'<text x="{L - 6}" y="{py(y) + 4:.1f}" text-anchor="end">{y:.0f}</text>')
out.append(f'<text x="14" y="{(H - B + T) / 2:.0f}" transform="rotate(-90 14 {(H - B + T) / 2:.0f})" text-anchor="middle">ms</text>')
for i in range(5):
    x = x0 + (x1 - x0) * i / 4
    out.append(f'<text x="{px(x):.1f}" y="{H - B + 16}" text-anchor="middle">{x:.0f}</text>')
out.append(f'<text x="{(L + W - R) / 2:.0f}" y="{H - 6}" text-anchor="middle">frame</text>')
for k, (name, colour, ys) in enumerate(series):
    pts = " ".join(f"{px(x):.1f},{py(y):.1f}" for x, y in zip(xs, ys))
    out.append(f'<polyline fill="none" stroke="{colour}" stroke-width="1.5" points="{pts}"/>')
    out.append(f'<line x1="{W - R + 10}" x2="{W - R + 28}" y1="{T + 16 * k}" y2="{T + 16 * k}" stroke="{colour}" stroke-width="2"/>')
    out.append(f'<text x="{W - R + 32}" y="{T + 16 * k + 4}">{name}</text>')
out.append("</svg>")
open(sys.argv[2], "w").write("\n".join(out) + "\n")
