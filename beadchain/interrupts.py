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

import os
import signal
import sys
import threading


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the process was, so that every ``finally`` runs."""


def _raise(signum, frame):
    raise Terminated(f"terminated by signal {signum}")


def _raise_once(signum, frame):
    """A worker's SIGTERM: raised once; later ones are ignored, so that the clean-up the first
    started (a run's temporary folder) is not cut short by a second (the pool's terminate of a
    broken pool, or the parent's death)."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _raise(signum, frame)


def terminate_as_interrupt() -> None:
    """In the main thread of the main process: SIGTERM raises :class:`Terminated`."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _raise)


def die_with_parent() -> None:
    """Initializer of a pool's worker processes: SIGTERM when the parent dies (Linux), raised as
    :class:`Terminated` in the worker too (once: see _raise_once), so that its run's temporary
    folder goes with it."""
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
