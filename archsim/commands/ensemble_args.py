"""``--ensemble K`` on ``run``, ``compare`` and ``recommend``: K last-bit perturbed runs per run (docs/spread.md).

Not a subcommand.  K = 1 (the default) is the plain run and today's output.
"""

from __future__ import annotations

from archsim.errors import ConfigError
from archsim.loop.params import MAX_ENSEMBLE

MEMBER_FLAG = "--member"


def add_ensemble_argument(parser) -> None:
    parser.add_argument("--ensemble", default="1", metavar="K",
                        help=f"run K members, q(0) moved by a few ulps each (member 0 = the plain run), and report "
                             f"the median and range of the errors; a verdict the members do not share is marginal "
                             f"(docs/spread.md); 1..{MAX_ENSEMBLE}, default 1")


def ensemble_from_args(args, values: dict) -> int:
    """The ``--ensemble`` K (checked); with K > 1 no member may be given as well (``values``: the loop's)."""
    text = getattr(args, "ensemble", "1")
    allowed = f"an integer in 1..{MAX_ENSEMBLE} (members of the ensemble)"
    try:
        k = int(str(text).strip())
    except ValueError:
        raise ConfigError("--ensemble", text, allowed) from None
    if not 1 <= k <= MAX_ENSEMBLE:
        raise ConfigError("--ensemble", text, allowed)
    if k > 1 and "ensemble.member" in values:
        raise ConfigError(MEMBER_FLAG, values["ensemble.member"], "no member with --ensemble (it runs members 0..K-1)")
    return k
