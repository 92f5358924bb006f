"""Figure plumbing shared by the commands: a headless pyplot, Bode lines, saving."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the non-interactive Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt


def bode(amplitude_axis: Any, phase_axis: Any, frequency: np.ndarray, response: np.ndarray, *args: Any,
         **kwargs: Any) -> None:
    """Amplitude (dB) and unwrapped phase (degrees) of a complex response on log-frequency axes."""
    amplitude_axis.semilogx(frequency, 20 * np.log10(np.abs(response)), *args, **kwargs)
    kwargs.pop('label', None)
    phase_axis.semilogx(frequency, np.degrees(np.unwrap(np.angle(response))), *args, **kwargs)


def save(figure: Any, axes: Iterable[Any], path: Path | str, *, dpi: int = 110) -> None:
    """Grid the axes, lay out, write ``path`` and free the figure."""
    for axis in axes:
        axis.grid(True, which='both', alpha=0.3)
    figure.tight_layout()
    figure.savefig(path, dpi=dpi)
    pyplot().close(figure)
