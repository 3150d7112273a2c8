"""``archsim reproduce chapter3``: the Chapter 3 claims T14-T18 and the algorithm x architecture trade-off.

The claims (:mod:`archsim.experiments.chapter3_claims`, read as docs/chapter3.md registers) run on the
ideal computer; T14's and T15's runs log the controllers' state (their identified models) and run in this
process, the rest go through the executor (:func:`archsim.runner.distributed.run_configs`: Dask, result
store, resume).  The trade-off (:mod:`archsim.experiments.tradeoff`) puts every algorithm of recommend's
space ``all`` on the cheapest machine that keeps up at the thesis's 25 us and runs it under that machine's
DES timing.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pandas as pd

from archsim.experiments import chapter3_claims as c3
from archsim.experiments import controller_windows
from archsim.experiments.reproduce import package_versions, summaries
from archsim.loop import registry
from archsim.loop.config import LoopConfig
from archsim.runner.distributed import Executor, run_configs
from archsim.version import __version__


def _logged(cfg: LoopConfig) -> dict:
    """One run with the controller's state logged: its summary, parameter change and (DAPC) the median |z|
    of its identified zeros per joint."""
    from archsim.algorithms import dapc  # noqa: PLC0415 - numba: the claim's own
    from archsim.loop.run import simulate  # noqa: PLC0415

    r = simulate(cfg, record_state=True)
    n = r.q_rad.shape[1]
    theta = registry.controller(cfg.controller).parameters(r.ctrl_state, n)
    out = {"summary": r.summary(), "change": c3.parameter_change(theta), "samples": len(theta)}
    if cfg.controller == "dapc":
        out["zeros"] = c3.median_zeros(dapc.identified_zeros(theta.reshape(-1, theta.shape[-1])).reshape(len(theta), n))
    return out


def _state_results(base: LoopConfig) -> dict[str, dict]:
    """T14's runs (:func:`_logged`) by controller."""
    return {cfg.controller: _logged(cfg) for cfg in c3.state_runs(base).values()}


def _dapc_beside(base: LoopConfig, runs: dict[str, dict]) -> tuple | None:
    """DAPC at the smallest guess factor at which it does not fail (T16's window), logged: reported beside
    T15's run, (factor, median |z| per joint, summary); None if it fails at every factor."""
    w = c3.window({f: runs[c3.guess_label("dapc", f)] for f in c3.GUESS_FACTORS})
    if not w:
        return None
    got = _logged(c3.state_runs(base)["T14.dapc"].with_values({"controller.dapc.guess_factor": w[0]}))
    return w[0], got["zeros"], got["summary"]


def judge(state: dict[str, dict], runs: dict[str, dict], beside=None) -> list[tuple[str, str, tuple]]:
    """(claim, algorithm, (measured, agrees, why)) of T14-T18 from the state runs and the loop runs by label;
    ``beside``: T15's run at a guess that works (:func:`_dapc_beside`)."""
    s = {c: e["summary"] for c, e in state.items()}
    out = [("T14", ", ".join(c3.SECT_3_10), c3.judge_t14(s, {c: e["change"] for c, e in state.items()})),
           ("T15", "dapc", c3.judge_t15(state["dapc"]["zeros"], s["dapc"], beside))]
    guesses = {c: {f: runs[c3.guess_label(c, f)] for f in c3.GUESS_FACTORS} for c in c3.SECT_3_10 + c3.BESIDE}
    by_member = {0: guesses} | {m: {c: {f: runs[c3.member_label(c, f, m)] for f in c3.GUESS_FACTORS} for c in guesses}
                                for m in range(1, c3.GUESS_MEMBERS)}
    measured, agrees, why = c3.judge_t16(guesses)
    out.append(("T16", ", ".join(c3.SECT_3_10), (f"{measured}; {c3.t16_spread(by_member)}", agrees, why)))
    conditions = [(v, m, n) for v in c3.SPEEDS_M_S for m in c3.PAYLOADS_KG for n in c3.NOISES_RAD]
    by_alg = {}
    for ctrl, ident in c3.DISCUSSED:
        name = c3.algorithm_name(ctrl, ident)
        by_alg[name] = [runs[c3.condition_label("T17", name, *c)] for c in conditions]
    by_seed = {c3.NOISE_SEED: by_alg}
    noisy = max(c3.NOISES_RAD)
    for seed in c3.SPREAD_SEEDS:  # the noisy conditions with another seed, the noise-free ones as they are
        by_seed[seed] = {name: [runs[c3.seed_label(name, v, m, seed)] if n == noisy else r
                                for (v, m, n), r in zip(conditions, rs)] for name, rs in by_alg.items()}
    for ctrl, ident in c3.DISCUSSED:
        if ctrl == "actc":
            name = c3.algorithm_name(ctrl, ident)
            keep = lambda d: {a: r for a, r in d.items() if a == name or not a.startswith("actc")}  # noqa: E731
            measured, agrees, why = c3.judge_t17(keep(by_alg), name)
            spread = c3.t17_spread({seed: keep(d) for seed, d in by_seed.items()}, name)
            out.append(("T17", name, (f"{measured}; {spread}", agrees, why)))
    plain = [(v, m, 0.0) for v in c3.SPEEDS_M_S for m in c3.PAYLOADS_KG]
    non_adaptive = {c: [runs[c3.condition_label("T18", c, *p)] for p in plain] for c, _ in c3.NON_ADAPTIVE}
    actc = [runs[c3.condition_label("T18", "actc", *p)] for p in plain]
    out.append(("T18", ", ".join(c for c, _ in c3.NON_ADAPTIVE), c3.judge_t18(non_adaptive, actc)))
    return out


def entry(claim_id: str, algorithm: str, robot: str, measured: str, agrees: bool, why: str) -> dict:
    """One row of the claims table."""
    c = c3.CLAIM_BY_ID[claim_id]
    row = {"claim": claim_id, "identifier": algorithm, "robot": robot, "section": c.section, "thesis": c.thesis,
           "reading": c.reading, "archsim": measured, "agrees": bool(agrees)}
    if not agrees:
        row["explanation"] = why or "see archsim column"
    return row


def run_chapter3(out_dir: str | Path, executor: Executor = Executor(), store: str | Path | None = None,
                 base: LoopConfig | None = None, with_tradeoff: bool = True) -> dict:
    """Run the Chapter 3 claims and the trade-off, write their files into ``out_dir``; return the document."""
    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    store = Path(store) if store is not None else out / "store"
    base = base or LoopConfig()
    state = _state_results(base)
    loops = {**c3.loop_runs(base), **controller_windows.window_runs(base)}
    table = run_configs(list(loops.values()), store, executor, labels=[{"label": k} for k in loops], label="chapter3")
    runs = summaries(table)
    entries = [entry(cid, alg, base.robot, *judged) for cid, alg, judged in judge(state, runs, _dapc_beside(base, runs))]
    doc = {"archsim_version": __version__, "claims": entries, "figures": [],
           "zeros_dapc": [float(z) for z in state["dapc"]["zeros"]],
           "simulations": int(len(table)) + len(state), "tradeoff": [],
           "controller_windows": controller_windows.windows(runs)}
    trade = None
    if with_tradeoff:
        from archsim.experiments.tradeoff import tradeoff  # noqa: PLC0415
        from archsim.report.tradeoff_plot import plot_cost_vs_error  # noqa: PLC0415

        trade = tradeoff(store, executor, base=base)
        trade.table.to_csv(out / "tradeoff.csv", index=False)
        plot_cost_vs_error(trade, str(out / "cost_vs_error.png"))
        doc["figures"].append("cost_vs_error.png")
        doc["tradeoff"] = json.loads(trade.table.to_json(orient="records"))
    doc["made_with"] = package_versions()
    (out / "claims.json").write_text(json.dumps(doc, indent=2) + "\n")
    pd.DataFrame(entries).to_csv(out / "claims.csv", index=False)
    (out / "report.md").write_text(report_markdown(doc, trade))
    return {**doc, "wall_s": round(time.perf_counter() - t0, 2)}


def _md(text) -> str:
    return str(text).replace("|", "\\|")


def report_markdown(doc: dict, trade=None) -> str:
    """report.md: the conditions, the claims table, where archsim disagrees, the trade-off and its plot."""
    lines = ["# archsim reproduction of Waknis 1988, Chapter 3", "",
             f"archsim {doc['archsim_version']}; made with "
             + ", ".join(f"{k} {v}" for k, v in doc["made_with"].items()) + " (docs/versions.md).",
             "Claims T14-T18 as registered in advance (docs/chapter3.md): the PUMA 600 along the Sect. 3.10 move, "
             "T = 16 ms, the ideal computer (no lag, no control delay), each controller at its settings rule; "
             "verdicts: tracks <= 0.05 rad, fails > 0.2 rad or diverged.", "",
             "| claim | algorithm | section | thesis | reading | archsim | agrees |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for e in doc["claims"]:
        lines.append("| " + " | ".join(_md(e[k]) for k in ("claim", "identifier", "section", "thesis", "reading",
                                                           "archsim")) + f" | {'yes' if e['agrees'] else '**no**'} |")
    lines += ["", "## Where archsim disagrees, and why", ""]
    lines += [f"- **{e['claim']}, {e['identifier']}**: {e['explanation']}" for e in doc["claims"] if not e["agrees"]]
    lines += [""] + controller_windows.markdown(doc["controller_windows"])
    if trade is not None:
        lines += ["", trade.markdown()]
    lines += ["", "## Figures", ""] + [f"![{f}]({f})" for f in doc["figures"]]
    return "\n".join(lines) + "\n"
