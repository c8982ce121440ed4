"""Filters against scipy.signal.lfilter, the plant against scipy.signal.dlsim and physics."""
import numpy as np
from hypothesis import given, settings, strategies as st
from scipy.integrate import solve_ivp
from scipy.signal import dlsim, lfilter, lfiltic

from multiamc_core.filters import DirectFormFilter, FilterBank
from multiamc_core.plant import Disturbance, SimulatedPlant
from multiamc_core.simulation import make_plant


def _stable_den(rng, order):
    return np.poly(rng.uniform(-0.95, 0.95, order))


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), order=st.integers(1, 5))
def test_direct_form_matches_lfilter_from_a_history(seed, order):
    rng = np.random.default_rng(seed)
    b, a = rng.normal(size=order + 1), _stable_den(rng, order) * rng.uniform(0.5, 2)
    x, past_x, past_y = rng.normal(size=(3, 60)), rng.normal(size=(3, order)), rng.normal(size=(3, order))
    f = DirectFormFilter(b, a, (3,))
    f.reset(past_inputs=past_x, past_outputs=past_y)
    ours = np.array([f.step(x[:, k]) for k in range(60)]).T
    for r in range(3):
        ref, _ = lfilter(b, a, x[r], zi=lfiltic(b, a, y=past_y[r], x=past_x[r]))
        # the two orders of summation differ by rounding, which scales with the largest sample (roots near ±0.95
        # give samples in the thousands that cancel to a few units)
        np.testing.assert_allclose(ours[r], ref, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(ref).max()))


def test_direct_form_per_run_coefficients_change_between_steps():
    rng = np.random.default_rng(3)
    b1, a1 = rng.normal(size=(2, 3)), np.array([np.poly([0.5, 0.2]), np.poly([-0.3, 0.1])])
    f = DirectFormFilter(b1, a1, (2,))
    x = rng.normal(size=(2, 20))
    y = [f.step(x[:, k]) for k in range(10)]
    f.set_coefficients(b1[::-1], a1[::-1])
    y += [f.step(x[:, k]) for k in range(10, 20)]
    # reference: the same recursion written out for run 0
    yy, hist_x, hist_y = [], [0.0, 0.0], [0.0, 0.0]
    for k in range(20):
        b, a = (b1[0], a1[0]) if k < 10 else (b1[1], a1[1])
        v = b[0] * x[0, k] + b[1] * hist_x[0] + b[2] * hist_x[1] - a[1] * hist_y[0] - a[2] * hist_y[1]
        hist_x, hist_y = [x[0, k], hist_x[0]], [v, hist_y[0]]
        yy.append(v)
    np.testing.assert_allclose(np.array(y)[:, 0], yy, rtol=1e-12)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), order=st.integers(1, 5), count=st.integers(1, 4))
def test_filter_bank_matches_lfilter(seed, order, count):
    rng = np.random.default_rng(seed)
    num = rng.normal(size=(count, order + 1))
    den = np.array([_stable_den(rng, order) for _ in range(count)])
    x, past = rng.normal(size=(2, 50)), rng.normal(size=(2, order + 2))
    bank = FilterBank(num, den, 2)
    bank.reset(past)
    ours = np.array([bank.step(x[:, k]) for k in range(50)])  # (K, B, N)
    for r in range(2):
        for i in range(count):
            zi = lfiltic(num[i], den[i], y=np.zeros(order), x=past[r])
            ref, _ = lfilter(num[i], den[i], x[r], zi=zi)
            np.testing.assert_allclose(ours[:, r, i], ref, rtol=1e-10, atol=1e-10)


def test_plant_matches_dlsim(config):
    family, theta = config.family, np.array([[0.05], [0.5], [3.0]])
    past = np.zeros((3, family.order))
    plant = SimulatedPlant(family, theta, past, Disturbance(np.zeros(3), np.full(3, 3.0), np.zeros(3, int)))
    u = np.random.default_rng(0).normal(size=(3, 80))
    ys = []
    for k in range(80):
        ys.append(plant.measure())
        plant.actuate(u[:, k])
    ys = np.array(ys).T
    for r, th in enumerate(theta):
        _, ref = dlsim((np.trim_zeros(family.numerator(th), "f"), family.denominator(th), config.sample_time), u[r])
        np.testing.assert_allclose(ys[r], ref[:, 0], rtol=1e-9, atol=1e-12)


def test_input_delay_shifts_the_input_by_whole_samples(config):
    family, theta = config.family, np.array([[0.5], [0.5]])
    plant = SimulatedPlant(family, theta, np.zeros((2, 4)), Disturbance(np.zeros(2), np.full(2, 3.0), np.array([0, 2])))
    u = np.random.default_rng(1).normal(size=40)
    ys = []
    for k in range(40):
        ys.append(plant.measure())
        plant.actuate(np.full(2, u[k]))
    ys = np.array(ys)
    np.testing.assert_allclose(ys[2:, 1], ys[:-2, 0], rtol=1e-12, atol=1e-15)


def test_past_outputs_follow_the_free_continuous_motion(config):
    plant = make_plant(config, [0.3], ["ideal"], [7])
    x0 = np.random.default_rng(7).uniform(-0.5, 0.5, 4)
    a = config.plant.state_matrix(0.3)
    sol = solve_ivp(lambda t, x: a @ x, (0, -0.4), x0, t_eval=[-0.1, -0.2, -0.3, -0.4], rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(plant.past_outputs[0], sol.y[2], rtol=1e-7, atol=1e-9)
    assert np.all(np.abs(x0) <= 0.5)


def test_noise_is_clipped_white_with_the_configured_variance(config):
    plant = make_plant(config, np.full(200, 0.5), ["noisy"] * 200, list(range(200)))
    d = []
    for _ in range(100):
        plant.measure()
        plant.actuate(np.zeros(200))
        d.append(plant.last_noise)
    d = np.array(d)
    assert np.abs(d).max() <= 0.3 + 1e-12
    assert 0.0085 < d.var() < 0.0105
    assert abs(np.corrcoef(d[1:].ravel(), d[:-1].ravel())[0, 1]) < 0.03


def test_a_run_is_the_same_alone_or_in_a_batch(config):
    alone = make_plant(config, [0.2], ["noisy"], [11])
    batch = make_plant(config, [1.0, 0.2], ["ideal", "noisy"], [3, 11])
    for _ in range(1100):  # past the first noise block
        a, b = alone.measure(), batch.measure()
        assert a[0] == b[1]
        alone.actuate(np.array([0.1]))
        batch.actuate(np.array([0.1, 0.1]))


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), order=st.integers(1, 5), count=st.integers(2, 4))
def test_filter_bank_fed_one_input_per_filter_equals_one_bank_per_filter(seed, order, count):
    """One input per filter, and a history per group of filters (``reset(..., filters=)``), give each filter
    the bits it has in a bank of its own."""
    rng = np.random.default_rng(seed)
    num = rng.normal(size=(count, order + 1))
    den = np.array([_stable_den(rng, order) for _ in range(count)])
    x, past = rng.normal(size=(50, 3, count)), rng.normal(size=(3, order))
    bank = FilterBank(num, den, 3)
    bank.reset(past, filters=slice(0, 1))  # the first filter from a history, the others at rest
    alone = [FilterBank(num[i:i + 1], den[i:i + 1], 3) for i in range(count)]
    alone[0].reset(past)
    for k in range(50):
        ours = bank.step(x[k])
        for i, single in enumerate(alone):
            assert ours[:, i].tobytes() == single.step(x[k, :, i])[:, 0].tobytes()
