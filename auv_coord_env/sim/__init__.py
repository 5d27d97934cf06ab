"""Closed-loop simulation and experiments (pure numpy)."""

from .closed_loop import Trajectory, depth_rate, simulate
from .schedule import DepthSchedule

__all__ = ["DepthSchedule", "Trajectory", "depth_rate", "simulate"]
