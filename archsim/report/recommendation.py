"""recommend's output: the header of what the search was made under, each speed's JSON record, the files
it writes (the chosen configurations, the candidates' table, ``recommend.json``) and the text it prints.

The search itself is :mod:`archsim.experiments.recommend`; the command (:mod:`archsim.commands.recommend`)
checks the arguments, runs it and hands its result here.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from archsim.loop import registry
from archsim.loop.metrics import THRESHOLDS


#: A row's ensemble figures (--ensemble K > 1), in its JSON object too.
ENSEMBLE = ("ensemble", "straddles", "members_stopped", "max_abs_error_median", "max_abs_error_min", "max_abs_error_max")


def why_nothing_meets(choice: dict, notes: dict) -> str:
    """Why nothing meets the requirement at a speed: the best found and what the others missed."""
    ex, best, req = notes["excluded"], choice["best"], choice["requirement_rad"]
    if best is None:
        return f"no candidate keeps up with its period ({ex['cannot_keep_up']} cannot)"
    head = (f"the best found, {best['config']}, diverged" if best["diverged"] else
            f"the best found, {best['config']}, has max |e| {best['max_abs_error_rad']:.4f} rad")
    if best.get("seeds", 1) > 1:
        head += f" (meets it under {best['seeds_meeting']} of {best['seeds']} noise seeds)"
    some = f", {ex['some_seeds']} of them meeting it under some noise seeds only" if ex["some_seeds"] else ""
    return (f"{head}; {ex['cannot_keep_up']} candidates cannot keep up with their period (not simulated); of the "
            f"{ex['simulated']} simulated, {ex['diverged']} diverged and {ex['over_requirement']} are over "
            f"{req:g} rad{some}")


def jsonable(v):
    if hasattr(v, "item"):
        return v.item()
    raise TypeError(f"not JSON: {v!r}")


def _plain(v):
    """A table's value as JSON takes it: NumPy scalars as Python's, nan as None."""
    v = v.item() if hasattr(v, "item") else v
    return None if isinstance(v, float) and math.isnan(v) else v


def _num(v) -> float | None:
    return None if v is None or (isinstance(v, float) and math.isnan(v)) else float(v)


#: The conditions the header names one by one; any other parameter given is listed after them.
HEADLINED = ("robot", "trajectory", "plant.noise_rad", "plant.payload_kg", "model.scale", "seed")


def conditions(found, base, given: dict, space, cands, speeds, requirement: float) -> dict:
    """What the search was made under, each value marked when it is the default (the output's header)."""
    table = found.table
    swept = {k: [c[k] for c in found.conditions] for k in (found.conditions[0] if found.conditions else {})}

    def value(key, unit=""):
        if key in swept:
            return {"values": sorted(set(swept[key])), "unit": unit, "default": False, "robust": True}
        return {"value": base.get(key), "unit": unit, "default": key not in given}

    periods = {}
    for s, c in zip(found.scheduled, cands):
        if s.columns.get("period_s") is not None:
            periods.setdefault(c.kind, set()).add(s.columns["period_s"])
    robots = sorted(set(table["robot"])) if len(table) else [base.robot]
    trajectories = sorted(set(table["trajectory"])) if len(table) else [base.trajectory]
    return {
        "robot": {"value": ", ".join(robots), "default": "robot" not in given},
        "trajectory": {"value": ", ".join(trajectories), "default": "trajectory" not in given},
        "speeds_m_s": [float(s) for s in speeds],
        "space": {"name": space.name, "where": space.where, "kinds": space.kinds(), "candidates": len(cands),
                  "algorithms": space.algorithms()},
        "noise_rad": value("plant.noise_rad", "rad"),
        "payload_kg": value("plant.payload_kg", "kg"),
        "model_scale": value("model.scale"),
        "seed": value("seed"),
        "other": {k: v for k, v in given.items() if k not in HEADLINED}
                 | {k: sorted(set(v)) for k, v in swept.items() if k not in HEADLINED},
        "period_s": {k: sorted(v) for k, v in periods.items()},
        "thresholds_rad": {"tracks": THRESHOLDS.tracks_rad, "fails": THRESHOLDS.fails_rad},
        "requirement_rad": float(requirement),
        "conditions": len(found.conditions),
        "cost": "processors x 25 us / unit_us",
        "omega_rad_s": base.get("servo.omega_rad_s"),
        "noise_seeds": sorted({c["seed"] for c in found.conditions
                               if "seed" in c and c.get("plant.noise_rad", base.noise_rad) > 0}),
        **({"ensemble": int(table["ensemble"].iloc[0])} if len(table) and "ensemble" in table.columns else {}),
    }


def record(choice: dict, header: dict, files: dict, notes: dict) -> dict:
    """One speed's JSON object (``notes``: :func:`choice_notes`)."""
    best = choice["best"]
    out = {"speed_m_s": choice["speed_m_s"], "found": choice["found"], "requirement_rad": choice["requirement_rad"]}
    if best is None:
        out.update(config=None, config_file=None, architecture=None, kind=None, processors=None, unit_us=None,
                   cost=None, algorithm=None, lag_mode=None, max_abs_error_rad=None, verdict=None, margin_rad=None,
                   margin_fails_rad=None, diverged_at_s=None)
    else:
        out.update(_row(best), config_file=files.get(best["config"]), **margins(best, choice["requirement_rad"]))
    nxt = choice["next_cheaper"]
    out["next_cheaper"] = None if nxt is None else {
        **_row(nxt), **margins(nxt, choice["requirement_rad"]), "cost_less": float(best["cost"] - nxt["cost"]),
        "error_more_rad": None if nxt["diverged"] or best["diverged"] else float(
            nxt["max_abs_error_rad"] - best["max_abs_error_rad"])}
    out["pareto"] = [_row(r) for r in choice["pareto"]]
    out["simulated"] = choice["simulated"]
    out["edges"] = notes["edges"]
    if "excluded" in notes:
        out["excluded"] = notes["excluded"]
    out["conditions"] = header
    return out


def _row(r: dict) -> dict:
    return {"config": r["config"], "architecture": r["architecture"], "kind": r["kind"],
            "processors": int(r["processors"]), "unit_us": float(r["unit_us"]), "cost": float(r["cost"]),
            "algorithm": r["algorithm"], "lag_mode": r["lag_mode"], "lag_samples": int(r["lag_samples"]),
            "control_delay_s": float(r["control_delay_s"]), "max_abs_error_rad": float(r["max_abs_error_rad"]),
            "verdict": r["verdict"], "diverged_at_s": _num(r["diverged_at_s"]),
            "failure": r["failure"] if isinstance(r["failure"], str) else None,
            **({k: _plain(r[k]) for k in ENSEMBLE if k in r} if r.get("ensemble", 1) > 1 else {}),
            **({"seeds": int(r["seeds"]), "seeds_meeting": int(r["seeds_meeting"]),
                "seed_fraction": r["seeds_meeting"] / r["seeds"]} if r.get("seeds", 1) > 1 else {})}


def write_out(found, cands, header: dict, out: str, notes: list[dict]) -> dict:
    """Each speed's configuration as DIR/<config>.toml (its candidate file as simulated), the table, the JSON."""
    from archsim.report.tables import write_tables  # noqa: PLC0415 - pandas, only when writing

    directory = Path(out)
    directory.mkdir(parents=True, exist_ok=True)
    by_name = {c.name: c for c in cands}
    files: dict = {"written": []}
    for choice in found.choices:
        best = choice["best"]
        if best is None or best["config"] in files:
            continue
        path = directory / f"{best['config']}.toml"
        path.write_text(by_name[best["config"]].text, encoding="utf-8")
        files[best["config"]] = str(path)
        files["written"].append(path)
    if len(found.table):
        files["written"] += write_tables(found.table, directory, "candidates", list(found.table.columns))
    path = directory / "recommend.json"
    path.write_text(json.dumps([record(c, header, files | {"written": None}, n) for c, n in
                                zip(found.choices, notes)], indent=2, default=jsonable) + "\n", encoding="utf-8")
    files["written"].append(path)
    return files


def _mark(item: dict, fmt=lambda v: f"{v:g}") -> str:
    if "values" in item:
        return ", ".join(fmt(v) for v in item["values"]) + (f" {item['unit']}" if item.get("unit") else "") + " (robust)"
    v = item["value"]
    return f"{fmt(v) if isinstance(v, (int, float)) else v}" + (f" {item['unit']}" if item.get("unit") else "") + (
        " (default)" if item.get("default") else "")


def header_lines(h: dict) -> list[str]:
    by_period: dict = {}
    for kind, periods in h["period_s"].items():
        for p in periods:
            by_period.setdefault(p, []).append(kind)
    periods = "; ".join(f"{p * 1000:g} ms ({', '.join(kinds)})" for p, kinds in sorted(by_period.items(), reverse=True))
    model = _mark(h["model_scale"])
    if h["model_scale"].get("value") == 1.0:
        model = model.replace("(default)", "(default: the exact nominal model)") if h["model_scale"]["default"] else (
            model + " (the exact nominal model)")
    space = h["space"]
    other = "".join(f", {k} {v}" for k, v in h["other"].items())
    return [
        f"archsim recommend: robot {_mark(h['robot'])}, trajectory {_mark(h['trajectory'])}, "
        f"speeds {', '.join(f'{s:g}' for s in h['speeds_m_s'])} m/s",
        f"conditions: noise {_mark(h['noise_rad'])}, payload {_mark(h['payload_kg'])}, model scale {model}, "
        f"seed {_mark(h['seed'])}, servo w {h['omega_rad_s']:g} rad/s{other}"
        + (f"; worst case over the {h['conditions']} combinations" if h["conditions"] > 1 else ""),
        f"period: {periods}" if periods else "period: none scheduled",
        f"thresholds: tracks <= {h['thresholds_rad']['tracks']:g} rad, fails > {h['thresholds_rad']['fails']:g} rad "
        f"or diverged (docs/verdicts.md); required: max |e| <= {h['requirement_rad']:g} rad and no divergence",
        f"space: {space['name']} ({space['where']}): {space['candidates']} candidates of "
        f"{', '.join(space['kinds'])}; algorithms {', '.join(space['algorithms'])}",
        f"cost: {h['cost']} (thesis-speed processors, docs/recommend.md)",
    ] + ([f"noise seeds: {len(h['noise_seeds'])} ({', '.join(map(str, h['noise_seeds']))}) for every condition with "
          "noise; a candidate meets the requirement only under every seed"] if len(h["noise_seeds"]) > 1 else []) + (
        [f"ensemble: {h['ensemble']} members a run, q(0) moved by a few ulps (docs/spread.md); a candidate is "
          "judged by its worst member: a marginal one does not meet the requirement"] if h.get("ensemble") else [])


def _describe(r: dict, requirement: float) -> str:
    seeds = f"; {r['seeds_meeting']} of {r['seeds']} noise seeds meet it" if r.get("seeds", 1) > 1 else ""
    if r["diverged"]:
        when = f" at {r['diverged_at_s']:.2f} s" if _num(r["diverged_at_s"]) is not None else ""
        return f"diverged{when} ({r['failure']}): fails{seeds}"
    e = r["max_abs_error_rad"]
    m = requirement - e
    where = f"{m:.4f} rad under the required {requirement:g}" if m >= 0 else f"{-m:.4f} rad over the required {requirement:g}"
    spread = ""
    if r.get("ensemble", 1) > 1:
        straddles = f" {r['straddles']}" if isinstance(r.get("straddles"), str) else ""
        spread = (f" (worst of {r['ensemble']} members; median {r['max_abs_error_median']:.4f}, "
                  f"range {r['max_abs_error_min']:.4f}-{r['max_abs_error_max']:.4f})")
        if straddles:
            spread += f", marginal{straddles}: not all members meet it"
    margin = THRESHOLDS.fails_rad - e  # how far from failing; nothing to say of a run that already fails
    to_fail = f" ({margin:.4f} rad from fails)" if margin > 0 else ""
    return f"max|e| {e:.4f} rad{spread}, {r['verdict']}: {where}{to_fail}{seeds}"


def _machine(r: dict) -> str:
    return (f"{r['architecture']}: {r['processors']} processors x {r['unit_us']:g} us = cost {r['cost']:.4g}; "
            f"{r['algorithm']}" + (f" ({r['lag_mode']})" if isinstance(r["lag_mode"], str) else "")
            + f", lag {r['lag_samples']}, torque {r['control_delay_s'] * 1000:.2f} ms after its sample")


def text(found, header: dict, files: dict, notes: list[dict]) -> str:
    lines = header_lines(header)
    sched = found.scheduled
    behind = sum(1 for s in sched if not s.keeps_up)
    lines.append(f"schedules: {len(sched) - behind} candidates keep up with their period and were simulated; "
                 f"{behind} cannot keep up (their latency grows without bound): not simulated")
    for choice, note in zip(found.choices, notes):
        lines.append("")
        best, req = choice["best"], choice["requirement_rad"]
        speed = f"{choice['speed_m_s']:g} m/s"
        if best is None:
            lines.append(f"{speed}: nothing simulated (no candidate keeps up with its period)")
            continue
        if choice["found"]:
            lines.append(f"{speed}: {best['config']}")
        else:
            lines.append(f"{speed}: NOTHING in the space meets max |e| <= {req:g} rad; best found: {best['config']}")
        lines.append(f"    {_machine(best)}")
        lines.append(f"    {_describe(best, req)}")
        if not choice["found"]:
            lines.append(f"    why: {why_nothing_meets(choice, note)}")
        edge = edge_line(choice["found"], note["edges"])
        if edge:
            lines.append(f"    {edge}")
        if not adapts(best["algorithm"]) and header["conditions"] == 1:
            lines.append(f"    note: {best['algorithm']} identifies nothing: it is judged under the conditions above only; "
                         "--robust default adds an unknown payload and model error")
        if best["conditions"] > 1:
            lines.append(f"    worst of {best['conditions']} conditions: {_condition(found, best['worst_condition'])}")
        if best["config"] in files:
            lines.append(f"    file: {files[best['config']]}")
        nxt = choice["next_cheaper"]
        if nxt is None:
            lines.append("    next cheaper: none (the cheapest candidate that keeps up)")
        else:
            lines.append(f"    next cheaper: {nxt['config']} (cost {nxt['cost']:.4g}, {best['cost'] - nxt['cost']:.4g} "
                         f"less): {_describe(nxt, req)}")
        lines.append(f"    Pareto front, cost against max|e| ({len(choice['pareto'])} of {choice['simulated']}; "
                     "diverged runs left out):")
        width = max([len(r["config"]) for r in choice["pareto"]] + [6])
        lines.append(f"      {'cost':>7}  {'max|e| rad':>10}  {'verdict':<8}  config")
        for r in choice["pareto"]:
            mark = "  <- recommended" if r["config"] == best["config"] and choice["found"] else ""
            seeds = f"  {r['seeds_meeting']}/{r['seeds']} seeds" if r.get("seeds", 1) > 1 else ""
            lines.append(f"      {r['cost']:>7.4g}  {r['max_abs_error_rad']:>10.4f}  {r['verdict']:<8}  "
                         f"{r['config']:<{width}}{mark}{seeds}".rstrip())
    return "\n".join(lines) + "\n"


def _condition(found, index: int) -> str:
    cond = found.conditions[index] if index < len(found.conditions) else {}
    return ", ".join(f"{k} = {v:g}" if isinstance(v, (int, float)) else f"{k} = {v}" for k, v in cond.items()) or "base"


def margins(row: dict, requirement_rad: float) -> dict:
    """Distances to the requirement and to the fails threshold (positive: inside); None for a diverged run."""
    if row["diverged"]:
        return {"margin_rad": None, "margin_fails_rad": None}
    e = row["max_abs_error_rad"]
    return {"margin_rad": requirement_rad - e, "margin_fails_rad": THRESHOLDS.fails_rad - e}


def edge_line(found_it: bool, notes: list[dict]) -> str | None:
    """recommend's text line for the edges of a choice (None if it is inside the space)."""
    if not notes:
        return None
    what = "; ".join(f"unit_us {n['unit_us']:g} us is the fastest {n['family']} searches" if n["edge"] == "fastest unit"
                     else f"{n['processors']} processors is the widest {n['family']} searches ({n['key']})"
                     for n in notes)
    beyond = "a cheaper machine" if found_it else "a machine that meets the requirement"
    why = f"{beyond} may lie beyond it"
    return f"edge of the space: {what}: {why}; widen it with " + " and ".join(n["widen"] for n in notes)


def adapts(algorithm: str) -> bool:
    """Whether an algorithm (``CONTROLLER[/IDENTIFIER]``) identifies anything: an identifier, or a controller
    that tunes itself (:attr:`archsim.contract.Controller.self_tuning`)."""
    controller = registry.controller(algorithm.partition("/")[0])
    return controller.uses_identifier or controller.self_tuning
