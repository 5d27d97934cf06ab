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

from collections.abc import Mapping
from dataclasses import dataclass, fields

import numpy as np

from ..comms import Inbox, SlotTable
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
__all__ = ["Trajectory", "depth_rate", "simulate", "simulate_many"]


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
) -> Trajectory:
    """Run one world of N vehicles for ``n_steps`` control steps (:func:`simulate_many`)."""
    return simulate_many({"run": controller}, graph, plant, x0, desired_depth, dt=dt,
                         substeps=substeps, n_steps=n_steps)["run"]


def _world(inbox: Inbox, v: int) -> Inbox:
    """World ``v`` of a batched inbox, as a batch of one."""
    return Inbox(**{f.name: getattr(inbox, f.name)[v:v + 1] for f in fields(Inbox)})


def simulate_many(
    controllers: Mapping[str, SlidingModeController],
    graph: CommGraph,
    plant: PlantCoefficients,
    x0: np.ndarray,
    desired_depth: DepthSchedule,
    *,
    dt: float,
    substeps: int,
    n_steps: int,
    backend: str = "auto",
) -> dict[str, Trajectory]:
    """Run each controller in a world of its own, all worlds in one batch.

    Every world starts from ``x0`` on the same plant; world ``v`` is flown by the
    ``v``-th controller only (each keeps its own state).  The plant advances all
    worlds in one call of the compiled kernel (``backend``, as
    :func:`~auv_coord_env.dynamics.kernel.fast_step`; numpy where numba is absent).

    Parameters
    ----------
    controllers
        Fresh :class:`SlidingModeController` or adaptive ones by run name (reset here).
    graph
        The extended communication graph (ideal links: no delay, no loss).
    plant
        Plant coefficients (the *true* vehicles; the controllers have their own model).
    x0
        Initial states, shape (N, 6).
    desired_depth
        The virtual leader's schedule z_d(t).
    dt, substeps, n_steps
        Control step [s], physics sub-steps per control step, number of steps.
    backend
        The plant kernel's backend.
    """
    x0 = np.asarray(x0, dtype=float)
    n = graph.n_vehicles
    if x0.shape != (n, 6):
        raise ValueError(f"x0: expected shape ({n}, 6) for {n} vehicles, got {x0.shape}")
    if not (isinstance(n_steps, (int, np.integer)) and n_steps >= 1):
        raise ValueError(f"n_steps: must be an integer >= 1, got {n_steps!r}")
    names = list(controllers)
    if not names:
        raise ValueError("controllers: expected at least one controller")
    ctrls = [controllers[k] for k in names]
    V = len(ctrls)
    slots = SlotTable.from_graph(graph)
    central = [isinstance(c, AdaptiveSlidingModeController)
               and c.adaptation.adaptation_signal == "centralised" for c in ctrls]
    lf = graph.normalized_laplacian[1:, 1:]

    x = np.broadcast_to(x0, (V, n, 6)).copy()  # world v: controller v
    rudder = np.zeros((V, n))
    for c in ctrls:
        c.reset((1, n))
    message = np.zeros((V, n, MESSAGE_DIM))
    limit = plant.rudder_limit
    command = np.zeros((V, n))

    T = n_steps + 1
    log = {k: np.zeros((T, V, n)) for k in
           ("rudder", "command", "depth_error", "pitch_error", "surface", "theta_d", "theta_f")}
    xs = np.zeros((T, V, n, 6))
    ts = np.arange(T) * dt
    zds = np.zeros(T)
    for k in range(T):
        zd, zd_rate = desired_depth(ts[k])
        zds[k] = zd
        inbox = slots.deliver(
            x[..., Z], depth_rate(x), x[..., THETA], x[..., Q], message, zd, zd_rate
        )
        xs[k] = x
        for v, c in enumerate(ctrls):
            own, box = OwnMeasurements.from_state(x[v:v + 1]), _world(inbox, v)
            sigma = None
            if central[v]:
                # the proof's sigma = (L^{-T} S)_i of (65) needs every vehicle's surface
                sigma = paper_adaptation_signal(c.loop_terms(own, box)["s"], lf)
            terms = c.compute(own, box, dt, sigma=sigma)
            command[v] = np.clip(terms.rudder[0], -limit, limit)  # the actuator's range
            for name, value in (
                ("depth_error", terms.depth_error), ("pitch_error", terms.pitch_error),
                ("surface", terms.surface), ("theta_d", terms.theta_d),
                ("theta_f", terms.theta_f),
            ):
                log[name][k, v] = value[0]
            message[v] = c.message()[0]
        log["command"][k] = command
        if k == T - 1:
            log["rudder"][k] = rudder
            break
        x, rudder = fast_step(x, rudder, command, plant, dt, substeps, t=ts[k],
                              backend=backend)
        log["rudder"][k] = rudder
    return {
        name: Trajectory(t=ts, x=xs[:, v].copy(), desired_depth=zds.copy(),
                         **{key: val[:, v].copy() for key, val in log.items()})
        for v, name in enumerate(names)
    }
