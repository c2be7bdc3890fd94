"""What each joint of a hand may set apart: ``<joint>.<name>`` parameters, and their use."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..parameters import ParameterizedNode
from ..schema import Param
from ..settings import guard_settings, loop_settings
from ...core.joints import HAND_WIDE
from ...core.loop import LoopSettings
from ...core.sample_guard import GuardSettings

PER_JOINT = ('laguerre_pole', 'laguerre_time_constant', 'static_gain', 'initial_weights',
             'gain_sign', 'voltage_min', 'voltage_max', 'measurement_min', 'measurement_max',
             'max_step', 'input_limit', 'fault_samples', 'recovery_samples', 'stuck_time',
             'stuck_input', 'reference_min', 'reference_max', 'initial_reference')
"""The parameters a joint of a hand may set for itself (``<joint>.<name>``): its model's
time scale and prior, its gain sign and limits, its sample guard and its reference band. The
others are the hand's (``core.joints.HAND_WIDE``: one model period, one order, one algorithm
and its constants, one horizon)."""

assert not set(PER_JOINT) & set(HAND_WIDE)


class Joints:
    """
    The joints of a node of several: their names and each joint's parameter values.

    ``declare`` declares ``<joint>.<name>`` for each parameter of ``PER_JOINT`` that the node
    has (defaults: the node's own value), so a file sets once what the joints share and per
    joint what differs. ``values(k)`` are joint k's parameter values, the node's overlaid with
    the joint's; ``loop_settings()`` and ``guard_settings()`` build from them what the
    offline loop builds from one joint's (``settings.loop_settings``, ``guard_settings``).
    """

    def __init__(self, node: ParameterizedNode, params: Sequence[Param]) -> None:
        self.node = node
        self.names: list[str] = list(node.values['joints'])
        own = [p for p in params if p.name in PER_JOINT]
        self.own = [p.name for p in own]
        self.per_joint = node.declare_joints(self.names, own)

    @property
    def k(self) -> int:
        """Return the number of joints K."""
        return len(self.names)

    def values(self, k: int) -> dict[str, Any]:
        """Return joint k's parameter values: the node's, overlaid with the joint's own."""
        values = dict(self.node.values)
        values.update({name: self.per_joint[name][k] for name in self.own})
        return values

    def loop_settings(self) -> list[LoopSettings]:
        """Return each joint's ``LoopSettings`` (ValueError: a setting that is refused)."""
        return [loop_settings(self.values(k)) for k in range(self.k)]

    def guard_settings(self) -> list[GuardSettings]:
        """Return each joint's sample guard settings (ValueError: a bound that is refused)."""
        return [guard_settings(self.values(k)) for k in range(self.k)]
