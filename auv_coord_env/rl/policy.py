"""A trained SB3 policy as a plain, deterministic controller of observations.

:meth:`LearnedPolicy.load` reads a run directory written by
:func:`auv_coord_env.rl.train` (``model.zip``, ``vecnormalize.pkl`` if the run
normalised observations, ``config.yaml``) or a model zip (a checkpoint: its
VecNormalize statistics are found beside it by SB3's checkpoint naming).
torch and stable-baselines3 are imported inside :meth:`LearnedPolicy.load` only.

Two call styles, both deterministic (the mean action; SAC: the squashed mean):

* ``policy(obs)``: ``obs`` of shape (..., obs_dim) -> actions (..., act_dim),
  float64, within the action space (batched; e.g. (B, N, obs_dim)).
* ``policy.act(observations)``: the PettingZoo parallel API, ``{agent: obs}`` ->
  ``{agent: action}`` (parameter sharing: the same network for every agent, each
  on its own observation).

A run whose ``config.yaml`` has ``policy_memory`` (``rl.dagger --student-memory
reference_filter``) is recurrent: the policy keeps each agent's
:class:`~.reference_memory.ReferenceMemory` state between calls, appends it to the
observation and steps it with the network's extra outputs; only the rudder is
returned.  Call :meth:`LearnedPolicy.reset` at the start of every episode (the
benchmark's rollout does) and give every call the same batch shape.
"""

from __future__ import annotations

import pickle
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .config import ALGOS, TrainConfig, yaml_load
from .reference_memory import COMMAND_DIM, STATE_DIM, ReferenceMemory

__all__ = ["LearnedPolicy", "find_run_files"]

MODEL_FILE = "model.zip"
VECNORMALIZE_FILE = "vecnormalize.pkl"
CONFIG_FILE = "config.yaml"
RUN_FILE = "run.yaml"
CHECKPOINT_PATTERN = re.compile(r"^(?P<prefix>.*)_(?P<steps>\d+)_steps\.zip$")


def find_run_files(path: str | Path) -> tuple[Path, Path | None, Path | None]:
    """(model zip, VecNormalize pickle or None, config.yaml or None) of a run dir or zip.

    A checkpoint ``<dir>/<prefix>_<N>_steps.zip`` has its statistics in
    ``<dir>/<prefix>_vecnormalize_<N>_steps.pkl`` (SB3's ``CheckpointCallback``) and
    its config in ``<dir>/../config.yaml`` (the run directory).
    """
    p = Path(path)
    if p.is_dir():
        model = p / MODEL_FILE
        if not model.is_file():
            raise FileNotFoundError(f"{str(p)!r}: a run directory must contain {MODEL_FILE}")
        stats = p / VECNORMALIZE_FILE
        config = p / CONFIG_FILE
    elif p.is_file():
        model = p
        m = CHECKPOINT_PATTERN.match(p.name)
        if m:
            stats = p.with_name(f"{m['prefix']}_vecnormalize_{m['steps']}_steps.pkl")
        else:
            stats = p.with_name(VECNORMALIZE_FILE)
        config = p.with_name(CONFIG_FILE)
        if not config.is_file():
            config = p.parent.parent / CONFIG_FILE
    else:
        raise FileNotFoundError(f"no such run directory or model file: {str(p)!r}")
    return model, (stats if stats.is_file() else None), (config if config.is_file() else None)


class LearnedPolicy:
    """A trained model with its observation normalisation, acting deterministically.

    Build it with :meth:`load`.  Attributes: ``obs_dim``, ``act_dim``,
    ``observation_space``, ``action_space`` (those the model was trained on, less the
    memory's floats if it has one), ``config`` (the run's :class:`~.config.TrainConfig`,
    or None), ``memory`` (a :class:`~.reference_memory.ReferenceMemory` or None), ``path``.
    """

    def __init__(self, model: Any, obs_rms: Any | None = None, *, clip_obs: float = 10.0,
                 epsilon: float = 1e-8, config: TrainConfig | None = None,
                 path: Path | None = None) -> None:
        self.model = model
        self.config = config
        self.path = path
        self.observation_space = model.observation_space
        self.action_space = model.action_space
        spec = config.policy_memory if config is not None else None
        self.memory = None if spec is None else ReferenceMemory.from_dict(spec)
        self._state: np.ndarray | None = None
        if self.memory is not None:
            self.observation_space, self.action_space = _without_memory(
                self.observation_space, self.action_space)
        self.obs_dim = int(np.prod(self.observation_space.shape))
        self.act_dim = int(np.prod(self.action_space.shape))
        if obs_rms is None:
            self._mean = self._scale = None
        else:
            self._mean = np.asarray(obs_rms.mean, dtype=np.float64)
            self._scale = 1.0 / np.sqrt(np.asarray(obs_rms.var, dtype=np.float64) + epsilon)
        self._clip = float(clip_obs)
        self._low = np.asarray(model.action_space.low, dtype=np.float64)
        self._high = np.asarray(model.action_space.high, dtype=np.float64)
        self._model_obs_dim = int(np.prod(model.observation_space.shape))
        self._model_act_dim = int(np.prod(model.action_space.shape))
        self._mean_action = _mean_action_fn(model)

    @classmethod
    def load(cls, path: str | Path, *, device: str = "cpu") -> LearnedPolicy:
        """Load a run directory (``model.zip`` + ``vecnormalize.pkl``) or a model zip."""
        model_path, stats_path, config_path = find_run_files(path)
        config = None
        if config_path is not None:
            with config_path.open() as fh:
                config = TrainConfig.from_dict(yaml_load(fh))
        import stable_baselines3

        names = [ALGOS[config.algo]] if config is not None else list(ALGOS.values())
        model, errors = None, []
        for name in names:
            try:
                model = getattr(stable_baselines3, name).load(str(model_path), device=device)
                break
            except (ValueError, KeyError, TypeError, AssertionError) as exc:
                errors.append(f"{name}: {exc}")
        if model is None:
            raise ValueError(f"{str(model_path)!r}: not a loadable model ({'; '.join(errors)})")
        obs_rms, clip, eps = None, 10.0, 1e-8
        if stats_path is not None:
            with stats_path.open("rb") as fh:
                vn = pickle.load(fh)  # SB3 VecNormalize (its venv is not pickled)
            if vn.norm_obs:
                obs_rms, clip, eps = vn.obs_rms, vn.clip_obs, vn.epsilon
        return cls(model, obs_rms, clip_obs=clip, epsilon=eps, config=config,
                   path=Path(path))

    # ------------------------------------------------------------------ api
    def reset(self) -> None:
        """Start of an episode: the memory's state (if the policy has one) back to 0."""
        self._state = None

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """The observation as the network saw it in training (VecNormalize statistics)."""
        obs = np.asarray(obs, dtype=np.float64)
        if self._mean is None or self._scale is None:
            return obs
        return np.clip((obs - self._mean) * self._scale, -self._clip, self._clip)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic actions for observations of shape (..., obs_dim) -> (..., act_dim)."""
        obs = np.asarray(obs, dtype=np.float64)
        if obs.ndim == 0 or obs.shape[-1] != self.obs_dim:
            raise ValueError(
                f"obs: expected shape (..., {self.obs_dim}), got {obs.shape}"
            )
        lead = obs.shape[:-1]
        mem = self.memory
        if mem is not None:
            if self._state is None:
                self._state = mem.initial_state(lead)
            elif self._state.shape[:-1] != lead:
                raise ValueError(f"obs: this policy carries a memory for a batch of shape "
                                 f"{self._state.shape[:-1]}, got {lead}; call reset() at "
                                 "the start of an episode")
            obs = np.concatenate([obs, mem.features(self._state)], axis=-1)
        flat = self.normalize(obs.reshape(-1, self._model_obs_dim))
        if self._mean_action is not None:
            actions = self._mean_action(flat)
        else:
            actions, _ = self.model.policy.predict(flat, deterministic=True)
        actions = np.clip(np.asarray(actions, dtype=np.float64).reshape(-1, self._model_act_dim),
                          self._low, self._high).reshape(lead + (self._model_act_dim,))
        if mem is not None and self._state is not None:
            self._state = mem.step(self._state, *mem.decode_command(actions[..., self.act_dim:]))
            actions = actions[..., :self.act_dim]
        return actions

    def act(self, observations: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """PettingZoo parallel API: one deterministic action per agent, each from its own
        observation (one batched forward pass for all agents).  The actions have the
        observations' float dtype (float32 for the v1 envs' float32 spaces)."""
        if not observations:
            return {}
        agents = list(observations)
        first = np.asarray(observations[agents[0]])
        dtype = first.dtype if first.dtype.kind == "f" else np.dtype(np.float64)
        actions = self(np.stack([np.asarray(observations[a], dtype=np.float64)
                                 for a in agents])).astype(dtype, copy=False)
        return {a: actions[i] for i, a in enumerate(agents)}

    def __repr__(self) -> str:
        algo = self.config.algo if self.config else type(self.model).__name__
        env = self.config.env if self.config else "?"
        return (f"LearnedPolicy({algo} on {env}, obs_dim={self.obs_dim}, act_dim={self.act_dim}, "
                f"normalized={self._mean is not None}, path={str(self.path)!r})")


def _without_memory(obs_space: Any, act_space: Any) -> tuple[Any, Any]:
    """The env's spaces of a model whose observation ends with the memory's state and
    whose action ends with the memory's command (:mod:`.reference_memory`)."""
    from gymnasium import spaces

    (n_obs,), (n_act,) = obs_space.shape, act_space.shape
    if n_obs <= STATE_DIM or n_act != 1 + COMMAND_DIM:
        raise ValueError(f"policy_memory: the model's spaces ({n_obs} observation floats, "
                         f"{n_act} actions) do not hold the memory's {STATE_DIM} state floats "
                         f"and {COMMAND_DIM} command outputs beside a rudder")
    lo, hi = np.asarray(obs_space.low), np.asarray(obs_space.high)
    return (spaces.Box(lo[:-STATE_DIM], hi[:-STATE_DIM], dtype=obs_space.dtype),
            spaces.Box(np.asarray(act_space.low)[:1], np.asarray(act_space.high)[:1],
                       dtype=act_space.dtype))


def _mean_action_fn(model: Any) -> Any:
    """``flat -> model.policy.predict(flat, deterministic=True)[0]`` without predict's
    per-call wrapping, for an on-policy Gaussian actor (PPO, A2C) on Box spaces; None for
    anything else (SAC's squashed actor, gSDE, image or dict observations).

    SB3's ``predict`` costs about 0.5 ms a call on top of the network (it sets the eval
    mode on every module, builds the action distribution, checks the input); the
    benchmark calls it 6,000 times an episode batch.  The deterministic action of
    ``DiagGaussianDistribution`` is its mean, ``action_net(forward_actor(features))``,
    clipped to the action space as ``predict`` does.  The shortcut is checked against
    ``predict`` on sample observations here (bit for bit, else None) and in
    ``tests/test_rl.py``.
    """
    try:
        import torch as th
        from gymnasium import spaces
        from stable_baselines3.common.distributions import DiagGaussianDistribution
        from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
        from stable_baselines3.common.preprocessing import is_image_space
    except ImportError:
        return None
    pol = getattr(model, "policy", None)
    act_space, obs_space = getattr(model, "action_space", None), getattr(
        model, "observation_space", None)
    if not (isinstance(pol, ActorCriticPolicy) and type(pol.action_dist) is DiagGaussianDistribution
            and not pol.squash_output and isinstance(act_space, spaces.Box)
            and isinstance(obs_space, spaces.Box) and not is_image_space(obs_space)):
        return None

    def mean_action(flat: np.ndarray) -> np.ndarray:
        if pol.training:
            pol.set_training_mode(False)
        with th.no_grad():
            obs = th.as_tensor(flat, device=pol.device)
            features = BasePolicy.extract_features(pol, obs, pol.pi_features_extractor)
            mean = pol.action_net(pol.mlp_extractor.forward_actor(features))
        actions = mean.cpu().numpy().reshape((-1, *act_space.shape))
        return np.clip(actions, act_space.low, act_space.high)

    sample = np.random.default_rng(0).standard_normal((8,) + tuple(obs_space.shape))
    try:
        same = np.array_equal(mean_action(sample), pol.predict(sample, deterministic=True)[0])
    except Exception:  # an SB3 whose internals differ: keep predict
        return None
    return mean_action if same else None
