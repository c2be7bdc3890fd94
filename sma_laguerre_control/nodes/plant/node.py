"""
The plant/sensor driver: runs a rig at the sample rate and publishes its measurement.

Each sample: the rig applies the latest command over the last sample period (zero-order
hold), the sensor measures it, and ``joint_states`` carries the sample time, the measured
displacement and the input applied over that period (``effort``), so that every sample pairs
y and u exactly.

Time modes: ``realtime`` (the simulated wire follows the wall clock, as a real one does; 0 V
after ``command_timeout`` without a command) or ``lockstep`` (simulated time on /clock; each
sample waits for its command, and for a recorder that falls ``recorder_window`` samples
behind, however long that takes). Backends: ``simulation`` (the rig file's simulated rig) or
``serial`` (a board, or ``sma-emulator``, on ``serial_port``: the device keeps time).

Safety: every voltage the node applies, on every backend, goes through the safety layer
(``safety.SafetyLayer``), so that the wire's safety does not depend on the controller being
right. Disarmed, every wire gets 0 V: the state at start unless ``armed_at_start``.
``~/arm`` (std_srvs/SetBool) arms (true) and disarms (false); arming is refused while a trip
holds. A wire whose temperature, estimated from the electrical power measured into it,
reaches ``temperature_limit`` gets 0 V until it has cooled below ``temperature_limit -
temperature_hysteresis``; one that took ``energy_limit`` in the last ``energy_window`` seconds
gets 0 V until half of it; no wire gets more than ``voltage_limit``.

docs/nodes.md (time modes, topics, diagnostics), docs/hardware.md (the serial backend) and
docs/safety.md (the safety layer, the faults) say more; the modules of this package too.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial
import sys
from time import monotonic
from typing import Any

from rclpy.node import Node
from std_msgs.msg import Float64, Float64MultiArray, Header
from std_srvs.srv import SetBool

from .commands import Commands
from .hand import HandSimulation, joint_reports
from .lockstep import Lockstep
from .output import SampleOutput, self_sensor
from .parameters import ENVIRONMENT, environment, PARAMS, SAFETY
from .realtime import Realtime
from .serial import Serial
from .simulation import Simulation
from .state import Backend, PlantState
from .status import report
from .wiring import hand_wiring, WIRING
from ..diagnostics import Diagnostics
from ..measurement import deserialised
from ..parameters import ConfigurationError, ParameterizedNode
from ..process import executor_for, main_for, spin_once
from ..qos import SAMPLE_QOS
from ...contract import (
    float64_multiarray, RECORDER_PROGRESS, stamp_nanoseconds, WIRE_VOLTAGES)
from ...plant.hand import Hand
from ...safety import SafetyLayer, SafetyLimits, ThermalModel
from ...scenario.disturbances import load_disturbances
from ...scenario.files import ScenarioError
from ...scenario.hands import HandRig, load_any_rig
from ...scenario.rigs import Rig


class PlantNode(ParameterizedNode):
    """The plant/sensor driver (see the module docstring)."""

    PARAMS = PARAMS

    def __init__(self) -> None:
        super().__init__('plant', PARAMS)
        v = self.values
        try:
            rig = load_any_rig(v['rig'])
            schedule = load_disturbances(v['disturbances']) if v['disturbances'] else None
        except ScenarioError as error:
            raise ConfigurationError(str(error)) from None
        # The simulated rig, an Actuator (channels, apply(voltages, dt)); on the serial backend
        # the board drives the wires and the rig file only says how many and their thermal model.
        # A hand (several joints): plant.Hand, its wires' voltages in one message.
        hand = isinstance(rig, HandRig)
        if hand and v['backend'] != 'simulation':
            raise ConfigurationError(f'backend {v["backend"]}: a hand ({rig.path}) runs on the '
                                     'simulation backend only')
        actuator = rig.build()
        wiring = hand_wiring(actuator) if hand else WIRING[actuator.channels]
        self.declare(environment(rig))  # disturbance inputs, changeable while running
        safety = self._safety_layer(rig, wiring.wires)
        for name in ENVIRONMENT:
            setattr(actuator, name, self.values[name])
            self.on_change[name] = partial(self._set_environment, name)
        self.checks.append(self._check_ambient)
        lockstep = v['time_mode'] == 'lockstep'
        sensor, path = self_sensor(v['self_sensing'], actuator.channels, 1.0 / v['sample_rate'])
        joint = (list(actuator.joints) if isinstance(actuator, Hand)
                 else v['actuator_name'] or wiring.name)
        output = SampleOutput(self, joint, lockstep, sensor)
        if sensor is not None:
            calibration = sensor.calibration
            self.get_logger().info(f'self_sensing: {path} ({calibration.resistance_low:.3f} to '
                                   f'{calibration.resistance_high:.3f} ohm)')
        self.state = PlantState(self, actuator, wiring, safety,
                                Commands(actuator.channels, rig.supply_limit), output)
        self.on_change['lockstep_timeout'] = lambda value: None
        self.on_change['command_timeout'] = partial(setattr, self.state, 'command_timeout')
        self.lockstep = Lockstep(self.state) if lockstep else None
        """The lockstep time mode (the gate on answers and on the recorder), None in realtime."""
        if isinstance(rig, HandRig):
            self.create_subscription(Float64MultiArray, WIRE_VOLTAGES, self._on_wires,
                                     SAMPLE_QOS, raw=True)
            self.backend: Backend = HandSimulation(self.state, self.lockstep,
                                                   rig.make_sensor(v['seed']), schedule)
        else:
            for index, topic in enumerate(wiring.topics):
                self.create_subscription(Float64, topic, partial(self._on_command, index),
                                         SAMPLE_QOS)
            self.backend = (
                Serial(self.state, self.lockstep) if v['backend'] == 'serial'
                else Simulation(self.state, self.lockstep, rig.make_sensor(v['seed']),
                                schedule))
        self.create_subscription(Header, RECORDER_PROGRESS, self._on_progress, SAMPLE_QOS)
        self.create_service(SetBool, '~/arm', self._on_arm)
        self._diagnostics = Diagnostics(
            self, partial(report, self.state, self.backend, self.lockstep),
            joints=partial(joint_reports, self.state, actuator)
            if isinstance(actuator, Hand) else None)
        realtime = getattr(self.backend, 'realtime', None)
        if isinstance(realtime, Realtime):  # the statuses right after a tick, not at any moment
            self._diagnostics.publish_from_loop()
            realtime.after_tick = self._diagnostics.publish_if_due
        where = (f'the board on {v["serial_port"]}' if v['backend'] == 'serial'
                 else 'simulated')
        self.get_logger().info(f'{rig.name} ({rig.path}), {where}, in {v["time_mode"]} mode at '
                               f'{v["sample_rate"]:g} Hz')
        limits = safety.limits
        self.get_logger().info(
            f'safety: {"armed" if safety.armed else "disarmed (0 V until ~/arm)"}; '
            f'{limits.temperature_limit:g} degC (back below {limits.release_temperature:g}), '
            f'{limits.energy_limit:g} J per {limits.energy_window:g} s, '
            f'{limits.voltage_limit:g} V at most')

    def run(self, others: Sequence[Node] = ()) -> None:
        """
        Run the backend in the time mode until shutdown or the duration is reached.

        ``others``: nodes of this process spun by the same executor (``nodes.composed``).
        """
        self.backend.prepare()  # before the executor: its threads inherit the scheduling
        with executor_for(self, others, events=self.backend.events) as executor:
            self.backend.run(executor)
            # The final state on /diagnostics (a trip in the last second of a run would
            # otherwise never be said: the timer publishes once a second of wall time)
            self._diagnostics.publish()
            spin_once(executor, 0.1)

    # Commands and progress ------------------------------------------------------------------
    def _on_command(self, index: int, message: Float64) -> None:
        state = self.state
        if state.commands.take(index, message.data, monotonic()):
            self.get_logger().info('commands are back')
        if state.on_answer is not None:  # lockstep: this answer may complete the sample
            state.on_answer()

    def _on_wires(self, data: bytes) -> None:
        """Take the voltages of every wire of a hand (raw: ``contract.float64_multiarray``)."""
        array = float64_multiarray(data)
        if array is None:
            message = deserialised(data, Float64MultiArray)
            if message is None:
                self.state.commands.refused += 1
                return
            array = (message.layout.data_offset, message.data)
        offset, values = array
        state = self.state
        if state.commands.take_all(values[offset:] if offset else values, monotonic()):
            self.get_logger().info('commands are back')
        if state.on_answer is not None:  # lockstep: this answer may complete the sample
            state.on_answer()

    def _on_progress(self, message: Header) -> None:
        if self.lockstep is not None:
            self.lockstep.recorded_ns = stamp_nanoseconds(message.stamp)
        if self.state.on_answer is not None:
            self.state.on_answer()

    # Safety -------------------------------------------------------------------------------
    def _safety_layer(self, rig: Rig | HandRig, wires: Sequence[str]) -> SafetyLayer:
        """Return the safety layer of the rig's wires, from the parameters."""
        v = self.values
        limits = SafetyLimits(**{p.name: v[p.name] for p in SAFETY if p.name != 'armed_at_start'})
        models = ([ThermalModel.of_wire(wire) for wire in rig.wire_parameters]
                  if isinstance(rig, HandRig) else ThermalModel.of_wire(rig.wire))
        try:
            return SafetyLayer(models, limits, wires,
                               v['ambient_temperature'], v['air_speed'], v['armed_at_start'])
        except ValueError as error:
            raise ConfigurationError(f'safety: {error}') from None

    def _check_ambient(self, values: Any) -> str | None:
        """Refuse an ambient temperature from which a tripped wire could never come back."""
        try:
            self.state.safety.limits.check(values['ambient_temperature'])
        except ValueError as error:
            return str(error)
        return None

    def _set_environment(self, name: str, value: float) -> None:
        """Set a disturbance input of the rig and the environment of the estimate."""
        setattr(self.state.rig, name, value)
        setattr(self.state.safety, 'ambient' if name == 'ambient_temperature' else name, value)

    def _on_arm(self, request: SetBool.Request, response: SetBool.Response) -> Any:
        safety = self.state.safety
        if request.data:
            response.success, response.message = safety.arm()
        else:
            response.success, response.message = True, safety.disarm()
        text = f'~/arm {request.data}: {response.message}'
        if response.success:
            self.get_logger().info(text)
        else:
            self.get_logger().warning(text)
        return response


def main(args: list[str] | None = None) -> int:
    """Run the plant node."""
    return main_for(PlantNode, args)


if __name__ == '__main__':
    sys.exit(main())
