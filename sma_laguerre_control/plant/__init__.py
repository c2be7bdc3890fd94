"""
Plants the controller runs against: simulated physics behind one actuator interface.

ROS-free, numpy only, and free of files: a rig is made from its parameters
(``scenario.load_rig(name).build()`` reads them from sim/).

``Actuator``
    The interface of both rigs (and, later, hardware drivers): ``channels`` voltage inputs,
    ``apply(voltages, dt) -> displacement``, ``split(command)``.
``SingleWire``
    Rig A: one SMA wire under a dead weight (paper, 4.1); ``step(u, dt) -> y``.
``AntagonisticPair``
    Rig B: two SMA wires pulling a slider against each other (paper, 4.8); its ``step``
    takes the two voltages.
``Sensor``, ``MeasuredPlant``
    Noise, quantisation and bias, apart from the physics; a rig seen through its sensor.
``Hand``, ``HandSensor``, ``MeasuredHand``
    Several independent joints (single wires or pairs) in one plant, with one air and one
    supply: ``apply(voltages (W,), dt) -> displacements (K,)``; a sensor per joint.
``FirstOrderPlant``, ``FirstOrderPlants``
    A linear test plant; K of them side by side, a test hand.
"""

from .actuator import Actuator, split_by_sign
from .hand import Hand, HandSensor, joint_seeds, MeasuredHand
from .linear import FirstOrderPlant, FirstOrderPlants
from .rigs import AntagonisticPair, RigParameters, SingleWire
from .sensor import MeasuredPlant, Sensor

__all__ = ['Actuator', 'AntagonisticPair', 'FirstOrderPlant', 'FirstOrderPlants', 'Hand',
           'HandSensor', 'joint_seeds', 'MeasuredHand', 'MeasuredPlant', 'RigParameters',
           'Sensor', 'SingleWire', 'split_by_sign']
