"""The simulated rigs: the figures the paper's rigs show, the API, refusals, disturbances."""

import dataclasses
import math

import numpy as np
import pytest

from sma_laguerre_control.core.control import LawStatus
from sma_laguerre_control.core.loop import ClosedLoop, profile
from sma_laguerre_control.experiments import characterization as ch
from sma_laguerre_control.plant import AntagonisticPair, MeasuredPlant, Sensor, SingleWire
from sma_laguerre_control.scenario.disturbances import load_disturbances
from sma_laguerre_control.scenario.rigs import load_rig

DT = 1e-3


@pytest.fixture(scope='module')
def figures():
    return ch.figures()


@pytest.mark.slow
def test_rig_a_at_3v_draws_about_0_4_a_and_strokes_about_4_2_mm(figures):
    assert 0.3 <= figures.current_at_3v <= 0.5
    assert 3.8e-3 <= figures.stroke_at_3v <= 5.5e-3
    assert figures.time_to_90_percent < 15.0  # "within seconds"


def test_stroke_saturates():
    rig = SingleWire(load_rig('single_wire'))
    record = ch.run_single_wire(ch.holds([3.0], 60.0), rig)
    late = record.displacement[-20_000:]
    assert late.max() - late.min() < 0.01 * late.mean()  # flat for the last 20 s
    wire = rig.wire.params
    bound = wire.length * (wire.max_transformation_strain * rig.wire.orientation(rig.load_stress)
                           + rig.load_stress * (1 / wire.modulus_martensite
                                                - 1 / wire.modulus_austenite))
    assert record.displacement.max() <= bound
    assert rig.austenite_fraction == 1.0


@pytest.mark.slow
def test_cooling_to_ten_percent_takes_10_to_40_s(figures):
    assert 10.0 <= figures.cooling_time_to_10_percent <= 40.0


@pytest.mark.slow
def test_hysteresis_from_above_is_larger_than_from_below(figures):
    assert figures.from_above > figures.from_below + 0.5e-3


@pytest.mark.slow
def test_return_point_memory(figures):
    assert figures.return_point_error < 0.02


@pytest.mark.slow
def test_breeze_lowers_stroke_without_making_the_rig_useless(figures):
    assert figures.stroke_in_breeze < 0.9 * figures.stroke_at_3v
    assert figures.stroke_in_breeze > 0.3 * figures.stroke_at_3v


@pytest.mark.slow
def test_rig_b_moves_both_ways_and_its_loop_is_pinched_with_a_bias(figures):
    assert figures.pair_right > 1e-3
    assert figures.pair_left < -1e-3
    assert figures.pair_zero_input_ratio < 0.4
    # The bias: the loop is not symmetric about zero.
    assert abs(figures.pair_max + figures.pair_min) > 0.05 * figures.pair_max


def test_new_wire_is_ambient_martensitic_at_rest():
    rig = SingleWire(load_rig('single_wire'))
    assert rig.temperature == rig.ambient_temperature == 25.0
    assert rig.austenite_fraction == 0.0
    assert rig.displacement == 0.0 and rig.current == 0.0
    assert rig.resistance == pytest.approx(8.0)  # the paper's 8 ohm at room temperature
    assert rig.step(0.0, DT) == pytest.approx(0.0, abs=1e-12)


def test_at_zero_volts_the_wire_relaxes_to_ambient():
    rig = SingleWire(load_rig('single_wire'))
    ch.run_single_wire(ch.holds([3.0, 0.0], 60.0), rig)
    assert rig.temperature == pytest.approx(25.0, abs=0.01)
    assert rig.austenite_fraction == 0.0
    assert abs(rig.displacement) < 1e-6
    rig.ambient_temperature = 30.0  # ambient drift is an input
    ch.run_single_wire(ch.holds([0.0], 60.0), rig)
    assert rig.temperature == pytest.approx(30.0, abs=0.01)


def test_energy_balance_closes_over_a_cycle():
    """
    Electrical energy in = convected + stored + latent, from the observable state.

    Checked at the end of the heating (where the latent heat is about 7 % of the energy in,
    so a wrong sign of it shows) and at the end of the cycle (where it nets to zero).
    """
    rig = SingleWire(load_rig('single_wire'))
    wire = rig.wire
    p = wire.params
    heat_capacity = p.mass * p.specific_heat
    electrical = convected = latent = 0.0
    start = rig.temperature
    heating = ch.holds([3.0], 15.0)
    voltages = np.concatenate([heating, ch.ramps([3.0, 1.5, 2.6, 0.0], 0.1),
                               ch.holds([0.0], 30.0)])
    checks = []
    for k, v in enumerate(voltages):
        before, fraction = rig.temperature, rig.austenite_fraction
        rig.step(float(v), DT)
        electrical += rig.power * DT
        convected += wire.convection * p.surface * (before - rig.ambient_temperature) * DT
        latent += p.mass * p.latent_heat * (rig.austenite_fraction - fraction)
        if k in (len(heating) - 1, len(voltages) - 1):
            stored = heat_capacity * (rig.temperature - start)
            checks.append((electrical, convected, stored, latent))
            print(f'energy: in {electrical:.4f} J, convected {convected:.4f} J, '
                  f'stored {stored:.4f} J, latent {latent:.4f} J')
    (e_heat, c_heat, s_heat, l_heat), (e_cycle, c_cycle, s_cycle, l_cycle) = checks
    assert l_heat > 0.05 * e_heat  # the transformation absorbed heat while heating
    assert c_heat + s_heat + l_heat == pytest.approx(e_heat, rel=0.01)
    assert c_cycle + s_cycle + l_cycle == pytest.approx(e_cycle, rel=0.01)


@pytest.mark.parametrize('voltage', [math.nan, -0.1, 3.01, math.inf])
def test_bad_voltage_is_refused_and_nothing_is_integrated(voltage):
    rig = SingleWire(load_rig('single_wire'))
    rig.step(2.0, DT)
    state = (rig.temperature, rig.displacement, rig.time)
    with pytest.raises(ValueError, match=r'voltage must lie in \[0, 3\] V'):
        rig.step(voltage, DT)
    assert (rig.temperature, rig.displacement, rig.time) == state
    pair = AntagonisticPair(load_rig('antagonistic'))
    with pytest.raises(ValueError, match='voltage_right'):
        pair.step(0.0, voltage, DT)


@pytest.mark.parametrize('dt', [0.0, -1e-3, math.nan, math.inf])
def test_bad_dt_is_refused(dt):
    with pytest.raises(ValueError, match='dt'):
        SingleWire(load_rig('single_wire')).step(1.0, dt)


def test_pair_api_and_wire_states():
    pair = AntagonisticPair(load_rig('antagonistic'))
    assert pair.displacement == 0.0
    for _ in range(5000):
        pair.step(0.0, 3.0, DT)
    assert pair.right.temperature > 60.0 and pair.left.temperature == pytest.approx(25.0)
    assert pair.right.current > 0.3 and pair.left.current == 0.0
    assert pair.right.stress > 0.0 and pair.left.stress > 0.0
    assert 0.0 <= pair.right.austenite_fraction <= 1.0
    assert 0.0 <= pair.left.oriented_fraction <= 1.0 - pair.left.austenite_fraction
    assert pair.displacement > 0.0  # towards the right wire


def test_disturbance_schedule_applies_breeze_in_its_interval():
    schedule = load_disturbances('air_blow')
    rig = SingleWire(load_rig('single_wire'))
    event = schedule.events[0]
    speeds = []
    for t in (0.0, event.start - 0.001, event.start, event.end - 0.001, event.end):
        schedule.apply(rig, t)
        speeds.append(rig.air_speed)
    assert speeds == [0.0, 0.0, event.air_speed, event.air_speed, 0.0]


def test_airflow_is_an_input_while_running():
    still, breezy = SingleWire(load_rig('single_wire')), SingleWire(load_rig('single_wire'))
    for k in range(20_000):
        if k == 10_000:
            breezy.air_speed = 0.15
        still.step(3.0, DT)
        breezy.step(3.0, DT)
    assert breezy.wire.convection > 1.3 * still.wire.convection
    assert breezy.temperature < still.temperature - 10.0


def test_sensor_adds_noise_quantisation_and_bias_and_truth_stays():
    rig = load_rig('single_wire')
    sensor = rig.make_sensor(seed=4)
    readings = np.array([sensor.measure(1e-3) for _ in range(20_000)])
    assert np.std(readings) == pytest.approx(rig.sensor['noise_std'], rel=0.05)
    assert np.mean(readings) == pytest.approx(1e-3, abs=1e-7)
    steps = readings / rig.sensor['resolution']
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    again = rig.make_sensor(seed=4)
    assert [again.measure(1e-3) for _ in range(5)] == list(readings[:5])
    biased = Sensor(bias=5e-6)
    assert biased.measure(1e-3) == pytest.approx(1.005e-3)
    with pytest.raises(ValueError, match='noise_std'):
        Sensor(noise_std=-1.0)


def test_rigs_refuse_the_wrong_kind_of_parameters():
    with pytest.raises(ValueError, match='single_wire'):
        SingleWire(load_rig('antagonistic'))
    with pytest.raises(ValueError, match='antagonistic'):
        AntagonisticPair(load_rig('single_wire'))


def measured_rig_a(thermal_expansion=None, seed=0):
    rig = load_rig('single_wire')
    if thermal_expansion is not None:
        rig = dataclasses.replace(
            rig, wire=dataclasses.replace(rig.wire, thermal_expansion=thermal_expansion))
    return MeasuredPlant(SingleWire(rig), rig.make_sensor(seed))


@pytest.mark.slow
def test_paper_defaults_track_a_step_on_rig_a():
    result = ClosedLoop(profile('paper')).run(measured_rig_a(), np.full(30_000, 2e-3))
    assert float(np.mean(result.output[-1000:])) == pytest.approx(2e-3, rel=0.02)


def test_thermal_expansion_deadlocks_the_start_as_documented():
    """With the data sheet's expansion, heating first lengthens the wire: a negative gain."""
    result = ClosedLoop(profile('paper')).run(measured_rig_a(thermal_expansion=1e-5),
                                              np.full(10_000, 2e-3))
    violated = (result.status & int(LawStatus.SIGN_VIOLATED)) != 0
    assert violated[-5000:].all()
    assert np.all(result.command[-5000:] == 0.0)  # held at 0 V: no excitation, no recovery
    assert abs(float(np.mean(result.output[-1000:]))) < 1e-4


def test_robust_profile_gets_past_the_thermal_expansion_start():
    """The projection keeps the model's gains positive while the wire lengthens before As."""
    result = ClosedLoop(profile('robust')).run(measured_rig_a(thermal_expansion=1e-5),
                                               np.full(30_000, 2e-3))
    assert float(np.mean(result.output[-1000:])) == pytest.approx(2e-3, rel=0.01)
    assert not ((result.status & int(LawStatus.SIGN_VIOLATED)) != 0).any()


@pytest.mark.slow
def test_robust_profile_recovers_from_one_glitched_measurement():
    """
    A single sample of 10 m (a bad cable): the robust loop tracks the next steps again.

    (The paper profile's identifier is left with huge weights of the wrong sign and the law
    at 0 V for good; the sample guard refuses such samples in the first place.)
    """
    from sma_laguerre_control import analysis
    from sma_laguerre_control.experiments import runs as ex

    class Glitch:
        def __init__(self, plant, at):
            self.plant, self.at, self.k = plant, at, 0

        def step(self, u, dt):
            y = self.plant.step(u, dt)
            self.k += 1
            return 10.0 if self.k == self.at else y

    spec = ex.Spec('glitch', 'A', duration=120.0)
    reference = ex.reference_of(spec)
    result = ClosedLoop(profile('robust')).run(Glitch(ex.make_plant(spec), 45_000), reference)
    rows = analysis.steps(result.time, reference, result.output)
    for step in rows[2:]:  # the steps after the one the glitch hit
        assert step.final == pytest.approx(step.reference, rel=0.01)
    assert np.all((result.command >= 0.0) & (result.command <= 3.0))
