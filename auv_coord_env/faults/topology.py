"""The configuration form of a switching topology, and its parser.

:class:`Topology` is what ``EnvConfig.topology`` holds: a hashable, comparable
description (absolute adjacencies) of a schedule of graphs and/or Markov link failures,
from which :meth:`Topology.schedule` builds the
:class:`~auv_coord_env.faults.network.TopologySchedule` that the network runs.
:meth:`Topology.from_spec` parses what a user or a scenario file writes: a list
``[[t, graph], ...]`` or a dict with ``schedule``, ``p_fail``, ``p_recover``,
``include_leader``, where a graph is a preset name, an adjacency, a graph dict
(:func:`~auv_coord_env.graph.adjacency_from_spec`) or edits ``{remove: ..., add: ...}``
of the base graph.  Nothing here imports the environment layer.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..graph import CommGraph, adjacency_from_spec, edge_list, make_graph, validate_adjacency
from ..validation import check_keys, finite, prefixed
from .network import TopologySchedule

__all__ = ["TOPOLOGY_KEYS", "Topology"]

#: Keys of a topology dict.
TOPOLOGY_KEYS = ("schedule", "p_fail", "p_recover", "include_leader")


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
    #: The topology as given (plain: preset names and edits of the base graph kept as
    #: written), which :meth:`EnvConfig.replace` resolves again for a new graph or N;
    #: None when built directly.  Not compared, not hashed.
    given: Any = field(default=None, compare=False, hash=False, repr=False)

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
            switches=tuple((t, np.array(a)) for t, a in self.switches), p_fail=self.p_fail,
            p_recover=self.p_recover, include_leader=self.include_leader,
        )

    @classmethod
    def from_spec(cls, spec: object, base: np.ndarray, n: int) -> Topology:
        """Parse ``spec`` (None, a Topology, a TopologySchedule, a list or a dict; see the
        module docstring) for ``n`` vehicles whose base graph has adjacency ``base``."""
        topo, given = _parse(spec, base, n)
        if isinstance(spec, Topology):  # an object is absolute: nothing to resolve again
            return topo if topo.given is None else dataclasses.replace(topo, given=None)
        object.__setattr__(topo, "given", given)
        return topo

    def to_dict(self) -> dict[str, Any]:
        """Plain form: the topology as given where known, else :meth:`as_dict`."""
        if isinstance(self.given, Mapping):
            return _plain_copy(self.given)
        return self.as_dict()

    def as_dict(self) -> dict[str, Any]:
        return {
            "schedule": [[t, [list(r) for r in a]] for t, a in self.switches],
            "p_fail": self.p_fail, "p_recover": self.p_recover,
            "include_leader": self.include_leader,
        }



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
        check_keys(name, spec, ("remove", "add"))
        adj = np.array(base, dtype=float)
        for i, j, _ in edge_list(f"{name}.remove", spec.get("remove", []), n):
            if adj[i, j] == 0.0:
                raise ValueError(f"{name}.remove: the base graph has no link [{i}, {j}] to remove")
            adj[i, j] = 0.0
        for i, j, w in edge_list(f"{name}.add", spec.get("add", []), n):
            adj[i, j] = w
    elif isinstance(spec, Mapping):
        adj = adjacency_from_spec(name, spec, n)
    else:
        try:
            adj = validate_adjacency(spec)  # type: ignore[arg-type]
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{name}: invalid adjacency ({exc})") from None
    if adj.shape != (n + 1, n + 1):
        raise ValueError(f"{name}: expected an ({n + 1}, {n + 1}) adjacency A* for "
                         f"n_vehicles={n}, got {adj.shape}")
    try:
        return validate_adjacency(adj)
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


def _parse(spec: object, base: np.ndarray, n: int) -> tuple[Topology, Any]:
    """The resolved Topology, and the spec to resolve it again from (EnvConfig.replace).

    That spec is None (no topology), the Topology itself (given as one: absolute
    graphs) or a plain dict of the :data:`TOPOLOGY_KEYS` whose schedule keeps the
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
    kw = dict(check_keys("topology", spec, TOPOLOGY_KEYS))
    sched = kw.pop("schedule", None) or []
    if isinstance(sched, (str, bytes)) or not isinstance(sched, Sequence):
        raise TypeError(f"topology.schedule: expected a list of [t_switch, graph], got {sched!r}")
    switches: list[tuple[float, _Adjacency]] = []
    given = []
    for k, entry in enumerate(sched):
        if isinstance(entry, (str, bytes)) or not isinstance(entry, Sequence) or len(entry) != 2:
            raise TypeError(
                f"topology.schedule[{k}]: expected [t_switch_s, graph], got {entry!r}"
            )
        t = finite(f"topology.schedule[{k}] t_switch", entry[0], low=0.0, unit="s")
        if switches and t <= switches[-1][0]:
            raise ValueError(
                f"topology.schedule[{k}]: switch times must be strictly increasing, got "
                f"{switches[-1][0]:g} then {t:g}"
            )
        adj = _schedule_graph(f"topology.schedule[{k}]", entry[1], base, n)
        switches.append((t, tuple(tuple(float(v) for v in row) for row in adj)))
        rel = _relative_graph(entry[1])
        given.append([t, adj.tolist() if rel is None else rel])
    try:
        topo = Topology(switches=tuple(switches), **kw)
    except (TypeError, ValueError) as exc:
        raise prefixed(exc, "topology") from None
    return topo, {"schedule": given, "p_fail": topo.p_fail, "p_recover": topo.p_recover,
                  "include_leader": topo.include_leader}
