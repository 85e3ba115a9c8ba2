"""``grasp-quadric``: grasp an unmodelled object from its quadric, estimated by active vision
(papers/001, Dune et al., Sec. III-B).

The episode:

1. **First stage** (Sec. II, :mod:`vismanip.skills.grasp.first_stage`, option ``first_stage``):
   the object into the eye-in-hand ("hand") view, with a pixel hint ``uv_hand`` (and a box
   where the stage has one).
2. **Active vision** (Sec. III-B). In each hand frame taken at rest at a view (the camera pose
   from forward kinematics at ``Frame.t_capture_s``, the joint positions interpolated in a short
   history of arm states):

   - the object's contour (Sec. III-B.1): GrabCut from a box (:func:`vismanip.vision.contours.
     contour_from_box`). The first box comes from the click by *scale selection* (the paper:
     "one click is even sufficient ... the scale of the box can be automatically obtained"):
     boxes of growing size around the click until the foreground region that holds the click no
     longer touches the box's border (the region's own scale, found by GrabCut instead of the
     paper's scale-space [16]); later boxes are the projection of the current quadric, widened.
     The object stands in clutter, so only the foreground component that holds the click (first
     view) or overlaps the projected quadric most (later views) is the object's; a region that
     touches the image border or the hand's own fingers at the bottom of the image is not
     entirely seen (the paper's assumption (i)) and the view is dropped. When that happens to
     the *first* view, the camera re-aims (at most ``reaim_max`` times): it turns to put the
     visible part's centroid on its optical axis and backs off along that ray by
     ``reaim_back_m`` (:meth:`GraspQuadric._reaim`; the paper does not say what to do);
   - its conic (eq. 6, :func:`vismanip.estimation.conic_fit.fit_conic`);
   - the ellipsoid over all views so far (eqs. 7-8, robust LM with its covariance,
     :func:`vismanip.estimation.quadric.fit_ellipsoid`). With one view, the depth along the ray
     is fixed by a sphere resting on the table (a field choice: the paper does not say how one
     view is initialised; the table plane is known to the robot);
   - the next best view (Sec. III-B.4, :func:`vismanip.estimation.next_best_view.next_best_view`:
     Nelder-Mead on the Frobenius norm of the predicted covariance over the camera's
     translation, the rotation looking at the estimated centre, the fixed point of the paper's
     centring servo). The arm goes there by a joint move to an IK solution of the *camera*
     pose (an :class:`ArmModel` whose TCP is the camera); where the optimum is out of reach, the
     best reachable of a ring of views around the estimate (by the same criterion).

   Until ``max_views`` views, or ``min_views`` and the estimate has settled (centre and
   semi-axes change less than ``settle_centre_m`` / ``settle_rel`` between two fits).
3. **Grasp** (Sec. III-B.5): the jaw closes along the ellipsoid's narrowest horizontal axis,
   perpendicular to the major one (:func:`vismanip.planning.grasp.quadric_top_grasp`), at the
   centre's height; approach from well above the object's top (centre z + vertical extent +
   ``clearance_m``), straight down, guarded by the optical barrier between the fingers
   (:class:`DescendUntilBeam`: the quadric's height is its weakest axis, all views being from
   above), close with the protocol's force, then the protocol's lift, hold and shake. An object
   wider than the open jaw (a bowl, a mug) is grasped at its *rim* (one finger in, one out, the
   TCP over the wall, closing radially, ``beam_depth_m`` below where the wall crossed the
   barrier), at one of the points of the rim within 50 deg of the narrowest horizontal axis's
   ends (a mug's handle lies along the major axis): the paper does not treat objects wider than
   the gripper; a rim grasp is what the field does for open containers seen from above. Among
   the candidates (the rim points; the axes grasp's two wrist flips) the skill takes the one
   whose swept jaw volume the views show free (:func:`occupied_fraction`, space carving against
   the table's colour: a field choice, the paper's scenes hold one object), then the shortest
   joint move.

Failures come back as ``ReportKey.FAILURE_REASON`` ("contour lost", "no grasp fits the jaw",
...); the skill never raises during an episode for an expected failure.
"""

from __future__ import annotations

import itertools
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from scipy import ndimage

from ...config import check_positive
from ...estimation.conic_fit import conic_to_ellipse, fit_conic
from ...estimation.next_best_view import (
    NextBestViewConfig,
    covariance_criterion,
    look_at_pose,
    next_best_view,
    predicted_covariance,
)
from ...estimation.quadric import (
    ConicView,
    Ellipsoid,
    QuadricFit,
    QuadricFitConfig,
    fit_ellipsoid,
    project_ellipsoid,
)
from ...planning.grasp import JawGeometry, TopGrasp, quadric_top_grasp, tcp_rotation
from ...robot.ik import IKSettings
from ...runtime import (
    ArmState,
    Frame,
    JointCommand,
    ReportKey,
    SkillContext,
    StateHistory,
)
from ...spatial import make_T, rotz
from ...vision.contours import contour_from_box, mask_edge_points
from ..options import apply_options
from .first_stage import FIRST_STAGES, FirstStageResult, make_first_stage
from .motion import (
    ArmModel,
    CloseHand,
    MotionSequence,
    MoveJoints,
    MoveLine,
    Phase,
    Wait,
    ik_tcp,
)
from .protocol import lift_hold_shake, protocol_of

__all__ = ["DescendUntilBeam", "GraspQuadric", "GraspQuadricConfig", "jaw_volume_points", "occupied_fraction", "rim_grasp"]

log = logging.getLogger(__name__)
_IK_STEP = IKSettings(max_iterations=50, tol_position_m=1e-6, tol_angle_rad=1e-5)  # one small step of a line (tight: see motion._IK_STREAM)


@dataclass(frozen=True)
class GraspQuadricConfig:
    """Options of ``grasp-quadric`` (``--set KEY=VALUE``).

    first_stage : the first stage (a name of ``FIRST_STAGES``, checked at reset).
    min_views, max_views : fewest and most views of the active-vision loop.
    settle_centre_m, settle_rel : the estimate has settled when, between two fits, the centre
        moved less than this (m) and every sorted semi-axis changed less than this fraction.
    d_min_m, d_max_m : camera distance to the estimated centre allowed to the next best view, m.
    min_height_m : lowest camera height above the table, m.
    settle_s : wait after a view's motion before its frame is used, s.
    clearance_m : approach height above the object's estimated top, m.
    face_fraction : where the faces of a box-like object lie, as a fraction of its ellipsoid's
        semi-axes (the jaw's width check).
    grasp_above_centre : the grasp height above the quadric's centre, as a fraction of its
        vertical semi-extent.
    descent_speed_mps : speed of the straight descent to the grasp, m/s.
    move_scale : fraction of the arm's limits for the joint moves between views.
    reaim_max : re-aims allowed when the first view cuts the object (image border or fingers).
    reaim_back_m : how far each re-aim moves the camera back along the ray of the object, m.
    beam_depth_m : how far the pads go on below where the optical barrier fired, m.
    """

    first_stage: str = "panoramic"
    min_views: int = 3
    max_views: int = 5
    settle_centre_m: float = 0.003
    settle_rel: float = 0.03
    d_min_m: float = 0.3
    d_max_m: float = 0.45
    min_height_m: float = 0.3
    settle_s: float = 0.25
    clearance_m: float = 0.08
    grasp_above_centre: float = 0.35
    face_fraction: float = 0.82
    descent_speed_mps: float = 0.08
    move_scale: float = 0.5
    reaim_max: int = 2
    reaim_back_m: float = 0.08
    beam_depth_m: float = 0.015

    def __post_init__(self) -> None:
        if not 1 <= int(self.min_views) <= int(self.max_views):
            raise ValueError(f"GraspQuadricConfig.min_views, max_views: expected 1 <= min_views <= max_views, got "
                             f"{self.min_views!r}, {self.max_views!r}")
        for name in ("settle_centre_m", "settle_rel", "d_min_m", "d_max_m", "min_height_m", "settle_s", "clearance_m",
                     "descent_speed_mps", "move_scale", "reaim_back_m", "beam_depth_m"):
            check_positive(f"GraspQuadricConfig.{name}", getattr(self, name))
        if int(self.reaim_max) < 0:
            raise ValueError(f"GraspQuadricConfig.reaim_max: expected an integer >= 0, got {self.reaim_max!r}")
        if not self.d_min_m < self.d_max_m:
            raise ValueError(f"GraspQuadricConfig.d_max_m: expected a value > d_min_m = {self.d_min_m}, got {self.d_max_m}")


# ---------------------------------------------------------------------------- contour (Sec. III-B.1)
@dataclass
class _Contour:
    ok: bool
    reason: str
    uv: np.ndarray | None = None
    box: tuple[float, float, float, float] | None = None
    mask: np.ndarray | None = None


def _component(fg: np.ndarray, seed_mask: np.ndarray) -> np.ndarray | None:
    """The connected component of the foreground ``fg`` (H, W) bool that overlaps ``seed_mask``
    most (None when none does)."""
    lab, n = ndimage.label(fg)
    if n == 0:
        return None
    hits = np.bincount(lab[seed_mask], minlength=n + 1)
    hits[0] = 0
    k = int(np.argmax(hits))
    return lab == k if hits[k] > 0 else None


def _touches(mask: np.ndarray, box: tuple[int, int, int, int], margin: int = 2) -> bool:
    """Whether ``mask`` reaches the border of ``box`` (u0, v0, u1, v1) px."""
    u0, v0, u1, v1 = box
    vv, uu = np.nonzero(mask)
    return bool(uu.min() <= u0 + margin or uu.max() >= u1 - margin or vv.min() <= v0 + margin or vv.max() >= v1 - margin)


def hand_mask(height: int, width: int, margin_px: int = 3) -> np.ndarray:
    """(H, W) bool: where the Franka Hand's own fingers and palm show in the eye-in-hand view
    at full opening (the jaw stays open while looking), measured once in the lab's hand view as
    fractions of the image (the palm below 0.89 H, the fingers below 0.8 H at 0.09-0.29 W and
    0.71-0.91 W), grown by ``margin_px``: a robot's self-mask, calibrated once."""
    m = np.zeros((height, width), bool)
    m[int(0.89 * height):] = True
    r0 = int(0.8 * height)
    for a, b in ((0.09, 0.29), (0.71, 0.91)):
        m[r0:, int(a * width):int(b * width)] = True
    return ndimage.binary_dilation(m, iterations=margin_px) if margin_px > 0 else m


def _segment(rgb: np.ndarray, box: np.ndarray, seed_mask: np.ndarray, hand: np.ndarray) -> tuple[str, np.ndarray | None, tuple]:
    """GrabCut in ``box`` and the object's component; (status, mask, box px) with status "ok",
    "grow" (the region reaches the box's border: the box is too small), "hidden" (it reaches
    the image border or the fingers) or "lost"."""
    h, w = rgb.shape[:2]
    b = (max(0, int(box[0])), max(0, int(box[1])), min(w - 1, int(box[2])), min(h - 1, int(box[3])))
    if b[2] - b[0] < 8 or b[3] - b[1] < 8:
        return "lost", None, b
    # GrabCut on a crop: the box and a band of background around it (its colour model), 5-10x
    # faster than the whole image and the same result where the band holds enough table
    pad = int(max(30, 0.35 * max(b[2] - b[0], b[3] - b[1])))
    cu0, cv0, cu1, cv1 = max(0, b[0] - pad), max(0, b[1] - pad), min(w, b[2] + pad + 1), min(h, b[3] + pad + 1)
    res = contour_from_box(np.ascontiguousarray(rgb[cv0:cv1, cu0:cu1]), (b[0] - cu0, b[1] - cv0, b[2] - cu0, b[3] - cv0),
                           iterations=3, max_points=None)
    if res.mask is None or not res.mask.any():
        return "lost", None, b
    fg = np.zeros((h, w), bool)
    fg[cv0:cv1, cu0:cu1] = res.mask
    comp = _component(fg, seed_mask)
    if comp is None or comp.sum() < 60:
        return "lost", None, b
    vv, uu = np.nonzero(comp)
    if uu.min() <= 2 or uu.max() >= w - 3 or vv.min() <= 2 or vv.max() >= h - 3 or (comp & hand).any():
        return "hidden", comp, b
    inner = (b[0] > 2, b[1] > 2, b[2] < w - 3, b[3] < h - 3)
    u0, v0, u1, v1 = b
    if ((inner[0] and uu.min() <= u0 + 2) or (inner[1] and vv.min() <= v0 + 2) or (inner[2] and uu.max() >= u1 - 2)
            or (inner[3] and vv.max() >= v1 - 2)):
        return "grow", comp, b
    return "ok", comp, b


def contour_from_click(rgb: np.ndarray, uv: np.ndarray, hand: np.ndarray, half_sizes=(35, 60, 95, 140, 200)) -> _Contour:
    """The object's contour from one click (Sec. III-B.1, "one click is even sufficient"): the
    smallest box around the click whose GrabCut region holding the click stays inside it."""
    h, w = rgb.shape[:2]
    seed = np.zeros((h, w), bool)
    u, v = round(float(uv[0])), round(float(uv[1]))
    seed[max(0, v - 2):v + 3, max(0, u - 2):u + 3] = True
    status = "lost"
    for half in half_sizes:
        box = np.array([u - half, v - half, u + half, v + half], float)
        status, comp, b = _segment(rgb, box, seed, hand)
        if status == "ok":
            return _Contour(True, "", mask_edge_points(comp, 400), b, comp)
        if status == "hidden":
            seen = (b, comp)  # the visible part, to re-aim on (GraspQuadric._reaim)
        if status in ("hidden", "lost") and half >= 95:
            break
    if status == "hidden":
        return _Contour(False, "the object is not entirely seen", None, seen[0], seen[1])
    return _Contour(False, {"grow": "contour lost (no box holds the object)", "lost": "contour lost"}[status])


def contour_from_prediction(rgb: np.ndarray, ellipsoid: Ellipsoid, K: np.ndarray, T_world_cam: np.ndarray,
                            hand: np.ndarray) -> _Contour:
    """The object's contour in a later view: GrabCut in the projected quadric's box, widened
    (and widened again while the region reaches the box's border), the component that overlaps
    the projected quadric most."""
    h, w = rgb.shape[:2]
    try:
        c, ab, ang = conic_to_ellipse(project_ellipsoid(ellipsoid, K, T_world_cam))
    except ValueError:
        return _Contour(False, "the estimated quadric does not project to an ellipse")
    vv, uu = np.mgrid[0:h, 0:w]
    ca, sa = math.cos(ang), math.sin(ang)
    du, dv = uu - c[0], vv - c[1]
    pred = ((du * ca + dv * sa) / ab[0]) ** 2 + ((-du * sa + dv * ca) / ab[1]) ** 2 <= 1.0
    if not pred.any():
        return _Contour(False, "contour lost (the estimate projects outside the image)")
    ext = np.array([math.hypot(ab[0] * ca, ab[1] * sa), math.hypot(ab[0] * sa, ab[1] * ca)])  # half box of the ellipse
    status = "lost"
    for grow in (1.35, 1.8, 2.5):
        half = grow * ext + 12.0
        box = np.array([c[0] - half[0], c[1] - half[1], c[0] + half[0], c[1] + half[1]])
        status, comp, b = _segment(rgb, box, pred, hand)
        if status == "ok":
            return _Contour(True, "", mask_edge_points(comp, 400), b, comp)
        if status != "grow":
            break
    return _Contour(False, {"grow": "contour lost (the region grows past every box)", "hidden": "the object is not entirely seen",
                            "lost": "contour lost"}[status])


# ---------------------------------------------------------------------------- grasp (Sec. III-B.5)
def rim_grasp(ellipsoid: Ellipsoid, table_height_m: float, jaw: JawGeometry | None = None, wall_m: float = 0.006,
              yaw_offset_rad: float = 0.0, end: int = 1) -> TopGrasp:
    """A top-down grasp of the rim of an open object wider than the jaw (module doc): the TCP at
    the end of the ellipsoid's narrowest horizontal axis (turned by ``yaw_offset_rad``; ``end``
    +1: the end on the -axis side, -1 the other), ``wall_m`` inside the outline (a container's
    wall), the jaw closing along that direction (radial), the pads just below the top.

    >>> g = rim_grasp(Ellipsoid([0.5, 0.0, 0.03], [0.08, 0.09, 0.03]), 0.0)
    >>> g.success, np.round(g.p_world, 3).tolist(), round(math.degrees(g.yaw_rad) % 180, 1)
    (True, [0.426, 0.0, 0.045], 0.0)
    """
    jaw = jaw if jaw is not None else JawGeometry()
    A, s, c = ellipsoid.R_world_quadric, ellipsoid.semi_axes, ellipsoid.centre
    M = A @ np.diag(s**2) @ A.T
    yaws = np.radians(np.arange(0.0, 180.0, 5.0))
    ext = np.array([math.sqrt(max(float(d @ M @ d), 0.0)) for d in (np.array([math.cos(y), math.sin(y), 0.0]) for y in yaws)])
    yaw = float(yaws[int(np.argmin(ext))]) + float(yaw_offset_rad)
    d = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    r = math.sqrt(max(float(d @ M @ d), 0.0))
    top = c[2] + math.sqrt(float(M[2, 2]))
    z = max(top - jaw.pad_height_m / 2.0 - 0.003, table_height_m + jaw.table_clearance_m + jaw.pad_height_m / 2.0)
    p = c - (1.0 if end >= 0 else -1.0) * (r - wall_m) * d
    p[2] = z
    return TopGrasp(True, "rim", p, yaw, tcp_rotation(yaw), 2.0 * wall_m, 0.0, 1, len(yaws))


# ---------------------------------------------------------------------------- free space (field choice)
def jaw_volume_points(p_tcp: np.ndarray, yaw_rad: float, z_top_m: float, jaw: JawGeometry | None = None,
                      step_m: float = 0.01) -> np.ndarray:
    """(N, 3) world points, m, of what the open jaw sweeps on its way down to a top-down grasp at
    ``p_tcp`` (3,) with the closing axis at ``yaw_rad``: both fingers from the pads' lowest edge
    up to ``z_top_m``, and the palm's slab (``palm_below_tcp_m`` above the TCP, 3 cm thick).

    >>> jaw_volume_points(np.array([0.5, 0.0, 0.8]), 0.0, 0.85).shape
    (90, 3)
    """
    jaw = jaw if jaw is not None else JawGeometry()
    R = tcp_rotation(yaw_rad)
    x, y = R[:, 0], R[:, 1]
    a_f = jaw.max_width_m / 2.0 + jaw.finger_thickness_m / 2.0
    z0 = float(p_tcp[2]) - jaw.pad_height_m / 2.0
    pts = [np.r_[(p_tcp + sg * a_f * y + b * x)[:2], z] for sg in (-1.0, 1.0) for b in (-jaw.pad_width_m / 2.0, 0.0,
           jaw.pad_width_m / 2.0) for z in np.arange(z0, max(z_top_m, z0 + step_m), step_m)]
    zp = float(p_tcp[2]) + jaw.palm_below_tcp_m
    pts += [np.r_[(p_tcp + a * y + b * x)[:2], z] for a in np.linspace(-jaw.palm_half_m[1], jaw.palm_half_m[1], 8)
            for b in (-jaw.palm_half_m[0], 0.0, jaw.palm_half_m[0]) for z in (zp, zp + 0.03)]
    return np.asarray(pts, float)


def occupied_fraction(points: np.ndarray, views: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]], K: np.ndarray,
                      table_rgb: Sequence[np.ndarray], hand: np.ndarray, tol: float = 40.0) -> float:
    """The fraction of ``points`` (N, 3) world m that no view shows free (space carving: a point
    above the table whose pixel shows the table, or the target itself, has nothing at it, for the
    ray from the camera reaches the table or the target through it). ``views``: (rgb (H, W, 3),
    T_world_cam (4, 4), target mask (H, W) bool); ``table_rgb``: each view's table colour (3,);
    a pixel is table within ``tol`` (RGB distance). A field choice to keep the jaw off the
    neighbours (the paper's scenes hold one object); points no view sees count as occupied.

    >>> K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    >>> T = np.eye(4); T[:3, :3] = np.diag([1.0, -1.0, -1.0]); T[2, 3] = 1.0   # looking down
    >>> rgb = np.full((480, 640, 3), 100, np.uint8); rgb[:, 400:] = 250       # a bright thing on the right
    >>> pts = np.array([[0.0, 0.0, 0.1], [0.3, 0.0, 0.1]])
    >>> occupied_fraction(pts, [(rgb, T, np.zeros((480, 640), bool))], K, [np.array([100.0, 100, 100])],
    ...                   np.zeros((480, 640), bool))
    0.5
    """
    free = np.zeros(len(points), bool)
    for (rgb, T, target), table in zip(views, table_rgb):
        h, w = target.shape
        pc = (points - T[:3, 3]) @ T[:3, :3]
        ok = pc[:, 2] > 0.05
        uv = (pc[:, :2] / np.where(ok, pc[:, 2], 1.0)[:, None]) * np.diag(K)[:2] + K[:2, 2]
        u, v = np.round(uv[:, 0]).astype(int), np.round(uv[:, 1]).astype(int)
        ok &= (u >= 0) & (u < w) & (v >= 0) & (v < h)
        u, v = np.where(ok, u, 0), np.where(ok, v, 0)
        col = rgb[v, u].astype(float)
        is_free = (np.linalg.norm(col - table, axis=1) < tol) | target[v, u]
        free |= ok & ~hand[v, u] & is_free
    return float(1.0 - free.mean()) if len(points) else 0.0


class DescendUntilBeam(Phase):
    """The straight descent to the grasp, guarded by the optical barrier (the paper's Fig. 7b
    barrier, used here as in its Sec. III-A blind motion): the TCP goes down along world z at
    ``speed_mps`` from where it is, and stops ``depth_m`` below the height where the barrier
    fired (``stop_at_beam``: a rim), or there or at ``z_plan_m``, whichever is lower (an axes
    grasp), and never below ``z_min_m``. The quadric's
    height is its weakest axis (all views from above), so the barrier, not the estimate, tells
    where a rim or a top really is. ``lift`` (the protocol's lift line) is re-aimed at the
    height reached. Never fails for a silent barrier: the jaw closes at ``z_plan_m``."""

    name = "descend"

    def __init__(self, speed_mps: float, z_plan_m: float, z_min_m: float, depth_m: float, lift: MoveLine, lift_m: float,
                 stop_at_beam: bool = False) -> None:
        self.speed, self.z_plan, self.z_min, self.depth = speed_mps, z_plan_m, z_min_m, depth_m
        self.stop_at_beam = stop_at_beam
        self.lift, self.lift_m = lift, lift_m
        self.z_beam: float | None = None

    def start(self, arm, t, q_ref, state) -> None:
        super().start(arm, t, q_ref, state)
        T = arm.T_world_tcp(q_ref)
        self.R, self.p = T[:3, :3].copy(), T[:3, 3].copy()
        self.vz = 0.0

    def step(self, arm, t, state):
        zero = np.zeros_like(self.q_ref)
        if self.z_beam is None and state.hand is not None and state.hand.beam_blocked:
            self.z_beam = float(arm.T_world_tcp(state.q)[2, 3])
        if self.z_beam is None:
            z_end = self.z_plan
        else:
            z_end = self.z_beam - self.depth if self.stop_at_beam else min(self.z_plan, self.z_beam - self.depth)
        z_end = max(self.z_min, z_end)
        if self.p[2] <= z_end + 1e-9:
            self.lift.p_to = self.p + np.array([0.0, 0.0, self.lift_m])
            return self.q_ref.copy(), zero, True
        p = self.p.copy()
        # a trapezoid: accelerate at 0.5 m/s^2, cruise, brake to stop at z_end (a constant speed
        # from rest, and an instant stop, trip the arm's acceleration and jerk limits)
        acc = 0.5
        self.vz = min(self.speed, self.vz + acc * arm.period_s, math.sqrt(2.0 * acc * max(0.0, p[2] - z_end)))
        p[2] = max(z_end, p[2] - max(self.vz, 1e-4) * arm.period_s)
        res = ik_tcp(arm, make_T(self.R, p), self.q_ref, _IK_STEP)
        if not res.success and res.position_error_m > 0.005:
            self.failure = f"the descent left the arm's reach (IK {res.reason})"
            return self.q_ref.copy(), zero, True
        qd = (res.q - self.q_ref) / arm.period_s
        self.q_ref, self.p = res.q, p
        return res.q.copy(), qd, False


def _fit_dict(fit: QuadricFit, frob: float | None = None) -> dict[str, Any]:
    return {"n_views": fit.n_views, "success": fit.success, "reason": fit.reason, "centre": fit.centre.tolist(),
            "semi_axes": fit.semi_axes.tolist(), "R": fit.R_world_quadric.tolist(), "rms_px": fit.rms_px,
            "fit_time_s": fit.time_s, "frobenius": frob}


class GraspQuadric:
    """Skill ``grasp-quadric`` (see module doc)."""

    name: ClassVar[str] = "grasp-quadric"
    task_kinds: ClassVar[tuple[str, ...] | None] = ("grasp",)  # the task kinds it runs on (skills.check_skill_fits)
    uses_truth: ClassVar[bool] = False
    uses_cameras: ClassVar[bool] = True

    def __init__(self, config: GraspQuadricConfig | None = None, **overrides: Any) -> None:
        self.config = apply_options(self.name, config or GraspQuadricConfig(), overrides)

    # ------------------------------------------------------------------ setup
    def reset(self, context: SkillContext) -> None:
        cfg = self.config
        if cfg.first_stage not in FIRST_STAGES:
            raise ValueError(f"grasp-quadric: first_stage: expected one of {sorted(FIRST_STAGES)}, got {cfg.first_stage!r}")
        if context.tool is None or context.tool.kind != "hand":
            raise ValueError("grasp-quadric: needs the Franka Hand (robot.tool = 'hand')")
        g = context.extras.get("grasp", {})
        self.cam_name = g.get("hand_camera", "hand")
        if self.cam_name not in context.cameras or context.cameras[self.cam_name].T_ee_cam is None:
            raise ValueError(f"grasp-quadric: needs the eye-in-hand camera {self.cam_name!r} with its T_ee_cam")
        info = context.cameras[self.cam_name]
        self.ctx = context
        self.K = info.camera.K
        self.img_h = int(info.camera.height)
        self.hand = hand_mask(self.img_h, int(info.camera.width))
        self.failed_positions: list[np.ndarray] = []
        self.arm = ArmModel(context.robot, context.T_world_base, context.tool.T_ee_tool, context.control_period_s)
        self.cam_arm = ArmModel(context.robot, context.T_world_base, info.T_ee_cam, context.control_period_s)
        self.protocol = protocol_of(context.extras)
        self.jaw = JawGeometry(max_width_m=self.protocol.max_width_m)
        self.table_z = float(g.get("table_height_m", context.T_world_base[2, 3]))  # the Panda stands on the table top
        self.stage = make_first_stage(cfg.first_stage)
        self.stage.reset(context)
        self.history = StateHistory(maxlen=400)
        self.phase = "first stage"
        self.first: FirstStageResult | None = None
        self.views: list[ConicView] = []
        self.view_log: list[dict[str, Any]] = []
        self.fits: list[dict[str, Any]] = []
        self.fit: QuadricFit | None = None
        self.motion: MotionSequence | None = None
        self.t_ready: float | None = None
        self.failure = ""
        self.plan: dict[str, Any] = {}
        self.t_first_end: float | None = None
        self.misses = 0
        self.reaims = 0
        self.seen: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # (rgb, T_world_cam, target mask) of used views
        self.table_rgb: list[np.ndarray] = []
        self.uv_click: np.ndarray | None = None
        self.descent: DescendUntilBeam | None = None

    def _hold(self, state: ArmState) -> JointCommand:
        return JointCommand(q=state.q, qd=np.zeros_like(state.q), gripper=1.0)

    def _give_up(self, reason: str) -> None:
        if not self.failure:
            self.failure = reason
            log.info("grasp-quadric gives up: %s", reason)
        self.phase = "failed"

    # ------------------------------------------------------------------ loop
    def step(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        self.history.append(state)
        if self.phase == "first stage":
            cmd = self.stage.step(state, frames)
            res = self.stage.result
            if res is not None:
                self.first, self.t_first_end = res, float(res.t_end_s)
                if not res.success or res.uv_hand is None:
                    self._give_up(res.reason if not res.success else "the first stage gave no pixel of the object")
                else:
                    self.phase, self.t_ready = "look", state.t_s + self.config.settle_s
                    self.uv_click = np.asarray(res.uv_hand, float)
            return cmd
        if self.phase in ("look", "move"):
            return self._explore(state, frames)
        if self.phase == "grasp" and self.motion is not None:
            cmd = self.motion.step(state.t_s, state)
            if self.motion.failure and not self.failure:
                self.failure = self.motion.failure
            return cmd
        return self._hold(state)

    def _explore(self, state: ArmState, frames: Sequence[Frame]) -> JointCommand:
        if self.phase == "move":
            cmd = self.motion.step(state.t_s, state)
            if self.motion.failure:
                self._give_up(f"view move: {self.motion.failure}")
            elif self.motion.done:
                self.phase, self.t_ready = "look", state.t_s + self.config.settle_s
            return cmd
        frame = next((f for f in reversed(frames) if f.camera_name == self.cam_name and f.rgb is not None
                      and f.t_capture_s >= self.t_ready), None)
        hold = self.motion.step(state.t_s, state) if self.motion is not None else self._hold(state)
        if frame is None:
            return hold
        self._take_view(frame, state)
        return hold

    # ------------------------------------------------------------------ one view
    def T_world_cam_at(self, t_s: float) -> np.ndarray:
        """Pose (4, 4) of the hand camera at ``t_s`` from FK of the interpolated joint positions."""
        return self.cam_arm.T_world_tcp(self.history.q_at(t_s))

    def _take_view(self, frame: Frame, state: ArmState) -> None:
        T = self.T_world_cam_at(frame.t_capture_s)
        t0 = time.perf_counter()
        if self.fit is None:
            ct = contour_from_click(frame.rgb, self.uv_click, self.hand)
        else:
            ct = contour_from_prediction(frame.rgb, self.fit.ellipsoid, self.K, T, self.hand)
        entry: dict[str, Any] = {"t_capture_s": frame.t_capture_s, "contour_ok": ct.ok, "reason": ct.reason,
                                 "contour_time_s": time.perf_counter() - t0, "T_world_cam": T.tolist()}
        self.view_log.append(entry)
        if ct.ok:
            cf = fit_conic(ct.uv)
            entry.update(box=list(ct.box), n_points=len(ct.uv), conic_ok=cf.success, conic_rms_px=cf.rms_px)
            if cf.success:
                self._add_view(ConicView(cf.C, self.K, T))
                entry["used"] = True
                self._remember(frame.rgb, T, ct.mask)
            else:
                ct = _Contour(False, f"no conic: {cf.reason}")
        if (not ct.ok and self.fit is None and ct.mask is not None and self.reaims < self.config.reaim_max
                and self._reaim(ct.mask, T, state)):
            return None
        if not ct.ok:
            if self.fit is None and self.reaims and ct.mask is not None:
                ct.reason += f" (after {self.reaims} re-aims)"
            self.failed_positions.append(T[:3, 3].copy())
            self.misses += 1
            if self.fit is None or self.misses >= 3:
                return self._give_up(ct.reason if self.fit is None else f"{ct.reason} in {self.misses} views")
        self._next(state, view_ok=ct.ok)

    def _remember(self, rgb: np.ndarray, T_world_cam: np.ndarray, target: np.ndarray) -> None:
        """Keep a used view for the free-space check of the grasp (:func:`occupied_fraction`),
        with its table colour: the median of the pixels off the target and the fingers (the
        table fills most of a view from above)."""
        mask = ndimage.binary_dilation(target, iterations=4)
        off = ~(mask | self.hand)
        self.seen.append((rgb, T_world_cam, mask))
        self.table_rgb.append(np.median(rgb[off].reshape(-1, 3), axis=0).astype(float))

    def _reaim(self, seen: np.ndarray, T_world_cam: np.ndarray, state: ArmState) -> bool:
        """Re-aim when the first view cuts the object (Sec. III-B.1: the paper's assumption (i),
        the object entirely seen; the paper does not say what to do otherwise): a rotation that
        puts the visible part's centroid (the click where the centroid is off the region, e.g. a
        ring) on the optical axis and a translation back along that ray, ``reaim_back_m`` per
        try. The camera stays on the ray, so that pixel's object point is at the image centre
        whatever its depth: the next view's click hint. False when no such pose is reachable."""
        vv, uu = np.nonzero(seen)
        uv = np.array([uu.mean(), vv.mean()])
        if not seen[round(float(uv[1])), round(float(uv[0]))]:
            uv = self.uv_click
        r = T_world_cam[:3, :3] @ np.linalg.solve(self.K, np.r_[uv, 1.0])
        r /= np.linalg.norm(r)
        self.reaims += 1
        back = self.config.reaim_back_m * self.reaims
        for b in (back, 0.5 * back, 0.0):
            eye = T_world_cam[:3, 3] - b * r
            q = self._camera_ik(look_at_pose(eye, eye + 0.3 * r), state.q)
            if q is not None:
                break
        else:
            return False
        self.view_log[-1]["reaim"] = {"uv_px": uv.tolist(), "back_m": b, "eye": eye.tolist()}
        self.uv_click = self.K[:2, 2].copy()
        self.motion = MotionSequence(self.cam_arm, [MoveJoints(q, scale=self.config.move_scale, name=f"re-aim {self.reaims}")])
        self.phase = "move"
        return True

    def _one_view_config(self, view: ConicView) -> QuadricFitConfig:
        """A sphere resting on the table seen as the view's conic (module doc): its radius is the
        size guess that fixes the depth of a single view."""
        c, ab, _ = conic_to_ellipse(view.C)
        rho = math.sqrt(0.5 * float(ab @ ab))
        f = 0.5 * (self.K[0, 0] + self.K[1, 1])
        o = view.T_world_cam[:3, 3]
        d = view.T_world_cam[:3, :3] @ np.linalg.solve(self.K, np.r_[c, 1.0])
        d /= np.linalg.norm(d)
        denom = rho / f - d[2]  # (o_z + dist d_z) - dist rho / f = table  ->  dist = (o_z - table) / (rho/f - d_z)
        dist = (o[2] - self.table_z) / denom if denom > 1e-6 else 0.4
        return QuadricFitConfig(size_guess_m=float(np.clip(rho * dist / f, 0.01, 0.2)))

    def _add_view(self, view: ConicView) -> None:
        self.views.append(view)
        cfg = self._one_view_config(self.views[0]) if len(self.views) == 1 else QuadricFitConfig()
        fit = fit_ellipsoid(self.views, cfg)
        if fit.success:
            prev, self.fit = self.fit, fit
            self.fits.append(_fit_dict(fit, covariance_criterion(fit, fit.covariance)))
            self._settled = prev is not None and self._close(prev, fit)
        else:
            self.views.pop()
            self.fits.append(_fit_dict(fit))
            self._settled = False

    def _close(self, a: QuadricFit, b: QuadricFit) -> bool:
        sa, sb = np.sort(a.semi_axes), np.sort(b.semi_axes)
        return bool(np.linalg.norm(a.centre - b.centre) < self.config.settle_centre_m
                    and np.all(np.abs(sb / sa - 1.0) < self.config.settle_rel))

    # ------------------------------------------------------------------ next view or grasp
    def _next(self, state: ArmState, view_ok: bool) -> None:
        n = len(self.views)
        cfg = self.config
        if self.fit is None:
            return self._give_up("contour lost")
        if n >= cfg.max_views or (n >= cfg.min_views and view_ok and self._settled) or len(self.view_log) >= cfg.max_views + 3 + self.reaims:
            return self._plan_grasp(state)
        T_now = self.T_world_cam_at(state.t_s)
        q = self._view_ik(T_now, state.q)
        if q is None:
            return self._plan_grasp(state) if n >= 2 else self._give_up("no reachable next view")
        self.motion = MotionSequence(self.cam_arm, [MoveJoints(q, scale=cfg.move_scale, name=f"view {n + 1}")])
        self.phase = "move"

    def _nbv_config(self) -> NextBestViewConfig:
        c = self.config
        return NextBestViewConfig(d_min_m=c.d_min_m, d_max_m=c.d_max_m, z_min_m=self.table_z + c.min_height_m)

    def _view_ik(self, T_now: np.ndarray, q_now: np.ndarray) -> np.ndarray | None:
        """Joints of the next best view (Sec. III-B.4), or of the best reachable view of a ring
        around the estimate when the optimum is out of reach; None when none is reachable."""
        fit, nbv_cfg = self.fit, self._nbv_config()
        t0 = time.perf_counter()
        nbv = next_best_view(fit, self.K, T_now, nbv_cfg)
        cands = [(nbv.frobenius, nbv.T_world_cam)] if nbv.success else []
        c = fit.centre
        for el, az, d in itertools.product((50.0, 70.0, 85.0), np.radians(np.arange(0.0, 360.0, 30.0)),
                                           (0.5 * (nbv_cfg.d_min_m + nbv_cfg.d_max_m), nbv_cfg.d_max_m)):
            e = math.radians(el)
            p = c + d * np.array([math.cos(e) * math.cos(az), math.cos(e) * math.sin(az), math.sin(e)])
            if p[2] >= nbv_cfg.z_min_m:
                Tc = look_at_pose(p, c)
                cands.append((covariance_criterion(fit, predicted_covariance(fit, self.K, Tc)), Tc))
        # a view whose contour failed (object cut by the image border or the fingers) is not tried again
        cands = [x for x in cands if all(np.linalg.norm(x[1][:3, 3] - f) > 0.06 for f in self.failed_positions)]
        cands.sort(key=lambda x: x[0])
        info: dict[str, Any] = {"nbv_time_s": nbv.time_s, "nbv_frobenius": nbv.frobenius, "frobenius_now": nbv.frobenius_now,
                                "nbv_position": nbv.position.tolist()}
        for rank, (f, Tc) in enumerate(cands[:12]):
            q = self._camera_ik(Tc, q_now)
            if q is not None:
                info.update(chosen_rank=rank, chosen_frobenius=f, chosen_position=Tc[:3, 3].tolist(),
                            search_time_s=time.perf_counter() - t0)
                self.view_log[-1]["next_view"] = info
                return q
        self.view_log[-1]["next_view"] = info
        return None

    def _camera_ik(self, T_world_cam: np.ndarray, q_now: np.ndarray) -> np.ndarray | None:
        """IK of a camera pose, any roll about the optical axis (the image's roll does not matter
        to the conic); the solution nearest ``q_now``."""
        best = None
        for roll in (0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi):
            T = T_world_cam @ make_T(rotz(roll), np.zeros(3))
            res = ik_tcp(self.cam_arm, T, q_now)
            if res.success and (best is None or np.linalg.norm(res.q - q_now) < np.linalg.norm(best - q_now)):
                best = res.q
        return best

    def _plan_grasp(self, state: ArmState) -> None:
        e = self.fit.ellipsoid
        # the ellipsoid fitted to a box's or a cylinder's silhouettes passes outside its faces: on
        # the YCB references the faces lie at about 0.8 of the semi-axes (mustard: 0.76, 0.82), so
        # the jaw is checked against the shrunk ellipsoid (a field choice; the paper grasps its
        # roughly convex objects at the quadric's frame without a width check)
        grasp = quadric_top_grasp(e.centre, e.R_world_quadric, self.config.face_fraction * e.semi_axes, self.table_z, self.jaw)
        kind = "axes"
        if not grasp.success:
            grasp, kind = rim_grasp(e, self.table_z, self.jaw), "rim"
        M = e.R_world_quadric @ np.diag(e.semi_axes**2) @ e.R_world_quadric.T
        top = float(e.centre[2] + math.sqrt(M[2, 2]))
        if kind == "axes":
            # the pads above the centre, by a third of the vertical extent (not past the top): the
            # fingertips then stay above the shorter neighbours and the palm's moment on a tall
            # object is smaller (a field choice; the paper grasps at the quadric's frame)
            z = min(float(e.centre[2]) + self.config.grasp_above_centre * math.sqrt(M[2, 2]), top - 0.025)
            grasp.p_world[2] = max(float(grasp.p_world[2]), z)
        self.plan = {"kind": kind, "p_tcp_world": grasp.p_world.tolist(), "yaw_rad": grasp.yaw_rad, "width_m": grasp.width_m,
                     "object_top_m": top, "n_views": len(self.views)}
        above_z = max(top + self.config.clearance_m, grasp.p_world[2] + 0.12)
        if kind == "rim":  # any point of the rim near the narrowest axis's ends (a mug's handle lies along the major)
            cands = [rim_grasp(e, self.table_z, self.jaw, yaw_offset_rad=math.radians(o), end=end)
                     for o in (0.0, -25.0, 25.0, -50.0, 50.0) for end in (1, -1)]
        else:
            cands = [grasp]
        best = None
        for g in cands:
            occ = occupied_fraction(jaw_volume_points(g.p_world, g.yaw_rad, above_z, self.jaw), self.seen, self.K,
                                    self.table_rgb, self.hand)
            for flip in (0.0, np.pi):
                R = g.R_world_tcp @ np.diag([math.cos(flip), math.cos(flip), 1.0])
                pre = ik_tcp(self.arm, make_T(R, np.r_[g.p_world[:2], above_z]), state.q)
                fin = ik_tcp(self.arm, make_T(R, g.p_world), pre.q) if pre.success else None
                if fin is not None and fin.success:
                    # the jaw off what the views do not show free first (weight: 1 = 100 %
                    # occupied ~ 10 rad of joint travel), then the shortest joint move
                    cost = 10.0 * occ + float(np.linalg.norm(pre.q - state.q))
                    if best is None or cost < best[0]:
                        best = (cost, pre.q, g.p_world.copy(), g.yaw_rad, occ)
        if best is None:
            return self._give_up("the grasp is out of the arm's reach")
        _, q_above, p, yaw, occ = best
        self.plan.update(p_tcp_world=p.tolist(), yaw_rad=yaw, occupied=occ, n_candidates=len(cands))
        self.motion = MotionSequence(self.arm, self._grasp_phases(q_above, p, kind))
        self.phase = "grasp"

    def _grasp_phases(self, q_above: np.ndarray, p: np.ndarray, kind: str) -> list[Phase]:
        """Approach over the grasp, the barrier-guarded descent (:class:`DescendUntilBeam`),
        close with the protocol's force, lift, hold, shake. An axes grasp stops at its planned
        height or ``beam_depth_m`` + 1 cm below where the barrier met the object's top,
        whichever is lower (an overestimated top would leave the pads above the object);
        a rim grasp goes down until the wall crosses the barrier, then ``beam_depth_m`` more (its
        planned height only bounds the search: it comes from the quadric's weak height axis)."""
        jaw, test = self.jaw, self.protocol
        z_min = self.table_z + jaw.table_clearance_m + jaw.pad_height_m / 2.0
        after = lift_hold_shake(p, test)
        rim = kind == "rim"
        # a rim with a silent barrier (seen on the bowl: the wall never crossed it, cause not
        # found) closes 3.5 cm below the estimated top (the top came out 2-3.5 cm high on the mug
        # and the bowl); going on down to the table closed on nothing under the bowl's curved wall
        z_plan = self.plan["object_top_m"] - 0.035 if rim else float(p[2])
        depth = self.config.beam_depth_m + (0.0 if rim else 0.01)
        self.descent = DescendUntilBeam(self.config.descent_speed_mps, z_plan, z_min, depth, after[0], test.lift_m + 0.05,
                                        stop_at_beam=rim)
        return [MoveJoints(q_above, scale=0.4, name="approach"), self.descent, Wait(0.2, name="settle"),
                CloseHand(test.grip_force_n), *after]

    # ------------------------------------------------------------------ report
    @property
    def finished(self) -> bool:
        """True once the skill has given up (the runner then ends the episode: it only holds)."""
        return bool(self.failure)

    def report(self) -> dict[str, Any]:
        out: dict[str, Any] = {"phase": self.phase, "n_views": len(self.views), "views": self.view_log, "fits": self.fits,
                               ReportKey.PLAN: self.plan}
        if self.t_first_end is not None:
            out[ReportKey.FIRST_STAGE_END_S] = self.t_first_end
        if self.first is not None:
            out["first_stage"] = self.first.as_dict()
        if self.fit is not None:
            out["quadric"] = {"centre": self.fit.centre.tolist(), "semi_axes": self.fit.semi_axes.tolist(),
                              "R": self.fit.R_world_quadric.tolist(), "n_views": self.fit.n_views}
        if self.descent is not None:
            out["z_beam_m"] = self.descent.z_beam
            out["z_grasp_m"] = float(self.descent.p[2]) if hasattr(self.descent, "p") else None
        if self.motion is not None:
            out["phases"] = [[n, round(t, 3)] for n, t in self.motion.log]
        if self.failure:
            out[ReportKey.FAILURE_REASON] = self.failure
        return out
