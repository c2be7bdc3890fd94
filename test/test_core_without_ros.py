"""The core imports and works with rclpy unavailable."""

import pkgutil
import subprocess
import sys

import sma_laguerre_control

CORE = sorted(
    name for _, name, _ in pkgutil.walk_packages(sma_laguerre_control.__path__,
                                                 'sma_laguerre_control.')
    if not name.startswith('sma_laguerre_control.nodes'))


def test_core_modules_exist():
    for name in ('core.laguerre', 'core.identification', 'core.control', 'core.model_input',
                 'core.loop', 'plant', 'scenario', 'analysis', 'contract'):
        assert f'sma_laguerre_control.{name}' in CORE


def test_core_imports_without_rclpy():
    # A fresh interpreter in which importing rclpy (or any ROS message package) fails.
    script = (
        'import importlib, sys\n'
        'class Block:\n'
        '    def find_spec(self, name, path=None, target=None):\n'
        "        if name.split('.')[0] in ('rclpy', 'std_msgs', 'sensor_msgs', 'rosbags'):\n"
        "            raise ImportError('blocked: ' + name)\n"
        'sys.meta_path.insert(0, Block())\n'
        f'for name in {CORE!r}:\n'
        '    importlib.import_module(name)\n'
        "assert not any(m.split('.')[0] == 'rclpy' for m in sys.modules)\n"
        'from sma_laguerre_control.core.loop import ClosedLoop\n'
        'from sma_laguerre_control.plant import FirstOrderPlant\n'
        'r = ClosedLoop().run(FirstOrderPlant(), [1e-3] * 100)\n'
        "print('ok', len(r.output))\n")
    done = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().endswith('ok 100')
