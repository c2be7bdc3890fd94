"""
The scenario data of sim/, loaded and checked: rigs, references, disturbances.

``files``
    Where sim/ is, reading YAML, values with units and ranges (``Spec``, ``ScenarioError``).
``rigs``
    Rig files: the schema of each kind, ``load_rig`` -> ``Rig`` (``Rig.build()`` makes the
    simulated rig).
``references``
    Reference profiles: ``load_reference`` -> ``ReferenceProfile``.
``disturbances``
    Disturbance schedules: ``load_disturbances`` -> ``DisturbanceSchedule``.
"""

from .disturbances import DisturbanceSchedule, load_disturbances
from .files import ScenarioError, sim_directory
from .references import load_reference, ReferenceProfile
from .rigs import load_rig, Rig

__all__ = ['DisturbanceSchedule', 'load_disturbances', 'load_reference', 'load_rig',
           'ReferenceProfile', 'Rig', 'ScenarioError', 'sim_directory']
