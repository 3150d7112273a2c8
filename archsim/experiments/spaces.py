"""The shipped search spaces of ``archsim recommend`` (docs/recommend.md), read from
``workloads/spaces/``.

``default.toml`` is the default space, ``baselines.toml`` the non-adaptive baselines,
``chapter3.toml`` the thesis's Chapter 3 controllers (one processor per joint for the decentralized
ones), and ``all`` the default space followed by the baselines' and Chapter 3's families.  ``archsim check`` validates
a space file; ``archsim recommend --show-space [--space NAME]`` prints one, to copy and edit.
"""

from __future__ import annotations

from archsim.workloads import ROOT as WORKLOADS

SPACE_DIR = WORKLOADS / "spaces"

#: The default space (the file's comments give the reason for each family and value).
DEFAULT_SPACE = (SPACE_DIR / "default.toml").read_text()

#: The non-adaptive baselines the space "all" adds.
BASELINES = (SPACE_DIR / "baselines.toml").read_text()

#: The thesis's Chapter 3 controllers the space "all" adds.
CHAPTER3 = (SPACE_DIR / "chapter3.toml").read_text()


def _families_only(text: str) -> str:
    """A space's text without its own ``name`` and ``source`` lines (to append its families to another)."""
    return "".join(line for line in text.splitlines(keepends=True)
                   if not line.startswith(("name = ", "source = ")))


#: Shipped spaces by name.
SPACES = {
    "default": DEFAULT_SPACE,
    "baselines": BASELINES,
    "chapter3": CHAPTER3,
    "all": "# The space 'all' of archsim recommend: the default space, the non-adaptive baselines, Chapter 3's.\n"
           + DEFAULT_SPACE.replace('name = "default"', 'name = "all"', 1) + "\n" + _families_only(BASELINES)
           + "\n" + _families_only(CHAPTER3),
}
