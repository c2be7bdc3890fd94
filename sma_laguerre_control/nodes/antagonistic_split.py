"""
The antagonistic split (paper 4.8): the signed command, by its sign, to one of two wires.

``voltage_command`` u < 0 heats the left wire with |u|, u > 0 the right one with u; the other
wire gets 0 V. Each output is clipped to [0, voltage_max].

With ``rig`` a hand file (several joints): ``joint_commands`` (K signed commands in joint
order) becomes ``wire_voltages`` (W voltages in the hand's wire order), one message per
sample: a pair's command split by its sign, a single wire's command its voltage (a negative
one 0 V), each clipped to [0, voltage_max].
"""

from __future__ import annotations

import sys

from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

from .diagnostics import Diagnostics, OK, WARN
from .measurement import deserialised
from .parameters import ConfigurationError, ParameterizedNode
from .process import main_for
from .qos import SAMPLE_QOS
from .schema import Param
from ..contract import (
    array_dimension, COMMAND, float64_multiarray, JOINT_COMMANDS, VOLTAGE_LEFT, VOLTAGE_RIGHT,
    WIRE_VOLTAGES, WIRES_LABEL)
from ..plant.actuator import split_by_sign
from ..scenario.files import ScenarioError
from ..scenario.hands import load_hand

PARAMS = (
    Param('voltage_max', 3.0, 'highest voltage sent to either wire', 0.0, 48.0, unit='V'),
    Param('rig', '', 'a hand file (in sim/rigs, or a path): split each of its joints '
          '(joint_commands to wire_voltages); empty: one pair (voltage_command)',
          read_only=True),
)


class AntagonisticSplitNode(ParameterizedNode):
    """Split voltage_command into voltage_left and voltage_right by its sign."""

    PARAMS = PARAMS

    def __init__(self) -> None:
        super().__init__('antagonistic_split', PARAMS)
        self._limit = self.values['voltage_max']
        self.on_change['voltage_max'] = lambda value: setattr(self, '_limit', value)
        self.commands = 0
        self.clipped = 0
        self.refused = 0
        if self.values['rig']:
            self._hand(self.values['rig'])
            return
        self._left = Float64()
        self._right = Float64()
        self._left_publisher = self.create_publisher(Float64, VOLTAGE_LEFT, SAMPLE_QOS)
        self._right_publisher = self.create_publisher(Float64, VOLTAGE_RIGHT, SAMPLE_QOS)
        self.create_subscription(Float64, COMMAND, self._on_command, SAMPLE_QOS)
        Diagnostics(self, self._report)

    def _hand(self, name: str) -> None:
        """Split every joint of a hand: joint_commands in, wire_voltages out."""
        try:
            hand = load_hand(name)
        except ScenarioError as error:
            raise ConfigurationError(str(error)) from None
        self._pairs = [joint.kind == 'antagonistic' for joint in hand.joints]
        self._wires = Float64MultiArray(data=[0.0] * len(hand.wires))
        self._wires.layout.dim = [MultiArrayDimension(
            **array_dimension(WIRES_LABEL, len(hand.wires)))]
        self._joints = len(hand.joints)
        self._wires_publisher = self.create_publisher(Float64MultiArray, WIRE_VOLTAGES,
                                                      SAMPLE_QOS)
        self.create_subscription(Float64MultiArray, JOINT_COMMANDS, self._on_commands,
                                 SAMPLE_QOS, raw=True)
        self.get_logger().info(f'splitting the {self._joints} joints of {hand.path} into '
                               f'{len(hand.wires)} wire voltages')
        Diagnostics(self, self._report_hand)

    def _on_commands(self, data: bytes) -> None:
        array = float64_multiarray(data)
        if array is None:
            message = deserialised(data, Float64MultiArray)
            array = None if message is None else (message.layout.data_offset, message.data)
        if array is None or len(array[1]) - array[0] != self._joints:
            self.refused += 1  # not K commands: no answer (the plant keeps its voltages)
            return
        offset, commands = array
        limit = self._limit
        out = self._wires.data
        at = 0
        for k, pair in enumerate(self._pairs):
            command = commands[offset + k]
            if not command == command:  # NaN: 0 V on the joint's wires
                command = 0.0
            if pair:
                left, right = split_by_sign(command)
                if left > limit or right > limit:
                    self.clipped += 1
                    left, right = min(left, limit), min(right, limit)
                out[at], out[at + 1] = left, right
                at += 2
            else:
                voltage = command if command > 0.0 else 0.0
                if voltage > limit:
                    self.clipped += 1
                    voltage = limit
                out[at] = voltage
                at += 1
        self._wires_publisher.publish(self._wires)
        self.commands += 1

    def _report_hand(self):
        values = {'commands': self.commands, 'clipped': self.clipped,
                  'refused messages': self.refused}
        values.update({f'wire {i} V': v for i, v in enumerate(self._wires.data)})
        if self.refused:
            return WARN, f'{self.refused} joint_commands of another length refused', values
        if self.clipped:
            return WARN, f'{self.clipped} commands above {self._limit:g} V clipped', values
        return OK, 'splitting', values

    def _on_command(self, message: Float64) -> None:
        limit = self._limit
        left, right = split_by_sign(message.data)
        if left > limit or right > limit:
            self.clipped += 1
            left, right = min(left, limit), min(right, limit)
        self._left.data = left
        self._right.data = right
        self._left_publisher.publish(self._left)
        self._right_publisher.publish(self._right)
        self.commands += 1

    def _report(self):
        values = {'commands': self.commands, 'clipped': self.clipped,
                  'voltage left V': self._left.data, 'voltage right V': self._right.data}
        if self.clipped:
            return WARN, f'{self.clipped} commands above {self._limit:g} V clipped', values
        return OK, 'splitting', values


def main(args: list[str] | None = None) -> int:
    """Run the antagonistic split node."""
    return main_for(AntagonisticSplitNode, args)


if __name__ == '__main__':
    sys.exit(main())
