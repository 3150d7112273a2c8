"""``archsim params``: the closed loop's parameter table (keys, flags, types, defaults, ranges, reasons)."""

from __future__ import annotations

import json
import sys

from archsim.commands.output_args import add_output_arguments, output_format

NAME = "params"
HELP = "List every parameter of the closed loop: dotted key (for --set), flag, type, default, unit, range, reason."
FORMATS = ("table", "md", "json")


def add_arguments(p):
    add_output_arguments(p, FORMATS)


def rows() -> list[dict]:
    from archsim.loop import registry

    out = []
    for p in registry.params().values():
        out.append({"key": p.key, "flag": " / ".join((p.flag,) + p.aliases), "type": p.kind,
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
