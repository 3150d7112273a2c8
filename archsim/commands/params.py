"""``archsim params``: the closed loop's parameter table (keys, flags, types, defaults, ranges, reasons)."""

from __future__ import annotations

import json
import sys

from archsim.commands.output_args import add_output_arguments, output_format

NAME = "params"
HELP = ("List every parameter of the closed loop: dotted key (for --set), flag, type, default, unit, range, reason; "
        "with --plugins, every identifier and controller the registry holds.")
FORMATS = ("table", "md", "json")


def add_arguments(p):
    p.add_argument("--plugins", action="store_true",
                   help="list the registered identifiers and controllers instead (name, what it is, lag modes, "
                        "whether an architecture can schedule it, its reference and rule)")
    add_output_arguments(p, FORMATS)


def plugin_rows() -> list[dict]:
    """One row per registered plug-in, from its declaration (:mod:`archsim.contract`)."""
    from archsim.contract import Identifier
    from archsim.loop import registry

    out = []
    for p in registry.identifiers() + registry.controllers():
        ident = isinstance(p, Identifier)
        out.append({"name": p.name, "role": "identifier" if ident else "controller", "summary": p.summary,
                    "lag_modes": list(p.lag_modes) if ident and p.adapts else [],
                    "scheduled": p.graph is not None, "reference": p.reference is not None,
                    "rule": ident and p.rule is not None, "params": [q.key for q in p.params]})
    return out


def plugins_markdown() -> str:
    """The plug-ins as Markdown: docs/algorithms.md's table of them is exactly this."""
    lines = ["| name | role | lag modes | scheduled | reference | rule | what it is |", "|---|---|---|---|---|---|---|"]
    for r in plugin_rows():
        cells = [f"`{r['name']}`", r["role"], ", ".join(r["lag_modes"]) or "-", "yes" if r["scheduled"] else "no",
                 "yes" if r["reference"] else "no", "yes" if r["rule"] else "-", r["summary"]]
        lines.append("| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |")
    return "\n".join(lines) + "\n"


def rows() -> list[dict]:
    from archsim.loop import registry

    out = []
    for p in registry.params().values():
        out.append({"key": p.key, "flag": " / ".join((p.flag,) + p.aliases), "type": p.value_type,
                    "default": p.default, "default_shown": p.default_shown, "unit": p.unit, "allowed": p.allowed,
                    "sweepable": p.sweepable, "reason": p.reason})
    return out


def markdown() -> str:
    """The table as Markdown: docs/parameters.md's reference section is exactly this."""
    lines = ["| key | flag | type | default | unit | allowed | sweep | reason |", "|---|---|---|---|---|---|---|---|"]
    for r in rows():
        default = r["default_shown"] if r["default"] is None else f"`{r['default']}`"
        cells = [f"`{r['key']}`", f"`{r['flag']}`", r["type"], default, r["unit"], r["allowed"],
                 "yes" if r["sweepable"] else "no", r["reason"]]
        lines.append("| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |")
    return "\n".join(lines) + "\n"


def run(args) -> int:
    fmt = output_format(args)
    if args.plugins:
        table = plugin_rows()
        if fmt == "json":
            json.dump(table, sys.stdout, indent=2)
            sys.stdout.write("\n")
        elif fmt == "md":
            sys.stdout.write(plugins_markdown())
        else:
            width = max(len(r["name"]) for r in table)
            for r in table:
                modes = ", ".join(r["lag_modes"]) or "-"
                sys.stdout.write(f"{r['name']:<{width}}  {r['role']:<10}  {modes:<32}  {r['summary']}\n")
        return 0
    if fmt == "json":
        json.dump(rows(), sys.stdout, indent=2)
        sys.stdout.write("\n")
    elif fmt == "md":
        sys.stdout.write(markdown())
    else:
        sys.stdout.write(text())
    return 0


def text(width: int = 110) -> str:
    """The terminal table: key, flag, default, allowed; each parameter's reason wrapped below it."""
    import textwrap

    table = rows()
    kw = max(len(r["key"]) for r in table)
    fw = max(len(r["flag"]) for r in table)
    dw = max(len(r["default_shown"]) for r in table)
    indent = " " * (kw + 2)
    lines = [f"{'key':<{kw}}  {'flag':<{fw}}  {'default':<{dw}}  allowed", f"{'':<{kw}}  reason"]
    for r in table:
        lines.append(f"{r['key']:<{kw}}  {r['flag']:<{fw}}  {r['default_shown']:<{dw}}  {r['allowed']}")
        if r["reason"]:
            lines += textwrap.wrap(str(r["reason"]), width, initial_indent=indent, subsequent_indent=indent)
    return "\n".join(lines) + "\n"
