"""Test driver (run as a fresh process by test_launcher.py): start a probe module through the launcher.

  launcher_driver.py fork|exec|abandon|dies-first MODULE [ARG ...]   start MODULE, print {"code", "kind"}
  launcher_driver.py conditions MODULE                   print can_fork under each condition

Imports yaml and marks the json module first, so that a forked child carries both over. The probe's output is
in the log file named by $PROBE_LOG; $PROBE_PARENT is this process's pid; $PROBE_CHILD_PATH goes in front of
the child's PYTHONPATH, not this process's."""
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

import yaml  # noqa: F401 (a module of this process that a child could see shadowed)

from multiamc_bringup import launcher

json.forked_marker = True  # only a forked child that was not replaced by its command sees it
mode, module, *args = sys.argv[1:]
os.environ["PROBE_PARENT"] = str(os.getpid())
command = [sys.executable, "-m", module, *args]
env = dict(os.environ, PYTHONUNBUFFERED="1")
if os.environ.get("PROBE_CHILD_PATH"):  # folders in front of the child's PYTHONPATH only
    env["PYTHONPATH"] = os.pathsep.join([os.environ["PROBE_CHILD_PATH"], env.get("PYTHONPATH", "")])
if mode == "conditions":
    found = {"plain": launcher.can_fork(command, env),
             "other interpreter": launcher.can_fork(["/usr/bin/env", "-m", module], env),
             "other PYTHONOPTIMIZE": launcher.can_fork(command, dict(env, PYTHONOPTIMIZE="1"))}
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait)
    thread.start()
    found["a thread runs"] = launcher.can_fork(command, env)
    stop.set()
    thread.join()
    while len(os.listdir("/proc/self/task")) > 1:  # the thread's own end, just after join returns
        time.sleep(0.001)
    found["after the thread"] = launcher.can_fork(command, env)
    import rclpy  # noqa: F401,E402
    found["rclpy imported"] = launcher.can_fork(command, env)
    print(json.dumps(found))
    raise SystemExit(0)
for signum in (signal.SIGINT, signal.SIGTERM):  # as an orchestrator's own handling does (multiamc_bag.signals)
    signal.signal(signum, lambda *_: None)
signal.signal(signal.SIGPIPE, signal.SIG_DFL)
blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
proc = launcher.start(command, env, Path(os.environ["PROBE_LOG"]), fork=mode != "exec")
signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
if mode == "abandon":
    proc.send_signal(signal.SIGINT)
elif mode == "dies-first":  # killed by someone else before its release: releasing it must not kill us (SIGPIPE)
    os.kill(proc.pid, signal.SIGKILL)
    while proc.poll() is None:
        time.sleep(0.01)
    launcher.release(proc)
else:
    launcher.release(proc)
print(json.dumps({"code": proc.wait(30), "kind": type(proc).__name__}), flush=True)
