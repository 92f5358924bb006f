"""A linear structure as the numerical substructure: the model file, its checks and its modes (no rclpy).

A hybrid test partitions a structure ``M x'' + C x' + K x = f``: one member is on the rig (the
physical substructure), the rest is simulated. The model file describes the *whole* structure
and the physical substructure's share of it at the interface DOF (its mass, damping and
stiffness, which the rig supplies through the measured force ``f_P``); the numerical
substructure is the rest,

    M_N = M - m_P e e^T,   C_N = C - c_P e e^T,   K_N = K - k_P e e^T,

with ``e`` the unit vector of the interface DOF, so that numerical + physical = whole. The
paper's single-DOF test is the one-DOF case: ``M = [1]``, ``K = [1000 + 2130]`` with
``k_P = 2130`` N/m gives Table 2's numerical substructure.

File formats (SI units: kg, N s/m, N/m; DOF indices count from 0):

* YAML (``.yaml``/``.yml``): ``mass``, ``stiffness`` (lists of rows), ``damping`` (a matrix,
  or ``{modal: [zeta_1, ...]}`` (one ratio per mode, or one for all), or
  ``{rayleigh: [zeta_i, zeta_j], modes: [i, j]}``), ``interface_dof``, and optionally
  ``influence`` (ground-acceleration influence vector, default all ones), ``load`` (where the
  excitation force acts, default the interface DOF), ``physical: {mass, damping, stiffness}``
  (default zero) and ``dof_names``.
* NumPy ``.npz`` and MATLAB ``.mat`` (read with :func:`scipy.io.loadmat`): arrays under the
  same names, or MATLAB's ``M``, ``C``, ``K`` and ``zetas`` (modal ratios, as the RTHS
  benchmark's building cases ship them); ``rayleigh`` and ``rayleigh_modes`` for Rayleigh
  damping, ``physical`` as ``[m_P, c_P, k_P]``.

Modal damping is built on the whole structure's undamped modes (mass-normalised ``Phi``):
``C = M Phi diag(2 zeta_i w_i) Phi^T M``. Rayleigh damping ``C = alpha M + beta K`` matches
``zeta = alpha / (2 w) + beta w / 2`` at the two modes named. Modal frequencies and damping
ratios of any ``C`` (proportional or not) are read from the eigenvalues of the state matrix.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rtht_common.errors import ConfigError

#: Names a file may use for each field (the first is ours; the others are MATLAB's usual ones).
_ALIASES: dict[str, tuple[str, ...]] = {
    'mass': ('mass', 'M'), 'stiffness': ('stiffness', 'K'), 'damping': ('damping', 'C'),
    'damping_ratios': ('damping_ratios', 'zetas', 'zeta'), 'rayleigh': ('rayleigh',),
    'rayleigh_modes': ('rayleigh_modes',), 'interface_dof': ('interface_dof',), 'influence': ('influence',),
    'load': ('load',), 'physical': ('physical',), 'dof_names': ('dof_names',),
}
_SYMMETRY = 1e-9  # relative asymmetry tolerated in M and K


class ModelError(ConfigError):
    """A model file that cannot describe a structure (one line: the file and what is wrong).

    ``field_path``: where in the file's fields the wrong value is (``('mass', 1, 2)``: row 2,
    column 3 of the mass matrix), for :func:`load_model` to name its line in a YAML file.
    """

    def __init__(self, message: str, *, field_path: tuple[str | int, ...] = ()) -> None:
        super().__init__(message)
        self.field_path = field_path


def _is_number(item: Any) -> bool:
    return isinstance(item, (int, float, np.integer, np.floating)) and not isinstance(item, (bool, np.bool_))


def _check_numbers(source: str, name: str, raw: Any, *, rows: bool) -> None:
    """A list (of rows, ``rows``) from a text file: every item a number, every row as long as a square
    matrix needs; one :class:`ModelError` naming the row and column otherwise. Arrays (``.npz``,
    ``.mat``) and scalars pass: numpy checks them."""
    if not isinstance(raw, (list, tuple)):
        return
    if rows and raw and all(isinstance(row, (list, tuple)) for row in raw):
        lengths = {len(row) for row in raw}
        for i, row in enumerate(raw):
            if len(lengths) > 1 and len(row) != len(raw):
                raise ModelError(f'{source}: {name} row {i + 1} has {len(row)} numbers; {len(raw)} rows make a '
                                 f'{len(raw)}x{len(raw)} matrix, so each row needs {len(raw)}',
                                 field_path=(name, i))
            for j, item in enumerate(row):
                if not _is_number(item):
                    raise ModelError(f'{source}: {name} row {i + 1}, column {j + 1}: {item!r} is not a number',
                                     field_path=(name, i, j))
        return
    for i, item in enumerate(raw):
        if not _is_number(item):
            what = 'a row' if rows and isinstance(item, (list, tuple)) else repr(item)
            raise ModelError(f'{source}: {name} must be numbers: item {i + 1} is {what}'
                             + (' (write every row of a matrix as a list, or none)' if what == 'a row' else ''),
                             field_path=(name, i))


@dataclass(frozen=True)
class PhysicalShare:
    """The physical substructure's mass (kg), damping (N s/m) and stiffness (N/m) at the interface DOF."""

    mass: float = 0.0
    damping: float = 0.0
    stiffness: float = 0.0


@dataclass(frozen=True)
class Modes:
    """Natural frequencies (Hz, ascending) and modal damping ratios of a ``M, C, K`` system."""

    frequencies: np.ndarray
    ratios: np.ndarray

    def describe(self) -> str:
        return ', '.join(f'{f:.4g} Hz ({100 * z:.3g} %)' for f, z in zip(self.frequencies, self.ratios, strict=True))


@dataclass(frozen=True)
class StructureModel:
    """The whole structure, where the rig acts on it, and the physical substructure's share there."""

    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    interface: int
    influence: np.ndarray
    load: np.ndarray
    share: PhysicalShare = field(default_factory=PhysicalShare)
    damping_source: str = 'matrix'
    dof_names: tuple[str, ...] = ()
    source: str = '<model>'

    @property
    def size(self) -> int:
        return int(self.mass.shape[0])

    def numerical(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``M_N, C_N, K_N``: the whole structure less the physical share at the interface DOF."""
        i = self.interface
        m, c, k = self.mass.copy(), self.damping.copy(), self.stiffness.copy()
        m[i, i] -= self.share.mass
        c[i, i] -= self.share.damping
        k[i, i] -= self.share.stiffness
        return m, c, k

    def modes(self, *, numerical: bool = False) -> Modes:
        """Modes of the whole structure, or (``numerical``) of the numerical substructure alone."""
        m, c, k = self.numerical() if numerical else (self.mass, self.damping, self.stiffness)
        return modes_of(m, c, k)

    def describe(self) -> str:
        """The lines a node logs at start."""
        names = self.dof_names[self.interface] if self.dof_names else f'DOF {self.interface}'
        return (f'{self.source}: {self.size} DOF, interface {names}, damping {self.damping_source}; '
                f'physical share m_P {self.share.mass:g} kg, c_P {self.share.damping:g} N s/m, '
                f'k_P {self.share.stiffness:g} N/m\n'
                f'  whole structure modes: {self.modes().describe()}\n'
                f'  numerical substructure modes: {self.modes(numerical=True).describe()}')


def _generalized_eigh(stiffness: np.ndarray, mass: np.ndarray, **options: Any) -> Any:
    """``K phi = w^2 M phi`` (scipy's generalized ``eigh``). scipy is imported here, not at the top: a
    node process that runs a single-DOF test does not pay its half-second import at start-up."""
    from scipy import linalg

    return linalg.eigh(stiffness, mass, **options)


def modes_of(mass: np.ndarray, damping: np.ndarray, stiffness: np.ndarray) -> Modes:
    """Frequencies and damping ratios from the eigenvalues ``-zeta w +- j w sqrt(1 - zeta^2)`` of the state
    matrix (any damping); a rigid-body or overdamped pair shows as its real roots' magnitude and ratio >= 1."""
    n = mass.shape[0]
    inverse = np.linalg.inv(mass)
    state = np.block([[np.zeros((n, n)), np.eye(n)], [-inverse @ stiffness, -inverse @ damping]])
    roots = np.linalg.eigvals(state)
    upper = sorted((r for r in roots if r.imag > 1e-12 * max(1.0, abs(r))), key=abs)
    if len(upper) < n:  # overdamped or rigid modes: fall back on the undamped frequencies
        omega = np.sqrt(np.clip(_generalized_eigh(stiffness, mass, eigvals_only=True), 0.0, None))
        return Modes(frequencies=omega / (2 * math.pi), ratios=np.full(n, math.nan))
    omega = np.array([abs(r) for r in upper])
    ratios = np.array([-r.real / abs(r) for r in upper])
    return Modes(frequencies=omega / (2 * math.pi), ratios=ratios)


def modal_damping(mass: np.ndarray, stiffness: np.ndarray, ratios: Sequence[float] | np.ndarray) -> np.ndarray:
    """``C = M Phi diag(2 zeta_i w_i) Phi^T M`` on the undamped modes (``Phi^T M Phi = I``)."""
    eigenvalues, shapes = _generalized_eigh(stiffness, mass)
    omega = np.sqrt(np.clip(eigenvalues, 0.0, None))
    zeta = np.asarray(ratios, dtype=float)
    if zeta.size == 1:
        zeta = np.full(omega.size, float(zeta[0]))
    middle = np.diag(2.0 * zeta * omega)
    c = mass @ shapes @ middle @ shapes.T @ mass
    return 0.5 * (c + c.T)


def rayleigh_damping(mass: np.ndarray, stiffness: np.ndarray, ratios: Sequence[float] | np.ndarray,
                     modes: Sequence[int]) -> np.ndarray:
    """``C = alpha M + beta K`` with ``zeta_i = alpha / (2 w_i) + beta w_i / 2`` at the two modes named."""
    omega = np.sqrt(np.clip(_generalized_eigh(stiffness, mass, eigvals_only=True), 0.0, None))
    wi, wj = omega[modes[0]], omega[modes[1]]
    system = np.array([[1.0 / (2.0 * wi), wi / 2.0], [1.0 / (2.0 * wj), wj / 2.0]])
    alpha, beta = np.linalg.solve(system, np.asarray(ratios, dtype=float))
    return alpha * mass + beta * stiffness


def _matrix(source: str, name: str, raw: Any) -> np.ndarray:
    _check_numbers(source, name, raw, rows=True)
    try:
        array = np.array(raw, dtype=float)
    except (TypeError, ValueError) as error:
        raise ModelError(f'{source}: {name} is not a matrix of numbers ({error})') from None
    if array.ndim == 0:
        array = array.reshape(1, 1)
    if array.ndim != 2 or array.shape[0] != array.shape[1]:
        raise ModelError(f'{source}: {name} must be a square matrix, got shape {array.shape}')
    if not np.all(np.isfinite(array)):
        raise ModelError(f'{source}: {name} has a value that is not finite')
    return array


def _vector(source: str, name: str, raw: Any, size: int) -> np.ndarray:
    _check_numbers(source, name, raw, rows=False)
    try:
        array = np.array(raw, dtype=float).reshape(-1)
    except (TypeError, ValueError) as error:
        raise ModelError(f'{source}: {name} is not a vector of numbers ({error})') from None
    if array.size != size:
        raise ModelError(f'{source}: {name} has {array.size} entries; the model has {size} DOF')
    if not np.all(np.isfinite(array)):
        raise ModelError(f'{source}: {name} has a value that is not finite')
    return array


def _numbers(source: str, name: str, raw: Any) -> np.ndarray:
    """``raw`` as a flat array of floats, or one :class:`ModelError` line."""
    _check_numbers(source, name, raw, rows=False)
    try:
        return np.array(raw, dtype=float).reshape(-1)
    except (TypeError, ValueError) as error:
        raise ModelError(f'{source}: {name} must be numbers, got {raw!r} ({error})') from None


def _symmetric(source: str, name: str, matrix: np.ndarray) -> None:
    scale = max(float(np.max(np.abs(matrix))), 1e-300)
    if float(np.max(np.abs(matrix - matrix.T))) > _SYMMETRY * scale:
        raise ModelError(f'{source}: {name} must be symmetric')


def _definite(source: str, name: str, matrix: np.ndarray, *, strict: bool) -> None:
    eigenvalues = np.linalg.eigvalsh(0.5 * (matrix + matrix.T))
    floor = -1e-9 * max(float(np.max(np.abs(eigenvalues))), 1e-300)
    if strict and not float(eigenvalues[0]) > 0.0:
        raise ModelError(f'{source}: {name} must be positive definite (smallest eigenvalue {eigenvalues[0]:.6g})')
    if not strict and float(eigenvalues[0]) < floor:
        raise ModelError(f'{source}: {name} must be positive semi-definite '
                         f'(smallest eigenvalue {eigenvalues[0]:.6g})')


def _get(fields: Mapping[str, Any], name: str) -> Any:
    for alias in _ALIASES[name]:
        if alias in fields:
            return fields[alias]
    return None


def _scalar(source: str, name: str, raw: Any) -> float:
    try:
        value = float(np.asarray(raw, dtype=float).reshape(-1)[0]) if np.size(raw) == 1 else math.nan
    except (TypeError, ValueError):
        value = math.nan
    if not math.isfinite(value):
        raise ModelError(f'{source}: {name} must be one finite number, got {raw!r}')
    return value


def _damping(source: str, fields: Mapping[str, Any], mass: np.ndarray,
             stiffness: np.ndarray) -> tuple[np.ndarray, str]:
    raw = _get(fields, 'damping')
    ratios, rayleigh = _get(fields, 'damping_ratios'), _get(fields, 'rayleigh')
    if isinstance(raw, Mapping):
        if 'modal' in raw:
            ratios = raw['modal']
        elif 'rayleigh' in raw:
            rayleigh = raw['rayleigh']
            fields = {**fields, 'rayleigh_modes': raw.get('modes', [0, 1])}
        else:
            raise ModelError(f'{source}: damping must be a matrix, {{modal: [...]}} or {{rayleigh: [...], '
                             f'modes: [i, j]}}; got keys {sorted(raw)}')
        raw = None
    n = mass.shape[0]
    if raw is not None:
        damping = _matrix(source, 'damping', raw)
        if damping.shape != mass.shape:
            raise ModelError(f'{source}: damping is {damping.shape[0]}x{damping.shape[1]}; mass is {n}x{n}')
        _symmetric(source, 'damping', damping)
        _definite(source, 'damping', damping, strict=False)
        return damping, 'matrix'
    if ratios is not None:
        zeta = _numbers(source, 'modal damping', ratios)
        if zeta.size not in (1, n) or not np.all(np.isfinite(zeta)) or np.any(zeta < 0.0):
            raise ModelError(f'{source}: modal damping needs one ratio >= 0 per mode ({n}) or one for all, '
                             f'got {zeta.tolist()}')
        return modal_damping(mass, stiffness, zeta), 'modal ' + ', '.join(f'{z:g}' for z in zeta)
    if rayleigh is not None:
        zeta = _numbers(source, 'Rayleigh damping', rayleigh)
        raw_modes = _get(fields, 'rayleigh_modes')
        numbers = _numbers(source, 'Rayleigh modes', [0, 1] if raw_modes is None else raw_modes)
        if not np.all(numbers == np.round(numbers)):
            raise ModelError(f'{source}: Rayleigh modes must be integers, got {numbers.tolist()}')
        modes = [int(m) for m in numbers]
        if zeta.size != 2 or len(modes) != 2 or not np.all(np.isfinite(zeta)) or np.any(zeta < 0.0):
            raise ModelError(f'{source}: Rayleigh damping needs two ratios >= 0 and two modes, got {zeta.tolist()}')
        if not all(0 <= m < n for m in modes) or modes[0] == modes[1]:
            raise ModelError(f'{source}: Rayleigh modes {modes} must be two different modes of 0..{n - 1}')
        return rayleigh_damping(mass, stiffness, zeta, modes), f'Rayleigh {zeta[0]:g}, {zeta[1]:g} at modes {modes}'
    return np.zeros_like(mass), 'none'


def build_model(fields: Mapping[str, Any], *, source: str = '<model>') -> StructureModel:
    """Check the fields of a model file and build the model (each refusal one :class:`ModelError` line)."""
    raw_mass, raw_stiffness = _get(fields, 'mass'), _get(fields, 'stiffness')
    if raw_mass is None or raw_stiffness is None:
        raise ModelError(f'{source}: a model needs mass and stiffness matrices (found {sorted(fields)})')
    mass = _matrix(source, 'mass', raw_mass)
    stiffness = _matrix(source, 'stiffness', raw_stiffness)
    n = mass.shape[0]
    if stiffness.shape != mass.shape:
        raise ModelError(f'{source}: stiffness is {stiffness.shape[0]}x{stiffness.shape[1]}; mass is {n}x{n}')
    _symmetric(source, 'mass', mass)
    _symmetric(source, 'stiffness', stiffness)
    _definite(source, 'mass', mass, strict=True)
    _definite(source, 'stiffness', stiffness, strict=False)
    damping, described = _damping(source, fields, mass, stiffness)
    raw_interface = _get(fields, 'interface_dof')
    if raw_interface is None:
        raise ModelError(f'{source}: interface_dof (the DOF the rig acts on, counting from 0) is missing')
    interface_value = _scalar(source, 'interface_dof', raw_interface)
    if interface_value != int(interface_value) or not 0 <= int(interface_value) < n:
        raise ModelError(f'{source}: interface_dof must be an integer in 0..{n - 1}, got {raw_interface!r}')
    interface = int(interface_value)
    influence_raw, load_raw = _get(fields, 'influence'), _get(fields, 'load')
    influence = np.ones(n) if influence_raw is None else _vector(source, 'influence', influence_raw, n)
    load = np.eye(n)[interface] if load_raw is None else _vector(source, 'load', load_raw, n)
    share = _share(source, _get(fields, 'physical'))
    names_raw = _get(fields, 'dof_names')
    names = () if names_raw is None else tuple(str(v).strip() for v in np.array(names_raw).reshape(-1))
    if names and len(names) != n:
        raise ModelError(f'{source}: dof_names has {len(names)} names; the model has {n} DOF')
    model = StructureModel(mass=mass, damping=damping, stiffness=stiffness, interface=interface, influence=influence,
                           load=load, share=share, damping_source=described, dof_names=names, source=source)
    m_n, c_n, k_n = model.numerical()
    _definite(source, 'mass less the physical share (M_N)', m_n, strict=True)
    _definite(source, 'damping less the physical share (C_N)', c_n, strict=False)
    _definite(source, 'stiffness less the physical share (K_N)', k_n, strict=False)
    return model


def _share(source: str, raw: Any) -> PhysicalShare:
    if raw is None:
        return PhysicalShare()
    if isinstance(raw, Mapping):
        unknown = sorted(set(raw) - {'mass', 'damping', 'stiffness'})
        if unknown:
            raise ModelError(f'{source}: physical takes mass, damping and stiffness; unknown {unknown}')
        values = [raw.get(name, 0.0) for name in ('mass', 'damping', 'stiffness')]
    else:
        values = list(_numbers(source, 'physical', raw))
        if len(values) != 3:
            raise ModelError(f'{source}: physical must be [m_P, c_P, k_P], got {len(values)} values')
    numbers = [_scalar(source, f'physical.{name}', v) for name, v in zip(('mass', 'damping', 'stiffness'), values,
                                                                          strict=True)]
    if any(v < 0.0 for v in numbers):
        raise ModelError(f'{source}: the physical share must be >= 0, got {numbers}')
    return PhysicalShare(*numbers)


def load_model(path: str | Path) -> StructureModel:
    """Read and check a model file (YAML, ``.npz`` or ``.mat``; see the module docstring)."""
    file = Path(path)
    source = str(file)
    if not file.is_file():
        raise ModelError(f'{source}: model file not found')
    suffix = file.suffix.lower()
    if suffix in ('.yaml', '.yml'):
        import yaml

        from rtht_common.yaml_text import load as load_yaml

        text = file.read_text()
        try:
            document = load_yaml(text)  # 1e3, 1.4e6 are numbers, as in a params file
        except yaml.YAMLError as error:
            from rtht_common.errors import yaml_error_text

            raise ModelError(f'{source}: not valid YAML: {yaml_error_text(error)}') from None
        if not isinstance(document, Mapping):
            raise ModelError(f'{source}: a model file is a mapping of mass, stiffness, damping, interface_dof, ...')
        try:
            return build_model(dict(document), source=source)
        except ModelError as error:
            raise _with_line(error, source, text, document) from None
    elif suffix == '.npz':
        try:
            with np.load(file, allow_pickle=False) as archive:
                fields: dict[str, Any] = {name: archive[name] for name in archive.files}
        except (OSError, ValueError) as error:
            raise ModelError(f'{source}: not a readable .npz ({error})') from None
    elif suffix == '.mat':
        from scipy import io

        try:
            contents = io.loadmat(str(file))
        except (OSError, ValueError, NotImplementedError) as error:
            raise ModelError(f'{source}: not a readable MATLAB file ({error})') from None
        fields = {name: value for name, value in contents.items() if not name.startswith('__')}
    else:
        raise ModelError(f'{source}: unknown model format {suffix!r} (use .yaml, .npz or .mat)')
    return build_model(fields, source=source)


def _with_line(error: ModelError, source: str, text: str, document: Mapping[str, Any]) -> ModelError:
    """``error`` with the line of the value it names (``file:line: ...``) when it names one."""
    from rtht_common.yaml_text import line_of

    if not error.field_path:
        return error
    name, *rest = error.field_path
    key = next((alias for alias in _ALIASES.get(str(name), (str(name),)) if alias in document), None)
    if key is None:  # a value inside another field (damping's modes): that field's own check names it
        return error
    line = line_of(text, [key, *rest])
    message = str(error)
    if line is None or not message.startswith(f'{source}: '):
        return error
    return ModelError(f'{source}:{line}: ' + message[len(source) + 2:], field_path=error.field_path)


def single_dof(*, mass: float, damping: float, stiffness: float) -> StructureModel:
    """Today's numerical substructure as a one-DOF model (no physical share)."""
    return StructureModel(mass=np.array([[mass]]), damping=np.array([[damping]]), stiffness=np.array([[stiffness]]),
                          interface=0, influence=np.ones(1), load=np.ones(1), source='numerical.mass/damping/stiffness')
