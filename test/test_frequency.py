"""The frequency response: the sine and chirp fits, the chirp profile, the sweep's experiment."""

import json
import math

import numpy as np
import pytest
from sma_laguerre_control import analysis
from sma_laguerre_control.cli import sweep
from sma_laguerre_control.experiments import runs as ex
from sma_laguerre_control.scenario.files import ScenarioError
from sma_laguerre_control.scenario.references import load_reference, ReferenceProfile
import yaml

DT = 1e-3


def first_order(tau: float, frequency: float) -> tuple[float, float]:
    """Return the amplitude ratio and phase lag (deg) of 1 / (1 + s tau) at ``frequency``."""
    w = 2.0 * math.pi * frequency
    return 1.0 / math.sqrt(1.0 + (w * tau) ** 2), math.degrees(math.atan(w * tau))


def lag_filter(reference: np.ndarray, tau: float, start: float) -> np.ndarray:
    """Simulate y' = (r - y) / tau from y = start (exact for r held over each sample)."""
    a = math.exp(-DT / tau)
    output = np.empty_like(reference)
    y = start
    for k, r in enumerate(reference.tolist()):
        output[k] = y
        y = a * y + (1.0 - a) * r
    return output


def test_the_sine_fit_reads_a_first_order_lag_through_noise_and_a_transient():
    tau, f = 2.0, 0.05
    ratio, lag = first_order(tau, f)
    t = np.arange(1, 200_001) * DT
    w = 2.0 * math.pi * f
    reference = 2e-3 + 1e-3 * np.sin(w * t)
    # the steady response, a start from rest that decays with tau, and 20 um of sensor noise
    output = (2e-3 + 1e-3 * ratio * np.sin(w * t - math.radians(lag))
              - 2e-3 * np.exp(-t / tau) + np.random.default_rng(1).normal(0.0, 20e-6, t.size))
    q = analysis.sine_response(t, reference, output, f, settle=30.0)
    assert q.amplitude_ratio == pytest.approx(ratio, rel=0.005)
    assert q.phase_lag_deg == pytest.approx(lag, abs=0.3)
    assert q.mean_shift_m == pytest.approx(0.0, abs=2e-6)
    assert q.periods == 8 and q.start_s == pytest.approx(30.0 + DT)  # (200 - 30) s / 20 s
    assert q.decibels == pytest.approx(20.0 * math.log10(ratio), abs=0.05)
    # without leaving the start out, the transient biases the fit: the settling matters
    early = analysis.sine_response(t[:60_000], reference[:60_000], output[:60_000], f, 0.0)
    assert abs(early.mean_shift_m) > 1e-5


def test_a_leading_output_has_a_negative_lag_and_harmonics_are_distortion_not_gain():
    f = 0.1
    t = np.arange(100_000) * DT
    phase = 2.0 * math.pi * f * t
    reference = np.sin(phase)
    output = 0.5 * np.sin(phase + math.radians(30.0)) + 0.1 * np.sin(3 * phase) + 0.2
    q = analysis.sine_response(t, reference, output, f, settle=0.0)
    assert q.amplitude_ratio == pytest.approx(0.5, rel=1e-6)
    assert q.phase_lag_deg == pytest.approx(-30.0, abs=1e-4)
    assert q.mean_shift_m == pytest.approx(0.2, abs=1e-9)
    assert q.distortion == pytest.approx(0.1 / 0.5, rel=1e-4)  # the RMS ratio of 0.1 to 0.5
    # a lag beyond 180 deg wraps to (-180, 180]
    late = analysis.sine_response(t, reference, np.sin(phase - math.radians(200.0)), f, 0.0)
    assert late.phase_lag_deg == pytest.approx(-160.0, abs=1e-4)


def test_the_sine_fit_refuses_what_it_cannot_fit():
    t = np.arange(10_000) * DT
    reference = np.sin(2.0 * math.pi * 0.2 * t)
    with pytest.raises(ValueError, match='no whole period'):
        analysis.sine_response(t, reference, reference, 0.2, settle=6.0)  # 4 s left, 5 s period
    with pytest.raises(ValueError, match='amplitude 0'):
        analysis.sine_response(t, np.zeros_like(t), reference, 0.2)
    with pytest.raises(ValueError, match='equal length'):
        analysis.sine_response(t, reference[:-1], reference, 0.2)
    with pytest.raises(ValueError, match='frequency'):
        analysis.sine_response(t, reference, reference, 0.0)


@pytest.mark.slow
def test_the_chirp_estimate_follows_a_first_order_system():
    chirp = load_reference('chirp')
    tau = 1.6  # the corner, 1 / (2 pi tau) = 0.0995 Hz, inside the sweep
    t = np.arange(int(chirp.duration / DT)) * DT
    phase = np.array([chirp.phase(x) for x in t])
    reference = np.array([chirp.value(x) for x in t])
    output = lag_filter(reference, tau, start=0.0)  # from rest: the settling leaves that out
    points = analysis.chirp_response(t, reference, output, phase, settle=ex.SETTLE)
    frequencies = [q.frequency_hz for q in points]
    assert frequencies == sorted(frequencies) and len(points) >= 30
    assert frequencies[0] < 0.014 and frequencies[-1] > 0.19  # the first cycle after 20 s
    assert points[0].start_s >= ex.SETTLE and points[-1].end_s <= chirp.duration + DT
    for q in points:  # the sweep within a cycle costs up to 0.7 % in ratio here
        ratio, lag = first_order(tau, q.frequency_hz)
        assert q.amplitude_ratio == pytest.approx(ratio, rel=0.01), q.frequency_hz
        assert q.phase_lag_deg == pytest.approx(lag, abs=0.5), q.frequency_hz
        assert q.periods == 1
    assert analysis.bandwidth(points) == pytest.approx(1.0 / (2.0 * math.pi * tau), rel=0.02)
    ratio, lag = analysis.interpolate(points, 0.05)
    assert (ratio, lag) == pytest.approx(first_order(tau, 0.05), rel=0.01)
    assert analysis.interpolate(points, 0.005) is None
    # two cycles a window: half the points
    assert len(analysis.chirp_response(t, reference, output, phase, ex.SETTLE, cycles=2)) in (
        len(points) // 2, len(points) // 2 + 1)


def test_the_chirp_estimate_refuses_a_phase_that_does_not_increase():
    t = np.arange(1000) * DT
    with pytest.raises(ValueError, match='phase must increase'):
        analysis.chirp_response(t, np.sin(-t), np.sin(-t), -t)


def response(frequency, ratio):
    return analysis.Response(frequency, ratio, 0.0, 0.0, 0.0, 1, 0.0, 1.0)


def test_the_bandwidth_is_where_the_ratio_first_falls_below_half_power():
    # 0 dB at 0.1 Hz, -6 dB at 0.2 Hz: -3.01 dB at about half way in log frequency
    points = [response(0.2, 10 ** (-6 / 20)), response(0.05, 1.2), response(0.1, 1.0)]
    band = analysis.bandwidth(points)
    assert band == pytest.approx(10 ** (math.log10(0.1) + 3.0103 / 6 * math.log10(2)), rel=1e-4)
    assert analysis.bandwidth(points[1:]) is None  # never below: above the highest tested
    assert analysis.bandwidth([response(0.01, 0.5), response(0.1, 0.4)]) == 0.01
    assert analysis.bandwidth([]) is None
    # the first crossing, not a later one after a resonance
    assert analysis.bandwidth([response(0.1, 1.0), response(0.2, 0.5), response(0.3, 0.8),
                               response(0.4, 0.1)]) < 0.2


def test_the_chirp_profile_is_continuous_and_sweeps_from_f0_to_f1():
    chirp = load_reference('chirp')
    f0, f1, sweep_s = chirp.start_frequency, chirp.end_frequency, chirp.duration
    assert (f0, f1) == (0.01, 0.2) and chirp.profile == 'chirp'
    assert 0.0 < chirp.offset - chirp.amplitude and chirp.offset + chirp.amplitude < 4.2e-3
    assert chirp.frequency(0.0) == pytest.approx(f0) and chirp.frequency(sweep_s) == \
        pytest.approx(f1)
    assert chirp.frequency(-5.0) == f0 and chirp.frequency(sweep_s + 50.0) == f1
    assert chirp.frequency(sweep_s / 2) == pytest.approx(math.sqrt(f0 * f1))  # logarithmic
    assert chirp.phase(0.0) == 0.0 and chirp.value(0.0) == chirp.offset
    # the phase's slope is 2 pi f everywhere, across the start and the end of the sweep too
    h = 1e-4
    for x in (-1.0, 0.0, 1.0, 123.4, sweep_s / 2, sweep_s - 1e-3, sweep_s, sweep_s + 7.0):
        slope = (chirp.phase(x + h) - chirp.phase(x - h)) / (2 * h)
        assert slope == pytest.approx(2 * math.pi * chirp.frequency(x), rel=1e-3), x
    t = np.arange(0.0, sweep_s + 20.0, DT)
    values = np.array([chirp.value(x) for x in t])
    assert np.max(np.abs(np.diff(values))) < 2 * math.pi * f1 * chirp.amplitude * DT * 1.01
    # 38 cycles: f0 T (k - 1) / ln k with k = 20
    cycles = chirp.phase(sweep_s) / (2 * math.pi)
    assert cycles == pytest.approx(f0 * sweep_s * 19 / math.log(20))
    shifted = chirp.scaled(0.5, -0.95e-3)
    assert shifted.profile == 'chirp' and shifted.duration == sweep_s
    for x in (0.0, 33.3, 500.0):
        assert shifted.value(x) == pytest.approx(0.5 * chirp.value(x) - 0.95e-3)
        assert shifted.phase(x) == chirp.phase(x)
    with pytest.raises(ValueError, match='no phase'):
        load_reference('variable_steps').phase(1.0)
    with pytest.raises(ScenarioError, match='start_frequency != end_frequency'):
        ReferenceProfile('chirp', start_frequency=0.1, end_frequency=0.1, sweep_duration=10.0)


CHIRP = {'profile': 'chirp', 'amplitude': 1e-3, 'offset': 2e-3, 'start_frequency': 0.01,
         'end_frequency': 0.2, 'sweep_duration': 600.0}


@pytest.mark.parametrize('change, message', [
    ({'end_frequency': 0.01}, 'both 0.01 Hz: a chirp sweeps between two frequencies'),
    ({'sweep_duration': None}, 'missing key sweep_duration'),
    ({'start_frequency': 1e3}, r'start_frequency = 1000.0 Hz is out of range \[0.0001, 100\]'),
    ({'end_frequency': 0.0}, r'end_frequency = 0.0 Hz is out of range'),
    ({'sweep_duration': -1.0}, r'sweep_duration = -1.0 s is out of range'),
    ({'amplitude': 0.5}, r'amplitude = 0.5 m is out of range'),
    ({'period': 10.0}, "unknown key 'period' for a chirp profile"),
    ({'start_frequency': '0.01 Hz'}, 'start_frequency must be a finite number'),
])
def test_a_broken_chirp_file_is_refused_with_what_and_why(tmp_path, change, message):
    document = {'kind': 'reference', 'source': 'test', **CHIRP, **change}
    document = {k: v for k, v in document.items() if v is not None}
    path = tmp_path / 'chirp.yaml'
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(ScenarioError, match=message) as error:
        load_reference(path)
    assert str(path) in str(error.value)


def test_a_spec_runs_the_sine_at_its_frequency():
    spec = ex.Spec('x', 'x', reference='sine', frequency=0.05, duration=30.0)
    shape = ex.reference_shape(spec)
    assert shape.period == pytest.approx(20.0) and shape.frequency(0.0) == 0.05
    reference = ex.reference_of(spec)
    assert reference.shape == (30_000,)
    assert reference[5000] == pytest.approx(shape.offset + shape.amplitude)  # a quarter period
    assert ex.reference_shape(ex.Spec('x', 'x', reference='sine')).period == \
        load_reference('sine').period
    with pytest.raises(ValueError, match='for a sine profile'):
        ex.reference_shape(ex.Spec('x', 'x', frequency=0.1))  # the variable steps
    with pytest.raises(ValueError, match='> 0 Hz'):
        ex.reference_shape(ex.Spec('x', 'x', reference='sine', frequency=-1.0))


def test_the_frequency_experiment_runs_sines_and_a_chirp_on_both_rigs():
    runs = sweep.specs('frequency')
    assert 'frequency' in sweep.EXPERIMENTS
    assert len(runs) == 2 * 2 * (len(ex.FREQUENCIES) + 1)
    assert {r.profile for r in runs} == set(sweep.PROFILE_NAMES)
    assert {0.01, 0.02, 0.05, 0.1, 0.2} <= set(ex.FREQUENCIES)  # the band asked for
    assert min(ex.FREQUENCIES) == 0.01 and max(ex.FREQUENCIES) == 0.2
    for prof in sweep.PROFILE_NAMES:
        for tag, rig in (('A', 'single_wire'), ('B', 'antagonistic')):
            mine = [r for r in runs if r.profile == prof and r.label.startswith(tag + ' ')]
            assert {r.rig for r in mine} == {rig}
            shape = (1.0, 0.0) if tag == 'A' else (sweep.RIG_B_SHAPE['scale'],
                                                   sweep.RIG_B_SHAPE['offset'])
            assert {(r.scale, r.offset) for r in mine} == {shape}
            chirps = [r for r in mine if r.reference == 'chirp']
            assert len(chirps) == 1 and chirps[0].frequency is None
            # the whole sweep, then two cycles at 0.2 Hz
            assert chirps[0].duration == pytest.approx(600.0 + 2 / 0.2)
            sines = {r.frequency: r for r in mine if r.reference == 'sine'}
            assert set(sines) == set(ex.FREQUENCIES)
            for f, r in sines.items():  # a transient of one period or more, then 3 or more
                assert ex.settle_time(f) >= max(1.0 / f, ex.SETTLE)
                assert r.duration >= ex.settle_time(f) + 3.0 / f - 1e-9
                periods = (r.duration - ex.settle_time(f)) * f
                assert periods == pytest.approx(round(periods))  # whole periods
            # the budget: about 25 ms of CPU per simulated second (rig B twice that)
            assert sum(r.duration for r in mine) <= 1600.0


def test_a_shortened_frequency_experiment_leaves_out_what_does_not_fit():
    kept, left_out = sweep.frequency_plan(60.0)
    assert kept == [0.1, 0.15, 0.2]  # 0.1 Hz: 20 s + 3 periods of 10 s = 50 s
    assert left_out[0] == 'the chirp (it lasts 610 s)'
    assert 'the sine at 0.05 Hz (it needs 80 s)' in left_out
    runs = sweep.specs('frequency', duration=60.0, profiles=('robust',))
    assert sorted(r.frequency for r in runs) == [0.1, 0.1, 0.15, 0.15, 0.2, 0.2]
    assert all(r.duration <= 60.0 for r in runs)
    assert sweep.frequency_plan(None) == ([None, *ex.FREQUENCIES], [])
    assert sweep.frequency_plan(1.0) == ([], left_out[:1] + [
        f'the sine at {f:g} Hz (it needs {ex.settle_time(f) + 3 / f:g} s)'
        for f in ex.FREQUENCIES])


@pytest.mark.slow
def test_a_chirp_and_a_sine_run_on_the_simulated_rig(tmp_path):
    path = tmp_path / 'quick_chirp.yaml'
    path.write_text(yaml.safe_dump({'kind': 'reference', 'source': 'test', **CHIRP,
                                    'start_frequency': 0.1, 'end_frequency': 0.3,
                                    'sweep_duration': 40.0}))
    result = ex.run(ex.Spec('frequency', 'A chirp', reference=str(path), profile='robust'))
    assert not result.unstable and not result.steps and math.isnan(result.means.MO)
    frequencies = [q.frequency_hz for q in result.response]
    assert len(frequencies) >= 4 and frequencies == sorted(frequencies)
    assert 0.1 < frequencies[0] and frequencies[-1] < 0.3
    assert all(0.0 < q.amplitude_ratio < 2.0 for q in result.response)
    entry = json.loads(json.dumps(analysis.json_safe(result.entry())))
    assert entry['reference'] == str(path) and len(entry['response']) == len(frequencies)
    sine = ex.run(ex.Spec('frequency', 'A sine', reference='sine', frequency=0.2,
                          duration=ex.settle_time(0.2) + 4 / 0.2))
    (q,) = sine.response
    assert q.frequency_hz == 0.2 and q.periods == 4 and q.start_s == pytest.approx(20.0 + DT)
    assert 0.0 < q.amplitude_ratio < 1.5 and 0.0 < q.phase_lag_deg < 180.0
    # too short to fit a period after the transient: no response rather than an error
    assert ex.run(ex.Spec('frequency', 'short', reference='sine', frequency=0.2,
                          duration=22.0)).response == []


@pytest.mark.integration
@pytest.mark.sweep
@pytest.mark.slow
def test_a_short_frequency_sweep_writes_its_tables_and_figure(tmp_path, capsys):
    report = tmp_path / 'docs' / 'results.md'
    code = sweep.main(['frequency', '--duration', '40', '--profiles', 'robust', '--processes',
                       '1', '--report', str(report), '--json', str(tmp_path / 'runs.json')])
    assert code == 0
    out = capsys.readouterr().out
    assert 'leaves out the chirp' in out and '[4/4]' in out
    entries = json.loads((tmp_path / 'runs.json').read_text())
    assert sorted(e['frequency'] for e in entries) == [0.15, 0.15, 0.2, 0.2]
    assert all(len(e['response']) == 1 for e in entries)
    text = report.read_text()
    assert '## Frequency response (sine and chirp)' in text
    assert 'Rig A (single_wire)' in text and 'Rig B (antagonistic)' in text
    assert '| 0.01 | not run |' in text and '-3 dB bandwidth: sine' in text
    assert '(--duration 40 s)' in text
    figure = 'robust/frequency_response.png'
    assert (report.parent / 'figures' / figure).stat().st_size > 10_000
    assert f'![{figure}](figures/{figure})' in text.split('## Figures')[1]


def fake_run(label, frequency, points, rig='single_wire', saturated=0.5, weights=(1.0, 0.0),
             **shape):
    """Return a frequency run's result as ``runs.run`` would, without running it."""
    from sma_laguerre_control.core.loop import profile
    spec = ex.Spec('frequency', label, rig=rig, reference='sine' if frequency else 'chirp',
                   frequency=frequency, profile='paper', **shape)
    nan = math.nan
    return ex.Result(spec, profile('paper'), [], analysis.Means(nan, nan, nan, nan, 0), False,
                     saturated, 0.0, nan, nan, nan, list(weights), 1.0, response=points)


def lag_point(frequency, tau=1.6, shift=0.0, distortion=0.05, gain=1.0):
    ratio, lag = first_order(tau, frequency)
    return analysis.Response(frequency, gain * ratio, lag, shift, distortion, 3, 20.0, 80.0)


def test_the_report_tables_marks_and_explains_the_frequency_runs(tmp_path):
    from sma_laguerre_control.experiments.report import write_report
    sines = [fake_run(f'A sine {f:g} Hz', f, [lag_point(f, shift=0.3e-3 if f == 0.2 else 0.0)],
                      saturated=0.95 if f >= 0.15 else 0.3) for f in ex.FREQUENCIES]
    sweep_points = [lag_point(f) for f in np.geomspace(0.013, 0.2, 40)]
    tail = [lag_point(0.2, gain=1.2), lag_point(0.2, gain=1.2)]  # history: 20 % above the sine
    chirp = fake_run('A chirp', None, sweep_points + tail, weights=(0.0, 1.0))
    rig_b = fake_run('B sine 0.1 Hz', 0.1, [lag_point(0.1, distortion=2.0)], rig='antagonistic',
                     **sweep.RIG_B_SHAPE)
    report = tmp_path / 'results.md'
    written = write_report(report, [*sines, chirp, rig_b], 1.0, None, None, None, 1)
    text = report.read_text()
    section = text.split('## Frequency response (sine and chirp)')[1].split('\n## ')[0]
    ratio, lag = first_order(1.6, 0.1)
    assert f'| 0.1 | {ratio:.3f} | {20 * math.log10(ratio):.1f} | {lag:.1f} | +0.000 | 5 | 30 |' \
        in section
    assert 'Rig A (single_wire), 1 mm around 2 mm' in section
    assert 'Rig B (antagonistic), 0.5 mm around 0.05 mm' in section
    assert f'| 0.1 | {ratio:.3f}* |' in section and '\\* The output does not follow' in section
    assert '| 0.01 | not run | – |' in section  # rig B: one sine only, and no chirp
    corner = 1.0 / (2.0 * math.pi * 1.6)
    band = float(section.split('-3 dB bandwidth: sine ')[1].split(' Hz')[0])
    assert band == pytest.approx(corner, rel=0.1)  # between the sine points 0.05 and 0.1 Hz
    chirp_band = float(section.split('; chirp ')[1].split(' Hz')[0])
    assert chirp_band == pytest.approx(corner, rel=0.01)
    assert 'by up to 30 % of the amplitude (0.2 Hz, `paper`)' in section  # the mean shift
    assert 'limit in 90 % of the samples or more from 0.15 Hz up on rig A (`paper`)' in section
    assert 'rig A `paper` at 0.2 Hz: ratio' in section and '(final weights 141 % apart)' in section
    figure = tmp_path / 'figures' / 'paper' / 'frequency_response.png'
    assert figure in written and figure.stat().st_size > 10_000
    # nothing to explain: no shift, no relay, no history, every point followed
    quiet = write_report(tmp_path / 'quiet.md', sines[:3], 1.0, None, None, None, 1)
    text = quiet[0].read_text()
    assert '## Frequency response' in text
    for sentence in ('does not follow', 'rises above', 'at a limit in 90', 'chirp run (its'):
        assert sentence not in text
