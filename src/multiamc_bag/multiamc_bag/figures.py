"""The paper's Figures 4-9 from recorded runs: y vs y_m, θσ(t), β_i(t), schemes overlaid.

Line styles as in the paper: Multi-AMC solid, AMC dash-dotted, APPC dashed.
For θ ∈ R^p (p ≥ 2) the θσ figure has one panel per component; for more than
``BETA_PANELS_MAX`` candidates the weights are drawn as a heat map (candidate ×
time, colour = β), one panel per run, instead of one panel per weight.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)
import numpy as np  # noqa: E402

STYLES = {"multi-amc": "-", "amc": "-.", "appc": "--"}
NAMES = {"multi-amc": "Multi-AMC", "amc": "AMC", "appc": "APPC"}
BETA_SPLIT = 4  # β_1..β_4 in one figure, the rest in the other (Figures 6, 7, 9)
BETA_PANELS_MAX = 8  # up to this many candidates one panel per β_i; beyond, a heat map


def _label(run, runs) -> str:
    name = NAMES.get(run.scheme, run.scheme)
    same = [r for r in runs if r.scheme == run.scheme]
    return f"{name} (seed {run.scenario.get('seed')})" if len(same) > 1 else name


def _vector(theta) -> bool:
    return isinstance(theta, (list, tuple))


def _theta_text(theta, sep: str = ", ") -> str:
    return sep.join(format(v, "g") for v in theta) if _vector(theta) else format(theta, "g")


def _title(runs) -> str:
    s = runs[0].scenario
    case = {"ideal": "ideal case", "noisy": "unmodeled dynamics (noise + delay)"}.get(s.get("case"), s.get("case"))
    theta = s.get("theta")
    if theta is None:
        return f"{case}, θ* not recorded"
    if _vector(theta):
        return f"{case}, θ* = ({_theta_text(theta)})"
    unit = runs[0].parameter_units[0]
    return f"{case}, θ* = {theta:g}{f' {unit}' if unit else ''}"


def plot_runs(runs, out_dir, stem: str | None = None, dpi: int = 120) -> list[Path]:
    """Draw the figures of one scenario (θ*, case) for one or several runs overlaid.

    Parameters
    ----------
    runs : sequence of RecordedRun
        Runs of the same θ* and case (typically Multi-AMC, AMC, APPC).
    out_dir : path-like
        Created if missing.
    stem : str, optional
        File name prefix; default ``theta<θ*>_<case>`` (θ* ∈ R^p: its
        components joined by '_', e.g. ``theta0.375_0.125_ideal``).

    Returns
    -------
    list of Path
        ``<stem>_output.png`` (y and y_m in m over t in s), ``<stem>_theta.png``
        (θσ, true θ* dotted, in the scenario's ``parameter_units``; for p ≥ 2
        one panel per component, named after the scenario's ``parameters``) and, when a run has mixing weights, for N ≤ 8 candidates
        ``<stem>_beta_1-4.png`` and ``<stem>_beta_5-N.png``, for N > 8
        ``<stem>_beta_map.png`` (a heat map per run); APPC has none.
    """
    if not runs:
        raise ValueError("plot_runs needs at least one run")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    s = runs[0].scenario
    theta = s.get("theta")
    stem = stem or f"theta{'unknown' if theta is None else _theta_text(theta, '_')}_{s.get('case')}"
    title = _title(runs)
    paths = [_output(runs, title, out / f"{stem}_output.png", dpi), _theta(runs, title, out / f"{stem}_theta.png", dpi)]
    mixing = [r for r in runs if r.beta is not None]
    if mixing:
        n = max(r.beta.shape[1] for r in mixing)
        if n > BETA_PANELS_MAX:
            paths.append(_beta_map(mixing, runs, title, out / f"{stem}_beta_map.png", dpi))
            return paths
        groups = [range(0, min(BETA_SPLIT, n))] + ([range(BETA_SPLIT, n)] if n > BETA_SPLIT else [])
        for idx in groups:
            name = f"{stem}_beta_{idx[0] + 1}-{idx[-1] + 1}.png"
            paths.append(_beta(mixing, runs, idx, title, out / name, dpi))
    return paths


def _save(fig, path: Path, dpi: int) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def _output(runs, title: str, path: Path, dpi: int) -> Path:
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(runs[0].time, runs[0].y_ref, color="0.6", lw=1, label="reference $y_m$")
    for run in runs:
        ax.plot(run.time, run.y, STYLES.get(run.scheme, ":"), lw=1.2, label=_label(run, runs))
    unit = runs[0].output_unit
    ax.set(xlabel="t (s)", ylabel=f"y ({unit})" if unit else "y", title=f"Output response y(t), {title}")
    ax.grid(alpha=0.3)
    ax.legend()
    return _save(fig, path, dpi)


def _theta(runs, title: str, path: Path, dpi: int) -> Path:
    p = max(r.theta_sigma.shape[1] for r in runs)
    if p > 1:
        return _theta_components(runs, p, title, path, dpi)
    fig, ax = plt.subplots(figsize=(8, 4))
    for run in runs:
        ax.plot(run.time, run.theta_sigma[:, 0], STYLES.get(run.scheme, ":"), lw=1.2, label=_label(run, runs))
    theta = runs[0].scenario.get("theta")
    theta = theta[0] if _vector(theta) else theta  # p = 1 written as a list of one
    if theta is not None:
        ax.axhline(theta, color="k", ls=":", lw=1, label=f"θ* = {theta:g}")
    unit = runs[0].parameter_units[0]
    ax.set(xlabel="t (s)", ylabel=f"θσ ({unit})" if unit else "θσ", title=f"Parameter estimate θσ(t), {title}")
    ax.grid(alpha=0.3)
    ax.legend()
    return _save(fig, path, dpi)


def _beta(mixing, runs, idx: range, title: str, path: Path, dpi: int) -> Path:
    fig, axes = plt.subplots(len(idx), 1, figsize=(8, 1.8 * len(idx) + 0.8), sharex=True, squeeze=False)
    for ax, i in zip(axes[:, 0], idx):
        for run in mixing:
            if i < run.beta.shape[1]:
                ax.plot(run.time, run.beta[:, i], STYLES.get(run.scheme, ":"), lw=1.2, label=_label(run, runs))
        ax.set(ylabel=f"$\\beta_{{{i + 1}}}$", ylim=(-0.05, 1.05))
        ax.grid(alpha=0.3)
    axes[0, 0].set_title(f"Controller weights β(t), {title}")
    axes[0, 0].legend(loc="upper right")
    axes[-1, 0].set_xlabel("t (s)")
    return _save(fig, path, dpi)


def _component_label(scenario: dict, j: int) -> str:
    """'θσ,j' with the parameter's name and unit where the scenario has them."""
    names, units = scenario.get("parameters") or [], scenario.get("parameter_units") or []
    label = f"θσ,{j + 1}"
    if j < len(names):
        label += f" = {names[j]}"
    return label + (f" ({units[j]})" if j < len(units) and units[j] else "")


def _theta_components(runs, p: int, title: str, path: Path, dpi: int) -> Path:
    fig, axes = plt.subplots(p, 1, figsize=(8, 2.4 * p + 0.8), sharex=True, squeeze=False)
    s = runs[0].scenario
    theta = s.get("theta")
    star = np.atleast_1d(np.asarray(theta, dtype=float)) if theta is not None else None
    for j, ax in enumerate(axes[:, 0]):
        for run in runs:
            if j < run.theta_sigma.shape[1]:
                ax.plot(run.time, run.theta_sigma[:, j], STYLES.get(run.scheme, ":"), lw=1.2, label=_label(run, runs))
        if star is not None and j < star.size:
            ax.axhline(star[j], color="k", ls=":", lw=1, label=f"θ*_{j + 1} = {star[j]:g}")
        ax.set(ylabel=_component_label(s, j))
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
    axes[0, 0].set_title(f"Parameter estimate θσ(t), {title}")
    axes[-1, 0].set_xlabel("t (s)")
    return _save(fig, path, dpi)


def _beta_map(mixing, runs, title: str, path: Path, dpi: int) -> Path:
    """β of each mixing run as an image: candidate i (rows) over t (columns), colour β_i(t) in [0, 1]."""
    fig, axes = plt.subplots(len(mixing), 1, figsize=(8, 2.6 * len(mixing) + 0.9), sharex=True, squeeze=False)
    for ax, run in zip(axes[:, 0], mixing):
        n = run.beta.shape[1]
        ts = run.sample_time
        image = ax.imshow(run.beta.T, aspect="auto", origin="lower", interpolation="nearest", cmap="viridis",
                          vmin=0.0, vmax=1.0, extent=(-ts / 2, (run.steps - 0.5) * ts, 0.5, n + 0.5))
        ticks = range(1, n + 1) if n <= 16 else range(1, n + 1, max(1, n // 8))
        ax.set_yticks(list(ticks))
        ax.set(ylabel="candidate i")
        ax.set_title(_label(run, runs), loc="left", fontsize="medium")
        fig.colorbar(image, ax=ax, pad=0.01, label="$\\beta_i$")
    fig.suptitle(f"Controller weights β(t), {title}")
    axes[-1, 0].set_xlabel("t (s)")
    return _save(fig, path, dpi)
