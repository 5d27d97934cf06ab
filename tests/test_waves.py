"""Waves against a numerical integration along the hull (docs/plant.md, "Waves").

The inertia (Morison) force and moment of :class:`NearSurfaceWaves` are checked
against the strip force integrated numerically over the hull, for both wave
directions; the lift from the orbital velocity against the plant's own derivatives;
and the size of what the model neglects (the orbital velocity's variation along the
hull in the lift) by a strip estimate.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv_coord_env.dynamics import PAPER_AUV, coefficients, dynamics, level_flight_state
from auv_coord_env.faults.disturbances import SEA_WATER_DENSITY, Disturbances, NearSurfaceWaves

U, W, Q, X, Z, TH = range(6)
L, D = PAPER_AUV.length, 0.534  # the paper's hull: 7.738 m, S = 0.224 m^2
XI = np.linspace(-L / 2, L / 2, 4001)  # hull stations, nose at +L/2


def strip_force(waves: NearSurfaceWaves, height: float, x0: float, depth: float,
                t: float) -> tuple[float, float]:
    """(Z, M) of the Morison strip force f(xi) = C_M rho S dw/dt at x0 + xi, integrated
    numerically: Z = int f dxi, M = -int xi f dxi (nose-up positive)."""
    k, om = waves.wavenumber, waves.omega
    chi = waves.direction * k * (x0 + XI) - om * t  # phase 0
    accel = 0.5 * height * om**2 * math.exp(-k * depth) * np.cos(chi)  # down
    f = 2.0 * SEA_WATER_DENSITY * (math.pi * D**2 / 4) * accel
    return float(np.trapezoid(f, XI)), float(-np.trapezoid(XI * f, XI))


@pytest.mark.parametrize("direction", [1, -1], ids=["following", "head"])
@pytest.mark.parametrize("period", [5.0, 8.0, 14.0])
def test_inertia_force_and_moment_equal_the_integral_along_the_hull(direction, period):
    waves = NearSurfaceWaves.from_wave_height(1.0, period, L, D, direction=direction)
    x = np.zeros((1, 1, 6))
    worst = 0.0
    for x0, depth, t in ((0.0, 0.0, 0.0), (13.0, 5.0, 1.1), (-40.0, 12.0, 3.7),
                         (7.0, 2.0, 6.2)):
        x[..., X], x[..., Z] = x0, depth
        z_num, m_num = strip_force(waves, 1.0, x0, depth, t)
        f = waves.force(t, x, np.zeros((1, 1)))[0, 0]
        assert f[0] == 0.0
        assert f[1] == pytest.approx(z_num, rel=1e-6, abs=1e-6)
        assert f[2] == pytest.approx(m_num, rel=1e-6, abs=1e-6)
        worst = max(worst, abs(m_num))
    assert worst > 10.0  # the moment is really non-zero at these samples


def test_head_sea_reverses_the_moment_not_the_heave_force():
    x = np.zeros((1, 1, 6))
    x[..., X] = 3.0
    phase = np.zeros((1, 1))
    f = {d: NearSurfaceWaves.from_wave_height(1.0, 8.0, L, D, direction=d) for d in (1, -1)}
    # same amplitudes; a head sea is the following sea mirrored in x (chi(x) -> chi(-x))
    assert f[1].pitch_amplitude == f[-1].pitch_amplitude > 0
    mirror = x.copy()
    mirror[..., X] = -3.0
    a, b = f[1].force(0.7, x, phase)[0, 0], f[-1].force(0.7, mirror, phase)[0, 0]
    assert b[1] == pytest.approx(a[1], rel=1e-12) and b[2] == pytest.approx(-a[2], rel=1e-12)


def test_orbital_velocity_is_the_potential_flow_velocity_and_leads_the_acceleration():
    waves = NearSurfaceWaves.from_wave_height(2.0, 7.0, L, D, direction=-1)
    k, om = waves.wavenumber, waves.omega
    assert waves.orbital_velocity == pytest.approx(1.0 * om)  # a omega, a = H / 2
    st = Disturbances(waves=waves).make_state()
    st.reset(np.random.default_rng(0), (1, 3))
    x = level_flight_state((1, 3), 6.0, 0.0)
    x[0, :, Z] = [0.0, 4.0, 15.0]
    x[0, :, X] = [0.0, 20.0, -5.0]
    dt = 1e-4
    for t in (0.3, 2.9, 5.0):
        v = st.water_velocity(t, x)
        assert np.all(v[..., 0] == 0.0)  # the vertical component only
        # |w| decays as exp(-k z); dw/dt equals the acceleration the Morison force uses
        dw = (st.water_velocity(t + dt, x) - st.water_velocity(t - dt, x))[..., 1] / (2 * dt)
        z_force = st.external(t, x)[..., 1]
        accel = z_force / waves.heave_amplitude * (1.0 * om**2)  # a omega^2 e^-kz cos(chi)
        np.testing.assert_allclose(dw, accel, rtol=1e-6, atol=1e-9)
    amp = np.max(np.abs([st.water_velocity(t, x)[0, :, 1] for t in np.linspace(0, 7, 200)]),
                 axis=0)
    np.testing.assert_allclose(amp, om * np.exp(-k * x[0, :, Z]), rtol=2e-3)


def test_lift_moment_from_the_orbital_velocity_is_M_w_a_omega():
    """The reviewer's figures: a 1 m, 8 s wave gives M_w a omega = 1404 N m at z = 0 on
    the paper's vehicle, 4.1x the 342 N m of the inertia moment."""
    waves = NearSurfaceWaves.from_wave_height(1.0, 8.0, L, D)
    assert waves.pitch_amplitude == pytest.approx(342.1, abs=0.1)
    u0 = PAPER_AUV.cruise_speed
    p = coefficients(PAPER_AUV)
    st = Disturbances(waves=NearSurfaceWaves(period=8.0,
                                             orbital_velocity=waves.orbital_velocity)
                      ).make_state()
    st.reset(np.random.default_rng(1), (1, 1))
    x = level_flight_state((1, 1), u0, 0.0)
    moments = []
    for t in np.linspace(0.0, 8.0, 161):
        cur = st.water_velocity(t, x)
        dv = dynamics(0.0, x, 0.0, p, current=cur) - dynamics(0.0, x, 0.0, p)
        gen = PAPER_AUV.mass_matrix @ dv[0, 0, :3]  # the generalised force it adds
        w_w = cur[0, 0, 1]
        assert gen[2] == pytest.approx(-PAPER_AUV.M_uw * u0 * w_w, rel=1e-9, abs=1e-9)
        assert gen[1] == pytest.approx(-PAPER_AUV.Z_uw * u0 * w_w, rel=1e-9, abs=1e-9)
        moments.append(gen[2])
    m_w = PAPER_AUV.linear_derivatives()["M_w"]
    assert max(np.abs(moments)) == pytest.approx(m_w * 0.5 * waves.omega, rel=1e-3)
    assert m_w * 0.5 * waves.omega == pytest.approx(1404.4, abs=0.5)
    assert m_w * 0.5 * waves.omega / waves.pitch_amplitude == pytest.approx(4.1, abs=0.01)


def lift_strip_ratio(period: float) -> float:
    """Amplitude of the lift moment with the orbital velocity varying along the hull,
    over the centre-of-buoyancy value the plant uses: a strip estimate.

    The lumped moment M_uw u w is split into the slender-body Munk couple
    (X_udot - Z_wdot) u w, distributed as the added mass of a spheroidal hull
    (m_a ~ 1 - (2 xi / L)^2: M = U int m_a w_r dxi), and the rest, which acts with the
    heave lift Z_uw at its centre of pressure xi_L = -(M_uw - Munk) / Z_uw (4.0 m aft:
    the fins)."""
    v, u0 = PAPER_AUV, PAPER_AUV.cruise_speed
    k = NearSurfaceWaves(period=period).wavenumber
    munk = v.X_udot - v.Z_wdot
    xi_l = -(v.M_uw - munk) / v.Z_uw
    m_a = 1.0 - (2.0 * XI / L) ** 2
    m_a /= np.trapezoid(m_a, XI)
    chi = np.linspace(0.0, 2.0 * np.pi, 181)[:, None]
    w_r = np.sin(chi + k * XI)  # -w_w / (a omega e^-kz) along the hull
    strip = u0 * (munk * np.trapezoid(m_a * w_r, XI, axis=1)
                  + (v.M_uw - munk) * np.sin(chi[:, 0] + k * xi_l))
    return float(np.max(np.abs(strip)) / (u0 * v.M_uw))


def test_neglected_variation_along_the_hull_is_of_order_k_times_the_fin_lever():
    # docs/plant.md quotes these: +15 % at 8 s, +42 % at 6 s, +3 % at 12 s, -> 0 for long waves
    assert lift_strip_ratio(8.0) == pytest.approx(1.152, abs=0.005)
    assert lift_strip_ratio(6.0) == pytest.approx(1.417, abs=0.005)
    assert lift_strip_ratio(12.0) == pytest.approx(1.031, abs=0.005)
    assert lift_strip_ratio(40.0) == pytest.approx(1.0, abs=0.001)
