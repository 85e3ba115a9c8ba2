"""The deformable tracker on noiseless synthetic data (issue 14; lecture 000 slides 36-40/54;
Petit, Lippiello & Siciliano 2015): visibility, correspondence springs, surface distances, and
the whole tracker recovering a known FEM deformation from the cloud of the visible side."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from vismanip.estimation.deformable_synthetic import default_camera, depth_to_world, flap_lift_sequence, render_rgbd
from vismanip.estimation.deformable_tracker import (
    FemTracker,
    FemTrackerConfig,
    closest_points_on_triangles,
    correspondence_forces,
    surface_distances,
)
from vismanip.estimation.mesh_visibility import rasterize_depth, visible_nodes
from vismanip.estimation.tet_mesh import box_tet_mesh, disc_tet_mesh


def test_visibility_sees_the_top_and_not_the_bottom_nor_what_a_finger_hides():
    mesh = box_tet_mesh((0.2, 0.2, 0.02), (8, 8, 1), origin_m=(-0.1, -0.1, 0.0))
    camera, T = default_camera()
    vis = visible_nodes(mesh.nodes, mesh.faces, T, camera)
    top, bottom = mesh.nodes[:, 2] > 0.019, mesh.nodes[:, 2] < 0.001
    assert vis[top].mean() > 0.9 and not vis[bottom & (np.abs(mesh.nodes[:, 1]) < 0.09)].any()
    # a measured depth with an occluder 5 cm in front of the nodes near the centre
    frame = render_rgbd(mesh.nodes, mesh.faces, camera, T)
    depth = frame.depth_m.copy()
    depth[100:140, 140:180] -= 0.05
    vis2 = visible_nodes(mesh.nodes, mesh.faces, T, camera, measured_depth_m=depth)
    assert vis2.sum() < vis.sum() and not (vis2 & ~vis).any()


def test_full_resolution_raster_equals_the_ray_depth_of_a_plane():
    camera, T = default_camera(width=64, height=48)
    a = 0.5
    corners = np.array([[-a, -a, 0.0], [a, -a, 0.0], [a, a, 0.0], [-a, a, 0.0]])
    depth = rasterize_depth(corners, np.array([[0, 1, 2], [0, 2, 3]]), T, camera)
    points = depth_to_world(depth, camera, T)
    assert len(points) == 64 * 48
    assert np.abs(points[:, 2]).max() < 1e-12  # every back-projected pixel is on the plane z = 0


def test_correspondence_springs_pull_in_both_directions():
    x = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.5, 0.5, 0.5]])
    cloud = np.array([[0.0, 0.0, 0.002], [0.01, 0.0, 0.004], [0.01, 0.0, 0.006]])
    f, k, n_c, n_s = correspondence_forces(x, np.array([0, 1]), cloud, cKDTree(cloud), 10.0, 1.0, 0.03)
    assert (n_c, n_s) == (2, 3)
    # node 0: compression 10 * 0.002 + stretching 1 * 0.002; node 1: 10 * 0.004 + 1 * (0.004 + 0.006)
    np.testing.assert_allclose(f[:, 2], [0.022, 0.05, 0.0])
    np.testing.assert_allclose(k, [11.0, 12.0, 0.0])
    assert np.all(f[2] == 0) and np.all(f[:, :2] == 0)


def test_surface_distance_is_exact_for_points_near_a_triangle():
    rng = np.random.default_rng(0)
    a, b, c = np.array([0.0, 0, 0]), np.array([1.0, 0, 0]), np.array([0.0, 1, 0])
    p = rng.uniform(-1, 2, size=(200, 3))
    q = closest_points_on_triangles(p, *(np.broadcast_to(v, p.shape) for v in (a, b, c)))
    # brute force over a fine barycentric grid
    s, t = np.meshgrid(np.linspace(0, 1, 301), np.linspace(0, 1, 301))
    keep = s + t <= 1
    grid = a + s[keep, None] * (b - a) + t[keep, None] * (c - a)
    d_brute, _ = cKDTree(grid).query(p)
    np.testing.assert_allclose(np.linalg.norm(p - q, axis=1), d_brute, atol=3e-3)
    assert np.all(np.linalg.norm(p - q, axis=1) <= d_brute + 1e-12)
    mesh = box_tet_mesh((0.1, 0.1, 0.1), (2, 2, 2))
    assert surface_distances(np.array([[0.05, 0.05, 0.13]]), mesh.nodes, mesh.faces)[0] == pytest.approx(0.03)


@pytest.fixture(scope="module")
def flap():
    mesh = disc_tet_mesh(radius_m=0.1, sections=20, max_volume_m3=1e-6)
    seq = flap_lift_sequence(mesh, n_frames=8, lift_m=0.03, rigid_step_m=(0.004, 0.002, 0.0))
    return mesh, seq


def _track(mesh, seq, stage):
    tracker = FemTracker(mesh, FemTrackerConfig(), rigid_stage=stage)
    s = mesh.surface_nodes
    node_err, surf_vis, surf_occ, rest_err = [], [], [], []
    for x_true in seq.x_true:
        frame = render_rgbd(x_true, mesh.faces, seq.camera, seq.T_world_cam)
        cloud = depth_to_world(frame.depth_m, seq.camera, seq.T_world_cam, frame.mask, stride=2)
        step = tracker.track(cloud, seq.camera, seq.T_world_cam, frame.depth_m)
        assert step.success
        node_err.append(np.median(np.linalg.norm(step.x - x_true, axis=1)))
        vis_true = visible_nodes(x_true, mesh.faces, seq.T_world_cam, seq.camera)[s]
        d = surface_distances(x_true[s], step.x, mesh.faces)
        surf_vis.append(np.median(d[vis_true]))
        surf_occ.append(np.median(d[~vis_true]))
        rest_err.append(np.median(np.linalg.norm(mesh.nodes - x_true, axis=1)))
    return np.array(node_err), np.array(surf_vis), np.array(surf_occ), np.array(rest_err)


def test_tracker_recovers_a_known_deformation_from_the_visible_side(flap):
    """A 10 cm disc, its far edge lifted 30 mm while the whole slides 4.5 mm a frame; the noiseless
    cloud of its visible side (pixel stride 2). The tracker starts at the rest shape; with and
    without the rigid stage (Open3D ICP)."""
    from vismanip.vision.pointcloud.deformable import icp_rigid_stage

    mesh, seq = flap
    node, surf_vis, surf_occ, rest = _track(mesh, seq, icp_rigid_stage())
    node_none, surf_vis_none, _, _ = _track(mesh, seq, None)
    # the last frame: 30 mm lift and 31 mm of slide; the rest shape is 30 mm off (median)
    assert rest[-1] > 0.025
    # the error (true surface point to tracked surface), every frame: visible and occluded
    assert surf_vis.max() < 1.5e-3 and surf_occ.max() < 3e-3
    assert surf_vis_none.max() < 2.5e-3
    # nodes: ICP recovers most of the slide, which a flat disc shows only at its rim
    assert node[-1] < 0.35 * rest[-1] and node[-1] < 0.5 * node_none[-1]
