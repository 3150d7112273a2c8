"""Task graphs mapped onto one processor: an identifier's update and a control law.

Shared by the uniprocessor, the dual-rate and the pipeline's one-processor
groups, and by every architecture's control processor.  A program runs its
steps in the order of the graph (for the thesis's RLS, the order it lists them).
The graphs are the algorithm's (:class:`archsim.loop.algorithm.Algorithm`):
what the loop then runs.
"""

from __future__ import annotations

from archsim.algorithms.control_graph import n_law_rows
from archsim.algorithms.taskgraph import TaskGraph
from archsim.des.plan import Task
from archsim.arch.interconnect import Link
from archsim.arch.processor import OpTimes
from archsim.errors import ConfigError

#: Theta as the identifier holds it (recursion) and as the controller receives it.
THETA_CTL = "theta->ctl"


def identifier_on_cpu(g: TaskGraph, cpu: str, ops: OpTimes, *, tag: str, every: int = 1) -> list[Task]:
    """An identifier's steps in order on one processor.

    A step that reads the previous update's state (its ``prev``: Theta, P) waits
    for it; the last step writing a state provides ``f"{tag}.<state>"`` (step 6
    of Sect. 5.1 provides ``f"{tag}.theta"``, Theta(k) on this processor).
    """
    last = {d: s.name for s in g.steps for d in s.outputs}
    tasks = []
    for s in g.steps:
        waits = tuple((f"{tag}.{d}", -every) for d in s.prev)
        provides = tuple(f"{tag}.{d}" for d in s.outputs if d in ("theta", "P") and last[d] == s.name)
        tasks.append(Task(f"step{s.name}", (cpu,), ops.cost_us(s.ops), after=tuple(f"step{a}" for a in s.after),
                          waits=waits, provides=provides, step=s.name))
    return tasks


def insert_after(tasks: list[Task], name: str, task: Task) -> list[Task]:
    """``tasks`` with ``task`` placed right after ``name`` in program order."""
    i = next(i for i, t in enumerate(tasks) if t.name == name)
    return tasks[: i + 1] + [task] + tasks[i + 1:]


def theta_transfer(n: int, sender: str, bus: str, link: Link, *, after: str, name: str = "theta.send",
                   words: int | None = None) -> Task:
    """Theta (the rows the controller needs: A', B', C') sent to the control processor."""
    w = n * n_law_rows(n) if words is None else words
    return Task(name, (sender, bus), link.transfer_us(w), activity="transfer", after=(after,),
                provides=(THETA_CTL,), step="theta")


def control_tasks(g: TaskGraph, model_steps: tuple[str, ...], cpu: str, ops: OpTimes, *, theta: str = THETA_CTL,
                  mode: str = "fresh", steps: tuple[str, ...] | None = None, latch_first: bool = False) -> list[Task]:
    """A control law (ACTC's of Sect. 5.2, or a fixed-model one) on one processor.

    Parameters
    ----------
    g, model_steps
        The law's task graph and the steps of it that read the model (Theta for ACTC).
    theta : str
        The datum carrying Theta (or the model terms) to this processor.
    mode : {"fresh", "newest", "none"}
        ``fresh``: the model steps wait for Theta(k) of this sample (thesis
        Sect. 5.3.1: "as soon as Theta(k) is computed ... controller can
        start"); ``newest``: the controller latches whatever Theta it has when
        it starts the sample (the lag N follows from the schedule); ``none``:
        a fixed model, nothing is read.
    steps : tuple of str, optional
        A subset of the graph (the dual-rate split); default all.
    """
    chosen = g.names if steps is None else steps
    tasks = []
    first = True
    for s in g.steps:
        if s.name not in chosen:
            continue
        after = tuple(a for a in s.after if a in chosen)
        waits, latches = (), ()
        if mode == "fresh" and s.name in model_steps and "theta" in s.inputs:
            waits = ((theta, 0),)
            if not any(t.latches for t in tasks):
                latches = (theta,)
        elif mode == "newest" and (first or latch_first) and not any(t.latches for t in tasks):
            latches = (theta,)
        # mode "none": the model is fixed (non-adaptive): no Theta is read
        first = False
        tasks.append(Task(s.name, (cpu,), ops.cost_us(s.ops), after=after, waits=waits, latches=latches,
                          step=s.name))
    return tasks


def cannot_host(cfg, why: str) -> ConfigError:
    """The error for an algorithm an architecture cannot schedule: names both, says why."""
    return ConfigError("--algorithm", cfg.algorithm.label,
                       f"an algorithm that {cfg.name} ({cfg.arch}) can host: {why}", cfg.where)


def identifier_graph(cfg, why: str) -> TaskGraph:
    """The algorithm's identifier graph; an architecture built around an identifier needs one."""
    g = cfg.algorithm.identifier_graph(cfg.n)
    if g is None:
        raise cannot_host(cfg, f"{why}, and {cfg.algorithm.label} computes no identifier update")
    return g


def control_program(cfg, cpu: str, *, mode: str = "fresh", theta: str = THETA_CTL,
                    steps: tuple[str, ...] | None = None) -> list[Task]:
    """The algorithm's control law on ``cpu``; a law whose model nothing identifies (a fixed model, or
    ACTC with a frozen Theta) reads no Theta (mode ``none``)."""
    alg = cfg.algorithm
    return control_tasks(alg.control_graph(cfg.n), alg.model_steps, cpu, cfg.ops, theta=theta,
                         mode=law_mode(cfg, mode), steps=steps)


def law_mode(cfg, mode: str) -> str:
    """``mode`` for a law whose model is identified; ``"none"`` for one that reads no identified Theta."""
    alg = cfg.algorithm
    identified = alg.reads_theta and alg.identifier_graph(cfg.n) is not None
    return mode if identified else "none"
