"""The model period: which samples are model ticks, and what drives the filter between them."""

import numpy as np
import pytest

from sma_laguerre_control.core.laguerre import LaguerreFilter
from sma_laguerre_control.core.model_rate import ModelState, samples_per_tick

MS = 1_000_000  # ns


def test_a_period_of_one_sample_is_the_papers_filter_to_the_bit():
    rng = np.random.default_rng(3)
    inputs = rng.uniform(0.0, 3.0, 500)
    for mode in ('voltage', 'squared'):
        state = ModelState(LaguerreFilter(0.9, 5), mode, 1e-3)
        paper = LaguerreFilter(0.9, 5)
        for k, u in enumerate(inputs):
            assert state.observe(k * MS, float(u), 0.0)  # every sample is a tick
            paper.advance(u * u if mode == 'squared' else float(u))
            np.testing.assert_array_equal(state.state, paper.state)


def test_ticks_fall_every_model_period_and_the_filter_takes_the_mean_input():
    state = ModelState(LaguerreFilter(0.99, 3), 'voltage', 1e-3, 0.01)
    manual = LaguerreFilter(0.99, 3)
    inputs = np.arange(35, dtype=float)
    ticks = []
    for k, u in enumerate(inputs):
        if state.observe(k * MS, u, 2.0 * u):
            ticks.append(k)
    assert ticks == [0, 10, 20, 30]
    # period ending at 10 holds the inputs of samples 1..10, and so on
    for period in ([0.0], inputs[1:11], inputs[11:21], inputs[21:31]):
        manual.advance(float(np.mean(period)))
    np.testing.assert_allclose(state.state, manual.state, rtol=1e-15)
    assert state.mean == pytest.approx(np.mean(inputs[21:31]))
    assert state.output == 60.0  # the measurement at the tick (average_output off)
    assert state.period == pytest.approx(0.01)


def test_average_output_is_the_mean_measurement_of_the_period():
    state = ModelState(LaguerreFilter(0.99, 2), 'voltage', 1e-3, 0.005, average_output=True)
    for k in range(11):
        state.observe(k * MS, 1.0, float(k))
    assert state.output == pytest.approx(np.mean(np.arange(6, 11)))


def test_a_missed_sample_does_not_shift_the_ticks_of_the_others():
    """Two nodes that see the same stamps tick on the same samples, even if one missed one."""
    full = ModelState(LaguerreFilter(0.99, 2), 'voltage', 1e-3, 0.01)
    gappy = ModelState(LaguerreFilter(0.99, 2), 'voltage', 1e-3, 0.01)
    ticks_full, ticks_gappy = [], []
    for k in range(45):
        if full.observe(k * MS, 1.0):
            ticks_full.append(k)
        if k not in (10, 27) and gappy.observe(k * MS, 1.0):
            ticks_gappy.append(k)
    assert ticks_full == [0, 10, 20, 30, 40]
    assert ticks_gappy == [0, 11, 20, 30, 40]  # sample 10 missed: its tick comes at 11


def test_refusals_name_the_period():
    assert samples_per_tick(1e-3, None) == 1 and samples_per_tick(1e-3, 0.0) == 1
    assert samples_per_tick(1e-3, 0.01) == 10
    for bad in (0.0005, 0.0105, -0.01, float('nan')):
        with pytest.raises(ValueError, match='model period'):
            samples_per_tick(1e-3, bad)
    with pytest.raises(ValueError, match='sample period'):
        samples_per_tick(0.0, 0.01)


def test_reset_forgets_the_period_under_way():
    state = ModelState(LaguerreFilter(0.99, 2), 'voltage', 1e-3, 0.01)
    for k in range(5):
        state.observe(k * MS, 2.0)
    state.reset()
    assert not state.state.any()
    assert state.observe(5 * MS, 1.0)  # the first sample after a reset is a tick
    assert state.mean == 1.0


def test_a_missed_sample_advances_the_state_by_the_periods_its_input_was_applied():
    """A sample 3 periods after the last counts its input 3 times (as in the identifier)."""
    # every sample a tick: the gapped state equals the state of the gap-free run
    gapped = ModelState(LaguerreFilter(0.9, 3), 'voltage', 1e-3)
    full = ModelState(LaguerreFilter(0.9, 3), 'voltage', 1e-3)
    for k in range(5):
        gapped.observe(k * 1_000_000, 1.0)
        full.observe(k * 1_000_000, 1.0)
    assert gapped.observe(7 * 1_000_000, 2.0)  # samples 5 and 6 missed
    for k in (5, 6, 7):
        full.observe(k * 1_000_000, 2.0)
    np.testing.assert_allclose(gapped.state, full.state, rtol=1e-15)
    assert gapped.missed == 2 and full.missed == 0
    # a model period of 10 samples: the mean input weighs the missed periods
    gapped = ModelState(LaguerreFilter(0.9, 3), 'voltage', 1e-3, 0.01)
    full = ModelState(LaguerreFilter(0.9, 3), 'voltage', 1e-3, 0.01)
    for k in range(1, 5):
        gapped.observe(k * 1_000_000, 1.0)
    gapped.observe(10 * 1_000_000, 3.0)  # 6 periods of 3 V in one sample: the tick
    for k in range(1, 5):
        full.observe(k * 1_000_000, 1.0)
    for k in range(5, 11):
        full.observe(k * 1_000_000, 3.0)
    assert gapped.mean == pytest.approx(full.mean) and gapped.mean != 1.0
    np.testing.assert_allclose(gapped.state, full.state, rtol=1e-12)


def test_gaps_between_ticks_leave_the_next_periods_means_right():
    """A gap inside a model period, then gap-free periods: each mean is its own period's."""
    state = ModelState(LaguerreFilter(0.9, 3), 'voltage', 1e-3, 0.01, average_output=True)
    state.observe(0, 0.0, 0.0)
    state.observe(1_000_000, 1.0, 1.0)
    state.observe(5_000_000, 1.0, 1.0)  # 3 samples missed, within the period
    for k in range(6, 40):
        if state.observe(k * 1_000_000, 2.0, 2.0) and k >= 20:
            assert state.mean == 2.0 and state.output == 2.0, k
    assert state.missed == 3


def test_a_stamp_far_ahead_or_back_is_a_clock_jump_not_hours_of_missed_samples():
    state = ModelState(LaguerreFilter(0.9, 3), 'voltage', 1e-3)
    state.observe(0, 1.0)
    state.observe(10**18, 1.0)  # a rogue stamp, 31 years ahead: one period, not 10^15
    state.observe(1_000_000, 1.0)  # and back
    assert state.time_jumps == 2 and state.missed == 0
