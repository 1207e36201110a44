"""Files written whole or not at all: a killed command never leaves one that looks complete.

:func:`written_whole` hands out a temporary name beside the target and renames it into place
only when the writing finished (``os.replace`` is atomic on one file system), so a reader sees
the old file or the new one, never half of one.
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def written_whole(path):
    """Yield a temporary path beside ``path``; move it onto ``path`` if the block finishes, else remove it."""
    path = Path(path)
    partial = path.with_name(f".{path.name}.partial-{os.getpid()}")
    try:
        yield partial
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)


def save_figure(fig, path, dpi: int) -> Path:
    """``fig.savefig`` written whole (the format from the path's suffix, as savefig reads it)."""
    path = Path(path)
    with written_whole(path) as partial:
        fig.savefig(partial, dpi=dpi, format=path.suffix.lstrip(".").lower() or "png")
    return path
