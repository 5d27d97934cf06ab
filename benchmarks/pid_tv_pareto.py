"""Rudder smoothness against speed for the cascaded PID: total variation vs depth IAE.

``python benchmarks/pid_tv_pareto.py``: flies a grid of PID gain sets once each on the
noise-free ``paper`` scenario (fixed initial depths 10 / 12 / 8 m, 300 s) as the worlds
of one batch and prints depth IAE, rudder total variation (TV), max |rudder| and final
error per gain set.  The question it answers (issue 11): can a PID-like controller -
and so a policy cloned from one - have a rudder as smooth as the boundary-layer ASMC's
(TV 1.2 deg on ``paper``) without giving up speed?  ``docs/training.md`` quotes the
output.  The grid scales the outer-loop gain k_p and the inner-loop gains k_theta = k_q
together; k_i and the rest stay at the tuned defaults.  ``--decoupled``: a second grid of
100 sets with k_theta and k_q chosen separately (K_P_DECOUPLED x K_THETA x K_Q), of which
only the non-dominated sets (no other set has both a lower IAE and a lower TV) are
printed.  ``--asmc``: the same trade-off for the boundary-layer ASMC itself, its depth
gain lambda_z scaled (LAMBDA_Z; the paper's 0.05 is ASMC-bl), to show where ASMC-bl's
point lies on its own front.
"""

from __future__ import annotations

import numpy as np

from auv_coord_env import metrics
from auv_coord_env.control.pid import PIDGains
from auv_coord_env.envs.config import EnvConfig
from auv_coord_env.envs.core import FleetCore
from auv_coord_env.experiments.rollout import PerWorld, rollout
from baselines import make_policy
from baselines.pid import PIDPolicy

K_P = (0.15, 0.05, 0.02, 0.01, 0.005)
K_INNER = (1.0, 0.25, 0.05)
K_P_DECOUPLED = (0.2, 0.15, 0.1, 0.08, 0.05)
K_THETA = (0.25, 0.1, 0.05, 0.02)
K_Q = (4.0, 2.0, 1.0, 0.25, 0.05)


LAMBDA_Z = (0.03, 0.04, 0.05, 0.06, 0.08, 0.1, 0.15)
#: (lambda_z, phi_z) with a narrower saturation of the depth loop (eq. 25): a capped
#: descent rate lambda_z * phi_z, then the first-order approach over the last phi_z metres
SATURATED = ((0.07, 5.0), (0.1, 5.0), (0.1, 3.0), (0.15, 3.0), (0.15, 2.0))


def asmc_front() -> None:
    """ASMC-bl with its depth gain lambda_z scaled (the rest the paper's gains; the first
    table), and with a narrower depth-loop saturation phi_z (the second), on the episode
    of :func:`main`, one world per gain set."""
    from auv_coord_env.control.smc import DepthLoopGains

    sets = [(lz, DepthLoopGains().phi_z) for lz in LAMBDA_Z] + list(SATURATED)
    cfg = EnvConfig.from_kwargs(preset="paper")
    core = FleetCore(cfg, n_worlds=len(sets))
    limit = cfg.vehicles[0].rudder_limit
    policies = [make_policy("asmc-bl", core.layout, model=cfg.vehicles[0], dt=cfg.control_dt,
                            rudder_limit=limit, depth=DepthLoopGains(lambda_z=lz, phi_z=ph))
                for lz, ph in sets]
    episodes = rollout(core, PerWorld(policies), np.random.default_rng(0),
                       seeds=[0] * len(sets)).episodes()
    for k, ((lz, ph), ep) in enumerate(zip(sets, episodes)):
        if k in (0, len(LAMBDA_Z)):
            if k:
                print()  # the second table
            print(f"| lambda_z [1/s]{'' if k == 0 else ', phi_z [m]'} | IAE [m s] "
                  "| rudder TV [deg] | max abs rudder [deg] | final error [m] |")
            print("|---|---|---|---|---|")
        m = metrics.episode_metrics(ep.t, ep.depth, ep.desired_depth, ep.pitch, ep.rudder,
                                    terminated=ep.termination_reason is not None,
                                    steps=ep.steps, settle_band=0.2, delta_max=limit)
        if k >= len(LAMBDA_Z):
            label = f"{lz:g}, {ph:g}"
        else:
            label = f"{lz:g} (ASMC-bl)" if lz == DepthLoopGains().lambda_z else f"{lz:g}"
        print(f"| {label} | {m['depth_iae_m_s']:.0f} | {m['rudder_total_variation_deg']:.2f} "
              f"| {m['max_abs_rudder_deg']:.2f} | {m['final_depth_error_m']:.3f} |")


def main(decoupled: bool = False) -> None:
    cfg = EnvConfig.from_kwargs(preset="paper")
    if decoupled:
        cands = [PIDGains(k_p=kp, k_theta=kt, k_q=kq)
                 for kp in K_P_DECOUPLED for kt in K_THETA for kq in K_Q]
    else:
        cands = [PIDGains(k_p=kp, k_theta=k, k_q=k) for kp in K_P for k in K_INNER]
    # one world per gain set, and the boundary-layer ASMC (the reference) in one more
    core = FleetCore(cfg, n_worlds=len(cands) + 1)
    limit = cfg.vehicles[0].rudder_limit
    policies: list = [PIDPolicy(model=cfg.vehicles[0], layout=core.layout, dt=cfg.control_dt,
                                rudder_limit=limit, pid=g) for g in cands]
    policies.append(make_policy("asmc-bl", core.layout, model=cfg.vehicles[0],
                                dt=cfg.control_dt, rudder_limit=limit))
    episodes = rollout(core, PerWorld(policies), np.random.default_rng(0),
                       seeds=[0] * (len(cands) + 1)).episodes()
    scored = []
    for g, ep in zip([*cands, None], episodes):
        m = metrics.episode_metrics(ep.t, ep.depth, ep.desired_depth, ep.pitch, ep.rudder,
                                    terminated=ep.termination_reason is not None,
                                    steps=ep.steps, settle_band=0.2, delta_max=limit)
        scored.append((g, m))
    if decoupled:  # the non-dominated PID sets that flew the episode, by IAE; the reference
        pid = [(g, m) for g, m in scored[:-1] if not m["terminated"]]
        front = [(g, m) for g, m in pid if not any(
            o["depth_iae_m_s"] < m["depth_iae_m_s"]
            and o["rudder_total_variation_deg"] < m["rudder_total_variation_deg"]
            for _, o in pid)]
        scored = sorted(front, key=lambda gm: gm[1]["depth_iae_m_s"]) + scored[-1:]
    print("| k_p [1/s] | k_theta | k_q | IAE [m s] | rudder TV [deg] | max abs rudder [deg] "
          "| final error [m] |")
    print("|---|---|---|---|---|---|---|")
    for g, m in scored:
        label = "ASMC-bl (reference) | - | -" if g is None \
            else f"{g.k_p:g} | {g.k_theta:g} | {g.k_q:g}"
        print(f"| {label} | {m['depth_iae_m_s']:.0f} | "
              f"{m['rudder_total_variation_deg']:.2f} | {m['max_abs_rudder_deg']:.2f} | "
              f"{m['final_depth_error_m']:.3f} |")


if __name__ == "__main__":
    import sys

    if "--asmc" in sys.argv[1:]:
        asmc_front()
    else:
        main(decoupled="--decoupled" in sys.argv[1:])
