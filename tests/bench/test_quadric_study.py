"""The quadric-views study (paper 001, Sec. III-B; issue 12), tiny runs."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from vismanip.bench.quadric_study import (
    DEFAULT_YCB_DIR,
    MeshObject,
    QuadricStudyConfig,
    load_obj,
    run_quadric_study,
    silhouette_mask,
)
from vismanip.estimation.next_best_view import NextBestViewConfig, look_at_pose

HAVE_YCB = (Path(DEFAULT_YCB_DIR) / "005_tomato_soup_can" / "textured.obj").is_file()


def _tiny(**kw) -> QuadricStudyConfig:
    base = {"max_views": 3, "ellipsoid_trials": 1, "mesh_trials": 1, "objects": ("005_tomato_soup_can",),
                "reference_elevations_deg": (20.0, 60.0), "reference_azimuths": 6, "nbv": NextBestViewConfig(max_evaluations=20)}
    base.update(kw)
    return QuadricStudyConfig(**base)


def test_obj_reader_and_rasteriser(tmp_path):
    p = tmp_path / "tet.obj"
    p.write_text("v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nf 1/1 2/2 3/3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    V, F = load_obj(p)
    assert V.shape == (4, 3) and F.shape == (4, 3) and F.max() == 3
    mesh = MeshObject("tet", V, F)
    K = np.array([[500.0, 0, 160], [0, 500.0, 120], [0, 0, 1]])
    m = silhouette_mask(mesh, K, look_at_pose([0.3, 0.3, 0.3], [0.03, 0.03, 0.03]), (240, 320))
    assert m is not None and 100 < m.sum() < 240 * 320
    with pytest.raises(ValueError, match="expected an OBJ file with vertices and faces"):
        (tmp_path / "e.obj").write_text("# nothing\n")
        load_obj(tmp_path / "e.obj")


def test_tiny_ellipsoid_study():
    r = run_quadric_study(_tiny(mesh_trials=0), seed=3, include_meshes=False)
    for s in ("active", "random", "circle"):
        summ = r["ellipsoid"][s]["summary"]
        assert summ["n_views"] == [1, 2, 3]
        assert summ["axis_error_max_median"][-1] < 0.05 and summ["centre_error_mm_median"][-1] < 2.0
        assert summ["fit_time_s_max"][-1] < 1.0
    json.dumps(r, default=float)  # JSON-able with numpy floats converted


@pytest.mark.skipif(not HAVE_YCB, reason="YCB meshes not available")
def test_tiny_mesh_study_and_command(tmp_path):
    from vismanip.commands import quadric_study as cmd

    parser = argparse.ArgumentParser()
    cmd.register(parser)
    out = tmp_path / "q.json"
    args = parser.parse_args(["--trials", "0", "--mesh-trials", "1", "--max-views", "2", "--objects", "005_tomato_soup_can",
                              "--strategies", "circle", "--seed", "2", "--json", str(out)])
    assert cmd.run(args) == 0
    data = json.loads(out.read_text())
    assert {"command", "seed", "commit", "date", "mesh", "references"} <= set(data)
    ref = data["references"]["005_tomato_soup_can"]
    assert ref["success"] and ref["views"] >= 40
    # a soup can (r = 33.7 mm, h = 101 mm): the reference semi-axes near its half-extents
    np.testing.assert_allclose(ref["ratio_to_obb"][:2], 1.1, atol=0.15)
    assert data["mesh"]["circle"]["summary"]["n_views"] == [1, 2]
    with pytest.raises(ValueError, match="--max-views >= 1"):  # the cli prints it as "vismanip quadric-study: error: ..."
        cmd.run(parser.parse_args(["--max-views", "0"]))
