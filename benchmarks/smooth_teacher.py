"""A candidate DAgger teacher for the smooth-rudder goal (issue 11), flown on the goal scenarios.

``python benchmarks/smooth_teacher.py [--scenarios paper,cycles20_faults]
[--sets LAMBDA_Z:OMEGA_THETA:BOUNDARY_LAYER:K_I:ZONE;...]`` flies each gain set of
:class:`SmoothSMC` on the episodes of ``auv-coord benchmark --episodes 10 --seed 0`` next
to ASMC-bl (the goal's reference, on the scenario's own config) and prints mean IAE,
rudder TV, success and termination, with which goal each set meets.

Why this controller: ``benchmarks/pid_tv_pareto.py`` shows that ASMC-bl with a slower
pitch-reference filter (26) and a larger depth gain is below ASMC-bl's IAE and TV on the
noise-free scenarios, which no PID is; a teacher for the fleet policy must also (a) act
on the fleet policy's observation, which has no message channel (``message_dim: 0``),
(b) cancel constant moments and currents, and (c) not chatter under sensor noise.  So
:class:`SmoothSMC` is the SMC of :mod:`auv_coord_env.control.smc` (eqs. (15)-(37), the
nominal model, no adaptation) with three changes, each a prototype measured here and not
part of the package:

* the pitch loop on the vehicle's own tracking error ``e = theta - theta_d`` (no
  neighbour term of (27)/(30), so no messages are read);
* integral action in the depth loop, as the PID's: ``I += k_i dt z_tilde`` while
  ``|z_tilde| <= zone`` and the path-angle guard does not block, ``|I| <= 0.1 m/s``,
  subtracted from the commanded depth rate of (23);
* the boundary layer of sat(s / phi) as a parameter (ASMC-bl's is k dt = 0.5 rad/s);
* optionally, a gain schedule on the coordinated depth error: lambda_z and omega_theta
  blend from the set's pair (for large errors) to a fast pair (for small ones) with the
  weight ``1 / (1 + (z_tilde / e_s)^2)``, and the filter (26) is stepped exactly with the
  blended omega_theta of each vehicle.

``docs/training.md`` ("A teacher for it") quotes the output.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from fleet_eval import GOAL_SCENARIOS, means_on_benchmark_episodes

from auv_coord_env.comms import Inbox
from auv_coord_env.control.depth_loop import coordinated_depth_reference, pitch_command
from auv_coord_env.control.smc import (
    ControlTerms,
    DepthLoopGains,
    OwnMeasurements,
    SlidingModeController,
    SMCGains,
)
from auv_coord_env.envs.core import FleetCore
from auv_coord_env.experiments.benchmark import resolve_scenario
from baselines import make_policy
from baselines.scripted import SMCPolicy

#: (lambda_z, omega_theta, boundary layer [rad/s], k_i [1/s^2], integral zone [m]), and
#: optionally the schedule's (fast lambda_z, fast omega_theta, e_s [m])
SETS: tuple[tuple[float, ...], ...] = (
    (0.06, 0.4, 0.5, 0.0, 1.0),     # pid_tv_pareto's (0.06, 0.4), own pitch loop only
    (0.06, 0.4, 0.5, 0.001, 1.0),   # + the PID's integral
    (0.06, 0.4, 2.0, 0.001, 0.3),   # + a wider boundary layer, a narrower zone
    (0.06, 0.4, 5.0, 0.001, 1.0),
    (0.065, 0.4, 2.0, 0.001, 0.3),
    (0.15, 0.5, 2.0, 0.001, 1.0),   # the PID's depth gain, ASMC-bl's reference filter
    (0.15, 2.0, 2.0, 0.001, 1.0),   # and a fast reference filter: settles cycles20_faults
    (0.06, 0.4, 2.0, 0.001, 1.0, 0.15, 2.0, 1.0),   # the two, scheduled on |z_tilde|
    (0.055, 0.35, 2.0, 0.001, 1.0, 0.1, 1.0, 0.8),  # the nearest to every goal
)
INTEGRAL_LIMIT = 0.1  # [m/s], the PID's


class SmoothSMC(SlidingModeController):
    """The prototype teacher (module docstring); ``k_i``, ``zone`` and the schedule
    (``schedule``: fast lambda_z, fast omega_theta, e_s; None: off) set per instance."""

    k_i: float = 0.0
    zone: float = 1.0
    schedule: tuple[float, float, float] | None = None

    def _initial_extra(self, shape: tuple[int, ...]) -> dict[str, np.ndarray]:
        return {"integral": np.zeros(shape)}

    def loop_terms(self, own: OwnMeasurements, inbox: Inbox) -> dict[str, np.ndarray]:
        st, g = self.state, self.depth
        z_ref, z_ref_rate = coordinated_depth_reference(inbox)  # (15)-(16)
        z_tilde = own.z - z_ref
        lz: float | np.ndarray = g.lambda_z
        om: float | np.ndarray = g.omega_theta
        if self.schedule is not None:
            lz_fast, om_fast, e_s = self.schedule
            w = 1.0 / (1.0 + (z_tilde / e_s) ** 2)
            lz, om = lz + (lz_fast - lz) * w, om + (om_fast - om) * w
        # (23)-(25) minus the integral term
        rate_cmd = (z_ref_rate - lz * g.phi_z * np.clip(z_tilde / g.phi_z, -1.0, 1.0)
                    - st.extra["integral"])
        theta_f, self._guard = pitch_command(rate_cmd, own.u, own.w, g.max_path_angle)
        self._om, self._theta_f = om, theta_f
        theta_d_acc = om * om * (theta_f - st.theta_d) - 2.0 * om * st.theta_d_rate  # (26)
        e, e_rate = own.theta - st.theta_d, own.q - st.theta_d_rate  # own error, no (30)
        s = e_rate + self._slope() * e  # (33)
        y = np.stack([own.u * own.w, own.q, own.q * np.abs(own.q), np.sin(own.theta),
                      np.cos(own.theta)], axis=-1)
        return {"z_tilde": z_tilde, "theta_f": theta_f, "theta_d_acc": theta_d_acc, "e": e,
                "e_rate": e_rate, "s": s, "xi": s, "y": y}

    def _advance_filter(self, theta_d_acc: np.ndarray, dt: float) -> None:
        # the exact step of (26) under the held theta_f, with each vehicle's omega_theta
        st, om = self.state, self._om
        ex = np.exp(-om * dt)
        d = st.theta_d - self._theta_f
        c1 = st.theta_d_rate + om * d
        st.theta_d = self._theta_f + (d + c1 * dt) * ex
        st.theta_d_rate = (c1 - om * (d + c1 * dt)) * ex

    def compute(self, own: OwnMeasurements, inbox: Inbox, dt: float, *,
                sigma: np.ndarray | None = None) -> ControlTerms:
        terms = super().compute(own, inbox, dt)
        if self.k_i > 0:  # conditional integration, as the PID's
            z = terms.depth_error
            blocked = (np.abs(z) > self.zone) | ((self._guard != 0)
                                                 & (self._guard == -np.sign(z)))
            new = self.state.extra["integral"] + np.where(blocked, 0.0, self.k_i * dt * z)
            self.state.extra["integral"] = np.clip(new, -INTEGRAL_LIMIT, INTEGRAL_LIMIT)
        return terms


class SmoothPolicy(SMCPolicy):
    """:class:`SmoothSMC` as a scripted policy; reads no messages."""

    reads_messages = False
    k_i: float = 0.0
    zone: float = 1.0
    schedule: tuple[float, float, float] | None = None

    def _new_controller(self) -> SmoothSMC:
        c = SmoothSMC(self.model, depth=self.depth, smc=self.smc)
        c.k_i, c.zone, c.schedule = self.k_i, self.zone, self.schedule
        return c


def _policy(core: FleetCore, model: Any, gains: Sequence[float]) -> SmoothPolicy:
    lz, om, bl, ki, zone = gains[:5]
    kw = {} if model is None else {"model": model}
    p = SmoothPolicy.from_env(core, **kw, depth=DepthLoopGains(lambda_z=lz, omega_theta=om),
                              smc=SMCGains(boundary_layer=bl))
    p.k_i, p.zone = ki, zone
    if len(gains) == 8:
        p.schedule = (gains[5], gains[6], gains[7])
    return p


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
              "e_s]) | IAE [m s] | rudder TV [deg] "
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
    if not sets or any(len(s) not in (5, 8) for s in sets):
        raise argparse.ArgumentTypeError(
            "--sets: expected LAMBDA_Z:OMEGA_THETA:PHI:K_I:ZONE[:FAST_LAMBDA_Z:FAST_OMEGA_THETA"
            f":E_S][;...], got {text!r}")
    return sets


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", default=",".join(GOAL_SCENARIOS))
    ap.add_argument("--sets", type=_sets, default=list(SETS))
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    evaluate(a.scenarios.split(","), a.sets, a.episodes, a.seed)
