"""A permutation-invariant features extractor for SB3: the neighbour slots read as a set.

:class:`SlotSetExtractor` splits one agent's observation (the layout of
:class:`~auv_coord_env.envs.task.ObservationLayout`: own + leader block, K neighbour
slots of S floats, optionally the memory floats) into

* the agent's own features (indices 0-8 and the memory), encoded by an MLP;
* the K slots, each encoded by one shared per-slot MLP, then pooled over the valid
  slots only (``SLOT_VALID`` is the mask): the ``a_ij``-weighted sum (the form of the
  paper's neighbour average ``sum_j a_ij z_j``, eq. (15)) and the element-wise max;

and concatenates the own code with the two pooled codes.  The pooled codes do not
depend on the order of the slots, and a padding slot contributes nothing, so any graph
with in-degree <= K gives the same input size and the same meaning: a policy trained
on one graph runs unchanged on another with a different N (``tests/test_rl_set.py``).

With ``relative=True`` (default) depths enter as differences, which is what a depth
controller needs and what keeps the code of a fleet at 5 m and one at 35 m alike: a
slot's depth as ``z_j - z_i``; the desired depth as ``z_i - z_d`` where the leader is
heard (0 otherwise); the own depth itself (absolute, divided by ``depth_scale``) is kept
for the surface and depth limits.  Every other float is divided by a fixed scale
(:data:`OWN_SCALES`, :data:`SLOT_SCALES`, :data:`MEMORY_SCALE`, :data:`LOWPASS_SCALES`)
so that the inputs are O(1) without VecNormalize statistics (which would not transfer
between graphs).

Use: ``PPO("MlpPolicy", env, policy_kwargs={"features_extractor_class":
SlotSetExtractor, "features_extractor_kwargs": {"n_slots": K, "message_dim": M,
"memory": 1}})``.  Imports torch and stable-baselines3 (the ``rl`` extra).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from ..envs.task import (
    OBS_DEPTH,
    OBS_DESIRED_DEPTH,
    OBS_LEADER_WEIGHT,
    OBS_SLOTS_START,
    SLOT_DEPTH,
    SLOT_VALID,
    SLOT_WEIGHT,
    ObservationLayout,
)

__all__ = ["OWN_SCALES", "SLOT_SCALES", "SlotSetExtractor"]

#: Divisors of the own block (indices 0-8): z [m], theta [rad], q [rad/s], w, u [m/s],
#: leader flag, a_i0, z_d (or z_i - z_d) [m], dz_d/dt [m/s].
OWN_SCALES = (20.0, 0.1, 0.05, 0.2, 2.0, 1.0, 1.0, 5.0, 0.2)
#: Divisors of a slot's fixed part: valid, a_ij, age [s], z_j (or z_j - z_i) [m],
#: dz_j/dt [m/s], theta_j [rad], q_j [rad/s]; messages are in [-1, 1] already.
SLOT_SCALES = (1.0, 1.0, 1.0, 5.0, 0.2, 0.1, 0.05)
#: Divisor of the ``integral`` memory [m s].
MEMORY_SCALE = 10.0
#: Divisors of each low-pass of the ``integral_lowpass`` memory: output [m], rate [m/s]
#: (the coordinated error's own scales, as z_d's above).
LOWPASS_SCALES = (5.0, 0.2)


def _mlp(n_in: int, sizes: tuple[int, ...], act: type[nn.Module]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for n in sizes:
        layers += [nn.Linear(n_in, n), act()]
        n_in = n
    return nn.Sequential(*layers)


class SlotSetExtractor(BaseFeaturesExtractor):
    """Own MLP + shared per-slot MLP, masked weighted-sum and max pooling (SB3 extractor).

    Parameters
    ----------
    observation_space
        The per-agent Box of length ``9 + K * (7 + M) + memory``.
    n_slots, message_dim, memory
        K, M and the number of memory floats of the env's layout (``n_slots`` fixed by the config
        key of that name, so that every graph the policy meets has the same K).
    extra_memory
        Floats appended after the env's observation by the policy itself (e.g. the
        state of ``rl/reference_memory.py``), read with the own block and divided by
        :data:`LOWPASS_SCALES` in turn.
    own_sizes, slot_sizes
        Hidden sizes of the own and per-slot MLPs (the last is the code size).
    relative
        Depths as differences (module docstring).
    activation
        ``"tanh"`` or ``"relu"``.

    ``features_dim = own_sizes[-1] + 2 * slot_sizes[-1]``.
    """

    def __init__(self, observation_space: gym.spaces.Box, n_slots: int, message_dim: int,
                 memory: int = 0, own_sizes: tuple[int, ...] = (64, 64),
                 slot_sizes: tuple[int, ...] = (32, 32), relative: bool = True,
                 activation: str = "tanh", extra_memory: int = 0) -> None:
        layout = ObservationLayout(int(n_slots), int(message_dim), int(memory))
        extra = int(extra_memory)
        if extra < 0:
            raise ValueError(f"extra_memory: must be >= 0, got {extra_memory!r}")
        if observation_space.shape != (layout.obs_dim + extra,):
            raise ValueError(
                f"observation_space: expected shape ({layout.obs_dim + extra},) for "
                f"n_slots={n_slots}, message_dim={message_dim}, memory={memory}, "
                f"extra_memory={extra}; got {observation_space.shape}"
            )
        if layout.n_slots < 1:
            raise ValueError("n_slots: the set encoder needs at least one slot")
        acts = {"tanh": nn.Tanh, "relu": nn.ReLU}
        if activation not in acts:
            raise ValueError(f"activation: must be one of {sorted(acts)}, got {activation!r}")
        own_sizes, slot_sizes = tuple(own_sizes), tuple(slot_sizes)
        if not own_sizes or not slot_sizes:
            raise ValueError("own_sizes, slot_sizes: need at least one hidden layer each")
        super().__init__(observation_space, own_sizes[-1] + 2 * slot_sizes[-1])
        self.layout = layout
        self.relative = bool(relative)
        self.extra_memory = extra
        n_own = OBS_SLOTS_START + layout.memory + extra
        n_slot = layout.slot_dim - 1  # the valid flag is the mask, not an input
        self.own_net = _mlp(n_own, own_sizes, acts[activation])
        self.slot_net = _mlp(n_slot, slot_sizes, acts[activation])
        own_scale = (list(OWN_SCALES) + ([MEMORY_SCALE] + list(LOWPASS_SCALES)
                                         * layout.n_lowpass)[:layout.memory]
                     + (list(LOWPASS_SCALES) * extra)[:extra])
        slot_scale = list(SLOT_SCALES[1:]) + [1.0] * layout.message_dim
        self.register_buffer("own_scale", torch.tensor(own_scale, dtype=torch.float32))
        self.register_buffer("slot_scale", torch.tensor(slot_scale, dtype=torch.float32))

    def split(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor,
                                                torch.Tensor]:
        """(own (..., 9 + memory + extra_memory), slots (..., K, S - 1), valid (..., K) bool,
        weight (..., K)) scaled, with relative depths where ``relative``."""
        lay = self.layout
        own = torch.cat([obs[..., :OBS_SLOTS_START], obs[..., lay.obs_dim - lay.memory:]],
                        dim=-1)
        slots = obs[..., lay.slots].reshape(*obs.shape[:-1], lay.n_slots, lay.slot_dim)
        valid = slots[..., SLOT_VALID] > 0.5
        weight = slots[..., SLOT_WEIGHT] * valid
        feats = slots[..., SLOT_VALID + 1:]
        if self.relative:
            z = obs[..., OBS_DEPTH:OBS_DEPTH + 1]
            heard = (obs[..., OBS_LEADER_WEIGHT:OBS_LEADER_WEIGHT + 1] > 0.0).float()
            own = own.clone()
            own[..., OBS_DESIRED_DEPTH:OBS_DESIRED_DEPTH + 1] = \
                heard * (z - obs[..., OBS_DESIRED_DEPTH:OBS_DESIRED_DEPTH + 1])
            feats = feats.clone()
            d = SLOT_DEPTH - 1
            feats[..., d] = (feats[..., d] - z) * valid
        own_scale: torch.Tensor = self.own_scale  # type: ignore[assignment]  # buffers
        slot_scale: torch.Tensor = self.slot_scale  # type: ignore[assignment]
        return own / own_scale, feats / slot_scale, valid, weight

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        own, slots, valid, weight = self.split(observations)
        h_own = self.own_net(own)
        h = self.slot_net(slots)  # (..., K, C), one shared MLP
        mask = valid.unsqueeze(-1)
        # a_ij-weighted sum (the weights of the valid slots sum to 1 - a_i0)
        pooled_sum = (h * weight.unsqueeze(-1)).sum(dim=-2)
        neg = torch.finfo(h.dtype).min
        pooled_max = torch.where(mask, h, torch.full_like(h, neg)).amax(dim=-2)
        any_valid = mask.any(dim=-2)
        pooled_max = torch.where(any_valid, pooled_max, torch.zeros_like(pooled_max))
        return torch.cat([h_own, pooled_sum, pooled_max], dim=-1)

    @classmethod
    def kwargs_for(cls, layout: ObservationLayout, **extra: Any) -> dict[str, Any]:
        """``policy_kwargs`` for SB3 with this extractor for ``layout``."""
        return {"features_extractor_class": cls,
                "features_extractor_kwargs": {"n_slots": layout.n_slots,
                                              "message_dim": layout.message_dim,
                                              "memory": layout.memory, **extra}}
