"""The shipped search spaces of ``archsim recommend`` (docs/recommend.md), read from
``workloads/spaces/``.

``default.toml`` is the default space; ``all`` is the default space followed by the
non-adaptive baselines of ``baselines.toml`` (a fragment: families only).  A space file is
not a robot, trajectory, architecture or experiment, so ``archsim check`` does not take it;
``archsim recommend --show-space [--space NAME]`` prints one, to copy and edit.
"""

from __future__ import annotations

from archsim.workloads import ROOT as WORKLOADS

SPACE_DIR = WORKLOADS / "spaces"

#: The default space (the file's comments give the reason for each family and value).
DEFAULT_SPACE = (SPACE_DIR / "default.toml").read_text()

#: The non-adaptive baselines the space "all" adds.
BASELINES = (SPACE_DIR / "baselines.toml").read_text()

#: Shipped spaces by name.
SPACES = {
    "default": DEFAULT_SPACE,
    "all": "# The space 'all' of archsim recommend: the default space, then the non-adaptive baselines.\n"
           + DEFAULT_SPACE.replace('name = "default"', 'name = "all"', 1) + "\n" + BASELINES,
}
