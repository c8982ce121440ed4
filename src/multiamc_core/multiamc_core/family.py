"""The θ-affine plant family and the physical two-cart models (the paper's eq. 20 and its two-parameter form).

The plant is ``y = N0(z, θ) / D0(z, θ) · v`` with θ ∈ Ω ⊂ R^p, Ω a box, and

    D0(z, θ) = D_0(z) + Σ_j θ_j D_j(z),   N0(z, θ) = N_0(z) + Σ_j θ_j N_j(z),   j = 1..p.

The paper's form (3) is the case where θ holds the coefficients themselves; the
two-cart benchmark is p = 1 with D_0 = D_K, D_1 = D_U, N_0 = 0, N_1 = N_U.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np

from .arithmetic import expm, matvec
from .polynomials import from_roots, multiply, pad_left


def as_points(theta, count: int) -> np.ndarray:
    """Parameter points as an array of shape (..., p), p = ``count``; the last axis must hold the p parameters.

    Raises
    ------
    ValueError
        When the last axis is not of length p (e.g. a bare number or a flat batch).
    """
    theta = np.asarray(theta, dtype=float)
    if theta.ndim == 0 or theta.shape[-1] != count:
        raise ValueError(f"θ must have {count} component(s) on its last axis, got shape {theta.shape}")
    return theta


def box_grid(lower, upper, points) -> np.ndarray:
    """Regular grid over the box [lower, upper] ⊂ R^p, ``points[c]`` per coordinate: shape (*points, p)."""
    axes = [np.linspace(lo, hi, int(n)) for lo, hi, n in zip(lower, upper, points)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)


def box_vertices(lower, upper) -> np.ndarray:
    """The 2^p corners of the box [lower, upper], shape (2^p, p); corner k takes ``upper`` where bit j of k is set."""
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    bits = np.array(list(product((0, 1), repeat=lower.size)))[:, ::-1]
    return np.where(bits == 1, upper, lower)


def box_edges(p: int) -> list[tuple[int, int]]:
    """Pairs of corner indices (of :func:`box_vertices`) that differ in one coordinate: the p·2^(p-1) edges."""
    return [(k, k | 1 << j) for j in range(p) for k in range(2 ** p) if not k >> j & 1]


def box_cuts(lower, upper, omega_low, omega_high) -> list[np.ndarray]:
    """Per coordinate, the sorted bounds of Ω and of the boxes [lower_i, upper_i] (N, p) that lie in Ω: the cuts
    that split Ω into the cells of the boxes' arrangement."""
    out = []
    for c in range(len(omega_low)):
        cuts = np.concatenate([[omega_low[c], omega_high[c]], lower[:, c], upper[:, c]])
        out.append(np.unique(cuts[(cuts >= omega_low[c]) & (cuts <= omega_high[c])]))
    return out


def uncovered_point(lower, upper, omega_low, omega_high) -> np.ndarray | None:
    """A point of the box Ω in none of the closed boxes [lower_i, upper_i] (N, p), or None when they cover Ω.

    Exact: the box edges split Ω into cells, each either inside a closed box or
    with its interior outside it; the cell centres decide.
    """
    axes = [(cuts[:-1] + cuts[1:]) / 2 for cuts in box_cuts(lower, upper, omega_low, omega_high)]
    centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(omega_low))
    held = np.any(np.all((centres[:, None] >= lower) & (centres[:, None] <= upper), axis=-1), axis=-1)
    return None if np.all(held) else centres[np.argmin(held)]


def format_point(theta, digits: int = 4) -> str:
    """A parameter point as text: ``(0.8, 1.2)``."""
    return "(" + ", ".join(f"{v:.{digits}g}" for v in np.atleast_1d(theta)) + ")"


def point_value(theta):
    """A parameter point as a file or message value: a number for one parameter, a list of p numbers for more."""
    values = [float(v) for v in np.atleast_1d(theta)]
    return values[0] if len(values) == 1 else values


def format_box(lower, upper) -> str:
    """A box as text: ``[0.04, 3.5]`` for p = 1, ``[a, b] × [c, d]`` otherwise."""
    if len(lower) == 1:
        return str([float(lower[0]), float(upper[0])])
    return " × ".join(f"[{lo:g}, {hi:g}]" for lo, hi in zip(lower, upper))


@dataclass(frozen=True)
class AffinePlantFamily:
    """Plant family ``N0/D0`` affine in the unknown vector θ ∈ Ω = [lower, upper] ⊂ R^p.

    Parameters
    ----------
    den_base : ndarray, shape (n + 1,)
        D_0, descending powers of z.
    den_slopes : ndarray, shape (p, n + 1)
        D_1..D_p, left-padded to n + 1.
    num_base : ndarray, shape (n + 1,)
        N_0, left-padded (strictly proper: leading entry 0).
    num_slopes : ndarray, shape (p, n + 1)
        N_1..N_p, left-padded.
    lower, upper : ndarray, shape (p,)
        The box Ω.
    names, units : tuple of str, length p
        Parameter names and units (for reports).
    output_unit : str
        Unit of the output y (for reports; "" when none is given).
    """

    den_base: np.ndarray
    den_slopes: np.ndarray
    num_base: np.ndarray
    num_slopes: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    names: tuple[str, ...]
    units: tuple[str, ...]
    output_unit: str = ""
    integrated: AffinePlantFamily | None = None  # set by with_integrator: the plant family it was made from

    def at_one(self, theta) -> tuple[np.ndarray, np.ndarray]:
        """D0(1, θ) and N0(1, θ) for θ of shape (..., p): the plant's static parts (a pole, a zero at z = 1 where
        they vanish)."""
        return self.denominator(theta).sum(axis=-1), self.numerator(theta).sum(axis=-1)

    def numerator_zero_at_one(self) -> np.ndarray | None:
        """A θ of Ω with N0(1, θ) = 0 (a plant zero at z = 1), or None. N0(1, θ) is affine in θ: it vanishes on the
        box iff it does at a corner or changes sign along an edge, where the zero is found by interpolation."""
        corners = box_vertices(self.lower, self.upper)
        values = self.at_one(corners)[1]
        for k in np.flatnonzero(values == 0):
            return corners[k]
        for i, j in box_edges(self.parameter_count):
            if values[i] * values[j] < 0:
                return corners[i] + values[i] / (values[i] - values[j]) * (corners[j] - corners[i])
        return None

    def with_integrator(self) -> AffinePlantFamily:
        """The family a bank sees behind the controller's integrator z/(z - 1), the internal model of a constant
        y_m: D0·(z - 1) and z·N0, affine in θ as before and one order higher. Its coefficients are floats (the
        products D_j·(z - 1) rounded); ``integrated`` keeps the plant family, from which the certificates form
        the loops exactly."""
        den = np.vstack([self.den_base, self.den_slopes])
        num = np.vstack([self.num_base, self.num_slopes])
        zero = np.zeros((len(den), 1))
        den = np.concatenate([den, zero], axis=1) - np.concatenate([zero, den], axis=1)  # D_j·z - D_j
        num = np.concatenate([num, zero], axis=1)  # N_j·z: N0's leading 0 stays, so it is strictly proper
        return AffinePlantFamily(den[0], den[1:], num[0], num[1:], self.lower, self.upper, self.names, self.units,
                                 self.output_unit, self)

    @property
    def order(self) -> int:
        """Degree n of D0."""
        return self.den_base.shape[-1] - 1

    @property
    def parameter_count(self) -> int:
        """Number p of unknown parameters."""
        return self.den_slopes.shape[0]

    def _affine(self, base, slopes, theta) -> np.ndarray:
        theta = as_points(theta, self.parameter_count)
        out = base + theta[..., 0:1] * slopes[0]
        for j in range(1, self.parameter_count):
            out = out + theta[..., j:j + 1] * slopes[j]
        return out

    def denominator(self, theta) -> np.ndarray:
        """D0(z, θ) for θ of shape (..., p) -> (..., n + 1)."""
        return self._affine(self.den_base, self.den_slopes, theta)

    def numerator(self, theta) -> np.ndarray:
        """N0(z, θ) for θ of shape (..., p) -> (..., n + 1) (left-padded)."""
        return self._affine(self.num_base, self.num_slopes, theta)

    def leading_coefficient(self, theta) -> np.ndarray:
        """lead(D0(z, θ)) for θ of shape (..., p) -> (...): affine in θ, so its sign on a box is decided at the vertices."""
        return self.denominator(theta)[..., 0]

    def zero_numerator_point(self) -> np.ndarray | None:
        """A θ in Ω with N0(z, θ) ≡ 0, i.e. A θ = -N_0 with A = [N_1 .. N_p], or None.

        The solutions form θ_0 + null(A). With A of full column rank that is one
        point, checked against the box; otherwise a feasibility LP on the box
        decides (scipy.optimize is imported only then: it costs a third of a second).
        """
        a, b = self.num_slopes.T, -self.num_base
        theta0 = np.linalg.lstsq(a, b, rcond=None)[0]
        scale = max(np.abs(a).max(), np.abs(b).max(), 1.0)
        if not np.allclose(a @ theta0, b, rtol=0, atol=1e-12 * scale):
            return None  # no θ at all makes N0 vanish
        if np.linalg.matrix_rank(a) == self.parameter_count:
            inside = np.all(theta0 >= self.lower) and np.all(theta0 <= self.upper)
            return theta0 if inside else None
        from scipy.optimize import linprog
        found = linprog(np.zeros(self.parameter_count), A_eq=a, b_eq=b, bounds=list(zip(self.lower, self.upper)),
                        method="highs")
        return found.x if found.status == 0 else None


@dataclass(frozen=True)
class AffineTransferFunction:
    """A family given by its coefficients (YAML ``model: affine_tf``), with no physical state.

    Initial condition rule: the plant starts at rest (zero past outputs and
    inputs); see :meth:`past_outputs`.
    """

    plant_family: AffinePlantFamily

    state_size = 0

    def family(self) -> AffinePlantFamily:
        return self.plant_family

    def past_outputs(self, state, theta, count: int) -> np.ndarray:
        """Zero history, shape (B, count): a family without a physical model starts at rest.

        A generic affine family has no state whose range the user could state:
        any random state of a canonical realisation has a scale set by the
        realisation rather than the plant, and random past outputs imply
        unphysical derivatives. The runs of one θ* then differ only by their noise.
        """
        return np.zeros((np.shape(state)[0], count))


def two_cart_state_matrix(stiffness: float, mass1: float, mass2: float, friction: float) -> np.ndarray:
    """Continuous-time A of the state [x1, v1, x2, v2] (free motion)."""
    k, b = stiffness, friction
    return np.array([
        [0.0, 1.0, 0.0, 0.0],
        [-k / mass1, -b / mass1, k / mass1, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [k / mass2, 0.0, -k / mass2, -b / mass2],
    ])


def _free_motion_past(state, parameters, sample_time: float, count: int) -> np.ndarray:
    """y(-1..-count) = x2 of the free motion through ``state`` (B, 4).

    ``parameters`` holds each run's (k, m1, m2, b) of :func:`two_cart_state_matrix`;
    the backward transition exp(-A Ts) is computed once per distinct tuple, in
    fixed-order arithmetic (:func:`.arithmetic.expm`), like the steps back.
    """
    state = np.atleast_2d(np.asarray(state, dtype=float))
    out = np.empty((state.shape[0], count))
    backwards = {}
    for run, (x0, key) in enumerate(zip(state, parameters)):
        if key not in backwards:
            backwards[key] = expm(-two_cart_state_matrix(*key) * sample_time)
        x = [float(v) for v in x0]
        for j in range(count):
            x = matvec(backwards[key], x)
            out[run, j] = x[2]
    return out


@dataclass(frozen=True)
class TwoCart:
    """Two carts of mass M coupled by a spring of unknown stiffness θ (p = 1), friction b.

    The input force acts on cart 1; the output is the position of cart 2 (m).
    """

    mass: float
    friction: float
    sample_time: float
    omega: tuple[float, float]

    state_size = 4

    def family(self) -> AffinePlantFamily:
        """The Euler-discretised family of eq. (20)."""
        ts, m, b = self.sample_time, self.mass, self.friction
        cart = np.array([b * ts + m, -m])  # (bTs + M) z - M
        z_minus_1 = np.array([1.0, -1.0])
        d_known = multiply(multiply(z_minus_1, z_minus_1), multiply(cart, cart))
        d_unknown = 2 * (ts * ts) * multiply(multiply(np.array([1.0, 0.0]), z_minus_1), cart)
        n_unknown = np.array([(ts * ts) * (ts * ts), 0.0, 0.0, 0.0])
        return AffinePlantFamily(d_known, pad_left(d_unknown, 5)[None], np.zeros(5), pad_left(n_unknown, 5)[None],
                                 np.array([self.omega[0]]), np.array([self.omega[1]]), ("k",), ("N/m",), "m")

    def state_matrix(self, theta: float) -> np.ndarray:
        """Continuous-time A of the state [x1, v1, x2, v2] (free motion)."""
        return two_cart_state_matrix(theta, self.mass, self.mass, self.friction)

    def past_outputs(self, state, theta, count: int) -> np.ndarray:
        """Outputs y(-1..-count) of the free motion that passes through ``state`` at t = 0.

        Parameters
        ----------
        state : array_like, shape (B, 4)
            Positions and velocities [x1, v1, x2, v2] at t = 0 (m, m/s).
        theta : array_like, shape (B, 1)
            True stiffness θ* of each run (N/m).
        count : int
            Number of past samples.

        Returns
        -------
        ndarray, shape (B, count)
            ``[y(-Ts), y(-2Ts), ...]``, newest first.
        """
        state = np.atleast_2d(np.asarray(state, dtype=float))
        theta = np.broadcast_to(as_points(theta, 1)[..., 0], state.shape[:1])
        parameters = [(float(k), self.mass, self.mass, self.friction) for k in theta]
        return _free_motion_past(state, parameters, self.sample_time, count)


@dataclass(frozen=True)
class TwoCartMass:
    """Two carts with unknown stiffness k and unknown mass m2 of cart 2 (p = 2), no friction.

    With cart 1 of known mass m1, the two-cart polynomials divided by m1·m2 are

        D0 = (z - 1)^4 + θ_1 Ts² z (z - 1)²,   N0 = θ_2 Ts⁴ z³,
        θ = (k (1/m1 + 1/m2), k / (m1 m2)),

    affine in θ. Back: m1 + m2 = θ_1/θ_2, k = θ_2 m1 m2. With m2 = m1 = M and
    θ = (2k/M, k/M²) this is the p = 1 family of :class:`TwoCart` (b = 0) divided by M².

    Attributes
    ----------
    mass1 : float
        m1 (kg).
    sample_time : float
    stiffness, mass2 : tuple of float
        Physical ranges [k_lo, k_hi] (N/m) and [m2_lo, m2_hi] (kg).
    lower, upper : tuple of float
        The box Ω in θ; it must contain :meth:`image_box`.
    """

    mass1: float
    sample_time: float
    stiffness: tuple[float, float]
    mass2: tuple[float, float]
    lower: tuple[float, float]
    upper: tuple[float, float]

    state_size = 4
    names = ("k(1/m1+1/m2)", "k/(m1 m2)")
    units = ("1/s²", "1/(kg s²)")

    def to_theta(self, stiffness, mass2) -> np.ndarray:
        """θ of physical (k, m2), shape (..., 2)."""
        k, m2 = np.broadcast_arrays(np.asarray(stiffness, dtype=float), np.asarray(mass2, dtype=float))
        return np.stack([k * (1 / self.mass1 + 1 / m2), k / (self.mass1 * m2)], axis=-1)

    def to_physical(self, theta) -> tuple[np.ndarray, np.ndarray]:
        """(k, m2) of θ (..., 2); NaN where θ corresponds to no positive (k, m2)."""
        theta = as_points(theta, 2)
        with np.errstate(divide="ignore", invalid="ignore"):
            m2 = theta[..., 0] / theta[..., 1] - self.mass1
            k = theta[..., 1] * self.mass1 * m2
        good = (m2 > 0) & (k > 0) & np.isfinite(m2)
        return np.where(good, k, np.nan), np.where(good, m2, np.nan)

    def physical_corners(self) -> np.ndarray:
        """θ of the four corners of [k_lo, k_hi] × [m2_lo, m2_hi], shape (4, 2): from the lowest θ to the highest."""
        (k_lo, k_hi), (m_lo, m_hi) = self.stiffness, self.mass2
        return self.to_theta(np.array([k_lo, k_lo, k_hi, k_hi]), np.array([m_hi, m_lo, m_hi, m_lo]))

    def image_box(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounding box of the image of [k_lo, k_hi] × [m2_lo, m2_hi]: both θ_j grow with k and fall with m2."""
        return (self.to_theta(self.stiffness[0], self.mass2[1]), self.to_theta(self.stiffness[1], self.mass2[0]))

    def family(self) -> AffinePlantFamily:
        ts = self.sample_time
        d0 = from_roots([1.0, 1.0, 1.0, 1.0])
        d1 = (ts * ts) * pad_left(multiply(np.array([1.0, 0.0]), from_roots([1.0, 1.0])), 5)
        n2 = ((ts * ts) * (ts * ts)) * np.array([0.0, 1.0, 0.0, 0.0, 0.0])
        return AffinePlantFamily(d0, np.stack([d1, np.zeros(5)]), np.zeros(5), np.stack([np.zeros(5), n2]),
                                 np.asarray(self.lower, dtype=float), np.asarray(self.upper, dtype=float),
                                 self.names, self.units, "m")

    def past_outputs(self, state, theta, count: int) -> np.ndarray:
        """y(-1..-count) of the free motion through ``state`` (B, 4) at t = 0, for the (k, m2) of θ* (B, 2).

        Raises
        ------
        ValueError
            When a θ* corresponds to no physical (k > 0, m2 > 0).
        """
        state = np.atleast_2d(np.asarray(state, dtype=float))
        k, m2 = self.to_physical(np.broadcast_to(as_points(theta, 2), state.shape[:1] + (2,)))
        if np.any(np.isnan(k)):
            raise ValueError("θ* must correspond to a physical plant (θ_1/θ_2 > m1, θ_2 > 0)")
        parameters = [(float(kk), self.mass1, float(mm), 0.0) for kk, mm in zip(k, m2)]
        return _free_motion_past(state, parameters, self.sample_time, count)
