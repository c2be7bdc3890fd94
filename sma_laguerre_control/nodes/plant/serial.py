"""
The serial backend: a board (firmware/, or ``sma-emulator``) on ``serial_port``.

The device keeps time (``hardware.driver``). The node greets it at start (a port that cannot
be opened, no IDENTIFY, another protocol version, or a device of other channels or another
sample rate: exit 2 with the reason), publishes each sample as it arrives (stamped t0 + k /
rate on the wall clock, the link's clock mapping; in ``lockstep``, against the emulator's
lockstep mode, k / rate of simulated time on /clock), and answers the newest sample with the
held commands once every channel has one (in lockstep, through the ``Lockstep`` gate: once
its command came and the recorder keeps up). ``effort`` is the duty the device drove at its
PWM's resolution times ``supply_voltage``; the safety estimate uses the measured voltage and
current. A lost device (a pulled cable, a board off, no sample for ``silence_timeout``) is
ERROR on /diagnostics, the board's command timeout holds its wire at 0 V, and the node opens
the port again every ``reconnect_interval`` s; a device reset is greeted again. A position out
of the sensor's range is published as NaN and cuts every wire to 0 V until it has been in
range for 20 samples; a line that loses more than 20 % of a block of 100 samples cuts them
until a block loses less than 10 % (``hardware.driver.SerialPlant``).
"""

from __future__ import annotations

from collections import deque
from time import monotonic
from typing import Any

from rclpy.executors import SingleThreadedExecutor

from .lockstep import Lockstep
from .state import PlantState
from ..diagnostics import ERROR, WARN
from ..parameters import ConfigurationError
from ..process import spin_once
from ...hardware.driver import check_device, LinkReader, SerialPlant
from ...hardware.link import Calibration, DeviceLink, LinkError
from ...hardware.protocol import Status

RECENT = ((Status.OVER_CURRENT, ERROR, 'the board cut an over-current'),
          (Status.HIGH_POWER, ERROR, 'the board cut a wire at high power too long'),
          (Status.TIMEOUT, WARN, 'the board timed out (no command in time): 0 V'),
          (Status.DUTY_LIMITED, WARN, 'the board clamped a duty to its maximum'))
"""The board's flags said on /diagnostics when one came within the last second."""


def say(log: Any, events: deque[tuple[bool, str]], warn: bool) -> None:
    """Log the link's or the device's events: errors as such, the others as warnings or info."""
    while events:
        error, text = events.popleft()
        if error:  # one call site per severity: rclpy refuses a change of it
            log.error(f'serial: {text}')
        elif warn:
            log.warning(f'serial: {text}')
        else:
            log.info(f'serial: {text}')


class Serial:
    """A board on a serial line behind the plant node (``backend: serial``)."""

    events = False
    """The link's thread wakes a SingleThreadedExecutor through a guard condition, which the
    EventsExecutor does not take."""

    def __init__(self, state: PlantState, lockstep: Lockstep | None) -> None:
        self.state = state
        self.lockstep = lockstep
        node = state.node
        v = node.values
        try:
            calibration = Calibration(v['position_per_count'], v['position_offset'],
                                      v['voltage_per_count'], v['current_per_count'],
                                      v['supply_voltage'])
        except ValueError as error:
            raise ConfigurationError(f'serial: {error}') from None
        clock = node.get_clock()
        link = DeviceLink(calibration, handshake_timeout=v['handshake_timeout'],
                          silence_timeout=v['silence_timeout'], lockstep=lockstep is not None,
                          clock_ns=lambda: clock.now().nanoseconds)
        try:
            identify = link.open(v['serial_port'], v['baud_rate'])
            check_device(identify, state.rig.channels, v['sample_rate'])
        except LinkError as error:
            link.close()
            raise ConfigurationError(f'serial: {error}') from None
        self.link = link
        self.device = SerialPlant(link, state.safety, state.dt, lockstep is not None)
        self._waker: Any = None  # how the link's thread wakes the executor (``run``)
        self._done = False  # the sample of the duration is published
        self.reader = LinkReader(link, state.rig.channels, v['sample_rate'], self._wake,
                                 v['reconnect_interval'])
        node.get_logger().info(
            f'serial: {v["serial_port"]}: firmware {".".join(map(str, identify.firmware))}, '
            f'protocol {identify.version}, {identify.sample_rate_hz} Hz, {identify.channels} '
            f'channel(s), measures {identify.measures!r}, max duty '
            f'{identify.max_duty / 65535:.0%}, command timeout '
            f'{identify.command_timeout_periods} periods')

    def prepare(self) -> None:
        """Nothing before the executor: the board keeps the time, not this thread."""

    def _wake(self) -> None:
        """Wake the executor from the link's thread: samples or an event wait (thread-safe)."""
        waker = self._waker
        if waker is not None:
            waker()

    def run(self, executor: Any) -> None:
        """Publish each sample as it comes, answer the newest: until stopped or the duration."""
        state, reader, device = self.state, self.reader, self.device
        commands, lockstep, node = state.commands, self.lockstep, state.node
        log = node.get_logger()
        if isinstance(executor, SingleThreadedExecutor):  # its wake() only rebuilds its wait
            self._waker = node.create_guard_condition(lambda: None).trigger
        else:  # the EventsExecutor takes no guard condition; its wake() ends a spin_once
            self._waker = executor.wake
        if lockstep is not None:
            if not lockstep.wait_for_start(executor):
                return
            lockstep.begin()
            reader.start()  # the emulator's lockstep waits: nothing old in the buffer
        else:
            reader.restart()
        sent = monotonic()
        said = False
        state.started = sent
        pending = False  # the newest sample is published and not answered yet
        try:
            while spin_once(executor, 0.05):
                if reader.events:
                    say(log, reader.events, warn=True)
                readings = reader.readings
                if readings:
                    while readings and not self._done:  # each one, in order
                        if device.take(readings.popleft()):
                            self._publish()
                            pending = True  # the newest is answered below
                            sent = monotonic()
                            said = False
                now = monotonic()
                if self._done:  # lockstep: only once the recorder has the last sample
                    if lockstep is None or lockstep.recorder_ready():
                        break
                    if now - sent > node.values['lockstep_timeout']:
                        said = lockstep.say_recorder(said)
                        sent = monotonic()
                    continue
                if not reader.connected:
                    commands.received_at = now  # no sample to answer: no command is due
                elif lockstep is None and commands.overdue(now, state.command_timeout):
                    if commands.lapse():
                        log.error(
                            f"no command for {state.command_timeout:g} s: the board's "
                            'command timeout drives 0 V')
                if pending and commands.answered and (
                        lockstep is None or lockstep.recorder_ready()):
                    device.answer(commands.held, reader.lock)
                    commands.consume()
                    pending = False
                elif (lockstep is not None and pending
                      and now - sent > node.values['lockstep_timeout']):
                    said = lockstep.say_waiting(said)
                    sent = monotonic()
        finally:
            reader.stop()

    def _publish(self) -> None:
        """Publish the sample just taken (every sample the device sent is published)."""
        state, device = self.state, self.device
        if device.events:
            say(state.node.get_logger(), device.events, warn=False)
        if state.safety.event_count != state.logged_events:
            state.log_safety_events()
        state.samples = device.k
        state.applied = state.wiring.signed(device.applied)
        state.output.publish(device.stamp_ns, device.position, 0.0, state.applied,
                             device.voltage[0], device.current[0])
        if state.at_end():
            self._done = True

    def status(self, level: Any, message: str) -> tuple[Any, str]:
        """Return the link's and the board's status, or ``level, message`` if not worse."""
        reader, device = self.reader, self.device
        second = max(1, int(round(1.0 / self.state.dt)))
        if not reader.connected:
            return ERROR, f"device lost, 0 V (the board's command timeout): {reader.lost_reason}"
        if device.fault:
            return ERROR, f'0 V on every wire: {device.fault}'
        for flag, worse, text in RECENT:
            if device.recent(flag, second) and worse > level:
                return worse, f'{text} within the last second'
        return level, message

    def values(self) -> dict[str, Any]:
        """Return the link's and the device's diagnostic values."""
        reader, device, link = self.reader, self.device, self.link
        stats = link.stats
        identify = link.identify
        values: dict[str, Any] = {
            'port': self.state.node.values['serial_port'], 'connected': reader.connected,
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
        for i, name in enumerate(self.state.wiring.wires):
            prefix = '' if single else f'{name} '
            values[f'{prefix}measured voltage V'] = device.voltage[i]
            values[f'{prefix}measured current A'] = device.current[i]
        return values
