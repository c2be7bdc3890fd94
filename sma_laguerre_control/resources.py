"""Where the package's data folders are: sim/ and config/, in a checkout or an install."""

from pathlib import Path

PACKAGE = 'sma_laguerre_control'


def package_directory(name: str, marker: str) -> Path:
    """
    Return the package's data folder ``name`` (sim, config), found above the installed package.

    ``share/sma_laguerre_control/<name>`` (colcon and pip installs) or ``<name>`` (a checkout),
    whichever first holds ``marker``; the ament index is not needed.

    Raises
    ------
    FileNotFoundError
        If no ancestor of the package holds the folder.

    """
    here = Path(__file__).resolve().parent
    for ancestor in here.parents:
        for candidate in (ancestor / 'share' / PACKAGE / name, ancestor / name):
            if (candidate / marker).exists():
                return candidate
    raise FileNotFoundError(f'cannot find the {name}/ folder above {here}')
