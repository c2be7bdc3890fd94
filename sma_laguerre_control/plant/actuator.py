"""
The actuator interface: what the plant node and the offline loop drive, rig A or rig B.

Every rig (and, later, a hardware driver) has ``channels`` voltage inputs and
``apply(voltages, dt) -> displacement``; the controller's one signed command becomes the
inputs by ``split``: the command itself for one wire, ``split_by_sign`` for the antagonistic
pair (the antagonistic_split node does the same in the graph).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol


class Actuator(Protocol):
    """One or more SMA wires driven by voltages, with a displacement to measure."""

    channels: int
    """Number of voltage inputs: 1 (one wire), 2 (the antagonistic pair: left, right)."""
    supply_limit: float
    velocity: float
    time: float
    """Simulated time since the start, s (what disturbance schedules follow)."""

    def apply(self, voltages: Sequence[float], dt: float) -> float:
        """Apply ``channels`` voltages (V) for dt seconds; return the displacement (m)."""

    def split(self, command: float) -> tuple[float, ...]:
        """Return the inputs for one signed controller command (V)."""

    @property
    def displacement(self) -> float:
        """Return the true displacement, m."""


def split_by_sign(command: float) -> tuple[float, float]:
    """
    Return (left, right) wire voltages for a signed command (paper 4.8).

    A negative command heats the left wire with its magnitude, a positive one the right wire;
    the other wire gets 0 V. A command that is not a number gives (0, 0).
    """
    if command < 0.0:
        return -command, 0.0
    if command > 0.0:
        return 0.0, command
    return 0.0, 0.0
