"""
Benchmark: the cost of one ``step`` of each simulated rig at dt = 1 ms.

Prints figures (median of repeated runs, microseconds per step); asserts nothing. The budget
is 20 us for rig A and 40 us for rig B (one sample at 1 kHz leaves time for the rest).
Inputs vary as in closed loop (a voltage that chatters around a working point), so the
hysteresis memory and the slider solver do real work. ``--json FILE`` also writes the figures
to FILE (bench/common.py).
"""

import argparse
import statistics
import timeit

import common
import numpy as np

from sma_laguerre_control.plant import AntagonisticPair, SingleWire
from sma_laguerre_control.scenario import load_rig

STEPS = 20_000
REPEATS = 5


def main() -> None:
    """Print the figures (and write them with ``--json``)."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    common.add_json_option(parser)
    args = parser.parse_args()
    started = common.now()
    rng = np.random.default_rng(1)
    chatter = np.clip(2.3 + rng.normal(0.0, 0.5, STEPS), 0.0, 3.0).tolist()
    signed = np.clip(rng.normal(0.0, 2.0, STEPS), -3.0, 3.0).tolist()
    results = {}

    def rig_a():
        rig = SingleWire(load_rig('single_wire'))
        for v in chatter:
            rig.step(v, 1e-3)

    def rig_b():
        rig = AntagonisticPair(load_rig('antagonistic'))
        for u in signed:
            rig.step(-u if u < 0.0 else 0.0, u if u > 0.0 else 0.0, 1e-3)

    for label, run, budget in (('SingleWire.step (rig A)', rig_a, 20.0),
                               ('AntagonisticPair.step (rig B)', rig_b, 40.0)):
        times = timeit.repeat(run, number=1, repeat=REPEATS)
        results[label] = (statistics.median(times) / STEPS * 1e6, budget)
    print(f'{"what":<32} {"us/step":>8} {"budget":>7}  (median of {REPEATS} x {STEPS} steps)')
    for label, (value, budget) in results.items():
        print(f'{label:<32} {value:8.2f} {budget:7.1f}')
    common.write_json(args.json, 'plant', started, {
        'steps': STEPS, 'repeats': REPEATS,
        'us_per_step': {label: {'measured': value, 'budget': budget}
                        for label, (value, budget) in results.items()}})


if __name__ == '__main__':
    main()
