"""Disturbance schedules (sim/disturbances): ambient inputs that change during a run."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import math
import os
from typing import Any

from .files import checked_number, read_document, ScenarioError, Spec
from .rigs import AMBIENT


@dataclass(frozen=True)
class DisturbanceEvent:
    """One interval in which an ambient input differs from the rig's own value."""

    start: float
    end: float
    air_speed: float | None = None
    ambient_temperature: float | None = None


class DisturbanceSchedule:
    """
    Piecewise-constant disturbances over time, applied to a rig while it runs.

    ``apply(rig, t)`` sets the rig's ``air_speed`` and ``ambient_temperature`` to the values in
    force at time t (the rig's own ambient values outside the events). Cheap enough for every
    sample: it only acts when an event starts or ends.
    """

    _FIELDS = {'air_speed': AMBIENT['air_speed'], 'ambient_temperature': AMBIENT['temperature']}

    def __init__(self, events: list[DisturbanceEvent], name: str = '') -> None:
        self.name = name
        self.events = sorted(events, key=lambda e: e.start)
        self._boundaries = sorted({t for e in self.events for t in (e.start, e.end)})
        self._base: dict[str, float] | None = None
        self._valid_from = math.inf  # the values set hold for t in [valid_from, valid_until)
        self._valid_until = -math.inf

    def active(self, t: float) -> tuple[int, ...]:
        """Return the indices of the events in force at time t (s)."""
        return tuple(i for i, e in enumerate(self.events) if e.start <= t < e.end)

    def apply(self, rig: Any, t: float) -> None:
        """Set the rig's disturbance inputs for time t (cheap unless an event starts or ends)."""
        if self._valid_from <= t < self._valid_until:
            return
        if self._base is None:
            self._base = {'air_speed': rig.air_speed,
                          'ambient_temperature': rig.ambient_temperature}
        values = dict(self._base)
        for i in self.active(t):
            event = self.events[i]
            for field in self._FIELDS:
                value = getattr(event, field)
                if value is not None:
                    values[field] = value
        rig.air_speed = values['air_speed']
        rig.ambient_temperature = values['ambient_temperature']
        earlier = [b for b in self._boundaries if b <= t]
        later = [b for b in self._boundaries if b > t]
        self._valid_from = earlier[-1] if earlier else -math.inf
        self._valid_until = later[0] if later else math.inf


def load_disturbances(name: str | os.PathLike[str],
                      sim: str | os.PathLike[str] | None = None) -> DisturbanceSchedule:
    """Load a disturbance schedule from sim/disturbances (or a path); errors name the key."""
    path, document = read_document(name, 'disturbances', 'disturbances', sim)
    for key in document:
        if key not in ('kind', 'description', 'source', 'events'):
            raise ScenarioError(f'{path}: unknown key {key!r}')
    raw = document.get('events')
    if not isinstance(raw, list) or not raw:
        raise ScenarioError(f'{path}: events must be a non-empty list')
    events = []
    for i, entry in enumerate(raw):
        where = f'events[{i}]'
        if not isinstance(entry, Mapping):
            raise ScenarioError(f'{path}: {where} must be a mapping')
        for key in entry:
            if key not in ('start', 'end', *DisturbanceSchedule._FIELDS):
                raise ScenarioError(f'{path}: unknown key {where}.{key}')
        for key in ('start', 'end'):
            if key not in entry:
                raise ScenarioError(f'{path}: missing key {where}.{key}')
        start = checked_number(path, f'{where}.start', entry['start'], Spec('s', 0.0, 1e6))
        end = checked_number(path, f'{where}.end', entry['end'], Spec('s', 0.0, 1e6))
        if not start < end:
            raise ScenarioError(f'{path}: {where}: start must be before end')
        fields = {key: checked_number(path, f'{where}.{key}', entry[key], spec)
                  for key, spec in DisturbanceSchedule._FIELDS.items() if key in entry}
        if not fields:
            raise ScenarioError(f'{path}: {where} sets neither air_speed nor ambient_temperature')
        events.append(DisturbanceEvent(start, end, **fields))
    return DisturbanceSchedule(events, path.stem)
