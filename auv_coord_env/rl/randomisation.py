"""Domain randomisation for training one fleet policy on any graph and under faults.

:class:`DomainRandomisation` describes the distribution (``configs/dr_fleet.yaml``);
:meth:`DomainRandomisation.draw` draws one episode's :class:`~auv_coord_env.envs.config.EnvConfig`
from the given generator - the training's one random stream, so that a seed reproduces
the sequence of scenarios.  Per draw, in this order: N in ``n_vehicles``; the graph
kind (``chain``, ``random_tree``, ``cycles``: a random tree with ``extra_edges`` more
follower links, which may close cycles) with its seed and number of leader links,
redrawn until no vehicle hears more than ``n_slots`` followers (so that the policy's
input has the same K everywhere); the desired-depth schedule (one of
``desired_depths``, uniformly); then, for each fault family in ``FAMILIES`` order,
whether it is on (``fault_probability``) and its magnitudes.  The initial depths are
not drawn here: the config's ``initial_depth_range`` makes the env draw them at every
reset, from the env's generator.

Nothing here imports torch.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from ..envs.config import EnvConfig

__all__ = ["FAMILIES", "GRAPH_KINDS", "DomainRandomisation"]

#: The fault families, in draw order, and the keys (ranges) each one takes.
FAMILIES: dict[str, tuple[str, ...]] = {
    "delay": ("delay_steps", "delay_jitter_steps"),
    "loss": ("loss_probability", "p_good_to_bad", "p_bad_to_good"),
    "outages": ("p_fail", "p_recover"),
    "current": ("north", "down"),
    "noise": ("depth_std", "pitch_std", "pitch_rate_std"),
    "mismatch": ("relative", "x_g"),
}
#: The graph kinds :meth:`DomainRandomisation.draw` chooses from.
GRAPH_KINDS = ("chain", "random_tree", "cycles")
_INT_KEYS = {"delay_steps", "delay_jitter_steps"}
_MAX_GRAPH_TRIES = 100


def _range(name: str, value: object, *, integer: bool = False, low: float = -math.inf
           ) -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ValueError(f"{name}: expected [low, high], got {value!r}")
    lo, hi = value
    for v in (lo, hi):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                or (integer and int(v) != v):
            raise ValueError(f"{name}: expected finite {'integers' if integer else 'numbers'}"
                             f", got {value!r}")
    if not low <= lo <= hi:
        raise ValueError(f"{name}: need {low:g} <= low <= high, got {value!r}")
    return (int(lo), int(hi)) if integer else (float(lo), float(hi))


@dataclass(frozen=True)
class DomainRandomisation:
    """The distribution of training scenarios (keys and meaning: ``configs/dr_fleet.yaml``).

    Ranges are ``(low, high)``, uniform (integers: both ends included);
    ``desired_depths``: the z_d schedules (config ``desired_depth`` values) drawn from;
    ``families``
    maps a name of :data:`FAMILIES` to its ranges (``mismatch``: two numbers, the
    relative error on M_uw, M_uq, M_uud and the x_G bound [m]); ``base``: config keys
    every drawn config gets.  Validated at construction (errors name the key).
    """

    n_vehicles: tuple[int, int] = (2, 10)
    graph_kinds: tuple[str, ...] = GRAPH_KINDS
    leader_links: tuple[int, int] = (1, 3)
    extra_edges: tuple[int, int] = (1, 6)
    n_slots: int = 3
    initial_depth_range: tuple[float, float] = (2.0, 38.0)
    fault_probability: float = 0.5
    desired_depths: tuple[Any, ...] = (20.0,)
    families: Mapping[str, Any] = field(default_factory=dict)
    base: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        setf = object.__setattr__
        setf(self, "n_vehicles", _range("n_vehicles", self.n_vehicles, integer=True, low=1))
        setf(self, "leader_links", _range("leader_links", self.leader_links, integer=True,
                                          low=1))
        setf(self, "extra_edges", _range("extra_edges", self.extra_edges, integer=True, low=0))
        setf(self, "initial_depth_range", _range("initial_depth_range",
                                                 self.initial_depth_range, low=0.0))
        kinds = tuple(self.graph_kinds)
        if not kinds or any(k not in GRAPH_KINDS for k in kinds):
            raise ValueError(f"graph_kinds: a non-empty list of {list(GRAPH_KINDS)}, got "
                             f"{self.graph_kinds!r}")
        setf(self, "graph_kinds", kinds)
        if isinstance(self.n_slots, bool) or not isinstance(self.n_slots, int) \
                or self.n_slots < 1:
            raise ValueError(f"n_slots: must be an integer >= 1, got {self.n_slots!r}")
        p = self.fault_probability
        if isinstance(p, bool) or not isinstance(p, (int, float)) or not 0.0 <= p <= 1.0:
            raise ValueError(f"fault_probability: must be in [0, 1], got {p!r}")
        fams: dict[str, dict[str, Any]] = {}
        for name, spec in dict(self.families).items():
            if name not in FAMILIES:
                raise ValueError(f"families: unknown family {name!r}; allowed: {list(FAMILIES)}")
            if not isinstance(spec, Mapping) or set(spec) != set(FAMILIES[name]):
                raise ValueError(f"families.{name}: expected the keys {list(FAMILIES[name])}, "
                                 f"got {spec!r}")
            if name == "mismatch":
                fams[name] = {k: _range(f"families.mismatch.{k}", [0.0, spec[k]], low=0.0)[1]
                              for k in FAMILIES[name]}
            else:
                fams[name] = {k: _range(f"families.{name}.{k}", spec[k],
                                        integer=k in _INT_KEYS,
                                        low=-math.inf if name == "current" else 0.0)
                              for k in FAMILIES[name]}
        setf(self, "families", fams)
        if not isinstance(self.desired_depths, (list, tuple)) or not self.desired_depths:
            raise ValueError(f"desired_depths: a non-empty list of schedules, got "
                             f"{self.desired_depths!r}")
        setf(self, "desired_depths", tuple(self.desired_depths))
        setf(self, "base", dict(self.base))
        self.draw(np.random.default_rng(0))  # a bad base key fails here, not in training

    @classmethod
    def from_yaml(cls, path: str | PathLike) -> DomainRandomisation:
        """Read ``path`` (the format of ``configs/dr_fleet.yaml``)."""
        import yaml

        data = yaml.safe_load(Path(path).read_text())
        if not isinstance(data, Mapping):
            raise ValueError(f"{path}: expected a mapping of keys")
        allowed = set(cls.__dataclass_fields__)
        unknown = sorted(set(data) - allowed)
        if unknown:
            raise ValueError(f"{path}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
        return cls(**data)

    # ------------------------------------------------------------------ drawing
    def draw(self, rng: np.random.Generator) -> EnvConfig:
        """One episode's config, every draw from ``rng`` (order: module docstring)."""
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
        n = int(rng.integers(self.n_vehicles[0], self.n_vehicles[1] + 1))
        graph: Any = None
        cfg: EnvConfig | None = None
        keys: dict[str, Any] = {
            **self.base, "n_vehicles": n, "n_slots": self.n_slots, "initial_depths": None,
            "initial_depth_range": list(self.initial_depth_range),
        }
        for _ in range(_MAX_GRAPH_TRIES):  # (the schedule is drawn after the graph)
            kind = self.graph_kinds[int(rng.integers(len(self.graph_kinds)))]
            if kind == "chain":
                graph = "chain"
            else:
                graph = {"preset": "random_tree", "seed": int(rng.integers(2**31)),
                         "leader_links": int(rng.integers(self.leader_links[0],
                                                          min(self.leader_links[1], n) + 1))}
                if kind == "cycles":
                    graph["extra_edges"] = int(rng.integers(self.extra_edges[0],
                                                            self.extra_edges[1] + 1))
            try:
                cfg = EnvConfig.from_kwargs(**keys, graph=graph)
                break
            except ValueError as exc:  # in-degree > n_slots (or no room for the extra links)
                if not str(exc).startswith(("n_slots", "graph")):
                    raise
        if cfg is None:
            raise RuntimeError(f"draw: no graph with in-degree <= n_slots={self.n_slots} in "
                               f"{_MAX_GRAPH_TRIES} tries")
        zd = self.desired_depths[int(rng.integers(len(self.desired_depths)))]
        faults = self._draw_faults(rng)
        return cfg.replace(desired_depth=zd, **faults)

    def _draw_faults(self, rng: np.random.Generator) -> dict[str, Any]:
        def u(name: str, key: str) -> Any:
            lo, hi = self.families[name][key]
            return int(rng.integers(lo, hi + 1)) if key in _INT_KEYS else float(rng.uniform(lo, hi))

        link: dict[str, Any] = {}
        topo: dict[str, Any] = {}
        dist: dict[str, Any] = {}
        out: dict[str, Any] = {}
        for name in FAMILIES:  # a fixed order: the same draws for the same seed
            if name not in self.families or not rng.random() < self.fault_probability:
                continue
            if name == "delay":
                link["delay_steps"] = u(name, "delay_steps")
                link["delay_jitter_steps"] = u(name, "delay_jitter_steps")
            elif name == "loss":
                link["loss_probability"] = u(name, "loss_probability")
                link["gilbert_elliott"] = {"p_good_to_bad": u(name, "p_good_to_bad"),
                                           "p_bad_to_good": u(name, "p_bad_to_good")}
            elif name == "outages":
                topo = {"p_fail": u(name, "p_fail"), "p_recover": u(name, "p_recover")}
            elif name == "current":
                dist["current"] = {"north": u(name, "north"), "down": u(name, "down")}
            elif name == "noise":
                dist["sensor_noise"] = {k: u(name, k) for k in FAMILIES["noise"]}
            else:  # mismatch: the env draws the plant within these bounds at every reset
                r = self.families[name]["relative"]
                out["model_mismatch"] = {"relative": {"M_uw": r, "M_uq": r, "M_uud": r},
                                         "x_g": self.families[name]["x_g"]}
        if link:
            out["link_faults"] = link
        if topo:
            out["topology"] = topo
        if dist:
            out["disturbances"] = dist
        return out

    def family_of(self, cfg: EnvConfig) -> dict[str, bool]:
        """Which families are on in a drawn config (for logging and tests)."""
        lf, d = cfg.link_faults, cfg.disturbances
        return {
            "delay": bool(lf.delay_steps or lf.delay_jitter_steps),
            "loss": bool(lf.loss_probability or lf.gilbert_elliott is not None),
            "outages": cfg.topology.p_fail > 0.0,
            "current": d.current.enabled,
            "noise": d.sensor_noise.enabled,
            "mismatch": cfg.model_mismatch.enabled,
        }
