"""Task graphs mapped onto one processor: the identifier (Sect. 5.1) and the control law (Sect. 5.2).

Shared by the uniprocessor, the dual-rate and the pipeline's one-processor
groups, and by every architecture's control processor.  A program runs its
steps in the order of the graph (the order the thesis lists them).
"""

from __future__ import annotations

from archsim.algorithms.control_graph import MODEL_STEPS, control_graph, n_params_ctl
from archsim.algorithms.rls_graph import rls_graph
from archsim.arch.des import Task
from archsim.arch.interconnect import Link
from archsim.arch.processor import OpTimes

#: Theta as the identifier holds it (recursion) and as the controller receives it.
THETA_CTL = "theta->ctl"


def identifier_on_cpu(n: int, cpu: str, ops: OpTimes, *, tag: str, every: int = 1) -> list[Task]:
    """Steps 1-7 in order on one processor; steps 1 and 2 wait for the previous update's Theta, P.

    Step 6 provides ``f"{tag}.theta"`` (Theta(k) on this processor).
    """
    g = rls_graph(n)
    tasks = []
    for s in g.steps:
        waits = ()
        if s.name == "1":
            waits = ((f"{tag}.theta", -every),)
        elif s.name == "2":
            waits = ((f"{tag}.P", -every),)
        provides = (f"{tag}.theta",) if s.name == "6" else (f"{tag}.P",) if s.name == "7iii" else ()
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
    w = n * n_params_ctl(n) if words is None else words
    return Task(name, (sender, bus), link.transfer_us(w), kind="transfer", after=(after,),
                provides=(THETA_CTL,), step="theta")


def control_tasks(n: int, cpu: str, ops: OpTimes, *, theta: str = THETA_CTL, mode: str = "fresh",
                  steps: tuple[str, ...] | None = None, latch_first: bool = False) -> list[Task]:
    """The control law (Sect. 5.2) on one processor.

    Parameters
    ----------
    theta : str
        The datum carrying Theta to this processor.
    mode : {"fresh", "newest", "none"}
        ``fresh``: the model steps wait for Theta(k) of this sample (thesis
        Sect. 5.3.1: "as soon as Theta(k) is computed ... controller can
        start"); ``newest``: the controller latches whatever Theta it has when
        it starts the sample (the lag N follows from the schedule).
    steps : tuple of str, optional
        A subset of the graph (the dual-rate split); default all.
    """
    g = control_graph(n)
    chosen = g.names if steps is None else steps
    tasks = []
    first = True
    for s in g.steps:
        if s.name not in chosen:
            continue
        after = tuple(a for a in s.after if a in chosen)
        waits, latches = (), ()
        if mode == "fresh" and s.name in MODEL_STEPS and s.name != "yc":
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
