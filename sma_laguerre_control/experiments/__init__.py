"""
Experiments on the simulated rigs, offline (no ROS): what docs/results.md is made of.

``runs``
    One experiment (``Spec`` -> ``run`` -> ``Result``): a rig, a reference, a controller.
``tuning``
    An open-loop step of a rig, fitted; the Laguerre settings it recommends.
``characterization``
    Open-loop records of the rigs (hysteresis, step responses) for ``characterize``.
``report``
    docs/results.md and its figures, from the sweep's results.
"""
