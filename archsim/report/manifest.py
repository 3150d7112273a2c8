"""The files archsim wrote into an ``--out`` folder, so a re-run leaves only its own.

``DIR/.archsim-files.json`` lists, per file archsim wrote there, its name, size and modification
time.  A run (:class:`OutFolder`) starts from that list, adds each file it writes (the list is
saved after each one, so a run stopped half-way leaves every file of it listed), and at the end
removes the listed files it did not write this time: the plots of an earlier run that this one
does not draw.  A file is removed only if it is listed *and* still has the size and modification
time archsim left it with: a file archsim did not write, or one changed since, is never touched.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

MANIFEST = ".archsim-files.json"


def _stamp(path: Path) -> list[int]:
    st = path.stat()
    return [st.st_size, st.st_mtime_ns]


class OutFolder:
    """An ``--out`` folder during one run: :meth:`wrote` each file, then :meth:`finish`."""

    def __init__(self, directory: str | os.PathLike):
        self.dir = Path(directory)
        self.earlier = self._read()
        self.now: dict[str, list[int]] = {}

    def _read(self) -> dict[str, list[int]]:
        try:
            data = json.loads((self.dir / MANIFEST).read_text(encoding="utf-8"))
            files = data["files"]
            return {str(k): [int(x) for x in v] for k, v in files.items() if "/" not in k and k not in ("", ".", "..")}
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            return {}

    def _save(self) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        tmp = self.dir / f"{MANIFEST}.tmp"
        tmp.write_text(json.dumps({"files": {**self.earlier, **self.now}}, indent=1, sort_keys=True) + "\n",
                       encoding="utf-8")
        tmp.replace(self.dir / MANIFEST)

    def wrote(self, paths) -> None:
        """Record files just written into the folder."""
        for p in map(Path, paths):
            if p.parent.resolve() == self.dir.resolve():
                self.now[p.name] = _stamp(p)
        self._save()

    def finish(self) -> list[str]:
        """Remove the earlier run's files this run did not write (unchanged since); list only this run's."""
        removed = []
        for name, stamp in self.earlier.items():
            path = self.dir / name
            if name in self.now or name == MANIFEST:
                continue
            try:
                if path.is_file() and not path.is_symlink() and _stamp(path) == stamp:
                    path.unlink()
                    removed.append(name)
            except OSError:
                pass  # gone already, or not ours to remove
        self.earlier = {}
        self._save()
        return removed
