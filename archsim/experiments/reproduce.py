"""``archsim reproduce thesis``: run claims T1-T12, the gain sweep, and write the report.

T1-T7 and T9 are closed loops on the PUMA 600, run with both identifiers; T8 and
T10-T12 are the identification experiments of Chapter 4 on the three-joint PUMA 560,
which archsim runs under a stabilising PD servo (the thesis calls them open loop;
:mod:`archsim.experiments.openloop`), on two reference paths.

The closed-loop runs go through the executor (:func:`archsim.runner.distributed.run_configs`:
Dask, result store, resume); the few runs whose time series are drawn or whose
Theta is compared with the truth run in this process.  Judgements:
:mod:`archsim.experiments.claims`; the gain sweep: :mod:`archsim.experiments.gainsweep`.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from archsim.version import __version__
from archsim.experiments import claims, closed_loop, split_claim
from archsim.experiments import gainsweep, openloop, reading_tables, readings
from archsim.experiments import windows as lag_windows
from archsim.runner.distributed import Executor, run_configs
from archsim.runner.jobs import ArchSpec
from archsim.loop.run import LoopConfig, simulate
from archsim.loop.timing import Timing

FIGURES = {  # thesis figure -> (run label, caption)
    "fig4_1": ("T1", "Tracking error at 1.5 m/s (thesis Fig. 4.1)"),
    "fig4_2": ("T2", "Tracking error at 4.25 m/s (thesis Fig. 4.2)"),
    "fig5_4": ("T3.N3", "Tracking error with pipelining, N = 3, 1.25 m/s (thesis Fig. 5.4)"),
}
_ROW_KEYS = ("verdict", "max_abs_error_rad", "max_abs_error_arm_rad", "max_abs_error_wrist_rad", "max_error_rad", "speed_m_s", "diverged_at_s", "failure", "gain_max", "gain_median", "lag_samples",
             "control_delay_s", "latency_s", "drift_s")


def summaries(df: pd.DataFrame) -> dict[str, dict]:
    """The executor's table as one summary dict per run label (the judges' input)."""
    out = {}
    for _, r in df.iterrows():
        d = {k: (None if pd.isna(r[k]) else r[k]) if k in r else None for k in _ROW_KEYS}
        for k in ("max_abs_error_rad", "max_abs_error_arm_rad", "max_abs_error_wrist_rad"):
            d[k] = math.nan if d[k] is None else float(d[k])
        out[r["label"]] = d
    return out


def run_thesis(out_dir: str | Path, executor: Executor = Executor(), store: str | Path | None = None,
               identifiers=claims.IDENTIFIERS, gain_sweep: bool = True, base: LoopConfig | None = None) -> dict:
    """Run the reproduction and write its files into ``out_dir``; return the JSON document."""
    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    store = Path(store) if store is not None else out / "store"
    # The thesis as written: Sect. 5.3.2's lagged recursion (lag_mode literal) for both identifiers.
    base = base or LoopConfig(lag_mode="literal")
    ref = claims.thesis_numbers()

    # 1. Every closed loop of T1-T5, T9 and the gain sweep, on the executor.
    configs, archs, labels = [], [], []

    def add(cfg: LoopConfig, label: dict, arch: ArchSpec | None = None) -> None:
        configs.append(cfg)
        archs.append(arch)
        labels.append(label)

    cases = closed_loop.cases(identifiers, base)
    for case, ident, cfg0, _ in cases:
        for label, (cfg, arch) in closed_loop.all_runs(ident, cfg0, ref).items():
            add(cfg, {"label": f"{case}:{label}"}, arch)
    for ident in identifiers:
        for label, cfg, arch in lag_windows.window_configs(ident, base, ref):
            add(cfg, {"label": f"{ident}:{label}"}, arch)
        if gain_sweep:
            for meta, cfg in gainsweep.sweep_configs(ident, base=base):
                add(cfg, {"label": f"{ident}:G.{meta['value']:g}.v{meta['speed_m_s']}.N{meta['lag']}",
                          **{f"g_{k}": v for k, v in meta.items()}})
    for label, cfg in split_claim.runs(base).items():  # T13: the arm/wrist decomposition against the full model
        add(cfg, {"label": f"split:{label}"})
    table = run_configs(configs, store, executor, arch=archs, labels=labels, label="reproduce")
    for line in table.attrs.get("store_report", []):  # files of the store skipped or removed, reruns
        sys.stderr.write(f"archsim: store: {line}\n")
    runs = summaries(table)

    # 2. Judge each claim, per identifier and setting; and where the closed-loop claims hold over the gain setting.
    entries, windows = [], []
    t6 = {graph: claims.judge_t6(graph=graph) for graph in claims.CONTROL_GRAPHS}
    t7 = {(reading, graph): claims.judge_t7(reading, graph) for graph in claims.CONTROL_GRAPHS
          for reading in ("throughput", "latency")}
    static = {**{f"T6 ({graph})": v for graph, v in t6.items()},
              **{f"T7 ({reading}, {graph})": v for (reading, graph), v in t7.items()}}
    for case, ident, _, setting in cases:
        r = {k.split(":", 1)[1]: v for k, v in runs.items() if k.startswith(case + ":")}
        results = closed_loop.judge_all(r, ref)
        if setting == "rule":
            results.update(static)
        for claim_id, (measured, agrees, why) in results.items():
            entries.append(_entry(claim_id, ident, base.robot, closed_loop.mode_of(claim_id), measured, agrees, why,
                                  setting))
    for ident in identifiers:
        r = {k.split(":", 1)[1]: v for k, v in runs.items() if k.startswith(ident + ":W.")}
        windows += lag_windows.windows(ident, r, ref)

    split_runs = {k.split(":", 1)[1]: v for k, v in runs.items() if k.startswith("split:")}
    couplings = {cfg.speed_m_s: split_claim.coupling(cfg) for label, cfg in split_claim.runs(base).items()
                 if split_claim.FULL in label}
    entries.append(_entry("T13", split_claim.SPLIT, base.robot, base.resolved_lag_mode(),
                          *split_claim.judge_t13(split_runs, couplings, claims._fmt)))

    # 2b. Chapter 4: identification on the three-joint PUMA 560 under a stabilising PD servo (T8, T10-T12),
    # on the settled excitation and on the thesis-like move fixed in advance (docs/reproduction.md).
    exps = {path: openloop.run_excitation(duration_s=None, path=path) for path in openloop.PATHS}
    runs4 = {path: openloop.run_chapter4(path=path, exp=exp) for path, exp in exps.items()}
    ch4 = runs4["excitation"]
    for claim_id, ident, (measured, agrees, why) in _chapter4_claims(runs4, exps):
        entries.append(_entry(claim_id, ident, openloop.ROBOT, "none (servo-stabilised identification)", measured, agrees,
                              why, CHAPTER4_SETTING))

    # 3. Gain sweep: measured against predicted lag limits.
    limits = pd.DataFrame()
    if gain_sweep:
        g = table[table["label"].str.contains(":G.", regex=False)].copy()
        g["identifier"], g["param"], g["value"] = g["g_identifier"], g["g_param"], g["g_value"]
        g["lag"], g["speed_m_s"] = g["g_lag"].astype(int), g["g_speed_m_s"]
        sweep = g[["identifier", "param", "value", "speed_m_s", "lag", "verdict", "max_abs_error_rad", "gain_max", "gain_median",
                   "diverged_at_s", "failure"]]
        sweep.to_csv(out / "gain_sweep.csv", index=False)
        limits = gainsweep.lag_limits(sweep)
        limits.to_csv(out / "lag_limits.csv", index=False)

    # 4. Figures: the thesis's Fig. 4.1, 4.2, 5.4 for each identifier, and the gain sweep.
    from archsim.report import plots

    figures = []
    for ident in identifiers:
        loops = claims.loop_runs(ident, base)
        for name, (label, caption) in FIGURES.items():
            path = out / f"{name}_{ident}.png"
            setting = ", P(0) = alpha I and lambda from the rule" if ident == "thesis" else ""
            plots.plot_tracking_error(simulate(loops[label]), str(path), title=f"{caption}, identifier {ident}{setting}")
            figures.append(path.name)
    figures += _chapter4_figures(ch4, out)
    if gain_sweep:
        path = out / "gain_vs_lag.png"
        plots.plot_gain_sweep(pd.read_csv(out / "gain_sweep.csv"), str(path))
        figures.append(path.name)

    speeds = sorted({claims.T1_SPEED, claims.T2_SPEED, claims.T3_SPEED, *claims.T4_SPEEDS,
                     *ref["pipeline"]["high_speeds_m_s"]})
    doc = {
        "archsim_version": __version__,
        "claims": entries,
        "thesis_settings": {"rule": reading_tables.rule_settings(base, speeds) if "thesis" in identifiers else [],
                            closed_loop.SECT_2_7: {k.rsplit(".", 1)[1]: v for k, v in
                                                   closed_loop.sect_2_7(6).items()}},
        "pipeline_lag_by_bus": reading_tables.pipeline_lag_by_bus(ref["pipeline"]["config"]),
        "lag_limits": json.loads(limits.to_json(orient="records")) if len(limits) else [],
        "figures": figures,
        "windows": windows,
        "chapter4": _chapter4_doc(runs4, exps),
        "simulations": int(len(table)),
        "distinct_simulations": int(table["key"].nunique()) if "key" in table.columns else int(len(table)),
        "computed": int(table.attrs.get("computed", 0)),
        "wall_s": round(time.perf_counter() - t0, 2),
    }
    # The files hold only what the same arguments and package versions reproduce bit for bit
    # (`make reference`): how long this run took and how much of it the store had are left out.
    kept = {k: v for k, v in doc.items() if k not in ("computed", "wall_s")}
    kept["made_with"] = package_versions()
    (out / "claims.json").write_text(json.dumps(kept, indent=2) + "\n")
    pd.DataFrame(entries).to_csv(out / "claims.csv", index=False)
    (out / "report.md").write_text(report_markdown(kept, limits))
    return {**kept, "computed": doc["computed"], "wall_s": doc["wall_s"]}


#: The Chapter 4 runs' identifier setting (archsim.experiments.openloop: the RLS and the model reference as the
#: thesis ran its identification examples, Sect. 2.7's P(0) and lambda).
CHAPTER4_SETTING = "P(0) = 1000 I, lambda = 1"


def package_versions() -> dict[str, str]:
    """The versions of the packages whose arithmetic the figures depend on (docs/versions.md)."""
    from importlib.metadata import PackageNotFoundError, version  # noqa: PLC0415

    found = {}
    for dist in ("numpy", "numba", "llvmlite", "pin", "simpy", "pandas", "matplotlib"):
        try:
            found[dist] = version(dist)
        except PackageNotFoundError:
            found[dist] = "absent"
    return found


def _entry(claim_id: str, ident: str, robot: str, lag_mode: str, measured: str, agrees: bool | None, why: str,
           setting: str = "rule") -> dict:
    """One row of the claims table; ``agrees`` None is an inconclusive judgement (T11's power check)."""
    c = claims.CLAIM_BY_ID[claim_id.split()[0]]
    written = readings.reading(claim_id, lag_mode, claims.thesis_numbers())
    entry = {"claim": claim_id, "identifier": ident, "setting": setting, "robot": robot, "section": c.section,
             "thesis": c.thesis, "reading": written or c.reading, "lag_mode": lag_mode, "archsim": measured,
             "agrees": bool(agrees)}
    if agrees is None:
        entry["verdict"] = "inconclusive"
    if not agrees:
        entry["explanation"] = why or "see archsim column"
    return entry


def _chapter4_claims(runs4: dict, exps: dict) -> list:
    """T10, T8, T11, T12 judged on the settled excitation, the thesis-like move's judgement beside each."""
    tracks = openloop.TRACKS_REL

    def judged(path: str) -> dict:
        r = runs4[path]
        s4 = {label: run.summary() for label, run in r.items()}
        out = {
            "T10": claims.judge_t10(s4["position.clean"], tracks, openloop.variation(r["position.clean"])),
            "T8": claims.judge_t8(s4["position.clean"], s4["position.noisy"], tracks),
            "T11": claims.judge_t11(s4["position.clean"], s4["koivo-guo.clean"], tracks, openloop.power(exps[path])),
            "T12": claims.judge_t12(s4["mr.clean"], s4["mr.noisy"], s4["known.clean"], s4["known.noisy"], tracks),
        }
        failed = [f"{run.label} at {run.failed_at_s:.3f} s" for run in r.values() if run.failed_at_s is not None]
        if failed:  # a failed update ends its run (openloop.identify_rls): no claim rests on it unremarked
            out = {k: (m + f"; failed updates: {', '.join(failed)}", False,
                       "; ".join(x for x in (w, "an identifier update failed (covariance lost positive definiteness): "
                                             + ", ".join(failed)) if x)) for k, (m, a, w) in out.items()}
        return out

    settled, move = judged("excitation"), judged("move")
    idents = {"T10": "thesis", "T8": "thesis", "T11": "thesis", "T12": "model-reference"}
    return [(k, idents[k], claims.on_both_paths(settled[k], move[k])) for k in idents]


#: The elements the reproduced Fig. 4.3/4.4 plot (the thesis's P(2,1), P(2,2), P(2,4), P(3,1), P(3,4) among them)
#: and Fig. 4.6's elements of D; 0-based (row, column).
FIG4_ELEMENTS = [("D", (0, 0)), ("D", (1, 1)), ("D", (1, 2)), ("Q", (1,)), ("P", (1, 0)), ("P", (1, 1)),
                 ("P", (1, 3)), ("P", (2, 0)), ("P", (2, 3))]
FIG4_6_ELEMENTS = [("D", (0, 0)), ("D", (1, 1)), ("D", (1, 2))]


def _chapter4_figures(ch4: dict, out: Path) -> list[str]:
    from archsim.report import parameter_plots

    cond = (f"three-joint PUMA 560 under a stabilising PD servo, settled excitation, T = {openloop.PERIOD_S * 1e3:g} ms, P(0) = 1000 I, lambda = 1, "
            f"excitation seed {openloop.SEED}")
    figs = {
        "fig4_3.png": (["position.clean"], FIG4_ELEMENTS, "Fig. 4.3: position-output model (4.31), RLS, noise-free"),
        "fig4_4.png": (["position.noisy", "known.noisy", "mr.noisy"], FIG4_ELEMENTS,
                       "Fig. 4.4: measurement noise sigma = 0.001 rad, RLS and model reference (Sect. 4.3.1)"),
        "fig4_6.png": (["koivo-guo.clean"], FIG4_6_ELEMENTS, "Fig. 4.6: Koivo-Guo model (3.7), RLS, noise-free"),
    }
    names = []
    for name, (labels, elements, title) in figs.items():
        parameter_plots.plot_parameters([ch4[k] for k in labels], elements, str(out / name), f"{title}\n{cond}")
        names.append(name)
    parameter_plots.plot_parameter_errors(list(ch4.values()), str(out / "parameter_errors.png"),
                                          f"Relative parameter error over time (Sect. 4.2-4.4)\n{cond}")
    return names + ["parameter_errors.png"]


def _chapter4_doc(runs4: dict, exps: dict) -> dict:
    def runs(ch4: dict) -> list:
        return [{"label": r.label, "model": r.model, "identifier": r.identifier, "noise_rad": r.noise_rad,
                 "median_rel_error": r.summary(),
                 "last_quarter_rel_error": {k: float(np.median(v[3 * len(v) // 4:])) for k, v in r.errors.items()},
                 "failed_at_s": r.failed_at_s}
                for r in ch4.values()]

    first = next(iter(runs4["excitation"].values()))
    return {
        "robot": openloop.ROBOT,
        "tracks_rel": openloop.TRACKS_REL,
        "variation": openloop.variation(first),
        "runs": runs(runs4["excitation"]),
        "torque_rms_nm": openloop.torque_shares(exps["excitation"]),
        "power": openloop.power(exps["excitation"]),
        "move": {"variation": openloop.variation(next(iter(runs4["move"].values()))), "runs": runs(runs4["move"]),
                 "torque_rms_nm": openloop.torque_shares(exps["move"]), "power": openloop.power(exps["move"]),
                 "duration_s": float(exps["move"].t_s[-1])},
    }


def _t9(r: dict, prefix: str, ref: dict, tag: str) -> dict:
    """T9 judged twice, under the thesis's own timing and under the DES's (docs/reproduction.md)."""
    speeds = ref["pipeline"]["high_speeds_m_s"]
    return {
        f"T9 (thesis timing{tag})": claims.judge_t9([r[f"{prefix}T9t.array.v{s}"] for s in speeds],
                                                    [r[f"{prefix}T9t.pipeline.v{s}"] for s in speeds]),
        f"T9 (DES timing{tag})": claims.judge_t9([r[f"{prefix}T9.array.v{s}"] for s in speeds],
                                                 [r[f"{prefix}T9.pipeline.v{s}"] for s in speeds]),
    }


def _settings_lines(doc: dict) -> list[str]:
    """The thesis RLS's P(0) and lambda the claims table's rows were made at (its 'setting' column)."""
    ts = doc.get("thesis_settings") or {}
    if not ts.get("rule"):
        return []
    s27 = ts.get(closed_loop.SECT_2_7, {})
    lines = ["The thesis RLS's settings ('setting' column): `rule` = P(0) = alpha I and lambda from the rule "
             "(algorithms/rls_rule.py), per speed; `Sect. 2.7` = P(0) = "
             f"{s27.get('alpha', 1000.0):g} I, lambda = {s27.get('lambda', 1.0):g}, the law on Theta(0) for the first "
             f"{s27.get('startup_samples', 0)} samples. The default identifier's `rule` is its own (docs/parameters.md).",
             "", "| speed (m/s) | alpha (rule) | lambda (rule) | N_eff (samples) |", "| --- | --- | --- | --- |"]
    lines += [f"| {r['speed_m_s']:g} | {r['alpha']:.4g} | {r['lambda']:.4f} | {r['n_eff']:.1f} |" for r in ts["rule"]]
    return lines + [""]


def _md(text) -> str:
    """A table cell's text with its pipes escaped (``max |e|`` would otherwise split the cell)."""
    return str(text).replace("|", "\\|")


def report_markdown(doc: dict, limits: pd.DataFrame) -> str:
    lines = [
        "# archsim reproduction of Waknis 1988",
        "",
        f"archsim {doc['archsim_version']}; {doc['simulations']} closed-loop runs asked for by the claims, "
        f"{doc['distinct_simulations']} distinct (the store runs each once).",
        "Made with " + ", ".join(f"{k} {v}" for k, v in doc["made_with"].items()) + " (docs/versions.md).",
        "Verdicts from one set of thresholds (docs/verdicts.md): tracks <= 0.05 rad, fails > 0.2 rad or diverged.",
        "The closed-loop claims (T1-T7, T9; PUMA 600) are run with the thesis's RLS exactly as written (`thesis`) "
        "at the setting of the rule registered in advance (P(0) = alpha I and lambda from the nominal model and the "
        "path, table below) and at Sect. 2.7's (P(0) = 1000 I, lambda = 1, identify-only start-up: a labelled "
        "sensitivity case), and with archsim's default identifier (`kalman`, its settings rule); the Chapter 4 "
        "claims (T8, T10-T12) identify the three-joint PUMA 560 under a stabilising PD servo (docs/reproduction.md).",
        "Each run's max |e| is given over the arm (joints 1-3) and the wrist (joints 4-6), the panels (a) and (b) "
        "of the thesis's Fig. 4.1, 4.2 and 5.4; a claim is judged on both.",
        "",
    ]
    lines += _settings_lines(doc)
    lines += [
        "| claim | identifier | setting | robot | thesis | archsim | agrees |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for e in doc["claims"]:
        cells = (e["claim"], e["identifier"], e.get("setting", ""), e["robot"], e["thesis"], e["archsim"])
        verdict = e.get("verdict") or ("yes" if e["agrees"] else "**no**")
        lines.append("| " + " | ".join(_md(c) for c in cells) + f" | {verdict} |")
    if doc.get("windows"):
        lines += ["", "## Where the closed-loop claims hold: the windows of the identifier's gain setting", "",
                  "The thesis gives no P(0) and no lambda for Chapters 4-5; each closed-loop claim judged as written at "
                  "every setting of a grid fixed in advance, containing the rule's setting ('rule': its value at each "
                  "run's speed) and Sect. 2.7's 1000 I with lambda = 1 (without its start-up) (docs/reproduction.md).", "",
                  "| identifier | setting | lag mode | claim | where it holds |", "| --- | --- | --- | --- | --- |"]
        for w in doc["windows"]:
            lines.append(f"| {w['identifier']} | {w['setting']} | {w['lag_mode']} | {w['claim']} | {_md(w['window'])} |")
    if doc.get("pipeline_lag_by_bus"):
        lines += ["", "## The pipeline's derived lag against its bus cost", "",
                  "The lag N the DES derives for the pipeline (the thesis's RLS scheduled), with free transfers and at "
                  "the shipped bus cost (the lag claims T3, T4 and T9 take N from the thesis, 3; this is where the "
                  "shipped file's N comes from).", "",
                  "| architecture | bus word (us) | shipped | derived N | latency (ms) | keeps its period |",
                  "| --- | --- | --- | --- | --- | --- |"]
        for b in doc["pipeline_lag_by_bus"]:
            lines.append(f"| {b['config']} | {b['bus_word_us']:g} | {'yes' if b['shipped'] else 'no'} | "
                         f"{b['lag_samples']} | {b['latency_s'] * 1e3:.2f} | {'yes' if b['deadline_met'] else 'no'} |")
    if doc.get("chapter4"):
        lines += _chapter4_markdown(doc["chapter4"])
    lines += ["", "## Where archsim disagrees, and why", ""]
    for e in doc["claims"]:
        if not e["agrees"]:
            at = f" ({e['setting']})" if e.get("setting") not in (None, "rule") else ""
            lines.append(f"- **{e['claim']}, {e['identifier']}{at}**{' (inconclusive)' if e.get('verdict') else ''}: "
                         f"{e['explanation']}")
    if len(limits):
        lines += [
            "",
            "## Why the pipelining claims come out as they do: gain against lag",
            "",
            "g = the largest per-sample identifier gain measured on the unlagged run; predicted limit = the largest N",
            "with g < 2 sin(pi / (2 (2N - 1))); measured limit = the largest N for which no lag 1..N diverges",
            "(the bound predicts stability, not accuracy).",
            "",
            "| identifier | setting | speed (m/s) | g | predicted N | measured N | within one | max \\|e\\| at N = 1 | first divergence |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for _, r in limits.iterrows():
            lines.append(f"| {r['identifier']} | {r['param']} = {r['value']:g} | {r['speed_m_s']:g} | {r['gain_max']:.3f} | "
                         f"{r['predicted_lag_limit']} | {r['measured_lag_limit']} | {'yes' if r['agree_within_one'] else 'no'} | "
                         f"{r['error_no_lag_rad']:.3f} | {_md(r['first_failure'] or '-')} |")
    lines += ["", "## Figures", ""] + [f"![{f}]({f})" for f in doc["figures"]]
    return "\n".join(lines) + "\n"


def _chapter4_markdown(c4: dict) -> list[str]:
    """The Chapter 4 section of report.md: the servo's share of the torque, the power check, both paths' errors."""
    lines = ["", "## Chapter 4: identification of the three-joint PUMA 560 under a stabilising PD servo", "",
             "The arm falls away under any open-loop input, so each run is closed loop: feedforward of the reference "
             "path + an independent torque perturbation + a PD servo on the arm's true state (docs/reproduction.md). "
             "Two reference paths: the settled excitation (a multisine around (0, -45, 45) deg; the claims are judged "
             f"on it) and the thesis-like move fixed in advance (Sect. 3.10's joints 1-3 there and back, "
             f"{c4['move']['duration_s']:.2f} s).", "",
             "rms torque per joint (N m), joints 1 / 2 / 3:", "",
             "| path | feedforward | perturbation | servo | total |", "| --- | --- | --- | --- | --- |"]
    for path, part in (("settled excitation", c4), ("thesis-like move", c4["move"])):
        t = part["torque_rms_nm"]
        lines.append(f"| {path} | " + " | ".join(" / ".join(f"{x:.1f}" for x in t[k])
                                               for k in ("feedforward", "perturbation", "servo", "total")) + " |")
    lines += ["", "Power check before T11 (rms over the noise-free run, rad): the terms the Koivo-Guo model neglects "
              "against the position model's own one-step error: settled excitation "
              f"{c4['power']['neglected_rad']:.2e} against {c4['power']['model_error_rad']:.2e}; thesis-like move "
              f"{c4['move']['power']['neglected_rad']:.2e} against {c4['move']['power']['model_error_rad']:.2e}.", "",
              "Relative error ||identified - actual|| / ||actual|| (Frobenius) of D, Q = D^-1 G and P = D^-1 H1, the "
              "actual ones from the arm's dynamics at each sample; median over the run's second half, and over its "
              f"last quarter. 'Tracks' = at most {c4['tracks_rel']:g}. Along the run the actual parameters vary by "
              + ", ".join(f"{k} {v:.3f}" for k, v in c4["variation"].items()) + " on the settled excitation, "
              + ", ".join(f"{k} {v:.3f}" for k, v in c4["move"]["variation"].items())
              + " on the move (median distance from their mean over the run).", "",
              "| path | run | model | identifier | noise (rad) | D | Q | P | D, last quarter | Q, last quarter | P, last quarter |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    cell = lambda d, k: f"{d[k]:.3f}" if k in d else "-"  # noqa: E731
    for path, part in (("excitation", c4), ("move", c4["move"])):
        for r in part["runs"]:
            med, last = r["median_rel_error"], r["last_quarter_rel_error"]
            failed = f" (update failed at {r['failed_at_s']:.3f} s)" if r.get("failed_at_s") is not None else ""
            lines.append(f"| {path} | {r['label']}{failed} | {r['model']} | {r['identifier']} | {r['noise_rad']:g} | "
                         + " | ".join(cell(med, k) for k in "DQP") + " | " + " | ".join(cell(last, k) for k in "DQP") + " |")
    return lines
