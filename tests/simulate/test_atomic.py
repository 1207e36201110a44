"""Files written whole or not at all (simulate/atomic.py)."""

import pytest

from simulate.atomic import save_figure, written_whole


def test_a_block_that_fails_leaves_the_old_file_and_no_partial(tmp_path):
    path = tmp_path / "out.json"
    path.write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with written_whole(path) as partial:
            partial.write_text("half of the new")
            raise KeyboardInterrupt  # killed while writing
    assert path.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["out.json"]
    with written_whole(path) as partial:
        assert partial.parent == path.parent and partial != path
        partial.write_text("new")
    assert path.read_text() == "new" and [p.name for p in tmp_path.iterdir()] == ["out.json"]


def test_save_figure_writes_the_format_of_its_suffix(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    png = save_figure(fig, tmp_path / "a.png", dpi=50)
    svg = save_figure(fig, tmp_path / "a.svg", dpi=50)
    plt.close(fig)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and b"<svg" in svg.read_bytes()[:400]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "a.svg"]


def test_a_durable_file_reaches_the_disk_before_its_name(tmp_path, monkeypatch):
    """durable=True: the partial file is fsynced, then renamed; a plain write is not fsynced."""
    import os

    import numpy as np

    events = []
    real_fsync, real_replace = os.fsync, os.replace
    monkeypatch.setattr(os, "fsync", lambda fd: (events.append("fsync"), real_fsync(fd))[1])
    monkeypatch.setattr(os, "replace", lambda a, b: (events.append("replace"), real_replace(a, b))[1])
    path = tmp_path / "chunk_0000001.npz"
    with written_whole(path, durable=True) as partial, open(partial, "wb") as fh:
        np.savez(fh, a=np.arange(3))
        assert list(tmp_path.glob("chunk_*.npz")) == []  # a journal reader never sees the partial
    assert events == ["fsync", "replace"]
    assert np.array_equal(np.load(path)["a"], np.arange(3)) and [p.name for p in tmp_path.iterdir()] == [path.name]
    events.clear()
    with written_whole(tmp_path / "plain.txt") as partial:
        partial.write_text("x")
    assert events == ["replace"]


def test_an_output_file_needs_its_folder(tmp_path):
    from simulate.atomic import output_file
    from simulate.errors import InputError

    assert output_file(tmp_path / "a.h5") == tmp_path / "a.h5"
    with pytest.raises(InputError, match=r"^--plot .*missing/a\.png: folder (.*missing) does not exist \(make it first: mkdir -p \1\)$"):
        output_file(tmp_path / "missing" / "a.png", "--plot")
    import os

    real_access = os.access
    with pytest.MonkeyPatch.context() as mp:  # a read-only folder (root, who runs CI here, may write anywhere)
        mp.setattr(os, "access", lambda p, mode: False if str(p) == str(tmp_path) else real_access(p, mode))
        with pytest.raises(InputError, match=r"^--out .*a\.h5: folder .* is not writable by this user$"):
            output_file(tmp_path / "a.h5")
    (tmp_path / "d.h5").mkdir()
    with pytest.raises(InputError, match=r"^--out .*/d\.h5: a folder, not a file"):  # IsADirectoryError after the work before
        output_file(tmp_path / "d.h5")


def test_an_output_folder_is_made_or_refused_in_one_line(tmp_path):
    from simulate.atomic import output_folder
    from simulate.errors import InputError

    made = output_folder(tmp_path / "a" / "b")
    assert made.is_dir() and output_folder(made) == made  # made with its parents; an existing one is fine
    (tmp_path / "f").write_text("x")
    with pytest.raises(InputError, match=r"^--out .*/f: a file, not a folder"):  # mkdir's FileExistsError before
        output_folder(tmp_path / "f")
    with pytest.raises(InputError, match=r"^--inputs .*/f/sub: cannot make this folder \(Not a directory\)$"):
        output_folder(tmp_path / "f" / "sub", "--inputs")


def test_one_writer_at_a_time_and_a_killed_writer_holds_nothing(tmp_path):
    import subprocess
    import sys
    import time

    from simulate.atomic import sole_writer
    from simulate.errors import InputError

    out = tmp_path / "d.h5"
    with sole_writer(out):
        with pytest.raises(InputError, match=r"^--out .*d\.h5: another crankcrack run is writing it"):
            with sole_writer(out):
                pass
    with sole_writer(out):  # released at the end of the block
        pass
    # A writer killed with SIGKILL (no finally runs): the kernel drops its lock, so a resume is never refused.
    code = f"from simulate.atomic import sole_writer\nwith sole_writer({str(out)!r}):\n    print('held', flush=True)\n    input()\n"
    holder = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(InputError, match="another crankcrack run"):
            with sole_writer(out):
                pass
    finally:
        holder.kill()
        holder.wait()
    time.sleep(0.05)
    with sole_writer(out):
        pass


def test_generate_refuses_a_second_run_into_the_same_file(tmp_path, capsys):
    from pathlib import Path

    from simulate.atomic import sole_writer
    from simulate.cli import main

    smoke = Path(__file__).resolve().parents[2] / "data" / "configs" / "smoke.toml"
    out = tmp_path / "d.h5"
    with sole_writer(out):  # what a first `crankcrack generate ... --out d.h5` holds while it runs
        assert main(["generate", str(smoke), "--out", str(out), "--samples", "4", "--quiet"]) == 2
        err = capsys.readouterr().err
        assert "another crankcrack run is writing it" in err and err.count("\n") == 1
        assert not out.exists() and not (tmp_path / "d.h5.journal").exists()
