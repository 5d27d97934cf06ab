"""B worlds of the centralised fleet env in one :class:`~.core.FleetCore` (no loop over worlds).

Reachable as ``gymnasium.make_vec("auv_coord_env/FleetDepthControl-v1", num_envs=B,
vectorization_mode="vector_entry_point", **config)``.  World b behaves exactly
like a :class:`~.gym_envs.FleetDepthControlEnv` started from the same initial
state and given the same actions.

Autoreset (``gymnasium.vector.AutoresetMode``, gymnasium >= 1.0):

* ``NEXT_STEP`` (default, Gymnasium's default): the step that ends world b
  returns its final observation; the *next* ``step`` ignores b's action, resets
  b and returns its first observation with reward 0 and terminated = truncated
  = False.
* ``SAME_STEP``: the ending step resets b at once and returns the new first
  observation; the final one is in ``infos["final_obs"][b]`` and the final
  infos in ``infos["final_info"]`` (both with ``"_"`` masks).
* ``DISABLED``: no autoreset; reset finished worlds with
  ``reset(options={"reset_mask": mask})``; stepping a finished world raises.

All initial-state draws of all worlds come from the env's one ``np_random``
(world order, then vehicle order).
"""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..validation import check_seed
from .actions import array_action
from .config import EnvConfig
from .core import FleetCore
from .gym_envs import FleetDepthControlEnv, rudder_only_config
from .infos import fleet_info
from .rendering import FleetRenderer

__all__ = ["FleetVectorEnv"]


class FleetVectorEnv(VectorEnv):
    """Vectorised :class:`~.gym_envs.FleetDepthControlEnv`: observations (B, N * D),
    actions (B, N) in [-1, 1] (clipped), rewards (B,) (mean over the vehicles).

    Parameters
    ----------
    num_envs
        B >= 1 worlds.
    max_episode_steps
        Passed by ``gymnasium.make_vec`` from the registration: the episode
        ends at min(config episode length, max_episode_steps), as with
        ``gymnasium.make``'s TimeLimit.
    autoreset_mode
        An :class:`gymnasium.vector.AutoresetMode` or its value string.
    config, **kwargs
        An :class:`~.config.EnvConfig` or its keys (default preset ``"paper"``,
        ``message_dim`` 0).
    """

    # gymnasium API: a dict attribute; each instance replaces it with its autoreset mode
    metadata = {  # noqa: RUF012
        "render_modes": ["rgb_array"],
        "render_fps": 20,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        *,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        config: EnvConfig | None = None,
        **kwargs: Any,
    ) -> None:
        cfg = rudder_only_config(type(self).__name__, FleetDepthControlEnv.default_preset,
                                 config, kwargs)
        if max_episode_steps is not None:
            if isinstance(max_episode_steps, bool) or not isinstance(
                    max_episode_steps, (int, np.integer)) or max_episode_steps < 1:
                raise ValueError(
                    f"max_episode_steps: must be an integer >= 1, got {max_episode_steps!r}"
                )
            if max_episode_steps < cfg.n_steps:
                # make_vec passes the id's TimeLimit (6000 steps for v0): say it cuts
                warnings.warn(
                    f"max_episode_steps={max_episode_steps} is shorter than the configured "
                    f"episode ({cfg.n_steps} steps = {cfg.n_steps * cfg.control_dt:g} s): "
                    f"episodes end after {max_episode_steps} steps", UserWarning, stacklevel=2)
                cfg = cfg.replace(episode_steps=int(max_episode_steps))
        try:
            self.autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(
                f"autoreset_mode: must be one of {[m.value for m in AutoresetMode]}, "
                f"got {autoreset_mode!r}"
            ) from None
        if cfg.render_mode not in (None, "rgb_array"):
            raise ValueError(
                f"render_mode: FleetVectorEnv supports None or 'rgb_array', got {cfg.render_mode!r}"
            )
        self.metadata = {**type(self).metadata, "autoreset_mode": self.autoreset_mode}
        self.config = cfg
        self.render_mode = cfg.render_mode
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) \
                or num_envs < 1:
            raise ValueError(f"num_envs: must be an integer >= 1 (worlds), got {num_envs!r}")
        self.num_envs = int(num_envs)
        self.core = FleetCore(cfg, n_worlds=self.num_envs)
        self.layout = self.core.layout
        n, d = self.core.n_vehicles, self.layout.obs_dim
        low, high = self.layout.bounds()  # float64
        self._dtype = dtype = np.dtype(cfg.dtype)  # of the spaces; the core is float64
        self._extra_terms = self.config.reward_weights.has_extra_terms
        self._rich = cfg.rich_infos
        self.single_observation_space = gymnasium.spaces.Box(
            np.tile(low, n).astype(dtype), np.tile(high, n).astype(dtype), dtype=dtype
        )
        self.single_action_space = gymnasium.spaces.Box(-1.0, 1.0, shape=(n,), dtype=dtype)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._obs_shape = (self.num_envs, n * d)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._renderer: FleetRenderer | None = None

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict | None = None):
        """Reset all worlds, or those in ``options["reset_mask"]`` (bool, shape (B,)).

        ``seed``: an int re-seeds the env's one generator; a list of ``num_envs`` ints (as
        Gymnasium's vector envs take) seeds it from the whole list
        (``numpy.random.SeedSequence(seeds)``): the same list gives the same episodes,
        but world ``b`` is not the episode of a single env seeded ``seeds[b]`` (all worlds
        draw from one stream).  A list of Nones leaves the generator as it is.
        """
        if isinstance(seed, (list, tuple)):
            seeds = _seed_list(seed, self.num_envs)
            super().reset(seed=None)
            if seeds is not None:
                self._np_random = np.random.Generator(
                    np.random.PCG64(np.random.SeedSequence(seeds)))
                self._np_random_seed = seeds[0]
        else:
            super().reset(seed=check_seed(seed))
        mask = None
        if options and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"], dtype=bool)
            if mask.shape != (self.num_envs,):
                raise ValueError(
                    f"options['reset_mask']: expected shape ({self.num_envs},), got {mask.shape}"
                )
        snap = self.core.reset(self.np_random, mask)
        self._autoreset[slice(None) if mask is None else mask] = False
        return (snap.obs.reshape(self._obs_shape).astype(self._dtype, copy=False),
                fleet_info(snap, rich=self._rich, extra_terms=self._extra_terms))

    def step(self, actions):
        B, n = self.num_envs, self.core.n_vehicles
        a = array_action("actions (shape (num_envs, N))", actions, (B, n))
        if not np.isfinite(a).all():  # (the per-world reduction only on failure: ~10x dearer)
            finite = np.isfinite(a).all(axis=-1)
            raise ValueError(
                "actions: must be finite; non-finite in world(s) "
                f"{np.flatnonzero(~finite).tolist()}"
            )
        pending = self._autoreset
        if self.autoreset_mode == AutoresetMode.DISABLED and pending.any():
            raise RuntimeError(
                f"step(): world(s) {np.flatnonzero(pending).tolist()} have ended; reset them "
                "with reset(options={'reset_mask': mask}) (autoreset_mode=DISABLED)"
            )
        res = self.core.step(a[..., None])
        if self.autoreset_mode == AutoresetMode.NEXT_STEP and pending.any():
            self.core.reset_into(res, self.np_random, pending)
        done = res.terminated | res.truncated
        obs = res.obs.reshape(self._obs_shape)  # a view: reset_into below writes into it
        rewards = _world_mean(res.individual)
        terminated, truncated = res.terminated.copy(), res.truncated.copy()
        if self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            final_obs = np.full(B, None, dtype=object)
            for b in np.flatnonzero(done):  # only the worlds that just ended
                final_obs[b] = obs[b].astype(self._dtype)  # a copy
            # reset_into changes res next
            final_info = fleet_info(res, copy=True, rich=self._rich, extra_terms=self._extra_terms)
            self.core.reset_into(res, self.np_random, done)
            infos = fleet_info(res, copy=False, rich=self._rich, extra_terms=self._extra_terms)
            # the neutral outcome of replace_worlds is for the info only: the
            # returned rewards and flags are the ending step's
            infos.update({"final_obs": final_obs, "_final_obs": done.copy(),
                          "final_info": final_info, "_final_info": done.copy()})
            self._autoreset = np.zeros(B, dtype=bool)
        else:
            infos = fleet_info(res, copy=False, rich=self._rich, extra_terms=self._extra_terms)
            self._autoreset = done
        return obs.astype(self._dtype, copy=False), rewards, terminated, truncated, infos

    def render(self) -> tuple[np.ndarray, ...] | None:
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without render_mode='rgb_array'")
            return None
        if self._renderer is None:
            self._renderer = FleetRenderer("rgb_array", fps=self.metadata["render_fps"])
        frames = []
        for b in range(self.num_envs):
            frame = self._renderer.render(self.core, b)
            assert frame is not None  # the rgb_array mode always returns a frame
            frames.append(frame)
        return tuple(frames)

    def close_extras(self, **kwargs: Any) -> None:
        # getattr: gymnasium's __del__ closes an env whose __init__ raised (a bad
        # argument) before the renderer existed
        renderer = getattr(self, "_renderer", None)
        if renderer is not None:
            renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state


def _seed_list(seed: list | tuple, num_envs: int) -> list[int] | None:
    """The ints of a ``reset(seed=[...])`` list, None when all are None."""
    if len(seed) != num_envs:
        raise ValueError(f"seed: a list must have num_envs = {num_envs} entries, got "
                         f"{len(seed)}")
    if all(v is None for v in seed):
        return None
    if any(isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0 for v in seed):
        raise ValueError(f"seed: a list must hold integers >= 0 (or only None), got {seed!r}")
    return [int(v) for v in seed]


def _world_mean(individual: np.ndarray) -> np.ndarray:
    """``individual.mean(axis=-1)`` (B, N) -> (B,), bit for bit, ~8x faster for small N.

    numpy reduces a short contiguous row (fewer than 8 terms) with a plain left-to-right
    loop, which is what adding the columns one after the other does (one vectorised add
    per column instead of a reduction call per row); from 8 terms on its pairwise
    summation differs, so ``mean`` itself is used there.  ``tests/test_fast_path.py``
    checks the equality.
    """
    n = individual.shape[-1]
    if n >= 8:
        return individual.mean(axis=-1)
    total = individual[:, 0] + 0.0  # numpy's sum starts from +0.0 (so -0.0 sums to +0.0)
    for j in range(1, n):
        total += individual[:, j]
    return total / n
