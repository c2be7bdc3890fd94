"""
Plants the controller runs against (ROS-free, numpy only; the scenario loader needs PyYAML).

Every single-input plant has ``step(u, dt) -> y``: apply the input u (V) for dt seconds
(zero-order hold) and return the output (m) at the end of the interval.

``SingleWire``
    Rig A: one SMA wire under a dead weight (paper, 4.1).
``AntagonisticPair``
    Rig B: two SMA wires pulling a slider against each other (paper, 4.8); its ``step``
    takes the two voltages.
``Sensor``
    Noise, quantisation and bias, apart from the physics.
``FirstOrderPlant``
    A linear test plant.
"""

from .linear import FirstOrderPlant
from .rigs import AntagonisticPair, SingleWire
from .scenario import load_disturbances, load_reference, load_rig, ScenarioError
from .sensor import MeasuredPlant, Sensor

__all__ = ['AntagonisticPair', 'FirstOrderPlant', 'load_disturbances', 'load_rig',
           'MeasuredPlant', 'load_reference', 'ScenarioError', 'Sensor', 'SingleWire']
