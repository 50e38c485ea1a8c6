"""Scenarios: the discrete distributions of ambient conditions a robust optimiser averages over.

A :class:`Scenarios` holds S weighted ambient conditions (wind speed, wind direction, turbulence
intensity) plus the nominal wind direction the yaw set-points are measured from. They come from

- :func:`wind_direction_scenarios`: the wind direction alone is uncertain, discretised as in the
  2019 tutorial (``n`` equally spaced points on ``[-width sigma, width sigma]`` with normal-pdf
  weights normalised to one; Doekemeijer et al. 2019 after Rott et al. 2018) or by Gauss-Hermite
  quadrature;
- :func:`posterior_scenarios`: the joint posterior of an estimator over ``(U, I, phi)`` (mean and
  covariance in that order), as unscented sigma points, a tensor Gauss-Hermite grid, or random
  samples.

Shapes: every per-scenario array is ``(S,)`` (suffix ``_s``).

References
----------
Rott, Doekemeijer, Seifert, van Wingerden & Kuehn (2018), Robust active wake control in
consideration of wind direction variability and uncertainty, Wind Energ. Sci. 3, 869-882,
doi:10.5194/wes-3-869-2018.
Doekemeijer, Fleming & van Wingerden (2019), A tutorial on the synthesis and validation of a
closed-loop wind farm controller using a steady-state surrogate model, ACC,
doi:10.23919/ACC.2019.8815126.
Julier & Uhlmann (2004), Unscented filtering and nonlinear estimation, Proc. IEEE 92(3),
doi:10.1109/JPROC.2003.823141.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from robustwf.conventions import angle_difference, wrap_360
from robustwf.errors import InputError, check_count
from robustwf.solver import Inflow

__all__ = [
    "Scenarios",
    "posterior_scenarios",
    "wind_direction_points",
    "wind_direction_scenarios",
]

#: discretisations of a one-dimensional normal distribution
WIND_DIRECTION_METHODS = ("paper", "gauss-hermite")
#: discretisations of a joint (U, I, phi) posterior
POSTERIOR_METHODS = ("sigma-points", "gauss-hermite", "samples")


def _finite_scalar(name: str, value: Any) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError) as err:
        raise InputError(name, "a finite number", value) from err
    if not np.isfinite(out):
        raise InputError(name, "a finite number", value)
    return out


@dataclass(frozen=True)
class Scenarios:
    """S weighted ambient conditions and the nominal wind direction.

    Parameters
    ----------
    wind_speed
        Free-stream wind speed per scenario [m/s], (S,).
    wind_direction
        Meteorological wind direction per scenario [deg], (S,).
    turbulence_intensity
        Ambient turbulence intensity per scenario [-], (S,).
    weights
        Probability of each scenario [-], (S,), non-negative; normalised to sum to one.
    nominal_wind_direction
        The wind direction [deg] the yaw set-points are measured from: a nacelle heading
        ``nominal_wind_direction - yaw`` is held fixed across scenarios in the ``"heading"``
        frame.
    air_density
        [kg/m^3], shared by all scenarios.
    shear_exponent
        Power-law shear exponent [-], shared.
    reference_height
        Height of ``wind_speed`` [m]; ``None`` means hub height.
    method
        How the scenarios were made (for the record).
    """

    wind_speed: np.ndarray
    wind_direction: np.ndarray
    turbulence_intensity: np.ndarray
    weights: np.ndarray
    nominal_wind_direction: float
    air_density: float = 1.225
    shear_exponent: float = 0.12
    reference_height: float | None = None
    method: str = ""

    def __post_init__(self) -> None:
        arrays = {}
        for name in ("wind_speed", "wind_direction", "turbulence_intensity", "weights"):
            arr = np.atleast_1d(np.array(getattr(self, name), dtype=float))
            if arr.ndim != 1:
                raise InputError(name, "a 1-D array over scenarios", arr.shape)
            if not np.all(np.isfinite(arr)):
                raise InputError(name, "finite numbers (no NaN or inf)", getattr(self, name))
            arrays[name] = arr
        sizes = {a.size for a in arrays.values()}
        if len(sizes) != 1 or 0 in sizes:
            raise InputError(
                "scenarios",
                "wind_speed, wind_direction, turbulence_intensity and "
                "weights of one equal, non-zero length",
                {k: v.shape for k, v in arrays.items()},
            )
        if np.any(arrays["wind_speed"] < 0):
            raise InputError("wind_speed", "non-negative speeds [m/s]", arrays["wind_speed"])
        ti = arrays["turbulence_intensity"]
        if np.any((ti < 0) | (ti > 1)):
            raise InputError("turbulence_intensity", "values in [0, 1]", ti)
        w = arrays["weights"]
        if np.any(w < 0) or w.sum() <= 0:
            raise InputError("weights", "non-negative weights with a positive sum", w)
        arrays["weights"] = w / w.sum()
        arrays["wind_direction"] = wrap_360(arrays["wind_direction"])
        for name, arr in arrays.items():
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(
            self,
            "nominal_wind_direction",
            float(wrap_360(_finite_scalar("nominal_wind_direction", self.nominal_wind_direction))),
        )
        if not (np.isfinite(self.air_density) and self.air_density > 0):
            raise InputError("air_density", "a positive number [kg/m^3]", self.air_density)
        _finite_scalar("shear_exponent", self.shear_exponent)
        if self.reference_height is not None and not (
            np.isfinite(self.reference_height) and self.reference_height > 0
        ):
            raise InputError(
                "reference_height", "a positive height [m] or None", self.reference_height
            )

    @property
    def n_scenarios(self) -> int:
        """Number of scenarios S."""
        return int(self.weights.size)

    @property
    def wind_direction_offset(self) -> np.ndarray:
        """Wind direction minus the nominal one [deg], in [-180, 180), (S,)."""
        return angle_difference(self.wind_direction, self.nominal_wind_direction)

    def inflow(self, repeat: int = 1) -> Inflow:
        """The scenarios as an :class:`~robustwf.solver.Inflow` of ``repeat * S`` rows.

        Row ``k * S + s`` is scenario ``s``, so that ``repeat`` candidate set-points stack
        along the first axis.

        Parameters
        ----------
        repeat
            How many times the S scenarios are repeated.
        """
        return Inflow(
            wind_speed=np.tile(self.wind_speed, repeat),
            wind_direction=np.tile(self.wind_direction, repeat),
            turbulence_intensity=np.tile(self.turbulence_intensity, repeat),
            air_density=self.air_density,
            shear_exponent=self.shear_exponent,
            reference_height=self.reference_height,
        )

    @classmethod
    def deterministic(cls, inflow: Inflow) -> Scenarios:
        """One scenario of weight one: the deterministic problem of a scalar inflow.

        Parameters
        ----------
        inflow
            One nominal condition (scalar wind speed, direction and turbulence intensity).
        """
        return wind_direction_scenarios(inflow, sigma=0.0)


def _scalar_inflow(inflow: Inflow) -> tuple[float, float, float]:
    if not isinstance(inflow, Inflow):
        raise InputError("inflow", "a robustwf.solver.Inflow", type(inflow).__name__)
    u, wd, ti = inflow.arrays()
    if u.size != 1:
        raise InputError(
            "inflow", "one nominal condition (scalar wind speed, direction and TI)", u.shape
        )
    return float(u[0]), float(wd[0]), float(ti[0])


def wind_direction_points(
    sigma: float, n: int = 5, method: str = "paper", width: float = 2.0
) -> tuple[np.ndarray, np.ndarray]:
    """Offsets [deg] and weights [-] that discretise a zero-mean normal of std ``sigma``.

    Parameters
    ----------
    sigma
        Standard deviation [deg], >= 0. Zero gives the single point 0 with weight one.
    n
        Number of points.
    method
        ``"paper"``: ``n`` equally spaced points on ``[-width sigma, width sigma]`` weighted by
        the normal pdf and normalised to one (the 2019 tutorial, also FLORIS's
        ``UncertainFlorisModel`` defaults); ``"gauss-hermite"``: the ``n``-point
        Gauss-Hermite rule for the normal (exact for polynomials of degree ``2n - 1``).
    width
        Half-width of the ``"paper"`` span in standard deviations [-].

    Returns
    -------
    offsets, weights
        Arrays (n,), or (1,) when ``sigma == 0``.

    Examples
    --------
    >>> off, w = wind_direction_points(2.0)
    >>> off.tolist(), w.round(4).tolist()
    ([-4.0, -2.0, 0.0, 2.0, 4.0], [0.0545, 0.2442, 0.4026, 0.2442, 0.0545])
    """
    sigma = _finite_scalar("sigma", sigma)
    if sigma < 0:
        raise InputError("sigma", "a non-negative standard deviation [deg]", sigma)
    n = check_count("n", n)
    width = _finite_scalar("width", width)
    if width <= 0:
        raise InputError("width", "a positive number of standard deviations", width)
    if method not in WIND_DIRECTION_METHODS:
        raise InputError("method", f"one of {list(WIND_DIRECTION_METHODS)}", method)
    if sigma == 0.0 or n == 1:
        return np.zeros(1), np.ones(1)
    if method == "paper":
        z = np.linspace(-width, width, n)
        w = np.exp(-0.5 * z**2)
    else:
        z, w = np.polynomial.hermite_e.hermegauss(n)
    return z * sigma, w / w.sum()


def wind_direction_scenarios(
    inflow: Inflow, sigma: float, n: int = 5, method: str = "paper", width: float = 2.0
) -> Scenarios:
    """Scenarios of an uncertain wind direction around a nominal ``inflow``.

    Parameters
    ----------
    inflow
        The nominal conditions (scalars); its wind direction is the nominal one, and its air
        density, shear and reference height are copied.
    sigma
        Standard deviation of the wind direction [deg], >= 0 (0: the deterministic problem).
    n, method, width
        See :func:`wind_direction_points`.
    """
    u, wd, ti = _scalar_inflow(inflow)
    offsets, weights = wind_direction_points(sigma, n, method, width)
    size = offsets.size
    return Scenarios(
        wind_speed=np.full(size, u),
        wind_direction=wd + offsets,
        turbulence_intensity=np.full(size, ti),
        weights=weights,
        nominal_wind_direction=wd,
        air_density=inflow.air_density,
        shear_exponent=inflow.shear_exponent,
        reference_height=inflow.reference_height,
        method=f"wind-direction {method} n={size} sigma={float(sigma):g}",
    )


def _mean_and_covariance(mean: Any, covariance: ArrayLike | None) -> tuple[np.ndarray, np.ndarray]:
    if covariance is None and hasattr(mean, "mean") and hasattr(mean, "covariance"):
        mean, covariance = mean.mean, mean.covariance
    if covariance is None:
        raise InputError(
            "covariance",
            "a (3, 3) covariance of (U, I, phi), or an estimate with .mean and .covariance",
            None,
        )
    m = np.asarray(mean, dtype=float)
    p = np.asarray(covariance, dtype=float)
    if m.shape != (3,):
        raise InputError("mean", "shape (3,): [U m/s, I -, phi deg]", m.shape)
    if p.shape != (3, 3):
        raise InputError("covariance", "shape (3, 3) in the order (U, I, phi)", p.shape)
    if not (np.all(np.isfinite(m)) and np.all(np.isfinite(p))):
        raise InputError("mean/covariance", "finite numbers (no NaN or inf)", (m, p))
    scale = max(float(np.abs(p).max()), 1e-300)
    if not np.allclose(p, p.T, rtol=1e-8, atol=1e-12 * scale):
        raise InputError("covariance", "a symmetric matrix", p)
    p = 0.5 * (p + p.T)
    if np.linalg.eigvalsh(p).min() < -1e-9 * scale:
        raise InputError("covariance", "a positive semi-definite matrix", p)
    return m, p


def _matrix_sqrt(p: np.ndarray) -> np.ndarray:
    """L with ``L @ L.T == p`` for a symmetric positive semi-definite ``p`` (columns are the
    principal axes scaled by their standard deviations; zero-variance axes are zero)."""
    values, vectors = np.linalg.eigh(p)
    return vectors * np.sqrt(np.clip(values, 0.0, None))[None, :]


def _merge(points: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge identical points (zero-variance axes make sigma points coincide)."""
    unique, inverse = np.unique(points, axis=0, return_inverse=True)
    merged = np.zeros(unique.shape[0])
    np.add.at(merged, inverse.ravel(), weights)
    keep = merged > 0
    return unique[keep], merged[keep]


def posterior_scenarios(
    mean: Any,
    covariance: ArrayLike | None = None,
    method: str = "sigma-points",
    *,
    n: int = 3,
    kappa: float = 1.0,
    n_samples: int = 64,
    rng: np.random.Generator | int | None = None,
    inflow: Inflow | None = None,
    nominal_wind_direction: float | None = None,
) -> Scenarios:
    """Scenarios from a joint posterior over ``(U, I, phi)``.

    Parameters
    ----------
    mean
        Posterior mean ``[U m/s, I -, phi deg]`` (3,), or an estimate exposing ``.mean`` and
        ``.covariance`` in that order (then ``covariance`` is omitted). ``phi`` is the
        meteorological wind direction [deg].
    covariance
        Posterior covariance (3, 3) in the same order and units ([m^2/s^2], [-], [deg^2]).
    method
        ``"sigma-points"``: the symmetric unscented set, ``2*3 + 1`` points
        ``mean`` and ``mean +- sqrt(3 + kappa) L_i`` with weights ``kappa / (3 + kappa)`` and
        ``1 / (2 (3 + kappa))`` (Julier & Uhlmann 2004), which match the mean and covariance
        exactly; ``"gauss-hermite"``: the tensor product of ``n``-point Gauss-Hermite rules on
        the principal axes (``n**3`` points); ``"samples"``: ``n_samples`` random draws of equal
        weight.
    n
        Points per axis of ``"gauss-hermite"``.
    kappa
        Unscented scaling [-], >= 0 so that every weight is a probability; the default 1 puts
        the points at +-2 standard deviations, the span of the 2019 tutorial's discretisation.
    n_samples
        Number of draws of ``"samples"``.
    rng
        Generator or seed for ``"samples"`` (no global state is touched).
    inflow
        Template for air density, shear exponent and reference height (default
        :class:`~robustwf.solver.Inflow`'s).
    nominal_wind_direction
        Direction the yaw set-points are measured from [deg]; default the mean ``phi``.

    Returns
    -------
    Scenarios
        Identical points (from zero-variance axes) are merged. Wind speeds below zero and
        turbulence intensities outside [0, 1] are clipped to the physical range.
    """
    m, p = _mean_and_covariance(mean, covariance)
    if method not in POSTERIOR_METHODS:
        raise InputError("method", f"one of {list(POSTERIOR_METHODS)}", method)
    root = _matrix_sqrt(p)
    if method == "sigma-points":
        kappa = _finite_scalar("kappa", kappa)
        if kappa < 0:
            raise InputError("kappa", "a non-negative number (so that all weights are >= 0)", kappa)
        spread = np.sqrt(3.0 + kappa) * root.T  # rows: scaled principal axes
        pts = np.vstack([m[None, :], m + spread, m - spread])
        w = np.concatenate([[kappa / (3.0 + kappa)], np.full(6, 0.5 / (3.0 + kappa))])
    elif method == "gauss-hermite":
        n = check_count("n", n)
        z, wz = np.polynomial.hermite_e.hermegauss(n)
        wz = wz / wz.sum()
        grid = np.stack(np.meshgrid(z, z, z, indexing="ij"), axis=-1).reshape(-1, 3)
        wgrid = np.prod(
            np.stack(np.meshgrid(wz, wz, wz, indexing="ij"), axis=-1).reshape(-1, 3), axis=1
        )
        pts = m + grid @ root.T
        w = wgrid
    else:
        n_samples = check_count("n_samples", n_samples)
        gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        pts = m + gen.standard_normal((n_samples, 3)) @ root.T
        w = np.full(n_samples, 1.0 / n_samples)
    pts, w = _merge(pts, w)
    template = inflow or Inflow()
    nominal = m[2] if nominal_wind_direction is None else nominal_wind_direction
    return Scenarios(
        wind_speed=np.clip(pts[:, 0], 0.0, None),
        wind_direction=pts[:, 2],
        turbulence_intensity=np.clip(pts[:, 1], 0.0, 1.0),
        weights=w,
        nominal_wind_direction=_finite_scalar("nominal_wind_direction", nominal),
        air_density=template.air_density,
        shear_exponent=template.shear_exponent,
        reference_height=template.reference_height,
        method=f"posterior {method} n={w.size}",
    )
