"""Environmental disturbances and sensing/actuation imperfections (pure numpy).

Five independent components, each a frozen, validated config in SI units, all
*off by default*:

* :class:`OceanCurrent`: water velocity [north, down] vs depth
  (enters the plant through ``current``, see below);
* :class:`NearSurfaceWaves`: first-order wave heave force and pitch moment
  (``external``);
* :class:`PitchMomentDisturbance`: the paper's n'_theta, constant plus
  Gauss-Markov (``external``);
* :class:`SensorNoise`: noise and bias on the measured z, theta, q (``measure``);
* :class:`ActuatorDelay`: a k-step FIFO between command and actuator (``actuator``).

:class:`Disturbances` bundles them; :meth:`Disturbances.make_state` gives the
runtime :class:`DisturbanceState` (random phases, biases, Gauss-Markov states,
delay buffers) for a batch of ``B`` worlds of ``N`` vehicles::

    dist = Disturbances(pitch_moment=PitchMomentDisturbance(sigma=200.0, tau=20.0))
    state = dist.make_state()
    state.reset(rng, (B, N))                  # rng: the env's numpy Generator
    ext = state.external(t, x)                # (B, N, 3) -> step(..., external=ext)
    cur = state.current_at(x)                 # (B, N, 2) -> step(..., current=cur)
    obs = state.measure(x)                    # what the vehicles observe and send
    cmd = state.actuator(rudder_command)      # delayed command -> step(command=cmd)

With everything off, ``external`` and ``current_at`` return exact zeros,
``measure`` and ``actuator`` return their input object unchanged, and no random
number is drawn at all, so the fault-free path of an env is bit-identical to an
env without this module.

Every random draw uses the :class:`numpy.random.Generator` passed to
:meth:`DisturbanceState.reset` (the env's ``np_random``); nothing touches
numpy's global state.

Ocean current and the plant
---------------------------
The physically right model (Fossen 2011, sec. 8.3) evaluates the hydrodynamic
forces at the velocity relative to the water, ``v_r = v - R(theta)^T v_c``,
while the kinematics use the absolute velocity.  A current is *not* an
equivalent external force.  The plant takes the water velocity natively
(``dynamics(..., current=...)``, ``step(..., current=...)`` and the compiled
``kernel.fast_step``); the derivation and what is neglected are in
:mod:`auv_coord_env.dynamics.plant` and ``docs/plant.md``.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..dynamics.plant import THETA, Z
from ..dynamics.plant import Q as Q_IDX
from ..dynamics.plant import X as X_IDX
from ..dynamics.vehicle import GRAVITY, Vehicle
from ..streams import Streams, as_streams, is_streams
from ..validation import prefixed

__all__ = [
    "SEA_WATER_DENSITY",
    "ActuatorDelay",
    "DisturbanceState",
    "Disturbances",
    "NearSurfaceWaves",
    "OceanCurrent",
    "PitchMomentDisturbance",
    "SensorNoise",
]

SEA_WATER_DENSITY = 1025.0  # kg/m^3, used only by NearSurfaceWaves.from_wave_height


# --------------------------------------------------------------------------- validation
def _real(name: str, value: object, *, lo: float = -math.inf, hi: float = math.inf,
          lo_open: bool = False, allowed: str | None = None) -> float:
    """``value`` as a finite float in [lo, hi] (or (lo, hi]); errors name ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name}: expected a real number, got {type(value).__name__}")
    v = float(value)
    ok = math.isfinite(v) and (v > lo if lo_open else v >= lo) and v <= hi
    if not ok:
        if allowed is None:
            left = "(" if lo_open else "["
            allowed = f"{left}{lo:g}, {hi:g}]"
        raise ValueError(f"{name}: must be finite and in {allowed}, got {value!r}")
    return v


def _set(obj: object, name: str, value: object) -> None:
    object.__setattr__(obj, name, value)


def _world_mask(mask: object, batch_shape: tuple[int, ...]) -> np.ndarray:
    """A boolean mask of shape ``batch_shape`` from a per-world mask ``batch_shape[:-1]``."""
    world_shape = batch_shape[:-1]
    m = np.asarray(mask)
    if m.dtype != bool or m.shape != world_shape:
        raise ValueError(
            f"mask: must be a boolean array of shape {world_shape} (one entry per world), "
            f"got dtype {m.dtype} and shape {m.shape}"
        )
    return np.broadcast_to(m[..., None], batch_shape)


# --------------------------------------------------------------------------- current
@dataclass(frozen=True)
class OceanCurrent:
    """Water velocity in the earth frame (NED), constant in time.

    The along-track (north) component is either the constant ``north`` or, when
    ``profile_depths`` is given, the piecewise-linear profile through
    (``profile_depths[i]``, ``profile_north[i]``), held constant above the first
    and below the last depth (``numpy.interp``).  ``down`` is a uniform vertical
    current (positive down; real vertical currents are mm/s to cm/s).  A
    positive ``north`` is a following current for a vehicle heading north
    (``u > 0``), a negative one a head current.  Deterministic: no random draws.
    """

    north: float = 0.0  # [m/s], constant horizontal current (0 when a profile is given)
    down: float = 0.0  # [m/s], vertical current, positive down
    profile_depths: tuple[float, ...] = ()  # [m], strictly increasing
    profile_north: tuple[float, ...] = ()  # [m/s], horizontal current at those depths

    def __post_init__(self) -> None:
        _set(self, "north", _real("north", self.north, lo=-10.0, hi=10.0))
        _set(self, "down", _real("down", self.down, lo=-10.0, hi=10.0))
        depths = tuple(_real("profile_depths", d, lo=-1e4, hi=1e5) for d in self.profile_depths)
        speeds = tuple(_real("profile_north", s, lo=-10.0, hi=10.0) for s in self.profile_north)
        if len(depths) != len(speeds):
            raise ValueError(
                f"profile_north: must have one speed per depth in profile_depths "
                f"({len(depths)}), got {len(speeds)}"
            )
        if any(b <= a for a, b in itertools.pairwise(depths)):
            raise ValueError(f"profile_depths: must be strictly increasing, got {depths}")
        if depths and self.north != 0.0:
            raise ValueError(
                "north: must be 0 when a depth profile (profile_depths, profile_north) "
                f"is given, got {self.north!r}"
            )
        _set(self, "profile_depths", depths)
        _set(self, "profile_north", speeds)

    @property
    def enabled(self) -> bool:
        """True when the water moves anywhere."""
        return self.north != 0.0 or self.down != 0.0 or any(s != 0.0 for s in self.profile_north)

    def velocity(self, depth: np.ndarray) -> np.ndarray:
        """Water velocity ``[north, down]`` [m/s] at ``depth`` [m]; shape ``depth.shape + (2,)``."""
        z = np.asarray(depth, dtype=float)
        out = np.zeros(z.shape + (2,))
        if self.profile_depths:
            out[..., 0] = np.interp(z, self.profile_depths, self.profile_north)
        else:
            out[..., 0] = self.north
        out[..., 1] = self.down
        return out


# --------------------------------------------------------------------------- waves
@dataclass(frozen=True)
class NearSurfaceWaves:
    """First-order (linear, deep-water) waves: inertia force, moment and orbital velocity.

    A regular wave of amplitude ``a`` (surface elevation ``a cos(chi)``) and frequency
    ``omega = 2 pi / period`` has the deep-water wave number ``k = omega^2 / g``; at
    depth ``z`` the water moves with (potential ``(a g / omega) e^{-kz} sin(chi)``)::

        chi   = direction * k * x - omega * t + phase
        u_w   = direction * a omega e^{-kz} cos(chi)      north
        w_w   = -a omega e^{-kz} sin(chi)                 down
        dw_w/dt = a omega^2 e^{-kz} cos(chi)              down

    It acts on a submerged hull in two first-order ways (docs/plant.md, "Waves"):

    1. **Inertia** (Froude-Krylov + added mass, the Morison term) of the vertical
       water acceleration, integrated along the hull (station ``xi``, nose at +L/2,
       phase ``chi + direction k xi``) - the body-frame force of :meth:`force`::

           Z(t) = heave_amplitude * exp(-k z) * cos(chi)                  [N]
           M(t) = direction * pitch_amplitude * exp(-k z) * sin(chi)      [N m]

       ``M = -integral xi f(xi) dxi``: the moment's sign follows the direction the
       phase runs along the hull, so a head sea (``direction = -1``) reverses it
       (the heave force does not change).
    2. **Lift from the orbital velocity**: the hull's lumped lift and moment
       derivatives act on the velocity relative to the water, ``w_r = w - w_w``, so
       a wave adds ``-Z_uw u w_w`` and ``-M_uw u w_w = M_w a omega e^{-kz} sin(chi)``
       (``M_w = M_uw U``; it contains the Munk moment).  :meth:`water_velocity`
       gives ``[0, w_w]`` at the vehicle's centre of buoyancy; the plant takes it
       with the current (``step(..., current=...)``, the relative-velocity model).
       For the paper's vehicle in a 1 m, 8 s wave this is 1404 N m at z = 0, 4.1x
       the 342 N m of the inertia moment: the dominant wave term.
       ``orbital_velocity`` is its amplitude ``a omega`` at z = 0 (0: off).

    ``heave_amplitude``, ``pitch_amplitude`` and ``orbital_velocity`` are signed
    amplitudes at z = 0 (a negative value is a half-period phase shift);
    :meth:`from_wave_height` derives all three for a slender hull from the wave
    height (set them directly only for a consistent reason).  ``phase`` is drawn
    uniformly in [0, 2 pi) per world at reset (one wave train per world: vehicles
    of a world differ only through their position ``x``, so a moving vehicle meets
    the waves at its encounter frequency).  ``direction`` +1 is a wave travelling
    north (following sea for ``u > 0``), -1 a head sea.  The depth is clipped at 0
    (the model is not valid for a broaching hull).

    Neglected (sizes in docs/plant.md): the variation of the orbital velocity along
    the hull in the lift (the value at the centre of buoyancy is used; of relative
    order ``k l`` with ``l`` the lever of the fins, ~0.25 for the paper's hull at 8 s);
    the horizontal orbital velocity and the surge inertia force (for a neutrally
    buoyant hull they cancel in the relative surge velocity, the hull drifts with
    the water: a horizontal oscillation of ``a e^{-kz}`` is not modelled);
    second-order forces (the mean suction towards the surface, drift); the hull's
    pitch in the projection (small angles).  The force and the water velocity are
    evaluated at the start of a control step and held over it.  Deterministic
    apart from the phase.
    """

    heave_amplitude: float = 0.0  # [N], inertia heave force amplitude at z = 0 (signed)
    pitch_amplitude: float = 0.0  # [N m], inertia pitch moment amplitude at z = 0 (signed)
    period: float = 8.0  # [s], wave period T = 2 pi / omega
    direction: int = 1  # +1 travelling north, -1 travelling south
    gravity: float = GRAVITY  # [m/s^2]
    orbital_velocity: float = 0.0  # [m/s], a omega: orbital velocity amplitude at z = 0

    def __post_init__(self) -> None:
        _set(self, "heave_amplitude",
             _real("heave_amplitude", self.heave_amplitude, lo=-1e9, hi=1e9))
        _set(self, "pitch_amplitude",
             _real("pitch_amplitude", self.pitch_amplitude, lo=-1e9, hi=1e9))
        _set(self, "orbital_velocity",
             _real("orbital_velocity", self.orbital_velocity, lo=-100.0, hi=100.0))
        _set(self, "period", _real("period", self.period, lo=0.0, hi=1e3, lo_open=True))
        _set(self, "gravity", _real("gravity", self.gravity, lo=0.0, hi=100.0, lo_open=True))
        if self.direction not in (1, -1) or isinstance(self.direction, bool):
            raise ValueError(f"direction: must be +1 or -1, got {self.direction!r}")
        _set(self, "direction", int(self.direction))

    @property
    def enabled(self) -> bool:
        return self.has_force or self.has_orbital_velocity

    @property
    def has_force(self) -> bool:
        """True when :meth:`force` can be non-zero."""
        return self.heave_amplitude != 0.0 or self.pitch_amplitude != 0.0

    @property
    def has_orbital_velocity(self) -> bool:
        """True when :meth:`water_velocity` can be non-zero."""
        return self.orbital_velocity != 0.0

    @property
    def omega(self) -> float:
        """Wave frequency omega = 2 pi / period [rad/s]."""
        return 2.0 * math.pi / self.period

    @property
    def wavenumber(self) -> float:
        """Deep-water wave number k = omega^2 / g [rad/m]."""
        return self.omega**2 / self.gravity

    @property
    def wavelength(self) -> float:
        """Wavelength 2 pi / k = g T^2 / (2 pi) [m]."""
        return 2.0 * math.pi / self.wavenumber

    @classmethod
    def from_wave_height(
        cls,
        height: float,
        period: float,
        length: float,
        diameter: float,
        *,
        inertia_coefficient: float = 2.0,
        density: float = SEA_WATER_DENSITY,
        direction: int = 1,
        gravity: float = GRAVITY,
    ) -> NearSurfaceWaves:
        """Amplitudes for a slender cylindrical hull in a regular wave of height ``height``.

        The vertical water acceleration under a wave of amplitude ``a = height/2``
        is ``a omega^2 exp(-k z) cos(chi)`` (positive down).  The Morison inertia
        force per unit length on a cylinder of cross-section ``S = pi d^2/4`` is
        ``C_M rho S`` times it (``C_M = 1 + C_a = 2`` for a circle: Froude-Krylov
        plus added mass).  At station ``xi`` (nose at +L/2) the phase is
        ``chi + direction k xi``; integrating over ``xi in [-L/2, L/2]``, with
        ``M = -integral xi f dxi`` (a downward force ahead of the centre pitches the
        nose down) and ``sin(direction k xi) = direction sin(k xi)``::

            Z = f0 cos(chi) integral cos(k xi) dxi = heave_amplitude cos(chi)
            M = direction f0 sin(chi) integral xi sin(k xi) dxi
              = direction pitch_amplitude sin(chi)
            heave_amplitude = f0 * 2 sin(kL/2) / k
            pitch_amplitude = f0 * 2 (sin(kL/2)/k^2 - (L/2) cos(kL/2)/k)
            f0 = C_M rho S a omega^2

        Both are positive for a hull shorter than a wavelength (kL < 2 pi); for a
        short hull (kL -> 0) heave_amplitude -> C_M rho S L a omega^2 (the
        Morison force on the whole volume) and pitch_amplitude -> f0 k L^3 / 12.
        ``orbital_velocity = a omega`` (the lift it causes is the plant's, through
        the hull's own derivatives: see the class docstring).

        Parameters
        ----------
        height
            Wave height (crest to trough) [m], >= 0.
        period
            Wave period [s], > 0.
        length, diameter
            Hull length and diameter [m] (the paper's AUV: 7.738 and 0.534).
        inertia_coefficient
            C_M [-], > 0.
        density
            Water density [kg/m^3].
        """
        height = _real("height", height, lo=0.0, hi=100.0)
        length = _real("length", length, lo=0.0, hi=1e3, lo_open=True)
        diameter = _real("diameter", diameter, lo=0.0, hi=1e2, lo_open=True)
        c_m = _real("inertia_coefficient", inertia_coefficient, lo=0.0, hi=10.0, lo_open=True)
        rho = _real("density", density, lo=0.0, hi=1e4, lo_open=True)
        shape = cls(period=period, direction=direction, gravity=gravity)
        k, omega = shape.wavenumber, shape.omega
        f0 = c_m * rho * (math.pi * diameter**2 / 4.0) * (height / 2.0) * omega**2
        half = 0.5 * k * length
        heave = f0 * 2.0 * math.sin(half) / k
        pitch = f0 * 2.0 * (math.sin(half) / k**2 - 0.5 * length * math.cos(half) / k)
        return dataclasses.replace(shape, heave_amplitude=heave, pitch_amplitude=pitch,
                                   orbital_velocity=0.5 * height * omega)

    def force(self, t: np.ndarray | float, x: np.ndarray, phase: np.ndarray) -> np.ndarray:
        """Body-frame ``[X, Z, M]`` [N, N, N m], shape ``x.shape[:-1] + (3,)``.

        Parameters
        ----------
        t
            Time [s], scalar or broadcastable to ``x.shape[:-1]``.
        x
            Plant state, shape ``(..., 6)`` (uses the position x and depth z).
        phase
            Wave phase [rad], broadcastable to ``x.shape[:-1]``.
        """
        chi, decay = self._phase_and_decay(t, x, phase)
        out = np.zeros(np.broadcast_shapes(x.shape[:-1], np.shape(chi)) + (3,))
        out[..., 1] = self.heave_amplitude * decay * np.cos(chi)
        # the phase runs along the hull as direction * k * xi: the moment's sign
        # follows the direction (M = -integral xi f dxi; from_wave_height)
        out[..., 2] = (self.direction * self.pitch_amplitude) * decay * np.sin(chi)
        return out

    def water_velocity(self, t: np.ndarray | float, x: np.ndarray,
                       phase: np.ndarray) -> np.ndarray:
        """Orbital velocity ``[north, down]`` [m/s] at the vehicles' centres of buoyancy,
        shape ``x.shape[:-1] + (2,)``: ``[0, -orbital_velocity e^{-kz} sin(chi)]``.

        Only the vertical component (the class docstring says why the horizontal one
        is left out).  Arguments as :meth:`force`.
        """
        chi, decay = self._phase_and_decay(t, x, phase)
        out = np.zeros(np.broadcast_shapes(x.shape[:-1], np.shape(chi)) + (2,))
        out[..., 1] = -self.orbital_velocity * decay * np.sin(chi)
        return out

    def _phase_and_decay(self, t, x, phase):
        k = self.wavenumber
        chi = self.direction * k * x[..., X_IDX] - self.omega * np.asarray(t) + phase
        return chi, np.exp(-k * np.maximum(x[..., Z], 0.0))


# --------------------------------------------------------------------------- pitch moment
@dataclass(frozen=True)
class PitchMomentDisturbance:
    """The paper's n'_theta (eq. 8): a pitch moment [N m] per vehicle.

    ``n(t) = n_const + n_ou(t)`` with

    * ``n_const`` = ``mean`` + U(-``spread``, ``spread``), drawn per vehicle at
      reset (``spread = 0``: the same constant for all), and
    * ``n_ou`` a first-order Gauss-Markov (Ornstein-Uhlenbeck) process of
      stationary standard deviation ``sigma`` and time constant ``tau``:
      ``d n = -n / tau dt + sigma sqrt(2 / tau) dW``, started from its
      stationary distribution and advanced with the exact transition
      ``n(t+h) = n(t) e^{-h/tau} + sigma sqrt(1 - e^{-2h/tau}) xi`` (any h),
      so its autocorrelation is ``exp(-|h| / tau)``.

    The paper's n_theta in rad/s^2 (eq. 10) is n'_theta / (I_yy - M_qdot):
    see :meth:`from_acceleration`.  It enters the plant as the body-frame
    external moment (``external[..., 2]``), so q_dot shifts by
    ``Minv @ [0, 0, n]`` (including the small heave/surge coupling of Minv).
    """

    mean: float = 0.0  # [N m], constant part
    spread: float = 0.0  # [N m], per-vehicle constant drawn in mean +/- spread
    sigma: float = 0.0  # [N m], stationary std of the Gauss-Markov part
    tau: float = 30.0  # [s], its time constant (correlation time)

    def __post_init__(self) -> None:
        _set(self, "mean", _real("mean", self.mean, lo=-1e9, hi=1e9))
        _set(self, "spread", _real("spread", self.spread, lo=0.0, hi=1e9))
        _set(self, "sigma", _real("sigma", self.sigma, lo=0.0, hi=1e9))
        _set(self, "tau", _real("tau", self.tau, lo=0.0, hi=1e9, lo_open=True))

    @property
    def enabled(self) -> bool:
        return self.mean != 0.0 or self.spread != 0.0 or self.sigma != 0.0

    @classmethod
    def from_acceleration(
        cls, vehicle: Vehicle, *, mean: float = 0.0, spread: float = 0.0,
        sigma: float = 0.0, tau: float = 30.0,
    ) -> PitchMomentDisturbance:
        """From the paper's n_theta [rad/s^2] (eq. 10): multiply by I_yy - M_qdot."""
        j = vehicle.pitch_inertia
        return cls(mean=_real("mean", mean) * j, spread=_real("spread", spread) * j,
                   sigma=_real("sigma", sigma) * j, tau=tau)


# --------------------------------------------------------------------------- sensors
_SENSED = (Z, THETA, Q_IDX)  # state indices of depth, pitch, pitch rate


@dataclass(frozen=True)
class SensorNoise:
    """Gaussian noise and bias on the measured depth, pitch and pitch rate.

    ``measured = true + bias + std * N(0, 1)`` for z [m], theta [rad], q [rad/s]
    (paper, Assumption 1: pressure sensor, inclinometer, rate gyro); the other
    state entries (u, w, x) are returned unchanged.  The bias of each channel
    is the fixed ``*_bias`` plus a per-vehicle draw from U(-``*_bias_max``,
    ``*_bias_max``) made at every reset and held over the episode.  White noise
    is drawn afresh at every measurement.  Only the measurement (what a vehicle
    observes and so sends to its neighbours) is corrupted, never the plant state.
    """

    depth_std: float = 0.0  # [m]
    pitch_std: float = 0.0  # [rad]
    pitch_rate_std: float = 0.0  # [rad/s]
    depth_bias: float = 0.0  # [m], fixed
    pitch_bias: float = 0.0  # [rad], fixed
    pitch_rate_bias: float = 0.0  # [rad/s], fixed
    depth_bias_max: float = 0.0  # [m], per-episode random bias bound
    pitch_bias_max: float = 0.0  # [rad]
    pitch_rate_bias_max: float = 0.0  # [rad/s]

    def __post_init__(self) -> None:
        for name in ("depth_std", "pitch_std", "pitch_rate_std",
                     "depth_bias_max", "pitch_bias_max", "pitch_rate_bias_max"):
            _set(self, name, _real(name, getattr(self, name), lo=0.0, hi=1e3))
        for name in ("depth_bias", "pitch_bias", "pitch_rate_bias"):
            _set(self, name, _real(name, getattr(self, name), lo=-1e3, hi=1e3))

    @property
    def std(self) -> np.ndarray:
        """Noise std ``[depth, pitch, pitch rate]``, shape (3,)."""
        return np.array([self.depth_std, self.pitch_std, self.pitch_rate_std])

    @property
    def bias(self) -> np.ndarray:
        """Fixed bias ``[depth, pitch, pitch rate]``, shape (3,)."""
        return np.array([self.depth_bias, self.pitch_bias, self.pitch_rate_bias])

    @property
    def bias_max(self) -> np.ndarray:
        """Random-bias bounds ``[depth, pitch, pitch rate]``, shape (3,)."""
        return np.array([self.depth_bias_max, self.pitch_bias_max, self.pitch_rate_bias_max])

    @property
    def enabled(self) -> bool:
        return bool(np.any(self.std != 0) or np.any(self.bias != 0) or np.any(self.bias_max != 0))

    def sample_bias(self, rng: np.random.Generator | Streams,
                    batch_shape: tuple[int, ...]) -> np.ndarray:
        """Per-vehicle bias, shape ``batch_shape + (3,)``: fixed + U(-bias_max, bias_max).

        Draws ``prod(batch_shape) * 3`` uniforms only when some ``*_bias_max > 0``.
        """
        out = np.broadcast_to(self.bias, tuple(batch_shape) + (3,)).copy()
        if np.any(self.bias_max != 0):
            draw = as_streams(rng, out.shape[0] if out.ndim > 1 else 1)
            out += self.bias_max * draw.uniform(-1.0, 1.0, out.shape)
        return out

    def apply(self, x: np.ndarray, rng: np.random.Generator | Streams,
              bias: np.ndarray | None = None) -> np.ndarray:
        """A measured copy of the state ``x`` (shape ``(..., 6)``); ``x`` is not modified.

        ``bias`` (shape broadcastable to ``x.shape[:-1] + (3,)``) defaults to the
        fixed bias; pass :meth:`sample_bias`'s draw for random biases.
        """
        meas = np.array(x, dtype=float, copy=True)
        b = self.bias if bias is None else bias
        size = meas.shape[:-1] + (3,)
        if np.any(self.std != 0):
            err = b + self.std * as_streams(rng, size[0]).standard_normal(size)
        else:
            err = np.broadcast_to(b, size)
        for j, idx in enumerate(_SENSED):
            meas[..., idx] += err[..., j]
        return meas


# --------------------------------------------------------------------------- actuator
@dataclass(frozen=True)
class ActuatorDelay:
    """A pure transport delay of ``steps`` control steps between command and actuator.

    The actuator at control step n receives the command issued at step n - k
    (k = ``steps``; 0 rad for n < k after a reset: the rudder was centred).  The
    saturation and rudder rate limit act after the delay, in the plant's
    actuator (:func:`auv_coord_env.dynamics.integrate.actuate`, set by
    :attr:`~auv_coord_env.dynamics.vehicle.Vehicle.rudder_rate_limit`).
    """

    steps: int = 0  # k >= 0 control steps

    def __post_init__(self) -> None:
        if isinstance(self.steps, bool) or not isinstance(self.steps, (int, np.integer)) \
                or not 0 <= self.steps <= 10_000:
            raise ValueError(f"steps: must be an integer in [0, 10000], got {self.steps!r}")
        _set(self, "steps", int(self.steps))

    @property
    def enabled(self) -> bool:
        return self.steps > 0


# --------------------------------------------------------------------------- container
_COMPONENTS: dict[str, type] = {
    "current": OceanCurrent,
    "waves": NearSurfaceWaves,
    "pitch_moment": PitchMomentDisturbance,
    "sensor_noise": SensorNoise,
    "actuator_delay": ActuatorDelay,
}


@dataclass(frozen=True)
class Disturbances:
    """All disturbance components (each off by default); a frozen config.

    Build from keyword arguments or from a nested mapping
    (:meth:`from_dict`, e.g. a YAML block); :meth:`to_dict` is its inverse.
    """

    current: OceanCurrent = field(default_factory=OceanCurrent)
    waves: NearSurfaceWaves = field(default_factory=NearSurfaceWaves)
    pitch_moment: PitchMomentDisturbance = field(default_factory=PitchMomentDisturbance)
    sensor_noise: SensorNoise = field(default_factory=SensorNoise)
    actuator_delay: ActuatorDelay = field(default_factory=ActuatorDelay)

    def __post_init__(self) -> None:
        for name, cls in _COMPONENTS.items():
            if not isinstance(getattr(self, name), cls):
                raise TypeError(
                    f"{name}: expected a {cls.__name__}, got {type(getattr(self, name)).__name__}"
                )

    @property
    def enabled(self) -> bool:
        """True when any component is on."""
        return any(getattr(self, name).enabled for name in _COMPONENTS)

    @property
    def has_external(self) -> bool:
        """True when :meth:`DisturbanceState.external` can be non-zero."""
        return self.waves.has_force or self.pitch_moment.enabled

    @property
    def has_water_velocity(self) -> bool:
        """True when :meth:`DisturbanceState.water_velocity` can be non-zero (a current,
        or waves with an orbital velocity)."""
        return self.current.enabled or self.waves.has_orbital_velocity

    @classmethod
    def from_spec(cls, spec: object) -> Disturbances:
        """A config's ``disturbances`` entry: None (all off), a Disturbances, or a mapping of
        components; errors name the component (``disturbances.current: ...``)."""
        if spec is None:
            return cls()
        if isinstance(spec, cls):
            return spec
        if not isinstance(spec, Mapping):
            raise TypeError(f"disturbances: expected a dict of components, got {spec!r}")
        for name, sub in spec.items():  # one component at a time: errors name it
            try:
                cls.from_dict({name: sub})
            except (TypeError, ValueError) as exc:
                msg = str(exc)
                if msg.startswith("disturbances"):
                    raise type(exc)(msg) from None
                raise prefixed(exc, f"disturbances.{name}" if not msg.startswith(f"{name}:")
                                else "disturbances") from None
        return cls.from_dict(spec)

    @classmethod
    def from_dict(cls, spec: Mapping[str, Any] | None) -> Disturbances:
        """From ``{"pitch_moment": {"sigma": 200.0, "tau": 20.0}, ...}``; None: all off.

        Unknown component or field names raise ``TypeError`` naming them.
        """
        if spec is None:
            return cls()
        if not isinstance(spec, Mapping):
            raise TypeError(f"disturbances: expected a mapping, got {type(spec).__name__}")
        unknown = sorted(set(spec) - set(_COMPONENTS))
        if unknown:
            raise TypeError(
                f"disturbances: unknown component(s) {unknown}; allowed: {sorted(_COMPONENTS)}"
            )
        parts: dict[str, Any] = {}
        for name, sub in spec.items():
            comp = _COMPONENTS[name]
            if isinstance(sub, comp):
                parts[name] = sub
                continue
            if not isinstance(sub, Mapping):
                raise TypeError(f"{name}: expected a mapping, got {type(sub).__name__}")
            allowed = {f.name for f in dataclasses.fields(comp)}
            bad = sorted(set(sub) - allowed)
            if bad:
                raise TypeError(f"{name}: unknown field(s) {bad}; allowed: {sorted(allowed)}")
            kwargs = {k: tuple(v) if isinstance(v, list) else v for k, v in sub.items()}
            parts[name] = comp(**kwargs)
        return cls(**parts)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """A plain nested dict (tuples as lists) that :meth:`from_dict` reads back."""
        out: dict[str, dict[str, Any]] = {}
        for name in _COMPONENTS:
            comp = getattr(self, name)
            out[name] = {f.name: list(v) if isinstance(v := getattr(comp, f.name), tuple) else v
                         for f in dataclasses.fields(comp)}
        return out

    def make_state(self) -> DisturbanceState:
        """A fresh runtime state; call :meth:`DisturbanceState.reset` before use."""
        return DisturbanceState(self)


class DisturbanceState:
    """Runtime state of :class:`Disturbances` for ``batch_shape = (B, N)`` vehicles.

    Holds the random draws of an episode (wave phase per world, sensor bias and
    constant pitch moment per vehicle), the Gauss-Markov state and the delay
    buffers, and the generator given to :meth:`reset` (used by later draws:
    white sensor noise, Gauss-Markov increments).  The last axis of
    ``batch_shape`` is the vehicles of a world; all others index worlds.
    """

    def __init__(self, config: Disturbances) -> None:
        if not isinstance(config, Disturbances):
            raise TypeError(f"config: expected Disturbances, got {type(config).__name__}")
        self.config = config
        self.batch_shape: tuple[int, ...] | None = None
        self._rng: Streams | None = None

    # ------------------------------------------------------------------ reset
    def reset(self, rng: np.random.Generator | Streams, batch_shape: tuple[int, ...],
              mask: np.ndarray | None = None) -> None:
        """Draw a new episode for all worlds (``mask=None``) or the worlds where ``mask``.

        Parameters
        ----------
        rng
            The env's generator; every draw (now and later) uses it.  With all
            components off nothing is drawn.
        batch_shape
            ``(B, N)`` (any leading world axes, vehicles last).
        mask
            Boolean array of shape ``batch_shape[:-1]``: worlds to reset; the
            others keep their state.  Requires a previous full reset with the
            same ``batch_shape``.
        """
        if not is_streams(rng):
            raise TypeError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
        shape = tuple(int(n) for n in batch_shape)
        if len(shape) < 1 or any(n < 1 for n in shape):
            raise ValueError(
                "batch_shape: must be (B, N) with positive sizes (vehicles last), "
                f"got {batch_shape!r}"
            )
        cfg = self.config
        streams = as_streams(rng, int(np.prod(shape[:-1])))
        self._rng = streams
        if mask is None:
            self.batch_shape = shape
            m = np.ones(shape, dtype=bool)
            self._phase = np.zeros(shape[:-1] + (1,))
            self._bias = np.zeros(shape + (3,))
            self._n_const = np.zeros(shape)
            self._n_ou = np.zeros(shape)
            self._last_t = np.full(shape, np.nan)
            self._buffer = np.zeros((cfg.actuator_delay.steps,) + shape)
            self._head = 0
        else:
            if self.batch_shape != shape:
                raise ValueError(
                    f"mask: a masked reset needs a previous full reset with batch_shape {shape}, "
                    f"have {self.batch_shape}"
                )
            m = _world_mask(mask, shape)
        count = int(m.sum())
        if count == 0:
            return
        # draws with the reset worlds as the leading axis: (worlds, N) in the mask's order
        worlds = m[..., 0].reshape(-1)
        nw, n = int(worlds.sum()), shape[-1]
        sub = streams.subset(worlds)
        if cfg.sensor_noise.enabled:
            self._bias[m] = cfg.sensor_noise.sample_bias(sub, (nw, n)).reshape(count, 3)
        pm = cfg.pitch_moment
        if pm.enabled:
            self._n_const[m] = pm.mean
            if pm.spread > 0:
                self._n_const[m] += pm.spread * sub.uniform(-1.0, 1.0, (nw, n)).reshape(-1)
            self._n_ou[m] = (pm.sigma * sub.standard_normal((nw, n)).reshape(-1)
                             if pm.sigma > 0 else 0.0)
        self._last_t[m] = np.nan
        if cfg.waves.enabled:
            wm = m[..., :1]
            self._phase[wm] = sub.uniform(0.0, 2.0 * np.pi, (nw, 1)).reshape(-1)
        if cfg.actuator_delay.enabled:
            self._buffer[:, m] = 0.0

    def _require(self, x: np.ndarray | None = None) -> tuple[int, ...]:
        if self.batch_shape is None:
            raise RuntimeError("DisturbanceState: call reset(rng, batch_shape) first")
        if x is not None and np.shape(x) != self.batch_shape + (6,):
            raise ValueError(
                f"x: expected a state of shape {self.batch_shape + (6,)} (the reset's "
                f"batch_shape + (6,)), got {np.shape(x)}"
            )
        return self.batch_shape

    # ------------------------------------------------------------------ queries
    def external(self, t: float | np.ndarray, x: np.ndarray) -> np.ndarray:
        """Body-frame generalised force ``[X, Z, M]`` [N, N, N m], shape ``batch_shape + (3,)``.

        Waves plus pitch moment, evaluated at time ``t`` [s] (scalar, or per world
        broadcastable to ``batch_shape``) and state ``x`` (``batch_shape + (6,)``);
        pass it to ``step(..., external=...)``, which holds it over the control
        step.  Each call advances the Gauss-Markov moment from the previous call's
        time to ``t`` (exactly, any step; the first call after a reset does not
        advance it); ``t`` must not decrease between resets.
        """
        shape = self._require(x)
        out = np.zeros(shape + (3,))
        cfg = self.config
        if cfg.pitch_moment.enabled:
            self._advance(np.broadcast_to(np.asarray(t, dtype=float), shape))
            out[..., 2] += self._n_const + self._n_ou
        if cfg.waves.has_force:
            out += cfg.waves.force(t, x, self._phase)
        return out

    def _advance(self, t: np.ndarray) -> None:
        pm = self.config.pitch_moment
        started = np.isfinite(self._last_t)
        h = np.where(started, t - np.where(started, self._last_t, 0.0), 0.0)
        if np.any(h < 0):
            raise ValueError("t: must not decrease between calls to external(); reset the world")
        if pm.sigma > 0 and np.any(h > 0):
            assert self._rng is not None
            a = np.exp(-h / pm.tau)
            xi = self._rng.standard_normal(self._n_ou.shape)
            self._n_ou = self._n_ou * a + pm.sigma * np.sqrt(-np.expm1(-2.0 * h / pm.tau)) * xi
        self._last_t = t.copy()

    def current_at(self, x: np.ndarray) -> np.ndarray:
        """Earth-frame water velocity ``[north, down]`` [m/s] at each vehicle's depth.

        Shape ``x.shape[:-1] + (2,)``; exact zeros when the current is off.
        """
        self._require(x)
        cur = self.config.current
        if not cur.enabled:
            return np.zeros(x.shape[:-1] + (2,))
        return cur.velocity(x[..., Z])

    def water_velocity(self, t: float | np.ndarray, x: np.ndarray) -> np.ndarray:
        """Earth-frame water velocity ``[north, down]`` [m/s] at each vehicle: the
        current at its depth plus the waves' orbital velocity at time ``t`` [s] (as
        :meth:`external`).  Pass it to ``step(..., current=...)``.

        Shape ``x.shape[:-1] + (2,)``; exact zeros when neither is on.
        """
        out = self.current_at(x)
        waves = self.config.waves
        if waves.has_orbital_velocity:
            out = out + waves.water_velocity(t, x, self._phase)
        return out

    def measure(self, x: np.ndarray) -> np.ndarray:
        """What the vehicles observe: a noisy copy of ``x`` (``batch_shape + (6,)``).

        Returns ``x`` itself (no copy, no draw) when sensor noise is off; treat
        the result as read-only.
        """
        self._require(x)
        sn = self.config.sensor_noise
        if not sn.enabled:
            return x
        assert self._rng is not None
        return sn.apply(x, self._rng, self._bias)

    def actuator(self, command: np.ndarray) -> np.ndarray:
        """The command reaching the actuator this control step (shape ``batch_shape``).

        Call exactly once per control step.  Returns ``command`` itself when
        there is no delay.
        """
        shape = self._require()
        k = self.config.actuator_delay.steps
        if k == 0:
            return command
        cmd = np.broadcast_to(np.asarray(command, dtype=float), shape)
        out = self._buffer[self._head].copy()
        self._buffer[self._head] = cmd
        self._head = (self._head + 1) % k
        return out
