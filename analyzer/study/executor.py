"""Where a study's runs execute: a local process pool, or a Dask distributed cluster.

Both take :class:`~shoal.analyzer.study.engines.Task` objects and yield ``(task, outcome)`` as
runs finish (:func:`~shoal.analyzer.study.engines.execute` never raises, so one failed run never
stops the others).

- :class:`LocalPool` (default): ``jobs`` worker processes (``spawn``: no Zenoh or numba state is
  inherited from the study's process). A worker lives for the whole study, so its imports and
  compiled kernels stay warm from run to run — with the in-process engine, the per-run start-up
  is building the model, not starting Python. Each worker dies with the study process
  (``PR_SET_PDEATHSIG``), and takes its bus run with it, so a killed study leaves nothing
  running that could write into a run folder after a resume.
- :class:`DaskPool` (``--dask tcp://HOST:8786``): ``distributed.Client.submit`` per run; the
  worker runs it in a temporary folder and only the result and tick table come back (no shared
  filesystem needed). Each bus run on a worker has its own loopback bus. Chosen because Dask's
  scheduler already does what a study needs across machines (queueing, worker loss, retries)
  with a plain ``submit``/``as_completed`` API.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any

from shoal.analyzer.study.engines import Task, execute
from shoal.signals import die_with_parent


class LocalPool:
    """``jobs`` local worker processes, at most ``jobs`` runs in flight.

    The workers start with the first :meth:`map` and stay until :meth:`close`, so successive
    batches (an evolution's generations) reuse warm workers.
    """

    def __init__(self, jobs: int) -> None:
        self.jobs = max(1, int(jobs))
        self._pool: ProcessPoolExecutor | None = None

    def map(self, tasks: Iterable[Task]) -> Iterator[tuple[Task, dict[str, Any]]]:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(self.jobs,
                                             mp_context=multiprocessing.get_context("spawn"),
                                             initializer=die_with_parent)
        pending = list(tasks)
        pending.reverse()
        running: dict[Any, Task] = {}
        while pending or running:
            while pending and len(running) < self.jobs:
                task = pending.pop()
                running[self._pool.submit(execute, task)] = task
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                yield running.pop(future), future.result()

    def close(self) -> None:
        """Stop the workers (runs still queued are cancelled)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskPool:
    """Runs submitted to the Dask scheduler at ``address`` (``tcp://HOST:8786``)."""

    def __init__(self, address: str, *, client: Any = None) -> None:
        from distributed import Client

        self.client = client or Client(address, timeout="30s")
        self.jobs = sum(w.get("nthreads", 1) for w in
                        self.client.scheduler_info()["workers"].values()) or 1

    def map(self, tasks: Iterable[Task]) -> Iterator[tuple[Task, dict[str, Any]]]:
        from distributed import as_completed

        futures = {}
        for task in tasks:
            remote = Task(**{**task.__dict__, "run_dir": None})
            futures[self.client.submit(execute, remote, pure=False,
                                       key=f"shoal-run-{task.key}")] = task
        for future in as_completed(futures):
            yield futures[future], future.result()

    def close(self) -> None:
        self.client.close()
