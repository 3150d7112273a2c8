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
- a self-tuner's whole graph (capc, alc: no identifier beside it; ``whole``,
  :mod:`archsim.arch.array_self_tuner`): also the previous sample's results
  its recursion reads (P(k-1), Theta(k-1), capc's regressor z(k-1)), moved the
  same way at the end of the previous sample's job and waited for, and a root
  PE for an unsplittable step that reads nothing another step computes;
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

from dataclasses import replace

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
                 prefix: str = "array", mode: str = "fresh", theta: str = THETA_CTL, measured: tuple[str, ...] = ("y",),
                 whole: bool = False) -> list[Task]:
    """The law ``g`` on the k PEs of an array (module docstring); the last step's tasks put the torque out.

    ``whole``: ``g`` is a self-tuner's whole per-sample graph, no identifier beside it
    (:mod:`archsim.arch.array_self_tuner`): its root PE (:func:`root_steps`) and its recursion
    (:func:`previous`) are scheduled.  ``measured``: the graph's names of the sample's measurement,
    broadcast by the CU at the instant.
    """
    cu, bus = f"{prefix}.cu", f"{prefix}.bus"
    pes = [f"{prefix}.pe{i + 1}" for i in range(k)]
    home = k - 1                                  # index of the law PE
    steps = {s.name: s for s in g.steps}
    place = placements(g, k, whole)
    tasks: list[Task] = []
    made: set[str] = set()

    def add(task: Task) -> str:
        if task.name not in made:
            made.add(task.name)
            tasks.append(task)
        return task.name

    def name(step: str, i: int) -> str:
        return step if steps[step].split == "none" else f"{step}.pe{i + 1}"

    def moved(a: str, s: Step, i: int, data: tuple[str, ...] | None = None) -> list[str]:
        """What part i of step s waits for from step a: a's parts, moved to where s's part runs.

        ``data`` given: a's results of the previous sample that s reads (its recursion), moved by
        tasks named after them, in a's job."""
        tag = a if data is None else f"{a}.{'.'.join(data)}"
        data = tuple(d for d in steps[a].outputs if d in s.inputs) if data is None else data
        src, words = place[a], sum(g.sizes[d] for d in data)
        if src == place[s.name] or set(src) == {i}:   # split the same way, or all on this PE: it stays
            return [name(a, i)]
        if set(src) == {home}:              # the law PE's result to a split step: via the CU's broadcast
            sent = add(Task(f"{tag}.send", (pes[home], bus), link.transfer_us(words), activity="transfer",
                            after=(name(a, home),), step=a))
            return [add(Task(f"{tag}.bcast", (cu, bus), link.broadcast_us(words), activity="broadcast", after=(sent,),
                             step=a))]
        to_home = set(place[s.name]) == {home}  # a split result to the law PE: the other PEs send their parts
        rets = [add(Task(f"{tag}.ret.pe{j + 1}", (pes[j], bus), link.transfer_us(words * src[j] // steps[a].extent),
                         activity="transfer", after=(name(a, j),), step=a)) if not (to_home and j == home) else name(a, j)
                for j in src]
        if to_home:
            return rets
        # split another way: every part to the CU, which broadcasts the whole
        return [add(Task(f"{tag}.bcast", (cu, bus), link.broadcast_us(words), activity="broadcast", after=tuple(rets),
                         step=a))]

    def on_their_way(s: Step):
        """s's results moved at once (its PEs' next tasks in program order): to this sample's readers,
        and (``whole``) to the next sample's readers of what it computes last.  A root's are moved when
        its reader comes (the CU's broadcasts run in program order: the others' must not wait for it)."""
        if s.name in roots:
            return
        for c in g.steps:
            if s.name in c.after:
                for i in place[c.name]:
                    moved(s.name, c, i)
            for d, a in previous(g, c) if whole else ():
                if a == s.name:
                    for i in place[c.name]:
                        moved(a, c, i, (d,))

    heard = sum(g.sizes[d] for d in measured if d in g.sizes)  # words of the measurement
    roots = root_steps(g, k, whole)
    if whole and any(d in s.inputs for s in g.steps for d in measured):  # first of the CU's program
        add(Task("y.bcast", (cu, bus), link.broadcast_us(heard), activity="broadcast", step="y"))
    latched = False
    for s in g.steps:
        for i, items in place[s.name].items():
            after = []
            if any(d in s.inputs and not any(d in steps[a].outputs for a in s.after) for d in measured):
                after.append(add(Task("y.bcast", (cu, bus), link.broadcast_us(heard), activity="broadcast",
                                      step=s.name)))  # the measurement, broadcast once at the sample instant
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
        on_their_way(s)
    if not whole:
        return tasks
    # the recursion: a part waits for the previous sample's results it reads, where it runs
    waits_for: dict[str, list[str]] = {}
    for s in g.steps:
        for d, a in previous(g, s):
            for i in place[s.name]:
                waits_for.setdefault(name(s.name, i), []).extend(moved(a, s, i, (d,)))
    done = {t for names in waits_for.values() for t in names}   # each provides "<prefix>.<task>.done"

    def recursive(t: Task) -> Task:
        waits = tuple((f"{prefix}.{x}.done", -1) for x in dict.fromkeys(waits_for.get(t.name, ())))
        provides = (f"{prefix}.{t.name}.done",) if t.name in done else ()
        return replace(t, waits=t.waits + waits, provides=t.provides + provides)

    return [recursive(t) for t in tasks]


def previous(g: TaskGraph, s: Step) -> list[tuple[str, str]]:
    """(datum, step) for each result of the previous sample that ``s`` reads: its ``prev`` (Theta, P), and an
    input no earlier step computes but a later one does (capc's regressor z, made by ``apply``); the step is
    the last one computing the datum."""
    names = g.names
    last = {d: st.name for st in g.steps for d in st.outputs}
    earlier = {d for st in g.steps[: names.index(s.name)] for d in st.outputs}
    data = list(s.prev) + [d for d in s.inputs if d in last and d not in earlier and d not in s.prev
                           and names.index(last[d]) >= names.index(s.name)]
    return [(d, last[d]) for d in data if d in last]


def placements(g: TaskGraph, k: int, whole: bool = False) -> dict[str, dict[int, int]]:
    """Step -> (PE index -> items of it that PE computes).

    A step that cannot split, or a reduction (its partial results would have to be combined somewhere), on
    the law PE (the last); the others in blocks of their extent over the PEs.  ``whole`` (a self-tuner's
    graph, no identifier beside it) and k >= 2: a step that cannot split and reads nothing another step
    computes (a root: capc's nominal torque, from the commanded path alone) runs on the first PE, which
    computes nothing else, so that it runs from the sample instant beside the rest; the splits then use
    PEs 2..k."""
    home = k - 1
    roots = root_steps(g, k, whole)
    split_over = list(range(1, k)) if roots else list(range(k))
    out = {}
    for s in g.steps:
        if s.name in roots:
            out[s.name] = {0: s.extent}
        elif s.split == "none" or s.is_reduction:
            out[s.name] = {home: s.extent}
        else:
            out[s.name] = {split_over[j]: items for j, items in enumerate(block_split(s.extent, len(split_over)))
                           if items}
    return out


def root_steps(g: TaskGraph, k: int, whole: bool) -> set[str]:
    """The steps :func:`placements` puts on the root PE (``whole`` and k >= 2): those that cannot split and
    read nothing another step computes."""
    if not whole or k < 2:
        return set()
    return {s.name for s in g.steps if s.split == "none" and not s.after and not previous(g, s)}


def output_tasks(g: TaskGraph, k: int, whole: bool = False) -> tuple[str, ...]:
    """The tasks of the law's last step (they put the torque out)."""
    last = g.steps[-1]
    if last.split == "none":
        return (last.name,)
    return tuple(f"{last.name}.pe{i + 1}" for i in placements(g, k, whole)[last.name])
