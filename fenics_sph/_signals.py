"""SIGINT and SIGTERM stop a run between two steps, on every rank at the same step (private).

The handler only sets a flag; the driver reduces it over the ranks with each step's time step
(:meth:`StopSignals.local` rides in that ``Allreduce``; :meth:`StopSignals.requested` is its own
reduction, asked once after the last step), so that every rank leaves the loop at the same
step even when the signal reached some ranks only, or a step later. Under
``mpiexec`` (MPICH's hydra) a signal sent to ``mpiexec`` is passed on to every rank.
"""

from __future__ import annotations

import signal
import threading
from types import FrameType
from typing import Any

from mpi4py import MPI

import numpy as np

#: The signals that stop a run.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopSignals:
    """Catch SIGINT/SIGTERM while a run steps (only in the main thread; else a no-op).

    Args:
        comm: the run's communicator.
    """

    def __init__(self, comm: MPI.Comm) -> None:
        self.comm = comm
        self._flag = np.zeros(1, dtype=np.int64)
        self._buf = np.zeros(1, dtype=np.int64)
        self.signum: int | None = None
        self._old: dict[int, Any] = {}
        if threading.current_thread() is threading.main_thread():
            for sig in STOP_SIGNALS:
                self._old[sig] = signal.signal(sig, self._handle)

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        del frame
        self._flag[0] = max(int(self._flag[0]), int(signum))

    def local(self) -> int:
        """The largest stop signal this rank got (0: none); not collective."""
        return int(self._flag[0])

    def note(self, signum: int) -> int:
        """Record ``signum`` (reduced over the ranks by the caller) as :attr:`signum`."""
        self.signum = int(signum)
        return self.signum

    def requested(self) -> bool:
        """Whether any rank got a stop signal (collective); sets :attr:`signum`."""
        if self.comm.size > 1:
            self.comm.Allreduce(self._flag, self._buf, op=MPI.MAX)
            got = int(self._buf[0])
        else:
            got = int(self._flag[0])
        if got:
            self.signum = got
        return bool(got)

    def restore(self) -> None:
        """Put back the handlers found at the start."""
        for sig, old in self._old.items():
            signal.signal(sig, old if old is not None else signal.SIG_DFL)
        self._old = {}
