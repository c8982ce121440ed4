"""Start a node's process: a fork of this one where that is the same as a fresh start, else the command itself.

A node started afresh (``python -m package.executable``) spends about 0.45 s of CPU before its rclpy node
exists: the interpreter's start, numpy and the core's modules, which the orchestrator has imported already.
Three nodes at once on 2 cores made the start-up wait for them in about half of the runs (results/profile.md).
A fork of this process carries those modules over; the child then imports rclpy and the node's own module,
as a fresh process would. It forks only where the child is such a fresh process in all that matters
(:func:`can_fork`):

- this process runs one thread and has not imported rclpy (rclpy's tracing library starts threads as it is
  imported, Fast DDS more at ``rclpy.init``; a fork copies no thread, and a lock held by one would stay held);
- the node's interpreter is this one (the console script's ``#!`` line), started without options;
- the environment's ``PYTHON*`` variables are this process's, but for ``PYTHONPATH`` (the child's module path
  becomes the one a fresh start would have: its working folder, ``PYTHONPATH``, then this interpreter's own),
  ``PYTHONUNBUFFERED`` and ``PYTHONDONTWRITEBYTECODE`` (both set in the child);
- setproctitle is installed: the child's command line (``ps``, ``pgrep -f``, ``/proc``) becomes the command's.

The child then checks that every module imported so far is the file it would import under that path; if one
is not, it replaces itself with the command (``execve``), as :class:`subprocess.Popen` would have started it.
A forked child waits for its :meth:`ForkedProcess.release`, so that the orchestrator's own participant is
created first, without three nodes' imports competing for the cores. Otherwise, and for a restart during a run
(the middleware's threads run then), the command itself is started (:class:`subprocess.Popen`). Both kinds of
process answer ``pid``, ``returncode``, ``poll``, ``wait``, ``send_signal`` and ``kill`` alike.
"""
from __future__ import annotations

import gc
import importlib
import importlib.machinery
import importlib.util
import io
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import traceback
from pathlib import Path

#: ``PYTHON*`` variables the child sets for itself; any other must be the same as this process's.
CHILD_SETS = ("PYTHONPATH", "PYTHONUNBUFFERED", "PYTHONDONTWRITEBYTECODE")
#: Interpreter options a plain ``python`` has (sys.flags fields), which a forked child keeps from this process.
PLAIN_FLAGS = ("debug", "inspect", "interactive", "optimize", "verbose", "no_site", "ignore_environment",
               "isolated", "dev_mode", "safe_path", "bytes_warning")


class ForkedProcess:
    """A child forked by :func:`start`, with the part of :class:`subprocess.Popen`'s interface a graph uses.

    It waits, before it imports anything, until :meth:`release` (``gate``: this end of a socket pair whose other
    end it reads); a signal sent before that, or this process's end, makes it exit 0 instead, having started
    nothing."""

    def __init__(self, pid: int, args: list[str], gate: socket.socket):
        self.pid, self.args, self._gate = pid, args, gate
        self.returncode: int | None = None

    def release(self) -> None:
        """Let the child go on (a child that died meanwhile is seen by :meth:`poll`; no SIGPIPE here)."""
        if self._gate is not None:
            try:
                self._gate.send(b"g", socket.MSG_NOSIGNAL)
            except OSError:
                pass
            self._close_gate()

    def _close_gate(self) -> None:
        self._gate.close()
        self._gate = None

    def poll(self) -> int | None:
        if self.returncode is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        end = None if timeout is None else time.monotonic() + timeout
        delay = 0.0005
        while self.poll() is None:
            if end is not None and time.monotonic() >= end:
                raise subprocess.TimeoutExpired(self.args, timeout)
            time.sleep(delay if end is None else min(delay, max(0.0, end - time.monotonic())))
            delay = min(2 * delay, 0.05)
        return self.returncode

    def send_signal(self, sig: int) -> None:
        if self._gate is not None:  # not released: it exits, having started nothing
            self._close_gate()
        if self.poll() is None:
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)


def start(command: list[str], env: dict[str, str], log: Path, fork: bool):
    """Start ``command`` (``[interpreter, '-m', module, *arguments]``) with ``env``, its output in ``log``: a
    fork of this process if ``fork`` (:func:`can_fork` said so), else the command itself.

    Call it with the signals the node handles itself blocked (the child unblocks them once its handlers are
    in, as a node started afresh does). Returns a :class:`ForkedProcess`, which waits for its ``release()``, or
    a :class:`subprocess.Popen`, already started (:func:`release` takes either)."""
    with open(log, "w") as sink:
        if not fork:
            return subprocess.Popen(command, stdout=sink, stderr=subprocess.STDOUT, env=env)
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
        gate, childs_gate = socket.socketpair()
        gc.freeze()  # the child's collector never visits (so never copies, nor finalises) this process's objects
        try:
            pid = os.fork()
            if pid == 0:
                _child(command, env, sink.fileno(), childs_gate.fileno())  # never returns
        except BaseException:
            gate.close()
            raise
        finally:
            gc.unfreeze()
            childs_gate.close()
    return ForkedProcess(pid, command, gate)


def release(process) -> None:
    """Let a process of :func:`start` go on (a forked one waits for this; one started afresh runs already)."""
    if isinstance(process, ForkedProcess):
        process.release()


def can_fork(command: list[str], env: dict[str, str]) -> bool:
    """Whether a fork of this process can stand for a fresh start of ``command`` with ``env``: the module
    docstring's conditions, but for the modules, which the child checks itself (and if one differs, it starts
    ``command`` instead: it replaces itself with it)."""
    if len(command) < 3 or command[1] != "-m" or os.path.abspath(command[0]) != os.path.abspath(sys.executable):
        return False
    if "rclpy" in sys.modules or threading.active_count() > 1 or _threads() != 1:
        return False
    if any(getattr(sys.flags, name) for name in PLAIN_FLAGS) or sys._xoptions or sys.warnoptions:
        return False
    names = {n for n in set(os.environ) | set(env) if n.startswith("PYTHON") and n not in CHILD_SETS}
    if any(os.environ.get(n) != env.get(n) for n in names):
        return False
    try:  # the child's command line in ps, /proc and pgrep is its own, not a copy of this process's
        importlib.import_module("setproctitle")
    except ImportError:
        return False
    return True


def _threads() -> int:
    """Threads of this process as the kernel counts them (C libraries' too)."""
    try:
        return len(os.listdir("/proc/self/task"))
    except OSError:
        return 0  # no /proc: cannot tell, so never fork


def _fresh_path(env: dict[str, str]) -> list[str]:
    """``sys.path`` of ``python -m`` started afresh here with ``env``: the working folder, env's PYTHONPATH,
    then this interpreter's own (this process's path without its first entry, its script's folder, and without
    its own PYTHONPATH)."""
    own = {os.path.abspath(p) for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p}
    extra = [os.path.abspath(p) for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    return [os.getcwd(), *extra, *(p for p in sys.path[1:] if os.path.abspath(p) not in own)]


def _same_modules(path: list[str]) -> bool:
    """Whether every top-level module imported here from a file is the file ``path`` would give."""
    for name, module in list(sys.modules.items()):
        spec = getattr(module, "__spec__", None)
        if "." in name or spec is None or not (spec.has_location or spec.submodule_search_locations):
            continue
        found = importlib.machinery.PathFinder.find_spec(name, path)
        if found is None:
            continue  # not importable there: the node cannot use it either way
        if _location(found) != _location(spec):
            return False
    return True


def _location(spec) -> tuple:
    if spec.has_location and spec.origin:
        return (os.path.realpath(spec.origin),)
    return tuple(os.path.realpath(p) for p in spec.submodule_search_locations or ())


def _child(command: list[str], env: dict[str, str], log_fd: int, gate: int) -> None:
    """The forked child: wait for the gate, check its modules, become what ``command`` would have started (or
    start ``command`` itself if a module differs), run the node's ``main``, exit with its code (never through
    this process's callers, ``finally`` blocks or exit handlers)."""
    code = 1
    try:
        os.dup2(log_fd, 1)
        os.dup2(log_fd, 2)
        for fd in _open_descriptors():
            if fd > 2 and fd != gate:
                try:
                    os.close(fd)
                except OSError:  # the listing's own
                    pass
        if os.read(gate, 1) != b"g":  # stopped, or this process's parent ended, before its release
            os.write(2, f"[INFO] [{command[2]}]: stopped before it started (the run ended first)\n".encode())
            os._exit(0)
        os.close(gate)
        path = _fresh_path(env)
        if not _same_modules(path):  # 0.06-0.09 s of CPU, after the release: the parent's participant goes first
            os.execve(command[0], command, env)
        import setproctitle
        setproctitle.setproctitle(" ".join(command))  # before os.environ changes: it reuses the environment's memory
        for signum in signal.valid_signals():  # a fresh interpreter's dispositions
            if signum in (signal.SIGKILL, signal.SIGSTOP):
                continue
            fresh = (signal.default_int_handler if signum == signal.SIGINT else
                     signal.SIG_IGN if signum in (signal.SIGPIPE, getattr(signal, "SIGXFSZ", None)) else signal.SIG_DFL)
            try:
                signal.signal(signum, fresh)
            except (OSError, ValueError):
                pass
        os.environ.clear()
        os.environ.update(env)
        sys.path[:] = path
        sys.dont_write_bytecode = bool(env.get("PYTHONDONTWRITEBYTECODE"))
        sys.stdout = io.TextIOWrapper(io.FileIO(1, "w", closefd=False), write_through=True)
        sys.stderr = io.TextIOWrapper(io.FileIO(2, "w", closefd=False), write_through=True,
                                      errors="backslashreplace")
        sys.argv = [importlib.util.find_spec(command[2]).origin, *command[3:]]  # as `python -m` sets it
        code = importlib.import_module(command[2]).main()
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        if not isinstance(exc.code, (int, type(None))):
            print(exc.code, file=sys.stderr)
    except BaseException:  # what a fresh interpreter prints for an uncaught exception (or a failed execve)
        traceback.print_exc()
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(code if isinstance(code, int) else 0)


def _open_descriptors() -> list[int]:
    try:
        return [int(fd) for fd in os.listdir("/proc/self/fd")]
    except OSError:
        return list(range(3, 256))
