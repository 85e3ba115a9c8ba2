"""Analyses of interception campaigns and the lab-rendered blur study (papers/004).

- :func:`throw_statistics`, :func:`intercept_breakdown`: the accepted throws' velocity spread
  against the thesis' Table 7, and a campaign's outcomes split by the throws' own properties.
- :func:`blur_study`: the cup placed in the lab at a known state (speed and direction in the
  image plane), one frame of the scenario's camera rendered exactly as in an episode
  (sub-frame accumulation, depth noise), the depth detector and the blur estimator run on it
  and compared with the truth.

The task kind itself (options, throws, scoring) is :mod:`vismanip.tasks.intercept`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..sim.camera import intrinsics_of
from ..sim.scene import camera_mount_T
from ..tasks.intercept import (
    TABLE7_SUCCESS,
    TABLE7_VELOCITIES_MPS,
    CupThrow,
    detection_camera,
    options_of,
    random_quaternions,
    table7_std,
)

__all__ = ["throw_statistics", "intercept_breakdown", "BlurStudyRow", "blur_study"]

log = logging.getLogger(__name__)


def _spread(V: np.ndarray) -> dict[str, Any]:
    """RMS about zero and largest magnitude of each component of the velocities V (N, 3), m/s,
    beside Table 7's."""
    return {
        "rms_mps": np.sqrt(np.mean(V**2, axis=0)).tolist(),
        "abs_max_mps": np.max(np.abs(V), axis=0).tolist(),
        "table7_rms_mps": list(table7_std()),
        "table7_abs_max_mps": np.max(np.abs(TABLE7_VELOCITIES_MPS), axis=0).tolist(),
        "table7_successful_rms_mps": np.sqrt(np.mean(TABLE7_VELOCITIES_MPS[TABLE7_SUCCESS] ** 2, axis=0)).tolist(),
    }


def throw_statistics(throws: list[CupThrow]) -> dict[str, Any]:
    """Spread of the velocity at entry of accepted throws against Table 7's (m/s)."""
    V = np.array([t.velocity_at_entry_mps for t in throws])
    speed = np.linalg.norm(V, axis=1)
    return {
        "n": len(throws),
        **_spread(V),
        "speed_median_mps": float(np.median(speed)),
        "speed_range_mps": [float(np.min(speed)), float(np.max(speed))],
    }


def intercept_breakdown(per_trial: list[dict[str, Any]]) -> dict[str, Any]:
    """Outcomes of an interception campaign split by the throws' own properties: the thesis'
    condition (``feasible``: inside the volume one reaction interval after the first frame;
    ``reachable``: and where the arm can be by then), the accepted velocity spread, and, for
    throws with Table 7's velocities, the outcome per row beside the thesis' own.

    Parameters
    ----------
    per_trial : the ``per_trial`` entries of :meth:`CampaignResult.as_dict` (``task`` holds the
        throw, ``success`` the outcome).
    """
    def rate(sel: list[dict[str, Any]]) -> dict[str, Any]:
        k = sum(bool(t["success"]) for t in sel)
        return {"trials": len(sel), "successes": k, "success_rate": k / len(sel) if sel else None}

    out: dict[str, Any] = {"all": rate(per_trial)}
    for key in ("feasible", "reachable", "clear_of_resting_arm"):
        known = [t for t in per_trial if t["task"].get(key) is not None]
        if known:
            out[key] = rate([t for t in known if t["task"][key]])
            out[f"not_{key}"] = rate([t for t in known if not t["task"][key]])
    V = np.array([t["task"]["velocity_at_entry_mps"] for t in per_trial if "velocity_at_entry_mps" in t["task"]], dtype=float)
    if V.size:
        out["velocity_spread"] = _spread(V)
    rows = [t for t in per_trial if t["task"].get("table7_row", -1) >= 0]
    if rows:
        per_row = []
        for r in range(len(TABLE7_VELOCITIES_MPS)):
            sel = [t for t in rows if t["task"]["table7_row"] == r]
            per_row.append({"row": r + 1, "velocity_mps": TABLE7_VELOCITIES_MPS[r].tolist(), "thesis_success": bool(TABLE7_SUCCESS[r]), **rate(sel)})
        out["table7_rows"] = per_row
        ok = [p for p in per_row if p["trials"]]
        out["table7_row_mean_success_rate"] = float(np.mean([p["success_rate"] for p in ok])) if ok else None
        out["thesis_success_rate"] = float(TABLE7_SUCCESS.mean())
    return out


# ---------------------------------------------------------------------------- blur study
@dataclass(frozen=True)
class BlurStudyRow:
    """One lab-rendered frame of :func:`blur_study`.

    speed_mps, direction_deg : the truth in the image plane (direction from the image's u axis
        towards v), m/s and degrees; depth_m : the cup's depth.
    speed_error : estimated in-plane speed / true in-plane speed - 1 (eq. 17; NaN on failure).
    speed_error_lin : the same with eq. 22 (theta = 0).
    direction_error_deg : angle between the estimated and the true motion axis.
    theta_deg : eqs. 14-15's angle used.
    regime, reason : the estimator's regime, or its failure reason.
    """

    speed_mps: float
    direction_deg: float
    depth_m: float
    speed_error: float
    speed_error_lin: float
    direction_error_deg: float
    theta_deg: float
    regime: str
    reason: str
    uv_px: tuple[float, float] = (float("nan"), float("nan"))
    quat_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True, eq=False)
class _BlurBench:
    """What every frame of :func:`blur_study` shares: the lab world and its detection camera
    (config, intrinsics, camera -> world transform), gravity (m/s^2), the first frame's
    mid-exposure time t_c (s), the empty scene's depth (the background, m), the blur
    estimator's settings and the depth from the near surface to the silhouette (m)."""

    world: Any
    cam_cfg: Any
    cam: Any
    T_world_cam: np.ndarray
    g: np.ndarray
    t_c: float
    background_m: np.ndarray
    blur_config: Any
    depth_to_center_m: float


@dataclass(frozen=True, eq=False)
class _CupPlacement:
    """A frame's truth: the cup's depth (m) and image position (px), the in-plane direction of
    motion psi (rad), its state at t = 0 (world frame, m and m/s), orientation and spin."""

    z: float
    u: float
    v: float
    psi: float
    p0: np.ndarray
    v0: np.ndarray
    quat: np.ndarray
    omega: np.ndarray


def _render_frame(world, cam_cfg, rng: np.random.Generator, p0, v0, quat, omega):
    """The first frame of the camera with the cup launched at (p0, v0, quat, omega) at t = 0
    (its noise seeded from ``rng``)."""
    from ..sim.thrown_cup import render_cup_frame

    return render_cup_frame(world, cam_cfg.name, p0, v0, quat, omega, np.random.default_rng(int(rng.integers(2**31))))


def _place_cup(bench: _BlurBench, rng: np.random.Generator, speed: float, ddeg: float, depth_range_m, spin_max_radps: float) -> _CupPlacement:
    """A random depth and image position (in the part of the image the arm does not cover),
    and the state at t = 0 with which the (drag-free) cup moves at ``speed`` (m/s) in the
    direction ``ddeg`` (degrees from the image's u axis towards v) parallel to the image plane
    at the first frame's mid-exposure; a random spin (up to ``spin_max_radps``) and
    orientation."""
    cam, T_world_cam, g, t_c = bench.cam, bench.T_world_cam, bench.g, bench.t_c
    R_wc = T_world_cam[:3, :3]
    z = rng.uniform(*depth_range_m)
    u = rng.uniform(0.50 * cam.width, 0.88 * cam.width)
    v = rng.uniform(0.15 * cam.height, 0.55 * cam.height)
    p_cam = np.array([(u - cam.cx) * z / cam.fx, (v - cam.cy) * z / cam.fy, z])
    psi = math.radians(ddeg)
    v_cam = speed * np.array([math.cos(psi), math.sin(psi), 0.0])
    p_mid = T_world_cam[:3, :3] @ p_cam + T_world_cam[:3, 3]
    v_mid = R_wc @ v_cam
    # state at t = 0 so that the (drag-free) cup is at (p_mid, v_mid) at mid-exposure
    p0 = p_mid - v_mid * t_c + 0.5 * g * t_c * t_c
    v0 = v_mid - g * t_c
    ax = rng.normal(size=3)
    omega = ax / np.linalg.norm(ax) * rng.uniform(0.0, spin_max_radps)
    quat = random_quaternions(rng, 1)[0]
    return _CupPlacement(z=z, u=u, v=v, psi=psi, p0=p0, v0=v0, quat=quat, omega=omega)


def _measure_blur(bench: _BlurBench, rng: np.random.Generator, f, speed: float, ddeg: float, cup: _CupPlacement) -> BlurStudyRow:
    """The depth detector and the blur estimator on the frame ``f`` of the placement ``cup``,
    compared with its truth."""
    from ..vision.depth_blobs import detect_depth_blob
    from ..vision.motion_blur import blur_velocity

    cam, cam_cfg = bench.cam, bench.cam_cfg
    nan = float("nan")
    truth = {
        "speed_mps": speed,
        "direction_deg": ddeg,
        "depth_m": cup.z,
        "uv_px": (float(cup.u), float(cup.v)),
        "quat_wxyz": tuple(float(x) for x in cup.quat),
    }
    failed = {"speed_error": nan, "speed_error_lin": nan, "direction_error_deg": nan, "theta_deg": nan}
    det = detect_depth_blob(
        f.depth_m, cam, background_m=bench.background_m, margin_m=0.1, min_depth_m=cam_cfg.depth_range_m[0], max_depth_m=cam_cfg.depth_range_m[1]
    )
    if not det.success:
        return BlurStudyRow(**truth, **failed, regime="", reason=det.reason)
    blob = det.blob
    if bench.depth_to_center_m:
        # the camera reads the near surface; the silhouette (whose image motion the blur
        # measures) lies about one radius deeper (as in skills.intercept)
        z_c = blob.z_m + bench.depth_to_center_m
        blob = replace(blob, z_m=z_c, p_cam=blob.p_cam * (z_c / blob.z_m))
    bv = blur_velocity(f.rgb, f.depth_m, blob, cam, cam_cfg.exposure_s, bench.blur_config, rng=rng)
    if not bv.success:
        return BlurStudyRow(**truth, **failed, regime=bv.estimate.regime, reason=bv.reason)
    e = bv.estimate.direction_uv
    c = abs(float(e @ [math.cos(cup.psi), math.sin(cup.psi)]))
    return BlurStudyRow(
        **truth,
        speed_error=float(np.linalg.norm(bv.v_cam[:2]) / speed - 1.0),
        speed_error_lin=float(bv.speed_lin_mps / speed - 1.0),
        direction_error_deg=math.degrees(math.acos(min(1.0, c))),
        theta_deg=math.degrees(bv.theta_rad),
        regime=bv.estimate.regime,
        reason=bv.reason,
    )


def blur_study(
    scenario,
    speeds_mps=(2.0, 3.0, 4.0, 5.0, 6.0, 7.0),
    directions_deg=tuple(range(0, 360, 30)),
    depth_range_m=(0.95, 1.6),
    seed: int = 0,
    spin_max_radps: float = 0.0,
    theta_mode: str = "edges",
    world=None,
    depth_to_center_m: float | None = None,
) -> list[BlurStudyRow]:
    """Render the cup in the lab at known velocities and measure the blur estimator's error.

    For each (speed, direction) the cup is placed (random orientation, at a random depth and
    image position in the part of the image the arm does not cover) so that at the first
    frame's mid-exposure it moves with that velocity parallel to the image plane; the frame is
    rendered by the lab's camera (sub-frame accumulation, noise), the background depth is an
    empty-scene frame, and :func:`~vismanip.vision.depth_blobs.detect_depth_blob` and
    :func:`~vismanip.vision.motion_blur.blur_velocity` run on it.
    """
    from ..skills.intercept import lab_blur_config
    from .campaign import build_world

    cam_cfg = detection_camera(scenario)
    own = world is None
    world = world or build_world(scenario)
    rng = np.random.default_rng(seed)
    # empty scene: the background depth
    bg = _render_frame(world, cam_cfg, rng, np.array([3.0, -3.0, 0.5]), np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(3)).depth_m
    if depth_to_center_m is None:
        depth_to_center_m = options_of(scenario).cup.mean_radius_m
    bench = _BlurBench(
        world=world,
        cam_cfg=cam_cfg,
        cam=intrinsics_of(cam_cfg),
        T_world_cam=camera_mount_T(cam_cfg),
        g=np.asarray(scenario.physics.gravity, dtype=float),
        t_c=cam_cfg.start_s + cam_cfg.exposure_s / 2.0,
        background_m=bg,
        blur_config=lab_blur_config(cam_cfg, theta_mode=theta_mode),
        depth_to_center_m=depth_to_center_m,
    )
    rows: list[BlurStudyRow] = []
    for speed in speeds_mps:
        for ddeg in directions_deg:
            cup = _place_cup(bench, rng, speed, ddeg, depth_range_m, spin_max_radps)
            f = _render_frame(world, cam_cfg, rng, cup.p0, cup.v0, cup.quat, cup.omega)
            rows.append(_measure_blur(bench, rng, f, speed, ddeg, cup))
    if own:
        world.close()
    return rows
