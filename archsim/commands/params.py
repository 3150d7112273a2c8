"""``archsim params``: the closed loop's parameter table (keys, flags, types, defaults, ranges, reasons)."""

from __future__ import annotations

import json
import sys

from archsim.errors import ConfigError

NAME = "params"
HELP = "List every parameter of the closed loop: dotted key (for --set), flag, type, default, unit, range, reason."
FORMATS = ("table", "md", "json")


def add_arguments(p):
    p.add_argument("--format", default="table", help="one of " + " | ".join(FORMATS) + " (default table)")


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
    if args.format not in FORMATS:
        raise ConfigError("--format", args.format, "one of " + ", ".join(FORMATS))
    if args.format == "json":
        json.dump(rows(), sys.stdout, indent=2)
        sys.stdout.write("\n")
    elif args.format == "md":
        sys.stdout.write(markdown())
    else:
        table = rows()
        width = max(len(r["key"]) for r in table)
        fwidth = max(len(r["flag"]) for r in table)
        dwidth = max(len(r["default_shown"]) for r in table)
        sys.stdout.write(f"{'key':<{width}}  {'flag':<{fwidth}}  {'default':<{dwidth}}  allowed\n")
        for r in table:
            sys.stdout.write(f"{r['key']:<{width}}  {r['flag']:<{fwidth}}  {r['default_shown']:<{dwidth}}  {r['allowed']}\n")
    return 0
