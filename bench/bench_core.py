"""
Benchmark: the cost of one sample of each core object, and of a whole offline loop sample.

Prints figures (median of repeated runs, microseconds per call); asserts nothing. Run with
``make bench``. The 1 kHz budget is 1000 us per sample for everything the loop does.

The second table is the batched core of a hand (core/batch.py, core/joints.py) at N = 5 for
K = 1 and K = 10 joints, the robust profile: the identifier's update and the law at a model
tick, the same as a mean per sample with a tick every ten samples, the sample front (K
``SampleGuard`` objects and the model state), the vectorised guard that was measured against
it (its path of good samples only, the least it would cost; ``VectorGuard``), and
``JointsLoop.step`` beside K ``ClosedLoop.step`` against K test plants.

``--probe`` measures only ``DirectionalForgettingRLS.update`` at N = 5, the same way: a probe
of the host's speed, which ``make bench`` takes at the start and at the end of its run.
``--json FILE`` also writes the figures to FILE (bench/common.py).
"""

import argparse
import itertools
import statistics
import timeit

import common
import numpy as np

from sma_laguerre_control.core.control import PredictiveLaw
from sma_laguerre_control.core.identification import (
    DirectionalForgettingRLS, ExponentialForgettingRLS)
from sma_laguerre_control.core.joints import (
    JointsLoop, make_batch_front, make_batch_identifier, make_batch_law, make_batch_model)
from sma_laguerre_control.core.laguerre import LaguerreFilter
from sma_laguerre_control.core.loop import ClosedLoop, LoopSettings, profile
from sma_laguerre_control.core.sample_guard import GuardSettings
from sma_laguerre_control.plant import FirstOrderPlant, FirstOrderPlants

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


HANDS = (1, 10)
"""The numbers of joints K of the batched rows."""


def hand_settings(k: int) -> list[LoopSettings]:
    """Return the robust profile for K joints with their own poles and priors."""
    rng = np.random.default_rng(k)
    return [LoopSettings(laguerre_time_constant=float(rng.uniform(2.0, 8.0)),
                         static_gain=float(rng.uniform(1.0e-3, 2.0e-3))) for _ in range(k)]


def hand_plants(k: int) -> list[FirstOrderPlant]:
    """Return K test plants of the orders of the hand's settings."""
    rng = np.random.default_rng(k + 100)
    return [FirstOrderPlant(gain=float(rng.uniform(1.0e-3, 2.0e-3)),
                            time_constant=float(rng.uniform(2.0, 8.0)), noise_std=2e-6, seed=j)
            for j in range(k)]


class VectorGuard:
    """
    The path of good samples of a sample guard vectorised over K joints (not in the package).

    What a batched guard would compute on every sample before it could tell that all samples
    are good: range, input limit, jump and stuck checks with numpy, allocation-free. Its bad
    samples, faults and recoveries are left out, so its cost is the least a vectorised guard
    would have; ``BatchFront`` uses K ``SampleGuard`` objects instead.
    """

    def __init__(self, k: int, dt: float = 1e-3) -> None:
        s = GuardSettings()
        self.k = k
        self.low, self.high = np.full(k, s.measurement_min), np.full(k, s.measurement_max)
        self.step, self.limit = np.full(k, s.max_step), np.full(k, s.input_limit)
        self.stuck_samples = np.full(k, int(np.ceil(s.stuck_time / dt)))
        self.stuck_input = np.full(k, s.stuck_input)
        self.measurement, self.applied, self.since = np.zeros(k), np.zeros(k), np.zeros(k)
        self.previous, self.same = np.full(k, np.nan), np.zeros(k, dtype=np.int64)
        self.input_low, self.input_high = np.full(k, np.inf), np.full(k, -np.inf)
        self.have_good, self.one, self.zero = np.zeros(k, bool), np.array(1.0), np.array(0)
        self.ones = np.ones(k, dtype=np.int64)
        self.t1, self.t2 = np.zeros(k), np.zeros(k)
        self.u_ok, self.ok, self.m, self.eq, self.neq, self.stuck = (
            np.zeros(k, bool) for _ in range(6))
        self.status = np.zeros(k, dtype=np.int64)

    def check(self, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Judge K samples; raise if one is not good (the path measured ends there)."""
        np.abs(u, out=self.t1)
        np.less_equal(self.t1, self.limit, out=self.u_ok)
        np.copyto(self.applied, u, where=self.u_ok)
        np.greater_equal(y, self.low, out=self.ok)
        np.less_equal(y, self.high, out=self.m)
        np.logical_and(self.ok, self.m, out=self.ok)
        np.logical_and(self.ok, self.u_ok, out=self.ok)
        np.subtract(y, self.measurement, out=self.t1)
        np.abs(self.t1, out=self.t1)
        np.add(self.since, self.one, out=self.t2)
        np.multiply(self.step, self.t2, out=self.t2)
        np.greater(self.t1, self.t2, out=self.m)
        np.logical_and(self.m, self.have_good, out=self.m)
        np.logical_not(self.m, out=self.m)
        np.logical_and(self.ok, self.m, out=self.ok)
        np.equal(y, self.previous, out=self.eq)
        np.logical_and(self.eq, self.ok, out=self.eq)
        np.logical_not(self.eq, out=self.neq)
        np.logical_and(self.neq, self.ok, out=self.neq)
        np.add(self.same, self.ones, out=self.same, where=self.eq)
        np.copyto(self.same, self.zero, where=self.neq)
        np.minimum(self.input_low, u, out=self.input_low, where=self.eq)
        np.maximum(self.input_high, u, out=self.input_high, where=self.eq)
        np.copyto(self.input_low, u, where=self.neq)
        np.copyto(self.input_high, u, where=self.neq)
        np.copyto(self.previous, y, where=self.ok)
        np.greater_equal(self.same, self.stuck_samples, out=self.stuck)
        np.subtract(self.input_high, self.input_low, out=self.t1)
        np.greater_equal(self.t1, self.stuck_input, out=self.m)
        np.logical_and(self.stuck, self.m, out=self.stuck)
        np.logical_and(self.stuck, self.ok, out=self.stuck)
        if np.count_nonzero(self.ok) != self.k or np.count_nonzero(self.stuck):
            raise RuntimeError('a sample that is not good: outside the path measured')
        np.copyto(self.measurement, y)
        self.have_good.fill(True)
        self.since.fill(0.0)
        self.status.fill(0)
        return self.status


def measure_hand() -> dict[str, list[float]]:
    """Print the second table's heading; return {what: [us at K = 1, us at K = 10]}, N = 5."""
    print(f'\n{"batched core, N=5, robust":<52} {"K=1":>8} {"K=10":>8}  (us, median of '
          f'{REPEATS})')
    rows: dict[str, list[float]] = {}
    for k in HANDS:
        rng = np.random.default_rng(k)
        settings = hand_settings(k)
        model = make_batch_model(settings, 1e-3)
        identifier = make_batch_identifier(settings, 1e-3)
        law = make_batch_law(settings, model)
        # regressors of a staircase through each joint's filter, outputs of a model near the
        # prior (the projection acts now and then, as in closed loop)
        filters = [LaguerreFilter(float(a), 5) for a in model.poles]
        regressors = [np.stack([f.advance(float(u)).copy() for f in filters])
                      for u in np.repeat(rng.uniform(0.0, 3.0, 200), 20)]
        truth = identifier.initial_weights * rng.uniform(0.8, 1.2, (k, 1))
        outputs = [np.sum(r * truth, axis=1) + 2e-6 * rng.standard_normal(k)
                   for r in regressors]
        samples = itertools.cycle(list(zip(regressors, outputs)))
        state, output = np.zeros((k, 5)), np.zeros(k)
        reference = np.full(k, 2e-3)

        def tick() -> None:
            regressor, y = next(samples)
            np.copyto(state, regressor)  # as the model state's own array, at every tick
            np.copyto(output, y)
            identifier.update(state, output)
            law.compute(reference, output, state, identifier.weights)

        rows.setdefault('BatchIdentifier.update + BatchLaw.compute (a model tick)',
                        []).append(per_call_us(tick))
        count = itertools.count()

        def every_tenth() -> None:
            if next(count) % 10 == 0:
                tick()

        rows.setdefault('... the same, mean per sample (a tick every 10)', []).append(
            per_call_us(every_tenth))
        front = make_batch_front(settings, 1e-3)
        ys = [1e-3 + 1e-6 * rng.standard_normal(k) for _ in range(100)]
        us = [1.0 + 0.01 * rng.standard_normal(k) for _ in range(100)]
        stamps = itertools.count(0, 1_000_000)
        pairs = itertools.cycle(list(zip(ys, us)))

        def observe() -> None:
            y, u = next(pairs)
            front.observe(next(stamps), y, u)

        rows.setdefault('BatchFront.observe: K SampleGuard + model state', []).append(
            per_call_us(observe))
        vector = VectorGuard(k)
        vector_pairs = itertools.cycle(list(zip(ys, us)))

        def vector_check() -> None:
            y, u = next(vector_pairs)
            vector.check(y, u)

        rows.setdefault('a vectorised guard, good samples only (not used)', []).append(
            per_call_us(vector_check))
        # the whole controller of the hand per sample, the plants' own steps subtracted
        references = itertools.cycle(list(np.repeat(np.array([[1e-3] * k, [3e-3] * k]), 3000,
                                                    axis=0)))
        plant = FirstOrderPlants(hand_plants(k))
        plant_us = per_call_us(lambda: plant.step(np.ones(k), 1e-3))
        loop = JointsLoop(settings)
        measured = np.zeros(k)

        def joints_step() -> None:
            np.copyto(measured, plant.step(loop.command, 1e-3))
            loop.step(measured, next(references))

        rows.setdefault('JointsLoop.step (mean per sample)', []).append(
            per_call_us(joints_step) - plant_us)
        singles = [ClosedLoop(s) for s in settings]
        plants = hand_plants(k)
        single_plant_us = sum(per_call_us(lambda p=p: p.step(1.0, 1e-3)) for p in plants)
        levels = itertools.cycle(np.repeat([1e-3, 3e-3], 3000).tolist())

        def closed_loops() -> None:
            r = next(levels)
            for single, p in zip(singles, plants):
                single.step(p.step(single.command, 1e-3), r)

        rows.setdefault('K ClosedLoop.step, for comparison (mean per sample)', []).append(
            per_call_us(closed_loops) - single_plant_us)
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
    hand = measure_hand()
    for label, values in hand.items():
        print(f'{label:<52} {values[0]:8.2f} {values[1]:8.2f}')
    figures = {label: {'N=2': values[0], 'N=5': values[1]} for label, values in rows.items()}
    figures.update({label: {f'K={k}': value for k, value in zip(HANDS, values)}
                    for label, values in hand.items()})
    common.write_json(args.json, 'core', started, {
        'calls': CALLS, 'repeats': REPEATS, 'us_per_call': figures})


if __name__ == '__main__':
    main()
