"""A candidate DAgger teacher for the smooth-rudder goal (issue 11), flown on the goal scenarios.

``python benchmarks/smooth_teacher.py [--scenarios paper,cycles20_faults]
[--sets LAMBDA_Z:OMEGA_THETA:PHI:K_I:ZONE[:FAST_LAMBDA_Z:FAST_OMEGA_THETA:E_S[:MEMORYLESS]];...]``
flies each gain set of the smooth SMC on the episodes of ``auv-coord benchmark
--episodes 10 --seed 0`` next to ASMC-bl (the goal's reference, on the scenario's own
config) and prints mean IAE, rudder TV, success and termination, with which goal each
set meets.

Why this controller: ``benchmarks/pid_tv_pareto.py`` shows that ASMC-bl with a slower
pitch-reference filter (26) and a larger depth gain is below ASMC-bl's IAE and TV on the
noise-free scenarios, which no PID is; a teacher for the fleet policy must also act on
the fleet policy's observation, which has no message channel (``message_dim: 0``),
cancel constant moments and currents, and not chatter under sensor noise.  The
controller is :class:`auv_coord_env.control.smooth.SmoothSlidingModeController` (own
pitch error, depth integral, boundary layer, optional gain schedule on the coordinated
depth error; its docstring), flown as :class:`baselines.smooth.SmoothSMCPolicy`.

``docs/training.md`` ("A teacher for it") quotes the output; its last set is the
teacher of ``python -m auv_coord_env.rl.dagger --teacher smooth``
(:data:`baselines.smooth.TEACHER`).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from typing import Any

from fleet_eval import GOAL_SCENARIOS, means_on_benchmark_episodes

from auv_coord_env.control.smc import DepthLoopGains, SMCGains
from auv_coord_env.control.smooth import SmoothGains
from auv_coord_env.envs.core import FleetCore
from auv_coord_env.experiments.benchmark import resolve_scenario
from baselines import make_policy
from baselines.smooth import SmoothSMCPolicy, make_teacher

#: (lambda_z, omega_theta, boundary layer [rad/s], k_i [1/s^2], integral zone [m]), and
#: optionally the schedule's (fast lambda_z, fast omega_theta, e_s [m]) and then 1 for
#: ``SmoothGains.memoryless_reference`` (the filter (26) restarted from the measured
#: pitch state at every step)
SETS: tuple[tuple[float, ...], ...] = (
    (0.06, 0.4, 0.5, 0.0, 1.0),     # pid_tv_pareto's (0.06, 0.4), own pitch loop only
    (0.06, 0.4, 0.5, 0.001, 1.0),   # + the PID's integral
    (0.06, 0.4, 2.0, 0.001, 0.3),   # + a wider boundary layer, a narrower zone
    (0.06, 0.4, 5.0, 0.001, 1.0),
    (0.065, 0.4, 2.0, 0.001, 0.3),
    (0.15, 0.5, 2.0, 0.001, 1.0),   # the PID's depth gain, ASMC-bl's reference filter
    (0.15, 2.0, 2.0, 0.001, 1.0),   # and a fast reference filter: settles cycles20_faults
    (0.06, 0.4, 2.0, 0.001, 1.0, 0.15, 2.0, 1.0),   # the two, scheduled on |z_tilde|
    (0.055, 0.35, 2.0, 0.001, 1.0, 0.1, 1.0, 0.8),  # the first to meet both on paper
    (0.055, 0.33, 2.0, 0.002, 1.0, 0.1, 1.0, 1.2),  # baselines.smooth.TEACHER
)


def _policy(core: FleetCore, model: Any, gains: Sequence[float]) -> SmoothSMCPolicy:
    """A set of :data:`SETS` as :func:`baselines.smooth.make_teacher`'s gains."""
    lz, om, bl, ki, zone = gains[:5]
    fast = {} if len(gains) == 5 else {"fast_lambda_z": gains[5], "fast_omega_theta": gains[6],
                                       "schedule_width": gains[7]}
    if len(gains) == 9:
        fast["memoryless_reference"] = bool(gains[8])
    return make_teacher(core, (DepthLoopGains(lambda_z=lz, omega_theta=om),
                               SMCGains(boundary_layer=bl),
                               SmoothGains(k_i=ki, integral_zone=zone, **fast)),
                        **({} if model is None else {"model": model}))


def evaluate(scenarios: Sequence[str] = GOAL_SCENARIOS,
             sets: Sequence[Sequence[float]] = SETS, episodes: int = 10,
             seed: int = 0) -> dict[str, list[dict[str, float]]]:
    """Per scenario: ASMC-bl's row, then one row per gain set (means over the episodes)."""
    out: dict[str, list[dict[str, float]]] = {}
    for name in scenarios:
        t0 = time.perf_counter()

        def reference(core: FleetCore, model: Any) -> list:
            return [make_policy("asmc-bl", core, **({} if model is None else {"model": model}))]

        def teachers(core: FleetCore, model: Any) -> list:
            return [_policy(core, model, g) for g in sets]

        rows = means_on_benchmark_episodes(name, reference, episodes=episodes, seed=seed)
        # the teacher on the fleet policy's observation: no messages, three slots
        fleet_obs = resolve_scenario(name).config.replace(message_dim=0, n_slots=3)
        rows += means_on_benchmark_episodes(name, teachers, config=fleet_obs,
                                            episodes=episodes, seed=seed)
        out[name] = rows
        ref = rows[0]
        print(f"`{name}` ({time.perf_counter() - t0:.0f} s)")
        print("| set (lambda_z, omega_theta, phi, k_i, zone[, fast lambda_z, fast omega_theta, "
              "e_s[, memoryless]]) | IAE [m s] | rudder TV [deg] "
              "| success | terminated | goals met |")
        print("|---|---|---|---|---|---|")
        for label, r in zip(["ASMC-bl (reference)", *(", ".join(f"{v:g}" for v in g)
                                                      for g in sets)], rows):
            met = [] if r is ref else [n for n, ok in (
                ("IAE", r["iae"] <= ref["iae"]), ("TV", r["tv"] <= ref["tv"]),
                ("success", r["success"] >= 0.95 and r["terminated"] == 0)) if ok]
            print(f"| {label} | {r['iae']:.0f} | {r['tv']:.2f} | {r['success']:.0%} "
                  f"| {r['terminated']:.0%} | {' '.join(met) if r is not ref else '-'} |")
        print()
    return out


def _sets(text: str) -> list[tuple[float, ...]]:
    sets = [tuple(float(v) for v in part.split(":")) for part in text.split(";") if part]
    if not sets or any(len(s) not in (5, 8, 9) for s in sets) or any(
            len(s) == 9 and s[8] not in (0.0, 1.0) for s in sets):
        raise argparse.ArgumentTypeError(
            "--sets: expected LAMBDA_Z:OMEGA_THETA:PHI:K_I:ZONE[:FAST_LAMBDA_Z:FAST_OMEGA_THETA"
            f":E_S[:MEMORYLESS (0 or 1)]][;...], got {text!r}")
    return sets


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", default=",".join(GOAL_SCENARIOS))
    ap.add_argument("--sets", type=_sets, default=list(SETS))
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    evaluate(a.scenarios.split(","), a.sets, a.episodes, a.seed)
