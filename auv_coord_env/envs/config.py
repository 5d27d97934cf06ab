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
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from os import PathLike
from typing import Any

import numpy as np

from ..control.smc import MESSAGE_DIM
from ..dynamics.vehicle import VEHICLE_PRESETS, Vehicle, get_vehicle
from ..faults.disturbances import Disturbances
from ..faults.mismatch import HYDRODYNAMIC_FIELDS, ModelMismatch
from ..faults.network import GilbertElliott, LinkFaults, TopologySchedule
from ..graph import CommGraph, _validate_adjacency, make_graph
from ..sim.schedule import DepthSchedule

__all__ = ["FAULT_KEYS", "PRESETS", "RENDER_MODES", "REWARD_TERMS", "EnvConfig",
           "RewardWeights", "Topology"]

#: The config keys of the fault models (all off by default).
FAULT_KEYS = ("link_faults", "topology", "disturbances", "model_mismatch")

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


_Adjacency = tuple[tuple[float, ...], ...]


@dataclass(frozen=True)
class Topology:
    """Switching topology of an environment: a schedule of graphs and/or Markov link failures.

    The hashable, comparable config form of
    :class:`~auv_coord_env.faults.network.TopologySchedule` (which compares by
    identity); :meth:`schedule` builds that.  Semantics: the module docstring
    of :mod:`auv_coord_env.faults.network` (item 1).

    switches: ``((t_switch [s], A*), ...)``, times finite, >= 0, strictly
        increasing; ``A*`` an ``(N+1, N+1)`` adjacency as nested tuples (it may
        leave vehicles without a path from v0).  The config's ``graph`` is active
        before the first switch, graph g for ``t >= t_switch``.
    p_fail, p_recover [1/step]: per-step failure / recovery probability of every
        edge (``p_fail = 0``: no Markov failures).
    include_leader: whether links from v0 fail in the Markov model too.

    In a config, ``topology`` also takes a list ``[[t, graph], ...]`` (a
    schedule) or a dict with keys ``schedule``, ``p_fail``, ``p_recover``,
    ``include_leader``; a graph is a preset name, an adjacency, or a dict
    ``{preset: ..., seed: ...}``, ``{edges: [[i, j], ...]}`` or
    ``{remove: [[i, j], ...], add: [[i, j], ...]}`` (edits of the base graph;
    ``[i, j]``: vehicle i hears node j, 0 = v0).  The config also keeps that form,
    so :meth:`EnvConfig.replace` resolves names and edits again for a new
    ``graph`` or ``n_vehicles``.
    """

    switches: tuple[tuple[float, _Adjacency], ...] = ()
    p_fail: float = 0.0
    p_recover: float = 1.0
    include_leader: bool = False

    def __post_init__(self) -> None:
        entries = []
        for t, adj in self.switches:
            a = np.asarray(adj, dtype=float)
            entries.append((float(t), tuple(tuple(float(v) for v in row) for row in a)))
        object.__setattr__(self, "switches", tuple(entries))
        sched = self.schedule()  # validates times, graphs and probabilities
        object.__setattr__(self, "p_fail", sched.p_fail)
        object.__setattr__(self, "p_recover", sched.p_recover)
        object.__setattr__(self, "include_leader", sched.include_leader)

    @property
    def enabled(self) -> bool:
        """True when the topology can change (a schedule or Markov failures)."""
        return bool(self.switches) or self.p_fail > 0.0

    def schedule(self) -> TopologySchedule:
        """The :class:`~auv_coord_env.faults.network.TopologySchedule` for the Network."""
        return TopologySchedule(
            switches=[(t, np.array(a)) for t, a in self.switches], p_fail=self.p_fail,
            p_recover=self.p_recover, include_leader=self.include_leader,
        )

    def as_dict(self) -> dict[str, Any]:
        return {
            "schedule": [[t, [list(r) for r in a]] for t, a in self.switches],
            "p_fail": self.p_fail, "p_recover": self.p_recover,
            "include_leader": self.include_leader,
        }


_TOPOLOGY_KEYS = ("schedule", "p_fail", "p_recover", "include_leader")
_LINK_FAULT_KEYS = tuple(f.name for f in dataclasses.fields(LinkFaults))
_GE_KEYS = tuple(f.name for f in dataclasses.fields(GilbertElliott))
_MISMATCH_KEYS = ("relative", "uniform", "x_g", "z_g", "buoyancy")
_GRAPH_DICT_KEYS = ("preset", "seed", "extra_edges", "leader_links", "edges")


def _prefixed(exc: Exception, prefix: str) -> Exception:
    """``exc`` as the same type with ``prefix`` in front: ``"x: ..."`` becomes ``"prefix.x: ..."``."""
    msg = str(exc)
    if re.match(r"^[\w\[\]'.]+:", msg):
        return type(exc)(f"{prefix}.{msg}")
    return type(exc)(f"{prefix}: {msg}")


def _keys_check(name: str, spec: object, allowed: Sequence[str]) -> Mapping[str, Any]:
    if not isinstance(spec, Mapping):
        raise TypeError(f"{name}: expected a dict with keys {list(allowed)}, got {spec!r}")
    unknown = sorted(str(k) for k in set(spec) - set(allowed))
    if unknown:
        raise TypeError(f"{name}: unknown key(s) {unknown}; allowed: {list(allowed)}")
    return spec


def _link_faults(spec: object) -> LinkFaults:
    if spec is None:
        return LinkFaults()
    if isinstance(spec, LinkFaults):
        return spec
    kw = dict(_keys_check("link_faults", spec, _LINK_FAULT_KEYS))
    ge = kw.get("gilbert_elliott")
    if isinstance(ge, Mapping):
        _keys_check("link_faults.gilbert_elliott", ge, _GE_KEYS)
        missing = [k for k in ("p_good_to_bad", "p_bad_to_good") if k not in ge]
        if missing:
            raise TypeError(
                f"link_faults.gilbert_elliott: missing key(s) {missing} (required: "
                f"p_good_to_bad, p_bad_to_good; optional: loss_in_good, loss_in_bad)"
            )
        try:
            kw["gilbert_elliott"] = GilbertElliott(**ge)
        except (TypeError, ValueError) as exc:
            raise _prefixed(exc, "link_faults.gilbert_elliott") from None
    if "max_age" in kw and kw["max_age"] is None:
        kw["max_age"] = math.inf
    try:
        return LinkFaults(**kw)
    except (TypeError, ValueError) as exc:
        raise _prefixed(exc, "link_faults") from None


def _disturbances(spec: object) -> Disturbances:
    if spec is None:
        return Disturbances()
    if isinstance(spec, Disturbances):
        return spec
    if not isinstance(spec, Mapping):
        raise TypeError(f"disturbances: expected a dict of components, got {spec!r}")
    for name, sub in spec.items():  # one component at a time: errors name it
        try:
            Disturbances.from_dict({name: sub})
        except (TypeError, ValueError) as exc:
            msg = str(exc)
            if msg.startswith("disturbances"):
                raise type(exc)(msg) from None
            raise _prefixed(exc, f"disturbances.{name}" if not msg.startswith(f"{name}:")
                            else "disturbances") from None
    return Disturbances.from_dict(spec)


def _model_mismatch(spec: object) -> ModelMismatch:
    if spec is None:
        return ModelMismatch()
    if isinstance(spec, ModelMismatch):
        return spec
    kw = dict(_keys_check("model_mismatch", spec, _MISMATCH_KEYS))
    rel = kw.pop("relative", None)
    rel = {} if rel is None else rel
    if not isinstance(rel, Mapping):
        raise TypeError(
            f"model_mismatch.relative: expected a dict {{Vehicle field: bound in [0, 1)}}, "
            f"got {rel!r}"
        )
    rel = dict(rel)
    if "uniform" in kw:  # shorthand: one bound for every lumped hydrodynamic derivative
        r = kw.pop("uniform")
        for name in HYDRODYNAMIC_FIELDS:
            rel.setdefault(name, r)
    try:
        return ModelMismatch(relative=rel, **kw)
    except (TypeError, ValueError) as exc:
        raise _prefixed(exc, "model_mismatch") from None


def _edge_list(name: str, edges: object, n: int) -> list[tuple[int, int, float]]:
    if isinstance(edges, (str, bytes)) or not isinstance(edges, Sequence):
        raise TypeError(f"{name}: expected a list of [i, j] (vehicle i hears node j), got {edges!r}")
    out = []
    for k, e in enumerate(edges):
        ok = isinstance(e, Sequence) and not isinstance(e, str) and len(e) in (2, 3)
        if ok:
            i, j = e[0], e[1]
            ok = all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in (i, j))
        if not ok or not (1 <= i <= n and 0 <= j <= n and i != j):
            raise ValueError(
                f"{name}[{k}]: expected [i, j] or [i, j, weight] with vehicle i in [1, {n}] "
                f"hearing node j in [0, {n}] (0 = v0), j != i; got {e!r}"
            )
        w = _finite(f"{name}[{k}] weight", e[2], low=0.0) if len(e) == 3 else 1.0
        out.append((int(i), int(j), w))
    return out


def _graph_from_dict(name: str, spec: Mapping, n: int) -> np.ndarray:
    """Adjacency A* from ``{preset: ..., seed, extra_edges, leader_links}`` or ``{edges: ...}``."""
    _keys_check(name, spec, _GRAPH_DICT_KEYS)
    if "edges" in spec:
        if len(spec) != 1:
            raise TypeError(f"{name}: 'edges' takes no other key, got {sorted(spec)}")
        adj = np.zeros((n + 1, n + 1))
        for i, j, w in _edge_list(f"{name}.edges", spec["edges"], n):
            adj[i, j] = w
        return adj
    if "preset" not in spec:
        raise TypeError(f"{name}: a graph dict needs 'preset' or 'edges', got {dict(spec)!r}")
    opts = {k: spec[k] for k in ("extra_edges", "leader_links") if k in spec}
    try:
        return make_graph(spec["preset"], n, rng=spec.get("seed"), **opts).adjacency
    except (TypeError, ValueError) as exc:
        raise type(exc)(f"{name}: {exc}") from None


def _schedule_graph(name: str, spec: object, base: np.ndarray, n: int) -> np.ndarray:
    """A schedule entry's graph: name, adjacency, graph dict or edits of the base graph."""
    if isinstance(spec, CommGraph):
        adj = spec.adjacency
    elif isinstance(spec, str):
        try:
            adj = make_graph(spec, n).adjacency
        except (TypeError, ValueError) as exc:
            raise type(exc)(f"{name}: {exc}") from None
    elif isinstance(spec, Mapping) and ({"remove", "add"} & set(spec)):
        _keys_check(name, spec, ("remove", "add"))
        adj = np.array(base, dtype=float)
        for i, j, _ in _edge_list(f"{name}.remove", spec.get("remove", []), n):
            if adj[i, j] == 0.0:
                raise ValueError(f"{name}.remove: the base graph has no link [{i}, {j}] to remove")
            adj[i, j] = 0.0
        for i, j, w in _edge_list(f"{name}.add", spec.get("add", []), n):
            adj[i, j] = w
    elif isinstance(spec, Mapping):
        adj = _graph_from_dict(name, spec, n)
    else:
        try:
            adj = _validate_adjacency(spec)  # type: ignore[arg-type]
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{name}: invalid adjacency ({exc})") from None
    if adj.shape != (n + 1, n + 1):
        raise ValueError(f"{name}: expected an ({n + 1}, {n + 1}) adjacency A* for "
                         f"n_vehicles={n}, got {adj.shape}")
    try:
        return _validate_adjacency(adj)
    except ValueError as exc:
        raise ValueError(f"{name}: {exc}") from None


def _is_plain(value: object) -> bool:
    """True when ``value`` is plain Python (str, number, bool, None, lists and dicts of them)."""
    if value is None or isinstance(value, (str, bool, int, float, np.integer, np.floating)):
        return True
    if isinstance(value, Mapping):
        return all(isinstance(k, str) and _is_plain(v) for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return all(_is_plain(v) for v in value)
    return False


def _plain_copy(value: Any) -> Any:
    """A deep copy of a plain value (:func:`_is_plain`) as lists, dicts and Python scalars."""
    if isinstance(value, Mapping):
        return {k: _plain_copy(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain_copy(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _relative_graph(spec: object) -> Any:
    """The plain form of a schedule graph that depends on the base graph or on N, else None.

    Relative: a preset name, a ``{preset: ...}`` dict (int or no seed) and the
    edits ``{remove: ..., add: ...}``.  An adjacency, a CommGraph, ``{edges: ...}``
    or a dict seeded by a Generator is absolute (it is kept as its matrix).
    """
    if isinstance(spec, str) or (isinstance(spec, Mapping) and "edges" not in spec):
        return _plain_copy(spec) if _is_plain(spec) else None
    return None


def _topology(spec: object, base: np.ndarray, n: int) -> tuple[Topology, Any]:
    """The resolved Topology, and the spec to resolve it again from (EnvConfig.replace).

    That spec is None (no topology), the Topology itself (given as one: absolute
    graphs) or a plain dict of the :data:`_TOPOLOGY_KEYS` whose schedule keeps the
    relative graphs (:func:`_relative_graph`) as given and the others as matrices.
    """
    if spec is None:
        return Topology(), None
    if isinstance(spec, Topology):
        for k, (_, a) in enumerate(spec.switches):
            if np.shape(a) != (n + 1, n + 1):
                raise ValueError(
                    f"topology.schedule[{k}]: expected an ({n + 1}, {n + 1}) adjacency for "
                    f"n_vehicles={n}, got {np.shape(a)} (a Topology holds absolute graphs; "
                    f"give topology again, as a list or dict, for this N)"
                )
        return spec, spec
    if isinstance(spec, TopologySchedule):
        spec = {"schedule": [[t, a] for t, a in spec.switches], "p_fail": spec.p_fail,
                "p_recover": spec.p_recover, "include_leader": spec.include_leader}
    if isinstance(spec, Sequence) and not isinstance(spec, (str, bytes)):
        spec = {"schedule": spec}
    kw = dict(_keys_check("topology", spec, _TOPOLOGY_KEYS))
    sched = kw.pop("schedule", None) or []
    if isinstance(sched, (str, bytes)) or not isinstance(sched, Sequence):
        raise TypeError(f"topology.schedule: expected a list of [t_switch, graph], got {sched!r}")
    switches = []
    given = []
    for k, entry in enumerate(sched):
        if isinstance(entry, (str, bytes)) or not isinstance(entry, Sequence) or len(entry) != 2:
            raise TypeError(
                f"topology.schedule[{k}]: expected [t_switch_s, graph], got {entry!r}"
            )
        t = _finite(f"topology.schedule[{k}] t_switch", entry[0], low=0.0, unit="s")
        if switches and t <= switches[-1][0]:
            raise ValueError(
                f"topology.schedule[{k}]: switch times must be strictly increasing, got "
                f"{switches[-1][0]:g} then {t:g}"
            )
        adj = _schedule_graph(f"topology.schedule[{k}]", entry[1], base, n)
        switches.append((t, adj))
        rel = _relative_graph(entry[1])
        given.append([t, adj.tolist() if rel is None else rel])
    try:
        topo = Topology(switches=tuple(switches), **kw)
    except (TypeError, ValueError) as exc:
        raise _prefixed(exc, "topology") from None
    return topo, {"schedule": given, "p_fail": topo.p_fail, "p_recover": topo.p_recover,
                  "include_leader": topo.include_leader}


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
    # faults (all off by default; docs/scenarios.md)
    link_faults: LinkFaults | Mapping | None = field(default_factory=LinkFaults)
    topology: Topology | Mapping | Sequence | None = field(default_factory=Topology)
    disturbances: Disturbances | Mapping | None = field(default_factory=Disturbances)
    model_mismatch: ModelMismatch | Mapping | None = field(default_factory=ModelMismatch)
    # the scenario file applied (provenance only: its keys are already in the fields above)
    scenario: str | None = field(default=None, compare=False)

    # --------------------------------------------------------------- validation
    def __post_init__(self) -> None:
        setf = object.__setattr__  # frozen: store the normalised values once
        if self.preset not in PRESETS:
            raise ValueError(f"preset: unknown preset {self.preset!r}; allowed: {sorted(PRESETS)}")
        n = _integer("n_vehicles", self.n_vehicles, low=1)
        setf(self, "n_vehicles", n)

        # graph: a name stays a name (readable to_dict); an array or a graph dict
        # ({preset: random_tree, seed: 3, extra_edges: 4} or {edges: [[i, j], ...]})
        # becomes a CommGraph
        if isinstance(self.graph, Mapping):
            adj = _graph_from_dict("graph", self.graph, n)
            try:
                setf(self, "graph", CommGraph(adj))
            except ValueError as exc:
                raise ValueError(f"graph: {exc}") from None
        elif not isinstance(self.graph, (str, CommGraph)):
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
        zd = np.asarray(self.desired_depth.depths)  # type: ignore[union-attr]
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

        # faults
        setf(self, "link_faults", _link_faults(self.link_faults))
        topo, given = _topology(self.topology, g.adjacency, n)
        setf(self, "topology", topo)
        # not a field (no effect on ==, hash, repr): what replace() resolves again
        setf(self, "_topology_spec", given)
        setf(self, "disturbances", _disturbances(self.disturbances))
        setf(self, "model_mismatch", _model_mismatch(self.model_mismatch))
        table = self.link_faults.link_delay_steps  # type: ignore[union-attr]
        if table is not None:
            if len(table) != n + 1:
                raise ValueError(
                    f"link_faults.link_delay_steps: expected an (N+1) x (N+1) = ({n + 1}, "
                    f"{n + 1}) table for the {n} vehicles (node 0 = v0), got {len(table)} rows"
                )
            if any(table[i][i] for i in range(n + 1)):
                raise ValueError("link_faults.link_delay_steps: the diagonal must be 0 (no "
                                 "vehicle sends to itself)")
        zg_bound = self.model_mismatch.z_g  # type: ignore[union-attr]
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
    def network_enabled(self) -> bool:
        """True when delivery needs the :class:`~auv_coord_env.faults.network.Network`.

        That is: a topology that changes, a delay, packet loss or a message
        period > 1.  The other LinkFaults fields (``max_age``, ``isolation``,
        ``initial_handshake``, ``staggered_phases``, ``leader_faults``) change
        nothing without those (the Network then equals ``SlotTable.deliver``).
        """
        f = self.link_faults
        return (self.topology.enabled or f.max_delay_steps > 0 or f.lossy  # type: ignore[union-attr]
                or f.message_period_steps > 1)  # type: ignore[union-attr]

    @property
    def faults_enabled(self) -> bool:
        """True when any fault model is on (else the env takes the ideal fast path)."""
        return (self.network_enabled or self.disturbances.enabled  # type: ignore[union-attr]
                or self.model_mismatch.enabled)  # type: ignore[union-attr]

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
        if config.get("scenario") is not None:
            layers.append(_scenario_keys(config["scenario"]))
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
        given = self._topology_given()
        current["topology"] = given  # the resolved one holds edits of the old base graph
        if changes.get("scenario") is not None:
            current = _overlay(current, _scenario_keys(changes["scenario"]))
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

    def _topology_given(self) -> Any:
        """``topology`` as given at construction (plain, see :func:`_topology`)."""
        # a config pickled before this attribute existed: its resolved Topology
        return self.__dict__.get("_topology_spec", self.topology)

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
            if isinstance(v, LinkFaults):
                v = _link_faults_to_plain(v)
            elif isinstance(v, Topology):
                given = self._topology_given()
                v = _plain_copy(given) if isinstance(given, Mapping) else v.as_dict()
            elif isinstance(v, Disturbances):
                v = v.to_dict()
            elif isinstance(v, ModelMismatch):
                v = {"relative": v.bounds, "x_g": v.x_g, "z_g": v.z_g, "buoyancy": v.buoyancy}
            elif isinstance(v, CommGraph):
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


def _scenario_keys(path: object) -> dict[str, Any]:
    from ..scenario import load_scenario  # scenario imports this module

    return dict(load_scenario(path).keys)


def _link_faults_to_plain(f: LinkFaults) -> dict[str, Any]:
    out = {k.name: getattr(f, k.name) for k in dataclasses.fields(f)}
    if out["link_delay_steps"] is not None:  # plain lists for YAML/JSON
        out["link_delay_steps"] = [list(row) for row in out["link_delay_steps"]]
    ge = out["gilbert_elliott"]
    if ge is not None:
        out["gilbert_elliott"] = {k.name: getattr(ge, k.name) for k in dataclasses.fields(ge)}
    return out


_VEHICLE_DICT_KEYS = ("preset", "replace", "scale")


def _vehicle(spec: object) -> str | Vehicle:
    if isinstance(spec, Vehicle):
        return spec
    if isinstance(spec, Mapping) and "preset" in spec:
        # {preset: remus100, scale: {field: factor}, replace: {field: value}}
        _keys_check("vehicle", spec, _VEHICLE_DICT_KEYS)
        v = get_vehicle(_vehicle(spec["preset"]))
        names = [f.name for f in dataclasses.fields(Vehicle)]
        scale = _keys_check("vehicle.scale", spec.get("scale") or {}, names)
        changes = dict(_keys_check("vehicle.replace", spec.get("replace") or {}, names))
        try:
            v = v.scaled(**scale) if scale else v
            if changes:
                changes.setdefault("name", f"{v.name}+modified")
                v = v.replace(**changes)
        except (TypeError, ValueError) as exc:
            raise _prefixed(exc, "vehicle") from None
        return v
    if isinstance(spec, Mapping):
        fields_ = dict(spec)
        fields_.setdefault("name", "custom")
        try:
            return Vehicle(**fields_)
        except TypeError as exc:
            raise TypeError(f"vehicle: invalid Vehicle fields ({exc})") from exc
        except ValueError as exc:
            raise _prefixed(exc, "vehicle") from None
    if isinstance(spec, str) and spec in VEHICLE_PRESETS:
        return spec
    raise ValueError(
        f"vehicle: unknown preset {spec!r}; allowed: {sorted(VEHICLE_PRESETS)} or a Vehicle"
    )


def _vehicle_to_plain(spec: str | Vehicle) -> str | dict[str, Any]:
    if isinstance(spec, str):
        return spec
    return {f.name: getattr(spec, f.name) for f in dataclasses.fields(spec)}
