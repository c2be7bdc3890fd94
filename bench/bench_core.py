"""
Benchmark: the cost of one sample of each core object, and of a whole offline loop sample.

Prints figures (median of repeated runs, microseconds per call); asserts nothing. Run with
``make bench``. The 1 kHz budget is 1000 us per sample for everything the loop does.

``--probe`` measures only ``DirectionalForgettingRLS.update`` at N = 5, the same way: a probe
of the host's speed, which ``make bench`` takes at the start and at the end of its run.
``--json FILE`` also writes the figures to FILE (bench/common.py).
"""

import argparse
import statistics
import timeit

import common
import numpy as np

from sma_laguerre_control.core.control import PredictiveLaw
from sma_laguerre_control.core.identification import (
    DirectionalForgettingRLS, ExponentialForgettingRLS)
from sma_laguerre_control.core.laguerre import LaguerreFilter
from sma_laguerre_control.core.loop import ClosedLoop, LoopSettings, profile
from sma_laguerre_control.plant import FirstOrderPlant

CALLS = 20_000
REPEATS = 7


def per_call_us(function) -> float:
    """Return the median time of one call in microseconds."""
    times = timeit.repeat(function, number=CALLS, repeat=REPEATS)
    return statistics.median(times) / CALLS * 1e6


def excited_regressors(filt: LaguerreFilter, rng: np.random.Generator) -> list[np.ndarray]:
    """Return regressors of a random staircase through the filter."""
    # Excited regressors: a constant one would wind exponential forgetting up until P overflows.
    return [filt.advance(u).copy() for u in np.repeat(rng.uniform(0, 3, 200), 50)]


def update_us(rls, regressors: list[np.ndarray]) -> float:
    """Return the median time of one ``rls.update`` over the regressors in turn, us."""
    samples = iter(regressors * (CALLS * REPEATS // len(regressors) + 1))
    return per_call_us(lambda: rls.update(next(samples), 1e-3))


def probe() -> float:
    """Return the time of one DirectionalForgettingRLS.update at N = 5, us."""
    rng = np.random.default_rng(0)
    filt = LaguerreFilter(0.9, 5)
    return update_us(DirectionalForgettingRLS(5), excited_regressors(filt, rng))


def measure() -> dict[str, list[float]]:
    """Print the table's heading and return {what: [us at N = 2, us at N = 5]}."""
    rng = np.random.default_rng(0)
    print(f'{"what":<44} {"N=2":>8} {"N=5":>8}  (us per call, median of {REPEATS})')
    rows: dict[str, list[float]] = {}
    for n in (2, 5):
        filt = LaguerreFilter(0.9, n)
        inputs = iter(np.tile(rng.uniform(0, 3, 1000), 1000).tolist())
        rows.setdefault('LaguerreFilter.advance', []).append(
            per_call_us(lambda: filt.advance(next(inputs))))
        state = filt.state.copy()
        regressors = excited_regressors(filt, rng)
        for cls, label in ((DirectionalForgettingRLS, 'DirectionalForgettingRLS.update'),
                           (ExponentialForgettingRLS, 'ExponentialForgettingRLS.update')):
            rows.setdefault(label, []).append(update_us(cls(n), regressors))
        # DF-RLS with the robust profile's leakage and two constraints that always bind
        rls = DirectionalForgettingRLS(n)
        rls.leakage = 1e-3
        rls.constrain(np.vstack([np.ones(n), np.arange(1.0, n + 1.0)])[:min(n, 2)],
                      [1.0, 2.0][:min(n, 2)])
        rows.setdefault('... with leakage and two binding constraints', []).append(
            update_us(rls, regressors))
        law = PredictiveLaw(filt.A, filt.B, 3)
        weights = np.full(n, 1e-4)
        rows.setdefault('PredictiveLaw.compute', []).append(
            per_call_us(lambda: law.compute(2e-3, 1e-3, state, weights)))
        # The whole controller per sample, against the test plant (its step, about 1 us, is
        # subtracted), on a staircase reference so that the projection works now and then.
        plant = FirstOrderPlant(gain=1.4e-3, time_constant=5.0, noise_std=2e-6, seed=1)
        plant_us = per_call_us(lambda: plant.step(1.0, 1e-3))
        for label, settings in (
                ('ClosedLoop.step, paper (every sample)', profile('paper', laguerre_order=n)),
                ('ClosedLoop.step, robust (mean per sample)', LoopSettings(laguerre_order=n)),
                ('ClosedLoop.step, robust (a model tick)', LoopSettings(laguerre_order=n,
                                                                        model_period=None))):
            loop = ClosedLoop(settings)
            reference = iter(np.tile(np.repeat([1e-3, 3e-3], 3000),
                                     CALLS * REPEATS // 6000 + 2).tolist())
            rows.setdefault(label, []).append(per_call_us(
                lambda: loop.step(plant.step(loop.command, 1e-3), next(reference))) - plant_us)
    return rows


def main() -> None:
    """Print the figures (and write them with ``--json``)."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--probe', action='store_true',
                        help='only DirectionalForgettingRLS.update at N = 5')
    common.add_json_option(parser)
    args = parser.parse_args()
    started = common.now()
    if args.probe:
        value = probe()
        print(f'host-speed probe: DirectionalForgettingRLS.update, N=5: {value:.2f} us per call '
              f'(median of {REPEATS})')
        common.write_json(args.json, 'probe', started, {
            'what': 'DirectionalForgettingRLS.update, N=5', 'us_per_call': value,
            'calls': CALLS, 'repeats': REPEATS})
        return
    rows = measure()
    for label, values in rows.items():
        print(f'{label:<44} {values[0]:8.2f} {values[1]:8.2f}')
    common.write_json(args.json, 'core', started, {
        'calls': CALLS, 'repeats': REPEATS,
        'us_per_call': {label: {'N=2': values[0], 'N=5': values[1]}
                        for label, values in rows.items()}})


if __name__ == '__main__':
    main()
