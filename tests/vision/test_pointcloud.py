"""RGB-D path: depth -> cloud (eqs. 13-14), plane RANSAC, radius filter, FPFH+RANSAC+ICP, cup pose.

Real data: PCL's test clouds (src/vismanip/data/real/pcl_tabletop_clouds, see SOURCE.md there).
"""

from __future__ import annotations

import numpy as np
import pytest

o3d = pytest.importorskip("open3d")

from scipy.spatial.transform import Rotation  # noqa: E402

from vismanip.camera.pinhole import PinholeCamera  # noqa: E402
from vismanip.config import data_dir
from vismanip.errors import ConfigError  # noqa: E402
from vismanip.spatial import (  # noqa: E402
    inv_T,
    look_at_R,
    make_T,
    rot_axis_angle,
    rotz,
    transform_points,
)
from vismanip.vision.pointcloud import (  # noqa: E402
    CupPoseConfig,
    IcpSettings,
    RansacSettings,
    box_mask,
    compute_fpfh,
    crop_box,
    cup_model_points,
    depth_to_points,
    estimate_cup_pose,
    estimate_normals,
    locate_cup_rgbd,
    model_points_from_mesh,
    radius_outlier_mask,
    refine_icp,
    register_fpfh_ransac,
    segment_plane,
    voxel_downsample,
)

DATA = data_dir("real", "pcl_tabletop_clouds")
# PCL test/registration/test_registration.cpp: expected ICP bun0 -> bun4 (SOURCE.md item 5)
PCL_ICP = np.array([[0.8806, 0.036481, -0.4724, 0.03453], [-0.02354, 0.9992, 0.03326, -0.001519],
                    [0.4732, -0.01817, 0.8808, 0.04116], [0.0, 0.0, 0.0, 1.0]])
ICP_TOL = np.full((4, 4), 1e-3)
ICP_TOL[0, 1] = 1e-2  # PCL's own tolerance for element (0, 1)


def _read(name: str) -> np.ndarray:
    return np.asarray(o3d.io.read_point_cloud(str(DATA / name)).points)


def _rot_deg(A, B):
    return float(np.degrees(Rotation.from_matrix(A[:3, :3].T @ B[:3, :3]).magnitude()))


# ------------------------------------------------------------------ PCL reference values
def test_pcl_plane_ransac_sac_plane_test():
    pts = _read("sac_plane_test.pcd")
    assert len(pts) == 3283
    fit = segment_plane(pts, 0.03, num_iterations=1000, seed=0)
    # PCL: "more than 2000 inliers", coefficients / d == (-0.8964, -0.5868, -1.208) within 0.1.
    # Measured: 2511 inliers, (-0.8956, -0.5933, -1.2175), i.e. within 0.01 (seeds 0-4 give
    # 2505-2511 inliers and agree to 0.004): the least-squares refit of Algorithm 1 (line 14)
    # lands closer to PCL's value than a plain 3-point RANSAC (SOURCE.md: -1.111).
    assert fit.success and fit.n_inliers > 2000
    np.testing.assert_allclose(fit.plane[:3] / fit.plane[3], [-0.8964, -0.5868, -1.208], atol=0.1)
    np.testing.assert_allclose(fit.plane[:3] / fit.plane[3], [-0.8964, -0.5868, -1.208], atol=0.02)
    assert np.linalg.norm(fit.plane[:3]) == pytest.approx(1.0)
    assert fit.inlier_mask.sum() == fit.n_inliers and fit.rmse_m < 0.01


def test_pcl_radius_outlier_removal_bun0():
    pts = _read("bun0.pcd")
    assert len(pts) == 397
    keep = radius_outlier_mask(pts, 0.02, 14)
    # PCL test_filters.cpp: radius 0.02, MinNeighborsInRadius 14 keeps 307 and removes 90,
    # the last kept point is (-0.077893, 0.16039, ...). Reproduced exactly.
    assert keep.sum() == 307 and (~keep).sum() == 90
    np.testing.assert_allclose(pts[keep][-1][:2], [-0.077893, 0.16039], atol=1e-6)


def test_pcl_icp_bun0_to_bun4():
    src, tgt = _read("bun0.pcd"), _read("bun4.pcd")
    assert (len(src), len(tgt)) == (397, 361)
    # PCL: identity start, max correspondence distance 0.05, 50 iterations. Open3D's
    # point-to-point ICP is the same algorithm (nearest neighbours + SVD); its stop rule is on
    # relative fitness / RMSE instead of transformation epsilon, so run to the full 50.
    res = refine_icp(src, tgt, np.eye(4), 0.05, IcpSettings(max_iterations=50, relative_fitness=0.0, relative_rmse=0.0))
    assert np.all(np.abs(res.T_target_source - PCL_ICP) <= ICP_TOL)
    assert np.abs(res.T_target_source - PCL_ICP).max() < 1e-4  # measured 4.4e-5 (published values are rounded)
    assert res.success and res.fitness == 1.0 and res.inlier_rmse_m < 0.007


def test_fpfh_ransac_then_icp_finds_bun4_from_scratch():
    """Global registration without an initial guess, then ICP: the PCL ICP result again.

    FPFH + RANSAC alone lands 1.7-6 deg from PCL's PPF ground truth (34.4 deg about y); ICP
    then converges to PCL's ICP matrix (measured within 0.001 deg / 1e-5 m for voxels of
    5, 8 and 10 mm and seeds 0-2).
    """
    src, tgt = _read("bun0.pcd"), _read("bun4.pcd")
    gt = np.array([[0.825336, 0, -0.564642, 0.037267], [0, 1, 0, 0], [0.564642, 0, 0.825336, 0.038325], [0, 0, 0, 1]])
    v = 0.008
    s, t = voxel_downsample(src, v), voxel_downsample(tgt, v)
    ns, nt = estimate_normals(s, 2.5 * v, viewpoint=None), estimate_normals(t, 2.5 * v, viewpoint=None)
    fs, ft = compute_fpfh(s, ns, 5 * v), compute_fpfh(t, nt, 5 * v)
    assert fs.shape == (len(s), 33) and np.all(fs >= 0)
    glob = register_fpfh_ransac(s, t, ns, nt, fs, ft, 1.5 * v, RansacSettings(seed=1))
    assert glob.stage == "ransac" and glob.fitness > 0.8
    assert _rot_deg(glob.T_target_source, gt) < 10.0
    icp = refine_icp(src, tgt, glob.T_target_source, 0.05, IcpSettings(max_iterations=50, relative_fitness=0.0, relative_rmse=0.0))
    assert np.all(np.abs(icp.T_target_source - PCL_ICP) <= ICP_TOL)


# ------------------------------------------------------------------ eqs. 13-14
def test_depth_to_points_roundtrip_with_and_without_distortion():
    for cam in (PinholeCamera(64, 48, 50.0, 52.0, 31.2, 24.7),
                PinholeCamera(64, 48, 50.0, 52.0, 31.2, 24.7, (-0.2, 0.05, 0.001, -0.002, 0.0))):
        rng = np.random.default_rng(0)
        depth = rng.uniform(0.5, 2.0, (48, 64))
        depth[3, 4] = 0.0
        depth[10, 11] = np.nan
        pts, uv = depth_to_points(depth, cam, return_pixels=True)
        assert len(pts) == 48 * 64 - 2
        np.testing.assert_allclose(cam.project(pts), uv, atol=1e-6)
        np.testing.assert_allclose(pts[:, 2], depth[uv[:, 1].astype(int), uv[:, 0].astype(int)])
    # eq. 14 literally for the ideal camera: z K^-1 (u, v, 1)
    cam = PinholeCamera(64, 48, 50.0, 52.0, 31.2, 24.7)
    depth = np.full((48, 64), 1.5)
    pts, uv = depth_to_points(depth, cam, return_pixels=True)
    ref = 1.5 * (np.linalg.inv(cam.K) @ np.column_stack([uv, np.ones(len(uv))]).T).T
    np.testing.assert_allclose(pts, ref, atol=1e-12)
    assert len(depth_to_points(depth, cam, stride=4)) == 12 * 16
    assert len(depth_to_points(depth, cam, max_depth_m=1.0)) == 0


def test_crop_box():
    p = np.array([[0.0, 0, 0], [1, 1, 1], [0.5, 0.2, 0.9], [-0.1, 0.5, 0.5]])
    np.testing.assert_array_equal(box_mask(p, [0, 0, 0], [1, 1, 1]), [True, True, True, False])
    assert crop_box(p, [0.1, 0, 0], [1, 1, 1]).shape == (2, 3)
    with pytest.raises(ValueError, match="expected lo, hi of shape"):
        box_mask(p, [1, 0, 0], [0, 1, 1])


# ------------------------------------------------------------------ plane RANSAC on synthetic data
def _plane_scene(rng, n_plane=3000, n_out=600, noise=0.0):
    normal = np.array([0.1, -0.8, -0.5])
    normal /= np.linalg.norm(normal)
    d = -0.7
    u = np.cross(normal, [1.0, 0, 0])
    u /= np.linalg.norm(u)
    w = np.cross(normal, u)
    a, b = rng.uniform(-0.4, 0.4, (2, n_plane))
    plane_pts = -d * normal + a[:, None] * u + b[:, None] * w + noise * rng.normal(size=(n_plane, 1)) * normal
    clutter = rng.uniform(-0.4, 0.4, (n_out, 3)) + [0, -0.3, 0.9]
    return np.vstack([plane_pts, clutter]), np.array([*normal, d])


def test_segment_plane_exact_and_noisy():
    rng = np.random.default_rng(0)
    pts, ref = _plane_scene(rng)
    fit = segment_plane(pts, 0.002, seed=1)
    sign = np.sign(fit.plane[3] / ref[3])
    np.testing.assert_allclose(sign * fit.plane, ref, atol=1e-9)  # noiseless: exact
    assert fit.inlier_mask[:3000].all() and fit.iterations < 100  # adaptive stop
    errs = []
    for seed in range(5):
        pts, ref = _plane_scene(np.random.default_rng(seed), noise=0.003)
        fit = segment_plane(pts, 0.01, seed=seed)
        errs.append(np.degrees(np.arccos(abs(fit.normal @ ref[:3]))))
        assert abs(abs(fit.plane[3]) - abs(ref[3])) < 1e-3
        assert fit.rmse_m == pytest.approx(0.003, rel=0.15)
    assert max(errs) < 0.2  # measured below 0.05 deg with 3 mm noise


def test_segment_plane_failure_and_errors():
    rng = np.random.default_rng(0)
    blob = rng.normal(size=(200, 3))
    fit = segment_plane(blob, 0.001, min_inliers=150, num_iterations=50)
    assert not fit.success and "no plane with more than 150 inliers" in fit.reason
    assert np.isnan(fit.plane).all()
    with pytest.raises(ValueError, match=r"points: expected points of shape \(N, 3\)"):
        segment_plane(np.zeros((5, 2)), 0.01)
    with pytest.raises(ValueError, match="expected at least 3 points"):
        segment_plane(np.zeros((2, 3)), 0.01)
    with pytest.raises(ConfigError, match="distance_threshold_m: expected a value > 0"):
        segment_plane(blob, 0.0)


def test_radius_filter_removes_isolated_points():
    rng = np.random.default_rng(0)
    dense = rng.uniform(0, 0.1, (2000, 3))
    far = np.array([[1.0, 1, 1], [2.0, 2, 2], [1.0, 1.0, 1.003]])
    keep = radius_outlier_mask(np.vstack([dense, far]), 0.02, 2)
    assert keep[:2000].all() and not keep[2000:].any()
    # the pair at (1, 1, 1) has 1 other point each: kept with min_neighbors = 1
    assert radius_outlier_mask(np.vstack([dense, far]), 0.02, 1)[[2000, 2002]].all()


# ------------------------------------------------------------------ cup pose
R_TOP, R_BOT, H = 0.045, 0.030, 0.12


def test_cup_model_sampling():
    p, n = cup_model_points(R_TOP, H, bottom_radius_m=R_BOT, n_points=5000, seed=3)
    assert p.shape == n.shape == (5000, 3)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    wall = p[:, 2] > 1e-9
    r = np.linalg.norm(p[wall, :2], axis=1)
    np.testing.assert_allclose(r, R_BOT + (R_TOP - R_BOT) * p[wall, 2] / H, atol=1e-12)
    # area-uniform: the base holds pi rb^2 / total area of the points
    a_wall = np.pi * (R_TOP + R_BOT) * np.hypot(R_TOP - R_BOT, H)
    assert (~wall).mean() == pytest.approx(np.pi * R_BOT**2 / (a_wall + np.pi * R_BOT**2), abs=0.01)
    # frustum wall: more points near the (wider) rim
    assert (p[wall, 2] > H / 2).mean() > 0.55
    assert cup_model_points(0.04, 0.1, with_bottom=False)[0][:, 2].min() > 0


def _visible(points, normals, T_ref_cup, eye):
    """Outer-wall and base points whose outward normal faces the eye (a crude visibility test)."""
    pw = transform_points(T_ref_cup, points)
    nw = normals @ T_ref_cup[:3, :3].T
    return pw[np.einsum("ij,ij->i", nw, eye - pw) > 0]


def test_cup_pose_from_a_transformed_noisy_partial_cloud():
    """Measured over seeds 0-9 (1 mm noise, the outward-facing half visible): position error
    median 0.73 mm, max 1.03 mm; axis error median 0.09 deg, max 0.16 deg."""
    model, normals = cup_model_points(R_TOP, H, bottom_radius_m=R_BOT, n_points=4000, seed=0)
    cfg = CupPoseConfig(max_rmse_m=0.005)
    for seed in range(2):
        rng = np.random.default_rng(seed)
        R = rot_axis_angle([*rng.normal(size=2), 0.0], np.radians(rng.uniform(0, 15))) @ rotz(rng.uniform(0, 6.3))
        T_ref_cup = make_T(R, [rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), 0.8])
        eye = np.array([0.0, -0.6, 1.4])
        scene_p, scene_n = cup_model_points(R_TOP, H, bottom_radius_m=R_BOT, n_points=6000, seed=100 + seed)
        scene = _visible(scene_p, scene_n, T_ref_cup, eye)
        scene = scene + rng.normal(0, 0.001, scene.shape)
        res = estimate_cup_pose(scene, model, normals, viewpoint=eye, up=np.array([0.0, 0.0, 1.0]), config=cfg)
        assert res.success, res.reason
        assert np.linalg.norm(res.T_ref_cup[:3, 3] - T_ref_cup[:3, 3]) < 0.003
        assert np.degrees(np.arccos(np.clip(res.axis @ T_ref_cup[:3, 2], -1, 1))) < 2.0
        np.testing.assert_allclose(res.rim_center(H), transform_points(T_ref_cup, np.array([0, 0, H])), atol=0.004)
        assert res.fitness > 0.9


def _cup_mesh(n=96):
    th = np.linspace(0, 2 * np.pi, n, endpoint=False)
    top = np.column_stack([R_TOP * np.cos(th), R_TOP * np.sin(th), np.full(n, H)])
    bot = np.column_stack([R_BOT * np.cos(th), R_BOT * np.sin(th), np.zeros(n)])
    V = np.vstack([top, bot, [[0.0, 0.0, 0.0]]])
    F = []
    for i in range(n):
        j = (i + 1) % n
        F += [[i, j, n + i], [j, n + j, n + i], [n + i, n + j, 2 * n]]
    return V, np.array(F)


_TABLE = (np.array([[-2.0, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]]), np.array([[0, 1, 2], [0, 2, 3]]))


def _render_depth(cam, T_world_cam, meshes):
    """Depth image (z along the optical axis) of triangle meshes by ray casting (Open3D)."""
    scene = o3d.t.geometry.RaycastingScene()
    for V, F in meshes:
        scene.add_triangles(o3d.core.Tensor(V.astype(np.float32)), o3d.core.Tensor(F.astype(np.uint32)))
    vv, uu = np.mgrid[0 : cam.height, 0 : cam.width]
    d = cam.backproject(np.column_stack([uu.ravel(), vv.ravel()]).astype(float))
    dw = d @ T_world_cam[:3, :3].T
    rays = np.hstack([np.broadcast_to(T_world_cam[:3, 3], dw.shape), dw]).astype(np.float32)
    t = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
    z = t * d[:, 2]
    z[~np.isfinite(z)] = np.nan
    return z.reshape(cam.height, cam.width)


def _scene(rng, dist, width=640, height=480):
    cam = PinholeCamera.from_fovy(width, height, 45.0)
    elev, az = np.radians(rng.uniform(25, 50)), rng.uniform(-0.5, 0.5)
    xy = rng.uniform(-0.2, 0.2, 2)
    T_world_cup = make_T(rotz(rng.uniform(0, 2 * np.pi)), [*xy, 0.0])
    V, F = _cup_mesh()
    eye = np.array([xy[0] + dist * np.cos(elev) * np.sin(az), xy[1] - dist * np.cos(elev) * np.cos(az), dist * np.sin(elev)])
    T_world_cam = make_T(look_at_R(eye, [*xy, 0.06]), eye)
    depth = _render_depth(cam, T_world_cam, [_TABLE, (transform_points(T_world_cup, V), F)])
    # Kinect-like noise: sigma grows with z^2 (1.5 mm at 1 m)
    depth = depth + rng.normal(size=depth.shape) * 1.5e-3 * depth**2
    lo, hi = np.array([*(xy - 0.15), -0.05]), np.array([*(xy + 0.15), 0.3])
    return cam, depth, T_world_cam, T_world_cup, lo, hi


def _check_locate(seed, dist, camera_frame_too):
    """Ray-cast depth of a frustum cup on a table, Kinect-like noise, 640x480.

    Measured over 20 scenes (seeds 1000-1019, 0.6-1.4 m, 25-50 deg elevation): 20/20 found;
    position error median 0.28 mm, max 1.36 mm; axis error median 0.05 deg, max 0.37 deg;
    median 0.3 s each. With the workspace box in the camera frame (table included) 20/20,
    median 0.31 mm, max 1.05 mm. The model is the exact cup here; the report quotes about 5 mm
    and 5 deg at 1 m for its real Kinect."""
    cam, depth, T_world_cam, T_world_cup, lo, hi = _scene(np.random.default_rng(seed), dist)
    model, normals = cup_model_points(R_TOP, H, bottom_radius_m=R_BOT, n_points=4000)
    res = locate_cup_rgbd(depth, cam, model, normals, workspace_lo=lo, workspace_hi=hi, T_ref_cam=T_world_cam)
    assert res.success, res.reason
    assert res.plane is not None and abs(abs(res.plane.normal[2]) - 1) < 1e-3 and abs(res.plane.plane[3]) < 2e-3
    assert np.linalg.norm(res.T_ref_cup[:3, 3] - T_world_cup[:3, 3]) < 0.003
    assert np.degrees(np.arccos(np.clip(res.axis[2], -1, 1))) < 2.0
    if camera_frame_too:  # the same in the camera frame, with a box holding much more table
        res_cam = locate_cup_rgbd(depth, cam, model, normals, workspace_lo=[-1, -1, 0], workspace_hi=[1, 1, 3])
        assert res_cam.success, res_cam.reason
        T_cam_cup = inv_T(T_world_cam) @ T_world_cup
        assert np.linalg.norm(res_cam.T_ref_cup[:3, 3] - T_cam_cup[:3, 3]) < 0.003


def test_locate_cup_rgbd_end_to_end():
    _check_locate(0, 0.8, camera_frame_too=False)


@pytest.mark.slow
def test_locate_cup_rgbd_far_and_in_the_camera_frame():
    _check_locate(1, 1.2, camera_frame_too=True)


def test_locate_cup_rgbd_reports_failures():
    cam, depth, T_world_cam, _, lo, hi = _scene(np.random.default_rng(3), 1.0, 320, 240)
    model, normals = cup_model_points(R_TOP, H, bottom_radius_m=R_BOT, n_points=2000)
    empty = lo + [0.0, 0.0, 0.4], hi + [0.0, 0.0, 0.6]  # above everything
    res = locate_cup_rgbd(depth, cam, model, normals, workspace_lo=empty[0], workspace_hi=empty[1], T_ref_cam=T_world_cam)
    assert not res.success and "points in the workspace box" in res.reason and np.isnan(res.T_ref_cup).all()
    table_only = depth.copy()
    table_only[:] = _render_depth(cam, T_world_cam, [_TABLE])
    res = locate_cup_rgbd(table_only, cam, model, normals, workspace_lo=lo, workspace_hi=hi, T_ref_cam=T_world_cam)
    assert not res.success and ("cup points" in res.reason or "nothing above" in res.reason)


def test_mesh_model_matches_analytic_model():
    V, F = _cup_mesh(128)
    p, n = model_points_from_mesh(V, F, 3000)
    assert p.shape == (3000, 3) and np.allclose(np.linalg.norm(n, axis=1), 1.0)
    wall = p[:, 2] > 1e-6
    r = np.linalg.norm(p[wall, :2], axis=1)
    assert np.all(r <= R_BOT + (R_TOP - R_BOT) * p[wall, 2] / H + 1e-9)
    assert np.all(r >= (R_BOT + (R_TOP - R_BOT) * p[wall, 2] / H) * np.cos(np.pi / 128) - 1e-9)
    with pytest.raises(ValueError, match=r"triangles: expected indices in \[0, 256\]"):
        model_points_from_mesh(V, F + 1, 10)


def test_config_and_argument_errors():
    with pytest.raises(ConfigError, match="CupPoseConfig.voxel_m: expected a value > 0"):
        CupPoseConfig(voxel_m=0.0)
    with pytest.raises(ConfigError, match="CupPoseConfig.icp_method: expected one of"):
        CupPoseConfig(icp_method="gicp")
    with pytest.raises(ConfigError, match="CupPoseConfig.restarts: expected an integer >= 1"):
        CupPoseConfig(restarts=0)
    cam = PinholeCamera(64, 48, 50.0, 50.0, 31.5, 23.5)
    with pytest.raises(ValueError, match=r"depth_m: expected the camera's size 48x64"):
        depth_to_points(np.ones((10, 10)), cam)
    with pytest.raises(ValueError, match="IcpSettings.method: expected one of"):
        IcpSettings(method="plane")
    with pytest.raises(ValueError, match="RansacSettings.confidence: expected a value in"):
        RansacSettings(confidence=0.0)
    with pytest.raises(ValueError, match="target_normals: expected"):
        refine_icp(np.zeros((5, 3)), np.zeros((5, 3)), np.eye(4), 0.1, IcpSettings(method="point_to_plane"))
    with pytest.raises(ValueError, match=r"source_fpfh: expected shape \(5, 33\)"):
        p = np.random.default_rng(0).normal(size=(5, 3))
        register_fpfh_ransac(p, p, p, p, np.zeros((5, 30)), np.zeros((5, 33)), 0.01)
    small = estimate_cup_pose(np.zeros((5, 3)), cup_model_points(0.04, 0.1)[0])
    assert not small.success and "need 30" in small.reason
