"""Campaigns of the deformable trackers (issue 14): ``vismanip bench SEQUENCE --skill track-*``,
trials seeded from the campaign seed, the issue's fields, a trials file that resumes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vismanip.bench.deformable_tracking import nonrigid_displacement
from vismanip.bench.tracking_campaign import TRACK_SKILLS, run_tracking_campaign, sequence_seed

pytestmark = pytest.mark.sim


def _small_lab():
    from vismanip.sim.deformable_scene import DoughSceneConfig

    return DoughSceneConfig(width=320, height=240)


def test_nonrigid_displacement_is_zero_for_a_rigid_motion_and_the_dent_otherwise():
    rng = np.random.default_rng(0)
    x = rng.uniform(-0.1, 0.1, (50, 3))
    c, s = np.cos(0.7), np.sin(0.7)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    moved = x @ R.T + [0.3, -0.2, 0.05]
    assert nonrigid_displacement(x, moved).max() < 1e-12
    moved[7] += [0.0, 0.0, 0.02]  # one node lifted by 20 mm: most of it stays in the residual
    d = nonrigid_displacement(x, moved)
    assert d[7] > 0.015 and np.delete(d, 7).max() < 0.002


def test_trial_seeds_come_from_the_campaign_seed():
    assert sequence_seed(2, 0) == sequence_seed(2, 0)
    assert len({sequence_seed(2, i) for i in range(5)} | {sequence_seed(3, 0)}) == 6


def test_a_two_trial_campaign_has_the_issues_fields_and_resumes_from_its_trials_file(tmp_path):
    trials_file = tmp_path / "c.trials.jsonl"
    kw = {"mesh": "xs", "cfg": _small_lab(), "duration_s": 0.5}
    both = run_tracking_campaign("dough-push", "track-rigid", 2, 4, trials_file=trials_file, **kw)
    d = both.as_dict()
    assert d["trials"] == 2 and d["successes"] == 2 and d["frames"] == 2 * 16
    assert [t["sequence_seed"] for t in d["per_trial"]] == [sequence_seed(4, 0), sequence_seed(4, 1)]
    for key in ("median_visible_error_m", "median_occluded_error_m", "tracker_ms_per_frame"):
        assert d[key] is not None and d[key] > 0
    assert d["median_visible_error_m"] < 0.005
    frames = [f["visible_error_m"] for t in d["per_trial"] for f in t["per_frame"]]
    assert d["median_visible_error_m"] == pytest.approx(np.median(frames))  # over the frames of all trials
    # the trials file holds both trials: a resumed campaign runs none again (a recording this short
    # would give other numbers) and gives the same results
    lines = trials_file.read_text().splitlines()
    assert len(lines) == 3 and [json.loads(x)["index"] for x in lines[1:]] == [0, 1]
    again = run_tracking_campaign("dough-push", "track-rigid", 2, 4, trials_file=trials_file, resume=True,
                                  **kw | {"duration_s": 0.01})
    assert again.per_trial == both.per_trial
    with pytest.raises(ValueError, match="holds another campaign"):
        run_tracking_campaign("dough-push", "track-fem", 2, 4, trials_file=trials_file, resume=True, **kw)


def test_bad_campaigns_are_refused():
    with pytest.raises(ValueError, match="skill: expected one of"):
        run_tracking_campaign("dough-push", "catch-mono", 1, 0)
    with pytest.raises(ValueError, match="sequence: expected one of"):
        run_tracking_campaign("dough-fold", "track-fem", 1, 0)
    with pytest.raises(ValueError, match="trials: expected an integer >= 1"):
        run_tracking_campaign("dough-push", "track-fem", 0, 0)
    assert set(TRACK_SKILLS) == {"track-fem", "track-cpd", "track-rigid"}


def test_vismanip_bench_runs_a_tracking_campaign(tmp_path, monkeypatch):
    import vismanip.sim.deformable_scene as scene
    from vismanip.cli import main

    real = scene.record_sequence
    monkeypatch.setattr(scene, "record_sequence", lambda name, seed, cfg, duration_s=None: real(name, seed, _small_lab(), 0.3))
    out = tmp_path / "fem.json"
    assert main(["bench", "dough-push", "--skill", "track-fem", "--trials", "1", "--seed", "2", "--set", "mesh=xs",
                 "--json", str(out), "--quiet"]) == 0
    d = json.loads(out.read_text())
    assert d["skill"] == "track-fem" and d["tracker"] == "fem" and d["seed"] == 2 and "commit" in d and "command" in d
    assert d["median_visible_error_m"] < 0.005 and not (tmp_path / "fem.trials.jsonl").exists()

def test_vismanip_bench_names_what_a_tracking_campaign_refuses(capsys):
    from vismanip.cli import main

    assert main(["bench", "dough-push", "--skill", "track-fem", "--trials", "1", "--set", "depth=3"]) == 2
    assert "a tracking campaign takes only mesh" in capsys.readouterr().err
    assert main(["bench", "standard", "--skill", "track-rigid", "--trials", "1"]) == 2
    assert "runs on a deformable sequence" in capsys.readouterr().err
    assert main(["bench", "dough-lift", "--skill", "catch-mono", "--trials", "1"]) == 2
    assert "expected one of ['track-fem'" in capsys.readouterr().err
    assert main(["bench", "dough-lift", "--trials", "0"]) == 2  # track-fem by default, and its own checks
    assert "trials: expected an integer >= 1" in capsys.readouterr().err
