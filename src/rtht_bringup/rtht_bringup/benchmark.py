"""``rtht benchmark``: the RTHS benchmark control problem run through the graph.

Silva et al., MSSP 135 (2020) 106381 (preprint V23 and its companion code, see
:mod:`rtht_analysis.benchmark`). A case's configuration of our nodes:

* **numerical**: the case's reference structure (``Case_N.mat``: 3-DOF ``M``, ``C``, ``K``) as a
  model file whose physical share at the first floor is the experimental substructure
  (``m_e``, ``c_e``, ``k_e``), so ``M_N = M - M_E`` and so on, as ``F1_input_file.m`` partitions it;
  El Centro (``ElCentroAccelNoScaling.mat``, m/s^2) times 0.4 as ground motion, over the record's
  41.18 s (10 s of rest included); 4096 Hz.
* **transfer**: the ``controller`` compensator with the benchmark's sample controller (PI
  ``2 + 95/s`` on the error, phase lead on the target, Tustin) and its 18-bit, +/-3.8 converters.
* **rig_sim**: the ``benchmark`` plant (servo-valve, actuator, CSI, specimen), its sensor noise
  (1.6e-5 m and 2.18 N standard deviation: the noise powers 6.25e-14 and 1.16e-3 of its
  band-limited white noise at 4096 Hz), its actuator capacity (8.9 kN) as the force interlock.
* **passivity**: ``b = 0`` (the benchmark has no passivity control) unless asked; its limits raised
  to the frame's scale (``limits.delta_e`` 10 kJ, ``limits.damper_rate`` 1e6 N s/m).

``order``: ``benchmark`` (default) reproduces the Simulink model's step order -- the load cell is
its FEEDBACK FORCE block (differences) and the numerical substructure applies the force two steps
late (``numerical.feedback_delay 2``: its Unit Delay, and the force of ``t_{j-1}`` held over
``(t_j, t_{j+1}]``); ``ours`` is our own loop (the actuator force, applied over the period it was
read at the end of), which is what the graph does for any other rig.

Perturbed runs draw ``a3``, ``beta1``, ``beta2``, ``k_e`` from Table 2's distributions
(:meth:`~rtht_rig_sim.plant.BenchmarkPlantParameters.perturbed`); as in ``F1_input_file.m`` the
numerical substructure is partitioned with the drawn ``k_e`` (the whole structure stays the
reference).
"""

from __future__ import annotations

import json
import math
import shutil
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from rtht_common.errors import ConfigError

GraphConfig = dict[str, dict[str, Any]]

RATE = 4096.0
EARTHQUAKE_SCALE = 0.4  # F1_input_file.m: eq_intensity
DURATION = 41.18  # the record's last time (F1_input_file.m: tend = ElCentroAccel(1, end))
DISPLACEMENT_NOISE = math.sqrt(6.25e-14 * RATE)  # Simulink band-limited white noise: std = sqrt(power / Ts)
FORCE_NOISE = math.sqrt(1.16e-3 * RATE)
QUANTIZATION = 1.0 / 2 ** 18
SATURATION = 3.8
RECORD_START = 5.0  # ElCentroAccelNoScaling.mat is zero before 5 s
FORCE_CAPACITY = 8900.0  # F4_evaluation.m: the actuator capacity
ORDERS = ('benchmark', 'ours')


def data_path(name: str) -> Path:
    """An installed benchmark data file (``config/benchmark``), from any working directory."""
    from rtht_bringup.config import shared_params

    path = shared_params(f'benchmark/{name}')
    if not path.is_file():
        raise ConfigError(f'benchmark data {name} is not installed at {path} (rebuild rtht_bringup)')
    return path


def case_matrices(case: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(M, C, K)`` of a case's reference structure (kg, N s/m, N/m), from ``Case_N.mat``."""
    from scipy import io

    if case not in (1, 2, 3, 4):
        raise ConfigError(f'--case must be 1, 2, 3 or 4 (the benchmark\'s partitioning cases); got {case!r}')
    contents = io.loadmat(str(data_path(f'Case_{case}.mat')))
    return tuple(np.asarray(contents[name], dtype=float) for name in ('M', 'C', 'K'))  # type: ignore[return-value]


def write_model(path: Path, case: int, plant: Any) -> Path:
    """The case's structure as a YAML model file with the plant's specimen as the physical share."""
    import yaml

    mass, damping, stiffness = case_matrices(case)
    model = {'mass': mass.tolist(), 'damping': damping.tolist(), 'stiffness': stiffness.tolist(),
             'interface_dof': 0, 'dof_names': ['floor 1', 'floor 2', 'floor 3'],
             'physical': {'mass': plant.mass, 'damping': plant.damping, 'stiffness': plant.stiffness}}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f'# RTHS benchmark case {case}: reference structure (Case_{case}.mat) and the experimental '
                    f'substructure as the physical share\n' + yaml.safe_dump(model, sort_keys=False))
    return path


def benchmark_config(case: int, model_file: Path, plant: Any, *, order: str = 'benchmark', noise: bool = True,
                     gain: float = 0.0, seed: int = 0, duration: float = DURATION) -> GraphConfig:
    """The graph configuration of one benchmark run (module docstring)."""
    if order not in ORDERS:
        raise ConfigError(f'--order must be one of {", ".join(ORDERS)}; got {order!r}')
    if not (0.0 < duration <= DURATION):
        raise ConfigError(f'--duration must be in (0, {DURATION:g}] s; got {duration!r}')
    if not (gain >= 0.0 and math.isfinite(gain)):
        raise ConfigError(f'--gain (passivity b) must be >= 0; got {gain!r}')
    benchmark_order = order == 'benchmark'
    rig = {'actuator.model': 'benchmark', 'benchmark.load_cell': 'difference' if benchmark_order else 'actuator',
           'specimen.model': 'linear', 'specimen.stiffness': plant.stiffness,
           'encoder.noise': DISPLACEMENT_NOISE if noise else 0.0, 'load_cell.noise': FORCE_NOISE if noise else 0.0,
           'seed': seed, 'limits.force': FORCE_CAPACITY, 'limits.displacement': 0.05,
           'limits.acceleration': 1000.0}
    rig.update({f'benchmark.{name}': getattr(plant, name) for name in (
        'gain', 'a1_beta0', 'a2', 'a3', 'beta1', 'beta2', 'mass', 'stiffness', 'damping_ratio')})
    config: GraphConfig = {
        'numerical': {'model': 'linear', 'model_file': str(model_file), 'duration': duration,
                      'excitation.type': 'ground_motion',
                      'excitation.record': str(data_path('ElCentroAccelNoScaling.mat')),
                      'excitation.record_units': 'm/s^2', 'excitation.scale': EARTHQUAKE_SCALE,
                      'feedback_delay': 2 if benchmark_order else 0, 'limits.displacement': 0.1,
                      'status_interval': 4096},
        'transfer': {'compensator': 'controller', 'controller.quantization': QUANTIZATION,
                     'controller.saturation': SATURATION, 'limits.displacement': 0.05},
        'rig_sim': rig,
        # The frame's energies are kJ-scale (case 3 and 4's spurious energy passes 100 J, the paper rig's
        # limit): the hybrid-test limits are raised to what the structure can hold.
        'passivity': {'b': gain, 'enabled': gain > 0.0, 'limits.delta_e': 1.0e4, 'limits.damper_rate': 1.0e6},
    }
    for node in ('numerical', 'transfer', 'rig_sim', 'passivity'):
        config[node]['rate'] = RATE
    return config


@dataclass
class BenchmarkResult:
    """J1-J9 of each run (label -> criteria) and the case's published row."""

    case: int
    order: str
    runs: list[dict[str, Any]] = field(default_factory=list)
    published: dict[str, float] = field(default_factory=dict)

    def mean(self) -> dict[str, float]:
        from rtht_analysis.benchmark import NAMES

        return {name: float(np.mean([run['J'][name] for run in self.runs])) for name in NAMES}

    def std(self) -> dict[str, float]:
        from rtht_analysis.benchmark import NAMES

        if len(self.runs) < 2:
            return {name: 0.0 for name in NAMES}
        return {name: float(np.std([run['J'][name] for run in self.runs], ddof=1)) for name in NAMES}

    def as_dict(self) -> dict[str, Any]:
        """The ``--json`` object: J1..J9 of this run (the mean of perturbed runs), ``std``, ``runs``,
        ``published``."""
        return {**self.mean(), 'case': self.case, 'order': self.order, 'units': {'J1': 'ms', 'J2-J9': '%'},
                'std': self.std(), 'runs': self.runs, 'published': self.published}

    def describe(self) -> str:
        from rtht_analysis.benchmark import summary_table

        rows: dict[str, dict[str, float]] = {}
        if len(self.runs) == 1:
            rows[f"ours ({self.runs[0]['label']})"] = self.runs[0]['J']
        else:
            for run in self.runs:
                rows[run['label']] = run['J']
            rows[f'ours (mean of {len(self.runs)})'] = self.mean()
            rows['ours (std)'] = self.std()
        rows['published (Table 3)'] = self.published
        mean = self.mean()
        rows['ours - published'] = {name: mean[name] - value for name, value in self.published.items()}
        title = (f'RTHS benchmark case {self.case}, El Centro x {EARTHQUAKE_SCALE:g}, {RATE:g} Hz, '
                 f'step order: {self.order}')
        table = summary_table(rows, title=title)
        timed = [run for run in self.runs if run.get('timing', {}).get('mode') == 'realtime']
        if not timed:
            return table
        from rtht_analysis.analyze import timing_line

        return table + ''.join(f"\n{run['label']}: {timing_line(run['timing'])}" for run in timed)


def run_benchmark(case: int, out: Path, *, perturbed: int = 0, seed: int = 0, order: str = 'benchmark',
                  noise: bool = True, gain: float = 0.0, duration: float = DURATION, graph: bool = True,
                  composed: bool = False, timing: str = 'lockstep', sets: Sequence[str] = (),
                  progress: IO[str] | None = sys.stderr) -> BenchmarkResult:
    """Run case ``case`` (nominal, or ``perturbed`` draws of the uncertain plant from ``seed``) and
    compute J1-J9 of each run; ``graph`` False runs the in-process reference loop instead. ``sets``:
    ``NODE.PARAM=VALUE`` overrides on top of the benchmark's configuration (your own controller).
    ``timing``: ``lockstep`` (the default: the numbers of the reference loop, as fast as they go) or
    ``realtime`` (the loop on the wall clock at the benchmark's 4096 Hz, as on its real-time target;
    each run's timing block is kept beside its J1-J9)."""
    from rtht_analysis.benchmark import bag_criteria, published
    from rtht_analysis.graph import resolve_graph
    from rtht_bringup.config import ALL_NODES, TEST_NODES, apply_sets, write_params_file
    from rtht_rig_sim.plant import BenchmarkPlantParameters

    if case not in (1, 2, 3, 4):
        raise ConfigError(f'--case must be 1, 2, 3 or 4 (the benchmark\'s partitioning cases); got {case!r}')
    if timing not in ('lockstep', 'realtime'):
        raise ConfigError(f"--timing must be lockstep or realtime; got {timing!r}")
    if timing == 'realtime' and not graph:
        raise ConfigError('--timing realtime runs the graph on the wall clock; --in-process has no clock')
    if perturbed < 0:
        raise ConfigError(f'--perturbed must be >= 0 runs; got {perturbed!r}')
    if not (0.0 < duration <= DURATION):
        raise ConfigError(f'--duration must be in (0, {DURATION:g}] s; got {duration!r}')
    if RECORD_START + 1.0 > duration:
        raise ConfigError(f'--duration must be at least {RECORD_START + 1.0:g} s: El Centro starts at '
                          f'{RECORD_START:g} s and J1-J9 of a test that has not moved mean nothing; got {duration!r}')
    result = BenchmarkResult(case=case, order=order, published=published(case))
    nominal = BenchmarkPlantParameters()
    rng = np.random.default_rng(seed)
    plants = [('nominal', nominal)] if perturbed == 0 else [
        (f'perturbed {index + 1}', nominal.perturbed(rng)) for index in range(perturbed)]
    if out.exists():
        shutil.rmtree(out)
    for index, (label, plant) in enumerate(plants):
        directory = out / label.replace(' ', '_')
        model = write_model(directory / 'model.yaml', case, plant)
        config = apply_sets(benchmark_config(case, model, plant, order=order, noise=noise, gain=gain,
                                             seed=seed + index, duration=duration),
                            [f'*.timing.mode={timing}', *sets], ALL_NODES)
        resolve_graph(config, TEST_NODES)
        if progress is not None:
            print(f'rtht benchmark: case {case}, {label}: running {round(duration * RATE)} steps '
                  f'({"the graph" if graph else "in-process reference loop"})', file=progress)
        run = (_run_graph(config, directory, composed=composed, progress=progress, label=f'case {case}, {label}')
               if graph else _run_reference(config, directory))
        outcome, values, recorded = run
        if outcome['outcome'] != 'finished':
            raise ConfigError(f'case {case}, {label}: the test did not finish: {outcome["reason"]}')
        criteria = bag_criteria(recorded, values)
        result.runs.append({'label': label, 'J': criteria, 'plant': asdict(plant), 'dir': str(directory),
                            'timing': outcome.get('timing') or {}})
        write_params_file(directory / 'params.yaml', config)
        (directory / 'criteria.json').write_text(json.dumps(criteria, indent=2) + '\n')
    return result


def _run_graph(config: GraphConfig, directory: Path, *, composed: bool, progress: IO[str] | None = None,
               label: str = '') -> tuple[dict[str, Any], Any, Any]:
    from rtht_analysis.bag import read_test_bag
    from rtht_analysis.graph import LOOP_NODES, resolve_graph
    from rtht_bringup.launcher import run_test

    result = run_test(config, directory, progress=progress, label=f'rtht benchmark: {label or directory}',
                      composed=composed)
    values = resolve_graph(config, LOOP_NODES)
    bag = read_test_bag(result.bag) if result.bag is not None else None
    return result.summary, values, bag


def _run_reference(config: GraphConfig, directory: Path) -> tuple[dict[str, Any], Any, Any]:
    from rtht_analysis.graph import LOOP_NODES, resolve_graph
    from rtht_analysis.reference import run_reference

    directory.mkdir(parents=True, exist_ok=True)
    run = run_reference(config)
    return {'outcome': run.outcome, 'reason': run.reason, 'timing': {}}, resolve_graph(config, LOOP_NODES), run
