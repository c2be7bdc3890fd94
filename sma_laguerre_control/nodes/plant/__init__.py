"""
The plant/sensor driver node (``ros2 run sma_laguerre_control plant``), in parts.

- ``node``: ``PlantNode``, the parameters, topics and services, and ``main``;
- ``parameters``: its parameters, declared once; ``wiring``: a rig's channels and topics;
- ``commands``: the commands it holds, clamped, and their age; ``output``: what it publishes
  per sample (joint_states, /clock, self_sensing);
- the time modes ``realtime`` (the simulated rig on the wall clock) and ``lockstep`` (one
  sample at a time, each once answered), and the backends ``simulation`` and ``serial``
  (a board; the device keeps time), which share one small interface (``prepare``, ``run``,
  ``status``, ``values``);
- ``status``: its /diagnostics.
"""

from .node import main, PlantNode
from .parameters import PARAMS
from .wiring import WIRING

__all__ = ['main', 'PARAMS', 'PlantNode', 'WIRING']
