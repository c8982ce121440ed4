"""(e) Figures: non-empty PNGs for three overlaid runs; θσ per component for p ≥ 2; a β heat map for N > 8."""
import dataclasses

import matplotlib.image as mpimg
import numpy as np
import pytest
import yaml
from bag_recording import NAMESPACE, SCHEMES, diagnostics_row, scenario

from multiamc_bag import BagRecorder, read_bag, run_metrics
from multiamc_bag import figures
from multiamc_bag.figures import plot_runs
from multiamc_bag.writer import FLOAT64, TOPIC_TYPES


@pytest.fixture
def drawn(monkeypatch):
    """File name -> the matplotlib figure saved there (captured before it is closed)."""
    out = {}
    save = figures._save

    def keep(fig, path, dpi):
        out[path.name] = fig
        return save(fig, path, dpi)

    monkeypatch.setattr(figures, "_save", keep)
    return out


def png(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    return mpimg.imread(path)


def test_three_runs_overlaid(bags, tmp_path, drawn):
    runs = [read_bag(bags[s]) for s in ("multi-amc", "amc", "appc")]
    paths = plot_runs(runs, tmp_path / "figs")
    names = [p.name for p in paths]
    assert names == ["theta0.05_ideal_output.png", "theta0.05_ideal_theta.png",
                     "theta0.05_ideal_beta_1-4.png", "theta0.05_ideal_beta_5-7.png"]
    for p in paths:
        png(p)
    # p = 1 as before θ ∈ R^p: one θσ axis in N/m, a line per run, θ* dotted
    (ax,) = drawn["theta0.05_ideal_theta.png"].axes
    assert ax.get_ylabel() == "θσ (N/m)" and ax.get_title() == "Parameter estimate θσ(t), ideal case, θ* = 0.05 N/m"
    lines = ax.get_lines()
    assert [line.get_linestyle() for line in lines] == ["-", "-.", "--", ":"]
    for line, run in zip(lines, runs):
        np.testing.assert_array_equal(line.get_ydata(), run.theta_sigma[:, 0])
    assert lines[3].get_label() == "θ* = 0.05" and list(lines[3].get_ydata()) == [0.05, 0.05]
    assert [len(drawn[n].axes) for n in names[2:]] == [4, 3]
    assert [a.get_ylabel() for a in drawn[names[3]].axes] == ["$\\beta_{5}$", "$\\beta_{6}$", "$\\beta_{7}$"]


def test_appc_alone_has_no_beta_figures(bags, tmp_path):
    paths = plot_runs([read_bag(bags["appc"])], tmp_path, stem="appc")
    assert [p.name for p in paths] == ["appc_output.png", "appc_theta.png"]


def write_old_style(path, config, tr):
    """A p = 1 bag as recorded before θ ∈ R^p: θσ a std_msgs/Float64, no 'parameters' in the scenario."""
    steps = tr.y.shape[1]
    old = {k: v for k, v in scenario(config, tr.scheme, steps).items() if k != "parameters"}
    with BagRecorder(path, NAMESPACE, config.sample_time, old) as rec:
        rec.write("y_history", 0, [0.1, 0.2, 0.3, 0.4])
        for k in range(steps):
            rec.write("/clock", k, round(k * config.sample_time * 1e9))
            rec.write("y", k, tr.y[0, k])
            rec.write("theta_sigma", k, float(tr.theta_sigma[0, k, 0]))
            if tr.beta is not None:
                rec.write("beta", k, tr.beta[0, k])
            rec.write("diagnostics", k, diagnostics_row(tr, k))
            rec.write("u", k, tr.u[0, k])
            rec.write("y_ref", k, tr.y_ref[0, k])


def test_p1_figures_and_metrics_are_those_of_a_bag_from_before_theta_vectors(bags, config, trajectories, tmp_path,
                                                                             monkeypatch):
    """An old-style p = 1 bag (Float64 θσ, no parameter names) and a new one read the same, give the same
    metrics (final θσ a float) and the same figures, pixel for pixel."""
    with monkeypatch.context() as m:
        m.setitem(TOPIC_TYPES, "theta_sigma", FLOAT64)
        for s in SCHEMES:
            write_old_style(tmp_path / "old" / s, config, trajectories[s])
    info = yaml.safe_load((tmp_path / "old" / "amc" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    types = {t["topic_metadata"]["name"]: t["topic_metadata"]["type"] for t in info["topics_with_message_count"]}
    assert types[f"{NAMESPACE}/theta_sigma"] == "std_msgs/msg/Float64"
    old = [read_bag(tmp_path / "old" / s) for s in SCHEMES]
    new = [read_bag(bags[s]) for s in SCHEMES]
    for a, b in zip(old, new):
        assert "parameters" not in a.scenario and a.parameter_names is None and a.parameter_count == 1
        for name in ("y", "u", "y_ref", "theta_sigma", "performance", "estimates"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
        assert a.theta_sigma.shape == (1000, 1) and a.estimates.shape[2] == 1
        assert run_metrics(a) == run_metrics(b)
        assert type(run_metrics(a)["final_theta_sigma"]) is float
    old_paths = plot_runs(old, tmp_path / "old_figs")
    new_paths = plot_runs(new, tmp_path / "new_figs")
    assert [p.name for p in old_paths] == [p.name for p in new_paths]
    for a, b in zip(old_paths, new_paths):
        np.testing.assert_array_equal(png(a), png(b), err_msg=a.name)


def test_p2_theta_per_component_and_beta_heat_map(bags_p2, config_p2, tmp_path, drawn):
    """config/two_cart_mass_grid.yaml: θσ in one panel per component against θ*, β (N = 12) as a heat map per run."""
    runs = [read_bag(bags_p2[s]) for s in SCHEMES]
    paths = plot_runs(runs, tmp_path / "figs")
    assert [p.name for p in paths] == ["theta0.375_0.125_ideal_output.png", "theta0.375_0.125_ideal_theta.png",
                                       "theta0.375_0.125_ideal_beta_map.png"]
    for p in paths:
        png(p)
    theta = drawn["theta0.375_0.125_ideal_theta.png"]
    assert len(theta.axes) == 2
    assert theta.axes[0].get_title() == "Parameter estimate θσ(t), ideal case, θ* = (0.375, 0.125)"
    for j, ax in enumerate(theta.axes):
        assert ax.get_ylabel() == f"θσ,{j + 1} = {config_p2.parameter_names[j]} ({config_p2.parameter_units[j]})"
        lines = ax.get_lines()
        assert [line.get_linestyle() for line in lines] == ["-", "-.", "--", ":"]
        for line, run in zip(lines, runs):
            np.testing.assert_array_equal(line.get_ydata(), run.theta_sigma[:, j])
        assert list(lines[3].get_ydata()) == [config_p2.theta[j]] * 2
    heat = drawn["theta0.375_0.125_ideal_beta_map.png"]
    panels = [ax for ax in heat.axes if ax.images]
    assert [ax.get_title(loc="left") for ax in panels] == ["Multi-AMC", "AMC"]
    for ax, run in zip(panels, runs):
        (image,) = ax.images
        np.testing.assert_array_equal(image.get_array(), run.beta.T)
        assert image.get_clim() == (0.0, 1.0) and ax.get_ylim() == (0.5, 12.5)


def _with_field(run, key: str, value):
    """``run`` with its scenario's ``key`` set to ``value``, or left out (None: a bag from before the field)."""
    scenario = {k: v for k, v in run.scenario.items() if k != key}
    if value is not None:
        scenario[key] = value
    return dataclasses.replace(run, scenario=scenario)


@pytest.mark.parametrize("units, labels", [
    (None, ["θσ,1 = k(1/m1+1/m2)", "θσ,2 = k/(m1 m2)"]),  # a bag from before the units were recorded
    (["", "V"], ["θσ,1 = k(1/m1+1/m2)", "θσ,2 = k/(m1 m2) (V)"])])
def test_component_units_only_where_the_scenario_has_them(bags_p2, tmp_path, drawn, units, labels):
    run = read_bag(bags_p2["appc"])
    plot_runs([_with_field(run, "parameter_units", units)], tmp_path, stem="u")
    assert [a.get_ylabel() for a in drawn["u_theta.png"].axes] == labels


@pytest.mark.parametrize("unit, label", [("rad", "y (rad)"), ("", "y"), (None, "y (m)")])
def test_the_output_axis_carries_the_scenarios_output_unit(bags_p2, tmp_path, drawn, unit, label):
    """A user's plant (affine_tf) gives y's unit or none; a bag from before the field is the two carts' (m)."""
    run = read_bag(bags_p2["appc"])
    plot_runs([_with_field(run, "output_unit", unit)], tmp_path, stem="o")
    assert drawn["o_output.png"].axes[0].get_ylabel() == label


@pytest.mark.parametrize("units, label, title", [
    (["kg"], "θσ (kg)", "θ* = 0.05 kg"), ([""], "θσ", "θ* = 0.05"), (None, "θσ (N/m)", "θ* = 0.05 N/m")])
def test_a_single_parameter_carries_the_scenarios_unit(bags, tmp_path, drawn, units, label, title):
    """p = 1 of a user's plant: θσ's axis and θ* in the title in its unit or none; a bag from before the field is
    the two carts' (N/m)."""
    run = read_bag(bags["amc"])
    plot_runs([_with_field(run, "parameter_units", units)], tmp_path, stem="p")
    (ax,) = drawn["p_theta.png"].axes
    assert ax.get_ylabel() == label and ax.get_title() == f"Parameter estimate θσ(t), ideal case, {title}"


@pytest.mark.parametrize("n, names", [
    (8, ["x_beta_1-4.png", "x_beta_5-8.png"]),
    (9, ["x_beta_map.png"]),
    (40, ["x_beta_map.png"]),
])
def test_beta_panels_up_to_8_candidates_then_a_heat_map(bags, tmp_path, n, names):
    run = read_bag(bags["multi-amc"])
    beta = np.random.default_rng(0).dirichlet(np.ones(n), size=run.steps)
    beta[5] = np.nan  # a gap in a recovered run
    paths = plot_runs([dataclasses.replace(run, beta=beta)], tmp_path, stem="x")
    assert [p.name for p in paths[2:]] == names
    for p in paths:
        png(p)
