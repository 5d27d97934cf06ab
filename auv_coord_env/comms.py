"""What each vehicle receives: the in-neighbour "inbox" built from a graph.

A vehicle i hears the virtual leader v0 (where a*_i0 > 0) and its follower
in-neighbours j (where a*_ij > 0).  Each follower j broadcasts one packet per
control step (docs/paper_mapping.md, "what a vehicle sends"):

============  =======  ================================================
field         unit     meaning
============  =======  ================================================
depth         m        z_j, from its pressure sensor (Assumption 1)
depth_rate    m/s      dz_j/dt = -u sin(theta) + w cos(theta), eq. (8)
pitch         rad      theta_j (inclinometer)
pitch_rate    rad/s    q_j (rate gyro)
message       --       ``message_dim`` floats in [-1, 1] chosen by the
                       vehicle's policy at the previous step (the scripted
                       controllers send their pitch reference, see
                       :mod:`auv_coord_env.control.smc`)
============  =======  ================================================

The virtual leader sends the desired depth z_d and its rate.  Slots are fixed
per receiver (its sorted in-neighbour list, padded to the largest in-degree),
so a vehicle always finds a given neighbour in the same slot.

Everything is batched: leading shape ``(B, N)`` for per-vehicle arrays and
``(B, N, K)`` for slots.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .graph import CommGraph

__all__ = ["Inbox", "SlotTable"]


@dataclass
class Inbox:
    """Everything vehicle i received this step (batched).

    Attributes have shape ``(B, N)`` (leader part) or ``(B, N, K)`` (slots);
    ``message`` has shape ``(B, N, K, M)``.  ``weight`` holds the normalised
    adjacency a_ij of the slot's sender and 0 for an empty or invalid slot;
    ``leader_weight`` holds a_i0.  ``age`` is how old the slot's data are [s]
    (0 without communication faults).
    """

    leader_weight: np.ndarray
    leader_depth: np.ndarray
    leader_depth_rate: np.ndarray
    weight: np.ndarray
    valid: np.ndarray
    age: np.ndarray
    depth: np.ndarray
    depth_rate: np.ndarray
    pitch: np.ndarray
    pitch_rate: np.ndarray
    message: np.ndarray

    def neighbour_sum(self, values: np.ndarray) -> np.ndarray:
        """sum_k weight[..., k] * values[..., k] over slots: shape (B, N)."""
        return np.einsum("...k,...k->...", self.weight, values)


@dataclass(frozen=True)
class SlotTable:
    """Fixed slot layout of a graph: which sender fills slot k of receiver i.

    ``source[i, k]`` is the 0-based index of the follower vehicle in slot k of
    vehicle i (``-1`` for padding), ``weight[i, k]`` its normalised weight a_ij,
    ``leader_weight[i]`` is a_i0.  Shapes (N, K), (N, K), (N,).
    """

    source: np.ndarray
    weight: np.ndarray
    leader_weight: np.ndarray

    @property
    def n_slots(self) -> int:
        return self.source.shape[1]

    @classmethod
    def from_graph(cls, graph: CommGraph, n_slots: int | None = None) -> SlotTable:
        a = graph.normalized_adjacency
        n = graph.n_vehicles
        lists = [[j - 1 for j in graph.in_neighbours(i) if j != 0] for i in range(1, n + 1)]
        need = max((len(s) for s in lists), default=0)
        k = need if n_slots is None else int(n_slots)
        if k < need:
            raise ValueError(f"n_slots: graph needs at least {need} slots, got {n_slots}")
        source = -np.ones((n, max(k, 0)), dtype=np.int64)
        weight = np.zeros((n, max(k, 0)))
        for i, srcs in enumerate(lists):
            for slot, j in enumerate(srcs):
                source[i, slot] = j
                weight[i, slot] = a[i + 1, j + 1]
        return cls(source=source, weight=weight, leader_weight=a[1:, 0].copy())

    def deliver(
        self,
        depth: np.ndarray,
        depth_rate: np.ndarray,
        pitch: np.ndarray,
        pitch_rate: np.ndarray,
        message: np.ndarray,
        desired_depth: ArrayLike,
        desired_depth_rate: ArrayLike,
    ) -> Inbox:
        """Ideal delivery (no delay or loss): every packet arrives this step.

        Parameters have shape (B, N) (``message``: (B, N, M)); the desired depth
        and rate shape (B,) or broadcastable.
        """
        src = np.where(self.source < 0, 0, self.source)
        valid = np.broadcast_to(self.source >= 0, depth.shape[:-1] + self.source.shape)
        b = depth.shape[:-1]
        zd = np.broadcast_to(np.asarray(desired_depth, dtype=float)[..., None], depth.shape)
        zd_rate = np.broadcast_to(
            np.asarray(desired_depth_rate, dtype=float)[..., None], depth.shape
        )
        lw = np.broadcast_to(self.leader_weight, depth.shape)
        connected = lw > 0
        return Inbox(
            leader_weight=lw.copy(),
            leader_depth=np.where(connected, zd, 0.0),
            leader_depth_rate=np.where(connected, zd_rate, 0.0),
            weight=np.broadcast_to(self.weight, b + self.weight.shape).copy(),
            valid=valid.copy(),
            age=np.zeros(b + self.source.shape),
            # padding slots hold exactly +0.0 (a product with a 0 mask would keep the
            # sign bit of vehicle 0's value: nothing of a vehicle not heard may leak)
            depth=np.where(valid, depth[..., src], 0.0),
            depth_rate=np.where(valid, depth_rate[..., src], 0.0),
            pitch=np.where(valid, pitch[..., src], 0.0),
            pitch_rate=np.where(valid, pitch_rate[..., src], 0.0),
            message=np.where(valid[..., None], message[..., src, :], 0.0),
        )
