"""
Benchmark: do the results hinge on floating-point rounding? Both profiles under two BLAS kernels.

Runs rig A (N = 5, Hp = 3 and Hp = 30) and rig B (N = 2, Hp = 3) on the full protocol, once
with numpy's default OpenBLAS kernel for this CPU and once with OPENBLAS_CORETYPE=Sandybridge,
each in a process of its own, and prints the criteria side by side, and the kernel OpenBLAS
says it uses in each (``OPENBLAS_VERBOSE=2``). Asserts nothing. ``--json FILE`` also writes
the figures to FILE (bench/common.py).
"""

import argparse
import os
import subprocess
import sys

import common

SANDYBRIDGE = 'Sandybridge'
CRITERIA = ('MO_percent', 'MST_s', 'MSSE_percent', 'MOS_percent')

SCRIPT = """
import sys
from sma_laguerre_control.experiments import runs as ex
from sma_laguerre_control.cli.sweep import RIG_B_SHAPE
runs = [('A N=5 Hp=3', {}), ('A N=5 Hp=30', {'settings': {'prediction_horizon': 30}}),
        ('B N=2 Hp=3', {'rig': 'antagonistic', 'settings': {'laguerre_order': 2},
                        **RIG_B_SHAPE})]
for prof in ('paper', 'robust'):
    for label, kw in runs:
        m = ex.run(ex.Spec('blas', label, profile=prof, **kw)).means
        print(f'{prof},{label},{m.MO:.3f},{m.MST:.3f},{m.MSSE:.3f},{m.MOS:.3f}', flush=True)
"""


def environment(kernel: str | None) -> dict[str, str]:
    """Return this process's environment with OPENBLAS_CORETYPE set to a kernel (None: unset)."""
    env = dict(os.environ)
    env.pop('OPENBLAS_CORETYPE', None)
    if kernel:
        env['OPENBLAS_CORETYPE'] = kernel
    return env


def run(kernel: str | None) -> list[list[str]]:
    """Return the rows printed by SCRIPT under an OpenBLAS kernel (None: the default)."""
    out = subprocess.run([sys.executable, '-c', SCRIPT], env=environment(kernel), check=True,
                         capture_output=True, text=True).stdout
    return [line.split(',') for line in out.splitlines() if line.count(',') == 5]


def kernel_in_use(kernel: str | None) -> str:
    """Return the kernel OpenBLAS says it uses when numpy loads it (OPENBLAS_VERBOSE=2)."""
    env = {**environment(kernel), 'OPENBLAS_VERBOSE': '2'}
    err = subprocess.run([sys.executable, '-c', 'import numpy'], env=env, check=True,
                         capture_output=True, text=True).stderr
    cores = [line.split(':', 1)[1].strip() for line in err.splitlines()
             if line.startswith('Core:')]
    return cores[0] if cores else 'unknown'


def criteria(row: list[str]) -> dict[str, float]:
    """Return a row's MO / MST / MSSE / MOS by name (NaN: no step settled)."""
    return {name: float(value) for name, value in zip(CRITERIA, row[2:])}


def main() -> None:
    """Print the criteria under both kernels (and write them with ``--json``)."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    common.add_json_option(parser)
    args = parser.parse_args()
    started = common.now()
    kernels = {'default': kernel_in_use(None), SANDYBRIDGE: kernel_in_use(SANDYBRIDGE)}
    print(f'OpenBLAS kernel: {kernels["default"]} by default, {kernels[SANDYBRIDGE]} with '
          f'OPENBLAS_CORETYPE={SANDYBRIDGE}')
    default, other = run(None), run(SANDYBRIDGE)
    print(f'{"profile":<8} {"run":<12} {"MO / MST / MSSE / MOS, default kernel":>40}   '
          f'{"OPENBLAS_CORETYPE=Sandybridge":>32}')
    for a, b in zip(default, other):
        print(f'{a[0]:<8} {a[1]:<12} {" / ".join(a[2:]):>40}   {" / ".join(b[2:]):>32}')
    common.write_json(args.json, 'blas', started, {
        'kernels': kernels,
        'runs': [{'profile': a[0], 'run': a[1], 'default': criteria(a),
                  SANDYBRIDGE: criteria(b)} for a, b in zip(default, other)]})


if __name__ == '__main__':
    main()
