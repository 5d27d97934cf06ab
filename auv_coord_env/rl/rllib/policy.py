"""An RLlib checkpoint as a deterministic controller (the ``LearnedPolicy`` protocol).

:meth:`RLlibPolicy.load` reads a run directory of :func:`~.training.train_rllib`
(``checkpoint/`` + ``config.yaml``) or one RLlib checkpoint directory (``checkpoint/``,
``checkpoints/steps_<N>/``: its ``config.yaml`` is found in the run directory above).
Only the modules' weights are read (``RLModule.from_checkpoint`` of
``learner_group/learner/rl_module/<module id>``): no Ray cluster is started or needed.

The protocol of :class:`auv_coord_env.rl.policy.LearnedPolicy`:

* ``policy(obs)``: own observations of shape (..., obs_dim), e.g. (B, N, obs_dim) ->
  actions (..., act_dim), float64, in [-1, 1]: the Gaussian's mean (deterministic);
* ``policy.act({agent: obs})`` -> ``{agent: action}`` (PettingZoo parallel API);
* ``reset()`` (memoryless: nothing to clear), ``obs_dim``, ``act_dim``, ``config``
  (the run's :class:`~.config.RLlibTrainConfig`, or None), ``path``.

With one module per agent class (``policies: by_class``) each agent's observation goes
to the module of its class, read from the observation itself: ``leader_aware`` where
the agent hears v0 (``LEADER_CONNECTED``), else ``follower``; on a static graph that is
the class it trained with.  A critic that saw the global state is not needed here.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ._api import ObservationLayout, yaml_load
from .config import RLlibTrainConfig

__all__ = ["RLlibPolicy", "find_checkpoint"]

_MODULES = Path("learner_group") / "learner" / "rl_module"


def find_checkpoint(path: str | Path) -> tuple[Path, Path | None]:
    """(RLlib checkpoint directory, config.yaml or None) of a run or checkpoint directory."""
    from .training import CHECKPOINT_DIR, CONFIG_FILE

    p = Path(path)
    if not p.is_dir():
        raise FileNotFoundError(f"no such RLlib run or checkpoint directory: {str(p)!r}")
    if (p / _MODULES).is_dir():
        ckpt = p
        config = next((c for c in (p / CONFIG_FILE, p.parent / CONFIG_FILE,
                                   p.parent.parent / CONFIG_FILE) if c.is_file()), None)
    elif (p / CHECKPOINT_DIR / _MODULES).is_dir():
        ckpt = p / CHECKPOINT_DIR
        config = p / CONFIG_FILE if (p / CONFIG_FILE).is_file() else None
    else:
        raise FileNotFoundError(
            f"{str(p)!r}: not an RLlib run directory (with {CHECKPOINT_DIR}/) or checkpoint "
            f"(with {_MODULES.as_posix()}/)")
    return ckpt, config


class RLlibPolicy:
    """Trained :class:`~.module.FleetPPOTorchModule` (s), acting deterministically.

    Build it with :meth:`load`.  ``modules``: module id -> module (``"shared"``, or
    ``"leader_aware"`` / ``"follower"``).
    """

    def __init__(self, modules: Mapping[str, Any], *, config: RLlibTrainConfig | None = None,
                 path: Path | None = None) -> None:
        import gymnasium as gym

        if not modules:
            raise ValueError("modules: expected at least one module")
        self.modules = dict(modules)
        self.config = config
        self.path = path
        dims = set()
        for mid, m in self.modules.items():
            space, act = m.observation_space, m.action_space
            obs_space: Any = space["obs"] if isinstance(space, gym.spaces.Dict) else space
            if obs_space is None or act is None or act.shape is None:
                raise ValueError(f"modules: module {mid!r} has no observation/action space")
            dims.add((int(obs_space.shape[0]), int(act.shape[0])))
            m.eval()
        if len(dims) != 1:
            raise ValueError(f"modules: observation/action sizes differ between modules: {dims}")
        (self.obs_dim, self.act_dim), = dims
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (self.obs_dim,), np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self.act_dim,), np.float64)
        unknown = sorted(set(self.modules) - {"shared", "leader_aware", "follower"})
        if unknown:
            raise ValueError(f"modules: unknown module id(s) {unknown}")
        if "shared" in self.modules and len(self.modules) > 1:
            raise ValueError("modules: 'shared' cannot be combined with per-class modules")

    @classmethod
    def load(cls, path: str | Path) -> RLlibPolicy:
        """Load a run directory or an RLlib checkpoint directory (no Ray cluster needed)."""
        from ray.rllib.core.rl_module.rl_module import RLModule

        ckpt, config_path = find_checkpoint(path)
        config = None
        if config_path is not None:
            with config_path.open() as fh:
                config = RLlibTrainConfig.from_dict(yaml_load(fh))
        root = ckpt / _MODULES
        modules = {d.name: RLModule.from_checkpoint(str(d.resolve()))
                   for d in sorted(root.iterdir()) if d.is_dir()}
        return cls(modules, config=config, path=Path(path))

    # ------------------------------------------------------------------ api
    def reset(self) -> None:
        """Start of an episode (memoryless: nothing to clear)."""

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic actions for observations of shape (..., obs_dim) -> (..., act_dim)."""
        import torch

        obs = np.asarray(obs, dtype=np.float64)
        if obs.ndim == 0 or obs.shape[-1] != self.obs_dim:
            raise ValueError(f"obs: expected shape (..., {self.obs_dim}), got {obs.shape}")
        lead = obs.shape[:-1]
        flat = obs.reshape(-1, self.obs_dim)
        out = np.empty((flat.shape[0], self.act_dim))
        x = torch.as_tensor(flat, dtype=torch.float32)
        with torch.no_grad():
            if "shared" in self.modules:
                out[:] = self.modules["shared"].mean_action(x).numpy()
            else:
                aware = flat[:, ObservationLayout.LEADER_CONNECTED] > 0.5
                for mid, rows in (("leader_aware", aware), ("follower", ~aware)):
                    if rows.any():
                        if mid not in self.modules:
                            raise ValueError(f"obs: {int(rows.sum())} agent(s) of class {mid!r},"
                                             f" which this policy has no module for")
                        out[rows] = self.modules[mid].mean_action(x[rows]).numpy()
        return np.clip(out, -1.0, 1.0).reshape(lead + (self.act_dim,))

    def act(self, observations: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """PettingZoo parallel API: one deterministic action per agent (one batched pass)."""
        if not observations:
            return {}
        agents = list(observations)
        actions = self(np.stack([np.asarray(observations[a], dtype=np.float64)
                                 for a in agents]))
        return {a: actions[i] for i, a in enumerate(agents)}

    def __repr__(self) -> str:
        return (f"RLlibPolicy(modules={sorted(self.modules)}, obs_dim={self.obs_dim}, "
                f"act_dim={self.act_dim}, path={str(self.path)!r})")
