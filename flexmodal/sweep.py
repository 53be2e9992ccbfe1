"""Parallel parameter sweeps: local processes by default, a Dask cluster on request
(docs/spillover.md §5)."""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
import threading

from flexmodal.params import check_count

__all__ = ["run_sweep", "Interrupted", "interruptible"]


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; ``signum`` is the signal (exit status 128 + signum).

    A ``KeyboardInterrupt``, so ``except Exception`` does not swallow it and the atomic writers
    remove their temporary files on the way out."""

    def __init__(self, signum: int):
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
        self.signum = signum


def _raise_interrupted(signum, frame):
    raise Interrupted(signum)


@contextlib.contextmanager
def interruptible():
    """Turn SIGINT and SIGTERM into :class:`Interrupted` inside the block (main thread only;
    elsewhere a no-op); the previous handlers are restored afterwards."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, _raise_interrupted) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


_in_task = False


def _worker_sigterm(signum, frame):
    if _in_task:
        raise Interrupted(signum)  # unwind the task: atomic writers remove their temporary files
    os._exit(128 + signum)  # idle worker: nothing to clean up


def _worker_init():
    # the parent decides about Ctrl-C (it terminates the pool); SIGTERM from Pool.terminate()
    # unwinds a running task so that a file being written is removed, not left as *.tmp
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _worker_sigterm)


def _indexed(args):
    global _in_task
    func, i, point = args
    _in_task = True
    try:
        return i, func(point)
    except Interrupted as exc:
        os._exit(128 + exc.signum)  # cleaned up on the way here; no traceback from the pool
    finally:
        _in_task = False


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
        Local processes (a ``multiprocessing`` pool started with ``spawn`` and single-threaded
        BLAS); ``None`` or 1 runs serially in this process. On SIGINT/SIGTERM (or any error) the
        workers are terminated before the exception propagates; a worker's SIGTERM unwinds its
        task, so files it was writing atomically are removed.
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
    if workers is not None:
        workers = check_count("workers", workers, 1)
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
    if chunksize is None:
        chunksize = max(1, len(points) // (4 * workers)) if on_result is None else 1
    chunksize = check_count("chunksize", chunksize, 1)
    pool = mp.get_context("spawn").Pool(min(workers, len(points)), initializer=_worker_init)
    try:
        with interruptible():
            tasks = [(func, i, points[i]) for i in idx]
            for k, (i, r) in enumerate(pool.imap_unordered(_indexed, tasks, chunksize=chunksize), 1):
                out[i] = r
                if on_result is not None:
                    on_result(k, i, r)
            pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
    return out
