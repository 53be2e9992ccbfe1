"""Files written whole or not at all: a temporary file in the target folder, renamed into place."""

from __future__ import annotations

import os
import tempfile

__all__ = ["atomic_write", "atomic_savefig", "file_mode"]


def file_mode() -> int:
    """The mode a plain ``open()`` would give a new file (mkstemp's 0600 is too private for results)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write(path, write, binary=False, suffix=".tmp") -> str:
    """Call ``write(fh)`` on a temporary file next to ``path``, then rename it to ``path``.

    On any error the temporary file is removed and ``path`` is left as it was.
    """
    path = os.fspath(path)
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=d, suffix=suffix)
    try:
        with os.fdopen(fd, "wb" if binary else "w", **({} if binary else {"newline": ""})) as fh:
            write(fh)
        os.chmod(tmp, file_mode())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def atomic_savefig(fig, path, dpi=110) -> str:
    """Save a matplotlib figure as PNG, atomically."""
    return atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=dpi), binary=True, suffix=".png.tmp")
