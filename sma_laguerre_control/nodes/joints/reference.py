"""
The reference generator of several joints: a joints reference file, every joint at once.

The same clock and order as the one-joint generator's (``nodes.reference_generator``: its
module docstring says what and why): on sample k (its stamp minus the first one, in sample
periods) the references of sample k + 1 go out, at the profile's time (k + 1) dt, computed as
the offline loop computes it (``experiments.hands.joint_references``), so that a change falls
on the same sample, to the bit. ``profile`` names a file of ``kind:
joints_reference`` (``scenario.references.load_joints_reference``: one profile, scale,
offset, delay and rest per joint), whose joints must be the node's ``joints``, in order.

joint_references (sensor_msgs/JointState, every joint by name, transient local) carries the
references when one of them changes, and again at 10 Hz of wall time for a late subscriber;
in lockstep, reference_stamped carries the K references of each sample, stamped with it.
"""

from __future__ import annotations

from typing import Any, cast

from sensor_msgs.msg import JointState

from ..diagnostics import Diagnostics, OK
from ..measurement import JointStateBytes
from ..parameters import ConfigurationError, ParameterizedNode
from ..process import wall_timer
from ..qos import LATCHED_QOS, SAMPLE_QOS
from ...contract import (
    header_stamp, JOINT_REFERENCES, MEASUREMENT, nanoseconds, REFERENCE_STAMPED)
from ...scenario.files import ScenarioError
from ...scenario.references import load_joints_reference


class JointsReferenceGenerator:
    """The reference generator node's work for K joints (see the module docstring)."""

    def __init__(self, node: ParameterizedNode) -> None:
        self.node = node
        v = node.values
        joints = list(v['joints'])
        if list(v['levels']) != [0.0] or v['scale'] != 1.0 or v['offset'] != 0.0:
            raise ConfigurationError('levels, scale and offset are for one joint; the joints '
                                     'reference file (profile) gives each joint its own')
        try:
            self.reference = load_joints_reference(v['profile'])
        except ScenarioError as error:
            raise ConfigurationError(str(error)) from None
        if self.reference.joints != joints:
            raise ConfigurationError(
                f'profile {v["profile"]}: its joints ({", ".join(self.reference.joints)}) are '
                f'not the joints parameter ({", ".join(joints)}), in that order')
        self.joints = joints
        k = len(joints)
        self._dt = 1.0 / v['sample_rate']
        self._dt_ns = int(round(1e9 / v['sample_rate']))
        self._values = [0.0] * k
        self._next = [0.0] * k
        self.reference.values(0.0, self._values)
        self._message = JointState(name=joints, position=list(self._values))
        self._publisher = node.create_publisher(JointState, JOINT_REFERENCES, LATCHED_QOS)
        self._stamped: JointStateBytes | None = None
        if v['time_mode'] == 'lockstep':
            self._stamped = JointStateBytes(JointState(name=joints, position=[0.0] * k))
            self._stamped_publisher = node.create_publisher(JointState, REFERENCE_STAMPED,
                                                            SAMPLE_QOS)
        node.create_subscription(JointState, MEASUREMENT, self._on_sample, SAMPLE_QOS, raw=True)
        self._publisher.publish(self._message)
        wall_timer(node, 0.1, lambda: self._publisher.publish(self._message))
        self._start: int | None = None  # the first sample's stamp, ns
        self.changes = 0
        self.elapsed = 0.0
        Diagnostics(node, self._report)
        node.get_logger().info(f'profile {self.reference.name} for {k} joints '
                               f'({", ".join(joints)}), {self.reference.duration:g} s')

    def _on_sample(self, data: bytes) -> None:
        sec_nanosec = header_stamp(data)
        if sec_nanosec is None:  # not CDR: no sample a plant of this package published
            return
        sec, nanosec = sec_nanosec
        stamp_ns = nanoseconds(sec, nanosec)
        first = self._start is None  # the first sample starts the profile
        if first:
            self._start = stamp_ns
        # the profile's time of sample k, k dt, as the offline loop's (experiments.hands)
        index = (stamp_ns - cast(int, self._start) + self._dt_ns // 2) // self._dt_ns
        self.elapsed = index * self._dt
        values = self.reference.values((index + 1) * self._dt, self._next)
        stamped = self._stamped
        if stamped is not None:
            if first:  # the first sample's own references, which nothing announced before it
                self._publish_stamped(stamped, stamp_ns, self._values)
            self._publish_stamped(stamped, stamp_ns + self._dt_ns, values)
        if values != self._values:
            self._values[:] = values
            self._message.position = list(values)
            self._publisher.publish(self._message)
            self.changes += 1

    def _publish_stamped(self, stamped: JointStateBytes, nanoseconds: int,
                         values: list[float]) -> None:
        sec, nanosec = divmod(nanoseconds, 1_000_000_000)
        self._stamped_publisher.publish(stamped.pack_positions(sec, nanosec, values))

    def _report(self) -> tuple[Any, str, dict[str, Any]]:
        values: dict[str, Any] = {'profile': self.reference.name, 'joints': len(self.joints),
                                  'profile time s': self.elapsed, 'changes': self.changes,
                                  'profile duration s': self.reference.duration}
        values.update({f'reference m {name}': value
                       for name, value in zip(self.joints, self._values)})
        return OK, 'publishing', values
