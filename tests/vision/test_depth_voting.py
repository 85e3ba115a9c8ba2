"""Tests of the depth vote along the click's ray (papers/001, Sec. II.B.2) on synthetic textured
planes with known geometry."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from vismanip.camera.pinhole import PinholeCamera
from vismanip.errors import ConfigError
from vismanip.spatial import inv_T, look_at_R, make_T, rotx
from vismanip.vision.depth_voting import DepthVoter, DepthVotingConfig, vote_depth
from vismanip.vision.synthetic import render_planar_texture, texture_to_plane

CAM1 = PinholeCamera.from_fovy(640, 480, 60.0)
CAM2 = PinholeCamera.from_fovy(640, 480, 50.0)
SIZE = (0.2, 0.2)  # m


def _texture(seed, n=256):
    rng = np.random.default_rng(seed)
    small = rng.uniform(0, 255, (32, 32)).astype(np.float32)
    tex = cv2.GaussianBlur(cv2.resize(small, (n, n), interpolation=cv2.INTER_CUBIC), (0, 0), 1.5)
    return cv2.normalize(tex, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)


def _scene(Z_obj, click_xy):
    """Object plane facing camera 1 at depth Z_obj on the click's ray; a distractor elsewhere."""
    T_c1_obj = make_T(rotx(np.pi), np.append(np.asarray(click_xy) * Z_obj, Z_obj))
    T_c1_dis = make_T(rotx(np.pi), [-0.35, 0.1, 1.0])
    return [(T_c1_dis, _texture(11)), (T_c1_obj, _texture(5))]


def _render(cam, T_c1_cam, planes):
    img = np.full((cam.height, cam.width), 90, np.uint8)
    for T_c1_p, tex in planes:
        A = texture_to_plane(tex.shape, SIZE)
        img = render_planar_texture(cam, inv_T(T_c1_cam) @ T_c1_p, tex, A, background=img, supersample=2)
    return img


def _scan_views(click_xy, planes, depths=(0.8, 1.1, 1.4, 1.7)):
    """Eye-in-hand views from 0.35 m beside camera 1, each looking at one depth of the click's ray."""
    out = []
    for i, zl in enumerate(depths):
        eye = np.array([0.35, -0.1 + 0.03 * i, 0.1])
        target = np.append(np.asarray(click_xy) * zl, zl)
        T_c1_c2 = make_T(look_at_R(eye, target, up=[0.0, -1.0, 0.0]), eye)
        out.append((_render(CAM2, T_c1_c2, planes), CAM2, inv_T(T_c1_c2)))
    return out


@pytest.mark.parametrize("Z_obj", [0.9, 1.3])
def test_depth_recovered_on_textured_planes(Z_obj):
    click_xy = np.array([0.05, -0.03])
    planes = _scene(Z_obj, click_xy)
    reference = _render(CAM1, np.eye(4), planes)
    click_uv = CAM1.xy_to_uv(click_xy[None])[0]
    est = vote_depth(reference, click_uv, CAM1, _scan_views(click_xy, planes))
    assert est.success, est.reason
    assert est.depth_m == pytest.approx(Z_obj, rel=0.005)
    assert est.n_votes >= 10 and est.score > 0.8
    assert est.n_views == 4 and est.n_matches >= est.n_kept >= est.n_votes
    np.testing.assert_allclose(est.point_c1, est.depth_m * np.append(click_xy, 1.0))
    assert est.posterior.sum() == pytest.approx(1.0)
    dz = est.bins_m[1] - est.bins_m[0]
    assert abs(est.bins_m[np.argmax(est.posterior)] - est.depth_m) <= dz  # mode, refined by the votes


def test_noisy_views_still_vote_the_depth():
    rng = np.random.default_rng(8)
    click_xy = np.array([-0.04, 0.02])
    planes = _scene(1.1, click_xy)
    reference = _render(CAM1, np.eye(4), planes)
    click_uv = CAM1.xy_to_uv(click_xy[None])[0]
    noisy = [(np.clip(img + rng.normal(0, 8, img.shape), 0, 255).astype(np.uint8), c, T)
             for img, c, T in _scan_views(click_xy, planes)]
    est = vote_depth(reference, click_uv, CAM1, noisy)
    assert est.success, est.reason
    assert est.depth_m == pytest.approx(1.1, rel=0.01)


def test_views_without_the_object_give_a_reason():
    click_xy = np.array([0.05, -0.03])
    planes = _scene(1.2, click_xy)
    reference = _render(CAM1, np.eye(4), planes)
    click_uv = CAM1.xy_to_uv(click_xy[None])[0]
    other = [(T, _texture(99 + k)) for k, (T, _) in enumerate(planes)]  # a different scene
    est = vote_depth(reference, click_uv, CAM1, _scan_views(click_xy, other, depths=(1.0, 1.4)))
    assert not est.success
    assert np.isnan(est.depth_m)
    assert "ratio test" in est.reason or "near the click's ray" in est.reason or "only" in est.reason


def test_plain_region_and_no_views():
    plain = np.full((480, 640), 120, np.uint8)
    voter = DepthVoter(plain, (320.0, 240.0), CAM1)
    assert voter.n_reference == 0
    voter.add_view(plain, CAM2, make_T(t=[-0.3, 0.0, 0.0]))
    est = voter.result()
    assert not est.success and "no SIFT keypoint within 40 px of the click" in est.reason
    textured = _render(CAM1, np.eye(4), _scene(1.0, [0.0, 0.0]))
    est = DepthVoter(textured, (320.0, 240.0), CAM1).result()
    assert not est.success and est.reason == "no eye-in-hand view was added"


def test_bad_inputs():
    with pytest.raises(ConfigError, match="DepthVotingConfig.ratio"):
        DepthVotingConfig(ratio=1.5)
    with pytest.raises(ConfigError, match="depth_range_m: expected min < max"):
        DepthVotingConfig(depth_range_m=(1.0, 1.0))
    with pytest.raises(ValueError, match="reference: expected a"):
        DepthVoter(np.zeros((10, 10), np.float32), (1.0, 1.0), CAM1)
    with pytest.raises(ValueError, match=r"click_uv: expected shape \(2,\)"):
        DepthVoter(np.zeros((10, 10), np.uint8), (1.0, 1.0, 1.0), CAM1)


def test_scan_by_eq5_then_vote():
    """Sec. II.B end to end on synthetic images: the eq. (5) scan moves the eye-in-hand camera along
    the click's epipolar line; the views it takes vote the object's depth."""
    from scipy.linalg import expm

    from vismanip.servo.redundant import ScanGains, epipolar_scan_twist
    from vismanip.spatial import skew

    click_xy, Z_obj = np.array([0.03, 0.04]), 1.25
    planes = _scene(Z_obj, click_xy)
    reference = _render(CAM1, np.eye(4), planes)
    eye = np.array([0.3, -0.15, 0.0])
    T_c1_c2 = make_T(look_at_R(eye, [0.1, 0.2, 0.6], up=[0.0, -1.0, 0.0]), eye)
    voter = DepthVoter(reference, CAM1.xy_to_uv(click_xy[None])[0], CAM1)
    gains, dt = ScanGains(lambda1=2.0, v_scan=0.15, mode="translate"), 0.05
    for k in range(100):
        cmd = epipolar_scan_twist(inv_T(T_c1_c2), click_xy, gains)
        if k >= 20 and k % 10 == 0:  # views once the line is centred
            voter.add_view(_render(CAM2, T_c1_c2, planes), CAM2, inv_T(T_c1_c2))
        X = np.zeros((4, 4))
        X[:3, :3], X[:3, 3] = skew(cmd.v_cam[3:]), cmd.v_cam[:3]
        T_c1_c2 = T_c1_c2 @ expm(X * dt)
    assert np.abs(cmd.e1).max() < 1e-4
    est = voter.result()
    assert est.success, est.reason
    assert est.depth_m == pytest.approx(Z_obj, rel=0.005)
    # the object point seen from the last pose: inside the eye-in-hand view
    p2 = inv_T(T_c1_c2)[:3, :3] @ est.point_c1 + inv_T(T_c1_c2)[:3, 3]
    assert CAM2.in_image(CAM2.project(p2))[0]
