"""
Rig files (sim/rigs): the parameter sets of the two rigs, checked against their schema.

Every parameter in a rig file is written as ``name: {value: V, unit: U, source: S}``; the
loader checks each section and key against the schema below and refuses, naming the key, an
unknown key, a missing one, a unit other than the schema's, a value that is not a number or
out of range, or an empty source. The files are YAML (read by ``files``; the physics
itself stays yaml-free).

A file of kind ``hand`` holds several joints in one rig; ``scenario.hands`` loads it
(``load_hand``; ``load_any_rig`` takes either kind of file), and ``load_rig`` refuses it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import os
from pathlib import Path
from typing import Any

from .files import checked_parameter, read_yaml, ScenarioError, sim_directory, Spec
from ..plant.rigs import Ambient, AntagonisticPair, SingleWire
from ..plant.sensor import Sensor
from ..plant.wire import WireParameters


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


AMBIENT = {
    'temperature': Spec('degC', -40.0, 80.0),
    'air_speed': Spec('m/s', 0.0, 20.0),
}


DRIVE = {'supply_limit': Spec('V', 0.1, 48.0)}


_SENSOR = {
    'noise_std': Spec('m', 0.0, 1e-3),
    'resolution': Spec('m', 0.0, 1e-3),
    'bias': Spec('m', -1e-2, 1e-2),
}


SCHEMAS: dict[str, dict[str, dict[str, Spec]]] = {
    'single_wire': {
        'wire': _WIRE, 'load': {'mass': Spec('kg', 0.0, 10.0)},
        'ambient': AMBIENT, 'drive': DRIVE, 'sensor': _SENSOR,
    },
    'antagonistic': {
        'wire': _WIRE,
        'mechanics': {
            'prestrain': Spec('1', 0.0, 0.08),
            'initial_stress': Spec('Pa', 0.0, 300e6),
            'spring_stiffness': Spec('N/m', 1.0, 1e5),
            'spring_rest_position': Spec('m', -0.01, 0.01),
        },
        'ambient': AMBIENT, 'drive': DRIVE, 'sensor': _SENSOR,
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

    def build(self, seed: int | None = None) -> SingleWire | AntagonisticPair:
        """Return the simulated rig these parameters describe (SingleWire, AntagonisticPair)."""
        if self.kind == 'single_wire':
            return SingleWire(self, seed)
        return AntagonisticPair(self, seed)


def checked_sections(path: Path, document: Mapping[str, Any],
                     schema: Mapping[str, Mapping[str, Spec]], where: str = '',
                     partial: bool = False) -> tuple[dict[str, dict[str, float]],
                                                     dict[str, str]]:
    """
    Return (values, sources) of a document's sections, each checked against ``schema``.

    ``where`` prefixes the key in the messages (a hand names its joint there). With
    ``partial`` (a hand's overrides) a section or a key may be left out; an unknown one is
    still refused.
    """
    values: dict[str, dict[str, float]] = {}
    sources: dict[str, str] = {}
    for section, specs in schema.items():
        entries = document.get(section)
        if partial and entries is None:
            continue
        if not isinstance(entries, Mapping):
            raise ScenarioError(f'{path}: {where}missing section {section!r}')
        for key in entries:
            if key not in specs:
                raise ScenarioError(f'{path}: {where}unknown key {section}.{key}')
        values[section] = {}
        for key, spec in specs.items():
            if key not in entries:
                if partial:
                    continue
                raise ScenarioError(f'{path}: {where}missing key {section}.{key}')
            value, source = checked_parameter(path, f'{where}{section}.{key}', entries[key],
                                              spec)
            values[section][key] = value
            sources[f'{section}.{key}'] = source
    return values, sources


def _validated(path: Path, document: Any) -> tuple[str, dict[str, dict[str, float]],
                                                   dict[str, str]]:
    if not isinstance(document, Mapping):
        raise ScenarioError(f'{path}: a rig file must be a mapping, got {type(document).__name__}')
    kind = document.get('kind')
    if kind not in SCHEMAS:
        hint = ' (a hand of several joints: scenario.hands.load_hand)' if kind == 'hand' else ''
        raise ScenarioError(f'{path}: kind must be one of {sorted(SCHEMAS)}, got {kind!r}{hint}')
    schema = SCHEMAS[kind]
    allowed = set(schema) | {'kind', 'description'}
    for section in document:
        if section not in allowed:
            raise ScenarioError(f'{path}: unknown section {section!r} for a {kind} rig')
    values, sources = checked_sections(path, document, schema)
    return kind, values, sources


def check_consistency(path: Path, wire: Mapping[str, float], where: str = '') -> None:
    """Refuse a wire whose transformation temperatures or orientation stresses are disordered."""
    order = ('martensite_finish', 'martensite_start', 'austenite_start', 'austenite_finish')
    temps = [wire[k] for k in order]
    if not (temps[0] < temps[1] <= temps[2] < temps[3]):
        raise ScenarioError(
            f'{path}: {where}wire transformation temperatures must satisfy Mf < Ms <= As < Af, '
            'got ' + ', '.join(f'{k}={wire[k]:g}' for k in order))
    if not wire['orientation_stress_start'] < wire['orientation_stress_finish']:
        raise ScenarioError(
            f'{path}: {where}wire.orientation_stress_start must be below '
            'orientation_stress_finish')


def rig_path(name: str | os.PathLike[str], sim: str | os.PathLike[str] | None = None) -> Path:
    """Return the file of a rig name in sim/rigs, or the path itself if it ends in .yaml/.yml."""
    path = Path(name)
    if path.suffix not in ('.yaml', '.yml'):
        path = sim_directory(sim) / 'rigs' / f'{name}.yaml'
    return path


def read_rig_values(path: Path, document: Any) -> tuple[str, dict[str, dict[str, float]],
                                                        dict[str, str]]:
    """Return (kind, values by section, sources by key) of a one-joint rig document, checked."""
    kind, values, sources = _validated(path, document)
    check_consistency(path, values['wire'])
    return kind, values, sources


def make_rig(kind: str, name: str, path: Path, values: Mapping[str, Mapping[str, float]],
             sources: Mapping[str, str]) -> Rig:
    """Return the ``Rig`` of checked values (``read_rig_values``: by section and key)."""
    rig: dict[str, Any] = {
        'kind': kind, 'name': name, 'path': path,
        'wire': WireParameters(**values['wire']),
        'ambient': Ambient(**values['ambient']),
        'supply_limit': values['drive']['supply_limit'],
        'sensor': dict(values['sensor']), 'sources': dict(sources),
    }
    if kind == 'single_wire':
        rig['load_mass'] = values['load']['mass']
    else:
        rig.update(values['mechanics'])
    return Rig(**rig)


def rig_from_document(path: Path, document: Any) -> Rig:
    """Return the ``Rig`` of a one-joint rig document read from ``path``, validated."""
    kind, values, sources = read_rig_values(path, document)
    return make_rig(kind, path.stem, path, values, sources)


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
        With the file and the key, if the file is missing, broken or invalid, or if it is a
        hand (``scenario.hands.load_hand`` loads those).

    """
    path = rig_path(name, sim)
    return rig_from_document(path, read_yaml(path))
