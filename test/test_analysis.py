"""The criteria per step on signals with known answers."""

import math

import numpy as np
import pytest

from sma_laguerre_control import analysis

DT = 1e-3


def second_order(t, zeta, omega):
    """Return the unit step response of omega^2 / (s^2 + 2 zeta omega s + omega^2), zeta < 1."""
    wd = omega * math.sqrt(1 - zeta * zeta)
    phase = math.acos(zeta)
    return 1 - np.exp(-zeta * omega * t) * np.sin(wd * t + phase) / math.sqrt(1 - zeta * zeta)


def test_second_order_step_overshoot_and_settling():
    zeta, omega = 0.3, 2.0
    t = np.arange(30_000) * DT
    y = 2e-3 * second_order(t, zeta, omega)
    (step,) = analysis.steps(t, np.full(t.shape, 2e-3), y, smoothing=0.0)
    expected_overshoot = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta * zeta))
    assert step.overshoot_pct == pytest.approx(expected_overshoot, rel=1e-3)  # 37.2 %
    # The 5 % settling time of this response, found on a fine grid of the analytic signal:
    outside = np.nonzero(np.abs(second_order(t, zeta, omega) - 1) > 0.05)[0]
    assert step.settling_time_s == pytest.approx(t[outside[-1] + 1], abs=2 * DT)
    assert step.steady_state_error_pct < 0.01 and step.settled


def test_first_order_steps_up_and_down():
    t = np.arange(20_000) * DT
    reference = np.where(t < 10.0, 2e-3, 1e-3)
    output = np.where(t < 10.0, 2e-3 * (1 - np.exp(-t)),
                      1e-3 + (2e-3 * (1 - np.exp(-10.0)) - 1e-3) * np.exp(-(t - 10.0)))
    first, second = analysis.steps(t, reference, output)
    assert first.start_s == 0.0 and second.start_s == pytest.approx(10.0)
    # the first step's previous is the smoothed output at its start (half a window in)
    assert first.previous == pytest.approx(0.0, abs=5e-5) and second.previous == 2e-3
    # 5 % band of a first-order response: -ln(0.05) tau = 3.0 tau (smoothing shifts it little)
    assert first.settling_time_s == pytest.approx(3.0, abs=0.03)
    assert second.settling_time_s == pytest.approx(3.0, abs=0.03)
    assert first.overshoot_pct == 0.0 and second.overshoot_pct == 0.0


def test_known_offset_is_the_steady_state_error_and_never_settles():
    t = np.arange(6000) * DT
    reference = np.where(t < 1.0, 0.0, 1e-3)
    output = np.where(t < 1.0, 0.0, 1.2e-3)
    _, step = analysis.steps(t, reference, output)
    assert step.steady_state_error_pct == pytest.approx(20.0)
    assert step.overshoot_pct == pytest.approx(20.0)
    assert step.settling_time_s is None and not step.settled
    assert 'not settled' in analysis.table([step])
    assert analysis.means([step]).unsettled == 1


def test_known_oscillation():
    t = np.arange(10_000) * DT
    amplitude = 0.1e-3
    output = 1e-3 + amplitude * np.sin(2 * math.pi * t / 1.0)  # 1 Hz: untouched by 0.05 s
    reference = np.full(t.shape, 1e-3)
    reference[:100] = 0.0
    output[:100] = 0.0
    _, step = analysis.steps(t, reference, output, smoothing=0.0)
    assert step.oscillation_pct == pytest.approx(100 * 2 * amplitude / 1e-3, rel=1e-3)


def test_smoothing_removes_sensor_noise_from_the_criteria():
    rng = np.random.default_rng(1)
    t = np.arange(10_000) * DT
    reference = np.where(t < 1.0, 0.0, 1e-3)
    noisy = reference + rng.normal(0, 20e-6, t.shape)
    _, step = analysis.steps(t, reference, noisy)
    _, raw = analysis.steps(t, reference, noisy, smoothing=0.0)
    assert step.oscillation_pct < 0.5 * raw.oscillation_pct
    np.testing.assert_allclose(analysis.moving_average(np.arange(5.0), 3),
                               [0.5, 1.0, 2.0, 3.0, 3.5])


def test_means_and_bad_input():
    t = np.arange(4000) * DT
    reference = np.where(t < 2.0, 1e-3, 2e-3)
    rows = analysis.steps(t, reference, reference.copy())
    means = analysis.means(rows)
    assert means.MO == pytest.approx(0.0, abs=1e-9) and means.unsettled == 0
    assert means.MSSE == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(ValueError, match='equal length'):
        analysis.steps(np.zeros(3), np.zeros(2), np.zeros(3))
    with pytest.raises(ValueError, match='gaps'):
        analysis.steps(t, np.full(t.shape, np.nan), reference)


def test_chatter_counts_switches_between_the_limits_and_the_spread():
    time = np.arange(1000) * 1e-3
    reference = np.where(time < 0.5, 1e-3, 2e-3)
    bang = np.tile([0.0, 3.0], 500)  # limit to limit every sample
    c = analysis.chatter(time, reference, bang, 0.0, 3.0)
    assert c.switches_per_second == pytest.approx(999 / 0.999)
    assert c.at_limit_share == 1.0 and c.command_std == pytest.approx(1.5)
    # passing through the middle counts once per change of limit; the middle is not a limit
    ramp = np.concatenate([np.zeros(250), np.full(250, 1.5), np.full(250, 3.0), np.zeros(250)])
    c = analysis.chatter(time, reference, ramp, 0.0, 3.0)
    assert c.switches_per_second == pytest.approx(2 / 0.999)
    assert c.at_limit_share == pytest.approx(0.75)
    # the spread is over the second half of each step: [1.5 ...] and [0 ...] there
    assert c.command_std == pytest.approx(0.0)
    with pytest.raises(ValueError, match='equal length'):
        analysis.chatter(time, reference[:10], bang, 0.0, 3.0)


def weights_only(weights):
    """Return BagSignals holding only weights, one message per ms."""
    time = np.arange(weights.shape[0]) * DT
    zeros = np.zeros(time.size)
    return analysis.BagSignals(time, zeros, zeros, None, None, None, time, weights, {}, [])


@pytest.mark.parametrize('name', ['robust', 'paper'])
def test_the_sign_condition_is_the_laws(name):
    """The figure's sign condition: 1 at the prior model, the law's SIGN_VIOLATED below 0."""
    from sma_laguerre_control.cli.analyze import sign_margins
    from sma_laguerre_control.core.control import LawStatus
    from sma_laguerre_control.core.loop import make_law, make_model, prior_weights, profile
    settings = profile(name)
    prior = prior_weights(settings, DT)
    rng = np.random.default_rng(3)
    weights = np.vstack([prior, -prior, 2.0 * prior,
                         rng.normal(0.0, np.abs(prior).max(), (200, prior.size))])
    margins = sign_margins(weights_only(weights), settings, DT)
    assert margins.phi[:3] == pytest.approx([1.0, -1.0, 2.0])
    assert margins.static_gain[:3] == pytest.approx([1.0, -1.0, 2.0])
    assert margins.floors == pytest.approx((0.01, 0.1) if name == 'robust' else ())  # paper: none
    law = make_law(settings, make_model(settings, DT))
    flagged = []
    for w in weights:
        law.compute(0.0, 0.0, np.zeros(prior.size), w)
        flagged.append(bool(law.status & LawStatus.SIGN_VIOLATED))
    assert flagged == list(~(margins.phi > 0.0))
    assert 0 < sum(flagged) < len(flagged)  # both sides are in the test
    assert margins.violated_share == pytest.approx(np.mean(flagged))
    assert sign_margins(analysis.BagSignals(np.zeros(2), np.zeros(2), np.zeros(2), None, None,
                                            None, None, None, {}, []), settings, DT) is None


@pytest.mark.slow
def test_the_figure_of_a_run_is_written(tmp_path):
    weights = np.tile([1.0, 2.0], (4000, 1))
    signals = weights_only(weights)
    margins = analysis.SignMargins(signals.time, np.linspace(-1.0, 1.0, 4000), None, (0.01,))
    path = analysis.overview(signals, tmp_path / 'run.png', (0.0, 3.0), margins, title='run')
    assert path == tmp_path / 'run.png' and path.stat().st_size > 10000
    assert margins.violated_share == pytest.approx(0.5)
    # without weights, command or reference: the panels say so, the figure is still written
    bare = analysis.BagSignals(signals.time, np.zeros(4000), np.ones(4000), None, None, None,
                               None, None, {}, [])
    assert analysis.overview(bare, tmp_path / 'bare.png', (0.0, 3.0)).stat().st_size > 10000
