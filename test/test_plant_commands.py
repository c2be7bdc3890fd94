"""The commands the plant holds: clamping, answering a sample, the realtime command timeout."""

import math

import pytest

pytest.importorskip('rclpy')  # the package nodes.plant imports the node
from sma_laguerre_control.nodes.plant.commands import Commands  # noqa: E402


def test_a_command_outside_the_supply_is_clamped_and_counted():
    commands = Commands(2, 3.0)
    commands.take(0, 5.0, 0.0)
    commands.take(1, -1.0, 0.0)
    assert commands.held == [3.0, 0.0] and commands.clamped == 2
    commands.take(0, math.nan, 0.0)  # NaN is not a voltage: 0 V
    assert commands.held[0] == 0.0 and commands.clamped == 3
    commands.take(1, 2.5, 0.0)
    assert commands.held == [0.0, 2.5] and commands.clamped == 3


def test_a_sample_is_answered_once_every_channel_has_its_command():
    commands = Commands(2, 3.0)
    assert not commands.answered
    commands.take(0, 1.0, 0.0)
    assert not commands.answered
    commands.take(1, 1.0, 0.0)
    assert commands.answered
    commands.consume()  # the next sample
    assert not commands.answered and commands.held == [1.0, 1.0]  # held all the same


def test_the_timeout_lapses_once_after_the_last_command_and_a_command_ends_it():
    commands = Commands(1, 3.0)
    assert not commands.overdue(100.0, 0.1)  # armed by the first command only
    commands.take(0, 3.0, 10.0)
    assert not commands.overdue(10.1, 0.1) and commands.overdue(10.1001, 0.1)
    assert commands.lapse() and not commands.lapse()  # counted once
    commands.zero()
    assert commands.held == [0.0] and commands.lapses == 1 and commands.lapsed
    assert commands.take(0, 2.0, 11.0)  # commands are back
    assert not commands.lapsed and commands.held == [2.0]
    assert not commands.take(0, 2.0, 11.001)
    assert commands.overdue(11.2, 0.1) and commands.lapse() and commands.lapses == 2
