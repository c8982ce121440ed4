"""Shared command-line plumbing of the scripts (not a script itself)."""
from __future__ import annotations

import os
import sys
from pathlib import Path

import _venv

_venv.use_project_python()  # a script started with a python3 without the project's packages runs again with .venv's

# The per-step matrices are tiny: BLAS threads only add overhead. Must precede numpy.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from multiamc_bag.outputs import (OutputPathError, OutputWriteError, check_output_dir, check_output_file,  # noqa: E402
                                  write_output)  # (stdlib only)
from multiamc_bag.signals import exit_on_signals  # noqa: E402,F401 (stdlib only; re-exported for the scripts)

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_CONFIG = ROOT / "config" / "two_cart.yaml"


def fail(message: str, code: int = 2):
    """Print an error to stderr and exit."""
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(code)


def exit_now(code: int):
    """End the program with ``code`` at once, without the interpreter's teardown, once its work is all written
    and closed: for run_graph.py, tearing down the modules and rclpy's and Fast DDS's libraries took 0.2 s of a
    5 s command (results/profile.md). Logging and the standard streams are flushed first."""
    import logging
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


def require_output_file(path, flag: str) -> Path:
    """Check, before any work, that the output file ``path`` (from ``flag``) can be written; else exit 2.

    Missing parent folders are created; the file itself is created and removed
    (or, if it exists, opened for appending). The error is one line naming the
    flag and the path, e.g. ``error: --csv /proc/x/out.csv: cannot create folder /proc/x (...)``.
    """
    try:
        return check_output_file(path, flag)
    except OutputPathError as exc:
        fail(str(exc))


def require_output_dir(path, flag: str, new: bool = False) -> Path:
    """Check, before any work, that files can be written in the folder ``path`` (from ``flag``); else exit 2.

    ``new=False``: the folder may exist (created if missing; a probe file is
    written and removed in it). ``new=True``: it must not exist yet (its
    parents are created; it is created and removed). One-line error naming the
    flag and the path, e.g. ``error: --out runs/x: is a file, expected a folder``.
    """
    try:
        return check_output_dir(path, flag, new=new)
    except OutputPathError as exc:
        fail(str(exc))


def write_output_or_exit(path, text: str, flag: str = "") -> Path:
    """Write the text file ``path`` (from ``flag``); if the write fails, exit 1 with one line naming the path
    and the reason, e.g. ``error: --json /dev/full: cannot be written (No space left on device)``; the
    partial file is removed. What was computed before is the caller's to have printed or kept already."""
    try:
        return write_output(path, text, flag)
    except OutputWriteError as exc:
        fail(str(exc), code=1)


def load_config_or_exit(path, overrides=None):
    """Load a configuration; a ConfigError, or a bank that cannot be designed from it, ends the program with
    one line."""
    from multiamc_core.config import ConfigError, load_config
    from multiamc_core.design import SingularDesignError
    try:
        return load_config(path, overrides)
    except ConfigError as exc:
        fail(str(exc))
    except SingularDesignError as exc:
        fail(f"{path}: the controller bank cannot be designed for this scenario ({exc})")


def param_overrides(items) -> dict:
    """``--param NAME:=VALUE`` items (VALUE in YAML syntax, read as the files are) as configuration overrides."""
    from multiamc_core.config import yaml_value
    overrides = {}
    for item in items:
        name, sep, text = item.partition(":=")
        if not sep or not name:
            fail(f"--param expects NAME:=VALUE, got {item!r}")
        overrides[name] = yaml_value(text)
    return overrides


def unit(name: str) -> str:
    """' m' after a value for unit m; '' for no unit."""
    return f" {name}" if name else ""


def rms_label(steps: int, sample_time: float) -> str:
    """The RMS line's label: over the first 50 s, or over the whole run when it is shorter (column-padded)."""
    from multiamc_core.metrics import RMS_WINDOW_S
    duration = steps * sample_time
    text = (f"RMS of y - y_m over the first {RMS_WINDOW_S:g} s" if duration >= RMS_WINDOW_S
            else f"RMS of y - y_m over all {duration:g} s")
    return f"{text:<35}"


def theta_text(theta, digits: int = 4) -> str:
    """θ as text: ``0.05`` for one parameter, ``(0.8, 1.2)`` for several."""
    import numpy as np
    values = [float(v) for v in np.atleast_1d(theta)]
    if len(values) == 1:
        return f"{values[0]:.{digits}g}"
    return "(" + ", ".join(f"{v:.{digits}g}" for v in values) + ")"


def parse_points(text: str, count: int, what: str) -> list:
    """θ* points from the command line, in the order of the config's parameters.

    For one parameter: comma-separated numbers, one point each (``0.05,0.1``).
    For p ≥ 2: points separated by ``;``, components by ``,`` (``0.6,0.3;1.5,0.7``).
    Returns floats (p = 1) or lists of p floats.
    """
    try:
        if count == 1:
            values = [float(v) for v in text.replace(";", ",").split(",") if v.strip()]
        else:
            values = [[float(v) for v in point.split(",")] for point in text.split(";") if point.strip()]
    except ValueError:
        fail(f"{what}: expected numbers, got {text!r}")
    if not values:
        fail(f"{what}: expected at least one θ*")
    bad = [v for v in values if count > 1 and len(v) != count]
    if bad:
        fail(f"{what}: each θ* needs {count} comma-separated components (the config's parameters), got {bad[0]}")
    return values


def require_verified_bank(config, accept: bool, delay: int = 0):
    """Refuse a bank that fails the start-up check of docs/algorithm.md §10 unless the file or the flag accepts it.

    The check is verification.startup_check: each box Ω_i proven Schur (edge
    theorem), each R_i Schur, the cover of Ω, and C2 on the grid points where
    boxes overlap; scripts/verify_bank.py is the full report with the dense grids.
    """
    from multiamc_core.verification import startup_check
    check = startup_check(config, delay)
    if check.ok:
        return check
    unproven = " ".join(f"C{i + 1}" for i, _ in check.unproven)
    reasons = ", ".join(filter(None, [
        f"candidates {unproven} are not proven Schur over their subsets (e.g. C{check.unproven[0][0] + 1} at "
        f"θ = {theta_text(check.unproven[0][1])})" if check.unproven else "",
        "R_i of " + " ".join(f"C{i + 1}" for i in check.r_not_schur) + " not Schur" if check.r_not_schur else "",
        f"the subsets do not cover Ω (θ = {theta_text(check.uncovered)} is in none)" if not check.covers else "",
        f"assumption C2 fails (max|root| {check.c2_worst_root:.4f} at θ = {theta_text(check.c2_worst_theta)})"
        if not check.c2_holds else "",
    ]))
    if accept or config.accept_failed_checks:
        print(f"warning: {config.source}: the bank fails verification ({reasons}); running it anyway",
              file=sys.stderr)
        return check
    fail(f"{config.source}: the bank fails verification ({reasons}); see scripts/verify_bank.py, "
         "or pass --accept-failed-checks to run it anyway")


def figure_path(path, flag: str) -> str:
    """The file a figure flag's PATH names, checked before any work: PATH itself when its suffix is one that
    matplotlib writes (png, svg, pdf, ...), PATH.png when it has none (the suffix is the file name's, never a
    folder's); else exit 2 with one line naming the flag and the supported suffixes. Check the result with
    :func:`require_output_file` and write to it with :func:`save_figure`, so the probe, the file and the
    message name the same path."""
    text = str(path)
    if not text or text.endswith(("/", os.sep)) or Path(text).is_dir():
        fail(f"{flag} {text}: is a folder, expected a file" if text else f"{flag}: empty path")
    root, suffix = os.path.splitext(text)
    if suffix in ("", "."):  # as matplotlib names it: 'fig' and 'fig.' are written to fig.png
        return text.rstrip(".") + ".png" if suffix else text + ".png"
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    supported = sorted(Figure().canvas.get_supported_filetypes())
    if suffix[1:].lower() not in supported:
        fail(f"{flag} {text}: unsupported figure suffix {suffix} (supported: {', '.join('.' + s for s in supported)}; "
             "none means .png)")
    return text


def save_figure(fig, path, flag: str = "", **options) -> Path:
    """``fig.savefig(path, **options)``; any failure becomes an OutputWriteError of one line naming the flag,
    the path and the reason, and a regular file left half-written there is removed."""
    p = Path(path)
    try:
        fig.savefig(p, **options)
    except (OSError, ValueError, RuntimeError) as exc:
        if p.is_file() and not p.is_symlink():
            try:
                p.unlink()
            except OSError:
                pass
        why = (exc.strerror if isinstance(exc, OSError) else None) or (str(exc).splitlines() or [type(exc).__name__])[0]
        raise OutputWriteError(f"{flag + ' ' if flag else ''}{path}: cannot be written ({why})") from None
    return p
