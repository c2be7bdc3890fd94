"""Helpers shared by several test files (imported as ``helpers``; not a test module)."""

import ast
from contextlib import contextmanager
import importlib.util
from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]


def executables():
    """Return the EXECUTABLES of setup.py: {short name for ros2 run: 'module:function'}."""
    tree = ast.parse((ROOT / 'setup.py').read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and node.targets[0].id == 'EXECUTABLES':
            return ast.literal_eval(node.value)
    raise AssertionError('setup.py has no EXECUTABLES table')


def console_script(name):
    """Return the console script name of an executable: sma-<name>, dashes for underscores."""
    return 'sma-' + name.replace('_', '-')


def tool(name, folder=ROOT / 'tools'):
    """
    Load a developer script (tools/, bench/: not installed) by its name; return it as a module.

    Its folder goes on sys.path, as when the script runs, for the modules beside it.
    """
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))
    spec = importlib.util.spec_from_file_location(f'{folder.name}_{name}', folder / f'{name}.py')
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # for its dataclasses
    spec.loader.exec_module(module)
    return module


@contextmanager
def busy(processes=6):
    """Keep the cores busy with CPU-bound processes (a build, a browser, another simulation)."""
    loops = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
             for _ in range(processes)]
    try:
        yield
    finally:
        for loop in loops:
            loop.kill()
            loop.wait()


def serial_params(emulator):
    """Return the plant's parameters for the emulator's pty and its calibration."""
    cal = emulator.calibration
    return {'backend': 'serial', 'serial_port': emulator.path,
            'position_per_count': cal.m_per_count, 'position_offset': cal.offset_m,
            'voltage_per_count': cal.volts_per_count, 'current_per_count': cal.amps_per_count,
            'supply_voltage': cal.supply_voltage}


DDS_CALLS = ('Graph(', 'probe(', 'rclpy.init(', 'create_node(')
"""What in a test's own code means nodes started, or talked to over DDS."""


def uses_dds(function):
    """Return whether a test function's own source starts nodes or talks to them over DDS."""
    import inspect
    try:
        source = inspect.getsource(function)
    except (OSError, TypeError):
        return False
    return any(call in source for call in DDS_CALLS)
