"""
Benchmark: do the results hinge on floating-point rounding? Both profiles under two BLAS kernels.

Runs rig A (N = 5, Hp = 3 and Hp = 30) and rig B (N = 2, Hp = 3) on the full protocol, once
with numpy's default OpenBLAS kernel for this CPU and once with OPENBLAS_CORETYPE=Sandybridge,
each in a process of its own, and prints the criteria side by side. Asserts nothing.
"""

import os
import subprocess
import sys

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


def run(kernel: str | None) -> list[list[str]]:
    """Return the rows printed by SCRIPT under an OpenBLAS kernel (None: the default)."""
    env = dict(os.environ)
    env.pop('OPENBLAS_CORETYPE', None)
    if kernel:
        env['OPENBLAS_CORETYPE'] = kernel
    out = subprocess.run([sys.executable, '-c', SCRIPT], env=env, check=True,
                         capture_output=True, text=True).stdout
    return [line.split(',') for line in out.splitlines() if line.count(',') == 5]


def main() -> None:
    """Print the criteria under both kernels."""
    default, other = run(None), run('Sandybridge')
    print(f'{"profile":<8} {"run":<12} {"MO / MST / MSSE / MOS, default kernel":>40}   '
          f'{"OPENBLAS_CORETYPE=Sandybridge":>32}')
    for a, b in zip(default, other):
        print(f'{a[0]:<8} {a[1]:<12} {" / ".join(a[2:]):>40}   {" / ".join(b[2:]):>32}')


if __name__ == '__main__':
    main()
