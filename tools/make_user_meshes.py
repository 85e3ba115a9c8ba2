"""Write the meshes that stand for "a user's own objects" in the tests and the held-out campaign.

Usage: python tools/make_user_meshes.py OUT_DIR

None of them was used while the tabletop lab and its skills were developed (they were made
after, for the acceptance of ``--object``); they are simple shapes, not scans:
- ``revolved_cup.obj``: a cup (a revolved profile, 74 mm across, 95 mm tall, 5 mm walls);
- ``pill_bottle.stl``: a capsule standing up (50 mm across, 140 mm tall);
- ``doorstop.stl``: a wedge (triangular prism, 60 x 45 x 120 mm) lying on its long face;
- ``label_box.obj``: a 55 x 45 x 110 mm box with texture coordinates per face (for ``--texture``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import trimesh


def label_box(path: Path, size=(0.055, 0.045, 0.11)) -> None:
    """A box with 4 vertices and texture coordinates per face (24 vertices, 12 triangles)."""
    hx, hy, hz = np.asarray(size) / 2.0
    faces = [  # (corner offsets) each face counter-clockwise seen from outside
        [(-1, -1, -1), (1, -1, -1), (1, -1, 1), (-1, -1, 1)],
        [(1, 1, -1), (-1, 1, -1), (-1, 1, 1), (1, 1, 1)],
        [(1, -1, -1), (1, 1, -1), (1, 1, 1), (1, -1, 1)],
        [(-1, 1, -1), (-1, -1, -1), (-1, -1, 1), (-1, 1, 1)],
        [(-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)],
        [(-1, 1, -1), (1, 1, -1), (1, -1, -1), (-1, -1, -1)],
    ]
    lines = ["# label_box: tools/make_user_meshes.py"]
    vt = [(0, 0), (1, 0), (1, 1), (0, 1)]
    for f in faces:
        for (a, b, c), (u, v) in zip(f, vt):
            lines.append(f"v {a * hx:.4f} {b * hy:.4f} {c * hz + hz:.4f}")
    for f in faces:
        for u, v in vt:
            lines.append(f"vt {u} {v}")
    for k in range(6):
        i = 4 * k + 1
        lines.append(f"f {i}/{i} {i + 1}/{i + 1} {i + 2}/{i + 2}")
        lines.append(f"f {i}/{i} {i + 2}/{i + 2} {i + 3}/{i + 3}")
    path.write_text("\n".join(lines) + "\n")


def main() -> None:
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    prof = np.array([[0, 0], [0.032, 0], [0.037, 0.095], [0.032, 0.095], [0.027, 0.005], [0, 0.005]])
    trimesh.creation.revolve(prof, sections=40).export(out / "revolved_cup.obj")
    cap = trimesh.creation.capsule(height=0.09, radius=0.025, count=[16, 16])
    cap.apply_translation([0, 0, 0.07])
    cap.export(out / "pill_bottle.stl")
    tri = np.array([[0, 0], [0.06, 0], [0.0, 0.045]])
    pts = np.array([[x, -0.06, z] for x, z in tri] + [[x, 0.06, z] for x, z in tri])
    trimesh.convex.convex_hull(pts).export(out / "doorstop.stl")
    label_box(out / "label_box.obj")
    for p in sorted(out.iterdir()):
        print(p.name, p.stat().st_size)


if __name__ == "__main__":
    main()
