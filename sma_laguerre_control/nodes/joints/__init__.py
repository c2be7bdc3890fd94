"""
The identifier, the controller and the reference generator of several joints (a hand).

The nodes are the same executables as for one joint; the ``joints`` parameter (set once,
under /** in config/hand.yaml) makes each of them run its joints as arrays: ``settings``
(what is per joint, as ``<joint>.<name>`` parameters), ``identifier``, ``controller``,
``reference``. The objects are the batched core's (``core.joints``), so that a hand's graph
computes what ``core.joints.JointsLoop`` computes offline.
"""
