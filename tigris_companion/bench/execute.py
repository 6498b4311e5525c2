"""Where trials run: this process, a local process pool, or a Dask distributed cluster.

Each executor yields `TrialResult`s in the order they finish; the trial function and its inputs
are the same everywhere, so the results do not depend on the executor.
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Iterable, Iterator

from tigris_companion.bench.trial import TrialResult, TrialSpec, run_trial, warm_up
from tigris_companion.errors import ExitCode, TigrisError


class ClusterError(TigrisError):
    """The Dask scheduler could not be reached, or `distributed` is not installed."""

    exit_code = ExitCode.FAILURE

    def __init__(self, address: str, reason: str):
        self.address = address
        self.reason = reason
        super().__init__(f"cluster {address}: {reason}")


def run_serial(specs: Iterable[TrialSpec]) -> Iterator[TrialResult]:
    for spec in specs:
        yield run_trial(spec)


def run_pool(specs: list[TrialSpec], jobs: int) -> Iterator[TrialResult]:
    """`jobs` worker processes (spawned, one trial each at a time); at most `jobs` trials in flight."""
    context = multiprocessing.get_context("spawn")
    if specs:
        # Compile into the cache in a process of its own: the workers then load the kernels instead
        # of each compiling them (about 15 s and 200 MB each), and the bench's own process stays small.
        with ProcessPoolExecutor(max_workers=1, mp_context=context) as warm:
            warm.submit(warm_up, specs[0]).result()
    with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
        queue = list(reversed(specs))
        running = set()
        try:
            while queue or running:
                while queue and len(running) < jobs:
                    running.add(pool.submit(run_trial, queue.pop()))
                finished, running = wait(running, return_when=FIRST_COMPLETED)
                for future in finished:
                    yield future.result()
        finally:
            for future in running:
                future.cancel()


def run_cluster(specs: list[TrialSpec], address: str, connect_timeout_s: float = 30.0) -> Iterator[TrialResult]:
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
        futures = client.map(run_trial, specs, pure=False)
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            client.cancel(futures)
    finally:
        client.close()
