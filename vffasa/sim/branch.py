"""Branching a running simulation: one shared prefix, several continuations, each run once.

Seeded runs that differ only in their scenario's future share an exact prefix: the ``paper``
run and the three ``fault-*`` runs of one controller, allocator and seed are the same run, bit
for bit, until t = 2.0 s (sine tracking vs base shift vs weight ramps start there); the 50-,
75- and 100-N pushes are the same run until the push starts at 1.0 s. :func:`plan` turns a set of
such scenarios into a tree (:class:`BranchNode`): the root is simulated from t = 0 to the first
time two of them can differ (:func:`divergence_time`), then it *branches* into one continuation
per group of scenarios that still agree, and so on down to one leaf per scenario.
:func:`vffasa.sim.simulate` takes a :class:`Brancher` and switches the future of its scenario
(reference, pushes, weight schedule, metadata) at each branch tick.

**How a branch is made: ``os.fork()``.** At a branch tick the process forks one child per
continuation but the last, one after another — it starts the next child only once the previous
one has finished its whole subtree and sent its results back through a pipe (pickled) — and then
goes on as the last continuation itself. So one group never runs more than one process at a time
(no oversubscription of the machine's cores), and a child is an exact memory copy of its parent
at the branch tick: the plant, the controller (VF-MPC's Riccati and warm state, the observer),
the allocator (ProxSuite workspaces, warm starts, active sets), the noise generator, the velocity
filter, the recorder and the fall detector are all *the same bits* as in an independent run at
that tick, by construction. The alternative — an explicit snapshot and restore of every stateful
part — was not taken: a ProxSuite QP object cannot be copied (``copy.deepcopy`` of a dense QP
segfaults), rebuilding one gives a different warm state, and every future stateful part would
have to remember to join the snapshot; a fork needs none of that. The costs of a fork are a
copy-on-write page table (milliseconds) and that it exists only on POSIX: where ``os.fork`` is
missing (Windows) :data:`FORK_AVAILABLE` is false and callers run each scenario independently
(:func:`vffasa.branched_runs.execute_branched` does, with the same results).

**What is switched, and why it is exact.** Until the branch tick every continuation's inputs are
equal: :func:`divergence_time` is the earliest start of a component that is not common to two
scenarios (a push, a sine, a shift, a weight ramp, a height step, each of which has no effect
before its start), and the branch tick is the first plant step at or after it. At the branch
tick the continuation gets its own reference function, push schedule and weight schedule, built
as :func:`vffasa.sim.simulate` builds them. One detail keeps the allocator's own state exact:
the QP allocator recognises a weight change by the *identity* of the :class:`Weights` object
(immutable weights), and a changed identity re-equilibrates its ProxSuite problem. An
independent run changes the object only when the weights' values change; the continuation's
weight schedule therefore keeps handing the allocator the object it already holds
(:class:`_AdoptedWeights`) until its values differ from that object's.

**What comes back.** The caller of :func:`vffasa.sim.simulate` finds in :attr:`Brancher.node` the
leaf this process ended as; a forked child hands its results (and those of its own children) to
:meth:`Brancher.deliver`, which sends them to its parent and ends the child (``os._exit``). A
child that dies without sending (killed, a crash in native code) costs only its own subtree:
:attr:`Brancher.collected` holds a failure for each of its leaves and every other leaf's
result. A run that ends (falls, diverges, fails) before a branch tick ends so in every
continuation below it: its continuations are forked at the end (:meth:`Brancher.settle`) and each
finishes with its own scenario's metadata.
"""

from __future__ import annotations

import math
import os
import pickle
import signal
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from vffasa.allocation.base import Weights
from vffasa.controllers.base import Reference
from vffasa.errors import ScenarioError
from vffasa.orphans import parent_death_signal
from vffasa.robot import Robot
from vffasa.sim.scenarios import (
    BaseShift,
    Component,
    HeightStep,
    Push,
    Scenario,
    SineTracking,
    WeightRamp,
)
from vffasa.sim.schedules import PushSchedule, WeightSchedule

__all__ = [
    "FORK_AVAILABLE",
    "BranchNode",
    "Brancher",
    "LeafResult",
    "branch_tick",
    "divergence_time",
    "plan",
]

#: Whether this platform can branch a run (``os.fork``: POSIX).
FORK_AVAILABLE = hasattr(os, "fork") and hasattr(os, "waitpid")


def _start(c: Component) -> float:
    """The time [s] before which a component has no effect on the run."""
    if isinstance(c, HeightStep):
        return c.time
    if isinstance(c, (SineTracking, BaseShift, Push, WeightRamp)):
        return c.start
    raise ScenarioError(f"unknown scenario component {type(c).__name__}")


def divergence_time(a: Scenario, b: Scenario) -> float:
    """The earliest time [s] at which runs of ``a`` and ``b`` can differ (``inf``: never).

    Scenarios with another duration, start height, scaling, gait or terrain differ from 0 s;
    otherwise the earliest start of a component that only one of them has (phases and names are
    report labels and do not act on the run).
    """
    if (a.duration, a.start_height, a.scale_length, a.scale_force) != (
        b.duration,
        b.start_height,
        b.scale_length,
        b.scale_force,
    ):
        return 0.0
    if a.gait is not None or b.gait is not None or a.terrain is not b.terrain:
        return 0.0
    only = [c for c in a.components if c not in b.components]
    only += [c for c in b.components if c not in a.components]
    if len(a.components) != len(b.components) and not only:  # a component repeated in one
        return 0.0
    return min((_start(c) for c in only), default=math.inf)


def branch_tick(t: float, dt: float) -> int:
    """The first plant step ``k`` with ``k dt ≥ t`` (every earlier step is shared)."""
    if math.isinf(t):
        return 2**62
    k = max(0, math.floor(t / dt) - 1)
    while k * dt < t:
        k += 1
    while k > 0 and (k - 1) * dt >= t:
        k -= 1
    return k


@dataclass
class BranchNode:
    """A node of the branch tree: the scenarios that share the run up to :attr:`split`.

    Attributes:
        leaves: Indices (into :func:`plan`'s scenarios) of the runs below this node.
        scenario: The scenario this node's process runs with (its first leaf's).
        split: The plant step at which it branches into :attr:`children` (none for a leaf).
        children: The continuations, each a node.
    """

    leaves: list[int]
    scenario: Scenario
    split: int = -1
    children: list[BranchNode] = field(default_factory=list)

    def simulated_steps(self, n_steps: int, start: int = 0) -> int:
        """Plant steps this subtree simulates, from ``start`` (each shared prefix once)."""
        if not self.children:
            return n_steps - start
        split = min(self.split, n_steps)
        return split - start + sum(c.simulated_steps(n_steps, split) for c in self.children)


def plan(scenarios: Sequence[Scenario], dt: float) -> BranchNode:
    """The branch tree of ``scenarios`` (runs otherwise equal) at plant step ``dt`` [s].

    Two runs whose scenarios never differ (:func:`divergence_time` ``inf``) share one leaf.

    Raises:
        ScenarioError: No scenarios.
    """
    if not scenarios:
        raise ScenarioError("branching needs at least one scenario")
    return _node(list(range(len(scenarios))), scenarios, dt)


def _node(idx: list[int], scenarios: Sequence[Scenario], dt: float) -> BranchNode:
    node = BranchNode(idx, scenarios[idx[0]])
    pairs = [(i, j) for n, i in enumerate(idx) for j in idx[n + 1 :]]
    times = {(i, j): divergence_time(scenarios[i], scenarios[j]) for i, j in pairs}
    t = min(times.values(), default=math.inf)
    if math.isinf(t):
        return node
    groups: list[list[int]] = []
    for i in idx:  # the earliest divergence is an ultrametric: "agree after t" is an equivalence
        for g in groups:
            if times[(g[0], i)] > t:
                g.append(i)
                break
        else:
            groups.append([i])
    node.split = branch_tick(t, dt)
    node.children = [_node(g, scenarios, dt) for g in groups]
    return node


@dataclass(frozen=True)
class LeafResult:
    """One branched run's outcome, as sent back to the parent process.

    Attributes:
        index: Its index in :func:`plan`'s scenarios.
        value: The caller's result (picklable), or ``None`` on an error.
        error: ``None``, or what went wrong.
        wall_s: Wall time of the run's own path [s]: its shared prefix and its continuation,
            not the time its process waited for other branches.
        cpu_s: CPU time of that path [s] (likewise).
    """

    index: int
    value: Any
    error: str | None
    wall_s: float
    cpu_s: float


class _AdoptedWeights:
    """A continuation's weight schedule that keeps the allocator's current object while equal.

    See the module docstring: the QP allocator re-equilibrates on a new :class:`Weights` object,
    and an independent run makes a new one only when the values change.
    """

    def __init__(self, schedule: WeightSchedule, held: Weights) -> None:
        self.schedule = schedule
        self.held: Weights | None = held
        self._last: Weights | None = None

    def at(self, t: float) -> Weights:
        w = self.schedule.at(t)
        if self.held is None:
            return w
        if w is not self._last:
            self._last = w
            if not (w is self.held or w == self.held):
                self.held = None
                return w
        return self.held


class Brancher:
    """Forks a run at the branch ticks of a :func:`plan` tree (see the module docstring).

    Args:
        root: The tree; the run starts with ``root.scenario``.

    Attributes:
        node: The node this process currently runs (after the run: its leaf).
        collected: Results of the branches this process forked (and their subtrees).
        is_child: Whether this process is a forked branch (it must end in :meth:`deliver`).
    """

    def __init__(self, root: BranchNode) -> None:
        if not FORK_AVAILABLE:
            raise ScenarioError("branching a run needs os.fork (POSIX); run each spec alone")
        self.root = root
        self.node = root
        self.collected: list[LeafResult] = []
        self.is_child = False
        self._write_fd = -1
        self._robot: Robot | None = None
        self._plant_robot: Robot | None = None
        self._base: Weights | None = None
        self._t0 = time.perf_counter()
        self._c0 = time.process_time()
        self._waited = 0.0
        self._cpu_before = 0.0  # CPU of the path before this process was forked [s]

    def start(self, scenario: Scenario, robot: Robot, plant_robot: Robot, base: Weights) -> int:
        """Bind the run's models and starting weights; the first branch tick (−1: none).

        Raises:
            ScenarioError: ``scenario`` is not the tree's root scenario.
        """
        if scenario is not self.node.scenario:
            raise ScenarioError("a branched run starts with its plan's root scenario")
        self._robot, self._plant_robot, self._base = robot, plant_robot, base
        return self.node.split if self.node.children else -1

    def fork(self, k: int, held: Weights) -> tuple[Scenario, tuple[Any, Any, Any], int]:
        """Branch at plant step ``k``: fork the continuations but the last, then become it.

        Args:
            k: The plant step (:attr:`BranchNode.split` of the current node).
            held: The weights the allocator holds now.

        Returns:
            The scenario of the continuation this process goes on as, its (reference function,
            push schedule, weight schedule), and its next branch tick (−1: none).
        """
        children = self.node.children
        for child in children[:-1]:
            read_fd, write_fd = os.pipe()
            cpu = self.path_times()[1]
            pid = os.fork()
            if pid == 0:  # the branch: an exact copy of the run at step k
                os.close(read_fd)
                self._become_child(write_fd, cpu)
                return self._enter(child, held)
            os.close(write_fd)
            self._collect(pid, read_fd, child)
        return self._enter(children[-1], held)

    def settle(self, held: Weights) -> Scenario:
        """After the loop: branch at the end for the branch ticks the run never reached.

        Returns:
            The scenario of the leaf this process ends as.
        """
        while self.node.children:
            self.fork(-1, held)
        return self.node.scenario

    def _enter(self, node: BranchNode, held: Weights) -> tuple[Scenario, tuple[Any, Any, Any], int]:
        self.node = node
        scenario = node.scenario
        assert self._robot is not None and self._plant_robot is not None and self._base is not None
        reference: Callable[[float], Reference] = scenario.reference_function(self._robot)
        pushes = PushSchedule(scenario, self._plant_robot)
        weights = _AdoptedWeights(WeightSchedule(self._base, scenario), held)
        return scenario, (reference, pushes, weights), node.split if node.children else -1

    def _become_child(self, write_fd: int, cpu_before: float) -> None:
        self.is_child = True
        self._write_fd = write_fd
        self.collected = []  # the parent keeps its own; this branch reports its subtree only
        self._cpu_before, self._c0 = cpu_before, time.process_time()  # a child's clock starts at 0
        parent_death_signal()  # a branch ends with the process that forked it (Linux)

    def _collect(self, pid: int, read_fd: int, child: BranchNode) -> None:
        """Wait for a branch: read its pickled results to EOF, reap it, note a death."""
        w0 = time.perf_counter()
        chunks = []
        with os.fdopen(read_fd, "rb") as pipe:
            while chunk := pipe.read(1 << 16):
                chunks.append(chunk)
        _, status = os.waitpid(pid, 0)
        self._waited += time.perf_counter() - w0
        try:
            results: list[LeafResult] = pickle.loads(b"".join(chunks))
        except Exception:
            results = []
        got = {r.index for r in results}
        self.collected.extend(results)
        missing = [i for i in child.leaves if i not in got]
        if missing:
            why = _death(status)
            self.collected.extend(LeafResult(i, None, why, 0.0, 0.0) for i in missing)

    def path_times(self) -> tuple[float, float]:
        """Wall and CPU time [s] of this process's path: root prefix to now, waits excluded."""
        cpu = self._cpu_before + time.process_time() - self._c0
        return time.perf_counter() - self._t0 - self._waited, cpu

    def deliver(self, results: Sequence[LeafResult]) -> None:
        """In a branch: send its results and its subtree's to the parent, and end the process."""
        if not self.is_child:
            raise ScenarioError("deliver() is for a forked branch; the root returns its results")
        code = 0
        try:
            data = pickle.dumps([*self.collected, *results], protocol=pickle.HIGHEST_PROTOCOL)
            view = memoryview(data)
            while view:
                view = view[os.write(self._write_fd, view) :]
        except BaseException:
            code = 1
        finally:
            os._exit(code)


def _death(status: int) -> str:
    """Why a branch process sent no result, from its wait status."""
    if os.WIFSIGNALED(status):
        sig = os.WTERMSIG(status)
        try:
            name = signal.Signals(sig).name
        except ValueError:
            name = str(sig)
        return f"branch process died ({name}) before sending its result"
    return f"branch process exited with status {os.WEXITSTATUS(status)} before sending its result"
