"""A cascaded PID depth autopilot on the paper's coordinated depth error (pure numpy).

The classical baseline next to the paper's SMC (:mod:`auv_coord_env.control.smc`): the
same information (own sensors and the :class:`~auv_coord_env.comms.Inbox`), the same
outer-loop structure, and a textbook inner loop.  Batched: own measurements of shape
``(B, N)``.

Outer loop (depth, PI), for vehicle i:

* coordinated depth error ``z_tilde_i = z_i - sum_j a_ij z_j`` with the leader's
  ``z_0 = z_d`` only where a_i0 > 0, eq. (15), and the reference rate of eq. (16)
  from the neighbours' depth rates (the SMC's feed-forward);
* commanded depth rate
  ``r_i = z_ref_rate_i - k_p Phi_z sat(z_tilde_i / Phi_z) - I_i``, with the integral
  term ``I_i = k_i int z_tilde_i dt`` (the SMC's eq. (25) saturation ``Phi_z`` on the
  proportional part);
* pitch command by the SMC's kinematic inversion (24):
  ``theta_c = alpha - asin(clip(r_i / V, -sin(max_path_angle), sin(max_path_angle)))``
  with ``alpha = atan2(w, u)`` and ``V = hypot(u, w)``.

Inner loop (pitch, PD): ``delta = sgn(-b) [k_theta (theta - theta_c) + k_q q]``.  For
every vehicle here ``M_delta < 0`` (``b < 0``), so ``delta = k_theta (theta - theta_c)
+ k_q q``: nose too high (theta > theta_c) gives ``delta > 0``, a nose-down moment.

Anti-windup (conditional integration, Astrom & Hagglund): the integral is frozen

* while ``|z_tilde| > integral_zone`` (far from the set point, where the proportional
  part alone drives the vehicle; integrating there only stores overshoot), and
* while the rudder command is beyond ``rudder_limit`` or the pitch command is at the
  path-angle guard, in the direction that integrating would push further;

and ``|I|`` is clamped to ``integral_limit`` [m/s] in any case.

Message (two floats, like the SMC's packet, :func:`~.smc.encode_message`): the pitch
command ``theta_c`` of this step and 0 for its rate.  A neighbour running the SMC then
reads ``theta_d,j = theta_c,j``; the PID itself does not read messages (it needs none,
so it also runs with ``message_dim = 0`` on any graph).

The two outer-loop formulas, :func:`coordinated_depth_reference` and
:func:`pitch_command`, live in :mod:`.depth_loop`; the SMC calls the same functions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..comms import Inbox
from ..dynamics.vehicle import PitchModel
from .depth_loop import coordinated_depth_reference, pitch_command
from .smc import ControlTerms, DepthLoopGains, OwnMeasurements, encode_message

__all__ = ["PIDController", "PIDGains", "coordinated_depth_reference", "pitch_command"]


def _check(obj: object, name: str, *, low: float, low_open: bool) -> None:
    value = getattr(obj, name)
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TypeError(f"{name}: expected a real number, got {value!r}")
    ok = math.isfinite(value) and (value > low if low_open else value >= low)
    if not ok:
        raise ValueError(f"{name}: must be finite and {'>' if low_open else '>='} {low:g}, "
                         f"got {value!r}")


@dataclass(frozen=True)
class PIDGains:
    """Gains of :class:`PIDController` (SI units).

    The defaults of k_p, k_i, k_theta and k_q are the result of
    :func:`baselines.pid.tune_pid` on the nominal paper scenario (``docs/baselines.md``);
    phi_z and max_path_angle are the SMC's; integral_zone and integral_limit are fixed
    design choices (1 m, a tenth of the paper's 10 m step; 0.1 m/s, a fifth of the SMC's
    largest commanded rate, about three times what the reproduction's trim error needs).

    k_p [1/s]: commanded depth rate per metre of coordinated depth error (the role of
    the SMC's lambda_z).
    k_i [1/s^2]: integral gain; 0 turns the integral off.
    k_theta [rad/rad]: rudder per radian of pitch error theta - theta_c.
    k_q [rad/(rad/s)] = [s]: rudder per rad/s of pitch rate (damping).
    phi_z [m]: saturation width of the proportional part, as the SMC's Phi_z (eq. 25).
    max_path_angle [rad]: guard of the kinematic inversion, as the SMC's (24).
    integral_zone [m]: integrate only while |z_tilde| <= integral_zone.
    integral_limit [m/s]: clamp of the integral term |I| (of the commanded rate).
    """

    k_p: float = 0.15
    k_i: float = 0.001
    k_theta: float = 1.0
    k_q: float = 1.0
    phi_z: float = DepthLoopGains.phi_z
    max_path_angle: float = DepthLoopGains.max_path_angle
    integral_zone: float = 1.0
    integral_limit: float = 0.1

    def __post_init__(self) -> None:
        for name in ("k_p", "k_theta", "k_q", "phi_z", "integral_zone", "integral_limit"):
            _check(self, name, low=0.0, low_open=True)
        _check(self, "k_i", low=0.0, low_open=False)
        _check(self, "max_path_angle", low=0.0, low_open=True)
        if not self.max_path_angle < math.pi / 2:
            raise ValueError(
                f"max_path_angle: must be in (0, pi/2) rad, got {self.max_path_angle!r}"
            )




@dataclass
class _PIDState:
    integral: np.ndarray  # I [m/s], the integral term of the commanded depth rate
    theta_c: np.ndarray  # last pitch command [rad] (sent as the message)


class PIDController:
    """Cascaded PI (depth rate) / PD (pitch) autopilot for a batch of vehicles.

    Parameters
    ----------
    rudder_limit
        The vehicle's stern-plane limit [rad] (for the anti-windup only; the actuator
        saturates the command itself).
    gains
        :class:`PIDGains`.
    model
        Optional nominal :class:`PitchModel`: only the sign of its ``b`` is used (the
        inner loop's sign); ``None`` assumes ``b < 0`` (``M_delta < 0``).
    """

    def __init__(
        self,
        rudder_limit: float,
        *,
        gains: PIDGains | None = None,
        model: PitchModel | None = None,
    ) -> None:
        if isinstance(rudder_limit, bool) or not isinstance(rudder_limit, (int, float)) \
                or not (math.isfinite(rudder_limit) and rudder_limit > 0):
            raise ValueError(f"rudder_limit: must be a finite angle > 0 rad, got {rudder_limit!r}")
        if gains is not None and not isinstance(gains, PIDGains):
            raise TypeError(f"gains: expected a PIDGains, got {type(gains).__name__}")
        if model is not None:
            if not isinstance(model, PitchModel):
                raise TypeError(f"model: expected a PitchModel, got {type(model).__name__}")
            if model.b == 0 or not np.isfinite(model.b):
                raise ValueError(
                    f"model.b: rudder effectiveness must be finite and non-zero, got {model.b}"
                )
        self.rudder_limit = float(rudder_limit)
        self.gains = gains or PIDGains()
        self.model = model
        # rudder sign: delta > 0 must pitch the nose down, i.e. oppose b
        self._sign = 1.0 if model is None or model.b < 0 else -1.0
        self._state: _PIDState | None = None

    # ------------------------------------------------------------------ state
    def reset(self, shape: tuple[int, ...]) -> None:
        """Zero the integral and the pitch command for a batch ``shape``, e.g. (B, N)."""
        self._state = _PIDState(np.zeros(shape), np.zeros(shape))

    @property
    def state(self) -> _PIDState:
        if self._state is None:
            raise RuntimeError("call reset(shape) before compute()")
        return self._state

    @property
    def integral(self) -> np.ndarray:
        """The integral term I [m/s] of the commanded depth rate, shape (B, N) (a copy)."""
        return self.state.integral.copy()

    def message(self) -> np.ndarray:
        """The message to broadcast: (theta_c, 0) scaled as the SMC's, shape (B, N, 2)."""
        th = self.state.theta_c
        return encode_message(th, np.zeros_like(th))

    # ------------------------------------------------------------------ loops
    def compute(
        self,
        own: OwnMeasurements,
        inbox: Inbox,
        dt: float,
        *,
        sigma: np.ndarray | None = None,
    ) -> ControlTerms:
        """Rudder command for this step; advances the integral by ``dt`` [s].

        ``sigma`` is accepted (and ignored) for the signature of the SMC controllers,
        so :func:`auv_coord_env.sim.closed_loop.simulate` runs this controller as well.
        In the returned :class:`ControlTerms`, ``theta_f`` and ``theta_d`` are the pitch
        command, ``pitch_error`` is the own ``theta - theta_c`` (not the coordinated e),
        and ``surface`` and ``xi`` are the PD's surface ``q + (k_theta / k_q)(theta -
        theta_c)`` [rad/s] (``delta = sgn(-b) k_q * surface``).
        """
        g, st = self.gains, self.state
        z_ref, z_ref_rate = coordinated_depth_reference(inbox)
        z_tilde = own.z - z_ref
        p_term = g.k_p * g.phi_z * np.clip(z_tilde / g.phi_z, -1.0, 1.0)
        rate_cmd = z_ref_rate - p_term - st.integral
        theta_c, guard = pitch_command(rate_cmd, own.u, own.w, g.max_path_angle)
        surface = own.q + (g.k_theta / g.k_q) * (own.theta - theta_c)
        rudder = self._sign * g.k_q * surface

        # Conditional integration.  Integrating z_tilde > 0 lowers rate_cmd (guard
        # direction -1) and raises theta_c, which moves the rudder by -sign.
        push = np.sign(z_tilde)
        rudder_dir = -self._sign * push
        blocked = (
            (np.abs(z_tilde) > g.integral_zone)
            | ((rudder >= self.rudder_limit) & (rudder_dir > 0))
            | ((rudder <= -self.rudder_limit) & (rudder_dir < 0))
            | ((guard != 0) & (guard == -push))
        )
        if g.k_i > 0:
            new = st.integral + np.where(blocked, 0.0, g.k_i * dt * z_tilde)
            st.integral = np.clip(new, -g.integral_limit, g.integral_limit)
        st.theta_c = theta_c
        return ControlTerms(
            rudder=rudder, depth_error=z_tilde, theta_f=theta_c, theta_d=theta_c.copy(),
            pitch_error=own.theta - theta_c, surface=surface, xi=surface.copy(),
        )

