"""The safety layer (safety/): the thermal estimate against the simulated wire, and the trips."""

import functools
import math
import tracemalloc

import numpy as np
import pytest
from sma_laguerre_control.safety import (EnergyWindow, SafetyLayer, SafetyLimits,
                                         ThermalEstimate, ThermalModel)
from sma_laguerre_control.scenario.rigs import load_rig

DT = 1e-3
RIG_A = load_rig('single_wire')
MODEL = ThermalModel.of_wire(RIG_A.wire)
LIMITS = SafetyLimits()

OPEN_LOOP = ((2.0, 15.0), (3.0, 15.0), (0.0, 10.0), (2.4, 10.0), (1.5, 10.0), (3.0, 10.0),
             (0.0, 15.0))
"""(volts, seconds) on rig A: through the transformation, the 3 V plateau (full austenite),
cooling back through the forward transformation, minor loops."""


@functools.lru_cache(maxsize=2)
def open_loop(current_measured=True):
    """Return (true, estimated) temperatures of rig A over OPEN_LOOP, and the resistances."""
    rig = RIG_A.build()  # plant.rigs.SingleWire
    estimate = ThermalEstimate(MODEL, RIG_A.ambient.temperature)
    true, estimated, resistance, model_resistance = [], [], [], []
    for volts, seconds in OPEN_LOOP:
        for _ in range(int(round(seconds / DT))):
            rig.apply((volts,), DT)
            current = rig.current if current_measured else math.nan  # what a sensor reads
            estimated.append(estimate.step(MODEL.power(volts, current), DT))
            true.append(rig.temperature)  # only to compare: the estimate never sees it
            resistance.append(MODEL.resistance(volts, current))
            model_resistance.append(rig.wire.resistance)
    return (np.array(true), np.array(estimated), np.array(resistance),
            np.array(model_resistance))


def test_the_estimate_follows_the_simulated_wire_on_rig_a():
    """
    From the measured V and I: within 7 K everywhere, 2 K rms, and never below it above 80 C.

    The estimate counts half the latent heat on heating (it leads while the wire transforms:
    the largest error, +6.6 K near 90 degC) and all of it on cooling, so that it errs on the
    hot side; at the 3 V plateau, above Af, both settle at 108 degC.
    """
    true, estimated, _, _ = open_loop()
    error = estimated - true
    hot = true > 80.0
    print(f'rig A open loop: error {error.min():+.2f} .. {error.max():+.2f} K, rms '
          f'{np.sqrt(np.mean(error ** 2)):.2f} K; above 80 degC {error[hot].min():+.2f} .. '
          f'{error[hot].max():+.2f} K; peaks: true {true.max():.2f}, estimated '
          f'{estimated.max():.2f} degC')
    assert np.abs(error).max() < 7.0
    assert np.sqrt(np.mean(error ** 2)) < 2.0
    assert error[hot].min() >= 0.0  # conservative where the limit is
    assert true.max() > 105.0 and abs(estimated.max() - true.max()) < 0.5
    # a runaway of 3 V settles above the limit: the limit can trip
    assert MODEL.steady_temperature(MODEL.power(3.0, 0.41), 25.0) > LIMITS.temperature_limit


def test_from_the_voltage_alone_the_estimate_is_higher_never_lower_where_it_matters():
    """Without a current sensor the power is taken at the resistance that draws the most."""
    true, estimated, resistance, _ = open_loop(current_measured=False)
    error = estimated - true
    hot = true > 80.0
    print(f'rig A, V only: error {error.min():+.2f} .. {error.max():+.2f} K; above 80 degC '
          f'{error[hot].min():+.2f} K at least')
    assert error[hot].min() >= 0.0 and np.abs(error).max() < 13.0
    assert np.all(np.isnan(resistance))  # no current measured: no resistance


def test_the_resistance_indicates_the_phase_not_the_temperature():
    """R = V / I - R_lead is the wire's: from 6.6 ohm (martensite) down as it contracts."""
    true, _, resistance, model_resistance = open_loop()
    measured = ~np.isnan(resistance)
    np.testing.assert_allclose(resistance[measured], model_resistance[measured], rtol=1e-9)
    assert np.all(resistance[measured] >= MODEL.resistance_low - 1e-9)
    assert np.all(resistance[measured] <= MODEL.resistance_high + 1e-9)
    plateau = resistance[measured & (true > 100.0)]
    cold = resistance[measured & (true < 60.0)]
    assert plateau.max() < 6.0 < 6.5 < cold[:100].min()  # austenite, contracted / martensite
    assert np.ptp(plateau) < 0.01  # 100 to 108 degC, fully austenite: R says nothing of T


@pytest.mark.parametrize('rig_name, command', [('single_wire', (3.0,)),
                                               ('antagonistic', (0.0, 3.0)),
                                               ('antagonistic', (3.0, 3.0))])
def test_a_runaway_command_trips_and_holds_the_simulated_wire_below_the_limit(rig_name,
                                                                              command):
    """3 V for ever (a controller gone wrong): the wire cycles below 100 degC, never above."""
    rig_file = load_rig(rig_name)
    rig = rig_file.build()
    wires = [rig.wire] if rig.channels == 1 else [rig.left, rig.right]
    names = ('wire',) if rig.channels == 1 else ('left', 'right')
    layer = SafetyLayer(ThermalModel.of_wire(rig_file.wire), LIMITS, names, 25.0, armed=True)
    currents = [0.0] * len(wires)
    true, applied = [], []
    for _ in range(30_000):
        safe = layer.apply(command, DT, None, currents)
        applied.append(list(safe))
        rig.apply(safe, DT)
        for i, wire in enumerate(wires):
            currents[i] = wire.current
        true.append([wire.temperature for wire in wires])
    true, applied = np.array(true), np.array(applied)
    driven = np.array(command) > 0.0
    first = int(np.argmax(applied[:, driven][:, 0] == 0.0))
    print(f'{rig_name} {command}: first trip after {first * DT:.2f} s, {layer.trips} trips in '
          f'30 s, true peak {true.max():.4f} degC (limit {LIMITS.temperature_limit:g})')
    assert true.max() < LIMITS.temperature_limit
    assert 5.0 < first * DT < 10.0
    assert layer.trips == layer.over_temperature_trips >= 4 and layer.energy_trips == 0
    assert set(np.unique(applied[first:, driven])) == {0.0, 3.0}  # cut, and back after cooling
    # cycling between the limit and the release temperature (once the estimate has caught up)
    assert true[20_000:, driven].min() > LIMITS.release_temperature - 0.5
    assert np.all(applied[:, ~driven] == 0.0)
    assert layer.tripped or layer.reason == ''
    assert all('reaches the limit 100 degC' in e.reason for e in layer.events if e.tripped)


def heat(layer, volts, samples):
    """Apply a voltage command for some samples (the power from the voltage alone)."""
    out = []
    for _ in range(samples):
        out.append(layer.apply((volts,), DT)[0])
    return np.array(out)


def test_over_temperature_cuts_the_voltage_until_below_the_hysteresis():
    limits = SafetyLimits(temperature_limit=60.0, temperature_hysteresis=15.0)
    layer = SafetyLayer(MODEL, limits, ('wire',), 25.0, armed=True)
    temperatures, out = [], []
    for _ in range(8000):
        out.append(layer.apply((3.0,), DT)[0])
        temperatures.append(layer.estimates[0].temperature)
    out, temperatures = np.array(out), np.array(temperatures)
    cut = int(np.argmax(out == 0.0))
    back = cut + int(np.argmax(out[cut:] == 3.0))
    assert 0 < cut < back < out.size
    rise = temperatures[cut] - temperatures[cut - 1]
    assert temperatures[cut - 1] < 60.0 <= temperatures[cut] + rise + 1e-12  # one period ahead
    assert np.all(temperatures[cut:back] >= 45.0)  # 0 V all the way down to 60 - 15
    assert temperatures[back] < 45.0 <= temperatures[back - 1]
    assert 0.5 < (back - cut) * DT < 5.0
    kinds = [(e.kind, e.tripped) for e in layer.events]
    assert kinds[:2] == [('over-temperature', True), ('over-temperature', False)]
    first = layer.events[0]
    assert first.channel == 'wire' and first.time == pytest.approx(cut * DT)  # the cut's start
    assert 'wire: estimated temperature' in first.reason and '60 degC' in first.reason
    assert '45 degC' in first.reason  # says when it comes back
    assert layer.over_temperature_trips == layer.trips == sum(1 for e in layer.events
                                                              if e.tripped)


def test_wires_of_their_own_model_each_follow_theirs_and_trip_alone():
    """One model per wire (a hand whose fingers differ): each estimate runs on its own model."""
    from dataclasses import replace
    thin = replace(MODEL, heat_capacity=MODEL.heat_capacity * 0.5)  # heats twice as fast
    limits = SafetyLimits(temperature_limit=60.0, temperature_hysteresis=15.0)
    layer = SafetyLayer([MODEL, thin], limits, ('index_left', 'index_right'), 25.0, armed=True)
    alone = SafetyLayer(MODEL, limits, ('wire',), 25.0, armed=True)
    alone_thin = SafetyLayer(thin, limits, ('wire',), 25.0, armed=True)
    for _ in range(3000):
        both = layer.apply((2.0, 2.0), DT)
        assert both[0] == alone.apply((2.0,), DT)[0]
        assert both[1] == alone_thin.apply((2.0,), DT)[0]
    assert layer.estimates[0].temperature == alone.estimates[0].temperature
    assert layer.estimates[1].temperature == alone_thin.estimates[0].temperature
    assert layer.hot == [False, True]  # the thin wire tripped, the other goes on
    assert layer.events[0].channel == 'index_right'
    with pytest.raises(ValueError, match='one per wire'):
        SafetyLayer([MODEL, thin], limits, ('wire',), 25.0)


def test_the_reason_holds_while_the_trip_does_and_is_counted_once():
    limits = SafetyLimits(temperature_limit=60.0, temperature_hysteresis=15.0)
    layer = SafetyLayer(MODEL, limits, ('wire',), 25.0, armed=True)
    while not layer.tripped:
        layer.apply((3.0,), DT)
    reason = layer.reason
    for _ in range(200):  # 0.2 s tripped: one trip, one reason, no new event
        assert layer.apply((3.0,), DT)[0] == 0.0
        assert layer.reason == reason and layer.trips == 1 and layer.event_count == 1
    assert layer.last_trip == reason


def test_the_energy_window_trips_and_releases_at_half_the_limit():
    """2 J per 4 s at about 1 W: cut near 2 s; back once the window holds 1 J (near 5 s)."""
    limits = SafetyLimits(temperature_limit=300.0, energy_limit=2.0, energy_window=4.0)
    layer = SafetyLayer(MODEL, limits, ('wire',), 25.0, armed=True)
    power = MODEL.power(3.0)
    out = heat(layer, 3.0, 7000)
    cut = int(np.argmax(out == 0.0))
    back = cut + int(np.argmax(out[cut:] == 3.0))
    width = limits.energy_window / 100  # the window's resolution: one bin
    assert cut * DT == pytest.approx(2.0 / power, abs=2 * DT)
    assert back * DT == pytest.approx(cut * DT + 4.0 - 1.0 / power, abs=width + 2 * DT)
    assert layer.energy_trips == 2 and layer.over_temperature_trips == 0  # 1 J refills in 1 s
    energy_trip = next(e for e in layer.events if e.tripped)
    assert energy_trip.kind == 'energy' and 'in the last 4 s reached the limit 2 J' in (
        energy_trip.reason)


def test_the_energy_window_slides():
    window = EnergyWindow(1.0, bins=10)
    for _ in range(1000):
        total = window.add(1e-3, DT)  # 1 W for 1 s
    assert total == pytest.approx(1.0, abs=1e-9)
    for _ in range(500):
        total = window.add(0.0, DT)
    assert total == pytest.approx(0.5, abs=0.1 + 1e-9)  # within a bin
    for _ in range(600):
        total = window.add(0.0, DT)
    assert total == 0.0
    assert window.add(5.0, 2.0) == 5.0  # a period longer than the window: only itself


def test_disarmed_is_zero_volts_whatever_is_commanded():
    layer = SafetyLayer(MODEL, LIMITS, ('left', 'right'), 25.0)  # disarmed: the default
    assert not layer.armed
    for command in ((3.0, 3.0), (1.0, 0.0), (48.0, math.nan)):
        assert layer.apply(command, DT) == [0.0, 0.0]
    assert layer.arm() == (True, 'armed: the commands reach the wires')
    assert layer.apply((1.5, 2.5), DT) == [1.5, 2.5]
    assert layer.disarm() == 'disarmed: 0 V on every wire'
    assert layer.apply((1.5, 2.5), DT) == [0.0, 0.0]
    assert 'already' in layer.disarm()


def test_arming_is_refused_while_a_trip_holds():
    limits = SafetyLimits(temperature_limit=60.0, temperature_hysteresis=15.0)
    layer = SafetyLayer(MODEL, limits, ('wire',), 25.0, armed=True)
    while not layer.tripped:
        layer.apply((3.0,), DT)
    ok, message = layer.arm()
    assert ok and 'already' in message and 'trip holds' in message
    layer.disarm()
    ok, message = layer.arm()
    assert not ok and 'refused' in message and 'still disarmed' in message
    assert 'estimated temperature' in message
    while layer.tripped:
        layer.apply((3.0,), DT)  # disarmed: 0 V, it cools
    assert layer.arm()[0] and layer.apply((3.0,), DT) == [3.0]


def test_a_command_passes_to_the_bit_and_the_voltage_limit_clamps():
    layer = SafetyLayer(MODEL, SafetyLimits(voltage_limit=2.5), ('wire',), 25.0, armed=True)
    rng = np.random.default_rng(1)
    for value in rng.uniform(0.0, 2.5, 1000).tolist() + [0.0, 2.5, 1e-300]:
        out = layer.apply((value,), 1e-4)[0]
        assert out == value and math.copysign(1.0, out) == 1.0
    assert layer.limited == 0 and layer.trips == 0
    assert math.copysign(1.0, layer.apply((-0.0,), DT)[0]) == -1.0  # unchanged, to the bit
    for value, expected in ((2.6, 2.5), (math.inf, 2.5), (-1.0, 0.0), (math.nan, 0.0),
                            (-math.inf, 0.0)):
        assert layer.apply((value,), DT) == [expected], value
    assert layer.limited == 5


def test_apply_allocates_no_list_per_call():
    layer = SafetyLayer(MODEL, LIMITS, ('left', 'right'), 25.0, armed=True)
    commands, currents = [1.0, 2.0], [0.1, 0.2]
    first = layer.apply(commands, DT, None, currents)
    for _ in range(100):
        layer.apply(commands, DT, None, currents)
    tracemalloc.start()
    try:
        for _ in range(2000):
            assert layer.apply(commands, DT, None, currents) is first
        current, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert current < 1000 and peak < 4000, (current, peak)


def test_a_bad_measurement_falls_back_to_what_was_applied():
    layer = SafetyLayer(MODEL, LIMITS, ('wire',), 25.0, armed=True)
    layer.apply((2.0,), DT)
    layer.apply((2.0,), DT, [math.nan], [math.nan])  # neither V nor I: 2 V from V alone
    assert layer.power[0] == pytest.approx(MODEL.power(2.0))
    layer.apply((2.0,), DT, [2.0], [-0.5])  # a current of the wrong sign: no negative power
    assert layer.power[0] == 0.0


@pytest.mark.parametrize('limits, words', [
    (SafetyLimits(temperature_limit=math.nan), 'temperature_limit must be a finite number'),
    (SafetyLimits(temperature_hysteresis=0.0), 'temperature_hysteresis must be positive'),
    (SafetyLimits(energy_limit=-1.0), 'energy_limit must be positive'),
    (SafetyLimits(energy_window=0.0), 'energy_window must be positive'),
    (SafetyLimits(voltage_limit=-0.1), 'voltage_limit must be >= 0 V'),
    (SafetyLimits(voltage_limit=math.inf), 'voltage_limit must be a finite number'),
    (SafetyLimits(temperature_limit=40.0, temperature_hysteresis=20.0),
     'must lie below temperature_limit - temperature_hysteresis (20 degC)'),
])
def test_bad_limits_are_refused_with_the_reason(limits, words):
    with pytest.raises(ValueError, match=words.replace('(', r'\(').replace(')', r'\)')):
        SafetyLayer(MODEL, limits, ('wire',), 25.0)


def test_bad_models_and_calls_are_refused():
    from dataclasses import replace
    with pytest.raises(ValueError, match='heat_capacity must be a positive number'):
        replace(MODEL, heat_capacity=0.0)
    with pytest.raises(ValueError, match='Mf < Ms <= As < Af'):
        replace(MODEL, austenite_finish=50.0)
    with pytest.raises(ValueError, match='loses no heat'):
        replace(MODEL, natural_convection=0.0, radiation=0.0)
    with pytest.raises(ValueError, match='heating_share must lie in'):
        ThermalModel.of_wire(RIG_A.wire, heating_share=1.5)
    with pytest.raises(ValueError, match='at least one channel'):
        SafetyLayer(MODEL, LIMITS, (), 25.0)
    layer = SafetyLayer(MODEL, LIMITS, ('wire',), 25.0, armed=True)
    for dt in (0.0, -1e-3, math.nan, math.inf):
        with pytest.raises(ValueError, match='dt must be a positive number'):
            layer.apply((1.0,), dt)
    with pytest.raises(ValueError, match='1 command'):
        layer.apply((1.0, 1.0), DT)
    with pytest.raises(ValueError, match='ambient temperature'):
        layer.ambient = 95.0  # above 100 - 10: a trip could never end
    with pytest.raises(ValueError, match='window must be a positive'):
        EnergyWindow(0.0)
    assert layer.ambient == 25.0


# The demo's protocol, offline: seconds (not in make check) --------------------------------
def demo_run(rig_name, profile):
    """Run the demo's protocol offline through a default SafetyLayer; return the figures."""
    from sma_laguerre_control.core import sample_guard
    from sma_laguerre_control.core.loop import ClosedLoop
    from sma_laguerre_control.experiments.runs import make_plant, reference_of, Spec
    shape = {} if rig_name == 'single_wire' else {'scale': 0.5, 'offset': -0.00095}
    spec = Spec('safety', 'demo', rig=rig_name, profile=profile, **shape)  # config/ and demo
    rig_file = load_rig(rig_name)
    plant = make_plant(spec, rig_file)
    rig = plant.rig
    wires = [rig.wire] if rig.channels == 1 else [rig.left, rig.right]
    names = ('wire',) if rig.channels == 1 else ('left', 'right')
    layer = SafetyLayer(ThermalModel.of_wire(rig_file.wire), LIMITS, names, 25.0, armed=True)
    loop = ClosedLoop(spec.loop_settings(rig_file), DT, sample_guard.for_rig(rig_file.kind))
    currents = [0.0] * len(wires)
    changed = 0
    true_peak = estimated_peak = energy_peak = 0.0
    for reference in reference_of(spec):
        command = rig.split(loop.command)
        safe = layer.apply(command, DT, None, currents)
        changed += list(safe) != list(command)
        x = rig.apply(safe, DT)
        for i, wire in enumerate(wires):
            currents[i] = wire.current
        loop.step(plant.sensor.measure(x), float(reference))
        true_peak = max(true_peak, *(wire.temperature for wire in wires))
        estimated_peak = max(estimated_peak, *layer.temperatures)
        energy_peak = max(energy_peak, *layer.energies)
    print(f'{rig_name}, {profile} profile, the demo protocol: true peak {true_peak:.2f} degC, '
          f'estimated {estimated_peak:.2f} degC, at most {energy_peak:.2f} J in '
          f'{LIMITS.energy_window:g} s; {layer.trips} trips, {changed} commands changed')
    return layer, changed, true_peak, estimated_peak, energy_peak


@pytest.mark.slow
@pytest.mark.parametrize('rig_name', ['single_wire', 'antagonistic'])
def test_the_defaults_never_trip_under_the_demo_protocol(rig_name):
    """The shipped rigs under `make demo` (robust profile): every command passes unchanged."""
    layer, changed, _, estimated_peak, energy_peak = demo_run(rig_name, 'robust')
    assert layer.trips == 0 and changed == 0 and layer.limited == 0
    assert estimated_peak < LIMITS.temperature_limit - 8.0
    assert energy_peak < 0.8 * LIMITS.energy_limit


@pytest.mark.slow
def test_the_paper_profile_on_rig_b_is_a_runaway_that_trips():
    """The paper profile does not track on rig B (README): pinned at -3 V, its wire is cut."""
    layer, changed, true_peak, _, _ = demo_run('antagonistic', 'paper')
    assert layer.over_temperature_trips > 10 and changed > 0
    assert true_peak < LIMITS.temperature_limit  # without the layer: 106 degC for 220 s
