"""Ground-motion records for ``excitation.type: ground_motion`` (no rclpy).

A record is a time series of ground acceleration ``a_g`` read from a file:

* PEER NGA ``.AT2``: four header lines, the fourth giving ``NPTS`` and ``DT``; then the
  accelerations in g, several per line (the format's unit: ``excitation.record_units`` must
  be ``g``).
* MATLAB ``.mat``: one two-row or two-column array (time, acceleration), as the RTHS
  benchmark ships El Centro (``ElCentroAccel``, 2 x 2060), or the vectors ``time`` and
  ``acceleration``.
* Text (``.csv``, ``.txt``, ``.dat``): two columns, time (s) and acceleration; ``#`` comments,
  comma or white space between columns.

The acceleration is in ``excitation.record_units`` (``g`` = 9.80665 m/s^2, or ``m/s^2``) and is
multiplied by ``excitation.scale``. ``excitation.trailing_zeros`` seconds of rest follow the
record (the free vibration after the shaking). The loop samples it at ``t_j = j / rate`` by
linear interpolation between record points, which is the record's own assumption (piecewise
linear acceleration) when the loop is faster than the record, as it is at 1 kHz for records
at 50-200 Hz; a record sampled faster than the loop is sampled, not filtered (say so in the
log: :attr:`GroundRecord.undersampled`). A record plus trailing zeros shorter than the test
is refused, as are missing or empty files, wrong columns, time that does not increase and
values that are not finite: each one line.
"""

from __future__ import annotations

import math
import re
from bisect import bisect_right
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from rtht_common.errors import ConfigError

G = 9.80665  # standard gravity (m/s^2)
UNITS = ('g', 'm/s^2')


class RecordError(ConfigError):
    """A ground-motion record that cannot drive a test (one line: the file and what is wrong)."""


@dataclass(frozen=True)
class GroundRecord:
    """A ground acceleration record in m/s^2 (scaled), sampled at the loop rate on demand."""

    times: np.ndarray
    acceleration: np.ndarray
    source: str = '<record>'
    trailing_zeros: float = 0.0

    @property
    def end(self) -> float:
        """Last time the record covers, trailing zeros included (s)."""
        return float(self.times[-1]) + self.trailing_zeros

    @property
    def undersampled(self) -> bool:
        """Whether any record step is shorter than a millisecond loop would resolve (see the module docstring)."""
        return bool(np.min(np.diff(self.times)) < 1e-3) if self.times.size > 1 else False

    @cached_property
    def _points(self) -> tuple[list[float], list[float]]:
        return self.times.tolist(), self.acceleration.tolist()

    def at(self, t: float) -> float:
        """``a_g(t)`` (m/s^2): linear between points, zero after the record (and before it starts).

        The arithmetic of ``numpy.interp`` on one point (the interval by bisection, a record point
        itself where ``t`` falls on one, else ``slope (t - t_j) + a_j``), in Python floats: the same
        value to the last bit (a test checks it) at a tenth of the cost of the call, which the loop
        makes twice a step. It relies on what :func:`load_record` checks: times that increase and
        finite values."""
        times, values = self._points
        if t > times[-1] or t < times[0]:
            return 0.0
        j = bisect_right(times, t) - 1
        if j == len(times) - 1 or times[j] == t:
            return values[j]
        slope = (values[j + 1] - values[j]) / (times[j + 1] - times[j])
        return slope * (t - times[j]) + values[j]

    def sampled(self, rate: float, steps: int) -> np.ndarray:
        """``a_g(j / rate)`` for ``j = 0 .. steps - 1``."""
        t = np.arange(steps) / rate
        values = np.interp(t, self.times, self.acceleration)
        values[(t > self.times[-1]) | (t < self.times[0])] = 0.0
        return values

    def describe(self) -> str:
        peak = float(np.max(np.abs(self.acceleration)))
        return (f'{self.source}: {self.times.size} points over {self.times[-1] - self.times[0]:g} s '
                f'(+{self.trailing_zeros:g} s of zeros), peak {peak:.4g} m/s^2 ({peak / G:.3g} g)')


def _at2(file: Path) -> tuple[np.ndarray, np.ndarray]:
    lines = file.read_text(errors='replace').splitlines()
    if len(lines) < 5:
        raise RecordError(f'{file}: a PEER .AT2 record has four header lines and then values; got {len(lines)} lines')
    header = lines[3].upper()
    npts = re.search(r'NPTS\s*=\s*([0-9]+)', header)
    dt = re.search(r'DT\s*=\s*([0-9.Ee+-]+)', header)
    if npts is None or dt is None:
        raise RecordError(f'{file}: the fourth header line must give NPTS= and DT=, got {lines[3].strip()!r}')
    try:
        values = np.array([float(v) for line in lines[4:] for v in line.replace(',', ' ').split()])
        step = float(dt.group(1))
    except ValueError as error:
        raise RecordError(f'{file}: a value is not a number ({error})') from None
    count = int(npts.group(1))
    if values.size != count:
        raise RecordError(f'{file}: the header says NPTS={count} but the file holds {values.size} values')
    if not step > 0.0:
        raise RecordError(f'{file}: DT must be > 0, got {step:g}')
    return np.arange(count) * step, values


def _mat(file: Path) -> tuple[np.ndarray, np.ndarray]:
    from scipy import io

    try:
        contents = {k: v for k, v in io.loadmat(str(file)).items() if not k.startswith('__')}
    except (OSError, ValueError, NotImplementedError) as error:
        raise RecordError(f'{file}: not a readable MATLAB file ({error})') from None
    if 'time' in contents and 'acceleration' in contents:
        return np.asarray(contents['time'], dtype=float).reshape(-1), np.asarray(contents['acceleration'],
                                                                                 dtype=float).reshape(-1)
    pairs = [np.asarray(v, dtype=float) for v in contents.values()
             if isinstance(v, np.ndarray) and v.dtype.kind in 'fiu' and v.ndim == 2 and 2 in v.shape]
    if len(pairs) != 1:
        raise RecordError(f'{file}: expected one two-row (time, acceleration) array or the vectors time and '
                          f'acceleration; found {sorted(contents)}')
    array = pairs[0] if pairs[0].shape[0] == 2 and pairs[0].shape[1] != 2 else pairs[0].T
    return array[0].reshape(-1), array[1].reshape(-1)


def _text(file: Path) -> tuple[np.ndarray, np.ndarray]:
    rows = []
    for number, line in enumerate(file.read_text(errors='replace').splitlines(), start=1):
        text = line.split('#', 1)[0].strip()
        if not text:
            continue
        cells = text.replace(',', ' ').split()
        if len(cells) != 2:
            raise RecordError(f'{file}: line {number} has {len(cells)} columns; a record has two (time, acceleration)')
        try:
            rows.append((float(cells[0]), float(cells[1])))
        except ValueError:
            raise RecordError(f'{file}: line {number} is not two numbers: {line.strip()!r}') from None
    if not rows:
        raise RecordError(f'{file}: the record is empty')
    array = np.array(rows)
    return array[:, 0], array[:, 1]


def load_record(path: str | Path, *, units: str = 'g', scale: float = 1.0, trailing_zeros: float = 0.0,
                duration: float | None = None) -> GroundRecord:
    """Read, check, convert and scale a record (see the module docstring); ``duration``: the test's, which the
    record and its trailing zeros must cover."""
    file = Path(path)
    if not str(path):
        raise RecordError('excitation.record: a ground_motion excitation needs a record file')
    if not file.is_file():
        raise RecordError(f'{file}: record file not found')
    if file.stat().st_size == 0:
        raise RecordError(f'{file}: the record is empty')
    if units not in UNITS:
        raise RecordError(f'{file}: excitation.record_units must be one of {", ".join(UNITS)}, got {units!r}')
    if not (math.isfinite(scale) and math.isfinite(trailing_zeros) and trailing_zeros >= 0.0):
        raise RecordError(f'{file}: excitation.scale must be finite and excitation.trailing_zeros >= 0')
    suffix = file.suffix.lower()
    if suffix == '.at2':
        if units != 'g':
            raise RecordError(f'{file}: a PEER .AT2 record is in g; set excitation.record_units to g')
        times, values = _at2(file)
    elif suffix == '.mat':
        times, values = _mat(file)
    else:
        times, values = _text(file)
    if times.size < 2 or times.size != values.size:
        raise RecordError(f'{file}: a record needs at least two points of time and acceleration, '
                          f'got {times.size} and {values.size}')
    if not (np.all(np.isfinite(times)) and np.all(np.isfinite(values))):
        bad = int(np.nonzero(~(np.isfinite(times) & np.isfinite(values)))[0][0])
        raise RecordError(f'{file}: point {bad} is not finite')
    if not np.all(np.diff(times) > 0.0):
        bad = int(np.nonzero(np.diff(times) <= 0.0)[0][0]) + 1
        raise RecordError(f'{file}: time must increase; point {bad} is at {times[bad]:g} s after {times[bad - 1]:g} s')
    record = GroundRecord(times=times, acceleration=values * (G if units == 'g' else 1.0) * scale, source=str(file),
                          trailing_zeros=float(trailing_zeros))
    if duration is not None and record.end + 1e-12 < duration:
        raise RecordError(f'{file}: the record ends at {times[-1]:g} s (+{trailing_zeros:g} s of zeros), before the '
                          f'test ({duration:g} s); add excitation.trailing_zeros or shorten numerical.duration')
    return record


def record_of(values: Any) -> GroundRecord:
    """The record of resolved ``numerical`` parameters."""
    return load_record(str(values['excitation.record']), units=str(values['excitation.record_units']),
                       scale=float(values['excitation.scale']),
                       trailing_zeros=float(values['excitation.trailing_zeros']), duration=float(values['duration']))
