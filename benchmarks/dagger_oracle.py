"""Why the smooth teacher's clone has a rough rudder: DAgger with the teacher's hidden state.

``python benchmarks/dagger_oracle.py --seed 0 --out runs/oracle_s0`` runs
``python -m auv_coord_env.rl.dagger --teacher smooth`` (the same settings) with one
change: the student also sees the teacher's pitch-reference filter state (theta_d and
its rate, filter (26) of :mod:`auv_coord_env.control.smooth`), read from the teacher
before it acts on each observation.  Then it flies the student on the episodes of
``auv-coord benchmark --episodes 10 --seed 0`` of the six goal scenarios (the teacher
stepped beside it to supply that state) and prints IAE, rudder TV and success next to
the teacher's and ASMC-bl's.  ``--eval-only RUN`` skips the training.

What it tests (``docs/training.md``, "Why the clone's rudder is rough"): the teacher's
action depends on theta_d, which the fleet observation does not carry.  On the
teacher's own trajectories the pitch tracks theta_d, so the action is a function of
the observation; on the states the student visits it is not, and DAgger's labels
disagree there.  If that is the cause, the student with the state is as smooth as the
teacher.  This is a diagnostic, not a policy to ship: the student needs the teacher
running beside it, and the benchmark cannot fly the saved model.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from fleet_eval import GOAL_SCENARIOS, means_on_benchmark_episodes

from auv_coord_env.envs.config import OBSERVATION_KEYS
from auv_coord_env.envs.core import FleetCore
from auv_coord_env.experiments.benchmark import resolve_scenario
from auv_coord_env.rl.dagger import DaggerSettings, train_dagger
from auv_coord_env.rl.policy import LearnedPolicy
from auv_coord_env.rl.reference_memory import FEATURE_SCALE  # the shipped memory's scales
from baselines import make_policy
from baselines.smooth import make_teacher


def reference_state(teacher: Any, obs: np.ndarray) -> np.ndarray:
    """The teacher's (theta_d, theta_dot_d) for this step, scaled, shape (..., 2); zero
    before its first call of an episode (the filter's reset state)."""
    ctrl = teacher.batch_controller
    if ctrl is None:
        return np.zeros(obs.shape[:-1] + (2,))
    st = ctrl.state
    return np.stack([st.theta_d, st.theta_d_rate], axis=-1) * FEATURE_SCALE


class OracleStudent:
    """The trained student acting with the teacher's state (the teacher steps beside it)."""

    def __init__(self, core: FleetCore, model: Any, student: LearnedPolicy) -> None:
        self.teacher = make_teacher(core, **({} if model is None else {"model": model}))
        self.student = student

    def reset(self) -> None:
        self.teacher.reset()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        extra = reference_state(self.teacher, obs)
        self.teacher(obs)  # advance its filter on this observation
        return self.student(np.concatenate([obs, extra], axis=-1))


def evaluate(run: str, scenarios: Sequence[str] = GOAL_SCENARIOS, episodes: int = 10,
             seed: int = 0) -> dict[str, dict[str, dict[str, float]]]:
    """Per scenario: the oracle student's, the teacher's and ASMC-bl's means."""
    student = LearnedPolicy.load(run)
    assert student.config is not None  # train_dagger writes config.yaml
    # the observation keys the run was trained with (n_slots, message_dim, memory)
    keys = {k: student.config.env_kwargs[k] for k in OBSERVATION_KEYS}
    out: dict[str, dict[str, dict[str, float]]] = {}
    for name in scenarios:
        t0 = time.perf_counter()
        cfg = resolve_scenario(name).config.replace(**keys)

        def reference(core: FleetCore, model: Any) -> list:
            return [make_policy("asmc-bl", core, **({} if model is None else {"model": model}))]

        def teacher_only(core: FleetCore, model: Any) -> list:
            return [make_teacher(core, **({} if model is None else {"model": model}))]

        # ASMC-bl reads its neighbours' messages: on the scenario's own config (the
        # goal's reference); the teacher and the student on the fleet observation
        (asmc,) = means_on_benchmark_episodes(name, reference, episodes=episodes, seed=seed)
        (teacher,) = means_on_benchmark_episodes(name, teacher_only, config=cfg,
                                                 episodes=episodes, seed=seed)
        (oracle,) = means_on_benchmark_episodes(
            name, lambda core, model: [OracleStudent(core, model, student)], config=cfg,
            episodes=episodes, seed=seed)
        out[name] = {"oracle_student": oracle, "teacher": teacher, "asmc_bl": asmc}
        ok = (oracle["iae"] <= asmc["iae"] and oracle["tv"] <= asmc["tv"]
              and oracle["success"] >= 0.95 and oracle["terminated"] == 0)
        print(f"{name:22s} student IAE {oracle['iae']:8.0f} TV {oracle['tv']:10.2f} "
              f"success {oracle['success']:.2f} | teacher {teacher['iae']:8.0f} "
              f"{teacher['tv']:10.2f} | ASMC-bl {asmc['iae']:8.0f} {asmc['tv']:10.2f} "
              f"{asmc['success']:.2f} | goals {'met' if ok else 'missed'} "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)
    return out


def main(argv: list[str] | None = None) -> None:
    import torch

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="run directory to train into")
    ap.add_argument("--eval-only", default=None, metavar="RUN")
    ap.add_argument("--scenarios", default=",".join(GOAL_SCENARIOS))
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--json", default=None, help="write the table here")
    a = ap.parse_args(argv)
    run = a.eval_only
    if run is None:
        if a.out is None:
            ap.error("--out: needed to train (or give --eval-only RUN)")
        s = DaggerSettings(seed=a.seed, teacher="smooth",
                           base_overrides={"observation_memory": "integral"})
        log = train_dagger(s, a.out, features=reference_state, extra_dim=2)
        print(f"trained in {log['wall_time_s']} s wall, {log['cpu_time_s']} s CPU", flush=True)
        run = a.out
    table = evaluate(run, a.scenarios.split(","), a.episodes)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(table, fh, indent=1)


if __name__ == "__main__":
    main()
