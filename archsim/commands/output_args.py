"""``--format`` and ``--json``, the same on every command that prints a table (not a subcommand).

``--json`` is ``--format json``; both may be given only if they agree.  Each command names the
formats it prints (``table`` first, its default); ``none`` (compare, sweep) prints nothing on
stdout: the files of ``--out`` and the lines on stderr are all.
"""

from __future__ import annotations

from archsim.errors import ConfigError


def add_output_arguments(p, formats: tuple[str, ...]) -> None:
    """``--format FORMAT`` (one of ``formats``, default the first) and ``--json``."""
    p.add_argument("--format", default=None, metavar="FORMAT",
                   help="stdout format: " + " | ".join(formats) + f" (default {formats[0]})")
    p.add_argument("--json", action="store_true", help="print JSON: the same as --format json")
    p.set_defaults(_formats=tuple(formats))


def output_format(args) -> str:
    """The format asked for by ``--format`` and ``--json`` (checked: a ConfigError naming the flag)."""
    formats = args._formats
    fmt = args.format
    if fmt is not None and fmt not in formats:
        raise ConfigError("--format", fmt, "one of " + ", ".join(formats))
    if args.json:
        if fmt not in (None, "json"):
            raise ConfigError("--format", fmt, "json with --json (or leave out one of the two)")
        return "json"
    return fmt or formats[0]


def write_out(out_dir, tables, plots) -> None:
    """Write a table command's ``--out`` folder: ``tables()`` (its paths), then the plots of
    ``plots()`` (``(df, series)`` or None for none), each plot not drawn named on stderr with why; then
    the files an earlier run left there that this one did not write are removed
    (:class:`archsim.report.manifest.OutFolder`), and what was written is listed on stderr."""
    import sys

    from archsim.report.manifest import OutFolder  # noqa: PLC0415

    folder = OutFolder(out_dir)
    files = [str(f) for f in tables()]
    folder.wrote(files)
    spec = plots()
    if spec is not None:
        from archsim.report.sweep_plots import plot_all  # noqa: PLC0415 - matplotlib: only when plotting

        drawn, skipped = plot_all(spec[0], str(out_dir), series=spec[1])
        folder.wrote(drawn)
        files += drawn
        for line in skipped:
            sys.stderr.write(f"archsim: {line}\n")
    removed = folder.finish()
    sys.stderr.write(f"archsim: wrote {', '.join(files)}\n")
    if removed:
        sys.stderr.write(f"archsim: removed what an earlier run wrote to {out_dir} and this one did not: "
                         f"{', '.join(removed)}\n")
