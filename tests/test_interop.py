"""Other libraries on the env (issue 13, point 3; docs/interop.md).

Each test skips, saying what to install, when its library is missing: ``make interop``
installs them (the CPU torch first, then torchrl, tensordict, supersuit and BenchMARL
with torch pinned).  They run in the default suite where installed.
"""

from __future__ import annotations

import numpy as np
import pytest

HOW = "make interop (pip install torch==2.13.0, then -e '.[interop]' and benchmarl)"


def _need(module: str):
    return pytest.importorskip(module, reason=f"{module} is not installed: {HOW}")


def test_torchrl_pettingzoo_wrapper_specs_and_rollout() -> None:
    _need("torchrl")
    import torch
    from torchrl.envs.utils import check_env_specs

    from auv_coord_env.interop import torchrl_env

    env = torchrl_env(seed=0, episode_steps=30, link_faults={"loss_probability": 0.1})
    check_env_specs(env)  # specs vs. what reset/step return, infos included
    td = env.rollout(40, break_when_any_done=False)  # through one truncation and reset
    assert td["auv", "observation"].shape == (40, 3, 27)
    assert td["auv", "observation"].dtype == torch.float32
    info = td["next", "auv", "info"]
    assert {"reward_depth", "termination_code", "isolated"} <= set(info.keys())
    assert td["next", "truncated"][29].all() and not td["next", "truncated"][28].any()
    assert torch.isfinite(td["next", "auv", "reward"]).all()


def test_benchmarl_mappo_runs_a_few_hundred_frames(tmp_path) -> None:
    _need("benchmarl")
    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    from auv_coord_env.interop import benchmarl_task

    cfg = ExperimentConfig.get_from_yaml()
    cfg.save_folder = str(tmp_path)
    cfg.loggers = []
    cfg.max_n_frames = 600
    cfg.on_policy_collected_frames_per_batch = 300
    cfg.on_policy_n_envs_per_worker = 2
    cfg.on_policy_minibatch_size = 100
    cfg.on_policy_n_minibatch_iters = 2
    cfg.evaluation = False
    cfg.render = False
    cfg.create_json = False
    cfg.checkpoint_at_end = False
    exp = Experiment(task=benchmarl_task(episode_steps=50),
                     algorithm_config=MappoConfig.get_from_yaml(),
                     model_config=MlpConfig.get_from_yaml(),
                     critic_model_config=MlpConfig.get_from_yaml(), seed=0, config=cfg)
    exp.run()
    assert exp.total_frames == 600 and exp.n_iters_performed == 2


def test_supersuit_sb3_with_seed_is_reproducible_and_keeps_truncation() -> None:
    _need("supersuit")
    _need("stable_baselines3")
    from stable_baselines3 import PPO

    from auv_coord_env.interop import supersuit_vec_env

    def weights() -> np.ndarray:
        venv = supersuit_vec_env(2, episode_steps=20)
        model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, seed=0, device="cpu")
        model.learn(192)
        return model.policy.state_dict()["action_net.weight"].numpy().copy()

    np.testing.assert_array_equal(weights(), weights())  # seed=0 works and fixes the run
    venv = supersuit_vec_env(2, episode_steps=3)
    venv.seed(5)
    venv.reset()
    for _ in range(3):
        venv.step_async(np.zeros((6, 3), dtype=np.float32))
        _, _, dones, infos = venv.step_wait()
    assert dones.all()
    assert all(i["TimeLimit.truncated"] and "terminal_observation" in i for i in infos)
