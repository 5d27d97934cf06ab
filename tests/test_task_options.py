"""Issue 11 task options: the ``band`` reward (with the team and rudder-rate terms) and
the ``integral`` observation memory.

The reward terms are recomputed here from the TRUE state (plant states, the nominal
graph, z_d, the actual rudder before and after the step), independently of
``task.write_rewards``; the memory from the true coordinated errors (with ideal
delivery the agent's observed error is the true one).  Numpy vs fused equality of both
options is in ``tests/test_fast_path.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv_coord_env.dynamics.plant import STATE_NAMES
from auv_coord_env.envs import task as T
from auv_coord_env.envs.config import EnvConfig
from auv_coord_env.envs.core import FleetCore
from auv_coord_env.envs.pettingzoo_env import parallel_env
from auv_coord_env.envs.vector_env import FleetVectorEnv

NEW = {"reward_model": "band", "reward_weights": {"team_depth": 0.5, "rudder_rate": 0.25}}


def test_band_cost_shape():
    c = lambda e: float(T.band_cost(e, 0.2, 5.0))
    assert c(0.0) == 0.0
    assert c(5.0) == pytest.approx(1.0)
    assert c(-1.0) == c(1.0)
    es = np.linspace(0.0, 60.0, 601)
    assert np.all(np.diff(T.band_cost(es, 0.2, 5.0)) >= 0.0)  # monotone, capped
    # a 1 m offset is not almost free any more: > 10x the saturating cost
    assert c(1.0) > 10.0 * float(T.saturating_cost((1.0 / 5.0) ** 2))
    # the slope near 0 is ~ 1 / band (normalised), not ~ 0 as the quadratic cost
    assert c(0.01) / 0.01 > 0.9 * (1.0 / 0.2 + 1.0 / 5.0) / (math.log1p(25.0) + 1.0)
    assert float(T.band_cost(np.nan, 0.2, 5.0)) == T.BAND_COST_CAP


@pytest.mark.parametrize("backend", ["numpy", "auto"])
def test_band_reward_terms_recomputed_from_the_true_state(backend):
    cfg = EnvConfig.from_kwargs(preset="chain5", initial_depth_range=[10.0, 30.0],
                                team_reward=0.3, episode_steps=80, **NEW)
    core = FleetCore(cfg, n_worlds=4, backend=backend)
    core.reset(np.random.default_rng(0))
    w = cfg.reward_weights
    g = cfg.comm_graph
    A = np.asarray(g.normalized_adjacency)  # a_ij, row/column 0 = v0
    leader = np.asarray(g.adjacency)[1:, 0] > 0  # a*_i0 > 0: hears v0
    rng = np.random.default_rng(1)
    lim = core.rudder_limit

    def cost(e):
        a = np.abs(e)
        return np.minimum((np.log(1 + a / 0.2) + a / 5.0) / (np.log(1 + 5.0 / 0.2) + 1), 10.0)

    for _ in range(40):
        before = core.rudder.copy()
        res = core.step(rng.uniform(-1, 1, (4, core.n_vehicles, core.action_dim)))
        x, zd = core.x, core.schedule[0, core.steps]
        z, th = x[..., STATE_NAMES.index("z")], x[..., STATE_NAMES.index("theta")]
        zt = z - (A[1:, 0] * zd[:, None] + z @ A[1:, 1:].T)
        pe = th - th @ A[1:, 1:].T
        terms = res.terms
        np.testing.assert_allclose(res.z_tilde, zt, atol=1e-12)
        np.testing.assert_allclose(terms["depth"], -w.depth * cost(zt), atol=1e-12)
        yp = (pe / 0.05) ** 2
        np.testing.assert_allclose(terms["pitch"], -w.pitch * yp / (1 + yp), atol=1e-12)
        np.testing.assert_allclose(terms["effort"], -w.effort * (core.rudder / lim) ** 2,
                                   atol=1e-12)
        team = -0.5 * cost(z[:, leader] - zd[:, None]).mean(axis=1)
        np.testing.assert_allclose(terms["team_depth"], np.repeat(team[:, None], 5, 1),
                                   atol=1e-12)
        np.testing.assert_allclose(terms["rudder_rate"],
                                   -0.25 * np.abs(core.rudder - before) / lim, atol=1e-12)
        ind = sum(terms.values())
        np.testing.assert_allclose(res.individual, ind, atol=1e-12)
        np.testing.assert_allclose(res.reward, 0.7 * ind + 0.3 * ind.mean(1, keepdims=True),
                                   atol=1e-12)
        assert (terms["rudder_rate"] < 0).any() and (terms["team_depth"] < 0).all()


def test_default_reward_has_the_new_terms_at_zero():
    """Off by default: the infos keep the four classic terms (v0/v1 unchanged), which sum
    to the reward, and the core's two extra term rows are zero."""
    env = parallel_env(preset="paper")
    env.reset(seed=0)
    _, rew, _, _, infos = env.step({a: np.array([0.5, 0.0, 0.0]) for a in env.agents})
    for agent, info in infos.items():
        assert "reward_team_depth" not in info and "reward_rudder_rate" not in info
        four = sum(info[f"reward_{k}"] for k in T.REWARD_TERMS[:4])
        assert four == pytest.approx(rew[agent])
    terms = env.unwrapped.core.snapshot().terms
    assert set(terms) >= set(T.REWARD_TERMS)
    assert np.all(terms["team_depth"] == 0.0) and np.all(terms["rudder_rate"] == 0.0)


def _near_the_set_point(memory, n_worlds, backend):
    """A core that starts near z_d, so that the errors enter the 1 m zone and leave it."""
    cfg = EnvConfig.from_kwargs(preset="paper", initial_depth_range=[18.5, 21.5],
                                observation_memory=memory, episode_steps=300)
    return cfg, FleetCore(cfg, n_worlds=n_worlds, backend=backend)


@pytest.mark.parametrize("backend", ["numpy", "auto"])
def test_integral_memory_is_the_conditional_integral_of_the_true_error(backend):
    cfg, core = _near_the_set_point("integral", 3, backend)
    layout = core.layout
    assert layout.memory == 1 and layout.obs_dim == T.ObservationLayout(
        layout.n_slots, layout.message_dim).obs_dim + 1
    assert layout.names[-1] == "integral" and layout.memory_index == layout.obs_dim - 1
    lo, hi = layout.bounds()
    assert (lo[-1], hi[-1]) == (-T.MEMORY_LIMIT, T.MEMORY_LIMIT)
    res = core.reset(np.random.default_rng(3))
    assert np.all(res.obs[..., -1] == 0.0)
    ref = np.zeros((3, 3))
    rng = np.random.default_rng(4)
    inside = outside = 0
    for k in range(200):
        res = core.step(rng.uniform(-0.3, 0.3, (3, 3, 3)))
        e = res.z_tilde
        ok = np.abs(e) <= T.MEMORY_ZONE
        inside += ok.sum()
        outside += (~ok).sum()
        ref = np.clip(ref + np.where(ok, cfg.control_dt * e, 0.0), -50, 50)
        np.testing.assert_allclose(res.obs[..., -1], ref, atol=1e-9)
        # the rest of the observation is the memory-free layout's
        if k == 0:
            plain = FleetCore(cfg.replace(observation_memory="none"), n_worlds=3,
                              backend="numpy")
            plain.x[...], plain.message[...], plain.steps[...] = core.x, core.message, core.steps
            plain._initialised = True
            np.testing.assert_allclose(plain.snapshot().obs, res.obs[..., :-1], atol=1e-12)
    assert inside > 0 and outside > 0  # both branches of the conditional integration
    np.testing.assert_array_equal(core.snapshot().obs[..., -1], core.memory)


@pytest.mark.parametrize("backend", ["numpy", "auto"])
def test_lowpass_memory_is_the_critically_damped_filter_of_the_true_error(backend):
    # noise-free: the observed error is the true z_tilde; the filter is checked against
    # an independent integration of y'' = w^2 (e - y) - 2 w y' (RK4, fine steps)
    cfg, core = _near_the_set_point("integral_lowpass", 2, backend)
    layout = core.layout
    n_f = len(T.LOWPASS_OMEGA)
    assert layout.memory == 1 + 2 * n_f == T.memory_size("integral_lowpass")
    assert layout.n_lowpass == n_f and core.lowpass.shape[2:] == (n_f, 2)
    assert T.ObservationLayout(3, 0, 1).n_lowpass == T.ObservationLayout(3, 0, 0).n_lowpass == 0
    assert layout.names[layout.memory_slice] == layout.memory_names
    assert layout.memory_names[:3] == ("integral", "lowpass0", "lowpass0_rate")
    assert layout.memory_index == layout.obs_dim - layout.memory
    res = core.reset(np.random.default_rng(3))
    assert np.all(res.obs[..., layout.memory_slice] == 0.0)
    dt, w = cfg.control_dt, T.LOWPASS_OMEGA[0]
    y = np.zeros((2, 3, 2))
    rng = np.random.default_rng(4)

    def f(s, e):
        return np.stack([s[..., 1], w * w * (e - s[..., 0]) - 2 * w * s[..., 1]], -1)

    for _ in range(150):
        res = core.step(rng.uniform(-0.3, 0.3, (2, 3, 3)))
        e = res.z_tilde
        h = dt / 20
        for _ in range(20):
            k1 = f(y, e)
            k2 = f(y + h / 2 * k1, e)
            k3 = f(y + h / 2 * k2, e)
            k4 = f(y + h * k3, e)
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        got = res.obs[..., layout.memory_index + 1:layout.memory_index + 3]
        np.testing.assert_allclose(got, y, atol=1e-9)
    assert np.abs(y[..., 0]).max() > 0.1  # the filter moved
    # the integral is the same as with the integral-only memory
    one = FleetCore(cfg.replace(observation_memory="integral"), n_worlds=2, backend=backend)
    one.reset(np.random.default_rng(3))
    rng = np.random.default_rng(4)
    for _ in range(150):
        r1 = one.step(rng.uniform(-0.3, 0.3, (2, 3, 3)))
    np.testing.assert_array_equal(r1.obs[..., -1], res.obs[..., layout.memory_index])
    np.testing.assert_array_equal(r1.obs[..., :-1], res.obs[..., :layout.memory_index])


def test_lowpass_step_ignores_a_non_finite_error_and_averages_the_error():
    state = np.zeros((2, 1, 2))
    for _ in range(2000):  # a constant error: y -> e, y' -> 0, never past e
        T.step_lowpass(state, np.array([3.0, -1.0]), 0.05)
        assert np.all(np.abs(state[..., 0]) <= np.array([[3.0], [1.0]]) + 1e-12)
    np.testing.assert_allclose(state[..., 0, 0], [3.0, -1.0], atol=1e-9)
    before = state.copy()
    T.step_lowpass(state, np.array([np.nan, -1.0]), 0.05)
    np.testing.assert_array_equal(state[0], before[0])
    with pytest.raises(ValueError, match=r"memory: must be 0 or 1 \+ 2F"):
        T.ObservationLayout(3, 0, 2)


@pytest.mark.parametrize("memory", ["integral", "integral_lowpass"])
def test_memory_resets_with_the_world_in_the_vector_env(memory):
    env = FleetVectorEnv(num_envs=3, episode_steps=30, initial_depth_range=[19.0, 21.0],
                         observation_memory=memory, autoreset_mode="Disabled")
    n = T.memory_size(memory)
    mem = lambda o: np.asarray(o).reshape(3, 3, -1)[..., -n:]
    obs, _ = env.reset(seed=0)
    assert np.all(mem(obs) == 0.0)
    for _ in range(29):
        obs, *_ = env.step(np.zeros((3, 3)))
    # (a vehicle outside the 1 m zone holds an integral of 0)
    assert (mem(obs)[..., 0] != 0.0).sum() >= 6
    if n > 1:
        assert np.all(mem(obs)[..., 1:] != 0.0)
    mask = np.array([True, False, True])
    kept = mem(obs)[1].copy()
    obs, _ = env.reset(options={"reset_mask": mask})
    assert np.all(mem(obs)[mask] == 0.0)
    np.testing.assert_array_equal(mem(obs)[1], kept)


def test_memory_with_faults_integrates_the_observed_error_and_is_seeded():
    kw = {"preset": "paper", "initial_depth_range": [19.0, 21.0], "observation_memory": "integral",
              "disturbances": {"sensor_noise": {"depth_std": 0.05}}, "episode_steps": 100}
    runs = []
    for _ in range(2):
        env = parallel_env(**kw)
        obs, _ = env.reset(seed=5)
        for _ in range(50):
            obs, _, _, _, infos = env.step({a: np.zeros(3) for a in env.agents})
        runs.append((np.array([o[-1] for o in obs.values()]),
                     np.array([i["z_tilde"] for i in infos.values()])))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    assert np.all(runs[0][0] != 0.0)


@pytest.mark.parametrize(("key", "value", "pattern"), [
    ("reward_model", "linear", "reward_model: must be one of"),
    ("observation_memory", "stack", "observation_memory: must be one of"),
    ("depth_band_scale", 0.0, "depth_band_scale: must be a finite number > 0"),
    ("reward_weights", {"rudder_rate": -1.0}, r"reward_weights\['rudder_rate'\]"),
])
def test_bad_options_are_rejected_with_the_key(key, value, pattern):
    with pytest.raises((TypeError, ValueError), match=pattern):
        EnvConfig.from_kwargs(**{key: value})
