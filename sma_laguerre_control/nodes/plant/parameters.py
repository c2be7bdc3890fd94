"""The plant node's parameters, declared once (docs/parameters.md is generated from them)."""

from __future__ import annotations

from ..schema import Param, SHARED
from ...hardware.link import BAUD, SUPPLY_VOLTAGE
from ...safety import SafetyLimits
from ...scenario.hands import HandRig
from ...scenario.rigs import Rig

GENERAL: tuple[Param, ...] = SHARED + (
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
"""The node's own parameters, and those of every node on the sample stream."""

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
"""The safety layer's parameters (defaults: ``safety.SafetyLimits``; docs/safety.md)."""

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
"""The serial backend's parameters (docs/hardware.md)."""

PARAMS = GENERAL + SAFETY + SERIAL
"""Every parameter the plant declares at start (``environment`` follows once the rig is read)."""


def environment(rig: Rig | HandRig) -> tuple[Param, Param]:
    """Return the disturbance inputs, declared once the rig is loaded: its values as defaults."""
    return (Param('ambient_temperature', rig.ambient.temperature,
                  'ambient temperature (default: the rig file)', -40.0, 80.0, unit='degC'),
            Param('air_speed', rig.ambient.air_speed,
                  'air speed at the wire (default: the rig file)', 0.0, 20.0, unit='m/s'))


ENVIRONMENT = ('ambient_temperature', 'air_speed')
"""The names of ``environment``'s parameters (changeable while the node runs)."""
