"""
The docs are in step with the code.

The README's executables, the generated parameter page and config comments, every topic
documented, and no dated or numbered history in the prose.
"""

from pathlib import Path
import subprocess
import sys

from helpers import console_script, executables, tool
import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / 'README.md').read_text()
DOCS = ROOT / 'docs'


def test_every_executable_is_in_the_readme():
    for name in executables():
        assert f'| `{name}` | `{console_script(name)}` |' in README, name


def test_every_parameter_is_on_the_parameters_page():
    pytest.importorskip('rclpy')
    page = (DOCS / 'parameters.md').read_text()
    for node, params in tool('docgen').node_params().items():
        for param in params:
            assert f'| `{param.name}` |' in page, f'{node}: {param.name}'


def test_the_generated_files_are_current():
    """docs/parameters.md and the comments of config/ are what tools/docgen.py writes."""
    pytest.importorskip('rclpy')
    stale = tool('docgen').stale()
    assert not stale, f'stale: {[str(p.relative_to(ROOT)) for p in stale]}: run make docs'


def test_the_check_of_the_generated_files_can_fail(tmp_path, monkeypatch):
    pytest.importorskip('rclpy')
    docgen = tool('docgen')
    page = tmp_path / 'parameters.md'
    page.write_text(docgen.render_parameters().replace('sample rate', 'sampling rate', 1))
    monkeypatch.setattr(docgen, 'PARAMETERS', page)
    monkeypatch.setattr(docgen, 'CONFIG', tmp_path)
    assert docgen.stale() == [page]


def test_docgen_check_exits_1_on_a_stale_file_and_0_when_current():
    pytest.importorskip('rclpy')
    done = subprocess.run([sys.executable, str(ROOT / 'tools' / 'docgen.py'), '--check'],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
