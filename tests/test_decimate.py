"""outputs/decimate.py: min/max decimation keeps every extreme, in time order, block by block as at once."""
from __future__ import annotations

import numpy as np
import pytest

from gcs_estimator.outputs.decimate import MAX_POINTS, Envelope, rows_per_bucket


def spiky(n: int, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """A slow sine with isolated one-sample spikes (what striding would step over) and a NaN gap."""
    rng = np.random.default_rng(seed)
    t = 0.004 * np.arange(n)
    y = np.sin(t / 7.0) + 0.01 * rng.standard_normal(n)
    spikes = rng.choice(n, size=40, replace=False)
    y[spikes] += rng.choice([-5.0, 5.0], size=40) * rng.uniform(0.5, 1.0, size=40)
    y[n // 3: n // 3 + 777] = np.nan
    return t, y


@pytest.mark.parametrize("n", [9_999, 123_457])
def test_every_bucket_keeps_its_min_and_max_at_their_times(n):
    # GIVEN a long spiky series
    t, y = spiky(n)
    # WHEN decimated
    env = Envelope.of_arrays(t, {"y": y})
    td, yd = env.series("y")
    k = env.k
    # THEN at most MAX_POINTS points, and per bucket of k rows exactly its finite min and max, each at its
    # own time, the earlier first
    assert k == rows_per_bucket(n) > 1 and len(td) <= MAX_POINTS
    for b in range(0, n, k):
        seg_t, seg_y = t[b:b + k], y[b:b + k]
        got_t, got_y = td[2 * (b // k): 2 * (b // k) + 2], yd[2 * (b // k): 2 * (b // k) + 2]
        if not np.isfinite(seg_y).any():
            assert np.isnan(got_y).all()
            continue
        i_lo, i_hi = np.nanargmin(seg_y), np.nanargmax(seg_y)
        assert sorted(got_y) == sorted([seg_y[i_lo], seg_y[i_hi]])
        assert list(got_t) == sorted([seg_t[i_lo], seg_t[i_hi]])
    # and the global extremes (the spikes) are all there
    assert np.nanmax(yd) == np.nanmax(y) and np.nanmin(yd) == np.nanmin(y)
    spikes = np.flatnonzero(np.abs(y) > 2.0)
    assert set(t[spikes]) <= set(td)


def test_blocks_of_any_size_give_the_same_envelope_as_one_pass():
    t, y = spiky(50_001)
    one = Envelope.of_arrays(t, {"y": y, "z": -y}, block_rows=1 << 20)
    for block in (1, 17, 4096):
        env = Envelope.of_arrays(t, {"y": y, "z": -y}, block_rows=block)
        for name in ("y", "z"):
            for a, b in zip(env.series(name), one.series(name)):
                np.testing.assert_array_equal(a, b)


def test_a_short_series_is_kept_row_for_row():
    t, y = spiky(MAX_POINTS)
    env = Envelope.of_arrays(t, {"y": y, "lo": y - 1.0, "hi": y + 1.0})
    assert env.k == 1
    td, yd = env.series("y")
    np.testing.assert_array_equal(td, t)
    np.testing.assert_array_equal(yd, y)
    tb, lo, hi = env.band("lo", "hi")
    np.testing.assert_array_equal(tb, t)
    np.testing.assert_array_equal(lo, y - 1.0)
    np.testing.assert_array_equal(hi, y + 1.0)


def test_a_band_covers_every_row_of_its_bucket():
    t, y = spiky(200_000)
    s = 0.1 + 0.05 * np.abs(np.sin(t))
    env = Envelope.of_arrays(t, {"lo": y - 2 * s, "hi": y + 2 * s})
    tb, lo, hi = env.band("lo", "hi")
    k = env.k
    for j, b in enumerate(range(0, len(t), k)):
        seg = slice(b, b + k)
        if np.isfinite(y[seg]).any():
            assert lo[2 * j] == np.nanmin((y - 2 * s)[seg]) and hi[2 * j] == np.nanmax((y + 2 * s)[seg])
            assert tb[2 * j] == t[seg][0] and tb[2 * j + 1] == t[seg][-1]


def test_presence_and_time_range():
    t = np.arange(10_000.0)
    env = Envelope.of_arrays(t, {"a": np.full(10_000, np.nan), "b": np.where(t > 9000, 1.0, np.nan)})
    assert not env.has("a") and env.has("b") and env.has("a", "b") and not env.has("unknown")
    assert (env.t_min, env.t_max, env.n_rows) == (0.0, 9999.0, 10_000)
