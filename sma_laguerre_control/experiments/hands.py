"""
A hand's run without ROS: the settings config/hand.yaml gives its nodes, and the offline loop.

``hand_settings`` returns each joint's ``LoopSettings`` and ``GuardSettings`` as the hand's
identifier and controller build them from config/hand.yaml: the robust profile, N = 2 and
Hp = 3 as rig B's file, the signed voltage limits of the supply, each joint's tuned time
constant and static gain (``runs.tuned_hand``) and its kind's measurement range. ``run_hand``
runs ``core.joints.JointsLoop`` against the measured hand on a joints reference: what the
hand's lockstep graph computes, to the bit (test_hand_graph).
"""

from __future__ import annotations

from dataclasses import replace
import os

import numpy as np

from .runs import DT, tuned_hand
from ..core import sample_guard
from ..core.joints import JointsLoop, JointsResult
from ..core.loop import LoopSettings, profile
from ..core.sample_guard import GuardSettings
from ..plant import MeasuredHand
from ..scenario.hands import HandRig, load_hand
from ..scenario.references import JointsReference, load_joints_reference

HAND_SHARED = {'laguerre_order': 2, 'prediction_horizon': 3, 'control_weight': 0.0}
"""What config/hand.yaml sets for every joint beyond the robust profile (rig B's values)."""


def hand_settings(rig: HandRig | str = 'hand'
                  ) -> tuple[list[LoopSettings], list[GuardSettings]]:
    """Return each joint's loop and guard settings, as the hand's nodes have them."""
    hand = load_hand(rig) if isinstance(rig, str) else rig
    tuning = tuned_hand(hand)
    base = profile('robust', **HAND_SHARED)
    settings, guards = [], []
    for joint in hand.joints:
        signed = joint.kind == 'antagonistic'
        limit = hand.supply_limit
        tuned = tuning.joint_settings(joint.name)
        settings.append(replace(base, laguerre_time_constant=tuned['laguerre_time_constant'],
                                model_period=tuned['model_period'],
                                static_gain=tuned['static_gain'],
                                voltage_min=-limit if signed else 0.0, voltage_max=limit))
        guards.append(sample_guard.for_rig(joint.kind))
    return settings, guards


def joint_references(reference: JointsReference | str | os.PathLike[str],
                     samples: int) -> np.ndarray:
    """Return the references (samples, K) of sample k at k DT, as the reference generator."""
    loaded = (reference if isinstance(reference, JointsReference)
              else load_joints_reference(reference))
    out = np.empty((samples, len(loaded.joints)))
    row = [0.0] * len(loaded.joints)
    for k in range(samples):
        out[k] = loaded.values(k * DT, row)
    return out


def run_hand(rig: HandRig | str = 'hand',
             reference: JointsReference | str | os.PathLike[str] = 'hand_steps',
             duration: float | None = None, seed: int = 0) -> JointsResult:
    """Run the hand's offline loop on a joints reference (``duration`` s: the whole of it)."""
    hand = load_hand(rig) if isinstance(rig, str) else rig
    loaded = (reference if isinstance(reference, JointsReference)
              else load_joints_reference(reference))
    samples = int(round((duration or loaded.duration) / DT))
    settings, guards = hand_settings(hand)
    plant = MeasuredHand(hand.build(), hand.make_sensor(seed))
    return JointsLoop(settings, DT, guards).run(plant, joint_references(loaded, samples))
