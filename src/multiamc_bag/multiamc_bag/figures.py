"""The paper's Figures 4-9 from recorded runs: y vs y_m, θσ(t), β_i(t), schemes overlaid.

Line styles as in the paper: Multi-AMC solid, AMC dash-dotted, APPC dashed.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)

STYLES = {"multi-amc": "-", "amc": "-.", "appc": "--"}
NAMES = {"multi-amc": "Multi-AMC", "amc": "AMC", "appc": "APPC"}
BETA_SPLIT = 4  # β_1..β_4 in one figure, the rest in the other (Figures 6, 7, 9)


def _label(run, runs) -> str:
    name = NAMES.get(run.scheme, run.scheme)
    same = [r for r in runs if r.scheme == run.scheme]
    return f"{name} (seed {run.scenario.get('seed')})" if len(same) > 1 else name


def _title(runs) -> str:
    s = runs[0].scenario
    case = {"ideal": "ideal case", "noisy": "unmodeled dynamics (noise + delay)"}.get(s.get("case"), s.get("case"))
    theta = s.get("theta")
    return f"{case}, θ* = {theta:g} N/m" if theta is not None else f"{case}, θ* not recorded"


def plot_runs(runs, out_dir, stem: str | None = None, dpi: int = 120) -> list[Path]:
    """Draw the figures of one scenario (θ*, case) for one or several runs overlaid.

    Parameters
    ----------
    runs : sequence of RecordedRun
        Runs of the same θ* and case (typically Multi-AMC, AMC, APPC).
    out_dir : path-like
        Created if missing.
    stem : str, optional
        File name prefix; default ``theta<θ*>_<case>``.

    Returns
    -------
    list of Path
        ``<stem>_output.png`` (y and y_m in m over t in s), ``<stem>_theta.png``
        (θσ in N/m, true θ* dotted) and, when a run has mixing weights,
        ``<stem>_beta_1-4.png`` and ``<stem>_beta_5-N.png`` (APPC has none).
    """
    if not runs:
        raise ValueError("plot_runs needs at least one run")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    s = runs[0].scenario
    theta = s.get("theta")
    stem = stem or f"theta{'unknown' if theta is None else format(theta, 'g')}_{s.get('case')}"
    title = _title(runs)
    paths = [_output(runs, title, out / f"{stem}_output.png", dpi), _theta(runs, title, out / f"{stem}_theta.png", dpi)]
    mixing = [r for r in runs if r.beta is not None]
    if mixing:
        n = max(r.beta.shape[1] for r in mixing)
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
    ax.set(xlabel="t (s)", ylabel="y (m)", title=f"Output response y(t), {title}")
    ax.grid(alpha=0.3)
    ax.legend()
    return _save(fig, path, dpi)


def _theta(runs, title: str, path: Path, dpi: int) -> Path:
    fig, ax = plt.subplots(figsize=(8, 4))
    for run in runs:
        ax.plot(run.time, run.theta_sigma, STYLES.get(run.scheme, ":"), lw=1.2, label=_label(run, runs))
    theta = runs[0].scenario.get("theta")
    if theta is not None:
        ax.axhline(theta, color="k", ls=":", lw=1, label=f"θ* = {theta:g}")
    ax.set(xlabel="t (s)", ylabel="θσ (N/m)", title=f"Parameter estimate θσ(t), {title}")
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
