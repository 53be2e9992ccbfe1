"""Parallel parameter sweeps: local processes by default, a Dask cluster on request
(docs/spillover.md §5).
"""

from __future__ import annotations

import contextlib
import dataclasses
import multiprocessing as mp
import os
import signal
import threading
import time

from flexmodal.controllers import Controller
from flexmodal.disturbances import as_disturbance
from flexmodal.engine.adaptive import check_rtol
from flexmodal.engine.closed_loop import ClosedLoop
from flexmodal.engine.integrate import METHODS
from flexmodal.engine.run import MAX_THETA_D, simulate
from flexmodal.loop import Loop
from flexmodal.params import PAPER, Manipulator, check_callable, check_choice, check_count, check_positive, check_range
from flexmodal.reference import as_reference
from flexmodal.specs import build_model

__all__ = ["Interrupted", "SweepFailed", "interruptible", "run_sweep", "simulate_many"]


class SweepFailed(RuntimeError):
    """Every point of a sweep failed; the message groups the errors, ``results`` holds the records."""

    def __init__(self, what: str, results: list):
        errors: dict = {}
        for r in results:
            errors[r["error"]] = errors.get(r["error"], 0) + 1
        listed = "; ".join(f"{msg} ({n} of {len(results)})" for msg, n in list(errors.items())[:3])
        more = f"; and {len(errors) - 3} other errors" if len(errors) > 3 else ""
        super().__init__(f"every run of {what} failed: {listed}{more}")
        self.results = results


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; ``signum`` is the signal (exit status 128 + signum).

    A ``KeyboardInterrupt``, so ``except Exception`` does not swallow it and the atomic writers
    remove their temporary files on the way out.
    """

    def __init__(self, signum: int):
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
        self.signum = signum


#: Signals whose :class:`Interrupted` was raised in this process. A handler runs at the next
#: bytecode, which may be inside a finalizer (``__del__``, a weakref callback, run by the garbage
#: collector), where Python prints the exception and swallows it; the signal is then acted on
#: where the interruptible block or the worker's task ends.
_received: list = []


def _raise_interrupted(signum, frame):
    _received.append(signum)
    raise Interrupted(signum)


@contextlib.contextmanager
def interruptible():
    """Turn SIGINT and SIGTERM into :class:`Interrupted` inside the block (main thread only;
    elsewhere a no-op); the previous handlers are restored afterwards.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, _raise_interrupted) for s in (signal.SIGINT, signal.SIGTERM)}
    n0 = len(_received)
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    if len(_received) > n0:  # the block ended normally although a signal arrived: its exception
        raise Interrupted(_received[n0])  # was swallowed


_in_task = False


def _worker_sigterm(signum, frame):
    if _in_task:
        _raise_interrupted(signum, frame)  # unwind the task: atomic writers remove their temporary files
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
        if _received:  # the task ended although SIGTERM arrived (its exception swallowed in a
            os._exit(128 + _received[0])  # finalizer): stop rather than wait for the next task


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
        needs the optional extra ``flexmodal[dask]``. On an error or an interrupt the points not
        yet started are cancelled (a task already running on a worker thread finishes).
    chunksize : int, optional
        Points per task for the process pool (default: about four tasks per worker).
    on_result : callable, optional
        ``on_result(k, i, result)`` after each finished point (``k``-th to finish, index ``i``),
        for progress lines.
    order : sequence of int, optional
        Submission order (e.g. slowest points first); the returned list keeps the order of ``points``.

    Raises
    ------
    TypeError, ValueError
        For a ``func`` or ``on_result`` that is not callable, ``points`` that are not a sequence,
        ``workers`` and ``scheduler`` given together, or a bad count or order (before any point
        runs). The first exception a point raises ends the sweep and propagates (the other
        points are stopped).
    """
    check_callable("func", func, "a function of one point")
    if on_result is not None:
        check_callable("on_result", on_result, "a function (k, i, result) or None")
    if points is None or isinstance(points, (str, bytes)):
        raise TypeError(f"points must be a sequence of points, got {type(points).__name__}")
    points = list(points)
    if workers is not None:
        workers = check_count("workers", workers, 1)
    if workers is not None and scheduler is not None:
        raise ValueError("give workers (local processes) or scheduler (a Dask cluster), not both")
    if chunksize is not None:
        chunksize = check_count("chunksize", chunksize, 1)
    idx = list(range(len(points))) if order is None else [check_count(f"order[{k}]", i, 0) for k, i in enumerate(order)]
    if sorted(idx) != list(range(len(points))):
        raise ValueError("order must be a permutation of the point indices")
    if scheduler is not None:
        try:
            from dask.distributed import Client
        except ImportError as exc:  # pragma: no cover - exercised without dask
            raise ImportError("a Dask scheduler needs dask.distributed: pip install 'flexmodal[dask]'") from exc
        client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
        try:
            futures = client.map(func, points, pure=False)
            try:
                out = client.gather(futures)
            except BaseException:  # an error or an interrupt: the points not yet run are not started
                client.cancel(futures)
                raise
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


def _simulate_point(job):
    """Worker of :func:`simulate_many`: one run, its metrics (or the error it raised)."""
    spec, controller, params, gains, kw = job
    t0 = time.perf_counter()
    out = {"params": params, "gains": gains}
    try:
        ctrl = dataclasses.replace(controller, **gains) if gains else controller
        r = simulate(build_model(spec, Manipulator(**params)), ctrl, **kw)
    except Exception as exc:  # a diverging or refused run is a result of the sweep, not a crash
        out.update(error=f"{type(exc).__name__}: {exc}", wall_time=time.perf_counter() - t0)
        return out
    out.update(r.metrics(), method=r.meta["method"], steps=r.meta.get("steps"), wall_time=time.perf_counter() - t0)
    return out


def simulate_many(
    model_spec,
    controller,
    params_list=None,
    gains_list=None,
    workers=None,
    scheduler=None,
    t_final=20.0,
    dt=2e-3,
    theta_d=0.5,
    disturbance="constant",
    method="auto",
    rtol=None,
    on_result=None,
    loop=None,
) -> list:
    """Run one law on many plants (or many gain sets) through :func:`run_sweep`; per-run metrics.

    Parameters
    ----------
    model_spec : str
        Model specification (``"fd:100"``, flexmodal.specs).
    controller : Controller
        The law; with ``gains_list`` each run replaces its fields (``dataclasses.replace``).
    params_list : sequence of Manipulator or dict, optional
        Plants (a dict updates :data:`flexmodal.PAPER`); default: PAPER for every gain set.
    gains_list : sequence of dict, optional
        Controller field overrides, e.g. ``{"kp": 50.0}``; with ``params_list`` both lists pair up.
    workers, scheduler
        As :func:`run_sweep` (local processes, or a Dask scheduler address).
    t_final, dt, theta_d, disturbance, method, rtol
        As :func:`flexmodal.simulate`. ``dt`` is the output grid (default 2e-3 s: the adaptive
        method's accuracy does not depend on it; the response time is resolved to dt).
    loop : flexmodal.Loop, optional
        The law's implementation, as :func:`flexmodal.simulate`; a loop with noise needs a
        ``seed`` (each run then draws the same noise sequence: reproducible, and comparable
        across plants).

    Returns
    -------
    list of dict
        Per run, in order: the metrics of :meth:`Result.metrics` (``response_time``,
        ``peak_tip_deflection``, ...), ``method``, ``steps``, ``wall_time``, the run's ``params``
        and ``gains``; or ``error`` (a message) where the run failed.

    Raises
    ------
    TypeError, ValueError
        Before the first run: a ``model_spec`` that is not a spec string or does not build, a
        ``controller`` that is not a law, empty or mismatched lists, an unknown parameter or
        law field, a bad value of a field, and bad run arguments (``t_final``, ``dt``,
        ``method``, ``rtol``, ``disturbance``, ``theta_d``).
    SweepFailed
        When every run failed; its message groups the errors, its ``results`` holds the records.
    """
    if not isinstance(model_spec, str):
        raise TypeError(f"model_spec must be a model spec string such as 'fd:100', got {type(model_spec).__name__}")
    if not isinstance(controller, Controller):
        raise TypeError(f"controller must be a flexmodal Controller, got {type(controller).__name__}")
    if params_list is None and gains_list is None:
        raise ValueError("give params_list (plants) or gains_list (controller gains), or both")
    plants = (
        None
        if params_list is None
        else [_params(f"params_list[{i}]", p) for i, p in enumerate(_items("params_list", params_list))]
    )
    gains = (
        None
        if gains_list is None
        else [_gains(f"gains_list[{i}]", g, controller) for i, g in enumerate(_items("gains_list", gains_list))]
    )
    if plants is not None and gains is not None and len(plants) != len(gains):
        raise ValueError(f"params_list ({len(plants)}) and gains_list ({len(gains)}) must have the same length")
    n = len(plants if plants is not None else gains)
    plants = plants or [PAPER.to_dict()] * n
    gains = gains or [{}] * n
    # the run's own arguments, with the engine's validators, before the first run
    check_positive("t_final", t_final)
    check_positive("dt", dt)
    check_choice("method", method, METHODS)
    if rtol is not None:
        check_rtol(rtol)
    as_disturbance(disturbance)
    check_range("theta_d", as_reference(theta_d).final, -MAX_THETA_D, MAX_THETA_D)
    model = build_model(model_spec, Manipulator(**plants[0]))  # a bad spec fails here, not in every worker
    ClosedLoop(model, controller, theta_d)  # a law reading what the model lacks, a reference it cannot take
    if loop is not None:
        if not isinstance(loop, Loop):
            raise TypeError(f"loop must be a flexmodal.Loop, got {type(loop).__name__}")
        if loop.limits["noise"] and loop.seed is None:
            raise ValueError("a Loop with noise in a sweep needs a seed (Loop(..., seed=N)): runs must be reproducible")
    kw = dict(t_final=t_final, dt=dt, theta_d=theta_d, disturbance=disturbance, method=method, rtol=rtol, loop=loop)
    jobs = [(model_spec, controller, p, g, kw) for p, g in zip(plants, gains, strict=True)]
    out = run_sweep(_simulate_point, jobs, workers=workers, scheduler=scheduler, on_result=on_result)
    if all("error" in r for r in out):
        raise SweepFailed("simulate_many", out)
    return out


def _items(name: str, value) -> list:
    """A non-empty list from a sequence argument (``TypeError``/``ValueError`` naming it)."""
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__iter__"):
        raise TypeError(f"{name} must be a sequence, got {type(value).__name__}")
    items = list(value)
    if not items:
        raise ValueError(f"{name} is empty: give at least one entry, or leave it out (None)")
    return items


def _params(name: str, p) -> dict:
    if isinstance(p, Manipulator):
        return p.to_dict()
    if isinstance(p, dict):
        unknown = sorted(set(p) - set(PAPER.to_dict()))
        if unknown:
            raise ValueError(f"{name} has unknown parameter(s) {unknown}; the keys are {list(PAPER.to_dict())}")
        return PAPER.with_(**p).to_dict()
    raise TypeError(f"{name} must be a Manipulator or a dict, got {type(p).__name__}")


def _gains(name: str, g, controller) -> dict:
    if not isinstance(g, dict):
        raise TypeError(f"{name} must be a dict of the law's fields, got {type(g).__name__}")
    fields = [f.name for f in dataclasses.fields(controller) if f.init]
    unknown = sorted(set(g) - set(fields))
    if unknown:
        raise ValueError(
            f"{name} has unknown field(s) {unknown} of {type(controller).__name__}; its fields are {fields}"
        )
    dataclasses.replace(controller, **g)  # each value checked by the law
    return dict(g)
