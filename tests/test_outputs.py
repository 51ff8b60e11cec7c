"""fdi_repro.studies.outputs: atomic files with the permissions of any file the user creates."""

import json
import os
import stat

import pytest

from fdi_repro.studies.outputs import atomic_path, atomic_write, write_json, write_text


@pytest.fixture
def umask():
    """Set the process umask for one test, restore it afterwards."""
    old = os.umask(0o022)
    os.umask(old)

    def set_(mask: int) -> None:
        os.umask(mask)

    yield set_
    os.umask(old)


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_atomic_files_honour_the_umask(tmp_path, umask, mask, mode):
    umask(mask)
    write_text(tmp_path / "a.md", "x\n")
    write_json(tmp_path / "b.json", {"k": 1})
    with atomic_path(tmp_path / "c.png") as tmp:
        tmp.write_bytes(b"\x89PNG")
    assert {p.name: _mode(p) for p in tmp_path.iterdir()} == {
        "a.md": mode,
        "b.json": mode,
        "c.png": mode,
    }


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = write_text(tmp_path / "r.json", "old")

    def boom(fh):
        fh.write("half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, boom)
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]


def test_atomic_path_keeps_the_suffix_and_renames_only_on_success(tmp_path):
    target = tmp_path / "sub" / "fig.png"
    with atomic_path(target) as tmp:
        assert tmp.parent == target.parent and tmp.suffix == ".png" and tmp.exists()
        assert not target.exists()
        tmp.write_bytes(b"new")
    assert target.read_bytes() == b"new"
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("drawing failed")
    assert target.read_bytes() == b"new"
    assert [p.name for p in target.parent.iterdir()] == ["fig.png"]


def test_write_json_is_strict(tmp_path):
    p = write_json(tmp_path / "x.json", {"a": float("nan"), "b": (1, 2)})
    assert json.loads(p.read_text()) == {"a": None, "b": [1, 2]}
