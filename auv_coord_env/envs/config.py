"""Environment configuration: one frozen, validated :class:`EnvConfig` and the presets.

Every environment shell (PettingZoo, Gymnasium, vector) is built from an
:class:`EnvConfig`, made by :meth:`EnvConfig.from_kwargs` from the keyword
arguments the user passes to ``parallel_env(...)``, ``gymnasium.make(...)`` or
``gymnasium.make_vec(...)``:

1. the dataclass defaults (which *are* the ``"paper"`` scenario),
2. then the preset named by ``preset`` (:data:`PRESETS`),
3. then the remaining keyword arguments.

Two pairs of keys are alternatives: ``initial_depths`` (a fixed depth per
vehicle) / ``initial_depth_range`` (``[low, high]``, drawn per vehicle per
reset), and ``episode_steps`` / ``episode_duration``.  Setting one member of a
pair in a layer clears the other member inherited from the layers below, so
``parallel_env(preset="paper", initial_depth_range=[5, 15])`` is unambiguous;
setting both in the same layer is an error.

Unknown keys raise ``TypeError`` naming them; bad values raise ``ValueError``
(``TypeError`` for a wrong type) naming the key, the value and what is allowed.
This module imports neither gymnasium nor pettingzoo.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from ..control.smc import MESSAGE_DIM
from ..dynamics.vehicle import VEHICLE_PRESETS, Vehicle, get_vehicle
from ..graph import CommGraph, make_graph
from ..sim.schedule import DepthSchedule

__all__ = ["PRESETS", "RENDER_MODES", "REWARD_TERMS", "EnvConfig", "RewardWeights"]

#: Render modes every shell accepts (``None``: no rendering).
RENDER_MODES = ("rgb_array", "human")

#: Names of the reward terms, in the order they are reported.
REWARD_TERMS = ("depth", "pitch", "effort", "termination")

#: Named scenarios.  Plain dicts of config keys; ``"paper"`` is also the default.
PRESETS: dict[str, dict[str, Any]] = {
    # Wang & Zhang (2018), Section 5: three AUVs on the Figure 1 graph.
    "paper": {
        "n_vehicles": 3,
        "graph": "figure1",
        "vehicle": "paper",
        "initial_depths": (10.0, 12.0, 8.0),
        "desired_depth": 20.0,
        "control_dt": 0.05,
        "substeps": 2,
        "episode_duration": 300.0,
    },
    # A longer information path: five vehicles in a chain, random start depths.
    "chain5": {
        "n_vehicles": 5,
        "graph": "chain",
        "vehicle": "paper",
        "initial_depth_range": (5.0, 15.0),
        "desired_depth": 20.0,
        "control_dt": 0.05,
        "substeps": 2,
        "episode_duration": 300.0,
    },
    # One vehicle that hears the virtual leader (DepthControl-v0).
    "single": {
        "n_vehicles": 1,
        "graph": "star",
        "vehicle": "paper",
        "initial_depth_range": (5.0, 35.0),
        "desired_depth": 20.0,
        "control_dt": 0.05,
        "substeps": 2,
        "episode_duration": 300.0,
        "message_dim": 0,
    },
}

_PAPER = PRESETS["paper"]

# Pairs of alternative keys (see the module docstring).
_ALTERNATIVES = (
    ("initial_depths", "initial_depth_range"),
    ("episode_steps", "episode_duration"),
)


# ------------------------------------------------------------------ helpers
def _real(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name}: expected a real number, got {value!r}")
    return float(value)


def _finite(name: str, value: object, *, low: float = -math.inf, low_open: bool = False,
            high: float = math.inf, unit: str = "") -> float:
    v = _real(name, value)
    if math.isfinite(v) and (v > low if low_open else v >= low) and v <= high:
        return v
    if math.isfinite(high):
        allowed = f"in {'(' if low_open else '['}{low:g}, {high:g}]"
    else:
        allowed = f"{'>' if low_open else '>='} {low:g}"
    unit = f" {unit}" if unit else ""
    raise ValueError(f"{name}: must be a finite number {allowed}{unit}, got {value!r}")


def _integer(name: str, value: object, *, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name}: expected an integer >= {low}, got {value!r}")
    if value < low:
        raise ValueError(f"{name}: must be an integer >= {low}, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the per-agent reward terms (all finite and >= 0).

    ``depth``, ``pitch``, ``effort`` multiply per-step costs in [0, 1] (see
    :mod:`auv_coord_env.envs.core`); ``termination`` is a one-off penalty on the
    step that ends the episode early.  The default 200 exceeds the discounted
    worst-case cost of carrying on, (1 + 0.25 + 0.05) / (1 - 0.99) = 130, so that
    for discount factors up to about 0.993 crashing never pays.
    """

    depth: float = 1.0
    pitch: float = 0.25
    effort: float = 0.05
    termination: float = 200.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(
                self, f.name, _finite(f"reward_weights[{f.name!r}]", getattr(self, f.name), low=0.0)
            )

    @classmethod
    def from_spec(cls, spec: RewardWeights | Mapping[str, float] | None) -> RewardWeights:
        """A RewardWeights, or a mapping of some weights (the others keep their defaults)."""
        if spec is None:
            return cls()
        if isinstance(spec, RewardWeights):
            return spec
        if not isinstance(spec, Mapping):
            raise TypeError(
                f"reward_weights: expected a dict with keys {list(REWARD_TERMS)}, got {spec!r}"
            )
        unknown = sorted(set(spec) - set(REWARD_TERMS))
        if unknown:
            raise TypeError(
                f"reward_weights: unknown key(s) {unknown}; allowed: {list(REWARD_TERMS)}"
            )
        return cls(**dict(spec))

    def as_dict(self) -> dict[str, float]:
        return {name: getattr(self, name) for name in REWARD_TERMS}


@dataclass(frozen=True)
class EnvConfig:
    """Validated configuration of an AUV-fleet environment (SI units).

    Build it with :meth:`from_kwargs` (presets, unknown-key check); direct
    construction validates too.  The defaults are the ``"paper"`` preset.
    """

    preset: str = "paper"  # name of the preset applied first (recorded for provenance)
    n_vehicles: int = _PAPER["n_vehicles"]  # N >= 1
    graph: str | CommGraph = _PAPER["graph"]  # preset name (graph.PRESET_NAMES) or (N+1, N+1) A*
    graph_seed: int | None = None  # seed for graph="random_tree" (drawn once, at construction)
    vehicle: str | Vehicle | tuple = _PAPER["vehicle"]  # preset name / Vehicle, or one per vehicle
    initial_depths: tuple[float, ...] | None = _PAPER["initial_depths"]  # [m], fixed, one per vehicle
    initial_depth_range: tuple[float, float] | None = None  # [m], [low, high) drawn per reset
    initial_speed: float | None = None  # [m/s] surge at reset; None: each vehicle's cruise speed
    along_track_spacing: float = 20.0  # [m]; vehicle i starts at x = -(i-1) * spacing
    desired_depth: float | DepthSchedule | Sequence = _PAPER["desired_depth"]  # [m] or [[t, z], ...]
    control_dt: float = _PAPER["control_dt"]  # [s] one env step
    substeps: int = _PAPER["substeps"]  # RK4 physics steps per control step
    episode_steps: int | None = None  # episode length [control steps], or:
    episode_duration: float | None = _PAPER["episode_duration"]  # [s]; steps = round(dur / dt)
    reward_weights: RewardWeights | Mapping = field(default_factory=RewardWeights)
    depth_error_scale: float = 5.0  # [m] normalisation of the coordinated depth error
    pitch_error_scale: float = 0.05  # [rad] normalisation of the coordinated pitch error
    team_reward: float = 0.0  # r_i <- (1 - team) r_i + team * mean_j r_j
    max_depth: float = 100.0  # [m] terminate when any z > max_depth
    max_pitch: float = math.radians(45.0)  # [rad] terminate when any |theta| > max_pitch
    message_dim: int = MESSAGE_DIM  # M floats broadcast per vehicle per step (0 allowed)
    render_mode: str | None = None  # None, "rgb_array" or "human"

    # --------------------------------------------------------------- validation
    def __post_init__(self) -> None:
        setf = object.__setattr__  # frozen: store the normalised values once
        if self.preset not in PRESETS:
            raise ValueError(f"preset: unknown preset {self.preset!r}; allowed: {sorted(PRESETS)}")
        n = _integer("n_vehicles", self.n_vehicles, low=1)
        setf(self, "n_vehicles", n)

        # graph: a name stays a name (readable to_dict); an array becomes a CommGraph
        if not isinstance(self.graph, (str, CommGraph)):
            try:
                setf(self, "graph", CommGraph(np.asarray(self.graph, dtype=float)))
            except (TypeError, ValueError) as exc:
                raise ValueError(f"graph: invalid adjacency matrix ({exc})") from exc
        if self.graph_seed is not None:
            _integer("graph_seed", self.graph_seed, low=0)
        try:
            g = self.comm_graph
        except (TypeError, ValueError) as exc:
            raise ValueError(f"graph: {self.graph!r} is not valid for n_vehicles={n}: {exc}") from exc
        if g.n_vehicles != n:
            raise ValueError(
                f"graph: has {g.n_vehicles} vehicles but n_vehicles={n}"
            )

        # vehicle(s)
        if isinstance(self.vehicle, (list, tuple)):
            specs = tuple(self.vehicle)
            if len(specs) != n:
                raise ValueError(
                    f"vehicle: a list needs one entry per vehicle ({n}), got {len(specs)}"
                )
            setf(self, "vehicle", tuple(_vehicle(s) for s in specs))
        else:
            setf(self, "vehicle", _vehicle(self.vehicle))

        # numbers
        setf(self, "control_dt", _finite("control_dt", self.control_dt, low=0.0, low_open=True,
                                         unit="s"))
        setf(self, "substeps", _integer("substeps", self.substeps, low=1))
        setf(self, "max_depth", _finite("max_depth", self.max_depth, low=0.0, low_open=True,
                                        unit="m"))
        setf(self, "max_pitch", _finite("max_pitch", self.max_pitch, low=0.0, low_open=True,
                                        high=math.pi, unit="rad"))
        setf(self, "depth_error_scale", _finite("depth_error_scale", self.depth_error_scale,
                                                low=0.0, low_open=True, unit="m"))
        setf(self, "pitch_error_scale", _finite("pitch_error_scale", self.pitch_error_scale,
                                                low=0.0, low_open=True, unit="rad"))
        setf(self, "team_reward", _finite("team_reward", self.team_reward, low=0.0, high=1.0))
        setf(self, "along_track_spacing", _finite("along_track_spacing",
                                                  self.along_track_spacing, low=0.0, unit="m"))
        if self.initial_speed is not None:
            setf(self, "initial_speed", _finite("initial_speed", self.initial_speed, low=0.0,
                                                low_open=True, unit="m/s"))
        setf(self, "message_dim", _integer("message_dim", self.message_dim, low=0))
        setf(self, "reward_weights", RewardWeights.from_spec(self.reward_weights))
        if self.render_mode is not None and self.render_mode not in RENDER_MODES:
            raise ValueError(
                f"render_mode: must be None or one of {list(RENDER_MODES)}, got {self.render_mode!r}"
            )

        # desired depth
        try:
            setf(self, "desired_depth", DepthSchedule.parse(self.desired_depth))
        except ValueError as exc:
            raise ValueError(f"desired_depth: invalid value {self.desired_depth!r}: {exc}") from exc

        # initial depths: exactly one of the two forms
        fixed, span = self.initial_depths, self.initial_depth_range
        if (fixed is None) == (span is None):
            raise ValueError(
                "initial_depths / initial_depth_range: give exactly one (a fixed list of "
                f"{n} depths, or [low, high]); got initial_depths={fixed!r}, "
                f"initial_depth_range={span!r}"
            )
        if fixed is not None:
            depths = self._sequence("initial_depths", fixed)
            if len(depths) != n:
                raise ValueError(
                    f"initial_depths: expected {n} depths (one per vehicle, n_vehicles={n}), "
                    f"got {len(depths)}: {fixed!r}; or give initial_depth_range=[low, high]"
                )
            for k, z in enumerate(depths):
                _finite(f"initial_depths[{k}]", z, low=0.0, high=self.max_depth, unit="m")
            setf(self, "initial_depths", depths)
        else:
            lohi = self._sequence("initial_depth_range", span)
            if len(lohi) != 2 or not (0.0 <= lohi[0] < lohi[1] <= self.max_depth):
                raise ValueError(
                    f"initial_depth_range: must be [low, high] with 0 <= low < high <= "
                    f"max_depth={self.max_depth:g} m, got {span!r}"
                )
            setf(self, "initial_depth_range", lohi)

        # episode length: exactly one of the two forms
        steps, dur = self.episode_steps, self.episode_duration
        if (steps is None) == (dur is None):
            raise ValueError(
                "episode_steps / episode_duration: give exactly one; got "
                f"episode_steps={steps!r}, episode_duration={dur!r}"
            )
        if steps is not None:
            setf(self, "episode_steps", _integer("episode_steps", steps, low=1))
        else:
            d = _finite("episode_duration", dur, low=0.0, low_open=True, unit="s")
            if round(d / self.control_dt) < 1:
                raise ValueError(
                    f"episode_duration: must last at least one control step "
                    f"({self.control_dt:g} s), got {dur!r}"
                )
            setf(self, "episode_duration", d)

    @staticmethod
    def _sequence(name: str, value: object) -> tuple[float, ...]:
        if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
            raise TypeError(f"{name}: expected a list of numbers, got {value!r}")
        return tuple(_real(f"{name}[{k}]", v) for k, v in enumerate(value))

    # ----------------------------------------------------------------- derived
    @cached_property
    def comm_graph(self) -> CommGraph:
        """The extended communication graph (built once; random trees from ``graph_seed``)."""
        if isinstance(self.graph, CommGraph):
            return make_graph(self.graph, self.n_vehicles)
        if isinstance(self.graph, str) and self.graph.strip().lower() == "random_tree":
            if self.graph_seed is None:
                raise ValueError("graph='random_tree' needs graph_seed (an int >= 0)")
            return make_graph(self.graph, self.n_vehicles, rng=int(self.graph_seed))
        if not isinstance(self.graph, str):
            raise TypeError(f"expected a preset name or an adjacency matrix, got {self.graph!r}")
        return make_graph(self.graph, self.n_vehicles)

    @property
    def vehicles(self) -> tuple[Vehicle, ...]:
        """One :class:`Vehicle` per vehicle, shape (N,)."""
        if isinstance(self.vehicle, tuple):
            return tuple(get_vehicle(v) for v in self.vehicle)
        return (get_vehicle(self.vehicle),) * self.n_vehicles

    @property
    def n_steps(self) -> int:
        """Episode length in control steps: ``episode_steps`` or round(duration / dt)."""
        if self.episode_steps is not None:
            return self.episode_steps
        return round(self.episode_duration / self.control_dt)

    @property
    def duration(self) -> float:
        """Episode length [s]: ``n_steps * control_dt``."""
        return self.n_steps * self.control_dt

    # ------------------------------------------------------------ construction
    @classmethod
    def allowed_keys(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def from_kwargs(cls, **config: Any) -> EnvConfig:
        """Defaults, then ``PRESETS[preset]`` (default ``"paper"``), then ``config``.

        Raises
        ------
        TypeError
            Unknown key(s), e.g. ``unknown config key(s) ['n_vehicle']; allowed: [...]``.
        ValueError
            Unknown preset or an invalid value (the message names the key).
        """
        allowed = cls.allowed_keys()
        unknown = sorted(set(config) - set(allowed))
        if unknown:
            raise TypeError(f"unknown config key(s) {unknown}; allowed: {allowed}")
        preset = config.get("preset", "paper")
        if not isinstance(preset, str) or preset not in PRESETS:
            raise ValueError(f"preset: unknown preset {preset!r}; allowed: {sorted(PRESETS)}")
        merged: dict[str, Any] = {}
        for layer in (PRESETS[preset], config):
            merged = _overlay(merged, layer)
        merged["preset"] = preset
        return cls(**merged)

    def replace(self, **changes: Any) -> EnvConfig:
        """A validated copy with some keys changed (alternatives handled as in from_kwargs)."""
        unknown = sorted(set(changes) - set(self.allowed_keys()))
        if unknown:
            raise TypeError(f"unknown config key(s) {unknown}; allowed: {self.allowed_keys()}")
        current = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        return EnvConfig(**_overlay(current, changes))

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python (YAML/JSON-friendly) keys; ``EnvConfig.from_kwargs(**d)`` rebuilds it."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, CommGraph):
                v = v.adjacency.tolist()
            elif isinstance(v, DepthSchedule):
                v = v.depths[0] if len(v.times) == 1 else [list(p) for p in zip(v.times, v.depths)]
            elif isinstance(v, RewardWeights):
                v = v.as_dict()
            elif f.name == "vehicle":
                v = [_vehicle_to_plain(s) for s in v] if isinstance(v, tuple) else _vehicle_to_plain(v)
            elif isinstance(v, tuple):
                v = list(v)
            out[f.name] = v
        return out


def _overlay(base: dict[str, Any], layer: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for a, b in _ALTERNATIVES:
        if a in layer and b not in layer:
            out[b] = None
        elif b in layer and a not in layer:
            out[a] = None
    out.update(layer)
    return out


def _vehicle(spec: object) -> str | Vehicle:
    if isinstance(spec, Vehicle):
        return spec
    if isinstance(spec, Mapping):
        try:
            return Vehicle(**dict(spec))
        except TypeError as exc:
            raise TypeError(f"vehicle: invalid Vehicle fields ({exc})") from exc
    if isinstance(spec, str) and spec in VEHICLE_PRESETS:
        return spec
    raise ValueError(
        f"vehicle: unknown preset {spec!r}; allowed: {sorted(VEHICLE_PRESETS)} or a Vehicle"
    )


def _vehicle_to_plain(spec: str | Vehicle) -> str | dict[str, Any]:
    if isinstance(spec, str):
        return spec
    return {f.name: getattr(spec, f.name) for f in dataclasses.fields(spec)}
