"""
What the command-line tools share: bad input gives one line on stderr and exit code 2.

``Parser`` is an ArgumentParser whose errors (a missing argument, a number that is not one,
an unknown option) raise ``UsageError`` instead of printing the usage and exiting, so that
``main`` can return 2 after one line, in a process or in a test. ``fail`` prints that line:
``prog: what is wrong``, with any newlines of the message (YAML errors have several) folded.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
import math
import sys
from typing import NoReturn, TypeVar

from ..scenario.files import ScenarioError
from ..scenario.hands import HandRig, load_any_rig as load_any
from ..scenario.rigs import load_rig as load, Rig
from ..text import one_line

T = TypeVar('T')


class UsageError(Exception):
    """The command line is wrong; the message says how."""


class Parser(argparse.ArgumentParser):
    """An ArgumentParser that raises UsageError on bad arguments (``--help`` still exits 0)."""

    def error(self, message: str) -> NoReturn:
        """Raise UsageError with argparse's message."""
        raise UsageError(f'{message} (see {self.prog} --help)')


def fail(prog: str, message: object) -> int:
    """Print ``prog: message`` on one line on stderr; return 2 (bad input)."""
    print(f'{prog}: {one_line(message)}', file=sys.stderr)
    return 2


def finite(text: str) -> float:
    """Return a finite float (an argparse type)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'{text!r} is not a finite number')
    return value


def positive(text: str) -> float:
    """Return a finite float > 0 (an argparse type)."""
    value = finite(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f'{text!r} is not > 0')
    return value


def non_negative(text: str) -> float:
    """Return a finite float >= 0 (an argparse type)."""
    value = finite(text)
    if value < 0.0:
        raise argparse.ArgumentTypeError(f'{text!r} is < 0')
    return value


def load_rig(name: str) -> Rig:
    """
    Load a rig file as scenario.load_rig does, with every failure a ScenarioError naming the file.

    The loader itself lets two kinds through (to be fixed in scenario.files.read_yaml): a file that
    is not UTF-8 (UnicodeDecodeError, whose message names no file) and YAML nested too deeply
    for PyYAML's recursive parser (RecursionError).
    """
    return _loaded(load, name)


def load_any_rig(name: str) -> Rig | HandRig:
    """Load a rig file of any kind, a hand too (``scenario.load_any_rig``), as ``load_rig``."""
    return _loaded(load_any, name)


def _loaded(loader: Callable[[str], T], name: str) -> T:
    try:
        return loader(name)
    except ScenarioError:
        raise
    except UnicodeDecodeError as error:
        raise ScenarioError(f'{name}: not a rig file: not UTF-8 text ({error.reason} at byte '
                            f'{error.start})') from None
    except RecursionError:
        raise ScenarioError(f'{name}: not a rig file: nested too deeply to read') from None


def os_error(error: OSError) -> str:
    """Return an OSError as 'file: reason' (or the reason alone)."""
    reason = error.strerror or str(error)
    return f'{error.filename}: {reason}' if error.filename else reason
