"""``distributed.run_tasks`` without Ray: here, or in local worker processes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv_coord_env.distributed import run_tasks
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
