"""
The wire's temperature estimated from the electrical power measured into it (ROS-free).

The estimate is the lumped energy balance of the rig's thermal model (``plant.wire``, paper
eq. 1), driven by what the supply and its sensors see, never by the simulator's state::

    m c dT/dt = P - h(T, v) A_s (T - T_amb) - L' m d(xi)/dt

- ``P`` is the power dissipated in the wire itself: ``V I - I^2 R_lead`` where the voltage
  across wire and leads and the current are both measured, else ``V^2 R / (R + R_lead)^2``
  from the voltage alone, with the wire resistance R in the rig's range that maximises it
  (the power is then never underestimated).
- ``h`` is the rig's convection: natural convection rising with the excess temperature, plus
  radiation, mixed with forced convection for a *stated* air speed (the environment the
  operator gives, 0 for still air; a breeze nobody stated makes the estimate run high: safe).
- ``xi`` is an estimated austenite fraction on a play between the two linear branches of the
  transformation (heating over [As, Af], cooling over [Ms, Mf]: inside the loop it does not
  change), and ``L'`` the latent heat, counted low on heating and high on cooling, so that
  the estimate errs on the hot side on both branches: the models of the wire use 12 to
  24 kJ/kg, the shipped rigs 24.2 kJ/kg (Dynalloy); the estimate absorbs ``HEATING_SHARE``
  of the rig's value on heating (12.1 kJ/kg, the low end: it leads the true temperature while
  the wire transforms, and never lags where it matters, near the limit above Af) and
  releases all of it on cooling (``COOLING_SHARE``: it cools no faster than the wire). On rig A
  it follows the simulated wire within a few kelvin (test/test_safety.py states the figures).
  Without latent heat the estimate would run up to 12 K ahead during the transformation,
  enough to trip a normal run; with all of it on heating it would lag by up to 3 K near the
  limit on rig B (whose wires transform at other stresses than As and Af are given at).

The estimate starts at the ambient temperature, martensitic: the wire must be cold when it
starts (as a new simulated wire is).

The wire resistance ``R = V / I - R_lead`` (where V and I are both measured) is a second
indicator, of the *phase*, not of the temperature: on the rig's model it falls as the wire
transforms to austenite and shortens, from ``R_M`` (6.6 ohm on the shipped rigs) by the
resistivity ratio (to 5.9 ohm) and by the square of the contraction (to about 5.7 ohm at full
stroke), and it does not change with the temperature outside the transformation (a real NiTi
wire's temperature coefficient is small beside these). So R at its low end says "fully
austenite: more heat only ages the wire", and R at its high end says nothing about how hot
a martensitic wire is; the trip therefore uses the energy balance.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Protocol

from ..plant.bounded import Bounded
from ..plant.wire import convection

HEATING_SHARE = 0.5
"""The share of the rig's latent heat the estimate absorbs on heating (module docstring)."""
COOLING_SHARE = 1.0
"""The share of the rig's latent heat the estimate releases on cooling."""

MIN_CURRENT = 1e-4
"""Below this current, A, R = V / I is not computed (nan): the measurement says nothing."""


class WireLike(Protocol):
    """The parameters of a wire the estimate needs (``plant.wire.WireParameters`` has them)."""

    @property
    def mass(self) -> float: ...
    @property
    def surface(self) -> float: ...
    @property
    def specific_heat(self) -> float: ...
    @property
    def latent_heat(self) -> float: ...
    @property
    def austenite_start(self) -> float: ...
    @property
    def austenite_finish(self) -> float: ...
    @property
    def martensite_start(self) -> float: ...
    @property
    def martensite_finish(self) -> float: ...
    @property
    def natural_convection(self) -> float: ...
    @property
    def natural_convection_slope(self) -> float: ...
    @property
    def radiation(self) -> float: ...
    @property
    def forced_convection_coefficient(self) -> float: ...
    @property
    def forced_convection_exponent(self) -> float: ...
    @property
    def resistance_martensite(self) -> float: ...
    @property
    def resistivity_ratio_austenite(self) -> float: ...
    @property
    def max_transformation_strain(self) -> float: ...
    @property
    def lead_resistance(self) -> float: ...


def _positive(name: str, value: float) -> None:
    if not 0.0 < value < math.inf:
        raise ValueError(f'{name} must be a positive number, got {value!r}')


def _non_negative(name: str, value: float) -> None:
    if not 0.0 <= value < math.inf:
        raise ValueError(f'{name} must be a number >= 0, got {value!r}')


@dataclass(frozen=True)
class ThermalModel:
    """The lumped thermal parameters of one wire, SI units (temperatures in degC)."""

    heat_capacity: float
    """m c, J/K."""
    latent_heating: float
    """The latent heat absorbed by a whole transformation on heating, m L', J (0: none)."""
    latent_cooling: float
    """The latent heat released by a whole transformation on cooling, J (0: none)."""
    surface: float
    """Lateral surface A_s, m^2."""
    natural_convection: float
    """Natural convection coefficient at zero excess temperature, W/(m^2 K)."""
    natural_convection_slope: float
    """Its rise per kelvin of excess temperature, W/(m^2 K^2)."""
    radiation: float
    """Linearised radiation, W/(m^2 K)."""
    forced_convection_coefficient: float
    """c_f of h_f = c_f v^n, W/(m^2 K) at 1 m/s."""
    forced_convection_exponent: float
    """n of h_f = c_f v^n."""
    austenite_start: float
    austenite_finish: float
    martensite_start: float
    martensite_finish: float
    resistance_low: float
    """The wire's lowest resistance (austenite, contracted), ohm."""
    resistance_high: float
    """The wire's highest resistance (martensite, stretched), ohm."""
    lead_resistance: float
    """Resistance in series outside the wire (leads, contacts, sense resistor), ohm."""

    def __post_init__(self) -> None:
        """Refuse parameters that are not a wire (ValueError, naming the parameter)."""
        for name in ('heat_capacity', 'surface', 'resistance_low', 'resistance_high'):
            _positive(name, getattr(self, name))
        for name in ('latent_heating', 'latent_cooling', 'natural_convection',
                     'natural_convection_slope', 'radiation', 'forced_convection_coefficient',
                     'forced_convection_exponent', 'lead_resistance'):
            _non_negative(name, getattr(self, name))
        if self.natural_convection + self.radiation <= 0.0:
            raise ValueError('natural_convection + radiation must be positive: a wire that '
                             'loses no heat at rest has no safe temperature')
        temperatures = (self.martensite_finish, self.martensite_start, self.austenite_start,
                        self.austenite_finish)
        if not all(math.isfinite(t) for t in temperatures) or not (
                self.martensite_finish < self.martensite_start <= self.austenite_start
                < self.austenite_finish):
            raise ValueError('transformation temperatures must satisfy Mf < Ms <= As < Af, got '
                             f'Mf={self.martensite_finish!r}, Ms={self.martensite_start!r}, '
                             f'As={self.austenite_start!r}, Af={self.austenite_finish!r}')
        if self.resistance_low > self.resistance_high:
            raise ValueError(f'resistance_low ({self.resistance_low!r} ohm) must not exceed '
                             f'resistance_high ({self.resistance_high!r} ohm)')

    @classmethod
    def of_wire(cls, wire: WireLike, heating_share: float = HEATING_SHARE,
                cooling_share: float = COOLING_SHARE) -> ThermalModel:
        """Return the model of a rig's wire, with these shares of its latent heat."""
        for name, share in (('heating_share', heating_share), ('cooling_share', cooling_share)):
            if not 0.0 <= share <= 1.0:
                raise ValueError(f'{name} must lie in [0, 1], got {share!r}')
        high = wire.resistance_martensite
        contracted = 1.0 - wire.max_transformation_strain
        low = high * wire.resistivity_ratio_austenite * contracted * contracted
        return cls(
            heat_capacity=wire.mass * wire.specific_heat,
            latent_heating=heating_share * wire.mass * wire.latent_heat,
            latent_cooling=cooling_share * wire.mass * wire.latent_heat,
            surface=wire.surface, natural_convection=wire.natural_convection,
            natural_convection_slope=wire.natural_convection_slope, radiation=wire.radiation,
            forced_convection_coefficient=wire.forced_convection_coefficient,
            forced_convection_exponent=wire.forced_convection_exponent,
            austenite_start=wire.austenite_start, austenite_finish=wire.austenite_finish,
            martensite_start=wire.martensite_start, martensite_finish=wire.martensite_finish,
            resistance_low=min(low, high), resistance_high=high,
            lead_resistance=wire.lead_resistance)

    def convection(self, excess: float, air_speed: float = 0.0) -> float:
        """Return h, W/(m^2 K), at an excess temperature T - T_amb and an air speed (m/s)."""
        return convection(self.natural_convection, self.natural_convection_slope,
                          self.radiation, self.forced_convection_coefficient,
                          self.forced_convection_exponent, excess, air_speed)

    def holding_power(self, temperature: float, ambient: float, air_speed: float = 0.0) -> float:
        """Return the power, W, that holds the wire at a temperature (the steady state)."""
        excess = temperature - ambient
        return self.convection(excess, air_speed) * self.surface * excess

    def steady_temperature(self, power: float, ambient: float, air_speed: float = 0.0) -> float:
        """Return the temperature, degC, a constant wire power (W) settles at."""
        low, high = ambient, ambient + 1.0
        while self.holding_power(high, ambient, air_speed) < power:
            low, high = high, ambient + 2.0 * (high - ambient)
        for _ in range(60):
            middle = 0.5 * (low + high)
            if self.holding_power(middle, ambient, air_speed) < power:
                low = middle
            else:
                high = middle
        return 0.5 * (low + high)

    @property
    def power_resistance(self) -> float:
        """Return the wire resistance in its range that takes the most power at a voltage."""
        return min(max(self.lead_resistance, self.resistance_low), self.resistance_high)

    def power(self, voltage: float, current: float = math.nan) -> float:
        """
        Return the power dissipated in the wire, W, of a voltage across wire and leads (V).

        With the current measured (A, finite): ``V I - I^2 R_lead``; else from the voltage
        alone, at ``power_resistance`` (never less than the true power). Never negative.
        """
        if math.isfinite(current):
            power = current * (voltage - current * self.lead_resistance)
        else:
            r = self.power_resistance
            total = r + self.lead_resistance
            power = voltage * voltage * r / (total * total)
        return power if power > 0.0 else 0.0

    def resistance(self, voltage: float, current: float) -> float:
        """Return the wire's own resistance ``V / I - R_lead``, ohm (nan at a tiny current)."""
        if not abs(current) >= MIN_CURRENT:  # nan too
            return math.nan
        return voltage / current - self.lead_resistance


class ThermalEstimate:
    """
    The estimated temperature of one wire, advanced by the power measured into it.

    Parameters
    ----------
    model:
        The wire's thermal model.
    ambient:
        The ambient temperature, degC (may be set later: ``ambient``).
    air_speed:
        The stated air speed at the wire, m/s (0: still air; may be set later).

    """

    def __init__(self, model: ThermalModel, ambient: float, air_speed: float = 0.0) -> None:
        self.model = model
        self.ambient = ambient
        self.air_speed = air_speed
        m = model
        self._capacity = m.heat_capacity
        self._latent_heating = m.latent_heating
        self._latent_cooling = m.latent_cooling
        self._surface = m.surface
        self._as = m.austenite_start
        self._a_span = m.austenite_finish - m.austenite_start
        self._mf = m.martensite_finish
        self._m_span = m.martensite_start - m.martensite_finish
        self.temperature = self.ambient
        """The estimated temperature, degC."""
        self.austenite_fraction = 0.0
        """The estimated austenite fraction (0: martensite)."""

    _ambient: float
    _air_speed: float  # read per sample without the descriptors below
    ambient = Bounded('_ambient', -100.0, 200.0, 'ambient', 'degC',
                      'The ambient temperature, degC.')
    air_speed = Bounded('_air_speed', 0.0, 100.0, 'air_speed', 'm/s',
                        'The stated air speed, m/s.')

    def reset(self) -> None:
        """Return to the ambient temperature, martensitic."""
        self.temperature = self._ambient
        self.austenite_fraction = 0.0

    def step(self, power: float, dt: float) -> float:
        """
        Advance by dt seconds at a wire power (W); return the estimated temperature.

        Semi-implicit, as ``plant.wire``: the convection at the start of the step; on an
        active branch of the transformation the temperature solves the balance with the
        branch's latent heat; the step closes the discrete energy balance exactly.
        """
        t = self.temperature
        excess = t - self._ambient
        net = (power - self.model.convection(excess, self._air_speed) * self._surface * excess)
        energy = net * dt
        capacity = self._capacity
        xi = self.austenite_fraction
        trial = t + energy / capacity
        new = xi
        latent = 0.0
        if energy >= 0.0:
            latent = self._latent_heating
            if latent > 0.0 and xi < 1.0 and trial > self._as + self._a_span * xi:
                # on the heating branch xi = (T - As) / (Af - As): solve the balance on it
                k = latent / self._a_span
                on_branch = (capacity * t + energy + latent * xi + k * self._as) / (capacity + k)
                new = min(max((on_branch - self._as) / self._a_span, xi), 1.0)
        else:
            latent = self._latent_cooling
            if latent > 0.0 and xi > 0.0 and trial < self._mf + self._m_span * xi:
                # on the cooling branch xi = (T - Mf) / (Ms - Mf)
                k = latent / self._m_span
                on_branch = (capacity * t + energy + latent * xi + k * self._mf) / (capacity + k)
                new = max(min((on_branch - self._mf) / self._m_span, xi), 0.0)
        self.temperature = t + (energy - latent * (new - xi)) / capacity
        self.austenite_fraction = new
        return self.temperature
