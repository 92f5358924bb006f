"""Small signal-analysis helpers shared by the commands and the tests (numpy only)."""

from __future__ import annotations

import math

import numpy as np


def sine_fit(signal: np.ndarray, frequency: float, rate: float, start: int = 0) -> tuple[float, float]:
    """Amplitude and phase (rad) of the ``frequency`` component, by least squares on ``sin``/``cos``."""
    t = (np.arange(signal.size) + start) / rate
    basis = np.column_stack([np.sin(2 * np.pi * frequency * t), np.cos(2 * np.pi * frequency * t), np.ones_like(t)])
    (a, b, _), *_ = np.linalg.lstsq(basis, signal, rcond=None)
    return float(math.hypot(a, b)), float(math.atan2(b, a))


def phase_lag_deg(reference: np.ndarray, response: np.ndarray, frequency: float, rate: float) -> float:
    """Phase lag (degrees, positive = behind) of ``response`` against ``reference`` at ``frequency``."""
    _, phase_reference = sine_fit(reference, frequency, rate)
    _, phase_response = sine_fit(response, frequency, rate)
    lag = math.degrees(phase_reference - phase_response)
    return (lag + 180.0) % 360.0 - 180.0
