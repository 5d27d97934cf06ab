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
gain lambda_z scaled (LAMBDA_Z; the paper's 0.05 is ASMC-bl), with a narrower depth-loop
saturation (SATURATED), and with a slower pitch-reference filter (26) (OMEGA_SETS), to
show where ASMC-bl's point lies on its own front.  ``--bound``: what the plant allows at
all - per vehicle, the rudder sequence that minimises IAE + mu * TV on the plant
linearised at level cruise (a linear programme), flown open loop on the nonlinear plant
(:func:`open_loop_bound`).  ``--goal LAMBDA_Z,OMEGA_THETA``: ASMC-bl and ASMC-bl with
those depth-loop gains on the benchmark's own episodes of the six goal scenarios
(:func:`goal_scenarios`; ``auv-coord benchmark --episodes 10 --seed 0``'s draws).
"""

from __future__ import annotations

import math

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
#: (lambda_z, omega_theta): a slower reference filter (26) (0.5 rad/s in ASMC-bl) with the
#: depth gain raised to win the speed back; from two exploratory grids (208 sets:
#: lambda_z 0.05-0.3, phi_z 3-15 m, omega_theta 0.1-0.6), the region where it beats
#: ASMC-bl and around it
OMEGA_SETS = ((0.05, 0.4), (0.05, 0.35), (0.055, 0.45), (0.06, 0.4), (0.065, 0.4),
              (0.07, 0.35), (0.08, 0.35), (0.1, 0.35), (0.08, 0.25))
#: weights mu [m s per rad of rudder TV] of the open-loop bound's IAE + mu * TV
BOUND_MU = (3000.0, 5000.0, 10000.0, 20000.0)


def asmc_front() -> None:
    """ASMC-bl with its depth gain lambda_z scaled (the rest the paper's gains; the first
    table), and with a narrower depth-loop saturation phi_z (the second), on the episode
    of :func:`main`, one world per gain set."""
    from auv_coord_env.control.smc import DepthLoopGains

    default = DepthLoopGains()
    sets = ([DepthLoopGains(lambda_z=lz) for lz in LAMBDA_Z]
            + [DepthLoopGains(lambda_z=lz, phi_z=ph) for lz, ph in SATURATED]
            + [DepthLoopGains(lambda_z=lz, omega_theta=om) for lz, om in OMEGA_SETS])
    tables = [(0, "lambda_z [1/s]"), (len(LAMBDA_Z), "lambda_z [1/s], phi_z [m]"),
              (len(LAMBDA_Z) + len(SATURATED), "lambda_z [1/s], omega_theta [rad/s]")]
    cfg = EnvConfig.from_kwargs(preset="paper")
    core = FleetCore(cfg, n_worlds=len(sets))
    limit = cfg.vehicles[0].rudder_limit
    policies = [make_policy("asmc-bl", core.layout, model=cfg.vehicles[0], dt=cfg.control_dt,
                            rudder_limit=limit, depth=g) for g in sets]
    episodes = rollout(core, PerWorld(policies), np.random.default_rng(0),
                       seeds=[0] * len(sets)).episodes()
    for k, (g, ep) in enumerate(zip(sets, episodes)):
        for start, header in tables:
            if k == start:
                if k:
                    print()  # the next table
                print(f"| {header} | IAE [m s] | rudder TV [deg] | max abs rudder [deg] "
                      "| final error [m] |")
                print("|---|---|---|---|---|")
        m = metrics.episode_metrics(ep.t, ep.depth, ep.desired_depth, ep.pitch, ep.rudder,
                                    terminated=ep.termination_reason is not None,
                                    steps=ep.steps, settle_band=0.2, delta_max=limit)
        if k >= tables[2][0]:
            label = f"{g.lambda_z:g}, {g.omega_theta:g}"
        elif k >= tables[1][0]:
            label = f"{g.lambda_z:g}, {g.phi_z:g}"
        else:
            label = f"{g.lambda_z:g} (ASMC-bl)" if g == default else f"{g.lambda_z:g}"
        print(f"| {label} | {m['depth_iae_m_s']:.0f} | {m['rudder_total_variation_deg']:.2f} "
              f"| {m['max_abs_rudder_deg']:.2f} | {m['final_depth_error_m']:.3f} |")


def goal_scenarios(lambda_z: float, omega_theta: float, *, episodes: int = 10,
                   seed: int = 0) -> dict[str, dict[str, float]]:
    """ASMC-bl and ASMC-bl with depth gains ``(lambda_z, omega_theta)`` on the episodes that
    ``auv-coord benchmark --episodes EPISODES --seed SEED`` flies (each world with its
    episode's generator, initial depths from the benchmark's [5, 15] m); per scenario the
    means of IAE and TV and the success rate of both.  The goal scenarios are
    ``benchmarks/fleet_eval.py``'s."""
    from fleet_eval import GOAL_SCENARIOS, means_on_benchmark_episodes

    from auv_coord_env.control.smc import DepthLoopGains

    tuned = DepthLoopGains(lambda_z=lambda_z, omega_theta=omega_theta)
    out: dict[str, dict[str, float]] = {}
    print(f"| scenario | IAE ASMC-bl [m s] | IAE {lambda_z:g}, {omega_theta:g} | TV ASMC-bl "
          f"[deg] | TV {lambda_z:g}, {omega_theta:g} | success ASMC-bl | success "
          f"{lambda_z:g}, {omega_theta:g} |")
    print("|---|---|---|---|---|---|---|")
    for name in GOAL_SCENARIOS:
        def both(core: FleetCore, model: object) -> list:
            kw = {} if model is None else {"model": model}
            return [make_policy("asmc-bl", core, **kw),
                    make_policy("asmc-bl", core, **kw, depth=tuned)]

        ref, new = means_on_benchmark_episodes(name, both, episodes=episodes, seed=seed)
        row = {f"{key}_{tag}": part[key] for tag, part in (("asmc_bl", ref), ("tuned", new))
               for key in ("iae", "tv", "success")}
        out[name] = row
        print(f"| `{name}` | {row['iae_asmc_bl']:.0f} | {row['iae_tuned']:.0f} "
              f"| {row['tv_asmc_bl']:.2f} | {row['tv_tuned']:.2f} "
              f"| {row['success_asmc_bl']:.0%} | {row['success_tuned']:.0%} |")
    return out


def _linearised_plant(vehicle, speed: float, depth: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the plant at level cruise (w = q = theta = 0, rudder 0) by central
    differences, on the states (u, w, q, z, theta) (the along-track x drops out)."""
    from auv_coord_env.dynamics.plant import coefficients, dynamics, level_flight_state

    params = coefficients(vehicle)
    x0 = level_flight_state((), speed, depth)
    f0 = dynamics(0.0, x0, np.array(0.0), params)
    if not np.allclose(np.delete(f0, 3), 0.0, atol=1e-9):
        raise RuntimeError(f"level cruise at rudder 0 is not a trim of this vehicle: {f0}")
    h, keep = 1e-6, [0, 1, 2, 4, 5]
    cols = []
    for j in range(6):
        d = np.zeros(6)
        d[j] = h
        cols.append((dynamics(0.0, x0 + d, np.array(0.0), params)
                     - dynamics(0.0, x0 - d, np.array(0.0), params)) / (2 * h))
    a = np.stack(cols, axis=1)[np.ix_(keep, keep)]
    b = ((dynamics(0.0, x0, np.array(h), params) - dynamics(0.0, x0, np.array(-h), params))
         / (2 * h))[keep]
    return a, b


def l1_optimal_rudder(a: np.ndarray, b: np.ndarray, e0: float, mu: float, *, hold: float,
                      duration: float, limit: float) -> tuple[np.ndarray, np.ndarray]:
    """The rudder sequence (held ``hold`` s each) that minimises
    ``sum_k hold |z_k - z_d| + mu sum_k |delta_k - delta_(k-1)|`` for the linear plant
    ``(a, b)`` started ``e0`` m above the depth z_d, ``|delta| <= limit``: a linear
    programme (HiGHS) in the rudder and one slack per absolute value.  ``delta_0`` is
    free, as in the benchmark's TV (its first sample is not a change).  Returns the
    sequence and the linear model's depth error z - z_d at t = 0, hold, 2 hold, ..."""
    import scipy.linalg
    import scipy.sparse as sp
    from scipy.optimize import linprog

    n = a.shape[0]
    k = round(duration / hold)
    m = scipy.linalg.expm(np.block([[a, b[:, None]], [np.zeros((1, n + 1))]]) * hold)
    ad, bd = m[:n, :n], m[:n, n]
    pulse = np.empty(k)  # depth response z_(i+1) to a unit rudder held over step 0
    s = bd.copy()
    for i in range(k):
        pulse[i] = s[3]
        s = ad @ s
    g = np.zeros((k, k))  # z_1..z_K (minus the start) from delta_0..delta_(K-1)
    for i in range(k):
        g[i, :i + 1] = pulse[i::-1]
    eye, diff = sp.identity(k), sp.diags([-np.ones(k - 1), np.ones(k - 1)], [0, 1],
                                         shape=(k - 1, k))
    gs, z1, z2, eye1 = sp.csr_matrix(g), sp.csr_matrix((k, k - 1)), sp.csr_matrix((k - 1, k)), \
        sp.identity(k - 1)
    # variables [delta (K), |z - z_d| slacks (K), |delta change| slacks (K - 1)]
    a_ub = sp.vstack([sp.hstack([gs, -eye, z1]), sp.hstack([-gs, -eye, z1]),
                      sp.hstack([diff, z2, -eye1]), sp.hstack([-diff, z2, -eye1])]).tocsc()
    b_ub = np.r_[np.full(k, e0), np.full(k, -e0), np.zeros(2 * (k - 1))]
    cost = np.r_[np.zeros(k), np.full(k, hold), np.full(k - 1, mu)]
    res = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=[(-limit, limit)] * k
                  + [(0, None)] * (2 * k - 1), method="highs")
    if res.status != 0:
        raise RuntimeError(f"linear programme failed: {res.message}")
    seq = res.x[:k]
    return seq, np.r_[-e0, g @ seq - e0]


def open_loop_bound(mus: tuple[float, ...] = BOUND_MU, hold: float = 0.5) -> list[dict]:
    """What the plant allows: per vehicle of ``paper`` (the episode of :func:`main`), the
    L1-optimal rudder of :func:`l1_optimal_rudder` (linearised plant, each vehicle told
    its own error to z_d, open loop, no noise), flown on the nonlinear plant at the
    env's control step; fleet IAE and TV as the benchmark computes them, one row per mu.
    Not a controller: it shows how far below ASMC-bl's point the IAE / TV front lies."""
    from auv_coord_env.dynamics import step
    from auv_coord_env.dynamics.plant import coefficients, level_flight_state

    cfg = EnvConfig.from_kwargs(preset="paper")
    vehicle, dt = cfg.vehicles[0], cfg.control_dt
    z_d = cfg.desired_depth.depths[0]
    speed = vehicle.cruise_speed
    a, b = _linearised_plant(vehicle, speed, z_d)
    params = coefficients(vehicle)
    steps, per = round(cfg.episode_duration / dt), round(hold / dt)
    rows = []
    print("| mu [m s/rad] | IAE [m s] | rudder TV [deg] | TV with the first move from rest "
          "[deg] | max abs rudder [deg] | final error [m] | IAE of the linear model [m s] |")
    print("|---|---|---|---|---|---|---|")
    for mu in mus:
        tot = {"iae": 0.0, "tv": 0.0, "tv_rest": 0.0, "max": 0.0, "final": 0.0, "lin": 0.0}
        for z0 in cfg.initial_depths:
            seq, lin_err = l1_optimal_rudder(a, b, z_d - z0, mu, hold=hold,
                                    duration=cfg.episode_duration, limit=vehicle.rudder_limit)
            x, rud = level_flight_state((), speed, z0), np.array(0.0)
            cmd = np.repeat(seq, per)[:steps]
            depth = np.empty(steps)
            for i in range(steps):
                depth[i] = x[4]
                x, rud = step(x, rud, np.array(cmd[i]), params, dt, substeps=cfg.substeps)
            t = np.arange(steps) * dt
            tot["iae"] += metrics.iae(t, (depth - z_d)[:, None])
            tot["tv"] += math.degrees(metrics.total_variation(cmd[:, None]))
            tot["tv_rest"] += math.degrees(abs(cmd[0]) + metrics.total_variation(cmd[:, None]))
            tot["max"] = max(tot["max"], math.degrees(np.max(np.abs(cmd))))
            tot["final"] = max(tot["final"], abs(depth[-1] - z_d))
            tot["lin"] += metrics.iae(np.arange(lin_err.size) * hold, lin_err[:, None])
        rows.append({"mu": mu, **tot})
        print(f"| {mu:g} | {tot['iae']:.0f} | {tot['tv']:.2f} | {tot['tv_rest']:.2f} "
              f"| {tot['max']:.2f} | {tot['final']:.3f} | {tot['lin']:.0f} |")
    # the reference on the same episode, its TV also with the first move from rest
    core = FleetCore(cfg, n_worlds=1)
    ep = rollout(core, make_policy("asmc-bl", core.layout, model=vehicle, dt=dt,
                                   rudder_limit=vehicle.rudder_limit),
                 np.random.default_rng(0), seeds=[0]).episodes()[0]
    m = metrics.episode_metrics(ep.t, ep.depth, ep.desired_depth, ep.pitch, ep.rudder,
                                terminated=ep.termination_reason is not None, steps=ep.steps,
                                settle_band=0.2, delta_max=vehicle.rudder_limit)
    ref = {"mu": None, "iae": m["depth_iae_m_s"], "tv": m["rudder_total_variation_deg"],
           "tv_rest": m["rudder_total_variation_deg"]
           + math.degrees(float(np.abs(ep.rudder[0]).sum())),
           "max": m["max_abs_rudder_deg"], "final": m["final_depth_error_m"], "lin": None}
    rows.append(ref)
    print(f"| ASMC-bl (reference) | {ref['iae']:.0f} | {ref['tv']:.2f} | {ref['tv_rest']:.2f} "
          f"| {ref['max']:.2f} | {ref['final']:.3f} | - |")
    return rows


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
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--decoupled", action="store_true", help="the 100-set PID grid")
    mode.add_argument("--asmc", action="store_true", help="ASMC-bl's own front")
    mode.add_argument("--bound", action="store_true", help="the open-loop L1 optimum")
    mode.add_argument("--goal", metavar="LAMBDA_Z,OMEGA_THETA",
                      help="ASMC-bl with these depth gains on the six goal scenarios")
    args = ap.parse_args()
    if args.asmc:
        asmc_front()
    elif args.bound:
        open_loop_bound()
    elif args.goal is not None:
        try:
            lz, om = (float(v) for v in args.goal.split(","))
        except ValueError:
            ap.error(f"--goal: expected two numbers LAMBDA_Z,OMEGA_THETA (e.g. 0.06,0.4), "
                     f"got {args.goal!r}")
        goal_scenarios(lz, om)
    else:
        main(decoupled=args.decoupled)
