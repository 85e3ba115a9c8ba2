"""The lab's dough sequence (issue 14): a MuJoCo flex disc under a finger, rendered RGB-D with the
truth recorded, and ``vismanip track-deformable``'s scoring of the FEM tracker and the rigid
baseline on it."""

from __future__ import annotations

import numpy as np
import pytest

from vismanip.sim.deformable_scene import SEQUENCES, DoughSceneConfig, record_sequence

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def short_push():
    # 0.9 s: the finger settles, comes down and has just pressed in (320 x 240 to save time)
    cfg = DoughSceneConfig(width=320, height=240)
    return record_sequence("dough-push", 3, cfg, duration_s=0.9)


def test_the_recorded_sequence_has_frames_truth_and_a_dent(short_push):
    seq = short_push
    n = len(seq.t_s)
    assert n == 28 and np.allclose(np.diff(seq.t_s), 1 / 30, atol=1e-3)  # 30 Hz on 1 ms steps
    assert seq.rgb.shape == (n, 240, 320, 3) and seq.depth_m.shape == (n, 240, 320)
    assert seq.x_true.shape == (n, seq.mesh.n_nodes, 3)
    np.testing.assert_allclose(seq.x_true[0], seq.mesh.nodes, atol=1e-9)  # frame 0 is the rest shape
    dent = np.linalg.norm(seq.x_true[-1] - seq.mesh.nodes, axis=1)
    assert dent.max() > 0.003 and np.median(dent) < 0.002  # a local dent, the rest of the disc stays
    # the finger is above the dent's deepest node and in contact with the dough
    deepest = seq.x_true[-1][np.argmax(dent)]
    assert np.linalg.norm(deepest[:2] - seq.finger_m[-1][:2]) < 0.03
    # the camera sees the dough at the depth of its true top surface (the lab's depth noise on top)
    from vismanip.estimation.mesh_visibility import project_points

    top = seq.mesh.nodes[:, 2] > seq.mesh.nodes[:, 2].max() - 1e-6
    uv, z = project_points(seq.x_true[0][top], seq.T_world_cam, seq.camera)
    u, v = np.rint(uv).astype(int).T
    assert np.nanmedian(np.abs(seq.depth_m[0][v, u] - z)) < 0.003


def test_unknown_sequence_is_refused():
    with pytest.raises(ValueError, match="sequence: expected one of"):
        record_sequence("dough-fold", 0)


def test_track_deformable_scores_fem_ahead_of_rigid_on_the_dent(short_push):
    from vismanip.commands.track_deformable import SEQUENCES as CLI_SEQUENCES
    from vismanip.commands.track_deformable import track_sequence

    assert CLI_SEQUENCES == SEQUENCES
    fem = track_sequence(short_push, "fem", mesh_size="s")
    rigid = track_sequence(short_push, "rigid", mesh_size="s")
    for out in (fem, rigid):
        assert out["all_tracked"] and out["frames"] == 28
        assert out["median_visible_error_m"] < 0.005  # the bound
    assert fem["frames_with_deformation"] > 0
    assert fem["median_deformed_visible_error_m"] < rigid["median_deformed_visible_error_m"]


def test_the_command_is_registered():
    from vismanip.cli import build_parser

    args = build_parser().parse_args(["track-deformable", "--sequence", "dough-push", "--seed", "2", "--tracker", "cpd"])
    assert (args.sequence, args.seed, args.tracker, args.mesh) == ("dough-push", 2, "cpd", "m")


def test_the_track_video_has_one_frame_per_tracked_frame(short_push, tmp_path):
    import imageio.v2 as imageio

    from vismanip.commands.track_deformable import track_sequence
    from vismanip.viz.deformable_video import deformable_track_video

    keep: list = []
    out = track_sequence(short_push, "fem", mesh_size="xs", frames=3, keep=keep)
    mesh = keep.pop()
    assert out["frames"] == 3 and len(keep) == 3
    x, vis, err = keep[-1]
    assert x.shape == (mesh.n_nodes, 3) and vis.any() and np.nanmax(err) < 0.01
    path = deformable_track_video(tmp_path / "track.mp4", short_push.rgb[:3], [k[0] for k in keep], mesh.faces,
                                  [k[1] for k in keep], [k[2] for k in keep], short_push.camera, short_push.T_world_cam)
    reader = imageio.get_reader(str(path))
    try:
        assert reader.count_frames() == 3
        last = reader.get_data(2)
    finally:
        reader.close()
    assert last.shape == (240, 320, 3)
    assert np.abs(last.astype(int) - short_push.rgb[2].astype(int)).mean() > 1.0  # the mesh is drawn on it


def test_the_sponge_is_a_block_on_the_table():
    seq = record_sequence("sponge-squeeze", 0, DoughSceneConfig(width=160, height=120), duration_s=0.2)
    assert seq.script["object"]["kind"] == "block" and seq.mesh.n_tets == 6 * 5 * 4 * 3
    lo, hi = seq.mesh.nodes.min(axis=0), seq.mesh.nodes.max(axis=0)
    np.testing.assert_allclose(hi - lo, seq.script["block_size_m"])
    # under its own weight (60 g) it settles by less than a millimetre before the finger arrives
    assert np.abs(seq.x_true[-1] - seq.mesh.nodes).max() < 1e-3


def test_the_lifted_flap_rises_by_centimetres_and_the_rest_stays():
    # 1.0 s of dough-lift at 160 x 120: gripped at 0.55 s, the flap is about half-way up
    seq = record_sequence("dough-lift", 2, DoughSceneConfig(width=160, height=120), duration_s=1.0)
    motion = seq.script["motion"]
    held = np.concatenate(motion["grip_nodes"])
    assert len(held) >= 4 and seq.finger2_m.shape == seq.finger_m.shape
    rise = seq.x_true[-1][:, 2] - seq.mesh.nodes[:, 2]
    assert rise[held].min() > 0.02  # the held rim is centimetres up
    # the fingers hold the flap up: the force on the dough points up (a fraction of its 5.9 N weight)
    assert 0.3 < seq.finger_force_n[-1][2] < 5.9
    # and the nodes far from the grip stay on the table
    grip_xy = seq.finger_m[-1][:2]
    far = np.linalg.norm(seq.mesh.nodes[:, :2] - grip_xy, axis=1) > 0.15
    assert np.abs(rise[far]).max() < 0.003


@pytest.mark.parametrize("name", ["dough-pinch", "dough-stretch"])
def test_the_gripping_scripts_are_seeded_and_start_above_the_dough(name):
    from vismanip.sim.deformable_scene import _fingers_at, _grip_script

    cfg = DoughSceneConfig()
    a = _grip_script(name, cfg, np.random.default_rng(5), 0.0155)
    b = _grip_script(name, cfg, np.random.default_rng(5), 0.0155)
    c = _grip_script(name, cfg, np.random.default_rng(6), 0.0155)
    assert a == b and a != c
    p1, p2 = _fingers_at(0.0, a["keyframes"])
    assert min(p1[2], p2[2]) > 0.0155 + cfg.grip_finger_radius_m  # in the air before the grip
    q1, q2 = _fingers_at(a["grip_s"], a["keyframes"])
    assert q1[2] < 0.0155 + cfg.grip_finger_radius_m  # pressed in at the grip
    later = [_fingers_at(t, a["keyframes"])[1] for t in np.linspace(a["grip_s"], a["end_s"], 50)]
    assert max(np.linalg.norm(p - q2) for p in later) > 0.03  # centimetres of motion after it
    with pytest.raises(ValueError, match="sequence: expected one of"):
        _grip_script("dough-fold", cfg, np.random.default_rng(0), 0.0155)
