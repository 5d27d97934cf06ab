"""Score a policy on one episode of an environment config, as every experiment scores.

:func:`paper_metrics` flies a batched policy (observations (B, N, obs_dim) -> actions,
e.g. a :class:`~.policy.LearnedPolicy`) through the one rollout path
(:func:`auv_coord_env.experiments.rollout.rollout`) on ``EnvConfig.from_kwargs(
**env_kwargs)`` (default: the ``paper`` preset) and measures it with
:func:`auv_coord_env.metrics.episode_metrics`: the numbers reported for a trained model
(``eval.yaml``) and logged during training.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from .. import metrics
from ..envs.config import EnvConfig
from ..envs.core import FleetCore
from ..experiments.rollout import rollout

__all__ = ["paper_metrics"]


class _Stateless:
    """A plain function of the observations as a policy with ``reset()``."""

    def __init__(self, fn: Callable[[np.ndarray], np.ndarray]) -> None:
        self._fn = fn

    def reset(self) -> None:
        pass

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self._fn(obs)


def paper_metrics(policy: Callable[[np.ndarray], np.ndarray], *,
                  env_kwargs: Mapping[str, Any] | None = None, seed: int = 0) -> dict[str, Any]:
    """One episode's metrics (plain Python) of ``policy`` on the env config ``env_kwargs``.

    ``policy``: observations (1, N, obs_dim) -> actions (1, N, 1 + M); its ``reset()`` is
    called first if it has one.  Keys: ``depth_iae`` [m s] (summed over vehicles, samples
    t = 0, dt, ..., T), ``depth_iae_per_vehicle``, ``max_abs_rudder_deg`` (actual rudder),
    ``max_abs_action0`` (largest |rudder action| after clipping to [-1, 1]),
    ``final_abs_depth_error`` (per vehicle [m]), ``duration`` [s] flown, and
    ``termination_reason``.
    """
    cfg = EnvConfig.from_kwargs(**dict(env_kwargs or {"preset": "paper"}))
    core = FleetCore(cfg, n_worlds=1)
    pol = policy if hasattr(policy, "reset") else _Stateless(policy)
    ep = rollout(core, pol, np.random.default_rng(seed), seeds=[seed]).episode(0)
    m = metrics.episode_metrics(ep.t, ep.depth, ep.desired_depth, ep.pitch, ep.rudder,
                                terminated=ep.termination_reason is not None, steps=ep.steps,
                                delta_max=float(core.rudder_limit.min()))
    err = ep.depth - ep.desired_depth[:, None]
    return {
        "depth_iae": m["depth_iae_m_s"],
        "depth_iae_per_vehicle": [float(metrics.iae(ep.t, err[:, [i]]))
                                  for i in range(err.shape[1])],
        "max_abs_rudder_deg": m["max_abs_rudder_deg"],
        "max_abs_action0": float(np.abs(ep.command / core.rudder_limit).max()),
        "final_abs_depth_error": [float(v) for v in np.abs(err[-1])],
        "duration": float(ep.t[-1]),
        "termination_reason": ep.termination_reason,
    }
