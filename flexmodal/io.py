"""Files written whole or not at all (a temporary file in the target folder, renamed into place), and
the one JSON policy for non-finite numbers.
"""

from __future__ import annotations

import csv
import glob
import io
import json
import math
import os
import tempfile
import zipfile
import zlib

import numpy as np

__all__ = [
    "TEMP_PREFIX",
    "atomic_savefig",
    "atomic_write",
    "check_out_dir",
    "file_mode",
    "from_jsonable_float",
    "remove_temporaries",
    "to_jsonable",
    "write_json",
    "write_npz",
    "write_table",
    "write_text",
]

#: Prefix of every temporary file of :func:`atomic_write` (``<prefix>XXXXXXXX<suffix>``).
TEMP_PREFIX = ".flexmodal-"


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
    fd, tmp = tempfile.mkstemp(dir=d, prefix=TEMP_PREFIX, suffix=suffix)
    try:
        with os.fdopen(fd, "wb") if binary else os.fdopen(fd, "w", newline="") as fh:
            write(fh)
        os.chmod(tmp, file_mode())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def remove_temporaries(folder, since: float | None = None) -> list:
    """Remove :func:`atomic_write` temporaries in ``folder`` (modified at or after ``since``, a
    ``time.time()`` value), e.g. those a killed worker process could not remove; returns them.
    """
    gone = []
    for f in glob.glob(os.path.join(os.fspath(folder), glob.escape(TEMP_PREFIX) + "*")):
        try:
            if since is None or os.path.getmtime(f) >= since - 1.0:
                os.unlink(f)
                gone.append(f)
        except FileNotFoundError:
            pass
    return gone


def check_out_dir(path, name: str = "--out") -> str:
    """``path`` if it is a folder or can be created as one, else ``ValueError`` (it or one of its
    parents is a file).
    """
    path = os.fspath(path)
    probe = os.path.abspath(path)
    while True:
        if os.path.exists(probe):
            if not os.path.isdir(probe):
                what = "is a file" if probe == os.path.abspath(path) else f"lies under the file {probe!r}"
                raise ValueError(f"{name} {path!r} {what}; it must be a folder")
            return path
        parent = os.path.dirname(probe)
        if parent == probe:
            return path
        probe = parent


def write_npz(fh, arrays: dict) -> None:
    """Write ``arrays`` to the open binary file ``fh`` as an ``.npz`` archive (``numpy.load``
    reads it): each array deflated (level 1) if its first 8 kB shrink below half (time grids,
    constant signals), else stored (simulated signals hardly compress: 7.3 against 10.0 MB for a
    paper run, at 20 times the time).
    """
    with zipfile.ZipFile(fh, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as z:
        for name, value in arrays.items():
            a = np.asanyarray(value)
            buf = io.BytesIO()
            np.lib.format.write_array(buf, a, allow_pickle=False)
            data = buf.getvalue()
            sample = data[:8192]
            packed = len(zlib.compress(sample, 1)) < 0.5 * len(sample)
            info = zipfile.ZipInfo(name + ".npy", date_time=(1980, 1, 1, 0, 0, 0))
            z.writestr(
                info,
                data,
                compress_type=zipfile.ZIP_DEFLATED if packed else zipfile.ZIP_STORED,
                compresslevel=1 if packed else None,
            )


def atomic_savefig(fig, path, dpi=110) -> str:
    """Save a matplotlib figure as PNG, atomically."""
    return atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=dpi), binary=True, suffix=".png.tmp")


def to_jsonable(v):
    """Plain JSON types, with one policy for non-finite numbers (docs/architecture.md).

    JSON has no infinity: flexmodal writes ``+inf`` as the string ``"inf"``, ``-inf`` as ``"-inf"``
    and NaN as ``null`` (a number that was never computed). :func:`from_jsonable_float` reads them
    back. numpy scalars and arrays become Python numbers and lists; dict keys become strings.
    """
    if isinstance(v, dict):
        return {str(k): to_jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [to_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return to_jsonable(v.tolist())
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if math.isnan(v):
            return None
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return v
    return v


def from_jsonable_float(v) -> float:
    """Inverse of :func:`to_jsonable` for one number: ``"inf"``/``"-inf"`` to ±inf, ``None`` to NaN."""
    if v is None:
        return math.nan
    if isinstance(v, str):
        if v in ("inf", "-inf"):
            return math.inf if v == "inf" else -math.inf
        raise ValueError(f"not a flexmodal JSON number: {v!r}")
    return float(v)


def write_json(path, obj, indent=1) -> str:
    """Write ``to_jsonable(obj)`` as JSON, atomically (strict JSON: no NaN or Infinity tokens)."""
    return atomic_write(path, lambda fh: json.dump(to_jsonable(obj), fh, indent=indent, allow_nan=False))


def write_text(path, text: str) -> str:
    """Write a text file atomically."""
    return atomic_write(path, lambda fh: fh.write(text))


def write_table(records: list, path_base: str) -> tuple[str, str]:
    """Write ``records`` (a list of flat dicts) as ``path_base.csv`` and ``path_base.json``, atomically.
    Non-scalar fields go to the JSON only; non-finite numbers follow :func:`to_jsonable`.
    """
    records = to_jsonable(records)
    scalar = lambda v: isinstance(v, (int, float, str, bool)) or v is None
    keys = [k for k in (records[0] if records else {}) if all(scalar(r.get(k)) for r in records)]

    def w_csv(fh):
        wr = csv.DictWriter(fh, fieldnames=keys, extrasaction="ignore")
        wr.writeheader()
        for r in records:
            wr.writerow({k: r.get(k) for k in keys})

    atomic_write(path_base + ".csv", w_csv)
    write_json(path_base + ".json", records)
    return path_base + ".csv", path_base + ".json"
