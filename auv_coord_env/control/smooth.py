"""A smooth, message-free variant of the paper's SMC: the fleet policy's DAgger teacher.

The SMC of :mod:`.smc` (eqs. (15)-(37), the nominal model, no adaptation) with three
changes, measured in ``docs/training.md`` ("A teacher for it"; ``benchmarks/
smooth_teacher.py`` flies the sets):

* the pitch loop on the vehicle's own tracking error ``e = theta - theta_d`` instead of
  the coordinated error of (27)/(30), so no neighbour's message is read (the fleet
  policy's observation has no message channel);
* integral action in the depth loop, as the PID's (:mod:`.pid`): ``I += k_i dt z_tilde``
  while ``|z_tilde| <= integral_zone`` and the path-angle guard does not block,
  ``|I| <= integral_limit``, subtracted from the commanded depth rate of (23);
* optionally a gain schedule on the coordinated depth error: lambda_z and omega_theta
  blend from :class:`~.smc.DepthLoopGains`' pair (large errors) to a fast pair (small
  errors) with the weight ``1 / (1 + (z_tilde / e_s)^2)``, and the filter (26) is
  stepped exactly with each vehicle's blended omega_theta.  Why: a slow reference
  filter keeps the rudder still on the large initial errors of ``paper``, while the
  small errors that cross a large graph with cycles (``cycles20_faults``) need a fast
  one; no single omega_theta does both (the measurements in ``docs/training.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..comms import Inbox
from ..dynamics.vehicle import PitchModel
from .depth_loop import coordinated_depth_reference, pitch_command
from .smc import (
    ControlTerms,
    DepthLoopGains,
    OwnMeasurements,
    SlidingModeController,
    SMCGains,
    critically_damped_step,
)

__all__ = ["SmoothGains", "SmoothSlidingModeController"]


@dataclass(frozen=True)
class SmoothGains:
    """The additions of :class:`SmoothSlidingModeController` (SI units).

    k_i [1/s^2]: depth-loop integral gain (0: off).
    integral_zone [m], integral_limit [m/s]: as :class:`~.pid.PIDGains`'.
    fast_lambda_z [1/s], fast_omega_theta [rad/s], schedule_width [m]: the gain
    schedule's fast pair and its width e_s; ``schedule_width = 0`` turns it off.
    memoryless_reference: restart the filter (26) from the measured pitch and pitch rate
    at every step (``theta_d = theta``, ``theta_dot_d = q``), so that the law is a
    function of the current observation and the depth integral only: the pitch loop
    becomes the model inverse of the filter's own dynamics (``theta_ddot = omega^2
    (theta_f - theta) - 2 omega q``; the surface ``s`` is 0, so the reaching terms drop
    out).  Why: a teacher whose action depends on an unobserved filter state gives a
    cloned student labels that disagree on the states the student visits (DAgger,
    ``docs/training.md``).
    """

    k_i: float = 0.0
    integral_zone: float = 1.0
    integral_limit: float = 0.1
    fast_lambda_z: float = 0.1
    fast_omega_theta: float = 1.0
    schedule_width: float = 0.0
    memoryless_reference: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.memoryless_reference, bool):
            raise ValueError(f"memoryless_reference: must be a bool, got "
                             f"{self.memoryless_reference!r}")
        for name in ("k_i", "schedule_width", "integral_zone", "integral_limit",
                     "fast_lambda_z", "fast_omega_theta"):
            v = getattr(self, name)
            zero_ok = name in ("k_i", "schedule_width")  # 0 turns these off
            if not (isinstance(v, (int, float)) and math.isfinite(v)
                    and (v >= 0 if zero_ok else v > 0)):
                raise ValueError(f"{name}: must be finite and {'>=' if zero_ok else '>'} 0, "
                                 f"got {v!r}")


class SmoothSlidingModeController(SlidingModeController):
    """The SMC with the changes of the module docstring; ``smooth``: :class:`SmoothGains`."""

    def __init__(self, model: PitchModel, *, depth: DepthLoopGains | None = None,
                 smc: SMCGains | None = None, smooth: SmoothGains | None = None) -> None:
        super().__init__(model, depth=depth, smc=smc)
        if smooth is not None and not isinstance(smooth, SmoothGains):
            raise TypeError(f"smooth: expected a SmoothGains, got {type(smooth).__name__}")
        self.smooth = smooth or SmoothGains()
        self._om: float | np.ndarray = self.depth.omega_theta
        self._theta_f = np.zeros(0)
        self._guard = np.zeros(0)

    def _initial_extra(self, shape: tuple[int, ...]) -> dict[str, np.ndarray]:
        return {"integral": np.zeros(shape)}

    def loop_terms(self, own: OwnMeasurements, inbox: Inbox) -> dict[str, np.ndarray]:
        st, g, sm = self.state, self.depth, self.smooth
        if sm.memoryless_reference:  # the filter restarted from the vehicle's pitch state
            st.theta_d, st.theta_d_rate = own.theta.copy(), own.q.copy()
        z_ref, z_ref_rate = coordinated_depth_reference(inbox)  # (15)-(16)
        z_tilde = own.z - z_ref
        lz: float | np.ndarray = g.lambda_z
        om: float | np.ndarray = g.omega_theta
        if sm.schedule_width > 0:
            w = 1.0 / (1.0 + (z_tilde / sm.schedule_width) ** 2)
            lz = lz + (sm.fast_lambda_z - lz) * w
            om = om + (sm.fast_omega_theta - om) * w
        # (23)-(25) minus the integral term, then (24)
        rate_cmd = (z_ref_rate - lz * g.phi_z * np.clip(z_tilde / g.phi_z, -1.0, 1.0)
                    - st.extra["integral"])
        theta_f, self._guard = pitch_command(rate_cmd, own.u, own.w, g.max_path_angle)
        self._om, self._theta_f = om, theta_f
        theta_d_acc = om * om * (theta_f - st.theta_d) - 2.0 * om * st.theta_d_rate  # (26)
        e, e_rate = own.theta - st.theta_d, own.q - st.theta_d_rate  # own error, not (30)
        s = e_rate + self._slope() * e  # (33)
        y = np.stack([own.u * own.w, own.q, own.q * np.abs(own.q), np.sin(own.theta),
                      np.cos(own.theta)], axis=-1)  # regressor Y of (32)
        return {"z_tilde": z_tilde, "theta_f": theta_f, "theta_d_acc": theta_d_acc, "e": e,
                "e_rate": e_rate, "s": s, "xi": s, "y": y}

    def last_filter_command(self) -> tuple[np.ndarray, np.ndarray]:
        """The input of the filter (26) at the last step: (theta_f [rad], omega_theta
        [rad/s]), each of the batch's shape (omega blended per vehicle by the schedule)."""
        theta_f = self._theta_f.copy()
        return theta_f, np.broadcast_to(np.asarray(self._om, float), theta_f.shape).copy()

    def _advance_filter(self, theta_d_acc: np.ndarray, dt: float) -> None:
        # the exact step of (26) under the held theta_f, each vehicle with its omega_theta
        st = self.state
        st.theta_d, st.theta_d_rate = critically_damped_step(
            st.theta_d, st.theta_d_rate, self._theta_f, self._om, dt)

    def compute(self, own: OwnMeasurements, inbox: Inbox, dt: float, *,
                sigma: np.ndarray | None = None) -> ControlTerms:
        terms = super().compute(own, inbox, dt)
        sm = self.smooth
        if sm.k_i > 0:  # conditional integration, as the PID's
            z = terms.depth_error
            blocked = (np.abs(z) > sm.integral_zone) | ((self._guard != 0)
                                                       & (self._guard == -np.sign(z)))
            new = self.state.extra["integral"] + np.where(blocked, 0.0, sm.k_i * dt * z)
            self.state.extra["integral"] = np.clip(new, -sm.integral_limit, sm.integral_limit)
        return terms
