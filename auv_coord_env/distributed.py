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

__all__ = ["LOCAL", "ray_session", "run_tasks"]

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
              on_result: Callable[[int, R], None] | None = None) -> list[R]:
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
        them in W spawned processes of this machine (:func:`_run_local_pool`).
    on_result
        Called as ``on_result(index, result)`` for each result, in the order of
        ``items`` (e.g. a progress line).

    Returns
    -------
    list
        The results in the order of ``items``.  A task that raises re-raises its
        exception here (Ray wraps it in a ``RayTaskError`` that is also an instance of
        the original exception class).
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers: expected an integer >= 1, got {workers!r}")
    if address is not None and workers != 1:
        raise ValueError(f"workers: local worker processes ({workers}) and a Ray address "
                         f"({address!r}) exclude each other; Ray places the tasks itself")
    work: Sequence[T] = list(items)
    out: list[R] = []
    if address is None and (workers == 1 or len(work) <= 1):
        for i, item in enumerate(work):
            out.append(fn(item))
            if on_result is not None:
                on_result(i, out[-1])
        return out
    if address is None:
        return _run_local_pool(fn, work, workers, on_result)
    with ray_session(address, num_cpus=num_cpus) as ray:
        remote = ray.remote(num_cpus=1)(fn)
        refs = [remote.remote(item) for item in work]
        for i, ref in enumerate(refs):
            out.append(ray.get(ref))
            if on_result is not None:
                on_result(i, out[-1])
    return out


def _run_local_pool(fn: Callable[[T], R], work: Sequence[T], workers: int,
                    on_result: Callable[[int, R], None] | None) -> list[R]:
    """The items in ``workers`` spawned processes (``concurrent.futures``), results in
    order.  Each item is pickled with cloudpickle where installed (a learned policy's
    model holds closures that the standard pickle refuses; Ray pickles the same way; the
    learned policies' extra brings it, with gymnasium), else with pickle.  Spawned, not
    forked: a fork of a process whose torch or numba thread pools have started can hang.
    The workers use the torch thread count of this process, if it has imported torch.
    """
    import concurrent.futures
    import multiprocessing
    import sys

    cloudpickle = _pickler()
    threads = None
    if "torch" in sys.modules:
        threads = int(sys.modules["torch"].get_num_threads())
    ctx = multiprocessing.get_context("spawn")
    out: list[R] = []
    with concurrent.futures.ProcessPoolExecutor(
            max_workers=min(workers, len(work)), mp_context=ctx,
            initializer=_init_worker, initargs=(threads,)) as pool:
        futures = [pool.submit(_call_pickled, cloudpickle.dumps((fn, item))) for item in work]
        for i, fut in enumerate(futures):
            out.append(cloudpickle.loads(fut.result()))
            if on_result is not None:
                on_result(i, out[-1])
    return out


def _init_worker(threads: int | None) -> None:
    if threads is not None:
        import torch

        torch.set_num_threads(threads)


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
