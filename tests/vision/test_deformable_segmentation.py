"""Dough segmentation in RGB-D with the contour-strip temporal coherence (issue 14; lecture 000
slides 36 and 39/54)."""

from __future__ import annotations

import numpy as np
import pytest

from vismanip.estimation.deformable_synthetic import depth_to_world, flap_lift_sequence, render_rgbd
from vismanip.estimation.tet_mesh import disc_tet_mesh
from vismanip.vision.deformable_segmentation import DoughSegmenter, DoughSegmenterConfig


@pytest.fixture(scope="module")
def frames():
    mesh = disc_tet_mesh(radius_m=0.08, sections=16, max_volume_m3=2e-6)
    seq = flap_lift_sequence(mesh, n_frames=4, lift_m=0.02, rigid_step_m=(0.003, 0.0, 0.0))
    return seq, [render_rgbd(x, mesh.faces, seq.camera, seq.T_world_cam) for x in seq.x_true]


@pytest.mark.parametrize("mode", ["full", "strip"])
def test_segmentation_finds_the_dough_exactly_on_noiseless_frames(frames, mode):
    seq, rendered = frames
    seg = DoughSegmenter(DoughSegmenterConfig(mode=mode, stride=2))
    for k, fr in enumerate(rendered):
        out = seg.segment(fr.rgb, fr.depth_m, seq.camera, seq.T_world_cam)
        assert out.success
        np.testing.assert_array_equal(out.mask, fr.mask[::2, ::2])  # the classification grid
        np.testing.assert_allclose(out.cloud_world, depth_to_world(fr.depth_m, seq.camera, seq.T_world_cam, fr.mask, stride=2))
        if mode == "strip" and k > 0:  # the strip around the last contour only
            assert not out.full and out.classified_px < 0.2 * fr.mask[::2, ::2].size


def test_strip_mode_starts_again_when_the_object_jumps(frames):
    seq, rendered = frames
    seg = DoughSegmenter(DoughSegmenterConfig(mode="strip", strip_px=6, stride=1))
    fr = rendered[0]
    seg.segment(fr.rgb, fr.depth_m, seq.camera, seq.T_world_cam)
    shifted_rgb, shifted_depth = np.roll(fr.rgb, 40, axis=1), np.roll(fr.depth_m, 40, axis=1)
    out = seg.segment(shifted_rgb, shifted_depth, seq.camera, seq.T_world_cam)
    assert out.full
    np.testing.assert_array_equal(out.mask, np.roll(fr.mask, 40, axis=1))


def test_lost_object_and_bad_config():
    seq_cam = flap_lift_sequence(disc_tet_mesh(radius_m=0.05, sections=8, max_volume_m3=1e-5), n_frames=1)
    cam, T = seq_cam.camera, seq_cam.T_world_cam
    out = DoughSegmenter().segment(np.zeros((cam.height, cam.width, 3), np.uint8), np.full((cam.height, cam.width), 0.6), cam, T)
    assert not out.success and "object lost" in out.reason
    with pytest.raises(ValueError, match="DoughSegmenterConfig.mode"):
        DoughSegmenterConfig(mode="grabcut")
    with pytest.raises(ValueError, match=r"rgb: expected \(240, 320, 3\) uint8"):
        DoughSegmenter().segment(np.zeros((10, 10, 3), np.uint8), np.zeros((cam.height, cam.width)), cam, T)
