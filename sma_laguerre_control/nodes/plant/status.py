"""The plant's /diagnostics: one status, from the time mode, the backend and the safety layer."""

from __future__ import annotations

from time import monotonic
from typing import Any

from .lockstep import Lockstep
from .state import Backend, PlantState
from ..diagnostics import ERROR, OK, WARN


def report(state: PlantState, backend: Backend,
           lockstep: Lockstep | None) -> tuple[Any, str, dict[str, Any]]:
    """Return the plant's level, message and key values (once a second, never per sample)."""
    counts, commands, safety = state.counts, state.commands, state.safety
    level, message = OK, 'running'
    if lockstep is not None and lockstep.waiting:
        message = f'waiting to start: {lockstep.waiting}'
    if commands.clamped:
        level, message = WARN, (f'{commands.clamped} commands outside [0, {commands.limit:g}] V '
                                'clamped')
    if lockstep is not None and counts.lockstep_timeouts:
        level, message = WARN, (f'{counts.lockstep_timeouts} lockstep timeouts (command not '
                                'answered)')
    if lockstep is None and state.samples and counts.missed > 0.05 * state.samples:
        level, message = ERROR, f'{counts.missed} of {state.samples} sample periods missed'
    if commands.lapsed:
        level, message = ERROR, 'no command: applying 0 V'
    # after the lapse: a lost device or a host fault is why none came
    level, message = backend.status(level, message)
    if safety.tripped:
        level, message = ERROR, f'safety trip, 0 V: {safety.reason}'
    elif not safety.armed:  # WARN, or said beside a worse status
        disarmed = 'disarmed: 0 V on every wire (~/arm true arms)'
        level, message = (WARN, disarmed) if level == OK else (level, f'{message}; {disarmed}')
    rig = state.rig
    elapsed = monotonic() - state.started if state.started else 0.0
    published = state.samples - counts.missed
    values: dict[str, Any] = {
        'samples': state.samples, 'simulated time s': state.samples * state.dt,
        'missed samples': counts.missed, 'command timeouts': commands.lapses,
        'achieved rate Hz': published / elapsed if elapsed > 0.0 else 0.0,
        'recorder waits': counts.recorder_waits, 'input V': state.applied,
        'clamped commands': commands.clamped, 'lockstep timeouts': counts.lockstep_timeouts,
        'late samples': counts.late, 'max period s': counts.max_period,
        'air speed m/s': rig.air_speed, 'ambient degC': rig.ambient_temperature}
    values.update(backend.values())
    values.update({'armed': safety.armed, 'safety trips': safety.trips,
                   'over-temperature trips': safety.over_temperature_trips,
                   'energy trips': safety.energy_trips,
                   'voltage-limited commands': safety.limited,
                   'last safety trip': safety.last_trip or 'none'})
    single = safety.channels == 1
    for i, name in enumerate(safety.names):
        prefix = '' if single else f'{name} '
        values[f'{prefix}estimated temperature degC'] = safety.estimates[i].temperature
        values[f'{prefix}energy in window J'] = safety.windows[i].total
        values[f'{prefix}resistance ohm'] = safety.resistance[i]
    return level, message, values
