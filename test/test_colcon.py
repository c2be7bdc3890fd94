"""colcon builds the package as a ROS workspace would, in both install modes."""

import os
from pathlib import Path
import shutil
import subprocess
import sys

from helpers import console_script, executables
import pytest

pytestmark = pytest.mark.integration
"""colcon builds of the package in a temporary workspace."""

ROOT = Path(__file__).resolve().parents[1]
IGNORE = shutil.ignore_patterns('.venv', '.git', '__pycache__', '*.egg-info', 'build',
                                'install', 'log', 'runs', '.pytest_cache')


def colcon_executable():
    found = shutil.which('colcon') or str(Path(sys.executable).parent / 'colcon')
    if not Path(found).exists():
        pytest.skip('colcon is not installed (make test installs it)')
    return found


@pytest.mark.colcon
@pytest.mark.parametrize('symlink', [False, True], ids=['install', 'symlink-install'])
def test_colcon_build(tmp_path, symlink):
    colcon = colcon_executable()
    shutil.copytree(ROOT, tmp_path / 'src' / 'sma_laguerre_control', ignore=IGNORE)
    command = [colcon, 'build', '--event-handlers', 'console_cohesion+']
    if symlink:
        command.append('--symlink-install')
    env = dict(os.environ, PATH=f'{Path(sys.executable).parent}{os.pathsep}'
               f'{os.environ.get("PATH", "")}')
    done = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, env=env,
                          timeout=300)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-4000:]

    prefix = tmp_path / 'install' / 'sma_laguerre_control'
    assert (prefix / 'share/ament_index/resource_index/packages/sma_laguerre_control').is_file()
    share = prefix / 'share' / 'sma_laguerre_control'
    assert (share / 'package.xml').is_file()
    assert sorted(p.name for p in (share / 'config').glob('*.yaml'))
    assert (share / 'sim').is_dir()
    scripts = executables()
    assert scripts, 'setup.py declares no executables'
    for name in scripts:  # both names, where ros2 run looks
        for script in (name, console_script(name)):
            assert (prefix / 'lib' / 'sma_laguerre_control' / script).is_file(), (
                f'{script} is not where ros2 run looks')
    # What a ROS user does: source the workspace, then run. The package must come from the
    # workspace (the venv has its own editable copy, which must not be what runs here).
    probe = ('import os, sma_laguerre_control as m; '
             'from sma_laguerre_control.scenario import load_rig; '
             'print(os.path.realpath(m.__file__)); '
             "print(os.path.realpath(load_rig('single_wire').path))")
    helps = ' && '.join(f'"{prefix / "lib" / "sma_laguerre_control" / name}" --help > /dev/null'
                        for name in scripts)
    ran = subprocess.run(
        ['bash', '-c', f'. install/local_setup.bash && python -c "{probe}" && {helps}'],
        capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300)
    assert ran.returncode == 0, ran.stderr
    imported, rig_file = (Path(line) for line in ran.stdout.splitlines()[:2])
    expected = tmp_path / ('src' if symlink else 'install')
    assert expected in imported.parents, f'imported {imported}, expected under {expected}'
    # The scenario files are found from the installed package, without the ament index.
    assert expected in rig_file.parents, f'rig file {rig_file}, expected under {expected}'
    assert (share / 'sim' / 'rigs' / 'single_wire.yaml').is_file()
    if symlink:  # data files are links into the build tree, so edits in src are live
        assert next((share / 'config').glob('*.yaml')).is_symlink()
