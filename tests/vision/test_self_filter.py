"""Robot self-filtering: capsule distances, the mask on synthetic depth images (frames, and an
object next to the arm: it keeps its pixels unless it is within the padding), and on the lab's
rendered depth of the CRS arm after it has moved (the arm's pixels are removed)."""

import numpy as np
import pytest

from vismanip.camera.pinhole import PinholeCamera
from vismanip.robot.kinematics import fk, link_capsules, link_frames
from vismanip.robot.models.crs_catalyst5 import crs_catalyst5
from vismanip.vision.self_filter import distance_to_capsules, self_filter_mask


def test_distance_to_capsules_segment_and_sphere():
    caps = [(np.zeros(3), np.array([1.0, 0.0, 0.0]), 0.1), (np.array([0.0, 2.0, 0.0]),) * 2 + (0.2,)]
    P = np.array([[0.5, 0.3, 0.0], [-0.4, 0.0, 0.0], [1.0, 0.0, 0.05], [0.0, 2.5, 0.0], [0.5, 0.0, 0.0]])
    d = distance_to_capsules(P, caps)
    np.testing.assert_allclose(d, [0.2, 0.3, -0.05, 0.3, -0.1], atol=1e-12)
    assert np.all(np.isinf(distance_to_capsules(P, [])))


def test_self_filter_mask_on_a_synthetic_depth_image():
    cam = PinholeCamera(fx=500.0, fy=500.0, cx=80.0, cy=60.0, width=160, height=120)
    depth = np.full((120, 160), 2.0)
    depth[50:70, 70:90] = 1.0  # a patch 1 m in front of the camera, on the axis: the "arm"
    depth[10:20, 10:20] = 1.0  # another patch far off the arm: the "object"
    depth[0, 0] = np.nan
    caps = [(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]), 0.05)]  # a sphere at the first patch
    m = self_filter_mask(depth, cam, np.eye(4), caps, padding_m=0.01)
    assert m[50:70, 70:90].all()  # the patch spans +-0.02 m around the sphere's centre
    assert not m[10:20, 10:20].any() and not m[0, 0]
    assert m.sum() == 400
    # candidates restrict the test; a pose moves the capsules with the camera frame
    assert not self_filter_mask(depth, cam, np.eye(4), caps, 0.01, candidates=np.zeros_like(m)).any()
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, -1.0]  # the camera 1 m behind the world origin: the sphere now at 2 m depth
    assert not self_filter_mask(depth, cam, T, caps, 0.01)[50:70, 70:90].any()
    # a camera at (-1, 0.2, 0.5) looking along world +x (T_world_cam maps camera points into the
    # world): the sphere at world (0, 0.2, 0.5) is 1 m ahead on its axis, where the patch is
    T = np.eye(4)
    T[:3, :3] = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]
    T[:3, 3] = [-1.0, 0.2, 0.5]
    caps_w = [(np.array([0.0, 0.2, 0.5]),) * 2 + (0.05,)]
    assert self_filter_mask(depth, cam, T, caps_w, 0.01)[50:70, 70:90].all()
    assert not self_filter_mask(depth, cam, np.linalg.inv(T), caps_w, 0.01).any()  # the inverse is wrong
    with pytest.raises(ValueError, match="padding_m must be >= 0"):
        self_filter_mask(depth, cam, np.eye(4), caps, -0.1)
    with pytest.raises(ValueError, match="candidates .* differ in shape"):
        self_filter_mask(depth, cam, np.eye(4), caps, 0.0, candidates=np.ones((2, 2), bool))


def _spheres_depth(cam, spheres, background_m=3.0):
    """Depth image (along the optical axis) of spheres ``(centre, radius)`` in the camera frame."""
    u, v = np.meshgrid(np.arange(cam.width) + 0.0, np.arange(cam.height) + 0.0)
    d = np.stack([(u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, np.ones_like(u)], axis=-1)  # rays with z = 1
    depth = np.full(u.shape, background_m)
    for c, r in spheres:
        c = np.asarray(c, float)
        a = np.sum(d * d, -1)
        b = -2.0 * d @ c
        disc = b * b - 4.0 * a * (c @ c - r * r)
        hit = disc >= 0
        t = (-b - np.sqrt(np.where(hit, disc, 0.0))) / (2.0 * a)  # the near surface, z = t
        depth = np.where(hit & (t < depth), t, depth)
    return depth


def test_an_object_near_the_arm_loses_only_what_lies_within_the_padding():
    """A cup 3 cm from the arm's surface keeps all its pixels with 2 cm of padding and loses its
    side facing the arm with 4 cm (what the interception skills then treat as a cut blob)."""
    cam = PinholeCamera(fx=500.0, fy=500.0, cx=80.0, cy=60.0, width=160, height=120)
    arm_c, arm_r = np.array([-0.06, 0.0, 1.0]), 0.05
    cup_c, cup_r = np.array([0.06, 0.0, 1.0]), 0.04  # surfaces 0.12 - 0.09 = 0.03 m apart
    depth = _spheres_depth(cam, [(arm_c, arm_r), (cup_c, cup_r)])
    front = depth < 2.0
    pts_x = (np.arange(cam.width) - cam.cx) / cam.fx * depth  # x of each pixel's point
    cup_px = front & (pts_x > 0.0)
    arm_px = front & (pts_x <= 0.0)
    caps = [(arm_c, arm_c, arm_r)]
    m2 = self_filter_mask(depth, cam, np.eye(4), caps, 0.02, candidates=front)
    assert m2[arm_px].mean() > 0.95 and not m2[cup_px].any()
    m4 = self_filter_mask(depth, cam, np.eye(4), caps, 0.04, candidates=front)
    lost = m4 & cup_px
    assert lost.any() and lost.sum() < 0.3 * cup_px.sum()
    assert pts_x[lost].max() < cup_c[0]  # only the side facing the arm


def test_link_capsules_follow_the_kinematic_chain():
    spec = crs_catalyst5()
    q = spec.q_home + np.array([0.3, -0.2, 0.4, 0.1, 0.0])
    caps = link_capsules(spec, q)
    frames = link_frames(spec, q)
    assert len(caps) == spec.n
    for i, (a, b, r) in enumerate(caps):
        np.testing.assert_allclose(a, frames[i][:3, 3], atol=1e-12)
        assert r == spec.joints[i].link_radius
        if i + 1 < spec.n:
            np.testing.assert_allclose(b, frames[i + 1][:3, 3], atol=1e-12)
    np.testing.assert_allclose(caps[-1][1], fk(spec, q)[:3, 3], atol=1e-12)
    T = np.eye(4)
    T[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    T[:3, 3] = [0.1, 0.2, 0.3]
    for (a, b, r), (aw, bw, rw) in zip(caps, link_capsules(spec, q, T)):  # in the world frame
        np.testing.assert_allclose(aw, T[:3, :3] @ a + T[:3, 3], atol=1e-12)
        np.testing.assert_allclose(bw, T[:3, :3] @ b + T[:3, 3], atol=1e-12)
        assert rw == r


@pytest.mark.sim
def test_self_filter_removes_the_moved_arm_from_the_lab_depth():
    from vismanip.bench.campaign import build_world
    from vismanip.bench.scenario import load_scenario
    from vismanip.sim.scene import PADDLE_RADIUS_M

    sc = load_scenario("kinect-intercept")
    world = build_world(sc)
    try:
        cam = next(iter(world.cameras.values()))
        info, cfg = cam.info(), cam.cfg
        q0 = world.robot.q_home if sc.robot.q_start is None else np.asarray(sc.robot.q_start, float)

        def depth_at(q):
            world.reset(q0=q)
            return world.renderer.render(world.data, cfg.name, cfg.width, cfg.height, depth=True)[1].astype(float)

        bg = depth_at(q0)
        q = q0 + np.array([0.35, 0.25, -0.35, 0.3, 0.0])
        depth = depth_at(q)
        np.testing.assert_allclose(world.arm_state().q, q, atol=1e-9)  # inside the joint ranges
        front = depth < bg - 0.1
        assert front.sum() > 3000  # the arm has moved in front of where it rested
        T = world.scene.T_world_base
        caps = link_capsules(world.robot, q, T)
        p_tool = (T @ fk(world.robot, q) @ world.scene.T_ee_tool)[:3, 3]
        caps.append((p_tool, p_tool, PADDLE_RADIUS_M))
        mask = self_filter_mask(depth, info.camera, info.T_world_cam, caps, 0.02, candidates=front)
        assert mask[front].mean() > 0.98, mask[front].mean()
        # without the padding the model is what the lab draws: still most of the arm's pixels
        tight = self_filter_mask(depth, info.camera, info.T_world_cam, caps, 0.0, candidates=front)
        assert 0.8 < tight[front].mean() <= mask[front].mean()
    finally:
        world.close()


@pytest.mark.parametrize("arm_depth_m, usable", [(1.0, False), (1.4, True)])
def test_a_blob_cut_by_the_self_filter_waits_for_the_next_frame(arm_depth_m, usable):
    """The interception skills' rule (``_usable``): removed arm pixels next to a blob at the
    blob's own depth may be its side, cut away, so the blob is not used; the arm seen behind
    the cup (0.4 m farther) is no cut."""
    from vismanip.skills.intercept import BlurInterceptor
    from vismanip.vision.depth_blobs import detect_depth_blob

    cam = PinholeCamera(fx=521.5, fy=520.3, cx=320.0, cy=240.0, width=640, height=480)
    cup_c, cup_r = np.array([0.03, 0.0, 1.0]), 0.04
    arm_c = np.array([0.03 * arm_depth_m - 0.09, 0.0, arm_depth_m])  # beside the cup in the image, touching it
    arm_r = 0.05
    raw = _spheres_depth(cam, [(cup_c, cup_r), (arm_c, arm_r)])
    bg = np.full_like(raw, 3.0)
    sk = BlurInterceptor()
    sk.min_depth, sk.max_depth, sk.state.bg = 0.4, 3.5, bg
    front = raw < bg - sk.config.background_margin_m
    arm = self_filter_mask(raw, cam, np.eye(4), [(arm_c, arm_c, arm_r)], 0.04, candidates=front)
    assert (arm & front).any()
    seen = np.where(arm, np.nan, raw)
    det = detect_depth_blob(seen, cam, background_m=bg, margin_m=0.1, min_depth_m=0.4, max_depth_m=3.5, area_range_mm2=(1600.0, 6400.0))
    assert det.success, det.reason
    cup = min(det.candidates, key=lambda b: abs(b.depth_m - 0.97))
    from scipy import ndimage

    assert (ndimage.binary_dilation(cup.mask, iterations=2) & arm).any()  # the removed pixels border the blob
    assert sk._usable(cup, seen, arm, raw) is usable
