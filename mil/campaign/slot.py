"""One worker process seen from the side that dispatches to it: start, run with a limit, replace.

A slot owns at most one live worker. `run` sends a case and waits up to the time limit; a worker
that answers gives the run's outcome; one that hangs past the limit is killed, and one that dies
(a segfault, `abort()`, `os._exit`) is noticed by the end of its socket. Both become the run's
error, and the next run starts a fresh worker, so a broken run never takes the campaign down.
"""

from __future__ import annotations

import os
import pickle
import signal
import socket
import subprocess
import sys
import tempfile
import time
from multiprocessing.connection import Connection

from mil.campaign.case import Case
from mil.campaign.outcome import Outcome

STARTUP_LIMIT = 600.0  # s for a worker to import and unpickle its job
STDERR_TAIL = 1500  # characters of a dead worker's stderr quoted in the error


class WorkerStartError(RuntimeError):
    """A worker could not load its job: every run would fail the same way."""


def job_blob(job: object) -> bytes:
    """The job as a worker receives it, with this process's import path so it can unpickle it."""
    return pickle.dumps((list(sys.path), pickle.dumps(job)))


def _exit_text(code: int | None) -> str:
    if code is None:
        return "still running"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


class WorkerSlot:
    def __init__(self, blob: bytes):
        self._blob = blob
        self._proc: subprocess.Popen | None = None
        self._conn: Connection | None = None
        self._stderr = None
        self.starts = 0
        self.startup_time = 0.0  # s spent starting workers, summed

    def _start(self) -> None:
        t0 = time.perf_counter()
        ours, theirs = socket.socketpair()
        self._stderr = tempfile.TemporaryFile()
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "mil.campaign.worker", str(theirs.fileno()), str(os.getpid())],
            pass_fds=[theirs.fileno()],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=self._stderr,
            env=env,
        )
        theirs.close()
        self._conn = Connection(ours.detach())
        self.starts += 1
        self._conn.send(("init", self._blob))
        if not self._conn.poll(STARTUP_LIMIT):
            self._kill()
            raise WorkerStartError(f"a worker did not start within {STARTUP_LIMIT} s")
        try:
            reply = self._conn.recv()
        except (EOFError, OSError):
            text = self._death_text()
            self._kill()
            raise WorkerStartError(f"a worker died while starting: {text}") from None
        if reply[0] != "ready":
            self._kill()
            raise WorkerStartError(f"a worker could not load its job: {reply[1]}")
        self.startup_time += time.perf_counter() - t0

    def _death_text(self) -> str:
        assert self._proc is not None and self._stderr is not None
        try:
            code = self._proc.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            code = None
        self._stderr.seek(0)
        text = self._stderr.read().decode(errors="replace").split("\n\nExtension modules:")[0]
        tail = text[-STDERR_TAIL:].strip()
        return _exit_text(code) + (f"; its stderr ends: {tail}" if tail else "")

    def _kill(self) -> None:
        if self._proc is not None:
            self._proc.kill()
            self._proc.wait()
        for handle in (self._conn, self._stderr):
            if handle is not None:
                handle.close()
        self._proc = self._conn = self._stderr = None

    def run(self, case: Case, time_limit: float) -> Outcome:
        """The outcome of one case; a hang or a dead worker is the run's error, not an exception."""
        if self._proc is None:
            self._start()
        assert self._conn is not None
        start = time.perf_counter()
        try:
            self._conn.send(case)
            answered = self._conn.poll(time_limit)
            reply = self._conn.recv() if answered else None
        except (EOFError, OSError):
            error = f"the worker process died during the run ({self._death_text()})"
            self._kill()
            return Outcome(None, error, time.perf_counter() - start)
        if reply is None:
            self._kill()
            return Outcome(
                None, f"time limit of {time_limit:g} s exceeded; worker killed", time_limit
            )
        _, run_id, kpis, error, wall_time = reply
        assert run_id == case.run_id, (run_id, case.run_id)
        return Outcome(kpis, error, wall_time, time.perf_counter() - start)

    def interrupt(self) -> None:
        """Kill the worker now (from another thread): a run in progress ends as an error."""
        proc = self._proc
        if proc is not None:
            proc.kill()

    def close(self) -> None:
        """End the worker: closing its socket makes it leave its loop; kill it if it lingers."""
        if self._proc is None:
            return
        assert self._conn is not None
        self._conn.close()
        self._conn = None
        try:
            self._proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            pass
        self._kill()
