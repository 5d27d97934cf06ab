"""Training (stable-baselines3), the parameter-sharing VecEnv and the learned policy."""

from __future__ import annotations

import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")
pytest.importorskip("pettingzoo")

from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env

import auv_coord_env
from auv_coord_env import rl
from auv_coord_env.cli import build_parser
from auv_coord_env.cli import main as cli_main
from auv_coord_env.rl.config import parse_key_values, resolve_config, yaml_load
from auv_coord_env.rl.policy import LearnedPolicy
from auv_coord_env.rl.vec_env import SharedPolicyVecEnv

pytestmark = pytest.mark.filterwarnings(
    "ignore:.*(infinity|recommend|not able to test|unbounded|symmetric|normalized).*:UserWarning"
)

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "baselines" / "models" / "ppo_paper"
MA = "auv_coord_v0"
SINGLE = "auv_coord_env/DepthControl-v0"
FLEET = "auv_coord_env/FleetDepthControl-v0"

# a few hundred steps: just enough to exercise learn(), checkpoints and saving
TINY_PPO = {"n_steps": 32, "batch_size": 64, "n_epochs": 1}
TINY_SAC = {"learning_starts": 50, "buffer_size": 2000, "batch_size": 32}


def _train(tmp_path, algo, env, name, timesteps=256, **kw):
    hp = {**(TINY_PPO if algo == "ppo" else TINY_SAC), **kw.pop("hyperparams", {})}
    return rl.train(algo, env, timesteps, 3, tmp_path / name, n_envs=kw.pop("n_envs", 2),
                    hyperparams=hp, env_kwargs={"episode_steps": 60, **kw.pop("env_kwargs", {})},
                    final_eval=False, progress_bar=False, tensorboard=kw.pop("tensorboard", False),
                    **kw)


# ------------------------------------------------------------- optional torch
def test_core_and_envs_import_without_torch():
    code = ("import sys, auv_coord_env, auv_coord_env.envs, auv_coord_env.rl, "
            "auv_coord_env.rl.config, auv_coord_env.cli; auv_coord_env.cli.build_parser(); "
            "import auv_coord_env.envs.pettingzoo_env, auv_coord_env.envs.gym_envs; "
            "bad = [m for m in ('torch', 'stable_baselines3') if m in sys.modules]; "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_rl_train_is_the_function_not_the_module():
    assert callable(rl.train) and rl.train.__name__ == "train"
    import auv_coord_env.rl.training  # noqa: F401  (importing the module must not shadow it)

    assert callable(rl.train) and rl.train.__name__ == "train"


# ------------------------------------------------------------- SB3 env checks
@pytest.mark.parametrize("env_id", [SINGLE, FLEET])
def test_sb3_check_env(env_id):
    import gymnasium as gym

    env = gym.make(env_id, episode_steps=20)
    check_env(env.unwrapped, warn=True)
    check_env(env, warn=True)


# --------------------------------------------------------------- the adapter
def test_vec_env_spaces_are_the_pettingzoo_agents():
    pz = auv_coord_env.parallel_env(preset="paper", dtype="float64")  # v0 form, as the vec env
    venv = SharedPolicyVecEnv(4, preset="paper")
    assert venv.num_envs == 4 * 3
    assert venv.observation_space == pz.observation_space("auv_1")
    assert venv.action_space == pz.action_space("auv_1")
    assert venv.sub_env(2, 1) == 7


def test_vec_env_gives_each_agent_its_pettingzoo_observation_and_autoresets():
    """B = 1 against parallel_env, same seed and actions, through two truncations."""
    kw = {"preset": "paper", "initial_depth_range": [5.0, 30.0], "episode_steps": 15}
    pz = auv_coord_env.parallel_env(**kw, dtype="float64")  # the vec env's float64 obs
    venv = SharedPolicyVecEnv(1, **kw)
    names = pz.possible_agents
    venv.seed(11)
    obs = venv.reset()
    pz_obs, _ = pz.reset(seed=11)
    rng = np.random.default_rng(0)
    n_done = 0
    for _ in range(40):
        np.testing.assert_array_equal(obs, np.stack([pz_obs[a] for a in names]))
        act = rng.uniform(-0.3, 0.3, size=(3, 3))
        obs, rew, dones, infos = venv.step(act)
        pz_obs, pz_rew, pz_term, pz_trunc, _ = pz.step(dict(zip(names, act)))
        np.testing.assert_allclose(rew, [pz_rew[a] for a in names], rtol=1e-6)
        assert dones.tolist() == [pz_term[a] or pz_trunc[a] for a in names]
        if dones.any():
            n_done += 1
            for k, a in enumerate(names):
                np.testing.assert_array_equal(infos[k]["terminal_observation"], pz_obs[a])
                assert infos[k]["TimeLimit.truncated"] is True
                assert infos[k]["termination_reason"] is None
            pz_obs, _ = pz.reset()  # continues the generator, as the autoreset does
        else:
            assert all("terminal_observation" not in i for i in infos)
    assert n_done == 2


def test_vec_env_resets_only_the_world_that_terminated():
    venv = SharedPolicyVecEnv(2, preset="paper", initial_depths=[1.0, 12.0, 8.0])
    venv.seed(0)
    venv.reset()
    act = np.zeros((6, 3))
    act[0:3, 0] = -0.2  # world 0: trailing edge up -> nose up -> breaches the surface
    for k in range(400):  # noqa: B007 - k is read after the loop
        obs, _, dones, infos = venv.step(act)
        if dones.any():
            break
    assert dones.tolist() == [True] * 3 + [False] * 3
    assert venv.core.steps.tolist() == [0, k + 1]  # world 1 carried on
    assert infos[0]["termination_reason"] == "surface"
    assert infos[0]["TimeLimit.truncated"] is False
    assert infos[0]["terminal_observation"][0] < 0.0  # the final depth, above the surface
    np.testing.assert_array_equal(obs[0:3, 0], [1.0, 12.0, 8.0])  # world 0 restarted
    assert all("terminal_observation" not in i for i in infos[3:])


def test_vec_env_rejects_bad_actions():
    venv = SharedPolicyVecEnv(1)
    venv.reset()
    with pytest.raises(ValueError, match="expected shape"):
        venv.step(np.zeros((2, 3)))
    bad = np.zeros((3, 3))
    bad[2, 0] = np.nan
    with pytest.raises(ValueError, match=r"sub-env\(s\) \[2\]"):
        venv.step(bad)


# ------------------------------------------------------------------ configs
def test_shipped_configs_resolve_for_every_env():
    for algo in rl.ALGOS:
        for env in rl.ENV_IDS:
            cfg = resolve_config(algo, env)
            assert cfg.algo == algo and cfg.env == env and cfg.n_timesteps >= 1
            kw = cfg.algo_kwargs()  # builds activation and schedules
            assert "policy_kwargs" in kw


def test_config_errors_name_the_offender(tmp_path):
    with pytest.raises(ValueError, match="'dqn'"):
        resolve_config("dqn", MA)
    with pytest.raises(ValueError, match="'CartPole-v1'"):
        resolve_config("ppo", "CartPole-v1")
    with pytest.raises(TypeError, match=r"\['learning_rat'\]"):
        resolve_config("ppo", MA, hyperparams={"learning_rat": 1e-3})
    with pytest.raises(TypeError, match=r"\['buffer_size'\]"):  # a SAC key given to PPO
        resolve_config("ppo", MA, hyperparams={"buffer_size": 10})
    with pytest.raises(TypeError, match=r"\['norm_ob'\]"):
        resolve_config("ppo", MA, hyperparams={"normalize": {"norm_ob": True}})
    with pytest.raises(ValueError, match="'swish2'"):
        resolve_config("ppo", MA, hyperparams={"policy_kwargs": {"activation_fn": "swish2"}})
    with pytest.raises(ValueError, match="no section for env"):
        resolve_config("ppo", MA, config={SINGLE: {"n_timesteps": 10}})
    f = tmp_path / "c.yaml"
    f.write_text(f"{MA}:\n  n_timesteps: 1e3\n  gamma: 0.99\n  n_stepz: 8\n")
    with pytest.raises(TypeError, match=r"\['n_stepz'\]"):
        resolve_config("ppo", MA, config=f)
    with pytest.raises(TypeError, match=r"unknown config key\(s\) \['depht'\]"):
        rl.train("ppo", MA, 64, 0, tmp_path / "x", env_kwargs={"depht": 3}, final_eval=False)
    with pytest.raises(ValueError, match="KEY=VALUE"):
        parse_key_values(["gamma0.9"])


def test_yaml_reads_floats_and_overrides_merge():
    assert yaml_load("a: 3e-4\nb: 1.0e6\nc: 7") == {"a": 3e-4, "b": 1e6, "c": 7}
    cfg = resolve_config("ppo", MA, env_kwargs={"episode_steps": 10}, timesteps=1e3)
    assert cfg.env_kwargs["episode_steps"] == 10 and "episode_duration" not in cfg.env_kwargs
    assert cfg.n_timesteps == 1000
    cfg = resolve_config("ppo", MA, hyperparams={"learning_rate": "lin_1e-3"})
    assert cfg.algo_kwargs()["learning_rate"](0.5) == pytest.approx(5e-4)


# ----------------------------------------------------------------- training
@pytest.mark.parametrize("algo,env", [("ppo", MA), ("ppo", SINGLE), ("sac", SINGLE)])
def test_train_saves_model_config_versions_and_reloads(tmp_path, algo, env):
    res = _train(tmp_path, algo, env, f"{algo}_{env.replace('/', '_')}", tensorboard=True)
    out = res.out
    for name in ("model.zip", "vecnormalize.pkl", "config.yaml", "run.yaml"):
        assert (out / name).is_file(), name
    assert list((out / "tb").rglob("events.out.tfevents*"))
    run = yaml.safe_load((out / "run.yaml").read_text())
    assert run["seed"] == 3 and run["num_timesteps"] == res.num_timesteps >= 256
    assert run["wall_time_s"] > 0
    assert set(run["versions"]) >= {"python", "numpy", "torch", "stable-baselines3",
                                    "gymnasium", "pettingzoo", "auv-coord-env"}
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert saved["algo"] == algo and saved["env"] == env
    assert rl.TrainConfig.from_dict(saved) == res.config

    pol = LearnedPolicy.load(out)
    again = LearnedPolicy.load(out / "model.zip")
    obs = np.random.default_rng(1).normal(10.0, 5.0, size=(5, pol.obs_dim))
    a = pol(obs)
    assert a.shape == (5, pol.act_dim) and a.dtype == np.float64
    np.testing.assert_array_equal(a, pol(obs))
    np.testing.assert_array_equal(a, again(obs))
    # the same as SB3 itself with the saved VecNormalize statistics
    model = type(pol.model).load(out / "model.zip", device="cpu")
    with (out / "vecnormalize.pkl").open("rb") as fh:
        vn = pickle.load(fh)
    ref, _ = model.predict(vn.normalize_obs(obs), deterministic=True)
    np.testing.assert_allclose(a, ref, rtol=0, atol=1e-6)
    assert np.all(a >= -1.0) and np.all(a <= 1.0)
    # batched over leading axes
    assert pol(obs.reshape(5, 1, -1)).shape == (5, 1, pol.act_dim)
    with pytest.raises(ValueError, match="expected shape"):
        pol(obs[:, :-1])


def test_refuses_to_overwrite_a_model(tmp_path):
    _train(tmp_path, "ppo", SINGLE, "run", timesteps=64, n_envs=1,
               hyperparams={"batch_size": 32})
    with pytest.raises(FileExistsError, match="overwrite"):
        _train(tmp_path, "ppo", SINGLE, "run", timesteps=64, n_envs=1,
               hyperparams={"batch_size": 32})


def test_resume_continues_the_step_count(tmp_path):
    first = _train(tmp_path, "ppo", MA, "run", timesteps=384, checkpoint_freq=192)
    ckpts = sorted((first.out / "checkpoints").glob("model_*_steps.zip"))
    assert [p.name for p in ckpts] == ["model_192_steps.zip", "model_384_steps.zip"]
    assert (first.out / "checkpoints" / "model_vecnormalize_192_steps.pkl").is_file()
    meta = yaml.safe_load((first.out / "checkpoints" / "model_192_steps.yaml").read_text())
    assert meta["num_timesteps"] == 192 and meta["seed"] == 3 and "versions" in meta

    res = _train(tmp_path, "ppo", MA, "resumed", timesteps=768, resume=ckpts[0])
    run = yaml.safe_load((res.out / "run.yaml").read_text())
    assert run["resumed_from"] == str(ckpts[0])
    assert res.num_timesteps == run["num_timesteps"] == 768
    assert run["timesteps_this_run"] == 768 - 192
    assert PPO.load(res.model_path, device="cpu").num_timesteps == 768
    # the restored VecNormalize statistics kept counting from the checkpoint's
    with (first.out / "checkpoints" / "model_vecnormalize_192_steps.pkl").open("rb") as fh:
        before = pickle.load(fh).obs_rms.count
    with (res.out / "vecnormalize.pkl").open("rb") as fh:
        after = pickle.load(fh).obs_rms.count
    assert after > before + 500
    with pytest.raises(ValueError, match="already >="):
        _train(tmp_path, "ppo", MA, "again", timesteps=192, resume=ckpts[0])


def test_segment_seed_is_the_seed_for_a_fresh_run_and_new_after_a_checkpoint():
    assert rl.segment_seed(3, 0) == 3  # fresh runs keep their streams
    seeds = {rl.segment_seed(3, n) for n in (192, 384, 10_000)} | {rl.segment_seed(4, 192)}
    assert len(seeds) == 4 and 3 not in seeds
    assert all(0 <= s < 2**31 for s in seeds)
    assert rl.segment_seed(3, np.int64(192)) == rl.segment_seed(3, 192)
    for args, name in (((-1, 5), "seed"), ((1.5, 5), "seed"), ((3, -1), "timesteps_done"),
                       ((3, True), "timesteps_done")):
        with pytest.raises(ValueError, match=f"^{name}: expected an integer >= 0"):
            rl.segment_seed(*args)


def test_resume_is_a_new_reproducible_segment_not_a_replay(tmp_path, monkeypatch):
    """The bug: a resume seeded the env and SB3 with the original seed, so its first
    episodes replayed the start of the run (the same random initial depths)."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    from auv_coord_env.rl import training

    resets = []  # the raw observations of every reset() of the env each train() built

    class _Record(VecEnvWrapper):
        def reset(self):
            obs = self.venv.reset()
            resets.append(obs.copy())
            return obs

        def step_wait(self):
            return self.venv.step_wait()

    make_env = training.make_env
    monkeypatch.setattr(training, "make_env", lambda cfg, seed=None: _Record(make_env(cfg, seed)))
    first = _train(tmp_path, "ppo", MA, "run", timesteps=192, checkpoint_freq=192)
    ckpt = first.out / "checkpoints" / "model_192_steps.zip"
    a = _train(tmp_path, "ppo", MA, "a", timesteps=384, resume=ckpt, checkpoint_freq=192)
    b = _train(tmp_path, "ppo", MA, "b", timesteps=384, resume=ckpt)
    assert len(resets) == 3  # learn() resets once; episodes end inside the VecEnv

    # initial depths are drawn from [2, 38] m: the resumed segment starts elsewhere ...
    assert first.config.env_kwargs["initial_depth_range"] == [2.0, 38.0]
    np.testing.assert_array_equal(resets[0], make_env(first.config, 3).reset())
    assert not np.allclose(resets[1], resets[0])
    seg = rl.segment_seed(3, 192)
    np.testing.assert_array_equal(resets[1], make_env(first.config, seg).reset())
    # ... and the same everywhere it is resumed
    np.testing.assert_array_equal(resets[2], resets[1])
    pol_a, pol_b = LearnedPolicy.load(a.out), LearnedPolicy.load(b.out)
    obs = np.random.default_rng(1).normal(10.0, 5.0, size=(5, pol_a.obs_dim))
    np.testing.assert_array_equal(pol_a(obs), pol_b(obs))
    assert not np.array_equal(pol_a(obs), LearnedPolicy.load(ckpt)(obs))  # it did train

    run0, run_a = (yaml.safe_load((r.out / "run.yaml").read_text()) for r in (first, a))
    assert (run0["seed"], run0["segment_seed"], run0["segment_start_timesteps"]) == (3, 3, 0)
    assert (run_a["seed"], run_a["segment_seed"], run_a["segment_start_timesteps"]) == (3, seg, 192)
    meta = yaml.safe_load((a.out / "checkpoints" / "model_384_steps.yaml").read_text())
    assert (meta["seed"], meta["segment_seed"], meta["segment_start_timesteps"]) == (3, seg, 192)



def test_resume_with_another_seed_warns(tmp_path):
    first = _train(tmp_path, "ppo", MA, "run", timesteps=192, checkpoint_freq=192)
    ckpt = first.out / "checkpoints" / "model_192_steps.zip"
    hp = dict(TINY_PPO)
    with pytest.warns(UserWarning, match=r"seeded with 3, this segment with seed=5"):
        rl.train("ppo", MA, 384, 5, tmp_path / "other", n_envs=2, hyperparams=hp,
                 env_kwargs={"episode_steps": 60}, final_eval=False, progress_bar=False,
                 tensorboard=False, resume=ckpt)


def test_cli_train_and_help(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(["train", "--help"])
    assert exc.value.code == 0
    assert "--resume" in capsys.readouterr().out
    out = tmp_path / "cli"
    rc = cli_main(["train", "--algo", "ppo", "--env", SINGLE, "--timesteps", "64",
                   "--out", str(out), "--n-envs", "1", "--no-tensorboard", "--no-progress-bar",
                   "--env-kwargs", "episode_steps=30", "initial_depth_range=[10, 30]",
                   "--hyperparams", "n_steps=32", "batch_size=32", "n_epochs=1"])
    assert rc == 0 and (out / "model.zip").is_file()
    cfg = yaml.safe_load((out / "config.yaml").read_text())
    assert cfg["env_kwargs"]["initial_depth_range"] == [10, 30]
    assert cfg["env_kwargs"]["episode_steps"] == 30 and "episode_duration" not in cfg["env_kwargs"]
    run = yaml.safe_load((out / "run.yaml").read_text())
    assert run["command"][:2] == ["auv-coord", "train"]
    with pytest.raises(SystemExit):
        build_parser().parse_args(["train", "--algo", "a2c", "--env", MA, "--out", "x"])


def test_progress_bar_is_off_under_ci(monkeypatch):
    from auv_coord_env.rl.training import _progress_bar_default

    monkeypatch.setenv("CI", "true")
    assert _progress_bar_default() is False


# ------------------------------------------------------------ shipped model
def test_shipped_model_acts_on_the_paper_env():
    files = {p.name for p in SHIPPED.iterdir()}
    assert {"model.zip", "config.yaml", "run.yaml", "TRAINING.md"} <= files
    assert sum(p.stat().st_size for p in SHIPPED.rglob("*") if p.is_file()) < 2 * 2**20
    pol = LearnedPolicy.load(SHIPPED)
    pol.reset()
    env = auv_coord_env.parallel_env(preset="paper")
    obs, _ = env.reset(seed=0)
    for _ in range(200):
        actions = pol.act(obs)
        assert set(actions) == set(env.agents)
        for agent, a in actions.items():
            assert env.action_space(agent).contains(a)
        obs, _, terms, _, _ = env.step(actions)
        assert not any(terms.values())
    # batched call on (B, N, obs_dim) agrees with the per-agent dict call, up to float32
    # rounding (torch's matmul is not bit-identical across batch sizes: 6 rows vs 3)
    batch = np.stack([np.stack([obs[a] for a in env.possible_agents])] * 2)
    np.testing.assert_allclose(pol(batch)[1], np.stack(list(pol.act(obs).values())),
                               rtol=0, atol=1e-6)


@pytest.mark.parametrize("name", ["ppo_paper", "ppo_paper_faults", "ppo_fleet",
                                  "ppo_fleet_pid"])
def test_the_mean_action_shortcut_is_predict_bit_for_bit(name):
    """LearnedPolicy skips SB3's predict wrapper for Gaussian actors; the actions are
    predict's own, bit for bit, on observations far outside the training range too."""
    pol = LearnedPolicy.load(SHIPPED.parent / name)
    assert pol._mean_action is not None
    obs = np.random.default_rng(3).standard_normal((7, 4, pol.obs_dim)) * 5.0
    pol.reset()  # the same memory state for both calls (a recurrent policy's)
    fast = pol(obs)
    shortcut, pol._mean_action = pol._mean_action, None
    try:
        pol.reset()
        np.testing.assert_array_equal(fast, pol(obs))
    finally:
        pol._mean_action = shortcut


def test_sac_keeps_sb3_predict():
    import gymnasium as gym
    from stable_baselines3 import SAC

    env = gym.make(FLEET, episode_steps=20)
    model = SAC("MlpPolicy", env, learning_starts=0, buffer_size=100, seed=0)
    pol = LearnedPolicy(model)
    assert pol._mean_action is None  # a squashed actor: predict stays
    obs = np.zeros((2, pol.obs_dim))
    np.testing.assert_array_equal(pol(obs), model.policy.predict(obs, deterministic=True)[0])
    env.close()


@pytest.mark.slow
def test_short_paper_training_survives_the_paper_episode(tmp_path):
    """8 M steps (3-4 minutes on one core) of PPO with the shipped config fly the whole 300 s
    paper episode.  (With seed 0, 1 M and 4 M steps are not enough: the paper episode ends
    early, at max_pitch / surface.)"""
    res = rl.train("ppo", MA, 8_000_000, 0, tmp_path / "paper", progress_bar=False,
                   tensorboard=False)
    assert res.eval["termination_reason"] is None and res.eval["duration"] == 300.0
    assert res.eval["max_abs_rudder_deg"] <= 15.0 + 1e-9


def test_shipped_fault_trained_model_flies_a_faulty_paper_env():
    path = SHIPPED.parent / "ppo_paper_faults"
    expected = {"model.zip", "config.yaml", "run.yaml", "TRAINING.md"}
    assert expected <= {p.name for p in path.iterdir()}
    cfg = yaml.safe_load((path / "config.yaml").read_text())
    assert cfg["env_kwargs"]["link_faults"]["delay_steps"] == 4  # it was trained with faults
    pol = LearnedPolicy.load(path)
    env = auv_coord_env.parallel_env(preset="paper", link_faults={"delay_steps": 10})
    obs, _ = env.reset(seed=0)
    for _ in range(200):
        obs, _, terms, _, _ = env.step(pol.act(obs))
        assert not any(terms.values())
    assert all(np.isfinite(o).all() for o in obs.values())


def test_the_final_evaluation_observes_the_paper_as_the_run_was_trained(tmp_path):
    """A run trained with observation keys (a fixed n_slots, the integral memory) is
    evaluated on the paper scenario with the same keys (it crashed on the paper's own
    K = 2 layout before): eval.yaml records them."""
    import yaml

    keys = {"n_slots": 3, "message_dim": 0, "observation_memory": "integral"}
    res = rl.train("ppo", MA, 64, 0, tmp_path / "k3", n_envs=2, hyperparams=TINY_PPO,
                   env_kwargs={"episode_steps": 20, **keys}, progress_bar=False,
                   tensorboard=False)
    doc = yaml.safe_load((tmp_path / "k3" / "eval.yaml").read_text())
    assert doc["env_kwargs"] == {"preset": "paper", **keys}
    assert res.eval is not None and res.eval["duration"] > 0.0  # untrained: may end early
