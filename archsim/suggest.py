"""'Did you mean ...?' for a mistyped flag or key: the closest known names (difflib)."""

from __future__ import annotations

import difflib
import re


def closest(word: str, known, n: int = 1, cutoff: float = 0.6) -> list[str]:
    """The names of ``known`` closest to ``word`` (at most ``n``; none below ``cutoff``)."""
    return difflib.get_close_matches(word, sorted(set(known)), n=n, cutoff=cutoff)


def _options(parser) -> set[str]:
    return {o for a in parser._actions for o in a.option_strings}


def _known(parser, argv: list[str]) -> set[str]:
    """The flags of the subcommand named in ``argv`` (argparse reports unknown flags from the top
    parser); of every subcommand if ``argv`` names none."""
    for action in parser._actions:
        choices = getattr(action, "choices", None)
        if isinstance(choices, dict):
            for word in argv:
                if word in choices:
                    return _options(choices[word])
            return set().union(_options(parser), *(_options(p) for p in choices.values()))
    return _options(parser)


def flag_hint(parser, message: str, argv: list[str]) -> str:
    """``" (did you mean --speeds?)"`` for an unrecognized flag in ``message``, else ``""``."""
    m = re.search(r"unrecognized arguments: (.*)$", message)
    if not m:
        return ""
    known = _known(parser, argv)
    flags = [w.split("=", 1)[0] for w in m.group(1).split() if w.startswith("-")]
    pairs = [(f, closest(f, known)) for f in flags]
    pairs = [(f, match[0]) for f, match in pairs if match]
    if not pairs:
        return ""
    if len(flags) == 1:
        return f" (did you mean {pairs[0][1]}?)"
    return " (did you mean " + ", ".join(f"{good} for {bad}" for bad, good in pairs) + "?)"
