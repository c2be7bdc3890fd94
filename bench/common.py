"""
What the benchmarks share: the ``--json FILE`` option and the file it writes.

Each script writes one dict: ``benchmark`` (its name), ``argv``, ``started`` and ``finished``
(local time, ISO 8601), ``commit`` (the checkout's, with ``dirty`` if a tracked file other
than docs/benchmarks.md is modified) and ``results``, the figures it prints, with their units
in the key names (None where a figure is NaN). ``bench/page.py`` turns those files into
docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
from datetime import datetime
import json
from pathlib import Path
import subprocess
import sys
from typing import Any

from sma_laguerre_control.analysis import json_safe

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / 'docs' / 'benchmarks.md'


def now() -> datetime:
    """Return the local time, with its offset from UTC, to the second."""
    return datetime.now().astimezone().replace(microsecond=0)


def add_json_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--json FILE`` to a script's options."""
    parser.add_argument('--json', type=Path, metavar='FILE',
                        help='also write the results to FILE as JSON (for bench/page.py)')


def write_json(path: Path | None, benchmark: str, started: datetime,
               results: dict[str, Any]) -> None:
    """Write a benchmark's results to ``path`` (nothing if None)."""
    if path is None:
        return
    record = {'benchmark': benchmark, 'argv': sys.argv[1:], 'started': started.isoformat(),
              'finished': now().isoformat(), 'commit': git('rev-parse', 'HEAD').strip(),
              'dirty': tracked_changes(git('status', '--porcelain'), PAGE),
              'results': json_safe(results)}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=2, allow_nan=False) + '\n')


def git(*args: str) -> str:
    """Return what a git command prints in the checkout (empty if git fails)."""
    completed = subprocess.run(['git', '-C', str(ROOT), *args], capture_output=True, text=True)
    return completed.stdout if completed.returncode == 0 else ''


def tracked_changes(porcelain: str, page: Path) -> bool:
    """Return whether `git status --porcelain` lists a tracked file modified, the page aside."""
    try:
        page_name = page.resolve().relative_to(ROOT).as_posix()
    except ValueError:
        page_name = ''
    for line in porcelain.splitlines():
        if not line or line.startswith(('??', '!!')):
            continue
        names = line[3:].split(' -> ')
        if any(name.strip('"') != page_name for name in names):
            return True
    return False
