"""Performance metrics on sampled fleet trajectories.

All functions are pure: they take numpy arrays (or array-likes) and return plain
Python numbers, so their results can go straight into ``json.dumps``.

Conventions
-----------
``t``
    Sample times, shape ``(T,)``, seconds, finite and strictly increasing, ``T >= 2``.
Per-vehicle signals (``z``, ``err``, ``theta``, ``delta``, ``s``, ``x``)
    Shape ``(T, N)``: ``T`` samples of ``N >= 1`` vehicles. A 1-D array of shape
    ``(T,)`` is accepted and treated as a single vehicle, shape ``(T, 1)``.
    Values must be finite.
``z_d``
    Desired depth in metres (NED, positive down): a scalar, or shape ``(T,)`` for a
    time-varying reference, broadcast against ``(T, N)``.

Invalid inputs raise :class:`ValueError` whose message starts with the name of the
offending parameter and says what is allowed.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Interval",
    "ProportionInterval",
    "depth_error",
    "final_abs_max",
    "iae",
    "integral_square",
    "mean_ci",
    "overshoot",
    "pitch_sync_rms",
    "proportion_ci",
    "rollout_metrics",
    "settling_time",
    "sign_changes",
    "surface_convergence_time",
    "total_variation",
]


# ---------------------------------------------------------------------------
# validation helpers
# ---------------------------------------------------------------------------


def _as_time(t, name: str = "t") -> np.ndarray:
    try:
        arr = np.asarray(t, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a 1-D array of numbers (seconds)") from exc
    if arr.ndim != 1:
        raise ValueError(f"{name} must be 1-D with shape (T,), got shape {arr.shape}")
    if arr.shape[0] < 2:
        raise ValueError(f"{name} must have at least 2 samples, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must contain only finite values")
    if not np.all(np.diff(arr) > 0):
        raise ValueError(f"{name} must be strictly increasing")
    return arr


def _as_signal(x, name: str, n_samples: int | None = None) -> np.ndarray:
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be an array of numbers with shape (T, N)") from exc
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise ValueError(
            f"{name} must have shape (T, N) (or (T,) for one vehicle), got shape {arr.shape}"
        )
    if arr.shape[0] < 2:
        raise ValueError(f"{name} must have at least 2 samples (T >= 2), got T = {arr.shape[0]}")
    if arr.shape[1] < 1:
        raise ValueError(f"{name} must have at least 1 vehicle (N >= 1), got N = 0")
    if n_samples is not None and arr.shape[0] != n_samples:
        raise ValueError(f"{name} must have T = len(t) = {n_samples} rows, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must contain only finite values")
    return arr


def _as_reference(z_d, n_samples: int, name: str = "z_d") -> np.ndarray:
    """Return z_d as a (T, 1) column (scalar or (T,) accepted)."""
    try:
        arr = np.asarray(z_d, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a scalar or a 1-D array of shape (T,)") from exc
    if arr.ndim == 0:
        arr = np.full(n_samples, float(arr))
    elif arr.ndim != 1 or arr.shape[0] != n_samples:
        raise ValueError(
            f"{name} must be a scalar or have shape (T,) = ({n_samples},), got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must contain only finite values")
    return arr[:, None]


def _same_shape(ref: np.ndarray, arr: np.ndarray, ref_name: str, name: str) -> None:
    if arr.shape != ref.shape:
        raise ValueError(
            f"{name} must have the same shape as {ref_name} {ref.shape}, got {arr.shape}"
        )


def _positive(value, name: str, *, allow_zero: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a finite number, got {value!r}") from exc
    ok = math.isfinite(v) and (v >= 0.0 if allow_zero else v > 0.0)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be a finite number {bound}, got {value!r}")
    return v


def _trapezoid_sum(t: np.ndarray, y: np.ndarray) -> float:
    """Trapezoidal integral of each column of y over t, summed over columns."""
    dt = np.diff(t)[:, None]
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * dt))


def _settle(t, x, band, name: str) -> float | None:
    t = _as_time(t)
    x = _as_signal(x, name, t.shape[0])
    band = _positive(band, "band")
    inside = np.all(np.abs(x) <= band, axis=1)  # (T,)
    if not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    k = 0 if outside.size == 0 else int(outside[-1]) + 1
    return float(t[k])


# ---------------------------------------------------------------------------
# metrics
# ---------------------------------------------------------------------------


def depth_error(z, z_d) -> np.ndarray:
    """Depth tracking error ``z - z_d``.

    Parameters
    ----------
    z : array_like, shape (T, N)
        Vehicle depths, m (NED, positive down).
    z_d : float or array_like, shape (T,)
        Desired depth, m.

    Returns
    -------
    numpy.ndarray, shape (T, N)
        ``z - z_d`` in metres (positive: vehicle deeper than desired).
    """
    z = _as_signal(z, "z")
    return z - _as_reference(z_d, z.shape[0])


def settling_time(t, err, band) -> float | None:
    """First time after which every vehicle stays inside ``|err| <= band``.

    Parameters
    ----------
    t : array_like, shape (T,)
        Sample times, s, strictly increasing.
    err : array_like, shape (T, N)
        Error signal (e.g. depth error, m).
    band : float
        Half-width of the tolerance band, same unit as ``err``; must be > 0.

    Returns
    -------
    float or None
        The earliest sample time ``t[k]`` such that ``|err[j, i]| <= band`` for all
        ``j >= k`` and all vehicles ``i`` (``t[0]`` if the signal is always inside),
        in seconds; ``None`` if the last sample is outside the band.
    """
    return _settle(t, err, band, "err")


def surface_convergence_time(t, s, band) -> float | None:
    """Time at which all sliding surfaces enter and stay in ``|s| <= band``.

    Same definition as :func:`settling_time`, applied to the sliding variables.

    Parameters
    ----------
    t : array_like, shape (T,)
        Sample times, s, strictly increasing.
    s : array_like, shape (T, N)
        Sliding-surface values (unit of the surface definition).
    band : float
        Tolerance band, same unit as ``s``; must be > 0.

    Returns
    -------
    float or None
        Convergence time in seconds, or ``None`` if the last sample is outside the band.
    """
    return _settle(t, s, band, "s")


def iae(t, err) -> float:
    """Integral of absolute error, summed over vehicles.

    ``sum_i  ∫ |err_i(t)| dt`` computed with the trapezoidal rule on the samples.

    Parameters
    ----------
    t : array_like, shape (T,)
        Sample times, s, strictly increasing.
    err : array_like, shape (T, N)
        Error signal (e.g. depth error, m).

    Returns
    -------
    float
        IAE in (unit of ``err``) * s, e.g. m s.
    """
    t = _as_time(t)
    err = _as_signal(err, "err", t.shape[0])
    return _trapezoid_sum(t, np.abs(err))


def integral_square(t, x) -> float:
    """Integral of the squared signal, summed over vehicles.

    ``sum_i  ∫ x_i(t)^2 dt`` with the trapezoidal rule; for the rudder this is the
    control effort ``∫ delta^2 dt``.

    Parameters
    ----------
    t : array_like, shape (T,)
        Sample times, s, strictly increasing.
    x : array_like, shape (T, N)
        Signal (e.g. rudder angle, rad).

    Returns
    -------
    float
        Integral in (unit of ``x``)^2 * s, e.g. rad^2 s.
    """
    t = _as_time(t)
    x = _as_signal(x, "x", t.shape[0])
    return _trapezoid_sum(t, x * x)


def final_abs_max(err) -> float:
    """Largest absolute value over vehicles at the last sample.

    Parameters
    ----------
    err : array_like, shape (T, N)
        Error signal.

    Returns
    -------
    float
        ``max_i |err[-1, i]|``, same unit as ``err``.
    """
    err = _as_signal(err, "err")
    return float(np.max(np.abs(err[-1])))


def overshoot(z, z_d) -> float:
    """Worst overshoot of the desired depth over the fleet.

    For each vehicle the travel direction is the initial sign of ``z_d - z``:

    * if ``z[0] < z_d[0]`` (starting shallower, diving): overshoot is
      ``max(0, max_k (z[k] - z_d[k]))``, how far it went below the desired depth;
    * otherwise (starting deeper, or exactly on target): overshoot is
      ``max(0, max_k (z_d[k] - z[k]))``, how far it went above the desired depth.

    With a constant ``z_d`` this is ``max(0, max(z) - z_d)`` resp.
    ``max(0, z_d - min(z))``; with a time-varying ``z_d`` the difference is taken
    sample by sample.

    Parameters
    ----------
    z : array_like, shape (T, N)
        Vehicle depths, m (NED, positive down).
    z_d : float or array_like, shape (T,)
        Desired depth, m.

    Returns
    -------
    float
        Maximum overshoot over vehicles, m (>= 0).
    """
    z = _as_signal(z, "z")
    gap = _as_reference(z_d, z.shape[0]) - z  # (T, N): z_d - z
    direction = np.where(gap[0] > 0.0, 1.0, -1.0)  # +1: diving towards z_d
    past = -direction * gap  # distance beyond z_d in the travel direction
    return float(max(0.0, float(np.max(past))))


def sign_changes(x, deadband: float = 0.0) -> int:
    """Number of sign flips over time, summed over vehicles.

    Samples with ``|x| <= deadband`` are skipped: they neither count as a change nor
    break a run, so only flips between consecutive non-negligible samples count
    (e.g. ``+, 0, -`` is one change; ``+, 0, +`` is none). With ``deadband = 0``
    exact zeros are skipped.

    Parameters
    ----------
    x : array_like, shape (T, N)
        Signal (e.g. rudder angle, rad).
    deadband : float, optional
        Magnitude at or below which a sample is ignored, same unit as ``x``; >= 0.

    Returns
    -------
    int
        Total number of sign changes.
    """
    x = _as_signal(x, "x")
    deadband = _positive(deadband, "deadband", allow_zero=True)
    total = 0
    for col in x.T:
        signs = np.sign(col[np.abs(col) > deadband])
        total += int(np.count_nonzero(signs[1:] != signs[:-1]))
    return total


def total_variation(x) -> float:
    """Total variation ``sum_i sum_k |x[k+1, i] - x[k, i]|``.

    Parameters
    ----------
    x : array_like, shape (T, N)
        Signal (e.g. rudder angle, rad).

    Returns
    -------
    float
        Total variation, same unit as ``x``.
    """
    x = _as_signal(x, "x")
    return float(np.sum(np.abs(np.diff(x, axis=0))))


def pitch_sync_rms(theta) -> float:
    """RMS spread of the pitch angles about the fleet mean.

    ``sqrt( mean_{k,i} (theta[k, i] - mean_j theta[k, j])^2 )``; 0 for a single
    vehicle and for a perfectly synchronised fleet.

    Parameters
    ----------
    theta : array_like, shape (T, N)
        Pitch angles, rad.

    Returns
    -------
    float
        RMS pitch disagreement, rad.
    """
    theta = _as_signal(theta, "theta")
    dev = theta - theta.mean(axis=1, keepdims=True)
    return float(np.sqrt(np.mean(dev * dev)))


@dataclass(frozen=True)
class Interval:
    """Sample mean with a Student-t confidence half-width.

    Attributes
    ----------
    mean : float
        Sample mean.
    half_width : float
        Half-width of the confidence interval (``nan`` when ``n == 1``).
    n : int
        Number of values used (``None`` entries excluded).
    """

    mean: float
    half_width: float
    n: int

    @property
    def low(self) -> float:
        """Lower end ``mean - half_width``."""
        return self.mean - self.half_width

    @property
    def high(self) -> float:
        """Upper end ``mean + half_width``."""
        return self.mean + self.half_width


def _confidence(confidence) -> float:
    try:
        c = float(confidence)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"confidence must be a number in (0, 1), got {confidence!r}") from exc
    if not (0.0 < c < 1.0):
        raise ValueError(f"confidence must be a number in (0, 1), got {confidence!r}")
    return c


def _present(values, allowed: str = "numbers") -> list:
    """The non-None scalar entries of a 1-D iterable; ``allowed`` words the errors."""
    if isinstance(values, np.ndarray) and values.ndim != 1:
        raise ValueError(f"values must be 1-D, got an array of shape {values.shape}")
    try:
        items = list(values)
    except TypeError as exc:
        raise ValueError(f"values must be a 1-D sequence of {allowed} (None = missing)"
                         ) from exc
    kept = []
    for v in items:
        if v is None:
            continue
        if isinstance(v, (str, bytes)) or np.ndim(v) != 0:
            raise ValueError(f"values must contain only {allowed} or None, got {v!r}")
        kept.append(v)
    return kept


def mean_ci(values: Iterable, confidence: float = 0.95) -> Interval:
    """Mean and Student-t confidence half-width of a sample.

    ``half_width = t_{(1 + confidence)/2, n-1} * s / sqrt(n)`` with ``s`` the sample
    standard deviation (``ddof=1``).  For 0/1 outcomes (success rates) use
    :func:`proportion_ci`: this interval has zero width when all values agree and
    can leave [0, 1].

    Parameters
    ----------
    values : iterable of float or None, length n
        Sample values. ``None`` entries are treated as missing and dropped (e.g.
        settling times of runs that never settled). NaN or infinite values are
        rejected.
    confidence : float, optional
        Confidence level, strictly between 0 and 1.

    Returns
    -------
    Interval
        ``Interval(mean, half_width, n)``; for ``n == 1`` the half-width is ``nan``.

    Raises
    ------
    ValueError
        If ``values`` is not a 1-D sequence of numbers/None, contains NaN/inf, or has
        no non-None entry; or if ``confidence`` is not in (0, 1).
    """
    c = _confidence(confidence)
    kept: list[float] = []
    for v in _present(values):
        try:
            f = float(v)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"values must contain only numbers or None, got {v!r}") from exc
        if not math.isfinite(f):
            raise ValueError(f"values must not contain NaN or inf, got {v!r}")
        kept.append(f)
    n = len(kept)
    if n == 0:
        raise ValueError("values must contain at least one non-None number")
    arr = np.asarray(kept)
    mean = float(np.mean(arr))
    if n == 1:
        return Interval(mean, float("nan"), 1)
    sem = float(np.std(arr, ddof=1)) / math.sqrt(n)
    from scipy import stats  # here, not at import: scipy.stats loads in ~1 s

    q = float(stats.t.ppf(0.5 * (1.0 + c), n - 1))
    return Interval(mean, q * sem, n)


@dataclass(frozen=True)
class ProportionInterval:
    """Sample proportion ``k / n`` with a (generally asymmetric) confidence interval.

    Attributes
    ----------
    mean : float
        The proportion ``k / n`` (named like :attr:`Interval.mean`: the mean of the
        0/1 values).
    low, high : float
        Lower and upper confidence bounds, ``0 <= low <= mean <= high <= 1``.
    n : int
        Number of values used (``None`` entries excluded).
    k : int
        Number of values equal to 1 (``True``).
    """

    mean: float
    low: float
    high: float
    n: int
    k: int


def proportion_ci(values: Iterable, confidence: float = 0.95) -> ProportionInterval:
    """Proportion of ones and its Wilson score confidence interval.

    With ``k`` ones among ``n`` values, ``p = k / n`` and
    ``z = Phi^{-1}((1 + confidence) / 2)`` (standard normal quantile), the Wilson
    score interval without continuity correction (Wilson 1927) is::

        centre     = (p + z^2 / (2 n)) / (1 + z^2 / n)
        half_width = z / (1 + z^2 / n) * sqrt(p (1 - p) / n + z^2 / (4 n^2))
        [low, high] = [centre - half_width, centre + half_width]

    It stays inside [0, 1] and has non-zero width when all outcomes agree
    (10 of 10 at 95 %: [0.7225, 1]), unlike the Student-t interval of
    :func:`mean_ci`, which gives zero width there; it keeps close to nominal
    coverage for the small n of the benchmark (Brown, Cai & DasGupta 2001).
    The bound at ``k = 0`` (``k = n``) is exactly 0 (1).  Computed by
    ``scipy.stats.binomtest(k, n).proportion_ci(method="wilson")``.

    Parameters
    ----------
    values : iterable of {0, 1, bool, None}, length n
        Outcomes (e.g. the ``success`` column). ``None`` entries are treated as
        missing and dropped, as in :func:`mean_ci`; ``0.0`` / ``1.0`` are accepted.
    confidence : float, optional
        Confidence level, strictly between 0 and 1.

    Returns
    -------
    ProportionInterval
        ``ProportionInterval(mean=k/n, low, high, n, k)``.

    Raises
    ------
    ValueError
        If ``values`` is not a 1-D sequence, contains an entry other than 0, 1,
        ``True``, ``False`` or None, or has no non-None entry; or if ``confidence``
        is not in (0, 1).
    """
    c = _confidence(confidence)
    allowed = "0, 1 (or False, True)"
    ones = 0
    n = 0
    for v in _present(values, allowed):
        try:
            f = float(v)
        except (TypeError, ValueError):
            f = math.nan
        if f not in (0.0, 1.0):  # NaN is neither
            raise ValueError(f"values must contain only {allowed} or None, got {v!r}")
        ones += int(f)
        n += 1
    if n == 0:
        raise ValueError("values must contain at least one non-None 0/1 value")
    # scipy's Wilson score interval (no continuity correction): the formula above
    from scipy import stats

    ci = stats.binomtest(ones, n).proportion_ci(confidence_level=c, method="wilson")
    # the exact bounds at k = 0 and k = n are 0 and 1; round-off would give 1 - 1e-16
    low = 0.0 if ones == 0 else max(0.0, float(ci.low))
    high = 1.0 if ones == n else min(1.0, float(ci.high))
    return ProportionInterval(ones / n, low, high, n, ones)


def rollout_metrics(
    t,
    z,
    z_d,
    theta,
    delta,
    s=None,
    *,
    settle_band: float = 0.2,
    surface_band: float = 0.02,
    delta_max: float | None = None,
) -> dict:
    """Summary metrics of one fleet rollout, as JSON-serialisable plain Python values.

    Parameters
    ----------
    t : array_like, shape (T,)
        Sample times, s, strictly increasing.
    z : array_like, shape (T, N)
        Depths, m (NED, positive down).
    z_d : float or array_like, shape (T,)
        Desired depth, m.
    theta : array_like, shape (T, N)
        Pitch angles, rad.
    delta : array_like, shape (T, N)
        Rudder (stern-plane) angles, rad.
    s : array_like, shape (T, N), optional
        Sliding-surface values; if omitted, ``surface_convergence_time_s`` is None.
    settle_band : float, optional
        Depth settling band, m (> 0).
    surface_band : float, optional
        Sliding-surface convergence band (> 0).
    delta_max : float, optional
        Rudder saturation limit, rad (> 0). When given, rudder samples with
        ``|delta| <= 1e-3 * delta_max`` are treated as zero when counting sign
        changes (so round-off around zero is not counted as chattering); when
        omitted the deadband is 0 (exact zeros only).

    Returns
    -------
    dict
        Keys (all values ``float``, ``int`` or ``None``):

        ``final_depth_error_m``
            max over vehicles of ``|z - z_d|`` at the last sample, m.
        ``depth_settling_time_s``
            :func:`settling_time` of the depth error with ``settle_band``, s, or None.
        ``surface_convergence_time_s``
            :func:`surface_convergence_time` of ``s`` with ``surface_band``, s, or None
            (also None when ``s`` is not given).
        ``final_pitch_deg``
            max over vehicles of ``|theta|`` at the last sample, deg.
        ``max_abs_rudder_deg``
            max over time and vehicles of ``|delta|``, deg.
        ``rudder_sign_changes``
            :func:`sign_changes` of ``delta`` (int).
        ``rudder_total_variation_deg``
            :func:`total_variation` of ``delta``, deg.
        ``rudder_effort_rad2_s``
            :func:`integral_square` of ``delta``, rad^2 s.
        ``depth_iae_m_s``
            :func:`iae` of the depth error, m s.
        ``overshoot_m``
            :func:`overshoot`, m.
        ``pitch_sync_rms_deg``
            :func:`pitch_sync_rms` of ``theta``, deg.
    """
    t = _as_time(t)
    n_samples = t.shape[0]
    z = _as_signal(z, "z", n_samples)
    theta = _as_signal(theta, "theta", n_samples)
    delta = _as_signal(delta, "delta", n_samples)
    _same_shape(z, theta, "z", "theta")
    _same_shape(z, delta, "z", "delta")
    settle_band = _positive(settle_band, "settle_band")
    surface_band = _positive(surface_band, "surface_band")
    if delta_max is None:
        deadband = 0.0
    else:
        deadband = 1e-3 * _positive(delta_max, "delta_max")

    err = depth_error(z, z_d)
    if s is None:
        surface_time = None
    else:
        s_arr = _as_signal(s, "s", n_samples)
        _same_shape(z, s_arr, "z", "s")
        surface_time = _settle(t, s_arr, surface_band, "s")

    return {
        "final_depth_error_m": final_abs_max(err),
        "depth_settling_time_s": _settle(t, err, settle_band, "err"),
        "surface_convergence_time_s": surface_time,
        "final_pitch_deg": math.degrees(float(np.max(np.abs(theta[-1])))),
        "max_abs_rudder_deg": math.degrees(float(np.max(np.abs(delta)))),
        "rudder_sign_changes": int(sign_changes(delta, deadband)),
        "rudder_total_variation_deg": math.degrees(total_variation(delta)),
        "rudder_effort_rad2_s": integral_square(t, delta),
        "depth_iae_m_s": iae(t, err),
        "overshoot_m": overshoot(z, z_d),
        "pitch_sync_rms_deg": math.degrees(pitch_sync_rms(theta)),
    }


def episode_metrics(
    t,
    z,
    z_d,
    theta,
    delta,
    s=None,
    *,
    terminated: bool,
    steps: int,
    settle_band: float = 0.2,
    surface_band: float = 0.02,
    delta_max: float | None = None,
) -> dict:
    """The metrics of one flown episode: :func:`rollout_metrics` plus its outcome.

    The one aggregator of every experiment (benchmark, robustness, reproduction, RL
    evaluation, PID tuning).  ``terminated``: the episode ended early (a safety limit);
    it is then measured over its flown part and is never settled nor a success;
    ``steps``: control steps flown.  Added keys: ``terminated``, ``settled`` and
    ``success`` (0/1: not terminated and the final worst depth error within
    ``settle_band``), ``steps``, ``duration_s``.  With fewer than two finite samples
    (diverged at once) every :func:`rollout_metrics` key is None.
    """
    t = np.asarray(t, dtype=float)
    if t.shape[0] < 2:
        keys = ("final_depth_error_m", "depth_settling_time_s", "surface_convergence_time_s",
                "final_pitch_deg", "max_abs_rudder_deg", "rudder_sign_changes",
                "rudder_total_variation_deg", "rudder_effort_rad2_s", "depth_iae_m_s",
                "overshoot_m", "pitch_sync_rms_deg")
        m: dict = dict.fromkeys(keys)
    else:
        m = rollout_metrics(t, z, z_d, theta, delta, s, settle_band=settle_band,
                            surface_band=surface_band, delta_max=delta_max)
    if terminated:
        m["depth_settling_time_s"] = None
    final = m["final_depth_error_m"]
    m["terminated"] = int(bool(terminated))
    m["settled"] = int(m["depth_settling_time_s"] is not None)
    m["success"] = int(not terminated and final is not None and final <= settle_band)
    m["steps"] = int(steps)
    m["duration_s"] = float(steps) * float(t[1] - t[0]) if t.shape[0] > 1 else 0.0
    return m
