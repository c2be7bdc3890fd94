"""Reference profiles (sim/references): the set points a run follows, in m."""

from __future__ import annotations

import math
import os
from typing import Any

from .files import checked_number, read_document, ScenarioError, Spec

PROFILES = ('steps', 'sine', 'chirp')
"""The kinds of reference profile."""
_CHOICES = 'steps, sine or chirp'


class ReferenceProfile:
    """
    A reference over time: steps (levels, each for step_duration s), a sine or a chirp.

    ``value(t)`` is the reference at t seconds after the start (the last step holds after the
    end). ``scale`` and ``offset`` adapt a protocol to a rig: value = scale * profile + offset.

    A sine and a chirp are ``offset + amplitude * sin(phase(t))``. The sine's phase is
    2 pi t / period. The chirp is a logarithmic sweep from ``start_frequency`` f0 to
    ``end_frequency`` f1 (Hz) over ``sweep_duration`` T (s): with k = f1 / f0, its frequency
    is f(t) = f0 k^(t / T) and its phase the integral of 2 pi f,

        phase(t) = 2 pi f0 T (k^(t / T) - 1) / ln k    for 0 <= t <= T,

    continued at f0 before 0 (2 pi f0 t) and at f1 after T (phase(T) + 2 pi f1 (t - T)): the
    value, its phase and its frequency are continuous; each octave takes the same time.
    """

    def __init__(self, profile: str, *, levels: list[float] | None = None,
                 step_duration: float = 0.0, amplitude: float = 0.0, offset: float = 0.0,
                 period: float = 1.0, start_frequency: float = 0.0, end_frequency: float = 0.0,
                 sweep_duration: float = 0.0, name: str = '') -> None:
        if profile not in PROFILES:
            raise ScenarioError(f'reference profile must be {_CHOICES}, got {profile!r}')
        if profile == 'steps' and (not levels or not step_duration > 0.0):
            raise ScenarioError('a steps profile needs levels and step_duration > 0')
        if profile == 'sine' and not period > 0.0:
            raise ScenarioError('a sine profile needs period > 0')
        if profile == 'chirp':
            if not (start_frequency > 0.0 and end_frequency > 0.0 and sweep_duration > 0.0):
                raise ScenarioError('a chirp profile needs start_frequency > 0, '
                                    'end_frequency > 0 and sweep_duration > 0')
            if start_frequency == end_frequency:
                raise ScenarioError('a chirp needs start_frequency != end_frequency (at one '
                                    'frequency it is a sine profile)')
        self.profile = profile
        self.levels = [float(v) for v in levels or ()]
        self.step_duration = float(step_duration)
        self.amplitude = float(amplitude)
        self.offset = float(offset)
        self.period = float(period)
        self.start_frequency = float(start_frequency)
        self.end_frequency = float(end_frequency)
        self.sweep_duration = float(sweep_duration)
        self.name = name

    @property
    def duration(self) -> float:
        """Return the protocol's length, s (a sine: one period; a chirp: its sweep)."""
        if self.profile == 'steps':
            return self.step_duration * len(self.levels)
        if self.profile == 'chirp':
            return self.sweep_duration
        return self.period

    def frequency(self, t: float) -> float:
        """Return the frequency of a sine or a chirp at time t, Hz."""
        if self.profile == 'sine':
            return 1.0 / self.period
        if self.profile == 'chirp':
            f0, f1, sweep = self.start_frequency, self.end_frequency, self.sweep_duration
            return f0 * math.pow(f1 / f0, min(max(t, 0.0), sweep) / sweep)
        raise ValueError('a steps profile has no frequency')

    def phase(self, t: float) -> float:
        """Return the phase of a sine or a chirp at time t, rad (the class docstring)."""
        if self.profile == 'sine':
            return 2.0 * math.pi * t / self.period
        if self.profile == 'chirp':
            f0, f1, sweep = self.start_frequency, self.end_frequency, self.sweep_duration
            if t < 0.0:
                return 2.0 * math.pi * f0 * t
            k = f1 / f0
            within = min(t, sweep)
            swept = 2.0 * math.pi * f0 * sweep * (math.pow(k, within / sweep) - 1.0) / math.log(k)
            return swept + 2.0 * math.pi * f1 * (t - within)
        raise ValueError('a steps profile has no phase')

    def value(self, t: float) -> float:
        """Return the reference at time t, m."""
        if self.profile == 'steps':
            index = int(t // self.step_duration) if t > 0.0 else 0
            return self.levels[min(index, len(self.levels) - 1)]
        return self.offset + self.amplitude * math.sin(self.phase(t))

    def scaled(self, scale: float, offset: float) -> 'ReferenceProfile':
        """Return the profile scaled and shifted: scale * value + offset."""
        return ReferenceProfile(
            self.profile, levels=[scale * v + offset for v in self.levels],
            step_duration=self.step_duration, amplitude=scale * self.amplitude,
            offset=scale * self.offset + offset, period=self.period,
            start_frequency=self.start_frequency, end_frequency=self.end_frequency,
            sweep_duration=self.sweep_duration, name=self.name)


_FREQUENCY = Spec('Hz', 1e-4, 100.0)
"""A sine's or a chirp's frequency: up to 100 Hz, a tenth of the loop's 1 kHz sample rate."""
_REFERENCE_KEYS = {
    'steps': {'step_duration': Spec('s', 1e-3, 1e5)},
    'sine': {'amplitude': Spec('m', 0.0, 0.1), 'offset': Spec('m', -0.1, 0.1),
             'period': Spec('s', 1e-3, 1e5)},
    'chirp': {'amplitude': Spec('m', 0.0, 0.1), 'offset': Spec('m', -0.1, 0.1),
              'start_frequency': _FREQUENCY, 'end_frequency': _FREQUENCY,
              'sweep_duration': Spec('s', 1e-3, 1e5)},
}


def load_reference(name: str | os.PathLike[str],
                   sim: str | os.PathLike[str] | None = None) -> ReferenceProfile:
    """Load a reference profile from sim/references (or a path); errors name the key."""
    path, document = read_document(name, 'references', 'reference', sim)
    profile = document.get('profile')
    if profile not in _REFERENCE_KEYS:
        raise ScenarioError(f'{path}: profile must be {_CHOICES}, got {profile!r}')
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
    if profile == 'chirp' and values['start_frequency'] == values['end_frequency']:
        raise ScenarioError(f'{path}: start_frequency and end_frequency are both '
                            f'{values["start_frequency"]:g} Hz: a chirp sweeps between two '
                            'frequencies (at one, use a sine profile)')
    return ReferenceProfile(profile, name=path.stem, **values)


_JOINT_KEYS = {'profile', 'scale', 'offset', 'delay', 'rest'}
_JOINT_NUMBERS = {'scale': Spec('1', -100.0, 100.0), 'offset': Spec('m', -0.1, 0.1),
                  'delay': Spec('s', 0.0, 1e5), 'rest': Spec('m', -0.1, 0.1)}


class JointsReference:
    """
    The references of several joints (a hand): one profile per joint, each with its delay.

    Joint k follows ``profiles[k]`` (already scaled and shifted) from ``delays[k]`` seconds on,
    and holds ``rests[k]`` before: so that the joints of a hand step at times of their own.
    ``values(t, out)`` writes every joint's reference at t into ``out`` (no allocation).
    ``length`` caps the protocol (None: the longest joint's delay and profile).
    """

    def __init__(self, joints: list[str], profiles: list[ReferenceProfile],
                 delays: list[float], rests: list[float], name: str = '',
                 length: float | None = None) -> None:
        if not joints or not len(joints) == len(profiles) == len(delays) == len(rests):
            raise ScenarioError('a joints reference needs one profile, delay and rest per joint')
        self.joints = list(joints)
        self.profiles = list(profiles)
        self.delays = [float(d) for d in delays]
        self.rests = [float(r) for r in rests]
        self.name = name
        self.length = None if length is None else float(length)

    @property
    def duration(self) -> float:
        """Return the protocol's length, s: ``length``, else the longest delay and profile."""
        if self.length is not None:
            return self.length
        return max(d + p.duration for d, p in zip(self.delays, self.profiles))

    def value(self, joint: int, t: float) -> float:
        """Return joint ``joint``'s reference at time t, m."""
        delay = self.delays[joint]
        return self.profiles[joint].value(t - delay) if t >= delay else self.rests[joint]

    def values(self, t: float, out: list[float]) -> list[float]:
        """Write every joint's reference at time t into ``out``, in joint order; return it."""
        for k in range(len(self.joints)):
            out[k] = self.value(k, t)
        return out


def load_joints_reference(name: str | os.PathLike[str],
                          sim: str | os.PathLike[str] | None = None) -> JointsReference:
    """
    Load the references of several joints from sim/references (or a path).

    A file of ``kind: joints_reference`` lists, under ``joints``, each joint by name in the
    hand's order: ``profile`` (a reference file of sim/references, or a path), and optionally
    ``scale`` (1) and ``offset`` (0 m), which adapt it (value = scale * profile + offset),
    ``delay`` (0 s: when the joint starts its profile) and ``rest`` (m: its reference
    before; by default the profile's first value, so that the start is no step); at the top,
    ``duration`` (s, optional) caps the protocol. Errors name the file, the joint and the key.
    """
    path, document = read_document(name, 'references', 'joints_reference', sim)
    for key in document:
        if key not in ('kind', 'description', 'source', 'joints', 'duration'):
            raise ScenarioError(f'{path}: unknown key {key!r} for a joints reference')
    length = (checked_number(path, 'duration', document['duration'], Spec('s', 1e-3, 1e5))
              if 'duration' in document else None)
    entries = document.get('joints')
    if not isinstance(entries, dict) or not entries:
        raise ScenarioError(f'{path}: joints must map each joint name to its profile')
    joints, profiles, delays, rests = [], [], [], []
    for joint, entry in entries.items():
        where = f'joint {joint!r}'
        if not isinstance(entry, dict) or 'profile' not in entry:
            raise ScenarioError(f'{path}: {where}: give at least its profile')
        unknown = set(entry) - _JOINT_KEYS
        if unknown:
            raise ScenarioError(f'{path}: {where}: unknown key {sorted(unknown)[0]!r}')
        numbers = {key: checked_number(path, f'{where}: {key}', entry[key], spec)
                   for key, spec in _JOINT_NUMBERS.items() if key in entry}
        profile_name = entry['profile']
        if not isinstance(profile_name, str):
            raise ScenarioError(f'{path}: {where}: profile must name a reference file')
        if profile_name.endswith(('.yaml', '.yml')) and not os.path.isabs(profile_name):
            profile_name = str(path.parent / profile_name)
        try:
            profile = load_reference(profile_name, sim)
        except ScenarioError as error:
            raise ScenarioError(f'{path}: {where}: {error}') from None
        joints.append(str(joint))
        profiles.append(profile.scaled(numbers.get('scale', 1.0), numbers.get('offset', 0.0)))
        delays.append(numbers.get('delay', 0.0))
        rests.append(numbers.get('rest', profiles[-1].value(0.0)))
    return JointsReference(joints, profiles, delays, rests, name=path.stem, length=length)
