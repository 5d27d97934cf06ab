"""The smooth, message-free SMC as a scripted policy: the fleet policy's DAgger teacher.

:class:`SmoothSMCPolicy` flies :class:`auv_coord_env.control.smooth.SmoothSlidingModeController`
from the same observation as the other scripted policies; it reads no messages, so it
acts on the fleet policy's observation (``message_dim: 0``).  :func:`make_teacher` builds
it with :data:`TEACHER`, the gains ``docs/training.md`` chose ("A teacher for it"): the
only set of ``benchmarks/smooth_teacher.py``'s grids that met every goal of issue 11 on
all six goal scenarios with a TV margin on ``paper`` above 5 %.  Not one of
:data:`~baselines.POLICY_NAMES` (the benchmark's scripted rows stay the paper's and the
PID).
"""

from __future__ import annotations

from typing import Any, ClassVar

from auv_coord_env.control.smc import DepthLoopGains, SMCGains
from auv_coord_env.control.smooth import SmoothGains, SmoothSlidingModeController

from .scripted import SMCPolicy

__all__ = ["TEACHER", "SmoothSMCPolicy", "make_teacher"]

#: (depth, pitch-loop, smooth) gains of the teacher: lambda_z 0.055 and omega_theta 0.33
#: for large errors, (0.1, 1) for small ones (e_s 1.2 m), boundary layer 2 rad/s, the
#: depth integral k_i 0.002 within 1 m
TEACHER: tuple[DepthLoopGains, SMCGains, SmoothGains] = (
    DepthLoopGains(lambda_z=0.055, omega_theta=0.33),
    SMCGains(boundary_layer=2.0),
    SmoothGains(k_i=0.002, integral_zone=1.0, fast_lambda_z=0.1, fast_omega_theta=1.0,
                schedule_width=1.2),
)


class SmoothSMCPolicy(SMCPolicy):
    """:class:`SmoothSlidingModeController` as a policy (``smooth``: its :class:`SmoothGains`)."""

    reads_messages: ClassVar[bool] = False
    smooth: SmoothGains = SmoothGains()

    def _new_controller(self) -> SmoothSlidingModeController:
        return SmoothSlidingModeController(self.model, depth=self.depth, smc=self.smc,
                                           smooth=self.smooth)


def make_teacher(env: Any, gains: tuple[DepthLoopGains, SMCGains, SmoothGains] = TEACHER,
                 **kw: Any) -> SmoothSMCPolicy:
    """The teacher for ``env`` (an env or a :class:`~auv_coord_env.envs.core.FleetCore`;
    ``kw``: ``from_env``'s, e.g. ``model=``)."""
    depth, smc, smooth = gains
    if not isinstance(smooth, SmoothGains):
        raise TypeError(f"gains: the third item must be a SmoothGains, got {type(smooth).__name__}")
    policy = SmoothSMCPolicy.from_env(env, depth=depth, smc=smc, **kw)
    assert isinstance(policy, SmoothSMCPolicy)  # from_env builds its own class
    policy.smooth = smooth
    return policy
