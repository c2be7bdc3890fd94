"""
The plant/sensor driver: runs a rig at the sample rate and publishes its measurement.

Each sample: the rig applies the latest command over the last sample period (zero-order
hold), the sensor measures it, and ``joint_states`` carries the sample time, the measured
displacement and the input applied over that period (``effort``), so that every sample pairs y
and u exactly.

``time_mode: realtime``: the simulated wire follows the wall clock, as a real one does. The
plant's loop ticks at the sample rate (``_run_realtime``: the executor is spun until the next
sample is due); at each tick the rig integrates over the whole wall time
elapsed since the last sample, in sample periods (several if the computer was late: each is
counted as a missed sample), and one sample is published. Samples are stamped on the grid of
sample periods from the start (``start + k T``, wall-clock time), as a data-acquisition board
stamps them from its sample counter, so a gap between two stamps is a whole number of
periods and the identifier and controller advance their Laguerre state by exactly that many
(``model_rate``). If no command arrives for ``command_timeout`` s of wall time, the plant
applies 0 V (the wire's safety does not depend on the controller), and resumes with the next
command.

``time_mode: lockstep``: simulated time, published on /clock; after each sample the plant
waits for the command that answers it, however long that takes: ``lockstep_timeout`` only
makes it say so and publish the same sample again (a repeat, answered with the same command,
changes nothing), so that a run is deterministic for a seed, whatever the load, and runs as
fast as the loop allows. If a recorder is in the graph (its ``recorder/progress`` topic has a
publisher at the start), the plant also waits for it to have written the sample
``recorder_window`` samples back, so that a recorder that falls behind on a loaded machine
slows the run instead of losing messages; a recorder that leaves the graph is no longer
waited for (ERROR).

``backend: serial``: a board (firmware/, or ``sma-emulator``) on ``serial_port`` speaking
docs/protocol.md; the device keeps time (``hardware.driver``). The node greets it at start
(a port that cannot be opened, no IDENTIFY, another protocol version, or a device of other
channels or another sample rate: exit 2 with the reason), publishes each sample as it arrives
(stamped t0 + k / rate on the wall clock, the link's clock mapping; in ``lockstep``, against
the emulator's lockstep mode, k / rate of simulated time on /clock), and answers the newest
sample with the command when every channel has one (in lockstep, as the simulation: only
once its command came and the recorder keeps up). ``effort`` is the duty the device drove at
its PWM's resolution times ``supply_voltage``; the safety estimate uses the measured voltage
and current. A lost device (a pulled cable, a board off, no sample for ``silence_timeout``)
is ERROR on /diagnostics, the board's command timeout holds its wire at 0 V, and the node
opens the port again every ``reconnect_interval`` s; a device reset is greeted again. A
position out of the sensor's range (the device's SENSOR_RANGE) is published as NaN and cuts
every wire to 0 V until it has been in range for 20 samples; a line that loses more than
20 % of a block of 100 samples (corrupted bytes, a stalled host) cuts them until a block
loses less than 10 %. The board's own safety (command timeout, duty limit, high-power time,
over-current) is counted from its status flags.

Safety (``safety.SafetyLayer``; README, "Safety"): every voltage the node applies, on every
backend, goes through the safety layer, so that the wire's safety does not depend on the
controller being right. Disarmed, every wire gets 0 V: the state at start unless
``armed_at_start`` (a real wire must not heat before someone arms it; the shipped configs of
the simulated rigs start armed). ``~/arm`` (std_srvs/SetBool) arms (true) and disarms
(false); arming is refused while a trip holds. A wire whose temperature, estimated from the
electrical power measured into it (V and I: for the simulated rig, the voltage applied and
the current it drew; never the simulator's temperature), reaches ``temperature_limit`` gets
0 V until it has cooled below ``temperature_limit - temperature_hysteresis``; one that took
``energy_limit`` in the last ``energy_window`` seconds gets 0 V until half of it; no wire gets
more than ``voltage_limit``. Each trip is logged once, and /diagnostics (which the recorder
records) says ERROR with the reason while it holds, WARN while disarmed, and carries the
estimated temperatures, the energies in the window and the resistances V / I.
``joint_states`` is unchanged: its ``effort`` is the input the safety layer let through.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import partial
from operator import attrgetter, itemgetter
from pathlib import Path
import sys
from time import monotonic
from typing import Any, NamedTuple

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMessage
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Header
from std_srvs.srv import SetBool

from .diagnostics import Diagnostics, ERROR, OK, WARN
from .measurement import ClockBytes, JointStateBytes
from .parameters import ConfigurationError, ParameterizedNode
from .process import executor_for, main_for, realtime_scheduling, spin_once, spin_until
from .qos import CLOCK_QOS, SAMPLE_QOS
from .schema import Param, SHARED
from ..contract import (
    CLOCK, COMMAND, MEASUREMENT, RECORDER_PROGRESS, SELF_SENSING, stamp_nanoseconds, VOLTAGE_LEFT,
    VOLTAGE_RIGHT)
from ..core.model_rate import sample_stamp_ns
from ..hardware.driver import check_device, LinkReader, SerialPlant
from ..hardware.emulator import SUPPLY_VOLTAGE
from ..hardware.link import BAUD, Calibration, DeviceLink, LinkError
from ..hardware.protocol import Status
from ..plant.self_sensing import load as load_self_sensing, SelfSensor
from ..resources import package_directory
from ..safety import SafetyLayer, SafetyLimits, ThermalModel
from ..scenario.disturbances import load_disturbances
from ..scenario.files import ScenarioError
from ..scenario.rigs import load_rig, Rig

PARAMS: tuple[Param, ...] = SHARED + (
    Param('rig', 'single_wire', 'rig A (single_wire) or rig B (antagonistic), or a rig file path',
          read_only=True),
    Param('backend', 'simulation', 'simulation (the simulated rig) or serial (a board on '
          'serial_port, docs/protocol.md)', choices=('simulation', 'serial'), read_only=True),
    Param('seed', 0, 'seed of the sensor noise', 0, 2**31 - 1, read_only=True),
    Param('actuator_name', '', "joint name in joint_states (default: 'wire' or 'slider')",
          read_only=True),
    Param('disturbances', '', 'disturbance schedule in sim/disturbances (or a path); empty: none',
          read_only=True),
    Param('duration', 0.0, 'stop after this much simulated time (0: run until stopped)',
          0.0, 1e6, read_only=True, unit='s'),
    Param('lockstep_timeout', 1.0, 'lockstep: wall time waited for a command before saying so '
          'and re-publishing the sample (the wait goes on)', 0.01, 60.0, unit='s'),
    Param('command_timeout', 0.1, 'realtime: wall time without a command after which 0 V is '
          'applied', 0.002, 60.0, unit='s'),
    Param('recorder_window', 200, 'lockstep: samples a recorder may lag behind before the plant '
          'waits for it (0: never wait)', 0, 100000, read_only=True),
    Param('wait_for_subscribers', 0, 'lockstep: start when joint_states has this many subscribers '
          'and each command topic a publisher (0: start at once)', 0, 100, read_only=True),
    Param('start_delay', 0.0, 'lockstep: wall time to wait after that (lets discovery settle)',
          0.0, 60.0, read_only=True, unit='s'),
    Param('realtime_priority', 50, 'realtime simulation: SCHED_FIFO priority (1-99) of the '
          "plant's thread, so that a busy computer does not delay its ticks; 0: the normal "
          'scheduler; refused without the privilege (then a warning, and the normal scheduler)',
          0, 99, read_only=True),
    Param('self_sensing', '', 'rig A: a wire resistance -> displacement calibration (in '
          'sim/self_sensing, e.g. single_wire, or a path); publishes self_sensing from the '
          'measured V and I; empty: off', read_only=True),
)

_LIMITS = SafetyLimits()
SAFETY = (
    Param('armed_at_start', False, 'safety: start armed; false: 0 V on every wire until ~/arm '
          'is called with true (a real wire must not heat before someone arms it)',
          read_only=True),
    Param('temperature_limit', _LIMITS.temperature_limit, 'safety: estimated wire temperature '
          'that cuts its voltage (the shipped wire: Af 93 degC)', 30.0, 300.0, read_only=True,
          unit='degC'),
    Param('temperature_hysteresis', _LIMITS.temperature_hysteresis, 'safety: the voltage comes '
          'back below temperature_limit minus this', 0.1, 100.0, read_only=True, unit='K'),
    Param('energy_limit', _LIMITS.energy_limit, 'safety: electrical energy into one wire within '
          'energy_window that cuts its voltage (until half of it)', 0.001, 1e6, read_only=True,
          unit='J'),
    Param('energy_window', _LIMITS.energy_window, 'safety: the sliding window of energy_limit',
          0.01, 3600.0, read_only=True, unit='s'),
    Param('voltage_limit', _LIMITS.voltage_limit, 'safety: highest voltage applied to a wire, '
          'whatever is commanded', 0.0, 48.0, read_only=True, unit='V'),
)
"""The safety layer's parameters (defaults: ``safety.SafetyLimits``, README, "Safety")."""
SERIAL = (
    Param('serial_port', '/dev/ttyACM0', "serial: the board's port (or the emulator's pty "
          'or link)', read_only=True),
    Param('baud_rate', BAUD, "serial: the line's rate (docs/protocol.md: 1 Mbaud)", 1200,
          4_000_000, read_only=True, unit='baud'),
    Param('position_per_count', 1e-5, 'serial: position sensor scale', 1e-9, 1.0,
          read_only=True, unit='m/count'),
    Param('position_offset', -1e-3, 'serial: position at 0 counts', -1.0, 1.0, read_only=True,
          unit='m'),
    Param('voltage_per_count', 5.0 / 1023, 'serial: wire voltage scale', 1e-9, 10.0,
          read_only=True, unit='V/count'),
    Param('current_per_count', 1.0 / 1023, 'serial: wire current scale', 1e-9, 10.0,
          read_only=True, unit='A/count'),
    Param('supply_voltage', SUPPLY_VOLTAGE, 'serial: the voltage across a wire at duty 100 %',
          0.1, 48.0, read_only=True, unit='V'),
    Param('handshake_timeout', 2.0, "serial: wall time waited for the device's IDENTIFY",
          0.1, 60.0, read_only=True, unit='s'),
    Param('silence_timeout', 0.5, 'serial: wall time without a sample after which the device '
          'is lost', 0.01, 60.0, read_only=True, unit='s'),
    Param('reconnect_interval', 0.5, 'serial: wall time between attempts to open a lost '
          'device again', 0.01, 60.0, read_only=True, unit='s'),
)
"""The serial backend's parameters (README, "A real wire")."""
PARAMS = PARAMS + SAFETY + SERIAL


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
    """Diagnostic values of the rig's own state: (key, getter)."""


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
        self.serial = v['backend'] == 'serial'
        # The simulated rig, an Actuator (channels, apply(voltages, dt)); on the serial backend
        # the board drives the wires and the rig file only says how many and their thermal model.
        self.rig = rig.build()
        self._wiring = WIRING[self.rig.channels]
        # Disturbance inputs, defaults from the rig file, changeable while running.
        self.declare((
            Param('ambient_temperature', rig.ambient.temperature,
                  'ambient temperature (default: the rig file)', -40.0, 80.0, unit='degC'),
            Param('air_speed', rig.ambient.air_speed,
                  'air speed at the wire (default: the rig file)', 0.0, 20.0, unit='m/s')))
        self.safety = self._safety_layer(rig)
        for name in ('ambient_temperature', 'air_speed'):
            setattr(self.rig, name, self.values[name])
            self.on_change[name] = partial(self._set_environment, name)
        self.checks.append(self._check_ambient)
        self.on_change['lockstep_timeout'] = lambda value: None
        self._command_timeout = self.values['command_timeout']  # read per sample: kept here
        self.on_change['command_timeout'] = lambda value: setattr(self, '_command_timeout', value)
        self.sensor = rig.make_sensor(v['seed'])
        self.limit = rig.supply_limit
        self.dt = 1.0 / v['sample_rate']
        self.lockstep = v['time_mode'] == 'lockstep'
        self._duration = v['duration']
        self._message = JointState()
        self._message.name = [v['actuator_name'] or self._wiring.name]
        self._message.position = [0.0]
        self._message.velocity = [0.0]
        self._message.effort = [0.0]
        self._sample_bytes = JointStateBytes(self._message)
        self._clock_bytes = ClockBytes()
        self._publisher = self.create_publisher(JointState, MEASUREMENT, SAMPLE_QOS)
        self._clock_publisher = (self.create_publisher(ClockMessage, CLOCK, CLOCK_QOS)
                                 if self.lockstep else None)
        self._clock_message = ClockMessage()
        # Commands: the latest voltage of each channel, and whether it answers this sample.
        channels = self.rig.channels
        self._command = [0.0] * channels
        self._fresh = [False] * channels
        self._no_command = [0.0] * channels  # copied in (no allocation per sample)
        self._unanswered = [False] * channels
        self._wires = [getattr(self.rig, name) for name in self._wiring.wires]
        self._currents = [0.0] * channels  # over the last period, as a current sensor reads it
        self._events_logged = 0
        for index, topic in enumerate(self._wiring.topics):
            self.create_subscription(Float64, topic, partial(self._on_command, index), SAMPLE_QOS)
        self.samples = 0
        self.clamped = 0
        self.timeouts = 0
        self.late = 0
        self.missed = 0
        self.command_timeouts = 0
        self._applied = 0.0
        self._last_tick: float | None = None
        self.scheduling = 'the normal scheduler'
        self.waiting = ''
        """Lockstep, before the start: what the plant waits for (in /diagnostics)."""
        """What the realtime loop's thread runs under (``realtime_priority``)."""
        self._max_period = 0.0
        self._done = False
        self._dt_ns = int(round(self.dt * 1e9))
        self._start_wall_ns = 0
        self._start_steady = 0.0
        self._command_at = 0.0
        self._command_lapsed = False
        self._commanded = False
        self._recorded_ns = -1
        self._window = 0
        self._stepping = False
        """Lockstep, while running: the callbacks take the steps (``_run_lockstep``)."""
        self._finished = Future()
        self._sent = 0.0
        self._said = False
        self._wait_recorder = False
        self.recorder_waits = 0
        self.link: DeviceLink | None = None
        self.device: SerialPlant | None = None
        self.reader: LinkReader | None = None
        self._self_sensor, self._sensing = self._self_sensing(v['self_sensing'])
        if self.serial:
            self._open_device()
        self.create_subscription(Header, RECORDER_PROGRESS, self._on_progress, SAMPLE_QOS)
        self.create_service(SetBool, '~/arm', self._on_arm)
        self._diagnostics = Diagnostics(self, self._report)
        where = (f'the board on {v["serial_port"]}' if self.serial else 'simulated')
        self.get_logger().info(f'{rig.name} ({rig.path}), {where}, in {v["time_mode"]} mode at '
                               f'{v["sample_rate"]:g} Hz')
        limits = self.safety.limits
        self.get_logger().info(
            f'safety: {"armed" if self.safety.armed else "disarmed (0 V until ~/arm)"}; '
            f'{limits.temperature_limit:g} degC (back below {limits.release_temperature:g}), '
            f'{limits.energy_limit:g} J per {limits.energy_window:g} s, '
            f'{limits.voltage_limit:g} V at most')

    # Self-sensing ---------------------------------------------------------------------------
    def _self_sensing(self, name: str) -> tuple[SelfSensor | None, JointState | None]:
        """Return the estimator and its message for the ``self_sensing`` parameter (or Nones)."""
        if not name:
            return None, None
        if self.rig.channels != 1:
            raise ConfigurationError('self_sensing: rig A (one wire) only; this rig has '
                                     f'{self.rig.channels} wires')
        path = Path(name)
        if not path.suffix:  # a name: the shipped calibrations
            path = package_directory('sim', 'self_sensing') / 'self_sensing' / f'{name}.yaml'
        try:
            calibration = load_self_sensing(path)
        except (OSError, ValueError, KeyError, TypeError) as error:
            raise ConfigurationError(f'self_sensing: {path}: {error}') from None
        if abs(calibration.sample_period - self.dt) > 1e-12:
            raise ConfigurationError(
                f'self_sensing: {path} was calibrated at {calibration.sample_period:g} s per '
                f'sample, the sample period is {self.dt:g} s')
        message = JointState()
        message.name = list(self._message.name)
        message.position = [0.0]
        message.effort = [0.0]
        self._sensing_publisher = self.create_publisher(JointState, SELF_SENSING, SAMPLE_QOS)
        self.get_logger().info(f'self_sensing: {path} ({calibration.resistance_low:.3f} to '
                               f'{calibration.resistance_high:.3f} ohm)')
        return SelfSensor(calibration), message

    def _publish_self_sensing(self, voltage: float, current: float) -> None:
        """Publish the estimate of this sample (the stamp is joint_states')."""
        sensor, message = self._self_sensor, self._sensing
        assert sensor is not None and message is not None
        message.position[0] = sensor.update(voltage, current)
        message.effort[0] = sensor.resistance
        message.header.stamp = self._message.header.stamp
        self._sensing_publisher.publish(message)

    # The serial backend ---------------------------------------------------------------------
    def _open_device(self) -> None:
        """Greet the board on serial_port; refuse (exit 2) one the node cannot drive."""
        v = self.values
        try:
            calibration = Calibration(v['position_per_count'], v['position_offset'],
                                      v['voltage_per_count'], v['current_per_count'],
                                      v['supply_voltage'])
        except ValueError as error:
            raise ConfigurationError(f'serial: {error}') from None
        clock = self.get_clock()
        link = DeviceLink(calibration, handshake_timeout=v['handshake_timeout'],
                          silence_timeout=v['silence_timeout'], lockstep=self.lockstep,
                          clock_ns=lambda: clock.now().nanoseconds)
        try:
            identify = link.open(v['serial_port'], v['baud_rate'])
            check_device(identify, self.rig.channels, v['sample_rate'])
        except LinkError as error:
            link.close()
            raise ConfigurationError(f'serial: {error}') from None
        self.link = link
        self.device = SerialPlant(link, self.safety, self.dt, self.lockstep)
        self._executor: Callable[[], None] | None = None  # how the link's thread wakes it
        self.reader = LinkReader(link, self.rig.channels, v['sample_rate'], self._wake,
                                 v['reconnect_interval'])
        self.get_logger().info(
            f'serial: {v["serial_port"]}: firmware {".".join(map(str, identify.firmware))}, '
            f'protocol {identify.version}, {identify.sample_rate_hz} Hz, {identify.channels} '
            f'channel(s), measures {identify.measures!r}, max duty '
            f'{identify.max_duty / 65535:.0%}, command timeout '
            f'{identify.command_timeout_periods} periods')

    def _wake(self) -> None:
        """Wake the executor from the link's thread: samples or an event wait (thread-safe)."""
        waker = self._executor
        if waker is not None:
            waker()

    def _run_serial(self, executor: SingleThreadedExecutor) -> None:
        """Publish each sample as it comes, answer the newest: until stopped or the duration."""
        assert self.reader is not None and self.device is not None
        reader, device = self.reader, self.device
        if isinstance(executor, SingleThreadedExecutor):  # its wake() only rebuilds its wait
            self._executor = self.create_guard_condition(lambda: None).trigger
        else:  # the EventsExecutor takes no guard condition; its wake() ends a spin_once
            self._executor = executor.wake
        window = self.values['recorder_window']
        if self.lockstep:
            if not self._wait_for_start(executor):
                return
            self._wait_recorder = window > 0 and self.count_publishers(RECORDER_PROGRESS) > 0
        if self.lockstep:
            reader.start()  # the emulator's lockstep waits: nothing old in the buffer
        else:
            reader.restart()
        sent = monotonic()
        said = False
        self._start_steady = sent
        pending = False  # the newest sample is published and not answered yet
        try:
            while spin_once(executor, 0.05):
                while reader.events:
                    error, text = reader.events.popleft()
                    if error:  # one call site per severity: rclpy refuses a change of it
                        self.get_logger().error(f'serial: {text}')
                    else:
                        self.get_logger().warning(f'serial: {text}')
                readings = reader.readings
                if readings:
                    while readings and not self._done:  # each one, in order
                        if device.take(readings.popleft()):
                            self._serial_sample()
                            pending = True  # the newest is answered below
                            sent = monotonic()
                            said = False
                if self._done:
                    break
                now = monotonic()
                if not reader.connected:
                    self._command_at = now  # no sample to answer: no command is due
                elif not self.lockstep and self._commanded and (
                        now - self._command_at > self._command_timeout):
                    if not self._command_lapsed:
                        self._command_lapsed = True
                        self.command_timeouts += 1
                        self.get_logger().error(
                            f"no command for {self._command_timeout:g} s: the board's "
                            'command timeout drives 0 V')
                if pending and self._answered() and (
                        not self.lockstep or self._recorder_ready(window)):
                    device.answer(self._command, reader.lock)
                    self._fresh[:] = self._unanswered
                    pending = False
                elif self.lockstep and pending and now - sent > self.values['lockstep_timeout']:
                    said = self._say_waiting(said)
                    sent = monotonic()
        finally:
            reader.stop()

    def _serial_sample(self) -> None:
        """Publish the sample just taken (every sample the device sent is published)."""
        device = self.device
        assert device is not None
        if device.events:
            log = self.get_logger()
            while device.events:
                error, text = device.events.popleft()
                if error:  # one call site per severity: rclpy refuses a change of it
                    log.error(f'serial: {text}')
                else:
                    log.info(f'serial: {text}')
        if self.safety.event_count != self._events_logged:
            self._log_safety_events()
        self.samples = device.k
        self._applied = self._wiring.signed(device.applied)
        message = self._message
        stamp = message.header.stamp
        stamp.sec, stamp.nanosec = divmod(device.stamp_ns, 1_000_000_000)
        if self._clock_publisher is not None:
            self._clock_message.clock = stamp
            self._clock_publisher.publish(self._clock_message)
        message.position[0] = device.position
        message.velocity[0] = 0.0  # not measured
        message.effort[0] = self._applied
        self._publisher.publish(message)
        if self._self_sensor is not None:
            self._publish_self_sensing(device.voltage[0], device.current[0])
        if self._duration and device.k * self.dt >= self._duration:
            self._done = True

    def _wait_for_start(self, executor: SingleThreadedExecutor) -> bool:
        """
        Lockstep: wait for the subscribers, the command publishers and the start delay.

        Return False if stopped. With ``wait_for_subscribers`` > 0 the plant also waits until
        each of its command topics (voltage_command, or the split's voltage_left and
        voltage_right) has a publisher: a first sample sent before the commands can reach the
        plant waits the whole ``lockstep_timeout`` and is published again (a rig B graph of
        separate processes, whose split started last, did so once in a fresh clone's tests).
        """
        wanted = self.values['wait_for_subscribers']
        topics = self._wiring.topics if wanted > 0 else ()
        while True:
            subscribers = self.count_subscribers(MEASUREMENT)
            silent = [t for t in topics if self.count_publishers(t) == 0]
            if subscribers >= wanted and not silent:
                break
            self.waiting = (f'{subscribers} of {wanted} {MEASUREMENT} subscribers'
                            + ''.join(f', no publisher on {t}' for t in silent))
            if not spin_once(executor, 0.05):
                return False
        self.waiting = ''
        settle = monotonic() + self.values['start_delay']
        while monotonic() < settle:
            if not spin_once(executor, 0.05):
                return False
        return True

    # Safety -------------------------------------------------------------------------------
    def _safety_layer(self, rig: Rig) -> SafetyLayer:
        """Return the safety layer of the rig's wires, from the parameters."""
        v = self.values
        limits = SafetyLimits(**{p.name: v[p.name] for p in SAFETY if p.name != 'armed_at_start'})
        try:
            return SafetyLayer(ThermalModel.of_wire(rig.wire), limits, self._wiring.wires,
                               v['ambient_temperature'], v['air_speed'], v['armed_at_start'])
        except ValueError as error:
            raise ConfigurationError(f'safety: {error}') from None

    def _check_ambient(self, values: Any) -> str | None:
        """Refuse an ambient temperature from which a tripped wire could never come back."""
        try:
            self.safety.limits.check(values['ambient_temperature'])
        except ValueError as error:
            return str(error)
        return None

    def _set_environment(self, name: str, value: float) -> None:
        """Set a disturbance input of the rig and the environment of the estimate."""
        setattr(self.rig, name, value)
        setattr(self.safety, 'ambient' if name == 'ambient_temperature' else name, value)

    def _on_arm(self, request: SetBool.Request, response: SetBool.Response):
        if request.data:
            response.success, response.message = self.safety.arm()
        else:
            response.success, response.message = True, self.safety.disarm()
        text = f'~/arm {request.data}: {response.message}'
        if response.success:
            self.get_logger().info(text)
        else:
            self.get_logger().warning(text)
        return response

    def _log_safety_events(self) -> None:
        """Log each trip, and each end of one, once (not per sample)."""
        safety = self.safety
        new = min(safety.event_count - self._events_logged, len(safety.events))
        self._events_logged = safety.event_count
        log = self.get_logger()
        for event in list(safety.events)[len(safety.events) - new:]:
            if event.tripped:
                log.error(f'safety trip at t = {event.time:.3f} s: {event.reason}')
            else:
                log.info(f'safety at t = {event.time:.3f} s: {event.reason}')

    # Commands -----------------------------------------------------------------------------
    def _on_command(self, index: int, message: Float64) -> None:
        value = message.data
        if not 0.0 <= value <= self.limit:  # NaN fails both comparisons
            self.clamped += 1
            value = 0.0 if not value >= 0.0 else self.limit
        self._command[index] = value
        self._fresh[index] = True
        self._command_at = monotonic()
        self._commanded = True
        if self._command_lapsed:
            self._command_lapsed = False
            self.get_logger().info('commands are back')
        if self._stepping:  # lockstep: this answer may complete the sample (_run_lockstep)
            self._advance()

    def _on_progress(self, message: Header) -> None:
        self._recorded_ns = stamp_nanoseconds(message.stamp)
        if self._stepping:
            self._advance()

    def _answered(self) -> bool:
        return False not in self._fresh  # every channel has its command for this sample

    # Samples ------------------------------------------------------------------------------
    def _step_rig(self) -> float:
        """Apply the held command over one period; return the true displacement."""
        t = self.samples * self.dt
        if self._schedule is not None:
            self._schedule.apply(self.rig, t)
        safe = self.safety.apply(self._command, self.dt, None, self._currents)
        x = self.rig.apply(safe, self.dt)
        wires = self._wires
        for i in range(len(wires)):  # the simulated current sensor, for the next estimate
            self._currents[i] = wires[i].current
        if self.safety.event_count != self._events_logged:
            self._log_safety_events()
        self._applied = self._wiring.signed(safe)
        self.samples += 1
        return x

    def _apply_and_measure(self) -> None:
        """Apply the held command over one period and publish the resulting sample."""
        x = self._step_rig()
        self._fresh[:] = self._unanswered
        self._publish_sample(x)

    def _publish_sample(self, x: float) -> None:
        message = self._message  # kept up to date: self-sensing and _republish read it
        if self.lockstep:
            nanoseconds = sample_stamp_ns(self.samples, self.dt)  # as the offline loop
        else:  # on the grid of sample periods from the start, in wall-clock time
            nanoseconds = self._start_wall_ns + self.samples * self._dt_ns
        sec, nanosec = divmod(nanoseconds, 1_000_000_000)
        stamp = message.header.stamp
        stamp.sec, stamp.nanosec = sec, nanosec
        if self.lockstep:
            self._clock_message.clock = stamp
            if self._clock_publisher is not None:  # lockstep always has one
                self._clock_publisher.publish(self._clock_bytes.pack(sec, nanosec))
        position = message.position[0] = self.sensor.measure(x)
        velocity = message.velocity[0] = self.rig.velocity
        effort = message.effort[0] = self._applied
        # raw: the bytes rclpy would make of the message (measurement.py, tested to the bit)
        self._publisher.publish(self._sample_bytes.pack(sec, nanosec, position, velocity, effort))
        if self._self_sensor is not None:  # V and I of the period, as a board measures them
            self._publish_self_sensing(self._applied, self._currents[0])

    def _tick(self) -> None:
        """Realtime: integrate over the wall time elapsed, in whole sample periods; publish."""
        now = monotonic()
        if self._last_tick is None:  # the first firing starts the clock: sample 0 is now
            self._last_tick = now
            self._start_steady = now
            self._start_wall_ns = self.get_clock().now().nanoseconds
            self._command_at = now
            self._publish_sample(self.rig.displacement)
            return
        due = int((now - self._start_steady) / self.dt + 0.5) - self.samples
        if due < 1:
            return  # early: no period has elapsed yet
        period = now - self._last_tick
        self._last_tick = now
        if period > self._max_period:
            self._max_period = period
        if due > 1:
            self.late += 1
            self.missed += due - 1
        if self._commanded and now - self._command_at > self._command_timeout:
            if not self._command_lapsed:
                self._command_lapsed = True
                self.command_timeouts += 1
                self.get_logger().error(
                    f'no command for {self._command_timeout:g} s: applying 0 V')
            self._command[:] = self._no_command
        for _ in range(due - 1):
            self._step_rig()
        self._apply_and_measure()
        if self._duration and self.samples * self.dt >= self._duration:
            self._done = True

    def run(self, others: Sequence[Node] = ()) -> None:
        """
        Spin (realtime) or step in lockstep until shutdown or the duration is reached.

        ``others``: nodes of this process spun by the same executor (``nodes.composed``). The
        serial backend's link thread wakes a SingleThreadedExecutor through a guard condition,
        which the EventsExecutor does not take.
        """
        if not self.lockstep and not self.serial:  # before the executor: its threads inherit it
            self.scheduling, refused = realtime_scheduling(self.values['realtime_priority'])
            if refused:
                self.get_logger().warning(f'realtime: {refused}; the ticks may come late on a '
                                          'busy computer')
        with executor_for(self, others, events=not self.serial) as executor:
            self._run(executor)
            # The final state on /diagnostics (a trip in the last second of a run would
            # otherwise never be said: the timer publishes once a second of wall time)
            self._diagnostics.publish()
            spin_once(executor, 0.1)

    def _run(self, executor: SingleThreadedExecutor) -> None:
        if self.serial:
            self._run_serial(executor)
            return
        if not self.lockstep:
            self._run_realtime(executor)
            return
        if not self._wait_for_start(executor):
            return
        self._run_lockstep(executor)

    def _run_lockstep(self, executor: Any) -> None:
        """
        Lockstep: publish sample 0, then step from the callbacks until the duration or a stop.

        *Decision* (issue 12): the plant takes the next step in the callback that completes a
        sample's answer (``_on_command``, or ``_on_progress`` when it waited for the
        recorder), while the executor runs every event in between without coming back to
        this loop (``spin_until_future_complete``, 0.05 s at a time). The loop around
        ``spin_once`` that this replaces came back to Python after each of the eleven events
        of a composed sample: a fifth of a composed lockstep run (0.622 against 0.496 ms per
        sample, three interleaved 20 s pairs). The same samples in the same order (the graph
        tests, bit for bit). Every 0.05 s the loop looks for a stop, and for a sample left
        unanswered for ``lockstep_timeout`` (said, and the sample published again).
        """
        self._window = self.values['recorder_window']
        self._wait_recorder = (self._window > 0
                               and self.count_publishers(RECORDER_PROGRESS) > 0)
        self._fresh[:] = self._unanswered  # nothing before sample 0 answers it
        self._finished = Future()
        self._sent = monotonic()
        self._said = False
        self._stepping = True
        try:
            self._publish_sample(self.rig.displacement)  # sample 0: the rig at rest
            while not self._finished.done() and spin_until(executor, self._finished, 0.05):
                self._watch()
        finally:
            self._stepping = False

    def _advance(self) -> None:
        """Lockstep: take the next step if the sample is answered and the recorder is near."""
        if self._answered_and_ready():
            if self._duration and self.samples * self.dt >= self._duration:
                if not self._finished.done():
                    self._finished.set_result(True)
                return
            self._apply_and_measure()
            self._sent = monotonic()
            self._said = False

    def _watch(self) -> None:
        """Lockstep, every 0.05 s: go on if nothing else will (a recorder left); say a wait."""
        self._advance()
        if not self._finished.done() and not self._answered_and_ready() and (
                monotonic() - self._sent > self.values['lockstep_timeout']):
            self._said = self._say_waiting(self._said)
            self._sent = monotonic()

    def _answered_and_ready(self) -> bool:
        return self._answered() and self._recorder_ready(self._window)

    def _run_realtime(self, executor: Any) -> None:
        """
        Realtime: tick on the wall clock from this loop, the executor spun in between.

        *Decision* (issue 12): not an rclpy timer. The EventsExecutor fires a timer from a
        thread of its own, which then wakes the executor's: two wake-ups per sample, each a
        chance for the scheduler to be late, and 0.3 % of a lone plant's ticks came late on a
        busy machine. Here the executor waits for events only until the next sample is due
        (spin_once with that timeout) and this thread then ticks: one wake-up. When the
        computer is late, one event is still taken per tick, so commands keep coming.
        """
        self._tick()  # sample 0: starts the clock
        while not self._done:
            wait = self._start_steady + (self.samples + 1) * self.dt - monotonic()
            if wait > 0.0:
                if not spin_once(executor, min(wait, 0.1)):
                    return
                continue
            self._tick()
            if not spin_once(executor, 0.0):
                return

    def _recorder_ready(self, window: int) -> bool:
        """Lockstep: True unless a recorder is more than ``window`` samples behind."""
        if not self._wait_recorder or self.samples < window:
            return True
        return self._recorded_ns >= sample_stamp_ns(self.samples - window, self.dt)

    def _say_waiting(self, said: bool) -> bool:
        """Lockstep: a sample is not answered in time; say why, keep waiting."""
        t = self.samples * self.dt
        if not self._answered():
            self.timeouts += 1
            self._republish()
            if not said:
                self.get_logger().warning(
                    f'lockstep: no command yet for the sample at t = {t:.3f} s; waiting (the '
                    'sample is re-published)', throttle_duration_sec=1.0)
            return True
        self.recorder_waits += 1
        if self.count_publishers(RECORDER_PROGRESS) == 0:
            self._wait_recorder = False
            self.get_logger().error(
                f'lockstep: the recorder has left the graph at t = {t:.3f} s; no longer waiting '
                'for it (the bag ends here)')
        elif not said:
            self.get_logger().warning(
                f'lockstep: waiting for the recorder (it has written up to '
                f'{self._recorded_ns * 1e-9:.3f} s of {t:.3f} s)', throttle_duration_sec=1.0)
        return True

    def _republish(self) -> None:  # (serial: the newest sample's message, as published)
        self._publisher.publish(self._message)
        if self._clock_publisher is not None:
            self._clock_publisher.publish(self._clock_message)

    # Diagnostics --------------------------------------------------------------------------
    def _report(self):
        level, message = OK, 'running'
        if self.waiting:
            message = f'waiting to start: {self.waiting}'
        if self.clamped:
            level, message = WARN, f'{self.clamped} commands outside [0, {self.limit:g}] V clamped'
        if self.lockstep and self.timeouts:
            level, message = WARN, f'{self.timeouts} lockstep timeouts (command not answered)'
        if not self.lockstep and self.samples and self.missed > 0.05 * self.samples:
            level, message = ERROR, f'{self.missed} of {self.samples} sample periods missed'
        if self._command_lapsed:
            level, message = ERROR, 'no command: applying 0 V'
        if self.serial:  # after the lapse: a lost device or a host fault is why none came
            level, message = self._serial_status(level, message)
        safety = self.safety
        if safety.tripped:
            level, message = ERROR, f'safety trip, 0 V: {safety.reason}'
        elif not safety.armed:  # WARN, or said beside a worse status
            disarmed = 'disarmed: 0 V on every wire (~/arm true arms)'
            level, message = (WARN, disarmed) if level == OK else (level,
                                                                   f'{message}; {disarmed}')
        rig = self.rig
        elapsed = monotonic() - self._start_steady if self._start_steady else 0.0
        published = self.samples - self.missed
        values = {'samples': self.samples, 'simulated time s': self.samples * self.dt,
                  'missed samples': self.missed, 'command timeouts': self.command_timeouts,
                  'achieved rate Hz': published / elapsed if elapsed > 0.0 else 0.0,
                  'recorder waits': self.recorder_waits, 'input V': self._applied,
                  'clamped commands': self.clamped, 'lockstep timeouts': self.timeouts,
                  'late samples': self.late, 'max period s': self._max_period,
                  'air speed m/s': rig.air_speed, 'ambient degC': rig.ambient_temperature}
        if self.serial:
            values.update(self._serial_values())
        else:
            values['displacement m'] = rig.displacement
            if not self.lockstep:
                values['scheduling'] = self.scheduling
            for key, value in self._wiring.values:
                values[key] = value(rig)
        values.update({'armed': safety.armed, 'safety trips': safety.trips,
                       'over-temperature trips': safety.over_temperature_trips,
                       'energy trips': safety.energy_trips,
                       'voltage-limited commands': safety.limited,
                       'last safety trip': safety.last_trip or 'none'})
        single = safety.channels == 1
        for i, name in enumerate(safety.names):
            prefix = '' if single else f'{name} '
            values[f'{prefix}estimated temperature degC'] = safety.estimates[i].temperature
            values[f'{prefix}energy in window J'] = safety.windows[i].total
            values[f'{prefix}resistance ohm'] = safety.resistance[i]
        return level, message, values

    def _serial_status(self, level: int, message: str) -> tuple[int, str]:
        """Return the serial backend's status, or ``level, message`` if it has nothing worse."""
        reader, device = self.reader, self.device
        assert reader is not None and device is not None
        second = max(1, int(round(1.0 / self.dt)))
        if not reader.connected:
            return ERROR, f"device lost, 0 V (the board's command timeout): {reader.lost_reason}"
        if device.fault:
            return ERROR, f'0 V on every wire: {device.fault}'
        recent = [(Status.OVER_CURRENT, ERROR, 'the board cut an over-current'),
                  (Status.HIGH_POWER, ERROR, 'the board cut a wire at high power too long'),
                  (Status.TIMEOUT, WARN, 'the board timed out (no command in time): 0 V'),
                  (Status.DUTY_LIMITED, WARN, 'the board clamped a duty to its maximum')]
        for flag, worse, text in recent:
            if device.recent(flag, second) and worse > level:
                return worse, f'{text} within the last second'
        return level, message

    def _serial_values(self) -> dict[str, Any]:
        """Return the link's and the device's diagnostic values."""
        reader, device, link = self.reader, self.device, self.link
        assert reader is not None and device is not None and link is not None
        stats = link.stats
        identify = link.identify
        values: dict[str, Any] = {
            'port': self.values['serial_port'], 'connected': reader.connected,
            'lost because': reader.lost_reason or 'none',
            'firmware': '.'.join(map(str, identify.firmware)) if identify else 'none',
            'device samples': stats.samples, 'lost samples': stats.lost,
            'late samples from the device': stats.late, 'answers': device.answers,
            'unanswered samples': device.unanswered, 'crc errors': stats.crc_errors,
            'refused frames': stats.frame_errors, 'skipped bytes': stats.skipped_bytes,
            'device resets': stats.resets, 'reconnects': stats.reconnects,
            'device losses': stats.losses, 'write timeouts': stats.write_timeouts,
            'lost share of the last block': device.last_block_lost,
            'sensor out of range samples': device.sensor_range_samples,
            'sensor faults': device.sensor_faults, 'line faults': device.line_faults,
            'host fault': device.fault or 'none',
            'stamp latency s': (link.clock.offset_ns * 1e-9 if link.clock else 0.0)}
        for flag, count in device.flag_counts.items():
            values[f'device {str(flag.name).lower()} samples'] = count
        single = len(device.voltage) == 1
        for i, name in enumerate(self._wiring.wires):
            prefix = '' if single else f'{name} '
            values[f'{prefix}measured voltage V'] = device.voltage[i]
            values[f'{prefix}measured current A'] = device.current[i]
        return values


def main(args: list[str] | None = None) -> int:
    """Run the plant node."""
    return main_for(PlantNode, args)


if __name__ == '__main__':
    sys.exit(main())
