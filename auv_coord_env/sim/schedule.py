"""Desired-depth schedules: the virtual leader's depth z_d(t) and rate."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["DepthSchedule"]


@dataclass(frozen=True)
class DepthSchedule:
    """Piecewise-linear desired depth through ``(times[k], depths[k])``.

    Constant before the first and after the last point.  A single point is a
    constant depth.  Depths in metres (NED, positive down), times in seconds.
    """

    times: tuple[float, ...]
    depths: tuple[float, ...]

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=float)
        z = np.asarray(self.depths, dtype=float)
        if t.ndim != 1 or t.shape != z.shape or t.size == 0:
            raise ValueError(
                "desired_depth: times and depths must be equal-length non-empty sequences"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(z))):
            raise ValueError("desired_depth: times and depths must be finite")
        if np.any(np.diff(t) <= 0):
            raise ValueError("desired_depth: times must be strictly increasing")
        object.__setattr__(self, "times", tuple(float(v) for v in t))
        object.__setattr__(self, "depths", tuple(float(v) for v in z))

    @classmethod
    def constant(cls, depth: float) -> DepthSchedule:
        return cls((0.0,), (float(depth),))

    @classmethod
    def parse(cls, spec: object) -> DepthSchedule:
        """A number (constant), a DepthSchedule, or a list of ``[time, depth]`` pairs."""
        if isinstance(spec, DepthSchedule):
            return spec
        if isinstance(spec, (int, float)) and not isinstance(spec, bool):
            if not math.isfinite(spec):
                raise ValueError(f"desired_depth: must be finite, got {spec!r}")
            return cls.constant(spec)
        try:
            pts = np.asarray(spec, dtype=float)
        except (TypeError, ValueError):
            pts = None
        if pts is None or pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(
                "desired_depth: expected a number or a list of [time_s, depth_m] pairs, "
                f"got {spec!r}"
            )
        return cls(tuple(pts[:, 0]), tuple(pts[:, 1]))

    def __call__(self, t: float) -> tuple[float, float]:
        """(z_d, dz_d/dt) at time t [s]."""
        times, depths = self.times, self.depths
        if len(times) == 1 or t <= times[0]:
            return depths[0], 0.0
        if t >= times[-1]:
            return depths[-1], 0.0
        k = int(np.searchsorted(times, t, side="right")) - 1
        slope = (depths[k + 1] - depths[k]) / (times[k + 1] - times[k])
        return depths[k] + slope * (t - times[k]), slope

    @property
    def depth_range(self) -> tuple[float, float]:
        return min(self.depths), max(self.depths)
