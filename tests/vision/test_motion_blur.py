"""Velocity from motion blur (papers/004, Ch. II, eqs. 11-23) on synthetic streaks of known
length and direction, rendered by sub-frame accumulation like the lab's cameras."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vismanip.camera.kinect import KINECT_EXPOSURE_S, kinect_thesis_camera
from vismanip.errors import ConfigError
from vismanip.vision.blur_synthetic import SyntheticBackground, SyntheticObject, SyntheticSensor, render_blurred_object
from vismanip.vision.depth_blobs import detect_depth_blob
from vismanip.vision.motion_blur import (
    BlurConfig,
    BlurFailure,
    blur_speed,
    blur_speed_small_angle,
    blur_velocity,
    estimate_blur,
    focal_along,
    lin_speed,
    ramp_edges,
    refine_with_second_depth,
    theta_from_depth,
)

CAM = kinect_thesis_camera()
T = KINECT_EXPOSURE_S
DISC, BACKDROP, SENSOR = SyntheticObject(), SyntheticBackground(), SyntheticSensor()  # the renderer's defaults


def _frame(speed, psi, z, uv=(330.0, 250.0), vz=0.0, obj=DISC, sensor=SENSOR, background=BACKDROP, rng=None):
    p = np.array([(uv[0] - CAM.cx) * z / CAM.fx, (uv[1] - CAM.cy) * z / CAM.fy, z])
    v = np.array([speed * math.cos(psi), speed * math.sin(psi), vz])
    fr = render_blurred_object(CAM, p, v, T, obj, background, sensor, rng=rng)
    det = detect_depth_blob(fr.depth_m, CAM, background_m=3.5, margin_m=0.3)
    assert det.success, det.reason
    return fr, det.blob


# ---------------------------------------------------------------------------- the formulas
def test_eq17_reduces_to_lin_and_matches_eq20():
    z, D, f, dj = 2.0, 20.0, 521.509, 12.0
    v_lin = lin_speed(z, D, T, f)  # eq. 22
    assert v_lin == pytest.approx(z * D / (T * f))
    assert blur_speed(z, D, T, f, 0.0, dj) == pytest.approx(v_lin)  # eq. 17 at theta = 0
    assert blur_speed_small_angle(z, D, T, f, 0.0) == pytest.approx(v_lin)  # eq. 21
    th = 0.3
    eq20 = z * D / (T * f * math.cos(th) * (1 - (dj + D) / f * math.tan(th)))
    assert blur_speed(z, D, T, f, th, dj) == pytest.approx(eq20)
    assert blur_speed(z, D, T, f, th, dj) > blur_speed_small_angle(z, D, T, f, th) > v_lin
    assert math.isnan(blur_speed(z, D, T, 10.0, 1.2, 30.0))  # bracket <= 0
    with pytest.raises(ValueError, match="expected z_m, T_s, f_px > 0"):
        blur_speed(2.0, 10.0, 0.0, f)


def test_theta_from_depth_is_eqs_14_15():
    assert theta_from_depth(2.00, 2.02, 0.04) == pytest.approx(math.asin(0.5))
    assert theta_from_depth(2.02, 2.00, 0.04) == pytest.approx(math.asin(0.5))  # |dz|
    assert math.isnan(theta_from_depth(2.0, 2.1, 0.04))
    with pytest.raises(ValueError, match="d_j_m must be > 0 m"):
        theta_from_depth(2.0, 2.0, 0.0)


def test_focal_along():
    assert focal_along(CAM, np.array([1.0, 0.0])) == pytest.approx(CAM.fx)
    assert focal_along(CAM, np.array([0.0, -1.0])) == pytest.approx(CAM.fy)
    assert CAM.fy < focal_along(CAM, np.array([1.0, 1.0]) / math.sqrt(2)) < CAM.fx


@pytest.mark.parametrize("method", ["integral", "fit"])
def test_ramp_edges_on_a_linear_ramp(method):
    s = np.arange(0.0, 60.0, 0.25)
    c = np.clip((30.0 - s) / 12.0, 0.0, 1.0) * 200.0  # object edge at 18, blur edge at 30
    dj, di = ramp_edges(s, c, 200.0, method=method)
    assert dj == pytest.approx(18.0, abs=0.05) and di == pytest.approx(30.0, abs=0.05)


def test_ramp_edges_on_an_even_staircase_is_exact():
    """K = 8 copies spaced 2 px: steps of 1/8, the blurred edge of 8 sub-frame renders."""
    s = np.arange(0.0, 60.0, 0.25)
    edges = 20.0 + 2.0 * np.arange(8)  # each copy's edge
    c = np.array([np.mean(si <= edges) for si in s])
    dj, di = ramp_edges(s, c, 1.0)
    assert di - dj == pytest.approx(16.0, abs=0.3)  # K delta
    assert 0.5 * (dj + di) == pytest.approx(27.0, abs=0.15)  # the ramp's centre
    with pytest.raises(ValueError, match="method must be 'integral' or 'fit'"):
        ramp_edges(s, c, 1.0, method="median")  # type: ignore[arg-type]


# ---------------------------------------------------------------------------- the estimator
SPEEDS = (2.0, 3.5, 5.0, 7.0)
DIRECTIONS_DEG = (0.0, 35.0, 80.0, 140.0, 215.0, 300.0)


def test_speed_and_direction_on_rendered_streaks():
    """Kinect intrinsics, T = 0.0167 s, 8 sub-frames (the lab's), pixel and depth noise,
    speeds 2-7 m/s parallel to the image at 1.5-2.5 m, six directions: every speed within
    5 %, the median within 1.5 %, every direction within 3 deg (as an axis)."""
    rng = np.random.default_rng(7)
    errs, angs = [], []
    for i, speed in enumerate(SPEEDS):
        for j, psi_deg in enumerate(DIRECTIONS_DEG):
            z = 1.5 + (i * len(DIRECTIONS_DEG) + j) % 5 * 0.25
            psi = math.radians(psi_deg)
            fr, blob = _frame(
                speed, psi, z, sensor=SyntheticSensor(8, rgb_noise_sigma=1.5, depth_noise_coeff=1.6e-3, depth_fraction=0.5625), rng=rng
            )
            bv = blur_velocity(fr.rgb, fr.depth_m, blob, CAM, T, BlurConfig(depth_exposure_fraction=0.5625), rng=rng)
            assert bv.success, bv.reason
            assert bv.v_cam[2] == 0.0 and not bv.vz_known
            errs.append(np.linalg.norm(bv.v_cam[:2]) / speed - 1.0)
            e = bv.estimate.direction_uv
            angs.append(math.degrees(math.acos(min(1.0, abs(e @ [math.cos(psi), math.sin(psi)])))))
            if bv.estimate.sign_known:  # when decided, the sign is right
                assert e @ [math.cos(psi), math.sin(psi)] > 0
    errs, angs = np.abs(errs), np.array(angs)
    assert errs.max() < 0.05
    assert np.median(errs) < 0.015
    assert angs.max() < 3.0


def test_speed_of_boxes_in_any_orientation():
    """An 8 x 6 cm box turned at random against its motion (the rectangle's axes do not give
    the direction): the moments do."""
    rng = np.random.default_rng(11)
    errs, angs = [], []
    for speed in (3.5, 5.0, 7.0):
        for psi_deg in (10.0, 100.0, 250.0):
            psi = math.radians(psi_deg)
            fr, blob = _frame(
                speed, psi, 2.0, obj=SyntheticObject("box", (0.08, 0.06), box_angle_rad=rng.uniform(0, math.pi)),
                sensor=SyntheticSensor(8, rgb_noise_sigma=1.5, depth_fraction=0.5625), rng=rng,
            )
            bv = blur_velocity(fr.rgb, fr.depth_m, blob, CAM, T, BlurConfig(depth_exposure_fraction=0.5625), rng=rng)
            errs.append(abs(np.linalg.norm(bv.v_cam[:2]) / speed - 1.0))
            angs.append(math.degrees(math.acos(min(1.0, abs(bv.estimate.direction_uv @ [math.cos(psi), math.sin(psi)])))))
    assert np.median(errs) < 0.02 and max(errs) < 0.07
    assert max(angs) < 3.0


def test_blur_length_is_recovered_in_both_regimes():
    # slow: the blur (about 10 px) is shorter than the disc (about 21 px): K = D (eq. 13)
    fr, blob = _frame(2.0, 0.3, 2.0, sensor=SyntheticSensor(32))
    est = estimate_blur(fr.rgb, blob)
    assert est.regime == "core" and est.K_px == est.D_px
    assert est.K_px == pytest.approx(np.linalg.norm(fr.blur_px), rel=0.02)
    assert len(est.d_i_px) == len(est.d_j_px) == 10
    assert est.D_px == pytest.approx(np.mean(est.d_i_px) - np.mean(est.d_j_px))
    assert np.all(np.abs(est.ray_angles_rad) <= math.radians(10.0))
    # fast: the blur (about 37 px) is longer than the disc: K = E - W
    fr, blob = _frame(7.0, 0.3, 2.0, sensor=SyntheticSensor(32))
    est = estimate_blur(fr.rgb, blob)
    assert est.regime == "no-core"
    assert est.D_px == pytest.approx(est.object_length_px, rel=0.1)  # eq. 13 sees the object's length
    assert est.K_px == pytest.approx(np.linalg.norm(fr.blur_px), rel=0.02)
    assert est.K_moments_px == pytest.approx(np.linalg.norm(fr.blur_px), rel=0.02)


def test_sign_from_the_longer_blur_side_when_depth_is_taken_at_the_start():
    """The thesis' rule (after Lin et al.): the centre is the start position, the longer blur
    side is the direction of motion. A box (the rectangle's axes follow the motion)."""
    rng = np.random.default_rng(3)
    for psi_deg in (20.0, 110.0, 200.0, 290.0):
        psi = math.radians(psi_deg)
        fr, blob = _frame(4.0, psi, 2.0, obj=SyntheticObject("box", (0.08, 0.05), psi), sensor=SyntheticSensor(depth_fraction=0.0))
        est = estimate_blur(fr.rgb, blob, BlurConfig(depth_exposure_fraction=0.0), rng=rng)
        assert est.sign_known and est.reason == "ok"
        assert est.direction_uv @ [math.cos(psi), math.sin(psi)] > 0.999
        assert np.nanmax(est.axis_blur_ratio[est.rect_axis]) > 0.05  # the 5 % test picks the motion axis
        assert np.nanmax(est.axis_blur_ratio[1 - est.rect_axis]) < 0.05


def test_sign_undetermined_at_mid_exposure_unless_hinted():
    psi = math.radians(200.0)
    fr, blob = _frame(4.0, psi, 2.0, sensor=SyntheticSensor(depth_fraction=0.5))
    est = estimate_blur(fr.rgb, blob, BlurConfig(depth_exposure_fraction=0.5))
    assert est.success and not est.sign_known
    assert est.reason == "ok (direction sign undetermined)"
    hint = np.array([-1.0, -0.1])
    est = estimate_blur(fr.rgb, blob, BlurConfig(depth_exposure_fraction=0.5), direction_hint_uv=hint)
    assert est.sign_known and est.direction_uv @ [math.cos(psi), math.sin(psi)] > 0.999
    with pytest.raises(ValueError, match=r"direction_hint_uv: expected a non-zero \(2,\)"):
        estimate_blur(fr.rgb, blob, BlurConfig(depth_exposure_fraction=0.5), direction_hint_uv=np.zeros(2))


def test_still_object_is_not_blurred():
    fr, blob = _frame(0.0, 0.0, 2.0, sensor=SyntheticSensor(1))
    bv = blur_velocity(fr.rgb, fr.depth_m, blob, CAM, T)
    assert bv.success and not bv.estimate.blurred
    assert bv.reason == "no blur above the 5 % threshold"
    np.testing.assert_array_equal(bv.v_cam, 0.0)
    assert np.nanmax(bv.estimate.axis_blur_ratio) < 0.05


def test_theta_from_a_slanted_object_uses_the_full_equation():
    fr, blob = _frame(3.0, 0.0, 2.0, sensor=SyntheticSensor(16))
    depth = fr.depth_m.copy()
    vv, uu = np.mgrid[0:480, 0:640]
    # the object's face slanted along u: 1.2 mm of depth per pixel
    depth[blob.mask] = (2.0 + 0.0012 * (uu - blob.center_uv[0]))[blob.mask]
    flat = blur_velocity(fr.rgb, fr.depth_m, blob, CAM, T)
    slanted = blur_velocity(fr.rgb, depth, blob, CAM, T)
    assert flat.theta_rad == 0.0  # depth noise-free and flat: inside the dead band
    assert slanted.theta_rad > 0.05
    est = slanted.estimate
    f_e = focal_along(CAM, est.direction_uv)
    assert slanted.speed_mps == pytest.approx(blur_speed(blob.z_m, est.K_px, T, f_e, slanted.theta_rad, est.d_j_mean_px))
    assert np.linalg.norm(slanted.v_cam[:2]) == pytest.approx(slanted.speed_mps * math.cos(slanted.theta_rad))
    assert slanted.speed_lin_mps == pytest.approx(flat.speed_mps)
    zero = blur_velocity(fr.rgb, depth, blob, CAM, T, BlurConfig(theta_mode="zero"))
    assert zero.theta_rad == 0.0 and zero.speed_mps == pytest.approx(zero.speed_lin_mps)


def test_second_depth_frame_gives_vz_and_removes_the_looming():
    """An object off the optical axis moving in depth also streaks across the image; with
    v_z from the second frame (eq. 23) the in-plane velocity is corrected."""
    z, vz = 2.0, -4.0
    v_true = np.array([3.0, 1.0, vz])
    psi = math.atan2(v_true[1], v_true[0])
    fr, blob = _frame(math.hypot(3.0, 1.0), psi, z, uv=(520.0, 380.0), vz=vz, sensor=SyntheticSensor(16, depth_fraction=0.5))
    bv = blur_velocity(fr.rgb, fr.depth_m, blob, CAM, T, direction_hint_uv=np.array([1.0, 0.0]))
    assert bv.success
    dt = 1.0 / 30.0
    z2 = blob.z_m + vz * dt
    ref = refine_with_second_depth(bv, z2, dt)
    assert ref.vz_known and ref.v_cam[2] == pytest.approx(vz)
    err_before = np.linalg.norm(bv.v_cam[:2] - v_true[:2])
    err_after = np.linalg.norm(ref.v_cam[:2] - v_true[:2])
    assert err_before > 0.5  # the looming term (X / Z) Z_dot is large here
    assert err_after < 0.1 * np.linalg.norm(v_true[:2])
    plain = refine_with_second_depth(bv, z2, dt, correct_perspective=False)
    np.testing.assert_allclose(plain.v_cam[:2], bv.v_cam[:2])
    with pytest.raises(ConfigError, match="dt_s: expected a value > 0"):
        refine_with_second_depth(bv, z2, 0.0)


def test_failure_kinds_name_what_failed():
    fr, blob = _frame(3.0, 0.0, 2.0, sensor=SyntheticSensor(16))
    ok = blur_velocity(fr.rgb, fr.depth_m, blob, CAM, T)
    assert ok.success and ok.failure is None and ok.estimate.failure is None
    flat = np.full_like(fr.rgb, 100)
    none = blur_velocity(flat, fr.depth_m, blob, CAM, T)
    assert not none.success and none.failure is BlurFailure.NO_CONTRAST is none.estimate.failure
    assert none.reason == "no contrast between the object and the background in the RGB image"
    # a depth step across the object far larger than its size: eq. 15 has no angle
    depth = fr.depth_m.copy()
    vv, uu = np.mgrid[0:480, 0:640]
    depth[blob.mask & (uu > blob.center_uv[0] + 2)] = 2.5
    steep = blur_velocity(fr.rgb, depth, blob, CAM, T)
    assert not steep.success and steep.failure is BlurFailure.NO_ANGLE
    assert "eq. 15" in steep.reason
    assert refine_with_second_depth(steep, 2.0, 1 / 30).failure is BlurFailure.NO_ANGLE


def test_bad_input():
    fr, blob = _frame(3.0, 0.0, 2.0, sensor=SyntheticSensor(4))
    with pytest.raises(ValueError, match=r"rgb: expected an image of shape \(480, 640\)"):
        estimate_blur(fr.rgb[:100], blob)
    with pytest.raises(ValueError, match=r"rgb: expected an \(H, W, 3\) colour"):
        estimate_blur(np.zeros((480, 640, 4)), blob)
    with pytest.raises(ConfigError, match="BlurConfig.n_directions: expected an integer >= 1"):
        BlurConfig(n_directions=0)
    with pytest.raises(ConfigError, match="BlurConfig.theta_mode: expected 'depth' or 'zero'"):
        BlurConfig(theta_mode="slant")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="exposure_s: expected a value > 0"):
        blur_velocity(fr.rgb, fr.depth_m, blob, CAM, 0.0)


def test_background_image_keeps_the_blur_right_across_a_structured_background():
    """A streak seen across the edge between a bright wall and a dark floor (the lab's view of a
    low throw): against the median colour of a ring around it the contrast is ill-defined; with
    the empty view as a per-pixel background (background subtraction) the speed is right."""
    speed, psi, z = 4.0, math.radians(30.0), 1.2
    obj, bgu = np.array([230.0, 120.0, 40.0]), np.array([40.0, 50.0, 60.0])
    fr, blob = _frame(
        speed, psi, z, obj=SyntheticObject(rgb=tuple(obj)), sensor=SyntheticSensor(8), background=SyntheticBackground(rgb=tuple(bgu))
    )
    # coverage of each pixel by the object, then the same coverage over a structured background
    a = np.clip(np.linalg.norm(fr.rgb.astype(float) - bgu, axis=2) / np.linalg.norm(obj - bgu), 0.0, 1.0)[..., None]
    v0 = int(round(blob.center_uv[1]))
    bg = np.zeros_like(fr.rgb, dtype=float)
    bg[:v0] = (150.0, 150.0, 155.0)  # wall
    bg[v0:] = (60.0, 60.0, 62.0)  # floor, the edge through the object's centre
    rgb = (a * obj + (1.0 - a) * bg).round().astype(np.uint8)
    bg_img = bg.round().astype(np.uint8)
    with_bg = blur_velocity(rgb, fr.depth_m, blob, CAM, T, BlurConfig(), background_rgb=bg_img)
    assert with_bg.success, with_bg.reason
    err_bg = abs(np.linalg.norm(with_bg.v_cam[:2]) / speed - 1.0)
    assert err_bg < 0.05
    ring = blur_velocity(rgb, fr.depth_m, blob, CAM, T, BlurConfig())
    err_ring = abs(np.linalg.norm(ring.v_cam[:2]) / speed - 1.0) if ring.success else math.inf
    assert err_ring > err_bg
    with pytest.raises(ValueError, match="background_rgb: expected an image of shape"):
        estimate_blur(rgb, blob, BlurConfig(), background_rgb=bg_img[:10])
