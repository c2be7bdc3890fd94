"""
The wires' protection, separate from the controller, ROS-free.

The convection law of the estimate is the simulated wire's own (``plant.wire.convection``).

``thermal``: the wire temperature estimated from the measured electrical power (the rig's
energy balance) and the resistance V / I as an indicator of the phase; ``layer``: the
``SafetyLayer`` between the controller's command and the actuator (arm/disarm,
over-temperature with hysteresis, energy per sliding window, voltage limit). The plant node
sends every voltage it applies through it, on every backend.
"""

from .layer import EnergyWindow, Event, SafetyLayer, SafetyLimits
from .thermal import COOLING_SHARE, HEATING_SHARE, ThermalEstimate, ThermalModel, WireLike

__all__ = ['COOLING_SHARE', 'EnergyWindow', 'Event', 'HEATING_SHARE', 'SafetyLayer',
           'SafetyLimits', 'ThermalEstimate', 'ThermalModel', 'WireLike']
