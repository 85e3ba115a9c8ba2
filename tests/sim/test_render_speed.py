"""Frustum culling in the renderer (sim/render.py, issue 17): geoms outside the view are left
out, and the images (RGB and depth) are the same bit for bit."""

import mujoco
import numpy as np
import pytest

from vismanip.bench.campaign import build_world
from vismanip.bench.scenario import load_scenario

pytestmark = pytest.mark.sim


@pytest.mark.parametrize("name", ["standard", "stereo-standard"])
def test_culling_leaves_every_image_unchanged(name):
    sc = load_scenario(name)
    world = build_world(sc)
    try:
        q0 = np.asarray(sc.robot.q_start) if sc.robot.q_start is not None else world.data.qpos[:7].copy()
        world.reset(q0)
        r, m, d = world.renderer, world.model, world.data
        rng = np.random.default_rng(0)
        cams = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(m.ncam)]
        culled_some = False
        for _ in range(6):
            d.qpos[:7] = q0 + rng.normal(0.0, 0.3, 7)
            mujoco.mj_forward(m, d)
            for cam in cams:
                size = (min(320, r.width), min(240, r.height))
                images, ngeom = {}, {}
                for cull in (True, False):
                    r.cull = cull
                    images[cull] = r.render(d, cam, *size, depth=True)
                    ngeom[cull] = r._scene.ngeom
                culled_some |= ngeom[True] < ngeom[False]
                assert np.array_equal(images[True][0], images[False][0]), cam
                assert np.array_equal(images[True][1], images[False][1]), cam
        assert culled_some  # the test saw culling at work
        # the model's groups are restored after each render
        assert np.array_equal(m.geom_group, build_world(sc).model.geom_group)
    finally:
        world.close()


def test_the_hand_camera_skips_the_arm_behind_it():
    sc = load_scenario("standard")
    world = build_world(sc)
    try:
        world.reset(np.asarray(sc.robot.q_start))
        r = world.renderer
        r.cull = True
        r.render(world.data, "hand", 640, 480)
        kept = r._scene.ngeom
        r.cull = False
        r.render(world.data, "hand", 640, 480)
        assert kept < r._scene.ngeom / 2
    finally:
        world.close()
