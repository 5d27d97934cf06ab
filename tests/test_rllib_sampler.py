"""FleetEnvRunner's array sampling (rl/rllib/sampler.py) against RLlib's own sampling loop.

The array path must hand the learner the episodes that RLlib's ``MultiAgentEnvRunner``
loop builds: same chunks, ids, lookback, data, flags and metrics.  With ``explore=False``
both paths act deterministically, so they are compared chunk by chunk over several
``sample()`` calls in which worlds end at different steps.  With ``explore=True`` the
draws differ (RLlib orders a world's agents by a set), so the sampled actions are checked
against the module's distribution and replayed through the env.  Needs ray[rllib].
"""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
pytest.importorskip("ray.rllib", reason="the distributed extra (ray[rllib]) is not installed: "
                    "make distributed (or pip install -e '.[distributed]')")
torch = pytest.importorskip("torch")

import tree
from ray.rllib.callbacks.callbacks import RLlibCallback
from ray.rllib.core.columns import Columns
from ray.rllib.utils import metrics as M

from auv_coord_env.rl.rllib import config as rconf
from auv_coord_env.rl.rllib.env import FleetEnvRunner, FleetVectorMultiAgentEnv
from auv_coord_env.rl.rllib.training import build_ppo_config

# 1.6 s episodes from 1-6 m: with the policy's mean biased to one rudder side, worlds
# breach the surface (terminate) at different steps and others reach the time limit
ENV = {"episode_duration": 1.6, "initial_depth_range": [1.0, 6.0]}
B = 4


def _runner(array_sampling: bool, *, policies: str = "shared", central: bool = False,
            env: dict | None = None, **hyper):
    cfg = rconf.resolve_rllib_config(
        "ppo", "auv_coord_v0", timesteps=100, n_envs=B, num_env_runners=0,
        env_kwargs=env or ENV,
        hyperparams={"rollout_fragment_length": 25, "train_batch_size_per_learner": 100,
                     "policies": policies, "central_critic": central, **hyper})
    runner = FleetEnvRunner(config=build_ppo_config(cfg, seed=0))
    runner.array_sampling = array_sampling
    return runner


def _bias(runner, shift: float) -> None:
    """Shift every module's mean rudder command (random weights otherwise)."""
    with torch.no_grad():
        for mid in runner.module.keys():
            runner.module[mid].pi[-1].bias[0] += shift


def _same_weights(src, dst) -> None:
    dst.module.set_state(src.module.get_state())


def _buffers(buf):
    return buf.data, buf.lookback


def _close(a, b, what):
    fa, fb = tree.flatten(a), tree.flatten(b)
    assert len(fa) == len(fb), what
    for x, y in zip(fa, fb):
        x, y = np.asarray(x), np.asarray(y)
        assert x.dtype == y.dtype, f"{what}: dtype {x.dtype} vs {y.dtype}"
        np.testing.assert_allclose(x, y, rtol=1e-5, atol=1e-6, err_msg=what)


def _compare_chunk(a, b, what: str) -> None:
    """Two MultiAgentEpisode chunks hold the same data, lookback, steps and flags."""
    assert (a.env_t_started, a.env_t, len(a)) == (b.env_t_started, b.env_t, len(b)), what
    assert (a.is_terminated, a.is_truncated) == (b.is_terminated, b.is_truncated), what
    assert a.is_numpy == b.is_numpy, what
    assert sorted(a.agent_episodes) == sorted(b.agent_episodes), what
    for aid in a.agent_episodes:
        sa, sb = a.agent_episodes[aid], b.agent_episodes[aid]
        w = f"{what} {aid}"
        assert sa.module_id == sb.module_id, w
        assert (sa.t_started, sa.t, sa.is_terminated, sa.is_truncated) == \
            (sb.t_started, sb.t, sb.is_terminated, sb.is_truncated), w
        for name in ("observations", "actions", "rewards"):
            da, la = _buffers(getattr(sa, name))
            db, lb = _buffers(getattr(sb, name))
            assert la == lb, f"{w} {name} lookback"
            _close(da, db, f"{w} {name}")
        assert sorted(sa.extra_model_outputs) == sorted(sb.extra_model_outputs), w
        for k in sa.extra_model_outputs:
            da, la = _buffers(sa.extra_model_outputs[k])
            db, lb = _buffers(sb.extra_model_outputs[k])
            assert la == lb, f"{w} {k} lookback"
            _close(da, db, f"{w} {k}")
        ma, mb = a.env_t_to_agent_t[aid], b.env_t_to_agent_t[aid]
        assert (list(ma.data), ma.lookback) == (list(mb.data), mb.lookback), f"{w} env_t_to_agent_t"


def _labels(ids):
    """Ids relabelled by first appearance (the uuids differ, their pattern must not)."""
    seen: dict = {}
    return [seen.setdefault(i, len(seen)) for i in ids]


_METRICS = (M.EPISODE_RETURN_MEAN, M.EPISODE_LEN_MEAN, M.NUM_EPISODES,
            M.NUM_ENV_STEPS_SAMPLED, M.NUM_ENV_STEPS_SAMPLED_LIFETIME,
            M.NUM_AGENT_STEPS_SAMPLED_LIFETIME, M.NUM_MODULE_STEPS_SAMPLED_LIFETIME,
            M.EPISODE_AGENT_RETURN_MEAN, M.EPISODE_MODULE_RETURN_MEAN, M.EPISODE_AGENT_STEPS,
            M.EPISODE_LEN_MAX, M.EPISODE_LEN_MIN, M.EPISODE_RETURN_MAX, M.EPISODE_RETURN_MIN)


@pytest.mark.parametrize("policies,central", [("shared", False), ("by_class", True)],
                         ids=["shared", "by_class+central_critic"])
def test_array_sampling_builds_rllibs_episodes(policies, central):
    """explore=False: three sample() calls of the array path and of RLlib's loop give the
    same chunks (data, lookback, flags, steps, id pattern) and the same episode metrics,
    with worlds ending at different steps inside the calls."""
    arr, ref = _runner(True, policies=policies, central=central), \
        _runner(False, policies=policies, central=central)
    _bias(arr, -1.0)
    _same_weights(arr, ref)
    ids_a, ids_b, agent_ids_a, agent_ids_b = [], [], [], []
    ended = set()
    for call, n in enumerate((100, 160, 60)):
        ea = arr.sample(num_timesteps=n, explore=False)
        eb = ref.sample(num_timesteps=n, explore=False)
        assert (arr.last_sampling, ref.last_sampling) == ("arrays", "rllib")
        assert len(ea) == len(eb)
        for k, (a, b) in enumerate(zip(ea, eb)):
            _compare_chunk(a, b, f"call {call} chunk {k}")
            ids_a.append(a.id_)
            ids_b.append(b.id_)
            agent_ids_a += sorted(a.agent_episode_ids.items())
            agent_ids_b += sorted(b.agent_episode_ids.items())
            if a.is_done:
                ended.add((a.env_t, a.is_terminated))
    assert _labels(ids_a) == _labels(ids_b)
    assert _labels(agent_ids_a) == _labels(agent_ids_b)
    # the case this test is for: episodes ended at several lengths, by both causes
    assert len({t for t, _ in ended}) >= 3 and {term for _, term in ended} == {True, False}
    ma, mb = arr.get_metrics(), ref.get_metrics()
    for key in _METRICS:
        if key in mb:
            _close(tree.map_structure(lambda v: float(getattr(v, "peek", lambda: v)()), ma[key]),
                   tree.map_structure(lambda v: float(getattr(v, "peek", lambda: v)()), mb[key]),
                   key)
        else:
            assert key not in ma, key
    assert mb[M.NUM_EPISODES] and mb[M.EPISODE_RETURN_MEAN]
    # the chunks' wall-clock spans: RLlib's episode duration metric is not left at 0
    assert float(getattr(ma[M.EPISODE_DURATION_SEC_MEAN], "peek", lambda: ma[
        M.EPISODE_DURATION_SEC_MEAN])()) > 0
    arr.stop()
    ref.stop()


def test_explored_actions_follow_the_module_and_replay_through_the_env():
    """explore=True: each stored action distribution input is the module's output on the
    stored observation, each log-likelihood the Gaussian's of the stored action, the
    actions vary, and replaying them through a fresh env seeded alike gives the stored
    observations and rewards."""
    env_kw = {"episode_duration": 100.0, "initial_depth_range": [5.0, 15.0]}
    runner = _runner(True, env=env_kw)
    episodes = runner.sample(num_timesteps=B * 30, explore=True)
    assert runner.last_sampling == "arrays"
    assert len(episodes) == B and not any(e.is_done for e in episodes)  # one chunk per world
    module = runner.module["shared"]
    names = runner.env.names
    acts = np.stack([np.stack([e.agent_episodes[n].actions.data for n in names], axis=1)
                     for e in episodes], axis=1)  # (T, B, N, A)
    assert acts.dtype == np.float32 and acts.shape[:3] == (30, B, 3)
    assert acts[..., 0].std() > 0.05  # sampled, not the mean
    for e in episodes:
        for n in names:
            sa = e.agent_episodes[n]
            obs = torch.from_numpy(np.asarray(sa.observations.data[:-1])).float()
            with torch.no_grad():
                inputs = module.forward_exploration({Columns.OBS: obs})[Columns.ACTION_DIST_INPUTS]
            stored = sa.extra_model_outputs[Columns.ACTION_DIST_INPUTS].data
            np.testing.assert_allclose(stored, inputs.numpy(), rtol=1e-5, atol=1e-6)
            dist = module.get_exploration_action_dist_cls().from_logits(inputs)
            logp = dist.logp(torch.from_numpy(np.asarray(sa.actions.data))).numpy()
            np.testing.assert_allclose(sa.extra_model_outputs[Columns.ACTION_LOGP].data, logp,
                                       rtol=1e-5, atol=1e-5)
            seq = sa.extra_model_outputs[M.WEIGHTS_SEQ_NO].data
            assert (np.asarray(seq) == runner.weights_seq_no).all()
    replay = FleetVectorMultiAgentEnv(dict(runner.config.env_config), B)
    obs, _ = replay.reset_arrays(runner._seed)
    for t in range(30):
        for b, e in enumerate(episodes):
            for i, n in enumerate(names):
                np.testing.assert_array_equal(obs[b, i], e.agent_episodes[n].observations.data[t])
        obs, rew, _, _ = replay.step_arrays(acts[t].astype(np.float64))
        for b, e in enumerate(episodes):
            for i, n in enumerate(names):
                assert rew[b, i] == e.agent_episodes[n].rewards.data[t]
    runner.stop()


class _StepCounter(RLlibCallback):
    def on_episode_step(self, *, episode, **kwargs):
        pass


def test_what_array_sampling_does_not_reproduce_takes_rllibs_loop():
    """num_episodes, random actions and per-episode callbacks take RLlib's loop (the
    worlds are reset on each switch); the array path resumes afterwards."""
    runner = _runner(True)
    first = runner.sample(num_timesteps=40, explore=True)
    assert runner.last_sampling == "arrays" and all(e.env_t == 10 for e in first)
    runner.sample(num_episodes=2, explore=True)
    assert runner.last_sampling == "rllib"
    runner.sample(num_timesteps=40, random_actions=True)
    assert runner.last_sampling == "rllib"
    runner.config._is_frozen = False  # (a setting the array path does not reproduce)
    runner.config.episode_lookback_horizon = 3
    # (fresh episodes: RLlib's own cut() with a 3-step lookback fails over random-action
    # steps, which carry no distribution inputs)
    runner.sample(num_timesteps=40, explore=True, force_reset=True)
    assert runner.last_sampling == "rllib"
    runner.config.episode_lookback_horizon = 1
    again = runner.sample(num_timesteps=40, explore=True)
    assert runner.last_sampling == "arrays"
    for e in again:
        e.validate()
    # a fresh episode after the switch (RLlib's episodes did not know the array worlds)
    assert all(e.env_t_started == 0 for e in again)
    runner.stop()
    cb = _runner(True)
    cb._callbacks = [_StepCounter()]  # RLlib's runner attribute: the callbacks it calls
    cb.sample(num_timesteps=40, explore=True)
    assert cb.last_sampling == "rllib"
    cb.stop()


class _AlternatingModules:
    """A policy_mapping_fn that depends on the episode: every agent of an episode maps to
    one module, the two modules taking turns episode by episode (as self-play leagues
    map by episode)."""

    def __init__(self, modules, n_agents):
        self.modules, self.n, self.calls = modules, n_agents, 0

    def __call__(self, agent_id, episode=None, **kwargs):
        mid = self.modules[(self.calls // self.n) % 2]
        self.calls += 1
        return mid


def test_a_reset_world_acts_with_its_new_episodes_modules():
    """With an episode-dependent mapping, every stored step's distribution inputs are the
    forward pass of the module its chunk records, also right after an autoreset."""
    cfg = rconf.resolve_rllib_config(
        "ppo", "auv_coord_v0", timesteps=100, n_envs=B, num_env_runners=0, env_kwargs=ENV,
        hyperparams={"rollout_fragment_length": 25, "train_batch_size_per_learner": 100,
                     "policies": "by_class"})
    algo_cfg = build_ppo_config(cfg, seed=0).multi_agent(
        policy_mapping_fn=_AlternatingModules(["leader_aware", "follower"], 3))
    runner = FleetEnvRunner(config=algo_cfg)
    _bias(runner, -1.0)  # episodes end within the calls (surface breaches)
    modules_seen, resets = set(), 0
    for n in (100, 160, 60):
        for ep in runner.sample(num_timesteps=n, explore=False):
            assert runner.last_sampling == "arrays"
            resets += ep.env_t_started == 0
            for sa in ep.agent_episodes.values():
                modules_seen.add(sa.module_id)
                obs = torch.from_numpy(np.asarray(sa.observations.data[:-1])).float()
                with torch.no_grad():
                    want = runner.module[sa.module_id].forward_inference(
                        {Columns.OBS: obs})[Columns.ACTION_DIST_INPUTS].numpy()
                np.testing.assert_allclose(
                    sa.extra_model_outputs[Columns.ACTION_DIST_INPUTS].data, want,
                    rtol=1e-5, atol=1e-6, err_msg=f"{ep.id_} {sa.agent_id} {sa.module_id}")
    assert modules_seen == {"leader_aware", "follower"} and resets > B
    runner.stop()


@pytest.mark.parametrize("restart", [False, True])
def test_a_failed_env_step_is_handled_as_rllib_handles_it(restart):
    """A failing env step: RuntimeError (and fresh episodes at the next call) without
    restart_failed_sub_environments; with it, the env is recreated and the call returns
    its steps from fresh episodes.  Either way the failure is counted."""
    runner = _runner(True, env={"episode_duration": 100.0, "initial_depth_range": [5, 15]})
    if restart:
        runner.config._is_frozen = False  # (the runner keeps the config it was given)
        runner.config.restart_failed_sub_environments = True
    runner.sample(num_timesteps=40, explore=True)
    calls = {"n": 0}
    real = runner.env.step_arrays

    def flaky(actions):
        calls["n"] += 1
        if calls["n"] == 5:
            raise ValueError("a sensor died")
        return real(actions)

    runner.env.step_arrays = flaky
    if not restart:
        with pytest.raises(RuntimeError, match="a sensor died"):
            runner.sample(num_timesteps=40, explore=True)
    else:
        eps = runner.sample(num_timesteps=40, explore=True)
        assert sum(len(e) for e in eps) == 40 and runner.env.step_arrays is not flaky
        assert all(e.env_t_started == 0 for e in eps)  # recreated: fresh episodes
    after = runner.sample(num_timesteps=40, explore=True)
    assert runner.last_sampling == "arrays"
    assert all(len(e) == 10 for e in after)
    if not restart:  # the failed call's worlds were dropped: fresh episodes
        assert all(e.env_t_started == 0 for e in after)
    metrics = runner.get_metrics()
    assert float(getattr(metrics["num_env_step_failures"], "peek",
                         lambda: metrics["num_env_step_failures"])()) == 1
    runner.stop()


def test_step_arrays_checks_its_input():
    env = FleetVectorMultiAgentEnv(ENV, 2)
    env.reset_arrays(0)
    with pytest.raises(ValueError, match=r"actions: expected shape \(B, N, action_dim\)"):
        env.step_arrays(np.zeros((2, 3, 2)))
    bad = np.zeros((2, 3, 3))
    bad[1, 2, 0] = np.nan
    with pytest.raises(ValueError, match="actions: must be finite; world 1, agent 'auv_3'"):
        env.step_arrays(bad)


def test_bench_rllib_runner_section_runs_every_route():
    """benchmarks/bench_rllib.py's runner section, tiny: every route samples and the
    ratios are over the shipped (array) runner."""
    import importlib.util
    import sys
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_rllib.py"
    spec = importlib.util.spec_from_file_location("_bench_rllib", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    res = mod.section_runner(worlds=4, repeats=1, budget=80)
    rates = res["agent_steps_per_s"]
    assert set(rates) == {"generic x1", "generic x4", "native loop x4", "native x4"}
    assert all(r > 0 for r in rates.values())
    assert set(res["native_over"]) == {"generic x1", "generic x4", "native loop x4"}
