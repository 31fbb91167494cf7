"""The write helpers every command uses: atomic outputs, their mode, output directories."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from curiosity.io import atomic_output, make_parent


def test_output_appears_only_on_success_with_the_usual_mode(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        with atomic_output(tmp_path / "a.txt") as tmp:
            tmp.write_text("done")
            assert not (tmp_path / "a.txt").exists()
    finally:
        os.umask(old)
    assert (tmp_path / "a.txt").read_text() == "done"
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o644
    with pytest.raises(RuntimeError), atomic_output(tmp_path / "b.txt") as tmp:
        tmp.write_text("half")
        raise RuntimeError("interrupted")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]


def test_make_parent_creates_missing_directories_and_names_a_blocking_file(tmp_path: Path) -> None:
    make_parent(tmp_path / "x" / "y" / "out.h5")
    assert (tmp_path / "x" / "y").is_dir()
    (tmp_path / "file").write_text("")
    with pytest.raises(NotADirectoryError, match="a file is in the way"):
        make_parent(tmp_path / "file" / "out.h5")
