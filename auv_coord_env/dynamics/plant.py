"""3-DOF vertical-plane plant (surge, heave, pitch) in Fossen's NED frame.

State vector ``x`` (last axis, length 6), see :data:`STATE_NAMES`:

====  =======  ======  ======================================
idx   name     unit    meaning
====  =======  ======  ======================================
0     u        m/s     surge velocity (body x)
1     w        m/s     heave velocity (body z, positive down)
2     q        rad/s   pitch rate
3     x        m       along-track position (earth, north)
4     z        m       depth (earth, positive down)
5     theta    rad     pitch angle (nose up positive)
====  =======  ======  ======================================

Everything is batched: ``x`` has shape ``(..., 6)`` (typically ``(B, N, 6)``
for B worlds of N vehicles), the rudder ``delta`` shape ``(...)``, and the
parameters are a :class:`PlantCoefficients` whose arrays broadcast against
``x[..., 0]`` (one vehicle for all, or one per vehicle and world).

Model (docs/plant.md, paper eqs. (1)-(8)):

    M v_dot = F_hydro(v, delta) + F_rigid_coriolis(v) + g(theta) + tau
    eta_dot = R(theta) v

with M = M_RB + M_A (added mass including the heave-pitch coupling Z_qdot,
M_wdot).  Heave and pitch forces use the *lumped* steady-flow derivatives of
the vehicle, which already contain the Munk moment, so no added-mass Coriolis
matrix C_A(v) is added (adding it would count the Munk moment twice and make
the paper's vehicle diverge).  Surge has propeller thrust, quadratic drag and
an optional X_wq term.

Water current (optional ``current`` argument of :func:`dynamics`): the
hydrodynamic, drag, fin and rigid-body Coriolis terms see the velocity relative
to the water v_r = v - R(theta)^T v_c, the kinematics the velocity over ground
(Fossen 2011, sec. 8.3).  For a current constant in the earth frame,
M_RB v_dot + C_RB(v) v = M_RB v_r_dot + C_RB(v_r) v_r (Fossen's property 8.1,
which holds term by term for this C_RB), so the still-water model holds in
relative velocities and v_dot = v_r_dot + d(v_c^b)/dt with
d(v_c^b)/dt = [-q w_c, q u_c, 0] (the body's rotation only).  Neglected: the
shear of a depth-varying current (its change along the path and over the hull)
and the thrust's dependence on the advance speed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .vehicle import Vehicle

__all__ = [
    "STATE_NAMES",
    "U", "W", "Q", "X", "Z", "THETA",
    "PlantCoefficients",
    "coefficients",
    "dynamics",
    "level_flight_state",
]

STATE_NAMES = ("u", "w", "q", "x", "z", "theta")
U, W, Q, X, Z, THETA = range(6)

_FIELDS = (
    "mass", "x_g", "z_g", "x_b", "z_b", "weight", "buoyancy",
    "thrust", "X_uu", "X_wq",
    "Z_uw", "Z_uq", "Z_uud", "Z_ww", "Z_qq",
    "M_uw", "M_uq", "M_uud", "M_ww", "M_qq",
    "rudder_limit", "rudder_rate_limit",
)


@dataclass(frozen=True, eq=False)
class PlantCoefficients:
    """The vehicle parameters the plant needs, as arrays that broadcast over a batch.

    Build with :func:`coefficients`.  Each attribute named like a
    :class:`~auv_coord_env.dynamics.vehicle.Vehicle` field has the batch shape
    ``shape`` (or is broadcastable to it); ``minv`` is the inverse mass matrix
    of shape ``shape + (3, 3)``.  Precomputing it keeps the hot path free of
    linear solves.
    """

    shape: tuple[int, ...]
    minv: np.ndarray
    mass: np.ndarray
    x_g: np.ndarray
    z_g: np.ndarray
    x_b: np.ndarray
    z_b: np.ndarray
    weight: np.ndarray
    buoyancy: np.ndarray
    thrust: np.ndarray
    X_uu: np.ndarray
    X_wq: np.ndarray
    Z_uw: np.ndarray
    Z_uq: np.ndarray
    Z_uud: np.ndarray
    Z_ww: np.ndarray
    Z_qq: np.ndarray
    M_uw: np.ndarray
    M_uq: np.ndarray
    M_uud: np.ndarray
    M_ww: np.ndarray
    M_qq: np.ndarray
    rudder_limit: np.ndarray
    rudder_rate_limit: np.ndarray


def coefficients(vehicles: Vehicle | Sequence | np.ndarray) -> PlantCoefficients:
    """Stack one vehicle, or a nested sequence of vehicles, into plant arrays.

    Parameters
    ----------
    vehicles
        A :class:`Vehicle` (scalar arrays, shape ``()``: one model for the whole
        batch), or a (nested) sequence / object array of vehicles of shape
        ``(N,)`` or ``(B, N)`` (one model per vehicle, e.g. for model mismatch).
    """
    if isinstance(vehicles, Vehicle):
        grid = np.empty((), dtype=object)
        grid[()] = vehicles
    else:
        grid = np.empty(np.shape(np.asarray(vehicles, dtype=object)), dtype=object)
        flat_in = list(np.asarray(vehicles, dtype=object).ravel())
        for k, v in enumerate(flat_in):
            grid.flat[k] = v
    flat = list(grid.ravel()) if grid.shape else [grid[()]]
    if not flat or not all(isinstance(v, Vehicle) for v in flat):
        raise TypeError("vehicles: expected a Vehicle or a (nested) sequence of Vehicle objects")
    shape = grid.shape
    arrays = {
        name: np.array([float(getattr(v, name)) for v in flat]).reshape(shape) for name in _FIELDS
    }
    minv = np.array([np.linalg.inv(v.mass_matrix) for v in flat]).reshape(shape + (3, 3))
    return PlantCoefficients(shape=shape, minv=minv, **arrays)


def level_flight_state(batch_shape: tuple[int, ...], speed, depth) -> np.ndarray:
    """A state array of shape ``batch_shape + (6,)``: level flight (w = q = theta = 0)."""
    x = np.zeros(tuple(batch_shape) + (6,))
    x[..., U] = speed
    x[..., Z] = depth
    return x


def dynamics(
    t: float,
    x: np.ndarray,
    delta: np.ndarray,
    params: PlantCoefficients,
    external: np.ndarray | None = None,
    current: np.ndarray | None = None,
) -> np.ndarray:
    """State derivative ``x_dot = f(t, x, delta, params)``; shape ``(..., 6)``.

    Parameters
    ----------
    t
        Time [s] (the model is time invariant; kept for the common signature).
    x
        State, shape ``(..., 6)``, layout :data:`STATE_NAMES`.
    delta
        Actual rudder angle [rad], shape ``x.shape[:-1]`` (broadcastable).  The
        plant applies it as given: saturation and rate limits are the
        actuator's job (:mod:`auv_coord_env.dynamics.integrate`).
    params
        :class:`PlantCoefficients` broadcastable to ``x.shape[:-1]``.
    external
        Optional additional generalised force ``[X, Z, M]`` [N, N, N m] in the
        body frame, shape ``(..., 3)`` (disturbances such as the paper's n_theta).
    current
        Optional velocity of the water ``[north, down]`` [m/s] in the earth frame
        at each vehicle, shape ``(..., 2)`` (e.g. an ocean current at the
        vehicle's depth).  ``u, w`` in ``x`` stay velocities over ground; the
        forces use the velocity relative to the water (module docstring).
        ``None`` is still water.
    """
    p = params
    u, w, q, th = x[..., U], x[..., W], x[..., Q], x[..., THETA]
    s, c = np.sin(th), np.cos(th)
    if current is None:
        ur, wr = u, w
    else:
        # Body-frame current v_c^b = R(theta)^T v_c^n; forces see v_r = v - v_c^b.
        uc = c * current[..., 0] - s * current[..., 1]
        wc = s * current[..., 0] + c * current[..., 1]
        ur, wr = u - uc, w - wc
    uw, uq, uu = ur * wr, ur * q, ur * ur
    m = p.mass
    net = p.weight - p.buoyancy

    # Surge: thrust, drag, X_wq; rigid-body Coriolis m(w q - x_G q^2) moved right.
    fx = (
        p.thrust + p.X_uu * ur * np.abs(ur) + p.X_wq * wr * q - net * s
        - m * (wr * q - p.x_g * q * q)
    )
    # Heave: lumped lift (eq. 7's Z_delta delta is Z_uud u^2 delta), rigid m(u q + z_G q^2).
    fz = (
        p.Z_uw * uw + p.Z_uq * uq + p.Z_uud * uu * delta
        + p.Z_ww * wr * np.abs(wr) + p.Z_qq * q * np.abs(q)
        + net * c + m * (uq + p.z_g * q * q)
    )
    # Pitch: lumped moment, restoring moment g(theta) of eq. (6), rigid-body coupling.
    fm = (
        p.M_uw * uw + p.M_uq * uq + p.M_uud * uu * delta
        + p.M_ww * wr * np.abs(wr) + p.M_qq * q * np.abs(q)
        - (p.z_g * p.weight - p.z_b * p.buoyancy) * s
        - (p.x_g * p.weight - p.x_b * p.buoyancy) * c
        - m * p.z_g * wr * q - m * p.x_g * uq
    )
    if external is not None:
        fx = fx + external[..., 0]
        fz = fz + external[..., 1]
        fm = fm + external[..., 2]

    mi = p.minv
    out = np.empty(np.broadcast_shapes(x.shape, fz.shape + (6,)))
    out[..., U] = mi[..., 0, 0] * fx + mi[..., 0, 1] * fz + mi[..., 0, 2] * fm
    out[..., W] = mi[..., 1, 0] * fx + mi[..., 1, 1] * fz + mi[..., 1, 2] * fm
    out[..., Q] = mi[..., 2, 0] * fx + mi[..., 2, 1] * fz + mi[..., 2, 2] * fm
    if current is not None:
        # v_dot = v_r_dot + d(v_c^b)/dt; a current fixed in the earth frame only rotates.
        out[..., U] -= q * wc
        out[..., W] += q * uc
    # Kinematics, eq. (2): eta_dot = R(theta) v.
    out[..., X] = u * c + w * s
    out[..., Z] = -u * s + w * c
    out[..., THETA] = q
    return out
