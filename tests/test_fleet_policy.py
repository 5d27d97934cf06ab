"""The DAgger fleet policy: the trainer (a tiny run) and the shipped model
``baselines/models/ppo_fleet`` (quick flights here; the full benchmark behind ``-m slow``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from auv_coord_env.experiments.benchmark import (
    resolve_policy,
    resolve_scenario,
    run_episodes,
)
from auv_coord_env.files import list_scenarios
from auv_coord_env.rl.dagger import DaggerSettings, train_dagger
from auv_coord_env.rl.policy import LearnedPolicy

FLEET = Path(__file__).resolve().parents[1] / "baselines" / "models" / "ppo_fleet"


@pytest.fixture(autouse=True, scope="module")
def _one_torch_thread():
    # torch's thread pool spins on a small shared machine (a forward pass of the fleet
    # policy measured 46 ms wall with 2 threads under load, far below 1 ms with one)
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def test_a_tiny_dagger_run_saves_a_policy_the_benchmark_flies(tmp_path):
    s = DaggerSettings(iterations=2, configs_per_iter=1, worlds=2, episode_duration=2.0,
                       epochs=1, subsample=4)
    log = train_dagger(s, tmp_path / "run")
    its = log["iterations"]
    assert [e["beta"] for e in its] == [1.0, 0.5]
    assert its[1]["samples"] > its[0]["samples"] > 0 and np.isfinite(its[1]["loss"])
    pol = LearnedPolicy.load(tmp_path / "run")
    assert pol.config is not None and pol.config.env_kwargs == {
        "n_slots": 3, "message_dim": 0, "observation_memory": "integral"}
    spec = resolve_policy(f"ppo:{tmp_path / 'run'}")
    sc = resolve_scenario("paper").with_duration(1.0)
    cfg = spec.config_for(sc.config)
    assert (cfg.n_slots, cfg.message_dim, cfg.observation_memory) == (3, 0, "integral")
    assert cfg.comm_graph == sc.config.comm_graph  # the physics is the scenario's
    eps = run_episodes(spec, sc, 2)
    assert len(eps) == 2 and all(e.steps == 20 for e in eps)


def test_the_polish_passes_decay_the_learning_rate_and_fit_the_aggregate_closer(tmp_path):
    """The polish stage (DaggerSettings.polish_epochs): its passes run at a rate decayed
    geometrically to polish_final_lr, and they lower the fit loss on the final aggregate
    (the reason for the stage: the teacher's small integral term, module docstring)."""
    from auv_coord_env.envs.config import EnvConfig
    from auv_coord_env.rl.dagger import Student

    s = DaggerSettings(seed=3, polish_epochs=3, polish_final_lr=1e-5)
    cfg = EnvConfig.from_kwargs(preset="paper", n_slots=3, message_dim=0,
                                observation_memory="integral")
    student = Student(cfg, s)
    rng = np.random.default_rng(0)
    X = rng.normal(size=(2048, student.model.observation_space.shape[0])).astype(np.float32)
    Y = np.tanh(X[:, :1] - 0.5 * X[:, 3:4]).astype(np.float32) * 0.3
    first = student.fit(X, Y, 2, 256, rng)
    polished = student.fit(X, Y, 3, 256, rng, lr=(s.learning_rate, s.polish_final_lr))
    assert polished < first
    assert [g["lr"] for g in student.optim.param_groups] == [pytest.approx(1e-5)]
    log = train_dagger(DaggerSettings(iterations=1, configs_per_iter=1, worlds=2,
                                      episode_duration=2.0, epochs=1, subsample=4,
                                      polish_epochs=2), tmp_path / "run")
    assert log["polish"]["epochs"] == 2 and np.isfinite(log["polish"]["loss"])
    # the run's CPU and wall time are logged (rounded to 0.1 s: a tiny run may show 0.0)
    assert all(isinstance(log[k], float) and log[k] >= 0.0
               for k in ("cpu_time_s", "wall_time_s"))


@pytest.fixture(scope="module")
def fleet():
    if not (FLEET / "model.zip").is_file():
        pytest.fail(f"the shipped fleet model is missing: {FLEET}")
    return resolve_policy(f"ppo:{FLEET}")


@pytest.mark.parametrize("name", list_scenarios())
def test_the_shipped_fleet_policy_flies_every_shipped_scenario(fleet, name):
    sc = resolve_scenario(name).with_duration(15.0)
    eps = run_episodes(fleet, sc, 2)
    for e in eps:
        assert e.termination_reason is None, (name, e.termination_reason)
        assert e.steps == sc.config.n_steps
        assert np.isfinite(e.depth).all()


def test_the_shipped_fleet_policy_carries_the_reference_memory_and_a_smooth_rudder(fleet):
    """``ppo_fleet`` is the smooth teacher's clone with the reference-filter memory
    (rl/reference_memory.py): on the first 60 s of two ``paper`` episodes (most of an
    episode's rudder movement) its rudder TV is in ASMC-bl's class (under twice its)
    and under a tenth of the PID clone's (``ppo_fleet_pid``).  The full goal (mean TV
    over the benchmark's 10 episodes <= ASMC-bl's) is the slow test below."""
    from auv_coord_env.rl.reference_memory import ReferenceMemory

    assert fleet._learned.memory == ReferenceMemory(dt=0.05)
    sc = resolve_scenario("paper").with_duration(60.0)

    def tv(spec):
        return [np.degrees(np.abs(np.diff(e.rudder, axis=0)).sum())
                for e in run_episodes(spec, sc, 2)]

    mine = tv(fleet)
    pid_clone = tv(resolve_policy(f"ppo:{FLEET.parent / 'ppo_fleet_pid'}"))
    asmc = tv(resolve_policy("asmc-bl"))
    for a, b, c in zip(mine, pid_clone, asmc):
        assert a < 0.1 * b and a < 2.0 * c, (a, b, c)


@pytest.mark.slow
@pytest.mark.parametrize("model", ["ppo_fleet", "ppo_fleet_pid"])
def test_the_shipped_fleet_policies_on_the_goal_scenarios(model):
    """The goals measured in docs/training.md (``auv-coord benchmark --episodes 10
    --seed 0``): no termination anywhere, success >= 95 % and depth IAE <= ASMC-bl's on
    every scenario; rudder TV <= ASMC-bl's on every scenario for ``ppo_fleet`` (the
    smooth teacher's clone), on the four noisy ones only for ``ppo_fleet_pid`` (the PID's
    clone has the PID's rudder on the noise-free ones, docs/training.md)."""
    from auv_coord_env.experiments.benchmark import run_benchmark

    path = FLEET.parent / model
    scenarios = ("paper", "paper_uncertain", "paper_faults", "chain5_faults",
                 "random_tree10_faults", "cycles20_faults")
    res = run_benchmark(f"asmc-bl,ppo:{path}", scenarios, episodes=10, seed=0)
    for sc in scenarios:
        rows = {p: [r for r in res.rows if r["scenario"] == sc and r["policy"] == p]
                for p in ("asmc-bl", f"ppo:{path}")}
        mine, ref = rows[f"ppo:{path}"], rows["asmc-bl"]
        assert len(mine) == 10 and not any(r["terminated"] for r in mine), sc
        assert np.mean([r["depth_iae_m_s"] for r in mine]) <= \
            np.mean([r["depth_iae_m_s"] for r in ref]), sc
        assert np.mean([r["success"] for r in mine]) >= 0.95, sc
        if model == "ppo_fleet" or sc not in ("paper", "paper_uncertain"):
            assert np.mean([r["rudder_total_variation_deg"] for r in mine]) <= \
                np.mean([r["rudder_total_variation_deg"] for r in ref]), sc
