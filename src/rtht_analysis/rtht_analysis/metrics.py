"""Figures of merit of a hybrid test (pure numpy/scipy), each with its formula.

Tracking of ``x_P`` against ``x_N`` (Silva et al. 2020, "A real-time hybrid
simulation benchmark", evaluation criteria J1-J3, written with standard
deviations)::

    J1 = time delay of x_P behind x_N: the lag maximising their (unbiased)
         cross-correlation, refined to a fraction of a sample by least squares (s)
    J2 = std(x_P - x_N) / std(x_N)            (normalised RMS error)
    J3 = max|x_P - x_N| / max|x_N|            (normalised peak error)

Frequency evaluation index (Guo et al. 2014): ``FEI = sum_k X_P(f_k) X_N*(f_k) /
sum_k |X_N(f_k)|^2`` over the FFT bins; its modulus is the amplitude ratio, its
angle the phase, and ``-angle / (2 pi f_eq)`` the equivalent delay with ``f_eq``
the power-weighted mean frequency of ``x_N``.

Limit-cycle amplitude (paper Fig. 16a): the least-squares fit of the drive
frequency, its second and third harmonics and an offset is removed from ``x_P``
over the analysis window; what is left is the spurious response, and its
amplitude is that of the sinusoid of equal RMS, ``sqrt(2) rms(residual)``.

Sweep frequency response (x_P / f): for a linear sweep each frequency band is
visited during a known time window, so the response in a band is estimated only
from that window, by least squares of the output on the input and its quadrature
(Hilbert transform): ``y ~ alpha u + beta H[u]`` gives ``H = alpha - j beta``. A
whole-record FFT ratio would credit the band with harmonics the cubic spring
generated while the sweep was elsewhere (at 3x the resonance, for instance).

Step response: 2 % settling time (the last time ``|x - x_final| > 0.02 |x_final -
x_0|``, with ``x_final`` the mean of the last 10 % of the record), overshoot
``(max - x_final)/(x_final - x_0)`` and steady-state error ``x_final - x_final,emulated``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def tracking_delay(reference: np.ndarray, response: np.ndarray, rate: float, max_lag: float = 0.1) -> float:
    """J1: delay (s) of ``response`` behind ``reference``.

    The whole-sample lag maximising the (unbiased) cross-correlation, then refined
    within +-1 sample by least squares on the fractionally shifted (linearly
    interpolated) reference. A parabola through the correlation peak would be
    biased here: over a finite window the correlation of sinusoids carries a term
    that does not average out, which skews the peak by a fraction of a sample.
    """
    a = reference - reference.mean()
    b = response - response.mean()
    lags = int(min(max_lag * rate, a.size - 1))
    n = a.size
    values = np.array([(np.dot(a[:n - k], b[k:]) if k >= 0 else np.dot(a[-k:], b[:n + k])) / (n - abs(k))
                       for k in range(-lags, lags + 1)])
    coarse = int(np.argmax(values)) - lags
    index = np.arange(n, dtype=float)
    margin = abs(coarse) + 2
    valid = slice(margin, n - margin)

    def misfit(shift: float) -> float:
        shifted = np.interp(index[valid] - shift, index, reference)
        return float(np.sum((response[valid] - shifted) ** 2))

    from scipy.optimize import minimize_scalar

    best = minimize_scalar(misfit, bounds=(coarse - 1.0, coarse + 1.0), method='bounded',
                           options={'xatol': 1e-6})
    return float(best.x) / rate


def normalised_rms_error(reference: np.ndarray, response: np.ndarray) -> float:
    """J2 = std(x_P - x_N) / std(x_N)."""
    return float(np.std(response - reference) / np.std(reference))


def normalised_peak_error(reference: np.ndarray, response: np.ndarray) -> float:
    """J3 = max|x_P - x_N| / max|x_N|."""
    return float(np.max(np.abs(response - reference)) / np.max(np.abs(reference)))


@dataclass(frozen=True)
class FrequencyIndex:
    """Guo et al.'s frequency evaluation index: amplitude ratio, phase (deg), equivalent delay (s)."""

    amplitude: float
    phase_deg: float
    delay: float


def frequency_evaluation_index(reference: np.ndarray, response: np.ndarray, rate: float) -> FrequencyIndex:
    """FEI of ``response`` against ``reference`` (see module doc)."""
    x_n = np.fft.rfft(reference - reference.mean())
    x_p = np.fft.rfft(response - response.mean())
    frequency = np.fft.rfftfreq(reference.size, 1.0 / rate)
    power = np.abs(x_n) ** 2
    index = np.sum(x_p * np.conj(x_n)) / np.sum(power)
    f_eq = float(np.sum(frequency * power) / np.sum(power))
    phase = float(np.angle(index))
    return FrequencyIndex(amplitude=float(abs(index)), phase_deg=math.degrees(phase),
                          delay=-phase / (2 * math.pi * f_eq) if f_eq > 0 else 0.0)


def _harmonic_basis(size: int, frequency: float, rate: float, harmonics: int) -> np.ndarray:
    t = np.arange(size) / rate
    columns = [np.ones(size)]
    for n in range(1, harmonics + 1):
        columns += [np.sin(2 * np.pi * n * frequency * t), np.cos(2 * np.pi * n * frequency * t)]
    return np.column_stack(columns)


def sine_response(reference: np.ndarray, response: np.ndarray, frequency: float,
                  rate: float) -> tuple[float, float]:
    """Amplitude ratio and phase lag (deg, positive = behind) of ``response`` at the drive frequency."""
    basis = _harmonic_basis(reference.size, frequency, rate, 1)
    a = np.linalg.lstsq(basis, reference, rcond=None)[0]
    b = np.linalg.lstsq(basis, response, rcond=None)[0]
    ratio = math.hypot(b[1], b[2]) / math.hypot(a[1], a[2])
    lag = math.degrees(math.atan2(a[2], a[1]) - math.atan2(b[2], b[1]))
    return ratio, (lag + 180.0) % 360.0 - 180.0


def limit_cycle_amplitude(response: np.ndarray, frequency: float, rate: float, harmonics: int = 3) -> float:
    """Amplitude of what is left of ``response`` after removing the drive and its harmonics."""
    basis = _harmonic_basis(response.size, frequency, rate, harmonics)
    fit = basis @ np.linalg.lstsq(basis, response, rcond=None)[0]
    return float(math.sqrt(2.0) * np.sqrt(np.mean((response - fit) ** 2)))


def total_harmonic_distortion(response: np.ndarray, frequency: float, rate: float, harmonics: int = 10) -> float:
    """THD of ``response`` at the drive ``frequency``: ``sqrt(sum_{n>=2} A_n^2) / A_1``.

    The amplitudes ``A_n`` of the harmonics ``n f`` are a least-squares fit of the offset and the
    first ``harmonics`` harmonics (those below the Nyquist frequency) over the whole ``response``;
    give it a steady-state window.
    """
    count = max(1, min(harmonics, int((0.5 * rate - 1e-9) // frequency)))
    basis = _harmonic_basis(response.size, frequency, rate, count)
    coefficients = np.linalg.lstsq(basis, response, rcond=None)[0]
    amplitudes = np.hypot(coefficients[1::2], coefficients[2::2])
    if amplitudes[0] == 0.0:
        return math.inf
    return float(math.sqrt(float(np.sum(amplitudes[1:] ** 2))) / amplitudes[0])


@dataclass(frozen=True)
class StepMetrics:
    """2 % settling time (s), overshoot (fraction) and final value (m)."""

    settling_time: float
    overshoot: float
    final: float


def step_metrics(response: np.ndarray, rate: float, band: float = 0.02) -> StepMetrics:
    """Settling time, overshoot and final value of a step response starting at sample 0."""
    tail = max(1, response.size // 10)
    final = float(np.mean(response[-tail:]))
    start = float(response[0])
    span = final - start
    if span == 0.0:
        return StepMetrics(settling_time=0.0, overshoot=0.0, final=final)
    outside = np.nonzero(np.abs(response - final) > band * abs(span))[0]
    settling = (int(outside[-1]) + 1) / rate if outside.size else 0.0
    overshoot = float(max(0.0, (np.max(response * np.sign(span)) - final * np.sign(span)) / abs(span)))
    return StepMetrics(settling_time=settling, overshoot=overshoot, final=final)


def sweep_response(excitation: np.ndarray, response: np.ndarray, rate: float, *, f_start: float, f_end: float,
                   duration: float, band: tuple[float, float], bands: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """Frequency response of a linear-sweep test, band by band from the sweep's own time windows."""
    from scipy.signal import hilbert

    quadrature = np.imag(hilbert(excitation))
    edges = np.geomspace(band[0], band[1], bands + 1)
    centres, values = [], []
    for low, high in zip(edges[:-1], edges[1:], strict=True):
        start = int(max(0.0, (low - f_start) / (f_end - f_start) * duration) * rate)
        stop = int(min(duration, (high - f_start) / (f_end - f_start) * duration) * rate)
        stop = min(stop, excitation.size, response.size)
        if stop - start < 4:
            continue
        basis = np.column_stack([excitation[start:stop], quadrature[start:stop]])
        (alpha, beta), *_ = np.linalg.lstsq(basis, response[start:stop], rcond=None)
        centres.append(math.sqrt(low * high))
        values.append(complex(alpha, -beta))
    return np.array(centres), np.array(values)


def peak_figures(traces: dict[str, dict[str, np.ndarray]], reason: str = '') -> dict[str, float]:
    """Peak |x_P| (m) and max delta_e (J) of a run's traces (reference or bag).

    A run the rig aborted on its stroke never published the position that crossed the limit; the
    peak includes it (the abort ``reason`` names it), so the summary and the reason agree.
    """
    from rtht_rig_sim.rig import abort_displacement

    x_p = traces['physical_feedback']['x']
    delta_e = traces['energy']['delta_e']
    peak = float(np.max(np.abs(x_p))) if x_p.size else 0.0
    crossing = abort_displacement(reason)
    if crossing is not None and math.isfinite(crossing):
        peak = max(peak, abs(crossing))
    return {'peak_abs_x_physical': peak, 'max_delta_e': float(np.max(delta_e)) if delta_e.size else 0.0}
