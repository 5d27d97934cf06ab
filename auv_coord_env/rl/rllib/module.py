"""The PPO RLModule of the RLlib engine: a Gaussian policy and a (centralised) critic.

:class:`FleetPPOTorchModule` (RLlib new API stack, ``TorchRLModule`` +
``ValueFunctionAPI``):

* the policy ``pi``: MLP of the agent's own observation, divided by fixed scales
  (:func:`observation_scales`), -> the mean of a diagonal Gaussian over the normalised
  action; a state-independent, learned log standard deviation (as SB3's ``MlpPolicy``);
* the critic ``vf``: MLP -> V.  Decentralised (``global_state`` off): of the agent's own
  observation.  Centralised (MAPPO, Yu et al. 2022, "agent-specific global state"): of
  the world's ``core.global_state()`` concatenated with the agent's own observation,
  from the ``Dict(obs, state)`` observations of the env's ``global_state`` option.

Why this shape of centralised critic: on the new API stack the value function is the
module's ``compute_values(batch)``, called by the learner (GAE and the value loss) on
the same train batch as the policy, so the critic sees exactly what the batch carries.
Putting the global state into each agent's observation (a Dict) is the one way that
needs no custom connector, learner or episode bookkeeping; the policy reads only
``obs``, so the trained actor acts on local observations (decentralised execution) and
loads for evaluation without the state.  The cost: the state is stored once per agent
in the episodes (N copies of N (7 + M) + 3 floats per step).

Normalisation: fixed, physical scales per observation index (and per state entry),
stored in ``model_config`` and so in every checkpoint; no running statistics, so a
checkpoint evaluates exactly as it trained, with no connector state to restore.
Clipped to [-10, 10] after scaling.

``model_config`` keys: ``pi_hiddens``, ``vf_hiddens`` (lists of ints), ``activation``
(a name of :data:`~auv_coord_env.rl.config.ACTIVATIONS`), ``log_std_init``,
``obs_scale`` (obs_dim floats), ``state_scale`` (state_dim floats, centralised only).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.apis.value_function_api import ValueFunctionAPI
from ray.rllib.core.rl_module.torch import TorchRLModule
from torch import nn

from ._api import ACTIVATIONS, STATE_NAMES

__all__ = ["CLIP", "FleetPPOTorchModule", "observation_scales", "state_scales"]

#: |normalised input| is clipped to this (as VecNormalize's clip_obs of the SB3 runs).
CLIP = 10.0


def observation_scales(layout: Any) -> list[float]:
    """A scale per observation index: the size of a typical value, so that obs / scale
    is O(1).  Depths by half the depth limit band (z_d of the paper is 20 m), angles by
    0.3 rad (~17 deg), rates and velocities by their cruise-flight magnitudes; flags,
    weights and messages are already in [0, 1] or [-1, 1]."""
    depth = 20.0  # [m] the paper's z_d; the initial depths of training span 2-38 m
    scale = np.ones(layout.obs_dim)
    own = {layout.DEPTH: depth, layout.PITCH: 0.3, layout.PITCH_RATE: 0.1,
           layout.HEAVE: 0.3, layout.SURGE: 2.0, layout.DESIRED_DEPTH: depth,
           layout.DESIRED_DEPTH_RATE: 1.0}
    for i, s in own.items():
        scale[i] = s
    for k in range(layout.n_slots):
        for off, s in ((layout.SLOT_AGE, 1.0), (layout.SLOT_DEPTH, depth),
                       (layout.SLOT_DEPTH_RATE, 1.0), (layout.SLOT_PITCH, 0.3),
                       (layout.SLOT_PITCH_RATE, 0.1)):
            scale[layout.index(k, off)] = s
    return scale.tolist()


def state_scales(n_vehicles: int, message_dim: int, duration: float) -> list[float]:
    """A scale per entry of ``core.global_state()``: x (N x 6: u, w, q, x, z, theta),
    rudder (N), message (N x M), z_d, dz_d/dt, t (the order of ``FleetCore.global_state``;
    the plant's state order is ``dynamics.plant.STATE_NAMES``)."""
    per_state = {"u": 2.0, "w": 0.3, "q": 0.1, "x": 100.0, "z": 20.0, "theta": 0.3}
    missing = sorted(set(STATE_NAMES) - set(per_state))
    if missing:
        raise AssertionError(f"state_scales: no scale for plant states {missing}")
    x = [per_state[n] for n in STATE_NAMES] * n_vehicles
    return [*x, *([0.26] * n_vehicles), *([1.0] * (n_vehicles * message_dim)),
            20.0, 1.0, max(float(duration), 1.0)]


def _mlp(sizes: Sequence[int], activation: Any) -> Any:
    layers: list[Any] = []
    for i, (a, b) in enumerate(itertools.pairwise(sizes)):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2:
            layers.append(activation())
    return nn.Sequential(*layers)


class FleetPPOTorchModule(TorchRLModule, ValueFunctionAPI):
    """Gaussian policy of the own observation, critic of it or of [state, obs] (module doc)."""

    def setup(self) -> None:
        mc: dict[str, Any] = dict(self.model_config or {})  # type: ignore[arg-type]
        space: Any = self.observation_space
        self.central = isinstance(space, gym.spaces.Dict)
        obs_space = space["obs"] if self.central else space
        obs_dim = int(obs_space.shape[0])
        act_space: Any = self.action_space
        act_dim = int(act_space.shape[0])
        act = getattr(nn, ACTIVATIONS[mc.get("activation", "tanh")])
        obs_scale = mc.get("obs_scale") or [1.0] * obs_dim
        if len(obs_scale) != obs_dim:
            raise ValueError(f"model_config.obs_scale: expected {obs_dim} floats, "
                             f"got {len(obs_scale)}")
        self.register_buffer("obs_scale", torch.tensor(obs_scale, dtype=torch.float32))
        vf_in = obs_dim
        if self.central:
            state_dim = int(space["state"].shape[0])
            s_scale = mc.get("state_scale") or [1.0] * state_dim
            if len(s_scale) != state_dim:
                raise ValueError(f"model_config.state_scale: expected {state_dim} "
                                 f"floats, got {len(s_scale)}")
            self.register_buffer("state_scale", torch.tensor(s_scale, dtype=torch.float32))
            vf_in += state_dim
        self.pi = _mlp([obs_dim, *mc.get("pi_hiddens", [64, 64]), act_dim], act)
        self.log_std = nn.Parameter(torch.full((act_dim,), float(mc.get("log_std_init", 0.0))))
        self.vf = _mlp([vf_in, *mc.get("vf_hiddens", [64, 64]), 1], act)

    def _own(self, obs: Any) -> Any:
        o = obs["obs"] if self.central else obs
        return torch.clamp(o / self.obs_scale, -CLIP, CLIP)

    def _forward(self, batch: dict, **kwargs: Any) -> dict:
        mean = self.pi(self._own(batch[Columns.OBS]))
        log_std = self.log_std.expand_as(mean)
        return {Columns.ACTION_DIST_INPUTS: torch.cat([mean, log_std], dim=-1)}

    def compute_values(self, batch: dict, embeddings: Any = None) -> Any:
        obs = batch[Columns.OBS]
        x = self._own(obs)
        if self.central:
            s = torch.clamp(obs["state"] / self.state_scale, -CLIP, CLIP)
            x = torch.cat([s, x], dim=-1)
        return self.vf(x).squeeze(-1)

    def mean_action(self, obs: Any) -> Any:
        """The deterministic action (the Gaussian's mean) of own observations (..., obs_dim)."""
        return self.pi(torch.clamp(obs / self.obs_scale, -CLIP, CLIP))
