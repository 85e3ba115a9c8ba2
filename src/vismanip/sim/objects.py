"""Object models for the tabletop lab: the 8 YCB objects that ship with the package, and any
mesh a user gives (OBJ or STL in metres).

An :class:`ObjectModel` holds what MuJoCo needs to simulate and render one rigid object: the
visual mesh (with texture coordinates where it has a texture), its convex collision pieces,
its mass and its look. MuJoCo collides convex hulls only, so a user mesh is split into convex
parts by CoACD (Wei et al., "Approximate convex decomposition for 3D meshes with collision-aware
concavity and tree search", SIGGRAPH 2022), cached by the mesh file's SHA-1 so that a campaign
decomposes each mesh once.

Built-in objects (``data/ycb``, prepared by ``tools/prepare_ycb.py`` from the ViViDex MuJoCo
conversion of the YCB scans, ``data/ycb/SOURCE.md``): masses are the YCB set's published masses
(Calli et al., "Benchmarking in manipulation research using the Yale-CMU-Berkeley object and
model set", IEEE RAM 2015, Table I), not upstream's uniform density. Appearance: five objects
wear textures (real photos from OpenCV's sample data, ``data/textures/SOURCE.md``, or a seeded
procedural label print) so that SIFT and KLT find features; the banana, the bowl and the mug are
plain (one colour), so that the contour-based path is tested where features are scarce.
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import cache_dir, data_dir
from ..errors import ConfigError

__all__ = [
    "DEFAULT_DENSITY_KG_M3",
    "YCB_MASSES_KG",
    "YCB_OBJECTS",
    "ObjectModel",
    "load_mesh_object",
    "procedural_texture",
    "ycb_object",
]

log = logging.getLogger(__name__)

#: YCB object masses, kg (Calli et al. 2015, Table I).
YCB_MASSES_KG = {
    "003_cracker_box": 0.411,
    "004_sugar_box": 0.514,
    "005_tomato_soup_can": 0.349,
    "006_mustard_bottle": 0.603,
    "011_banana": 0.066,
    "021_bleach_cleanser": 1.131,
    "024_bowl": 0.147,
    "025_mug": 0.118,
}
YCB_OBJECTS = tuple(YCB_MASSES_KG)

# look of each built-in object: a photo texture (file in data/textures), "procedural" (a seeded
# label print), or None for a plain colour
_YCB_LOOK = {
    "003_cracker_box": ("graf1.png", (0.85, 0.2, 0.15, 1.0)),
    "004_sugar_box": ("box.png", (0.95, 0.9, 0.55, 1.0)),
    "005_tomato_soup_can": ("basketball1.png", (0.85, 0.25, 0.2, 1.0)),
    "006_mustard_bottle": ("procedural", (0.95, 0.8, 0.1, 1.0)),
    "021_bleach_cleanser": ("procedural", (0.9, 0.92, 0.95, 1.0)),
    "011_banana": (None, (0.95, 0.82, 0.2, 1.0)),
    "024_bowl": (None, (0.75, 0.15, 0.12, 1.0)),
    "025_mug": (None, (0.2, 0.45, 0.8, 1.0)),
}

#: density assumed for a user mesh given without a mass (household objects: cardboard, plastic
#: and their contents average a few hundred kg/m^3; the YCB set's boxes and bottles are
#: 300-700 kg/m^3 over their hull), kg/m^3
DEFAULT_DENSITY_KG_M3 = 400.0


@dataclass(frozen=True, eq=False)
class ObjectModel:
    """One rigid object of the tabletop lab.

    Attributes
    ----------
    name : identifier (the body is named ``obj_<name>``).
    vertices : (V, 3) visual mesh vertices in the object frame, m (z up when resting as scanned).
    faces : (F, 3) vertex indices of the visual triangles.
    uv : (V, 2) texture coordinates of the vertices, or None (untextured).
    parts : convex collision pieces, each a (P_i, 3) vertex array in the object frame, m.
    mass_kg : mass, kg.
    texture : (H, W, 3) uint8 texture image, or None (plain colour ``rgba``).
    rgba : colour (multiplies the texture), each in [0, 1].
    source : where the mesh and the mass come from.
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None
    parts: tuple[np.ndarray, ...]
    mass_kg: float
    texture: np.ndarray | None
    rgba: tuple[float, float, float, float]
    source: str

    @property
    def textured(self) -> bool:
        return self.texture is not None

    @property
    def body_name(self) -> str:
        return f"obj_{self.name}"

    @property
    def z_min(self) -> float:
        """Lowest point of the visual mesh in the object frame, m (to stand it on a surface)."""
        return float(self.vertices[:, 2].min())

    @property
    def footprint_radius_m(self) -> float:
        """Radius of the vertical cylinder about the object frame's z axis that holds the mesh, m."""
        return float(np.hypot(self.vertices[:, 0], self.vertices[:, 1]).max())


def procedural_texture(seed: int, size: int = 512, base_rgb=(235, 235, 230)) -> np.ndarray:
    """A label print: coloured rectangles, discs and thin stripes on a light ground.

    Corners and blobs at several scales give the Harris, KLT and SIFT front ends something to
    hold on to (as product packaging does). Deterministic in ``seed``.

    Returns
    -------
    (size, size, 3) uint8 RGB image.

    >>> t = procedural_texture(0, size=64)
    >>> t.shape, t.dtype.name
    ((64, 64, 3), 'uint8')
    >>> bool((procedural_texture(0, 64) == t).all()), bool((procedural_texture(1, 64) == t).all())
    (True, False)
    """
    rng = np.random.default_rng(seed)
    img = np.empty((size, size, 3), np.uint8)
    img[:] = base_rgb
    yy, xx = np.mgrid[0:size, 0:size]
    for _ in range(40):
        colour = rng.integers(0, 256, 3)
        kind = rng.integers(3)
        cx, cy = rng.uniform(0, size, 2)
        s = rng.uniform(0.02, 0.18) * size
        if kind == 0:
            m = (np.abs(xx - cx) < s) & (np.abs(yy - cy) < s * rng.uniform(0.2, 1.0))
        elif kind == 1:
            m = (xx - cx) ** 2 + (yy - cy) ** 2 < s**2
        else:
            m = (np.abs(yy - cy) < max(1.0, s * 0.08)) & (np.abs(xx - cx) < 3 * s)
        img[m] = colour
    return img


def _read_png(path: Path) -> np.ndarray:
    import imageio.v3 as iio

    img = np.asarray(iio.imread(path))
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    return np.ascontiguousarray(img[:, :, :3]).astype(np.uint8)


def _read_obj_with_uv(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Vertices, triangles and per-vertex texture coordinates of an OBJ whose faces index
    vertices and texture coordinates alike (the package's ``visual.obj``)."""
    v, vt, f = [], [], []
    for line in path.read_text().splitlines():
        if line.startswith("v "):
            v.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("vt "):
            vt.append([float(x) for x in line.split()[1:3]])
        elif line.startswith("f "):
            f.append([int(tok.split("/")[0]) - 1 for tok in line.split()[1:4]])
    uv = np.array(vt, float) if len(vt) == len(v) else None
    return np.array(v, float), np.array(f, np.int64), uv


def _read_stl_vertices(path: Path) -> np.ndarray:
    import trimesh

    mesh = trimesh.load(path, force="mesh")
    return np.asarray(mesh.vertices, dtype=float)


@functools.lru_cache(maxsize=16)
def ycb_object(name: str) -> ObjectModel:
    """The built-in YCB object ``name`` (one of :data:`YCB_OBJECTS`)."""
    if name not in YCB_MASSES_KG:
        raise ValueError(f"ycb_object: unknown object {name!r}; expected one of {list(YCB_OBJECTS)}")
    folder = data_dir() / "ycb" / name
    v, f, uv = _read_obj_with_uv(folder / "visual.obj")
    parts = tuple(_read_stl_vertices(p) for p in sorted(folder.glob("contact*.stl"), key=lambda p: int(p.stem[7:])))
    look, rgba = _YCB_LOOK[name]
    texture = None
    if look == "procedural":
        texture = procedural_texture(int(hashlib.sha1(name.encode()).hexdigest()[:8], 16))
    elif look is not None:
        texture = _read_png(data_dir() / "textures" / look)
    if texture is not None:
        rgba = (1.0, 1.0, 1.0, 1.0)
    return ObjectModel(
        name=name, vertices=v, faces=f, uv=uv if texture is not None else None, parts=parts,
        mass_kg=YCB_MASSES_KG[name], texture=texture, rgba=rgba,
        source="YCB scan (Calli et al. 2015) via zerchen/object_sim; mass: YCB Table I",
    )


def _convex_parts(vertices: np.ndarray, faces: np.ndarray, key: str, threshold: float) -> tuple[np.ndarray, ...]:
    """Convex pieces of a mesh by CoACD, cached under ``VISMANIP_CACHE`` (or ~/.cache/vismanip)."""
    cache = cache_dir("convex") / f"{key}_{threshold:g}.npz"
    if cache.exists():
        with np.load(cache) as z:
            return tuple(z[k] for k in sorted(z.files, key=lambda s: int(s[1:])))
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(vertices, faces), threshold=threshold, max_convex_hull=16, seed=0)
    out = tuple(np.asarray(p[0], dtype=float) for p in parts)
    cache.parent.mkdir(parents=True, exist_ok=True)
    np.savez(cache, **{f"p{i}": p for i, p in enumerate(out)})
    return out


def _rest_on_table(mesh, v: np.ndarray) -> np.ndarray:
    """The vertices turned to the mesh's most probable stable pose on a plane (trimesh's
    quasi-static analysis of the convex hull), centred over the origin with the lowest point
    at z = 0: a user's file can come in any frame (a CAD origin, lying on its side)."""
    import trimesh

    try:
        transforms, probs = trimesh.poses.compute_stable_poses(trimesh.Trimesh(v, mesh.faces, process=False), n_samples=1)
        T = transforms[int(np.argmax(probs))] if len(probs) else np.eye(4)
    except Exception:  # noqa: BLE001 - degenerate hulls: keep the file's orientation
        T = np.eye(4)
    w = v @ T[:3, :3].T
    lo, hi = w.min(axis=0), w.max(axis=0)
    return w - np.array([(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, lo[2]])


def load_mesh_object(
    path: str | os.PathLike,
    texture: str | os.PathLike | None = None,
    mass_kg: float | None = None,
    name: str | None = None,
    coacd_threshold: float = 0.05,
) -> ObjectModel:
    """An object from a user's mesh file: OBJ or STL, in metres.

    Parameters
    ----------
    path : the mesh. It is turned to its most probable stable pose and centred (the object
        frame: z up, the footprint's centre on the axis, the lowest point at z = 0).
    texture : a PNG for an OBJ with texture coordinates (None: plain grey).
    mass_kg : the object's mass, kg (None: the convex hull's volume times
        :data:`DEFAULT_DENSITY_KG_M3`).
    name : the object's name (default: the file's stem).
    coacd_threshold : CoACD's concavity threshold (smaller: more, tighter pieces).
    """
    import trimesh

    p = Path(path)
    if not p.is_file():
        raise ValueError(f"--object: no mesh file at {str(p)!r}")
    if p.suffix.lower() not in (".obj", ".stl"):
        raise ValueError(f"--object: expected an .obj or .stl mesh, got {p.name!r}")
    try:
        mesh = trimesh.load(p, force="mesh", process=False)
    except Exception as exc:
        raise ValueError(f"--object: cannot read the mesh {str(p)!r}: {exc}") from exc
    v = np.asarray(mesh.vertices, dtype=float)
    f = np.asarray(mesh.faces, dtype=np.int64)
    if len(f) == 0 or not np.all(np.isfinite(v)):
        raise ValueError(f"--object: the mesh {str(p)!r} has no triangles or non-finite vertices")
    extent = float(np.ptp(v, axis=0).max())
    if not 0.01 <= extent <= 1.0:
        raise ValueError(f"--object: the mesh {str(p)!r} is {extent:.3g} across; expected metres (0.01-1 m)")
    v = _rest_on_table(mesh, v)
    uv = None
    tex = None
    if texture is not None:
        visual_uv = getattr(getattr(mesh, "visual", None), "uv", None)
        if visual_uv is None or len(visual_uv) != len(v):
            raise ValueError(f"--texture: the mesh {str(p)!r} has no per-vertex texture coordinates")
        uv = np.asarray(visual_uv, dtype=float)
        tex = _read_png(Path(texture))
    key = hashlib.sha1(p.read_bytes()).hexdigest()[:16] + "r1"  # r1: parts in the resting frame
    parts = _convex_parts(v, f, key, coacd_threshold)
    if mass_kg is None:
        mass_kg = float(trimesh.Trimesh(v, f).convex_hull.volume) * DEFAULT_DENSITY_KG_M3
        source_mass = f"hull volume x {DEFAULT_DENSITY_KG_M3:g} kg/m^3"
    else:
        if not mass_kg > 0:
            raise ConfigError(f"--object mass: expected a positive mass in kg, got {mass_kg!r}")
        source_mass = "given"
    return ObjectModel(
        name=name or p.stem, vertices=v, faces=f, uv=uv, parts=parts, mass_kg=float(mass_kg), texture=tex,
        rgba=(1.0, 1.0, 1.0, 1.0) if tex is not None else (0.6, 0.6, 0.62, 1.0),
        source=f"user mesh {p.name}; convex parts by CoACD (threshold {coacd_threshold:g}); mass {source_mass}",
    )
