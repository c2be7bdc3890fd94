"""
Recover a bag whose recorder did not close it (SIGKILL, power loss, full disk).

``sma-reindex BAG`` (``ros2 run sma_laguerre_control reindex BAG``); see ``analysis.reindex``.

A bag that opens as it is (metadata.yaml and a readable storage file) is left alone, unless
``--force``. Exit codes: 0 recovered or nothing to do; 2 bad input (no such bag, no storage
file, nothing readable), with one line on stderr.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
import sys

from . import common as cli
from ..analysis.reindex import __doc__ as RECOVERY, recover, RecoveryError


def main(args: Sequence[str] | None = None) -> int:
    """Recover a bag; print the report."""
    parser = cli.Parser(prog='reindex', description=RECOVERY,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('bag', type=Path, help='the bag directory')
    parser.add_argument('--force', action='store_true',
                        help='rewrite the bag even if it opens as it is')
    try:
        options = parser.parse_args(args)
    except cli.UsageError as error:
        return cli.fail('reindex', error)
    try:
        result = recover(options.bag, options.force)
    except RecoveryError as error:
        return cli.fail('reindex', error)
    except OSError as error:
        return cli.fail('reindex', cli.os_error(error))
    print(result.report())
    return 0


if __name__ == '__main__':
    sys.exit(main())
