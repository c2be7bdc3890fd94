"""
Bad input to every command: the result or one line on stderr with exit code 2, no traceback.

Fuzz-style, with fixed seeds: a small valid bag of each storage with random bytes flipped,
blocks zeroed and truncations, through ``analyze`` and ``reindex``; a rig file with the same
damage through ``tune``, ``sweep``, ``characterize`` and ``demo``; and a table of bad
arguments. Each command runs in this process, so an exception that escapes fails the test.
"""

from pathlib import Path
import random
import shutil

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from sma_laguerre_control.cli import (
    analyze, characterize, demo, offline_loop, reindex, sweep, tune)
from sma_laguerre_control.cli.common import load_rig
from sma_laguerre_control.scenario.files import ScenarioError

pytestmark = pytest.mark.integration
"""Every command-line tool over damaged input, many runs."""

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
RIG = Path(__file__).resolve().parents[1] / 'sim' / 'rigs' / 'single_wire.yaml'


def small_bag(path, storage):
    """Write 0.6 s of a run at 1 kHz: joint_states, reference, command and weights."""
    types = TYPESTORE.types
    kinds = {'/joint_states': 'sensor_msgs/msg/JointState', '/reference': 'std_msgs/msg/Float64',
             '/voltage_command': 'std_msgs/msg/Float64',
             '/laguerre_weights': 'std_msgs/msg/Float64MultiArray'}
    with Writer(path, version=9, storage_plugin=storage) as writer:
        connections = {t: writer.add_connection(t, k, typestore=TYPESTORE)
                       for t, k in kinds.items()}

        def write(topic, ns, message):
            writer.write(connections[topic], ns, TYPESTORE.serialize_cdr(message, kinds[topic]))

        layout = types['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=1)
        for k in range(600):
            ns = k * 1_000_000
            if k in (0, 300):
                write('/reference', ns, types['std_msgs/msg/Float64'](data=2e-3 if k else 1e-3))
            sec, nanosec = divmod(ns, 1_000_000_000)
            header = types['std_msgs/msg/Header'](
                stamp=types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec),
                frame_id='')
            write('/joint_states', ns, types['sensor_msgs/msg/JointState'](
                header=header, name=['wire'], position=np.array([1e-3 * (1 - np.exp(-k / 50))]),
                velocity=np.array([0.0]), effort=np.array([1.5])))
            write('/voltage_command', ns + 1, types['std_msgs/msg/Float64'](data=1.5))
            write('/laguerre_weights', ns + 2, types['std_msgs/msg/Float64MultiArray'](
                layout=layout, data=np.array([k * 1e-3, 1e-3, 2e-4, 0.0, 0.0, 0.0])))


def damaged(data, rng):
    """Return the bytes with one kind of damage: flipped bytes, a zeroed block, a cut."""
    data = bytearray(data)
    kind = rng.randrange(3)
    if kind == 0:
        for _ in range(rng.randint(1, 8)):
            data[rng.randrange(len(data))] ^= rng.randint(1, 255)
    elif kind == 1:
        start = rng.randrange(len(data))
        end = min(start + rng.randint(1, 4096), len(data))
        data[start:end] = bytes(end - start)
    else:
        del data[rng.randrange(len(data)):]
    return bytes(data)


def run(capsys, command, argv, name):
    """Run a command's main; return its exit code, checked to be 0 or 2 with one line."""
    code = command.main(argv)
    err = capsys.readouterr().err
    assert code in (0, 2), (name, code, err)
    assert 'Traceback' not in err, (name, err)
    if code == 2:
        assert err.count('\n') == 1, (name, err)
    return code


@pytest.mark.parametrize('storage', [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_damaged_bags(tmp_path, capsys, storage):
    whole = tmp_path / 'whole'
    small_bag(whole, storage)
    assert analyze.main([str(whole)]) == 0
    capsys.readouterr()
    files = sorted(p.name for p in whole.iterdir())
    rng = random.Random(2026 + storage.value)
    codes = {'analyze': [], 'reindex': []}
    for case in range(40):
        bag = tmp_path / f'case{case}'
        shutil.copytree(whole, bag)
        target = bag / rng.choice(files)  # the storage file or, sometimes, metadata.yaml
        target.write_bytes(damaged(target.read_bytes(), rng))
        codes['analyze'].append(run(capsys, analyze, [str(bag)], f'analyze {case}'))
        (bag / 'metadata.yaml').unlink()  # as a killed recorder leaves it: reindex, analyze
        if run(capsys, reindex, [str(bag)], f'reindex {case}') == 0:
            codes['reindex'].append(run(capsys, analyze, [str(bag)], f'reindexed {case}'))
    print(storage.name, codes)
    assert 2 in codes['analyze']  # the damage was seen, at least once
    assert codes['reindex']  # and something was recovered, at least once


def test_damaged_rig_files(tmp_path, capsys, monkeypatch):
    def quick_step(rig, voltage=None, dt=1e-3):  # tune's simulated step, short-cut
        t = np.arange(0.0, 60.0, dt)
        return t, np.where(t > 0.0, 3.0, 0.0), 4e-3 * (1 - np.exp(-np.clip(t - 0.5, 0, None)))

    monkeypatch.setattr(tune, 'rig_step', quick_step)
    source = RIG.read_bytes()
    rng = random.Random(9)
    codes = []
    for case in range(40):
        path = tmp_path / f'rig{case}.yaml'
        path.write_bytes(damaged(source, rng) if case else b'[' * 1000)  # 0: too deep
        codes.append(run(capsys, tune, ['--rig', str(path)], f'tune {case}'))
        try:
            load_rig(path)
        except ScenarioError:  # refused: the other commands stop before they run anything
            for command, argv in ((sweep, ['check', '--rig', str(path), '--report',
                                           str(tmp_path / 'r.md')]),
                                  (characterize, ['--rig-a', str(path), '--no-plots']),
                                  (demo, ['--rig', str(path), '--runs', str(tmp_path)])):
                assert run(capsys, command, argv, f'{command.__name__} {case}') == 2
    assert 2 in codes and 0 in codes


@pytest.mark.parametrize('command, argv, message', [
    (sweep, ['nothing'], "unknown experiment 'nothing'"),
    (sweep, ['check', '--duration', 'inf'], "argument --duration: 'inf' is not a finite"),
    (sweep, ['check', '--seeds', 'x'], "argument --seeds: invalid int value: 'x'"),
    (sweep, ['check', '--report', '/proc/none/r.md'], 'cannot write there: /proc/none: No such'),
    (tune, [], 'one of the arguments --rig --bag --csv is required'),
    (tune, ['--rig', 'single_wire', '--sample-rate', '0'], "--sample-rate: '0' is not > 0"),
    (tune, ['--bag', '/proc/none'], '/proc/none: no such bag'),
    (characterize, ['--rig-a', 'antagonistic', '--no-plots'], 'takes one of kind single_wire'),
    (characterize, ['--out', '/proc/none/x'], '--out /proc/none/x'),
    (demo, ['--domain-id', '300'], 'not a ROS domain id (0-232)'),
    (demo, ['--duration', '-5'], "argument --duration: '-5' is not > 0"),
    (demo, ['--rig', '/proc/none.yaml'], '/proc/none.yaml: cannot read'),
    (reindex, [], 'the following arguments are required: bag'),
    (reindex, ['/proc/none'], '/proc/none: no such bag'),
    (reindex, [str(RIG)], 'not a bag directory'),
    (reindex, [str(RIG.parent)], 'no .mcap or .db3 file to recover'),
    (offline_loop, ['--noise', 'nan'], "argument --noise: 'nan' is not a finite number"),
    (offline_loop, ['--step-duration', '-1'], "argument --step-duration: '-1' is not > 0"),
    (offline_loop, ['--horizon', '0'], 'prediction horizon must be an integer >= 1'),
])
def test_bad_arguments(capsys, command, argv, message):
    assert command.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and message in err, err


def test_a_bad_domain_in_the_environment(capsys, monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', 'abc')
    assert demo.main(['--rig', 'single_wire']) == 2
    assert "ROS_DOMAIN_ID='abc' is not a domain id" in capsys.readouterr().err
