"""Independent jobs on a process pool (or Ray), results streamed back, and a prompt stop on Ctrl-C.

``letac evaluate`` (suite trials) and ``letac collect`` (data set trials) both fan out jobs that
write their own results atomically, so a job cut off half way loses only itself. What they need
from a pool is therefore: results as they finish, and on Ctrl-C (or any error) the queued jobs
cancelled and the jobs in flight ended at once, not run to completion. The standard pool waits
for every queued job when its ``with`` block exits on an exception, and its workers share the
terminal's SIGINT (each prints a traceback); here the workers ignore SIGINT and the parent ends
them, so the command stops within about a second whatever the queue holds.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from multiprocessing.context import BaseContext
from typing import TypeVar

from letac.errors import ConfigError
from letac.ray_cluster import connect_ray

__all__ = ["resolve_workers", "run_jobs"]

J = TypeVar("J")
R = TypeVar("R")


def resolve_workers(workers: int) -> int:
    """Processes for ``--workers`` (one meaning on every command): 0 = one per CPU this process
    may run on, 1 = serial in this process, N = N; negative values are refused."""
    if workers < 0:
        raise ConfigError(f"--workers must be 0 (one per CPU), 1 (serial) or more, got {workers}")
    if workers > 0:
        return workers
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # not on Linux
        return max(os.cpu_count() or 1, 1)


def _ignore_sigint() -> None:
    """Pool worker initializer: Ctrl-C is the parent's to handle (it ends the workers)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_jobs(
    fn: Callable[[J], R],
    jobs: Sequence[J],
    on_result: Callable[[J, R], None],
    *,
    workers: int,
    mp_context: BaseContext | None = None,
    ray_address: str | None = None,
) -> None:
    """Run ``fn(job)`` for every job; call ``on_result(job, result)`` in this process as each ends.

    ``workers`` processes (1, or a single job: in this process, no pool); ``ray_address``: as Ray
    tasks instead (``fn`` and the jobs must pickle). Results arrive in completion order. On any
    exception, KeyboardInterrupt included, queued jobs are cancelled, running ones are ended
    (pool workers terminated, Ray tasks force-cancelled) and the exception propagates.
    """
    if ray_address is not None:
        _run_on_ray(fn, jobs, on_result, ray_address)
    elif workers <= 1 or len(jobs) <= 1:
        for job in jobs:
            on_result(job, fn(job))
    else:
        _run_on_pool(fn, jobs, on_result, min(workers, len(jobs)), mp_context)


def _run_on_pool(
    fn: Callable[[J], R],
    jobs: Sequence[J],
    on_result: Callable[[J, R], None],
    workers: int,
    mp_context: BaseContext | None,
) -> None:
    before = set(multiprocessing.active_children())
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=mp_context, initializer=_ignore_sigint)
    try:
        pending: dict[Future[R], J] = {pool.submit(fn, job): job for job in jobs}
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                on_result(pending.pop(fut), fut.result())
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        # The workers this call started (the pool offers no public handle on them); ending them
        # loses only the jobs in flight, whose outputs are written atomically by ``fn``.
        for proc in set(multiprocessing.active_children()) - before:
            proc.terminate()
        for proc in set(multiprocessing.active_children()) - before:
            proc.join(timeout=2.0)
        raise
    pool.shutdown(wait=True)


def _run_on_ray(
    fn: Callable[[J], R], jobs: Sequence[J], on_result: Callable[[J, R], None], address: str
) -> None:
    ray = connect_ray(address)
    remote = ray.remote(fn)
    refs = {remote.remote(job): job for job in jobs}
    try:
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1)
            for ref in ready:
                job = refs.pop(ref)
                on_result(job, ray.get(ref))
    except BaseException:
        for ref in refs:
            ray.cancel(ref, force=True)
        raise
