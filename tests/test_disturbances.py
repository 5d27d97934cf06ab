"""Tests for the disturbance, sensing/actuation fault and model-mismatch models.

Each test checks a physical or statistical property (decay laws, invariances,
stationary statistics, exact shifts), not a remembered number.  The plant's
``current`` argument is checked against an independent implementation of the same
relative-velocity model written here on top of the still-water plant
(:func:`dynamics_with_current`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from auv_coord_env.dynamics import integrate, plant
from auv_coord_env.dynamics.plant import coefficients, dynamics, level_flight_state
from auv_coord_env.dynamics.vehicle import PAPER_AUV, REMUS100
from auv_coord_env.faults.disturbances import (
    ActuatorDelay,
    Disturbances,
    NearSurfaceWaves,
    OceanCurrent,
    PitchMomentDisturbance,
    SensorNoise,
)
from auv_coord_env.faults.mismatch import HYDRODYNAMIC_FIELDS, ModelMismatch

U, W, Q, X, Z, TH = range(6)
P = coefficients(PAPER_AUV)
U0 = PAPER_AUV.cruise_speed


# ------------------------------------------------- an independent current model
def current_in_body(theta: np.ndarray, current: np.ndarray) -> np.ndarray:
    """``v_c^b = R(theta)^T v_c^n`` [m/s], shape ``(..., 2)`` (u_c, w_c)."""
    c, s = np.cos(theta), np.sin(theta)
    vn, vd = current[..., 0], current[..., 1]
    return np.stack((c * vn - s * vd, s * vn + c * vd), axis=-1)


def body_relative_velocity(x: np.ndarray, current: np.ndarray) -> np.ndarray:
    """``[u_r, w_r] = [u, w] - R^T v_c``, shape ``(..., 2)``."""
    return x[..., [U, W]] - current_in_body(x[..., TH], current)


def dynamics_with_current(t, x, delta, params, current, external=None):
    """The relative-velocity model (Fossen 2011, sec. 8.3) built on the still-water
    plant: forces at ``v_r``, ``v_dot = v_r_dot + [-q w_c, q u_c]``, kinematics on the
    velocity over ground.  The reference for the plant's native ``current``."""
    vc = current_in_body(x[..., TH], current)
    xr = np.array(x, dtype=float, copy=True)
    xr[..., U] = x[..., U] - vc[..., 0]
    xr[..., W] = x[..., W] - vc[..., 1]
    out = dynamics(t, xr, delta, params, external)
    q = x[..., Q]
    out[..., U] -= q * vc[..., 1]
    out[..., W] += q * vc[..., 0]
    u, w, th = x[..., U], x[..., W], x[..., TH]
    c, s = np.cos(th), np.sin(th)
    out[..., X] = u * c + w * s
    out[..., Z] = -u * s + w * c
    return out


def random_states(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    x = level_flight_state(shape, U0, 20.0)
    x[..., W] = rng.uniform(-0.5, 0.5, shape)
    x[..., Q] = rng.uniform(-0.1, 0.1, shape)
    x[..., X] = rng.uniform(-50.0, 50.0, shape)
    x[..., Z] += rng.uniform(-5.0, 5.0, shape)
    x[..., TH] = rng.uniform(-0.3, 0.3, shape)
    return x


def everything_on() -> Disturbances:
    return Disturbances(
        current=OceanCurrent(north=0.3, down=0.01),
        waves=NearSurfaceWaves(heave_amplitude=500.0, pitch_amplitude=200.0, period=7.0),
        pitch_moment=PitchMomentDisturbance(mean=50.0, spread=20.0, sigma=100.0, tau=10.0),
        sensor_noise=SensorNoise(depth_std=0.1, pitch_std=0.01, depth_bias_max=0.2),
        actuator_delay=ActuatorDelay(steps=2),
    )


# --------------------------------------------------------------------------- all off
def test_all_off_is_exactly_the_fault_free_path():
    rng = np.random.default_rng(0)
    x = random_states(rng, (3, 4))
    before = rng.bit_generator.state
    dist = Disturbances()
    assert not dist.enabled and not dist.has_external
    st = dist.make_state()
    st.reset(rng, (3, 4))
    ext = st.external(0.5, x)
    assert ext.shape == (3, 4, 3) and np.all(ext == 0.0)
    cur = st.current_at(x)
    assert cur.shape == (3, 4, 2) and np.all(cur == 0.0)
    assert st.measure(x) is x
    cmd = rng.uniform(-0.2, 0.2, (3, 4))
    state_after_cmd = rng.bit_generator.state
    assert st.actuator(cmd) is cmd
    st.reset(rng, (3, 4), mask=np.array([True, False, True]))
    assert rng.bit_generator.state == state_after_cmd  # nothing drawn by the disturbances
    assert before != state_after_cmd  # (the test's own draw did move the stream)
    # The plant step with the all-off external is bit-identical to no external.
    rudder = np.zeros((3, 4))
    a = integrate.step(x, rudder, cmd, P, 0.1, 2, t=0.0, external=ext)
    b = integrate.step(x, rudder, cmd, P, 0.1, 2, t=0.0)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_unknown_keys_and_bad_values_are_errors_naming_them():
    with pytest.raises(TypeError, match="bogus"):
        Disturbances.from_dict({"bogus": {}})
    with pytest.raises(TypeError, match="sigmaa"):
        Disturbances.from_dict({"pitch_moment": {"sigmaa": 1.0}})
    with pytest.raises(TypeError):
        OceanCurrent(speed=1.0)  # type: ignore[call-arg]
    with pytest.raises(ValueError, match="tau"):
        PitchMomentDisturbance(sigma=1.0, tau=0.0)
    with pytest.raises(ValueError, match="depth_std"):
        SensorNoise(depth_std=-0.1)
    with pytest.raises(ValueError, match="steps"):
        ActuatorDelay(steps=-1)
    with pytest.raises(ValueError, match="profile_depths"):
        OceanCurrent(profile_depths=(10.0, 5.0), profile_north=(0.1, 0.2))
    with pytest.raises(ValueError, match="direction"):
        NearSurfaceWaves(direction=0)
    dist = everything_on()
    assert Disturbances.from_dict(dist.to_dict()) == dist
    st = dist.make_state()
    with pytest.raises(RuntimeError, match="reset"):
        st.external(0.0, np.zeros((1, 1, 6)))
    st.reset(np.random.default_rng(0), (2, 3))
    with pytest.raises(ValueError, match="mask"):
        st.reset(np.random.default_rng(0), (2, 3), mask=np.array([True, False, True]))
    with pytest.raises(ValueError, match="x: expected a state of shape"):
        st.external(0.0, np.zeros((2, 4, 6)))


# --------------------------------------------------------------------------- pitch moment
def test_constant_pitch_moment_shifts_the_acceleration_by_minv_m():
    rng = np.random.default_rng(1)
    moment = 750.0
    st = Disturbances(pitch_moment=PitchMomentDisturbance(mean=moment)).make_state()
    st.reset(rng, (2, 3))
    x = random_states(rng, (2, 3))
    delta = rng.uniform(-0.1, 0.1, (2, 3))
    ext = st.external(0.0, x)
    assert np.all(ext[..., :2] == 0.0) and np.all(ext[..., 2] == moment)
    diff = dynamics(0.0, x, delta, P, ext) - dynamics(0.0, x, delta, P)
    expected = P.minv @ np.array([0.0, 0.0, moment])
    np.testing.assert_allclose(diff[..., :3], np.broadcast_to(expected, (2, 3, 3)),
                               rtol=1e-9, atol=1e-12)
    assert np.all(diff[..., 3:] == 0.0)  # kinematics untouched
    # The paper's n_theta [rad/s^2] maps to the moment through I_yy - M_qdot.
    pm = PitchMomentDisturbance.from_acceleration(PAPER_AUV, mean=0.01)
    assert pm.mean == pytest.approx(0.01 * PAPER_AUV.pitch_inertia)


def test_gauss_markov_moment_statistics_and_seed():
    sigma, tau, dt, steps = 80.0, 5.0, 1.0, 4000
    dist = Disturbances(pitch_moment=PitchMomentDisturbance(mean=30.0, sigma=sigma, tau=tau))

    def path(seed: int) -> np.ndarray:
        st = dist.make_state()
        st.reset(np.random.default_rng(seed), (16, 8))
        x = np.zeros((16, 8, 6))
        return np.array([st.external(k * dt, x)[..., 2] for k in range(steps)])

    n = path(3)
    assert np.array_equal(n, path(3))
    assert not np.array_equal(n, path(4))
    dev = n - 30.0
    # Started stationary: the first sample already has std sigma (128 vehicles).
    assert np.std(dev[0]) == pytest.approx(sigma, rel=0.25)
    # 128 chains * 4000 s / (2 tau) ~ 5e4 independent samples: std within ~1 %.
    assert np.mean(dev) == pytest.approx(0.0, abs=0.05 * sigma)
    assert np.std(dev) == pytest.approx(sigma, rel=0.03)
    # Autocorrelation exp(-h/tau): lag 1 s and lag tau.
    var = np.mean(dev * dev)
    for lag in (1, int(tau)):
        rho = np.mean(dev[lag:] * dev[:-lag]) / var
        assert rho == pytest.approx(math.exp(-lag * dt / tau), abs=0.03)
    tau_hat = -dt / math.log(np.mean(dev[1:] * dev[:-1]) / var)
    assert tau_hat == pytest.approx(tau, rel=0.1)


def test_gauss_markov_is_exact_for_any_step_and_per_vehicle_spread():
    # Same time grid in one go or two halves (exact transition): same distribution.
    pm = PitchMomentDisturbance(mean=10.0, spread=5.0, sigma=50.0, tau=20.0)
    st = Disturbances(pitch_moment=pm).make_state()
    st.reset(np.random.default_rng(5), (400, 5))
    x = np.zeros((400, 5, 6))
    n0 = st.external(0.0, x)[..., 2]
    const = st._n_const.copy()
    assert np.all(np.abs(const - 10.0) <= 5.0) and np.std(const) > 1.0
    assert np.array_equal(st.external(0.0, x)[..., 2], n0)  # same t: unchanged
    n1 = st.external(20.0, x)[..., 2]  # one step of length tau
    rho = np.corrcoef((n0 - const).ravel(), (n1 - const).ravel())[0, 1]
    assert rho == pytest.approx(math.exp(-1.0), abs=0.06)
    with pytest.raises(ValueError, match="t"):
        st.external(10.0, x)


# --------------------------------------------------------------------------- waves
def test_waves_decay_with_depth_and_have_zero_mean():
    waves = NearSurfaceWaves(heave_amplitude=1000.0, pitch_amplitude=300.0, period=6.0)
    k = waves.wavenumber
    assert k == pytest.approx((2 * math.pi / 6.0) ** 2 / waves.gravity)
    st = Disturbances(waves=waves).make_state()
    st.reset(np.random.default_rng(2), (1, 2))
    x = np.zeros((1, 2, 6))
    x[0, :, Z] = [3.0, 13.0]  # two depths, same along-track position
    for t in np.linspace(0.0, 6.0, 7)[:-1] + 0.37:
        f = st.external(t, x)
        if abs(f[0, 0, 1]) > 1.0:
            assert f[0, 1, 1] / f[0, 0, 1] == pytest.approx(math.exp(-k * 10.0), rel=1e-9)
        if abs(f[0, 0, 2]) > 1.0:
            assert f[0, 1, 2] / f[0, 0, 2] == pytest.approx(math.exp(-k * 10.0), rel=1e-9)
        assert np.all(f[..., 0] == 0.0)
    # Zero mean over one period, amplitude exp(-k z) * amplitude.
    ts = np.arange(64) * (6.0 / 64)
    f = np.array([st.external(t, x) for t in ts])
    np.testing.assert_allclose(f.mean(axis=0), 0.0, atol=1e-9)
    assert np.max(np.abs(f[:, 0, 0, 1])) == pytest.approx(1000.0 * math.exp(-3 * k), rel=0.01)
    # Deep-water wavelength g T^2 / (2 pi): periodic in x, opposite at half a wavelength.
    lam = waves.wavelength
    assert lam == pytest.approx(waves.gravity * 36.0 / (2 * math.pi))
    st3 = Disturbances(waves=waves).make_state()
    st3.reset(np.random.default_rng(2), (1, 3))
    x3 = np.zeros((1, 3, 6))
    x3[0, :, X] = [7.0, 7.0 + lam, 7.0 + lam / 2]
    f = st3.external(1.3, x3)
    np.testing.assert_allclose(f[0, 1], f[0, 0], atol=1e-9)
    np.testing.assert_allclose(f[0, 2], -f[0, 0], atol=1e-9)


def test_wave_amplitudes_from_height_short_hull_limit_and_phase_draws():
    # A hull much shorter than the wavelength feels C_M rho V times the water acceleration.
    h, period, length, d = 2.0, 9.0, 0.5, 0.1
    waves = NearSurfaceWaves.from_wave_height(h, period, length, d)
    omega = 2 * math.pi / period
    volume = math.pi * d**2 / 4 * length
    assert waves.heave_amplitude == pytest.approx(2.0 * 1025.0 * volume * (h / 2) * omega**2,
                                                  rel=1e-3)
    assert waves.pitch_amplitude > 0
    # Different worlds get different phases; vehicles of a world share one.
    st = Disturbances(waves=waves).make_state()
    st.reset(np.random.default_rng(0), (5, 3))
    f = st.external(0.0, np.zeros((5, 3, 6)))
    assert np.all(f[:, 1:] == f[:, :1]) and len(np.unique(f[:, 0, 1])) == 5


# --------------------------------------------------------------------------- sensors
def test_sensor_noise_statistics_and_state_untouched():
    noise = SensorNoise(depth_std=0.2, pitch_std=0.01, pitch_rate_std=0.002,
                        depth_bias=0.5, pitch_bias=-0.02, pitch_rate_bias=0.001)
    st = Disturbances(sensor_noise=noise).make_state()
    rng = np.random.default_rng(7)
    st.reset(rng, (200, 50))
    x = random_states(rng, (200, 50))
    x_copy = x.copy()
    meas = st.measure(x)
    assert np.array_equal(x, x_copy) and meas is not x  # the plant state is not modified
    err = meas - x
    assert np.all(err[..., [U, W, X]] == 0.0)
    for idx, std, bias in ((Z, 0.2, 0.5), (TH, 0.01, -0.02), (Q, 0.002, 0.001)):
        assert np.mean(err[..., idx]) == pytest.approx(bias, abs=4 * std / 100)
        assert np.std(err[..., idx]) == pytest.approx(std, rel=0.03)
    assert not np.array_equal(st.measure(x), meas)  # fresh white noise every call


def test_sensor_random_bias_is_per_vehicle_and_held_over_the_episode():
    noise = SensorNoise(depth_bias_max=0.3, pitch_rate_bias_max=0.01)
    st = Disturbances(sensor_noise=noise).make_state()
    rng = np.random.default_rng(8)
    st.reset(rng, (100, 10))
    x = random_states(rng, (100, 10))
    e1, e2 = st.measure(x) - x, st.measure(x) - x
    assert np.array_equal(e1, e2)  # no white noise: the bias is constant in an episode
    assert np.all(np.abs(e1[..., Z]) <= 0.3) and np.all(np.abs(e1[..., Q]) <= 0.01)
    assert np.all(e1[..., TH] == 0.0)
    assert np.std(e1[..., Z]) == pytest.approx(0.3 / math.sqrt(3), rel=0.1)  # U(-a, a)
    mask = np.zeros(100, dtype=bool)
    mask[:50] = True
    st.reset(rng, (100, 10), mask=mask)
    e3 = st.measure(x) - x
    assert np.array_equal(e3[50:], e1[50:]) and not np.any(e3[:50, :, Z] == e1[:50, :, Z])


# --------------------------------------------------------------------------- actuator
def test_actuator_delay_shifts_by_exactly_k_steps_and_resets_per_world():
    k, steps = 3, 12
    st = Disturbances(actuator_delay=ActuatorDelay(steps=k)).make_state()
    rng = np.random.default_rng(9)
    st.reset(rng, (2, 4))
    cmds = rng.uniform(-0.2, 0.2, (steps, 2, 4))
    out = np.array([st.actuator(c) for c in cmds])
    assert np.all(out[:k] == 0.0)
    assert np.array_equal(out[k:], cmds[:-k])
    st.reset(rng, (2, 4), mask=np.array([True, False]))
    more = rng.uniform(-0.2, 0.2, (k + 1, 2, 4))
    out2 = np.array([st.actuator(c) for c in more])
    assert np.all(out2[:k, 0] == 0.0)  # world 0 starts afresh with a centred rudder
    assert np.array_equal(out2[:k, 1], cmds[-k:, 1])  # world 1 continues its FIFO
    assert np.array_equal(out2[k], more[0])


# --------------------------------------------------------------------------- current
def test_body_relative_velocity_of_a_vehicle_drifting_with_the_current():
    rng = np.random.default_rng(10)
    theta = rng.uniform(-0.5, 0.5, (4, 3))
    cur = np.stack((rng.uniform(-1, 1, (4, 3)), rng.uniform(-0.1, 0.1, (4, 3))), axis=-1)
    x = np.zeros((4, 3, 6))
    x[..., TH] = theta
    x[..., [U, W]] = current_in_body(theta, cur)  # moving with the water
    np.testing.assert_allclose(body_relative_velocity(x, cur), 0.0, atol=1e-15)
    # ... and that velocity over ground is the current (kinematics R(theta) v).
    f = dynamics(0.0, x, 0.0, P)
    np.testing.assert_allclose(f[..., X], cur[..., 0], atol=1e-15)
    np.testing.assert_allclose(f[..., Z], cur[..., 1], atol=1e-15)
    # Level vehicle in a head current of 0.5 m/s: the water passes at u + 0.5.
    x1 = level_flight_state((1,), 2.0, 10.0)
    np.testing.assert_allclose(body_relative_velocity(x1, np.array([[-0.5, 0.0]])), [[2.5, 0.0]])


def test_uniform_current_carries_an_unpowered_vehicle_without_relative_flow():
    still = PAPER_AUV.replace(thrust=0.0)
    p = coefficients(still)
    x = level_flight_state((1,), 0.5, 10.0)
    cur = np.array([[0.5, 0.0]])
    f = dynamics_with_current(0.0, x, 0.0, p, cur)
    np.testing.assert_allclose(f[..., :3], 0.0, atol=1e-12)  # no relative flow: no force
    assert f[0, X] == pytest.approx(0.5)
    # In still water the same unpowered vehicle is braked by its drag.
    assert dynamics(0.0, x, 0.0, p)[0, U] < -1e-3


def rk4(f, x, dt, n):
    for _ in range(n):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * (k2 + k3) + k4)
    return x


@pytest.mark.parametrize("vehicle", [PAPER_AUV, REMUS100], ids=["paper", "remus100"])
def test_uniform_current_is_a_galilean_change_of_frame(vehicle):
    """In a uniform current the motion relative to the water is the still-water motion."""
    p = coefficients(vehicle)
    u0 = vehicle.cruise_speed
    delta = np.array([0.05, -0.03])
    cur = np.array([[0.4 * u0, 0.02 * u0], [-0.3 * u0, -0.01 * u0]])
    x_still = level_flight_state((2,), u0, 20.0)
    x_still[:, W] = [0.1, -0.05]
    x_still[:, Q] = [0.02, -0.03]
    x_still[:, TH] = [0.1, -0.2]
    x_cur = x_still.copy()
    x_cur[:, [U, W]] += current_in_body(x_still[:, TH], cur)
    dt, n = 0.02, 500
    end_still = rk4(lambda s: dynamics(0.0, s, delta, p), x_still, dt, n)
    end_cur = rk4(lambda s: dynamics_with_current(0.0, s, delta, p, cur), x_cur, dt, n)
    assert np.ptp(end_still[:, TH] - x_still[:, TH]) > 0.05  # it really manoeuvred
    np.testing.assert_allclose(end_cur[:, [Q, TH]], end_still[:, [Q, TH]], atol=1e-8)
    np.testing.assert_allclose(body_relative_velocity(end_cur, cur), end_still[:, [U, W]],
                               atol=1e-8)
    np.testing.assert_allclose(end_cur[:, [X, Z]], end_still[:, [X, Z]] + cur * dt * n,
                               atol=1e-7)
    # An equivalent external force cannot do this: compare a current-blind plant.
    end_blind = rk4(lambda s: dynamics(0.0, s, delta, p), x_cur, dt, n)
    assert np.max(np.abs(end_blind[:, TH] - end_still[:, TH])) > 1e-3


def test_ocean_current_profile():
    cur = OceanCurrent(down=0.01, profile_depths=(0.0, 10.0, 50.0), profile_north=(0.5, 0.3, 0.0))
    z = np.array([[-1.0, 0.0, 5.0, 10.0, 30.0, 80.0]])
    v = cur.velocity(z)
    np.testing.assert_allclose(v[..., 0], [[0.5, 0.5, 0.4, 0.3, 0.15, 0.0]])
    assert np.all(v[..., 1] == 0.01)
    st = Disturbances(current=cur).make_state()
    st.reset(np.random.default_rng(0), (1, 6))
    x = np.zeros((1, 6, 6))
    x[..., Z] = z
    np.testing.assert_array_equal(st.current_at(x), v)
    assert OceanCurrent(north=-0.2).velocity(np.zeros(3))[:, 0].tolist() == [-0.2] * 3
    with pytest.raises(ValueError, match="north"):
        OceanCurrent(north=0.1, profile_depths=(0.0,), profile_north=(0.2,))


def test_plant_current_matches_the_reference_and_is_bit_identical_when_off():
    rng = np.random.default_rng(11)
    x = random_states(rng, (3, 4))
    delta = rng.uniform(-0.2, 0.2, (3, 4))
    cur = np.stack((rng.uniform(-1, 1, (3, 4)), rng.uniform(-0.1, 0.1, (3, 4))), axis=-1)
    ext = rng.normal(0.0, 100.0, (3, 4, 3))
    np.testing.assert_allclose(plant.dynamics(0.0, x, delta, P, ext, current=cur),
                               dynamics_with_current(0.0, x, delta, P, cur, ext),
                               rtol=1e-12, atol=1e-12)
    zero = np.zeros((3, 4, 2))
    assert np.array_equal(plant.dynamics(0.0, x, delta, P, ext, current=zero),
                          plant.dynamics(0.0, x, delta, P, ext))
    rudder = np.zeros((3, 4))
    a = integrate.step(x, rudder, delta, P, 0.1, 2, current=cur)
    b = (rk4(lambda s: dynamics_with_current(0.0, s, a[1], P, cur), x, 0.05, 2), a[1])
    np.testing.assert_allclose(a[0], b[0], rtol=1e-12, atol=1e-12)
    assert np.array_equal(integrate.step(x, rudder, delta, P, 0.1, 2, current=None)[0],
                          integrate.step(x, rudder, delta, P, 0.1, 2)[0])


# --------------------------------------------------------------------------- mismatch
def test_mismatch_samples_within_bounds_and_give_per_vehicle_plants():
    mm = ModelMismatch(relative={"M_uw": 0.2, "M_uq": 0.1, "Z_uw": 0.3}, z_g=0.01, buoyancy=50.0)
    rng = np.random.default_rng(12)
    vehicles = mm.sample(PAPER_AUV, rng, (4, 5))
    assert vehicles.shape == (4, 5)
    flat = list(vehicles.ravel())
    for name, r in mm.bounds.items():
        vals = np.array([getattr(v, name) for v in flat])
        nominal = getattr(PAPER_AUV, name)
        assert np.all(np.abs(vals / nominal - 1.0) <= r) and np.std(vals) > 0
    assert all(abs(v.z_g - PAPER_AUV.z_g) <= 0.01 for v in flat)
    assert all(abs(v.buoyancy - PAPER_AUV.buoyancy) <= 50.0 for v in flat)
    assert all(v.M_uud == PAPER_AUV.M_uud and v.mass == PAPER_AUV.mass for v in flat)
    pc = coefficients(vehicles)
    assert pc.shape == (4, 5) and len(np.unique(pc.M_uw)) == 20
    # Same seed, same vehicles; another seed, others.
    assert list(mm.sample(PAPER_AUV, np.random.default_rng(12), (4, 5)).ravel()) == flat
    assert list(mm.sample(PAPER_AUV, np.random.default_rng(13), (4, 5)).ravel()) != flat


def test_mismatch_refuses_a_z_g_bound_that_could_make_the_vehicle_top_heavy():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match=r"z_g: the bound must be < z_g - z_b = 0.03 m"):
        ModelMismatch(z_g=0.03).sample(PAPER_AUV, rng, (2,))
    assert all(v.z_g > 0 for v in ModelMismatch(z_g=0.029).sample(PAPER_AUV, rng, (50,)))


def test_mismatch_zero_bounds_are_nominal_and_draw_nothing():
    rng = np.random.default_rng(14)
    before = rng.bit_generator.state
    for mm in (ModelMismatch(), ModelMismatch.uniform(0.0)):
        assert not mm.enabled
        vehicles = mm.sample(REMUS100, rng, (2, 3))
        assert all(v == REMUS100 for v in vehicles.ravel())
    assert rng.bit_generator.state == before
    mm = ModelMismatch.uniform(0.15)
    assert set(mm.bounds) == set(HYDRODYNAMIC_FIELDS)
    assert hash(mm) == hash(ModelMismatch.uniform(0.15))  # frozen and hashable


def test_mismatch_validation_names_the_field():
    with pytest.raises(TypeError, match="M_uwx"):
        ModelMismatch(relative={"M_uwx": 0.1})
    with pytest.raises(ValueError, match="M_uw"):
        ModelMismatch(relative={"M_uw": -0.1})
    with pytest.raises(ValueError, match="M_uw"):
        ModelMismatch(relative={"M_uw": 1.0})  # could flip the sign
    with pytest.raises(ValueError, match="x_g"):
        ModelMismatch(x_g=-0.01)
    with pytest.raises(TypeError, match="mass_ratio"):
        ModelMismatch.uniform(0.1, mass_ratio=0.1)
    with pytest.raises(TypeError):
        ModelMismatch(bogus=1.0)  # type: ignore[call-arg]
    # A draw that makes an invalid vehicle is reported, not silently clipped.
    huge = ModelMismatch(buoyancy=2.0 * PAPER_AUV.buoyancy)
    with pytest.raises(ValueError, match="buoyancy"):
        huge.sample(PAPER_AUV, np.random.default_rng(0), (50,))
    assert dataclasses.is_dataclass(huge)
