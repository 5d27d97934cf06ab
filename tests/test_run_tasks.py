"""``distributed.run_tasks`` without Ray: here, or in local worker processes."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

from auv_coord_env.distributed import LocalPool, run_tasks
from auv_coord_env.streams import WorldStreams


def test_worker_processes_return_the_results_in_order():
    seen = []
    out = run_tasks(math.factorial, [5, 3, 7, 1], workers=2,
                    on_result=lambda i, r: seen.append((i, r)))
    assert out == [120, 6, 5040, 1]
    assert seen == list(enumerate(out))
    assert run_tasks(math.factorial, [5, 3], workers=1) == [120, 6]


def test_a_failing_task_raises_here():
    with pytest.raises(ValueError):
        run_tasks(math.factorial, [3, -1], workers=2)


@pytest.mark.parametrize("workers", [0, -1, 1.5, True])
def test_bad_worker_counts_are_refused(workers):
    with pytest.raises(ValueError, match="workers"):
        run_tasks(math.factorial, [1], workers=workers)


def test_workers_and_a_ray_address_exclude_each_other():
    with pytest.raises(ValueError, match="workers"):
        run_tasks(math.factorial, [1], "local", workers=2)


def test_one_pool_serves_several_batches_and_tasks_queued_from_a_result():
    """The benchmark's pattern: the units through ``run_tasks(pool=...)``, a follow-up
    task queued from ``on_result`` (a scenario's figures), then more work, one pool."""
    later = {}
    with LocalPool(2) as pool:
        first = run_tasks(math.factorial, [4, 5, 6], pool=pool,
                          on_result=lambda i, r: later.setdefault(i, pool.submit(math.isqrt, r)))
        assert first == [24, 120, 720]
        assert [later[i]() for i in range(3)] == [4, 10, 26]
        assert pool.map(abs, [-3, 2]) == [3, 2]
    with LocalPool(1) as idle, pytest.raises(ValueError, match="workers"):
        run_tasks(math.factorial, [1], "local", pool=idle)


def _note_at_exit(path: str) -> int:
    import atexit
    import os
    from pathlib import Path

    atexit.register(Path(path).write_text, "ran")
    return os.getpid()


def test_pool_workers_run_their_atexit_handlers_before_the_quick_exit(tmp_path):
    """A worker ends with ``os._exit`` (no interpreter teardown, ``_end_worker``): its
    atexit handlers must still run first (the quick exit itself is timed in
    benchmarks/RESULTS.md, not here)."""
    paths = [str(tmp_path / f"w{i}") for i in range(2)]
    with LocalPool(2) as pool:
        pids = pool.map(_note_at_exit, paths)
    assert os.getpid() not in pids  # they ran in the pool's workers
    assert [Path(p).read_text() for p in paths] == ["ran", "ran"]


def test_pool_workers_share_the_cores_among_their_torch_threads():
    """W workers with this process's torch pool each would oversubscribe the cores (3x
    slower, measured): a worker gets at most usable cores // W threads."""
    torch = pytest.importorskip("torch")
    pytest.importorskip("cloudpickle")  # the lambda below is pickled by value
    from auv_coord_env.distributed import _usable_cores

    saved = torch.get_num_threads()
    torch.set_num_threads(8)
    try:
        with LocalPool(2) as pool:
            got = pool.map(lambda _: __import__("torch").get_num_threads(), [0, 1])
    finally:
        torch.set_num_threads(saved)
    assert got == [max(1, min(8, _usable_cores() // 2))] * 2


@pytest.mark.parametrize("shape", [(4,), (4, 3), (4, 3, 2), (4, 0)])
def test_world_streams_draw_what_each_generator_draws(shape):
    """Row b of a per-world draw is what world b's generator alone draws, for every
    kind of draw and shape (the in-place fill must consume the streams the same way)."""
    streams = WorldStreams([np.random.default_rng(s) for s in range(4)])
    alone = [np.random.default_rng(s) for s in range(4)]
    for _ in range(3):  # interleaved kinds, so a stream offset would show
        np.testing.assert_array_equal(streams.random(shape),
                                      np.stack([g.random(shape[1:]) for g in alone]))
        np.testing.assert_array_equal(streams.standard_normal(shape),
                                      np.stack([g.standard_normal(shape[1:]) for g in alone]))
        np.testing.assert_array_equal(streams.integers(0, 3, shape),
                                      np.stack([g.integers(0, 3, size=shape[1:]) for g in alone]))
        np.testing.assert_array_equal(streams.uniform(-1.0, 2.0, shape),
                                      np.stack([g.uniform(-1.0, 2.0, shape[1:]) for g in alone]))
    with pytest.raises(ValueError, match="size"):
        streams.random((3, 2))
