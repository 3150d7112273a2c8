"""The trade-off of Chapter 3: every algorithm on the cheapest machine that keeps up at the thesis's unit.

Waknis 1988, Sect. 3.6: "Arrangement of one processor per joint would be ideal" for the decentralized
self-tuners (Sect. 3.3, 3.7-3.9), while the centralized ones (Sect. 3.4-3.5) and adaptive computed
torque (Sect. 5.2) need "too many computations per sample" for one processor.  This study puts the
claim on one axis: the recommend search (:mod:`archsim.experiments.recommend`) over the space ``all``
(the default space, the non-adaptive baselines and Chapter 3's families, :mod:`archsim.experiments.space`)
with every family at one unit of computation (25 us, Sect. 5.3.1) and one sample period (the loop's,
T = 16 ms, Sect. 3.10), the same robot, trajectory and conditions for every row, and per algorithm the
cheapest candidate that keeps up (recommend's ``cost``; ties: the smaller worst max |e| over the speeds,
then the name).  :meth:`Tradeoff.markdown` writes the table and the sentences on where one processor
per joint wins and where it loses, each computed from the table.

Like with like: a family that sets its own ``period_s`` (Craig's dual rate at 4 ms, the PUMA 560
hierarchy at 0.875 ms) runs at the loop's period here, and the hierarchy's master at the smallest
multiple of it not shorter than its own ``master_period_s`` (the kind requires a multiple).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import pandas as pd

from archsim.experiments.recommend import Search, search
from archsim.experiments.space import Family, Space, candidates, load_space, restrict
from archsim.loop import registry
from archsim.loop.algorithm import Algorithm
from archsim.loop.config import LoopConfig
from archsim.loop.metrics import THRESHOLDS
from archsim.report.tables import cell, markdown_table
from archsim.runner.distributed import Executor

#: The speeds of the trade-off (m/s): the thesis's lowest and highest of Sect. 3.10-5.4 and one between.
SPEEDS_M_S = (1.25, 2.5, 4.25)
#: The thesis's unit of computation (Sect. 5.3.1: "one unit of computation ... in 25 to 30 us").
UNIT_US = 25.0
#: The machine column of an algorithm that no machine of the space keeps up with.
NONE_KEEPS_UP = "none keeps up"
#: Its verdict at every speed.
CANNOT_KEEP_UP = "cannot keep up"
DECENTRALIZED, CENTRALIZED = "decentralized", "centralized"
#: The machine's columns of the table, taken from its candidate's row (units converted to ms).
MACHINE_COLUMNS = ("machine", "kind", "lag_mode", "processors", "cost", "latency_ms", "lag_samples",
                   "control_delay_ms")


def speed_tag(speed_m_s: float) -> str:
    """``v1.25``: the suffix of a speed's columns (``max_abs_error_rad_v1.25``, ``verdict_v1.25``)."""
    return f"v{float(speed_m_s):g}"


def error_column(speed_m_s: float) -> str:
    return f"max_abs_error_rad_{speed_tag(speed_m_s)}"


def verdict_column(speed_m_s: float) -> str:
    return f"verdict_{speed_tag(speed_m_s)}"


def diverged_column(speed_m_s: float) -> str:
    return f"diverged_{speed_tag(speed_m_s)}"


# --- what an algorithm is ----------------------------------------------------------------------------

def structure(algorithm: str) -> str:
    """``decentralized`` if its controller declares a joint graph (each joint's torque from that joint's
    data, :attr:`archsim.contract.Controller.joint_graph`), else ``centralized``."""
    ctrl = registry.controller(algorithm.partition("/")[0])
    return DECENTRALIZED if ctrl.joint_graph is not None else CENTRALIZED


def adaptive(algorithm: str) -> bool:
    """Whether it adapts: a self-tuning controller, or one fed by an identifier that adapts (not ``frozen``);
    the baselines ``ct``, ``pid``, ``pid-gravity`` do not (their declarations: no identifier, no self-tuning)."""
    alg = Algorithm.parse(algorithm)
    ctrl = registry.controller(alg.controller)
    return bool(ctrl.self_tuning or (alg.identifier is not None and registry.identifier(alg.identifier).adapts))


def op_counts(algorithm: str, lag_mode: str | None, n: int) -> dict:
    """Per-sample ``mult``, ``add``, ``div``: its identifier graph's and control graph's totals at n joints,
    the graphs ``archsim optable --algorithm`` prints."""
    alg = Algorithm.parse(algorithm, lag_mode or None)
    graphs = [g for g in (alg.identifier_graph(n), alg.control_graph(n)) if g is not None]
    return {k: int(sum(getattr(g.total, k) for g in graphs)) for k in ("mult", "add", "div")}


# --- the space: one unit, one period ---------------------------------------------------------------

def like_with_like(space: Space, unit_us: float, period_s: float) -> Space:
    """The space at one unit of computation and one sample period (module docstring)."""
    families = []
    for fam in restrict(space, unit_us=[float(unit_us)]).families:
        dims = {**fam.dims, "period_s": [float(period_s)]}
        if "master_period_s" in dims:
            dims["master_period_s"] = [period_s * max(1, math.ceil(m / period_s - 1e-9))
                                       for m in dims["master_period_s"]]
        families.append(Family(fam.index, fam.kind, dims, fam.algorithms))
    return Space(space.name, space.source, space.where, tuple(families), space.text)


def own_periods_ms(space: Space, period_s: float) -> dict:
    """``{kind: [ms, ...]}``: the sample periods the space's families set other than ``period_s`` (what
    :func:`like_with_like` replaces; Craig's dual rate 4 ms, the PUMA 560 hierarchy 0.875 ms)."""
    out: dict[str, list] = {}
    for fam in space.families:
        for p in fam.dims.get("period_s", []):
            if not math.isclose(p, period_s) and 1e3 * p not in out.get(fam.kind, []):
                out.setdefault(fam.kind, []).append(1e3 * p)
    return out


def space_algorithms(space: Space) -> list[str]:
    """Every algorithm name of the space (``actc/thesis``, ``dapc``; lag modes merged), in order of first appearance."""
    return list(dict.fromkeys(a.name for f in space.families for a in f.algorithms))


# --- the table -------------------------------------------------------------------------------------

def _effective(row) -> float:
    e = float(row["max_abs_error_rad"])
    return math.inf if bool(row["diverged"]) or not math.isfinite(e) else e


def with_structure(search_table: pd.DataFrame) -> pd.DataFrame:
    """recommend's table (:func:`archsim.experiments.recommend.summarise`) with ``structure`` and ``adaptive``."""
    if not len(search_table):
        return search_table.assign(structure=pd.Series(dtype=object), adaptive=pd.Series(dtype=bool))
    names = search_table["algorithm"]
    return search_table.assign(structure=[structure(a) for a in names], adaptive=[adaptive(a) for a in names])


def cheapest(search_table: pd.DataFrame, algorithm: str) -> pd.DataFrame | None:
    """The rows (one per speed) of the algorithm's cheapest candidate that keeps up: the lowest cost, then
    the smaller worst max |e| over the speeds (a diverged run counts as infinite), then the name; None if
    the table has no candidate of it (none keeps up)."""
    rows = search_table[search_table["algorithm"] == algorithm] if len(search_table) else search_table
    if not len(rows):
        return None
    keys = [(float(g["cost"].iloc[0]), max(_effective(r) for _, r in g.iterrows()), name)
            for name, g in rows.groupby("config", sort=False)]
    return rows[rows["config"] == min(keys)[2]]


def algorithm_row(search_table: pd.DataFrame, algorithm: str, speeds, n: int) -> dict:
    """The table's row of one algorithm (module docstring; :func:`build_table`)."""
    rows = cheapest(search_table, algorithm)
    out = {"algorithm": algorithm, "structure": structure(algorithm), "adaptive": adaptive(algorithm)}
    if rows is None:
        out.update(op_counts(algorithm, None, n))
        out.update(dict.fromkeys(MACHINE_COLUMNS, math.nan), machine=NONE_KEEPS_UP)
        for v in speeds:
            out.update({error_column(v): math.nan, verdict_column(v): CANNOT_KEEP_UP, diverged_column(v): False})
        return out
    first = rows.iloc[0]
    lag_mode = first["lag_mode"] if isinstance(first["lag_mode"], str) else None
    out.update(op_counts(algorithm, lag_mode, n))
    out.update(machine=first["config"], kind=first["kind"], lag_mode=lag_mode, processors=int(first["processors"]),
               cost=float(first["cost"]), latency_ms=1e3 * float(first["latency_s"]),
               lag_samples=int(first["lag_samples"]), control_delay_ms=1e3 * float(first["control_delay_s"]))
    by_speed = {float(s): r for s, r in zip(rows["speed_m_s"], rows.to_dict("records"))}
    for v in speeds:
        r = by_speed.get(float(v))
        out.update({error_column(v): math.nan if r is None else float(r["max_abs_error_rad"]),
                    verdict_column(v): "not simulated" if r is None else r["verdict"],
                    diverged_column(v): bool(r is not None and r["diverged"])})
    return out


def build_table(search_table: pd.DataFrame, algorithms: list[str], speeds, n: int = 6) -> pd.DataFrame:
    """One row per algorithm (in the order given): what it is, its op counts at n joints, its cheapest
    machine that keeps up and that machine's max |e| and verdict at each speed."""
    return pd.DataFrame([algorithm_row(search_table, a, speeds, n) for a in algorithms])


# --- the result ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Tradeoff:
    """The trade-off: :attr:`table` (one row per algorithm), :attr:`candidates` (every candidate that keeps
    up, at every speed: recommend's rows with ``structure`` and ``adaptive``) and what they were run under."""

    table: pd.DataFrame
    candidates: pd.DataFrame
    speeds: tuple
    conditions: dict = field(default_factory=dict)
    search: Search | None = field(default=None, repr=False, compare=False)

    def title(self) -> str:
        """The conditions every row shares, in one line."""
        return conditions_line(self.conditions)

    def markdown(self) -> str:
        """The table as Markdown, then "Where one processor per joint wins and where it loses"."""
        return markdown(self.table, self.candidates, self.speeds, self.conditions)


def conditions_of(base: LoopConfig, unit_us: float, search_table: pd.DataFrame, own: dict | None = None) -> dict:
    """What every row shares: robot, trajectory (the runs' own, else the loop's), period, unit, noise, payload."""
    def one(column: str, default):
        values = list(dict.fromkeys(search_table[column])) if len(search_table) and column in search_table else []
        return values[0] if len(values) == 1 else default

    return {"robot": one("robot", base.robot), "trajectory": one("trajectory", base.trajectory or "the robot's own"),
            "period_ms": 1e3 * float(base.timing.period_s), "unit_us": float(unit_us),
            "noise_rad": float(base.noise_rad), "payload_kg": float(base.get("plant.payload_kg")),
            "model_scale": float(base.get("model.scale")), "own_periods_ms": dict(own or {})}


def conditions_line(c: dict) -> str:
    """``PUMA 600 (puma600), trajectory thesis, T = 16 ms, unit 25 us, noise-free, no payload, exact nominal model``."""
    robot = "PUMA 600 (puma600)" if c.get("robot") == "puma600" else str(c.get("robot"))
    noise = "noise-free" if not c.get("noise_rad") else f"encoder noise {c['noise_rad']:g} rad"
    payload = "no payload" if not c.get("payload_kg") else f"payload {c['payload_kg']:g} kg"
    model = "exact nominal model" if c.get("model_scale", 1.0) == 1.0 else f"model scale {c['model_scale']:g}"
    own = "; ".join(f"{kind} {', '.join(f'{ms:g}' for ms in periods)} ms"
                    for kind, periods in (c.get("own_periods_ms") or {}).items())
    return (f"{robot}, trajectory {c.get('trajectory')}, T = {c.get('period_ms', math.nan):g} ms"
            + (f" for every machine (the space's own periods, {own}, set to it: like with like)" if own else "")
            + f", unit {c.get('unit_us', math.nan):g} us, {noise}, {payload}, {model}")


def tradeoff(store, executor: Executor = Executor(), speeds=SPEEDS_M_S, unit_us: float = UNIT_US,
             base: LoopConfig | None = None, space: str = "all") -> Tradeoff:
    """Search ``space`` at ``unit_us`` and the loop's period at ``speeds``, and tabulate every algorithm.

    ``store``: a :class:`archsim.runner.store.ResultStore` (the runs are reused from it); ``executor``:
    where the schedules and runs go; ``base``: the loop's configuration (robot, trajectory, period,
    conditions; default :class:`LoopConfig`).
    """
    from archsim.dynamics.robot import load_robot

    base = base or LoopConfig()
    raw = load_space(space)
    sp = like_with_like(raw, unit_us, base.timing.period_s)
    cands = candidates(sp, base.robot, base.trajectory)
    found = search(cands, [float(v) for v in speeds], base, store, executor)
    n = load_robot(base.robot).n
    speeds = tuple(float(v) for v in speeds)
    table = build_table(found.table, space_algorithms(sp), speeds, n)
    return Tradeoff(table, with_structure(found.table), speeds, conditions_of(base, unit_us, found.table,
                                                                        own_periods_ms(raw, base.timing.period_s)),
                    found)


# --- the text: where one processor per joint wins and where it loses ---------------------------------

def _meets(row, requirement_rad: float) -> bool:
    return not bool(row["diverged"]) and float(row["max_abs_error_rad"]) <= requirement_rad


def _first(records: list[dict], key) -> dict | None:
    return min(records, key=key) if records else None


def _by_cost(r: dict) -> tuple:
    return (float(r["cost"]), _effective(r), r["config"])


def _by_error(r: dict) -> tuple:
    return (_effective(r), float(r["cost"]), r["config"])


def per_joint_outcome(cands: pd.DataFrame, speed_m_s: float, requirement_rad: float = THRESHOLDS.tracks_rad) -> dict:
    """At one speed: the cheapest candidate that tracks of each structure (``decentralized``, and
    ``centralized`` among the adaptive ones: like with like, every decentralized controller adapts),
    the best tracking of each (``best_decentralized``, ``best_centralized``, ``best_baseline``: the
    non-adaptive ones), and the ``outcome`` for one processor per joint: ``wins`` (it tracks, and the
    centralized machines do not or cost more, or cost as much with a larger error), ``loses`` (the other
    way round) or ``neither tracks``."""
    rows = cands[cands["speed_m_s"] == float(speed_m_s)].to_dict("records") if len(cands) else []
    dec = [r for r in rows if r["structure"] == DECENTRALIZED]
    cen = [r for r in rows if r["structure"] == CENTRALIZED and r["adaptive"]]
    d = _first([r for r in dec if _meets(r, requirement_rad)], _by_cost)
    c = _first([r for r in cen if _meets(r, requirement_rad)], _by_cost)
    if d is not None and c is not None:
        outcome = "wins" if (float(d["cost"]), _effective(d)) < (float(c["cost"]), _effective(c)) else "loses"
    else:
        outcome = "wins" if d is not None else "loses" if c is not None else "neither tracks"
    return {"speed_m_s": float(speed_m_s), "outcome": outcome, "decentralized": d, "centralized": c,
            "best_decentralized": _first(dec, _by_error), "best_centralized": _first(cen, _by_error),
            "best_baseline": _first([r for r in rows if not r["adaptive"]], _by_error)}


def _error(error: float, diverged: bool) -> str:
    """``0.04 rad``; a diverged run's error is that of the samples before it stopped."""
    if not math.isfinite(float(error)):
        return "diverged"
    return f"{float(error):.4g} rad" + (" before it diverged" if diverged else "")


def _error_text(r: dict) -> str:
    return f"{_error(r['max_abs_error_rad'], bool(r['diverged']))} ({r['verdict']})"


def _on(r: dict) -> str:
    return f"{r['algorithm']} on {r['config']} (cost {float(r['cost']):g})"


def _names(names: list[str]) -> str:
    names = list(names)
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def _speeds(speeds: list[float]) -> str:
    return _names([f"{v:g}" for v in speeds]) + " m/s"


def cost_sentences(table: pd.DataFrame, unit_us: float = UNIT_US) -> list[str]:
    """What one processor per joint costs against the cheapest centralized machines that keep up."""
    kept = table[table["machine"] != NONE_KEEPS_UP]
    dec = kept[kept["structure"] == DECENTRALIZED].to_dict("records")
    cen = kept[kept["structure"] == CENTRALIZED].to_dict("records")
    out = []
    if dec:
        each = "; ".join(f"{r['algorithm']} on {r['machine']}: {int(r['processors'])} processors, cost {r['cost']:g}, "
                         f"torque {r['control_delay_ms']:.3g} ms after its sample" for r in dec)
        verb = "keeps" if len(dec) == 1 else "keep"
        out.append(f"At {unit_us:g} us a unit, {_names([r['algorithm'] for r in dec])} {verb} up on one processor "
                   f"per joint ({each}).")
    for struct in (DECENTRALIZED, CENTRALIZED):
        none = table[(table["machine"] == NONE_KEEPS_UP) & (table["structure"] == struct)]["algorithm"].tolist()
        if none:
            out.append(f"No machine of the space keeps up at {unit_us:g} us with the {struct} {_names(none)}.")
    key = (lambda r: (float(r["cost"]), r["algorithm"]))
    c_adaptive = _first([r for r in cen if r["adaptive"]], key)
    c_any = _first(cen, key)
    d = _first(dec, key)
    if c_adaptive is not None:
        out.append(f"The cheapest centralized adaptive machine that keeps up is {c_adaptive['machine']} running "
                   f"{c_adaptive['algorithm']}: {int(c_adaptive['processors'])} processors, cost "
                   f"{c_adaptive['cost']:g}.")
    if c_any is not None and not c_any["adaptive"] and c_any["cost"] < (c_adaptive or {"cost": math.inf})["cost"]:
        out.append(f"Cheaper still is the non-adaptive {c_any['algorithm']} on {c_any['machine']} (cost "
                   f"{c_any['cost']:g}), which runs on a fixed model.")
    if d is not None and c_adaptive is not None:
        ratio = d["cost"] / c_adaptive["cost"]
        verb = ("wins" if ratio < 1 else "loses" if ratio > 1 else "ties")
        out.append(f"On the cost of keeping up alone one processor per joint {verb}: its cheapest, {d['algorithm']} "
                   f"at cost {d['cost']:g}, is {ratio:.3g} times the cheapest centralized adaptive machine's.")
    return out


def self_tuner_sentence(table: pd.DataFrame) -> list[str]:
    """Chapter 3 alone (the self-tuners, which identify a model of their own): how many of each structure
    keep up; one processor per joint wins where more of its self-tuners keep up (Sect. 3.5 against 3.6)."""
    tuners = table[[registry.controller(a.partition("/")[0]).self_tuning for a in table["algorithm"]]]
    counts = {}
    for struct in (DECENTRALIZED, CENTRALIZED):
        rows = tuners[tuners["structure"] == struct]
        counts[struct] = (int((rows["machine"] != NONE_KEEPS_UP).sum()), len(rows))
    (d_up, d_all), (c_up, c_all) = counts[DECENTRALIZED], counts[CENTRALIZED]
    if not d_all or not c_all:
        return []
    d_share, c_share = d_up / d_all, c_up / c_all
    verb = "wins" if d_share > c_share else "loses" if d_share < c_share else "ties"
    return [f"Among the self-tuners alone (Chapter 3's controllers), {d_up} of {d_all} decentralized and {c_up} of "
            f"{c_all} centralized keep up on some machine of the space: on keeping up, one processor per joint "
            f"{verb}."]


def delay_sentence(table: pd.DataFrame, cands: pd.DataFrame) -> list[str]:
    """The per-joint machines' control delay against the shortest of any centralized adaptive machine that
    keeps up: a decentralized algorithm whose torque comes out sooner wins on delay."""
    dec = table[(table["structure"] == DECENTRALIZED) & (table["machine"] != NONE_KEEPS_UP)].to_dict("records")
    cen = cands[(cands["structure"] == CENTRALIZED) & cands["adaptive"]].to_dict("records") if len(cands) else []
    if not dec or not cen:
        return []
    fastest = min(cen, key=lambda r: (float(r["control_delay_s"]), float(r["cost"]), r["config"]))
    delay_ms = 1e3 * float(fastest["control_delay_s"])
    sooner = [r["algorithm"] for r in dec if r["control_delay_ms"] < delay_ms]
    later = [r["algorithm"] for r in dec if r["control_delay_ms"] >= delay_ms]
    parts = ([f"wins on delay with {_names(sooner)}"] if sooner else []) + (
        [f"loses on it with {_names(later)}"] if later else [])
    return [f"The centralized adaptive machine that keeps up with the shortest control delay is {_on(fastest)}, "
            f"torque {delay_ms:.3g} ms after its sample; one processor per joint " + " and ".join(parts) + "."]


def tracking_sentences(table: pd.DataFrame, speeds) -> list[str]:
    """Whether the decentralized algorithms track on their per-joint machines."""
    dec = table[(table["structure"] == DECENTRALIZED) & (table["machine"] != NONE_KEEPS_UP)].to_dict("records")
    if not dec:
        return []
    out = []
    for r in dec:
        where = [v for v in speeds if r[verdict_column(v)] == "tracks"]
        errors = ", ".join(f"{_error(r[error_column(v)], bool(r[diverged_column(v)]))} ({r[verdict_column(v)]}) "
                           f"at {v:g} m/s" for v in speeds)
        head = f"tracks at {_speeds(where)}" if where else "tracks at no speed"
        out.append(f"{r['algorithm']} on {r['machine']} {head}: {errors}.")
    return out


def speed_sentences(cands: pd.DataFrame, speeds, requirement_rad: float = THRESHOLDS.tracks_rad) -> list[str]:
    """Per speed, the best tracking of each structure and the cheapest machine that tracks."""
    out = []
    for v in speeds:
        o = per_joint_outcome(cands, v, requirement_rad)
        parts = []
        for key, what in (("best_decentralized", "the best decentralized"),
                          ("best_centralized", "the best centralized adaptive"),
                          ("best_baseline", "the best non-adaptive baseline")):
            if o[key] is not None:
                parts.append(f"{what} is {_on(o[key])}, {_error_text(o[key])}")
        d, c = o["decentralized"], o["centralized"]
        if o["outcome"] == "neither tracks":
            verdict = (f"no adaptive machine tracks (max |e| <= {requirement_rad:g} rad) of either structure, so "
                       "neither wins")
        elif d is not None and c is not None:
            verdict = (f"the cheapest adaptive machines that track are {_on(d)} and {_on(c)}: one processor per joint "
                       f"{o['outcome']}")
        else:
            which = d if d is not None else c
            other = CENTRALIZED + " adaptive" if d is not None else DECENTRALIZED
            verdict = (f"the cheapest adaptive machine that tracks is {_on(which)}, and no {other} machine tracks: "
                       f"one processor per joint {o['outcome']}")
        out.append(f"At {v:g} m/s " + "; ".join(parts) + f"; {verdict}.")
    outcomes = {v: per_joint_outcome(cands, v, requirement_rad)["outcome"] for v in speeds}
    summary = [f"{word} at {_speeds([v for v in speeds if outcomes[v] == word])}"
               for word in ("wins", "loses") if word in outcomes.values()]
    tail = [f"neither structure tracks at {_speeds([v for v in speeds if outcomes[v] == 'neither tracks'])}"] \
        if "neither tracks" in outcomes.values() else []
    out.append("In all, one processor per joint " + "; ".join(summary + tail) + "." if summary else
               "In all, " + "; ".join(tail) + ".")
    return out


def _speed_cell(error, verdict, diverged) -> str:
    """``0.0231 tracks``, ``0.358 **fails** (diverged)``, ``**cannot keep up**``: one run's error and verdict."""
    if verdict == CANNOT_KEEP_UP:
        return f"**{CANNOT_KEEP_UP}**"
    shown = f"**{verdict}**" if verdict == "fails" else str(verdict)
    return f"{cell(error)} {shown}" + (" (diverged)" if diverged else "")


def table_markdown(table: pd.DataFrame, speeds) -> str:
    """The table as Markdown, one cell per speed (max |e| in rad and the verdict; a diverged run's error is up to
    where it stopped); the CSV (``Tradeoff.table``) holds every column apart."""
    def opt(x) -> str:
        return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else cell(x)

    shown = pd.DataFrame({
        "algorithm": table["algorithm"], "structure": table["structure"],
        "adaptive": ["yes" if a else "no" for a in table["adaptive"]],
        "ops a sample (mult / add / div)": [f"{m} / {a} / {d}" for m, a, d in zip(table["mult"], table["add"], table["div"])],
        "cheapest machine that keeps up": table["machine"],
        "processors": [opt(x) for x in table["processors"]],
        "lag (samples)": [opt(x) for x in table["lag_samples"]],
        "torque delay (ms)": [opt(x) for x in table["control_delay_ms"]],
    })
    for v in speeds:
        shown[f"{v:g} m/s"] = [_speed_cell(e, k, d) for e, k, d in
                               zip(table[error_column(v)], table[verdict_column(v)], table[diverged_column(v)])]
    return markdown_table(shown, list(shown.columns))


def markdown(table: pd.DataFrame, cands: pd.DataFrame, speeds: Sequence[float], conditions: dict,
             requirement_rad: float = THRESHOLDS.tracks_rad) -> str:
    """The trade-off as Markdown: the conditions, the table, and where one processor per joint wins and loses."""
    unit = float(conditions.get("unit_us", UNIT_US))
    head = (f"## The trade-off: every algorithm on its cheapest machine that keeps up at {unit:g} us\n\n"
            f"Every row: {conditions_line(conditions)}; cost = processors x 25 us / unit; the machine is the "
            f"cheapest candidate of the space that keeps up (ties: the smaller worst max |e|, then the name); "
            f"tracks: max |e| <= {requirement_rad:g} rad, fails: > {THRESHOLDS.fails_rad:g} rad or diverged.\n\n")
    text = (cost_sentences(table, unit) + self_tuner_sentence(table) + delay_sentence(table, cands)
            + tracking_sentences(table, speeds) + speed_sentences(cands, speeds, requirement_rad))
    return (head + table_markdown(table, speeds) + "\n### Where one processor per joint wins and where it loses\n\n"
            + "".join(f"- {s}\n" for s in text))
