"""Parallel parameter sweeps: local processes by default, a Dask cluster on request
(docs/spillover.md §5)."""

from __future__ import annotations

import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor, as_completed


__all__ = ["run_sweep"]


def run_sweep(func, points, workers=None, scheduler=None, chunksize=None, on_result=None, order=None) -> list:
    """Evaluate ``func(point)`` for every point; the results come back in the order of ``points``.

    This is flexmodal's one pool: the spillover sweeps, the reproduction's runs and
    :func:`simulate_many`-style studies all go through it.

    Parameters
    ----------
    func : callable
        A module-level (picklable) function of one point.
    points : sequence
        Picklable inputs.
    workers : int or None
        Local processes (``concurrent.futures``, started with ``spawn`` and single-threaded BLAS);
        ``None`` or 1 runs serially in this process.
    scheduler : str or None
        Address of a Dask scheduler (``tcp://host:port``) or a ``dask.distributed.Client``;
        needs the optional extra ``flexmodal[dask]``.
    chunksize : int, optional
        Points per task for the process pool (default: about four tasks per worker).
    on_result : callable, optional
        ``on_result(k, i, result)`` after each finished point (``k``-th to finish, index ``i``),
        for progress lines.
    order : sequence of int, optional
        Submission order (e.g. slowest points first); the returned list keeps the order of ``points``.
    """
    points = list(points)
    idx = list(range(len(points))) if order is None else [int(i) for i in order]
    if sorted(idx) != list(range(len(points))):
        raise ValueError("order must be a permutation of the point indices")
    if scheduler is not None:
        try:
            from dask.distributed import Client
        except ImportError as exc:  # pragma: no cover - exercised without dask
            raise ImportError("a Dask scheduler needs dask.distributed: pip install 'flexmodal[dask]'") from exc
        client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
        try:
            out = client.gather(client.map(func, points, pure=False))
        finally:
            if client is not scheduler:
                client.close()
        if on_result is not None:
            for k, i in enumerate(idx, 1):
                on_result(k, i, out[i])
        return out
    out = [None] * len(points)
    if workers is None or workers <= 1 or len(points) <= 1:
        for k, i in enumerate(idx, 1):
            out[i] = func(points[i])
            if on_result is not None:
                on_result(k, i, out[i])
        return out
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as ex:
        if on_result is None:
            if chunksize is None:
                chunksize = max(1, len(points) // (4 * workers))
            res = list(ex.map(func, [points[i] for i in idx], chunksize=chunksize))
            for i, r in zip(idx, res):
                out[i] = r
            return out
        futs = {ex.submit(func, points[i]): i for i in idx}
        for k, fu in enumerate(as_completed(futs), 1):
            i = futs[fu]
            out[i] = fu.result()
            on_result(k, i, out[i])
    return out
