"""Identification of the transfer system from a recorded sweep (paper sections 2.3 and 3.3).

The model is the paper's second-order lag with an optional pure delay::

    G(s) = b0 exp(-s tau) / (s^2 + a1 s + a0)

from the actuator command ``u`` to the measured position ``y``. It is fitted by
nonlinear least squares in the time domain (``scipy.optimize.least_squares``,
trust-region reflective; the paper used Gauss-Newton): the model is simulated
with the recorded command exactly as the loop applies it -- command ``j`` held
over ``(t_{j-1}, t_j]`` and the position read at ``t_j`` (exact ZOH discretisation,
fractional delays by linear interpolation) -- and the squared error to the
measurement is minimised.

Fit quality is reported as the paper does (Fig. 15): the largest amplitude (dB)
and phase (degrees) difference over the band between the measured frequency
response and the fitted model's, both estimated from the same command with the
same estimator: ``H = sum(Y U*) / sum(|U|^2)`` over the FFT bins of each of 40
log-spaced frequency bands (an H1 estimate for a single sweep record).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize, signal


@dataclass(frozen=True)
class SecondOrderModel:
    """``G(s) = b0 exp(-s delay) / (s^2 + a1 s + a0)`` (SI: 1/s^2, 1/s, 1/s^2, s)."""

    b0: float
    a1: float
    a0: float
    delay: float = 0.0

    def describe(self) -> str:
        text = f'G(s) = {self.b0:.6g} / (s^2 + {self.a1:.6g} s + {self.a0:.6g})'
        if self.delay > 1e-7:
            text += f' * exp(-{1e3 * self.delay:.4g} ms s)'
        omega = math.sqrt(self.a0)
        return (f'{text}   [static gain {self.b0 / self.a0:.4g}, natural frequency {omega / (2 * math.pi):.4g} Hz, '
                f'damping ratio {self.a1 / (2 * omega):.3g}]')


@dataclass(frozen=True)
class Identification:
    """Fitted model and its quality over the band."""

    model: SecondOrderModel
    band: tuple[float, float]
    max_amplitude_error_db: float
    max_phase_error_deg: float
    nrmse: float
    frequencies: np.ndarray
    measured: np.ndarray
    fitted: np.ndarray


def simulate(model: SecondOrderModel, command: np.ndarray, rate: float) -> np.ndarray:
    """Position of the model for the command sequence, as the loop applies it."""
    dt = 1.0 / rate
    shift = model.delay * rate
    if shift > 0.0:
        index = np.arange(command.size, dtype=float) - shift
        command = np.interp(index, np.arange(command.size, dtype=float), command, left=0.0)
    numerator, denominator, _ = signal.cont2discrete(([model.b0], [1.0, model.a1, model.a0]), dt, method='zoh')[:3]
    # The ZOH model's output at sample k+1 answers the input held over [k, k+1): command j is held
    # over (t_{j-1}, t_j] and read at t_j, so the response to command j is output sample j+1.
    response = signal.lfilter(np.ravel(numerator), np.ravel(denominator), np.append(command, command[-1:]))
    return response[1:]


def band_response(command: np.ndarray, output: np.ndarray, rate: float, band: tuple[float, float],
                  bands: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """Frequency response of ``output`` to ``command`` in log-spaced bands (centre frequencies, complex H)."""
    u = np.fft.rfft(command - command.mean())
    y = np.fft.rfft(output - output.mean())
    frequency = np.fft.rfftfreq(command.size, 1.0 / rate)
    edges = np.geomspace(band[0], band[1], bands + 1)
    centres, values = [], []
    for low, high in zip(edges[:-1], edges[1:], strict=True):
        selected = (frequency >= low) & (frequency < high)
        power = np.sum(np.abs(u[selected]) ** 2)
        if not selected.any() or power == 0.0:
            continue
        centres.append(math.sqrt(low * high))
        values.append(np.sum(y[selected] * np.conj(u[selected])) / power)
    return np.array(centres), np.array(values)


#: A fit whose cost (half the sum of the squared residuals, each over the record's standard deviation)
#: is below this a sample reproduces the record to round-off: the remaining starts are not tried.
EXACT_FIT = 1e-20


def _initial_guesses(command: np.ndarray, measured: np.ndarray) -> list[np.ndarray]:
    gain = float(np.dot(measured, command) / max(np.dot(command, command), 1e-30))
    guesses = []
    for natural_hz in (15.0, 40.0, 5.0, 100.0):  # a servo's usual bandwidth first (exact fits stop early)
        for zeta in (0.3, 0.8):
            omega = 2 * math.pi * natural_hz
            guesses.append(np.array([math.log(gain * omega * omega), math.log(2 * zeta * omega),
                                     math.log(omega * omega)]))
    return guesses


def identify(command: np.ndarray, measured: np.ndarray, rate: float, *, with_delay: bool = False,
             band: tuple[float, float] = (0.1, 50.0)) -> Identification:
    """Fit ``G(s)`` (optionally with a delay) to a sweep record; see the module docstring."""
    command = np.asarray(command, dtype=float)
    measured = np.asarray(measured, dtype=float)
    if command.size != measured.size or command.size < 100:
        raise ValueError('identification needs equally long command and position records of >= 100 samples')
    scale = float(np.std(measured)) or 1.0

    def unpack(p: np.ndarray) -> SecondOrderModel:
        return SecondOrderModel(b0=math.exp(p[0]), a1=math.exp(p[1]), a0=math.exp(p[2]),
                                delay=float(p[3]) if with_delay else 0.0)

    def residual(p: np.ndarray) -> np.ndarray:
        return (simulate(unpack(p), command, rate) - measured) / scale

    best = None
    for guess in _initial_guesses(command, measured):
        start = np.append(guess, 0.0) if with_delay else guess
        lower = [-np.inf] * 3 + ([0.0] if with_delay else [])
        upper = [np.inf] * 3 + ([0.1] if with_delay else [])
        result = optimize.least_squares(residual, start, bounds=(lower, upper), method='trf', x_scale='jac',
                                        xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=400)
        if best is None or result.cost < best.cost:
            best = result
        if best.cost <= EXACT_FIT * command.size:  # the record reproduced to round-off: no start does better
            break
    assert best is not None
    model = unpack(best.x)
    fitted_output = simulate(model, command, rate)
    frequencies, measured_h = band_response(command, measured, rate, band)
    _, fitted_h = band_response(command, fitted_output, rate, band)
    amplitude_error = 20 * np.log10(np.abs(fitted_h) / np.abs(measured_h))
    phase_error = np.degrees(np.angle(fitted_h / measured_h))
    nrmse = float(np.sqrt(np.mean((fitted_output - measured) ** 2)) / np.std(measured))
    return Identification(model=model, band=band, max_amplitude_error_db=float(np.max(np.abs(amplitude_error))),
                          max_phase_error_deg=float(np.max(np.abs(phase_error))), nrmse=nrmse,
                          frequencies=frequencies, measured=measured_h, fitted=fitted_h)


def inverse_model_parameters(model: SecondOrderModel) -> dict[str, object]:
    """``transfer`` parameters that use the identified model for lag compensation."""
    parameters: dict[str, object] = {
        'compensator': 'inverse_model',
        'inverse_model.numerator': [float(model.b0)],
        'inverse_model.denominator': [1.0, float(model.a1), float(model.a0)],
    }
    if model.delay:
        parameters['polynomial.delay'] = float(model.delay)
    return parameters
