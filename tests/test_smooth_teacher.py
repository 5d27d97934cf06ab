"""The smooth, message-free SMC (``auv_coord_env.control.smooth``) and its policy, the
DAgger teacher option (``baselines.smooth``, ``rl.dagger --teacher smooth``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from auv_coord_env.control.smc import (
    DepthLoopGains,
    SlidingModeController,
    SMCGains,
    critically_damped_step,
)
from auv_coord_env.control.smooth import SmoothGains, SmoothSlidingModeController
from auv_coord_env.dynamics import PAPER_AUV
from auv_coord_env.envs.config import EnvConfig
from auv_coord_env.envs.core import FleetCore
from baselines.smooth import TEACHER, SmoothSMCPolicy, make_teacher

FLEET_OBS = {"n_slots": 3, "message_dim": 0, "observation_memory": "integral"}


@pytest.mark.parametrize("name, value", [
    ("k_i", -1e-3), ("schedule_width", float("nan")), ("integral_zone", 0.0),
    ("integral_limit", -0.1), ("fast_lambda_z", 0.0), ("fast_omega_theta", float("inf"))])
def test_gains_reject_out_of_range_values_by_name(name, value):
    with pytest.raises(ValueError, match=name):
        SmoothGains(**{name: value})


def test_the_filter_step_with_a_scalar_omega_is_the_smcs():
    ctrl = SmoothSlidingModeController(PAPER_AUV.pitch_model())
    ctrl.reset((2, 3))
    rng = np.random.default_rng(0)
    st = ctrl.state
    st.theta_d, st.theta_d_rate = rng.normal(size=(2, 3)), rng.normal(size=(2, 3))
    ctrl._om, ctrl._theta_f = 0.5, rng.normal(size=(2, 3))
    want = critically_damped_step(st.theta_d, st.theta_d_rate, ctrl._theta_f, 0.5, 0.05)
    ctrl._advance_filter(np.zeros((2, 3)), 0.05)
    np.testing.assert_allclose(st.theta_d, want[0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(st.theta_d_rate, want[1], rtol=1e-12, atol=1e-15)


def _fly(policy_or_ctrl, cfg, steps=400, seed=0):
    core = FleetCore(cfg, n_worlds=2)
    policy_or_ctrl.reset()
    res = core.reset(np.random.default_rng(seed))
    actions = []
    for _ in range(steps):
        a = policy_or_ctrl(res.obs)
        actions.append(a[..., 0].copy())
        res = core.step(a)
    return np.array(actions)


def test_without_neighbours_and_additions_it_is_the_paper_smc():
    """A one-vehicle fleet that hears the leader has no neighbour term to drop; with the
    integral and the schedule off the controller is the SMC step for step."""
    cfg = EnvConfig.from_kwargs(n_vehicles=1, graph="chain", initial_depths=[12.0])
    core = FleetCore(cfg, n_worlds=2)
    own = SmoothSMCPolicy.from_env(core)
    ref = SmoothSMCPolicy.from_env(core)
    ref._new_controller = lambda: SlidingModeController(  # type: ignore[method-assign]
        ref.model, depth=ref.depth, smc=ref.smc)
    np.testing.assert_allclose(_fly(own, cfg), _fly(ref, cfg), rtol=0, atol=1e-12)


def test_the_teacher_acts_on_the_fleet_observation_without_messages():
    cfg = EnvConfig.from_kwargs(preset="paper", **FLEET_OBS)
    core = FleetCore(cfg, n_worlds=2)
    teacher = make_teacher(core)
    assert (teacher.depth, teacher.smc, teacher.smooth) == TEACHER
    actions = _fly(teacher, cfg, steps=200)
    assert actions.shape == (200, 2, 3) and np.all(np.isfinite(actions))
    assert np.all(np.abs(actions) <= 1.0) and np.abs(actions).max() > 0


def test_the_schedule_and_the_integral_change_the_flight():
    cfg = EnvConfig.from_kwargs(preset="paper", **FLEET_OBS)
    core = FleetCore(cfg, n_worlds=2)
    depth, smc, smooth = TEACHER
    plain = make_teacher(core, (depth, smc, dataclasses.replace(smooth, schedule_width=0.0,
                                                                k_i=0.0)))
    full = make_teacher(core)
    a, b = _fly(plain, cfg, steps=600), _fly(full, cfg, steps=600)
    assert not np.allclose(a, b)


def test_make_teacher_rejects_wrong_gains():
    core = FleetCore(EnvConfig.from_kwargs(preset="paper", **FLEET_OBS), n_worlds=1)
    with pytest.raises(TypeError, match="SmoothGains"):
        make_teacher(core, (DepthLoopGains(), SMCGains(), None))  # type: ignore[arg-type]


def test_dagger_names_its_teacher_and_rejects_unknown_ones(tmp_path):
    pytest.importorskip("torch")
    pytest.importorskip("stable_baselines3")
    from auv_coord_env.rl.dagger import TEACHERS, DaggerSettings, train_dagger
    from auv_coord_env.rl.dagger import make_teacher as by_name

    assert TEACHERS == ("pid", "smooth")
    core = FleetCore(EnvConfig.from_kwargs(preset="paper", **FLEET_OBS), n_worlds=1)
    assert isinstance(by_name("smooth", core), SmoothSMCPolicy)
    with pytest.raises(ValueError, match="teacher: unknown teacher 'lqr'"):
        train_dagger(DaggerSettings(teacher="lqr"))
    log = train_dagger(DaggerSettings(iterations=1, configs_per_iter=1, worlds=2,
                                      episode_duration=2.0, epochs=1, subsample=4,
                                      teacher="smooth"), tmp_path / "run")
    assert log["settings"]["teacher"] == "smooth" and log["iterations"][0]["samples"] > 0


def test_dagger_dense_start_keeps_every_step_of_the_transient(tmp_path):
    pytest.importorskip("torch")
    pytest.importorskip("stable_baselines3")
    from auv_coord_env.rl.dagger import DaggerSettings, train_dagger

    with pytest.raises(ValueError, match="dense_start_s"):
        train_dagger(DaggerSettings(dense_start_s=-1.0))
    tiny = {"iterations": 1, "configs_per_iter": 1, "worlds": 2, "episode_duration": 2.0,
            "epochs": 1, "subsample": 10, "randomise": False}
    plain = train_dagger(DaggerSettings(**tiny))["iterations"][0]["samples"]
    dense = train_dagger(DaggerSettings(**tiny, dense_start_s=1.0))["iterations"][0]["samples"]
    # 40 steps: every 10th kept (4), or every one of the first 20, then 20 and 30 (22)
    assert (plain, dense) == (4 * 2 * 3, 22 * 2 * 3)


def test_memoryless_reference_makes_the_action_a_function_of_the_observation():
    """With ``memoryless_reference`` (and no integral) a fresh teacher given only this
    step's observation acts as the one that flew the episode; with the filter (26) kept
    it does not (its theta_d is state the observation does not carry)."""
    cfg = EnvConfig.from_kwargs(preset="paper", **FLEET_OBS)
    depth, smc, smooth = TEACHER
    for memoryless in (True, False):
        gains = (depth, smc, dataclasses.replace(smooth, k_i=0.0,
                                                  memoryless_reference=memoryless))
        core = FleetCore(cfg, n_worlds=1)
        flown = make_teacher(core, gains)
        flown.reset()
        res = core.reset(np.random.default_rng(0))
        gaps = []
        for k in range(120):
            a = flown(res.obs)
            if k % 30 == 29:
                fresh = make_teacher(core, gains)
                fresh.reset()
                gaps.append(np.abs(fresh(res.obs) - a).max())
            res = core.step(a[..., :1])
        if memoryless:
            assert max(gaps) < 1e-12
        else:
            assert max(gaps) > 1e-3


def test_memoryless_reference_must_be_a_bool():
    with pytest.raises(ValueError, match="memoryless_reference"):
        SmoothGains(memoryless_reference=1)  # type: ignore[arg-type]


def test_dagger_features_hook_widens_the_students_observation(tmp_path):
    pytest.importorskip("torch")
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from auv_coord_env.rl.dagger import DaggerSettings, train_dagger

    tiny = DaggerSettings(iterations=2, configs_per_iter=1, worlds=2, episode_duration=2.0,
                          epochs=1, polish_epochs=0, subsample=4, randomise=False,
                          teacher="smooth")
    with pytest.raises(ValueError, match="features, extra_dim"):
        train_dagger(tiny, features=lambda teacher, obs: obs[..., :2])
    seen = []

    def hook(teacher, obs):
        seen.append(teacher.batch_controller is not None)
        return np.zeros(obs.shape[:-1] + (2,))

    train_dagger(tiny, tmp_path / "run", features=hook, extra_dim=2)
    base = FleetCore(EnvConfig.from_kwargs(preset="paper", **FLEET_OBS), n_worlds=1)
    model = PPO.load(str(tmp_path / "run" / "model.zip"), device="cpu")
    assert model.observation_space.shape == (base.layout.obs_dim + 2,)
    # before the teacher's first call of an episode it has no batched controller
    assert seen[0] is False and all(seen[1:40])


def test_dagger_trains_on_the_lowpass_memory(tmp_path):
    pytest.importorskip("torch")
    pytest.importorskip("stable_baselines3")
    import yaml
    from stable_baselines3 import PPO

    from auv_coord_env.envs.task import memory_size
    from auv_coord_env.rl.dagger import DaggerSettings, train_dagger

    s = DaggerSettings(iterations=1, configs_per_iter=1, worlds=2, episode_duration=2.0,
                       epochs=1, polish_epochs=0, subsample=4, randomise=False,
                       teacher="smooth",
                       base_overrides={"observation_memory": "integral_lowpass"})
    train_dagger(s, tmp_path / "run")
    cfg = yaml.safe_load((tmp_path / "run" / "config.yaml").read_text())
    assert cfg["env_kwargs"]["observation_memory"] == "integral_lowpass"
    model = PPO.load(str(tmp_path / "run" / "model.zip"), device="cpu")
    plain = FleetCore(EnvConfig.from_kwargs(preset="paper", **FLEET_OBS), n_worlds=1)
    extra = memory_size("integral_lowpass") - 1
    assert model.observation_space.shape == (plain.layout.obs_dim + extra,)
