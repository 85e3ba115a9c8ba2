"""Prepare the package's YCB object assets from ../shared/data/ycb_objects_mujoco.

Usage: python tools/prepare_ycb.py SRC_DIR DST_DIR [--faces N]

For each of the 8 objects: the visual mesh decimated to about N triangles (Open3D's quadric
decimation; 16384 -> 4000 keeps the silhouette within a fraction of a millimetre and renders
four times faster on llvmpipe), with new texture coordinates from a cylindrical projection
about the object's z axis (the upstream OBJ's texture coordinates belong to a texture that is
not distributed), written as ``visual.obj``; the convex collision pieces copied unchanged.
"""

from __future__ import annotations

import argparse
import math
import shutil
from pathlib import Path

import numpy as np
import open3d as o3d

IDS = ("003_cracker_box", "004_sugar_box", "005_tomato_soup_can", "006_mustard_bottle", "011_banana",
       "021_bleach_cleanser", "024_bowl", "025_mug")


def cylindrical_uv(v: np.ndarray) -> np.ndarray:
    """(N, 2) texture coordinates: u the azimuth about the z axis through the bounding-box
    centre (one turn = 1), v the height over the box (0 bottom, 1 top)."""
    lo, hi = v.min(axis=0), v.max(axis=0)
    c = (lo + hi) / 2.0
    u = (np.arctan2(v[:, 1] - c[1], v[:, 0] - c[0]) + math.pi) / (2.0 * math.pi)
    w = (v[:, 2] - lo[2]) / max(hi[2] - lo[2], 1e-9)
    return np.column_stack([u, w])


def write_obj(path: Path, v: np.ndarray, f: np.ndarray, uv: np.ndarray) -> None:
    lines = ["# vismanip: YCB visual mesh, decimated, cylindrical texture coordinates (tools/prepare_ycb.py)"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v]
    lines += [f"vt {a:.5f} {b:.5f}" for a, b in uv]
    lines += [f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in f + 1]
    path.write_text("\n".join(lines) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("src", type=Path)
    ap.add_argument("dst", type=Path)
    ap.add_argument("--faces", type=int, default=4000)
    a = ap.parse_args()
    for oid in IDS:
        src = a.src / "ycb" / oid
        dst = a.dst / oid
        dst.mkdir(parents=True, exist_ok=True)
        mesh = o3d.io.read_triangle_mesh(str(src / "textured.obj"))
        mesh.remove_duplicated_vertices()
        mesh = mesh.simplify_quadric_decimation(a.faces)
        mesh.remove_unreferenced_vertices()
        v = np.asarray(mesh.vertices)
        f = np.asarray(mesh.triangles)
        write_obj(dst / "visual.obj", v, f, cylindrical_uv(v))
        for stl in sorted(src.glob("contact*.stl")):
            shutil.copyfile(stl, dst / stl.name)
        print(oid, len(v), "vertices", len(f), "faces", len(list(src.glob("contact*.stl"))), "pieces")


if __name__ == "__main__":
    main()
