"""Tests for ``auv_coord_env.dynamics.vehicle``: parameters, derived values, validation.

Expected numbers come from ``shared/design/PLANT.md`` (cited as PLANT) or from
Table 1 of Wang & Zhang (2018) (cited as T1); where a value is re-derived here
the derivation is given next to it.  Values printed in PLANT with n decimals are
compared after rounding to n decimals, so a change in the last printed digit
fails the test.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from auv_coord_env.dynamics import (
    PAPER_AUV,
    REMUS100,
    TABLE1,
    VEHICLE_PRESETS,
    TorpedoCoefficients,
    Vehicle,
    coefficients,
    dynamics,
    get_vehicle,
)

# Table 1 raw values, typed in independently of the implementation (T1).
RHO, S_A, L_A = 1019.2, 0.224, 7.738
MASS, WEIGHT, THRUST, J_Z = 1600.0, 15680.0, 1078.0, 6771.8
Q_FACTOR = RHO * S_A / 2.0  # Q = rho S / 2 (PLANT "Reading Table 1")
U0 = math.sqrt(THRUST / (Q_FACTOR * 0.20))  # PLANT "Speed": U0 = sqrt(T / (Q C_x))


def _fields(v: Vehicle) -> dict[str, object]:
    return {f.name: getattr(v, f.name) for f in dataclasses.fields(v)}


# ---------------------------------------------------------- Table 1 -> NED
def test_table1_added_mass_mapped_to_ned() -> None:
    v = PAPER_AUV
    # PLANT: K entries are dimensional added masses; Fossen's sign is negative.
    assert v.X_udot == -31.588  # lambda11
    assert v.Z_wdot == -1554.672  # lambda22 = lambda33
    assert v.Z_qdot == -276.113  # lambda26 (heave-pitch coupling)
    assert v.M_wdot == -276.113  # symmetric added-mass matrix
    assert v.M_qdot == -6905.1545  # lambda55 = lambda66
    # y_c = -0.03 (CG below CB, table y up) -> z_G = +0.03 m in NED (PLANT).
    assert v.z_g == 0.03 and v.x_g == 0.0
    # Buoyancy not given: B = W (PLANT assumption).
    assert v.buoyancy == v.weight == WEIGHT
    assert v.mass == MASS and v.inertia_yy == J_Z and v.thrust == THRUST
    assert v.length == L_A


def test_surge_added_mass_terms_are_kirchhoffs() -> None:
    # Kirchhoff: X = Z_wdot w q + Z_qdot q^2 (docs/plant.md); Table 1 has no axial
    # coefficient, so they come from K33 and K35; Prestero's REMUS 100 values are the same.
    for v in (PAPER_AUV, REMUS100):
        assert v.X_wq == v.Z_wdot and v.X_qq == v.Z_qdot
    assert PAPER_AUV.X_wq == -1554.672 and PAPER_AUV.X_qq == -276.113
    assert REMUS100.X_wq == -35.5 and REMUS100.X_qq == -1.93
    # with Munk's moment (X_udot - Z_wdot) u w and -X_udot u q, -Z_qdot u q they do no work
    rng = np.random.default_rng(0)
    v = PAPER_AUV
    for u, w, q in rng.normal(0.0, [3.0, 0.5, 0.1], (20, 3)):
        power = ((v.X_wq * w * q + v.X_qq * q * q) * u + (-v.X_udot * u * q) * w
                 + ((v.X_udot - v.Z_wdot) * u * w - v.Z_qdot * u * q) * q)
        assert abs(power) < 1e-9


def test_mass_matrix_structure() -> None:
    # Fossen (2011) eq. 3.44 restricted to (u, w, q) with r_G = (x_G, 0, z_G).
    m = PAPER_AUV.mass_matrix
    expected = np.array(
        [
            [MASS + 31.588, 0.0, MASS * 0.03],
            [0.0, MASS + 1554.672, 276.113],
            [MASS * 0.03, 276.113, J_Z + 6905.1545],
        ]
    )
    assert np.allclose(m, expected, rtol=0, atol=1e-9)
    assert np.all(np.linalg.eigvalsh(m) > 0)


def test_dynamic_pressure_factor() -> None:
    # PLANT: Q = rho S / 2 = 114.15 kg/m.
    assert round(TABLE1.dynamic_pressure_factor, 2) == 114.15
    assert TABLE1.dynamic_pressure_factor == pytest.approx(Q_FACTOR, rel=1e-15)


def test_derived_forms_per_unit_speed() -> None:
    # PLANT "Derived values", column "form": coefficient of U (or U^2).
    v = PAPER_AUV
    assert round(v.Z_uw, 1) == -247.9  # -Q C_y^alpha
    assert round(v.Z_uq, 1) == -1203.0  # -Q L C_y^omega
    assert round(v.Z_uud, 2) == -57.01  # -Q C_y^delta
    assert round(v.M_uw, 1) == 520.4  # Q L m_z^alpha
    assert round(v.M_uq, 1) == -1817.4  # Q L^2 m_z^omega
    assert round(v.M_uud, 2) == -648.25  # Q L m_z^delta
    # and the same from the raw table numbers
    assert v.Z_uw == pytest.approx(-Q_FACTOR * 2.172, rel=1e-14)
    assert v.Z_uq == pytest.approx(-Q_FACTOR * L_A * 1.362, rel=1e-14)
    assert v.Z_uud == pytest.approx(-Q_FACTOR * 0.4994, rel=1e-14)
    assert v.M_uw == pytest.approx(Q_FACTOR * L_A * 0.5892, rel=1e-14)
    assert v.M_uq == pytest.approx(Q_FACTOR * L_A**2 * -0.2659, rel=1e-14)
    assert v.M_uud == pytest.approx(Q_FACTOR * L_A * -0.7339, rel=1e-14)


def test_derived_derivatives_at_cruise_speed() -> None:
    # PLANT "Derived values", column "at U0 = 6.87 m/s".
    v = PAPER_AUV
    assert round(v.cruise_speed, 2) == 6.87
    assert v.cruise_speed == pytest.approx(U0, rel=1e-14)
    assert round(v.X_uu, 2) == -22.83  # X_u|u| = -Q C_x
    d = v.linear_derivatives()
    assert round(d["Z_w"]) == -1704
    assert round(d["Z_q"]) == -8267
    assert round(d["Z_delta"]) == -2692
    assert round(d["M_w"]) == 3576
    assert round(d["M_q"]) == -12488
    assert round(d["M_delta"]) == -30609
    # pitch inertia with added mass: 6771.8 + 6905.15 (PLANT)
    assert round(v.pitch_inertia, 2) == 13676.95


@pytest.mark.parametrize(
    ("c_x", "u0", "a2", "b"),
    [  # PLANT "Speed" table
        (0.15, 7.93, -1.05, -2.98),
        (0.20, 6.87, -0.91, -2.24),
        (0.25, 6.15, -0.82, -1.79),
        (0.30, 5.61, -0.75, -1.49),
    ],
)
def test_cruise_speed_table(c_x: float, u0: float, a2: float, b: float) -> None:
    v = dataclasses.replace(TABLE1, drag_coefficient=c_x).to_vehicle()
    assert round(v.cruise_speed, 2) == u0
    assert v.cruise_speed == pytest.approx(math.sqrt(THRUST / (Q_FACTOR * c_x)), rel=1e-14)
    pm = v.pitch_model()
    assert round(pm.a2, 2) == a2
    assert round(pm.b, 2) == b
    assert pm.speed == v.cruise_speed


def test_paper_pitch_model_at_u0() -> None:
    # PLANT: a1 = Q L m_z^alpha / J, a2 = -0.13288 U, a3 = 0, a4 = G y_c / J, a5 = 0,
    # b = -0.047397 U^2.
    pm = PAPER_AUV.pitch_model()
    assert round(pm.a1, 5) == 0.03805
    assert round(pm.a2, 3) == -0.913
    assert pm.a3 == 0.0
    assert round(pm.a4, 5) == -0.03439
    assert pm.a4 == pytest.approx(WEIGHT * -0.03 / (J_Z + 6905.1545), rel=1e-14)  # G y_c / J
    assert pm.a5 == 0.0
    assert round(pm.b, 3) == -2.238
    assert round(pm.a2 / U0, 5) == -0.13288
    assert round(pm.b / U0**2, 6) == -0.047397
    assert np.array_equal(pm.a, [pm.a1, pm.a2, pm.a3, pm.a4, pm.a5])
    # The paper's literal a1 = (X_udot - Z_wdot)/J = 0.1114 is ~3x the lumped value (PLANT).
    literal = (PAPER_AUV.X_udot - PAPER_AUV.Z_wdot) / PAPER_AUV.pitch_inertia
    assert round(literal, 4) == 0.1114
    assert 2.5 < literal / pm.a1 < 3.5


def test_pitch_model_scales_with_speed() -> None:
    # a2 ~ U and b ~ U^2; a1, a3, a4, a5 do not depend on U (eq. 10).
    p1, p2 = PAPER_AUV.pitch_model(3.0), PAPER_AUV.pitch_model(6.0)
    assert p2.a2 == pytest.approx(2 * p1.a2, rel=1e-14)
    assert p2.b == pytest.approx(4 * p1.b, rel=1e-14)
    assert (p1.a1, p1.a3, p1.a4, p1.a5) == (p2.a1, p2.a3, p2.a4, p2.a5)
    with pytest.raises(ValueError, match="speed"):
        PAPER_AUV.pitch_model(0.0)
    with pytest.raises(ValueError, match="speed"):
        PAPER_AUV.pitch_model(float("nan"))


def test_signs_of_control_derivatives() -> None:
    # delta > 0 trailing edge down -> nose-down moment: M_delta < 0, b < 0 (paper, after eq. 7).
    for v in (PAPER_AUV, REMUS100):
        assert v.linear_derivatives()["M_delta"] < 0
        assert v.pitch_model().b < 0
        # the stern plane's lift on the stern is upward (Z < 0) for delta > 0
        assert v.linear_derivatives()["Z_delta"] < 0
    # and the plant agrees: positive rudder gives negative q_dot from level flight
    x = np.array([U0, 0.0, 0.0, 0.0, 10.0, 0.0])
    assert dynamics(0.0, x, math.radians(1.0), coefficients(PAPER_AUV))[2] < 0


def test_known_lever_arm_flaw() -> None:
    # PLANT: M_delta / Z_delta = 11.4 m = 1.47 L (implausible), while the alpha and omega
    # lever arms are 0.27 L and -0.20 L (plausible).  Documented, kept as given.
    arm = PAPER_AUV.M_uud / PAPER_AUV.Z_uud
    assert round(arm, 1) == 11.4
    assert round(arm / L_A, 2) == 1.47
    assert round(0.5892 / 2.172, 2) == 0.27
    assert round(-0.2659 / 1.362, 2) == -0.20
    # REMUS 100's fin coefficients are self-consistent: lever arm = fin position 0.638 m.
    assert round(REMUS100.M_uud / REMUS100.Z_uud, 3) == 0.638


# ---------------------------------------------------------------- REMUS 100
def test_remus100_parameters_and_pitch_model() -> None:
    v = REMUS100
    assert (v.mass, v.weight, v.buoyancy) == (30.48, 299.0, 306.0)  # PLANT, Prestero
    assert v.buoyancy > v.weight  # slightly buoyant: level flight needs trim
    assert v.rudder_limit == pytest.approx(math.radians(13.6))
    # PLANT: at u = 1.51 m/s, a1 = 2.88, a2 = -0.363, a3 = -1.13, a4 = -0.704, b = -1.68.
    pm = v.pitch_model(1.51)
    assert round(pm.a1, 2) == 2.88
    assert round(pm.a2, 3) == -0.363
    assert round(pm.a3, 2) == -1.13
    assert round(pm.a4, 3) == -0.704
    assert pm.a5 == 0.0  # x_G = x_B = 0
    assert round(pm.b, 2) == -1.68
    # independent arithmetic, J = I_yy - M_qdot = 3.45 + 4.88
    j = 3.45 + 4.88
    assert pm.a1 == pytest.approx(24.0 / j)
    assert pm.b == pytest.approx(-6.15 * 1.51**2 / j)


def test_remus100_cruise_speed_from_thrust_and_drag() -> None:
    # U = sqrt(X_prop / -X_u|u|) = sqrt(3.86 / 1.62) = 1.544 m/s (thesis quotes 1.51 at 1500 rpm)
    assert REMUS100.cruise_speed == pytest.approx(math.sqrt(3.86 / 1.62), rel=1e-14)
    assert round(REMUS100.cruise_speed, 3) == 1.544
    assert REMUS100.cruise_speed == pytest.approx(
        math.sqrt(REMUS100.thrust / -REMUS100.X_uu), rel=1e-15
    )


@settings(max_examples=30, deadline=None)
@given(st.floats(0.05, 1.0))
def test_surge_balance_at_cruise_speed_for_any_drag(c_x: float) -> None:
    # Thrust balances drag at U0 = sqrt(T/(Q C_x)) for every assumed C_x: u_dot = 0.
    v = dataclasses.replace(TABLE1, drag_coefficient=c_x).to_vehicle()
    x = np.array([v.cruise_speed, 0.0, 0.0, 0.0, 0.0, 0.0])
    xd = dynamics(0.0, x, 0.0, coefficients(v))
    assert abs(xd[0]) < 1e-12 * THRUST / v.mass
    assert xd[3] == pytest.approx(v.cruise_speed, rel=1e-15)


# --------------------------------------------------------------- presets
def test_get_vehicle() -> None:
    assert get_vehicle("paper") is PAPER_AUV
    assert get_vehicle("remus100") is REMUS100
    assert get_vehicle(REMUS100) is REMUS100
    assert set(VEHICLE_PRESETS) == {"paper", "remus100"}
    with pytest.raises(ValueError, match=r"nope.*allowed.*paper.*remus100"):
        get_vehicle("nope")


# ------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("change", "name"),
    [
        ({"mass": -1600.0}, "mass"),
        ({"mass": 0.0}, "mass"),
        ({"weight": -1.0}, "weight"),
        ({"buoyancy": 0.0}, "buoyancy"),
        ({"inertia_yy": 0.0}, "inertia_yy"),
        ({"length": -7.7}, "length"),
        ({"rudder_limit": 0.0}, "rudder_limit"),
        ({"rudder_limit": -0.1}, "rudder_limit"),
        ({"rudder_limit": math.pi / 2 + 1e-9}, "rudder_limit"),
        ({"rudder_rate_limit": 0.0}, "rudder_rate_limit"),
        ({"rudder_rate_limit": -1.0}, "rudder_rate_limit"),
        ({"rudder_rate_limit": float("nan")}, "rudder_rate_limit"),
        ({"X_uu": 0.0}, "X_uu"),
        ({"X_uu": 5.0}, "X_uu"),
        ({"thrust": -1.0}, "thrust"),
        ({"Z_wdot": 1e6}, "Z_wdot"),  # m - Z_wdot < 0: mass matrix not positive definite
        ({"M_qdot": 1e6}, "M_qdot"),
        ({"Z_qdot": 1e5, "M_wdot": 1e5}, "positive definite"),  # huge coupling
    ],
)
def test_bad_values_are_rejected_with_the_name(change: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        PAPER_AUV.replace(**change)
    with pytest.raises(ValueError, match=name):
        Vehicle(**{**_fields(PAPER_AUV), **change})


def test_rudder_limit_boundary_is_allowed() -> None:
    assert PAPER_AUV.replace(rudder_limit=math.pi / 2).rudder_limit == math.pi / 2
    assert PAPER_AUV.replace(rudder_rate_limit=math.radians(10)).rudder_rate_limit > 0


_REAL_FIELDS = [
    f.name
    for f in dataclasses.fields(Vehicle)
    if f.name not in ("name", "notes", "rudder_rate_limit")
]


@pytest.mark.parametrize("name", _REAL_FIELDS)
@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_non_finite_field_is_rejected_with_the_name(name: str, bad: float) -> None:
    with pytest.raises(ValueError, match=rf"^{name}: must be finite"):
        PAPER_AUV.replace(**{name: bad})


def test_non_numeric_field_is_rejected() -> None:
    with pytest.raises(TypeError, match="mass"):
        PAPER_AUV.replace(mass="1600")
    with pytest.raises(TypeError, match="z_g"):
        PAPER_AUV.replace(z_g=True)


def test_unknown_keywords_are_rejected() -> None:
    with pytest.raises(TypeError, match="Z_wwdot"):
        Vehicle(**_fields(PAPER_AUV), Z_wwdot=1.0)
    with pytest.raises(TypeError, match="masss"):
        PAPER_AUV.replace(masss=1.0)
    with pytest.raises(TypeError, match="M_uww"):
        PAPER_AUV.scaled(M_uww=1.2)


def test_scaled() -> None:
    v = PAPER_AUV.scaled(M_uw=1.2, M_uud=0.8)
    assert v.M_uw == pytest.approx(1.2 * PAPER_AUV.M_uw, rel=1e-15)
    assert v.M_uud == pytest.approx(0.8 * PAPER_AUV.M_uud, rel=1e-15)
    unchanged = {k: x for k, x in _fields(PAPER_AUV).items() if k not in ("M_uw", "M_uud")}
    assert {k: getattr(v, k) for k in unchanged} == unchanged
    with pytest.raises(ValueError, match="M_uw"):
        PAPER_AUV.scaled(M_uw=float("nan"))
    with pytest.raises(ValueError, match="X_uu"):  # validated: drag would become a thrust
        PAPER_AUV.scaled(X_uu=-1.0)
    with pytest.raises(ValueError, match="mass"):
        PAPER_AUV.scaled(mass=0.0)


def test_torpedo_coefficients_validation() -> None:
    with pytest.raises(ValueError, match="drag_coefficient"):
        dataclasses.replace(TABLE1, drag_coefficient=0.0)
    with pytest.raises(ValueError, match="density"):
        dataclasses.replace(TABLE1, density=-1.0)
    with pytest.raises(ValueError, match="mz_alpha"):
        dataclasses.replace(TABLE1, mz_alpha=float("nan"))
    b = dataclasses.replace(TABLE1, buoyancy=15000.0).to_vehicle()
    assert b.buoyancy == 15000.0 and b.weight == WEIGHT
    assert isinstance(TABLE1, TorpedoCoefficients)


# ------------------------------------------------------------- immutability
def test_vehicle_is_frozen_and_replace_copies() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        PAPER_AUV.mass = 1.0  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        TABLE1.drag_coefficient = 0.3  # type: ignore[misc]
    heavier = PAPER_AUV.replace(mass=1700.0, weight=1700.0 * 9.8, buoyancy=1700.0 * 9.8)
    assert heavier.mass == 1700.0 and PAPER_AUV.mass == 1600.0
    assert heavier.mass_matrix[0, 0] == pytest.approx(1700.0 + 31.588)
    assert PAPER_AUV.mass_matrix[0, 0] == pytest.approx(1600.0 + 31.588)
    assert PAPER_AUV.replace() == PAPER_AUV


def test_scaled_rejects_non_numeric_fields_and_bool_factors():
    with pytest.raises(TypeError, match="name"):
        PAPER_AUV.scaled(name=2.0)
    with pytest.raises(ValueError, match="mass"):
        PAPER_AUV.scaled(mass=True)
    with pytest.raises(TypeError, match="rudder_rate_limit"):
        PAPER_AUV.replace(rudder_rate_limit="x")
