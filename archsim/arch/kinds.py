"""The registry of architecture kinds: the one place that lists them.

Each kind module declares ``KIND = ArchKind(...)`` (:class:`archsim.arch.kind.ArchKind`);
:data:`ARCH_KINDS` collects them, in the order error messages list them.  The
schema of an architecture file (:func:`architecture_table`), the loader
(:func:`archsim.arch.config.load_config`), plan building
(:func:`archsim.arch.build_plan`) and the sweeps' ``--processors``
(:func:`widths`) read it.  Adding a kind: one module with its ``KIND`` and
one entry below (docs/architectures.md).
"""

from __future__ import annotations

from archsim.arch.array import KIND as ARRAY
from archsim.arch.dual_rate import KIND as DUAL_RATE
from archsim.arch.hierarchy import KIND as HIERARCHY
from archsim.arch.kind import ArchKind
from archsim.arch.per_joint import KIND as PER_JOINT
from archsim.arch.pipeline import KIND as PIPELINE
from archsim.arch.uniprocessor import KIND as UNIPROCESSOR
from archsim.errors import ConfigError
from archsim.schema import ARCH_COMMON, Key, Table

#: Kind name -> its declaration.
ARCH_KINDS: dict[str, ArchKind] = {k.name: k for k in (UNIPROCESSOR, ARRAY, PIPELINE, DUAL_RATE, HIERARCHY,
                                                          PER_JOINT)}


def arch_kind(name, where: str | None = None, *, required: bool = False) -> ArchKind:
    """The kind called ``name``; else a ConfigError on ``arch`` listing the known kinds.

    ``required``: the file had no ``arch`` key (the message says so).
    """
    if isinstance(name, str) and name in ARCH_KINDS:
        return ARCH_KINDS[name]
    raise ConfigError("arch", name, "one of " + ", ".join(ARCH_KINDS) + (" (required)" if required else ""), where)


def architecture_table(name: str) -> Table:
    """The schema of one kind's files: ``arch``, the common keys, then the kind's own."""
    return {"arch": Key("choice", required=True, choices=tuple(ARCH_KINDS)), **ARCH_COMMON,
            **arch_kind(name).keys}


def widths() -> dict[str, str]:
    """Kind name -> its width key, for the kinds that have one."""
    return {k.name: k.width_key for k in ARCH_KINDS.values() if k.width_key}
