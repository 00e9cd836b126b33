#!/usr/bin/env python3
"""Prints the tables of docs/results.md from the JSON files boundary_study.sh writes.

Usage: docs/scripts/summarise_study.py OUT_DIR
"""
import json
import pathlib
import sys

out = pathlib.Path(sys.argv[1])


def load(name, aov):
    c = out / f"{name}.{aov}.compare.json"
    r = out / f"{name}.{aov}.render.json"
    if not c.exists():
        return None
    return json.loads(c.read_text()), json.loads(r.read_text())


def row(label, name):
    """Indirect image in detail (edge band split into silhouettes and creases), then the
    full image's overall figures."""
    got = [load(name, aov) for aov in ("indirect", "total")]
    if None in got:
        return None
    ind, tot = (g[0]["regions"] for g in got)
    cells = [label]
    for region in ("all", "edge", "silhouette", "crease"):
        cells.append(f"{ind[region]['rel_mse']:.5f}")
    for region in ("edge", "silhouette", "crease", "non_edge"):
        cells.append(f"{ind[region]['lum_ratio']:.3f}")
    cells += [f"{tot['all']['rel_mse']:.5f}", f"{tot['all']['lum_ratio']:.3f}"]
    return "| " + " | ".join(cells) + " |"


head = (
    "| method | rel_mse | edge rel_mse | silhouette rel_mse | crease rel_mse "
    "| edge lum | silhouette lum | crease lum | non-edge lum "
    "| full image rel_mse | full image lum |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|"
)
methods = [
    ("ray map, disc", "raymap-disc"),
    ("ray map, half-ball", "raymap-hemisphere"),
    ("photon map", "photonmap"),
    ("photon map + final gather 16", "photonmap-fg16"),
    ("ray map + final gather 16", "raymap-fg16"),
]
for scene in ("cornell", "shelves", "plates"):
    rows = [row(label, f"{scene}-{name}") for label, name in methods]
    rows += [row(f"{label}, k = 200", f"{scene}-{name}-k200") for label, name in methods]
    rows.append(row("ray map, disc, k = 200, extension 3 cm", f"{scene}-raymap-disc-k200-ext0.03"))
    rows.append(
        row("ray map, half-ball, k = 200, extension 3 cm", f"{scene}-raymap-hemisphere-k200-ext0.03")
    )
    rows.append(row("ray map, disc, extension by the radius", f"{scene}-raymap-disc-extradius"))
    for label, d in (("disc", "disc"), ("half-ball", "hemisphere")):
        rows.append(
            row(f"ray map, {label}, k = 200, extension by the radius", f"{scene}-raymap-{d}-k200-extradius")
        )
    rows.append(
        row("ray map, half-ball, k = 400, extension by the radius", f"{scene}-raymap-hemisphere-k400-extradius")
    )
    rows.append(row("photon map, k = 400", f"{scene}-photonmap-k400"))
    rows = [r for r in rows if r]
    if rows:
        print(f"\n### {scene}\n\n{head}")
        print("\n".join(rows))

rows = [row(f"{n} photons", f"cornell-raymap-disc-{n}") for n in (50000, 800000)]
rows.insert(1, row("200000 photons", "cornell-raymap-disc"))
rows = [r for r in rows if r]
if rows:
    print(f"\n### photon count (ray map, disc, k = 50)\n\n{head}")
    print("\n".join(rows))

rows = [row(f"extension {e} m", f"cornell-raymap-ext-{e}") for e in ("0", "0.0001", "0.001", "0.005")]
rows.append(row("extension 0.0096 m (default)", "cornell-raymap-disc"))
rows += [row(f"extension {e} m", f"cornell-raymap-ext-{e}") for e in ("0.02", "0.05")]
rows.append(row("extension by the radius (up to 4.8 cm)", "cornell-raymap-ext-radius"))
rows = [r for r in rows if r]
if rows:
    print(f"\n### extension (ray map, disc, 200k photons, k = 50)\n\n{head}")
    print("\n".join(rows))
