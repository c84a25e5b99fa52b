"""The same clean-up on SIGTERM as on Ctrl-C (SIGINT), and worker processes that die with their parent.

A terminal's Ctrl-C reaches every process of the group, and Python unwinds: pools shut down,
temporary folders go.  (Python acts on a signal between its own instructions: during one long
LAMMPS command, a chunk of a dynamic run, it waits for that command to return.)  A SIGTERM (``kill``, a batch scheduler's time limit) reaches one process,
whose default is to die at once, leaving its pool's workers orphaned and its temporary folders
(a partial dump among them) behind.  :func:`terminate_as_interrupt` turns SIGTERM into
KeyboardInterrupt in the main process; :func:`die_with_parent`, a pool initializer, asks Linux
to send a worker SIGTERM when its parent goes, however it goes.
"""
from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the process was, so that every ``finally`` runs."""


def _raise(signum, frame):
    raise Terminated(f"terminated by signal {signum}")


_tasks = 0  # the tasks this worker process is running (see task)
_quiet_when_idle = False


@contextlib.contextmanager
def task():
    """A pool worker's task: a SIGTERM outside every task (a worker waiting for one) ends the
    worker quietly, and so does one that unwinds a task, once it has, where
    die_with_parent(quiet_when_idle=True) set it up."""
    global _tasks
    _tasks += 1
    try:
        yield
    except Terminated:
        if _quiet_when_idle:
            # the task is unwound (its folders removed) and the worker is being stopped: going
            # back for another task would read a queue that the pool's tear-down closes under it,
            # and print that traceback
            os._exit(0)
        raise
    finally:
        _tasks -= 1


def _raise_once(signum, frame):
    """A worker's SIGTERM: raised once; later ones are ignored, so that the clean-up the first
    started (a run's temporary folder) is not cut short by a second (the pool's terminate of a
    broken pool, or the parent's death).  A worker between tasks has nothing of its own to clean
    up: it exits (SystemExit, which multiprocessing ends without a traceback)."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if _quiet_when_idle and not _tasks:
        raise SystemExit(0)
    _raise(signum, frame)


def terminate_as_interrupt() -> None:
    """In the main thread of the main process: SIGTERM raises :class:`Terminated`."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _raise)


def die_with_parent(quiet_when_idle: bool = False) -> None:
    """Initializer of a pool's worker processes: SIGTERM when the parent dies (Linux), raised as
    :class:`Terminated` in the worker too (once: see _raise_once), so that its run's temporary
    folder goes with it.  ``quiet_when_idle``: a SIGTERM between the worker's tasks (each in a
    :func:`task`) ends it without a traceback (a search that stops runs it no longer needs)."""
    global _quiet_when_idle
    _quiet_when_idle = bool(quiet_when_idle)
    signal.signal(signal.SIGTERM, _raise_once)
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            libc = ctypes.CDLL(None, use_errno=True)
            PR_SET_PDEATHSIG = 1
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover  (no prctl: the parent's clean-up only)
            return
        if os.getppid() == 1:  # the parent died before prctl took effect
            os._exit(1)
