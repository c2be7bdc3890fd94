"""
The scenario data of sim/, loaded and checked: rigs, references, disturbances.

``files``
    Where sim/ is, reading YAML, values with units and ranges (``Spec``, ``ScenarioError``).
``rigs``
    Rig files: the schema of each kind, ``load_rig`` -> ``Rig`` (``Rig.build()`` makes the
    simulated rig).
``hands``
    Hand files (several joints in one rig): ``load_hand`` -> ``HandRig`` (``build()`` makes a
    ``plant.Hand``); ``load_any_rig`` loads a file of either kind.
``references``
    Reference profiles: ``load_reference`` -> ``ReferenceProfile``.
``disturbances``
    Disturbance schedules: ``load_disturbances`` -> ``DisturbanceSchedule``.
"""

from .disturbances import DisturbanceSchedule, load_disturbances
from .files import ScenarioError, sim_directory
from .hands import HandJoint, HandRig, load_any_rig, load_hand
from .references import load_reference, ReferenceProfile
from .rigs import load_rig, Rig

__all__ = ['DisturbanceSchedule', 'HandJoint', 'HandRig', 'load_any_rig', 'load_disturbances',
           'load_hand', 'load_reference', 'load_rig', 'ReferenceProfile', 'Rig', 'ScenarioError',
           'sim_directory']
