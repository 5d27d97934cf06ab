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
from functools import cached_property

import numpy as np

from .equations import COLUMNS, derivative, z_rate
from .vehicle import Vehicle

__all__ = [
    "STATE_NAMES",
    "THETA",
    "PlantCoefficients",
    "Q",
    "U",
    "W",
    "X",
    "Z",
    "coefficients",
    "depth_rate",
    "dynamics",
    "level_flight_state",
]

STATE_NAMES = ("u", "w", "q", "x", "z", "theta")
U, W, Q, X, Z, THETA = range(6)

_FIELDS = (
    "mass", "x_g", "z_g", "x_b", "z_b", "weight", "buoyancy",
    "thrust", "X_uu", "X_wq", "X_qq",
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
    X_qq: np.ndarray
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

    @cached_property
    def columns(self) -> tuple[np.ndarray, ...]:
        """The coefficients in :data:`~.equations.COLUMNS` order, each broadcastable to
        ``shape``: what :func:`~.equations.derivative` reads (the kernel packs the same
        tuple into its table).  The derived columns are parameter-only sub-expressions
        of the equations, computed once here."""
        derived = {
            "net": self.weight - self.buoyancy,
            "restore_s": self.z_g * self.weight - self.z_b * self.buoyancy,
            "restore_c": self.x_g * self.weight - self.x_b * self.buoyancy,
            "m_zg": self.mass * self.z_g,
            "m_xg": self.mass * self.x_g,
        }
        minv = np.asarray(self.minv, dtype=np.float64)
        for i in range(3):
            for j in range(3):
                derived[f"minv{i}{j}"] = minv[..., i, j]
        return tuple(np.asarray(derived[n] if n in derived else getattr(self, n))
                     for n in COLUMNS)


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
    flat: list[Vehicle] = list(grid.reshape(-1))  # a 0-d grid gives its one vehicle
    if not flat or not all(isinstance(v, Vehicle) for v in flat):
        raise TypeError("vehicles: expected a Vehicle or a (nested) sequence of Vehicle objects")
    shape = grid.shape
    arrays = {
        name: np.array([float(getattr(v, name)) for v in flat]).reshape(shape) for name in _FIELDS
    }
    minv = np.array([np.linalg.inv(v.mass_matrix) for v in flat]).reshape(shape + (3, 3))
    return PlantCoefficients(shape=shape, minv=minv, **arrays)


# Stand-in for an absent external force / current: indexed, never added (has_* False).
_NO_FORCE = np.zeros(3)


def level_flight_state(batch_shape: tuple[int, ...], speed, depth) -> np.ndarray:
    """A state array of shape ``batch_shape + (6,)``: level flight (w = q = theta = 0)."""
    x = np.zeros(tuple(batch_shape) + (6,))
    x[..., U] = speed
    x[..., Z] = depth
    return x


def depth_rate(x: np.ndarray) -> np.ndarray:
    """dz/dt = -u sin(theta) + w cos(theta), eq. (8), of states ``x`` (..., 6).

    Shape ``x.shape[:-1]``.

    The depth rate over ground that a vehicle measures and sends
    (:func:`~.equations.z_rate`, the one definition of eq. (8)).
    """
    th = x[..., THETA]
    return z_rate(x[..., U], x[..., W], np.sin(th), np.cos(th))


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
        at each vehicle, shape ``(..., 2)`` (an ocean current at the vehicle's
        depth, a wave's orbital velocity).  ``u, w`` in ``x`` stay velocities over
        ground; the forces use the velocity relative to the water (module
        docstring).  ``None`` is still water.

    The equations are :func:`~.equations.derivative` (written once; the compiled
    kernel calls the same function).
    """
    th = x[..., THETA]
    e = _NO_FORCE if external is None else external
    v = _NO_FORCE if current is None else current
    rates = derivative(
        params.columns, x[..., U], x[..., W], x[..., Q], np.sin(th), np.cos(th), delta,
        e[..., 0], e[..., 1], e[..., 2], external is not None, v[..., 0], v[..., 1],
        current is not None,
    )
    out = np.empty(np.broadcast_shapes(x.shape, np.shape(rates[0]) + (6,)))
    for i, r in enumerate(rates):
        out[..., i] = r
    return out
