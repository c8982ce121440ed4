"""The same seed gives the same bits on any CPU, BLAS kernel, numpy SIMD path and batch size.

Tests and CI must not change OPENBLAS_CORETYPE (some machines preset it), so the
BLAS side is proved by construction: the per-step loop calls no BLAS or LAPACK
entry point at all (tripwires), and its modules hold no matrix product or
SIMD-ordered reduction (source check). numpy's own SIMD paths are exercised by
rerunning in subprocesses with ``NPY_DISABLE_CPU_FEATURES`` at each optional level
this CPU has. Design-time values are checked against LAPACK.
"""
import ast
import hashlib
import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

import multiamc_core
from multiamc_core import multicontroller, polynomials
from multiamc_core.config import load_config
from multiamc_core.design import sylvester_system
from multiamc_core.montecarlo import monte_carlo, run_seed
from multiamc_core.simulation import make_plant, run_metrics, simulate
from script_loading import load_script

ROOT = pathlib.Path(__file__).resolve().parents[3]
PACKAGE = pathlib.Path(multiamc_core.__file__).resolve().parent
CONFIGS = ("two_cart", "two_cart_robust", "two_cart_mass")
SCHEMES = ("multi-amc", "amc", "appc")
# the modules whose code runs every step (or turns a run into the Monte Carlo's numbers)
LOOP_MODULES = ("arithmetic", "filters", "estimators", "mixer", "multicontroller", "plant", "switching",
                "supervisor", "schemes", "simulation", "metrics", "montecarlo", "reference")
NUMPY_TRIPWIRES = ("matmul", "dot", "vdot", "inner", "outer", "tensordot", "einsum", "einsum_path", "kron",
                   "convolve", "correlate", "polymul", "poly", "roots", "exp", "log", "power", "exp2", "expm1",
                   "log1p", "sum", "mean", "prod", "std", "var", "cumsum", "cumprod", "average", "nansum", "nanmean")


class Tripped(AssertionError):
    """A BLAS/LAPACK (or SIMD-dependent) entry point was called inside the loop."""


@pytest.fixture
def tripwires(monkeypatch):
    """Replace every BLAS/LAPACK entry point the core could reach by one that fails while armed.

    Construction-time checks that only decide yes/no (APPC's regularity of the
    pole-placement equation, the Schur test of Λp) may use LAPACK: they are
    disarmed; everything else, the whole loop and the Monte Carlo's statistics, runs armed.
    """
    state = {"armed": False}

    def wire(owner, name):
        original = getattr(owner, name)

        def tripwire(*args, **kwargs):
            if state["armed"]:
                raise Tripped(f"{getattr(owner, '__name__', owner)}.{name} called in the loop")
            return original(*args, **kwargs)
        monkeypatch.setattr(owner, name, tripwire)

    for name in NUMPY_TRIPWIRES:
        wire(np, name)
    for module in (np.linalg, scipy.linalg):
        for name in dir(module):
            if not name.startswith("_") and callable(getattr(module, name)) and not isinstance(getattr(module, name), type):
                wire(module, name)
    for name in ("lfilter", "lfiltic", "filtfilt", "sosfilt"):
        wire(scipy.signal, name)

    def disarmed(owner, name):
        original = getattr(owner, name)

        def call(*args, **kwargs):
            armed, state["armed"] = state["armed"], False
            try:
                return original(*args, **kwargs)
            finally:
                state["armed"] = armed
        monkeypatch.setattr(owner, name, call)

    disarmed(multicontroller.PolePlacementController, "__init__")
    for module in (polynomials, multiamc_core.estimators, multiamc_core.config):
        if hasattr(module, "max_root_modulus"):
            disarmed(module, "max_root_modulus")
    return state


@pytest.mark.parametrize("name", CONFIGS)
def test_the_loop_calls_no_blas_or_lapack(name, tripwires):
    config = load_config(ROOT / "config" / f"{name}.yaml")
    thetas = config.points(config.monte_carlo_thetas[:2] if config.monte_carlo_thetas is not None else [0.1, 2.0])
    tripwires["armed"] = True
    for scheme in SCHEMES:
        tr = simulate(config, scheme, thetas, ["ideal", "noisy"], [1, 2], steps=120)
        tr.metrics()
    rows, _ = monte_carlo(config, ["ideal", "noisy"], thetas, 2, 0, SCHEMES, steps=80)
    tripwires["armed"] = False
    assert len(rows) == 2 * len(thetas) * 3


def test_the_tripwires_can_fail(tripwires):
    tripwires["armed"] = True
    with pytest.raises(Tripped):
        np.exp(np.ones(3))
    with pytest.raises(Tripped):
        np.linalg.solve(np.eye(2), np.ones(2))


def test_loop_modules_hold_no_matrix_product_power_or_float_reduction():
    """The source of the loop's modules: no ``@``, no ``**``, no ``.sum()``-style reductions (their order
    follows the SIMD width) — what the tripwires cannot see, since they act on functions, not methods."""
    forbidden_methods = {"sum", "mean", "prod", "std", "var", "dot", "cumsum", "cumprod", "trace"}
    found = []
    for module in LOOP_MODULES:
        path = PACKAGE / f"{module}.py"
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.MatMult, ast.Pow)):
                found.append(f"{module}.py:{node.lineno}: {type(node.op).__name__}")
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and node.func.attr in forbidden_methods):
                found.append(f"{module}.py:{node.lineno}: .{node.func.attr}()")
    assert found == []


def _digest(arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("name", ["two_cart", "two_cart_robust"])
def test_a_run_has_the_same_bits_alone_and_in_batches_of_7_and_20(name):
    config = load_config(ROOT / "config" / f"{name}.yaml")
    seeds = [run_seed(0, 0.1, r) for r in range(20)]
    for scheme in SCHEMES:
        batch20 = simulate(config, scheme, [0.1] * 20, ["noisy"] * 20, seeds, steps=400)
        batch7 = simulate(config, scheme, [0.1] * 7, ["noisy"] * 7, seeds[:7], steps=400)
        for r in (0, 3, 6):
            alone = simulate(config, scheme, [0.1], ["noisy"], [seeds[r]], steps=400)
            for field in ("y", "u", "theta_sigma", "sigma", "beta"):
                one = getattr(alone, field)
                if one is None:
                    continue
                assert np.array_equal(one[0], getattr(batch20, field)[r]), (scheme, field, r, "batch of 20")
                assert np.array_equal(one[0], getattr(batch7, field)[r]), (scheme, field, r, "batch of 7")


def test_a_negative_theta_has_a_seed_of_its_own_and_the_others_keep_theirs():
    """SeedSequence refuses negative entries: θ* with a negative component gets a tagged, zig-zag coded entry;
    θ* ≥ 0 keeps the entries every published number was made with."""
    assert run_seed(3, 0.1, 2).entropy == np.random.SeedSequence([3, 100000, 2]).entropy
    assert run_seed(3, [0.375, 0.125], 2).entropy == np.random.SeedSequence([3, 375000, 125000, 2]).entropy
    states = {tuple(run_seed(0, theta, 1).generate_state(4)) for theta in (-0.5, 0.5, -1.0, [0.5, -0.5], [-0.5, 0.5],
                                                                         [0.5, 0.5], 0.000001, -0.000001, 0.0)}
    assert len(states) == 9  # each θ* its own stream


def test_streamed_metrics_equal_the_stored_runs_metrics():
    config = load_config(ROOT / "config" / "two_cart.yaml")
    seeds = [run_seed(0, 0.2, r) for r in range(4)]
    for scheme in SCHEMES:
        stored = simulate(config, scheme, [0.2] * 4, ["ideal", "noisy"] * 2, seeds).metrics()
        streamed = run_metrics(config, scheme, [0.2] * 4, ["ideal", "noisy"] * 2, seeds)
        for key in stored:
            assert np.array_equal(stored[key], streamed[key], equal_nan=True), (scheme, key)


def test_monte_carlo_rows_do_not_depend_on_the_chunk_size():
    config = load_config(ROOT / "config" / "two_cart.yaml")
    args = (config, ["ideal", "noisy"], [0.1, 1.0], 3, 5, SCHEMES, 150)
    whole, _ = monte_carlo(*args)
    for chunk in (1, 5):
        parts, _ = monte_carlo(*args, chunk=chunk)
        assert [r.as_dict() for r in parts] == [r.as_dict() for r in whole]


def test_simulate_mc_run_replays_a_monte_carlo_run_bit_for_bit(tmp_path, capsys):
    script = load_script("simulate")
    config = load_config(ROOT / "config" / "two_cart.yaml")
    rows, _ = monte_carlo(config, ["noisy"], [0.1], 4, 0, ["multi-amc"])
    csv = tmp_path / "run3.csv"
    script.main(["--theta", "0.1", "--case", "noisy", "--scheme", "multi-amc", "--mc-run", "3", "--seed", "0",
                 "--csv", str(csv)])
    y = np.loadtxt(csv, delimiter=",", skiprows=1, usecols=(1, 2))
    e = y[:500, 0] - y[:500, 1]
    assert float(np.sqrt(_ordered_mean_square(e))) == rows[0].rms_runs[3]
    assert f"{rows[0].rms_runs[3]:.4g}" in capsys.readouterr().out


def _ordered_mean_square(e) -> float:
    total = 0.0
    for v in e:
        total += v * v
    return total / len(e)


def _bank_section(name) -> dict:
    import yaml
    with open(ROOT / "config" / f"{name}.yaml") as f:
        return yaml.safe_load(f)["/**"]["ros__parameters"]["bank"]


def test_design_time_values_agree_with_lapack():
    checked = 0
    for name in CONFIGS:
        section = _bank_section(name)
        if section.get("design") != "pole_placement":
            continue
        config = load_config(ROOT / "config" / f"{name}.yaml")
        family, bank = config.family, config.bank
        nominal = section["nominal"]
        nominal = config.points(list(nominal.values()) if isinstance(nominal, dict) else nominal)
        degree = bank.denominators.shape[-1] - 1
        target = np.poly(np.full(family.order + degree, section["pole"]))
        matrix, rhs = sylvester_system(family.denominator(nominal), family.numerator(nominal), target, degree)
        reference = np.linalg.solve(matrix, rhs[..., None])[..., 0]
        ours = np.concatenate([bank.denominators[:, 1:], bank.numerators], axis=-1)
        scale = np.abs(reference).max(axis=-1, keepdims=True)
        assert np.max(np.abs(ours - reference) / scale) < 1e-12, name
        checked += 1
    assert checked >= 1
    config = load_config(ROOT / "config" / "two_cart.yaml")
    plant = make_plant(config, [0.05, 2.0], ["ideal", "ideal"], [3, 4])
    state = plant._randomness.initial_state
    for run, k in enumerate((0.05, 2.0)):
        back = scipy.linalg.expm(-config.plant.state_matrix(k) * config.sample_time)
        x, expected = state[run], []
        for _ in range(config.family.order):
            x = back @ x
            expected.append(x[2])
        np.testing.assert_allclose(plant.past_outputs[run], expected, rtol=1e-12, atol=1e-15)


def test_robust_gains_agree_with_scipy():
    from multiamc_core.estimators import delay_error_gain, noise_error_gain
    lam = np.poly([0.85] * 4)
    num = np.array([0.0, 1e-4, 0.0, 0.0, 0.0])
    h = scipy.signal.lfilter(num, lam, np.r_[1.0, np.zeros(4999)])
    g = np.r_[0.0, h[:-1]] - h
    reference = np.sqrt(np.sum(g[1:] ** 2 * 0.99 ** -np.arange(0.0, 4999.0)))
    assert delay_error_gain(num, lam, 1, 0.99) == pytest.approx(reference, rel=1e-12)
    assert noise_error_gain(num, lam) == pytest.approx(np.abs(h).sum(), rel=1e-12)


_PROBE = r"""
import hashlib, json, sys
import numpy as np
from numpy._core._multiarray_umath import __cpu_features__
from multiamc_core.config import load_config
from multiamc_core.montecarlo import monte_carlo
from multiamc_core.simulation import simulate
h = hashlib.sha256()
for name in ("two_cart", "two_cart_robust", "two_cart_mass"):
    config = load_config(f"config/{name}.yaml")
    thetas = config.points(config.monte_carlo_thetas[:2] if config.monte_carlo_thetas is not None else [0.1, 2.0])
    for scheme in ("multi-amc", "amc", "appc"):
        tr = simulate(config, scheme, thetas, ["ideal", "noisy"], [1, 2], steps=300)
        for a in (tr.y, tr.u, tr.theta_sigma, tr.sigma, tr.beta):
            if a is not None:
                h.update(np.ascontiguousarray(a).tobytes())
    rows, _ = monte_carlo(config, ["ideal", "noisy"], thetas, 2, 0, steps=200)
    h.update(json.dumps([r.as_dict() for r in rows]).encode())
x = np.linspace(-30.0, 0.0, 100001)
print(json.dumps({"ours": h.hexdigest(), "x86_v3": bool(__cpu_features__.get("X86_V3")),
                  "numpy_exp": hashlib.sha256(np.exp(x).tobytes()).hexdigest()}))
"""


def _optional_levels() -> list[str]:
    """numpy's dispatch targets this CPU has, lowest first (each level implies the ones below it)."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    return [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]


def test_numpy_simd_paths_give_identical_bytes():
    levels = _optional_levels()
    dispatch = __import__("numpy._core._multiarray_umath", fromlist=["__cpu_dispatch__"]).__cpu_dispatch__
    settings = [None] + [" ".join(dispatch[dispatch.index(level):]) for level in levels]
    results = []
    for disabled in settings:
        env = {k: v for k, v in os.environ.items() if k != "NPY_DISABLE_CPU_FEATURES"}
        if disabled is not None:
            env["NPY_DISABLE_CPU_FEATURES"] = disabled
        proc = subprocess.run([sys.executable, "-c", _PROBE], cwd=ROOT, env=env, capture_output=True, text=True,
                              timeout=300)
        assert proc.returncode == 0, proc.stderr[-2000:]
        results.append((disabled, json.loads(proc.stdout.strip().splitlines()[-1])))
    if "X86_V3" in levels:  # the probe really ran without the AVX2/FMA3 paths where it was asked to
        assert not next(r for d, r in results if d and d.startswith("X86_V3"))["x86_v3"]
    assert len({r["ours"] for _, r in results}) == 1, results


def test_solve_gives_a_system_the_same_bits_alone_and_in_a_batch_that_pivots_differently():
    """``arithmetic.solve`` takes plain slices when the whole batch pivots on one row and per-run gathers
    otherwise: a system solved alone (one pivot row, trivially) and inside a batch whose runs pivot on other
    rows (ties of equal magnitude included, where the first row must win) gives the same bits, and agrees with
    LAPACK."""
    from multiamc_core.arithmetic import solve
    rng = np.random.default_rng(3)
    matrix, rhs = rng.normal(size=(40, 6, 6)), rng.normal(size=(40, 6))
    matrix[::4, 2:, 0] *= 0.01
    matrix[::4, 1, 0] = -matrix[::4, 0, 0]  # |a_10| = |a_00|, the largest: the tie goes to row 0
    matrix[1::4, 3, 0] = matrix[1::4, 2, 0] = 10.0  # a tie below the first row
    x, abs_det = solve(matrix, rhs)
    for r in range(matrix.shape[0]):
        alone_x, alone_det = solve(matrix[r], rhs[r])
        assert x[r].tobytes() == alone_x.tobytes() and abs_det[r].tobytes() == alone_det.tobytes()
    np.testing.assert_allclose(x, np.linalg.solve(matrix, rhs[..., None])[..., 0], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(abs_det, np.abs(np.linalg.det(matrix)), rtol=1e-9)


def test_ordered_sum_adds_left_to_right_with_one_call_and_with_one_per_term():
    """``ordered_sum`` takes one ``np.add.accumulate`` for a few sums and one addition per term for many: both
    equal a plain left-to-right sum of Python floats, bit for bit, on terms whose sum depends on the order
    (added right to left, some of them give other bits)."""
    from multiamc_core.arithmetic import _ACCUMULATE_SUMS, ordered_dot, ordered_sum
    rng = np.random.default_rng(5)
    terms = rng.normal(size=(40, 3 * _ACCUMULATE_SUMS)) * 10.0 ** rng.integers(-12, 12, size=(40, 3 * _ACCUMULATE_SUMS))

    def left_to_right(column):
        total = float(column[0])
        for value in column[1:]:
            total += float(value)
        return total

    expected = np.array([left_to_right(terms[:, j]) for j in range(terms.shape[1])])
    backwards = np.array([left_to_right(terms[::-1, j]) for j in range(terms.shape[1])])
    assert not np.array_equal(backwards, expected)  # the order matters for these terms
    for sums in (1, _ACCUMULATE_SUMS, _ACCUMULATE_SUMS + 1, terms.shape[1]):  # both ways of adding
        assert ordered_sum(terms[:, :sums], axis=0).tobytes() == expected[:sums].tobytes()
        assert ordered_sum(terms[:, :sums].T, axis=-1).tobytes() == expected[:sums].tobytes()
    assert ordered_dot(terms.T, np.ones_like(terms.T)).tobytes() == expected.tobytes()
    assert float(ordered_sum(terms[:, 0])) == expected[0]


#: Ten boxes that all overlap (ten positive bumps at most points): their sum's order shows in its bits.
OVERLAPPING = (np.linspace(0.0, 0.9, 10)[:, None], np.linspace(1.0, 3.0, 10)[:, None])


@pytest.mark.parametrize("name", ["two_cart", "two_cart_mass", "overlapping"])
def test_the_mixer_gives_a_point_the_same_bits_alone_and_in_a_batch(name):
    """``Mixer.weights`` of one point runs in Python floats; a few points take exp of every bump, a batch of the
    positive ones only: the same bits all three ways, on the subsets' edges (where one point falls back to the
    arrays), just inside and outside them, outside Ω and inside it."""
    from multiamc_core.mixer import SMALL_BATCH, Mixer
    if name == "overlapping":
        lower, upper = OVERLAPPING
    else:
        config = load_config(ROOT / "config" / f"{name}.yaml")
        lower, upper = config.lower, config.upper
    mixer = Mixer(lower, upper)
    rng = np.random.default_rng(2)
    p = lower.shape[1]
    edges = np.concatenate([lower, upper])  # (2N, p): every box's corners' coordinates
    near = [np.nextafter(edges, -np.inf), np.nextafter(edges, np.inf)]
    inside = rng.uniform(lower.min(axis=0), upper.max(axis=0), (100, p))
    points = np.concatenate([edges, *near, inside, edges[::-1] * 0.5 + inside[:edges.shape[0]] * 0.5,
                             np.full((1, p), -1.0), np.full((1, p), 9.0)])
    if p == 2:  # one coordinate on an edge, the other inside
        points = np.concatenate([points, np.column_stack([edges[:, 0], inside[:edges.shape[0], 1]])])
    assert points.shape[0] * lower.shape[0] > SMALL_BATCH >= lower.shape[0]
    batch = mixer.weights(points)
    few = mixer.weights(points[:2])
    assert few.tobytes() == batch[:2].tobytes()
    for point, beta in zip(points, batch):
        assert mixer.weights(point[None]).tobytes() == beta.tobytes()
        assert mixer.weights(point).tobytes() == beta.tobytes()


def test_exp_of_a_float_gives_the_bits_of_exp_of_an_array():
    """``exp_of_float`` (Python floats) against ``exp`` (numpy): every bit, over its whole range, at its limits
    (the underflow to 0 below -708, inf above 709.7), at the ties of its range reduction and at ±inf and NaN."""
    from multiamc_core.arithmetic import exp, exp_of_float
    rng = np.random.default_rng(7)
    ties = (np.arange(-32_000, 32_000, 37) + 0.5) * (np.log(2) / 32)  # k·ln2/32 halfway: np.rint's ties
    limits = np.array([-708.0, -709.0, -709.5, -750.0, 709.7, 709.0, 710.0, 0.0, -0.0, 1e-300, -5e-324,
                       -np.inf, np.inf, np.nan])
    x = np.concatenate([rng.uniform(-760.0, 720.0, 20_000), rng.normal(0.0, 3.0, 20_000), ties, limits,
                        np.nextafter(limits[:6], 0.0), np.nextafter(limits[:6], -np.inf)])
    expected = exp(x)
    got = np.array([exp_of_float(float(v)) for v in x])
    assert got.view(np.int64).tolist() == expected.view(np.int64).tolist()