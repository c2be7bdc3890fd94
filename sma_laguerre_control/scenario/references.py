"""Reference profiles (sim/references): the set points a run follows, in m."""

from __future__ import annotations

import math
import os
from typing import Any

from .files import checked_number, read_document, ScenarioError, Spec


class ReferenceProfile:
    """
    A reference over time: steps (levels, each for step_duration s) or a sine.

    ``value(t)`` is the reference at t seconds after the start (the last step holds after the
    end). ``scale`` and ``offset`` adapt a protocol to a rig: value = scale * profile + offset.
    """

    def __init__(self, profile: str, *, levels: list[float] | None = None,
                 step_duration: float = 0.0, amplitude: float = 0.0, offset: float = 0.0,
                 period: float = 1.0, name: str = '') -> None:
        if profile not in ('steps', 'sine'):
            raise ScenarioError(f'reference profile must be steps or sine, got {profile!r}')
        if profile == 'steps' and (not levels or not step_duration > 0.0):
            raise ScenarioError('a steps profile needs levels and step_duration > 0')
        if profile == 'sine' and not period > 0.0:
            raise ScenarioError('a sine profile needs period > 0')
        self.profile = profile
        self.levels = [float(v) for v in levels or ()]
        self.step_duration = float(step_duration)
        self.amplitude = float(amplitude)
        self.offset = float(offset)
        self.period = float(period)
        self.name = name

    @property
    def duration(self) -> float:
        """Return the protocol's length, s (a sine: one period)."""
        if self.profile == 'steps':
            return self.step_duration * len(self.levels)
        return self.period

    def value(self, t: float) -> float:
        """Return the reference at time t, m."""
        if self.profile == 'steps':
            index = int(t // self.step_duration) if t > 0.0 else 0
            return self.levels[min(index, len(self.levels) - 1)]
        return self.offset + self.amplitude * math.sin(2.0 * math.pi * t / self.period)

    def scaled(self, scale: float, offset: float) -> 'ReferenceProfile':
        """Return the profile scaled and shifted: scale * value + offset."""
        return ReferenceProfile(
            self.profile, levels=[scale * v + offset for v in self.levels],
            step_duration=self.step_duration, amplitude=scale * self.amplitude,
            offset=scale * self.offset + offset, period=self.period, name=self.name)


_REFERENCE_KEYS = {
    'steps': {'step_duration': Spec('s', 1e-3, 1e5)},
    'sine': {'amplitude': Spec('m', 0.0, 0.1), 'offset': Spec('m', -0.1, 0.1),
             'period': Spec('s', 1e-3, 1e5)},
}


def load_reference(name: str | os.PathLike[str],
                   sim: str | os.PathLike[str] | None = None) -> ReferenceProfile:
    """Load a reference profile from sim/references (or a path); errors name the key."""
    path, document = read_document(name, 'references', 'reference', sim)
    profile = document.get('profile')
    if profile not in _REFERENCE_KEYS:
        raise ScenarioError(f'{path}: profile must be steps or sine, got {profile!r}')
    allowed = {'kind', 'description', 'source', 'profile', *_REFERENCE_KEYS[profile]}
    if profile == 'steps':
        allowed.add('levels')
    for key in document:
        if key not in allowed:
            raise ScenarioError(f'{path}: unknown key {key!r} for a {profile} profile')
    values: dict[str, Any] = {}
    for key, spec in _REFERENCE_KEYS[profile].items():
        if key not in document:
            raise ScenarioError(f'{path}: missing key {key}')
        values[key] = checked_number(path, key, document[key], spec)
    if profile == 'steps':
        levels = document.get('levels')
        if not isinstance(levels, list) or not levels:
            raise ScenarioError(f'{path}: levels must be a non-empty list of metres')
        values['levels'] = [checked_number(path, f'levels[{i}]', v, Spec('m', -0.1, 0.1))
                            for i, v in enumerate(levels)]
    return ReferenceProfile(profile, name=path.stem, **values)
