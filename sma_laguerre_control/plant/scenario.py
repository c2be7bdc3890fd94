"""
Loading the scenario files of sim/: rig parameter sets and disturbance schedules.

Every parameter in a rig file is written as ``name: {value: V, unit: U, source: S}``; the
loader checks each section and key against the schema below and refuses, naming the key, an
unknown key, a missing one, a unit other than the schema's, a value that is not a number or
out of range, or an empty source. The files are YAML (PyYAML, imported here only, so the
physics itself stays numpy-free and yaml-free).

Where sim/ is found: an explicit path; else the environment variable
``SMA_LAGUERRE_CONTROL_SIM``; else ``share/sma_laguerre_control/sim`` or ``sim`` next to an
ancestor of this package (a colcon or pip install, or a checkout). The ament index is not
needed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import math
import os
from pathlib import Path
from typing import Any

from .rigs import Ambient
from .sensor import Sensor
from .wire import WireParameters

ENVIRONMENT_VARIABLE = 'SMA_LAGUERRE_CONTROL_SIM'


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class Spec:
    """What one parameter must be."""

    unit: str
    low: float
    high: float


_WIRE = {
    'length': Spec('m', 0.01, 2.0),
    'diameter': Spec('m', 25e-6, 1e-3),
    'density': Spec('kg/m3', 5000.0, 8000.0),
    'specific_heat': Spec('J/(kg K)', 300.0, 1000.0),
    'latent_heat': Spec('J/kg', 0.0, 40000.0),
    'austenite_start': Spec('degC', -50.0, 200.0),
    'austenite_finish': Spec('degC', -50.0, 200.0),
    'martensite_start': Spec('degC', -50.0, 200.0),
    'martensite_finish': Spec('degC', -50.0, 200.0),
    'reference_stress': Spec('Pa', 0.0, 600e6),
    'stress_influence': Spec('Pa/K', 1e6, 20e6),
    'modulus_austenite': Spec('Pa', 10e9, 120e9),
    'modulus_martensite': Spec('Pa', 10e9, 120e9),
    'max_transformation_strain': Spec('1', 0.0, 0.08),
    'orientation_stress_start': Spec('Pa', 0.0, 600e6),
    'orientation_stress_finish': Spec('Pa', 0.0, 600e6),
    'thermal_expansion': Spec('1/K', 0.0, 5e-5),
    'resistance_martensite': Spec('ohm', 0.01, 1000.0),
    'resistivity_ratio_austenite': Spec('1', 0.5, 1.5),
    'lead_resistance': Spec('ohm', 0.0, 100.0),
    'natural_convection': Spec('W/(m2 K)', 1.0, 500.0),
    'natural_convection_slope': Spec('W/(m2 K2)', 0.0, 10.0),
    'radiation': Spec('W/(m2 K)', 0.0, 50.0),
    'forced_convection_coefficient': Spec('W/(m2 K)', 0.0, 2000.0),
    'forced_convection_exponent': Spec('1', 0.1, 1.0),
}
_AMBIENT = {
    'temperature': Spec('degC', -40.0, 80.0),
    'air_speed': Spec('m/s', 0.0, 20.0),
}
_DRIVE = {'supply_limit': Spec('V', 0.1, 48.0)}
_SENSOR = {
    'noise_std': Spec('m', 0.0, 1e-3),
    'resolution': Spec('m', 0.0, 1e-3),
    'bias': Spec('m', -1e-2, 1e-2),
}
SCHEMAS: dict[str, dict[str, dict[str, Spec]]] = {
    'single_wire': {
        'wire': _WIRE, 'load': {'mass': Spec('kg', 0.0, 10.0)},
        'ambient': _AMBIENT, 'drive': _DRIVE, 'sensor': _SENSOR,
    },
    'antagonistic': {
        'wire': _WIRE,
        'mechanics': {
            'prestrain': Spec('1', 0.0, 0.08),
            'initial_stress': Spec('Pa', 0.0, 300e6),
            'spring_stiffness': Spec('N/m', 1.0, 1e5),
            'spring_rest_position': Spec('m', -0.01, 0.01),
        },
        'ambient': _AMBIENT, 'drive': _DRIVE, 'sensor': _SENSOR,
    },
}
"""Sections and keys of each kind of rig file."""


@dataclass(frozen=True)
class Rig:
    """A validated rig description; ``SingleWire`` and ``AntagonisticPair`` take one."""

    kind: str
    name: str
    path: Path
    wire: WireParameters
    ambient: Ambient
    supply_limit: float
    sensor: Mapping[str, float]
    load_mass: float = 0.0
    prestrain: float = 0.0
    initial_stress: float = 0.0
    spring_stiffness: float = 0.0
    spring_rest_position: float = 0.0
    sources: Mapping[str, str] | None = None

    def make_sensor(self, seed: int | None = None) -> Sensor:
        """Return the rig's displacement sensor with its noise seeded."""
        return Sensor(seed=seed, **self.sensor)


def package_directory(name: str, marker: str) -> Path:
    """
    Return the package's data folder ``name`` (sim, config), found above the installed package.

    ``share/sma_laguerre_control/<name>`` (colcon and pip installs) or ``<name>`` (a checkout),
    whichever first holds ``marker``; the ament index is not needed.
    """
    here = Path(__file__).resolve().parent
    for ancestor in here.parents:
        for candidate in (ancestor / 'share' / 'sma_laguerre_control' / name, ancestor / name):
            if (candidate / marker).exists():
                return candidate
    raise ScenarioError(f'cannot find the {name}/ folder above {here}')


def sim_directory(path: str | os.PathLike[str] | None = None) -> Path:
    """Return the sim/ folder: the path given, the environment variable, or the installed one."""
    if path is not None:
        found = Path(path)
        if not found.is_dir():
            raise ScenarioError(f'sim directory {found} does not exist')
        return found
    env = os.environ.get(ENVIRONMENT_VARIABLE)
    if env:
        return sim_directory(env)
    try:
        return package_directory('sim', 'rigs')
    except ScenarioError as error:
        raise ScenarioError(f'{error}; set {ENVIRONMENT_VARIABLE}') from None


def _read_yaml(path: Path) -> Any:
    import yaml
    try:
        text = path.read_text()
    except OSError as error:
        raise ScenarioError(f'{path}: cannot read: {error.strerror}') from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ScenarioError(f'{path}: not valid YAML: {error}') from None


def _document(name: str | os.PathLike[str], folder: str, kind: str,
              sim: str | os.PathLike[str] | None) -> tuple[Path, Mapping[str, Any]]:
    """Read a scenario file by name (in sim/<folder>) or path; check its kind and source."""
    path = Path(name)
    if path.suffix not in ('.yaml', '.yml'):
        path = sim_directory(sim) / folder / f'{name}.yaml'
    document = _read_yaml(path)
    if not isinstance(document, Mapping) or document.get('kind') != kind:
        raise ScenarioError(f'{path}: kind must be {kind}')
    if not isinstance(document.get('source'), str) or not document['source'].strip():
        raise ScenarioError(f'{path}: source must name where the {kind} come from')
    return path, document


def _number(path: Path, where: str, value: Any, spec: Spec) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f'{path}: {where} must be a finite number, got {value!r}')
    if not spec.low <= value <= spec.high:
        raise ScenarioError(
            f'{path}: {where} = {value!r} {spec.unit} is out of range '
            f'[{spec.low:g}, {spec.high:g}] {spec.unit}')
    return float(value)


def _parameter(path: Path, where: str, entry: Any, spec: Spec) -> tuple[float, str]:
    if not isinstance(entry, Mapping):
        raise ScenarioError(f'{path}: {where} must be {{value, unit, source}}, got {entry!r}')
    keys = set(entry)
    if keys != {'value', 'unit', 'source'}:
        missing = {'value', 'unit', 'source'} - keys
        extra = keys - {'value', 'unit', 'source'}
        detail = (f'missing {sorted(missing)}' if missing else '') + (
            f'{" and " if missing and extra else ""}unknown {sorted(extra)}' if extra else '')
        raise ScenarioError(f'{path}: {where}: {detail}')
    if entry['unit'] != spec.unit:
        raise ScenarioError(
            f'{path}: {where}.unit must be {spec.unit!r}, got {entry["unit"]!r}')
    source = entry['source']
    if not isinstance(source, str) or not source.strip():
        raise ScenarioError(f'{path}: {where}.source must name where the value comes from')
    return _number(path, f'{where}.value', entry['value'], spec), source


def _validated(path: Path, document: Any) -> tuple[str, dict[str, dict[str, float]],
                                                   dict[str, str]]:
    if not isinstance(document, Mapping):
        raise ScenarioError(f'{path}: a rig file must be a mapping, got {type(document).__name__}')
    kind = document.get('kind')
    if kind not in SCHEMAS:
        raise ScenarioError(f'{path}: kind must be one of {sorted(SCHEMAS)}, got {kind!r}')
    schema = SCHEMAS[kind]
    allowed = set(schema) | {'kind', 'description'}
    for section in document:
        if section not in allowed:
            raise ScenarioError(f'{path}: unknown section {section!r} for a {kind} rig')
    values: dict[str, dict[str, float]] = {}
    sources: dict[str, str] = {}
    for section, specs in schema.items():
        entries = document.get(section)
        if not isinstance(entries, Mapping):
            raise ScenarioError(f'{path}: missing section {section!r}')
        for key in entries:
            if key not in specs:
                raise ScenarioError(f'{path}: unknown key {section}.{key}')
        values[section] = {}
        for key, spec in specs.items():
            if key not in entries:
                raise ScenarioError(f'{path}: missing key {section}.{key}')
            value, source = _parameter(path, f'{section}.{key}', entries[key], spec)
            values[section][key] = value
            sources[f'{section}.{key}'] = source
    return kind, values, sources


def _check_consistency(path: Path, wire: dict[str, float]) -> None:
    order = ('martensite_finish', 'martensite_start', 'austenite_start', 'austenite_finish')
    temps = [wire[k] for k in order]
    if not (temps[0] < temps[1] <= temps[2] < temps[3]):
        raise ScenarioError(
            f'{path}: wire transformation temperatures must satisfy Mf < Ms <= As < Af, got '
            + ', '.join(f'{k}={wire[k]:g}' for k in order))
    if not wire['orientation_stress_start'] < wire['orientation_stress_finish']:
        raise ScenarioError(
            f'{path}: wire.orientation_stress_start must be below orientation_stress_finish')


def load_rig(name: str | os.PathLike[str], sim: str | os.PathLike[str] | None = None) -> Rig:
    """
    Load and validate a rig file.

    Parameters
    ----------
    name:
        A rig name in sim/rigs ('single_wire', 'antagonistic') or a path to a YAML file.
    sim:
        The sim/ folder (default: see ``sim_directory``).

    Raises
    ------
    ScenarioError
        With the file and the key, if the file is missing, broken or invalid.

    """
    path = Path(name)
    if path.suffix not in ('.yaml', '.yml'):
        path = sim_directory(sim) / 'rigs' / f'{name}.yaml'
    kind, values, sources = _validated(path, _read_yaml(path))
    _check_consistency(path, values['wire'])
    rig = {
        'kind': kind, 'name': path.stem, 'path': path,
        'wire': WireParameters(**values['wire']),
        'ambient': Ambient(**values['ambient']),
        'supply_limit': values['drive']['supply_limit'],
        'sensor': dict(values['sensor']), 'sources': sources,
    }
    if kind == 'single_wire':
        rig['load_mass'] = values['load']['mass']
    else:
        rig.update(values['mechanics'])
    return Rig(**rig)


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

    _FIELDS = {'air_speed': _AMBIENT['air_speed'], 'ambient_temperature': _AMBIENT['temperature']}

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
    path, document = _document(name, 'disturbances', 'disturbances', sim)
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
        start = _number(path, f'{where}.start', entry['start'], Spec('s', 0.0, 1e6))
        end = _number(path, f'{where}.end', entry['end'], Spec('s', 0.0, 1e6))
        if not start < end:
            raise ScenarioError(f'{path}: {where}: start must be before end')
        fields = {key: _number(path, f'{where}.{key}', entry[key], spec)
                  for key, spec in DisturbanceSchedule._FIELDS.items() if key in entry}
        if not fields:
            raise ScenarioError(f'{path}: {where} sets neither air_speed nor ambient_temperature')
        events.append(DisturbanceEvent(start, end, **fields))
    return DisturbanceSchedule(events, path.stem)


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
    path, document = _document(name, 'references', 'reference', sim)
    profile = document.get('profile')
    if profile not in _REFERENCE_KEYS:
        raise ScenarioError(f'{path}: profile must be steps or sine, got {profile!r}')
    allowed = {'kind', 'description', 'source', 'profile', *_REFERENCE_KEYS[profile]}
    if profile == 'steps':
        allowed.add('levels')
    for key in document:
        if key not in allowed:
            raise ScenarioError(f'{path}: unknown key {key!r} for a {profile} profile')
    values = {}
    for key, spec in _REFERENCE_KEYS[profile].items():
        if key not in document:
            raise ScenarioError(f'{path}: missing key {key}')
        values[key] = _number(path, key, document[key], spec)
    if profile == 'steps':
        levels = document.get('levels')
        if not isinstance(levels, list) or not levels:
            raise ScenarioError(f'{path}: levels must be a non-empty list of metres')
        values['levels'] = [_number(path, f'levels[{i}]', v, Spec('m', -0.1, 0.1))
                            for i, v in enumerate(levels)]
    return ReferenceProfile(profile, name=path.stem, **values)
