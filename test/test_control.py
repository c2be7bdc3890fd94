"""The predictive law: eqs. 18-21, saturation, the guard, the model input."""

import math

import numpy as np
import pytest

from sma_laguerre_control.core.control import horizon_matrices, LawStatus, PredictiveLaw
from sma_laguerre_control.core.laguerre import laguerre_matrices
from sma_laguerre_control.core.model_input import ModelInput

A, B = laguerre_matrices(0.9, 5)
WIDE = {'u_min': -1e9, 'u_max': 1e9}


def direct_gains(weights, horizon):
    """Eqs. 18-20 written out with matrix powers."""
    s = sum(np.linalg.matrix_power(A, horizon - j) for j in range(1, horizon + 1))
    phi = weights @ s @ B
    psi = weights @ (np.linalg.matrix_power(A, horizon) - np.eye(5))
    return phi, psi


@pytest.mark.parametrize('horizon', [1, 3, 15, 30])
def test_gains_match_eqs_18_to_20(horizon):
    rng = np.random.default_rng(horizon)
    law = PredictiveLaw(A, B, horizon)
    for _ in range(20):
        weights = rng.normal(0, 1e-3, 5)
        phi, psi = law.gains(weights)
        phi_ref, psi_ref = direct_gains(weights, horizon)
        assert phi == pytest.approx(phi_ref, rel=1e-10, abs=1e-18)
        np.testing.assert_allclose(psi, psi_ref, rtol=1e-10, atol=1e-18)


@pytest.mark.parametrize('horizon', [1, 3, 30])
def test_law_integrates_psi_times_dc_state_is_minus_phi(horizon):
    """Psi^T (A - I)^-1 B = Phi: with r = 0 the law has a pole at z = 1 (eq. 43)."""
    weights = np.random.default_rng(7).normal(0, 1, 5)
    phi, psi = PredictiveLaw(A, B, horizon).gains(weights)
    assert psi @ np.linalg.solve(A - np.eye(5), B) == pytest.approx(phi, rel=1e-9)


@pytest.mark.parametrize('r', [0.0, 1e-8, 1e-4, 1e-2])
def test_command_matches_eq_21(r):
    rng = np.random.default_rng(11)
    law = PredictiveLaw(A, B, 3, r, **WIDE)
    for _ in range(50):
        weights = rng.normal(0, 1e-2, 5)
        state = rng.normal(0, 2, 5)
        reference, measurement = rng.uniform(0, 4e-3, 2)
        phi, psi = direct_gains(weights, 3)
        expected = ((reference - measurement) - psi @ state) * phi / (phi * phi + r)
        u = law.compute(reference, measurement, state, weights)
        assert u == pytest.approx(expected, rel=1e-9)
        assert law.phi == pytest.approx(phi, rel=1e-12)


def test_r_zero_command_makes_prediction_coincide_with_reference():
    """Eq. 16 with the constant input of eq. 17 predicts y_r at t + Hp."""
    rng = np.random.default_rng(5)
    for horizon in (1, 3, 15):
        law = PredictiveLaw(A, B, horizon, **WIDE)
        weights, state = rng.normal(0, 1e-3, 5), rng.normal(0, 1, 5)
        y, y_r = 1e-3, 2e-3
        u = law.compute(y_r, y, state, weights)
        model_state = state.copy()
        for _ in range(horizon):
            model_state = A @ model_state + B * u
        predicted = y + weights @ (model_state - state)  # eq. 16 with y(t) for yhat(t)
        assert predicted == pytest.approx(y_r, rel=1e-9)


def test_saturation_clips_and_reports():
    law = PredictiveLaw(A, B, 3, u_min=0.0, u_max=3.0)
    weights, state = np.array([1e-3, 0, 0, 0, 0]), np.zeros(5)
    assert law.compute(1.0, 0.0, state, weights) == 3.0
    assert law.status & LawStatus.SATURATED_HIGH and law.status.saturated
    assert law.unsaturated > 3.0
    assert law.compute(-1.0, 0.0, state, weights) == 0.0
    assert law.status & LawStatus.SATURATED_LOW
    u = law.compute(1e-3, 0.0, state, weights)
    assert 0.0 < u < 3.0 and law.status == LawStatus.OK


def test_steady_state_offset_is_r_u_over_phi():
    """At a steady state of eq. 21, r u = Phi e: the offset r u / Phi (r > 0)."""
    weights = np.array([3e-4, -1e-4, 5e-5, 0.0, 2e-5])
    r = 1e-8
    law = PredictiveLaw(A, B, 3, r, **WIDE)
    phi, _ = law.gains(weights)
    u_ss = 2.0
    state = np.linalg.solve(np.eye(5) - A, B * u_ss)
    error = r * u_ss / phi
    y = 1e-3
    assert law.compute(y + error, y, state, weights) == pytest.approx(u_ss, rel=1e-9)


def test_guard_keeps_command_finite_when_phi_vanishes():
    law = PredictiveLaw(A, B, 3)
    state = np.ones(5)
    u = law.compute(1e-3, 0.0, state, np.zeros(5))
    assert law.status & LawStatus.GUARDED
    assert math.isfinite(u) and u == 3.0  # gain_sign +1, positive error: full heating
    tiny_negative = np.array([-1e-15, 0, 0, 0, 0])
    u = law.compute(1e-3, 0.0, np.zeros(5), tiny_negative)
    assert law.status & LawStatus.GUARDED and law.status & LawStatus.SIGN_VIOLATED
    assert u == 0.0


def test_guard_acts_below_phi_min_only():
    law = PredictiveLaw(A, B, 3, phi_min=1e-6)
    sb, _ = horizon_matrices(A, B, 3)
    weights = np.zeros(5)
    weights[0] = 2e-6 / sb[0]
    law.compute(0.0, 0.0, np.zeros(5), weights)
    assert not law.status & LawStatus.GUARDED
    weights[0] = 0.5e-6 / sb[0]
    law.compute(0.0, 0.0, np.zeros(5), weights)
    assert law.status & LawStatus.GUARDED


@pytest.mark.parametrize('bad', ['weights', 'reference', 'measurement'])
def test_non_finite_input_gives_safe_command(bad):
    values = {'weights': np.array([1e-3, 0, 0, 0, 0]), 'reference': 1e-3, 'measurement': 0.0}
    values[bad] = np.full(5, math.nan) if bad == 'weights' else math.nan
    law = PredictiveLaw(A, B, 3, u_min=-3.0, u_max=3.0)
    u = law.compute(values['reference'], values['measurement'], np.zeros(5), values['weights'])
    assert u == 0.0 and law.status & LawStatus.INVALID
    high = PredictiveLaw(A, B, 3, u_min=0.5, u_max=3.0)
    assert high.compute(math.nan, 0.0, np.zeros(5), np.ones(5)) == 0.5


def test_wrong_sign_is_reported():
    law = PredictiveLaw(A, B, 3)
    u = law.compute(1e-3, 0.0, np.zeros(5), np.array([-1e-3, 0, 0, 0, 0]))
    assert law.status & LawStatus.SIGN_VIOLATED
    assert u == 0.0  # a wrong sign drives the command to the opposite limit
    law = PredictiveLaw(A, B, 3, gain_sign=-1.0)
    law.compute(1e-3, 0.0, np.zeros(5), np.array([-1e-3, 0, 0, 0, 0]))
    assert not law.status & LawStatus.SIGN_VIOLATED


def test_squared_model_input_returns_voltage():
    weights, state = np.array([1e-3, 0, 0, 0, 0]), np.zeros(5)
    law_v2 = PredictiveLaw(A, B, 3, u_min=-3.0, u_max=3.0, model_input='squared')
    law_v = PredictiveLaw(A, B, 3, **WIDE)
    for reference in (2e-3, -2e-3, 1e-4):
        m = law_v.compute(reference, 0.0, state, weights)  # eq. 21 in model units
        u = law_v2.compute(reference, 0.0, state, weights)
        assert u == pytest.approx(math.copysign(math.sqrt(abs(m)), m), rel=1e-12)
    assert law_v2.compute(1.0, 0.0, state, weights) == 3.0  # limit 9 V^2 is 3 V
    assert law_v2.unsaturated > 9.0


def test_model_input_maps_both_ways():
    assert ModelInput.parse('Squared') is ModelInput.SQUARED
    for value in (-2.5, 0.0, 1.5):
        for mode in ModelInput:
            assert mode.to_voltage(mode.to_model(value)) == pytest.approx(value)
    assert ModelInput.SQUARED.to_model(-2.0) == -4.0
    with pytest.raises(ValueError, match='voltage'):
        ModelInput.parse('power')


def test_run_time_changes_and_refusals():
    law = PredictiveLaw(A, B, 3)
    law.horizon = 30
    assert law.gains(np.ones(5))[0] == pytest.approx(direct_gains(np.ones(5), 30)[0])
    law.r = 1e-4
    law.set_limits(0.0, 2.0)
    assert law.compute(100.0, 0.0, np.zeros(5), np.ones(5)) == 2.0
    for attribute, value, message in [('horizon', 0, 'horizon'), ('r', -1.0, 'control weight')]:
        with pytest.raises(ValueError, match=message):
            setattr(law, attribute, value)
    with pytest.raises(ValueError, match='limits'):
        law.set_limits(3.0, 0.0)
    with pytest.raises(ValueError, match='A must be'):
        PredictiveLaw(np.eye(3), B, 3)
    with pytest.raises(ValueError, match='phi_min'):
        PredictiveLaw(A, B, 3, phi_min=0.0)
