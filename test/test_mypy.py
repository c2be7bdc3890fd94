"""mypy with the configuration of setup.cfg: the package type-checks, its core strictly."""

import configparser
import importlib.util
import os
from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]
SETUP_CFG = ROOT / 'setup.cfg'
PACKAGE = 'sma_laguerre_control'

STRICT_MODULES = (f'{PACKAGE}.core.*', f'{PACKAGE}.scenario.*', f'{PACKAGE}.contract',
                  f'{PACKAGE}.resources', f'{PACKAGE}.text')
"""The module patterns checked strictly: the ROS-free core, the scenario loaders, and the
small modules they share."""

STRICT_FLAGS = {
    'disallow_untyped_defs': True, 'disallow_incomplete_defs': True,
    'disallow_untyped_calls': True, 'disallow_untyped_decorators': True,
    'disallow_any_generics': True, 'disallow_subclassing_any': True,
    'check_untyped_defs': True, 'warn_return_any': True, 'warn_unused_ignores': True,
    'implicit_reexport': False, 'strict_equality': True, 'extra_checks': True,
}
"""What mypy's --strict sets, as per-module options (its warn_redundant_casts is global)."""

GLOBAL_STRICT_FLAGS = {'warn_redundant_casts': True}

HAVE_MYPY = importlib.util.find_spec('mypy') is not None
needs_mypy = pytest.mark.skipif(not HAVE_MYPY, reason='mypy is not installed (requirements.txt)')


def _mypy_sections():
    config = configparser.ConfigParser()
    config.read(SETUP_CFG)
    return {name[len('mypy-'):]: config[name] for name in config.sections()
            if name.startswith('mypy-')}


def _strict_modules():
    """Return the real modules the strict patterns cover."""
    root = ROOT / PACKAGE
    modules = []
    for pattern in STRICT_MODULES:
        parts = pattern.split('.')[1:]
        if parts[-1] == '*':
            folder = root.joinpath(*parts[:-1])
            modules += [f'{PACKAGE}.{".".join(parts[:-1])}.{p.stem}'.replace('.__init__', '')
                        for p in sorted(folder.glob('*.py'))]
        else:
            modules.append(pattern)
    return modules


def _matches(glob, module):
    """Whether a mypy section pattern (a.b, a.b.*, a.*.c) applies to the module."""
    parts, names = glob.split('.'), module.split('.')
    if parts[-1] == '*':
        parts = parts[:-1]
        if len(names) < len(parts):
            return False
        names = names[:len(parts)]
    return len(parts) == len(names) and all(p in ('*', n) for p, n in zip(parts, names))


@needs_mypy
@pytest.mark.linter
def test_mypy():
    # The cache goes nowhere: nothing is left in the checkout, no stale cache decides.
    completed = subprocess.run(
        [sys.executable, '-m', 'mypy', '--config-file', str(SETUP_CFG), '--cache-dir',
         os.devnull], cwd=ROOT, capture_output=True, text=True, timeout=600)
    output = completed.stdout + completed.stderr
    assert completed.returncode == 0, f'mypy found errors:\n{output}'
    assert 'unused section' not in output, f'setup.cfg has mypy sections for nothing:\n{output}'


@pytest.mark.linter
def test_strict_modules_are_configured_strict():
    sections = _mypy_sections()
    for pattern in STRICT_MODULES:
        named = [options for globs, options in sections.items()
                 if pattern in [g.strip() for g in globs.split(',')]]
        assert named, f'setup.cfg has no [mypy-...] section for {pattern}'
        for options in named:
            for flag, value in STRICT_FLAGS.items():
                assert options.getboolean(flag) is value, f'{pattern}: {flag} must be {value}'
            assert not options.getboolean('ignore_errors', False), f'{pattern}: ignore_errors'
    modules = _strict_modules()
    for globs, options in sections.items():
        # In a per-module section mypy applies `strict` to every module: not what it says.
        assert 'strict' not in options, f'[mypy-{globs}]: strict is global-only; list the flags'
        # Nor may a section for some strict modules (a more specific one) weaken them.
        covered = [m for g in globs.split(',') for m in modules if _matches(g.strip(), m)]
        if covered:
            for flag, value in STRICT_FLAGS.items():
                if flag in options:
                    assert options.getboolean(flag) is value, f'[mypy-{globs}]: {flag}'
            assert not options.getboolean('ignore_errors', False), (
                f'[mypy-{globs}]: ignore_errors for strict {", ".join(covered)}')
    config = configparser.ConfigParser()
    config.read(SETUP_CFG)
    for flag, value in GLOBAL_STRICT_FLAGS.items():
        assert config['mypy'].getboolean(flag) is value, f'[mypy]: {flag} must be {value}'


@needs_mypy
@pytest.mark.linter
def test_strict_modules_get_every_strict_flag_from_mypy():
    """As mypy itself reads setup.cfg; and the flags are all those of this mypy's --strict."""
    from mypy.main import define_options, process_options
    _parser, _names, strict_assignments = define_options()
    assert dict(strict_assignments) == {**STRICT_FLAGS, **GLOBAL_STRICT_FLAGS}, (
        'mypy --strict has other flags now: update STRICT_FLAGS and setup.cfg')
    cwd = os.getcwd()
    os.chdir(ROOT)  # setup.cfg's files are relative to the package root
    try:
        _sources, options = process_options(['--config-file', str(SETUP_CFG)])
    finally:
        os.chdir(cwd)
    assert not options.disallow_untyped_defs, 'the whole package is strict: a global strict?'
    modules = _strict_modules()
    assert f'{PACKAGE}.core.loop' in modules and f'{PACKAGE}.scenario.rigs' in modules
    for module in modules:
        effective = options.clone_for_module(module)
        for flag, value in strict_assignments:
            assert getattr(effective, flag) is value, f'{module}: {flag} is not {value}'
        assert not effective.ignore_errors, f'{module}: ignore_errors'
