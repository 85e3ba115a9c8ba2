"""``vismanip bench``: Ctrl-C keeps the finished trials, ``--resume`` continues (issue 17)."""

import contextlib
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from vismanip.bench.campaign import run_campaign
from vismanip.cli import main
from vismanip.commands._common import to_jsonable

# 8 trials of about 1 s: the interrupt lands mid-campaign even when a loaded machine delays the
# poller below by seconds (with 3 trials, a CI run on a shared machine finished before it)
N_TRIALS = 8
ARGS = ["bench", "standard", "--skill", "oracle", "--trials", str(N_TRIALS), "--seed", "5", "--workers", "1", "--quiet"]


def _trials_in(path) -> int:
    try:
        return len(path.read_text().splitlines()) - 1
    except FileNotFoundError:
        return 0


@pytest.mark.sim
@pytest.mark.slow
def test_ctrl_c_keeps_the_finished_trials_and_resume_writes_the_uninterrupted_json(tmp_path, capsys):
    out = tmp_path / "oracle.json"
    trials = tmp_path / "oracle.trials.jsonl"
    # a terminal's Ctrl-C goes to the whole process group
    # SIGINT back to its default in the child: a test run started in the background by a
    # non-interactive shell (``.ci/run &``) inherits SIGINT ignored, and Python then never
    # raises KeyboardInterrupt (the campaign ran to its end under such a CI run)
    proc = subprocess.Popen([sys.executable, "-m", "vismanip", *ARGS, "--json", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 120
        while _trials_in(trials) < 1 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)
        text, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, text
    assert "Traceback" not in text
    kept = _trials_in(trials)
    assert 1 <= kept < N_TRIALS, text
    assert f"interrupted after {kept} of {N_TRIALS} trials; the finished trials are kept in {trials}" in text
    assert f"continue with: vismanip bench standard --skill oracle --trials {N_TRIALS} --seed 5 --workers 1 --quiet --json" in text
    assert text.rstrip().endswith("--resume")
    assert not out.exists()

    assert main([*ARGS, "--json", str(out), "--resume"]) == 0
    assert "results written to" in capsys.readouterr().out
    assert not trials.exists()  # every trial is in the results now
    assert sorted(p.name for p in tmp_path.iterdir()) == ["oracle.json"]  # no temporary file left
    resumed = json.loads(out.read_text())
    whole = to_jsonable(run_campaign("standard", "oracle", trials=N_TRIALS, seed=5).as_dict())
    for d in (resumed, whole):
        for k in ("wall_s", "timing_medians", "executor", "workers", "command", "commit", "date", "vismanip_version"):
            d.pop(k, None)
        for t in d["per_trial"]:
            t.pop("wall_s")
    assert resumed == whole


@pytest.mark.sim
@pytest.mark.slow
def test_sigterm_stops_the_workers_and_keeps_the_finished_trials(tmp_path):
    """A batch system stops a job with SIGTERM to its main process: the campaign stops as on Ctrl-C,
    and none of its spawned worker processes is left running."""
    out = tmp_path / "oracle.json"
    trials = tmp_path / "oracle.trials.jsonl"
    argv = [*ARGS[:-3], "--workers", "2", "--quiet", "--json", str(out)]
    proc = subprocess.Popen([sys.executable, "-m", "vismanip", *argv], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while _trials_in(trials) < 1 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        proc.terminate()  # SIGTERM to the main process only
        # (orphaned workers would keep stdout open: wait for the main process, not for the pipe's end)
        proc.wait(timeout=60)
        # the workers are in the main process's group: once they are gone, the group is empty
        gone = time.monotonic() + 10
        while time.monotonic() < gone:
            try:
                os.killpg(proc.pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.1)
        else:
            pytest.fail("worker processes were left running after SIGTERM")
        text = proc.stdout.read()  # the group is empty: the pipe is at its end
    finally:
        with contextlib.suppress(ProcessLookupError):  # whatever is left of the group (the test failed)
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, text
    assert "Traceback" not in text
    assert 1 <= _trials_in(trials) < N_TRIALS, text
    assert "the finished trials are kept in" in text and not out.exists()


@pytest.mark.parametrize("argv, message", [
    (["--resume"], "--resume: give the --json PATH of the campaign to continue"),
    (["--scheduler", "tcp://127.0.0.1:8786"], "--scheduler: only with --executor dask, got 'tcp://127.0.0.1:8786' "
                                              "with --executor local"),
    (["--executor", "dask", "--scheduler", "127.0.0.1:8786"], "--scheduler: expected an address like 'tcp://HOST:PORT', "
                                                               "got '127.0.0.1:8786'"),
    (["--executor", "dask", "--link", "udp", "--skill", "catch-mono"], "--executor dask: not with --link udp"),
])
def test_bench_refuses_bad_campaign_options_before_any_episode(argv, message, capsys):
    assert main([*ARGS[:2], "--trials", "1", *argv]) == 2
    out, err = capsys.readouterr()
    assert err.startswith(f"vismanip bench: error: {message}")
    assert out == ""


def test_bench_refuses_to_overwrite_an_interrupted_campaign(tmp_path, capsys):
    (tmp_path / "r.trials.jsonl").write_text("{}\n")
    assert main([*ARGS, "--json", str(tmp_path / "r.json")]) == 2
    assert "exists (an interrupted campaign?): continue it with --resume, or delete it" in capsys.readouterr().err
    assert (tmp_path / "r.trials.jsonl").read_text() == "{}\n"


# the leaderboard: `vismanip bench --all`

def test_the_leaderboard_lists_every_skill_on_every_scenario_it_fits():
    from vismanip.bench.leaderboard import leaderboard_entries
    from vismanip.bench.scenario import load_scenario, scenario_names
    from vismanip.skills import check_skill_fits, skill_names

    entries = {e.name: e for e in leaderboard_entries()}
    for scenario in scenario_names():
        for skill in skill_names():
            try:
                check_skill_fits(skill, load_scenario(scenario).task)
            except ValueError:
                assert f"{scenario}/{skill}" not in entries
            else:
                assert f"{scenario}/{skill}" in entries
    assert entries["standard/oracle"].oracle and entries["tabletop/grasp-oracle"].oracle
    assert not entries["standard/catch-mono"].oracle
    assert [e.name for e in leaderboard_entries(["standard/*"])] == ["standard/catch-mono", "standard/hold", "standard/oracle"]
    with pytest.raises(ValueError, match=r"only: 'standard/toss' matches no SCENARIO/SKILL of the leaderboard; entries: "):
        leaderboard_entries(["standard/toss"])


@pytest.mark.sim
def test_bench_all_writes_one_table_one_json_and_one_plot(tmp_path, capsys):
    from vismanip.bench.campaign import run_campaign
    from vismanip.commands.bench import trials_folder_for

    out = tmp_path / "board.json"
    folder = trials_folder_for(out)
    assert folder == tmp_path / "board.trials"
    # an entry finished before an interruption is read back, not run again
    run_campaign("standard", "oracle", trials=1, seed=2, trials_file=folder / "standard--oracle.trials.jsonl")
    argv = ["bench", "--all", "--only", "standard/oracle", "--only", "standard/hold", "--trials", "1", "--seed", "2",
            "--workers", "1", "--quiet", "--json", str(out)]
    assert main(argv) == 2  # the folder of an interrupted leaderboard is not overwritten
    assert "continue it with --resume" in capsys.readouterr().err
    assert main([*argv, "--resume"]) == 0
    text = capsys.readouterr().out
    assert "(oracle)" in text and "hold" in text  # (the table wraps on a narrow terminal)
    d = json.loads(out.read_text())
    rows = {(r["scenario"], r["skill"]): r for r in d["leaderboard"]}
    assert set(rows) == {("standard", "oracle"), ("standard", "hold")}
    assert rows["standard", "oracle"]["oracle"] and not rows["standard", "hold"]["oracle"]
    assert rows["standard", "oracle"]["trials_sha1"] == rows["standard", "hold"]["trials_sha1"]  # the same throws
    for r in rows.values():
        assert r["trials"] == 1 and 0.0 <= r["ci95"][0] <= r["success_rate"] <= r["ci95"][1] <= 1.0
        assert r["wall_s_per_episode_median"] > 0 and r["error_label"] == "catch error"
    assert d["per_trial"]["standard/oracle"][0]["index"] == 0
    # the second panel: the real-data checks against their published values
    assert "real data" in text
    assert {c["group"] for c in d["real_data"]} == {"chessboard calibration", "feature matching", "point-cloud registration",
                                                    "mocap throw prediction"}
    assert all(c["passed"] for c in d["real_data"]), [c for c in d["real_data"] if not c["passed"]]
    assert (tmp_path / "board.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not folder.exists()  # every trial is in the results now
    assert sorted(p.name for p in tmp_path.iterdir()) == ["board.json", "board.png"]


@pytest.mark.parametrize("argv, message", [
    (["bench", "standard", "--all"], "--all: runs every shipped scenario, expected no SCENARIO, got 'standard'"),
    (["bench", "--all", "--skill", "oracle"], "--skill: not with --all"),
    (["bench", "--all", "--only", "nowhere/*"], "--only: 'nowhere/*' matches no SCENARIO/SKILL"),
    (["bench", "standard", "--only", "standard/*"], "--only: only with --all, got 'standard/*'"),
    (["bench", "standard", "--no-real-data"], "--no-real-data: only with --all"),
    (["bench"], "SCENARIO: expected a scenario name or TOML path (or --all for every scenario), got none"),
])
def test_bench_all_refuses_what_does_not_fit_it(argv, message, capsys):
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert err.startswith(f"vismanip bench: error: {message}")
    assert out == ""
