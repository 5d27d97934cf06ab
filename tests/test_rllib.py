"""The RLlib engine without a Ray cluster: envs, env runner, module, config, checkpoint loader.

Needs the ``distributed`` extra (ray[rllib]); skipped with a note without it.  The tests
that start Ray (training, the two-node cluster, ``--ray`` sweeps) are in
``tests/test_distributed.py``.
"""

from __future__ import annotations

import inspect
import os

import numpy as np
import pytest

os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
pytest.importorskip("ray.rllib", reason="the distributed extra (ray[rllib]) is not installed: "
                    "make distributed (or pip install -e '.[distributed]')")
pytest.importorskip("torch")

import gymnasium as gym
import torch
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.core.columns import Columns
from ray.rllib.utils.pre_checks.env import check_multiagent_environments

import auv_coord_env
from auv_coord_env.rl.rllib import config as rconf
from auv_coord_env.rl.rllib.env import (
    AUVCoordMultiAgentEnv,
    FleetEnvRunner,
    FleetVectorMultiAgentEnv,
    agent_classes,
)
from auv_coord_env.rl.rllib.module import FleetPPOTorchModule
from auv_coord_env.rl.rllib.policy import RLlibPolicy
from auv_coord_env.rl.rllib.training import build_ppo_config, module_ids

SHORT = {"preset": "paper", "initial_depth_range": [5.0, 15.0], "episode_duration": 2.0}
#: the faults of the benchmark's paper_faults (noise, delay, loss, switching, current)
FAULTS = {
    "link_faults": {"delay_steps": 3, "loss_probability": 0.2},
    "topology": {"schedule": [[0.5, {"remove": [[2, 1]]}], [1.0, "figure1"]]},
    "disturbances": {"current": {"north": -0.2},
                     "sensor_noise": {"depth_std": 0.05, "pitch_std": 0.002}},
}


def _random_actions(rng, names, act_dim):
    # beyond [-1, 1] too: both envs clip
    return {n: rng.uniform(-1.5, 1.5, act_dim) for n in names}


@pytest.mark.parametrize("global_state", [False, True])
def test_env_passes_rllib_env_check(global_state):
    env = AUVCoordMultiAgentEnv({**SHORT, "global_state": global_state})
    check_multiagent_environments(env)
    assert env.possible_agents == ["auv_1", "auv_2", "auv_3"]
    obs, _ = env.reset(seed=0)
    for a in env.possible_agents:
        assert env.get_observation_space(a).contains(obs[a])


@pytest.mark.parametrize("extra", [{}, FAULTS], ids=["ideal", "faults"])
def test_same_observations_and_rewards_as_parallel_env(extra):
    """Seed s and the same actions: the RLlib env's observations, rewards and ends are
    parallel_env's, step for step to the truncation (faults included)."""
    kw = {**SHORT, **extra}
    # the RLlib env is float64 (v0 form): compare with parallel_env of the same dtype
    ours, ref = AUVCoordMultiAgentEnv(kw), auv_coord_env.parallel_env(**kw, dtype="float64")
    o1, _ = ours.reset(seed=7)
    o2, _ = ref.reset(seed=7)
    assert o1.keys() == o2.keys()
    for a in o2:
        np.testing.assert_array_equal(o1[a], o2[a])
    rng = np.random.default_rng(1)
    steps = 0
    while True:
        act = _random_actions(rng, ref.possible_agents, 3)
        o1, r1, te1, tr1, _ = ours.step(act)
        o2, r2, te2, tr2, _ = ref.step(act)
        steps += 1
        for a in ref.possible_agents:
            np.testing.assert_array_equal(o1[a], o2[a])
            assert r1[a] == r2[a] and te1[a] == te2[a] and tr1[a] == tr2[a]
        assert te1["__all__"] == all(te2.values()) and tr1["__all__"] == all(tr2.values())
        if te1["__all__"] or tr1["__all__"]:
            break
    assert steps == 40 and tr1["__all__"]  # 2 s / 0.05 s
    with pytest.raises(RuntimeError, match="call reset"):
        ours.step(act)


def test_global_state_observation_is_the_core_state():
    env = AUVCoordMultiAgentEnv({**SHORT, "global_state": True})
    env.reset(seed=3)
    o, *_ = env.step({a: np.zeros(3) for a in env.possible_agents})
    for a in env.possible_agents:
        np.testing.assert_array_equal(o[a]["state"], env.core.global_state()[0])
    assert o["auv_1"]["obs"].shape == (env.core.obs_dim,)


def test_vector_env_worlds_are_single_worlds_and_autoreset_next_step():
    """World b of the B-world env equals a one-world env from the same start with the same
    actions; the step after a world's end ignores its actions and resets it (reward 0)."""
    kw = {"preset": "paper", "episode_duration": 1.0}  # fixed initial depths 10 / 12 / 8 m
    B = 3
    vec = FleetVectorMultiAgentEnv(kw, B)
    single = [AUVCoordMultiAgentEnv(kw) for _ in range(B)]
    ov, infos = vec.reset(seed=0)
    assert len(ov) == B and len(infos) == B
    for b in range(B):
        os_, _ = single[b].reset(seed=b)
        for a in os_:
            np.testing.assert_array_equal(ov[b][a], os_[a])
    rng = np.random.default_rng(0)
    names = vec.names
    for k in range(20):  # 20 steps = 1 s: all worlds truncate at the last one
        acts = [_random_actions(rng, names, 3) for _ in range(B)]
        ov, rv, tev, trv, _ = vec.step(acts)
        for b in range(B):
            os_, rs, _, trs, _ = single[b].step(acts[b])
            for a in names:
                np.testing.assert_array_equal(ov[b][a], os_[a])
                assert rv[b][a] == rs[a]
            assert trv[b]["__all__"] == trs["__all__"] == (k == 19)
    first = [single[b].reset(seed=b)[0] for b in range(B)]
    # RLlib sends no actions for a world that ended (its new episode has no observation yet)
    ov, rv, tev, trv, _ = vec.step([{} for _ in range(B)])
    for b in range(B):
        assert all(rv[b][a] == 0.0 for a in names)
        assert not tev[b]["__all__"] and not trv[b]["__all__"]
        for a in names:  # fixed initial depths: the first observation again
            np.testing.assert_array_equal(ov[b][a], first[b][a])
    with pytest.raises(ValueError, match="missing the action of agent 'auv_2'"):
        vec.step([{"auv_1": np.zeros(3)}] * B)


def test_env_runner_samples_every_agent_of_every_world_without_ray():
    """The FleetEnvRunner (local, no Ray) samples B worlds per step: per-world episodes
    with the agent ids of parallel_env, each ending at the time limit."""
    cfg = rconf.resolve_rllib_config(
        "ppo", "auv_coord_v0", timesteps=100, n_envs=4, num_env_runners=0,
        env_kwargs={"episode_duration": 1.0},
        hyperparams={"rollout_fragment_length": 25, "train_batch_size_per_learner": 100})
    runner = FleetEnvRunner(config=build_ppo_config(cfg, seed=0))
    assert isinstance(runner.env, FleetVectorMultiAgentEnv) and runner.num_envs == 4
    episodes = runner.sample(num_timesteps=100, random_actions=False)
    assert sum(e.env_steps() for e in episodes) == 100
    assert all(set(e.agent_ids) == {"auv_1", "auv_2", "auv_3"} for e in episodes)
    done = [e for e in episodes if e.is_done]
    # 25 steps per world: each of the 4 worlds ends once (20 steps) and starts again
    assert len(done) == 4 and all(e.env_steps() == 20 and e.is_truncated for e in done)
    runner.stop()


def test_config_keys_are_checked_and_training_keys_exist():
    params = set(inspect.signature(PPOConfig.training).parameters) | set(
        inspect.signature(PPOConfig.__mro__[1].training).parameters)
    assert set(rconf.TRAINING_KEYS) <= params
    with pytest.raises(TypeError, match=r"unknown key\(s\) \['lr_typo'\]"):
        rconf.resolve_rllib_config("ppo", "auv_coord_v0", hyperparams={"lr_typo": 1.0})
    with pytest.raises(TypeError, match="model: unknown key"):
        rconf.resolve_rllib_config("ppo", "auv_coord_v0", hyperparams={"model": {"depth": 2}})
    with pytest.raises(ValueError, match="policies"):
        rconf.resolve_rllib_config("ppo", "auv_coord_v0", hyperparams={"policies": "each"})
    with pytest.raises(ValueError, match="supports"):
        rconf.resolve_rllib_config("sac", "auv_coord_v0")
    cfg = rconf.resolve_rllib_config("ppo", "auv_coord_v0", timesteps=1000)
    assert cfg.training_kwargs()["lr"] == [[0, 3e-4], [1000, 0.0]]
    assert rconf.RLlibTrainConfig.from_dict(cfg.to_dict()) == cfg


def test_agent_classes_and_module_ids():
    cfg = rconf.resolve_rllib_config("ppo", "auv_coord_v0", hyperparams={"policies": "by_class"})
    ids, mapping = module_ids(cfg)
    assert ids == ["leader_aware", "follower"]
    # the paper graph (Figure 1): only vehicle 1 hears v0
    assert [mapping(a) for a in ("auv_1", "auv_2", "auv_3")] == \
        ["leader_aware", "follower", "follower"]
    star = agent_classes(auv_coord_env.envs.EnvConfig.from_kwargs(preset="paper", graph="star"))
    assert set(star.values()) == {"leader_aware"}


def _module(central: bool, obs_dim: int = 27, state_dim: int = 33):
    obs = gym.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float64)
    space = gym.spaces.Dict({"obs": obs, "state": gym.spaces.Box(-np.inf, np.inf,
                                                                 (state_dim,))}) if central else obs
    return FleetPPOTorchModule(observation_space=space,
                               action_space=gym.spaces.Box(-1, 1, (3,), np.float64),
                               model_config={"pi_hiddens": [8], "vf_hiddens": [8]})


def test_central_critic_reads_the_state_and_the_policy_does_not():
    torch.manual_seed(0)
    m = _module(central=True)
    obs = torch.randn(5, 27)
    s1, s2 = torch.randn(5, 33), torch.randn(5, 33)
    b1 = {Columns.OBS: {"obs": obs, "state": s1}}
    b2 = {Columns.OBS: {"obs": obs, "state": s2}}
    assert not torch.allclose(m.compute_values(b1), m.compute_values(b2))
    assert torch.equal(m.forward_inference(b1)[Columns.ACTION_DIST_INPUTS],
                       m.forward_inference(b2)[Columns.ACTION_DIST_INPUTS])
    assert m.compute_values(b1).shape == (5,)
    local = _module(central=False)
    assert local.compute_values({Columns.OBS: obs}).shape == (5,)


def test_rllib_policy_routes_agents_to_their_class_module():
    torch.manual_seed(0)
    aware, follower = _module(False), _module(False)
    pol = RLlibPolicy({"leader_aware": aware, "follower": follower})
    assert (pol.obs_dim, pol.act_dim) == (27, 3)
    obs = np.random.default_rng(0).normal(size=(2, 3, 27))
    obs[..., 5] = [1.0, 0.0, 0.0]  # LEADER_CONNECTED: only vehicle 1 hears v0
    out = pol(obs)
    assert out.shape == (2, 3, 3) and np.all(np.abs(out) <= 1.0)
    x = torch.as_tensor(obs, dtype=torch.float32)
    with torch.no_grad():
        np.testing.assert_allclose(out[:, 0], np.clip(aware.mean_action(x[:, 0]).numpy(), -1, 1))
        np.testing.assert_allclose(out[:, 1:],
                                   np.clip(follower.mean_action(x[:, 1:]).numpy(), -1, 1))
    with pytest.raises(ValueError, match="expected shape"):
        pol(np.zeros((3, 26)))
    with pytest.raises(ValueError, match="no module"):
        RLlibPolicy({"leader_aware": aware})(obs)
