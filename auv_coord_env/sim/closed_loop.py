"""Closed-loop simulation of a fleet under a scripted controller (pure numpy).

The controllers alone, without the environment: the same plant step, the same
ideal inbox delivery and the same controllers that the environments use, with
every signal logged.  It is the test oracle of the env path: ``auv-coord
reproduce`` and ``simulate`` fly the scripted policies through the environment
(:func:`auv_coord_env.experiments.rollout.rollout`), and the tests check that
they give these runs (to 1e-12).  :class:`Trajectory` is the reproduction's
record of a run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..comms import SlotTable
from ..control.smc import (
    MESSAGE_DIM,
    AdaptiveSlidingModeController,
    OwnMeasurements,
    SlidingModeController,
    paper_adaptation_signal,
)
from ..dynamics.kernel import fast_step
from ..dynamics.plant import THETA, PlantCoefficients, Q, Z, depth_rate
from ..graph import CommGraph
from .schedule import DepthSchedule

# depth_rate (eq. 8) lives in dynamics.plant; re-exported here for its old callers.
__all__ = ["Trajectory", "depth_rate", "simulate"]


@dataclass
class Trajectory:
    """Logged closed-loop run of one world; arrays of shape (T, N) unless noted.

    ``t`` (T,) [s]; ``x`` (T, N, 6) plant states; ``rudder`` actual rudder [rad]
    applied over [t_k, t_k+1); ``command`` controller output [rad];
    ``desired_depth`` (T,) [m]; ``depth_error``, ``pitch_error``, ``surface``,
    ``theta_d``, ``theta_f`` the controller's signals of eqs. (15), (27), (33),
    (26), (24).  The last sample carries the final state with the controller
    signals evaluated there (no rudder is applied after it).
    """

    t: np.ndarray
    x: np.ndarray
    rudder: np.ndarray
    command: np.ndarray
    desired_depth: np.ndarray
    depth_error: np.ndarray
    pitch_error: np.ndarray
    surface: np.ndarray
    theta_d: np.ndarray
    theta_f: np.ndarray

    @property
    def depth(self) -> np.ndarray:
        return self.x[..., Z]

    @property
    def pitch(self) -> np.ndarray:
        return self.x[..., THETA]

    @property
    def pitch_rate(self) -> np.ndarray:
        return self.x[..., Q]


def simulate(
    controller: SlidingModeController,
    graph: CommGraph,
    plant: PlantCoefficients,
    x0: np.ndarray,
    desired_depth: DepthSchedule,
    *,
    dt: float,
    substeps: int,
    n_steps: int,
    backend: str = "auto",
) -> Trajectory:
    """Run one world of N vehicles for ``n_steps`` control steps.

    Parameters
    ----------
    controller
        A fresh :class:`SlidingModeController` or adaptive one (it is reset).
    graph
        The extended communication graph (ideal links: no delay, no loss).
    plant
        Plant coefficients (the *true* vehicles; the controller has its own model).
    x0
        Initial states, shape (N, 6).
    desired_depth
        The virtual leader's schedule z_d(t).
    dt, substeps, n_steps
        Control step [s], physics sub-steps per control step, number of steps.
    backend
        The plant kernel's backend (:func:`~auv_coord_env.dynamics.kernel.fast_step`).
    """
    x0 = np.asarray(x0, dtype=float)
    n = graph.n_vehicles
    if x0.shape != (n, 6):
        raise ValueError(f"x0: expected shape ({n}, 6) for {n} vehicles, got {x0.shape}")
    if not (isinstance(n_steps, (int, np.integer)) and n_steps >= 1):
        raise ValueError(f"n_steps: must be an integer >= 1, got {n_steps!r}")
    slots = SlotTable.from_graph(graph)
    centralised = (
        isinstance(controller, AdaptiveSlidingModeController)
        and controller.adaptation.adaptation_signal == "centralised"
    )
    lf = graph.normalized_laplacian[1:, 1:]

    x = x0[None].copy()  # one world: (1, N, 6)
    rudder = np.zeros((1, n))
    controller.reset((1, n))
    message = np.zeros((1, n, MESSAGE_DIM))
    limit = plant.rudder_limit

    T = n_steps + 1
    log = {k: np.zeros((T, n)) for k in
           ("rudder", "command", "depth_error", "pitch_error", "surface", "theta_d", "theta_f")}
    xs = np.zeros((T, n, 6))
    ts = np.arange(T) * dt
    zds = np.zeros(T)
    for k in range(T):
        zd, zd_rate = desired_depth(ts[k])
        zds[k] = zd
        own = OwnMeasurements.from_state(x)
        inbox = slots.deliver(
            x[..., Z], depth_rate(x), x[..., THETA], x[..., Q], message, zd, zd_rate
        )
        sigma = None
        if centralised:
            # the proof's sigma = (L^{-T} S)_i of (65) needs every vehicle's surface
            sigma = paper_adaptation_signal(controller.loop_terms(own, inbox)["s"], lf)
        terms = controller.compute(own, inbox, dt, sigma=sigma)
        command = np.clip(terms.rudder, -limit, limit)  # the actuator's range
        xs[k] = x[0]
        for name, value in (
            ("command", command), ("depth_error", terms.depth_error),
            ("pitch_error", terms.pitch_error), ("surface", terms.surface),
            ("theta_d", terms.theta_d), ("theta_f", terms.theta_f),
        ):
            log[name][k] = value[0]
        if k == T - 1:
            log["rudder"][k] = rudder[0]
            break
        message = controller.message()
        x, rudder = fast_step(x, rudder, command, plant, dt, substeps, t=ts[k],
                              backend=backend)
        log["rudder"][k] = rudder[0]
    return Trajectory(t=ts, x=xs, desired_depth=zds, **log)
