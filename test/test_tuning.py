"""tune: the robust profile's rig-dependent settings from an open-loop step."""

from pathlib import Path

import numpy as np
import pytest
from sma_laguerre_control.cli import tune
from sma_laguerre_control.experiments.tuning import fit_step, recommend, StepModel, tune_rig
import yaml

ROOT = Path(__file__).resolve().parents[1]


def fopdt_record(gain, dead, tau, step=3.0, seconds=40.0, noise=2e-6, seed=0, dt=1e-3):
    """Return an open-loop step of a first-order-plus-dead-time plant, with sensor noise."""
    time = np.arange(int(seconds / dt) + 1) * dt
    voltage = np.where(time > 0.0, step, 0.0)
    shifted = np.clip(time - dead, 0.0, None)
    output = gain * step * (1.0 - np.exp(-shifted / tau))
    output += noise * np.random.default_rng(seed).standard_normal(time.size)
    return time, voltage, output


def test_fit_recovers_a_known_step():
    model = fit_step(*fopdt_record(1.4e-3, 1.5, 3.0))
    assert model.static_gain == pytest.approx(1.4e-3, rel=0.01)
    # 5 % of a first-order rise is reached 0.05 tau after the dead time, 63 % after tau
    assert model.dead_time == pytest.approx(1.5 + 3.0 * -np.log(0.95), abs=0.02)
    assert model.residence_time == pytest.approx(1.5 + 3.0, abs=0.02)


def test_fit_refuses_records_without_a_step_or_a_response():
    time = np.arange(1000) * 1e-3
    with pytest.raises(ValueError, match='no input step'):
        fit_step(time, np.zeros(1000), np.zeros(1000))
    noise = 2e-6 * np.random.default_rng(1).standard_normal(1000)
    with pytest.raises(ValueError, match='did not respond'):
        fit_step(time, np.where(time > 0.1, 3.0, 0.0), noise)
    with pytest.raises(ValueError, match='non-finite'):
        fit_step(time, np.where(time > 0.1, 3.0, 0.0), np.full(1000, np.nan))


def test_model_period_is_a_preferred_period_under_tau_over_500():
    def period(tau):
        return recommend(StepModel(1e-3, tau / 2, tau / 2, 3.0, 3e-3)).model_period

    assert period(5.0) == 0.01 and period(7.7) == 0.01  # the two rigs
    assert period(12.0) == 0.02 and period(2.5) == 0.005 and period(0.2) == 0.001
    assert recommend(StepModel(1.234e-3, 2.0, 3.0, 3.0, 3.7e-3)).static_gain == 1.2e-3


@pytest.mark.parametrize('rig', ['single_wire', 'antagonistic'])
def test_config_files_hold_what_tune_recommends(rig):
    """config/<rig>.yaml's rig-dependent settings are tune's, so nodes and sweep agree."""
    _model, recommendation = tune_rig(rig)
    shared = yaml.safe_load((ROOT / 'config' / f'{rig}.yaml').read_text())['/**'][
        'ros__parameters']
    assert shared['control_profile'] == 'robust'
    assert shared['laguerre_time_constant'] == recommendation.laguerre_time_constant
    assert shared['model_period'] == recommendation.model_period
    assert shared['static_gain'] == recommendation.static_gain


def test_rig_a_is_what_the_robust_defaults_are():
    from sma_laguerre_control.core.loop import LoopSettings
    _model, recommendation = tune_rig('single_wire')
    defaults = LoopSettings()
    assert (defaults.laguerre_time_constant, defaults.model_period, defaults.static_gain) == (
        recommendation.laguerre_time_constant, recommendation.model_period,
        recommendation.static_gain)


def test_tune_command_prints_the_settings_and_refuses_bad_input(tmp_path, capsys):
    assert tune.main(['--rig', 'antagonistic']) == 0
    out = capsys.readouterr().out
    assert 'laguerre_time_constant: 7.7' in out and 'static_gain: 0.00054' in out
    assert tune.main(['--rig', str(tmp_path / 'missing.yaml')]) == 2
    assert 'missing.yaml' in capsys.readouterr().err
    csv = tmp_path / 'step.csv'
    time, voltage, output = fopdt_record(1e-3, 1.0, 4.0)
    np.savetxt(csv, np.column_stack([time, voltage, output]), delimiter=',',
               header='time_s,voltage_V,output_m')
    assert tune.main(['--csv', str(csv)]) == 0
    assert 'laguerre_time_constant: 5.0' in capsys.readouterr().out
    csv.write_text('time_s,voltage_V,output_m\n0,0,0\n')
    assert tune.main(['--csv', str(csv)]) == 2
    assert 'step' in capsys.readouterr().err
