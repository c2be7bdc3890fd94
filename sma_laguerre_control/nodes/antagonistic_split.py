"""
The antagonistic split (paper 4.8): the signed command, by its sign, to one of two wires.

``voltage_command`` u < 0 heats the left wire with |u|, u > 0 the right one with u; the other
wire gets 0 V. Each output is clipped to [0, voltage_max].
"""

from __future__ import annotations

import sys

from std_msgs.msg import Float64

from .diagnostics import Diagnostics, OK, WARN
from .parameters import ParameterizedNode
from .process import main_for
from .qos import SAMPLE_QOS
from .schema import Param
from ..contract import COMMAND, VOLTAGE_LEFT, VOLTAGE_RIGHT
from ..plant.actuator import split_by_sign

PARAMS = (
    Param('voltage_max', 3.0, 'highest voltage sent to either wire', 0.0, 48.0, unit='V'),
)


class AntagonisticSplitNode(ParameterizedNode):
    """Split voltage_command into voltage_left and voltage_right by its sign."""

    PARAMS = PARAMS

    def __init__(self) -> None:
        super().__init__('antagonistic_split', PARAMS)
        self._limit = self.values['voltage_max']
        self.on_change['voltage_max'] = lambda value: setattr(self, '_limit', value)
        self._left = Float64()
        self._right = Float64()
        self._left_publisher = self.create_publisher(Float64, VOLTAGE_LEFT, SAMPLE_QOS)
        self._right_publisher = self.create_publisher(Float64, VOLTAGE_RIGHT, SAMPLE_QOS)
        self.create_subscription(Float64, COMMAND, self._on_command, SAMPLE_QOS)
        self.commands = 0
        self.clipped = 0
        Diagnostics(self, self._report)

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
