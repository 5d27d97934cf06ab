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

``scenario`` (a YAML/JSON file, :mod:`auv_coord_env.scenario`) is a layer of its
own, applied between the preset and the keyword arguments: defaults, preset,
the file's keys, then the explicit keys (``docs/scenarios.md``).

Fault keys (all off by default; ``docs/scenarios.md`` has the full schema):
``link_faults`` (:class:`~auv_coord_env.faults.network.LinkFaults`),
``topology`` (:class:`Topology`: a switching schedule and/or Markov link
failures), ``disturbances``
(:class:`~auv_coord_env.faults.disturbances.Disturbances`) and
``model_mismatch`` (:class:`~auv_coord_env.faults.mismatch.ModelMismatch`).
Each takes the object itself, a plain dict of its fields (what a YAML file
holds) or None (all off); they are stored as the frozen objects, so a config
with explicit all-off fault dicts equals one without them.

Unknown keys raise ``TypeError`` naming them; bad values raise ``ValueError``
(``TypeError`` for a wrong type) naming the key, the value and what is allowed.
This module imports neither gymnasium nor pettingzoo.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from ..control.smc import MESSAGE_DIM
from ..dynamics.vehicle import (
    VEHICLE_PRESETS,
    Vehicle,
    get_vehicle,
    vehicle_from_spec,
    vehicle_to_spec,
)
from ..faults.disturbances import Disturbances
from ..faults.mismatch import ModelMismatch
from ..faults.network import LinkFaults
from ..faults.topology import Topology
from ..files import FORBIDDEN_KEYS, METADATA_KEYS, ScenarioFile, list_scenarios, read_scenario
from ..graph import CommGraph, adjacency_from_spec, make_graph
from ..sim.schedule import DepthSchedule
from ..validation import finite, integer, real
from .task import OBSERVATION_MEMORIES, REWARD_MODELS, RewardWeights

__all__ = ["ALTERNATIVE_KEYS", "FAULT_KEYS", "MAX_EPISODE_STEPS", "MAX_MESSAGE_DIM", "MAX_SLOTS",
           "MAX_SUBSTEPS", "MAX_VEHICLES", "OBSERVATION_KEYS", "PRESETS", "RENDER_MODES",
           "EnvConfig", "Scenario", "load_scenario"]

#: The config keys of the fault models (all off by default).
FAULT_KEYS = ("link_faults", "topology", "disturbances", "model_mismatch")
#: The config keys that fix the observation a policy was trained on and change nothing
#: of the physics: every evaluation of a trained policy (the run's own, the benchmark's)
#: applies the run's values of them to the scenario it flies.
OBSERVATION_KEYS = ("n_slots", "message_dim", "observation_memory")

#: Upper bounds of the sizes the config sets (the arrays they size are allocated up
#: front: the (2, E + 1) depth schedule, the dense (N+1, N+1) graph, the (B, N, obs_dim)
#: observations).  Far above any use, they turn an absurd value (``control_dt=1e-300``
#: with a 50 s episode, ``episode_steps=10**13``) into an error naming the key instead
#: of a MemoryError or a "maximum dimension" error from inside numpy.
MAX_EPISODE_STEPS = 10**7  # control steps per episode (the schedule holds 16 B per step)
MAX_VEHICLES = 10_000  # N (the graph is a dense (N+1)^2 matrix, inverted once)
MAX_SUBSTEPS = 10_000  # RK4 steps per control step
MAX_MESSAGE_DIM = 4096  # M floats per vehicle per step
MAX_SLOTS = MAX_VEHICLES  # K in-neighbour slots

#: Render modes every shell accepts (``None``: no rendering).
RENDER_MODES = ("rgb_array", "human")
#: Allowed ``dtype`` of the observation and action spaces (the physics is float64).
DTYPES = ("float32", "float64")

class _Presets(Mapping[str, Mapping[str, Any]]):
    """The named setups: name -> the environment keys of that shipped scenario file
    (``configs/scenarios/<name>.yaml``), read on first use.  The one registry of named
    setups: ``preset=NAME``, ``scenario=NAME`` and the benchmark all read these files."""

    def __init__(self) -> None:
        self._cache: dict[str, Mapping[str, Any]] = {}
        self._listed: tuple[str, ...] | None = None

    def __getitem__(self, name: str) -> Mapping[str, Any]:
        if name not in self._cache:
            if name not in self:
                raise KeyError(name)
            self._cache[name] = read_scenario(name).keys
        return self._cache[name]

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and name in self._names()

    def __iter__(self) -> Iterator[str]:
        return iter(self._names())

    def __len__(self) -> int:
        return len(self._names())

    def _names(self) -> tuple[str, ...]:
        if self._listed is None:  # the shipped files do not change while we run
            self._listed = tuple(list_scenarios())
        return self._listed


#: Named setups: every shipped scenario file, by name (``"paper"`` is also the default).
PRESETS: Mapping[str, Mapping[str, Any]] = _Presets()

# The dataclass defaults below are the paper's Section 5 (configs/scenarios/paper.yaml).
_PAPER = dict(PRESETS["paper"])
_PAPER["initial_depths"] = tuple(_PAPER["initial_depths"])

#: Pairs of alternative keys (see the module docstring): setting one in a layer clears
#: the other.
ALTERNATIVE_KEYS = (
    ("initial_depths", "initial_depth_range"),
    ("episode_steps", "episode_duration"),
)


def _at_most(name: str, value: int, high: int) -> int:
    """``value`` if <= ``high`` (a :data:`MAX_EPISODE_STEPS`-style size bound), else a
    ``ValueError`` naming ``name``."""
    if value > high:
        raise ValueError(f"{name}: must be at most {high} (a size bound of the config: the "
                         f"arrays it sizes are allocated up front), got {value!r}")
    return value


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
    # a vehicle preset name or a Vehicle, or one per vehicle
    vehicle: str | Vehicle | tuple[str | Vehicle, ...] = _PAPER["vehicle"]
    initial_depths: tuple[float, ...] | None = _PAPER["initial_depths"]  # [m], one per vehicle
    initial_depth_range: tuple[float, float] | None = None  # [m], [low, high) drawn per reset
    initial_speed: float | None = None  # [m/s] surge at reset; None: each vehicle's cruise speed
    initial_pitch: float = 0.0  # [rad] every vehicle's pitch at reset (w = q = 0)
    along_track_spacing: float = 20.0  # [m]; vehicle i starts at x = -(i-1) * spacing
    desired_depth: DepthSchedule = _PAPER["desired_depth"]  # [m] or [[t, z], ...] as given
    control_dt: float = _PAPER["control_dt"]  # [s] one env step
    substeps: int = _PAPER["substeps"]  # RK4 physics steps per control step
    episode_steps: int | None = None  # episode length [control steps], or:
    episode_duration: float | None = _PAPER["episode_duration"]  # [s]; steps = round(dur / dt)
    reward_weights: RewardWeights = field(default_factory=RewardWeights)
    depth_error_scale: float = 5.0  # [m] normalisation of the coordinated depth error
    pitch_error_scale: float = 0.05  # [rad] normalisation of the coordinated pitch error
    team_reward: float = 0.0  # r_i <- (1 - team) r_i + team * mean_j r_j
    # the depth cost (task.REWARD_MODELS): "saturating" (c(y) = y / (1 + y) of the squared
    # error over depth_error_scale) or "band" (task.band_cost: log + linear, not saturating,
    # at the scale depth_band_scale of the settling band)
    reward_model: str = "saturating"
    depth_band_scale: float = 0.2  # [m] the band cost's log scale (the 0.2 m settling band)
    # "none", "integral": one more observation float, the agent's integral of its
    # observed coordinated depth error (conditional integration; task.integrate_memory),
    # or "integral_lowpass": that and low-passes of the error (task.step_lowpass)
    observation_memory: str = "none"
    max_depth: float = 100.0  # [m] terminate when any z > max_depth
    max_pitch: float = math.radians(45.0)  # [rad] terminate when any |theta| > max_pitch
    message_dim: int = MESSAGE_DIM  # M floats broadcast per vehicle per step (0 allowed)
    # K in-neighbour slots per agent; None: the largest follower in-degree over every graph
    # the topology can take.  A fixed K gives every graph with in-degree <= K the same
    # observation size (topology-agnostic policies).
    n_slots: int | None = None
    render_mode: str | None = None  # None, "rgb_array" or "human"
    # what the shells return (the physics stays float64): the observation/action spaces'
    # dtype, and flat numeric infos (False) or the nested v0 form (True; docs/environments.md)
    dtype: str = "float32"  # "float32" or "float64"
    rich_infos: bool = False
    # faults (all off by default; docs/scenarios.md)
    link_faults: LinkFaults = field(default_factory=LinkFaults)
    topology: Topology = field(default_factory=Topology)
    disturbances: Disturbances = field(default_factory=Disturbances)
    model_mismatch: ModelMismatch = field(default_factory=ModelMismatch)
    # the scenario file applied (provenance only: its keys are already in the fields above)
    scenario: str | None = field(default=None, compare=False)

    # --------------------------------------------------------------- validation
    def __post_init__(self) -> None:
        setf = object.__setattr__  # frozen: store the normalised values once
        if self.preset not in PRESETS:
            raise ValueError(f"preset: unknown preset {self.preset!r}; allowed: {sorted(PRESETS)}")
        n = _at_most("n_vehicles", integer("n_vehicles", self.n_vehicles, low=1), MAX_VEHICLES)
        setf(self, "n_vehicles", n)

        # graph: a name stays a name (readable to_dict); an array or a graph dict
        # ({preset: random_tree, seed: 3, extra_edges: 4} or {edges: [[i, j], ...]})
        # becomes a CommGraph
        if isinstance(self.graph, Mapping):
            adj = adjacency_from_spec("graph", self.graph, n)
            try:
                setf(self, "graph", CommGraph(adj))
            except ValueError as exc:
                raise ValueError(f"graph: {exc}") from None
        elif not isinstance(self.graph, (str, CommGraph)):
            try:
                setf(self, "graph", CommGraph(self.graph))  # it checks the entries
            except (TypeError, ValueError) as exc:
                raise ValueError(f"graph: invalid adjacency matrix ({exc})") from exc
        if self.graph_seed is not None:
            integer("graph_seed", self.graph_seed, low=0)
        try:
            g = self.comm_graph
        except (TypeError, ValueError) as exc:
            raise ValueError(
                f"graph: {self.graph!r} is not valid for n_vehicles={n}: {exc}") from exc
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
            setf(self, "vehicle", tuple(vehicle_from_spec(s) for s in specs))
        else:
            setf(self, "vehicle", vehicle_from_spec(self.vehicle))

        # numbers
        setf(self, "control_dt", finite("control_dt", self.control_dt, low=0.0, low_open=True,
                                         unit="s"))
        setf(self, "substeps", _at_most("substeps", integer("substeps", self.substeps, low=1),
                                        MAX_SUBSTEPS))
        setf(self, "max_depth", finite("max_depth", self.max_depth, low=0.0, low_open=True,
                                        unit="m"))
        setf(self, "max_pitch", finite("max_pitch", self.max_pitch, low=0.0, low_open=True,
                                        high=math.pi, unit="rad"))
        setf(self, "depth_error_scale", finite("depth_error_scale", self.depth_error_scale,
                                                low=0.0, low_open=True, unit="m"))
        setf(self, "pitch_error_scale", finite("pitch_error_scale", self.pitch_error_scale,
                                                low=0.0, low_open=True, unit="rad"))
        setf(self, "team_reward", finite("team_reward", self.team_reward, low=0.0, high=1.0))
        if self.reward_model not in REWARD_MODELS:
            raise ValueError(f"reward_model: must be one of {list(REWARD_MODELS)}, got "
                             f"{self.reward_model!r}")
        setf(self, "depth_band_scale", finite("depth_band_scale", self.depth_band_scale,
                                               low=0.0, low_open=True, unit="m"))
        if self.observation_memory not in OBSERVATION_MEMORIES:
            raise ValueError(f"observation_memory: must be one of {list(OBSERVATION_MEMORIES)}, "
                             f"got {self.observation_memory!r}")
        setf(self, "along_track_spacing", finite("along_track_spacing",
                                                  self.along_track_spacing, low=0.0, unit="m"))
        if self.initial_speed is not None:
            setf(self, "initial_speed", finite("initial_speed", self.initial_speed, low=0.0,
                                                low_open=True, unit="m/s"))
        setf(self, "initial_pitch", finite("initial_pitch", self.initial_pitch,
                                           low=-math.pi / 2, high=math.pi / 2, unit="rad"))
        if abs(self.initial_pitch) >= self.max_pitch:
            raise ValueError(
                f"initial_pitch: must be inside (-max_pitch, max_pitch) = +/-{self.max_pitch:g} "
                f"rad (else the episode ends at once), got {self.initial_pitch!r}"
            )
        setf(self, "message_dim", _at_most("message_dim", integer("message_dim",
                                                                  self.message_dim, low=0),
                                           MAX_MESSAGE_DIM))
        setf(self, "reward_weights", RewardWeights.from_spec(self.reward_weights))
        try:
            dtype_name = np.dtype(self.dtype).name
        except TypeError:
            dtype_name = None
        if dtype_name not in DTYPES:
            raise ValueError(f"dtype: must be one of {list(DTYPES)}, got {self.dtype!r}")
        setf(self, "dtype", dtype_name)
        if not isinstance(self.rich_infos, (bool, np.bool_)):
            raise TypeError(f"rich_infos: must be True or False, got {self.rich_infos!r}")
        setf(self, "rich_infos", bool(self.rich_infos))
        if self.render_mode is not None and self.render_mode not in RENDER_MODES:
            raise ValueError(
                f"render_mode: must be None or one of {list(RENDER_MODES)}, got "
                f"{self.render_mode!r}"
            )

        # desired depth
        try:
            setf(self, "desired_depth", DepthSchedule.parse(self.desired_depth))
        except ValueError as exc:
            raise ValueError(f"desired_depth: invalid value {self.desired_depth!r}: {exc}") from exc
        zd = np.asarray(self.desired_depth.depths)
        if zd.min() < 0.0 or zd.max() > self.max_depth:
            raise ValueError(
                f"desired_depth: every depth must be in [0, max_depth={self.max_depth:g}] m "
                f"(z is positive down; above 0 is out of the water), got {zd.tolist()}"
            )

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
                finite(f"initial_depths[{k}]", z, low=0.0, high=self.max_depth, unit="m")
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
            setf(self, "episode_steps", _at_most("episode_steps",
                                                 integer("episode_steps", steps, low=1),
                                                 MAX_EPISODE_STEPS))
        else:
            d = finite("episode_duration", dur, low=0.0, low_open=True, unit="s")
            ratio = d / self.control_dt  # may overflow to inf (control_dt=1e-300)
            if ratio < 0.5:  # round(ratio) < 1
                raise ValueError(
                    f"episode_duration: must last at least one control step "
                    f"({self.control_dt:g} s), got {dur!r}"
                )
            if not ratio < MAX_EPISODE_STEPS + 0.5:
                raise ValueError(
                    f"episode_duration / control_dt: the episode would last {ratio:.3g} "
                    f"control steps (episode_duration={d:g} s, control_dt="
                    f"{self.control_dt:g} s), more than the {MAX_EPISODE_STEPS:.0e} allowed; "
                    f"use a larger control_dt or a shorter episode_duration")
            setf(self, "episode_duration", d)

        # faults
        setf(self, "link_faults", LinkFaults.from_spec(self.link_faults))
        setf(self, "topology", Topology.from_spec(self.topology, g.adjacency, n))
        setf(self, "disturbances", Disturbances.from_spec(self.disturbances))
        setf(self, "model_mismatch", ModelMismatch.from_spec(self.model_mismatch))
        needed = self.slots_needed
        if self.n_slots is not None:
            setf(self, "n_slots", _at_most("n_slots", integer("n_slots", self.n_slots, low=0),
                                           MAX_SLOTS))
            if self.n_slots < needed:
                raise ValueError(
                    f"n_slots: the graph (with its topology schedule) has a vehicle that hears "
                    f"{needed} follower vehicles, more than n_slots={self.n_slots}; use "
                    f"n_slots >= {needed} (or None: the graph's in-degree)")
        table = self.link_faults.link_delay_steps
        if table is not None:
            if len(table) != n + 1:
                raise ValueError(
                    f"link_faults.link_delay_steps: expected an (N+1) x (N+1) = ({n + 1}, "
                    f"{n + 1}) table for the {n} vehicles (node 0 = v0), got {len(table)} rows"
                )
            if any(table[i][i] for i in range(n + 1)):
                raise ValueError("link_faults.link_delay_steps: the diagonal must be 0 (no "
                                 "vehicle sends to itself)")
        zg_bound = self.model_mismatch.z_g
        if zg_bound > 0:  # the bound must keep every drawn vehicle bottom-heavy
            margin = min(v.z_g - v.z_b for v in self.vehicles)
            if zg_bound >= margin:
                raise ValueError(
                    f"model_mismatch.z_g: must be < z_g - z_b = {margin:g} m of the fleet's "
                    f"vehicles (a drawn vehicle must stay bottom-heavy), got {zg_bound:g} m"
                )
        if self.scenario is not None:
            if not isinstance(self.scenario, (str, PathLike)):
                raise TypeError(f"scenario: expected a file path, got {self.scenario!r}")
            setf(self, "scenario", str(self.scenario))

    @staticmethod
    def _sequence(name: str, value: object) -> tuple[float, ...]:
        if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
            raise TypeError(f"{name}: expected a list of numbers, got {value!r}")
        return tuple(real(f"{name}[{k}]", v) for k, v in enumerate(value))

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
    def slots_needed(self) -> int:
        """The largest number of follower in-neighbours of a vehicle over the base graph
        and every graph of the topology schedule (what ``n_slots`` must hold)."""
        union = np.array(self.comm_graph.adjacency)
        for _, adj in self.topology.switches:
            union = np.maximum(union, np.asarray(adj))
        return int(np.count_nonzero(union[1:, 1:] > 0.0, axis=1).max())

    @property
    def vehicles(self) -> tuple[Vehicle, ...]:
        """One :class:`Vehicle` per vehicle, shape (N,)."""
        if isinstance(self.vehicle, tuple):
            return tuple(get_vehicle(v) for v in self.vehicle)
        return (get_vehicle(self.vehicle),) * self.n_vehicles

    @property
    def network_enabled(self) -> bool:
        """True when delivery needs the :class:`~auv_coord_env.faults.network.Network`.

        That is: a topology that changes, a delay, packet loss or a message
        period > 1.  The other LinkFaults fields (``max_age``, ``isolation``,
        ``initial_handshake``, ``staggered_phases``, ``leader_faults``) change
        nothing without those (the Network then equals ``SlotTable.deliver``).
        """
        f = self.link_faults
        return (self.topology.enabled or f.max_delay_steps > 0 or f.lossy
                or f.message_period_steps > 1)

    @property
    def faults_enabled(self) -> bool:
        """True when any fault model is on (else the env takes the ideal fast path)."""
        return (self.network_enabled or self.disturbances.enabled
                or self.model_mismatch.enabled)

    @property
    def n_steps(self) -> int:
        """Episode length in control steps: ``episode_steps`` or round(duration / dt)."""
        if self.episode_steps is not None:
            return self.episode_steps
        duration = self.episode_duration
        assert duration is not None  # __post_init__ sets one of the two
        return round(duration / self.control_dt)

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
        """Defaults, then ``PRESETS[preset]`` (default ``"paper"``), then the keys of the
        file ``scenario`` (if given), then ``config``.

        Raises
        ------
        TypeError
            Unknown key(s), e.g. ``unknown config key(s) ['n_vehicle']; allowed: [...]``.
        ValueError
            Unknown preset or an invalid value (the message names the key; for a
            bad scenario file also the file).
        """
        allowed = cls.allowed_keys()
        unknown = sorted(set(config) - set(allowed))
        if unknown:
            raise TypeError(f"unknown config key(s) {unknown}; allowed: {allowed}")
        preset = config.get("preset", "paper")
        if not isinstance(preset, str) or preset not in PRESETS:
            raise ValueError(f"preset: unknown preset {preset!r}; allowed: {sorted(PRESETS)}")
        layers: list[Mapping[str, Any]] = [PRESETS[preset]]
        config = dict(config)
        if config.get("scenario") is not None:
            keys, config["scenario"] = _scenario_keys(config["scenario"])
            layers.append(keys)
        layers.append(config)
        merged: dict[str, Any] = {}
        for layer in layers:
            merged = _overlay(merged, layer)
        merged["preset"] = preset
        return cls(**merged)

    def replace(self, **changes: Any) -> EnvConfig:
        """A validated copy with some keys changed (alternatives handled as in from_kwargs;
        a new ``scenario`` applies its file's keys before the other changes).

        Unless ``topology`` itself is changed (by ``changes`` or the new scenario),
        the topology *as given* is resolved again for the new config: a schedule's
        edits ``{remove: ..., add: ...}`` apply to the new ``graph`` and its preset
        names are built for the new ``n_vehicles``; an edit that no longer applies
        raises ``ValueError`` naming the entry (``topology.schedule[k].remove``).
        Adjacencies (and a :class:`Topology` given as an object) are absolute: kept
        as they are, and they must still be (N+1, N+1).
        """
        unknown = sorted(set(changes) - set(self.allowed_keys()))
        if unknown:
            raise TypeError(f"unknown config key(s) {unknown}; allowed: {self.allowed_keys()}")
        current = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        given = self.topology.given
        if given is not None:  # the resolved one holds edits of the old base graph
            current["topology"] = given
        changes = dict(changes)
        if changes.get("scenario") is not None:
            keys, changes["scenario"] = _scenario_keys(changes["scenario"])
            current = _overlay(current, keys)
        merged = _overlay(current, changes)
        try:
            return EnvConfig(**merged)
        except (TypeError, ValueError) as exc:
            if (isinstance(given, Mapping) and merged["topology"] is given
                    and str(exc).startswith("topology")):
                raise type(exc)(
                    f"{exc} [replace() resolves the unchanged topology again for the new graph "
                    f"and n_vehicles; pass topology=... to change it]"
                ) from None
            raise

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python (YAML/JSON-friendly) keys; ``EnvConfig.from_kwargs(**d)`` rebuilds it.

        ``scenario`` is left out: its keys are already resolved into the others, so
        the dict does not depend on the file.  ``topology`` keeps a schedule's preset
        names and edits of the base graph as given (like ``graph``, which stays a
        name), so the rebuilt config resolves them again in :meth:`replace` too.
        """
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name == "scenario":
                continue
            if isinstance(v, (LinkFaults, Topology, Disturbances, ModelMismatch)):
                v = v.to_dict()
            elif isinstance(v, CommGraph):
                v = v.adjacency.tolist()
            elif isinstance(v, DepthSchedule):
                v = v.depths[0] if len(v.times) == 1 else [list(p) for p in zip(v.times, v.depths)]
            elif isinstance(v, RewardWeights):
                v = v.as_dict()
            elif f.name == "vehicle":
                v = ([vehicle_to_spec(s) for s in v] if isinstance(v, tuple)
                     else vehicle_to_spec(v))
            elif isinstance(v, tuple):
                v = list(v)
            out[f.name] = v
        return out


def _overlay(base: dict[str, Any], layer: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for a, b in ALTERNATIVE_KEYS:
        if a in layer and b not in layer:
            out[b] = None
        elif b in layer and a not in layer:
            out[a] = None
    out.update(layer)
    return out


def _scenario_keys(spec: object) -> tuple[dict[str, Any], str]:
    """The environment keys of a scenario file (a path, a shipped name or a read
    :class:`~auv_coord_env.files.ScenarioFile`), validated on their own so that an error
    names the file; and the file's path."""
    sf = spec if isinstance(spec, ScenarioFile) else read_scenario(spec)  # type: ignore[arg-type]
    keys = dict(sf.keys)
    allowed = [k for k in EnvConfig.allowed_keys() if k not in FORBIDDEN_KEYS]
    unknown = sorted(str(k) for k in set(keys) - set(allowed))
    if unknown:
        raise TypeError(f"{sf.path}: unknown key(s) {unknown}; allowed: "
                        f"{allowed + list(METADATA_KEYS)}")
    try:
        EnvConfig(**_overlay(dict(PRESETS["paper"]), keys))
    except (TypeError, ValueError) as exc:
        raise type(exc)(f"{sf.path}: {exc}") from None
    return keys, str(sf.path)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario file: what :func:`~auv_coord_env.files.read_scenario` reads
    plus its configuration.

    ``path``, ``name``, ``description``, ``seed``, ``autopilot_model`` (the vehicle preset
    the scripted autopilots assume; None: the config's vehicle), ``keys`` (the file's
    environment keys as written, read-only) and ``config`` (``EnvConfig.from_kwargs(
    scenario=path)``, which records the file in ``config.scenario``).
    """

    path: Path
    name: str
    description: str
    seed: int | None
    autopilot_model: str | None
    keys: Mapping[str, Any] = field(repr=False)
    config: EnvConfig = field(repr=False)


def load_scenario(spec: str | PathLike) -> Scenario:
    """Read and validate a scenario file (YAML, or JSON for ``.json``).

    Parameters
    ----------
    spec
        A path, or the name of a shipped scenario (:func:`~auv_coord_env.files.list_scenarios`).

    Raises
    ------
    FileNotFoundError
        No such file.
    TypeError
        Unknown or misplaced key, or a value of the wrong type.
    ValueError
        A value out of range, or a file that is not valid UTF-8 / YAML / JSON or holds a
        duplicate key.  Every message starts with the file name and names the key.
    """
    sf = read_scenario(spec)
    if sf.autopilot_model is not None and sf.autopilot_model not in VEHICLE_PRESETS:
        raise ValueError(f"{sf.path}: autopilot_model: unknown vehicle preset "
                         f"{sf.autopilot_model!r}; allowed: {sorted(VEHICLE_PRESETS)}")
    config = EnvConfig.from_kwargs(scenario=sf)
    return Scenario(path=sf.path, name=sf.name, description=sf.description, seed=sf.seed,
                    autopilot_model=sf.autopilot_model, keys=sf.keys, config=config)
