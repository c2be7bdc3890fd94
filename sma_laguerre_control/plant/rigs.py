"""
The paper's two rigs: one wire under a dead weight (A), and an antagonistic pair (B).

Both take their parameters as a ``RigParameters`` (``scenario.load_rig`` reads them from a rig
file in sim/; ``load_rig(name).build()`` makes the rig). Both are ``Actuator``s: ``channels``
voltage inputs, ``apply(voltages, dt)``, ``split(command)``.

Disturbances are inputs the model takes while it runs: set ``ambient_temperature`` (degC) and
``air_speed`` (m/s) at any time. A voltage that is not a
number, negative or above the supply limit, or a dt that is not positive, is refused with
ValueError before anything is integrated.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math
from typing import Protocol

from .actuator import split_by_sign
from .bounded import Bounded
from .wire import Wire, WireParameters

GRAVITY = 9.80665
_FORCE_TOLERANCE = 1e-7  # N: about 1e-11 m of slider position


def _check_step(voltage: float, limit: float, dt: float, name: str = 'voltage') -> None:
    # One comparison chain refuses NaN (all comparisons false), negatives and over-limits.
    if not 0.0 <= voltage <= limit:
        raise ValueError(
            f'{name} must lie in [0, {limit:g}] V (the supply limit), got {voltage!r}')
    if not dt > 0.0 or dt == math.inf:
        raise ValueError(f'dt must be a positive number of seconds, got {dt!r}')


@dataclass(frozen=True)
class Ambient:
    """Ambient conditions at the start of a run."""

    temperature: float
    """Air temperature, degC."""
    air_speed: float
    """Air speed at the wire, m/s (0: still air)."""


class RigParameters(Protocol):
    """What a rig is made from (``scenario.Rig`` is one): its kind, wire, ambient, drive."""

    # Read-only (properties), so that a frozen dataclass such as scenario.Rig is one.
    @property
    def kind(self) -> str: ...
    @property
    def wire(self) -> WireParameters: ...
    @property
    def ambient(self) -> Ambient: ...
    @property
    def supply_limit(self) -> float: ...
    @property
    def load_mass(self) -> float: ...
    @property
    def prestrain(self) -> float: ...
    @property
    def initial_stress(self) -> float: ...
    @property
    def spring_stiffness(self) -> float: ...
    @property
    def spring_rest_position(self) -> float: ...


class _Rig:
    """Ambient state shared by the rigs."""

    def __init__(self, ambient: Ambient, supply_limit: float) -> None:
        self.ambient_temperature = ambient.temperature
        self.air_speed = ambient.air_speed
        self.supply_limit = supply_limit
        self.time = 0.0

    _ambient: float
    _air_speed: float  # read per sample without the descriptors below
    ambient_temperature = Bounded('_ambient', -40.0, 80.0, 'ambient temperature', 'degC',
                                  'The ambient temperature, degC (a disturbance input; may be '
                                  'set).')
    air_speed = Bounded('_air_speed', 0.0, 20.0, 'air speed', 'm/s',
                        'The air speed at the wire, m/s (a disturbance input; may be set).')


class SingleWire(_Rig):
    """
    Rig A: one wire holding a dead weight (paper, section 4.1).

    ``step(voltage, dt)`` applies the voltage (zero-order hold) across the wire and its leads
    and returns the true displacement in metres, positive when the wire contracts and lifts the
    load. A new wire sits at ambient temperature, martensitic, at rest (displacement 0).

    Parameters
    ----------
    params:
        A rig description of kind single_wire (``scenario.load_rig('single_wire')``: the
        paper's rig A, sim/rigs/single_wire.yaml).
    seed:
        Unused by the physics, which is deterministic; accepted so that every plant takes one.

    """

    channels = 1

    def __init__(self, params: RigParameters, seed: int | None = None) -> None:
        if params.kind != 'single_wire':
            raise ValueError(f'SingleWire needs a single_wire rig, got {params.kind!r}')
        super().__init__(params.ambient, params.supply_limit)
        self.params = params
        wire_params: WireParameters = params.wire
        self._load_stress = params.load_mass * GRAVITY / wire_params.area
        self.wire = Wire(wire_params, self.ambient_temperature, self._load_stress)
        self._length = wire_params.length
        self._rest_strain = self.wire.strain
        self._displacement = 0.0
        self.velocity = 0.0

    def apply(self, voltages: Sequence[float], dt: float) -> float:
        """Apply ``voltages[0]`` (V) for dt seconds; return the displacement (m)."""
        return self.step(voltages[0], dt)

    def split(self, command: float) -> tuple[float, ...]:
        """Return the input of one command: the command itself."""
        return (command,)

    @property
    def load_stress(self) -> float:
        """Return the stress the dead weight puts on the wire, Pa."""
        return self._load_stress

    def step(self, voltage: float, dt: float) -> float:
        """Apply the voltage (V) for dt seconds; return the displacement (m)."""
        _check_step(voltage, self.supply_limit, dt)
        wire = self.wire
        wire.heat(voltage, dt, self._ambient, self._air_speed)
        strain = wire.set_stress(self._load_stress)
        displacement = self._length * (self._rest_strain - strain)
        self.velocity = (displacement - self._displacement) / dt
        self._displacement = displacement
        self.time += dt
        return displacement

    @property
    def displacement(self) -> float:
        """Return the true displacement, m (positive: the wire contracted)."""
        return self._displacement

    @property
    def temperature(self) -> float:
        """Return the wire temperature, degC."""
        return self.wire.temperature

    @property
    def current(self) -> float:
        """Return the current over the last step, A."""
        return self.wire.current

    @property
    def resistance(self) -> float:
        """Return the resistance seen by the supply (wire and leads), ohm."""
        return self.wire.wire_resistance() + self.wire.params.lead_resistance

    @property
    def power(self) -> float:
        """Return the electrical power into the wire over the last step, W."""
        return self.wire.power

    @property
    def austenite_fraction(self) -> float:
        """Return the austenite fraction (0: martensite, 1: austenite)."""
        return self.wire.austenite_fraction


class AntagonisticPair(_Rig):
    """
    Rig B: two wires pulling a slider against each other (paper, section 4.8).

    ``step(voltage_left, voltage_right, dt)`` returns the slider's true displacement in metres,
    positive towards the right wire. The left wire's strain is pre-strain + x / L, the right
    one's pre-strain - x / L; the slider is quasi-static under the two wire forces and a
    centring spring, whose rest position sets the bias. Each wire is a ``Wire`` with its own
    temperature, phase, oriented martensite and stress.

    Parameters
    ----------
    params:
        A rig description of kind antagonistic (``scenario.load_rig('antagonistic')``: rig B,
        sim/rigs/antagonistic.yaml).
    seed:
        Unused by the deterministic physics.

    """

    channels = 2

    def __init__(self, params: RigParameters, seed: int | None = None) -> None:
        if params.kind != 'antagonistic':
            raise ValueError(f'AntagonisticPair needs an antagonistic rig, got {params.kind!r}')
        super().__init__(params.ambient, params.supply_limit)
        self.params = params
        wp: WireParameters = params.wire
        self._length = wp.length
        self._area = wp.area
        self._prestrain = params.prestrain
        self._spring = params.spring_stiffness
        self._spring_rest = params.spring_rest_position
        tension = params.initial_stress
        oriented = ((self._prestrain - tension / wp.modulus_martensite)
                    / wp.max_transformation_strain)
        if not 0.0 <= oriented <= 1.0:
            raise ValueError('pre-strain and initial stress need an oriented martensite fraction'
                             f' in [0, 1], got {oriented:.3f}')
        self.left = Wire(wp, self.ambient_temperature, tension, oriented)
        self.right = Wire(wp, self.ambient_temperature, tension, oriented)
        self._displacement = self._equilibrium(0.0)
        self._commit(self._displacement)
        self._origin = self._displacement
        self.velocity = 0.0

    def _force(self, x: float) -> tuple[float, float]:
        """Return the net force towards +x on the slider, N, and its derivative, N/m."""
        length = self._length
        sigma_l, k_l = self.left.stress_at(self._prestrain + x / length)
        sigma_r, k_r = self.right.stress_at(self._prestrain - x / length)
        force = self._area * (sigma_r - sigma_l) - self._spring * (x - self._spring_rest)
        derivative = -self._area * (k_r + k_l) / length - self._spring
        return force, derivative

    def _equilibrium(self, guess: float) -> float:
        """
        Solve force(x) = 0 for the slider position, starting from guess.

        The force is continuous, piecewise smooth and strictly decreasing (the spring), so
        Newton from the last position converges in one or two iterations; if it does not (a
        kink between iterates), bisection on a bracket finishes the job.
        """
        x = guess
        for _ in range(6):
            force, slope = self._force(x)
            if abs(force) < _FORCE_TOLERANCE:
                return x
            x -= force / slope
        # Fallback: bracket by doubling steps, then bisect.
        force, _ = self._force(x)
        step = 1e-6
        if force > 0.0:
            low, high = x, x + step
            while self._force(high)[0] > 0.0:
                low, step = high, 2.0 * step
                high = x + step
        else:
            low, high = x - step, x
            while self._force(low)[0] < 0.0:
                high, step = low, 2.0 * step
                low = x - step
        while high - low > 1e-12:
            middle = 0.5 * (low + high)
            force, _ = self._force(middle)
            if abs(force) < _FORCE_TOLERANCE:
                return middle
            if force > 0.0:
                low = middle
            else:
                high = middle
        return 0.5 * (low + high)

    def _commit(self, x: float) -> None:
        self.left.set_strain(self._prestrain + x / self._length)
        self.right.set_strain(self._prestrain - x / self._length)

    def apply(self, voltages: Sequence[float], dt: float) -> float:
        """Apply (left, right) voltages (V) for dt seconds; return the displacement (m)."""
        return self.step(voltages[0], voltages[1], dt)

    def split(self, command: float) -> tuple[float, ...]:
        """Return (left, right) of one signed command (``split_by_sign``)."""
        return split_by_sign(command)

    def step(self, voltage_left: float, voltage_right: float, dt: float) -> float:
        """Apply the two voltages (V) for dt seconds; return the displacement (m)."""
        _check_step(voltage_left, self.supply_limit, dt, 'voltage_left')
        _check_step(voltage_right, self.supply_limit, dt, 'voltage_right')
        self.left.heat(voltage_left, dt, self._ambient, self._air_speed)
        self.right.heat(voltage_right, dt, self._ambient, self._air_speed)
        x = self._equilibrium(self._displacement)
        self._commit(x)
        displacement = x - self._origin
        self.velocity = (displacement - self.displacement) / dt
        self._displacement = x
        self.time += dt
        return displacement

    @property
    def displacement(self) -> float:
        """Return the true displacement, m (positive towards the right wire)."""
        return self._displacement - self._origin
