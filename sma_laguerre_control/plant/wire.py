"""
One SMA wire: Joule heating, convection, latent heat, phase hysteresis, strain and stress.

The model (docs/rigs.md gives the figures and their sources):

Thermal block (paper, eq. 1)::

    m c dT/dt = I^2 R_wire - h(T, v) A_s (T - T_amb) - L m d(xi_A)/dt

with the latent heat L absorbed by the reverse transformation (heating) and released by the
forward one. The phase fraction depends on T through the hysteresis, so the step is
semi-implicit: the branch slope d(xi)/dT acts as an extra heat capacity for the temperature
estimate, the hysteresis is evaluated there, and the temperature is then set so that the
discrete energy balance closes exactly.

Convection: natural convection rising linearly with the wire's excess temperature, plus
radiation, combined with forced convection ``h_f = c_f v^n`` (a fit of Churchill-Bernstein
for this wire) as mixed convection ``(h_nat^3 + h_f^3)^(1/3)``.

Phase block: austenite fraction xi_A = Preisach operator of the effective temperature
``T - (sigma - sigma_ref) / C_sigma`` (``hysteresis.CosinePreisach``).

Mechanics: strain = sigma / E(xi_A) + eps_L xi_S + alpha (T - T_ref), with E mixed in series
(Reuss) and xi_S the oriented (detwinned) martensite fraction, which is remembered:

- martensite formed by cooling under stress sigma is oriented in the share g(sigma);
- stress detwins martensite: xi_S >= g(sigma) (1 - xi_A) (irreversible);
- heating consumes oriented and twinned martensite in proportion;

with ``g(sigma) = clip((sigma - s0) / (s1 - s0), 0, 1)``. A wire cannot push: its stress is
never negative (a slack wire carries nothing).

Resistance: ``R_M [1 - (1 - rho_A/rho_M) xi_A] (l / l0)^2`` (resistivity mixed by phase,
constant volume), plus the lead resistance in series, which dissipates outside the wire.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

from .hysteresis import CosinePreisach


def convection(natural: float, natural_slope: float, radiation: float,
               forced_coefficient: float, forced_exponent: float, excess_temperature: float,
               air_speed: float) -> float:
    """
    Return the wire's heat transfer coefficient h, W/(m^2 K) (the module docstring's law).

    Natural convection rising with the excess temperature T - T_amb, mixed with forced
    convection ``c_f v^n`` as ``(h_nat^3 + h_f^3)^(1/3)``, plus radiation. The simulated wire
    and the safety layer's estimate (``safety.thermal``) both use this one law.
    """
    h_nat = natural + natural_slope * max(excess_temperature, 0.0)
    h_forced = 0.0 if air_speed <= 0.0 else forced_coefficient * air_speed ** forced_exponent
    if h_forced != 0.0:
        h_nat = (h_nat * h_nat * h_nat + h_forced * h_forced * h_forced) ** (1.0 / 3.0)
    return h_nat + radiation


@dataclass(frozen=True)
class WireParameters:
    """The physical parameters of one wire, in SI units (temperatures in degC)."""

    length: float
    diameter: float
    density: float
    specific_heat: float
    latent_heat: float
    austenite_start: float
    austenite_finish: float
    martensite_start: float
    martensite_finish: float
    reference_stress: float
    stress_influence: float
    modulus_austenite: float
    modulus_martensite: float
    max_transformation_strain: float
    orientation_stress_start: float
    orientation_stress_finish: float
    thermal_expansion: float
    resistance_martensite: float
    resistivity_ratio_austenite: float
    lead_resistance: float
    natural_convection: float
    natural_convection_slope: float
    radiation: float
    forced_convection_coefficient: float
    forced_convection_exponent: float

    @property
    def area(self) -> float:
        """Return the cross-section, m^2."""
        return math.pi * self.diameter * self.diameter / 4.0

    @property
    def surface(self) -> float:
        """Return the lateral surface, m^2."""
        return math.pi * self.diameter * self.length

    @property
    def mass(self) -> float:
        """Return the mass, kg."""
        return self.density * self.area * self.length

    def convection_at(self, excess_temperature: float, air_speed: float) -> float:
        """Return h, W/(m^2 K), at T - T_amb and an air speed in m/s (``convection``)."""
        return convection(self.natural_convection, self.natural_convection_slope,
                          self.radiation, self.forced_convection_coefficient,
                          self.forced_convection_exponent, excess_temperature, air_speed)


class Wire:
    """
    The state of one wire and its update; the rigs combine wires with their mechanics.

    Parameters
    ----------
    params:
        The wire's parameters.
    temperature:
        The initial (ambient) temperature, degC. The wire starts martensitic.
    stress:
        The initial stress, Pa.
    oriented_fraction:
        The initial oriented martensite fraction; None: g(stress), as after cooling loaded.

    """

    def __init__(self, params: WireParameters, temperature: float, stress: float,
                 oriented_fraction: float | None = None) -> None:
        p = params
        self.params = p
        self._heat_capacity = p.mass * p.specific_heat
        self._latent = p.mass * p.latent_heat
        self._surface = p.surface
        self._hysteresis = CosinePreisach(p.austenite_start, p.austenite_finish,
                                          p.martensite_finish, p.martensite_start)
        self._o_start = p.orientation_stress_start
        self._o_span = p.orientation_stress_finish - p.orientation_stress_start
        self._eps_l = p.max_transformation_strain
        self._inv_ea = 1.0 / p.modulus_austenite
        self._inv_em = 1.0 / p.modulus_martensite
        self.temperature = float(temperature)
        self.reference_temperature = float(temperature)
        self.austenite_fraction = 0.0
        self.stress = float(stress)
        self.oriented_fraction = (self.orientation(stress) if oriented_fraction is None
                                  else float(oriented_fraction))
        self.strain = self.strain_at(self.stress)
        self.initial_strain = self.strain
        self.current = 0.0
        self.power = 0.0
        self.resistance = self.wire_resistance()
        self.convection = p.natural_convection + p.radiation
        # Energy accounts since the start, J: electrical in, convected out, latent absorbed.
        self.energy_electrical = 0.0
        self.energy_convected = 0.0
        self.energy_latent = 0.0

    def orientation(self, stress: float) -> float:
        """Return g(sigma): the oriented share of martensite formed or held at that stress."""
        g = (stress - self._o_start) / self._o_span
        return 0.0 if g <= 0.0 else (1.0 if g >= 1.0 else g)

    def modulus(self) -> float:
        """Return Young's modulus of the phase mixture (series), Pa."""
        xi = self.austenite_fraction
        return 1.0 / (xi * self._inv_ea + (1.0 - xi) * self._inv_em)

    def thermal_strain(self) -> float:
        """Return the thermal strain relative to the initial temperature."""
        return self.params.thermal_expansion * (self.temperature - self.reference_temperature)

    def strain_at(self, stress: float) -> float:
        """Return the strain that the present phase state has at a stress (no detwinning)."""
        return (stress / self.modulus() + self._eps_l * self.oriented_fraction
                + self.thermal_strain())

    def wire_resistance(self) -> float:
        """Return the wire's own resistance (without leads), ohm."""
        p = self.params
        geometry = 1.0 + self.strain - self.initial_strain
        phase = 1.0 - (1.0 - p.resistivity_ratio_austenite) * self.austenite_fraction
        return p.resistance_martensite * phase * geometry * geometry

    def heat(self, voltage: float, dt: float, ambient: float, air_speed: float) -> None:
        """
        Advance the thermal and phase state by dt at a voltage across wire and leads.

        The stress is taken as it is (the rig updates it); the phase is evaluated at the
        effective temperature of that stress.
        """
        p = self.params
        resistance = self.wire_resistance()
        current = voltage / (resistance + p.lead_resistance)
        power = current * current * resistance
        excess = self.temperature - ambient
        h = p.convection_at(excess, air_speed)
        convected = h * self._surface * excess
        net = power - convected
        hysteresis = self._hysteresis
        shift = (self.stress - p.reference_stress) / p.stress_influence
        slope = hysteresis.slope(net >= 0.0)
        estimate = self.temperature + net * dt / (self._heat_capacity + self._latent * slope)
        old_fraction = self.austenite_fraction
        fraction = hysteresis.apply(estimate - shift)
        absorbed = self._latent * (fraction - old_fraction)
        self.temperature += (net * dt - absorbed) / self._heat_capacity
        self._change_phase(old_fraction, fraction)
        self.current = current
        self.power = power
        self.resistance = resistance
        self.convection = h
        self.energy_electrical += power * dt
        self.energy_convected += convected * dt
        self.energy_latent += absorbed

    def _change_phase(self, old_fraction: float, fraction: float) -> None:
        """Update the oriented martensite for a change of the austenite fraction."""
        old_martensite = 1.0 - old_fraction
        martensite = 1.0 - fraction
        if martensite > old_martensite:  # forward: new martensite oriented by the stress
            self.oriented_fraction += self.orientation(self.stress) * (martensite - old_martensite)
        elif martensite < old_martensite:  # reverse: consumed in proportion
            self.oriented_fraction *= martensite / old_martensite if old_martensite > 0 else 0.0
        if self.oriented_fraction > martensite:
            self.oriented_fraction = martensite
        self.austenite_fraction = fraction

    def stress_at(self, strain: float) -> tuple[float, float]:
        """
        Return (stress, tangent d(stress)/d(strain)) at a strain, detwinning included.

        Does not change the state; ``set_strain`` commits.
        """
        modulus = self.modulus()
        free = strain - self.thermal_strain() - self._eps_l * self.oriented_fraction
        elastic = modulus * free
        if elastic <= 0.0:
            return 0.0, 0.0  # slack: a wire cannot push
        martensite = 1.0 - self.austenite_fraction
        if martensite <= 0.0 or self.oriented_fraction >= martensite:
            return elastic, modulus
        start = self._o_start + self._o_span * self.oriented_fraction / martensite
        if elastic <= start:
            return elastic, modulus
        # Detwinning: sigma = E (free' ) with xi_S = (1 - xi_A) g(sigma).
        k = modulus * self._eps_l * martensite / self._o_span
        full = strain - self.thermal_strain() - self._eps_l * martensite
        stress = (modulus * (free + self._eps_l * self.oriented_fraction)
                  + k * self._o_start) / (1.0 + k)
        if stress >= self._o_start + self._o_span:  # fully oriented: elastic again
            return modulus * full, modulus
        return stress, modulus / (1.0 + k)

    def _detwin(self, stress: float) -> None:
        """Stress detwins martensite, irreversibly: xi_S >= g(sigma) (1 - xi_A)."""
        oriented = (1.0 - self.austenite_fraction) * self.orientation(stress)
        if oriented > self.oriented_fraction:
            self.oriented_fraction = oriented
        self.stress = stress

    def set_strain(self, strain: float) -> float:
        """Commit a strain: update stress and detwinning; return the stress."""
        stress, _ = self.stress_at(strain)
        self._detwin(stress)
        self.strain = strain
        return stress

    def set_stress(self, stress: float) -> float:
        """Commit a stress (a dead load): update detwinning and strain; return the strain."""
        self._detwin(stress)
        self.strain = self.strain_at(stress)
        return self.strain

    @property
    def heat_stored(self) -> float:
        """Return the sensible heat stored since the start, J."""
        return self._heat_capacity * (self.temperature - self.reference_temperature)
