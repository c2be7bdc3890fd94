"""
The plant/sensor driver: runs a rig at the sample rate and publishes its measurement.

Each sample: the rig applies the latest command over the last sample period (zero-order
hold), the sensor measures it, and ``joint_states`` carries the sample time, the measured
displacement and the input applied over that period (``effort``), so that every sample pairs y
and u exactly.

``time_mode: realtime``: a 1 kHz wall-clock timer. ``time_mode: lockstep``: simulated time,
published on /clock; after each sample the plant waits for the command that answers it (up to
``lockstep_timeout`` s of wall time, then it publishes the same sample again), so that a run is
deterministic for a seed and runs as fast as the loop allows.

``backend``: only ``simulation`` exists; a hardware driver will be another backend.
"""

from __future__ import annotations

import sys
from time import monotonic

from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock as ClockMessage
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from .common import (
    CLOCK_QOS, ConfigurationError, Diagnostics, ERROR, executor_for, main_for, OK, Param,
    ParameterizedNode, SAMPLE_QOS, SHARED, spin_once, WARN)
from ..model_rate import sample_stamp_ns
from ..plant import AntagonisticPair, load_disturbances, load_rig, ScenarioError, SingleWire

PARAMS = SHARED + (
    Param('rig', 'single_wire', 'rig A (single_wire) or rig B (antagonistic), or a rig file path',
          read_only=True),
    Param('backend', 'simulation', 'simulation (hardware drivers: not implemented yet)',
          choices=('simulation',), read_only=True),
    Param('seed', 0, 'seed of the sensor noise', 0, 2**31 - 1, read_only=True),
    Param('actuator_name', '', "joint name in joint_states (default: 'wire' or 'slider')",
          read_only=True),
    Param('disturbances', '', 'disturbance schedule in sim/disturbances (or a path); empty: none',
          read_only=True),
    Param('duration', 0.0, 'stop after this much simulated time, s (0: run until stopped)',
          0.0, 1e6, read_only=True),
    Param('lockstep_timeout', 1.0, 'lockstep: wall time to wait for a command, s', 0.01, 60.0),
    Param('wait_for_subscribers', 0, 'lockstep: start when joint_states has this many subscribers',
          0, 100, read_only=True),
    Param('start_delay', 0.0, 'lockstep: wall time to wait after that, s (lets discovery settle)',
          0.0, 60.0, read_only=True),
)


class PlantNode(ParameterizedNode):
    """The plant/sensor driver (see the module docstring)."""

    PARAMS = PARAMS

    def __init__(self) -> None:
        super().__init__('plant', PARAMS)
        v = self.values
        try:
            rig = load_rig(v['rig'])
            self._schedule = load_disturbances(v['disturbances']) if v['disturbances'] else None
        except ScenarioError as error:
            raise ConfigurationError(str(error)) from None
        self._pair = rig.kind == 'antagonistic'
        self.rig = AntagonisticPair(rig) if self._pair else SingleWire(rig)
        # Disturbance inputs, defaults from the rig file, changeable while running.
        self.declare((
            Param('ambient_temperature', rig.ambient.temperature,
                  'ambient temperature, degC (default: the rig file); may change', -40.0, 80.0),
            Param('air_speed', rig.ambient.air_speed,
                  'air speed at the wire, m/s (default: the rig file); may change', 0.0, 20.0)))
        for name in ('ambient_temperature', 'air_speed'):
            setattr(self.rig, name, self.values[name])
            self.on_change[name] = lambda value, name=name: setattr(self.rig, name, value)
        self.on_change['lockstep_timeout'] = lambda value: None
        self.sensor = rig.make_sensor(v['seed'])
        self.limit = rig.supply_limit
        self.dt = 1.0 / v['sample_rate']
        self.lockstep = v['time_mode'] == 'lockstep'
        self._duration = v['duration']
        self._message = JointState()
        self._message.name = [v['actuator_name'] or ('slider' if self._pair else 'wire')]
        self._message.position = [0.0]
        self._message.velocity = [0.0]
        self._message.effort = [0.0]
        self._publisher = self.create_publisher(JointState, 'joint_states', SAMPLE_QOS)
        self._clock_publisher = (self.create_publisher(ClockMessage, '/clock', CLOCK_QOS)
                                 if self.lockstep else None)
        self._clock_message = ClockMessage()
        # Commands: rig A takes voltage_command, rig B the split's voltage_left/right.
        self._command = [0.0, 0.0]  # [left or single, right]
        self._fresh = [False, False]
        if self._pair:
            self.create_subscription(Float64, 'voltage_left',
                                     lambda m: self._on_command(0, m.data), SAMPLE_QOS)
            self.create_subscription(Float64, 'voltage_right',
                                     lambda m: self._on_command(1, m.data), SAMPLE_QOS)
        else:
            self.create_subscription(Float64, 'voltage_command',
                                     lambda m: self._on_command(0, m.data), SAMPLE_QOS)
        self.samples = 0
        self.clamped = 0
        self.timeouts = 0
        self.late = 0
        self._applied = 0.0
        self._last_tick = None
        self._max_period = 0.0
        self._done = False
        Diagnostics(self, self._report)
        if not self.lockstep:
            self._timer = self.create_timer(self.dt, self._tick)
        self.get_logger().info(
            f'{rig.name} ({rig.path}) in {v["time_mode"]} mode at {v["sample_rate"]:g} Hz')

    # Commands -----------------------------------------------------------------------------
    def _on_command(self, index: int, value: float) -> None:
        if not 0.0 <= value <= self.limit:  # NaN fails both comparisons
            self.clamped += 1
            value = 0.0 if not value >= 0.0 else self.limit
        self._command[index] = value
        self._fresh[index] = True

    def _answered(self) -> bool:
        return self._fresh[0] and (self._fresh[1] or not self._pair)

    # Samples ------------------------------------------------------------------------------
    def _apply_and_measure(self) -> None:
        """Apply the held command over one period and publish the resulting sample."""
        t = self.samples * self.dt
        if self._schedule is not None:
            self._schedule.apply(self.rig, t)
        if self._pair:
            left, right = self._command
            x = self.rig.step(left, right, self.dt)
            self._applied = right - left
        else:
            x = self.rig.step(self._command[0], self.dt)
            self._applied = self._command[0]
        self.samples += 1
        self._fresh[0] = self._fresh[1] = False
        self._publish_sample(x)

    def _publish_sample(self, x: float) -> None:
        message = self._message
        if self.lockstep:
            nanoseconds = sample_stamp_ns(self.samples, self.dt)  # as the offline loop
            stamp = message.header.stamp
            stamp.sec, stamp.nanosec = divmod(nanoseconds, 1_000_000_000)
            self._clock_message.clock = stamp
            self._clock_publisher.publish(self._clock_message)
        else:
            message.header.stamp = self.get_clock().now().to_msg()
        message.position[0] = self.sensor.measure(x)
        message.velocity[0] = self.rig.velocity
        message.effort[0] = self._applied
        self._publisher.publish(message)

    def _tick(self) -> None:
        """Realtime: one sample per timer tick, with the command that arrived meanwhile."""
        now = monotonic()
        if self._last_tick is not None:
            period = now - self._last_tick
            self._max_period = max(self._max_period, period)
            if period > 1.5 * self.dt:
                self.late += 1
        self._last_tick = now
        self._apply_and_measure()
        if self._duration and self.samples * self.dt >= self._duration:
            self._done = True

    def run(self) -> None:
        """Spin (realtime) or step in lockstep until shutdown or the duration is reached."""
        with executor_for(self) as executor:
            self._run(executor)

    def _run(self, executor: SingleThreadedExecutor) -> None:
        if not self.lockstep:
            while not self._done and spin_once(executor, 0.1):
                pass
            return
        wanted = self.values['wait_for_subscribers']
        while self.count_subscribers('joint_states') < wanted:
            if not spin_once(executor, 0.05):
                return
        settle = monotonic() + self.values['start_delay']
        while monotonic() < settle:
            if not spin_once(executor, 0.05):
                return
        self._fresh[0] = self._fresh[1] = False  # nothing before sample 0 answers it
        self._publish_sample(self.rig.displacement)  # sample 0: the rig at rest
        sent = monotonic()
        while spin_once(executor, 0.05):
            if self._answered():
                if self._duration and self.samples * self.dt >= self._duration:
                    break
                self._apply_and_measure()
                sent = monotonic()
            elif monotonic() - sent > self.values['lockstep_timeout']:
                self.timeouts += 1
                self._republish()
                sent = monotonic()

    def _republish(self) -> None:
        self._publisher.publish(self._message)
        if self._clock_publisher is not None:
            self._clock_publisher.publish(self._clock_message)

    # Diagnostics --------------------------------------------------------------------------
    def _report(self):
        level, message = OK, 'running'
        if self.clamped:
            level, message = WARN, f'{self.clamped} commands outside [0, {self.limit:g}] V clamped'
        if self.lockstep and self.timeouts:
            level, message = WARN, f'{self.timeouts} lockstep timeouts (command not answered)'
        if not self.lockstep and self.samples and self.late > 0.05 * self.samples:
            level, message = ERROR, f'{self.late} of {self.samples} samples late'
        rig = self.rig
        values = {'samples': self.samples, 'simulated time s': self.samples * self.dt,
                  'displacement m': rig.displacement, 'input V': self._applied,
                  'clamped commands': self.clamped, 'lockstep timeouts': self.timeouts,
                  'late samples': self.late, 'max period s': self._max_period,
                  'air speed m/s': rig.air_speed, 'ambient degC': rig.ambient_temperature}
        if self._pair:
            values.update({'left temperature degC': rig.left.temperature,
                           'right temperature degC': rig.right.temperature})
        else:
            values.update({'temperature degC': rig.temperature, 'current A': rig.current})
        return level, message, values


def main(args: list[str] | None = None) -> int:
    """Run the plant node."""
    return main_for(PlantNode, args)


if __name__ == '__main__':
    sys.exit(main())
