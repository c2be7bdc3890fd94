"""
Reading the scenario files of sim/: where sim/ is, YAML, and values with units.

Where sim/ is found: an explicit path; else the environment variable
``SMA_LAGUERRE_CONTROL_SIM``; else ``share/sma_laguerre_control/sim`` or ``sim`` next to an
ancestor of this package (a colcon or pip install, or a checkout). The ament index is not
needed.

Every value in a scenario file is checked against a ``Spec`` (unit and range); a refusal is a
``ScenarioError`` naming the file and the key. The files are YAML (PyYAML, imported here only,
so the physics itself stays yaml-free).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import math
import os
from pathlib import Path
from typing import Any

from ..resources import package_directory


ENVIRONMENT_VARIABLE = 'SMA_LAGUERRE_CONTROL_SIM'


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class Spec:
    """What one parameter must be."""

    unit: str
    low: float
    high: float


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
    except FileNotFoundError as error:
        raise ScenarioError(f'{error}; set {ENVIRONMENT_VARIABLE}') from None


def read_yaml(path: Path) -> Any:
    """Return the YAML document of a file; refuse an unreadable or broken one."""
    import yaml
    try:
        text = path.read_text()
    except OSError as error:
        raise ScenarioError(f'{path}: cannot read: {error.strerror}') from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ScenarioError(f'{path}: not valid YAML: {error}') from None


def read_document(name: str | os.PathLike[str], folder: str, kind: str,
                  sim: str | os.PathLike[str] | None) -> tuple[Path, Mapping[str, Any]]:
    """Read a scenario file by name (in sim/<folder>) or path; check its kind and source."""
    path = Path(name)
    if path.suffix not in ('.yaml', '.yml'):
        path = sim_directory(sim) / folder / f'{name}.yaml'
    document = read_yaml(path)
    if not isinstance(document, Mapping) or document.get('kind') != kind:
        raise ScenarioError(f'{path}: kind must be {kind}')
    if not isinstance(document.get('source'), str) or not document['source'].strip():
        raise ScenarioError(f'{path}: source must name where the {kind} come from')
    return path, document


def checked_number(path: Path, where: str, value: Any, spec: Spec) -> float:
    """Return ``value`` as a float if it is a finite number within the range of ``spec``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f'{path}: {where} must be a finite number, got {value!r}')
    if not spec.low <= value <= spec.high:
        raise ScenarioError(
            f'{path}: {where} = {value!r} {spec.unit} is out of range '
            f'[{spec.low:g}, {spec.high:g}] {spec.unit}')
    return float(value)


def checked_parameter(path: Path, where: str, entry: Any, spec: Spec) -> tuple[float, str]:
    """Return (value, source) of an entry ``{value, unit, source}`` checked against ``spec``."""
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
    return checked_number(path, f'{where}.value', entry['value'], spec), source
