"""Tetrahedral meshes for the deformable-object tracker (issue 14; lecture 000, "Finite Element
Method (FEM)" slide: "approximation over elements (tetrahedrons) of a mesh representing the object").

A :class:`TetMesh` is the rest shape of the FEM of :mod:`vismanip.estimation.fem`: nodes (N, 3) m
and tetrahedra (M, 4) node indices, every tetrahedron positively oriented
(``det[X1 - X0, X2 - X0, X3 - X0] > 0``), and its boundary triangles (F, 3), oriented with the
normal pointing out of the object (the surface the camera sees).

Two ways to build one:

- :func:`box_tet_mesh`: a structured grid of a box, each cell split into the six tetrahedra of
  Kuhn's (Freudenthal's) triangulation, which is conforming across cells. Used for blocks and
  beams, and as the rest shape of a flat dough slab.
- :func:`tetrahedralize_surface`: any closed triangle surface meshed by TetGen (Si 2015, through
  the ``tetgen`` package, imported lazily here only), with a maximum tetrahedron volume that sets
  the mesh size; :func:`disc_tet_mesh` is the dough disc (a cylinder) meshed this way.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..config import check_positive

__all__ = ["TetMesh", "box_tet_mesh", "tetrahedralize_surface", "disc_tet_mesh", "boundary_faces", "orient_tets"]


@dataclass(frozen=True)
class TetMesh:
    """A tetrahedral mesh at rest.

    Attributes
    ----------
    nodes : (N, 3) rest positions, m (any frame; the tracker uses ``world``).
    tets : (M, 4) int node indices, positively oriented.
    faces : (F, 3) int boundary triangles, outward normals (counter-clockwise seen from outside).
    """

    nodes: np.ndarray
    tets: np.ndarray
    faces: np.ndarray

    def __post_init__(self) -> None:
        nodes = np.asarray(self.nodes, dtype=float)
        tets = np.asarray(self.tets)
        if nodes.ndim != 2 or nodes.shape[1] != 3 or len(nodes) < 4:
            raise ValueError(f"TetMesh.nodes: expected shape (N >= 4, 3), got {nodes.shape}")
        if tets.ndim != 2 or tets.shape[1] != 4 or len(tets) < 1:
            raise ValueError(f"TetMesh.tets: expected shape (M >= 1, 4), got {tets.shape}")
        if tets.min() < 0 or tets.max() >= len(nodes):
            raise ValueError(f"TetMesh.tets: expected node indices in [0, {len(nodes)}), got [{tets.min()}, {tets.max()}]")

    @property
    def surface_nodes(self) -> np.ndarray:
        """(S,) sorted indices of the nodes on the boundary."""
        return np.unique(self.faces)

    @property
    def n_nodes(self) -> int:
        return int(len(self.nodes))

    @property
    def n_tets(self) -> int:
        return int(len(self.tets))


def _signed_volumes(nodes: np.ndarray, tets: np.ndarray) -> np.ndarray:
    x = nodes[tets]
    return np.linalg.det(np.stack([x[:, 1] - x[:, 0], x[:, 2] - x[:, 0], x[:, 3] - x[:, 0]], axis=-1)) / 6.0


def orient_tets(nodes: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """The tetrahedra with nodes 2 and 3 swapped where the signed volume is negative, (M, 4)."""
    tets = np.array(tets, dtype=np.int64)
    neg = _signed_volumes(np.asarray(nodes, dtype=float), tets) < 0
    tets[neg, 2], tets[neg, 3] = tets[neg, 3].copy(), tets[neg, 2].copy()
    return tets


# local faces of a positively oriented tetrahedron, each counter-clockwise seen from outside
# (the face opposite node 0 is (1, 2, 3), and so on, with the orientation fixed)
_TET_FACES = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]])


def boundary_faces(tets: np.ndarray) -> np.ndarray:
    """The triangles that belong to one tetrahedron only, outward oriented, (F, 3).

    ``tets`` must be positively oriented (:func:`orient_tets`).
    """
    tets = np.asarray(tets, dtype=np.int64)
    faces = tets[:, _TET_FACES].reshape(-1, 3)
    key = np.sort(faces, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return faces[counts[inverse.ravel()] == 1]


def _finish(nodes: np.ndarray, tets: np.ndarray) -> TetMesh:
    nodes = np.asarray(nodes, dtype=float)
    used = np.unique(tets)
    if len(used) != len(nodes):  # drop nodes no tetrahedron uses (TetGen keeps none, but be safe)
        remap = -np.ones(len(nodes), dtype=np.int64)
        remap[used] = np.arange(len(used))
        nodes, tets = nodes[used], remap[tets]
    tets = orient_tets(nodes, tets)
    if np.any(np.abs(_signed_volumes(nodes, tets)) < 1e-18):
        raise ValueError("tetrahedral mesh: degenerate (zero-volume) tetrahedra")
    return TetMesh(nodes=nodes, tets=tets, faces=boundary_faces(tets))


def box_tet_mesh(size_m: tuple[float, float, float], cells: tuple[int, int, int],
                 origin_m: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> TetMesh:
    """A box ``[origin, origin + size]`` split into ``cells`` and 6 tetrahedra per cell.

    Kuhn's triangulation: for each permutation ``(a, b, c)`` of the axes, the tetrahedron
    ``(v, v + e_a, v + e_a + e_b, v + e_a + e_b + e_c)`` of the cell's corner ``v``; all cells
    share the main diagonal's direction, so neighbouring cells' faces match.

    Parameters
    ----------
    size_m : box edges, m (> 0).
    cells : cells along x, y, z (>= 1).
    origin_m : the box's minimum corner, m.
    """
    for i, s in enumerate(size_m):
        check_positive(f"size_m[{i}]", s)
    if len(cells) != 3 or any(int(c) < 1 for c in cells):
        raise ValueError(f"cells: expected three integers >= 1, got {cells!r}")
    nx, ny, nz = (int(c) for c in cells)
    axes = [np.linspace(o, o + s, n + 1) for o, s, n in zip(origin_m, size_m, (nx, ny, nz))]
    gx, gy, gz = np.meshgrid(*axes, indexing="ij")
    nodes = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)

    def idx(i, j, k):
        return (i * (ny + 1) + j) * (nz + 1) + k

    ii, jj, kk = (a.ravel() for a in np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"))
    unit = np.eye(3, dtype=np.int64)
    tets = []
    for perm in itertools.permutations(range(3)):
        corner = np.zeros(3, dtype=np.int64)
        verts = [idx(ii, jj, kk)]
        for axis in perm:
            corner = corner + unit[axis]
            verts.append(idx(ii + corner[0], jj + corner[1], kk + corner[2]))
        tets.append(np.stack(verts, axis=1))
    return _finish(nodes, np.concatenate(tets))


def tetrahedralize_surface(vertices: np.ndarray, triangles: np.ndarray, max_volume_m3: float,
                           min_ratio: float = 1.5) -> TetMesh:
    """Mesh a closed triangle surface into tetrahedra with TetGen (quality mesh, ``-pq -a``).

    Parameters
    ----------
    vertices : (V, 3) surface vertices, m.
    triangles : (T, 3) int, a closed, manifold surface.
    max_volume_m3 : the largest tetrahedron allowed, m^3 (sets the mesh size).
    min_ratio : TetGen's radius-edge ratio bound (quality, >= 1.1 is safe).
    """
    import tetgen  # the only TetGen import in vismanip (a real tetrahedral mesher, issue 14)

    v = np.asarray(vertices, dtype=float)
    f = np.asarray(triangles, dtype=np.int32)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"vertices: expected shape (V, 3), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"triangles: expected shape (T, 3), got {f.shape}")
    check_positive("max_volume_m3", max_volume_m3)
    nodes, tets = tetgen.TetGen(v, f).tetrahedralize(order=1, quality=True, minratio=float(min_ratio), fixedvolume=True,
                                                     maxvolume=float(max_volume_m3))[:2]
    return _finish(np.asarray(nodes, dtype=float), np.asarray(tets, dtype=np.int64))


def disc_tet_mesh(radius_m: float = 0.125, thickness_m: float = 0.015, centre_m=(0.0, 0.0, 0.0),
                  sections: int = 32, max_volume_m3: float | None = None) -> TetMesh:
    """The dough disc: a cylinder of ``radius_m`` and ``thickness_m`` standing on ``z = centre_z``
    (its bottom face), its surface a ``sections``-gon, meshed by :func:`tetrahedralize_surface`.

    ``max_volume_m3`` defaults to the volume of a regular tetrahedron of edge ``thickness_m``
    (about 2,500 tetrahedra for the 25 cm x 1.5 cm disc).
    """
    check_positive("radius_m", radius_m)
    check_positive("thickness_m", thickness_m)
    if int(sections) < 6:
        raise ValueError(f"sections: expected an integer >= 6, got {sections!r}")
    n = int(sections)
    a = 2 * np.pi * np.arange(n) / n
    ring = np.stack([radius_m * np.cos(a), radius_m * np.sin(a)], axis=1)
    bottom = np.c_[ring, np.zeros(n)]
    top = np.c_[ring, np.full(n, thickness_m)]
    verts = np.vstack([bottom, top, [[0, 0, 0]], [[0, 0, thickness_m]]]) + np.asarray(centre_m, dtype=float)
    cb, ct = 2 * n, 2 * n + 1
    tris = []
    for i in range(n):
        j = (i + 1) % n
        tris += [[cb, j, i], [ct, n + i, n + j], [i, j, n + j], [i, n + j, n + i]]
    if max_volume_m3 is None:
        edge = thickness_m
        max_volume_m3 = edge**3 / (6 * np.sqrt(2))
    return tetrahedralize_surface(verts, np.asarray(tris), max_volume_m3)
