"""
The parameters of the nodes, each declared once, as data (ROS-free).

A ``Param`` is one parameter: its name, default, description, unit, range or choices, and
whether it may change while the node runs. Everything else is derived from it: the ROS
descriptor (``parameters.descriptor``), the check of a value, the node's ``--help``
(``usage``), docs/parameters.md and the comments of config/ (tools/docgen.py); the tests
check docs/parameters.md, ``--help`` and config/ against it, entry by entry.

Defaults are written once: the controller settings' defaults are ``LoopSettings``' (by the
control profile), the sample guard's are ``GuardSettings``' (``settings``); the others are
written here, in the node's ``PARAMS``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
import math
import textwrap
from typing import Union

Value = Union[bool, int, float, str, list[float], list[str]]
"""What a ROS parameter of this package can hold."""


@dataclass(frozen=True)
class Param:
    """One parameter of a node: declared once, with its description, unit and range."""

    name: str
    default: Value
    description: str
    low: float | None = None
    high: float | None = None
    """Closed range of a number (both or neither); rclpy enforces it from the descriptor."""
    choices: tuple[str, ...] = ()
    read_only: bool = False
    """Read-only parameters are set at start (command line or YAML) and never after."""
    unit: str = field(default='', kw_only=True)
    """SI unit of the value (REP 103), '' for a number without one, a name or a flag."""
    names: bool = field(default=False, kw_only=True)
    """A list of names (strings) whose default is empty: declared as a string array not set."""

    def __post_init__(self) -> None:
        """Refuse a declaration that contradicts itself (a programming error)."""
        if (self.low is None) != (self.high is None):
            raise ValueError(f'{self.name}: give both low and high, or neither')
        if self.choices and self.default not in self.choices:
            raise ValueError(f'{self.name}: default {self.default!r} is not a choice')
        if self.names and self.default != []:
            raise ValueError(f'{self.name}: a list of names starts empty')

    @property
    def bounds(self) -> str:
        """Return the range or the choices as text ('0 .. 3', 'mcap, sqlite3'), or ''."""
        if self.choices:
            return ', '.join(self.choices)
        if self.low is not None and self.high is not None:
            if isinstance(self.default, int) and not isinstance(self.default, bool):
                return f'{int(self.low)} .. {int(self.high)}'
            return f'{self.low:g} .. {self.high:g}'
        return ''

    def check(self, value: object) -> str | None:
        """Return why ``value`` is refused (a choice it is not, a non-finite number), or None."""
        if self.names:
            return _check_names(value)
        if self.choices and value not in self.choices:
            return f'{value!r} is not one of {", ".join(self.choices)}'
        if isinstance(value, float) and not math.isfinite(value):
            return f'{value!r} is not a finite number'
        return None

    def help_line(self) -> str:
        """Return the parameter's line in ``--help``."""
        unit = f' {self.unit}' if self.unit else ''
        bounds = f' [{self.bounds}]' if self.bounds else ''
        access = ' (read-only)' if self.read_only else ''
        return f'  {self.name} = {self.default!r}{unit}{bounds}{access}: {self.description}'

    def comment(self, indent: str = '', width: int = 99) -> list[str]:
        """Return the comment lines that describe the parameter in a config file."""
        facts = [self.unit] if self.unit else []
        facts += [self.bounds] if self.bounds else []
        facts.append('read-only' if self.read_only else 'may change while running')
        text = f'{self.description} ({"; ".join(facts)})'
        return textwrap.wrap(text, width, initial_indent=indent + '# ',
                             subsequent_indent=indent + '# ', break_on_hyphens=False)


NAME_CHARACTERS = frozenset('abcdefghijklmnopqrstuvwxyz0123456789_')


def _check_names(value: object) -> str | None:
    """Return why a list of joint names is refused (not ROS names, or one twice), or None."""
    names = list(value) if isinstance(value, (list, tuple)) else [value]
    for name in names:
        if (not isinstance(name, str) or not name or not set(name) <= NAME_CHARACTERS
                or name[0].isdigit()):
            return (f'{name!r} is not a joint name (lowercase letters, digits and underscores, '
                    'not starting with a digit)')
    if len(set(names)) != len(names):
        return f'a joint is named twice in {names!r}'
    return None


JOINTS = Param('joints', [], 'the joints of a rig of several (a hand), in order; empty: one '
               "joint, the rig's (the rig file gives them: config/hand.yaml)", read_only=True,
               names=True)
"""The joints of a graph of several: set once, under /** in config/, as the plant's rig names
them."""


SHARED = (
    Param('sample_rate', 1000.0, 'sample rate (paper: 1 kHz)', 1.0, 10000.0, read_only=True,
          unit='Hz'),
    Param('time_mode', 'realtime',
          'realtime: wall clock; lockstep: simulated time on /clock, one sample at a time',
          choices=('realtime', 'lockstep'), read_only=True),
)
"""Parameters every node on the sample stream needs: set once for all (the /** of config/)."""


def usage(description: str, params: Sequence[Param]) -> str:
    """Return the ``--help`` text of a node: its description and its parameters."""
    lines = [description.strip(), '', 'parameters (--ros-args -p name:=value):']
    lines += [p.help_line() for p in params]
    return '\n'.join(lines)
