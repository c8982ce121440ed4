"""(e) Figures: non-empty PNGs for three overlaid runs."""
from multiamc_bag import read_bag
from multiamc_bag.figures import plot_runs


def test_three_runs_overlaid(bags, tmp_path):
    runs = [read_bag(bags[s]) for s in ("multi-amc", "amc", "appc")]
    paths = plot_runs(runs, tmp_path / "figs")
    names = [p.name for p in paths]
    assert names == ["theta0.05_ideal_output.png", "theta0.05_ideal_theta.png",
                     "theta0.05_ideal_beta_1-4.png", "theta0.05_ideal_beta_5-7.png"]
    for p in paths:
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_appc_alone_has_no_beta_figures(bags, tmp_path):
    paths = plot_runs([read_bag(bags["appc"])], tmp_path, stem="appc")
    assert [p.name for p in paths] == ["appc_output.png", "appc_theta.png"]
