"""A short sweep: the experiments run, in parallel, and write their report and entries."""

import json

import pytest

from sma_laguerre_control.cli import sweep
from sma_laguerre_control.experiments.runs import Spec

pytestmark = [pytest.mark.integration, pytest.mark.sweep]
"""Short sweeps of the experiments."""


def test_short_sweep_writes_report_and_json(tmp_path, capsys):
    report = tmp_path / 'docs' / 'results.md'
    code = sweep.main(['table2', 'baseline', '--duration', '12', '--report', str(report),
                       '--json', str(tmp_path / 'runs.json')])
    assert code == 0
    entries = json.loads((tmp_path / 'runs.json').read_text())
    assert len(entries) == 2 * 15 + 3  # both profiles: 9 SI runs, 6 with r in mm; PI, adaptive
    for entry in entries:
        assert {'prediction_horizon', 'control_weight', 'laguerre_order', 'algorithm', 'MO',
                'MST', 'MSSE', 'MOS', 'unstable', 'rig', 'profile', 'seed', 'saturated_share',
                'sign_violated_share', 'projections', 'switches_per_second',
                'command_std'} <= set(entry)
    table2 = {(e['profile'], e['prediction_horizon'], e['control_weight'], e['output_unit']): e
              for e in entries if e['experiment'] == 'table2'}
    for prof in ('paper', 'robust'):
        assert set(table2) >= {(prof, h, r, 'm') for h in (3, 15, 30) for r in (1e-2, 1e-4, 0.0)}
        # In SI units the paper's r >= 1e-4 dwarfs Phi^2: the controller does not move at all.
        assert table2[(prof, 3, 1e-2, 'm')]['unstable']
    assert table2[('robust', 3, 0.0, 'm')]['projections'] > 0
    assert table2[('paper', 3, 0.0, 'm')]['projections'] == 0
    assert any(e['algorithm'] == 'pi' for e in entries)
    text = report.read_text()
    assert '## Table 2' in text and '### Profile `robust`' in text and 'PI tuning (SIMC' in text
    for prof in ('paper', 'robust'):
        assert (report.parent / 'figures' / prof / 'fig8_horizon.png').exists()
        assert (report.parent / 'figures' / prof / 'overview.png').exists()  # the demo's
    out = capsys.readouterr().out
    assert '[33/33]' in out  # progress


def test_the_robustness_grid_and_the_levers_are_the_issues():
    runs = sweep.specs('robustness', seeds=(0, 1, 2))
    assert len(runs) == 10 * 3 * 2
    labels = {r.label for r in runs}
    assert {'A N=5 Hp=3', 'A N=2 Hp=30', 'A N=5 Hp=3 exp', 'B N=2 Hp=3'} <= labels
    exp = next(r for r in runs if r.label == 'A N=2 Hp=3 exp')
    settings = exp.loop_settings()
    assert (settings.algorithm, settings.forgetting_factor) == ('exponential', 0.99)
    assert settings.laguerre_order == 2
    levers = sweep.specs('levers')
    assert len(levers) == 10 * len(sweep.LEVERS)
    assert {r.profile for r in levers} == {'robust'}


def test_a_rig_file_replaces_the_rig_of_its_kind(tmp_path, capsys):
    import shutil
    from sma_laguerre_control.scenario.files import sim_directory
    mine = tmp_path / 'my_wire.yaml'
    shutil.copy(sim_directory() / 'rigs' / 'single_wire.yaml', mine)
    rigs = sweep._rigs([str(mine)])
    assert rigs.a == str(mine) and rigs.b == 'antagonistic'
    assert {r.rig for r in sweep.specs('robustness', rigs=rigs, seeds=(0,))
            if r.label.startswith('A ')} == {str(mine)}
    broken = tmp_path / 'broken.yaml'
    broken.write_text('kind: single_wire\n')
    assert sweep.main(['check', '--rig', str(broken), '--report', str(tmp_path / 'r.md')]) == 2
    assert 'broken.yaml' in capsys.readouterr().err
    # a rig that does not move at its supply limit cannot be tuned: refused before any run
    weak = tmp_path / 'weak.yaml'
    text = mine.read_text()
    start = text.index('supply_limit:')
    end = text.index('\n', start)
    weak.write_text(text[:start] + text[start:end].replace('value: 3.0', 'value: 0.3')
                    + text[end:])
    assert sweep.main(['check', '--rig', str(weak), '--report', str(tmp_path / 'r.md')]) == 2
    err = capsys.readouterr().err
    assert 'did not respond' in err and 'Traceback' not in err


@pytest.mark.parametrize('argv', [['table3'], ['--seeds', '0'], ['--duration', '-1']])
def test_bad_arguments_are_refused(argv, capsys):
    assert sweep.main(argv) == 2
    assert 'sweep:' in capsys.readouterr().err


def test_spec_defaults_to_the_robust_profile():
    assert Spec('x', 'x').profile == 'robust'
