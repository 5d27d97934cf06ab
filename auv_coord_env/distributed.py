"""Ray, kept to one place: a session helper and :func:`run_tasks` (the ``distributed`` extra).

* :func:`ray_session` - connect to Ray for the time of a ``with`` block: an existing
  connection is used as it is; ``"local"`` starts a private local instance (``num_cpus``
  CPUs, no dashboard, listening on 127.0.0.1 only) and shuts it down afterwards; ``"auto"`` or
  ``"HOST:PORT"`` joins a running cluster (``ray start --head``) and disconnects
  afterwards.  Usage-statistics reporting is switched off (``RAY_USAGE_STATS_ENABLED=0``)
  unless the caller set the variable.
* :func:`run_tasks` - ``[fn(item) for item in items]``, as Ray tasks when an address is
  given (or in local worker processes, ``workers``): the one function through which
  ``auv-coord benchmark`` and ``auv-coord robustness`` run their units of work (the
  policies of one scenario, one batch of episodes -> rows).  Results come back in the
  order of ``items``, so the rows, and the CSV, are those of the local run.
* :class:`LocalPool` - the spawned worker processes of ``workers`` > 1, kept open
  across several batches of work when the caller holds one.

``fn`` and the items are pickled (cloudpickle) to the workers: ``fn`` must be a
module-level function of a package the workers can import (``auv_coord_env`` installed
on every node), and the items plain data.  Nothing here is imported by the package
unless a run asks for Ray.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, TypeVar

__all__ = ["LOCAL", "LocalPool", "ray_session", "run_tasks"]

#: The address that starts a private local Ray instance.
LOCAL = "local"

T = TypeVar("T")
R = TypeVar("R")


def _import_ray() -> Any:
    try:
        import ray
    except ImportError as exc:
        raise ImportError(
            "Ray is not installed: pip install -e '.[distributed]' (after the CPU torch: "
            "pip install torch==2.13.0), or `make distributed`"
        ) from exc
    return ray


@contextlib.contextmanager
def _loopback_only(ray: Any) -> Iterator[None]:
    """A local instance on 127.0.0.1 only.  Ray replaces a 127.0.0.1 node address by the
    machine's own address and then listens there, unless it believes itself limited to one
    machine (``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, read by the processes it starts,
    and the constant of that name that this process read at import)."""
    from ray._private import ray_constants

    key = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
    saved_env, saved_flag = os.environ.get(key), ray_constants.ENABLE_RAY_CLUSTER
    os.environ[key] = "0"
    ray_constants.ENABLE_RAY_CLUSTER = False
    try:
        yield
    finally:
        ray_constants.ENABLE_RAY_CLUSTER = saved_flag
        if saved_env is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = saved_env


@contextlib.contextmanager
def ray_session(address: str | None = LOCAL, *, num_cpus: int | None = None
                ) -> Iterator[Any]:
    """Connect to Ray for the ``with`` block and yield the ``ray`` module.

    Parameters
    ----------
    address
        ``"local"`` (or None): start a private local instance; ``"auto"``: the cluster
        that ``ray start`` runs on this machine; ``"HOST:PORT"``: that cluster's head
        (GCS port, 6379 by default).  Ignored when this process is already connected.
    num_cpus
        CPUs of a local instance (default: all of the machine's); ignored otherwise.
    """
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    ray = _import_ray()
    if ray.is_initialized():
        yield ray
        return
    if num_cpus is not None and (isinstance(num_cpus, bool) or int(num_cpus) != num_cpus
                                 or num_cpus < 1):
        raise ValueError(f"num_cpus: expected an integer >= 1, got {num_cpus!r}")
    if address in (None, LOCAL):
        with _loopback_only(ray):
            ray.init(address="local", num_cpus=num_cpus, include_dashboard=False,
                     logging_level="WARNING", log_to_driver=False)
    else:
        if not isinstance(address, str) or not address.strip():
            raise ValueError(f"address: expected 'local', 'auto' or HOST:PORT, got {address!r}")
        ray.init(address=address, logging_level="WARNING", log_to_driver=False)
    try:
        yield ray
    finally:
        ray.shutdown()


def run_tasks(fn: Callable[[T], R], items: Iterable[T], address: str | None = None, *,
              num_cpus: int | None = None, workers: int = 1,
              on_result: Callable[[int, R], None] | None = None,
              pool: LocalPool | None = None) -> list[R]:
    """``[fn(item) for item in items]``; as one Ray task per item when ``address`` is given,
    or in ``workers`` local processes.

    Parameters
    ----------
    fn
        A module-level function (pickled by reference to the workers).
    items
        The units of work (pickled to the workers).
    address
        None: run on this machine (no Ray needed).  Otherwise a Ray address for
        :func:`ray_session` (``"local"``, ``"auto"``, ``"HOST:PORT"``).
    num_cpus
        CPUs of a local Ray instance (``address="local"``).
    workers
        Without ``address``: 1 runs the items here, one after the other; W > 1 runs
        them in W spawned processes of this machine (:class:`LocalPool`).
    on_result
        Called as ``on_result(index, result)`` for each result, in the order of
        ``items`` (e.g. a progress line).
    pool
        Without ``address``: a running :class:`LocalPool` to take the items (instead of
        ``workers``; a caller with more work to follow keeps its processes).

    Returns
    -------
    list
        The results in the order of ``items``.  A task that raises re-raises its
        exception here (Ray wraps it in a ``RayTaskError`` that is also an instance of
        the original exception class).
    """
    _check_workers(workers)
    if address is not None and (workers != 1 or pool is not None):
        raise ValueError(f"workers: local worker processes ({workers}) and a Ray address "
                         f"({address!r}) exclude each other; Ray places the tasks itself")
    work: Sequence[T] = list(items)
    out: list[R] = []
    if address is None and pool is None and (workers == 1 or len(work) <= 1):
        for i, item in enumerate(work):
            out.append(fn(item))
            if on_result is not None:
                on_result(i, out[-1])
        return out
    if address is None:
        if pool is not None:
            return pool.map(fn, work, on_result)
        with LocalPool(min(workers, len(work))) as own:
            return own.map(fn, work, on_result)
    with ray_session(address, num_cpus=num_cpus) as ray:
        remote = ray.remote(num_cpus=1)(fn)
        refs = [remote.remote(item) for item in work]
        for i, ref in enumerate(refs):
            out.append(ray.get(ref))
            if on_result is not None:
                on_result(i, out[-1])
    return out


def _check_workers(workers: object) -> None:
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers: expected an integer >= 1, got {workers!r}")


def _usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class LocalPool:
    """``workers`` spawned processes of this machine that take tasks until the pool closes.

    One pool can serve several batches of work (the benchmark's units, then its figures
    as each scenario completes), so the workers start and import once.  Each task is
    pickled with cloudpickle where installed (a learned policy's model holds closures
    that the standard pickle refuses; Ray pickles the same way; the learned policies'
    extra brings it, with gymnasium), else with pickle.  Spawned, not forked: a fork of
    a process whose torch or numba thread pools have started can hang.  If this process
    has imported torch, the workers use its torch thread count, at most the usable cores
    divided among the workers (W workers with a full thread pool each oversubscribe the
    cores: measured 3x slower on 2 cores).  Use it as a context manager: leaving the
    block waits for the submitted tasks, or cancels the queued ones on an exception.
    """

    def __init__(self, workers: int) -> None:
        import concurrent.futures
        import multiprocessing
        import sys

        _check_workers(workers)
        self.workers = workers
        self._pickle = _pickler()
        threads = None
        if "torch" in sys.modules:
            threads = max(1, min(int(sys.modules["torch"].get_num_threads()),
                                 _usable_cores() // workers))
        self._executor = concurrent.futures.ProcessPoolExecutor(
            max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker, initargs=(threads,))

    def submit(self, fn: Callable[[T], R], item: T) -> Callable[[], R]:
        """Queue ``fn(item)``; returns a function that waits for the result and gives it
        (or raises the task's exception)."""
        future = self._executor.submit(_call_pickled, self._pickle.dumps((fn, item)))
        return lambda: self._pickle.loads(future.result())

    def map(self, fn: Callable[[T], R], items: Iterable[T],
            on_result: Callable[[int, R], None] | None = None) -> list[R]:
        """``[fn(item) for item in items]`` in the workers, results (and ``on_result``
        calls) in order; tasks submitted from ``on_result`` queue behind these."""
        pending = [self.submit(fn, item) for item in items]
        out: list[R] = []
        for i, result in enumerate(pending):
            out.append(result())
            if on_result is not None:
                on_result(i, out[-1])
        return out

    def close(self, cancel: bool = False) -> None:
        """Stop the workers once their tasks are done (``cancel``: drop the queued ones)."""
        self._executor.shutdown(wait=True, cancel_futures=cancel)

    def __enter__(self) -> LocalPool:
        return self

    def __exit__(self, exc_type: Any, *exc: Any) -> None:
        self.close(cancel=exc_type is not None)


def _init_worker(threads: int | None) -> None:
    from multiprocessing import util

    # the lowest exit priority: after multiprocessing's own clean-up at the worker's end
    util.Finalize(None, _end_worker, exitpriority=-100)
    if threads is not None:
        import torch

        torch.set_num_threads(threads)


def _end_worker() -> None:
    """A pool worker's last step: its atexit handlers, flushed streams, then ``os._exit``.
    The interpreter teardown it skips takes ~1 s with torch and numba loaded, and the
    pool's ``shutdown`` waits for it; the pool reads no exit status of its workers (a
    broken worker is found by its process ending, not by its status).  Skipped with the
    teardown: ``threading``'s own exit hooks, so a task must not leave non-daemon
    threads or executors running; and the exit status is 0 even where the worker loop
    itself failed (multiprocessing has printed that traceback by then)."""
    import atexit
    import sys

    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):
            pass
    os._exit(0)


def _pickler() -> Any:
    try:
        import cloudpickle
    except ImportError:
        import pickle as cloudpickle
    return cloudpickle


def _call_pickled(payload: bytes) -> bytes:
    cloudpickle = _pickler()
    fn, item = cloudpickle.loads(payload)
    return bytes(cloudpickle.dumps(fn(item)))
