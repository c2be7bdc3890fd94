"""Build script of the sma_laguerre_control ament_python package."""

from glob import glob
import os

from setuptools import find_packages, setup

PACKAGE = 'sma_laguerre_control'

# Console scripts: one place. `ros2 run sma_laguerre_control NAME` finds them under
# lib/sma_laguerre_control after `colcon build` (see setup.cfg); `pip install` puts them on PATH.
CONSOLE_SCRIPTS = [
    'plant = sma_laguerre_control.nodes.plant:main',
    'identifier = sma_laguerre_control.nodes.identifier:main',
    'controller = sma_laguerre_control.nodes.controller:main',
    'antagonistic_split = sma_laguerre_control.nodes.antagonistic_split:main',
    'reference_generator = sma_laguerre_control.nodes.reference_generator:main',
    'recorder = sma_laguerre_control.nodes.recorder:main',
    'analyze = sma_laguerre_control.analyze:main',
    'reindex = sma_laguerre_control.reindex:main',
    'characterize = sma_laguerre_control.characterize:main',
    'offline_loop = sma_laguerre_control.offline_loop:main',
    'sweep = sma_laguerre_control.sweep:main',
    'tune = sma_laguerre_control.tune:main',
]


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
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', sorted(glob('config/*.yaml'))),
        ('share/' + PACKAGE + '/launch', sorted(glob('launch/*.launch.py'))),
        *tree('sim'),
    ],
    install_requires=['setuptools', 'numpy'],
    python_requires='>=3.10',
    zip_safe=True,
    maintainer='sma_laguerre_control maintainers',
    maintainer_email='maintainers@sma-laguerre-control.invalid',
    description='Laguerre adaptive predictive control of SMA actuators for ROS 2',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={'console_scripts': CONSOLE_SCRIPTS},
)
