"""Gymnasium envs, registration and the vector env."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

from auv_coord_env.dynamics.plant import Z
from auv_coord_env.envs.gym_envs import DepthControlEnv, FleetDepthControlEnv
from auv_coord_env.envs.pettingzoo_env import parallel_env
from auv_coord_env.envs.task import BASE_REWARD_TERMS, Termination
from auv_coord_env.envs.vector_env import FleetVectorEnv
from auv_coord_env.registration import ENV_IDS, register_envs

pytestmark = pytest.mark.filterwarnings(
    "ignore:.*(infinity|recommend|not able to test).*:UserWarning"
)

register_envs()  # idempotent; `import auv_coord_env` does it once the lead wires it in
FLEET = "auv_coord_env/FleetDepthControl-v1"
SINGLE = "auv_coord_env/DepthControl-v1"


def test_ids_are_registered_with_max_episode_steps():
    v0 = {i.replace("-v1", "-v0") for i in (SINGLE, FLEET)}
    assert set(ENV_IDS) == {SINGLE, FLEET} | v0
    for env_id in ENV_IDS:
        spec = gym.spec(env_id)
        # v0: the TimeLimit of 6000 steps; v1: none (the envs truncate themselves)
        assert spec.max_episode_steps == (6000 if env_id in v0 else None)
        assert isinstance(spec.entry_point, str)
    for fleet in (FLEET, FLEET.replace("-v1", "-v0")):
        assert gym.spec(fleet).vector_entry_point == \
            "auv_coord_env.envs.vector_env:FleetVectorEnv"
    register_envs()  # a second call changes nothing (and does not warn)
    assert gym.spec(FLEET.replace("-v1", "-v0")).max_episode_steps == 6000


@pytest.mark.parametrize("env_id", [SINGLE, FLEET])
def test_check_env(env_id):
    e = gym.make(env_id, episode_steps=50)
    check_env(e.unwrapped)
    e.close()


def test_make_passes_config_and_rejects_unknown_keys():
    e = gym.make(FLEET, preset="chain5", episode_steps=9)
    assert e.unwrapped.config.n_vehicles == 5 and e.unwrapped.config.n_steps == 9
    assert e.action_space.shape == (5,)
    with pytest.raises(TypeError, match="n_vehicle"):
        gym.make(FLEET, n_vehicle=3)
    with pytest.raises(ValueError, match="message_dim"):
        gym.make(FLEET, message_dim=2)
    with pytest.raises(ValueError, match="n_vehicles"):
        gym.make(SINGLE, n_vehicles=2, graph="star", initial_depth_range=[5, 15])


def test_single_vehicle_env():
    e = gym.make(SINGLE)
    assert e.observation_space.shape == (9,) and e.action_space.shape == (1,)
    obs, info = e.reset(seed=3)
    lay = e.unwrapped.layout
    assert obs[lay.LEADER_CONNECTED] == 1.0 and obs[lay.DESIRED_DEPTH] == 20.0
    assert 5.0 <= obs[lay.DEPTH] < 35.0
    assert info["z_tilde"] == pytest.approx(obs[lay.DEPTH] - 20.0)
    _, r, term, trunc, info = e.step(np.array([0.3]))
    assert isinstance(r, float) and not term and not trunc
    assert r == pytest.approx(sum(info[f"reward_{k}"] for k in BASE_REWARD_TERMS))
    with pytest.raises(ValueError, match="shape"):
        e.step(np.zeros(2))
    with pytest.raises(ValueError, match="finite"):
        e.step(np.array([np.nan]))


def test_fleet_env_equals_the_multi_agent_env_without_messages():
    f = gym.make(FLEET).unwrapped
    p = parallel_env(message_dim=0)
    obs_f, _ = f.reset(seed=0)
    obs_p, _ = p.reset(seed=0)
    n, d = 3, p.layout.obs_dim
    assert obs_f.shape == (n * d,)
    np.testing.assert_array_equal(obs_f.reshape(n, d), np.stack(list(obs_p.values())))
    rng = np.random.default_rng(0)
    for _ in range(20):
        a = rng.uniform(-1, 1, size=3)
        obs_f, r_f, *_, info = f.step(a)
        obs_p, r_p, *_ = p.step({ag: a[i:i + 1] for i, ag in enumerate(p.agents)})
        np.testing.assert_array_equal(obs_f.reshape(n, d), np.stack(list(obs_p.values())))
        assert r_f == pytest.approx(np.mean(list(r_p.values())))
        np.testing.assert_array_equal(info["agent_rewards"], list(r_p.values()))


def test_gym_env_pickles_and_continues():
    e = FleetDepthControlEnv(preset="chain5")
    e.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(3):
        e.step(rng.uniform(-1, 1, 5))
    clone = pickle.loads(pickle.dumps(e))
    for _ in range(5):
        a = rng.uniform(-1, 1, 5)
        o1, r1, *_ = e.step(a)
        o2, r2, *_ = clone.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2


def test_rgb_array_render():
    e = DepthControlEnv(render_mode="rgb_array")
    e.reset(seed=0)
    frame = e.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    e.close()


# -------------------------------------------------------------- vector env
def _make_vec(num_envs, **kw):
    return gym.make_vec(FLEET, num_envs=num_envs, vectorization_mode="vector_entry_point", **kw)


def test_make_vec_spaces_and_metadata():
    v = _make_vec(4, preset="chain5")
    assert isinstance(v.unwrapped, FleetVectorEnv)
    assert v.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert v.unwrapped.config.n_steps == 6000  # the config's 300 s (v1: no TimeLimit)
    d = v.unwrapped.layout.obs_dim
    assert v.single_observation_space.shape == (5 * d,) and v.observation_space.shape == (4, 5 * d)
    assert v.action_space.shape == (4, 5)
    obs, info = v.reset(seed=0)
    assert obs.shape == (4, 5 * d) and v.observation_space.contains(obs)
    assert info["z_tilde"].shape == (4, 5) and info["_z_tilde"].all()
    obs, r, term, trunc, info = v.step(v.action_space.sample())
    assert r.shape == term.shape == trunc.shape == (4,)
    with pytest.raises(ValueError, match="shape"):
        v.step(np.zeros((4, 4)))
    with pytest.raises(ValueError, match=r"world\(s\) \[2\]"):
        bad = np.zeros((4, 5))
        bad[2, 1] = np.nan
        v.step(bad)
    assert _make_vec(2, max_episode_steps=7).unwrapped.config.n_steps == 7


def test_vector_env_equals_independent_single_world_runs():
    """World b of B is a FleetDepthControlEnv from the same initial state with b's actions;
    with B = 1 it is the single env with the same seed."""
    B = 3
    v = FleetVectorEnv(B, preset="chain5", message_dim=0)
    obs, _ = v.reset(seed=11)
    depths = v.core.x[:, :, Z].copy()
    assert np.unique(depths).size == B * 5  # every world drew its own depths
    singles = [FleetDepthControlEnv(preset="chain5", initial_depths=list(depths[b]))
               for b in range(B)]
    s_obs = [s.reset(seed=0)[0] for s in singles]
    np.testing.assert_array_equal(obs, np.stack(s_obs))
    rng = np.random.default_rng(5)
    for _ in range(25):
        a = rng.uniform(-1.2, 1.2, size=(B, 5))
        obs, r, term, _, info = v.step(a)
        outs = [s.step(a[b]) for b, s in enumerate(singles)]
        np.testing.assert_array_equal(obs, np.stack([o[0] for o in outs]))
        np.testing.assert_array_equal(r, [o[1] for o in outs])
        np.testing.assert_array_equal(term, [o[2] for o in outs])
        for b, o in enumerate(outs):
            np.testing.assert_array_equal(info["z_tilde"][b], o[4]["z_tilde"])
            np.testing.assert_array_equal(info["reward_depth"][b], o[4]["reward_depth"])
    one = FleetVectorEnv(1, preset="chain5")
    single = FleetDepthControlEnv(preset="chain5")
    np.testing.assert_array_equal(one.reset(seed=42)[0][0], single.reset(seed=42)[0])


def test_next_step_autoreset_is_per_world():
    v = FleetVectorEnv(3, preset="chain5")
    v.reset(seed=0)
    zero = np.zeros((3, 5))
    v.step(zero)
    v.core.x[1, 2, Z] = -1.0  # world 1 breaches the surface on the next step
    obs, r, term, trunc, info = v.step(zero)
    assert term.tolist() == [False, True, False]
    assert info["termination_code"].tolist() == [0, Termination.SURFACE, 0]
    assert r[1] < -v.config.reward_weights.termination + 1e-9
    steps_before = v.core.steps.copy()
    obs, r, term, trunc, info = v.step(np.ones((3, 5)))  # world 1's action is ignored
    assert v.core.steps.tolist() == [steps_before[0] + 1, 0, steps_before[2] + 1]
    assert r[1] == 0.0 and not term.any() and not trunc.any()
    assert info["t"].tolist() == [pytest.approx(0.15), 0.0, pytest.approx(0.15)]
    d = v.layout.obs_dim
    fresh = obs[1].reshape(5, d)
    assert np.all(fresh[:, v.layout.PITCH] == 0.0) and np.all(fresh[:, v.layout.DEPTH] >= 5.0)
    assert np.all(v.core.rudder[1] == 0.0) and np.all(v.core.rudder[[0, 2]] > 0.0)
    # truncation: all worlds reach the episode length together and reset the step after
    w = FleetVectorEnv(2, episode_steps=2)
    w.reset(seed=0)
    assert not w.step(np.zeros((2, 3)))[3].any()
    assert w.step(np.zeros((2, 3)))[3].all()
    assert w.step(np.zeros((2, 3)))[4]["t"].tolist() == [0.0, 0.0]


def test_same_step_and_disabled_autoreset():
    v = FleetVectorEnv(2, preset="chain5", autoreset_mode="SameStep")
    assert v.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    v.reset(seed=0)
    v.core.x[0, 0, Z] = 200.0
    obs, _, term, _, info = v.step(np.zeros((2, 5)))
    assert term.tolist() == [True, False]
    assert info["_final_obs"].tolist() == [True, False] and info["final_obs"][1] is None
    d = v.layout.obs_dim
    assert info["final_obs"][0].reshape(5, d)[0, v.layout.DEPTH] > 100.0
    assert info["final_info"]["termination_code"][0] == Termination.MAX_DEPTH
    assert obs[0].reshape(5, d)[0, v.layout.DEPTH] < 15.0  # already the new episode
    assert v.core.steps.tolist() == [0, 1]

    dis = FleetVectorEnv(2, autoreset_mode=AutoresetMode.DISABLED)
    dis.reset(seed=0)
    dis.core.x[1, 0, Z] = -1.0
    assert dis.step(np.zeros((2, 3)))[2].tolist() == [False, True]
    with pytest.raises(RuntimeError, match=r"world\(s\) \[1\]"):
        dis.step(np.zeros((2, 3)))
    dis.reset(options={"reset_mask": np.array([False, True])})
    assert dis.core.steps.tolist() == [1, 0]
    dis.step(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="autoreset_mode"):
        FleetVectorEnv(2, autoreset_mode="sometimes")


def test_vector_env_render_and_pickle():
    v = FleetVectorEnv(2, render_mode="rgb_array")
    v.reset(seed=0)
    frames = v.render()
    assert len(frames) == 2 and all(f.dtype == np.uint8 and f.ndim == 3 for f in frames)
    clone = pickle.loads(pickle.dumps(v))
    a = np.full((2, 3), 0.2)
    np.testing.assert_array_equal(v.step(a)[0], clone.step(a)[0])
    v.close()


@pytest.mark.parametrize("bad", [0, -3, 2.5, True])
def test_vector_env_names_num_envs_in_its_error(bad):
    with pytest.raises(ValueError, match=r"num_envs: must be an integer >= 1"):
        _make_vec(bad)
