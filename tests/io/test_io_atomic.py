"""mvcap.io.atomic.replace_dir: a folder swapped in whole, the earlier one kept when the swap fails."""

from __future__ import annotations

import os

import pytest

from mvcap.io.atomic import replace_dir


def _folder(path, text):
    path.mkdir()
    (path / "a.txt").write_text(text)
    return path


def test_replace_dir_swaps_the_folder_in_whole(tmp_path):
    final = _folder(tmp_path / "out", "old")
    (final / "stale.txt").write_text("from the earlier run")
    replace_dir(_folder(tmp_path / "work", "new"), final)
    assert sorted(p.name for p in final.iterdir()) == ["a.txt"] and (final / "a.txt").read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no work or .previous folder left


def test_replace_dir_puts_the_earlier_folder_back_when_the_second_rename_fails(tmp_path, monkeypatch):
    final = _folder(tmp_path / "out", "old")
    work = _folder(tmp_path / "work", "new")
    real = os.replace

    def failing(src, dst):
        if os.fspath(src) == os.fspath(work):
            raise OSError(28, "No space left on device")
        real(src, dst)

    monkeypatch.setattr(os, "replace", failing)
    with pytest.raises(OSError):
        replace_dir(work, final)
    assert (final / "a.txt").read_text() == "old"
    assert not (tmp_path / ".out.previous").exists()
