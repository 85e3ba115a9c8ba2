"""``vismanip catch`` and ``vismanip bench``: bad arguments are refused before anything is made
(issue 18, rough edges 1-7), with one error format (``vismanip COMMAND: error: --OPTION: ...``)."""

import pytest

from vismanip.bench.scenario import load_scenario
from vismanip.cli import main
from vismanip.commands import catch


@pytest.mark.parametrize("argv, message", [
    (["--trials", "-3"], "--trials: expected an integer >= 1, got -3"),
    (["--trials", "0"], "--trials: expected an integer >= 1, got 0"),
    (["--workers", "0"], "--workers: expected an integer >= 1, got 0"),
    (["--seed", "-5"], "--seed: expected an integer >= 0, got -5"),
    (["--skill", "toss"], "--skill: skill 'toss' runs on toss scenarios, not on a catch scenario; "
                          "skills for catch scenarios: catch-mono, hold, oracle"),
    (["--skill", "nope"], "--skill: unknown skill 'nope'; available: "),
    (["--video-trial", "5", "--trials", "2"], "--video-trial: expected a trial of this campaign, 0 to 1 (--trials 2), got 5"),
])
def test_catch_refuses_bad_arguments_before_making_a_folder_or_a_progress_bar(argv, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # the default output folder would be vismanip-out/catch-<date-time> here
    assert main(["catch", *argv]) == 2
    out, err = capsys.readouterr()
    assert err.startswith(f"vismanip catch: error: {message}")
    assert out == ""  # no progress bar ("0/-3") and no table
    assert list(tmp_path.iterdir()) == []


def test_catch_says_which_output_folder_it_cannot_make(tmp_path, capsys):
    """``--out /proc/forbidden`` (or a file in the way) is an error naming --out, not a traceback."""
    (tmp_path / "a-file").write_text("")
    assert main(["catch", "--out", str(tmp_path / "a-file" / "out"), "--trials", "1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"vismanip catch: error: --out: cannot create the folder '{tmp_path / 'a-file' / 'out'}': ")


@pytest.mark.parametrize("argv, message", [
    (["--skill", "catch-mono", "--set", "nonlinear=maybe"], "--set: catch-mono: option 'nonlinear': expected true or false, got 'maybe'"),
    (["--skill", "oracle", "--set", "foo=1"], "--set: oracle: unknown option 'foo'; options: commit_before_s, horizon_s, planner, replan_every_s"),
    (["--skill", "intercept-blur"], "--skill: skill 'intercept-blur' runs on intercept scenarios, not on a catch scenario"),
    (["--seed", "-5"], "--seed: expected an integer >= 0, got -5"),
])
def test_bench_refuses_bad_skill_options_before_any_episode(argv, message, capsys):
    assert main(["bench", "standard", "--trials", "1", *argv]) == 2
    out, err = capsys.readouterr()
    assert err.startswith(f"vismanip bench: error: {message}")
    assert out == ""


@pytest.mark.parametrize("scenario, skill", [("standard", "catch-mono"), ("kinect-intercept", "intercept-blur"),
                                             ("toss", "toss"), ("tabletop", "grasp-oracle")])
def test_catch_runs_the_scenario_default_skill_where_the_vision_catcher_does_not_fit(scenario, skill):
    chosen, note = catch._choose_skill(None, load_scenario(scenario))
    assert chosen == skill
    assert (note is None) == (scenario == "standard")
    assert catch._choose_skill("oracle", load_scenario(scenario)) == ("oracle", None)


@pytest.mark.sim
def test_the_timing_parts_are_labelled_as_parts_of_the_wall_time(capsys):
    """The physics / render / skill medians add up to the wall time, not the simulated time."""
    assert main(["bench", "standard", "--skill", "hold", "--trials", "1", "--workers", "1", "--quiet"]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if "of which" in line or "median" in line and "time" in line]
    labels = [r.split("│")[1].strip() for r in rows]
    assert labels == ["median wall time per episode", "wall time: of which physics", "wall time: of which render",
                      "wall time: of which skill", "median simulated time"]
