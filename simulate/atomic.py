"""Files written whole or not at all: a killed command never leaves one that looks complete.

:func:`written_whole` hands out a temporary name beside the target and renames it into place
only when the writing finished (``os.replace`` is atomic on one file system), so a reader sees
the old file or the new one, never half of one. With ``durable`` the file's bytes also reach the
disk before the rename, so the new name survives a power cut with its contents (a journal that a
resumed run trusts), not only a killed process.
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path


def output_file(path, option: str = "--out") -> Path:
    """An output file's ``path``, checked before any work is done: an InputError when its folder is
    missing or not writable, or a folder stands at its name. An output *file* goes into a folder
    the user made; output *folders* (a run, an evaluation) are made by :func:`output_folder`."""
    from .errors import InputError

    path = Path(path)
    if not path.parent.is_dir():
        raise InputError(f"{option} {path}: folder {path.parent} does not exist (make it first: mkdir -p {path.parent})")
    if path.is_dir():  # else the rename at the end fails (IsADirectoryError), after the work
        raise InputError(f"{option} {path}: a folder, not a file (name the file to write)")
    if not os.access(path.parent, os.W_OK | os.X_OK):  # else a PermissionError at the first write
        raise InputError(f"{option} {path}: folder {path.parent} is not writable by this user")
    return path


def output_folder(path, option: str = "--out", make: bool = True) -> Path:
    """An output folder (a run, an evaluation, report inputs), made with its parents; an
    InputError when a file stands at its name or in its way (not mkdir's FileExistsError).
    ``make=False`` only checks the name (before work that may still be refused)."""
    from .errors import InputError

    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"{option} {path}: a file, not a folder (this command writes a folder of outputs)")
    if not make:
        return path
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # a parent that is a file, no permission, a read-only disk
        raise InputError(f"{option} {path}: cannot make this folder ({exc.strerror or type(exc).__name__})") from None
    return path


@contextmanager
def sole_writer(path, option: str = "--out"):
    """Hold an exclusive lock beside ``path`` (``.NAME.lock``, left in place) for the block, or an
    InputError when another process holds it: two runs into one journal and HDF5 file at once
    would both write it. The kernel drops the lock of a killed process, so a resume after a kill
    is never refused. Without fcntl (not POSIX) there is no lock."""
    from .errors import InputError

    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        yield
        return
    path = Path(path)
    lock = path.with_name(f".{path.name}.lock")
    fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InputError(f"{option} {path}: another crankcrack run is writing it (it holds {lock}); "
                             "wait for it to finish, or stop it and rerun this command to resume") from None
        yield
    finally:
        os.close(fd)


def _sync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextmanager
def written_whole(path, durable: bool = False, suffix: str = ""):
    """Yield a temporary path beside ``path``; move it onto ``path`` if the block finishes, else remove it.
    ``suffix`` ends the temporary name, for writers that insist on one (papermill: ``.ipynb``).

    The temporary name starts with a dot and ends in ``.partial-PID``, so no glob for the final
    names (``chunk_*.npz``) picks it up. Writers that append a suffix of their own to a bare name
    (``np.savez``) must be given an open file, not the path.
    """
    path = Path(path)
    partial = path.with_name(f".{path.name}.partial-{os.getpid()}{suffix}")
    try:
        yield partial
        if durable:
            _sync(partial)
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)


def save_figure(fig, path, dpi: int) -> Path:
    """``fig.savefig`` written whole (the format from the path's suffix, as savefig reads it)."""
    path = Path(path)
    with written_whole(path) as partial:
        fig.savefig(partial, dpi=dpi, format=path.suffix.lstrip(".").lower() or "png")
    return path
