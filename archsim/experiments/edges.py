"""Whether recommend's choice sits at the edge of its space: its family's fastest unit, its widest machine.

A choice at the fastest unit time or the most processors its family searches says
the space may end where a cheaper machine (or, when nothing meets the
requirement, one that does) begins: a faster unit with fewer processors, or more
processors at a slower unit, cost = processors x 25 us / unit.  recommend says so
and names the key that widens the space (docs/recommend.md, "At the edge of the
space").  The edge is the family's, over every candidate of it, simulated or not
(one that cannot keep up is still a point the space holds); a machine is at its
widest only where its width key makes it wider (Craig's dual rate has the kind's
``id_pes`` but no identifier to put on them: :func:`widens`).
"""

from __future__ import annotations

from dataclasses import replace


def width_key(kind: str) -> str | None:
    """The key that widens a kind's machine: its width key (``pes``, ``id_pes``), the pipeline's ``split``."""
    from archsim.arch.kinds import ARCH_KINDS

    return ARCH_KINDS[kind].width_key or ("split" if kind == "pipeline" else None)


def widens(candidate, key: str) -> bool:
    """Whether one more of ``key`` changes the candidate's machine (its compiled plan's resources); the
    pipeline's ``split`` always can."""
    from archsim.arch import build_plan
    from archsim.schema import MAX_PROCESSORS

    if key == "split":
        return True
    cfg = candidate.config()
    now = cfg.opts.get(key)
    if not isinstance(now, int) or now >= MAX_PROCESSORS:
        return False
    return build_plan(replace(cfg, opts={**cfg.opts, key: now + 1})).resources != build_plan(cfg).resources


def edges(best: dict, cands: list, scheduled: list, wider=widens) -> list[dict]:
    """The edges of its family's space ``best`` (a row of recommend's table) sits on, each a dict:
    ``edge`` (``fastest unit`` or ``widest``), ``key``, ``unit_us`` or ``processors`` (where the edge is),
    ``family`` and ``widen`` (how).  ``wider(candidate, key)``: whether the key widens it (:func:`widens`)."""
    family = [s.columns for c, s in zip(cands, scheduled) if c.family == best["family"] and s.columns]
    if not family:
        return []
    out = []
    where = f"family[{best['family']}] ({best['kind']})"
    unit = float(best["unit_us"])
    if unit <= min(float(c["unit_us"]) for c in family):
        out.append({"edge": "fastest unit", "key": "unit_us", "unit_us": unit, "family": where,
                    "widen": f"unit times below {unit:g} us (--unit-us, or the family's unit_us)"})
    key = width_key(best["kind"])
    processors = int(best["processors"])
    cand = next(c for c in cands if c.name == best["config"])
    if key is not None and processors >= max(int(c["processors"]) for c in family) and wider(cand, key):
        how = "--processors, or the family's " + key if key != "split" else "the family's split"
        out.append({"edge": "widest", "key": key, "processors": processors, "family": where,
                    "widen": f"a larger {key} ({how})"})
    return out


