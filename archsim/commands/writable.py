"""Where a command writes (``--out``, ``--store``, ``--plot``, ``--gantt``, ``OUT.urdf``), checked before anything runs.

Each check is an attempt, not ``os.access``: a probe file is created in the
nearest folder that exists and removed again, so a folder that root may not
write either (under a regular file, in ``/proc``, on a read-only mount) is
refused as one line, and a writable one is left as it was (nothing is created
for a folder that does not exist yet).  Not a subcommand.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from archsim.errors import ConfigError

#: The image formats a plot may be written as (matplotlib's Agg canvas writes each; tests/test_plots.py
#: holds the list to matplotlib's own): the file name's extension says which.
IMAGE_FORMATS = ("png", "pdf", "svg", "svgz", "eps", "ps", "jpg", "jpeg", "tif", "tiff", "webp")


def _existing(path: Path, flag: str, given: str) -> Path:
    """The nearest folder of ``path`` (itself included) that exists; a regular file on the way is an error."""
    here = path
    while not (here.exists() or here.is_symlink()):
        if here.parent == here:
            break
        here = here.parent
    if not here.is_dir():
        raise ConfigError(flag, given, f"a path in a folder archsim can write ({here} is not a folder)")
    return here


def _probe(folder: Path, flag: str, given: str) -> None:
    try:
        fd, name = tempfile.mkstemp(dir=folder, prefix=".archsim-probe-")
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise ConfigError(flag, given, f"a path in a folder archsim can write ({folder}: creating a "
                                       f"file there failed: {exc.strerror or exc})") from None


def writable_dir(text: str | os.PathLike | None, flag: str) -> None:
    """``text`` names a folder archsim can create (or has) and write files in; else a ConfigError naming ``flag``."""
    if text is None:
        return
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise ConfigError(flag, str(text), "a folder (this is a file)")
    _probe(_existing(path, flag, str(text)), flag, str(text))


def writable_file(text: str | os.PathLike | None, flag: str, formats: tuple[str, ...] | None = IMAGE_FORMATS) -> None:
    """``text`` names a file archsim can write (its extension one of ``formats``, if given); else a ConfigError."""
    if text is None:
        return
    path = Path(text)
    if formats is not None and path.suffix.lower().lstrip(".") not in formats:
        raise ConfigError(flag, str(text), "a file name ending in ." + ", .".join(formats) + " (the image format)")
    if path.is_dir():
        raise ConfigError(flag, str(text), "a file name (this is a folder)")
    _probe(_existing(path.parent, flag, str(text)), flag, str(text))
