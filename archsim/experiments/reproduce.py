"""``archsim reproduce thesis``: run claims T1-T12, the gain sweep, and write the report.

T1-T7 and T9 are closed loops on the PUMA 600, run with both identifiers; T8 and
T10-T12 are the open-loop identification experiments of Chapter 4 on the
three-joint PUMA 560 (:mod:`archsim.experiments.openloop`).

The closed-loop runs go through the executor (:func:`archsim.experiments.distributed.run_configs`:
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

from archsim import __version__
from archsim.experiments import claims
from archsim.experiments import gainsweep, openloop
from archsim.experiments import windows as lag_windows
from archsim.experiments.distributed import Executor, run_configs
from archsim.experiments.jobs import ArchSpec
from archsim.loop.run import LoopConfig, simulate
from archsim.loop.timing import Timing

FIGURES = {  # thesis figure -> (run label, caption)
    "fig4_1": ("T1", "Tracking error at 1.5 m/s (thesis Fig. 4.1)"),
    "fig4_2": ("T2", "Tracking error at 4.25 m/s (thesis Fig. 4.2)"),
    "fig5_4": ("T3.N3", "Tracking error with pipelining, N = 3, 1.25 m/s (thesis Fig. 5.4)"),
}
_ROW_KEYS = ("verdict", "max_abs_error_rad", "speed_m_s", "diverged_at_s", "failure", "gain_max", "gain_median", "lag_samples",
             "control_delay_s", "latency_s", "drift_s")


def _summaries(df: pd.DataFrame) -> dict[str, dict]:
    out = {}
    for _, r in df.iterrows():
        d = {k: (None if pd.isna(r[k]) else r[k]) if k in r else None for k in _ROW_KEYS}
        d["max_abs_error_rad"] = math.nan if d["max_abs_error_rad"] is None else float(d["max_abs_error_rad"])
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

    for ident in identifiers:
        for label, cfg in claims.loop_runs(ident, base).items():
            add(cfg, {"label": f"{ident}:{label}"})
        # The lag claims (T3, T4, T9) once more with the lag-compensated identifier (docs/algorithms.md).
        comp = replace(base, lag_mode="compensated")
        for label, cfg in claims.loop_runs(ident, comp).items():
            if label.startswith(("T3", "T4")):
                add(cfg, {"label": f"{ident}:C.{label}"})
        for prefix, mode_base in (("", base), ("C.", comp)):
            for speed in ref["pipeline"]["high_speeds_m_s"]:
                cfg = replace(mode_base, controller="actc", identifier=ident, speed_m_s=float(speed))
                for kind in ("array", "pipeline"):
                    add(cfg, {"label": f"{ident}:{prefix}T9.{kind}.v{speed}"}, ArchSpec(ref[kind]["config"]))
                # T9 under the thesis's own conditions (Sect. 5.3.3): the array with no lag and no delay,
                # the pipeline with its lag N and no delay
                add(cfg, {"label": f"{ident}:{prefix}T9t.array.v{speed}"})
                add(replace(cfg, timing=Timing(lag_samples=int(ref["pipeline"]["lag"]))),
                    {"label": f"{ident}:{prefix}T9t.pipeline.v{speed}"})
        for label, cfg in lag_windows.window_configs(ident, base):
            add(cfg, {"label": f"{ident}:{label}"})
        if gain_sweep:
            for meta, cfg in gainsweep.sweep_configs(ident, base=base):
                add(cfg, {"label": f"{ident}:G.{meta['value']:g}.v{meta['speed_m_s']}.N{meta['lag']}",
                          **{f"g_{k}": v for k, v in meta.items()}})
    table = run_configs(configs, store, executor, arch=archs, labels=labels, label="reproduce")
    for line in table.attrs.get("store_report", []):  # files of the store skipped or removed, reruns
        sys.stderr.write(f"archsim: store: {line}\n")
    runs = _summaries(table)

    # 2. Judge each claim, per identifier; and where the lag claims hold over the gain setting.
    entries, windows = [], []
    t6 = claims.judge_t6()
    t7 = {reading: claims.judge_t7(reading) for reading in ("throughput", "latency")}
    for ident in identifiers:
        r = {k.split(":", 1)[1]: v for k, v in runs.items() if k.startswith(ident + ":")}
        results = {
            "T1": claims.judge_t1_t2("T1", r["T1"]),
            "T2": claims.judge_t1_t2("T2", r["T2"]),
            "T3": claims.judge_t3(r),
            "T4": claims.judge_t4(r),
            "T5 (skip)": claims.judge_t5(r, "skip"),
            "T5 (period)": claims.judge_t5(r, "period"),
            "T6": t6,
            "T7 (throughput)": t7["throughput"],
            "T7 (latency)": t7["latency"],
            **_t9(r, "", ref, ""),
        }
        c = {k[2:]: v for k, v in r.items() if k.startswith("C.")}
        compensated = {
            "T3 (compensated)": claims.judge_t3(c),
            "T4 (compensated)": claims.judge_t4(c),
            **_t9(r, "C.", ref, ", compensated"),
        }
        results.update(compensated)
        windows += lag_windows.windows(ident, r)
        for claim_id, (measured, agrees, why) in results.items():
            entries.append(_entry(claim_id, ident, base.robot, "compensated" if "compensated" in claim_id else "literal",
                                  measured, agrees, why))

    # 2b. Chapter 4: open-loop identification on the three-joint PUMA 560 (T8, T10-T12).
    ch4 = openloop.run_chapter4()
    s4 = {label: run.summary() for label, run in ch4.items()}
    tracks = openloop.TRACKS_REL
    for claim_id, ident, (measured, agrees, why) in (
        ("T10", "thesis", claims.judge_t10(s4["position.clean"], tracks, openloop.variation(ch4["position.clean"]))),
        ("T8", "thesis", claims.judge_t8(s4["position.clean"], s4["position.noisy"], tracks)),
        ("T11", "thesis", claims.judge_t11(s4["position.clean"], s4["koivo-guo.clean"], tracks)),
        ("T12", "model-reference", claims.judge_t12(s4["position.noisy"], s4["known.noisy"], s4["mr.noisy"],
                                                       s4["mr.clean"], tracks)),
    ):
        entries.append(_entry(claim_id, ident, openloop.ROBOT, "none (open loop)", measured, agrees, why))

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
            plots.plot_tracking_error(simulate(loops[label]), str(path), title=f"{caption}, identifier {ident}")
            figures.append(path.name)
    figures += _chapter4_figures(ch4, out)
    if gain_sweep:
        path = out / "gain_vs_lag.png"
        plots.plot_gain_sweep(pd.read_csv(out / "gain_sweep.csv"), str(path))
        figures.append(path.name)

    doc = {
        "archsim_version": __version__,
        "claims": entries,
        "lag_limits": json.loads(limits.to_json(orient="records")) if len(limits) else [],
        "figures": figures,
        "windows": windows,
        "chapter4": _chapter4_doc(ch4),
        "simulations": int(len(table)),
        "distinct_simulations": int(table["key"].nunique()) if "key" in table.columns else int(len(table)),
        "computed": int(table.attrs.get("computed", 0)),
        "wall_s": round(time.perf_counter() - t0, 2),
    }
    # The files hold only what the same arguments and package versions reproduce bit for bit
    # (`make reference`): how long this run took and how much of it the store had are left out.
    kept = {k: v for k, v in doc.items() if k not in ("computed", "wall_s")}
    kept["made_with"] = _package_versions()
    (out / "claims.json").write_text(json.dumps(kept, indent=2) + "\n")
    pd.DataFrame(entries).to_csv(out / "claims.csv", index=False)
    (out / "report.md").write_text(report_markdown(kept, limits))
    return {**kept, "computed": doc["computed"], "wall_s": doc["wall_s"]}


def _package_versions() -> dict[str, str]:
    """The versions of the packages whose arithmetic the figures depend on (docs/versions.md)."""
    from importlib.metadata import PackageNotFoundError, version  # noqa: PLC0415

    found = {}
    for dist in ("numpy", "numba", "llvmlite", "pin", "simpy", "pandas", "matplotlib"):
        try:
            found[dist] = version(dist)
        except PackageNotFoundError:
            found[dist] = "absent"
    return found


def _entry(claim_id: str, ident: str, robot: str, lag_mode: str, measured: str, agrees: bool, why: str) -> dict:
    c = claims.CLAIM_BY_ID[claim_id.split()[0]]
    entry = {"claim": claim_id, "identifier": ident, "robot": robot, "section": c.section, "thesis": c.thesis,
             "reading": c.reading, "lag_mode": lag_mode, "archsim": measured, "agrees": bool(agrees)}
    if not agrees:
        entry["explanation"] = why or "see archsim column"
    return entry


#: The elements the reproduced Fig. 4.3/4.4 plot (the thesis's P(2,1), P(2,2), P(2,4), P(3,1), P(3,4) among them)
#: and Fig. 4.6's elements of D; 0-based (row, column).
FIG4_ELEMENTS = [("D", (0, 0)), ("D", (1, 1)), ("D", (1, 2)), ("Q", (1,)), ("P", (1, 0)), ("P", (1, 1)),
                 ("P", (1, 3)), ("P", (2, 0)), ("P", (2, 3))]
FIG4_6_ELEMENTS = [("D", (0, 0)), ("D", (1, 1)), ("D", (1, 2))]


def _chapter4_figures(ch4: dict, out: Path) -> list[str]:
    from archsim.report import parameter_plots

    cond = (f"open loop on the three-joint PUMA 560, T = {openloop.PERIOD_S * 1e3:g} ms, P(0) = 1000 I, lambda = 1, "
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


def _chapter4_doc(ch4: dict) -> dict:
    first = next(iter(ch4.values()))
    return {
        "robot": openloop.ROBOT,
        "tracks_rel": openloop.TRACKS_REL,
        "variation": openloop.variation(first),
        "runs": [{"label": r.label, "model": r.model, "identifier": r.identifier, "noise_rad": r.noise_rad,
                  "median_rel_error": r.summary(),
                  "last_quarter_rel_error": {k: float(np.median(v[3 * len(v) // 4:])) for k, v in r.errors.items()}}
                 for r in ch4.values()],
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
        "The closed-loop claims (T1-T7, T9; PUMA 600) are run with the thesis's RLS exactly as written (`thesis`, "
        "P(0) = 1000 I and lambda = 1 as Sect. 2.7) and with archsim's default identifier (`kalman`); the Chapter 4 "
        "claims (T8, T10-T12) identify the three-joint PUMA 560 open loop (docs/reproduction.md).",
        "",
        "| claim | identifier | robot | thesis | archsim | agrees |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for e in doc["claims"]:
        cells = (e["claim"], e["identifier"], e["robot"], e["thesis"], e["archsim"])
        lines.append("| " + " | ".join(_md(c) for c in cells) + f" | {'yes' if e['agrees'] else '**no**'} |")
    if doc.get("windows"):
        lines += ["", "## Where the lag claims hold: the window of the identifier's gain setting", "",
                  "The thesis gives no P(0) for Chapter 5; each lag claim judged as written at every setting tried",
                  "(docs/reproduction.md).", "",
                  "| identifier | lag mode | claim | where it holds |", "| --- | --- | --- | --- |"]
        for w in doc["windows"]:
            lines.append(f"| {w['identifier']} | {w['lag_mode']} | {w['claim']} | {_md(w['window'])} |")
    if doc.get("chapter4"):
        c4 = doc["chapter4"]
        lines += ["", "## Chapter 4: open-loop identification of the three-joint PUMA 560", "",
                  "Relative error ||identified - actual|| / ||actual|| (Frobenius) of D, Q = D^-1 G and P = D^-1 H1, the "
                  "actual ones from the arm's dynamics at each sample; median over the run's second half, and over its "
                  f"last quarter. 'Tracks' = at most {c4['tracks_rel']:g}. Along the run the actual parameters vary by "
                  + ", ".join(f"{k} {v:.3f}" for k, v in c4["variation"].items())
                  + " (median distance from their mean over the run).", "",
                  "| run | model | identifier | noise (rad) | D | Q | P | D, last quarter | Q, last quarter | P, last quarter |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for r in c4["runs"]:
            med, last = r["median_rel_error"], r["last_quarter_rel_error"]
            cell = lambda d, k: f"{d[k]:.3f}" if k in d else "-"  # noqa: E731
            lines.append(f"| {r['label']} | {r['model']} | {r['identifier']} | {r['noise_rad']:g} | "
                         + " | ".join(cell(med, k) for k in "DQP") + " | " + " | ".join(cell(last, k) for k in "DQP") + " |")
    lines += ["", "## Where archsim disagrees, and why", ""]
    for e in doc["claims"]:
        if not e["agrees"]:
            lines.append(f"- **{e['claim']}, {e['identifier']}**: {e['explanation']}")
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
