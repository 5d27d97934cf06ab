"""Print every number docs/reproduction.md quotes beyond metrics.json's table.

    PYTHONPATH=. .venv/bin/python docs/reproduction_numbers.py [--anti-windup]

Runs the Section 5 setup (``experiments/reproduce.py: PaperSetup``) and the variants
the page discusses: the nominal plant, the plant without the trim offset, the
anti-windup option and the 5 deg start.  About 9 min of one core (numpy path);
``--anti-windup`` prints that section only.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from auv_coord_env import metrics
from auv_coord_env.control import AdaptationGains
from auv_coord_env.dynamics import PAPER_AUV
from auv_coord_env.experiments.reproduce import (
    MODEL_UNCERTAINTY,
    PaperSetup,
    run_initial_pitch,
    run_paper,
    trajectory_metrics,
)

DEG = 180.0 / math.pi


def spread(a: np.ndarray) -> float:
    """Largest difference between vehicles at one instant."""
    return float(np.max(a.max(axis=1) - a.min(axis=1)))


def main(only: str | None = None) -> None:
    setup = PaperSetup()
    lim = setup.plant.rudder_limit
    if only == "anti-windup":
        anti_windup(setup, lim)
        return
    runs = run_paper(setup)
    m = {k: trajectory_metrics(tr, lim) for k, tr in runs.items()}
    t = runs["smc"].t
    late = t >= 150.0
    print("| run | final max |z_i - 20| (m) | settling (0.2 m) | max |delta| (deg) | sign "
          "changes | IAE (m s) | IAE first 60 s | overshoot (m) |")
    k60 = round(60.0 / setup.dt) + 1
    for k, tr in runs.items():
        r = m[k]
        iae60 = metrics.iae(tr.t[:k60], tr.depth[:k60] - setup.desired_depth)
        print(f"| {k} | {r['final_depth_error_m']:.6g} | {r['depth_settling_time_s']} | "
              f"{r['max_abs_rudder_deg']:.2f} | {r['rudder_sign_changes']} | "
              f"{r['depth_iae_m_s']:.1f} | {iae60:.1f} | {r['overshoot_m']:.3f} |")

    sgn, bl, abl = runs["smc"], runs["smc_boundary_layer"], runs["asmc_boundary_layer"]
    print("sgn final errors per vehicle (m):", np.round(np.abs(sgn.depth[-1] - 20.0), 2))
    print("SMC-bl final errors per vehicle (m):", np.round(np.abs(bl.depth[-1] - 20.0), 3))
    print(f"pitch spread after 150 s (deg): BL {spread(abl.pitch[late]) * DEG:.4f}, "
          f"sgn {spread(sgn.pitch[late]) * DEG:.2f}")
    print(f"final pitch, ASMC-bl (deg): {np.max(np.abs(abl.pitch[-1])) * DEG:.3f}; "
          f"rudder over the last 20 s (deg): {np.mean(abl.rudder[t >= 280.0]) * DEG:.3f}")
    print(f"rudder spread after 150 s (deg): BL {spread(abl.rudder[late]) * DEG:.5f}, "
          f"sgn {spread(sgn.rudder[late]) * DEG:.1f}")
    print(f"max |s| over the run: SMC-bl {np.max(np.abs(bl.surface)):.5f}, ASMC-bl "
          f"{np.max(np.abs(abl.surface)):.5f}; sgn after 10 s "
          f"{np.max(np.abs(sgn.surface[t >= 10.0])):.3f} rad/s")

    # SMC-bl's steady surface: (37) with sat(s/phi) = s/phi at rest (q = e_rate = 0,
    # theta_d steady) gives b_nom delta = -(t + k/phi) s - a_nom.Y, i.e.
    # s_ss = -(b_nom delta + a_nom.Y) / (t + k/phi)  (the old page had +phi b delta / k).
    model = setup.nominal.pitch_model()
    g = setup.smc
    phi = setup.boundary_layer
    x = bl.x[-1]
    delta = bl.command[-1]  # the law's output with this s
    y = np.stack([x[:, 0] * x[:, 1], x[:, 2], x[:, 2] * np.abs(x[:, 2]), np.sin(x[:, 5]),
                  np.cos(x[:, 5])], axis=-1)
    pred = -(model.b * delta + y @ model.a) / (g.t + g.k / phi)
    old = phi * model.b * delta / g.k
    print("SMC-bl final s per vehicle:", np.round(bl.surface[-1], 6),
          "| -(b delta + a.Y)/(t + k/phi):", np.round(pred, 6),
          "| old phi b delta / k:", np.round(old, 6),
          f"| rudder (deg): {np.round(delta * DEG, 3)}")
    true_a5 = setup.plant.pitch_model().a5
    ctrl = setup.controllers()["asmc_boundary_layer"]
    # the estimates are not logged: rerun the ASMC-bl controller to read a_hat at the end
    from auv_coord_env.dynamics import coefficients
    from auv_coord_env.sim.closed_loop import simulate
    from auv_coord_env.sim.schedule import DepthSchedule

    simulate(ctrl, setup.graph, coefficients(setup.plant), setup.initial_state(),
             DepthSchedule.constant(setup.desired_depth), dt=setup.dt,
             substeps=setup.substeps, n_steps=setup.n_steps)
    print(f"ASMC-bl a5_hat at 300 s: {np.round(ctrl.estimates['a_hat'][0, :, 4], 4)} "
          f"(true plant {true_a5:.4f}, nominal {model.a5:g})")

    nominal = run_paper(dataclasses.replace(setup, plant=PAPER_AUV), variants=False)
    sg = nominal["smc"]
    print("nominal plant, sgn SMC: final errors (m)", np.round(np.abs(sg.depth[-1] - 20), 2),
          "| mean rudder over the last 20 s (deg)",
          np.round(np.mean(sg.rudder[sg.t >= 280.0], axis=0) * DEG, 3))

    no_offset = dataclasses.replace(
        setup, plant=PAPER_AUV.scaled(**MODEL_UNCERTAINTY).replace(name="no trim offset"))
    no = run_paper(no_offset, variants=False)
    a, b = no["smc_boundary_layer"], no["asmc_boundary_layer"]
    print(f"without the 1 cm trim offset: final errors SMC-bl "
          f"{np.max(np.abs(a.depth[-1] - 20)):.2e}, ASMC-bl "
          f"{np.max(np.abs(b.depth[-1] - 20)):.2e} m; IAE "
          f"{trajectory_metrics(a, lim)['depth_iae_m_s']:.2f} vs "
          f"{trajectory_metrics(b, lim)['depth_iae_m_s']:.2f} m s; max |z_SMC - z_ASMC| "
          f"{np.max(np.abs(a.depth - b.depth)):.1e} m")

    anti_windup(setup, lim)
    initial_pitch(setup, lim)


def anti_windup(setup: PaperSetup, lim: float) -> None:
    aw = AdaptationGains(anti_windup_limit=lim)
    for label, s in (("default start", setup),
                     ("5 deg start", dataclasses.replace(setup,
                                                         initial_pitch=math.radians(5.0)))):
        plain = run_paper(s, variants=False)["asmc_boundary_layer"]
        windup = run_paper(dataclasses.replace(s, adaptation=aw), variants=False)
        w = windup["asmc_boundary_layer"]
        mp, mw = trajectory_metrics(plain, lim), trajectory_metrics(w, lim)
        print(f"anti-windup, {label}: settling {mp['depth_settling_time_s']} -> "
              f"{mw['depth_settling_time_s']} s, IAE {mp['depth_iae_m_s']:.1f} -> "
              f"{mw['depth_iae_m_s']:.1f} m s, samples with a saturated rudder "
              f"{int(np.sum(np.abs(plain.command) >= lim * (1 - 1e-12)))} (of "
              f"{plain.command.size})")


def initial_pitch(setup: PaperSetup, lim: float) -> None:
    for k, tr in run_initial_pitch(setup).items():
        r = trajectory_metrics(tr, lim)
        first = np.abs(tr.surface) <= 0.02
        entry = [round(float(tr.t[np.argmax(first[:, i])]), 9)
                 for i in range(tr.surface.shape[1])]
        print(f"5 deg start, {k}: s(0) = {np.round(tr.surface[0], 4)}, first inside the "
              f"0.02 band at {entry} s, stays from {r['surface_convergence_time_s']} s, "
              f"max |delta| {r['max_abs_rudder_deg']:.1f} deg, max |s| after 1 s "
              f"{np.max(np.abs(tr.surface[tr.t >= 1.0])):.3f}")


if __name__ == "__main__":
    import sys

    main("anti-windup" if "--anti-windup" in sys.argv[1:] else None)
