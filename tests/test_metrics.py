"""Tests for auv_coord_env.metrics against hand-computed values."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from auv_coord_env import metrics
from auv_coord_env.metrics import (
    Interval,
    ProportionInterval,
    depth_error,
    final_abs_max,
    iae,
    integral_square,
    mean_ci,
    overshoot,
    pitch_sync_rms,
    proportion_ci,
    rollout_metrics,
    settling_time,
    sign_changes,
    surface_convergence_time,
    total_variation,
)


def col(*values):
    """One vehicle as a (T, 1) column."""
    return np.array(values, dtype=float)[:, None]


# ---------------------------------------------------------------------------
# depth_error
# ---------------------------------------------------------------------------


def test_depth_error_scalar_reference():
    z = np.array([[1.0, 2.0], [3.0, 4.0]])
    # z - 2 elementwise
    np.testing.assert_array_equal(depth_error(z, 2.0), [[-1.0, 0.0], [1.0, 2.0]])


def test_depth_error_time_varying_reference_broadcasts_over_vehicles():
    z = np.array([[1.0, 2.0], [3.0, 4.0]])
    # row 0 minus 1, row 1 minus 2
    out = depth_error(z, np.array([1.0, 2.0]))
    assert out.shape == (2, 2)
    np.testing.assert_array_equal(out, [[0.0, 1.0], [1.0, 2.0]])


def test_one_dimensional_signal_is_one_vehicle():
    out = depth_error(np.array([0.0, 1.0, 3.0]), 1.0)
    assert out.shape == (3, 1)
    np.testing.assert_array_equal(out[:, 0], [-1.0, 0.0, 2.0])


# ---------------------------------------------------------------------------
# settling_time / surface_convergence_time
# ---------------------------------------------------------------------------


def test_settling_time_step_into_band():
    t = [0.0, 1.0, 2.0, 3.0, 4.0]
    # |err| <= 0.2 from sample 2 on -> t = 2
    assert settling_time(t, col(1.0, 0.5, 0.1, 0.05, 0.0), 0.2) == 2.0


def test_settling_time_waits_for_slowest_vehicle():
    t = [0.0, 1.0, 2.0, 3.0, 4.0]
    err = np.column_stack([[1.0, 0.5, 0.1, 0.05, 0.0], [0.0, 0.0, 0.3, 0.1, 0.1]])
    # vehicle 0 inside from t=2, vehicle 1 leaves at t=2, back inside from t=3 -> 3
    assert settling_time(t, err, 0.2) == 3.0


def test_settling_time_counts_only_final_entry():
    t = [0.0, 1.0, 2.0, 3.0, 4.0]
    # inside at t=0 and t=2, but out again at t=3 -> settles at t=4
    assert settling_time(t, col(0.1, 0.5, 0.1, -0.3, 0.1), 0.2) == 4.0


def test_settling_time_band_is_inclusive_and_sign_symmetric():
    # |-0.25| > 0.25? no: 0.25 <= 0.25 is inside (0.25 exact in binary) -> t=1
    assert settling_time([0.0, 1.0, 2.0], col(0.5, -0.25, 0.25), 0.25) == 1.0


def test_settling_time_always_inside_returns_first_time():
    assert settling_time([3.0, 4.0, 5.0], col(0.0, 0.1, -0.1), 0.2) == 3.0


def test_settling_time_non_uniform_grid():
    # outside until index 1 (t=0.5), inside from index 2 -> t[2] = 2.0
    assert settling_time([0.0, 0.5, 2.0, 2.1], col(1.0, 1.0, 0.0, 0.0), 0.2) == 2.0


def test_settling_time_none_when_end_outside_band():
    assert settling_time([0.0, 1.0, 2.0], col(0.0, 0.0, 0.3), 0.2) is None
    # one vehicle settled, the other not -> still None
    err = np.column_stack([[1.0, 0.0, 0.0], [1.0, 1.0, -0.5]])
    assert settling_time([0.0, 1.0, 2.0], err, 0.2) is None


def test_settling_time_returns_plain_float():
    out = settling_time(np.array([0.0, 1.0]), col(1.0, 0.0), 0.5)
    assert type(out) is float and out == 1.0


def test_surface_convergence_time_matches_definition():
    t = [0.0, 1.0, 2.0, 3.0, 4.0]
    s = np.column_stack([[1.0, 0.5, 0.01, 0.03, 0.01], [1.0, 0.1, 0.0, 0.0, 0.0]])
    # band 0.02: row 3 has 0.03 outside; row 4 inside -> 4.0
    assert surface_convergence_time(t, s, 0.02) == 4.0
    # band 0.05: row 1 has 0.5 outside, rows 2.. inside -> 2.0
    assert surface_convergence_time(t, s, 0.05) == 2.0
    assert surface_convergence_time(t, s, 0.001) is None


# ---------------------------------------------------------------------------
# iae / integral_square
# ---------------------------------------------------------------------------


def test_iae_ramp():
    t = [0.0, 1.0, 2.0, 3.0]
    # trapezoid of a linear ramp is exact: int_0^3 t dt = 9/2 = 4.5
    assert iae(t, col(0.0, 1.0, 2.0, 3.0)) == pytest.approx(4.5, rel=1e-12)


def test_iae_sums_over_vehicles_and_uses_absolute_value():
    t = [0.0, 1.0, 2.0, 3.0]
    err = np.column_stack([[0.0, 1.0, 2.0, 3.0], [0.0, -1.0, -2.0, -3.0]])
    # 4.5 + 4.5
    assert iae(t, err) == pytest.approx(9.0, rel=1e-12)


def test_iae_non_uniform_grid():
    # |err| = [2, 2, 0] on t = [0, 1, 3]: 2*1 + (2+0)/2*2 = 4
    assert iae([0.0, 1.0, 3.0], col(2.0, 2.0, 0.0)) == pytest.approx(4.0, rel=1e-12)


def test_iae_is_sample_based_across_a_zero_crossing():
    # trapezoid on |err| samples: (|1| + |-1|)/2 * 1 = 1 (not the exact 0.5)
    assert iae([0.0, 1.0], col(1.0, -1.0)) == pytest.approx(1.0, rel=1e-12)


def test_integral_square():
    t = [0.0, 1.0, 2.0]
    x = np.column_stack([[0.0, 1.0, 2.0], [0.1, 0.1, 0.1]])
    # vehicle 0: squares [0, 1, 4] -> (0+1)/2 + (1+4)/2 = 3.0
    # vehicle 1: 0.01 * 2 s = 0.02                        total 3.02
    assert integral_square(t, x) == pytest.approx(3.02, rel=1e-12)


def test_exponential_decay_iae_and_settling_time():
    amplitude, tau, band = 2.0, 1.5, 0.1
    t = np.linspace(0.0, 20.0, 20001)  # dt = 1 ms
    err = amplitude * np.exp(-t / tau)
    # int_0^inf A e^{-t/tau} dt = A tau = 3.0 (tail beyond 20 s is ~5e-6)
    assert iae(t, err) == pytest.approx(amplitude * tau, rel=1e-3)
    # A e^{-t/tau} = band  <=>  t = tau ln(A / band) = 1.5 ln 20 = 4.4935984103309865
    ts = settling_time(t, err, band)
    assert ts == pytest.approx(4.4935984103309865, abs=2e-3)
    # the sampled settling time is the first sample at or after the exact one
    assert 4.4935984103309865 <= ts < 4.4935984103309865 + 1e-3 + 1e-12


def test_exponential_decay_fleet_settles_with_slowest_vehicle():
    t = np.linspace(0.0, 30.0, 30001)
    err = np.column_stack([2.0 * np.exp(-t / 1.0), -2.0 * np.exp(-t / 3.0)])
    # slowest: 3 ln(20) = 8.987196820661973 ; IAE = 2*1 + 2*3 = 8
    assert settling_time(t, err, 0.1) == pytest.approx(8.987196820661973, abs=2e-3)
    assert iae(t, err) == pytest.approx(8.0, rel=1e-3)


# ---------------------------------------------------------------------------
# final_abs_max / overshoot
# ---------------------------------------------------------------------------


def test_final_abs_max_uses_last_sample_only():
    err = np.array([[5.0, -5.0], [0.1, -0.3]])
    # last row |0.1|, |-0.3| -> 0.3 (the 5s in row 0 are ignored)
    assert final_abs_max(err) == pytest.approx(0.3)


def test_overshoot_diving_vehicle_by_half_metre():
    # from 0 m to 10 m, peaks at 10.5 m -> 0.5
    assert overshoot(col(0.0, 5.0, 10.5, 10.25, 10.0), 10.0) == pytest.approx(0.5)


def test_overshoot_rising_vehicle():
    # from 20 m up to 10 m, reaches 9.75 m -> 10 - 9.75 = 0.25
    assert overshoot(col(20.0, 12.0, 9.75, 10.0), 10.0) == pytest.approx(0.25)


def test_overshoot_is_max_over_fleet():
    z = np.column_stack([[0.0, 5.0, 10.5, 10.0], [20.0, 12.0, 9.75, 10.0]])
    # max(0.5, 0.25)
    assert overshoot(z, 10.0) == pytest.approx(0.5)


def test_overshoot_zero_without_crossing():
    z = np.column_stack([[0.0, 5.0, 9.0, 10.0], [20.0, 15.0, 11.0, 10.0]])
    # neither vehicle passes 10 m; going back the other way is not overshoot
    assert overshoot(z, 10.0) == 0.0
    # a diving vehicle that bounces up (shallower) never went past the target
    assert overshoot(col(0.0, 8.0, 6.0, 9.0), 10.0) == 0.0


def test_overshoot_time_varying_reference_is_sample_wise():
    z_d = np.array([10.0, 10.0, 12.0, 12.0])
    z = col(0.0, 11.0, 12.5, 12.0)
    # diving (z0 < z_d0); z - z_d = [-10, 1, 0.5, 0] -> 1.0
    # (a constant 10 m reference would give 2.5 instead)
    assert overshoot(z, z_d) == pytest.approx(1.0)


def test_overshoot_starting_on_target_uses_else_branch():
    # z0 == z_d -> "else" branch: max(0, z_d - min z) = 10 - 9.5 = 0.5
    assert overshoot(col(10.0, 9.5, 10.25), 10.0) == pytest.approx(0.5)


# ---------------------------------------------------------------------------
# sign_changes / total_variation
# ---------------------------------------------------------------------------


def test_sign_changes_square_waves():
    x = np.column_stack([[1, 1, -1, -1, 1, 1, -1, -1], [1, -1, 1, -1, 1, -1, 1, -1]]).astype(float)
    # vehicle 0: period-4 square wave, 3 flips; vehicle 1: alternating, 7 flips
    out = sign_changes(x)
    assert out == 10 and type(out) is int


def test_sign_changes_zeros_neither_count_nor_break_a_run():
    assert sign_changes(col(1.0, 0.0, 0.0, 1.0)) == 0  # + 0 0 + : no flip
    assert sign_changes(col(1.0, 0.0, -1.0)) == 1  # + 0 - : one flip


def test_sign_changes_deadband():
    x = col(0.5, 0.0, -0.01, 0.5, -0.5)
    # deadband 0: only the exact 0 is skipped -> + - + - : 3 flips
    assert sign_changes(x) == 3
    # deadband 0.05: 0 and -0.01 skipped -> + + - : 1 flip
    assert sign_changes(x, deadband=0.05) == 1
    # the band is inclusive: |-0.01| <= 0.01 is skipped too -> 1 flip
    assert sign_changes(x, deadband=0.01) == 1


def test_total_variation():
    x = np.column_stack([[0.0, 1.0, -1.0, 2.0], [0.0, 0.0, 0.0, 0.5]])
    # vehicle 0: 1 + 2 + 3 = 6; vehicle 1: 0.5 -> 6.5
    assert total_variation(x) == pytest.approx(6.5)


# ---------------------------------------------------------------------------
# pitch_sync_rms
# ---------------------------------------------------------------------------


def test_pitch_sync_rms_single_vehicle_is_zero():
    assert pitch_sync_rms(col(0.1, -0.3, 0.7)) == 0.0


def test_pitch_sync_rms_synchronised_fleet_is_zero():
    assert pitch_sync_rms(np.array([[0.2, 0.2], [0.3, 0.3]])) == pytest.approx(0.0, abs=1e-15)


def test_pitch_sync_rms_two_vehicles():
    theta = np.array([[0.1, -0.1], [0.2, 0.0]])
    # row means 0 and 0.1 -> every deviation is +-0.1 -> rms 0.1
    assert pitch_sync_rms(theta) == pytest.approx(0.1)


def test_pitch_sync_rms_three_vehicles():
    theta = np.array([[0.0, 0.0, 0.3], [0.0, 0.0, 0.3]])
    # mean 0.1, deviations -0.1, -0.1, 0.2 -> mean square (0.01+0.01+0.04)/3 = 0.02
    # sqrt(0.02) = 0.1414213562373095
    assert pitch_sync_rms(theta) == pytest.approx(0.1414213562373095)


# ---------------------------------------------------------------------------
# mean_ci
# ---------------------------------------------------------------------------

# t_{0.975, 2} in closed form (df = 2): (2p - 1) / sqrt(2 p (1 - p)), p = 0.975
#   = 0.95 / sqrt(0.04875) = 4.302652729749464
T975_DF2 = 4.302652729749464


def test_mean_ci_one_two_three():
    out = mean_ci([1, 2, 3])
    # mean 2, sample sd 1, half width t_{0.975,2} * 1 / sqrt(3)
    assert isinstance(out, Interval)
    assert out.mean == pytest.approx(2.0)
    assert out.half_width == pytest.approx(T975_DF2 * 0.5773502691896258, rel=1e-9)
    # the table value 4.302652729911275 agrees to ~4e-11 relative
    assert out.half_width == pytest.approx(4.302652729911275 * 0.5773502691896258, rel=1e-9)
    assert out.n == 3
    assert out.low == pytest.approx(2.0 - out.half_width)
    assert out.high == pytest.approx(2.0 + out.half_width)


def test_mean_ci_two_values():
    # [2, 4]: mean 3, sd sqrt(2), sem 1; t_{0.975,1} = cot(pi/40) = 12.706204736174698
    out = mean_ci(np.array([2.0, 4.0]))
    assert out == Interval(pytest.approx(3.0), pytest.approx(12.706204736174698), 2)


def test_mean_ci_other_confidence():
    # t_{0.95,2} = 0.9 / sqrt(2 * 0.95 * 0.05) = 0.9 / sqrt(0.095) = 2.919985580353725
    out = mean_ci([1.0, 2.0, 3.0], confidence=0.90)
    assert out.half_width == pytest.approx(2.919985580353725 * 0.5773502691896258, rel=1e-9)


def test_mean_ci_drops_none():
    out = mean_ci([None, 1.0, None, 2.0, 3.0])
    assert out.n == 3
    assert out.mean == pytest.approx(2.0)
    assert out.half_width == pytest.approx(T975_DF2 * 0.5773502691896258, rel=1e-9)


def test_mean_ci_single_value_has_nan_half_width():
    out = mean_ci([None, 5.0])
    assert out.mean == 5.0 and out.n == 1
    assert math.isnan(out.half_width)


def test_interval_is_frozen():
    out = mean_ci([1.0, 2.0])
    with pytest.raises(dataclasses.FrozenInstanceError):
        out.mean = 0.0  # type: ignore[misc]


@pytest.mark.parametrize(
    "values",
    [
        [1.0, float("nan")],
        [np.nan],
        [1.0, float("inf")],
        [],
        [None, None],
        ["a"],
        [[1.0, 2.0]],
        np.ones((2, 2)),
        3.0,
    ],
)
def test_mean_ci_rejects_bad_values(values):
    with pytest.raises(ValueError, match=r"^values"):
        mean_ci(values)


@pytest.mark.parametrize("confidence", [0.0, 1.0, 1.5, -0.1, float("nan")])
def test_mean_ci_rejects_bad_confidence(confidence):
    with pytest.raises(ValueError, match=r"^confidence"):
        mean_ci([1.0, 2.0], confidence=confidence)


# ---------------------------------------------------------------------------
# proportion_ci (Wilson score interval)
# ---------------------------------------------------------------------------

# standard normal quantiles (table values, not from scipy)
Z975 = 1.959963984540054  # 95 % two-sided
Z950 = 1.6448536269514722  # 90 % two-sided


def wilson(k, n, z=Z975):
    """The Wilson bounds in the closed form (2k + z^2 -+ z sqrt(z^2 + 4k(n-k)/n)) / (2(n + z^2)),
    algebraically equal to the centre / half-width form of the docstring."""
    root = z * math.sqrt(z * z + 4.0 * k * (n - k) / n)
    return ((2 * k + z * z - root) / (2 * (n + z * z)),
            (2 * k + z * z + root) / (2 * (n + z * z)))


def test_proportion_ci_ten_of_ten():
    out = proportion_ci([1] * 10)
    assert isinstance(out, ProportionInterval)
    assert (out.mean, out.n, out.k) == (1.0, 10, 10)
    # at k = n the lower bound is n / (n + z^2) = 10 / 13.841459 = 0.7224672
    assert out.low == pytest.approx(10 / (10 + Z975**2), rel=1e-12)
    assert out.low == pytest.approx(0.7224672, abs=1e-7)
    assert out.low == pytest.approx(wilson(10, 10)[0], rel=1e-12)
    assert out.high == 1.0  # exactly: not 1 - 1e-16
    # the Student-t interval of the same values has zero width
    assert mean_ci([1] * 10).half_width == 0.0


def test_proportion_ci_zero_of_ten_mirrors_ten_of_ten():
    out = proportion_ci([0] * 10)
    assert (out.mean, out.n, out.k) == (0.0, 10, 0)
    assert out.low == 0.0
    assert out.high == pytest.approx(Z975**2 / (10 + Z975**2), rel=1e-12)  # z^2 / (n + z^2)
    assert out.high == pytest.approx(0.2775328, abs=1e-7)
    assert out.high == pytest.approx(1.0 - proportion_ci([1] * 10).low, rel=1e-12)


def test_proportion_ci_five_of_ten_is_symmetric_about_one_half():
    out = proportion_ci([1, 0] * 5)
    assert out.mean == 0.5 and out.k == 5
    # centre 1/2; half-width z / (1 + z^2/10) * sqrt(1/40 + z^2/400) = 0.2634069
    assert out.low == pytest.approx(0.2365931, abs=1e-7)
    assert out.high == pytest.approx(0.7634069, abs=1e-7)
    assert out.low + out.high == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("k, n", [(1, 10), (3, 10), (9, 10), (1, 3), (2, 3), (7, 20), (1, 1)])
def test_proportion_ci_matches_the_closed_form(k, n):
    out = proportion_ci([1] * k + [0] * (n - k))
    low, high = wilson(k, n)
    assert out.mean == pytest.approx(k / n) and (out.n, out.k) == (n, k)
    assert out.low == pytest.approx(low, rel=1e-12)
    assert out.high == pytest.approx(high, rel=1e-12)


def test_proportion_ci_other_confidence():
    out = proportion_ci([1] * 10, confidence=0.90)
    assert out.low == pytest.approx(wilson(10, 10, Z950)[0], rel=1e-12)
    assert out.low > proportion_ci([1] * 10).low  # narrower at a lower confidence


def test_proportion_ci_bounds_inside_unit_interval_and_contain_the_rate():
    for n in range(1, 31):
        for k in range(n + 1):
            out = proportion_ci([1] * k + [0] * (n - k))
            assert 0.0 <= out.low <= out.mean <= out.high <= 1.0, (k, n)
            assert out.high - out.low > 0.0, (k, n)  # never claims certainty


def test_proportion_ci_accepts_bools_floats_numpy_and_drops_none():
    ref = proportion_ci([1, 0, 1])
    for values in ([True, False, True], [1.0, 0.0, 1.0], [None, 1, 0, None, 1],
                   np.array([1, 0, 1]), np.array([True, False, True]),
                   (np.int64(1), np.float64(0.0), np.bool_(True))):
        assert proportion_ci(values) == ref, values
    assert ref.n == 3 and ref.k == 2


def test_proportion_ci_is_frozen_and_json_serialisable():
    out = proportion_ci([1, 0])
    with pytest.raises(dataclasses.FrozenInstanceError):
        out.low = 0.0  # type: ignore[misc]
    json.dumps(dataclasses.asdict(out))
    assert "proportion_ci" in metrics.__all__ and "ProportionInterval" in metrics.__all__


@pytest.mark.parametrize(
    "values",
    [[0.5], [1, 2], [-1], [1, float("nan")], [float("inf")], ["1"], [[1, 0]],
     np.ones((2, 2)), [], [None, None], 3.0],
)
def test_proportion_ci_rejects_bad_values(values):
    with pytest.raises(ValueError, match=r"^values"):
        proportion_ci(values)


def test_proportion_ci_error_names_the_allowed_values():
    with pytest.raises(ValueError, match=r"values must contain only 0, 1 .*got 0\.5"):
        proportion_ci([1, 0.5])


@pytest.mark.parametrize("confidence", [0.0, 1.0, 1.5, -0.1, float("nan"), "high"])
def test_proportion_ci_rejects_bad_confidence(confidence):
    with pytest.raises(ValueError, match=r"^confidence"):
        proportion_ci([1, 0], confidence=confidence)


# ---------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("t", "pattern"),
    [
        ([0.0, 1.0, 1.0], r"^t must be strictly increasing"),
        ([0.0, 2.0, 1.0], r"^t must be strictly increasing"),
        ([0.0], r"^t must have at least 2 samples"),
        ([[0.0, 1.0], [2.0, 3.0]], r"^t must be 1-D"),
        ([0.0, float("nan")], r"^t must contain only finite"),
    ],
)
def test_bad_time_axis(t, pattern):
    with pytest.raises(ValueError, match=pattern):
        iae(t, np.zeros((len(t), 1)))


def test_err_length_must_match_t():
    with pytest.raises(ValueError, match=r"^err must have T = len\(t\) = 3"):
        settling_time([0.0, 1.0, 2.0], np.zeros((4, 2)), 0.1)
    with pytest.raises(ValueError, match=r"^x must have T = len\(t\)"):
        integral_square([0.0, 1.0, 2.0], np.zeros((2, 1)))


def test_signal_must_be_two_dimensional_and_finite():
    with pytest.raises(ValueError, match=r"^err must have shape \(T, N\)"):
        final_abs_max(np.zeros((3, 2, 1)))
    with pytest.raises(ValueError, match=r"^theta must contain only finite"):
        pitch_sync_rms(np.array([[0.0], [np.nan]]))
    with pytest.raises(ValueError, match=r"^x must have at least 2 samples"):
        total_variation(np.zeros((1, 3)))
    with pytest.raises(ValueError, match=r"^x must have at least 1 vehicle"):
        sign_changes(np.zeros((3, 0)))


@pytest.mark.parametrize("band", [0.0, -0.1, float("nan"), float("inf"), "wide"])
def test_band_must_be_positive(band):
    with pytest.raises(ValueError, match=r"^band must be a finite number"):
        settling_time([0.0, 1.0], col(0.0, 0.0), band)
    with pytest.raises(ValueError, match=r"^band must be a finite number"):
        surface_convergence_time([0.0, 1.0], col(0.0, 0.0), band)


def test_surface_error_names_s():
    with pytest.raises(ValueError, match=r"^s must have T = len\(t\)"):
        surface_convergence_time([0.0, 1.0, 2.0], col(0.0, 0.0), 0.1)


def test_deadband_must_be_non_negative():
    with pytest.raises(ValueError, match=r"^deadband must be a finite number >= 0"):
        sign_changes(col(1.0, -1.0), deadband=-0.1)


def test_reference_shape_must_match():
    with pytest.raises(ValueError, match=r"^z_d must be a scalar or have shape \(T,\) = \(3,\)"):
        depth_error(np.zeros((3, 2)), np.zeros(2))
    with pytest.raises(ValueError, match=r"^z_d must be a scalar or have shape"):
        overshoot(np.zeros((3, 2)), np.zeros((3, 2)))
    with pytest.raises(ValueError, match=r"^z_d must contain only finite"):
        depth_error(np.zeros((2, 1)), np.nan)


# ---------------------------------------------------------------------------
# rollout_metrics
# ---------------------------------------------------------------------------


def _rollout():
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    z = np.column_stack([[0.0, 5.0, 10.5, 10.1, 10.0], [20.0, 15.0, 10.0, 9.9, 10.0]])
    theta = np.radians([[0.0, 0.0], [10.0, 20.0], [5.0, -5.0], [2.0, 2.0], [1.0, -3.0]])
    delta = np.column_stack([[0.1, -0.1, 0.1, 0.0, 0.1], [0.0, 0.2, 0.2, -0.2, 0.0]])
    s = np.column_stack([[1.0, 0.5, 0.01, 0.03, 0.01], [1.0, 0.1, 0.0, 0.0, 0.0]])
    return t, z, 10.0, theta, delta, s


EXPECTED_KEYS = {
    "final_depth_error_m",
    "depth_settling_time_s",
    "surface_convergence_time_s",
    "final_pitch_deg",
    "max_abs_rudder_deg",
    "rudder_sign_changes",
    "rudder_total_variation_deg",
    "rudder_effort_rad2_s",
    "depth_iae_m_s",
    "overshoot_m",
    "pitch_sync_rms_deg",
}


def test_rollout_metrics_hand_computed():
    t, z, z_d, theta, delta, s = _rollout()
    m = rollout_metrics(t, z, z_d, theta, delta, s)
    assert set(m) == EXPECTED_KEYS
    # err v0 = [-10, -5, 0.5, 0.1, 0], v1 = [10, 5, 0, -0.1, 0]
    assert m["final_depth_error_m"] == pytest.approx(0.0, abs=1e-12)
    # band 0.2: row 2 has 0.5 outside, rows 3-4 inside -> 3 s
    assert m["depth_settling_time_s"] == 3.0
    # s band 0.02: row 3 has 0.03 -> 4 s
    assert m["surface_convergence_time_s"] == 4.0
    # |theta[-1]| = 1 deg, 3 deg
    assert m["final_pitch_deg"] == pytest.approx(3.0)
    # max |delta| = 0.2 rad = 11.459155902616466 deg
    assert m["max_abs_rudder_deg"] == pytest.approx(11.459155902616466)
    # v0: + - + (0 skipped) + -> 2 ; v1: (0) + + - (0) -> 1
    assert m["rudder_sign_changes"] == 3
    # TV v0 = .2+.2+.1+.1 = .6, v1 = .2+0+.4+.2 = .8 -> 1.4 rad = 80.21409131831525 deg
    assert m["rudder_total_variation_deg"] == pytest.approx(80.21409131831525)
    # squares v0 [.01,.01,.01,0,.01] -> .01+.01+.005+.005 = .03
    #         v1 [0,.04,.04,.04,0]   -> .02+.04+.04+.02 = .12   total .15
    assert m["rudder_effort_rad2_s"] == pytest.approx(0.15)
    # |err| v0: 7.5+2.75+0.3+0.05 = 10.6 ; v1: 7.5+2.5+0.05+0.05 = 10.1 -> 20.7
    assert m["depth_iae_m_s"] == pytest.approx(20.7)
    # v0 dives to 10.5 -> 0.5 ; v1 rises to 9.9 -> 0.1
    assert m["overshoot_m"] == pytest.approx(0.5)
    # deviations (deg): 0,0 | +-5 | +-5 | 0,0 | +-2 -> mean sq 108/10 = 10.8
    # sqrt(10.8) = 3.286335345030997
    assert m["pitch_sync_rms_deg"] == pytest.approx(3.286335345030997)


def test_rollout_metrics_is_json_serialisable_with_plain_types():
    t, z, z_d, theta, delta, s = _rollout()
    for m in (
        rollout_metrics(t, z, z_d, theta, delta, s),
        rollout_metrics(t, z, z_d, theta, delta),
    ):
        for key, value in m.items():
            assert type(value) in (float, int, type(None)), key
        assert type(m["rudder_sign_changes"]) is int
        back = json.loads(json.dumps(m, allow_nan=False))
        assert set(back) == EXPECTED_KEYS


def test_rollout_metrics_without_s_or_never_settling():
    t, z, z_d, theta, delta, s = _rollout()
    assert rollout_metrics(t, z, z_d, theta, delta)["surface_convergence_time_s"] is None
    m = rollout_metrics(t, z, z_d, theta, delta, s, settle_band=0.05, surface_band=0.001)
    # last |err| is 0 but row 3 has 0.1 > 0.05 -> settles at 4 s; s ends at 0.01 > 0.001
    assert m["depth_settling_time_s"] == 4.0
    assert m["surface_convergence_time_s"] is None
    z_far = z.copy()
    z_far[-1, 1] = 11.0
    m = rollout_metrics(t, z_far, z_d, theta, delta)
    assert m["depth_settling_time_s"] is None
    assert m["final_depth_error_m"] == pytest.approx(1.0)


def test_rollout_metrics_delta_max_sets_sign_change_deadband():
    t, z, z_d, theta, delta, _ = _rollout()
    delta = delta.copy()
    delta[3, 0] = -1e-4  # v0 now + - + - + (4 flips), v1 1 flip
    assert rollout_metrics(t, z, z_d, theta, delta)["rudder_sign_changes"] == 5
    # delta_max 0.4 rad -> deadband 4e-4 rad hides the -1e-4 sample -> 2 + 1
    m = rollout_metrics(t, z, z_d, theta, delta, delta_max=0.4)
    assert m["rudder_sign_changes"] == 3


def test_rollout_metrics_validation():
    t, z, z_d, theta, delta, s = _rollout()
    with pytest.raises(ValueError, match=r"^delta must have the same shape as z"):
        rollout_metrics(t, z, z_d, theta, delta[:, :1])
    with pytest.raises(ValueError, match=r"^theta must have T = len\(t\)"):
        rollout_metrics(t, z, z_d, theta[:-1], delta)
    with pytest.raises(ValueError, match=r"^s must have the same shape as z"):
        rollout_metrics(t, z, z_d, theta, delta, s[:, :1])
    with pytest.raises(ValueError, match=r"^settle_band must be a finite number > 0"):
        rollout_metrics(t, z, z_d, theta, delta, settle_band=0.0)
    with pytest.raises(ValueError, match=r"^surface_band must be a finite number > 0"):
        rollout_metrics(t, z, z_d, theta, delta, s, surface_band=-1.0)
    with pytest.raises(ValueError, match=r"^delta_max must be a finite number > 0"):
        rollout_metrics(t, z, z_d, theta, delta, delta_max=0.0)
    with pytest.raises(ValueError, match=r"^t must be strictly increasing"):
        rollout_metrics(t[::-1], z, z_d, theta, delta)
    with pytest.raises(ValueError, match=r"^z_d must be a scalar or have shape"):
        rollout_metrics(t, z, np.zeros(3), theta, delta)
