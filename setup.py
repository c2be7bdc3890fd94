"""Build script of the sma_laguerre_control ament_python package."""

from glob import glob
import os

from setuptools import find_packages, setup

PACKAGE = 'sma_laguerre_control'

# Executables: one place. Each is a console script named sma-<name> (sma-controller, sma-analyze:
# on a user's PATH after `pip install`, they cannot collide with other tools) and, for
# `ros2 run sma_laguerre_control <name>`, a short script scripts/<name> installed beside the
# console scripts under lib/sma_laguerre_control (see setup.cfg; test_packaging checks both).
EXECUTABLES = {
    'plant': 'sma_laguerre_control.nodes.plant:main',
    'identifier': 'sma_laguerre_control.nodes.identifier:main',
    'controller': 'sma_laguerre_control.nodes.controller:main',
    'antagonistic_split': 'sma_laguerre_control.nodes.antagonistic_split:main',
    'reference_generator': 'sma_laguerre_control.nodes.reference_generator:main',
    'recorder': 'sma_laguerre_control.nodes.recorder:main',
    'composed': 'sma_laguerre_control.nodes.composed:main',
    'demo': 'sma_laguerre_control.cli.demo:main',
    'analyze': 'sma_laguerre_control.cli.analyze:main',
    'reindex': 'sma_laguerre_control.cli.reindex:main',
    'characterize': 'sma_laguerre_control.cli.characterize:main',
    'offline_loop': 'sma_laguerre_control.cli.offline_loop:main',
    'sweep': 'sma_laguerre_control.cli.sweep:main',
    'tune': 'sma_laguerre_control.cli.tune:main',
    'emulator': 'sma_laguerre_control.cli.emulator:main',
}
CONSOLE_SCRIPTS = [f"sma-{name.replace('_', '-')} = {target}"
                   for name, target in EXECUTABLES.items()]


def tree(source: str) -> list[tuple[str, list[str]]]:
    """Return data_files entries that install the folder `source` under share/PACKAGE."""
    entries = []
    for folder, _dirs, files in sorted(os.walk(source)):
        paths = sorted(os.path.join(folder, name) for name in files
                       if not name.endswith(('.pyc', '~')))
        if paths:
            entries.append((os.path.join('share', PACKAGE, folder), paths))
    return entries


setup(
    name=PACKAGE,
    version='0.2.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', sorted(glob('config/*.yaml') + glob('config/*.xml'))),
        ('share/' + PACKAGE + '/launch', sorted(glob('launch/*.launch.py'))),
        ('lib/' + PACKAGE, [os.path.join('scripts', name) for name in EXECUTABLES]),
        *tree('sim'),
    ],
    # What the package needs at run time (pinned in requirements.txt, the one place): numpy
    # (the core), PyYAML (scenario and parameter files), rosbags (bags without rosbag2),
    # matplotlib (the figures of sweep, characterize, analyze --plots), pyserial (the serial
    # backend and the emulator). rclpy and the messages come from ROS (or the ros-jazzy-*
    # wheels of requirements.txt): the offline tools need neither.
    install_requires=['setuptools', 'numpy', 'PyYAML', 'rosbags', 'matplotlib', 'pyserial'],
    python_requires='>=3.10',
    zip_safe=True,
    maintainer='sma_laguerre_control maintainers',
    maintainer_email='maintainers@sma-laguerre-control.invalid',
    description='Laguerre adaptive predictive control of SMA actuators for ROS 2',
    license='Apache-2.0',
    tests_require=['pytest', 'pytest-timeout', 'pytest-xdist'],
    entry_points={'console_scripts': CONSOLE_SCRIPTS},
)
