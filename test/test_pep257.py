"""Docstring conventions (ament_pep257), as ROS packages run it."""

from pathlib import Path

from ament_pep257.main import main
import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    names = ('sma_laguerre_control', 'test', 'bench', 'launch', 'tools', 'setup.py')
    paths = [str(ROOT / name) for name in names if (ROOT / name).exists()]
    rc = main(argv=paths)
    assert rc == 0, 'Found code style errors / warnings'
