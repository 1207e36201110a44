"""simulate/workers.py: a pool worker ends when the run that started it is killed outright."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# A run with a one-worker pool that is busy in a long task when the run is SIGKILLed.
RUN = textwrap.dedent("""
    import multiprocessing, os, sys, time
    from concurrent.futures import ProcessPoolExecutor
    from simulate.workers import exit_with_parent
    if __name__ == "__main__":
        with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                                 initializer=exit_with_parent, initargs=(os.getpid(),)) as pool:
            print(pool.submit(os.getpid).result(), flush=True)
            pool.submit(time.sleep, 600).result()
""")


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie child of someone else's is gone for our purpose
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"
    except OSError:
        return True


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX process model")
def test_a_busy_worker_ends_when_its_run_is_sigkilled():
    proc = subprocess.Popen([sys.executable, "-c", RUN], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        worker = int(proc.stdout.readline())
        assert alive(worker)
        time.sleep(0.5)  # the worker is inside its 600 s task now
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        deadline = time.time() + 20
        while alive(worker) and time.time() < deadline:
            time.sleep(0.1)
        gone = not alive(worker)
    finally:
        proc.kill()
    if not gone:
        os.kill(worker, signal.SIGKILL)
    assert gone, "the worker outlived its killed run"
