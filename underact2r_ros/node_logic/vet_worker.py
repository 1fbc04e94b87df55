"""Goal vetting in a worker process, so a rollout never holds the control loop's interpreter.

A rollout is tens to hundreds of ms of Python. In a thread it would hold the GIL
against the loop that answers joint states; in a process it does not. The
worker is a fresh interpreter (``python -m underact2r_ros.node_logic.vet_worker``), not a
multiprocessing child, so a user's script is never re-imported in it. Jobs and
results go over its stdin/stdout as length-prefixed pickles; one job at a time.
ROS-free.
"""

from __future__ import annotations

import os
import pickle
import signal
import struct
import subprocess
import sys
import threading
from collections.abc import Callable
from typing import Any

_HEADER = struct.Struct("!Q")


def _send(stream, obj: Any) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_HEADER.pack(len(data)) + data)
    stream.flush()


def _recv(stream) -> Any:
    head = stream.read(_HEADER.size)
    if len(head) < _HEADER.size:
        raise EOFError("vetting worker closed its pipe")
    (n,) = _HEADER.unpack(head)
    data = stream.read(n)
    if len(data) < n:
        raise EOFError("vetting worker closed its pipe mid-message")
    return pickle.loads(data)


class VetWorker:
    """Runs ``fn(job)`` (a module-level function) in a worker process, one job at a time.

    ``submit(fn, job, done)`` returns at once; ``done(result)`` is called from a reader
    thread with fn's return value, or with the exception it raised (a dead worker gives
    a RuntimeError, and the next submit starts a new one).
    """

    def __init__(self) -> None:
        self._proc: subprocess.Popen | None = None
        self._lock = threading.Lock()
        self._closed = False

    def start(self) -> None:
        """Start the worker now (it imports numpy and scipy once, before the first job)."""
        with self._lock:
            self._ensure()

    def _ensure(self) -> subprocess.Popen:
        if self._closed:
            raise RuntimeError("vetting worker is shut down")
        if self._proc is None or self._proc.poll() is not None:
            env = dict(os.environ)
            self._proc = subprocess.Popen([sys.executable, "-m", "underact2r_ros.node_logic.vet_worker"],
                                          stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env)
        return self._proc

    def submit(self, fn: Callable[[Any], Any], job: Any, done: Callable[[Any], None]) -> None:
        with self._lock:
            proc = self._ensure()
            _send(proc.stdin, (fn, job))

        def read() -> None:
            try:
                kind, value = _recv(proc.stdout)
            except (EOFError, OSError, pickle.UnpicklingError) as exc:
                value = RuntimeError(f"vetting worker died: {exc}")
            done(value)

        threading.Thread(target=read, name="vet-result", daemon=True).start()

    def shutdown(self) -> None:
        """Stop the worker (a job in progress is abandoned)."""
        with self._lock:
            self._closed = True
            proc, self._proc = self._proc, None
        if proc is not None and proc.poll() is None:
            try:
                if proc.stdin is not None:
                    proc.stdin.close()
            except OSError:
                pass
            try:
                proc.wait(timeout=0.5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def main() -> None:
    # Ctrl-C and SIGTERM to the process group are the parent's to handle; the worker ends when
    # the parent closes its pipe (or dies).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    from underact2r_ros.planning import rollout as predict  # noqa: F401  (numpy, scipy: once, before the first job)

    stdin, stdout = sys.stdin.buffer, sys.stdout.buffer
    sys.stdout = sys.stderr  # anything a job prints must not corrupt the pipe
    while True:
        try:
            fn, job = _recv(stdin)
        except EOFError:
            return
        try:
            reply = ("ok", fn(job))
        except Exception as exc:
            reply = ("raised", exc)
        try:
            _send(stdout, reply)
        except (BrokenPipeError, OSError):
            return  # the parent is gone


if __name__ == "__main__":
    main()
