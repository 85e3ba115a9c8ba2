"""``vismanip bench``: Ctrl-C keeps the finished trials, ``--resume`` continues (issue 17)."""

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

ARGS = ["bench", "standard", "--skill", "oracle", "--trials", "4", "--seed", "5", "--workers", "1", "--quiet"]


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
    proc = subprocess.Popen([sys.executable, "-m", "vismanip", *ARGS, "--json", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while _trials_in(trials) < 2 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)
        text, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, text
    assert "Traceback" not in text
    kept = _trials_in(trials)
    assert 2 <= kept < 4, text
    assert f"interrupted after {kept} of 4 trials; the finished trials are kept in {trials}" in text
    assert "continue with: vismanip bench standard --skill oracle --trials 4 --seed 5 --workers 1 --quiet --json" in text
    assert text.rstrip().endswith("--resume")
    assert not out.exists()

    assert main([*ARGS, "--json", str(out), "--resume"]) == 0
    assert "results written to" in capsys.readouterr().out
    assert not trials.exists()  # every trial is in the results now
    assert sorted(p.name for p in tmp_path.iterdir()) == ["oracle.json"]  # no temporary file left
    resumed = json.loads(out.read_text())
    whole = to_jsonable(run_campaign("standard", "oracle", trials=4, seed=5).as_dict())
    for d in (resumed, whole):
        for k in ("wall_s", "timing_medians", "executor", "workers", "command", "commit", "date", "vismanip_version"):
            d.pop(k, None)
        for t in d["per_trial"]:
            t.pop("wall_s")
    assert resumed == whole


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
