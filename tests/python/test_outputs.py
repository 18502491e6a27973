"""The Python package's writers (Model.to_toml(path), pihyst.plot.*(path=...))
follow the project's one output rule (docs/cli.md, "Outputs"): a file or a symlink's target
is replaced atomically, a character device or FIFO is written in place with every write
checked, the rest refused with pihyst.Error naming the path. Device nodes are copies made
with mknod in pytest's private tmp_path (root only); the system's /dev is never written."""

from __future__ import annotations

import os
import stat
import threading

import numpy as np
import pytest

import pihyst
from conftest import SEC3D


def _char_device_like(path, like):
    st = os.stat(like)
    try:
        os.mknod(str(path), stat.S_IFCHR | 0o666, st.st_rdev)
    except PermissionError:
        pytest.skip("mknod of a character device needs root")
    return st.st_rdev


def _is_same_device(path, rdev):
    st = os.lstat(str(path))
    return stat.S_ISCHR(st.st_mode) and st.st_rdev == rdev


def test_to_toml_writes_a_device_in_place_and_enospc_raises(tmp_path):
    m = pihyst.Model.from_toml(str(SEC3D))
    null_rdev = _char_device_like(tmp_path / "null", "/dev/null")
    full_rdev = _char_device_like(tmp_path / "full", "/dev/full")
    text = m.to_toml(str(tmp_path / "null"))
    assert text.startswith("name = ")
    assert _is_same_device(tmp_path / "null", null_rdev), "the device node was replaced by a file"
    with pytest.raises(pihyst.Error) as info:
        m.to_toml(str(tmp_path / "full"))
    assert str(info.value) == f"path {tmp_path / 'full'}: write failed (No space left on device)"
    assert _is_same_device(tmp_path / "full", full_rdev)
    assert sorted(os.listdir(tmp_path)) == ["full", "null"]  # no temporary left


def test_to_toml_through_a_symlink_replaces_its_target_and_keeps_the_link(tmp_path):
    m = pihyst.Model.from_toml(str(SEC3D))
    (tmp_path / "models").mkdir()
    target = tmp_path / "models" / "m.toml"
    target.write_text("old")
    os.chmod(target, 0o600)
    os.symlink("models/m.toml", tmp_path / "current.toml")
    text = m.to_toml(str(tmp_path / "current.toml"))
    assert os.path.islink(tmp_path / "current.toml")
    assert target.read_text() == text
    assert stat.S_IMODE(os.stat(target).st_mode) == 0o600
    assert sorted(os.listdir(tmp_path / "models")) == ["m.toml"]


def test_to_toml_into_a_fifo_with_a_reader(tmp_path):
    m = pihyst.Model.from_toml(str(SEC3D))
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(pihyst.Error, match="is a FIFO with no reader"):
        m.to_toml(str(fifo))
    fd = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)  # the reader, before the writer
    got = []

    def read_all():
        import select
        data = b""
        while True:
            select.select([fd], [], [], 10)
            try:
                chunk = os.read(fd, 65536)
            except BlockingIOError:
                continue
            if not chunk:
                break
            data += chunk
        got.append(data)

    t = threading.Thread(target=read_all)
    t.start()
    text = m.to_toml(str(fifo))
    t.join(30)
    os.close(fd)
    assert got == [text.encode()]
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_refused_outputs_raise_naming_the_path_and_leave_nothing(tmp_path):
    m = pihyst.Model.from_toml(str(SEC3D))
    (tmp_path / "dir").mkdir()
    os.symlink("nowhere/m.toml", tmp_path / "dangling")
    for name, why in (("dir", "is a directory; it must name a file"),
                      ("dangling", f"is a symbolic link to {tmp_path}/nowhere/m.toml, whose directory "
                                   f"{tmp_path}/nowhere does not exist")):
        with pytest.raises(pihyst.Error) as info:
            m.to_toml(str(tmp_path / name))
        assert str(info.value) == f"path {tmp_path / name}: {why}"
    assert sorted(os.listdir(tmp_path)) == ["dangling", "dir"]


def test_plot_goes_through_the_same_writer(tmp_path):
    pytest.importorskip("matplotlib")
    z = np.linspace(0, 1, 50)
    rdev = _char_device_like(tmp_path / "full", "/dev/full")
    with pytest.raises(pihyst.Error, match="write failed \\(No space left on device\\)"):
        pihyst.plot.tracking(z, {"a": z}, path=str(tmp_path / "full"))
    assert _is_same_device(tmp_path / "full", rdev)
    os.symlink("fig.png", tmp_path / "link.png")
    pihyst.plot.tracking(z, {"a": z}, path=str(tmp_path / "link.png"))
    assert os.path.islink(tmp_path / "link.png")
    assert (tmp_path / "fig.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
