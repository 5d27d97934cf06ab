"""The fused numba step (``auv_coord_env.envs.fused``) against the numpy path.

``FleetCore`` takes the fused path for fault-free configs when numba is installed
(``backend="auto"``); the numpy path is the reference.  Both must give the same
observations, rewards, flags and infos, through resets, truncations and
terminations.  Tolerance 1e-12 (the observations are in practice bit-identical; the
neighbour sums of z_tilde / pitch error may differ in the last bit where numpy
uses BLAS).  Tests that need numba skip without it; the fallback is tested by
switching the backend, and by pretending numba is absent.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from auv_coord_env.envs import fused as fast_step
from auv_coord_env.envs.config import EnvConfig
from auv_coord_env.envs.core import FleetCore
from auv_coord_env.envs.pettingzoo_env import parallel_env
from auv_coord_env.envs.vector_env import FleetVectorEnv

TOL = {"rtol": 1e-12, "atol": 1e-12}

needs_numba = pytest.mark.skipif(not fast_step.NUMBA_AVAILABLE, reason="numba not installed")


def _close(a, b, what=""):
    np.testing.assert_allclose(a, b, err_msg=what, **TOL)


def _same_info(i1, i2, what=""):
    """Info dicts (nested dicts / arrays / floats / None / str) equal to 1e-12."""
    assert type(i1) is type(i2) or (np.isscalar(i1) and np.isscalar(i2)), (what, i1, i2)
    if isinstance(i1, dict):
        assert i1.keys() == i2.keys(), what
        for k in i1:
            _same_info(i1[k], i2[k], f"{what}[{k!r}]")
    elif isinstance(i1, np.ndarray) and i1.dtype == object:
        assert i1.shape == i2.shape, what
        for k, (a, b) in enumerate(zip(i1.ravel(), i2.ravel())):
            if a is None or isinstance(a, str):
                assert a == b, (what, k)
            else:
                _same_info(a, b, f"{what}[{k}]")
    elif isinstance(i1, (np.ndarray, float)) and not isinstance(i1, bool):
        _close(i1, i2, what)
    else:
        assert i1 == i2, what


def _pair(**config):
    """Two parallel envs of the same config: (fused, numpy)."""
    fast, ref = parallel_env(**config), parallel_env(**config)
    assert fast.core.set_backend("numba") == "numba"
    assert ref.core.set_backend("numpy") == "numpy"
    return fast, ref


def _run_parallel_pair(fast, ref, steps: int, seed: int, scale: float = 1.0) -> dict:
    rng = np.random.default_rng(seed)
    o1, i1 = fast.reset(seed=seed)
    o2, i2 = ref.reset(seed=seed)
    seen = {"resets": 0, "terminated": 0, "truncated": 0}
    for k in range(steps):
        if not fast.agents:
            assert not ref.agents
            o1, i1 = fast.reset()
            o2, i2 = ref.reset()
            seen["resets"] += 1
        for a in o1:
            _close(o1[a], o2[a], f"obs {a} step {k}")
        _same_info(i1, i2, f"infos step {k}")
        acts = {a: rng.uniform(-scale, scale, fast.action_space(a).shape) for a in fast.agents}
        o1, r1, te1, tr1, i1 = fast.step(acts)
        o2, r2, te2, tr2, i2 = ref.step(acts)
        assert o1.keys() == o2.keys() == r1.keys() == r2.keys()
        for a in r1:
            assert isinstance(r1[a], float)
            _close(r1[a], r2[a], f"reward {a} step {k}")
        assert te1 == te2 and tr1 == tr2, k
        seen["terminated"] += any(te1.values())
        seen["truncated"] += any(tr1.values())
        np.testing.assert_array_equal(fast.core.steps, ref.core.steps)
        _close(fast.core.x, ref.core.x)
        _close(fast.core.rudder, ref.core.rudder)
        _close(fast.state(), ref.state())
    return seen


# ------------------------------------------------------------------ PettingZoo
@needs_numba
def test_paper_preset_matches_numpy_over_episodes():
    fast, ref = _pair(preset="paper", episode_steps=120)
    seen = _run_parallel_pair(fast, ref, 400, seed=1)
    assert seen["truncated"] >= 2 and seen["resets"] >= 2


@needs_numba
def test_terminations_match_numpy():
    # full-range random rudders with a tight pitch limit end episodes early; random
    # start depths near the surface add surface breaches
    fast, ref = _pair(preset="chain5", max_pitch=0.12, initial_depth_range=[0.5, 3.0],
                      episode_steps=300)
    seen = _run_parallel_pair(fast, ref, 400, seed=2, scale=3.0)
    assert seen["terminated"] >= 2
    reasons = set()
    for _ in range(3):
        fast.reset(seed=len(reasons))
        while fast.agents:
            _, _, _, _, info = fast.step({a: np.full(fast.action_space(a).shape, 1.0)
                                          for a in fast.agents})
        reasons.add(info["auv_1"]["termination_code"])
    assert reasons - {0}


@needs_numba
def test_random_tree_30_vehicles_team_reward_matches_numpy():
    fast, ref = _pair(preset="chain5", n_vehicles=30, graph="random_tree", graph_seed=3,
                      team_reward=0.4, episode_steps=150)
    seen = _run_parallel_pair(fast, ref, 300, seed=3)
    assert seen["truncated"] >= 1


@needs_numba
def test_sparse_graph_path_and_extra_edges_match_numpy():
    # N > 64: the numpy reference sums over the edge list (graph.neighbour_average
    # "sparse"); extra edges give several slots per vehicle, some padded
    fast, ref = _pair(preset="chain5", n_vehicles=80,
                      graph={"preset": "random_tree", "seed": 5, "extra_edges": 60},
                      episode_steps=60, message_dim=3)
    assert fast.layout.n_slots >= 2
    _run_parallel_pair(fast, ref, 130, seed=4)


@needs_numba
def test_rate_limited_mixed_fleet_and_schedule_match_numpy():
    fast, ref = _pair(
        preset="paper",
        vehicle=("paper", {"preset": "paper", "replace": {"rudder_rate_limit": 0.4}},
                 "remus100"),
        desired_depth=[[0.0, 10.0], [2.0, 18.0], [5.0, 14.0]],
        episode_steps=200,
    )
    _run_parallel_pair(fast, ref, 250, seed=5)


@needs_numba
def test_nan_action_reaching_the_core_terminates_as_numpy():
    cfg = EnvConfig.from_kwargs(preset="paper")
    cores = [FleetCore(cfg, n_worlds=2, backend=b) for b in ("numba", "numpy")]
    a = np.zeros((2, 3, cores[0].action_dim))
    a[1, 0, 0] = np.nan
    res = []
    for c in cores:
        c.reset(None)
        res.append(c.step(a))
    for name in ("obs", "reward", "individual", "z_tilde", "pitch_error", "t",
                 "desired_depth"):
        _close(getattr(res[0], name), getattr(res[1], name), name)
    for name in ("terminated", "truncated", "reason"):
        np.testing.assert_array_equal(getattr(res[0], name), getattr(res[1], name))
    assert res[0].reason.tolist() == [0, 4]
    assert np.isfinite(res[0].obs).all()
    for k in res[1].terms:
        _close(res[0].terms[k], res[1].terms[k], k)


# ------------------------------------------------------------------ vector env
@needs_numba
@pytest.mark.parametrize("mode", ["NextStep", "SameStep", "Disabled"])
def test_vector_env_b8_with_autoreset_matches_numpy(mode):
    kw = {"num_envs": 8, "autoreset_mode": mode, "episode_steps": 60,
          "initial_depth_range": [1.0, 30.0], "max_pitch": 0.3}
    fast, ref = FleetVectorEnv(**kw), FleetVectorEnv(**kw)
    fast.core.set_backend("numba")
    ref.core.set_backend("numpy")
    o1, i1 = fast.reset(seed=7)
    o2, i2 = ref.reset(seed=7)
    _close(o1, o2)
    _same_info(i1, i2)
    rng = np.random.default_rng(7)
    ended = 0
    for k in range(250):
        a = rng.uniform(-2.0, 2.0, (8, 3))
        o1, r1, te1, tr1, i1 = fast.step(a)
        o2, r2, te2, tr2, i2 = ref.step(a)
        _close(o1, o2, f"obs {k}")
        _close(r1, r2, f"reward {k}")
        np.testing.assert_array_equal(te1, te2)
        np.testing.assert_array_equal(tr1, tr2)
        _same_info(i1, i2, f"infos {k}")
        done = te1 | tr1
        ended += int(done.sum())
        if mode == "Disabled" and done.any():
            o1, i1 = fast.reset(options={"reset_mask": done})
            o2, i2 = ref.reset(options={"reset_mask": done})
            _close(o1, o2)
    assert ended >= 8


@needs_numba
def test_prange_kernel_matches_numpy_and_checks_before_changing():
    """The ``parallel`` (prange over worlds) fused kernel: same results as numpy, and a
    non-finite action is reported before any state changes."""
    from auv_coord_env.envs.core import NonFiniteActions

    cfg = EnvConfig.from_kwargs(preset="chain5", initial_depth_range=[1.0, 30.0],
                                max_pitch=0.3, episode_steps=40)
    fast = FleetCore(cfg, n_worlds=6, backend="numba")
    fast.fused.parallel = True
    assert fast.fused.kernel_name == "parallel"
    ref = FleetCore(cfg, n_worlds=6, backend="numpy")
    rng = np.random.default_rng(11)
    s1, s2 = fast.reset(np.random.default_rng(3)), ref.reset(np.random.default_rng(3))
    _close(s1.obs, s2.obs)
    ended = 0
    for k in range(60):
        a = rng.uniform(-2.0, 2.0, (6, 5, fast.action_dim))
        r1, r2 = fast.step(a, check_finite=True), ref.step(a)
        for name in ("obs", "reward", "individual", "z_tilde", "pitch_error", "t"):
            _close(getattr(r1, name), getattr(r2, name), f"{name} {k}")
        np.testing.assert_array_equal(r1.reason, r2.reason)
        np.testing.assert_array_equal(r1.truncated, r2.truncated)
        done = r1.terminated | r1.truncated
        ended += int(done.sum())
        if done.any():
            seed = int(rng.integers(1 << 30))
            fast.reset(np.random.default_rng(seed), done)
            ref.reset(np.random.default_rng(seed), done)
    assert ended >= 6
    before = [b.copy() for b in (fast.x, fast.rudder, fast.message, fast.steps)]
    a = np.zeros((6, 5, fast.action_dim))
    a[4, 1, 0] = np.nan
    with pytest.raises(NonFiniteActions):
        fast.step(a, check_finite=True)
    for now, old in zip((fast.x, fast.rudder, fast.message, fast.steps), before):
        np.testing.assert_array_equal(now, old)


# ------------------------------------------------------------------ backends
def test_numpy_backend_always_available_and_faults_take_numpy():
    e = parallel_env(preset="paper")
    assert e.core.set_backend("numpy") == "numpy"
    assert e.core.backend_used == "numpy"
    faulty = parallel_env(preset="paper", link_faults={"loss_probability": 0.2})
    assert faulty.core.backend_used == "numpy"
    if fast_step.NUMBA_AVAILABLE:
        assert parallel_env(preset="paper").core.backend_used == "numba"
        with pytest.raises(ValueError, match="fault"):
            faulty.core.set_backend("numba")
    with pytest.raises(ValueError, match="backend"):
        e.core.set_backend("cuda")


def test_without_numba_auto_falls_back_to_numpy(monkeypatch):
    """numba absent (simulated): 'auto' takes the numpy path, 'numba' raises."""
    monkeypatch.setattr(fast_step, "NUMBA_AVAILABLE", False)
    e = parallel_env(preset="paper", episode_steps=30)
    assert e.core.backend_used == "numpy"
    with pytest.raises(ImportError, match="numba"):
        FleetCore(EnvConfig.from_kwargs(preset="paper"), backend="numba")
    e.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(40):
        if not e.agents:
            e.reset()
        e.step({a: rng.uniform(-1, 1, e.action_space(a).shape) for a in e.agents})
    monkeypatch.undo()
    if fast_step.NUMBA_AVAILABLE:  # and gives what the fused path gives
        fast, ref = parallel_env(preset="paper", episode_steps=30), e
        ref.reset(seed=0)
        _run_parallel_pair(fast, ref, 40, seed=0)


@needs_numba
def test_snapshot_and_reset_match_numpy():
    cfg = EnvConfig.from_kwargs(preset="chain5", n_vehicles=12, graph="random_tree",
                                graph_seed=1)
    cores = [FleetCore(cfg, n_worlds=3, backend=b) for b in ("numba", "numpy")]
    rng = np.random.default_rng(0)
    snaps = [c.reset(np.random.default_rng(9)) for c in cores]
    for _ in range(5):
        a = rng.uniform(-1, 1, (3, 12, cores[0].action_dim))
        for c in cores:
            c.step(a)
    snaps = [c.snapshot() for c in cores]
    for name in ("obs", "z_tilde", "pitch_error", "t", "desired_depth"):
        _close(getattr(snaps[0], name), getattr(snaps[1], name), name)
    mask = np.array([True, False, True])
    snaps = [c.reset(np.random.default_rng(3), mask) for c in cores]
    _close(snaps[0].obs, snaps[1].obs)


@needs_numba
def test_warmup_reports_compile_or_load_time_and_pickles():
    secs = fast_step.warmup()
    assert isinstance(secs, float) and secs >= 0.0
    e = parallel_env(preset="paper")
    e.reset(seed=0)
    clone = pickle.loads(pickle.dumps(e))
    assert clone.core.backend_used == "numba"
    acts = {a: np.full(e.action_space(a).shape, 0.3) for a in e.agents}
    o1 = e.step(acts)[0]
    o2 = clone.step(acts)[0]
    for a in o1:
        np.testing.assert_array_equal(o1[a], o2[a])


@needs_numba
def test_returned_arrays_are_fresh_every_step():
    e = parallel_env(preset="paper")
    obs, _ = e.reset(seed=0)
    kept = {a: o.copy() for a, o in obs.items()}
    shape = e.action_space("auv_1").shape
    o1 = e.step({a: np.full(shape, 0.5) for a in e.agents})[0]
    k1 = {a: o.copy() for a, o in o1.items()}
    e.step({a: np.full(shape, -0.5) for a in e.agents})
    for a in obs:
        np.testing.assert_array_equal(obs[a], kept[a])
        np.testing.assert_array_equal(o1[a], k1[a])


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_state_buffers_advance_in_place_on_both_paths(backend):
    """The documented contract of FleetCore.x / rudder / message / steps: the same arrays,
    advanced in place by step (so a caller must copy to keep a value)."""
    if backend == "numba" and not fast_step.NUMBA_AVAILABLE:
        pytest.skip("numba not installed")
    core = FleetCore(EnvConfig.from_kwargs(preset="paper"), n_worlds=2, backend=backend)
    core.reset(None)
    bufs = (core.x, core.rudder, core.message, core.steps)
    before = [b.copy() for b in bufs]
    acts = np.full((2, 3, core.action_dim), 0.5)
    core.step(acts)
    for buf, now, old in zip(bufs, (core.x, core.rudder, core.message, core.steps), before):
        assert now is buf and now.flags.c_contiguous
        assert not np.array_equal(now, old)
    np.testing.assert_array_equal(core.message, 0.5)
    np.testing.assert_array_equal(core.steps, 1)


@needs_numba
def test_fused_step_result_equals_numpy_in_every_quantity():
    """Both backends return one StepResult type; every named quantity is a view of its
    packed arrays and equals the numpy path's; it pickles and ``dataclasses.replace``s."""
    import dataclasses

    from auv_coord_env.envs.results import StepResult

    core = FleetCore(EnvConfig.from_kwargs(preset="paper"), n_worlds=2, backend="numba")
    core.reset(None)
    res = core.step(np.zeros((2, 3, core.action_dim)))
    ref = FleetCore(EnvConfig.from_kwargs(preset="paper"), n_worlds=2, backend="numpy")
    ref.reset(None)
    want = ref.step(np.zeros((2, 3, ref.action_dim)))
    assert type(res) is StepResult and type(want) is StepResult
    for f in dataclasses.fields(StepResult):
        got, exp = getattr(res, f.name), getattr(want, f.name)
        if exp is None:
            assert got is None, f.name
        else:
            assert got.shape == exp.shape and got.dtype == exp.dtype, f.name
            _close(got, exp, f.name)
    views = {"reward": res.table, "individual": res.table, "z_tilde": res.table,
             "pitch_error": res.table, "t": res.clock, "desired_depth": res.clock,
             "terminated": res.done, "truncated": res.done}
    for name, base in views.items():
        assert np.shares_memory(getattr(res, name), base), name
        _close(getattr(res, name), getattr(want, name), name)
    assert list(res.terms) == list(want.terms)
    for k in res.terms:
        _close(res.terms[k], want.terms[k], k)
    clone = pickle.loads(pickle.dumps(res))
    _close(clone.pitch_error, res.pitch_error)
    fresh = core.step(np.zeros((2, 3, core.action_dim)))
    assert dataclasses.replace(fresh).z_tilde.shape == (2, 3)


def test_check_finite_raises_and_changes_nothing():
    from auv_coord_env.envs.core import NonFiniteActions

    unchecked = {}
    for backend in ("numpy", "numba") if fast_step.NUMBA_AVAILABLE else ("numpy",):
        core = FleetCore(EnvConfig.from_kwargs(preset="paper"), n_worlds=2, backend=backend)
        core.reset(None)
        core.step(np.full((2, 3, core.action_dim), 0.2))
        before = (core.x.copy(), core.rudder.copy(), core.message.copy(), core.steps.copy())
        a = np.zeros((2, 3, core.action_dim))
        a[1, 2, 1] = np.inf
        with pytest.raises(NonFiniteActions, match="finite") as err:
            core.step(a, check_finite=True)
        assert err.value.finite.tolist() == [[True] * 3, [True, True, False]]
        for arr, old in zip((core.x, core.rudder, core.message, core.steps), before):
            np.testing.assert_array_equal(arr, old)
        res = core.step(a)  # unchecked: np.clip maps the inf message to 1 on both paths
        assert res.terminated.tolist() == [False, False]
        assert core.message[1, 2, 0] == 1.0
        unchecked[backend] = (core.x.copy(), np.asarray(res.reward).copy())
    if len(unchecked) == 2:
        for got, want in zip(unchecked["numba"], unchecked["numpy"]):
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("n", [1, 2, 3, 5, 7, 8, 13])
def test_vector_world_mean_is_numpy_mean_bit_for_bit(n):
    from auv_coord_env.envs.vector_env import _world_mean

    rng = np.random.default_rng(n)
    x = rng.normal(size=(4096, n)) * 10.0 ** rng.integers(-8, 8, size=(4096, n))
    x[0] = -0.0
    got, want = _world_mean(x), x.mean(axis=-1)
    np.testing.assert_array_equal(got.view(np.int64), want.view(np.int64))


# ------------------------------------------------- issue 11 task options
_NEW_TASK = {"reward_model": "band", "observation_memory": "integral",
             "reward_weights": {"team_depth": 0.5, "rudder_rate": 0.25}}


@needs_numba
def test_band_reward_and_memory_match_numpy_over_episodes():
    # episodes reset; errors inside the memory's 1 m zone (start near z_d) and outside
    fast, ref = _pair(preset="chain5", initial_depth_range=[17.0, 23.0], team_reward=0.2,
                      episode_steps=120, **_NEW_TASK)
    seen = _run_parallel_pair(fast, ref, 300, seed=11, scale=0.5)
    assert seen["truncated"] >= 2
    assert fast.core.task.extended and fast.core.memory is not None


@needs_numba
def test_band_reward_and_memory_match_numpy_in_the_vector_env_with_autoreset():
    kw = {"num_envs": 6, "autoreset_mode": "NextStep", "episode_steps": 50,
          "initial_depth_range": [15.0, 25.0], "max_pitch": 0.3, **_NEW_TASK}
    fast, ref = FleetVectorEnv(**kw), FleetVectorEnv(**kw)
    fast.core.set_backend("numba")
    ref.core.set_backend("numpy")
    o1, _ = fast.reset(seed=3)
    o2, _ = ref.reset(seed=3)
    _close(o1, o2)
    rng = np.random.default_rng(3)
    for k in range(160):
        a = rng.uniform(-1.5, 1.5, (6, 3))
        o1, r1, te1, tr1, i1 = fast.step(a)
        o2, r2, te2, tr2, i2 = ref.step(a)
        _close(o1, o2, f"obs {k}")
        _close(r1, r2, f"reward {k}")
        np.testing.assert_array_equal(te1, te2)
        np.testing.assert_array_equal(tr1, tr2)
        _same_info(i1, i2, f"infos {k}")
