"""
The docs are in step with the code.

The README's executables, the generated parameter page and config comments, every topic
documented, and no dated or numbered history in the prose.
"""

import ast
from pathlib import Path
import re
import subprocess
import sys

from helpers import console_script, executables, tool
import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / 'README.md').read_text()
DOCS = ROOT / 'docs'
GENERATED = {'results.md', 'benchmarks.md', 'parameters.md', 'account.md'}
"""Pages a command writes (sweep, make bench, make docs; sweep includes account.md): their
headers may say when and at which commit they were made."""


def test_the_readme_is_a_landing_page():
    assert len(README.splitlines()) <= 250, 'README.md: at most 250 lines; the manual is docs/'
    for link in re.findall(r'\]\((docs/[^)#]+)', README):
        assert (ROOT / link).exists(), f'README.md links {link}, which does not exist'


def test_every_executable_is_in_the_readme():
    for name in executables():
        assert f'| `{name}` | `{console_script(name)}` |' in README, name


def test_every_parameter_is_on_the_parameters_page():
    pytest.importorskip('rclpy')
    page = (DOCS / 'parameters.md').read_text()
    for node, params in tool('docgen').node_params().items():
        for param in params:
            assert f'| `{param.name}` |' in page, f'{node}: {param.name}'


def test_every_topic_of_the_contract_is_documented():
    nodes = (DOCS / 'nodes.md').read_text()
    for topic in ('reference', 'reference_stamped', 'joint_states', 'voltage_command',
                  'voltage_left', 'voltage_right', 'laguerre_weights', 'self_sensing',
                  '/diagnostics', '/clock'):
        assert f'`{topic}`' in nodes, topic
    assert '`~/reset`' in nodes and '`~/arm`' in nodes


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


def test_docgen_check_exits_1_on_a_stale_file_and_0_when_current(tmp_path, monkeypatch):
    pytest.importorskip('rclpy')
    done = subprocess.run([sys.executable, str(ROOT / 'tools' / 'docgen.py'), '--check'],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    docgen = tool('docgen')
    stale = tmp_path / 'parameters.md'
    stale.write_text('# Parameters\n')
    monkeypatch.setattr(docgen, 'PARAMETERS', stale)
    monkeypatch.setattr(docgen, 'ROOT', tmp_path)
    monkeypatch.setattr(docgen, 'CONFIG', tmp_path)
    assert docgen.main(['--check']) == 1 and stale.read_text() == '# Parameters\n'
    assert docgen.main([]) == 0 and docgen.main(['--check']) == 0  # written, then current


DATED = [
    (r'\b20\d\d-[01]\d-[0-3]\d\b', 'a date'),
    (r'(?<![\d.:])[0-2]\d:[0-5]\d(?![\d:])', 'an hour'),
    (r'\b[Ii]ssues? #?\d+', 'an issue number'),
    (r'\b(slow|good) hour', 'the host of an hour'),
    (r'\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*\d)[0-9a-f]{7,40}\b', 'a commit hash'),
]
"""What prose and comments must not carry: they say what the code does now."""


def dated(text):
    """Return (what, match) for each date, hour, issue number or commit hash in a text."""
    return [(what, m.group(0)) for pattern, what in DATED for m in re.finditer(pattern, text)]


def comments(path):
    """Return the comments and docstrings of a Python file, as text."""
    source = path.read_text()
    parts = [line.split('#', 1)[1] for line in source.splitlines() if '#' in line
             and not line.lstrip().startswith(('"', "'"))]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            docstring = ast.get_docstring(node)
            if docstring:
                parts.append(docstring)
        elif isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and (
                isinstance(node.value.value, str)):
            parts.append(node.value.value)  # attribute docstrings
    return '\n'.join(parts)


def prose():
    """Return {file: text} of the README, the hand-written docs, and the comments of the code."""
    texts = {'README.md': README, 'CONTRIBUTING.md': (ROOT / 'CONTRIBUTING.md').read_text()}
    texts.update({f'docs/{p.name}': p.read_text() for p in sorted(DOCS.glob('*.md'))
                  if p.name not in GENERATED})
    for folder in ('sma_laguerre_control', 'tools', 'bench', 'launch', 'test'):
        for path in sorted((ROOT / folder).rglob('*.py')):
            texts[str(path.relative_to(ROOT))] = comments(path)
    return texts


def test_no_dates_hours_issue_numbers_or_hashes_in_prose_and_comments():
    found = [f'{name}: {what} ({text!r})' for name, body in prose().items()
             if name != 'test/test_docs.py' for what, text in dated(body)]
    assert not found, '\n'.join(found)


@pytest.mark.parametrize('text', ['Measured on 2026-12-17.', 'at 12:26 the host',
                                  'as issue 12 asks', 'in a slow hour', 'since 70fb73c'])
def test_the_prose_check_finds_each_kind(text):
    assert dated(text)


@pytest.mark.parametrize('text', ['a 1:1 ratio', 'version 0.1.0', 'RMS 0.402 mm',
                                  'CRC-16 0x1021', 'the 240 s protocol, 8 steps'])
def test_the_prose_check_lets_plain_numbers_be(text):
    assert not dated(text)
