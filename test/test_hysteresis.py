"""The Preisach phase operator: major loop, return-point memory, wipe-out, bounded memory."""

import numpy as np
import pytest

from sma_laguerre_control.plant.hysteresis import CosinePreisach


def operator(**kwargs):
    return CosinePreisach(65.0, 93.0, 34.0, 60.0, **kwargs)


def test_major_loop_is_the_cosine_branches():
    op = operator()
    for t in np.linspace(20.0, 110.0, 91):
        assert op.apply(t) == pytest.approx(op.up_cdf(t), abs=1e-12)
    assert op.value == 1.0
    for t in np.linspace(110.0, 20.0, 91):
        assert op.apply(t) == pytest.approx(op.down_cdf(t), abs=1e-12)
    assert op.value == 0.0
    assert op.up_cdf(79.0) == pytest.approx(0.5) and op.down_cdf(47.0) == pytest.approx(0.5)


def test_return_point_memory_and_wipe_out_are_exact():
    op = operator()
    first = op.apply(85.0)
    low = op.apply(50.0)
    op.apply(75.0)  # an inner loop
    op.apply(55.0)
    assert op.apply(50.0) == pytest.approx(low, abs=1e-12)  # back to the remembered minimum
    assert op.apply(85.0) == pytest.approx(first, abs=1e-12)  # and to the maximum
    assert op.depth == 0  # closing the loop wiped it
    assert op.apply(90.0) == pytest.approx(op.up_cdf(90.0), abs=1e-12)  # on the major branch


def test_inner_loops_lie_inside_the_major_loop():
    op = operator()
    rng = np.random.default_rng(0)
    t = 30.0
    for _ in range(5000):
        t = float(np.clip(t + rng.normal(0, 2.0), 20.0, 110.0))
        xi = op.apply(t)
        assert op.up_cdf(t) - 1e-12 <= xi <= op.down_cdf(t) + 1e-12
    assert op.depth <= 256


def test_small_reversals_are_a_play_not_a_memory():
    op = operator(reversal_threshold=1e-3)
    op.apply(80.0)
    held = op.value
    assert op.apply(80.0 - 5e-4) == held  # inside the play
    assert op.depth == 0
    assert op.apply(79.0) == pytest.approx(held, abs=1e-12)  # a real reversal; above Ms xi stays


def test_slope_matches_finite_differences():
    op = operator()
    op.apply(78.0)
    slope = op.slope(heating=True)
    probe = operator()
    probe.apply(78.0)
    assert (probe.apply(78.01) - op.value) / 0.01 == pytest.approx(slope, rel=1e-3)


def test_inconsistent_temperatures_are_refused():
    with pytest.raises(ValueError, match='Mf < Ms <= As < Af'):
        CosinePreisach(65.0, 93.0, 61.0, 60.0)
