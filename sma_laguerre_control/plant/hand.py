"""
A hand: several joints in one plant, each a rig of its own (a single wire or a pair).

``Hand`` holds K joints in order, each a ``SingleWire`` or an ``AntagonisticPair`` made from
its own parameters, and drives their W wires at once: ``apply(voltages (W,), dt) ->
displacements (K,)``, ``split(commands (K,)) -> voltages (W,)``. The joints are physically
independent (no coupling: a joint's wires, slider and spring are its own), and they share what
a hand shares: one air (the ambient temperature and the air speed, set on every joint) and one
supply (its limit). The wires are named, in order, for each joint in order:
``<joint>_wire`` for a single wire, ``<joint>_left`` and ``<joint>_right`` for a pair.

``HandSensor`` is one seeded ``Sensor`` per joint, its seeds derived from one seed
(``joint_seeds``), and ``MeasuredHand`` a hand seen through it:
``step(commands (K,), dt) -> measurements (K,)``, what the offline loop of a hand runs.

ROS-free and file-free, as the rest of ``plant``: ``scenario.load_hand(name).build()`` makes
the hand of a rig file of kind ``hand``.
"""

from __future__ import annotations

from collections.abc import Sequence
import re

import numpy as np

from .rigs import _check_step, AntagonisticPair, RigParameters, SingleWire
from .sensor import Sensor
from .wire import Wire

JOINT_NAME = re.compile(r'[a-z](?:[a-z0-9]|_(?!_))*(?<!_)')
"""
A joint's name: a ROS joint name of lowercase letters, digits and underscores.

It starts with a letter, has no double underscore and does not end with one, so that it is a
valid ROS parameter name prefix (``<joint>.static_gain``) and its wires' names are too.
"""

WIRE_SUFFIXES = {'single_wire': ('wire',), 'antagonistic': ('left', 'right')}
"""The names of a joint's wires after ``<joint>_``, in the order of its voltages."""

Joint = SingleWire | AntagonisticPair
"""The rig of one joint."""


def check_joint_name(name: object) -> str:
    """Return ``name`` if it is a joint name (``JOINT_NAME``); raise ValueError otherwise."""
    if not isinstance(name, str) or not JOINT_NAME.fullmatch(name):
        raise ValueError(f'a joint name is lowercase letters, digits and single underscores, '
                         f'starting with a letter and not ending with an underscore; got '
                         f'{name!r}')
    return name


def wire_names(joint: str, kind: str) -> tuple[str, ...]:
    """Return the names of a joint's wires: ``<joint>_wire``, or ``<joint>_left``, ``_right``."""
    try:
        return tuple(f'{joint}_{suffix}' for suffix in WIRE_SUFFIXES[kind])
    except KeyError:
        raise ValueError(f'joint {joint!r}: a joint is one of {sorted(WIRE_SUFFIXES)}, got '
                         f'{kind!r}') from None


def joint_seeds(seed: int | None, count: int) -> list[int | None]:
    """
    Return one seed per joint, derived from one seed: what makes a hand's run reproducible.

    Joint k's seed is the first word of ``numpy.random.SeedSequence(seed, spawn_key=(k,))``
    (the k-th child of ``SeedSequence(seed)``): independent streams, and a joint's seed does
    not depend on how many joints follow it. None gives None for every joint (unseeded).
    """
    if seed is None:
        return [None] * count
    return [int(np.random.SeedSequence(seed, spawn_key=(k,)).generate_state(1)[0])
            for k in range(count)]


class Hand:
    """
    K joints, each a rig of its own, driven together (the module docstring).

    Parameters
    ----------
    joints:
        (name, parameters) of each joint in order: a ``RigParameters`` of kind single_wire or
        antagonistic (``scenario.HandRig.build`` passes each joint's ``Rig``). Every joint
        must have the same ambient and supply limit: the hand's.
    seed:
        Unused by the deterministic physics (as for the rigs).

    Raises
    ------
    ValueError
        For no joint, a name that is not a joint name or is given twice, a kind of joint that
        is neither, or joints whose ambient or supply limit differ.

    """

    def __init__(self, joints: Sequence[tuple[str, RigParameters]],
                 seed: int | None = None) -> None:
        if not joints:
            raise ValueError('a hand needs at least one joint')
        names: list[str] = []
        rigs: list[Joint] = []
        wires: list[str] = []
        first = joints[0][1]
        for name, params in joints:
            check_joint_name(name)
            if name in names:
                raise ValueError(f'joint {name!r} is given twice')
            wires.extend(wire_names(name, params.kind))
            if params.ambient != first.ambient or params.supply_limit != first.supply_limit:
                raise ValueError(
                    f"joint {name!r}: the ambient and the supply limit are the hand's: "
                    f'{params.ambient}, {params.supply_limit:g} V where joint {joints[0][0]!r} '
                    f'has {first.ambient}, {first.supply_limit:g} V')
            names.append(name)
            rigs.append(SingleWire(params) if params.kind == 'single_wire'
                        else AntagonisticPair(params))
        self.joints: tuple[str, ...] = tuple(names)
        """The joints' names, in order (K)."""
        self.rigs: tuple[Joint, ...] = tuple(rigs)
        """Each joint's rig, in order: its temperatures, currents, velocity, wires."""
        self.wires: tuple[str, ...] = tuple(wires)
        """The wires' names, in the order of the voltages (W)."""
        self.channels = len(wires)
        """Number of voltage inputs W: the wires of every joint."""
        self.supply_limit = first.supply_limit
        """The hand's supply limit, V: the highest voltage of any wire."""
        slices = []
        start = 0
        for rig in rigs:
            slices.append(slice(start, start + rig.channels))
            start += rig.channels
        self.slices: tuple[slice, ...] = tuple(slices)
        """Each joint's wires in the voltages (W): ``voltages[hand.slices[k]]``."""
        self.wire_states: tuple[Wire, ...] = tuple(
            wire for rig in rigs
            for wire in ((rig.wire,) if isinstance(rig, SingleWire) else (rig.left, rig.right)))
        """Each wire's state (temperature, current, stress ...), in the order of ``wires``."""
        self._index = {name: k for k, name in enumerate(names)}

    def rig(self, joint: str | int) -> Joint:
        """Return a joint's rig, by name or index (its temperatures, currents, velocity)."""
        if isinstance(joint, str):
            if joint not in self._index:
                raise KeyError(f'no joint {joint!r}; the joints are {list(self.joints)}')
            return self.rigs[self._index[joint]]
        return self.rigs[joint]

    def apply(self, voltages: Sequence[float] | np.ndarray, dt: float) -> np.ndarray:
        """
        Apply W voltages (V) for dt seconds; return the K displacements (m).

        Every voltage and dt is checked before any joint is integrated, as the rigs do: a
        voltage that is not a number, negative or above the supply limit, a dt that is not
        positive, or a number of voltages other than W is refused with ValueError, naming the
        wire.
        """
        array = np.asarray(voltages, dtype=float)
        if array.shape != (self.channels,):
            raise ValueError(f'the hand takes {self.channels} voltages ({", ".join(self.wires)})'
                             f', got {array.size}')
        values: list[float] = array.tolist()
        limit = self.supply_limit
        for name, value in zip(self.wires, values):
            _check_step(value, limit, dt, f'{name} voltage')
        return np.array([rig.apply(values[part], dt)
                         for rig, part in zip(self.rigs, self.slices)])

    def split(self, commands: Sequence[float] | np.ndarray) -> np.ndarray:
        """
        Return the W voltages of K signed commands (V), joint by joint.

        A single wire gets its command, a pair ``split_by_sign`` of it (negative: the left
        wire); a number of commands other than K is refused with ValueError.
        """
        array = np.asarray(commands, dtype=float)
        if array.shape != (len(self.rigs),):
            raise ValueError(f'the hand takes {len(self.rigs)} commands ({", ".join(self.joints)})'
                             f', got {array.size}')
        out: list[float] = []
        for rig, command in zip(self.rigs, array.tolist()):
            out.extend(rig.split(command))
        return np.array(out)

    @property
    def displacement(self) -> np.ndarray:
        """Return the true displacement of each joint, m: an array (K,)."""
        return np.array([rig.displacement for rig in self.rigs])

    @property
    def velocity(self) -> np.ndarray:
        """Return each joint's velocity over the last step (K,), m/s."""
        return np.array([rig.velocity for rig in self.rigs])

    @property
    def temperatures(self) -> np.ndarray:
        """Return each wire's temperature (W,), degC."""
        return np.array([wire.temperature for wire in self.wire_states])

    @property
    def currents(self) -> np.ndarray:
        """Return each wire's current over the last step (W,), A."""
        return np.array([wire.current for wire in self.wire_states])

    @property
    def time(self) -> float:
        """Return the simulated time since the start, s (the joints step together)."""
        return self.rigs[0].time

    @property
    def ambient_temperature(self) -> float:
        """Return the hand's ambient temperature, degC (a disturbance input; may be set)."""
        return self.rigs[0].ambient_temperature

    @ambient_temperature.setter
    def ambient_temperature(self, value: float) -> None:
        for rig in self.rigs:  # the first refuses a value out of range before any is set
            rig.ambient_temperature = value

    @property
    def air_speed(self) -> float:
        """Return the air speed at the hand's wires, m/s (a disturbance input; may be set)."""
        return self.rigs[0].air_speed

    @air_speed.setter
    def air_speed(self, value: float) -> None:
        for rig in self.rigs:
            rig.air_speed = value


class HandSensor:
    """
    One displacement sensor per joint: ``measure(displacements (K,)) -> measurements (K,)``.

    ``scenario.HandRig.make_sensor(seed)`` gives each joint its rig file's sensor, seeded from
    ``joint_seeds(seed, K)``.
    """

    def __init__(self, sensors: Sequence[Sensor]) -> None:
        self.sensors: tuple[Sensor, ...] = tuple(sensors)

    def measure(self, displacements: Sequence[float] | np.ndarray) -> np.ndarray:
        """Return each joint's measurement of its true displacement (m)."""
        if len(displacements) != len(self.sensors):
            raise ValueError(f'{len(self.sensors)} sensors, got {len(displacements)} '
                             'displacements')
        return np.array([sensor.measure(float(x))
                         for sensor, x in zip(self.sensors, displacements)])


class MeasuredHand:
    """
    A hand seen through its sensors: ``step(commands (K,), dt) -> measurements (K,)``.

    The commands go through the hand's ``split`` (by sign for a pair, as the
    antagonistic_split node does); the truth stays available as ``rig.displacement``. ``rig``
    is the hand (named as ``MeasuredPlant.rig``, so that a disturbance schedule drives it).
    """

    def __init__(self, hand: Hand, sensor: HandSensor) -> None:
        if len(sensor.sensors) != len(hand.joints):
            raise ValueError(f'the hand has {len(hand.joints)} joints, the sensor '
                             f'{len(sensor.sensors)}')
        self.rig = hand
        self.sensor = sensor

    def step(self, commands: Sequence[float] | np.ndarray, dt: float) -> np.ndarray:
        """Apply K commands (V) for dt seconds; return the K measured displacements (m)."""
        hand = self.rig
        return self.sensor.measure(hand.apply(hand.split(commands), dt))
