"""Scripted baselines as policies: exactness against the core reproduction, isolation, reset."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from auv_coord_env.control.smc import AdaptationGains, SMCGains
from auv_coord_env.dynamics import PAPER_AUV
from auv_coord_env.dynamics.plant import THETA, Z
from auv_coord_env.envs.core import ObservationLayout
from auv_coord_env.envs.pettingzoo_env import env as aec_env
from auv_coord_env.envs.pettingzoo_env import parallel_env
from auv_coord_env.experiments.reproduce import PaperSetup, run_paper, uncertain_plant
from baselines import ASMCPolicy, PIDPolicy, SMCPolicy, env_knowledge, make_policy

pytestmark = pytest.mark.filterwarnings(
    "ignore:.*(infinity|recommend|should).*:UserWarning"
)

N_STEPS = 1200  # 60 s at 0.05 s
N = 3
RUNS = ("smc", "asmc", "smc_boundary_layer", "asmc_boundary_layer")


@pytest.fixture(scope="module")
def paper_runs():
    return run_paper(PaperSetup(duration=N_STEPS * 0.05))


def _paper_env(**kw):
    # float64 spaces: these tests compare with the reproduction to 1e-9 (float32
    # observations round the state by ~1e-6; the float32 default: test_env_versions.py)
    return parallel_env(preset="paper", vehicle=uncertain_plant(), **{"dtype": "float64", **kw})


def _policy(name, e):
    """The reproduction's controller ``name`` as a policy: nominal model, paper gains."""
    s = PaperSetup()
    smc = s.smc
    if name.endswith("_boundary_layer"):
        smc = dataclasses.replace(smc, boundary_layer=s.boundary_layer)
    if name.startswith("asmc"):
        return ASMCPolicy.from_env(e, model=s.nominal, depth=s.depth, smc=smc,
                                   adaptation=s.adaptation)
    return SMCPolicy.from_env(e, model=s.nominal, depth=s.depth, smc=smc)


def _split(state):
    """Plant states (N, 6) and actual rudders (N,) from the env's public state()."""
    return state[:6 * N].reshape(N, 6), state[6 * N:7 * N]


def _rollout_parallel(e, policy, n_steps):
    obs, _ = e.reset(seed=0)
    xs, rudders, actions = [_split(e.state())[0]], [], []
    for _ in range(n_steps):
        act = policy.act(obs)
        actions.append(np.stack([act[a] for a in e.possible_agents]))
        obs, _, term, _, _ = e.step(act)
        assert not any(term.values())
        x, r = _split(e.state())
        xs.append(x)
        rudders.append(r)
    return np.array(xs), np.array(rudders), np.array(actions)


def _rollout_aec(e, policy, n_steps):
    e.reset(seed=0)
    xs, rudders = [_split(e.state())[0]], []
    for k, agent in enumerate(e.agent_iter(n_steps * N)):
        obs, _, term, trunc, _ = e.last()
        assert not (term or trunc)
        e.step(policy.act_one(agent, obs))
        if k % N == N - 1:  # the last agent of the cycle stepped the parallel env
            x, r = _split(e.state())
            xs.append(x)
            rudders.append(r)
    return np.array(xs), np.array(rudders)


def _max_diff(xs, rudders, tr):
    n = len(rudders)
    return max(
        np.abs(xs[:, :, Z] - tr.x[:n + 1, :, Z]).max(),
        np.abs(xs[:, :, THETA] - tr.x[:n + 1, :, THETA]).max(),
        np.abs(rudders - tr.rudder[:n]).max(),
    )


# ------------------------------------------------------------------ exactness
def test_env_accepts_the_reproduction_plant():
    e = _paper_env()
    assert e.config.vehicles == (uncertain_plant(),) * N
    assert e.config.vehicles[0] != PAPER_AUV


@pytest.mark.parametrize("name", RUNS)
def test_parallel_env_with_policy_equals_reproduction(name, paper_runs):
    e = _paper_env()
    xs, rudders, _ = _rollout_parallel(e, _policy(name, e), N_STEPS)
    tr = paper_runs[name]
    assert _max_diff(xs, rudders, tr) <= 1e-9
    # it really flew: every vehicle moved towards 20 m and the rudder worked
    assert np.all(xs[-1, :, Z] > np.array([10.0, 12.0, 8.0]) + 2.0)
    assert np.abs(rudders).max() > math.radians(0.4)


@pytest.mark.parametrize("name", ["asmc", "smc_boundary_layer"])
def test_aec_env_with_act_one_equals_reproduction(name, paper_runs):
    e = aec_env(preset="paper", vehicle=uncertain_plant(), dtype="float64")  # as _paper_env
    xs, rudders = _rollout_aec(e, _policy(name, e), N_STEPS)
    assert _max_diff(xs, rudders, paper_runs[name]) <= 1e-9


def test_batched_call_equals_per_agent_policy():
    e = _paper_env()
    per_agent, batched = _policy("asmc_boundary_layer", e), _policy("asmc_boundary_layer", e)
    obs, _ = e.reset(seed=0)
    for _ in range(200):
        act = per_agent.act(obs)
        stacked = np.stack([obs[a] for a in e.possible_agents])
        # two worlds, the second a copy of the first: same actions in both
        out = batched(np.stack([stacked, stacked]))
        assert out.shape == (2, N, 3)
        for i, a in enumerate(e.possible_agents):
            np.testing.assert_array_equal(out[0, i], act[a])
            np.testing.assert_array_equal(out[1, i], act[a])
        obs, *_ = e.step(act)
    with pytest.raises(ValueError, match="reset"):
        batched(stacked[None])  # another batch shape mid-episode


def test_longer_message_channel_carries_the_same_packet(paper_runs):
    e = _paper_env(message_dim=4)
    xs, rudders, actions = _rollout_parallel(e, _policy("smc_boundary_layer", e), 300)
    assert _max_diff(xs, rudders, paper_runs["smc_boundary_layer"]) <= 1e-9
    assert np.all(actions[..., 3:] == 0.0)


# ------------------------------------------------------- isolation and reset
def test_one_agents_observation_never_changes_another_agents_action():
    e = _paper_env()
    p1, p2 = _policy("asmc_boundary_layer", e), _policy("asmc_boundary_layer", e)
    rng = np.random.default_rng(0)
    obs, _ = e.reset(seed=0)
    for _ in range(50):
        poked = dict(obs)
        poked["auv_3"] = obs["auv_3"] + rng.normal(size=obs["auv_3"].shape)
        a1, a2 = p1.act(obs), p2.act(poked)
        for agent in ("auv_1", "auv_2"):
            np.testing.assert_array_equal(a1[agent], a2[agent])
        assert not np.array_equal(a1["auv_3"], a2["auv_3"])
        obs, *_ = e.step(a1)
    # a subset of agents: the others' controllers do not advance
    alone = _policy("asmc_boundary_layer", e)
    together = _policy("asmc_boundary_layer", e)
    obs, _ = e.reset(seed=0)
    for _ in range(20):
        full = together.act(obs)
        only = alone.act({"auv_2": obs["auv_2"]})
        assert set(only) == {"auv_2"}
        np.testing.assert_array_equal(only["auv_2"], full["auv_2"])
        obs, *_ = e.step(full)


def test_reset_restores_the_initial_state():
    e = _paper_env()
    policy = _policy("asmc_boundary_layer", e)
    first = _rollout_parallel(e, policy, 150)
    policy.reset()
    second = _rollout_parallel(e, policy, 150)
    for a, b in zip(first, second):
        np.testing.assert_array_equal(a, b)
    # reset of one agent only: that agent starts over, the others continue
    obs, _ = e.reset(seed=0)
    policy.reset()
    ref = _policy("asmc_boundary_layer", e)
    a0 = policy.act(obs)
    ref.act(obs)
    policy.reset(["auv_1"])
    a1 = policy.act(obs)
    np.testing.assert_array_equal(a1["auv_1"], a0["auv_1"])  # same obs, fresh state
    b1 = ref.act(obs)
    np.testing.assert_array_equal(a1["auv_2"], b1["auv_2"])  # continued state
    with pytest.raises(TypeError, match="agents"):
        policy.reset("auv_1")


def test_reset_worlds_restarts_only_the_masked_worlds():
    e = _paper_env()
    policy, fresh = _policy("asmc_boundary_layer", e), _policy("asmc_boundary_layer", e)
    obs, _ = e.reset(seed=0)
    stacked = np.stack([obs[a] for a in e.possible_agents])
    batch = np.stack([stacked, stacked])
    for _ in range(10):
        last = policy(batch)
    policy.reset_worlds(np.array([True, False]))
    out = policy(batch)
    np.testing.assert_array_equal(out[0], fresh(stacked[None])[0])
    assert not np.array_equal(out[1], out[0])
    assert last.shape == out.shape


# ---------------------------------------------------------------- API details
def test_actions_are_in_the_action_space_and_messages_are_the_reference():
    e = _paper_env()
    policy = _policy("smc", e)
    obs, _ = e.reset(seed=0)
    for _ in range(5):
        act = policy.act(obs)
        for a in e.agents:
            assert e.action_space(a).contains(act[a])
            ctrl = policy.controller(a)
            np.testing.assert_array_equal(act[a][1:], ctrl.message()[0, 0])
            terms = policy.last_terms[a]
            assert act[a][0] == np.clip(terms.rudder[0, 0] / PAPER_AUV.rudder_limit, -1, 1)
        obs, *_ = e.step(act)


def test_from_env_reads_layout_dt_and_rudder_limit():
    e = parallel_env(preset="chain5", control_dt=0.1, vehicle="remus100")
    known = env_knowledge(e)
    assert known["layout"] == e.layout == ObservationLayout(1, 2)
    assert known["dt"] == 0.1
    assert known["rudder_limit"] == e.config.vehicles[0].rudder_limit
    assert known["model"] == e.config.vehicles[0].pitch_model()
    p = SMCPolicy.from_env(e)
    assert p.model == known["model"] and p.dt == 0.1
    assert env_knowledge(aec_env(preset="chain5"))["layout"] == ObservationLayout(1, 2)
    mixed = parallel_env(vehicle=["paper", "paper", uncertain_plant()])
    with pytest.raises(ValueError, match="model"):
        SMCPolicy.from_env(mixed)
    assert SMCPolicy.from_env(mixed, model=PAPER_AUV).model == PAPER_AUV.pitch_model()
    with pytest.raises(TypeError, match="env"):
        SMCPolicy.from_env(object())


def test_unknown_keywords_and_bad_arguments_raise():
    e = _paper_env()
    with pytest.raises(TypeError, match="lambda_z"):
        SMCPolicy.from_env(e, lambda_z=0.1)  # gains go in depth=DepthLoopGains(...)
    with pytest.raises(TypeError, match="adaptation"):
        SMCPolicy.from_env(e, adaptation=AdaptationGains())
    with pytest.raises(TypeError, match="smc"):
        SMCPolicy.from_env(e, smc={"k": 1.0})
    with pytest.raises(TypeError, match="model"):
        SMCPolicy(model="paper", layout=e.layout, dt=0.05, rudder_limit=0.26)
    with pytest.raises(ValueError, match="dt"):
        SMCPolicy(model=PAPER_AUV, layout=e.layout, dt=0.0, rudder_limit=0.26)
    with pytest.raises(ValueError, match="rudder_limit"):
        SMCPolicy(model=PAPER_AUV, layout=e.layout, dt=0.05, rudder_limit=-1.0)
    with pytest.raises(ValueError, match="observation of agent 'auv_1'"):
        SMCPolicy.from_env(e).act_one("auv_1", np.zeros(5))


def test_centralised_adaptation_is_refused():
    e = _paper_env()
    with pytest.raises(ValueError, match="centralised"):
        ASMCPolicy.from_env(e, adaptation=AdaptationGains(adaptation_signal="centralised"))
    for signal in ("xi", "surface"):
        ASMCPolicy.from_env(e, adaptation=AdaptationGains(adaptation_signal=signal))


def test_centralised_reference_needs_the_whole_fleet():
    """With the graph's follower Laplacian the centralised variant acts on whole fleets
    (the reproduction's reference) and refuses one agent's observation."""
    e = _paper_env()
    central = AdaptationGains(adaptation_signal="centralised")
    lf = e.unwrapped.config.comm_graph.normalized_laplacian[1:, 1:]
    pol = ASMCPolicy.from_env(e, adaptation=central, follower_laplacian=lf)
    obs, _ = e.reset(seed=0)
    with pytest.raises(ValueError, match="whole fleets"):
        pol.act_one("auv_1", obs["auv_1"])
    batch = np.stack([obs[a] for a in e.agents])[None]
    assert pol(batch).shape == (1, 3, 1 + e.unwrapped.layout.message_dim)
    with pytest.raises(ValueError, match="follower_laplacian"):
        ASMCPolicy.from_env(e, adaptation=central, follower_laplacian=np.ones((2, 3)))
    with pytest.raises(ValueError, match="follower_laplacian: only used"):
        ASMCPolicy.from_env(e, follower_laplacian=lf)
    with pytest.raises(ValueError, match="agents per world"):
        pol.reset()
        pol(batch[:, :2])


def test_smc_needs_the_message_channel_only_with_neighbours():
    with pytest.raises(ValueError, match="message_dim"):
        SMCPolicy.from_env(parallel_env(message_dim=0))
    with pytest.raises(ValueError, match="message_dim"):
        ASMCPolicy.from_env(parallel_env(message_dim=1))
    PIDPolicy.from_env(parallel_env(message_dim=0))  # the PID reads no messages


def test_single_vehicle_env_without_messages():
    import gymnasium as gym

    import auv_coord_env  # noqa: F401  (registers the ids)

    e = gym.make("auv_coord_env/DepthControl-v0", initial_depths=[10.0])
    bl = SMCGains(boundary_layer=0.5)
    policy = SMCPolicy.from_env(e, smc=bl)
    assert policy.layout == ObservationLayout(0, 0)
    obs, _ = e.reset(seed=0)
    for _ in range(1200):
        action = policy.act_one("auv_1", obs)
        assert action.shape == e.action_space.shape
        obs, _, term, trunc, _ = e.step(action)
        assert not (term or trunc)
    assert abs(obs[0] - 20.0) < 1.0  # 60 s with the nominal model: nearly there


def test_make_policy():
    e = _paper_env()
    assert isinstance(make_policy("smc", e), SMCPolicy)
    assert isinstance(make_policy("asmc", e), ASMCPolicy)
    assert isinstance(make_policy("pid", e), PIDPolicy)
    p = make_policy("smc", e.layout, model=PAPER_AUV, dt=0.05, rudder_limit=0.26)
    assert isinstance(p, SMCPolicy) and p.layout == e.layout
    with pytest.raises(ValueError, match="allowed"):
        make_policy("lqr", e)
    with pytest.raises(TypeError):
        make_policy("pid", e, bogus=1.0)
    with pytest.raises(TypeError):
        make_policy("smc", e.layout, model=PAPER_AUV, dt=0.05)  # rudder_limit missing


def test_policy_names_are_one_list_and_bl_is_the_boundary_layer():
    from auv_coord_env.experiments.benchmark import scripted_policies
    from baselines import POLICY_NAMES, make_policy

    assert POLICY_NAMES == scripted_policies()
    import auv_coord_env

    env = auv_coord_env.parallel_env(preset="paper")
    bl = make_policy("asmc-bl", env)
    assert bl.smc.boundary_layer == pytest.approx(bl.smc.k * env.core.dt) and env.core.dt > 0
    assert make_policy("asmc", env).smc.boundary_layer == 0
    with pytest.raises(ValueError, match="unknown policy 'lqr'"):
        make_policy("lqr", env)
