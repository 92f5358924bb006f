"""One step of the hybrid loop, written once: which core runs on which inputs, what is held.

The pattern is ros2_control's ``read -> update -> write`` once per period, whatever
drives the period. Step ``j`` of the loop (paper Fig. 6, SI units):

1. **numerical** publishes ``displacement_demand[j]`` and ``numerical_state[j]``
   (``x_N[j]``, ``x_N'[j]``, ``f(t_j)``, ``f_N``, ``f_D = c_D[j-1] x_N'[j]``);
2. **transfer** turns demand ``j`` (with feedback ``j-1``) into ``actuator_command[j]``;
3. **rig** holds command ``j`` over ``(t_{j-1}, t_j]`` and reads ``physical_feedback[j]``
   (encoder ``x_P`` and load cell ``f_P`` at ``t_j``);
4. **passivity** integrates the energies with feedback ``j`` and state ``j`` and gives
   ``energy[j]`` and ``passivity_damping[j]`` (``c_D[j]``);
5. **numerical** steps ``j -> j+1`` with ``f_P[j]`` and ``c_D[j]`` held over ``(t_j, t_{j+1}]``.

Each phase is a function of its core and its inputs (messages or core samples alike:
only the fields named in :data:`rtht_common.topics.FIELDS` are read), and each node's
inputs are declared here with the step they come from (:data:`TRANSFER_INPUTS`, ...).
The nodes join their inputs by these declarations and call these functions; the
in-process :class:`Loop` calls the same functions in the order above. So the graph
equals the in-process loop by construction, and another scheduler (wall-clock timers,
all nodes in one process) is a choice of who calls the phases when, not a rewrite.
Pure: no rclpy, no node package imported (the cores come in as arguments).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any, Protocol

from rtht_common.errors import RthtError
from rtht_common.topics import (
    ACTUATOR_COMMAND,
    DISPLACEMENT_DEMAND,
    NUMERICAL_STATE,
    PASSIVITY_DAMPING,
    PHYSICAL_FEEDBACK,
)


@dataclass(frozen=True)
class Input:
    """An input of a phase: the topic and the step it comes from (0 = this step, -1 = the previous)."""

    topic: str
    offset: int = 0


#: Inputs of each phase, by stream name.
TRANSFER_INPUTS = {'demand': Input(DISPLACEMENT_DEMAND), 'feedback': Input(PHYSICAL_FEEDBACK, -1)}
RIG_INPUTS = {'command': Input(ACTUATOR_COMMAND)}
PASSIVITY_INPUTS = {'feedback': Input(PHYSICAL_FEEDBACK), 'state': Input(NUMERICAL_STATE)}
NUMERICAL_INPUTS = {'feedback': Input(PHYSICAL_FEEDBACK), 'damping': Input(PASSIVITY_DAMPING)}


#: What a realtime phase holds before an input's first sample arrived: the loop at rest.
AT_REST = SimpleNamespace(step=-1, command_step=-1, x=0.0, v=0.0, f=0.0, force_feedforward=0.0, damper_rate=0.0,
                          damper_force=0.0)


def offsets(inputs: dict[str, Input]) -> dict[str, int]:
    """``{stream: offset}`` of a phase's inputs (what :class:`~rtht_common.lockstep.LockstepJoin` takes)."""
    return {name: each.offset for name, each in inputs.items()}


class LinkRelay(Protocol):
    def relay(self, step: int, payload: Any) -> tuple[Any, Any]: ...


class NumericalCore(Protocol):
    step_index: int

    def sample(self) -> Any: ...

    def advance(self, f_physical: float, damper_rate: float) -> None: ...


class TransferCore(Protocol):
    def step(self, *, step: int, x_demand: float, v_demand: float, x_feedback: float | None = None) -> Any: ...


class RigCore(Protocol):
    def step(self, step: int, command: float, force_feedforward: float = 0.0) -> Any: ...


class PassivityCore(Protocol):
    def update(self, *, x_physical: float, f_physical: float, v_numerical: float,
               f_damper: float, applied_damper_rate: float | None = None) -> tuple[Any, float]: ...


def transfer_update(core: TransferCore, step: int, demand: Any, feedback: Any | None) -> Any:
    """Phase 2: demand ``j`` (``x``, ``v``) and the encoder ``x`` of feedback ``j-1`` -> command ``j``."""
    return core.step(step=step, x_demand=demand.x, v_demand=demand.v,
                     x_feedback=None if feedback is None else feedback.x)


def rig_update(core: RigCore, step: int, command: Any) -> Any:
    """Phase 3: command ``j`` (``x``, ``force_feedforward``) held over the period -> readings ``j``."""
    return core.step(step, command.x, command.force_feedforward)


def passivity_update(core: PassivityCore, feedback: Any, state: Any) -> tuple[Any, float]:
    """Phase 4: feedback ``j`` (``x``, ``f``) and state ``j`` (``v``, ``damper_force`` and the
    ``damper_rate`` it applied) -> energies, ``c_D[j]``."""
    return core.update(x_physical=feedback.x, f_physical=feedback.f, v_numerical=state.v,
                       f_damper=state.damper_force, applied_damper_rate=state.damper_rate)


def numerical_update(core: NumericalCore, feedback: Any, damping: Any) -> None:
    """Phase 5: ``f_P[j]`` of feedback ``j`` and ``c_D[j]`` (``damper_rate``) held -> step ``j+1``."""
    core.advance(feedback.f, damping.damper_rate)


@dataclass(frozen=True)
class Damping:
    """The passivity phase's output as the numerical phase reads it (``passivity_damping``)."""

    damper_rate: float


@dataclass
class StepRecord:
    """What one step produced, phase by phase (None for a phase the step did not reach)."""

    step: int
    sample: Any = None
    command: Any = None
    reading: Any = None
    energy: Any = None
    damper_rate: float | None = None
    demand_far: Any = None  # with a link: the demand site B received (None: at rest)
    feedback_near: Any = None  # with a link: the feedback site A received (None: at rest)


class LoopFault(RthtError):
    """A phase refused its inputs: ``node`` names the node that would report it, ``record`` holds
    what the step produced before."""

    def __init__(self, node: str, error: RthtError, record: StepRecord) -> None:
        super().__init__(f'{node}: {error}')
        self.node = node
        self.error = error
        self.record = record


class Loop:
    """The phases of one step called in order, in one process (the lockstep reference scheduler).

    ``links`` (a distributed test, keyed by topic): ``displacement_demand`` reaches the
    transfer phase and ``physical_feedback`` the passivity and numerical phases through
    these relays, as the ``link`` node relays them between the sites; the transfer phase's
    feedback ``j-1`` is site B's own. A relay's None (nothing arrived yet) is the loop at rest.
    """

    def __init__(self, *, numerical: NumericalCore, transfer: TransferCore, rig: RigCore,
                 passivity: PassivityCore, links: Mapping[str, LinkRelay] | None = None) -> None:
        self.numerical = numerical
        self.transfer = transfer
        self.rig = rig
        self.passivity = passivity
        self.links = links
        self._feedback: Any = None  # feedback j-1, for the transfer phase

    def step(self) -> StepRecord:
        """Run step ``j`` (the numerical core's current step); :class:`LoopFault` when a phase refuses."""
        record = StepRecord(step=self.numerical.step_index)
        record.sample = self.numerical.sample()
        node = 'transfer'
        try:
            demand = record.sample
            if self.links is not None:
                record.demand_far, _ = self.links[DISPLACEMENT_DEMAND].relay(record.step, record.sample)
                demand = AT_REST if record.demand_far is None else record.demand_far
            record.command = transfer_update(self.transfer, record.step, demand, self._feedback)
            node = 'rig_sim'
            record.reading = rig_update(self.rig, record.step, record.command)
            feedback = record.reading
            if self.links is not None:
                record.feedback_near, _ = self.links[PHYSICAL_FEEDBACK].relay(record.step, record.reading)
                feedback = AT_REST if record.feedback_near is None else record.feedback_near
            node = 'passivity'
            record.energy, record.damper_rate = passivity_update(self.passivity, feedback, record.sample)
            node = 'numerical'
            numerical_update(self.numerical, feedback, Damping(record.damper_rate))
        except RthtError as error:
            raise LoopFault(node, error, record) from error
        self._feedback = record.reading
        return record


@dataclass
class Tick:
    """What one tick of a :class:`TickedLoop` produced: ``closed`` is step ``k-1`` completed (its
    reading, energy, ``c_D``: None at tick 0), ``opened`` step ``k``'s sample and command (None
    once the test's steps are done)."""

    index: int
    closed: StepRecord | None
    opened: StepRecord | None


class TickedLoop:
    """The phases of :class:`Loop`, in the same order, cut at the rig's sampling instant: what a
    single real-time target runs at each deadline (all the loop in one process, in time).

    Tick ``k`` (due at ``t_0 + k h``) reads the rig's sensors at the end of the period that
    command ``k-1`` was held over (``rig_update``), runs the passivity phase of step ``k-1`` and
    advances the numerical substructure ``k-1 -> k``; then it takes sample ``k`` and makes
    command ``k`` (with feedback ``k-1``), which the rig holds over the next period. So the
    feedback that answers demand ``k`` is read one period after the demand was made: a loop
    latency of one period, the rig's own hold, which lockstep models too. The calls to the
    cores are exactly :class:`Loop`'s, in its order, so a run of ``steps + 1`` ticks equals the
    lockstep run of ``steps`` steps sample for sample, whatever the wall clock did. ``before``
    (optional) runs at the start of each tick: the step boundary where run-time parameter
    changes are applied.
    """

    def __init__(self, *, numerical: NumericalCore, transfer: TransferCore, rig: RigCore,
                 passivity: PassivityCore, steps: int) -> None:
        self.numerical = numerical
        self.transfer = transfer
        self.rig = rig
        self.passivity = passivity
        self.steps = steps
        self._open: StepRecord | None = None  # step k-1: sample and command made, reading pending
        self._feedback: Any = None  # feedback k-2 -> k-1 for the transfer phase
        #: The step the latest tick completed (also when its transfer phase then refused step k).
        self.closed: StepRecord | None = None

    def tick(self, index: int) -> Tick:
        """Run tick ``index``; :class:`LoopFault` (with what the step made) when a phase refuses."""
        closed = self._open
        self.closed = None
        opened: StepRecord | None = None
        node = 'rig_sim'
        try:
            if closed is not None:
                closed.reading = rig_update(self.rig, closed.step, closed.command)
                node = 'passivity'
                closed.energy, closed.damper_rate = passivity_update(self.passivity, closed.reading, closed.sample)
                node = 'numerical'
                numerical_update(self.numerical, closed.reading, Damping(closed.damper_rate))
                self._feedback = closed.reading
                self.closed = closed
            self._open = None
            if self.numerical.step_index >= self.steps:
                return Tick(index, closed, None)
            opened = StepRecord(step=self.numerical.step_index)
            opened.sample = self.numerical.sample()
            node = 'transfer'
            opened.command = transfer_update(self.transfer, opened.step, opened.sample, self._feedback)
        except RthtError as error:
            # The refused step: the one being closed, or (transfer) the one being opened, whose
            # predecessor is then complete in :attr:`closed`.
            record = opened if node == 'transfer' else closed
            raise LoopFault(node, error, record if record is not None else StepRecord(step=index)) from error
        self._open = opened
        return Tick(index, closed, opened)
