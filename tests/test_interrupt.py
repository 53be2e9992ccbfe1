"""SIGTERM/SIGINT during ``flexmodal reproduce`` (a real subprocess): exit 143/130, the worker
processes gone, no temporary files, every result file whole (docs/architecture.md).
"""

import glob
import multiprocessing as mp
import os
import signal
import subprocess
import sys
import time
import uuid

import pytest

import flexmodal.sweep as sweep
from flexmodal.engine.result import load_result
from flexmodal.io import TEMP_PREFIX
from flexmodal.sweep import Interrupted, interruptible

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _tagged_processes(tag):
    """PIDs of live processes whose environment carries ``tag`` (the CLI and its workers)."""
    pids = []
    for env in glob.glob("/proc/[0-9]*/environ"):
        try:
            with open(env, "rb") as fh:
                if tag.encode() in fh.read():
                    pids.append(int(env.split("/")[2]))
        except OSError:
            pass
    return pids


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs /proc to find the worker processes")
@pytest.mark.parametrize(
    "sig, status", [(signal.SIGTERM, 143), pytest.param(signal.SIGINT, 130, marks=pytest.mark.slow)]
)
def test_signal_during_reproduce_leaves_whole_files_and_no_workers(tmp_path, sig, status):
    tag = f"FLEXMODAL_TEST_TAG={uuid.uuid4().hex}"
    env = dict(os.environ, PYTHONPATH=ROOT, MPLBACKEND="Agg", FLEXMODAL_TEST_TAG=tag.split("=")[1])
    out = tmp_path / "rep"
    cmd = [
        sys.executable,
        "-c",
        "import sys; from flexmodal.cli import main; sys.exit(main())",
        "reproduce",
        "--quick",
        "--t-final",
        "0.5",
        "--workers",
        "2",
        "--out",
        str(out),
    ]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 90
        while not glob.glob(str(out / "runs" / "*.npz")):  # interrupt while the runs are going
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no run finished within 90 s"
            time.sleep(0.1)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == status, err.decode()[-2000:]
    assert b"interrupted" in err
    time.sleep(0.5)
    assert _tagged_processes(tag.split("=")[1]) == [], "worker processes outlived the command"
    left = [f for f in glob.glob(str(out / "**" / "*"), recursive=True) if os.path.basename(f).startswith(TEMP_PREFIX)]
    assert left == []
    runs = glob.glob(str(out / "runs" / "*.npz"))
    assert runs
    for f in runs:  # every file under its final name is whole
        assert len(load_result(f).t) > 1
    assert not (out / "report.md").exists()  # interrupted before the report


class _SignalInFinalizer:
    """Sends SIGTERM to its own process from ``__del__``: the handler then runs inside the
    finalizer, where Python prints its exception and swallows it (as when the signal lands while
    the garbage collector runs a casadi or matplotlib object's finalizer).
    """

    def __del__(self):
        os.kill(os.getpid(), signal.SIGTERM)
        for _ in range(1000):  # the handler runs at one of these bytecodes
            pass


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # the swallowed exception
def test_a_signal_swallowed_in_a_finalizer_still_interrupts_the_block():
    with pytest.raises(Interrupted, match="SIGTERM"):
        with interruptible():
            obj = _SignalInFinalizer()
            del obj  # the Interrupted raised in __del__ is swallowed here; the block ends normally


def _task_with_swallowed_sigterm(_):
    obj = _SignalInFinalizer()
    del obj
    return "finished"


@pytest.mark.skipif(not hasattr(os, "fork"), reason="forks a worker")
def test_a_worker_whose_sigterm_was_swallowed_exits_after_its_task():
    """The pool's worker (its SIGTERM handler installed) gets SIGTERM inside a finalizer during a
    task: the task finishes, and the worker exits with 143 instead of waiting for the next task
    (a worker waiting on the task queue after the pool's terminate() hung `flexmodal reproduce`
    about once in 8 interruptions).
    """
    ctx = mp.get_context("fork")

    def child():
        sweep._worker_init()
        sweep._indexed((_task_with_swallowed_sigterm, 0, None))
        os._exit(0)  # not reached with the fix

    proc = ctx.Process(target=child)
    proc.start()
    proc.join(30)
    assert proc.exitcode == 143
