"""Executors: where a campaign's trials run (this process, local worker processes, a Dask cluster).

A campaign hands an executor a *job* and the trial indices still to run; the executor yields each
trial's result as soon as it has it (in the order they finish) and, when the caller stops early
(Ctrl-C, an exception, closing the iterator), stops its workers: the trials in progress are
abandoned, those already yielded are the caller's to keep.

A job (:class:`TrialJob`) is a picklable callable ``job(indices) -> list[result]`` that runs a
batch of trials in a worker, reusing that worker's lab (built on its first batch, see
:func:`vismanip.bench.campaign._worker`), and ``job.run_here(indices)``, an iterator over the
same trials in this process with a lab of its own, closed at the end.

=========  ================================================================================
executor   runs the batches
=========  ================================================================================
local      ``workers = 1``: in this process, one trial after another; ``workers > 1``: a pool
           of spawned processes (:class:`concurrent.futures.ProcessPoolExecutor`)
dask       Dask distributed tasks: on a local cluster bound to 127.0.0.1 (``n_workers =
           workers``, one thread each) or, with ``scheduler``, on the cluster that scheduler runs
=========  ================================================================================
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import multiprocessing as mp
import signal
import threading
from abc import ABC, abstractmethod
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, Protocol

__all__ = ["EXECUTORS", "DaskExecutor", "Executor", "LocalExecutor", "TrialJob", "batches", "make_executor"]

log = logging.getLogger(__name__)

EXECUTORS = ("local", "dask")


class TrialJob(Protocol):
    """What an executor runs (see the module doc)."""

    def __call__(self, indices: list[int]) -> list[Any]: ...

    def run_here(self, indices: Sequence[int]) -> Iterator[Any]: ...


def batches(indices: Sequence[int], batch_size: int) -> list[list[int]]:
    """``indices`` cut into consecutive batches of ``batch_size`` (the last one shorter)."""
    if batch_size < 1:
        raise ValueError(f"batch_size: expected an integer >= 1, got {batch_size!r}")
    ix = list(indices)
    return [ix[i:i + batch_size] for i in range(0, len(ix), batch_size)]


class Executor(ABC):
    """Runs a campaign's trials (see the module doc)."""

    name: str = ""

    @property
    @abstractmethod
    def workers(self) -> int:
        """How many trials run at once."""

    @abstractmethod
    def run(self, job: TrialJob, indices: Sequence[int], batch_size: int = 1) -> Iterator[Any]:
        """The results of ``job`` on ``indices`` (batches of ``batch_size`` per task), as they finish."""

    def as_dict(self) -> dict[str, Any]:
        """What a campaign's JSON and trials file record of the executor."""
        return {"name": self.name, "workers": self.workers}

    def __enter__(self) -> Executor:
        """Keep what the executor starts (its workers) from one :meth:`run` to the next, where it can."""
        return self

    def __exit__(self, *exc) -> None:
        return None


def _ignore_sigint() -> None:
    # Ctrl-C reaches the whole process group: the campaign's process stops the workers itself
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """SIGINT ignored while processes are started (a child started with SIGINT ignored keeps
    ignoring it: Python installs its KeyboardInterrupt handler only over the default)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class LocalExecutor(Executor):
    """This process (``workers = 1``) or a pool of ``workers`` spawned processes."""

    name = "local"

    def __init__(self, workers: int = 1) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers: expected an integer >= 1, got {workers!r}")
        self._workers = workers

    @property
    def workers(self) -> int:
        return self._workers

    def run(self, job: TrialJob, indices: Sequence[int], batch_size: int = 1) -> Iterator[Any]:
        if not indices:
            return
        if self._workers == 1:
            yield from job.run_here(indices)
            return
        pool = ProcessPoolExecutor(max_workers=self._workers, mp_context=mp.get_context("spawn"),
                                   initializer=_ignore_sigint)
        futures = []
        try:
            futures = [pool.submit(job, b) for b in batches(indices, batch_size)]
            for fut in as_completed(futures):
                yield from fut.result()
        except BaseException:
            for fut in futures:
                fut.cancel()
            # the trials in progress are abandoned: stop their processes rather than wait for them
            for proc in list((getattr(pool, "_processes", None) or {}).values()):
                proc.terminate()
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)


class DaskExecutor(Executor):
    """Dask distributed tasks, one batch of trials each.

    Parameters
    ----------
    workers : the local cluster's worker processes (one thread each); ignored with ``scheduler``.
    scheduler : the address of a running Dask scheduler (``tcp://HOST:PORT``); None: a local
        cluster on the loopback interface (127.0.0.1), started for the campaign and closed after.
    timeout_s : how long to wait for the scheduler and its first worker, s.

    Each worker builds the lab once and keeps it for its later batches (a per-thread cache in
    the worker process); its ``vismanip`` must be the version of this process (the same trials).
    Used as a context manager, the executor keeps its cluster (and client) from one :meth:`run`
    to the next (several campaigns, e.g. the leaderboard); otherwise each run starts and closes it.
    """

    name = "dask"

    def __init__(self, workers: int = 1, scheduler: str | None = None, timeout_s: float = 60.0) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers: expected an integer >= 1, got {workers!r}")
        if scheduler is not None and (not isinstance(scheduler, str) or "://" not in scheduler):
            raise ValueError(f"scheduler: expected an address like 'tcp://HOST:PORT', got {scheduler!r}")
        if not timeout_s > 0:
            raise ValueError(f"timeout_s: expected > 0 s, got {timeout_s!r}")
        if importlib.util.find_spec("distributed") is None:
            raise ValueError("executor 'dask': needs dask.distributed, which is not installed "
                             "(pip install 'vismanip[cluster]')")
        self._workers = workers
        self.scheduler = scheduler
        self.timeout_s = float(timeout_s)
        self._cluster_workers: int | None = None
        self._kept = None  # (cluster, client) while used as a context manager

    def __enter__(self) -> DaskExecutor:
        import distributed  # noqa: F401  (configures its loggers on import)

        with _dask_logs_quiet() if not log.isEnabledFor(logging.DEBUG) else contextlib.nullcontext():
            self._kept = self._connect()
        return self

    def __exit__(self, *exc) -> None:
        kept, self._kept = self._kept, None
        if kept is not None:
            with _dask_logs_quiet() if not log.isEnabledFor(logging.DEBUG) else contextlib.nullcontext():
                _close(*kept)

    @property
    def workers(self) -> int:
        return self._cluster_workers if self._cluster_workers is not None else self._workers

    def as_dict(self) -> dict[str, Any]:
        return {**super().as_dict(), "scheduler": self.scheduler or "local cluster (127.0.0.1)"}

    def _connect(self):
        from dask.distributed import Client, LocalCluster

        if self.scheduler is None:
            with _sigint_ignored():  # inherited by the worker processes: Ctrl-C is this process's to handle
                cluster = LocalCluster(n_workers=self._workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address=None, silence_logs=logging.ERROR)
            return cluster, Client(cluster, timeout=self.timeout_s)
        try:
            client = Client(self.scheduler, timeout=self.timeout_s)
        except (OSError, TimeoutError) as exc:
            raise ValueError(f"scheduler: cannot reach the Dask scheduler at {self.scheduler!r}: {exc}") from None
        return None, client

    def run(self, job: TrialJob, indices: Sequence[int], batch_size: int = 1) -> Iterator[Any]:
        if not indices:
            return
        import distributed  # noqa: F401  (configures its loggers on import: before they are quietened)

        quiet = contextlib.nullcontext() if log.isEnabledFor(logging.DEBUG) else _dask_logs_quiet()
        with quiet:
            yield from self._run(job, indices, batch_size)

    def _run(self, job: TrialJob, indices: Sequence[int], batch_size: int) -> Iterator[Any]:
        from dask.distributed import as_completed as dask_as_completed

        cluster, client = self._kept or self._connect()
        futures = []
        try:
            client.wait_for_workers(1, timeout=self.timeout_s)
            self._cluster_workers = len(client.scheduler_info()["workers"])
            log.info("dask: %d workers at %s", self._cluster_workers, client.scheduler.address)
            # the job (scenario, calibration, options) goes to the cluster once, not once per task
            [job_data] = client.scatter([job], broadcast=False, hash=False)
            futures = [client.submit(_run_batch, job_data, b, pure=False) for b in batches(indices, batch_size)]
            for fut in dask_as_completed(futures):
                yield from fut.result()
        except BaseException:
            if futures:
                client.cancel(futures, force=True)
            raise
        finally:
            if self._kept is None:
                _close(cluster, client)


def _close(cluster, client) -> None:
    client.close()
    if cluster is not None:
        cluster.close()


@contextlib.contextmanager
def _dask_logs_quiet() -> Iterator[None]:
    """Dask's own INFO lines (workers registered, keys cancelled) hidden while a campaign runs."""
    logger = logging.getLogger("distributed")
    level = logger.level
    logger.setLevel(max(level, logging.WARNING))
    try:
        yield
    finally:
        logger.setLevel(level)


def _run_batch(job: TrialJob, indices: list[int]) -> list[Any]:
    """A Dask task: one batch of ``job``."""
    return job(indices)


def make_executor(name: str, workers: int = 1, scheduler: str | None = None) -> Executor:
    """The executor called ``name`` (one of :data:`EXECUTORS`); ``scheduler`` only with ``dask``."""
    if name == "local":
        if scheduler is not None:
            raise ValueError(f"scheduler: only with the 'dask' executor, got {scheduler!r} with 'local'")
        return LocalExecutor(workers)
    if name == "dask":
        return DaskExecutor(workers, scheduler)
    raise ValueError(f"executor: expected one of {', '.join(EXECUTORS)}, got {name!r}")
