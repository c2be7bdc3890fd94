"""
What the benchmarks share: the ``--json FILE`` option and the file it writes.

Each script writes one dict: ``benchmark`` (its name), ``argv``, ``started`` and ``finished``
(local time, ISO 8601) and ``results``, the figures it prints, with their units in the key
names (None where a figure is NaN). ``bench/page.py`` turns those files into docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
from datetime import datetime
import json
import math
from pathlib import Path
import sys
from typing import Any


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
              'finished': now().isoformat(), 'results': finite(results)}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=2, allow_nan=False) + '\n')


def finite(value: Any) -> Any:
    """Return a value with every NaN or infinity in it replaced by None (JSON has neither)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {key: finite(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(item) for item in value]
    return value
