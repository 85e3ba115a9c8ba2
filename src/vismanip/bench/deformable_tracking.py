"""The scoring of a deformable-object tracker on a recorded lab sequence (issue 14): what
``vismanip track-deformable`` prints and ``vismanip bench <sequence> --skill track-*`` campaigns
(:mod:`vismanip.bench.tracking_campaign`) gather.

The trackers start from the object's rest shape (a mesh of their own, not the simulator's: TetGen
for the disc, a finer structured grid for the block). The error of a frame is the issue's: the
distance from each true surface node (the flex's boundary vertices) to the tracked surface, its
median over the nodes the camera sees (``visible``: in front, not hidden by the dough itself or
the robot) and over the others (``occluded``), over the nodes that moved by more than 2 mm (the
dent), and over those in a large deformation (more than 10 mm from the rest shape's best rigid
fit to the true nodes: the deformation without the rigid motion). Each frame also has the
fraction of the true surface the camera does not see (``occluded_fraction``: the dough's far side
included) and ``robot_occluded_fraction``: of the surface nodes the dough itself does not hide,
those hidden by something else (the robot) or without a valid depth.
"""

from __future__ import annotations

import time

import numpy as np

__all__ = ["BLOCK_CELLS", "DEFORMED_M", "LARGE_M", "MESH_SIZES", "TRACKERS", "nonrigid_displacement", "track_sequence"]

# (sections, max tetrahedron volume m^3) of the tracker's disc mesh (tools/deformable_speed.py's sizes)
MESH_SIZES = {"xs": (20, 2e-6), "s": (24, 1e-6), "m": (32, 4e-7), "l": (40, 2.2e-7)}
# cells of the tracker's block mesh (6 tetrahedra a cell): 360, 1,152, 2,400 and 6,468 tetrahedra
BLOCK_CELLS = {"xs": (5, 4, 3), "s": (8, 6, 4), "m": (10, 8, 5), "l": (14, 11, 7)}
TRACKERS = ("fem", "cpd", "rigid")
DEFORMED_M = 0.002  # a true surface node moved more than this is "deformed" (the dent), m
LARGE_M = 0.01  # a true surface node this far from the rest shape's best rigid fit is in a large deformation, m


def nonrigid_displacement(x_rest: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Each node's distance from the rest shape moved by its best rigid fit to ``x`` (Kabsch,
    least squares over all nodes): the deformation with the rigid motion taken out.

    x_rest, x : (N, 3) the nodes at rest and now, m. Returns (N,) m."""
    a, b = np.asarray(x_rest, dtype=float), np.asarray(x, dtype=float)
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    U, _, Vt = np.linalg.svd((a - ca).T @ (b - cb))
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    return np.linalg.norm((a - ca) @ R.T + cb - b, axis=1)


def _make_tracker(name: str, mesh, clock):
    from ..estimation.deformable_baselines import CpdTracker, RigidTracker
    from ..estimation.deformable_tracker import FemTracker
    from ..vision.pointcloud.deformable import icp_rigid_stage

    if name == "fem":
        return FemTracker(mesh, rigid_stage=icp_rigid_stage(), clock=clock)
    if name == "rigid":
        return RigidTracker(mesh, icp_rigid_stage(), clock=clock)
    return CpdTracker(mesh, clock=clock)


def track_sequence(seq, tracker_name: str, mesh_size: str = "m", frames: int | None = None, keep: list | None = None) -> dict:
    """Track a :class:`vismanip.sim.deformable_scene.DeformableSequence` (module doc): the summary
    and per-frame rows. ``keep``, a list, receives per frame the tracked positions, visible mask and
    each tracked surface node's distance to the true surface (for the video), and finally the mesh."""
    from ..estimation.deformable_tracker import surface_distances
    from ..estimation.mesh_visibility import visible_nodes
    from ..estimation.tet_mesh import box_tet_mesh, disc_tet_mesh
    from ..vision.deformable_segmentation import DoughSegmenter, DoughSegmenterConfig

    obj = seq.script["object"]
    if obj["kind"] == "block":
        mesh = box_tet_mesh(tuple(obj["size_m"]), BLOCK_CELLS[mesh_size], origin_m=tuple(obj["origin_m"]))
    else:
        sections, vmax = MESH_SIZES[mesh_size]
        mesh = disc_tet_mesh(radius_m=obj["radius_m"], thickness_m=obj["thickness_m"], centre_m=(0.0, 0.0, obj["bottom_z_m"]),
                             sections=sections, max_volume_m3=vmax)
    tracker = _make_tracker(tracker_name, mesh, time.thread_time)
    segmenter = DoughSegmenter(DoughSegmenterConfig(stride=4))
    s_true = seq.mesh.surface_nodes
    n = len(seq.t_s) if frames is None else min(int(frames), len(seq.t_s))
    rows, ok_all = [], True
    for k in range(n):
        rgb, depth = seq.rgb[k], seq.depth_m[k].astype(np.float64)
        w0, c0 = time.perf_counter(), time.thread_time()
        seg = segmenter.segment(rgb, depth, seq.camera, seq.T_world_cam)
        c1 = time.thread_time()
        step = tracker.track(seg.cloud_world, seq.camera, seq.T_world_cam, depth) if seg.success else None
        w2, c2 = time.perf_counter(), time.thread_time()
        ok = seg.success and step is not None and step.success
        ok_all &= ok
        x_true = seq.x_true[k]
        vis = visible_nodes(x_true, seq.mesh.faces, seq.T_world_cam, seq.camera, measured_depth_m=depth)[s_true]
        # what the dough alone would show: the nodes it does not hide itself
        unhidden = visible_nodes(x_true, seq.mesh.faces, seq.T_world_cam, seq.camera)[s_true]
        x_tracked = step.x if step is not None else tracker.x
        d = surface_distances(x_true[s_true], x_tracked, mesh.faces)
        if keep is not None:
            err = np.full(mesh.n_nodes, np.nan)
            err[mesh.surface_nodes] = surface_distances(x_tracked[mesh.surface_nodes], x_true, seq.mesh.faces)
            vis_tracked = step.visible if step is not None else np.zeros(mesh.n_nodes, dtype=bool)
            keep.append((x_tracked.copy(), vis_tracked, err))
        moved = np.linalg.norm(x_true[s_true] - seq.mesh.nodes[s_true], axis=1) > DEFORMED_M
        nonrigid = nonrigid_displacement(seq.mesh.nodes, x_true)[s_true]
        large = nonrigid > LARGE_M
        rows.append({
            "index": k, "t_s": float(seq.t_s[k]), "success": bool(ok),
            "reason": seg.reason if not seg.success else (step.reason if step is not None else ""),
            "visible_error_m": float(np.median(d[vis])) if vis.any() else None,
            "occluded_error_m": float(np.median(d[~vis])) if (~vis).any() else None,
            "max_error_m": float(d.max()), "p95_error_m": float(np.quantile(d, 0.95)), "n_visible_true": int(vis.sum()),
            "n_cloud": len(seg.cloud_world),
            "deformed_visible_error_m": float(np.median(d[moved & vis])) if (moved & vis).any() else None,
            "deformed_occluded_error_m": float(np.median(d[moved & ~vis])) if (moved & ~vis).any() else None,
            "n_deformed": int(moved.sum()),
            "large_visible_error_m": float(np.median(d[large & vis])) if (large & vis).any() else None,
            "large_occluded_error_m": float(np.median(d[large & ~vis])) if (large & ~vis).any() else None,
            "n_large": int(large.sum()), "max_nonrigid_displacement_m": float(nonrigid.max()),
            "occluded_fraction": float(1.0 - vis.mean()),
            "robot_occluded_fraction": float((unhidden & ~vis).sum() / max(int(unhidden.sum()), 1)),
            "tracker_cpu_ms": (c2 - c0) * 1e3, "tracker_wall_ms": (w2 - w0) * 1e3, "segmentation_cpu_ms": (c1 - c0) * 1e3,
            "stage_cpu_ms": {k2: v * 1e3 for k2, v in step.timings_s.items()} if step is not None else {},
            "max_true_displacement_m": float(np.linalg.norm(x_true[s_true] - seq.mesh.nodes[s_true], axis=1).max()),
        })
    vis_e = [r["visible_error_m"] for r in rows if r["visible_error_m"] is not None]
    occ_e = [r["occluded_error_m"] for r in rows if r["occluded_error_m"] is not None]
    def_e = [r["deformed_visible_error_m"] for r in rows if r["deformed_visible_error_m"] is not None]
    def_o = [r["deformed_occluded_error_m"] for r in rows if r["deformed_occluded_error_m"] is not None]
    big_v = [r["large_visible_error_m"] for r in rows if r["large_visible_error_m"] is not None]
    big_o = [r["large_occluded_error_m"] for r in rows if r["large_occluded_error_m"] is not None]
    if keep is not None:
        keep.append(mesh)
    timed = rows[1:] or rows  # the first frame warms caches and compiles
    return {
        "sequence": seq.name, "seed": seq.seed, "tracker": tracker_name, "mesh": mesh_size, "n_tets": mesh.n_tets,
        "n_nodes": mesh.n_nodes, "frames": n, "all_tracked": bool(ok_all),
        "median_visible_error_m": float(np.median(vis_e)) if vis_e else None,
        "median_occluded_error_m": float(np.median(occ_e)) if occ_e else None,
        "max_frame_visible_error_m": float(np.max(vis_e)) if vis_e else None,
        "tracker_ms_per_frame": float(np.median([r["tracker_cpu_ms"] for r in timed])),
        "tracker_wall_ms_per_frame": float(np.median([r["tracker_wall_ms"] for r in timed])),
        "median_deformed_visible_error_m": float(np.median(def_e)) if def_e else None,
        "frames_with_deformation": len(def_e),
        "median_deformed_occluded_error_m": float(np.median(def_o)) if def_o else None,
        "frames_with_occluded_deformation": len(def_o),
        "max_true_displacement_m": float(max(r["max_true_displacement_m"] for r in rows)),
        "median_large_visible_error_m": float(np.median(big_v)) if big_v else None,
        "median_large_occluded_error_m": float(np.median(big_o)) if big_o else None,
        "frames_with_large_deformation": sum(r["n_large"] > 0 for r in rows),
        "max_nonrigid_displacement_m": float(max(r["max_nonrigid_displacement_m"] for r in rows)),
        "script": seq.script, "per_frame": rows,
    }
