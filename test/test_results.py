"""docs/results.md and results.json are what the code at HEAD produces (a cheap subset)."""

import json
import os
from pathlib import Path
import subprocess
import sys

import pytest

from sma_laguerre_control.cli import sweep
from sma_laguerre_control.experiments import runs as ex

pytestmark = [pytest.mark.integration, pytest.mark.sweep]
"""Reruns of the committed results."""

ROOT = Path(__file__).resolve().parents[1]


def committed_checks():
    entries = json.loads((ROOT / 'docs' / 'results.json').read_text())
    return [e for e in entries if e['experiment'] == 'check']


def test_the_committed_results_hold_both_profiles_check_runs():
    assert {e['profile'] for e in committed_checks()} == {'paper', 'robust'}
    text = (ROOT / 'docs' / 'results.md').read_text()
    assert '## Check runs' in text and '## Robustness' in text and '## Levers' in text


@pytest.mark.parametrize('entry', committed_checks(), ids=lambda e: e['profile'])
def test_a_check_run_gives_the_committed_criteria(entry):
    """
    Rerun the check: if the code changed what it computes, docs/results.* are stale.

    The tolerance (5 % or 0.02 points) covers another CPU's BLAS kernel, which moved these
    criteria by under 0.3 % here (test_blas_kernel_does_not_move_the_robust_results); a change
    of a setting or of the algorithm moves them by more. Regenerate with `sweep --json
    docs/results.json`.
    """
    spec = next(s for s in sweep.specs('check') if s.profile == entry['profile'])
    result = ex.run(spec)
    for name in ('MO', 'MST', 'MSSE', 'MOS'):
        assert getattr(result.means, name) == pytest.approx(entry[name], rel=0.05, abs=0.02), name
    assert result.saturated_share == pytest.approx(entry['saturated_share'], abs=0.01)


SCRIPT = """
from sma_laguerre_control.experiments import runs as ex
r = ex.run(ex.Spec('blas', 'A N=5 Hp=3', profile='robust', duration=120.0))
print(repr((r.means.MO, r.means.MST, r.means.MSSE, r.means.MOS, r.saturated_share)))
"""


def test_blas_kernel_does_not_move_the_robust_results():
    """
    Another OpenBLAS kernel rounds differently; the robust loop must not hinge on it.

    Over these 120 s (4 steps) the kernel moved the robust criteria by up to 0.04 percentage
    points (MO 0.315 / 0.276 %: 1 um of overshoot on a 2 mm step, under the sensor's noise),
    within the tolerance (0.05 points or 5 %); the paper profile's MSSE went from 0.33 to
    0.61 %, outside it, and at the full protocol from 0.7 to 26 % (bench/bench_blas.py prints
    both profiles).
    """
    results = []
    for kernel in (None, 'Sandybridge'):
        env = dict(os.environ)
        env.pop('OPENBLAS_CORETYPE', None)
        if kernel:
            env['OPENBLAS_CORETYPE'] = kernel
        done = subprocess.run([sys.executable, '-c', SCRIPT], env=env, capture_output=True,
                              text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        results.append(eval(done.stdout.strip().splitlines()[-1]))  # noqa: S307 (our output)
    default, other = results
    for a, b in zip(default, other):
        assert a == pytest.approx(b, rel=0.05, abs=0.05)
