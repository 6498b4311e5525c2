"""Where trials run: this process, a local process pool, or a Dask distributed cluster.

Each executor applies one trial function to every task and yields the results in the order they
finish; the function and its inputs are the same everywhere, so the results do not depend on the
executor. `bench` runs `trial.run_trial` on `TrialSpec`s; `campaign` flies closed-loop trials. A
function for a pool or a cluster must be picklable (a module-level function, or a partial of one).
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Callable, Iterable, Iterator, TypeVar

from tigris_companion.bench.trial import run_trial, warm_up
from tigris_companion.errors import ExitCode, TigrisError

Task = TypeVar("Task")
Result = TypeVar("Result")


class ClusterError(TigrisError):
    """The Dask scheduler could not be reached, or `distributed` is not installed."""

    exit_code = ExitCode.FAILURE

    def __init__(self, address: str, reason: str):
        self.address = address
        self.reason = reason
        super().__init__(f"cluster {address}: {reason}")


def run_serial(specs: Iterable[Task], fn: Callable[[Task], Result] = run_trial) -> Iterator[Result]:
    for spec in specs:
        yield fn(spec)


PARENT_POLL_S = 1.0  # how often a pool worker looks whether the process that started it is alive [s]


def _exit_with_parent(parent_pid: int) -> None:
    """A pool worker's initializer: end the worker once its parent is gone (killed, or stopped by SIGTERM,
    which ends it without shutting the pool down), instead of flying trials nobody will read."""
    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _pool(jobs: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_exit_with_parent, initargs=(os.getpid(),))


def run_pool(specs: list[Task], jobs: int, fn: Callable[[Task], Result] = run_trial,
             warm: Callable[[Task], None] | None = warm_up) -> Iterator[Result]:
    """`jobs` worker processes (spawned, one trial each at a time); at most `jobs` trials in flight.
    A worker ends itself when this process is gone."""
    if specs and warm is not None:
        # Compile into the cache in a process of its own: the workers then load the kernels instead
        # of each compiling them (about 15 s and 200 MB each), and the caller's own process stays small.
        with _pool(1) as pool:
            pool.submit(warm, specs[0]).result()
    with _pool(jobs) as pool:
        queue = list(reversed(specs))
        running = set()
        try:
            while queue or running:
                while queue and len(running) < jobs:
                    running.add(pool.submit(fn, queue.pop()))
                finished, running = wait(running, return_when=FIRST_COMPLETED)
                for future in finished:
                    yield future.result()
        finally:
            for future in running:
                future.cancel()


def run_cluster(specs: list[Task], address: str, connect_timeout_s: float = 30.0,
                fn: Callable[[Task], Result] = run_trial) -> Iterator[Result]:
    """Hand the trials to the Dask distributed scheduler at `address` (e.g. tcp://10.0.0.5:8786)."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ClusterError(address, "the 'distributed' package is not installed (pip install 'tigris-companion[cluster]')") from None
    try:
        client = Client(address, timeout=connect_timeout_s)
    except (OSError, TimeoutError) as err:
        raise ClusterError(address, f"cannot connect: {err}") from None
    try:
        # pure=False: a trial is timed, so two equal specs are two runs, never a cached result.
        futures = client.map(fn, specs, pure=False)
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            client.cancel(futures)
    finally:
        client.close()


def run_all(specs: list[Task], jobs: int = 1, cluster: str | None = None, cluster_timeout_s: float = 30.0,
            fn: Callable[[Task], Result] = run_trial, warm: Callable[[Task], None] | None = warm_up) -> Iterator[Result]:
    """The executor the options ask for: the cluster at `cluster`, else `jobs` local processes, else this one."""
    if cluster is not None:
        return run_cluster(specs, cluster, cluster_timeout_s, fn)
    if jobs > 1:
        return run_pool(specs, jobs, fn, warm)
    return run_serial(specs, fn)


def drain(results: Iterator[Result], consume: Callable[[Result], None]) -> None:
    """Hand each result to `consume` as it arrives; close the executor (cancelling the rest) however it ends."""
    try:
        for result in results:
            consume(result)
    finally:
        close = getattr(results, "close", None)
        if close is not None:
            close()
