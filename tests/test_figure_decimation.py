"""Min-max decimation of the reproduction figures' dense lines (issue 15)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from auv_coord_env.experiments.reproduce import _decimate_lines, minmax_decimate


def _signal(kind: str, n: int, rng: np.random.Generator) -> np.ndarray:
    if kind == "random":
        return rng.normal(size=n)
    t = np.arange(n) * 0.05
    if kind == "chattering":  # a relay: the sign flips every sample or two, on a drift
        flips = np.sign(rng.normal(size=n) + 0.8 * np.cos(np.arange(n) * np.pi))
        return 0.26 * flips + 0.01 * t
    return np.where(rng.random(n) < 0.5, 1.0, -1.0)  # "relay": two values, many ties


@settings(max_examples=150, deadline=None)
@given(n=st.integers(2, 20_000), n_buckets=st.integers(1, 700),
       kind=st.sampled_from(["random", "chattering", "relay"]),
       uniform=st.booleans(), seed=st.integers(0, 2**32 - 1))
def test_keeps_each_buckets_min_max_and_endpoints_in_time_order(n, n_buckets, kind,
                                                                 uniform, seed):
    rng = np.random.default_rng(seed)
    x = (np.arange(n) * 0.05 if uniform
         else np.cumsum(rng.uniform(1e-3, 1.0, size=n)))  # strictly increasing
    y = _signal(kind, n, rng)
    xd, yd = minmax_decimate(x, y, n_buckets)
    if n <= 4 * n_buckets:
        assert xd is x and yd is y
        return
    idx = np.searchsorted(x, xd)  # x is strictly increasing: the kept samples' indices
    assert np.array_equal(x[idx], xd) and np.array_equal(y[idx], yd)  # original samples
    assert np.all(np.diff(idx) > 0)  # in time order, none twice
    assert idx[0] == 0 and idx[-1] == n - 1
    assert len(idx) <= 4 * n_buckets < n
    # the buckets of the docstring: n_buckets equal parts of [x[0], x[-1]]
    bucket = np.minimum(((x - x[0]) * (n_buckets / (x[-1] - x[0]))).astype(int),
                        n_buckets - 1)
    kept = np.zeros(n, bool)
    kept[idx] = True
    for b in np.unique(bucket):
        members = np.flatnonzero(bucket == b)
        inside = kept[members]
        assert inside[0] and inside[-1], b  # its first and last sample
        assert y[members][inside].min() == y[members].min(), b  # its exact min and max
        assert y[members][inside].max() == y[members].max(), b
        assert inside.sum() <= 4, b


def test_a_short_smooth_line_is_unchanged():
    t = np.linspace(0.0, 30.0, 601)
    y = np.sin(0.3 * t)
    xd, yd = minmax_decimate(t, y, 550)
    assert xd is t and yd is y


def test_non_finite_lines_are_unchanged_and_bad_arguments_refused():
    t = np.arange(6000) * 0.05
    y = np.sin(t)
    y[10] = np.nan
    xd, yd = minmax_decimate(t, y, 100)
    assert xd is t and yd is y
    assert len(minmax_decimate(t, np.sin(t), 100)[0]) <= 400  # the same line, finite
    with pytest.raises(ValueError, match="n_buckets"):
        minmax_decimate(t, np.sin(t), 0)
    with pytest.raises(ValueError, match="1-D"):
        minmax_decimate(t, np.sin(t)[:-1], 100)


def _column_extents(fig) -> np.ndarray:
    """Per pixel column of the rendered figure, the first and last row that the line
    darkens (-1 where none)."""
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(int)
    dark = img.min(axis=-1) < 128
    rows = np.arange(dark.shape[0])[:, None]
    top = np.where(dark.any(axis=0), np.where(dark, rows, 10**6).min(axis=0), -1)
    bottom = np.where(dark.any(axis=0), np.where(dark, rows, -1).max(axis=0), -1)
    return np.stack([top, bottom])


def test_the_decimated_chattering_line_draws_the_same_envelope():
    """Rendered at the figure's resolution, the decimated line of a chattering signal
    darkens the same pixel columns as every sample does, from at most a fifth of the
    samples; in each column it draws nothing outside the full line's rows (a pixel of
    antialiasing allowed), and the full line's rows lie within those it darkens in the
    column or a neighbour (the full line's strokes near a column's edge spill into the
    next by the line's half-width, which is where a steep envelope differs by 2-3 px)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(3)
    t = np.arange(6000) * 0.05
    y = _signal("chattering", 6000, rng) * np.exp(-t / 100.0) + 0.3 * np.sin(t / 20.0)
    extents, counts = [], []
    for decimate in (False, True):
        fig = plt.figure(figsize=(3.0, 2.0), dpi=100)
        ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
        ax.set_axis_off()
        ax.plot(t, y, color="k", lw=0.9)
        if decimate:
            _decimate_lines(fig, fig.dpi)
        counts.append(len(ax.get_lines()[0].get_xdata()))
        extents.append(_column_extents(fig))
        plt.close(fig)
    assert counts[0] == 6000 and counts[1] <= 4 * 300  # at most a fifth of them
    full, dec = extents
    assert np.array_equal(full >= 0, dec >= 0)  # the same columns
    on = full[0] >= 0
    assert np.all(dec[0][on] >= full[0][on] - 1) and np.all(dec[1][on] <= full[1][on] + 1)
    top = np.where(on, dec[0], 10**6)
    bottom = dec[1]
    near_top = np.minimum(np.minimum(top, np.roll(top, 1)), np.roll(top, -1))
    near_bottom = np.maximum(np.maximum(bottom, np.roll(bottom, 1)), np.roll(bottom, -1))
    assert np.all(full[0][on] >= near_top[on] - 1)
    assert np.all(full[1][on] <= near_bottom[on] + 1)
    assert np.abs(full - dec)[:, on].mean() < 1.0  # and mostly the same rows
