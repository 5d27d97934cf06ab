"""How closely a cloned fleet policy follows its PID teacher near the set point.

``python benchmarks/fleet_bias.py ppo:baselines/models/ppo_fleet [more policies]``: the
PID flies 2 worlds of ``cycles20_faults`` (generator seed 1) with the fleet observation
keys; on the teacher's own states every 100th step the script reports, per policy,

* the sensitivity of the rudder action to the ``integral`` memory (finite difference of
  +5 m s, median over states; the PID's own, by the same difference of its internal
  integral, is printed first), and
* the mean and RMS of (policy action - teacher action) over t > 240 s, i.e. near the
  set point after the 20 -> 25 m descent (action units: fractions of the rudder limit).

A steady bias there is what the clone's integral memory has to cancel (slowly: the
integral term is small), so it shows as a final depth offset (``docs/training.md``,
"What did not work").
"""

from __future__ import annotations

import argparse
import copy

import numpy as np

from auv_coord_env.envs.config import EnvConfig
from auv_coord_env.envs.core import FleetCore
from auv_coord_env.rl.policy import LearnedPolicy
from baselines import make_policy

STEP = 5.0  # [m s] finite difference of the integral memory


def main() -> None:
    import torch

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser()
    ap.add_argument("policies", nargs="+", help="ppo:PATH of cloned fleet policies")
    ap.add_argument("--scenario", default="cycles20_faults")
    a = ap.parse_args()
    cfg = EnvConfig.from_kwargs(scenario=a.scenario, n_slots=3, message_dim=0,
                                observation_memory="integral")
    core = FleetCore(cfg, n_worlds=2)
    teacher = make_policy("pid", core)
    teacher.reset()
    res = core.reset(np.random.default_rng(1))
    states, actions, times, pid_sens = [], [], [], []
    for k in range(core.episode_steps):
        obs = res.obs
        if k % 100 == 0 and k > 0:
            probe = copy.deepcopy(teacher)  # the PID's integral is internal: shift it
            ctrl = probe._batch[0]  # a measurement script may reach into the policy
            ctrl.state.integral += ctrl.gains.k_i * STEP
            base = copy.deepcopy(teacher)(obs)[..., 0]
            pid_sens.append(((probe(obs)[..., 0] - base) / STEP).ravel())
        act = np.clip(teacher(obs)[..., :1], -1.0, 1.0)
        if k % 100 == 0:
            states.append(obs.reshape(-1, obs.shape[-1]).copy())
            actions.append(act.reshape(-1).copy())
            times.append(np.full(act.size, k * cfg.control_dt))
        res = core.step(act)
    X, T, t = np.concatenate(states), np.concatenate(actions), np.concatenate(times)
    late = t > 240.0
    print(f"{a.scenario}: PID d(action)/d(integral) median "
          f"{np.median(np.concatenate(pid_sens)):.2e} per m s")
    for name in a.policies:
        pol = LearnedPolicy.load(name.split(":", 1)[1])
        shifted = X.copy()
        shifted[:, -1] += STEP
        sens = (pol(shifted) - pol(X))[:, 0] / STEP
        d = pol(X)[:, 0] - T
        print(f"{name}: d(action)/d(integral) median {np.median(sens):.2e} per m s; "
              f"action - teacher for t > 240 s: mean {d[late].mean():+.2e}, "
              f"rms {np.sqrt((d[late] ** 2).mean()):.2e}")


if __name__ == "__main__":
    main()
