"""RLlib hyperparameters: ``configs/rllib_<algo>.yaml``, one section per env id.

The file follows ``configs/ppo.yaml`` (rl-baselines3-zoo style, plain YAML)::

    auv_coord_v0:
      n_timesteps: 3.4e7          # env steps (all worlds of all env runners; x N agent steps)
      num_env_runners: 2          # Ray actors that sample (0: sample in the driver)
      n_envs: 16                  # worlds per env runner, stepped in one compiled call
      rollout_fragment_length: 256
      policies: shared            # shared | by_class (leader_aware / follower)
      central_critic: false       # true: MAPPO critic of [global state, own obs]
      env_kwargs: {...}           # EnvConfig keys, as for the SB3 runs
      model: {pi_hiddens: [64, 64], vf_hiddens: [64, 64], activation: tanh, log_std_init: -1.5}
      lr: lin_3e-4                # a number or "lin_<start>" (linear decay to 0)
      gamma: 0.995                # ... and the other keys of TRAINING_KEYS

Unknown keys (top level, ``model``) raise ``TypeError`` naming them; an unknown
algorithm or env id, or a bad value, ``ValueError``.  :class:`RLlibTrainConfig` is the
resolved result, written to ``config.yaml`` beside the run and read back by
:class:`~.policy.RLlibPolicy`.  Nothing here imports ray.
"""

from __future__ import annotations

import copy
import dataclasses
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ._api import ACTIVATIONS, MULTI_AGENT_ENV_ID, merge_env_kwargs, yaml_load

__all__ = [
    "ENGINE",
    "MODEL_KEYS",
    "POLICY_MODES",
    "RLLIB_ALGOS",
    "RLLIB_ENV_IDS",
    "RUN_KEYS",
    "TRAINING_KEYS",
    "RLlibTrainConfig",
    "default_config_path",
    "resolve_rllib_config",
]

#: ``engine`` value of the run files.
ENGINE = "rllib"

#: Algorithms of the RLlib engine -> RLlib config class name.
RLLIB_ALGOS: dict[str, str] = {"ppo": "PPOConfig"}

#: Env ids the RLlib engine trains on (the multi-agent env).
RLLIB_ENV_IDS: tuple[str, ...] = (MULTI_AGENT_ENV_ID,)

#: ``policies``: one module shared by every agent, or one per agent class
#: (:func:`~.env.agent_classes`).
POLICY_MODES: tuple[str, ...] = ("shared", "by_class")

#: Keys of a section that are not RLlib ``training()`` keywords.
RUN_KEYS: tuple[str, ...] = (
    "n_timesteps", "num_env_runners", "n_envs", "rollout_fragment_length", "policies",
    "central_critic", "env_kwargs", "model",
)

#: Keys of ``model`` (:class:`~.module.FleetPPOTorchModule`'s model_config, less the scales).
MODEL_KEYS: tuple[str, ...] = ("pi_hiddens", "vf_hiddens", "activation", "log_std_init")

#: ``PPOConfig.training`` keywords a section may set (plain numbers and flags; the
#: installed RLlib is checked to have them all, ``tests/test_rllib.py``).
TRAINING_KEYS: tuple[str, ...] = (
    "gamma", "lr", "grad_clip", "grad_clip_by", "train_batch_size_per_learner", "num_epochs",
    "minibatch_size", "shuffle_batch_per_epoch", "use_critic", "use_gae", "lambda_",
    "use_kl_loss", "kl_coeff", "kl_target", "vf_loss_coeff", "entropy_coeff", "clip_param",
    "vf_clip_param",
)

_MODEL_DEFAULTS: dict[str, Any] = {"pi_hiddens": [64, 64], "vf_hiddens": [64, 64],
                                   "activation": "tanh", "log_std_init": 0.0}


@dataclass(frozen=True)
class RLlibTrainConfig:
    """The resolved configuration of one RLlib run (plain values only; ``config.yaml``).

    ``multi_agent`` is True (the benchmark reads it as it reads an SB3
    :class:`~auv_coord_env.rl.config.TrainConfig`'s).
    """

    algo: str  # key of RLLIB_ALGOS
    env: str  # one of RLLIB_ENV_IDS
    n_timesteps: int  # env steps summed over worlds and env runners
    engine: str = ENGINE
    num_env_runners: int = 2
    n_envs: int = 16  # worlds per env runner
    rollout_fragment_length: int | str = "auto"
    policies: str = "shared"  # one of POLICY_MODES
    central_critic: bool = False
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    model: dict[str, Any] = field(default_factory=lambda: dict(_MODEL_DEFAULTS))
    hyperparams: dict[str, Any] = field(default_factory=dict)  # training() keywords, plain

    @property
    def multi_agent(self) -> bool:
        return True

    def to_dict(self) -> dict[str, Any]:
        return copy.deepcopy(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RLlibTrainConfig:
        allowed = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(data) - set(allowed))
        if unknown:
            raise TypeError(f"unknown RLlibTrainConfig key(s) {unknown}; allowed: {allowed}")
        if data.get("engine", ENGINE) != ENGINE:
            raise ValueError(f"engine: expected {ENGINE!r}, got {data.get('engine')!r}")
        return cls(**copy.deepcopy(dict(data)))

    def training_kwargs(self) -> dict[str, Any]:
        """``PPOConfig.training`` keywords: ``"lin_<x>"`` becomes RLlib's piecewise-linear
        schedule ``[[0, x], [n_timesteps, 0]]`` (over env steps sampled)."""
        kw = copy.deepcopy(self.hyperparams)
        lr = kw.get("lr")
        if isinstance(lr, str):
            kw["lr"] = [[0, _parse_lin("lr", lr)], [self.n_timesteps, 0.0]]
        return kw


def default_config_path(algo: str) -> Path:
    """``configs/rllib_<algo>.yaml``, a shipped hyperparameter file (wherever installed)."""
    from ...files import shipped_path

    return shipped_path("configs", f"rllib_{algo}.yaml")


def _parse_lin(name: str, value: str) -> float:
    if not value.startswith("lin_"):
        raise ValueError(f"{name}: a string must be a schedule 'lin_<start>', got {value!r}")
    try:
        return float(value[4:])
    except ValueError:
        raise ValueError(f"{name}: cannot read the start value of {value!r}") from None


def _int_at_least(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool):
        raise TypeError(f"{name}: expected an integer >= {low}, got {value!r}")
    try:
        as_float = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name}: expected an integer >= {low}, got {value!r}") from None
    if not as_float.is_integer() or as_float < low:
        raise ValueError(f"{name}: expected an integer >= {low}, got {value!r}")
    return int(as_float)


def _model(value: Any) -> dict[str, Any]:
    spec = {} if value is None else value
    if not isinstance(spec, Mapping):
        raise TypeError(f"model: expected a mapping, got {value!r}")
    unknown = sorted(set(spec) - set(MODEL_KEYS))
    if unknown:
        raise TypeError(f"model: unknown key(s) {unknown}; allowed: {list(MODEL_KEYS)}")
    out = {**_MODEL_DEFAULTS, **copy.deepcopy(dict(spec))}
    for key in ("pi_hiddens", "vf_hiddens"):
        h = out[key]
        if not isinstance(h, list) or not h or not all(
                isinstance(n, int) and not isinstance(n, bool) and n >= 1 for n in h):
            raise ValueError(f"model.{key}: expected a non-empty list of integers >= 1, "
                             f"got {h!r}")
    if out["activation"] not in ACTIVATIONS:
        raise ValueError(f"model.activation: unknown name {out['activation']!r}; "
                         f"allowed: {sorted(ACTIVATIONS)}")
    out["log_std_init"] = float(out["log_std_init"])
    return out


def resolve_rllib_config(
    algo: str,
    env: str,
    *,
    config: str | os.PathLike | Mapping[str, Any] | None = None,
    timesteps: int | None = None,
    n_envs: int | None = None,
    num_env_runners: int | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    hyperparams: Mapping[str, Any] | None = None,
) -> RLlibTrainConfig:
    """Merge the file's section for ``env`` with explicit overrides and validate it.

    ``config``: a YAML file (default ``configs/rllib_<algo>.yaml``) or a loaded mapping;
    ``hyperparams``: section keys merged over the section (run keys or training keys);
    ``env_kwargs`` merged over the section's as for the SB3 runs
    (:func:`~auv_coord_env.rl.config.merge_env_kwargs`).
    """
    if algo not in RLLIB_ALGOS:
        raise ValueError(f"algo: the rllib engine supports {sorted(RLLIB_ALGOS)}, got {algo!r}")
    if env not in RLLIB_ENV_IDS:
        raise ValueError(f"env: the rllib engine trains on {list(RLLIB_ENV_IDS)}, got {env!r}")
    if config is None:
        config = default_config_path(algo)
    if isinstance(config, Mapping):
        data, where = dict(config), "the given config"
    else:
        p = Path(config)
        if not p.is_file():
            raise FileNotFoundError(f"config: no such file {str(p)!r}")
        with p.open() as fh:
            data, where = yaml_load(fh), repr(str(p))
        if not isinstance(data, dict):
            raise TypeError(f"config: {where} must be a mapping of env id -> section")
    if env not in data:
        raise ValueError(f"config: {where} has no section for env {env!r}; "
                         f"sections: {sorted(data)}")
    section = copy.deepcopy(dict(data[env] or {}))
    section.update(copy.deepcopy(dict(hyperparams or {})))
    allowed = [*RUN_KEYS, *TRAINING_KEYS]
    unknown = sorted(set(section) - set(allowed))
    if unknown:
        raise TypeError(f"config[{env!r}]: unknown key(s) {unknown} for the rllib engine; "
                        f"allowed: {allowed}")
    hp = {k: v for k, v in section.items() if k not in RUN_KEYS}
    if isinstance(hp.get("lr"), str):
        _parse_lin("lr", hp["lr"])
    policies = section.get("policies", "shared")
    if policies not in POLICY_MODES:
        raise ValueError(f"policies: expected one of {list(POLICY_MODES)}, got {policies!r}")
    central = section.get("central_critic", False)
    if not isinstance(central, bool):
        raise TypeError(f"central_critic: expected true or false, got {central!r}")
    n_ts = timesteps if timesteps is not None else section.get("n_timesteps")
    if n_ts is None:
        raise ValueError(f"n_timesteps: not in config[{env!r}]; pass timesteps")
    frag = section.get("rollout_fragment_length", "auto")
    if frag != "auto":
        frag = _int_at_least("rollout_fragment_length", frag, 1)
    ekw = merge_env_kwargs(section.get("env_kwargs") or {}, env_kwargs or {})
    for key in ("global_state", "render_mode"):
        if key in ekw:
            raise ValueError(f"env_kwargs: {key!r} is set by the engine "
                             "(central_critic) / not supported; remove it")
    return RLlibTrainConfig(
        algo=algo,
        env=env,
        n_timesteps=_int_at_least("n_timesteps", n_ts, 1),
        num_env_runners=_int_at_least(
            "num_env_runners",
            num_env_runners if num_env_runners is not None
            else section.get("num_env_runners", 2), 0),
        n_envs=_int_at_least("n_envs", n_envs if n_envs is not None
                             else section.get("n_envs", 16), 1),
        rollout_fragment_length=frag,
        policies=policies,
        central_critic=central,
        env_kwargs=ekw,
        model=_model(section.get("model")),
        hyperparams=hp,
    )
