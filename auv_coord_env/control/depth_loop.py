"""The depth (outer) loop shared by every scripted controller, eqs. (15)-(25).

Both the paper's SMC (:mod:`.smc`) and the cascaded PID (:mod:`.pid`) turn a
coordinated depth error into a pitch command through the same kinematic
inversion; they call these functions so the formulas exist once.
"""

from __future__ import annotations

import math

import numpy as np

from ..comms import Inbox

__all__ = ["coordinated_depth_reference", "pitch_command"]


def coordinated_depth_reference(inbox: Inbox) -> tuple[np.ndarray, np.ndarray]:
    """``sum_j a_ij z_j`` and its rate over the leader (where heard) and the slots, eqs. (15)-(16).

    Returns two arrays of shape (B, N) [m, m/s]; ``z_tilde = z - z_ref``.
    """
    z_ref = inbox.leader_weight * inbox.leader_depth + inbox.neighbour_sum(inbox.depth)
    z_ref_rate = (
        inbox.leader_weight * inbox.leader_depth_rate + inbox.neighbour_sum(inbox.depth_rate)
    )
    return z_ref, z_ref_rate


def pitch_command(
    rate_cmd: np.ndarray, u: np.ndarray, w: np.ndarray, max_path_angle: float
) -> tuple[np.ndarray, np.ndarray]:
    """Kinematic inversion (24) with the guard: the pitch that gives depth rate ``rate_cmd``.

    ``theta_c = alpha - asin(mu)``, ``mu = clip(rate_cmd / V, -sin(max), sin(max))``,
    ``alpha = atan2(w, u)``, ``V = hypot(u, w)``, since ``z_dot = -V sin(theta - alpha)``.

    Returns ``theta_c`` [rad] and the guard's state, each shape ``rate_cmd.shape``:
    +1 where ``mu`` was clipped at ``+sin(max)``, -1 at ``-sin(max)``, 0 otherwise.
    """
    speed = np.hypot(u, w)
    alpha = np.arctan2(w, u)
    mu_max = math.sin(max_path_angle)
    mu_raw = rate_cmd / np.maximum(speed, 1e-6)
    mu = np.clip(mu_raw, -mu_max, mu_max)
    guard = (mu_raw > mu_max).astype(float) - (mu_raw < -mu_max).astype(float)
    return alpha - np.arcsin(mu), guard
