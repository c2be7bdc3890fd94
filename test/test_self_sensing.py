"""Self-sensing on rig A: the calibration file, the estimate's accuracy, refusals."""

import math

import numpy as np
import pytest
from sma_laguerre_control.experiments import self_sensing as ss


@pytest.fixture(scope='module')
def calibration():
    # The default sweep (two 40 s triangles, 1 % noise, seed 0): 160k steps, under a second.
    return ss.calibrate()


@pytest.fixture(scope='module')
def evaluation(calibration):
    return ss.evaluate(calibration)  # 60 s of seeded random steps, seed 1


def test_the_calibration_round_trips_through_its_file(calibration, tmp_path):
    path = ss.save(calibration, tmp_path / 'calibration.yaml')
    text = path.read_text()
    assert 'unit: ohm' in text and 'made_by' in text and 'seed 0' in text
    loaded = ss.load(path)
    assert loaded == calibration
    r = np.linspace(5.5, 6.8, 50)
    assert np.array_equal(loaded.displacement(r), calibration.displacement(r))


def test_the_calibration_spans_the_stroke_on_one_branch(calibration):
    # Rig A's stroke is 4.27 mm, R falls from 6.6 to 5.7 ohm; one map fits both branches.
    assert calibration.stroke == pytest.approx(4.27e-3, abs=0.05e-3)
    assert calibration.resistance_high == pytest.approx(6.6, abs=0.01)
    assert calibration.resistance_low == pytest.approx(5.70, abs=0.01)
    assert abs(calibration.residual_heating - calibration.residual_cooling) < 10e-6


def test_the_estimate_follows_the_true_displacement(evaluation):
    # Measured here: noise-free RMS 0.014 mm, max 0.06 mm; 1 %: 0.05 / 0.2 mm; 3 %:
    # 0.14 / 0.5 mm. The bounds leave about a factor 2.
    by_noise = {a.noise: a for a in evaluation.accuracy}
    assert by_noise[0.0].rms_mm < 0.03 and by_noise[0.0].max_mm < 0.12
    assert by_noise[0.01].rms_mm < 0.1 and by_noise[0.01].max_mm < 0.4
    assert by_noise[0.03].rms_mm < 0.3 and by_noise[0.03].max_mm < 1.0
    assert by_noise[0.0].rms_pct < 1.0


def test_noise_increases_the_error(evaluation):
    rms = [a.rms_mm for a in evaluation.accuracy]
    assert [a.noise for a in evaluation.accuracy] == [0.0, 0.01, 0.03]
    assert rms[0] < rms[1] < rms[2]


def test_the_bounds_can_fail(calibration):
    # The check bites: a calibration with the wrong lead resistance misses by far.
    wrong = ss.Calibration(calibration.coefficients, calibration.resistance_low,
                           calibration.resistance_high, lead_resistance=1.0)
    result = ss.evaluate(wrong, voltages=ss.steps(3.0, duration=10.0, seed=3),
                         noise_levels=(0.0,))
    assert result.accuracy[0].max_mm > 0.5


@pytest.mark.parametrize('current', [0.0, -0.1, math.nan, math.inf])
def test_a_current_of_zero_or_not_a_number_is_refused(calibration, current):
    with pytest.raises(ValueError):
        ss.estimate(calibration, [1.0, 1.0, 1.0], [0.15, current, 0.15])


def test_a_voltage_that_is_not_a_number_and_mismatched_lengths_are_refused(calibration):
    with pytest.raises(ValueError, match='finite'):
        ss.estimate(calibration, [1.0, math.nan], [0.1, 0.1])
    with pytest.raises(ValueError, match='one length'):
        ss.estimate(calibration, [1.0, 1.0], [0.1])


def test_a_broken_calibration_is_refused(calibration, tmp_path):
    with pytest.raises(ValueError, match='monotone'):
        ss.Calibration((0.0, 1e-3), 5.7, 6.6, 1.4)  # displacement rising with R
    with pytest.raises(ValueError):
        ss.Calibration((0.0, -1e-3), 6.6, 5.7, 1.4)
    path = tmp_path / 'other.yaml'
    path.write_text('kind: rig\n')
    with pytest.raises(ValueError, match='not a'):
        ss.load(path)


def test_the_low_pass_is_a_causal_moving_average():
    values = np.arange(6, dtype=float)
    assert np.allclose(ss.low_pass(values, 3), [0.0, 0.5, 1.0, 2.0, 3.0, 4.0])


def test_the_shipped_calibration_is_what_calibrate_makes(calibration):
    from sma_laguerre_control.resources import package_directory
    folder = package_directory('sim', 'self_sensing/single_wire.yaml')
    shipped = ss.load(folder / 'self_sensing' / 'single_wire.yaml')
    # `python -m ...experiments.self_sensing` writes it. The fit is a least-squares solve:
    # another CPU's BLAS kernel moves its last digits (seen: 1e-15 relative), a stale file or
    # a changed calibration moves them by far more.
    import dataclasses
    for field in dataclasses.fields(ss.Calibration):
        got, made = getattr(shipped, field.name), getattr(calibration, field.name)
        if isinstance(made, float) or (isinstance(made, tuple) and made and isinstance(
                made[0], float)):
            assert got == pytest.approx(made, rel=1e-9, abs=1e-15, nan_ok=True), field.name
        else:
            assert got == made, field.name


def test_the_sample_by_sample_estimate_is_the_offline_one(calibration):
    rig = ss.SingleWire(ss.load_rig('single_wire'))
    record = ss.record(rig, ss.steps(rig.supply_limit, duration=15.0, seed=3))
    v, i = record.measured(0.01, seed=4)
    offline = ss.estimate(calibration, v, i)
    sensor = ss.SelfSensor(calibration)
    sensor.RESUM = 1000  # renew the running sum often in this run too
    online = np.array([sensor.update(a, b) for a, b in zip(v, i)])
    np.testing.assert_allclose(online, offline, rtol=0, atol=1e-12)
    assert sensor.resistance == pytest.approx(v[-1] / i[-1] - calibration.lead_resistance)


def test_without_a_current_the_estimate_is_held_and_r_is_not_a_number(calibration):
    sensor = ss.SelfSensor(calibration)
    assert math.isnan(sensor.update(0.0, 0.0))  # nothing measured yet
    held = sensor.update(0.3, 0.3 / 8.0)
    for voltage, current in ((0.0, 0.0), (math.nan, 0.1), (1.0, math.inf), (0.3, 1e-5)):
        assert sensor.update(voltage, current) == held and math.isnan(sensor.resistance)
    assert sensor.update(0.3, 0.3 / 8.0) == pytest.approx(held)
