"""
QoS profiles of the topics, chosen per topic (docs/nodes.md, "Topics and QoS", says why).

- ``SAMPLE_QOS`` for joint_states, voltage_command, voltage_left/right, laguerre_weights,
  reference_stamped, and the plant's subscription to recorder/progress (which the recorder
  publishes keep last 10): reliable, keep last 100, volatile. Lockstep runs
  need every sample and a bag must hold every sample; on loopback reliable costs little. The
  depth covers a subscriber whose middleware thread lags by up to 100 messages on a loaded
  machine (the lockstep nodes never lag by more than one sample, and the lockstep plant
  waits for a recorder that falls ``recorder_window`` samples behind, so a keep-last history
  never overwrites a message someone still needs). A best-effort subscriber (rqt,
  plotjuggler) is still compatible.
- ``REFERENCE_QOS`` for reference subscriptions: reliable, volatile, depth 10, so that
  ``ros2 topic pub`` (reliable, volatile) matches; the reference_generator offers transient
  local (``LATCHED_QOS``) so late subscribers that ask for it get the last value.
- /clock: reliable, depth 1 (rclpy's time source subscribes best effort, which matches).
- /diagnostics: reliable, depth 10.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


SAMPLE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)


REFERENCE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.VOLATILE)


LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE)


DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                             reliability=ReliabilityPolicy.RELIABLE)
