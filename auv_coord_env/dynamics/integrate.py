"""Fixed-step RK4 with physics sub-steps inside a control step.

The rudder command is held constant over a control step (zero-order hold).
The actuator saturates it at +/- ``rudder_limit`` and, where a finite
``rudder_rate_limit`` is set, slews the actual rudder towards it at most at
that rate, updated once per physics sub-step and held within it.  Saturation
is a documented physical property of the actuator, not a silent clip.
"""

from __future__ import annotations

import numpy as np

from .equations import rk4_combine
from .plant import PlantCoefficients, dynamics

__all__ = ["actuate", "rk4_step", "step"]


def rk4_step(
    t: float,
    x: np.ndarray,
    delta: np.ndarray,
    params: PlantCoefficients,
    h: float,
    external: np.ndarray | None = None,
    current: np.ndarray | None = None,
) -> np.ndarray:
    """One classical Runge-Kutta step of :func:`~.plant.dynamics`; shape of ``x``.

    ``external`` and ``current`` (earth-frame water velocity ``(..., 2)``) are
    held over the step.
    """
    k1 = dynamics(t, x, delta, params, external, current)
    k2 = dynamics(t + 0.5 * h, x + (0.5 * h) * k1, delta, params, external, current)
    k3 = dynamics(t + 0.5 * h, x + (0.5 * h) * k2, delta, params, external, current)
    k4 = dynamics(t + h, x + h * k3, delta, params, external, current)
    return rk4_combine(x, h / 6.0, k1, k2, k3, k4)


def actuate(
    rudder: np.ndarray, command: np.ndarray, params: PlantCoefficients, h: float
) -> np.ndarray:
    """Actual rudder after one sub-step of length ``h`` [s]: saturation, then rate limit."""
    target = np.clip(command, -params.rudder_limit, params.rudder_limit)
    if np.all(np.isinf(params.rudder_rate_limit)):
        return np.broadcast_to(target, np.broadcast_shapes(np.shape(rudder), target.shape)).copy()
    max_move = params.rudder_rate_limit * h
    return rudder + np.clip(target - rudder, -max_move, max_move)


def step(
    x: np.ndarray,
    rudder: np.ndarray,
    command: np.ndarray,
    params: PlantCoefficients,
    dt: float,
    substeps: int = 1,
    t: float = 0.0,
    external: np.ndarray | None = None,
    current: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Advance the plant by one control step ``dt`` [s] with ``substeps`` RK4 steps.

    Parameters
    ----------
    x
        State, shape ``(..., 6)``.
    rudder
        Actual rudder angle [rad] at the start of the step, shape ``x.shape[:-1]``.
    command
        Rudder command [rad], held over the step (zero-order hold).
    params
        :class:`~.plant.PlantCoefficients`.
    dt, substeps
        Control step [s] (> 0) and number of physics sub-steps (>= 1).
    external
        Optional body-frame generalised force ``[X, Z, M]``, shape ``(..., 3)``,
        held over the step.
    current
        Optional earth-frame water velocity ``[north, down]`` [m/s] at each
        vehicle, shape ``(..., 2)``, held over the step (for a depth-varying
        current, evaluate it at the depth at the start of the step).

    Returns
    -------
    x_next, rudder_next
        State and actual rudder angle after ``dt``.
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt: must be a finite control step > 0 s, got {dt!r}")
    if not (isinstance(substeps, (int, np.integer)) and substeps >= 1):
        raise ValueError(f"substeps: must be an integer >= 1, got {substeps!r}")
    if np.shape(x)[-1:] != (6,):
        raise ValueError(f"x: expected a state of shape (..., 6) [u, w, q, x, z, theta], got "
                         f"shape {np.shape(x)}")
    # A NaN command is passed through on purpose: the envs check actions and name the
    # agent; a NaN that reaches the plant makes the state non-finite (a terminal event).
    h = dt / substeps
    for k in range(substeps):
        rudder = actuate(rudder, command, params, h)
        x = rk4_step(t + k * h, x, rudder, params, h, external, current)
    return x, rudder
