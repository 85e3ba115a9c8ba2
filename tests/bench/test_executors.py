"""Executors (issue 17): a Dask cluster gives the same trials as this process, trial for trial."""

import pytest

from vismanip.bench.campaign import run_campaign
from vismanip.bench.executors import DaskExecutor, LocalExecutor, batches, make_executor
from vismanip.commands._common import to_jsonable


def comparable(result) -> dict:
    """A campaign's JSON without the fields that measure wall time or say where it ran."""
    d = to_jsonable(result.as_dict())
    for k in ("wall_s", "timing_medians", "executor", "workers"):
        d.pop(k)
    d["per_trial"] = [{k: v for k, v in t.items() if k != "wall_s"} for t in d["per_trial"]]
    return d


@pytest.mark.sim
@pytest.mark.slow
def test_a_dask_cluster_on_the_loopback_gives_the_same_trials_as_one_process():
    """A cluster started apart (what ``--scheduler tcp://HOST:PORT`` joins), two workers."""
    from dask.distributed import LocalCluster

    here = run_campaign("standard", "oracle", trials=3, seed=11)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        there = run_campaign("standard", "oracle", trials=3, seed=11, executor="dask", scheduler=cluster.scheduler_address)
    assert there.executor == {"name": "dask", "workers": 2, "scheduler": cluster.scheduler_address}
    assert there.workers == 2
    assert comparable(there) == comparable(here)
    assert [t.task for t in there.per_trial] == [t.task for t in here.per_trial]


def test_executor_choices_and_bad_values_are_named():
    assert isinstance(make_executor("local", 3), LocalExecutor) and make_executor("local", 3).workers == 3
    assert isinstance(make_executor("dask", 2, "tcp://127.0.0.1:8786"), DaskExecutor)
    with pytest.raises(ValueError, match="executor: expected one of local, dask, got 'ray'"):
        make_executor("ray")
    with pytest.raises(ValueError, match="scheduler: only with the 'dask' executor, got 'tcp://h:1' with 'local'"):
        make_executor("local", 1, "tcp://h:1")
    with pytest.raises(ValueError, match="scheduler: expected an address like 'tcp://HOST:PORT', got 'h:1'"):
        make_executor("dask", 1, "h:1")
    with pytest.raises(ValueError, match="workers: expected an integer >= 1, got 0"):
        make_executor("dask", 0)
    with pytest.raises(ValueError, match="scheduler: cannot reach the Dask scheduler at 'tcp://127.0.0.1:9'"):
        list(DaskExecutor(1, "tcp://127.0.0.1:9", timeout_s=1.0).run(lambda b: b, [0]))


def test_batches():
    assert batches(range(7), 3) == [[0, 1, 2], [3, 4, 5], [6]]
    assert batches([4, 9], 5) == [[4, 9]]
    with pytest.raises(ValueError, match="batch_size: expected an integer >= 1, got 0"):
        batches([1], 0)
