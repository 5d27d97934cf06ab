"""Training configuration: YAML hyperparameter files keyed by env id (rl-baselines3-zoo style).

``configs/ppo.yaml`` and ``configs/sac.yaml`` map an env id to its section::

    auv_coord_v0:
      n_timesteps: 3.0e6        # default of --timesteps
      policy: MlpPolicy
      n_envs: 16                # worlds (B); the multi-agent env gives B * N sub-envs
      normalize: {norm_obs: true, norm_reward: true}   # VecNormalize kwargs, or true / false
      env_kwargs: {initial_depth_range: [5, 35]}       # EnvConfig keys
      policy_kwargs: {net_arch: [64, 64], activation_fn: tanh}
      learning_rate: 3.0e-4     # any keyword of the algorithm's constructor ...
      gamma: 0.995              # ... or "lin_3e-4" (a linear schedule to 0)

Everything is plain YAML: ``activation_fn`` is a name of :data:`ACTIVATIONS`,
schedules are ``"lin_<start>"`` strings; no Python code is evaluated.  Unknown
keys (top level, ``normalize``, algorithm keywords) raise ``TypeError`` naming
them; an unknown algorithm or env id raises ``ValueError``.

This module imports neither torch nor stable-baselines3 at import time (only
:func:`resolve_config` does, to read the algorithm's signature).
"""

from __future__ import annotations

import copy
import dataclasses
import inspect
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ..envs.config import ALTERNATIVE_KEYS
from ..registration import ENV_IDS as GYM_ENV_IDS

__all__ = [
    "ACTIVATIONS",
    "ALGOS",
    "ENV_IDS",
    "MULTI_AGENT_ENV_ID",
    "NORMALIZE_KEYS",
    "TrainConfig",
    "default_config_path",
    "load_config_file",
    "merge_env_kwargs",
    "parse_key_values",
    "resolve_config",
    "yaml_load",
]

#: Algorithms and their stable-baselines3 class names.
ALGOS: dict[str, str] = {"ppo": "PPO", "sac": "SAC"}

#: The PettingZoo env (``metadata["name"]``), trained with one shared policy.
MULTI_AGENT_ENV_ID = "auv_coord_v0"

#: Every env id ``train`` accepts.
ENV_IDS: tuple[str, ...] = (*GYM_ENV_IDS, MULTI_AGENT_ENV_ID)

#: ``activation_fn`` names -> ``torch.nn`` class names.
ACTIVATIONS: dict[str, str] = {
    "tanh": "Tanh", "relu": "ReLU", "elu": "ELU", "leaky_relu": "LeakyReLU",
    "gelu": "GELU", "silu": "SiLU", "softplus": "Softplus",
}

#: Keys of a section that are not algorithm keywords.
RUN_KEYS: tuple[str, ...] = (
    "n_timesteps", "policy", "n_envs", "normalize", "env_kwargs", "policy_kwargs",
)

#: Keys of ``normalize`` (keywords of ``VecNormalize``).
NORMALIZE_KEYS: tuple[str, ...] = (
    "norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon",
)

#: Algorithm keywords set by ``train`` itself, never by the config.
_RESERVED = ("policy", "env", "seed", "device", "verbose", "tensorboard_log",
             "_init_setup_model", "policy_kwargs")

#: Hyperparameters that accept a ``"lin_<start>"`` schedule.
_SCHEDULED = ("learning_rate", "clip_range", "clip_range_vf")


@dataclass(frozen=True)
class TrainConfig:
    """The resolved configuration of one training run (plain values only).

    ``to_dict()`` is what ``config.yaml`` beside the model holds;
    ``TrainConfig.from_dict`` reads it back.
    """

    algo: str  # key of ALGOS
    env: str  # one of ENV_IDS
    n_timesteps: int  # total environment steps (summed over sub-envs)
    policy: str = "MlpPolicy"
    n_envs: int = 1  # gym ids: DummyVecEnv size; auv_coord_v0: worlds B (B * N sub-envs)
    normalize: dict[str, Any] | None = None  # VecNormalize keywords; None: no VecNormalize
    env_kwargs: dict[str, Any] = field(default_factory=dict)  # EnvConfig keys
    policy_kwargs: dict[str, Any] = field(default_factory=dict)  # plain (activation_fn a name)
    hyperparams: dict[str, Any] = field(default_factory=dict)  # algorithm keywords, plain
    #: the policy's own memory (``rl/reference_memory.py``'s ``to_dict``), None: memoryless
    policy_memory: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        return copy.deepcopy(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TrainConfig:
        allowed = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(data) - set(allowed))
        if unknown:
            raise TypeError(f"unknown TrainConfig key(s) {unknown}; allowed: {allowed}")
        return cls(**copy.deepcopy(dict(data)))

    @property
    def multi_agent(self) -> bool:
        return self.env == MULTI_AGENT_ENV_ID

    # ------------------------------------------------------------ SB3 objects
    def algo_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for the SB3 constructor: schedules and activation built."""
        import torch.nn as nn
        from stable_baselines3.common.utils import LinearSchedule

        kw = copy.deepcopy(self.hyperparams)
        for name in _SCHEDULED:
            value = kw.get(name)
            if isinstance(value, str):
                kw[name] = LinearSchedule(_parse_lin(name, value), 0.0, 1.0)
        pk = copy.deepcopy(self.policy_kwargs)
        if "activation_fn" in pk:
            pk["activation_fn"] = getattr(nn, ACTIVATIONS[pk["activation_fn"]])
        kw["policy_kwargs"] = pk
        return kw


# ------------------------------------------------------------------ helpers
class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads ``3e-4`` and ``1.0e6`` as floats (YAML 1.2; PyYAML's
    YAML 1.1 resolver would keep them as strings)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?(?:[eE][-+]?[0-9]+)?
                |[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                |[-+]?\.(?:inf|Inf|INF)
                |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."),
)


def yaml_load(text_or_stream: Any) -> Any:
    """``yaml.safe_load`` with YAML 1.2 floats (``3e-4``)."""
    return yaml.load(text_or_stream, Loader=_Loader)


def default_config_path(algo: str) -> Path:
    """``configs/<algo>.yaml``, one of the shipped hyperparameter files (wherever installed)."""
    from ..files import shipped_path

    return shipped_path("configs", f"{algo}.yaml")


def load_config_file(path: str | Path) -> dict[str, Any]:
    """The YAML mapping of a hyperparameter file (env id -> section)."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"config: no such file {str(p)!r}")
    try:
        with p.open() as fh:
            data = yaml_load(fh)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ValueError(f"config: {str(p)!r} is not valid YAML{where}: {problem}") from None
    if not isinstance(data, dict):
        raise ValueError(f"config: {str(p)!r} must be a mapping of env id -> section")
    return data


def parse_key_values(items: list[str] | None, what: str = "--env-kwargs") -> dict[str, Any]:
    """``["key=value", ...]`` -> dict; each value is parsed as YAML (numbers, lists, null)."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"{what}: expected KEY=VALUE, got {item!r}")
        try:
            out[key.strip()] = yaml_load(text)
        except yaml.YAMLError as exc:
            problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
            raise ValueError(f"{what}: {key.strip()}: value {text!r} is not valid YAML "
                             f"({problem})") from None
    return out


def merge_env_kwargs(base: Mapping[str, Any], layer: Mapping[str, Any]) -> dict[str, Any]:
    """``layer`` over ``base``; giving one key of an alternative pair (``initial_depths`` /
    ``initial_depth_range``, ``episode_steps`` / ``episode_duration``) drops the other."""
    out = dict(base)
    for a, b in ALTERNATIVE_KEYS:
        if a in layer and b not in layer:
            out.pop(b, None)
        elif b in layer and a not in layer:
            out.pop(a, None)
    out.update(layer)
    return out


def _parse_lin(name: str, value: str) -> float:
    if not value.startswith("lin_"):
        raise ValueError(f"{name}: a string must be a schedule 'lin_<start>', got {value!r}")
    try:
        return float(value[4:])
    except ValueError:
        raise ValueError(f"{name}: cannot read the start value of {value!r}") from None


def _check_algo(algo: str) -> str:
    if algo not in ALGOS:
        raise ValueError(f"algo: unknown algorithm {algo!r}; allowed: {sorted(ALGOS)}")
    return algo


def _check_env(env: str) -> str:
    if env not in ENV_IDS:
        raise ValueError(f"env: unknown env id {env!r}; allowed: {list(ENV_IDS)}")
    return env


def _algo_parameters(algo: str) -> list[str]:
    import stable_baselines3

    cls = getattr(stable_baselines3, ALGOS[algo])
    return [n for n in inspect.signature(cls.__init__).parameters
            if n not in ("self", *_RESERVED)]


def _positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool):
        raise TypeError(f"{name}: expected an integer >= 1, got {value!r}")
    try:
        as_float = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name}: expected an integer >= 1, got {value!r}") from None
    if not as_float.is_integer() or as_float < 1:
        raise ValueError(f"{name}: expected an integer >= 1, got {value!r}")
    return int(as_float)


def _normalize(value: Any, gamma: float) -> dict[str, Any] | None:
    if value is None or value is False:
        return None
    spec: dict[str, Any] = {} if value is True else value
    if not isinstance(spec, Mapping):
        raise TypeError(f"normalize: expected true/false or a mapping, got {value!r}")
    unknown = sorted(set(spec) - set(NORMALIZE_KEYS))
    if unknown:
        raise TypeError(f"normalize: unknown key(s) {unknown}; allowed: {list(NORMALIZE_KEYS)}")
    # the reward is normalised with the discounted return of the algorithm's gamma
    return {"norm_obs": True, "norm_reward": True, "gamma": gamma, **dict(spec)}


def resolve_config(
    algo: str,
    env: str,
    *,
    config: str | Path | Mapping[str, Any] | None = None,
    timesteps: int | None = None,
    n_envs: int | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    hyperparams: Mapping[str, Any] | None = None,
) -> TrainConfig:
    """Merge the file's section for ``env`` with explicit overrides and validate it.

    Parameters
    ----------
    algo
        ``"ppo"`` or ``"sac"``.
    env
        One of :data:`ENV_IDS`.
    config
        A YAML file (default ``configs/<algo>.yaml``) or an already loaded
        mapping of env id -> section.
    timesteps, n_envs
        Override ``n_timesteps`` / ``n_envs``.
    env_kwargs
        EnvConfig keys merged over the section's ``env_kwargs``.
    hyperparams
        Section keys (algorithm keywords, ``policy_kwargs``, ...) merged over the section.

    Raises
    ------
    ValueError
        Unknown algorithm or env id, env id missing from the file, bad values.
    TypeError
        Unknown keys, naming them.
    """
    _check_algo(algo)
    _check_env(env)
    if config is None:
        config = default_config_path(algo)
    if isinstance(config, Mapping):
        data, where = dict(config), "the given config"
    else:
        data, where = load_config_file(config), repr(str(config))
    if env not in data:
        raise ValueError(f"config: {where} has no section for env {env!r}; "
                         f"sections: {sorted(data)}")
    section = copy.deepcopy(dict(data[env] or {}))
    section.update(copy.deepcopy(dict(hyperparams or {})))

    allowed = list(RUN_KEYS) + _algo_parameters(algo)
    unknown = sorted(set(section) - set(allowed))
    if unknown:
        raise TypeError(
            f"config[{env!r}]: unknown key(s) {unknown} for {ALGOS[algo]}; allowed: {allowed}"
        )
    hp = {k: v for k, v in section.items() if k not in RUN_KEYS}
    for name in _SCHEDULED:
        if isinstance(hp.get(name), str):
            _parse_lin(name, hp[name])

    ekw = merge_env_kwargs(section.get("env_kwargs") or {}, env_kwargs or {})
    pk = dict(section.get("policy_kwargs") or {})
    act = pk.get("activation_fn")
    if act is not None and act not in ACTIVATIONS:
        raise ValueError(f"policy_kwargs.activation_fn: unknown name {act!r}; "
                         f"allowed: {sorted(ACTIVATIONS)}")
    n_ts = timesteps if timesteps is not None else section.get("n_timesteps")
    if n_ts is None:
        raise ValueError(f"n_timesteps: not in config[{env!r}]; pass timesteps")
    gamma = float(hp.get("gamma", 0.99))
    config_envs = _positive_int("n_envs", section.get("n_envs", 1))
    n_envs = config_envs if n_envs is None else _positive_int("n_envs", n_envs)
    if n_envs != config_envs and "batch_size" in hp and "n_steps" in hp \
            and "batch_size" not in (hyperparams or {}):
        # the config's batch size was chosen for its rollout (n_steps * n_envs samples):
        # keep the number of minibatches per epoch when n_envs changes the rollout
        hp["batch_size"] = max(2, round(_positive_int("batch_size", hp["batch_size"])
                                        * n_envs / config_envs))
    return TrainConfig(
        algo=algo,
        env=env,
        n_timesteps=_positive_int("n_timesteps", n_ts),
        policy=str(section.get("policy", "MlpPolicy")),
        n_envs=n_envs,
        normalize=_normalize(section.get("normalize"), gamma),
        env_kwargs=ekw,
        policy_kwargs=pk,
        hyperparams=hp,
    )
