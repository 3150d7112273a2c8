"""docs/architectures.md: every TOML example is a file `archsim check` accepts, and the key reference
names every key of every architecture kind (issue 11, item 6)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from archsim.arch.kinds import ARCH_KINDS, architecture_table
from archsim.cli import main

DOC = Path(__file__).resolve().parents[1] / "docs" / "architectures.md"
BLOCKS = re.findall(r"```toml\n(.*?)```", DOC.read_text(), re.S)


def test_the_doc_has_a_complete_example_of_every_kind():
    kinds = [re.search(r'^arch = "([^"]+)"', b, re.M).group(1) for b in BLOCKS]
    assert set(kinds) == set(ARCH_KINDS), kinds
    assert "[[module.group]]" in "".join(b for b, k in zip(BLOCKS, kinds) if k == "pipeline")


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_each_example_passes_archsim_check(index, tmp_path, capsys):
    path = tmp_path / f"example{index}.toml"
    path.write_text(BLOCKS[index])
    code = main(["check", str(path)])
    out = capsys.readouterr()
    assert code == 0, out.err
    assert out.out.startswith(f"ok {path}"), out.out


def test_a_broken_example_would_fail(tmp_path, capsys):
    """The check above can fail: the same block with a misspelt key is rejected, naming it."""
    path = tmp_path / "broken.toml"
    path.write_text(BLOCKS[0].replace("unit_us", "unit_uss"))
    assert main(["check", str(path)]) == 2
    assert "unit_uss" in capsys.readouterr().err


def test_the_key_reference_names_every_key_of_every_kind():
    section = DOC.read_text().split("## Key reference", 1)[1].split("\n## Adding an architecture kind", 1)[0]
    for kind in ARCH_KINDS:
        for key in architecture_table(kind):
            assert f"`{key}`" in section or f"`[[{key}]]`" in section, (kind, key)
