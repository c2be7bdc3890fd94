"""A short sweep: the experiments run, in parallel, and write their report and entries."""

import json

from sma_laguerre_control import sweep


def test_short_sweep_writes_report_and_json(tmp_path, capsys):
    report = tmp_path / 'docs' / 'results.md'
    code = sweep.main(['table2', 'baseline', '--duration', '12', '--report', str(report),
                       '--json', str(tmp_path / 'runs.json')])
    assert code == 0
    entries = json.loads((tmp_path / 'runs.json').read_text())
    assert len(entries) == 15 + 2  # 9 SI runs, 6 with r in mm, PI and adaptive
    for entry in entries:
        assert {'horizon', 'control_weight', 'order', 'algorithm', 'MO', 'MST', 'MSSE', 'MOS',
                'unstable'} <= set(entry)
    table2 = {(e['horizon'], e['control_weight'], e['output_unit']): e for e in entries
              if e['experiment'] == 'table2'}
    assert set(table2) >= {(h, r, 'm') for h in (3, 15, 30) for r in (1e-2, 1e-4, 0.0)}
    # In SI units the paper's r >= 1e-4 dwarfs Phi^2: the controller does not move at all.
    assert table2[(3, 1e-2, 'm')]['unstable']
    assert any(e['algorithm'] == 'pi' for e in entries)
    text = report.read_text()
    assert '## Table 2' in text and '| 3 | MO % |' in text and 'PI tuning (SIMC' in text
    assert (report.parent / 'figures' / 'fig8_horizon.png').exists()
    out = capsys.readouterr().out
    assert '[17/17]' in out  # progress


def test_unknown_experiment_is_refused(capsys):
    assert sweep.main(['table3']) == 2
    assert 'table3' in capsys.readouterr().err
