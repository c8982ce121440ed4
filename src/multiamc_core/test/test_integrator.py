"""The controller's integrator z/(z - 1) (bank.integrator): a plant without a pole at z = 1 tracks y_m's levels."""
import pathlib
import subprocess
import sys
from fractions import Fraction

import numpy as np
import pytest

from multiamc_core.certificate import exact_closed_loop
from multiamc_core.config import ConfigError, load_config, parse_config
from multiamc_core.design import closed_loop
from multiamc_core.designer import needs_integrator
from multiamc_core.family import AffinePlantFamily
from multiamc_core.multicontroller import MixingMulticontroller
from multiamc_core.simulation import simulate

ROOT = pathlib.Path(__file__).resolve().parents[3]
INPUT = ROOT / "docs" / "examples" / "mass_spring_plant.yaml"
SHIPPED = ROOT / "config" / "mass_spring.yaml"


def _family():
    """D0 = z² - 1.99 z + 0.99 + 0.0025 θ + 0.1 θ z (two slopes' entries), N0 = 0.00125 + 0.001 θ."""
    return AffinePlantFamily(np.array([1.0, -1.99, 0.99]), np.array([[0.0, 0.1, 0.0025]]), np.array([0.0, 0.0, 0.00125]),
                             np.array([[0.0, 0.0, 0.001]]), np.array([0.5]), np.array([20.0]), ("k/m",), ("1/s²",))


def test_the_family_behind_the_integrator_is_the_plant_times_z_over_z_minus_1():
    plant = _family()
    loop = plant.with_integrator()
    assert loop.order == plant.order + 1 and loop.integrated is plant
    theta = np.array([[0.5], [7.3], [20.0]])
    r, s = np.array([1.0, 0.3, -0.1]), np.array([2.0, -1.0, 0.5])
    expected = [np.polyadd(np.polymul(np.polymul(plant.denominator(t), [1, -1]), r),
                           np.polymul(np.polymul(plant.numerator(t), [1, 0]), s)) for t in theta]
    np.testing.assert_allclose(closed_loop(loop, theta, r, s), expected, rtol=1e-12, atol=1e-15)
    # the certificates' exact loop: the plant's coefficients times z - 1 and z in rationals, delayed by τ = 2
    t = Fraction(7.3)
    d0 = [Fraction(a) + t * Fraction(b) for a, b in zip(plant.den_base, plant.den_slopes[0])]
    n0 = [Fraction(a) + t * Fraction(b) for a, b in zip(plant.num_base, plant.num_slopes[0])]
    d = [x - y for x, y in zip(d0 + [0], [0] + d0)] + [0, 0]
    n = n0 + [0]
    conv = lambda p, q: [sum(p[i] * Fraction(q[k - i]) for i in range(len(p)) if 0 <= k - i < len(q))  # noqa: E731
                         for k in range(len(p) + len(q) - 1)]
    left, right = conv(d, r), conv(n, s)
    want = [a + b for a, b in zip(left, [0] * (len(left) - len(right)) + right)]
    assert exact_closed_loop(loop, [7.3], r, s, 2) == want


def test_the_integrator_adds_each_blend_to_the_last_u_in_a_batch_and_in_one_run_alike():
    bank = load_config(ROOT / "config" / "two_cart.yaml").bank
    rng = np.random.default_rng(4)
    errors, beta = rng.normal(size=(40, 3)), rng.dirichlet(np.ones(bank.size), size=(40, 3))
    plain, integrated = MixingMulticontroller(bank, 3), MixingMulticontroller(bank, 3, integrator=True)
    plain.reset(), integrated.reset()
    total = np.zeros(3)
    for k in range(20):
        total = total + plain.step(errors[k], beta[k])
        assert np.array_equal(integrated.step(errors[k], beta[k]), total)  # the same additions, in order
    one, batch = integrated.one_run(1), integrated
    for k in range(20, 40):
        u_batch = batch.step(errors[k], beta[k])
        assert one.complete(one.prepare(float(errors[k, 1])), list(beta[k, 1])) == u_batch[1]


def test_which_plants_need_it():
    assert needs_integrator(_family())
    for name in ("two_cart", "two_cart_mass"):  # free carts: D0(1, θ) = 0 on all of Ω
        assert not needs_integrator(load_config(ROOT / "config" / f"{name}.yaml").family)


def test_the_integrator_field_must_be_a_boolean():
    text = SHIPPED.read_text().replace("integrator: true", "integrator: 1")
    with pytest.raises(ConfigError, match=r"bank\.integrator: must be true or false, got 1"):
        parse_config(text, "x.yaml")


def _high_phase_error(config, scheme):
    """RMS of y - y_m over the last high half-period of a 300 s run (255..270 s), where y_m = 1."""
    tr = simulate(config, scheme, [config.theta], ["ideal"], [0], steps=int(round(300 / config.sample_time)))
    window = slice(int(round(255 / config.sample_time)), int(round(270 / config.sample_time)))
    assert np.all(tr.y_ref[0, window] == 1.0)
    return float(np.sqrt(np.mean((tr.y[0, window] - tr.y_ref[0, window]) ** 2)))


@pytest.fixture(scope="module")
def without_integrator(tmp_path_factory):
    """The same INPUT designed with --integrator off (the designer verifies it: its loops are stable)."""
    out = tmp_path_factory.mktemp("off") / "off.yaml"
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "design_bank.py"), str(INPUT), "--integrator", "off",
                           "--out", str(out)], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    return out


@pytest.mark.parametrize("scheme", ["multi-amc", "amc", "appc"])
def test_the_shipped_mass_spring_bank_tracks_and_without_the_integrator_it_would_not(scheme, without_integrator):
    """config/mass_spring.yaml (designed with the integrator) tracks y_m = 1 to 1e-9; without the integrator the
    loop settles off it by more than 0.1 m."""
    assert _high_phase_error(load_config(SHIPPED), scheme) < 1e-9
    off = load_config(without_integrator)
    assert not off.integrator and _high_phase_error(off, scheme) > 0.1


def test_design_results_theorem_2_check_sees_an_offset_at_either_level(without_integrator, tmp_path):
    """Its tail windows are the last 15 s at each level of y_m: a 300 s run starting high ends low, where an offset
    of the high level does not show."""
    for path, bad in ((without_integrator, True), (SHIPPED, False)):
        out = tmp_path / path.stem
        done = subprocess.run([sys.executable, str(ROOT / "scripts" / "design_results.py"), str(path), "--out",
                               str(out), "--runs", "1", "--factors", ""], capture_output=True, text=True, timeout=300,
                              cwd=ROOT)
        assert done.returncode == 0, done.stderr
        worst = float(out.with_suffix(".md").read_text().split("Worst: ")[1].split(" ")[0])
        assert (worst > 0.1) if bad else (worst < 1e-6), (path, worst)


def test_the_shipped_file_is_the_designers_output(tmp_path):
    """config/mass_spring.yaml is what its header's command writes today (the designer is deterministic)."""
    command = SHIPPED.read_text().splitlines()[0].removeprefix("# Made by: scripts/design_bank.py ").split()
    out = tmp_path / "made.yaml"
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "design_bank.py"),
                           *command[:command.index("--out")], "--out", str(out)], capture_output=True, text=True,
                          timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert "behind the controller's integrator z/(z - 1), as the plant has no pole at z = 1 at θ = 20" in done.stderr
    assert out.read_text().replace(str(out), "config/mass_spring.yaml") == SHIPPED.read_text()


def test_the_designers_integrator_choice_is_said_and_kept_in_its_command(tmp_path):
    """--integrator off on a plant that needs it warns, and the file's command keeps the flag; a plant zero at
    z = 1 with the integrator is refused, naming where and why (assumption P5)."""
    out = tmp_path / "off.yaml"
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "design_bank.py"), str(INPUT), "--integrator", "off",
                           "--out", str(out)], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert "warning: --integrator off, and the plant has no pole at z = 1 at θ = 20: y will settle off" in done.stderr
    assert " --integrator off " in out.read_text().splitlines()[0]
    zero = tmp_path / "zero.yaml"  # D0 = z² - 1.5 z + 0.56 (poles 0.7, 0.8), N0 = θ·(z - 1)
    zero.write_text(INPUT.read_text().replace("denominator: {d0: [1.0, -1.99, 0.99], d1: [0.0025]}",
                                              "denominator: {d0: [1.0, -1.5, 0.56], d1: [0.0]}")
                    .replace("numerator: {n0: [0.00125], n1: [0.0]}", "numerator: {n0: [0.0], n1: [1.0, -1.0]}"))
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "design_bank.py"), str(zero), "--out",
                           str(tmp_path / "z.yaml")], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 1 and "Traceback" not in done.stderr
    assert "the plant has a zero at z = 1 at θ = 0.5 (N0(1, θ) = 0), which cancels the controller's integrator" in (
        done.stderr)
    assert not (tmp_path / "z.yaml").exists()


def test_the_designer_refuses_to_write_over_its_input(tmp_path):
    mine = tmp_path / "plant.yaml"
    mine.write_text(INPUT.read_text())
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "design_bank.py"), str(mine), "--out",
                           str(tmp_path / "." / "plant.yaml")], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 2 and "is INPUT itself" in done.stderr and "Traceback" not in done.stderr
    assert mine.read_text() == INPUT.read_text()


def test_verify_bank_says_the_loops_are_checked_with_the_integrator():
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "verify_bank.py"), str(SHIPPED)], capture_output=True,
                          text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.splitlines()[0].endswith("; every loop with the controller's integrator z/(z - 1)")
    assert done.stdout.rstrip().endswith("PASS")
