"""How a rig's channels meet the graph: command topics, wire names, the signed effort."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from operator import attrgetter, itemgetter
from typing import Any, NamedTuple

from ...contract import COMMAND, VOLTAGE_LEFT, VOLTAGE_RIGHT, WIRE_VOLTAGES


class Wiring(NamedTuple):
    """How an actuator with so many channels (``Actuator.channels``) meets the graph."""

    topics: tuple[str, ...]
    """The command topic of each channel, in the order ``apply`` takes the voltages."""
    wires: tuple[str, ...]
    """The wire of each channel: its name for the safety layer, and the rig's attribute."""
    name: str
    """Its joint name in joint_states, unless ``actuator_name`` gives one."""
    signed: Callable[[Sequence[float]], float]
    """The signed command the voltages stand for (``effort``): what ``split`` made them from."""
    values: tuple[tuple[str, Callable[[Any], float]], ...]
    """Diagnostic values of the simulated rig's own state: (key, getter)."""


WIRING = {
    1: Wiring((COMMAND,), ('wire',), 'wire', itemgetter(0),
              (('temperature degC', attrgetter('temperature')),
               ('current A', attrgetter('current')))),
    2: Wiring((VOLTAGE_LEFT, VOLTAGE_RIGHT), ('left', 'right'), 'slider',
              lambda voltages: voltages[1] - voltages[0],
              (('left temperature degC', attrgetter('left.temperature')),
               ('right temperature degC', attrgetter('right.temperature')))),
}
"""Rig A takes voltage_command; rig B the split's voltage_left and voltage_right."""


def hand_wiring(hand: Any) -> Wiring:
    """
    Return how a hand (``plant.Hand``) meets the graph: every wire on one wire_voltages.

    The signed input and the diagnostic values of each joint are the hand backend's
    (``nodes.plant.hand``); the joints' names are the hand's.
    """
    return Wiring((WIRE_VOLTAGES,), tuple(hand.wires), '', itemgetter(0), ())
