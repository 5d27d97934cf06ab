"""A structured recurrent memory for a learned policy: the reference filter (26), driven by it.

The smooth teacher (:mod:`auv_coord_env.control.smooth`) acts on the state of its pitch
reference filter (26), ``theta_d`` and ``theta_dot_d``, which no observation carries;
its clone without that state has a rough rudder (``docs/training.md``, "Why the clone's
rudder is rough").  This memory gives the learned policy a state of its own with the
same transition: the network outputs, besides the rudder, the filter's input, a pitch
command ``theta_f`` and a bandwidth ``omega``; the memory steps

    theta_d'' = omega^2 (theta_f - theta_d) - 2 omega theta_d'        (26)

exactly over one control period with both held (:func:`~auv_coord_env.control.smc.
critically_damped_step`), and the network reads the memory's state at the next step.
So the policy is a recurrent one whose cell is fixed and linear in its state (a second
order, critically damped low-pass), whose input is learned: the depth law that makes
``theta_f`` and ``omega`` from the observation is learned, as is the pitch loop that
makes the rudder from the observation and the memory.  Nothing of the teacher runs at
deployment.

The layout: the policy's network sees the env's observation followed by
:data:`STATE_DIM` floats, ``(theta_d, theta_dot_d) * FEATURE_SCALE``, and outputs
``1 + COMMAND_DIM`` floats in [-1, 1]: the rudder (the env's action) and the encoded
command (:func:`decode_command`).  The state is 0 at the start of an episode, as the
teacher's filter (:meth:`~auv_coord_env.control.smc.SlidingModeController.reset`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..control.smc import critically_damped_step

__all__ = ["COMMAND_DIM", "FEATURE_SCALE", "KIND", "STATE_DIM", "ReferenceMemory"]

#: The name of this memory in a run's ``config.yaml`` (``policy_memory: {kind: ...}``).
KIND = "reference_filter"

#: Floats of the memory's state (theta_d [rad], theta_dot_d [rad/s]).
STATE_DIM = 2

#: Outputs of the network beyond the rudder (theta_f, omega), encoded in [-1, 1].
COMMAND_DIM = 2

#: The state enters the set encoder as memory floats, which it divides by
#: ``set_encoder.LOWPASS_SCALES`` (5, 0.2); these factors make them theta_d / 0.1 rad and
#: theta_dot_d / 0.05 rad/s, the scales of the own pitch and pitch rate.
FEATURE_SCALE = np.array([5.0 / 0.1, 0.2 / 0.05])


@dataclass(frozen=True)
class ReferenceMemory:
    """The memory's constants (SI units).

    dt [s]: the control period it steps with (the env's ``control_dt`` in training).
    theta_scale [rad]: ``theta_f = theta_scale * a1``; 0.8 rad covers the depth loop's
    commands (|asin mu| <= 30 deg plus the angle of attack).
    omega_min, omega_max [rad/s]: ``a2`` in [-1, 1] maps linearly onto this range (the
    teacher's bandwidths are 0.33-1 rad/s).
    """

    dt: float
    theta_scale: float = 0.8
    omega_min: float = 0.1
    omega_max: float = 2.0

    def __post_init__(self) -> None:
        for name in ("dt", "theta_scale", "omega_min", "omega_max"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v)
                                           and v > 0):
                raise ValueError(f"policy_memory.{name}: must be a finite number > 0, "
                                 f"got {v!r}")
        if not self.omega_min < self.omega_max:
            raise ValueError(f"policy_memory.omega_min, omega_max: need omega_min < omega_max, "
                             f"got {self.omega_min!r} and {self.omega_max!r}")

    # ------------------------------------------------------------ (de)serialise
    def to_dict(self) -> dict[str, Any]:
        return {"kind": KIND, "dt": self.dt, "theta_scale": self.theta_scale,
                "omega_min": self.omega_min, "omega_max": self.omega_max}

    @classmethod
    def from_dict(cls, data: Any) -> ReferenceMemory:
        if not isinstance(data, dict) or data.get("kind") != KIND:
            raise ValueError(f"policy_memory: expected a mapping with kind {KIND!r}, "
                             f"got {data!r}")
        fields = {k: v for k, v in data.items() if k != "kind"}
        unknown = sorted(set(fields) - {"dt", "theta_scale", "omega_min", "omega_max"})
        if unknown:
            raise TypeError(f"policy_memory: unknown key(s) {unknown}; allowed: "
                            f"['kind', 'dt', 'theta_scale', 'omega_min', 'omega_max']")
        return cls(**fields)

    # ------------------------------------------------------------------ maps
    def initial_state(self, shape: tuple[int, ...]) -> np.ndarray:
        """The state at the start of an episode: zeros, shape ``shape + (2,)``."""
        return np.zeros(tuple(shape) + (STATE_DIM,))

    def features(self, state: np.ndarray) -> np.ndarray:
        """The floats the network reads, (..., 2)."""
        return state * FEATURE_SCALE

    def _omega_map(self) -> tuple[float, float]:
        """(centre, half-width) of the bandwidth range: ``omega = centre + half * a2``."""
        return 0.5 * (self.omega_max + self.omega_min), 0.5 * (self.omega_max - self.omega_min)

    def encode_command(self, theta_f: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """(theta_f [rad], omega [rad/s]) -> the network's outputs (..., 2) (the labels)."""
        mid, half = self._omega_map()
        theta_f, omega = np.broadcast_arrays(np.asarray(theta_f, float), np.asarray(omega, float))
        return np.stack([theta_f / self.theta_scale, (omega - mid) / half], axis=-1)

    def decode_command(self, outputs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The network's outputs (..., 2), each clipped to [-1, 1] -> (theta_f, omega)."""
        a = np.clip(outputs, -1.0, 1.0)
        mid, half = self._omega_map()
        return self.theta_scale * a[..., 0], mid + half * a[..., 1]

    def step(self, state: np.ndarray, theta_f: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """The state one control period later under the held command, eq. (26)."""
        th, rate = critically_damped_step(state[..., 0], state[..., 1], theta_f, omega, self.dt)
        return np.stack([th, rate], axis=-1)
