"""Parallel parameter sweeps: local processes by default, a Dask cluster on request
(docs/spillover.md §5)."""

from __future__ import annotations

import csv
import json
from concurrent.futures import ProcessPoolExecutor

from .files import atomic_write

__all__ = ["run_sweep", "write_table"]


def run_sweep(func, points, workers=None, scheduler=None, chunksize=None) -> list:
    """Evaluate ``func(point)`` for every point, in order.

    Parameters
    ----------
    func : callable
        A module-level (picklable) function of one point.
    points : sequence
        Picklable inputs.
    workers : int or None
        Local processes (``concurrent.futures``); ``None`` or 1 runs serially in this process.
    scheduler : str or None
        Address of a Dask scheduler (``tcp://host:port``) or a ``dask.distributed.Client``;
        needs the optional extra ``flexmodal[dask]``.
    """
    points = list(points)
    if scheduler is not None:
        try:
            from dask.distributed import Client
        except ImportError as exc:  # pragma: no cover - exercised without dask
            raise ImportError("a Dask scheduler needs dask.distributed: pip install 'flexmodal[dask]'") from exc
        client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
        try:
            return client.gather(client.map(func, points, pure=False))
        finally:
            if client is not scheduler:
                client.close()
    if workers is None or workers <= 1 or len(points) <= 1:
        return [func(pt) for pt in points]
    if chunksize is None:
        chunksize = max(1, len(points) // (4 * workers))
    with ProcessPoolExecutor(max_workers=workers) as ex:
        return list(ex.map(func, points, chunksize=chunksize))


def write_table(records: list, path_base: str) -> tuple[str, str]:
    """Write ``records`` (a list of flat dicts) as ``path_base.csv`` and ``path_base.json``, atomically.
    Non-scalar fields go to the JSON only."""
    scalar = lambda v: isinstance(v, (int, float, str, bool)) or v is None
    keys = [k for k in (records[0] if records else {}) if all(scalar(r.get(k)) for r in records)]

    def w_csv(fh):
        wr = csv.DictWriter(fh, fieldnames=keys, extrasaction="ignore")
        wr.writeheader()
        for r in records:
            wr.writerow({k: r.get(k) for k in keys})

    atomic_write(path_base + ".csv", w_csv)
    atomic_write(path_base + ".json", lambda fh: json.dump(records, fh, indent=1, allow_nan=False, default=str))
    return path_base + ".csv", path_base + ".json"
