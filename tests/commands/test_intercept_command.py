"""``vismanip intercept``: a short campaign of both skills, the comparison, video and plots."""

import argparse
import json

import pytest

from vismanip.commands import intercept as cmd

pytestmark = [pytest.mark.sim, pytest.mark.slow]


def _args(tmp_path, **kw):
    p = argparse.ArgumentParser()
    cmd.register(p)
    argv = ["--trials", "1", "--workers", "1", "--out", str(tmp_path / "out"), "--quiet"]
    for k, v in kw.items():
        argv += [f"--{k.replace('_', '-')}"] + ([] if v is True else [str(v)])
    return p.parse_args(argv)


def test_intercept_command_writes_the_comparison_video_and_plots(tmp_path):
    args = _args(tmp_path, study_directions=1, json=tmp_path / "r.json")
    assert cmd.run(args) == 0
    out = tmp_path / "out"
    data = json.loads((out / "results.json").read_text())
    s = data["comparison"]["summaries"]
    assert [x["skill"] for x in s] == ["intercept-blur", "intercept-two-frame"]
    assert all(x["trials"] == 1 for x in s)
    # the same throw for both skills
    c = data["campaigns"]
    assert c["intercept-blur"]["per_trial"][0]["task"] == c["intercept-two-frame"]["per_trial"][0]["task"]
    for name in ("episode.mp4", "blur_error.png", "blur_study.json"):
        assert (out / name).stat().st_size > 1000, name
    assert data["blur_study"]["frames"] == 6
    assert (tmp_path / "r.json").exists()


def test_intercept_command_rejects_bad_arguments(tmp_path):
    """Bad arguments: a ValueError naming the option (``vismanip intercept: error: ...``), and
    no output folder made."""
    with pytest.raises(ValueError, match=r"^--trials: expected an integer >= 1, got 0"):
        cmd.run(_args(tmp_path, trials=0))
    with pytest.raises(ValueError, match=r"^--scenario: 'standard' is not an interception scenario"):
        cmd.run(_args(tmp_path, scenario="standard"))
    with pytest.raises(ValueError, match=r"^--video-trial: expected a trial of this campaign, 0 to 0 \(--trials 1\), got 3"):
        cmd.run(_args(tmp_path, video_trial=3))
    p = argparse.ArgumentParser()
    cmd.register(p)
    bad = p.parse_args(["--study-depth", "1.0", "0.5", "--out", str(tmp_path / "o"), "--quiet"])
    with pytest.raises(ValueError, match=r"^--study-depth: expected 0 < MIN < MAX"):
        cmd.run(bad)
    assert not (tmp_path / "out").exists() and not (tmp_path / "o").exists()
