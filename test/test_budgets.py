"""The suite's own guards fail when they should: a hang is cut, a DDS test must say so."""

from pathlib import Path
import shutil
import subprocess
import sys

from helpers import uses_dds
import pytest

HERE = Path(__file__).resolve().parent


def run_pytest(folder, source, scale='1'):
    """Run pytest on one test file beside this suite's conftest; return (code, output)."""
    for name in ('conftest.py', 'helpers.py'):
        shutil.copy(HERE / name, folder / name)
    shutil.copy(HERE.parent / 'pytest.ini', folder / 'pytest.ini')
    (folder / 'test_planted.py').write_text(source)
    done = subprocess.run([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
                           '-o', 'testpaths=.', 'test_planted.py'], cwd=folder,
                          capture_output=True, text=True, timeout=120,
                          env={**__import__('os').environ, 'SMA_TEST_BUDGET_SCALE': scale})
    return done.returncode, done.stdout + done.stderr


@pytest.mark.slow
def test_a_hanging_unit_test_fails_with_its_stack(tmp_path):
    code, output = run_pytest(tmp_path, 'import time\n\n\ndef test_hangs():\n'
                                        '    time.sleep(30)\n', scale='0.02')
    assert code == 1, output
    assert 'Timeout' in output and 'time.sleep(30)' in output, output


def test_a_test_that_starts_nodes_must_be_marked_ros(tmp_path):
    code, output = run_pytest(tmp_path, 'def test_graph():\n    with Gra' 'ph(7):\n        pass\n')
    assert code != 0 and 'must be marked ros' in output and 'test_graph' in output, output


def _starts_a_graph():
    with Graph(1) as graph:  # noqa: F821 (never called: its source is what counts)
        graph.start('plant')


def _offline():
    return sum(range(3))


def test_what_counts_as_dds():
    assert uses_dds(_starts_a_graph) and not uses_dds(_offline)
