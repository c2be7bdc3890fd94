"""
Hand files (sim/rigs, ``kind: hand``): several joints in one rig, each checked as a rig file.

The format (docs/rigs.md, "A hand: several joints in one rig")::

    kind: hand
    description: ...                     # optional
    ambient:                             # the hand's: one air, one temperature
      temperature: {value: 25.0, unit: degC, source: ...}
      air_speed: {value: 0.0, unit: m/s, source: ...}
    drive:                               # the hand's: one supply
      supply_limit: {value: 3.0, unit: V, source: ...}
    joints:                              # in order: the order of the commands and the wires
      - name: thumb                      # a ROS joint name, unique in the hand
        kind: antagonistic               # single_wire or antagonistic
        description: ...                 # optional
        base: antagonistic               # a rig of sim/rigs, or a .yaml path (relative to
        overrides:                       # this file): its sections, these values over them
          wire:
            length: {value: 0.16, unit: m, source: ...}
          mechanics:
            spring_stiffness: {value: 2500.0, unit: N/m, source: ...}
      - name: index
        kind: single_wire
        wire: {...}                      # or every section of the kind, in full, as in a
        load: {...}                      # rig file of that kind
        sensor: {...}

A joint's sections are those of its kind (``rigs.SCHEMAS``) without ``ambient`` and
``drive``, which are the hand's: every joint gets the hand's ambient and supply limit, and a
joint (or its overrides) that sets them is refused. A joint has either a ``base`` (with
``overrides``, optional) or all its sections in full, not both. A base is loaded as a rig file
(every refusal of ``load_rig`` applies to it) and must be of the joint's kind; its ambient and
drive are not used. An override is one ``{value, unit, source}`` entry over the base's, checked
against the schema as in a rig file; the merged wire is checked again (Mf < Ms <= As < Af).
Each value keeps its source: the base's where the hand does not override it.

Refused, with ``ScenarioError`` naming the file, the joint and the key: everything a rig file
is refused for (an unknown, missing or out-of-range key, a wrong unit, a value that is not a
number, an empty source), a joint name that is not a ROS joint name (``plant.hand.JOINT_NAME``)
or is given twice, an unknown kind of joint, an unknown key of a joint, a base of another kind
or that cannot be loaded, and no joints at all.

*Decision*: the supply limit is the hand's, not a joint's. A hand has one supply and one
driver board, the ``Actuator`` interface and the nodes' safety layer have one voltage limit,
and the controller's command limits are the supply's: one number keeps them in step. A joint
that must see less than the supply is limited by its controller's ``voltage_max``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import os
from pathlib import Path
from typing import Any

from .files import read_yaml, ScenarioError, Spec
from .rigs import (AMBIENT, check_consistency, checked_sections, DRIVE, make_rig,
                   read_rig_values, Rig, rig_from_document, rig_path, SCHEMAS)
from ..plant.hand import check_joint_name, Hand, HandSensor, joint_seeds, wire_names
from ..plant.rigs import Ambient
from ..plant.wire import WireParameters

HAND_SECTIONS = {'ambient': AMBIENT, 'drive': DRIVE}
"""The sections of a hand file that are the hand's, with their keys."""

HAND_KEYS = frozenset({'kind', 'description', 'joints'} | set(HAND_SECTIONS))
"""The top-level keys of a hand file."""

JOINT_SCHEMAS: dict[str, dict[str, dict[str, Spec]]] = {
    kind: {section: keys for section, keys in schema.items() if section not in HAND_SECTIONS}
    for kind, schema in SCHEMAS.items()}
"""The sections of a joint of each kind: its rig file's, less the hand's."""


@dataclass(frozen=True)
class HandJoint:
    """One joint of a hand: its name, its rig's parameters, and the base file they start from."""

    name: str
    rig: Rig
    """The joint's parameters: a ``Rig`` of its kind, with the hand's ambient and supply."""
    base: Path | None = None
    """The rig file the joint starts from (None: its sections are in the hand file)."""

    @property
    def kind(self) -> str:
        """Return the kind of the joint's actuator: single_wire or antagonistic."""
        return self.rig.kind

    @property
    def wires(self) -> tuple[str, ...]:
        """Return the names of the joint's wires, as ``plant.hand.wire_names`` gives them."""
        return wire_names(self.name, self.rig.kind)


@dataclass(frozen=True)
class HandRig:
    """A validated hand file: its joints in order, its ambient and supply (``build`` a Hand)."""

    name: str
    path: Path
    joints: tuple[HandJoint, ...]
    ambient: Ambient
    supply_limit: float
    sources: Mapping[str, str]
    """The sources of the hand's own values (``ambient.*``, ``drive.*``)."""
    kind: str = 'hand'

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Return the joints' names, in order (K)."""
        return tuple(joint.name for joint in self.joints)

    @property
    def wires(self) -> tuple[str, ...]:
        """Return the wires' names, in the order of the voltages (W)."""
        return tuple(wire for joint in self.joints for wire in joint.wires)

    @property
    def wire_parameters(self) -> tuple[WireParameters, ...]:
        """Return each wire's parameters, in the order of ``wires`` (W)."""
        return tuple(joint.rig.wire for joint in self.joints for _ in joint.wires)

    def joint(self, name: str) -> HandJoint:
        """Return a joint by name; KeyError naming the joints if there is none."""
        for joint in self.joints:
            if joint.name == name:
                return joint
        raise KeyError(f'{self.path}: no joint {name!r}; the joints are '
                       f'{list(self.joint_names)}')

    def build(self, seed: int | None = None) -> Hand:
        """Return the simulated hand these parameters describe."""
        return Hand([(joint.name, joint.rig) for joint in self.joints], seed)

    def make_sensor(self, seed: int | None = None) -> HandSensor:
        """Return one sensor per joint, each its rig's, seeded from ``joint_seeds(seed, K)``."""
        seeds = joint_seeds(seed, len(self.joints))
        return HandSensor([joint.rig.make_sensor(s) for joint, s in zip(self.joints, seeds)])


def _joint_name(path: Path, index: int, entry: Any, seen: Mapping[str, int]) -> str:
    if not isinstance(entry, Mapping):
        raise ScenarioError(f'{path}: joints[{index}] must be a mapping (name, kind, ...), got '
                            f'{entry!r}')
    try:
        name = check_joint_name(entry.get('name'))
    except ValueError as error:
        raise ScenarioError(f'{path}: joints[{index}].name: {error}') from None
    if name in seen:
        raise ScenarioError(f'{path}: joint {name!r}: duplicate joint name (joints[{seen[name]}]'
                            f' and joints[{index}])')
    return name


def _base_path(path: Path, base: Any, where: str, sim: str | os.PathLike[str] | None) -> Path:
    if not isinstance(base, str) or not base.strip():
        raise ScenarioError(f'{path}: {where}base must name a rig file, got {base!r}')
    given = Path(base)
    if given.suffix in ('.yaml', '.yml'):
        return given if given.is_absolute() else path.parent / given  # relative to the hand
    return rig_path(base, sim)


def _joint(path: Path, name: str, entry: Mapping[str, Any], ambient: Mapping[str, float],
           drive: Mapping[str, float], hand_sources: Mapping[str, str],
           sim: str | os.PathLike[str] | None) -> HandJoint:
    where = f'joint {name!r}: '
    kind = entry.get('kind')
    if kind not in JOINT_SCHEMAS:
        raise ScenarioError(f'{path}: {where}kind must be one of {sorted(JOINT_SCHEMAS)}, got '
                            f'{kind!r}')
    schema = JOINT_SCHEMAS[kind]
    for key in entry:
        if key in HAND_SECTIONS:
            raise ScenarioError(f"{path}: {where}{key} is the hand's: set it at the top of the "
                                'file, not per joint')
        if key not in {'name', 'kind', 'description', 'base', 'overrides'} | set(schema):
            raise ScenarioError(f'{path}: {where}unknown key {key!r} for a joint of kind {kind}')
    base: Path | None = None
    if 'base' in entry:
        inline = sorted(set(schema) & set(entry))
        if inline:
            raise ScenarioError(f'{path}: {where}a joint has a base (and overrides) or its '
                                f'sections in full, not both: base and {", ".join(inline)}')
        base = _base_path(path, entry['base'], where, sim)
        try:
            base_kind, values, sources = read_rig_values(base, read_yaml(base))
        except ScenarioError as error:
            raise ScenarioError(f'{path}: {where}base: {error}') from None
        if base_kind != kind:
            raise ScenarioError(f'{path}: {where}kind {kind}, but its base {base} is a '
                                f'{base_kind} rig')
        overrides = entry.get('overrides') or {}
        if not isinstance(overrides, Mapping):
            raise ScenarioError(f'{path}: {where}overrides must be a mapping of sections, got '
                                f'{overrides!r}')
        for section in overrides:
            if section in HAND_SECTIONS:
                raise ScenarioError(f'{path}: {where}overrides.{section}: {section} is the '
                                    "hand's: set it at the top of the file, not per joint")
            if section not in schema:
                raise ScenarioError(f'{path}: {where}overrides: unknown section {section!r} for '
                                    f'a joint of kind {kind}')
            if not isinstance(overrides[section], Mapping):
                raise ScenarioError(f'{path}: {where}overrides.{section} must be a mapping of '
                                    f'keys, got {overrides[section]!r}')
        changed, changed_sources = checked_sections(path, overrides, schema,
                                                    f'{where}overrides: ', partial=True)
        for section, keys in changed.items():
            values[section].update(keys)
        sources.update(changed_sources)
    else:
        if 'overrides' in entry:
            raise ScenarioError(f'{path}: {where}overrides need a base to apply to')
        values, sources = checked_sections(path, entry, schema, where)
    check_consistency(path, values['wire'], where)
    values = {**values, 'ambient': dict(ambient), 'drive': dict(drive)}
    sources = {**sources, **hand_sources}
    return HandJoint(name, make_rig(kind, name, path, values, sources), base)


def hand_from_document(path: Path, document: Any,
                       sim: str | os.PathLike[str] | None = None) -> HandRig:
    """Return the ``HandRig`` of a hand document read from ``path``, validated."""
    if not isinstance(document, Mapping) or document.get('kind') != 'hand':
        raise ScenarioError(f'{path}: kind must be hand')
    for key in document:
        if key not in HAND_KEYS:
            raise ScenarioError(f'{path}: unknown section {key!r} for a hand')
    values, sources = checked_sections(path, document, HAND_SECTIONS)
    entries = document.get('joints')
    if not isinstance(entries, list) or not entries:
        raise ScenarioError(f'{path}: joints must be a list of one joint or more, got '
                            f'{entries!r}')
    seen: dict[str, int] = {}
    joints = []
    for index, entry in enumerate(entries):
        name = _joint_name(path, index, entry, seen)
        seen[name] = index
        joints.append(_joint(path, name, entry, values['ambient'], values['drive'], sources,
                             sim))
    return HandRig(name=path.stem, path=path, joints=tuple(joints),
                   ambient=Ambient(**values['ambient']),
                   supply_limit=values['drive']['supply_limit'], sources=sources)


def load_hand(name: str | os.PathLike[str],
              sim: str | os.PathLike[str] | None = None) -> HandRig:
    """
    Load and validate a hand file (the module docstring gives its format).

    Parameters
    ----------
    name:
        A rig name in sim/rigs ('hand') or a path to a YAML file.
    sim:
        The sim/ folder (default: see ``sim_directory``); bases named without .yaml are
        looked up in its rigs/.

    Raises
    ------
    ScenarioError
        Naming the file, the joint and the key, if the file is missing, broken or invalid.

    """
    path = rig_path(name, sim)
    return hand_from_document(path, read_yaml(path), sim)


def load_any_rig(name: str | os.PathLike[str],
                 sim: str | os.PathLike[str] | None = None) -> Rig | HandRig:
    """Load a rig file of any kind: a ``HandRig`` for a hand, else what ``load_rig`` returns."""
    path = rig_path(name, sim)
    document = read_yaml(path)
    if isinstance(document, Mapping) and document.get('kind') == 'hand':
        return hand_from_document(path, document, sim)
    return rig_from_document(path, document)
