"""The offline closed loop on the first-order test plant, under both profiles."""

import numpy as np
import pytest

from sma_laguerre_control.core.control import LawStatus
from sma_laguerre_control.core.loop import ClosedLoop, LoopSettings, profile
from sma_laguerre_control.plant import FirstOrderPlant

DT = 1e-3
PLANT_MAX = 3e-3  # gain 1 mm/V at the 3 V limit


def paper(**changes):
    """Return the paper profile's settings (the properties below are the paper's law's)."""
    return profile('paper', **changes)


def steps(*levels_and_seconds):
    """Build a reference from (level in m, duration in s) pairs."""
    return np.concatenate([np.full(int(round(s / DT)), level) for level, s in levels_and_seconds])


def settled_error(result, end, window=1.0):
    """Mean tracking error over the `window` seconds before sample `end`."""
    span = slice(end - int(window / DT), end)
    return float(np.mean(result.reference[span] - result.output[span]))


def test_paper_defaults_reach_a_step_without_steady_state_error():
    result = ClosedLoop(paper()).run(FirstOrderPlant(), steps((2e-3, 10.0)))
    assert abs(settled_error(result, len(result.output))) < 1e-6 * 2e-3
    assert np.all((result.command >= 0.0) & (result.command <= 3.0))
    assert result.saturated_share > 0.0  # the start of the step saturates at 3 V


# Wrong models that still meet the paper's conditions: 5x and 10x the gain, another shape.
@pytest.mark.slow
@pytest.mark.parametrize('c0', [[5e-3, 0, 0, 0, 0], [1e-2, 0, 0, 0, 0],
                                [3e-4, 2e-4, 1e-4, 5e-5, 0]])
def test_wrong_fixed_model_still_has_no_steady_state_error(c0):
    settings = paper(identify=False, initial_weights=c0)
    result = ClosedLoop(settings).run(FirstOrderPlant(), steps((2e-3, 30.0), (1e-3, 30.0)))
    for end in (30_000, 60_000):
        assert abs(settled_error(result, end)) < 1e-6 * 1e-3, end


@pytest.mark.slow
def test_model_that_breaks_the_stability_condition_cycles_within_the_limits():
    """Section 3.3: for this model Hp = 3 is too short (eq. 25 has |z| > 1)."""
    c0 = np.array([2e-4, -1e-4, 3e-4, 0, 1e-4])
    loop = ClosedLoop(paper(identify=False, initial_weights=c0))
    assert loop.law.model_loop_radius(c0) > 1.0
    result = loop.run(FirstOrderPlant(), steps((2e-3, 20.0)))
    assert abs(settled_error(result, 20_000)) > 0.01 * 2e-3  # no convergence
    assert result.saturated_share > 0.2  # a limit cycle against the limits ...
    assert result.command.min() >= 0.0 and result.command.max() <= 3.0  # ... inside them
    loop.law.horizon = 30
    assert loop.law.model_loop_radius(c0) < 1.0  # a longer horizon restores the condition


def test_noisy_plant_tracks_in_the_mean():
    plant = FirstOrderPlant(noise_std=2e-6, seed=3)
    settings = paper(identify=False, initial_weights=[5e-3, 0, 0, 0, 0])
    result = ClosedLoop(settings).run(plant, steps((1.5e-3, 10.0)))
    assert abs(settled_error(result, len(result.output), window=5.0)) < 0.01 * 1.5e-3


def test_saturation_does_not_wind_up():
    """Unreachable reference for 10 s (the law sits at 3 V), then a reachable one."""
    settings = paper(identify=False, initial_weights=[5e-3, 0, 0, 0, 0])
    result = ClosedLoop(settings).run(FirstOrderPlant(), steps((5e-3, 10.0), (1e-3, 10.0)))
    before = result.command[9_000:10_000]
    assert np.all(before == 3.0)
    change = 10_000
    # The command leaves the upper limit at once: nothing was integrated during saturation.
    assert result.command[change + 1] < 3.0
    assert abs(settled_error(result, 20_000)) < 1e-3 * 1e-3


def test_driving_the_filter_with_the_unsaturated_command_would_wind_up():
    """The control: the same run, filter fed u before saturation, leaves 3 V much later."""

    class UnsaturatedFilterLoop(ClosedLoop):
        def step(self, measurement, reference):
            state = self.filter.advance(self.law.unsaturated)
            self.command = self.law.compute(reference, measurement, state,
                                            self.identifier.weights)
            return self.command

    settings = paper(identify=False, initial_weights=[5e-3, 0, 0, 0, 0])
    reference = steps((5e-3, 10.0), (1e-3, 10.0))
    wound = UnsaturatedFilterLoop(settings).run(FirstOrderPlant(), reference)
    below = np.nonzero(wound.command[10_000:] < 3.0)[0]
    leaves = int(below[0]) if below.size else 10_000
    assert leaves > 100


def test_r_positive_leaves_the_predicted_offset():
    weights = [5e-3, 0, 0, 0, 0]
    r = 2e-5
    settings = paper(identify=False, initial_weights=weights, control_weight=r)
    loop = ClosedLoop(settings)
    result = loop.run(FirstOrderPlant(), steps((1e-3, 20.0)))
    phi, _ = loop.law.gains(np.array(weights))
    u_ss = float(np.mean(result.command[-1000:]))
    assert settled_error(result, 20_000) == pytest.approx(r * u_ss / phi, rel=0.02)
    assert settled_error(result, 20_000) > 0.05 * 1e-3  # a visible offset


def test_wrong_sign_goes_to_a_limit_and_is_reported():
    settings = paper(identify=False, initial_weights=[-1e-3, 0, 0, 0, 0])
    result = ClosedLoop(settings).run(FirstOrderPlant(), steps((2e-3, 2.0)))
    assert np.all((result.status & int(LawStatus.SIGN_VIOLATED)) != 0)
    assert np.all(result.command[10:] == 0.0)


def test_run_records_consistent_signals():
    loop = ClosedLoop(paper(laguerre_order=2))
    result = loop.run(FirstOrderPlant(), steps((1e-3, 1.0)))
    assert result.weights.shape == (1000, 2)
    np.testing.assert_allclose(result.time[:2], [DT, 2 * DT])
    np.testing.assert_array_equal(result.weights[-1], loop.identifier.weights)
    assert np.all(np.isfinite(result.phi))


def test_exponential_forgetting_and_squared_input_are_selectable():
    for settings in (paper(algorithm='exponential', forgetting_factor=0.99),
                     paper(model_input='squared')):
        result = ClosedLoop(settings).run(FirstOrderPlant(), steps((2e-3, 10.0)))
        assert abs(settled_error(result, 10_000)) < 1e-4 * 2e-3
    with pytest.raises(ValueError, match='algorithm'):
        ClosedLoop(paper(algorithm='kalman'))


# Profiles -------------------------------------------------------------------------------------

def test_paper_profile_is_the_papers_loop_to_the_bit():
    """profile('paper') runs l_k = A l + B u_(k-1), C_k = update(l_k, y_k), u_k = law(...)."""
    from sma_laguerre_control.core.control import PredictiveLaw
    from sma_laguerre_control.core.identification import DirectionalForgettingRLS
    from sma_laguerre_control.core.laguerre import LaguerreFilter
    reference = steps((2e-3, 3.0), (1e-3, 3.0))
    result = ClosedLoop(profile('paper')).run(FirstOrderPlant(noise_std=2e-6, seed=4), reference)
    plant = FirstOrderPlant(noise_std=2e-6, seed=4)
    filt = LaguerreFilter(0.9, 5)
    rls = DirectionalForgettingRLS(5, 0.5, 1e-3, 1e5)
    law = PredictiveLaw(filt.A, filt.B, 3, 0.0, 0.0, 3.0)
    u = 0.0
    for k, r in enumerate(reference):
        y = plant.step(u, DT)
        state = filt.advance(u)
        rls.update(state, y)
        u = law.compute(r, y, state, rls.weights)
        assert result.output[k] == y and result.command[k] == u, k


def test_robust_profile_holds_the_command_between_model_ticks():
    result = ClosedLoop(LoopSettings()).run(FirstOrderPlant(gain=1.4e-3, time_constant=5.0),
                                            steps((1e-3, 10.0)))
    changes = np.nonzero(np.diff(result.command))[0] + 1
    assert changes.size > 10 and np.all(changes % 10 == 0)  # ticks at samples 0, 10, 20, ...


@pytest.mark.slow
def test_robust_profile_tracks_where_the_paper_loses_the_sign():
    """The test plant's downward steps: the paper's Hp = 3 loses condition 45 (README)."""
    reference = steps((2e-3, 10.0), (1e-3, 10.0), (2.5e-3, 10.0), (0.5e-3, 10.0))
    plant = {'gain': 1e-3, 'time_constant': 1.0}
    lost = ClosedLoop(profile('paper')).run(FirstOrderPlant(**plant), reference)
    assert np.mean((lost.status & int(LawStatus.SIGN_VIOLATED)) != 0) > 0.5
    # robust, with the settings tune gives this plant (time to 63 %: 1 s; 1 mm/V)
    robust = ClosedLoop(profile('robust', laguerre_time_constant=1.0, model_period=0.002,
                                static_gain=1e-3)).run(FirstOrderPlant(**plant), reference)
    assert not np.any((robust.status & int(LawStatus.SIGN_VIOLATED)) != 0)
    for end in (10_000, 20_000, 30_000, 40_000):
        error = settled_error(robust, end)
        assert abs(error) < 0.01 * 1e-3, (end, error)


def test_profiles_and_settings_are_checked():
    assert profile('robust') == LoopSettings()
    with pytest.raises(ValueError, match='profile'):
        profile('fast')
    for bad, match in (({'laguerre_pole': 0.9}, 'exactly one of laguerre_pole'),
                       ({'laguerre_time_constant': None}, 'exactly one of laguerre_pole'),
                       ({'initial_weights': [1e-3, 0, 0, 0, 0]},
                        'at most one of initial_weights and static_gain'),
                       ({'static_gain': -1e-3}, 'right side'),
                       ({'projection': 'euclidean'}, 'projection'),
                       ({'projection_floor': 2.0}, 'floors'),
                       ({'model_period': 0.0105}, 'model period'),
                       ({'static_gain': None, 'initial_weights': 5.0},
                        r'5 finite numbers.*\[5\.0\]'),
                       ({'static_gain': None, 'initial_weights': [1e-3, 0, 0]}, '5 finite')):
        with pytest.raises(ValueError, match=match):
            ClosedLoop(profile('robust', **bad))


@pytest.mark.slow
def test_rig_b_model_drifts_without_the_static_gain_floor_and_the_leak():
    """
    Rig B held near rest: the regressor carries no information and the weights drift.

    Without the floor on the static gain and the leak, the model's static gain reaches about
    40 times the prior and then has the wrong sign, while the floor on Phi holds Phi; the
    robust profile keeps it between its floor and a few times the prior (docs/results.md).
    """
    from sma_laguerre_control.experiments import runs as ex
    from sma_laguerre_control.cli.sweep import RIG_B_SHAPE
    spec = ex.Spec('drift', 'B N=2', rig='antagonistic', settings={'laguerre_order': 2}, seed=1,
                   duration=40.0, **RIG_B_SHAPE)
    rig = ex.load_rig('antagonistic')
    tuned = ex.tuned_settings(rig)
    gains = {}
    for name, changes in (('robust', {}), ('bare', {'static_gain_floor': None, 'leakage': 0.0})):
        loop = ClosedLoop(profile('robust', laguerre_order=2, voltage_min=-3.0, **tuned,
                                  **changes))
        result = loop.run(ex.make_plant(spec, rig), ex.reference_of(spec))
        static = np.linalg.solve(np.eye(2) - loop.filter.A, loop.filter.B)
        gains[name] = result.weights @ static / tuned['static_gain']
        assert np.all(result.phi > 0.0)  # the floor on Phi holds either way
    assert gains['bare'].max() > 20.0 and gains['bare'].min() < 0.0
    assert gains['robust'].min() >= 0.1 * (1 - 1e-9) and gains['robust'].max() < 3.0


def test_without_hold_the_law_acts_between_ticks_on_the_latest_measurement():
    plant = {'gain': 1.4e-3, 'time_constant': 5.0, 'noise_std': 2e-6, 'seed': 3}
    held = ClosedLoop(LoopSettings()).run(FirstOrderPlant(**plant), steps((1e-3, 10.0)))
    free = ClosedLoop(LoopSettings(hold_command=False)).run(FirstOrderPlant(**plant),
                                                            steps((1e-3, 10.0)))
    changes = np.nonzero(np.diff(free.command))[0] + 1
    assert np.any(changes % 10 != 0)  # commands between the ticks
    assert abs(settled_error(free, 10_000)) < 0.01 * 1e-3  # and it still tracks
    np.testing.assert_array_equal(held.command[:1], free.command[:1])  # the first tick agrees
