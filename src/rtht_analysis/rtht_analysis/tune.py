"""``rtht tune``: the passivity gain ``b`` from the user's weights, by reference runs (no rclpy).

The paper leaves ``b`` to trial and error (section 5.1: gains above about 1 kN s/(J m) distort,
Fig. 14). This module chooses it: it runs the in-process reference loop (equal to the node graph
sample for sample) over candidate gains and returns the ``b`` minimising::

    cost(b) = max over the corners c of  w_s S_c(b) + w_d D_c(b)

Stability ``S`` is the energy the transfer system adds, normalised by the energy the specimen
holds in the emulated test (paper section 3.2, a perfect transfer system)::

    S = max_t delta_e(t)^+ / max_t E_spec(t),   E_spec(t) = int_0^t f_P(x_e) x_e' dt

(``delta_e = e_P - e_N``, paper section 2.1; ``x_e`` the emulated system's displacement and
``f_P`` the specimen's law; the work along the sampled path by the trapezoidal rule). Distortion
``D`` is the tracking error of ``x_P`` against the emulated system, its normalised RMS
``std(x_P - x_e) / std(x_e)`` over the test, plus for a sine drive the harmonic distortion the
loop adds, ``|THD(x_P) - THD(x_e)|`` at the drive frequency over the second half (the cubic
spring's own harmonics are the structure's, not distortion), and for a step plus the relative error
of its 2 % settling time, ``|T_s(x_P) - T_s(x_e)| / T_s(x_e)`` (the RMS error alone is least where
the friction's offset is smallest, a gain that settles a third slower than the best: measured on
the Fig. 13 step).

Robustness: the cost of a gain is its worst over the rig's uncertainty corners (by default the
8 corners of three groups moved together by +-10 %: both friction levels, the servo's ``kp`` and
``kv``, the specimen's ``k1`` and ``k3``); a gain that aborts at any corner evaluated is refused
(cost infinite). Stability is taken to grow with ``b`` (more damping): the smallest stable gain
is bisected between the grid's last unstable and first stable gains, at the corner that is hardest
to stabilise, then confirmed at every corner. Stable means the run finishes: no interlock (the
rig's stroke, velocity and force limits, ``limits.delta_e``, ``limits.damper_rate``) ends it.

Search: a coarse log grid over the range (one gain a decade) at the first corner; the grid's
robust best by branch and bound (a gain's cost at one corner bounds its worst from below: gains
are run at every corner from the lowest bound up until no other can beat the best); then the
bracket around it is refined by log grids of four interior gains, each at the *active* corners
only (those within 2 % of the worst at the best and its neighbours, at most three: the cost there
is what the worst corner says), until the bracket is narrower than ``tolerance`` (1.5 in b: the
cost is flat there) or a level gains less than 0.5 %. The choice is then run at every corner; if
another corner turns out worst it joins the active ones and the refinement starts again from the
grid's bracket. The runs of a level go to a process pool
(``workers``), and the emulated test of each corner is computed once.
"""

from __future__ import annotations

import functools
import itertools
import json
import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rtht_analysis.graph import LOOP_NODES, GraphConfig, resolve_graph
from rtht_common.errors import ConfigError

#: The default range of ``b`` (N s/(J m)).
DEFAULT_RANGE = (0.1, 10000.0)
#: Relative width at which a bracket is refined no further (b ratio; the cost is flat within it near a minimum).
TOLERANCE = 1.5
#: A refinement level that lowers the best cost by less than this fraction is the last.
LEVEL_GAIN = 5e-3
#: Ratio to which the smallest stable gain is bisected.
BOUNDARY_TOLERANCE = 1.02
#: A corner within this fraction of the worst cost joins the active corners.
ACTIVE_MARGIN = 0.02
#: At most this many active corners (the verification at every corner adds any that turns out worst).
ACTIVE_MAX = 3


@dataclass(frozen=True)
class Weights:
    """``w_s`` (stability) and ``w_d`` (distortion): finite, >= 0, not both zero."""

    stability: float = 1.0
    distortion: float = 1.0

    def __post_init__(self) -> None:
        for name, value in (('stability', self.stability), ('distortion', self.distortion)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ConfigError(f'weight {name} must be a finite number, got {value!r}')
            if value < 0.0:
                raise ConfigError(f'weight {name} must be >= 0, got {value!r}')
        if self.stability == 0.0 and self.distortion == 0.0:
            raise ConfigError('the weights are both zero: give at least one a positive value (--weights W_S W_D)')

    def cost(self, stability: float, distortion: float) -> float:
        return self.stability * stability + self.distortion * distortion


@dataclass(frozen=True)
class Group:
    """Parameters (``node.param``) moved together by ``+-spread`` (a fraction) at the corners."""

    name: str
    parameters: tuple[str, ...]
    spread: float


#: The issue's default uncertainty: friction levels, servo gains, specimen stiffnesses, each +-10 %.
DEFAULT_GROUPS = (
    Group('friction', ('rig_sim.friction.coulomb', 'rig_sim.friction.static'), 0.1),
    Group('servo', ('rig_sim.actuator.kp', 'rig_sim.actuator.kv'), 0.1),
    Group('specimen', ('rig_sim.specimen.stiffness', 'rig_sim.specimen.cubic_stiffness'), 0.1),
)


@dataclass(frozen=True)
class Corner:
    """One uncertainty corner: a name and the factor of each parameter (``node.param``)."""

    name: str
    factors: tuple[tuple[str, float], ...] = ()


def corners_of(groups: Sequence[Group]) -> list[Corner]:
    """Every corner of ``groups`` (``2^len(groups)``; the nominal alone for none)."""
    if not groups:
        return [Corner('nominal')]
    corners = []
    for signs in itertools.product((1, -1), repeat=len(groups)):
        name = ' '.join(f'{group.name}{"+" if sign > 0 else "-"}{100 * group.spread:g}%'
                        for group, sign in zip(groups, signs, strict=True))
        factors = tuple((parameter, 1.0 + sign * group.spread)
                        for group, sign in zip(groups, signs, strict=True) for parameter in group.parameters)
        corners.append(Corner(name, factors))
    return corners


def read_groups(text: str, *, source: str = 'corners file') -> list[Group]:
    """The uncertainty groups of a corners file (YAML)::

        friction:                       # a group: parameters moved together
          parameters: [rig_sim.friction.coulomb, rig_sim.friction.static]
          spread: 0.1                   # +-10 %

    An empty file (or ``{}``) is the nominal rig alone. Each parameter must be a number of its node.
    """
    import yaml

    from rtht_common.errors import yaml_error_text

    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ConfigError(f'{source}: not YAML: {yaml_error_text(error)}') from error
    if document is None:
        return []
    if not isinstance(document, Mapping):
        raise ConfigError(f'{source}: needs a mapping of groups (name: {{parameters: [...], spread: 0.1}})')
    groups = []
    for name, body in document.items():
        if not isinstance(body, Mapping) or set(body) != {'parameters', 'spread'}:
            raise ConfigError(f'{source}: group {name!r} needs exactly the keys parameters and spread')
        spread = body['spread']
        if isinstance(spread, bool) or not isinstance(spread, (int, float)) or not 0.0 < spread < 1.0:
            raise ConfigError(f'{source}: {name}.spread must be a number in (0, 1), got {spread!r}')
        parameters = body['parameters']
        if isinstance(parameters, str):
            parameters = [parameters]
        if not isinstance(parameters, list) or not parameters:
            raise ConfigError(f'{source}: {name}.parameters must be a list of node.param names')
        for parameter in parameters:
            _check_parameter(str(parameter), f'{source}: {name}')
        groups.append(Group(str(name), tuple(str(p) for p in parameters), float(spread)))
    return groups


def _check_parameter(parameter: str, where: str) -> None:
    from rtht_common.params import suggestion

    node, _, name = parameter.partition('.')
    if node not in LOOP_NODES:
        raise ConfigError(f'{where}: {parameter!r} does not start with a loop node ({", ".join(LOOP_NODES)})')
    specs = {spec.name: spec for spec in LOOP_NODES[node]}
    if name not in specs:
        raise ConfigError(f'{where}: {node} has no parameter {name!r}{suggestion(name, specs)}')
    default = specs[name].default
    if isinstance(default, bool) or not isinstance(default, (int, float)):
        raise ConfigError(f'{where}: {parameter} is not a number and has no corners')


def corner_config(config: GraphConfig, corner: Corner, values: Mapping[str, Mapping[str, Any]]) -> GraphConfig:
    """``config`` with ``corner``'s factors applied to the resolved ``values``."""
    out = {node: dict(overrides) for node, overrides in config.items()}
    for parameter, factor in corner.factors:
        node, _, name = parameter.partition('.')
        out.setdefault(node, {})[name] = float(values[node][name]) * factor
    return out


# -- the figures of one run ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Terms:
    """What one reference run at one gain and corner measured (SI; ``stability`` and ``distortion`` as above)."""

    stable: bool
    reason: str
    max_delta_e: float
    stability: float
    nrms: float
    thd_added: float
    distortion: float
    steps: int = 0  # the steps the run made (fewer than the test's when it aborted)
    settling_error: float = 0.0  # a step: |T_s(x_P) - T_s(x_e)| / T_s(x_e), the 2 % settling times


@dataclass(frozen=True)
class Truth:
    """The emulated test of a configuration: ``x_e`` at the loop instants and its energy scale (J)."""

    displacement: np.ndarray
    energy_scale: float
    thd: float
    settling: float = 0.0  # a step's 2 % settling time (s); 0 for other drives


def specimen_energy_scale(displacement: np.ndarray, force: Callable[[float], float]) -> float:
    """``max_t E_spec(t)``: the largest work done on the specimen along ``displacement`` (J), trapezoidal."""
    if displacement.size < 2:
        return 0.0
    forces = np.array([force(float(x)) for x in displacement])
    work = np.concatenate([[0.0], np.cumsum(0.5 * (forces[1:] + forces[:-1]) * np.diff(displacement))])
    return float(np.max(work))


def _sine_frequency(numerical: Mapping[str, Any]) -> float | None:
    return float(numerical['excitation.frequency']) if numerical['excitation.type'] == 'sine' else None


@functools.lru_cache(maxsize=8)
def _truth(key: str) -> Truth:
    """The emulated test of the values in ``key`` (JSON), computed once per process and specimen."""
    from rtht_analysis.emulated import emulated_displacement
    from rtht_numerical.config import total_steps
    from rtht_rig_sim.config import build_specimen

    values = json.loads(key)
    steps = total_steps(values['numerical'])
    displacement = emulated_displacement(values, steps)
    scale = specimen_energy_scale(displacement, build_specimen(values['rig_sim']).force)
    frequency = _sine_frequency(values['numerical'])
    thd = 0.0
    if frequency is not None:
        from rtht_analysis.metrics import total_harmonic_distortion

        thd = total_harmonic_distortion(displacement[steps // 2:], frequency, float(values['numerical']['rate']))
    settling = 0.0
    if values['numerical']['excitation.type'] == 'step':
        from rtht_analysis.metrics import step_metrics

        settling = step_metrics(displacement, float(values['numerical']['rate'])).settling_time
    return Truth(displacement, scale, thd, settling)


def truth_key(values: Mapping[str, Mapping[str, Any]]) -> str:
    """What the emulated test of resolved values depends on, as a key (JSON)."""
    return json.dumps({'numerical': dict(values['numerical']), 'rig_sim': dict(values['rig_sim'])},
                      sort_keys=True, default=str)


def truth_of(values: Mapping[str, Mapping[str, Any]]) -> Truth:
    """:class:`Truth` of resolved values (cached on the numerical substructure and the rig's values)."""
    return _truth(truth_key(values))


def measure(config: GraphConfig, truth: Truth | None = None) -> Terms:
    """One reference run of ``config`` and its :class:`Terms` (``truth``: its emulated test, if known)."""
    from rtht_analysis.metrics import total_harmonic_distortion
    from rtht_analysis.reference import run_reference

    values = resolve_graph(config, LOOP_NODES)
    truth = truth_of(values) if truth is None else truth
    run = run_reference(config)
    x_p = run.traces['physical_feedback']['x']
    delta_e = run.traces['energy']['delta_e']
    steps = min(x_p.size, truth.displacement.size)
    emulated = truth.displacement[:steps]
    spread = float(np.std(emulated))
    nrms = float(np.std(x_p[:steps] - emulated) / spread) if steps > 1 and spread > 0 else math.inf
    thd_added = 0.0
    frequency = _sine_frequency(values['numerical'])
    if frequency is not None:
        half = truth.displacement.size // 2
        window = x_p[half:]
        thd_added = (abs(total_harmonic_distortion(window, frequency, run.rate) - truth.thd)
                     if window.size > 10 else math.inf)
    settling_error = 0.0
    if values['numerical']['excitation.type'] == 'step' and truth.settling > 0:
        from rtht_analysis.metrics import step_metrics

        settled = step_metrics(x_p, run.rate).settling_time if run.outcome == 'finished' else math.inf
        settling_error = abs(settled - truth.settling) / truth.settling
    max_delta_e = float(np.max(delta_e)) if delta_e.size else 0.0
    stability = max(0.0, max_delta_e) / truth.energy_scale if truth.energy_scale > 0 else math.inf
    return Terms(stable=run.outcome == 'finished', reason=run.reason, max_delta_e=max_delta_e,
                 stability=stability, nrms=nrms, thd_added=thd_added,
                 distortion=nrms + thd_added + settling_error, steps=run.steps, settling_error=settling_error)


def _measure_job(job: tuple[GraphConfig, float, Truth | None]) -> Terms:
    config, gain, truth = job
    passivity = dict(config.get('passivity', {}))
    passivity.update({'b': gain, 'method': 'paper'})
    return measure({**config, 'passivity': passivity}, truth)


# -- the search (pure: any evaluator) --------------------------------------------------------------------


#: An evaluator: the terms of each (gain, corner index) asked for.
Evaluator = Callable[[Sequence[tuple[float, int]]], Sequence[Terms]]


@dataclass
class Candidate:
    """A gain and the terms of the corners it was run at (by corner index)."""

    gain: float
    terms: dict[int, Terms] = field(default_factory=dict)

    def stable(self, corners: Iterable[int] | None = None) -> bool:
        chosen = self.terms.keys() if corners is None else corners
        return all(self.terms[c].stable for c in chosen)

    def cost(self, weights: Weights, corners: Iterable[int] | None = None) -> float:
        """The worst weighted cost over ``corners`` (all it was run at for None); inf if any aborted."""
        chosen = list(self.terms.keys() if corners is None else corners)
        if not self.stable(chosen):
            return math.inf
        return max(weights.cost(self.terms[c].stability, self.terms[c].distortion) for c in chosen)

    def worst(self, weights: Weights) -> int:
        """The corner index of the worst cost (an aborted corner first)."""
        return max(self.terms, key=lambda c: (not self.terms[c].stable,
                                              weights.cost(self.terms[c].stability, self.terms[c].distortion)))


@dataclass
class Tuning:
    """The outcome of a search: the chosen ``b`` (None: no stable gain in the range) and every candidate."""

    gain: float | None
    weights: Weights
    low: float
    high: float
    corners: list[Corner]
    candidates: list[Candidate]
    smallest_stable: float | None
    boundary: tuple[float, float] | None  # (last unstable, first stable) of the bisection
    runs: int = 0
    wall: float = 0.0

    def chosen(self) -> Candidate | None:
        return next((c for c in self.candidates if c.gain == self.gain), None)

    def as_dict(self) -> dict[str, Any]:
        chosen = self.chosen()
        every = range(len(self.corners))

        def worst(candidate: Candidate, name: str) -> float:
            return max(getattr(t, name) for t in candidate.terms.values())

        rows = []
        for candidate in self.candidates:
            complete = len(candidate.terms) == len(self.corners)
            worst_corner = candidate.worst(self.weights)
            rows.append({
                'b': candidate.gain, 'corners_run': len(candidate.terms), 'complete': complete,
                'stable': candidate.stable(), 'cost': _finite(candidate.cost(self.weights)),
                'stability': worst(candidate, 'stability'), 'distortion': worst(candidate, 'distortion'),
                'nrms': worst(candidate, 'nrms'), 'thd_added': worst(candidate, 'thd_added'),
                'max_delta_e_J': worst(candidate, 'max_delta_e'), 'worst_corner': self.corners[worst_corner].name,
                'reason': next((t.reason for t in candidate.terms.values() if not t.stable), ''),
            })
        return {
            'b': self.gain, 'unit': 'N s/(J m)',
            'weights': {'stability': self.weights.stability, 'distortion': self.weights.distortion},
            'range': [self.low, self.high],
            'cost': None if chosen is None else _finite(chosen.cost(self.weights, every)),
            'stability': None if chosen is None else worst(chosen, 'stability'),
            'distortion': None if chosen is None else worst(chosen, 'distortion'),
            'smallest_stable_b': self.smallest_stable,
            'boundary_bracket': None if self.boundary is None else list(self.boundary),
            'corners': [corner.name for corner in self.corners],
            'runs': self.runs, 'wall_s': round(self.wall, 3),
            'candidates': rows,
        }


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


class _Search:
    """The candidates run so far and the evaluator that runs new ones."""

    def __init__(self, evaluate: Evaluator, corners: int, progress: Callable[[str], None] | None) -> None:
        self._evaluate = evaluate
        self.corners = corners
        self.candidates: dict[float, Candidate] = {}
        self.runs = 0
        self._progress = progress

    def run(self, gains: Iterable[float], corners: Iterable[int], what: str) -> None:
        wanted = [(g, c) for g in gains for c in corners
                  if c not in self.candidates.setdefault(g, Candidate(g)).terms]
        if not wanted:
            return
        if self._progress is not None:
            self._progress(f'{what}: {len(wanted)} runs ({self.runs} so far)')
        for (gain, corner), terms in zip(wanted, self._evaluate(wanted), strict=True):
            self.candidates[gain].terms[corner] = terms
        self.runs += len(wanted)

    def sorted(self, corners: Iterable[int]) -> list[Candidate]:
        chosen = set(corners)
        return sorted((c for c in self.candidates.values() if chosen <= c.terms.keys()), key=lambda c: c.gain)


def search(evaluate: Evaluator, *, corners: int, weights: Weights, low: float, high: float,
           coarse: int | None = None, tolerance: float = TOLERANCE,
           boundary_tolerance: float = BOUNDARY_TOLERANCE,
           progress: Callable[[str], None] | None = None) -> tuple[float | None, list[Candidate],
                                                                     float | None, tuple[float, float] | None, int]:
    """The adaptive search of the module docstring over ``[low, high]`` with ``corners`` corners.

    Returns the chosen gain (None: none is stable at every corner), every candidate, the smallest
    stable gain with its bracket, and the number of runs.
    """
    check_range(low, high)
    state = _Search(evaluate, corners, progress)
    every = range(corners)
    count = coarse if coarse is not None else max(3, math.ceil(math.log10(high / low)) + 1)
    grid = [float(g) for g in np.geomspace(low, high, count)]
    state.run(grid, [0], f'coarse grid, {count} gains at the first corner')
    best = _bound(state, grid, weights)
    smallest, bracket = _boundary(state, grid, boundary_tolerance)
    if best is None:
        return None, state.sorted(()), smallest, bracket, state.runs
    active = _active(state, grid, best, weights)
    around = grid[max(best - 1, 0)], grid[min(best + 1, count - 1)]
    for _ in range(4):  # verification rounds: a corner found worse joins the active ones, and the refinement
        # starts again from the grid's bracket (its first level's gains are run already at the others)
        chosen, _, _ = _refine(state, *around, active, weights, tolerance)
        state.run([chosen], every, f'b = {chosen:.4g} at every corner')
        worst = state.candidates[chosen].worst(weights)
        if worst in active:
            break
        active.add(worst)
    complete = state.sorted(every)
    final = min(complete, key=lambda c: (c.cost(weights, every), c.gain))
    if not math.isfinite(final.cost(weights, every)):
        return None, state.sorted(()), smallest, bracket, state.runs
    return final.gain, state.sorted(()), smallest, bracket, state.runs


def _bound(state: _Search, grid: list[float], weights: Weights) -> int | None:
    """The grid gain of least worst-corner cost, by branch and bound on the first corner's runs.

    A gain's cost at one corner is a lower bound of its worst over all: the gains are run at every
    corner from the lowest bound up (the lowest and its neighbours first), until every gain not run
    at every corner has a bound no lower than the best complete cost -- it cannot be the best.
    """
    every = range(state.corners)
    bound = [state.candidates[g].cost(weights, [0]) for g in grid]
    if not any(math.isfinite(b) for b in bound):
        return None
    first = int(np.argmin(bound))
    batch = [grid[i] for i in range(max(first - 1, 0), min(first + 2, len(grid))) if math.isfinite(bound[i])]
    while batch:
        state.run(batch, every, f'{len(batch)} coarse gains at every corner')
        complete = [g for g in grid if len(state.candidates[g].terms) == state.corners]
        best_cost = min(state.candidates[g].cost(weights, every) for g in complete)
        batch = [g for g, b in zip(grid, bound, strict=True) if g not in complete and b < best_cost]
    costs = [state.candidates[g].cost(weights, every) if len(state.candidates[g].terms) == state.corners
             else math.inf for g in grid]
    return int(np.argmin(costs)) if any(math.isfinite(c) for c in costs) else None


def _active(state: _Search, grid: list[float], best: int, weights: Weights) -> set[int]:
    """The corners to refine at: those within :data:`ACTIVE_MARGIN` of the worst at the coarse best or
    a neighbour run at every corner, at most :data:`ACTIVE_MAX` of them (the closest to the worst)."""
    closeness: dict[int, float] = {}
    for index in range(max(best - 1, 0), min(best + 2, len(grid))):
        candidate = state.candidates[grid[index]]
        if len(candidate.terms) < state.corners:
            continue
        costs = {c: (math.inf if not t.stable else weights.cost(t.stability, t.distortion))
                 for c, t in candidate.terms.items()}
        top = max(costs.values())
        for corner, value in costs.items():
            ratio = (1.0 if not math.isfinite(value) else 0.0) if not math.isfinite(top) else value / top
            # the coarse best counts first: a neighbour's close corner only where the best's is not
            key = ratio + (1.0 if index == best else 0.0)
            if ratio >= 1.0 - ACTIVE_MARGIN:
                closeness[corner] = max(closeness.get(corner, -math.inf), key)
    ranked = sorted(closeness, key=lambda c: (-closeness[c], c))
    return set(ranked[:ACTIVE_MAX])


def _refine(state: _Search, lo: float, hi: float, active: set[int], weights: Weights,
            tolerance: float) -> tuple[float, float, float]:
    """Log grids of four interior gains over ``[lo, hi]`` at the ``active`` corners until the bracket
    is within ``tolerance`` or a level gains less than :data:`LEVEL_GAIN`; the best gain and its bracket."""
    previous = math.inf
    best = lo
    for level in range(12):
        if hi / lo > tolerance:
            state.run([float(g) for g in np.geomspace(lo, hi, 6)], active, f'refining {lo:.4g}..{hi:.4g}')
        known = [c for c in state.sorted(active) if lo <= c.gain <= hi]
        costs = [c.cost(weights, active) for c in known]
        index = int(np.argmin(costs))
        best = known[index].gain
        lo, hi = known[max(index - 1, 0)].gain, known[min(index + 1, len(known) - 1)].gain
        current = costs[index]
        if hi / lo <= tolerance or (level >= 1 and math.isfinite(previous) and previous - current
                                    <= LEVEL_GAIN * abs(previous)):
            break
        previous = current
    return best, lo, hi


def _boundary(state: _Search, grid: list[float], tolerance: float) -> tuple[float | None, tuple[float, float] | None]:
    """The smallest gain stable at every corner, bisected (log, two gains a level) between the grid's
    last unstable gain and the first of the stable gains above it.

    The first grid gain above which the first corner finishes everywhere is run at every corner, and
    the next up while one aborts. A level runs at one corner, the hardest: the one that aborts
    soonest at the unstable end (run there at every corner); the result is then run at every
    corner, and a corner that still aborts becomes the hardest and the bisection goes on above.
    None if no grid gain is stable; ``grid[0]`` if all are.
    """
    every = range(state.corners)
    stable = [state.candidates[g].stable([0]) for g in grid]
    if not stable[-1]:
        return None, None
    first = len(grid) - 1
    while first > 0 and stable[first - 1]:
        first -= 1
    while True:
        state.run([grid[first]], every, f'b = {grid[first]:.4g} at every corner')
        if state.candidates[grid[first]].stable():
            break
        if first == len(grid) - 1:
            return None, None
        first += 1
    if first == 0:
        return grid[0], None
    lo, hi = grid[first - 1], grid[first]
    # Which corner to bisect at: the one that aborts soonest at the unstable end (runs that abort a
    # decade below the boundary are short).
    state.run([lo], every, f'b = {lo:.4g} at every corner (which is hardest to stabilise)')
    failing = {c: t for c, t in state.candidates[lo].terms.items() if not t.stable}
    hardest = min(failing, key=lambda c: (failing[c].steps, c))
    while True:
        while hi / lo > tolerance:
            inner = [float(g) for g in np.geomspace(lo, hi, 4)[1:3]]
            state.run(inner, [hardest], f'stability boundary {lo:.4g}..{hi:.4g}')
            points = [lo, *inner, hi]
            for k in (1, 2, 3):
                if state.candidates[points[k]].stable([hardest]):
                    lo, hi = points[k - 1], points[k]
                    break
        state.run([hi], every, f'b = {hi:.4g} at every corner')
        failed = {c: t for c, t in state.candidates[hi].terms.items() if not t.stable}
        if not failed:
            return hi, (lo, hi)
        hardest = min(failed, key=lambda c: (failed[c].steps, c))
        lo, hi = hi, grid[first]


def check_range(low: float, high: float) -> None:
    """A range of gains the search can take: finite, ``0 < low < high``."""
    for name, value in (('low', low), ('high', high)):
        if not math.isfinite(value):
            raise ConfigError(f'--range {name} must be a finite number, got {value!r}')
    if not 0.0 < low < high:
        raise ConfigError(f'--range needs 0 < LOW < HIGH (N s/(J m)); got {low:g} {high:g}')


def check_test(config: GraphConfig) -> dict[str, dict[str, Any]]:
    """The resolved values of a test ``rtht tune`` can tune, or :class:`ConfigError` saying why not:
    every core must build (as ``rtht run`` and ``rtht margins`` require), the loop must be hybrid
    (``rtht margins`` refuses displacement mode too), and it needs an excitation."""
    from rtht_numerical import config as numerical_config
    from rtht_passivity import config as passivity_config
    from rtht_rig_sim import config as rig_config
    from rtht_transfer import config as transfer_config

    values = resolve_graph(config, LOOP_NODES)
    numerical = values['numerical']
    if numerical['mode'] != 'hybrid':
        raise ConfigError('numerical.mode is displacement: there is no hybrid loop and no passivity gain to tune')
    if numerical['excitation.type'] == 'none' or (numerical['excitation.type'] != 'ground_motion'
                                                   and float(numerical['excitation.amplitude']) == 0.0):
        raise ConfigError('the test has no excitation (numerical.excitation.type and .amplitude): there is '
                          'nothing to tune b on')
    numerical_config.build_core(numerical)
    transfer_config.build_core(values['transfer'])
    rig_config.build_core(values['rig_sim'])
    passivity_config.build_core(values['passivity'])
    return values


def _pool_evaluator(config: GraphConfig, corners: list[Corner], values: Mapping[str, Mapping[str, Any]],
                    executor: Any) -> Evaluator:
    """Runs on ``executor`` (None: here); the emulated test of each distinct corner is computed once, in
    parallel, and handed to the runs (an emulated 50 s sweep costs about as much as a run)."""
    configs = [corner_config(config, corner, values) for corner in corners]
    keys = [truth_key(resolve_graph(c, LOOP_NODES)) for c in configs]
    truths: dict[str, Truth] = {}

    def evaluate(wanted: Sequence[tuple[float, int]]) -> list[Terms]:
        missing = sorted({keys[corner] for _, corner in wanted} - truths.keys())
        if missing:
            made = map(_truth, missing) if executor is None else executor.map(_truth, missing)
            truths.update(zip(missing, made, strict=True))
        jobs = [(configs[corner], gain, truths[keys[corner]]) for gain, corner in wanted]
        if executor is None:
            return [_measure_job(job) for job in jobs]
        return list(executor.map(_measure_job, jobs))

    return evaluate


def tune(config: GraphConfig, *, weights: Weights, low: float = DEFAULT_RANGE[0], high: float = DEFAULT_RANGE[1],
         groups: Sequence[Group] = DEFAULT_GROUPS, workers: int = 1, coarse: int | None = None,
         tolerance: float = TOLERANCE, progress: Callable[[str], None] | None = None) -> Tuning:
    """Choose ``b`` for the test of ``config`` (module docstring); ``workers`` processes run the loop."""
    check_range(low, high)
    values = check_test(config)
    for group in groups:
        for parameter in group.parameters:
            _check_parameter(parameter, f'corner group {group.name}')
    corners = corners_of(groups)
    started = time.monotonic()
    if workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=workers) as executor:
            outcome = search(_pool_evaluator(config, corners, values, executor), corners=len(corners),
                             weights=weights, low=low, high=high, coarse=coarse, tolerance=tolerance,
                             progress=progress)
    else:
        outcome = search(_pool_evaluator(config, corners, values, None), corners=len(corners), weights=weights,
                         low=low, high=high, coarse=coarse, tolerance=tolerance, progress=progress)
    gain, candidates, smallest, bracket, runs = outcome
    return Tuning(gain=gain, weights=weights, low=low, high=high, corners=corners, candidates=candidates,
                  smallest_stable=smallest, boundary=bracket, runs=runs, wall=time.monotonic() - started)


def grid_costs(config: GraphConfig, gains: Sequence[float], *, groups: Sequence[Group] = DEFAULT_GROUPS,
               workers: int = 1, progress: Callable[[str], None] | None = None) -> list[Candidate]:
    """Every gain of ``gains`` at every corner: the exhaustive truth a search is checked against."""
    values = check_test(config)
    corners = corners_of(groups)
    wanted = [(float(g), c) for g in gains for c in range(len(corners))]
    if workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=workers) as executor:
            terms = _pool_evaluator(config, corners, values, executor)(wanted)
    else:
        terms = _pool_evaluator(config, corners, values, None)(wanted)
    candidates: dict[float, Candidate] = {}
    for (gain, corner), measured in zip(wanted, terms, strict=True):
        candidates.setdefault(gain, Candidate(gain)).terms[corner] = measured
    if progress is not None:
        progress(f'grid: {len(wanted)} runs')
    return sorted(candidates.values(), key=lambda c: c.gain)


# -- what the command prints and draws -------------------------------------------------------------------


def describe(tuning: Tuning) -> str:
    """The table of every candidate and the choice, for a terminal."""
    weights = tuning.weights
    lines = [f'rtht tune: weights w_s = {weights.stability:g}, w_d = {weights.distortion:g}; b in '
             f'[{tuning.low:g}, {tuning.high:g}] N s/(J m); {len(tuning.corners)} corners; '
             f'{tuning.runs} reference runs in {tuning.wall:.1f} s',
             '',
             f'{"b (N s/(J m))":>14} {"corners":>7} {"stable":>6} {"stability":>10} {"distortion":>10} '
             f'{"cost":>10}  worst corner']
    for candidate in tuning.candidates:
        stability = max(t.stability for t in candidate.terms.values())
        distortion = max(t.distortion for t in candidate.terms.values())
        cost = candidate.cost(weights)
        mark = '  <- chosen' if candidate.gain == tuning.gain else ''
        lines.append(f'{candidate.gain:>14.5g} {len(candidate.terms):>7} {"yes" if candidate.stable() else "no":>6} '
                     f'{stability:>10.4g} {distortion:>10.4g} {cost:>10.4g}  '
                     f'{tuning.corners[candidate.worst(weights)].name}{mark}')
    lines.append('')
    if tuning.smallest_stable is None:
        lines.append('smallest stable b: none in the range')
    elif tuning.boundary is None:
        lines.append(f'smallest stable b: {tuning.smallest_stable:.4g} (the range\'s low end; stable over it all)')
    else:
        lines.append(f'smallest stable b: {tuning.smallest_stable:.4g} N s/(J m) (unstable at '
                     f'{tuning.boundary[0]:.4g})')
    chosen = tuning.chosen()
    if tuning.gain is None or chosen is None:
        lines.append('chosen b: none (no gain of the range finishes the test at every corner)')
    else:
        lines.append(f'chosen b: {tuning.gain:.4g} N s/(J m)  (worst cost {chosen.cost(weights):.4g} over every '
                     'corner)')
    return '\n'.join(lines)


def plot_pareto(tuning: Tuning, path: Any) -> None:
    """Stability against distortion of every stable candidate (worst over its corners), the choice marked."""
    from rtht_analysis.plotting import pyplot, save

    plt = pyplot()
    figure, axis = plt.subplots(figsize=(7, 5))
    complete = [c for c in tuning.candidates if c.stable() and len(c.terms) == len(tuning.corners)]
    partial = [c for c in tuning.candidates if c.stable() and len(c.terms) < len(tuning.corners)]
    for group, style, label in ((complete, 'o', 'every corner'), (partial, '.', 'active corners only')):
        if not group:
            continue
        stability = [max(t.stability for t in c.terms.values()) for c in group]
        distortion = [max(t.distortion for t in c.terms.values()) for c in group]
        axis.scatter(stability, distortion, marker=style, c=np.log10([c.gain for c in group]), cmap='viridis',
                     label=label)
        if group is complete:
            for s, d, c in zip(stability, distortion, group, strict=True):
                axis.annotate(f'{c.gain:.3g}', (s, d), fontsize=7, xytext=(3, 3), textcoords='offset points')
    chosen = tuning.chosen()
    if chosen is not None:
        axis.scatter([max(t.stability for t in chosen.terms.values())],
                     [max(t.distortion for t in chosen.terms.values())], marker='*', s=250, c='red',
                     label=f'chosen b = {chosen.gain:.4g}')
    axis.set_xscale('log')
    axis.set_yscale('log')
    axis.set_xlabel('stability term: max delta_e / specimen energy (worst corner)')
    axis.set_ylabel('distortion term: NRMS vs emulated (+ THD added)')
    axis.set_title(f'rtht tune: w_s = {tuning.weights.stability:g}, w_d = {tuning.weights.distortion:g}')
    axis.legend(fontsize=8)
    save(figure, [axis], path)
