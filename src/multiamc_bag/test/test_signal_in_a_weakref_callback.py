"""A Ctrl-C that lands in importlib's module-lock weakref callback, where Python prints an exception and drops
it ("Exception ignored in: <function _get_module_lock.<locals>.cb>", seen once in CI during analyze_bag.py's
imports): the signal is delivered again once the program has left it, so it still ends the program cleanly."""
import subprocess
import sys
import textwrap

import pytest

PROGRAM = textwrap.dedent("""
    import gc, os, signal, sys, time, weakref
    from multiamc_bag.signals import {setup}
    # a function with importlib's callback's name and file, run as a weakref callback as importlib's is
    namespace = {{}}
    exec(compile("def cb(ref):\\n    os.kill(os.getpid(), signal.SIGINT)\\n    for _ in range(100000): pass\\n",
                 "<frozen importlib._bootstrap>", "exec"), {{"os": os, "signal": signal}}, namespace)
    class Thing: pass
    thing = Thing()
    ref = weakref.ref(thing, namespace["cb"])
    del thing
    gc.collect()
    try:
        for _ in range(200):
            time.sleep(0.01)
    {handler}
    print("not interrupted")
""")


@pytest.mark.parametrize("setup, handler", [
    ("exit_on_signals; exit_on_signals('prog')", "finally:\n        pass"),
    ("Interrupts; Interrupts('prog').install()", "finally:\n        pass"),
])
def test_the_signal_still_ends_the_program_without_a_traceback(setup, handler):
    out = subprocess.run([sys.executable, "-c", PROGRAM.format(setup=setup, handler=handler)], capture_output=True,
                         text=True, timeout=30)
    assert out.returncode == 130, out.stderr
    assert "not interrupted" not in out.stdout
    assert "Exception ignored" not in out.stderr and "Traceback" not in out.stderr
    assert "prog: interrupted by SIGINT" in out.stderr
