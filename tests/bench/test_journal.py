"""Never lose a finished trial (issue 17): the trials file, interrupted campaigns and --resume."""

import dataclasses
import json

import pytest

from vismanip.bench.campaign import CampaignInterrupted, run_campaign
from vismanip.bench.journal import TrialJournal, campaign_header, trials_file_for
from vismanip.bench.scenario import load_scenario
from vismanip.commands._common import to_jsonable, write_json

WALL_TIME_FIELDS = ("wall_s", "timing_medians", "executor", "workers")


def comparable(result) -> dict:
    """A campaign's JSON without the fields that measure wall time or say where it ran."""
    d = to_jsonable(result.as_dict())
    for k in WALL_TIME_FIELDS:
        d.pop(k)
    d["per_trial"] = [{k: v for k, v in t.items() if k != "wall_s"} for t in d["per_trial"]]
    return d


def stop_after(k: int):
    """A progress callback that presses Ctrl-C once ``k`` trials have finished."""
    def progress(done, total):
        if done >= k:
            raise KeyboardInterrupt
    return progress


@pytest.fixture(scope="module")
def uninterrupted():
    """Three oracle trials of `standard` (no rendering), run in one go without a trials file."""
    return comparable(run_campaign("standard", "oracle", trials=3, seed=3))


def _header(**changes):
    h = campaign_header(load_scenario("standard"), "oracle", 4, 3, {}, None, {"name": "local", "workers": 1})
    return {**h, **changes}


@pytest.mark.sim
def test_an_interrupted_campaign_resumes_to_the_same_results_trial_for_trial(uninterrupted, tmp_path):
    path = tmp_path / "c.trials.jsonl"
    with pytest.raises(CampaignInterrupted) as stop:
        run_campaign("standard", "oracle", trials=3, seed=3, trials_file=path, progress=stop_after(2))
    assert (stop.value.done, stop.value.total, stop.value.trials_file) == (2, 3, path)
    assert isinstance(stop.value, KeyboardInterrupt)  # code that knows nothing of campaigns still sees Ctrl-C
    lines = [json.loads(x) for x in path.read_text().splitlines()]
    assert lines[0]["vismanip_trials"] == 1 and lines[0]["skill"] == "oracle" and lines[0]["trials"] == 3
    assert [t["index"] for t in lines[1:]] == [0, 1]
    seen = []
    resumed = run_campaign("standard", "oracle", trials=3, seed=3, trials_file=path, resume=True,
                           progress=lambda done, total: seen.append(done))
    assert seen == [2, 3]  # the two trials read back count as done
    assert comparable(resumed) == uninterrupted
    assert sorted(json.loads(x)["index"] for x in path.read_text().splitlines()[1:]) == [0, 1, 2]


@pytest.mark.sim
@pytest.mark.slow
def test_a_pool_campaign_stopped_by_ctrl_c_resumes_on_a_dask_cluster(uninterrupted, tmp_path):
    """Ctrl-C in a 2-process pool stops the workers; the campaign is resumed on another executor."""
    path = tmp_path / "c.trials.jsonl"
    with pytest.raises(CampaignInterrupted) as stop:
        run_campaign("standard", "oracle", trials=3, seed=3, workers=2, trials_file=path, progress=stop_after(1))
    assert stop.value.done == 1 and len(path.read_text().splitlines()) == 2
    resumed = run_campaign("standard", "oracle", trials=3, seed=3, workers=2, executor="dask", trials_file=path,
                           resume=True)
    assert resumed.executor["name"] == "dask"
    assert comparable(resumed) == uninterrupted


def test_resume_refuses_a_file_of_another_campaign(tmp_path):
    path = tmp_path / "c.trials.jsonl"
    TrialJournal(path, _header()).close()
    with pytest.raises(ValueError, match=r"holds another campaign \(trials 4 there, 5 here\)"):
        run_campaign("standard", "oracle", trials=5, seed=3, trials_file=path, resume=True)
    with pytest.raises(ValueError, match=r"holds another campaign \(skill 'oracle' there, 'hold' here; seed 3 there, 0 here\)"):
        run_campaign("standard", "hold", trials=4, seed=0, trials_file=path, resume=True)
    with pytest.raises(ValueError, match=r"scenario_sha1 '[0-9a-f]+' there, '[0-9a-f]+' here; calibration 'exact' there, "
                                         r"'procedure' here"):
        TrialJournal(path, campaign_header(dataclasses.replace(load_scenario("standard"), calibration="procedure"),
                                           "oracle", 4, 3, {}, None, {}), resume=True)
    with pytest.raises(ValueError, match=r"skill_options \{\} there, \{\"use_radius\": false\} here"):
        TrialJournal(path, _header(skill_options={"use_radius": False}), resume=True)
    # another executor or worker count is the same campaign
    assert TrialJournal(path, _header(executor={"name": "dask", "workers": 8}), resume=True).finished == {}


def test_a_new_campaign_refuses_an_existing_trials_file_and_resume_needs_one(tmp_path):
    path = tmp_path / "c.trials.jsonl"
    with pytest.raises(ValueError, match=r"resume: no trials file '.*c.trials.jsonl' to continue"):
        run_campaign("standard", "oracle", trials=4, seed=3, trials_file=path, resume=True)
    with pytest.raises(ValueError, match="resume: expected a trials_file to continue, got None"):
        run_campaign("standard", "oracle", trials=4, seed=3, resume=True)
    path.write_text("old results\n")
    with pytest.raises(ValueError, match=r"exists \(an interrupted campaign\?\): continue it with --resume, or delete it"):
        run_campaign("standard", "oracle", trials=4, seed=3, trials_file=path)
    assert path.read_text() == "old results\n"  # untouched
    with pytest.raises(ValueError, match="is not a vismanip trials file"):
        run_campaign("standard", "oracle", trials=4, seed=3, trials_file=path, resume=True)


def test_a_last_line_cut_short_by_a_kill_is_dropped_and_the_file_stays_appendable(tmp_path):
    path = tmp_path / "c.trials.jsonl"
    with TrialJournal(path, _header()) as j:
        back = j.append({"index": 2, "seed": 3, "error_m": float("nan"), "q": (1, 2)})
    assert back["q"] == [1, 2] and back["error_m"] != back["error_m"]  # tuples read back as lists, NaN stays NaN
    with path.open("a") as f:
        f.write('{"index": 3, "seed": 3, "succ')  # killed mid-line
    with TrialJournal(path, _header(), resume=True) as j:
        assert list(j.finished) == [2]
        j.append({"index": 3, "seed": 3})
    assert [json.loads(x).get("index") for x in path.read_text().splitlines()] == [None, 2, 3]
    path.write_text(path.read_text() + '{"index": 9, "seed": 3}\n')
    with pytest.raises(ValueError, match=r"line 4 is no trial of this campaign \(index 9, seed 3\)"):
        TrialJournal(path, _header(), resume=True)


def test_the_trials_file_lies_beside_the_json_output():
    assert trials_file_for("out/oracle.json").as_posix() == "out/oracle.trials.jsonl"
    assert trials_file_for("out/results").as_posix() == "out/results.trials.jsonl"


def test_the_final_json_is_written_atomically(tmp_path, monkeypatch):
    """A failure while writing leaves the previous file whole and no temporary file behind."""
    path = write_json(tmp_path / "r.json", {"a": 1})
    assert json.loads(path.read_text()) == {"a": 1}

    def fail(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr("os.replace", fail)
    with pytest.raises(OSError, match="disk full"):
        write_json(path, {"a": 2})
    assert json.loads(path.read_text()) == {"a": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]
