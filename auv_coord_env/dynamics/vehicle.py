"""Vehicle parameters: frozen dataclasses in SI units, Fossen's NED body frame.

Two ways to describe a vehicle:

* :class:`Vehicle` holds *dimensional* hydrodynamic derivatives in Prestero's
  (2001) form (``Z_uw`` multiplies ``u*w`` and so on).  The plant
  (:mod:`auv_coord_env.dynamics.plant`) reads only this class.
* :class:`TorpedoCoefficients` holds a table of non-dimensional lift and moment
  coefficients in the Russian/Chinese torpedo convention, as in Table 1 of
  Wang & Zhang (2018).  :meth:`TorpedoCoefficients.to_vehicle` converts it, so
  every dimensional value is derived, never typed in twice.

Sign conventions (NED body frame): x forward, z down, pitch ``theta`` about y,
nose-up positive; ``w > 0`` is a downward body velocity; rudder (stern plane)
``delta > 0`` is trailing edge down, which gives a nose-down moment
(``M_delta < 0``, as the paper requires below its eq. (7)).

Defining your own vehicle
-------------------------
Either fill a :class:`Vehicle` directly (all fields are documented below), or
start from a preset and change a few fields::

    from auv_coord_env.dynamics import PAPER_AUV
    heavier = PAPER_AUV.replace(mass=1700.0, weight=1700.0 * 9.8, buoyancy=1700.0 * 9.8)

or, for a torpedo-shaped hull described by Table-1 style coefficients, build a
:class:`TorpedoCoefficients` and call :meth:`~TorpedoCoefficients.to_vehicle`.
Every constructor validates its input and raises ``ValueError`` naming the field.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from ..validation import check_keys, prefixed

__all__ = [
    "PAPER_AUV",
    "REMUS100",
    "TABLE1",
    "VEHICLE_PRESETS",
    "PitchModel",
    "TorpedoCoefficients",
    "Vehicle",
    "get_vehicle",
]

GRAVITY = 9.8  # m/s^2; Table 1 gives G = 15680 N for m = 1600 kg, i.e. g = 9.8


def _check_finite(obj: object, names: tuple[str, ...]) -> None:
    for name in names:
        value = getattr(obj, name)
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise TypeError(f"{name}: expected a real number, got {type(value).__name__}")
        if not math.isfinite(value):
            raise ValueError(f"{name}: must be finite, got {value!r}")


def _check_positive(obj: object, names: tuple[str, ...]) -> None:
    for name in names:
        value = getattr(obj, name)
        if not value > 0:
            raise ValueError(f"{name}: must be > 0, got {value!r}")


@dataclass(frozen=True)
class PitchModel:
    """The paper's linear parameterisation of the pitch dynamics, eqs. (9)-(10).

    ``q_dot = a1*u*w + a2*q + a3*|q|*q + a4*sin(theta) + a5*cos(theta) + b*delta``

    Units: a1 [1/m], a2 [1/s], a3 [1/rad], a4 and a5 [1/s^2], b [1/s^2 per rad].
    Computed at one forward speed ``speed`` [m/s] because a2 and b scale with it.
    """

    a1: float
    a2: float
    a3: float
    a4: float
    a5: float
    b: float
    speed: float

    @property
    def a(self) -> np.ndarray:
        """The vector ``a = [a1, a2, a3, a4, a5]`` of eq. (32), shape (5,)."""
        return np.array([self.a1, self.a2, self.a3, self.a4, self.a5])


@dataclass(frozen=True)
class Vehicle:
    """Rigid-body, added-mass and hydrodynamic parameters of one vehicle (SI units).

    The origin of the body frame is the centre of buoyancy.  Added-mass
    derivatives follow Fossen's sign convention (negative for a hull).  The
    heave and pitch derivatives are *lumped* steady-flow values: they already
    contain the Munk moment and the added-mass Coriolis terms, so the plant adds
    no added-mass Coriolis matrix C_A(v) on top (see ``docs/plant.md``).
    """

    name: str
    mass: float  # m [kg]
    weight: float  # W [N]
    buoyancy: float  # B [N]
    inertia_yy: float  # I_yy [kg m^2], rigid body, about the origin
    length: float  # L [m], hull length (used for rendering and normalisation)
    x_g: float  # x_G [m], centre of gravity ahead of the centre of buoyancy
    z_g: float  # z_G [m], centre of gravity below the centre of buoyancy (NED)
    # added mass (Fossen sign: negative)
    X_udot: float  # [kg]
    Z_wdot: float  # [kg]
    Z_qdot: float  # [kg m]
    M_wdot: float  # [kg m]
    M_qdot: float  # [kg m^2]
    # surge: propeller thrust and quadratic drag
    thrust: float  # X_prop [N], constant propeller thrust
    X_uu: float  # X_{u|u|} [kg/m], < 0
    X_wq: float  # X_{wq} [kg/rad]
    # heave, lumped hydrodynamic (the rigid-body m*u*q term is added by the plant)
    Z_uw: float  # [kg/m]
    Z_uq: float  # [kg/rad]
    Z_uud: float  # Z_{uu delta} [kg/(m rad)]
    Z_ww: float  # Z_{w|w|} [kg/m]
    Z_qq: float  # Z_{q|q|} [kg m/rad^2]
    # pitch, lumped hydrodynamic
    M_uw: float  # [kg]
    M_uq: float  # [kg m/rad]
    M_uud: float  # M_{uu delta} [kg/rad]
    M_ww: float  # M_{w|w|} [kg]
    M_qq: float  # M_{q|q|} [kg m^2/rad^2]
    # actuator
    rudder_limit: float = math.radians(15.0)  # [rad], |delta| <= rudder_limit
    rudder_rate_limit: float = math.inf  # [rad/s]; inf means no rate limit
    x_b: float = 0.0  # x_B [m]; the origin is the centre of buoyancy, so normally 0
    z_b: float = 0.0  # z_B [m]
    X_qq: float = 0.0  # X_{qq} [kg m/rad^2], surge force X_qq q^2 (a hull's Z_qdot)
    notes: str = field(default="", compare=False)

    _REALS = (
        "mass", "weight", "buoyancy", "inertia_yy", "length", "x_g", "z_g",
        "X_udot", "Z_wdot", "Z_qdot", "M_wdot", "M_qdot", "thrust", "X_uu", "X_wq",
        "Z_uw", "Z_uq", "Z_uud", "Z_ww", "Z_qq", "M_uw", "M_uq", "M_uud", "M_ww", "M_qq",
        "rudder_limit", "x_b", "z_b", "X_qq",
    )

    def __post_init__(self) -> None:
        _check_finite(self, self._REALS)
        _check_positive(self, ("mass", "weight", "buoyancy", "inertia_yy", "length"))
        if not 0.0 < self.rudder_limit <= math.pi / 2:
            raise ValueError(
                f"rudder_limit: must be in (0, pi/2] rad, got {self.rudder_limit!r}"
            )
        if isinstance(self.rudder_rate_limit, bool) or not isinstance(
            self.rudder_rate_limit, (int, float)
        ):
            raise TypeError(
                "rudder_rate_limit: expected a real number in rad/s, "
                f"got {self.rudder_rate_limit!r}"
            )
        if not (self.rudder_rate_limit > 0):  # also rejects NaN
            raise ValueError(
                "rudder_rate_limit: must be > 0 rad/s (inf for none), "
                f"got {self.rudder_rate_limit!r}"
            )
        if not self.X_uu < 0:
            raise ValueError(f"X_uu: quadratic drag must be < 0 kg/m, got {self.X_uu!r}")
        if not self.thrust >= 0:
            raise ValueError(f"thrust: must be >= 0 N, got {self.thrust!r}")
        eig = np.linalg.eigvalsh(0.5 * (self.mass_matrix + self.mass_matrix.T))
        if not np.all(eig > 0):
            raise ValueError(
                "mass matrix M_RB + M_A is not positive definite: check mass, inertia_yy "
                "and the added-mass derivatives (X_udot, Z_wdot, Z_qdot, M_wdot, M_qdot "
                "are normally <= 0 in Fossen's convention)"
            )

    # ---------------------------------------------------------------- derived
    @cached_property
    def mass_matrix(self) -> np.ndarray:
        """M = M_RB + M_A for (u, w, q), shape (3, 3) (Fossen 2011, eq. 3.44 restricted)."""
        m = self.mass
        return np.array(
            [
                [m - self.X_udot, 0.0, m * self.z_g],
                [0.0, m - self.Z_wdot, -m * self.x_g - self.Z_qdot],
                [m * self.z_g, -m * self.x_g - self.M_wdot, self.inertia_yy - self.M_qdot],
            ]
        )

    @cached_property
    def cruise_speed(self) -> float:
        """U0 [m/s]: the speed at which thrust balances drag, sqrt(T / -X_uu)."""
        return math.sqrt(self.thrust / -self.X_uu)

    @property
    def pitch_inertia(self) -> float:
        """I_yy - M_qdot [kg m^2], the combined pitch inertia of eq. (3)."""
        return self.inertia_yy - self.M_qdot

    def linear_derivatives(self, speed: float | None = None) -> dict[str, float]:
        """Dimensional linear derivatives at forward speed ``speed`` (default U0).

        Returns Z_w [kg/s], Z_q [kg m/s], Z_delta [N/rad], M_w [kg m/s],
        M_q [kg m^2/s], M_delta [N m/rad].
        """
        u = self.cruise_speed if speed is None else float(speed)
        return {
            "Z_w": self.Z_uw * u,
            "Z_q": self.Z_uq * u,
            "Z_delta": self.Z_uud * u * u,
            "M_w": self.M_uw * u,
            "M_q": self.M_uq * u,
            "M_delta": self.M_uud * u * u,
        }

    def pitch_model(self, speed: float | None = None) -> PitchModel:
        """The paper's a1..a5 and b, eq. (10), at forward speed ``speed`` (default U0).

        Interpretation (docs/paper_mapping.md, eq. 10): the paper's literal
        a1 = (X_udot - Z_wdot)/J is the bare Munk moment and ignores the fins; the
        physically right value is the lumped M_uw/J.  a2 = M_q/J and b = M_delta/J
        depend on speed.  a4 = -W z_G/J: the restoring moment -W z_G sin(theta)
        with z_G > 0 below the centre of buoyancy; a5 = -(x_G W - x_B B)/J.
        """
        u = self.cruise_speed if speed is None else float(speed)
        if not (math.isfinite(u) and u > 0):
            raise ValueError(f"speed: must be a finite forward speed > 0 m/s, got {speed!r}")
        j = self.pitch_inertia
        d = self.linear_derivatives(u)
        return PitchModel(
            a1=self.M_uw / j,
            a2=d["M_q"] / j,
            a3=self.M_qq / j,
            a4=-(self.z_g * self.weight - self.z_b * self.buoyancy) / j,
            a5=-(self.x_g * self.weight - self.x_b * self.buoyancy) / j,
            b=d["M_delta"] / j,
            speed=u,
        )

    def replace(self, **changes: object) -> Vehicle:
        """A copy with some fields changed (validated like the constructor)."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise TypeError(f"Vehicle.replace: unknown field(s) {sorted(unknown)}")
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]

    def scaled(self, **factors: float) -> Vehicle:
        """A copy with named hydrodynamic fields multiplied by factors.

        Example: ``PAPER_AUV.scaled(M_uw=1.2, M_uud=0.8)``.  Used for model mismatch.
        """
        numeric = set(self._REALS) | {"rudder_rate_limit"}
        unknown = set(factors) - numeric
        if unknown:
            raise TypeError(
                f"Vehicle.scaled: unknown or non-numeric field(s) {sorted(unknown)}; "
                f"allowed: {sorted(numeric)}"
            )
        for key, factor in factors.items():
            if (
                isinstance(factor, bool)
                or not isinstance(factor, (int, float))
                or not math.isfinite(factor)
            ):
                raise ValueError(f"{key}: scale factor must be a finite number, got {factor!r}")
        return dataclasses.replace(
            self, **{k: getattr(self, k) * float(v) for k, v in factors.items()}
        )


@dataclass(frozen=True)
class TorpedoCoefficients:
    """A Table-1 style description: non-dimensional lift/moment coefficients.

    Convention of the table (x forward, y up, z starboard) mapped to NED as in
    ``shared/design/PLANT.md``: heave force Z = -Y, pitch moment M = M_z,
    alpha = atan2(w, u), omega_bar = q L / V.  With Q = rho S / 2:

    * lift  Y   = Q V^2 (Cy_alpha alpha + Cy_delta delta + Cy_omega omega_bar)
    * pitch M_z = Q V^2 L (mz_alpha alpha + mz_delta delta + mz_omega omega_bar)

    In small-angle form (V^2 alpha ~ u w, V^2 omega_bar = V L q ~ u L q; the
    relative difference is below 0.6 % for |alpha| < 5 deg) these are the
    Prestero-form derivatives returned by :meth:`to_vehicle`.

    The ``K`` entries of Table 1 are dimensional added masses [kg, kg m, kg m^2].
    ``y_c = -0.03 m`` means the centre of gravity is 0.03 m *below* the centre of
    buoyancy, i.e. z_G = +0.03 m in NED.  Table 1 gives no drag coefficient and
    no buoyancy: ``drag_coefficient`` (on the frontal area S) and ``buoyancy``
    (default: neutrally buoyant, B = W) are documented assumptions.
    """

    name: str
    mass: float  # m [kg]
    density: float  # rho [kg/m^3]
    thrust: float  # T [N]
    weight: float  # G [N]
    length: float  # L_a [m]
    area: float  # S_a [m^2], maximum cross-sectional area
    inertia: float  # J_z [kg m^2]: pitch inertia (the table's z axis is NED's y axis)
    x_c: float  # [m] CG ahead of CB
    y_c: float  # [m] CG above CB in the table's y-up convention (negative: below)
    K11: float  # [kg] surge added mass (X_udot = -K11)
    K33: float  # [kg] heave added mass (Z_wdot = -K33)
    K35: float  # [kg m] heave-pitch added mass (Z_qdot = M_wdot = -K35)
    K55: float  # [kg m^2] pitch added inertia (M_qdot = -K55)
    Cy_alpha: float
    Cy_delta: float
    Cy_omega: float
    mz_alpha: float
    mz_delta: float
    mz_omega: float
    drag_coefficient: float = 0.20  # C_x on S (an assumption: Table 1 has none)
    buoyancy: float | None = None  # [N]; None means B = W
    rudder_limit: float = math.radians(15.0)  # [rad]
    rudder_rate_limit: float = math.inf  # [rad/s]

    def __post_init__(self) -> None:
        _check_finite(
            self,
            ("mass", "density", "thrust", "weight", "length", "area", "inertia", "x_c", "y_c",
             "K11", "K33", "K35", "K55", "Cy_alpha", "Cy_delta", "Cy_omega", "mz_alpha",
             "mz_delta", "mz_omega", "drag_coefficient"),
        )
        _check_positive(
            self, ("mass", "density", "weight", "length", "area", "inertia", "drag_coefficient")
        )

    @property
    def dynamic_pressure_factor(self) -> float:
        """Q = rho S / 2 [kg/m]."""
        return 0.5 * self.density * self.area

    def to_vehicle(self) -> Vehicle:
        """The dimensional :class:`Vehicle` (Prestero form) for this table."""
        q, length = self.dynamic_pressure_factor, self.length
        return Vehicle(
            name=self.name,
            mass=self.mass,
            weight=self.weight,
            buoyancy=self.weight if self.buoyancy is None else self.buoyancy,
            inertia_yy=self.inertia,
            length=length,
            x_g=self.x_c,
            z_g=-self.y_c,  # y up -> z down
            X_udot=-self.K11,
            Z_wdot=-self.K33,
            Z_qdot=-self.K35,
            M_wdot=-self.K35,
            M_qdot=-self.K55,
            thrust=self.thrust,
            X_uu=-q * self.drag_coefficient,
            # The table has no axial derivatives.  The surge added-mass Coriolis terms
            # (Kirchhoff: X = Z_wdot w q + Z_qdot q^2) are not in any steady-flow
            # coefficient, and they are the work partner of the Munk moment inside
            # m_z^alpha (without them the ideal-fluid forces do work); docs/plant.md.
            X_wq=-self.K33,
            X_qq=-self.K35,
            Z_uw=-q * self.Cy_alpha,
            Z_uq=-q * length * self.Cy_omega,
            Z_uud=-q * self.Cy_delta,
            Z_ww=0.0,
            Z_qq=0.0,
            M_uw=q * length * self.mz_alpha,
            M_uq=q * length**2 * self.mz_omega,
            M_uud=q * length * self.mz_delta,
            M_ww=0.0,
            M_qq=0.0,  # a3 = 0: Table 1 has no quadratic pitch damping
            rudder_limit=self.rudder_limit,
            rudder_rate_limit=self.rudder_rate_limit,
            notes="Wang & Zhang (2018) Table 1, mapped to NED; C_x = "
            f"{self.drag_coefficient} assumed",
        )


#: Table 1 of Wang & Zhang (2018), verbatim, plus the documented drag assumption.
TABLE1 = TorpedoCoefficients(
    name="paper_table1",
    mass=1600.0,
    density=1019.2,
    thrust=1078.0,
    weight=15680.0,
    length=7.738,
    area=0.224,
    inertia=6771.8,
    x_c=0.0,
    y_c=-0.03,
    K11=31.588,
    K33=1554.672,
    K35=276.113,
    K55=6905.1545,
    Cy_alpha=2.172,
    Cy_delta=0.4994,
    Cy_omega=1.362,
    mz_alpha=0.5892,
    mz_delta=-0.7339,
    mz_omega=-0.2659,
)

#: The paper's vehicle (default everywhere).
PAPER_AUV: Vehicle = TABLE1.to_vehicle()

#: REMUS 100, Prestero (2001) MIT thesis, Tables 2.2-2.6 and 4.2-4.3, origin at the CB.
REMUS100 = Vehicle(
    name="remus100",
    mass=30.48,
    weight=299.0,
    buoyancy=306.0,
    inertia_yy=3.45,
    length=1.33,
    x_g=0.0,
    z_g=0.0196,
    X_udot=-0.93,
    Z_wdot=-35.5,
    Z_qdot=-1.93,
    M_wdot=-1.93,
    M_qdot=-4.88,
    thrust=3.86,
    X_uu=-1.62,
    X_wq=-35.5,
    X_qq=-1.93,
    Z_uw=-28.6,
    Z_uq=-5.22,
    Z_uud=-9.64,
    Z_ww=-131.0,
    Z_qq=-0.632,
    M_uw=24.0,
    M_uq=-2.00,
    M_uud=-6.15,
    M_ww=3.18,
    M_qq=-9.40,
    rudder_limit=math.radians(13.6),
    notes="Prestero (2001); M_q|q| = -9.40 as read from the thesis (another public "
    "implementation uses -188); cruise speed from X_prop = 3.86 N and X_u|u| is "
    "1.544 m/s (the thesis quotes 1.51 m/s at 1500 rpm)",
)

VEHICLE_PRESETS: dict[str, Vehicle] = {"paper": PAPER_AUV, "remus100": REMUS100}


def get_vehicle(spec: str | Vehicle) -> Vehicle:
    """A vehicle from a preset name (``"paper"``, ``"remus100"``) or a Vehicle."""
    if isinstance(spec, Vehicle):
        return spec
    if isinstance(spec, str) and spec in VEHICLE_PRESETS:
        return VEHICLE_PRESETS[spec]
    raise ValueError(f"vehicle: unknown preset {spec!r}; allowed: {sorted(VEHICLE_PRESETS)}")


_VEHICLE_DICT_KEYS = ("preset", "replace", "scale")


def vehicle_from_spec(spec: object) -> str | Vehicle:
    """A config's ``vehicle`` entry: a preset name (kept as the name), a Vehicle, a mapping
    of Vehicle fields, or ``{preset, scale: {field: factor}, replace: {field: value}}``.

    Errors name the key (``vehicle.scale: ...``)."""
    if isinstance(spec, Vehicle):
        return spec
    if isinstance(spec, Mapping) and "preset" in spec:
        # {preset: remus100, scale: {field: factor}, replace: {field: value}}
        check_keys("vehicle", spec, _VEHICLE_DICT_KEYS)
        v = get_vehicle(vehicle_from_spec(spec["preset"]))
        names = [f.name for f in dataclasses.fields(Vehicle)]
        scale = check_keys("vehicle.scale", spec.get("scale") or {}, names)
        changes = dict(check_keys("vehicle.replace", spec.get("replace") or {}, names))
        try:
            v = v.scaled(**scale) if scale else v
            if changes:
                changes.setdefault("name", f"{v.name}+modified")
                v = v.replace(**changes)
        except (TypeError, ValueError) as exc:
            raise prefixed(exc, "vehicle") from None
        return v
    if isinstance(spec, Mapping):
        fields_ = dict(spec)
        fields_.setdefault("name", "custom")
        try:
            return Vehicle(**fields_)
        except TypeError as exc:
            raise TypeError(f"vehicle: invalid Vehicle fields ({exc})") from exc
        except ValueError as exc:
            raise prefixed(exc, "vehicle") from None
    if isinstance(spec, str) and spec in VEHICLE_PRESETS:
        return spec
    raise ValueError(
        f"vehicle: unknown preset {spec!r}; allowed: {sorted(VEHICLE_PRESETS)} or a Vehicle"
    )


def vehicle_to_spec(spec: str | Vehicle) -> str | dict[str, Any]:
    """The plain form of :func:`vehicle_from_spec`'s result (a name or a field dict)."""
    if isinstance(spec, str):
        return spec
    return {f.name: getattr(spec, f.name) for f in dataclasses.fields(spec)}
