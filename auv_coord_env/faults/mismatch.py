"""Model mismatch / domain randomisation: per-vehicle plants drawn around a nominal vehicle.

:class:`ModelMismatch` draws, for each of ``shape = (B, N)`` vehicles, a
:class:`~auv_coord_env.dynamics.vehicle.Vehicle` whose fields deviate from the
nominal one uniformly within bounds::

    field = nominal * (1 + U(-r, r))      relative bound r in [0, 1), any real field
    field = nominal + U(-a, a)            absolute bound a >= 0, for x_g, z_g [m], buoyancy [N]

``coefficients(mismatch.sample(vehicle, rng, (B, N)))`` then gives per-vehicle
plants, while the controllers keep the nominal model (that gap is the paper's
"model uncertainty", Section 4, and the domain randomisation for RL).

Notes
-----
* A relative bound below 1 keeps every coefficient's sign (drag stays drag, the
  rudder keeps M_delta < 0).  A field whose nominal value is 0 (e.g. the paper
  vehicle's Z_ww, x_g) is not moved by a relative bound: use an absolute one.
* Fields are drawn independently.  ``weight`` and ``mass`` are separate fields:
  to perturb the net buoyancy keep them and bound ``buoyancy`` instead.
* Every draw uses the generator passed to :meth:`ModelMismatch.sample`: one
  ``rng.uniform(-1, 1, shape)`` per field with a non-zero bound, relative
  fields first, then the absolute ones, each in sorted name order.  Zero bounds
  draw nothing and return the nominal vehicle.
* Each drawn vehicle is validated by :class:`Vehicle` (positive mass, positive
  definite mass matrix, ...); a draw that fails raises ``ValueError`` naming the
  field at fault and asking for smaller bounds.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..dynamics.vehicle import Vehicle
from ..streams import Streams, as_streams, is_streams
from ..validation import check_keys, prefixed

__all__ = [
    "ADDED_MASS_FIELDS",
    "HYDRODYNAMIC_FIELDS",
    "RELATIVE_FIELDS",
    "ModelMismatch",
]

#: Lumped hydrodynamic derivatives of the plant (surge drag, heave, pitch).
HYDRODYNAMIC_FIELDS = (
    "X_uu", "X_wq",
    "Z_uw", "Z_uq", "Z_uud", "Z_ww", "Z_qq",
    "M_uw", "M_uq", "M_uud", "M_ww", "M_qq",
)
#: Added-mass derivatives (enter the mass matrix).
ADDED_MASS_FIELDS = ("X_udot", "Z_wdot", "Z_qdot", "M_wdot", "M_qdot")
#: Every real-valued Vehicle field that may take a relative bound.
RELATIVE_FIELDS = tuple(
    f.name for f in dataclasses.fields(Vehicle) if f.name not in ("name", "notes")
)
_ABSOLUTE_FIELDS = ("x_g", "z_g", "buoyancy")
#: Keys of a model-mismatch dict (:meth:`ModelMismatch.from_spec`).
SPEC_KEYS = ("relative", "uniform", *_ABSOLUTE_FIELDS)


def _bound(name: str, value: object, hi: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name}: bound must be a real number, got {type(value).__name__}")
    v = float(value)
    if not (math.isfinite(v) and 0.0 <= v < hi):
        raise ValueError(f"{name}: bound must be finite and in [0, {hi:g}), got {value!r}")
    return v


@dataclass(frozen=True)
class ModelMismatch:
    """Uniform bounds on the vehicle parameters; all zero (no mismatch) by default.

    Parameters
    ----------
    relative
        ``{field: r}`` relative bounds, r in [0, 1): the field is drawn in
        ``nominal * [1 - r, 1 + r]``.  Keys: any real :class:`Vehicle` field
        (:data:`RELATIVE_FIELDS`), e.g. ``{"M_uw": 0.2, "M_uq": 0.2, "M_uud": 0.2}``;
        an unknown key raises ``TypeError`` naming it, a bound outside [0, 1)
        ``ValueError``.
        Stored as a sorted tuple of ``(field, r)`` pairs (hashable, immutable).
    x_g, z_g
        Absolute bounds [m] on the centre of gravity (x_g ahead of, z_g below
        the centre of buoyancy), in [0, 1e3); at :meth:`sample`, ``z_g`` must
        also be below the nominal ``z_g - z_b`` (a drawn vehicle stays
        bottom-heavy), else ``ValueError``.
    buoyancy
        Absolute bound [N] on the buoyancy, in [0, 1e9).
    """

    # Holds the normalised sorted pairs; a mapping {field: bound} is accepted and converted.
    relative: tuple[tuple[str, float], ...] = field(default=())
    x_g: float = 0.0  # [m]
    z_g: float = 0.0  # [m]
    buoyancy: float = 0.0  # [N]

    def __post_init__(self) -> None:
        rel: object = self.relative
        items: list[tuple[object, object]]
        if isinstance(rel, Mapping):
            items = list(rel.items())
        elif isinstance(rel, (tuple, list)) and all(
            isinstance(p, (tuple, list)) and len(p) == 2 for p in rel
        ):
            items = [(p[0], p[1]) for p in rel]
        else:
            raise TypeError(
                f"relative: expected a mapping {{field: bound}}, got {type(rel).__name__}"
            )
        names = [k for k, _ in items]
        unknown = sorted({str(k) for k in names} - set(RELATIVE_FIELDS))
        if unknown or not all(isinstance(k, str) for k in names):
            raise TypeError(
                f"relative: unknown Vehicle field(s) {unknown}; allowed: {list(RELATIVE_FIELDS)}"
            )
        if len(set(names)) != len(names):
            raise ValueError(f"relative: duplicate field names in {names}")
        pairs = tuple(sorted((k, _bound(f"relative[{k!r}]", v, 1.0)) for k, v in items))
        object.__setattr__(self, "relative", pairs)
        object.__setattr__(self, "x_g", _bound("x_g", self.x_g, 1e3))
        object.__setattr__(self, "z_g", _bound("z_g", self.z_g, 1e3))
        object.__setattr__(self, "buoyancy", _bound("buoyancy", self.buoyancy, 1e9))

    @classmethod
    def uniform(cls, bound: float, fields: tuple[str, ...] = HYDRODYNAMIC_FIELDS,
                **absolute: float) -> ModelMismatch:
        """The same relative ``bound`` on every field of ``fields`` (default: the
        lumped hydrodynamic derivatives), plus absolute bounds ``x_g``, ``z_g``,
        ``buoyancy`` as keywords.  Unknown keywords raise ``TypeError``."""
        bad = sorted(set(absolute) - set(_ABSOLUTE_FIELDS))
        if bad:
            raise TypeError(
                f"ModelMismatch.uniform: unknown keyword(s) {bad}; "
                f"allowed: {list(_ABSOLUTE_FIELDS)}"
            )
        return cls(relative=tuple((f, bound) for f in fields), **absolute)

    @classmethod
    def from_spec(cls, spec: object) -> ModelMismatch:
        """A ModelMismatch, None (no mismatch) or a dict with keys ``relative`` (``{field:
        bound}``), ``uniform`` (one bound for every lumped hydrodynamic derivative not in
        ``relative``), ``x_g``, ``z_g``, ``buoyancy``; errors name ``model_mismatch.<key>``."""
        if spec is None:
            return cls()
        if isinstance(spec, ModelMismatch):
            return spec
        kw = dict(check_keys("model_mismatch", spec, SPEC_KEYS))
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
            return cls(relative=tuple(rel.items()), **kw)
        except (TypeError, ValueError) as exc:
            raise prefixed(exc, "model_mismatch") from None

    def to_dict(self) -> dict[str, object]:
        """Plain-Python form; :meth:`from_spec` rebuilds it."""
        return {"relative": self.bounds, "x_g": self.x_g, "z_g": self.z_g,
                "buoyancy": self.buoyancy}

    @property
    def bounds(self) -> dict[str, float]:
        """The relative bounds as a dict ``{field: r}``."""
        return dict(self.relative)

    @property
    def enabled(self) -> bool:
        return any(r > 0 for _, r in self.relative) or any(
            getattr(self, a) > 0 for a in _ABSOLUTE_FIELDS
        )

    def sample(self, vehicle: Vehicle, rng: np.random.Generator | Streams,
               shape: tuple[int, ...]) -> np.ndarray:
        """Vehicles drawn around ``vehicle``: an object array of shape ``shape``.

        Parameters
        ----------
        vehicle
            The nominal vehicle (what the controllers assume).
        rng
            The env's generator (the only source of randomness).
        shape
            E.g. ``(B, N)``; pass the result to
            :func:`~auv_coord_env.dynamics.plant.coefficients`.
        """
        if not isinstance(vehicle, Vehicle):
            raise TypeError(f"vehicle: expected a Vehicle, got {type(vehicle).__name__}")
        if not is_streams(rng):
            raise TypeError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
        shape = tuple(int(n) for n in shape)
        if any(n < 0 for n in shape):
            raise ValueError(f"shape: sizes must be >= 0, got {shape}")
        # A mismatch perturbs a vehicle; it must not turn it top-heavy (z_g <= z_b
        # flips the sign of the restoring moment: a different, unstable vehicle).
        if self.z_g > 0 and vehicle.z_g - self.z_g <= vehicle.z_b:
            raise ValueError(
                f"z_g: the bound must be < z_g - z_b = {vehicle.z_g - vehicle.z_b:g} m of the "
                f"nominal vehicle (so every drawn vehicle stays bottom-heavy), got {self.z_g:g} m"
            )
        out = np.empty(shape, dtype=object)
        draw = as_streams(rng, shape[0] if shape else 1)
        values: dict[str, np.ndarray] = {}
        for name, r in self.relative:
            if r > 0:
                values[name] = getattr(vehicle, name) * (1.0 + r * draw.uniform(-1.0, 1.0, shape))
        for name in sorted(_ABSOLUTE_FIELDS):
            a = getattr(self, name)
            if a > 0:
                base = values.get(name, np.full(shape, float(getattr(vehicle, name))))
                values[name] = base + a * draw.uniform(-1.0, 1.0, shape)
        for idx in np.ndindex(*shape):
            if not values:
                out[idx] = vehicle
                continue
            changes = {name: float(v[idx]) for name, v in values.items()}
            try:
                out[idx] = vehicle.replace(**changes)
            except ValueError as err:
                raise ValueError(
                    f"ModelMismatch.sample: drawn vehicle {idx} is invalid ({err}); "
                    "reduce the bounds"
                ) from err
        return out
