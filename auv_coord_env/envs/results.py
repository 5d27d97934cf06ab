"""What a reset or a step of :class:`~.core.FleetCore` returns: one packed result type.

Both backends return the same :class:`StepResult`: a few fresh arrays (the shells hand
them to the user, who may keep them), with every named quantity a view into them.
A reset returns the same type with a neutral outcome (rewards 0, not done).
Nothing here imports gymnasium or pettingzoo.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .task import (
    REWARD_TERMS,
    ROW_INDIVIDUAL,
    ROW_PITCH_ERROR,
    ROW_REWARD,
    ROW_TERM_DEPTH,
    ROW_Z_TILDE,
    ROWS_OUTCOME_END,
)

__all__ = ["NonFiniteActions", "StepResult"]


@dataclass(slots=True)
class StepResult:
    """Observations and outcome of B worlds after a reset or a step.

    Attributes
    ----------
    obs : ndarray, shape (B, N, obs_dim)
        Every agent's observation (:class:`~.task.ObservationLayout`).
    table : ndarray, shape (len(RESULT_ROWS), B, N)
        Rows :data:`~.task.RESULT_ROWS`: the reward after team mixing, the individual
        reward, the signed weighted reward terms and the coordinated errors of the true
        states (z_tilde [m], pitch error [rad]).
    clock : ndarray, shape (2, B)
        Time t [s] and desired depth z_d [m] of each world.
    reason : ndarray, shape (B,), int8
        :class:`~.task.Termination` code (0: not terminated).
    done : ndarray, shape (2, B), bool
        Terminated, truncated.
    disconnected, isolated : ndarray, shape (B, N), bool, or None
        The network's status (no path from v0 over working links; no usable input, so
        the isolation policy acts); None without communication faults.

    The named quantities below are views into these arrays.
    """

    obs: np.ndarray
    table: np.ndarray
    clock: np.ndarray
    reason: np.ndarray
    done: np.ndarray
    disconnected: np.ndarray | None = None
    isolated: np.ndarray | None = None

    @property
    def reward(self) -> np.ndarray:
        """(B, N): the reward after team mixing."""
        return self.table[ROW_REWARD]

    @property
    def individual(self) -> np.ndarray:
        """(B, N): the reward before team mixing (the sum of :attr:`terms`)."""
        return self.table[ROW_INDIVIDUAL]

    @property
    def terms(self) -> dict[str, np.ndarray]:
        """Each name of :data:`~.task.REWARD_TERMS` -> its signed, weighted value (B, N)."""
        return {name: self.table[ROW_TERM_DEPTH + k] for k, name in enumerate(REWARD_TERMS)}

    @property
    def z_tilde(self) -> np.ndarray:
        """(B, N) [m]: the coordinated depth error of the true states, eq. (15)."""
        return self.table[ROW_Z_TILDE]

    @property
    def pitch_error(self) -> np.ndarray:
        """(B, N) [rad]: the coordinated pitch error of the true states, e = L theta."""
        return self.table[ROW_PITCH_ERROR]

    @property
    def t(self) -> np.ndarray:
        """(B,) [s]."""
        return self.clock[0]

    @property
    def desired_depth(self) -> np.ndarray:
        """(B,) [m]."""
        return self.clock[1]

    @property
    def terminated(self) -> np.ndarray:
        """(B,) bool."""
        return self.done[0]

    @property
    def truncated(self) -> np.ndarray:
        """(B,) bool."""
        return self.done[1]

    @classmethod
    def neutral(cls, obs: np.ndarray, errors: np.ndarray, clock: np.ndarray,
                disconnected: np.ndarray | None = None,
                isolated: np.ndarray | None = None) -> StepResult:
        """The result of a reset: ``obs``, the coordinated ``errors`` (2, B, N) and the
        ``clock``, with rewards 0 and no world done."""
        b, n = errors.shape[1:]
        table = np.zeros((ROW_PITCH_ERROR + 1, b, n))
        table[ROW_Z_TILDE:] = errors
        return cls(obs, table, clock, np.zeros(b, dtype=np.int8), np.zeros((2, b), dtype=bool),
                   disconnected, isolated)

    def replace_worlds(self, mask: np.ndarray, other: StepResult) -> None:
        """In place: worlds in ``mask`` (B,) take ``other``'s observation, errors, clock and
        network status and a neutral outcome (reward 0, not done), as after an autoreset."""
        m = np.asarray(mask, dtype=bool)
        self.obs[m] = other.obs[m]
        self.table[:ROWS_OUTCOME_END, m] = 0.0
        self.table[ROW_Z_TILDE:, m] = other.table[ROW_Z_TILDE:, m]
        self.clock[:, m] = other.clock[:, m]
        self.reason[m] = 0
        self.done[:, m] = False
        for name in ("disconnected", "isolated"):
            mine, theirs = getattr(self, name), getattr(other, name)
            if mine is not None and theirs is not None:
                mine[m] = theirs[m]


class NonFiniteActions(ValueError):
    """``FleetCore.step(..., check_finite=True)``: an action is NaN or infinite; nothing
    was changed.  ``finite`` (B, N) bool: which vehicles' actions are finite."""

    def __init__(self, actions: np.ndarray) -> None:
        self.finite = np.isfinite(actions).all(axis=-1)
        bad = np.argwhere(~self.finite)
        super().__init__(f"actions: must be finite; non-finite for (world, vehicle) "
                         f"{[tuple(int(i) for i in ij) for ij in bad[:5]]}")
