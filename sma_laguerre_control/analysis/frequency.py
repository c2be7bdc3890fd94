"""
Frequency response of a closed loop from a sine or a chirp reference (ROS-free).

The reference is ``offset + A sin(phase(t))`` with a known phase (2 pi f t for a sine, the
chirp's phase for a chirp). Over a window of whole cycles of that phase, the reference and the
output are each fitted by least squares to

    a sin(phase) + b cos(phase) + c,

which is the fundamental at the reference's own phase plus a mean: the amplitude is
hypot(a, b), the phase atan2(b, a). The amplitude ratio is the output's amplitude over the
reference's (both fitted, so the reference's amplitude is measured, not assumed), the phase lag
the reference's phase minus the output's, in degrees (positive: the output lags), wrapped to
(-180, 180]. Whole cycles make the three regressors orthogonal, so harmonics of the phase (the
wire heats faster than it cools; saturation clips) do not leak into the fundamental; what they
leave is reported as ``distortion``. For a nonlinear loop this is the describing function at
that amplitude, not a transfer function.

A sine run is fitted once, over every whole period after a settling transient (``settle``; by
default one period): the start from rest, the step from the rest position to the sine's offset,
and the identifier's first adaptation are not the steady response.

A chirp is fitted the same way over consecutive windows of ``cycles`` whole cycles of its phase
after the settling transient; each window gives one point, at its mean frequency (its cycles
over its duration). This local fit, and not the ratio of the output's and the reference's
spectra (FFT or cross-spectrum), because the loop is not linear and time-invariant: a spectral
ratio counts harmonics that the nonlinearity makes of the chirp's lower frequencies as the
response at the higher ones they fall on, adds the spectrum of the start from rest to the low
frequencies, and averages the identifier's adaptation over the whole record. The windowed fit
measures what the sine runs measure, so the two can be compared; its cost is the sweep's: the
frequency changes within a window (by a factor k^(cycles / (f T)) for a logarithmic chirp), so
a chirp must sweep slowly where it is slow.

``bandwidth``: the lowest frequency at which the amplitude ratio falls below -3 dB (1 / sqrt 2),
interpolated in log frequency and dB between the points on either side; None if it never does
(the bandwidth is above the highest frequency tested).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
import math

import numpy as np
from numpy.typing import ArrayLike

HALF_POWER = 1.0 / math.sqrt(2.0)
"""The amplitude ratio at -3 dB."""


@dataclass(frozen=True)
class Response:
    """The response at one frequency: a sine run's, or one window of a chirp's."""

    frequency_hz: float
    amplitude_ratio: float
    """The output's fitted amplitude over the reference's."""
    phase_lag_deg: float
    """The reference's phase minus the output's, degrees; positive: the output lags."""
    mean_shift_m: float
    """The output's fitted mean minus the reference's, m."""
    distortion: float
    """RMS of what the fit leaves of the output over the RMS of its fundamental (0: a sine)."""
    periods: int
    """Whole periods fitted."""
    start_s: float
    """The fit's first sample, s."""
    end_s: float
    """The end of the fit's last sample, s."""

    @property
    def decibels(self) -> float:
        """Return the amplitude ratio in dB (20 log10)."""
        ratio = self.amplitude_ratio
        return 20.0 * math.log10(ratio) if ratio > 0.0 else -math.inf

    def as_dict(self) -> dict[str, float]:
        """Return the JSON form."""
        return {**asdict(self), 'decibels': self.decibels}


def _arrays(*values: ArrayLike) -> list[np.ndarray]:
    arrays = [np.asarray(v, dtype=float) for v in values]
    if any(a.ndim != 1 or a.shape != arrays[0].shape for a in arrays) or arrays[0].size < 4:
        raise ValueError('time, reference and output (and phase) must be 1-D arrays of equal '
                         'length (4 or more)')
    if not all(np.all(np.isfinite(a)) for a in arrays):
        raise ValueError('time, reference and output (and phase) must be finite')
    return arrays


def _fit(phase: np.ndarray, reference: np.ndarray,
         output: np.ndarray) -> tuple[float, float, float, float]:
    """Return (amplitude ratio, phase lag deg, mean shift, distortion) over one window."""
    regressors = np.column_stack([np.sin(phase), np.cos(phase), np.ones_like(phase)])
    data = np.column_stack([reference, output])
    coefficients, *_ = np.linalg.lstsq(regressors, data, rcond=None)
    (a_r, a_y), (b_r, b_y), (c_r, c_y) = coefficients
    amplitude_r, amplitude_y = math.hypot(a_r, b_r), math.hypot(a_y, b_y)
    if not amplitude_r > 0.0:
        raise ValueError('the reference has no component at its phase (amplitude 0)')
    lag = math.degrees(math.atan2(b_r, a_r) - math.atan2(b_y, a_y))
    lag = -((-lag + 180.0) % 360.0 - 180.0)  # wrapped to (-180, 180]
    residual = output - regressors @ coefficients[:, 1]
    fundamental = amplitude_y / math.sqrt(2.0)
    distortion = (float(np.sqrt(np.mean(residual ** 2))) / fundamental if fundamental > 0.0
                  else math.inf)
    return amplitude_y / amplitude_r, lag, float(c_y - c_r), distortion


def _sample_period(time: np.ndarray) -> float:
    steps = np.diff(time)
    if not np.all(steps > 0.0):
        raise ValueError('time must increase')
    return float(np.median(steps))


def fit_window(time: ArrayLike, reference: ArrayLike, output: ArrayLike, phase: ArrayLike,
               frequency: float | None = None) -> Response:
    """
    Return the response fitted over all the samples given (they should span whole cycles).

    ``phase``: the reference's phase per sample, rad. ``frequency``: the point's, Hz (None:
    the mean over the window, its cycles over its duration).
    """
    t, r, y, p = _arrays(time, reference, output, phase)
    dt = _sample_period(t)
    cycles = (p[-1] - p[0] + (p[-1] - p[-2])) / (2.0 * math.pi)
    ratio, lag, shift, distortion = _fit(p, r, y)
    duration = t[-1] - t[0] + dt
    return Response(float(frequency if frequency is not None else cycles / duration), ratio,
                    lag, shift, distortion, int(round(cycles)), float(t[0]), float(t[-1] + dt))


def sine_response(time: ArrayLike, reference: ArrayLike, output: ArrayLike, frequency: float,
                  settle: float | None = None) -> Response:
    """
    Return the response to a sine reference of ``frequency`` Hz.

    Fitted over every whole period that begins ``settle`` s (default: one period) after the
    first sample; ValueError if not one fits.
    """
    t, r, y = _arrays(time, reference, output)
    if not (math.isfinite(frequency) and frequency > 0.0):
        raise ValueError(f'frequency must be a finite number > 0 Hz, got {frequency!r}')
    period = 1.0 / frequency
    settle = period if settle is None else settle
    dt = _sample_period(t)
    first = int(np.searchsorted(t, t[0] + settle - 1e-9 * dt))
    periods = int(math.floor((t[-1] + dt - t[first]) / period + 1e-9)) if first < t.size else 0
    if periods < 1:
        raise ValueError(f'no whole period of {period:g} s after the first {settle:g} s '
                         f'(the data last {t[-1] + dt - t[0]:g} s)')
    last = first + int(round(periods * period / dt))
    window = slice(first, min(last, t.size))
    phase = 2.0 * math.pi * frequency * t[window]
    return fit_window(t[window], r[window], y[window], phase, frequency)


def chirp_response(time: ArrayLike, reference: ArrayLike, output: ArrayLike, phase: ArrayLike,
                   settle: float = 0.0, cycles: int = 1) -> list[Response]:
    """
    Return the response to a chirp reference, one point per window of ``cycles`` cycles.

    ``phase``: the reference's phase per sample, rad, increasing (``ReferenceProfile.phase``).
    The windows begin at the first sample ``settle`` s after the first one and follow each
    other; an incomplete last window is left out. The phase lags are unwrapped from one window
    to the next.
    """
    t, r, y, p = _arrays(time, reference, output, phase)
    if cycles < 1:
        raise ValueError(f'cycles must be >= 1, got {cycles!r}')
    _sample_period(t)
    if not np.all(np.diff(p) > 0.0):
        raise ValueError('the phase must increase')
    first = int(np.searchsorted(t, t[0] + settle))
    if first >= t.size:
        return []
    width = 2.0 * math.pi * cycles
    end_phase = p[-1] + (p[-1] - p[-2])  # where the last sample ends
    windows = int(math.floor((end_phase - p[first]) / width + 1e-9))
    bounds = np.searchsorted(p, p[first] + width * np.arange(windows + 1) - 1e-12)
    points = [fit_window(t[a:b], r[a:b], y[a:b], p[a:b])
              for a, b in zip(bounds[:-1], bounds[1:]) if b - a >= 4]
    if not points:
        return []
    lags = np.degrees(np.unwrap(np.radians([q.phase_lag_deg for q in points])))
    return [Response(q.frequency_hz, q.amplitude_ratio, float(lag), q.mean_shift_m,
                     q.distortion, q.periods, q.start_s, q.end_s)
            for q, lag in zip(points, lags)]


def bandwidth(responses: Sequence[Response]) -> float | None:
    """
    Return the -3 dB bandwidth, Hz; None if the ratio never falls below 1 / sqrt 2.

    The lowest frequency at which the amplitude ratio falls below 1 / sqrt 2, interpolated in
    log frequency and dB between the points on either side of it; the lowest frequency itself
    if the ratio is below there already (the bandwidth is at most that).
    """
    points = sorted(responses, key=lambda q: q.frequency_hz)
    for i, q in enumerate(points):
        if q.amplitude_ratio < HALF_POWER:
            if i == 0:
                return q.frequency_hz
            before = points[i - 1]
            target = 20.0 * math.log10(HALF_POWER)
            share = (before.decibels - target) / (before.decibels - q.decibels)
            low, high = math.log10(before.frequency_hz), math.log10(q.frequency_hz)
            return float(10.0 ** (low + share * (high - low)))
    return None


def interpolate(responses: Sequence[Response], frequency: float) -> tuple[float, float] | None:
    """
    Return (amplitude ratio, phase lag deg) at ``frequency``, between the points about it.

    Linear in log frequency, of dB and of degrees; None outside the points' frequencies (by
    more than a part in 1e6: a chirp's cycles at its end frequency are at it, up to rounding).
    """
    points = sorted(responses, key=lambda q: q.frequency_hz)
    if not points or not (points[0].frequency_hz * (1.0 - 1e-6) <= frequency
                          <= points[-1].frequency_hz * (1.0 + 1e-6)):
        return None
    f = np.log10([q.frequency_hz for q in points])
    x = math.log10(frequency)
    decibels = float(np.interp(x, f, [q.decibels for q in points]))
    lag = float(np.interp(x, f, [q.phase_lag_deg for q in points]))
    return 10.0 ** (decibels / 20.0), lag
