"""Roll a policy out on the PettingZoo env and score it as the core runner scores the SMC.

:func:`rollout` steps ``parallel_env(**env_kwargs)`` through its public API (the
same env a user or the benchmark gets) and records the trajectory;
:func:`paper_metrics` gives the numbers reported for the shipped model: depth IAE
``metrics.iae(t, depth - z_d)`` (summed over vehicles, trapezoidal, samples at
t = 0, dt, ..., T like :func:`auv_coord_env.sim.closed_loop.simulate`) and the
largest actual rudder angle.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from .. import metrics
from ..dynamics.plant import THETA, Z

__all__ = ["paper_metrics", "rollout"]

Policy = Callable[[Mapping[str, np.ndarray]], Mapping[str, np.ndarray]]


def rollout(act: Policy, *, env_kwargs: Mapping[str, Any] | None = None,
            seed: int = 0) -> dict[str, np.ndarray]:
    """One episode of ``parallel_env(**env_kwargs)`` (default: the ``paper`` preset).

    Parameters
    ----------
    act
        ``{agent: obs} -> {agent: action}``, e.g. :meth:`LearnedPolicy.act`.

    Returns
    -------
    dict
        ``t`` (T+1,) [s]; ``depth``, ``pitch``, ``rudder`` (actual, [rad]) and
        ``desired_depth`` (T+1, N) / (T+1,); ``action`` (T, N, 1+M) as returned by
        ``act``; ``termination_reason`` (None or a name).
    """
    from ..envs.pettingzoo_env import parallel_env

    env = parallel_env(**dict(env_kwargs or {"preset": "paper"}))
    obs, infos = env.reset(seed=seed)
    names = env.possible_agents
    core = env.core
    t, depth, pitch, rudder, zd, actions = [], [], [], [], [], []

    def record() -> None:
        t.append(float(core.t[0]))
        depth.append(core.x[0, :, Z].copy())
        pitch.append(core.x[0, :, THETA].copy())
        rudder.append(core.rudder[0].copy())
        zd.append(float(core.desired()[0][0]))

    record()
    reason = None
    while env.agents:
        a = act(obs)
        actions.append(np.stack([np.asarray(a[n], dtype=float) for n in names]))
        obs, _, terms, truncs, infos = env.step(dict(a))
        record()
        if any(terms.values()):
            reason = infos[names[0]]["termination_reason"]
    env.close()
    return {
        "t": np.asarray(t), "depth": np.asarray(depth), "pitch": np.asarray(pitch),
        "rudder": np.asarray(rudder), "desired_depth": np.asarray(zd),
        "action": np.asarray(actions), "termination_reason": reason,
    }


def paper_metrics(act: Policy, *, env_kwargs: Mapping[str, Any] | None = None,
                  seed: int = 0) -> dict[str, Any]:
    """Depth IAE [m s] (sum over vehicles), per-vehicle IAE, max |rudder| [deg] etc."""
    tr = rollout(act, env_kwargs=env_kwargs, seed=seed)
    err = tr["depth"] - tr["desired_depth"][:, None]
    per_vehicle = [metrics.iae(tr["t"], err[:, [i]]) for i in range(err.shape[1])]
    return {
        "depth_iae": float(metrics.iae(tr["t"], err)),
        "depth_iae_per_vehicle": [float(v) for v in per_vehicle],
        "max_abs_rudder_deg": float(np.degrees(np.abs(tr["rudder"]).max())),
        "max_abs_action0": float(np.abs(tr["action"][..., 0]).max()),
        "final_abs_depth_error": [float(v) for v in np.abs(err[-1])],
        "duration": float(tr["t"][-1]),
        "termination_reason": tr["termination_reason"],
    }
