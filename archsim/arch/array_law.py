"""The control law on the SIMD array's PEs (``law_on = "pes"``), not on a separate control processor.

Each step of the law's task graph runs where its split allows
(:class:`archsim.algorithms.taskgraph.Step`): a step split over joints (``n``)
or velocity products (``m``) in blocks over the k PEs, as the identifier's
steps are (:func:`archsim.arch.partition.block_split`; the joints in the same
blocks as the identifier's outputs); a step that cannot split (``none``: the
Gaussian elimination, the back substitution, actc-predict's prediction) on
one PE, the *law PE*: the last, which holds the fewest rows of P and, with
more PEs than joints, no output of the identifier.

Data move on the array's one bus as in Sets 1-4 (Sect. 5.3.1), with the CU as
the only broadcaster:

- the measurement y (the graph's ``y``: its words) is broadcast by the CU at
  the sample instant;
- a step's output read by a step split the same way stays on its PE;
- the output of the law PE's step read by a split step: sent to the CU and
  broadcast (``<step>.<datum>.send``, ``.bcast``);
- a split step's output read by a step of another split: every part to the CU,
  which broadcasts the whole (``<step>.<datum>.ret.peI``, ``.bcast``);
- read by the law PE's step: every other PE sends its part to it (``.ret.peI``);
- Theta: the identifier's PEs send their columns to the law PE
  (:func:`archsim.arch.array.array_identifier`'s ``theta_at``), which provides
  the controller's datum; the desired path (``yd``) and the law's own past
  torques are in the PEs' memories, as they are in the control processor's.

The model steps read Theta as on the control processor
(:func:`archsim.arch.programs.control_tasks`): ``fresh``, each part of a model
step waits for Theta(k) gathered on the law PE, and the first one latches it
(the lag datum); ``newest``, the law's first task latches the newest Theta
there (every PE computes with that version: its columns are double-buffered).
"""

from __future__ import annotations

from archsim.algorithms.taskgraph import Step, TaskGraph
from archsim.des.plan import Task
from archsim.arch.interconnect import Link
from archsim.arch.partition import block_split
from archsim.arch.processor import OpTimes
from archsim.arch.programs import THETA_CTL

#: Where the control law runs on the array (config key ``law_on``).
LAW_ON = ("cpu", "pes", "pes-reserved")


def law_pe(k: int, prefix: str = "array") -> str:
    """The PE that runs the law's steps that cannot split (the last)."""
    return f"{prefix}.pe{k}"


def law_on_array(g: TaskGraph, model_steps: tuple[str, ...], k: int, ops: OpTimes, link: Link, *,
                 prefix: str = "array", mode: str = "fresh", theta: str = THETA_CTL) -> list[Task]:
    """The law ``g`` on the k PEs of an array (module docstring); the last step's tasks put the torque out."""
    cu, bus = f"{prefix}.cu", f"{prefix}.bus"
    pes = [f"{prefix}.pe{i + 1}" for i in range(k)]
    home = k - 1                                  # index of the law PE
    steps = {s.name: s for s in g.steps}
    place = {s.name: _placement(s, k, home) for s in g.steps}
    tasks: list[Task] = []
    made: set[str] = set()

    def add(task: Task) -> str:
        if task.name not in made:
            made.add(task.name)
            tasks.append(task)
        return task.name

    def name(step: str, i: int) -> str:
        return step if steps[step].split == "none" else f"{step}.pe{i + 1}"

    def moved(a: str, s: Step, i: int) -> list[str]:
        """What part i of step s waits for from step a: a's parts, moved to where s's part runs."""
        src, words = place[a], sum(g.sizes[d] for d in steps[a].outputs if d in s.inputs)
        if src == place[s.name] or set(src) == {i}:   # split the same way, or all on this PE: it stays
            return [name(a, i)]
        if set(src) == {home}:              # the law PE's result to a split step: via the CU's broadcast
            sent = add(Task(f"{a}.send", (pes[home], bus), link.transfer_us(words), activity="transfer",
                            after=(name(a, home),), step=a))
            return [add(Task(f"{a}.bcast", (cu, bus), link.broadcast_us(words), activity="broadcast", after=(sent,),
                             step=a))]
        to_home = set(place[s.name]) == {home}  # a split result to the law PE: the other PEs send their parts
        rets = [add(Task(f"{a}.ret.pe{j + 1}", (pes[j], bus), link.transfer_us(words * src[j] // steps[a].extent),
                         activity="transfer", after=(name(a, j),), step=a)) if not (to_home and j == home) else name(a, j)
                for j in src]
        if to_home:
            return rets
        # split another way: every part to the CU, which broadcasts the whole
        return [add(Task(f"{a}.bcast", (cu, bus), link.broadcast_us(words), activity="broadcast", after=tuple(rets),
                         step=a))]

    latched = False
    for s in g.steps:
        for i, items in place[s.name].items():
            after = []
            if "y" in s.inputs and not any("y" in steps[a].outputs for a in s.after):  # the measurement
                after.append(add(Task("y.bcast", (cu, bus), link.broadcast_us(g.sizes["y"]), activity="broadcast",
                                      step=s.name)))
            for a in s.after:
                after += moved(a, s, i)
            waits, latches = (), ()
            if mode == "fresh" and s.name in model_steps and "theta" in s.inputs:
                waits = ((theta, 0),)
                latches, latched = ((theta,), True) if not latched else ((), True)
            elif mode == "newest" and not latched:
                latches, latched = (theta,), True
            work = s.ops if items == s.extent else s.part_ops(items)
            add(Task(name(s.name, i), (pes[i],), ops.cost_us(work), after=tuple(after), waits=waits,
                     latches=latches, step=s.name))
        for c in g.steps:                   # s's results on their way at once (its PEs' next tasks in program order)
            if s.name in c.after:
                for i in place[c.name]:
                    moved(s.name, c, i)
    return tasks


def _placement(s: Step, k: int, home: int) -> dict[int, int]:
    """PE index -> items of ``s`` it computes: blocks of the extent, or all on the law PE (a step that cannot
    split, or a reduction: its partial results would have to be combined somewhere)."""
    if s.split == "none" or s.is_reduction:
        return {home: s.extent}
    return {i: items for i, items in enumerate(block_split(s.extent, k)) if items}


def output_tasks(g: TaskGraph, k: int) -> tuple[str, ...]:
    """The tasks of the law's last step (they put the torque out)."""
    last = g.steps[-1]
    if last.split == "none":
        return (last.name,)
    return tuple(f"{last.name}.pe{i + 1}" for i in _placement(last, k, k - 1))
