"""Tracking per step: known signals give known answers."""

import numpy as np
import pytest

from sma_laguerre_control import analysis

DT = 1e-3


def test_first_order_steps_settle_when_expected():
    t = np.arange(20_000) * DT
    reference = np.where(t < 10.0, 2e-3, 1e-3)
    tau = 1.0
    output = np.where(t < 10.0, 2e-3 * (1 - np.exp(-t / tau)),
                      1e-3 + (2e-3 * (1 - np.exp(-10.0)) - 1e-3) * np.exp(-(t - 10.0) / tau))
    first, second = analysis.steps(t, reference, output)
    assert first.start == 0.0 and second.start == pytest.approx(10.0)
    assert first.previous == 0.0 and second.previous == 2e-3
    # 5 % band of a first-order response: -ln(0.05) tau = 3.0 tau
    assert first.settling_time == pytest.approx(3.0, abs=0.01)
    assert second.settling_time == pytest.approx(3.0, abs=0.01)
    assert abs(first.error_pct) < 0.01


def test_offset_and_never_settling_are_reported():
    t = np.arange(6000) * DT
    reference = np.where(t < 1.0, 0.0, 1e-3)
    output = np.where(t < 1.0, 0.0, 1.2e-3)
    _, step = analysis.steps(t, reference, output)
    assert step.error_pct == pytest.approx(20.0)
    assert step.settling_time is None
    assert 'no' in analysis.table([step])


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match='equal length'):
        analysis.steps(np.zeros(3), np.zeros(2), np.zeros(3))
