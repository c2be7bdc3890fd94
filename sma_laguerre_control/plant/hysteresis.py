"""
The phase hysteresis of an SMA wire: a Preisach operator on the effective temperature.

Each hysteron switches to austenite when the input rises to its up threshold alpha, and back to
martensite when it falls to its down threshold beta. Up thresholds are spread over [As, Af],
down thresholds over [Mf, Ms], both as Liang-Rogers cosine curves; the density is the product
of the two, so the Everett function is closed form. Since Ms < As, every hysteron has
beta < alpha.

With the history reduced to its alternating dominant extrema (M1 > M2 > ..., m1 < m2 < ...),
the austenite fraction is::

    xi = sum_k GA(M_k) [GM(m_k) - GM(m_(k-1))]     (GM(m_0) = 0)

where the last term is ``GA(u) [1 - GM(m_last)]`` while the input u rises, and
``GA(M_open) [GM(u) - GM(m_last)]`` while it falls. The major loop is exact (GA on heating from
full martensite, GM on cooling from full austenite), and so are return-point memory and
wipe-out. The extrema are a stack with prefix sums, so a sample costs O(1). Reversals smaller
than ``reversal_threshold`` (1 mK) are not registered; that is a play of that width on the
input.
"""

from __future__ import annotations

import math

_MAX_PAIRS = 256


def _cosine_cdf(s: float) -> float:
    """Return the Liang-Rogers cosine curve on [0, 1] of the normalised input s."""
    if s <= 0.0:
        return 0.0
    if s >= 1.0:
        return 1.0
    return 0.5 - 0.5 * math.cos(math.pi * s)


def _cosine_density(s: float) -> float:
    """Return d(_cosine_cdf)/ds."""
    if s <= 0.0 or s >= 1.0:
        return 0.0
    return 0.5 * math.pi * math.sin(math.pi * s)


class CosinePreisach:
    """
    Austenite fraction as a hysteresis operator of the effective temperature (degC).

    Parameters
    ----------
    austenite_start, austenite_finish:
        As < Af: the major heating branch rises from 0 at As to 1 at Af.
    martensite_finish, martensite_start:
        Mf < Ms <= As: the major cooling branch falls from 1 at Ms to 0 at Mf.
    austenite_fraction:
        The initial state, 0 (martensite, the input below Mf before) or 1 (austenite).
    reversal_threshold:
        Input reversals smaller than this (K) are not registered.

    """

    def __init__(self, austenite_start: float, austenite_finish: float,
                 martensite_finish: float, martensite_start: float,
                 austenite_fraction: float = 0.0, reversal_threshold: float = 1e-3) -> None:
        if not (martensite_finish < martensite_start <= austenite_start < austenite_finish):
            raise ValueError(
                'transformation temperatures must satisfy Mf < Ms <= As < Af, got '
                f'Mf={martensite_finish}, Ms={martensite_start}, As={austenite_start}, '
                f'Af={austenite_finish}')
        if austenite_fraction not in (0.0, 1.0):
            raise ValueError(
                f'initial austenite fraction must be 0 or 1, got {austenite_fraction}')
        self._as = float(austenite_start)
        self._a_span = float(austenite_finish - austenite_start)
        self._mf = float(martensite_finish)
        self._m_span = float(martensite_start - martensite_finish)
        self._low = self._mf - 1.0
        self._high = self._as + self._a_span + 1.0
        self._threshold = float(reversal_threshold)
        self.reset(austenite_fraction)

    def reset(self, austenite_fraction: float = 0.0) -> None:
        """Forget the history: full martensite (0) below Mf, or full austenite (1) above Af."""
        self._maxima: list[float] = []
        self._minima: list[float] = []
        self._prefix: list[float] = [0.0]
        self._min_cdf = 0.0  # GM of the last registered minimum (GM(m_0) = 0)
        if austenite_fraction == 0.0:
            self._rising = True
            self._extreme = self._low
            self._open_max = self._low
            self._value = 0.0
        else:
            self._rising = False
            self._extreme = self._high
            self._open_max = self._high  # above Af: every up threshold was passed
            self._value = 1.0
        self._open_max_cdf = self.up_cdf(self._open_max)
        self._input = self._extreme

    # The two threshold distributions: the same cosine curve over [As, Af] and [Mf, Ms].
    def up_cdf(self, x: float) -> float:
        """Return GA(x): the share of up thresholds at or below x (major heating branch)."""
        return _cosine_cdf((x - self._as) / self._a_span)

    def down_cdf(self, x: float) -> float:
        """Return GM(x): the share of down thresholds at or below x (major cooling branch)."""
        return _cosine_cdf((x - self._mf) / self._m_span)

    def _up_density(self, x: float) -> float:
        return _cosine_density((x - self._as) / self._a_span) / self._a_span

    def _down_density(self, x: float) -> float:
        return _cosine_density((x - self._mf) / self._m_span) / self._m_span

    @property
    def value(self) -> float:
        """Return the austenite fraction for the last input."""
        return self._value

    @property
    def depth(self) -> int:
        """Return the number of remembered (maximum, minimum) pairs."""
        return len(self._maxima)

    def slope(self, heating: bool) -> float:
        """Return d(xi)/d(input) at the last input along the branch heating (True) or cooling."""
        u = self._input
        if heating:
            if self._rising:
                return self._up_density(u) * (1.0 - self._min_cdf)
            return self._up_density(u) * (1.0 - self.down_cdf(u))  # after a reversal at u
        if self._rising:
            return self.up_cdf(u) * self._down_density(u)
        return self._open_max_cdf * self._down_density(u)

    def apply(self, u: float) -> float:
        """Move the input to u (degC) and return the austenite fraction."""
        if u < self._low:
            u = self._low
        elif u > self._high:
            u = self._high
        self._input = u
        if self._rising:
            if u >= self._extreme:
                self._extreme = u
                maxima = self._maxima
                while maxima and u >= maxima[-1]:
                    self._pop()
            elif self._extreme - u > self._threshold:
                # Reversal: the open maximum is the last extreme; now falling.
                self._rising = False
                self._open_max_cdf = self.up_cdf(self._extreme)
                self._open_max = self._extreme
                self._extreme = u
                self._wipe_minima(u)
            else:
                return self._value  # inside the play: nothing switches
        else:
            if u <= self._extreme:
                self._extreme = u
                self._wipe_minima(u)
            elif u - self._extreme > self._threshold:
                # Reversal: register the pair (open maximum, this minimum); now rising.
                self._push(self._open_max, self._extreme)
                self._rising = True
                self._extreme = u
                maxima = self._maxima
                while maxima and u >= maxima[-1]:
                    self._pop()
            else:
                return self._value
        if self._rising:
            self._value = self._prefix[-1] + self.up_cdf(u) * (1.0 - self._min_cdf)
        else:
            self._value = self._prefix[-1] + self._open_max_cdf * (
                self.down_cdf(u) - self._min_cdf)
        return self._value

    def _wipe_minima(self, u: float) -> None:
        """While falling to u: a remembered minimum at or above u is wiped with its maximum."""
        minima = self._minima
        while minima and u <= minima[-1]:
            self._open_max = self._maxima[-1]
            self._open_max_cdf = self.up_cdf(self._open_max)
            self._pop()

    def _push(self, maximum: float, minimum: float) -> None:
        if len(self._maxima) >= _MAX_PAIRS:
            # Forget the innermost loop (the smallest): a tiny change of the output.
            self._pop()
        min_cdf = self.down_cdf(minimum)
        self._prefix.append(self._prefix[-1] + self.up_cdf(maximum) * (min_cdf - self._min_cdf))
        self._maxima.append(maximum)
        self._minima.append(minimum)
        self._min_cdf = min_cdf

    def _pop(self) -> None:
        self._maxima.pop()
        self._minima.pop()
        self._prefix.pop()
        self._min_cdf = self.down_cdf(self._minima[-1]) if self._minima else 0.0
