"""bench/page.py writes docs/benchmarks.md from the benchmarks' JSON results (fake ones here)."""

import json
from pathlib import Path
import re

from helpers import tool
import pytest

ROOT = Path(__file__).resolve().parents[1]


page = tool('page', ROOT / 'bench')

HOST = page.Host(cpu='Test CPU 9000', cores=7, kernel='6.1.0-test', system='Testian 12',
                 commit='0123456789abcdef0123456789abcdef01234567', dirty=False,
                 python='3.11.99', numpy='2.99.1', rclpy='7.99.2')

SECTIONS = {
    'core': '## Core objects', 'plant': '## Simulated rigs', 'blas': '## Floating-point',
    'realtime': '## Realtime', 'lockstep': '## Lockstep'}


def _record(benchmark, minute, results):
    return {'benchmark': benchmark, 'argv': [], 'started': f'2031-05-06T10:{minute:02d}:00+02:00',
            'finished': f'2031-05-06T10:{minute:02d}:30+02:00', 'results': results}


def _realtime(processes, recorder, late, rig=None):
    results = {
        'seconds': 60.0, 'processes': processes, 'recorder': recorder, 'profile': 'robust',
        'plant': {'sample_periods': 60000, 'published': 59990, 'achieved_rate_hz': 999.8,
                  'late_ticks': late, 'late_ticks_percent': 0.0123, 'missed_periods': 10,
                  'missed_periods_percent': 0.0167, 'worst_period_ms': 4.56,
                  'scheduling': 'SCHED_FIFO 50'},
        'controller': {'commands': 59990, 'missed_samples': 3, 'latency_mean_us': 321.0,
                       'latency_worst_us': 4321.0},
        'cpu_percent_of_one_core': {'plant': 26.4, 'controller': 27.2}}
    if rig is not None:  # older results have no rig: rig A's
        results.update(rig=rig, cpu_percent_total=53.6)
    if recorder:
        results['bag'] = {'samples': 59980, 'published': 59990, 'span_periods': 60000,
                          'gaps': 20, 'lost': 10}
    return results


def _lockstep_run(rig, recorder, processes, ms):
    nodes = ['identifier', 'controller', 'reference_generator', 'plant']
    return {'rig': rig, 'recorder': recorder, 'processes': processes,
            'nodes': (['recorder'] if recorder else []) + nodes, 'wall_s': 11.0,
            'ms_per_sample': ms, 'times_real_time': 1.0 / ms}


def fake_results():
    """Return {file name: record}: every result of one make bench, each figure distinct."""
    criteria = {'MO_percent': 0.321, 'MST_s': 3.236, 'MSSE_percent': 0.027, 'MOS_percent': None}
    blas = {'kernels': {'default': 'Zen9', 'Sandybridge': 'Sandybridge'},
            'runs': [{'profile': 'robust', 'run': 'A N=5 Hp=3', 'default': criteria,
                      'Sandybridge': {**criteria, 'MO_percent': 0.654}}]}
    lockstep = {'executor': 'events', 'graph_simulated_s': 20.0,
                'graphs': [_lockstep_run('single_wire', False, 'separate', 0.543),
                           _lockstep_run('single_wire', False, 'composed', 0.222)],
                'protocol_simulated_s': 240.0,
                'protocol': [{**_lockstep_run('single_wire', True, 'composed', 0.287),
                              'wall_s': 68.8}],
                'hand_protocol': {**_lockstep_run('hand', True, 'composed', 0.612),
                                  'wall_s': 146.9, 'simulated_s': 240.0, 'bit_for_bit': True,
                                  'times_real_time': 1.634}}
    return {
        'probe_start.json': _record('probe', 0, {'us_per_call': 23.45}),
        'core.json': _record('core', 1, {'calls': 20000, 'repeats': 7, 'us_per_call': {
            'LaguerreFilter.advance': {'N=2': 1.42, 'N=5': 1.47},
            'DirectionalForgettingRLS.update': {'N=2': 13.31, 'N=5': 13.92}}}),
        'plant.json': _record('plant', 2, {'steps': 20000, 'repeats': 5, 'us_per_step': {
            'SingleWire.step (rig A)': {'measured': 2.45, 'budget': 20.0}}}),
        'blas.json': _record('blas', 3, blas),
        'realtime_separate.json': _record('realtime', 5, _realtime('separate', False, 101)),
        'realtime_recorder.json': _record('realtime', 6, _realtime('separate', True, 102)),
        'realtime_apart.json': _record('realtime', 7, _realtime('plant-apart', True, 103)),
        'realtime_composed.json': _record('realtime', 8, _realtime('composed', True, 104)),
        'realtime_hand.json': _record('realtime', 9, _realtime('separate', True, 105, 'hand')),
        'realtime_hand_apart.json': _record('realtime', 10,
                                            _realtime('plant-apart', True, 106, 'hand')),
        'lockstep.json': _record('lockstep', 9, lockstep),
        'probe_end.json': _record('probe', 15, {'us_per_call': 28.9}),
    }


def write(folder, records):
    folder.mkdir(exist_ok=True)
    for name, record in records.items():
        (folder / name).write_text(json.dumps(record))
    return folder


def sections(text):
    """Return {benchmark: its section's text}."""
    starts = {name: text.index(heading) for name, heading in SECTIONS.items()}
    ends = sorted(starts.values()) + [len(text)]
    return {name: text[start:ends[ends.index(start) + 1]] for name, start in starts.items()}


def tables(text):
    """Return the markdown tables of a text, each as a list of rows of cells."""
    found, current = [], []
    for line in text.splitlines() + ['']:
        if line.startswith('|'):
            current.append([cell.strip() for cell in line.strip('|').split('|')])
        elif current:
            found.append(current)
            current = []
    return found


def test_page_has_the_header_and_a_table_per_benchmark(tmp_path):
    results = page.load([write(tmp_path / 'runs', fake_results())])
    text = page.render(results, HOST)
    assert text.startswith('# Benchmarks\n')
    for field in ('Test CPU 9000, 7 cores', 'Linux 6.1.0-test', 'Testian 12',
                  'Commit: 0123456789abcdef0123456789abcdef01234567.', 'Python 3.11.99',
                  'numpy 2.99.1', 'rclpy 7.99.2', 'OpenBLAS kernel: Zen9',
                  '2031-05-06, 10:00:00 to 10:15:30 (UTC+02:00), 15 min 30 s in all',
                  '23.45 us at the start (10:00)', '28.90 us at the end (10:15)'):
        assert field in text, field
    assert 'uncommitted' not in text
    parts = sections(text)
    for name, part in parts.items():
        assert len(tables(part)) >= 1, f'{name}: no table'
    core, = tables(parts['core'])
    assert ['LaguerreFilter.advance', '1.42', '1.47'] in core
    assert ['DirectionalForgettingRLS.update', '13.31', '13.92'] in core
    assert ['SingleWire.step (rig A)', '2.45', '20'] in tables(parts['plant'])[0]
    blas, = tables(parts['blas'])
    assert blas[2] == ['robust', 'A N=5 Hp=3', '0.321 / 3.236 / 0.027 / –',
                       '0.654 / 3.236 / 0.027 / –']
    realtime, = tables(parts['realtime'])
    assert [row[1] for row in realtime[2:]] == [f'{n} (0.012 %)' for n in range(101, 107)]
    assert realtime[2][6] == '(no recorder)' and realtime[3][6] == '10 of 59990'
    assert realtime[2][4] == '321 / 4321' and realtime[2][7] == 'plant 26, controller 27'
    assert realtime[6][0].startswith('the hand (5 joints, 10 wires), with the recorder, sep')
    assert realtime[6][7] == 'plant 26, controller 27; the graph 54'
    graphs, protocol, hand = tables(parts['lockstep'])
    assert graphs[2][1:] == ['0.543 (1.8 x real time)', '0.222 (4.5 x real time)']
    assert protocol[2] == ['rig A, 4 nodes, with the recorder', '68.8', '3.48', '0.287']
    assert hand[2] == ['the hand (10 wires), 4 nodes, with the recorder, composed', '146.9',
                       '1.63', '0.612', 'yes']


def test_the_batched_rows_of_bench_core_have_a_table_of_their_own(tmp_path):
    records = fake_results()
    records['core.json']['results']['us_per_call'].update({
        'JointsLoop.step (mean per sample)': {'K=1': 20.5, 'K=10': 27.25},
        'BatchFront.observe: K SampleGuard + model state': {'K=1': 6.8, 'K=10': None}})
    text = page.render(page.load([write(tmp_path / 'runs', records)]), HOST)
    single, batched = tables(sections(text)['core'])
    assert ['LaguerreFilter.advance', '1.42', '1.47'] in single and len(single) == 4
    assert batched[0] == ['what', 'K = 1, us', 'K = 10, us']
    assert batched[2:] == [['JointsLoop.step (mean per sample)', '20.50', '27.25'],
                           ['BatchFront.observe: K SampleGuard + model state', '6.80', '–']]


def test_the_header_says_so_when_tracked_files_changed(tmp_path):
    results = page.load([write(tmp_path / 'runs', fake_results())])
    text = page.render(results, page.Host(**{**HOST.__dict__, 'dirty': True}))
    assert f'Commit: {HOST.commit} with uncommitted changes.' in text
    out = page.ROOT / 'docs' / 'benchmarks.md'
    assert page.tracked_changes(' M bench/page.py\n?? runs/bench/core.json\n', out)
    assert page.tracked_changes('R  old.py -> new.py\n', out)
    assert not page.tracked_changes('?? runs/bench/core.json\n M docs/benchmarks.md\n', out)
    assert not page.tracked_changes('', out)


def test_the_host_is_described():
    host = page.this_host(page.ROOT / 'docs' / 'benchmarks.md')
    assert host.cpu and host.cores >= 1 and host.kernel and host.system
    assert re.fullmatch('[0-9a-f]{40}|unknown', host.commit)
    assert host.python.count('.') == 2 and host.numpy[0].isdigit()


def test_main_writes_the_page(tmp_path):
    out = tmp_path / 'docs' / 'benchmarks.md'
    page.main(['--out', str(out), str(write(tmp_path / 'runs', fake_results()))])
    text = out.read_text()
    assert text.startswith('# Benchmarks\n') and '## Lockstep' in text


@pytest.mark.parametrize('left_out, named', [
    ('lockstep.json', 'missing benchmark results: lockstep'),
    ('realtime_composed.json',
     'missing benchmark results: realtime --processes composed --recorder'),
    ('probe_end.json', 'missing benchmark results: probe (2 needed'),
])
def test_a_missing_result_is_an_error_that_names_it(tmp_path, left_out, named):
    records = fake_results()
    del records[left_out]
    out = tmp_path / 'benchmarks.md'
    with pytest.raises(SystemExit) as raised:
        page.main(['--out', str(out), str(write(tmp_path / 'runs', records))])
    message = str(raised.value)
    assert named in message and '\n' not in message, message
    assert not out.exists()


def test_all_that_is_missing_is_in_one_message(tmp_path):
    records = {name: record for name, record in fake_results().items()
               if record['benchmark'] not in ('core', 'realtime')}
    with pytest.raises(page.ResultsError) as raised:
        page.load([write(tmp_path / 'runs', records)])
    message = str(raised.value)
    assert message.startswith('missing benchmark results: core, ')
    assert message.count('realtime --') == len(page.REALTIME_RUNS)


def test_a_result_given_twice_is_an_error(tmp_path):
    records = fake_results()
    records['core_again.json'] = records['core.json']
    with pytest.raises(page.ResultsError, match='core twice'):
        page.load([write(tmp_path / 'runs', records)])


@pytest.mark.parametrize('spoil, reason', [
    (lambda r: r['core.json'].update(commit='a' * 40) or r['plant.json'].update(commit='b' * 40),
     'results of several commits'),
    (lambda r: r['probe_end.json']['results'].update(us_per_call=None),
     'a probe without its time'),
])
def test_results_of_another_run_or_without_a_probe_are_refused(tmp_path, spoil, reason):
    records = fake_results()
    spoil(records)
    with pytest.raises(page.ResultsError, match=reason):
        page.load([write(tmp_path / 'runs', records)])


def test_a_file_that_is_no_result_is_refused_with_its_name(tmp_path):
    folder = write(tmp_path / 'runs', fake_results())
    (folder / 'core.json').write_text('{"benchmark": "core", ')  # cut short
    with pytest.raises(page.ResultsError, match='core.json: not a result file'):
        page.load([folder])


def test_the_page_names_the_commit_the_results_were_measured_at(tmp_path):
    records = fake_results()
    for record in records.values():
        record.update(commit='c' * 40, dirty=True)
    out = tmp_path / 'benchmarks.md'
    page.main(['--out', str(out), str(write(tmp_path / 'runs', records))])
    assert f'Commit: {"c" * 40} with uncommitted changes.' in out.read_text()
