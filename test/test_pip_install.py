"""
``pip install .`` alone, in a clean venv, gives working offline tools.

Without the Makefile and its requirements.txt install, the package's own dependencies must
bring what the tools import at run time: numpy, PyYAML, rosbags, matplotlib, pyserial. The
versions are held to requirements.txt's (``-c``), so that the test does not depend on what
the index published today; pip's cache makes a second run quick.
"""

from pathlib import Path
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]
"""A venv and an install: a minute or two (not in make check)."""

ROOT = Path(__file__).resolve().parents[1]


def run(command, **kwargs):
    """Run a command; fail the test with its output if it fails."""
    result = subprocess.run(command, capture_output=True, text=True, timeout=900, **kwargs)
    assert result.returncode == 0, (
        f'{command}: {result.returncode}\n{result.stdout}\n{result.stderr}')
    return result


def test_pip_install_brings_every_runtime_dependency(tmp_path):
    venv = tmp_path / 'venv'
    run([sys.executable, '-m', 'venv', str(venv)])
    python = venv / 'bin' / 'python'
    # Only the index's packages: ROS 2 (rclpy) is not a dependency of the offline tools. A
    # constraint takes no extras (ros-jazzy-rclpy[fastrtps]): those lines are left out.
    pins = [line for line in (ROOT / 'requirements.txt').read_text().splitlines()
            if '==' in line and '[' not in line and not line.startswith('#')]
    constraints = tmp_path / 'constraints.txt'
    constraints.write_text('\n'.join(pins) + '\n')
    run([str(python), '-m', 'pip', 'install', '--quiet', '--disable-pip-version-check',
         '-c', str(constraints), str(ROOT)], cwd=tmp_path)
    for tool in ('sma-sweep', 'sma-analyze', 'sma-tune', 'sma-characterize'):
        assert 'usage' in run([str(venv / 'bin' / tool), '--help'], cwd=tmp_path).stdout
    report = tmp_path / 'report.md'
    out = run([str(venv / 'bin' / 'sma-sweep'), 'order', '--duration', '2', '--profiles',
               'robust', '--report', str(report), '--json', str(tmp_path / 'runs.json')],
              cwd=tmp_path)
    assert report.exists() and (tmp_path / 'runs.json').exists(), out.stdout
    assert list(tmp_path.glob('figures/**/*.png')), 'the sweep drew no figure (matplotlib)'
    # and nothing came from this checkout: the installed package runs
    where = run([str(python), '-c',
                 'import sma_laguerre_control; print(sma_laguerre_control.__file__)'],
                cwd=tmp_path).stdout
    assert str(venv) in where
