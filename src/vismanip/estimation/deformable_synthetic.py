"""Synthetic RGB-D sequences of a deforming object with known node positions, for testing and
timing the deformable tracker (issue 14) without the simulator.

The truth is the FEM of :mod:`.fem` itself, deformed quasi-statically by prescribed node
displacements (:func:`flap_lift_sequence`: part of a dough disc held on the table, its far edge
lifted, the whole moved rigidly frame by frame), and the sensor a noiseless depth camera:
:func:`render_rgbd` rasterises the object's surface and the table plane at full resolution
(:func:`.mesh_visibility.rasterize_depth` with ``cell_px = 1``) into a depth image, a colour
image (the object's colour against the table's) and the object's true mask; :func:`depth_to_world`
back-projects a depth image (Kinect-style, lecture 000 slide 36/54: "RGB-D sensor").

Frames: ``world`` with z up and the table at ``z = table_z_m``; the camera's optical frame by
``T_world_cam``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ..camera.pinhole import PinholeCamera
from .fem import CorotationalFem, FemMaterial
from .mesh_visibility import rasterize_depth
from .next_best_view import look_at_pose
from .tet_mesh import TetMesh

__all__ = ["SyntheticSequence", "RgbdFrame", "flap_lift_sequence", "render_rgbd", "depth_to_world", "default_camera",
           "OBJECT_RGB", "TABLE_RGB"]

OBJECT_RGB = (235, 215, 170)  # raw dough
TABLE_RGB = (90, 60, 40)  # a wooden table


def default_camera(width: int = 320, height: int = 240, fovy_deg: float = 45.0, eye_m=(0.0, -0.35, 0.55),
                   target_m=(0.0, 0.0, 0.0)) -> tuple[PinholeCamera, np.ndarray]:
    """A Kinect-like camera above the table, looking down at the origin at about 50 deg:
    intrinsics and ``T_world_cam`` (4, 4)."""
    return PinholeCamera.from_fovy(int(width), int(height), float(fovy_deg)), look_at_pose(eye_m, target_m)


@dataclass(frozen=True)
class SyntheticSequence:
    """Known node positions of a mesh over a sequence.

    Attributes
    ----------
    mesh : the rest shape (the tracker's model).
    x_true : (T, N, 3) node positions per frame, world, m.
    camera, T_world_cam : the sensor.
    description : what was done to the object.
    """

    mesh: TetMesh
    x_true: np.ndarray
    camera: PinholeCamera
    T_world_cam: np.ndarray
    description: str


def flap_lift_sequence(mesh: TetMesh, material: FemMaterial = FemMaterial(), n_frames: int = 10, lift_m: float = 0.03,
                       hold_below_x_m: float = -0.02, lift_from_x_m: float | None = None,
                       rigid_step_m=(0.002, 0.001, 0.0), rigid_step_deg: float = 0.0,
                       camera: tuple[PinholeCamera, np.ndarray] | None = None) -> SyntheticSequence:
    """A flat object lying on the table (its bottom at its lowest node), its nodes with
    ``x < hold_below_x_m`` held, its far edge (``x >= lift_from_x_m``, default 85 % of the way
    to the far end) raised by ``lift_m * k / (n_frames - 1)`` at frame k; each frame's static
    equilibrium of the FEM (:meth:`.fem.CorotationalFem.static_solve`, from the previous frame's),
    then moved rigidly by ``k`` steps of ``rigid_step_m`` (m) and ``rigid_step_deg`` about the
    vertical through the object's centre. (A textureless disc's turn about its own axis cannot be
    seen, by ICP or anything else: keep ``rigid_step_deg`` 0 for a disc when node errors count.)
    """
    if int(n_frames) < 1:
        raise ValueError(f"n_frames: expected an integer >= 1, got {n_frames!r}")
    X = mesh.nodes
    if lift_from_x_m is None:
        lift_from_x_m = X[:, 0].min() + 0.85 * np.ptp(X[:, 0])
    held = X[:, 0] < hold_below_x_m
    lifted = X[:, 0] >= lift_from_x_m
    if not held.any() or not lifted.any() or (held & lifted).any():
        raise ValueError("flap_lift_sequence: hold_below_x_m and lift_from_x_m must select two disjoint, non-empty node sets")
    fem = CorotationalFem(mesh, material, fixed=held | lifted, backend="numpy")
    centre = X.mean(axis=0)
    x = X.copy()
    frames = []
    zero = np.zeros_like(X)
    for k in range(int(n_frames)):
        s = k / max(int(n_frames) - 1, 1)
        x = x.copy()
        x[lifted] = X[lifted] + np.array([0.0, 0.0, lift_m * s])
        x = fem.static_solve(zero, x=x, iterations=20, tolerance_n=1e-10)
        Rz = Rotation.from_euler("z", rigid_step_deg * k, degrees=True).as_matrix()
        frames.append((x - centre) @ Rz.T + centre + k * np.asarray(rigid_step_m, dtype=float))
    cam, T = camera if camera is not None else default_camera()
    return SyntheticSequence(mesh=mesh, x_true=np.stack(frames), camera=cam, T_world_cam=T,
                             description=f"flap lift {lift_m * 1e3:.0f} mm over {n_frames} frames, rigid step "
                                         f"{np.linalg.norm(rigid_step_m) * 1e3:.1f} mm and {rigid_step_deg} deg a frame")


@dataclass(frozen=True)
class RgbdFrame:
    """One rendered frame: ``depth_m`` (H, W) m (NaN where nothing), ``rgb`` (H, W, 3) uint8 and
    the object's true ``mask`` (H, W) bool."""

    depth_m: np.ndarray
    rgb: np.ndarray
    mask: np.ndarray


def render_rgbd(x: np.ndarray, faces: np.ndarray, camera: PinholeCamera, T_world_cam: np.ndarray,
                table_z_m: float | None = 0.0, table_half_m: float = 1.0) -> RgbdFrame:
    """The object (its surface ``faces`` at node positions ``x`` (N, 3) m) on a square table of
    half-size ``table_half_m`` at ``z = table_z_m`` (None: no table), as a noiseless RGB-D camera
    sees them."""
    d_obj = rasterize_depth(x, faces, T_world_cam, camera, cell_px=1)
    d = d_obj
    if table_z_m is not None:
        a = float(table_half_m)
        corners = np.array([[-a, -a, table_z_m], [a, -a, table_z_m], [a, a, table_z_m], [-a, a, table_z_m]])
        d_tab = rasterize_depth(corners, np.array([[0, 1, 2], [0, 2, 3]]), T_world_cam, camera, cell_px=1)
        d = np.minimum(d_obj, d_tab)
    mask = np.isfinite(d_obj) & (d_obj <= d)
    rgb = np.zeros(d.shape + (3,), dtype=np.uint8)
    rgb[np.isfinite(d)] = TABLE_RGB
    rgb[mask] = OBJECT_RGB
    return RgbdFrame(depth_m=np.where(np.isfinite(d), d, np.nan), rgb=rgb, mask=mask)


def depth_to_world(depth_m: np.ndarray, camera: PinholeCamera, T_world_cam: np.ndarray, mask: np.ndarray | None = None,
                   stride: int = 1) -> np.ndarray:
    """World points (P, 3) m of the valid pixels of a depth image (within ``mask`` if given),
    ``z K^-1 (u, v, 1)`` (ideal pinhole) taken to ``world``; every ``stride``-th row and column."""
    D = np.asarray(depth_m, dtype=float)
    if D.shape != (camera.height, camera.width):
        raise ValueError(f"depth_m: expected shape ({camera.height}, {camera.width}), got {D.shape}")
    s = int(stride)
    v, u = np.mgrid[0:camera.height:s, 0:camera.width:s]
    d = D[::s, ::s]
    ok = np.isfinite(d) & (d > 0)
    if mask is not None:
        ok &= np.asarray(mask, dtype=bool)[::s, ::s]
    z = d[ok]
    pc = np.stack([(u[ok] - camera.cx) / camera.fx * z, (v[ok] - camera.cy) / camera.fy * z, z], axis=1)
    T = np.asarray(T_world_cam, dtype=float)
    return pc @ T[:3, :3].T + T[:3, 3]
