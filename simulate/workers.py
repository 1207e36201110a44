"""What every worker of crankcrack's process pools does first: end when the run that started it is gone.

A pool's workers share its pipes. When the parent is killed outright — SIGKILL, the OOM killer, or
a SIGTERM or SIGHUP, whose default action ends Python without any clean-up — a worker that is
still busy finishes its task and then blocks for ever writing a result nobody reads: the other
workers hold the pipe's read end too, so it never breaks (seen with `crankcrack generate
--workers 2` and `crankcrack signatures --workers 2`: both workers sat in ``anon_pipe_write``,
each holding its memory, until killed by hand). A watcher thread in each worker ends it once its
parent has changed, i.e. once it has been handed to init or a subreaper. It only sleeps and reads
the parent's pid, so it changes no result.
"""

from __future__ import annotations

import itertools
import os
import threading
import time

POLL_S = 0.5


def exit_with_parent(parent_pid: int, poll_s: float = POLL_S) -> None:
    """Pool initializer (``initializer=exit_with_parent, initargs=(os.getpid(),)``): end this
    process, with no clean-up, within ``poll_s`` of process ``parent_pid`` ceasing to be its parent."""
    if os.getppid() != parent_pid:  # the parent died before this worker started
        os._exit(1)

    def watch():
        while os.getppid() == parent_pid:
            time.sleep(poll_s)
        os._exit(1)

    threading.Thread(target=watch, name="crankcrack-exit-with-parent", daemon=True).start()


def spawned_results(func, jobs, workers: int):
    """Yield ``func(*args)`` for each ``args`` of ``jobs`` as they finish (in order, in this process,
    for one worker), on ``workers`` spawned processes that end with this one, with at most two jobs
    per worker in flight so that memory stays bounded for any number of jobs. Spawned, not forked:
    a forked worker would inherit the caller's open HDF5 handles."""
    jobs = iter(jobs)
    if workers == 1:
        for args in jobs:
            yield func(*args)
        return
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                             initializer=exit_with_parent, initargs=(os.getpid(),)) as pool:
        running = {pool.submit(func, *args) for args in itertools.islice(jobs, 2 * workers)}
        while running:
            done, running = wait(running, return_when=FIRST_COMPLETED)
            for fut in done:
                yield fut.result()
                nxt = next(jobs, None)
                if nxt is not None:
                    running.add(pool.submit(func, *nxt))
