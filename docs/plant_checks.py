"""Print the "measured" column of docs/plant.md's checks table and its wave figures.

    PYTHONPATH=. .venv/bin/python docs/plant_checks.py [--surge-term]

The tests (tests/test_plant.py, tests/test_waves.py) assert these with tolerances;
this script prints the values the page quotes.  ~1 min on one core; ``--surge-term``
also flies the reproduction's five runs without and with the surge added-mass term
``X_wq w q + X_qq q^2`` (~4 min more).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from auv_coord_env.dynamics import (
    PAPER_AUV,
    coefficients,
    dynamics,
    level_flight_state,
    rk4_step,
    step,
)
from auv_coord_env.faults.disturbances import NearSurfaceWaves

U, W, Q, X, Z, TH = range(6)
P = coefficients(PAPER_AUV)
U0 = PAPER_AUV.cruise_speed
DEG = math.pi / 180.0


def level(theta: float = 0.0) -> np.ndarray:
    x = level_flight_state((), U0, 10.0)
    x[TH] = theta
    return x


def fly(x0: np.ndarray, command: float, duration: float, dt: float = 0.05) -> np.ndarray:
    x, rudder = x0.copy(), np.array(0.0)
    out = [x]
    for k in range(round(duration / dt)):
        x, rudder = step(x, rudder, np.array(command), P, dt, 2, t=k * dt)
        out.append(x)
    return np.array(out)


def main() -> None:
    traj = fly(level(5 * DEG), 0.0, 200.0)
    th = np.degrees(traj[:, TH])
    print(f"5 deg pitch, delta = 0: {th[400]:.3f} deg left after 20 s; depth change "
          f"{traj[-1, Z] - 10.0:.4f} m at 200 s, {traj[2000, Z] - 10.0:.4f} m at 100 s")
    traj = fly(level(), 0.5 * DEG, 120.0)
    print(f"held 0.5 deg rudder: pitch {math.degrees(traj[-1, TH]):.2f} deg, "
          f"q = {traj[-1, Q]:.1e} rad/s at 120 s")
    for d in (1.0, 3.0):
        traj = fly(level(), d * DEG, 60.0)
        k = int(np.argmax(np.abs(traj[:, TH]) > math.pi / 2))
        print(f"held {d:g} deg rudder: pitch through 90 deg at {k * 0.05:.1f} s")

    switches = np.radians([2.0, -3.0, 1.0, 0.0, -1.0, 4.0, -2.0, 0.0, 1.5, -0.5, 0.0, 0.0])
    x0 = level(0.05)
    x, rudder = x0.copy(), np.array(0.0)
    for k in range(1200):
        x, rudder = step(x, rudder, np.array(switches[k // 100]), P, 0.05, 2, t=k * 0.05)
    ref = x0.copy()
    for i, de in enumerate(switches):
        sol = solve_ivp(lambda t, y, de=de: dynamics(t, y, de, P), (5.0 * i, 5.0 * (i + 1)),
                        ref, method="DOP853", rtol=1e-10, atol=1e-12)
        ref = sol.y[:, -1]
    err = np.abs(x - ref)
    print("RK4 vs DOP853, 60 s: " + ", ".join(
        f"{n} {e:.1e}" for n, e in zip(("u", "w", "q", "x", "z", "theta"), err)))

    xo = np.array([U0, 0.1, 0.02, 0.0, 10.0, 5 * DEG])

    def run(h: float) -> np.ndarray:
        x = xo.copy()
        for k in range(round(10.0 / h)):
            x = rk4_step(k * h, x, 1.0 * DEG, P, h)
        return x

    fine = run(0.2 / 64)
    errors = [np.max(np.abs(run(h) - fine)) for h in (0.2, 0.1, 0.05)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    print("RK4 order: errors " + ", ".join(f"{e:.3g}" for e in errors)
          + "; orders " + ", ".join(f"{o:.3f}" for o in orders))

    waves = NearSurfaceWaves.from_wave_height(1.0, 8.0, PAPER_AUV.length, 0.534)
    m_w = PAPER_AUV.linear_derivatives()["M_w"]
    z_w = PAPER_AUV.linear_derivatives()["Z_w"]
    aw = waves.orbital_velocity
    print(f"1 m, 8 s wave at z = 0: k = {waves.wavenumber:.4f} rad/m, a omega = {aw:.4f} m/s; "
          f"inertia heave {waves.heave_amplitude:.0f} N, moment {waves.pitch_amplitude:.0f} N m; "
          f"lift heave |Z_w| a omega = {abs(z_w) * aw:.0f} N, moment M_w a omega = "
          f"{m_w * aw:.0f} N m ({m_w * aw / waves.pitch_amplitude:.1f}x)")


def surge_term_effect() -> None:
    """The reproduction's runs with X_wq = X_qq = 0 and with the Kirchhoff values."""
    from auv_coord_env.experiments.reproduce import (
        PaperSetup,
        run_paper,
        trajectory_metrics,
        uncertain_plant,
    )

    runs = {}
    for label, nominal in (("without", PAPER_AUV.replace(X_wq=0.0, X_qq=0.0)),
                           ("with", PAPER_AUV)):
        plant = uncertain_plant(nominal)
        runs[label] = run_paper(PaperSetup(nominal=nominal, plant=plant))
        for k, tr in runs[label].items():
            m = trajectory_metrics(tr, plant.rudder_limit)
            print(f"surge term {label}, {k}: final error {m['final_depth_error_m']:.4g} m, "
                  f"IAE {m['depth_iae_m_s']:.4f} m s, sign changes "
                  f"{m['rudder_sign_changes']}")
    for k in runs["with"]:
        a, b = runs["without"][k], runs["with"][k]
        print(f"{k}: max |dz| {np.max(np.abs(a.depth - b.depth)):.2g} m, max |du| "
              f"{np.max(np.abs(a.x[..., U] - b.x[..., U])):.2g} m/s")


if __name__ == "__main__":
    import sys

    main()
    if "--surge-term" in sys.argv[1:]:
        surge_term_effect()
