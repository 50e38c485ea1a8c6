"""A generic, robust unscented Kalman filter with a batched measurement function.

:class:`RobustUKF` owns its state ``x``, covariance ``P`` and noise covariances ``Q`` and ``R``
and composes filterpy: the sigma points and their weights come from
:class:`filterpy.kalman.MerweScaledSigmaPoints` (its ``sqrt_method`` hook supplies the matrix
square root) and the moments from :func:`filterpy.kalman.unscented_transform`. Nothing of
filterpy is subclassed and none of its private attributes is read or written.

What it adds to the textbook additive-noise UKF (Wan & van der Merwe 2000):

* every sigma point's prediction in ONE call of ``hx_batch(sigmas (N, n)) -> (N, m)``;
* angle components [deg]: circular means, residuals wrapped into [-180, 180), states into
  [0, 360);
* a matrix square root that falls back from Cholesky to a clipped eigen-decomposition
  (:func:`robust_sqrt`), optionally with the components taken in a chosen order;
* a covariance kept symmetric with its eigenvalues in [floor, ceiling] after every step
  (:func:`condition_covariance`);
* missing (NaN) measurement components left out of the update, per-component innovation
  gating, "consider" states (Schmidt-Kalman) and an extra, sigma-point dependent noise term;
* a farm-level (whole-innovation) chi-square gate with down-weighting: when the normalised
  innovation squared of all the used components, ``NIS = y^T S^-1 y``, exceeds
  ``threshold = farm_gate_sigma**2 * k`` (k components), the innovation covariance is
  inflated to ``S / w`` with ``w = threshold / NIS < 1`` so that the update's NIS equals the
  threshold (the Mahalanobis-distance covariance scaling of Chang 2014, J. Guid. Control
  Dyn. 37(6)); the gain becomes ``w K``. An outlier that hits every component at once (a
  farm-wide power spike, which the per-component gate must release as a "change of state")
  then moves the state by ``threshold / sqrt(NIS)`` standard deviations at most, not to a
  bound, while a moderate excess (a real change of state) is only slowed.

The update draws its sigma points from the predicted mean and covariance (``Q`` included), so
the filter equals the linear Kalman filter on a linear problem
(tests/estimation/test_estimation_ukf_oracle.py).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from robustwf.conventions import angle_difference, wrap_360
from robustwf.errors import InputError, check_finite, check_range
from robustwf.estimation.wind_direction import circular_mean

__all__ = ["RobustUKF", "UpdateInfo", "condition_covariance", "robust_sqrt"]

#: marks "use the filter's own gate" in :meth:`RobustUKF.update`
_DEFAULT = object()


def robust_sqrt(matrix: ArrayLike) -> np.ndarray:
    """A square root ``U`` with ``U.T @ U == matrix`` (filterpy's convention: rows of ``U`` are
    the sigma-point offsets).

    The upper Cholesky factor when the matrix is positive definite; otherwise the symmetrised
    matrix's eigen-decomposition ``V diag(w) V.T`` with negative eigenvalues set to zero,
    ``U = diag(sqrt(w)) V.T``.

    Parameters
    ----------
    matrix
        (n, n) symmetric matrix, positive semi-definite up to round-off.

    Returns
    -------
    numpy.ndarray
        (n, n) factor ``U``.
    """
    import scipy.linalg

    a = np.asarray(matrix, dtype=float)
    try:
        return scipy.linalg.cholesky(a, lower=False, check_finite=True)
    except (np.linalg.LinAlgError, scipy.linalg.LinAlgError):
        sym = 0.5 * (a + a.T)
        w, v = np.linalg.eigh(sym)
        return np.sqrt(np.clip(w, 0.0, None))[:, None] * v.T
    except ValueError as err:
        raise InputError("covariance", "finite entries", a) from err


def condition_covariance(covariance: ArrayLike, scale: ArrayLike | None = None,
                         floor: float = 1e-12, ceiling: float = np.inf) -> np.ndarray:
    """Symmetrise a covariance and keep it positive definite and bounded.

    In the scaled coordinates ``C / outer(scale, scale)`` every eigenvalue is clipped to
    ``[floor, ceiling]``, so each variance ``C_ii <= ceiling * scale_i**2`` and the condition
    number stays below ``ceiling / floor``. The matrix is rebuilt only when a clip is needed.
    Non-finite entries are replaced by the ceiling (or the floor scale when unbounded).

    Parameters
    ----------
    covariance
        (n, n) matrix [state units squared].
    scale
        (n,) positive scales in the state's units (default ones).
    floor, ceiling
        Eigenvalue bounds in scaled coordinates [-].

    Returns
    -------
    numpy.ndarray
        (n, n) symmetric matrix.
    """
    c = np.array(covariance, dtype=float)
    n = c.shape[0]
    s = np.ones(n) if scale is None else np.asarray(scale, dtype=float)
    if not np.all(np.isfinite(c)):
        fill = ceiling if np.isfinite(ceiling) else 1.0
        c = np.diag(np.full(n, fill)) * np.outer(s, s)
    c = 0.5 * (c + c.T)
    cs = c / np.outer(s, s)
    w, v = np.linalg.eigh(cs)
    clipped = np.clip(w, floor, ceiling)
    if np.array_equal(clipped, w):
        return c
    cs = (v * clipped) @ v.T
    return 0.5 * (cs + cs.T) * np.outer(s, s)


def _angle_residual(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> np.ndarray:
    d = np.subtract(a, b)
    if np.any(mask):
        d = np.array(d, dtype=float)
        d[..., mask] = angle_difference(d[..., mask], 0.0)
    return d


def _angle_mean(sigmas: np.ndarray, weights: np.ndarray, mask: np.ndarray) -> np.ndarray:
    mean = np.dot(weights, sigmas)
    if np.any(mask):
        mean[mask] = circular_mean(sigmas[:, mask], weights[:, None], axis=0)
    return mean


def _index_mask(name: str, indices: Sequence[int], n: int) -> np.ndarray:
    idx = np.asarray(list(indices), dtype=int)
    if idx.size and (idx.min() < -n or idx.max() >= n):
        raise InputError(name, f"indices in [0, {n})", indices)
    mask = np.zeros(n, dtype=bool)
    mask[idx] = True
    return mask


@dataclass(frozen=True)
class UpdateInfo:
    """What one :meth:`RobustUKF.update` did.

    Parameters
    ----------
    innovation
        Residual ``z - h(x_prior)``, (m,), NaN for components not used [measurement units].
    innovation_std
        Square root of the diagonal of the innovation covariance, (m,), NaN where not used
        [measurement units].
    used, gated
        (m,) bool masks: components in the update, components rejected by the gate.
    gate_released
        More components than ``max_gated_fraction`` failed the gate, so none was rejected
        (a change of state rather than outliers).
    nis
        Normalised innovation squared of the used components [-] (NaN if none).
    weight
        Weight of the farm-level gate [-]: 1 for a normal update, ``threshold / nis < 1``
        when the whole innovation failed it (the update was down-weighted).
    """

    innovation: np.ndarray
    innovation_std: np.ndarray
    used: np.ndarray
    gated: np.ndarray
    gate_released: bool
    nis: float
    weight: float = 1.0

    @property
    def n_used(self) -> int:
        """Number of measurement components in the update."""
        return int(np.count_nonzero(self.used))

    @classmethod
    def of(cls, m: int, used: np.ndarray, innovation: np.ndarray, covariance: np.ndarray,
           gated: np.ndarray, gate_released: bool, nis: float, weight: float = 1.0
           ) -> UpdateInfo:
        """The record of an update that used the components ``used``.

        Parameters
        ----------
        m
            Measurement dimension.
        used
            Indices of the components used, (k,).
        innovation
            Their residuals, (k,) [measurement units].
        covariance
            Their innovation covariance, (k, k).
        gated
            (m,) bool mask of the components the gate rejected.
        gate_released
            Whether the gate was released (see the class).
        nis
            Normalised innovation squared [-].
        weight
            Weight of the farm-level gate [-] (1: not down-weighted).
        """
        full, std = np.full(m, np.nan), np.full(m, np.nan)
        full[used], std[used] = innovation, np.sqrt(np.diag(covariance))
        mask = np.zeros(m, dtype=bool)
        mask[used] = True
        return cls(full, std, mask, np.asarray(gated, dtype=bool), bool(gate_released),
                   float(nis), float(weight))

    @classmethod
    def empty(cls, m: int) -> UpdateInfo:
        """The record of an update that used no component.

        Parameters
        ----------
        m
            Measurement dimension.
        """
        nan = np.full(m, np.nan)
        none = np.zeros(m, dtype=bool)
        return cls(nan, nan.copy(), none, none.copy(), False, float("nan"))


class RobustUKF:
    """Unscented Kalman filter with a batched measurement function and the robustness of the
    module docstring.

    The state is public and validated (shape, finite entries) when assigned: ``x`` (dim_x,),
    ``P`` (dim_x, dim_x), ``Q`` (dim_x, dim_x) and ``R`` (dim_z, dim_z); they start as zeros and
    identities. The filter's own steps keep ``P`` conditioned (:meth:`condition`).

    Parameters
    ----------
    dim_x, dim_z
        State and (full) measurement dimensions.
    hx_batch
        ``hx_batch(sigmas) -> predictions``: (N, dim_x) -> (N, dim_z), one call per update;
        ``None``: every :meth:`update` passes its own.
    fx
        ``fx(x, dt) -> x`` for one state; default ``None``, a random walk (identity), whose
        unscented prediction is exactly ``P + Q``.
    dt
        Default time step of :meth:`predict` [s].
    angle_states, angle_measurements
        Indices of components that are angles [deg]: means are circular, residuals wrap into
        [-180, 180) and states into [0, 360).
    alpha, beta, kappa
        Van der Merwe's scaled sigma-point parameters (``MerweScaledSigmaPoints``).
    state_scale
        (dim_x,) scales for :func:`condition_covariance` (default ones) [state units].
    covariance_floor, covariance_ceiling
        Eigenvalue bounds of the scaled covariance [-].
    constrain
        ``constrain(x) -> x`` applied to the mean after each update (projection onto the
        feasible set); default none.
    gate_sigma
        Default gate: a component whose innovation exceeds ``gate_sigma`` innovation standard
        deviations is left out; ``None`` disables gating.
    max_gated_fraction
        If more than this fraction of the gateable used components fail the gate, none is left
        out.
    farm_gate_sigma
        Farm-level gate [innovation standard deviations, RMS over the used components]: an
        update whose ``NIS > farm_gate_sigma**2 * k`` is down-weighted (module docstring);
        ``None`` (default) disables it.
    sqrt_order
        Order of the state components in which the covariance's Cholesky factor is taken
        (default the natural order). The sigma-point pair of the first listed component then
        moves it by ``+-sqrt(n + lambda)`` standard deviations and every other component by its
        regression on it; the other pairs leave it unchanged.
    """

    def __init__(self, dim_x: int, dim_z: int,
                 hx_batch: Callable[[np.ndarray], np.ndarray] | None = None,
                 fx: Callable[[np.ndarray, float], np.ndarray] | None = None, *,
                 dt: float = 1.0, angle_states: Sequence[int] = (),
                 angle_measurements: Sequence[int] = (), alpha: float = 1.0, beta: float = 2.0,
                 kappa: float = 0.0, state_scale: ArrayLike | None = None,
                 covariance_floor: float = 1e-12, covariance_ceiling: float = np.inf,
                 constrain: Callable[[np.ndarray], np.ndarray] | None = None,
                 gate_sigma: float | None = None, max_gated_fraction: float = 0.5,
                 farm_gate_sigma: float | None = None,
                 sqrt_order: Sequence[int] | None = None):
        for name, value in (("dim_x", dim_x), ("dim_z", dim_z)):
            if isinstance(value, bool) or int(value) != value or value < 1:
                raise InputError(name, "a positive integer", value)
        self.dim_x, self.dim_z = int(dim_x), int(dim_z)
        if not (np.isfinite(alpha) and alpha > 0):
            raise InputError("alpha", "a positive sigma-point spread", alpha)
        check_finite("beta", beta)
        check_finite("kappa", kappa)
        if gate_sigma is not None and not (np.isfinite(gate_sigma) and gate_sigma > 0):
            raise InputError("gate_sigma", "a positive number of standard deviations or None",
                             gate_sigma)
        if farm_gate_sigma is not None and not (np.isfinite(farm_gate_sigma)
                                                and farm_gate_sigma > 0):
            raise InputError("farm_gate_sigma", "a positive number of standard deviations or "
                             "None", farm_gate_sigma)
        check_range("max_gated_fraction", max_gated_fraction, 0.0, 1.0)
        check_range("dt", dt, 0.0, np.inf, closed="neither")
        self._angle_x = _index_mask("angle_states", angle_states, self.dim_x)
        self._angle_z = _index_mask("angle_measurements", angle_measurements, self.dim_z)
        self.hx_batch = hx_batch
        self.fx = fx
        self.dt = float(dt)
        scale = np.ones(self.dim_x) if state_scale is None else np.asarray(state_scale, float)
        if scale.shape != (self.dim_x,) or not np.all(np.isfinite(scale)) or np.any(scale <= 0):
            raise InputError("state_scale", f"({self.dim_x},) positive scales", state_scale)
        self.state_scale = scale
        self.covariance_floor = float(covariance_floor)
        self.covariance_ceiling = float(covariance_ceiling)
        self.constrain = constrain
        self.gate_sigma = gate_sigma
        self.max_gated_fraction = float(max_gated_fraction)
        self.farm_gate_sigma = farm_gate_sigma
        order = (np.arange(self.dim_x) if sqrt_order is None
                 else np.asarray(sqrt_order, dtype=int))
        if sorted(order.tolist()) != list(range(self.dim_x)):
            raise InputError("sqrt_order", f"a permutation of 0..{self.dim_x - 1}", sqrt_order)
        self.sqrt_order = order
        from filterpy.kalman import MerweScaledSigmaPoints  # ~1 s of imports: only when used

        self.points = MerweScaledSigmaPoints(self.dim_x, alpha=alpha, beta=beta, kappa=kappa,
                                             sqrt_method=self.sqrt)
        self.x = np.zeros(self.dim_x)
        self.P = np.eye(self.dim_x)
        self.Q = np.eye(self.dim_x)
        self.R = np.eye(self.dim_z)

    @property
    def x(self) -> np.ndarray:
        """State mean, (dim_x,) [state units]."""
        return self._x

    @x.setter
    def x(self, value: ArrayLike) -> None:
        self._x = self._checked("x", value, (self.dim_x,))

    @property
    def P(self) -> np.ndarray:
        """State covariance, (dim_x, dim_x)."""
        return self._P

    @P.setter
    def P(self, value: ArrayLike) -> None:
        self._P = self._checked("P", value, (self.dim_x, self.dim_x))

    @property
    def Q(self) -> np.ndarray:
        """Process noise covariance of the next :meth:`predict`, (dim_x, dim_x)."""
        return self._Q

    @Q.setter
    def Q(self, value: ArrayLike) -> None:
        self._Q = self._checked("Q", value, (self.dim_x, self.dim_x))

    @property
    def R(self) -> np.ndarray:
        """Default measurement noise covariance of :meth:`update`, (dim_z, dim_z)."""
        return self._R

    @R.setter
    def R(self, value: ArrayLike) -> None:
        self._R = self._checked("R", value, (self.dim_z, self.dim_z))

    @staticmethod
    def _checked(name: str, value: ArrayLike, shape: tuple[int, ...]) -> np.ndarray:
        arr = np.array(value, dtype=float)
        if arr.shape != shape:
            raise InputError(name, f"an array shaped {shape}", arr.shape)
        check_finite(name, arr)
        return arr

    @property
    def sigma_spread(self) -> float:
        """``sqrt(n + lambda)``: the sigma points' distance from the mean in standard
        deviations along each axis of the square root."""
        p = self.points
        return float(np.sqrt(p.alpha**2 * (p.n + p.kappa)))

    def sqrt(self, matrix: ArrayLike) -> np.ndarray:
        """:func:`robust_sqrt` of ``matrix`` with its components taken in ``sqrt_order``.

        Parameters
        ----------
        matrix
            (dim_x, dim_x) symmetric positive semi-definite matrix.

        Returns
        -------
        numpy.ndarray
            (dim_x, dim_x) factor ``U`` with ``U.T @ U == matrix``.
        """
        order = self.sqrt_order
        root = robust_sqrt(np.asarray(matrix, dtype=float)[np.ix_(order, order)])
        out = np.empty_like(root)
        out[:, order] = root
        return out

    def sigma_points(self, x: ArrayLike, P: ArrayLike) -> np.ndarray:
        """The scaled sigma points of mean ``x`` and covariance ``P``, angles wrapped into
        [0, 360).

        Parameters
        ----------
        x
            (dim_x,) mean.
        P
            (dim_x, dim_x) covariance.

        Returns
        -------
        numpy.ndarray
            (2 dim_x + 1, dim_x): the mean, then ``x + row_k(U)`` and ``x - row_k(U)``.
        """
        sigmas = self.points.sigma_points(np.asarray(x, dtype=float), P)
        return self.wrap_states(sigmas)

    def wrap_states(self, states: ArrayLike) -> np.ndarray:
        """States with their angle components wrapped into [0, 360) [deg].

        Parameters
        ----------
        states
            (dim_x,) or (N, dim_x) states.

        Returns
        -------
        numpy.ndarray
            A new array, the other components unchanged.
        """
        out = np.array(states, dtype=float)
        out[..., self._angle_x] = wrap_360(out[..., self._angle_x])
        return out

    def add_x(self, x: ArrayLike, dx: ArrayLike) -> np.ndarray:
        """State addition ``x + dx`` (angles wrapped into [0, 360)).

        Parameters
        ----------
        x
            State, (dim_x,) or (N, dim_x).
        dx
            Increment, broadcastable to ``x``.

        Returns
        -------
        numpy.ndarray
            The sum.
        """
        return self.wrap_states(np.subtract(x, -np.asarray(dx, dtype=float)))

    def _residual_x(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return _angle_residual(a, b, self._angle_x)

    def _mean_x(self, sigmas: np.ndarray, weights: np.ndarray) -> np.ndarray:
        return _angle_mean(sigmas, weights, self._angle_x)

    def condition(self) -> None:
        """Symmetrise and bound the covariance (see :func:`condition_covariance`)."""
        self._P = condition_covariance(self._P, self.state_scale, self.covariance_floor,
                                      self.covariance_ceiling)

    def predict(self, dt: float | None = None,
                fx: Callable[[np.ndarray, float], np.ndarray] | None = None) -> None:
        """Propagate the mean and covariance over ``dt``, add ``Q``, then condition.

        The sigma points go through ``fx`` and :func:`filterpy.kalman.unscented_transform`
        (circular means and wrapped residuals for the angle states); for a random walk (no
        ``fx``) the transform is exact and reduces to ``P + Q``, which is what is computed then.

        Parameters
        ----------
        dt
            Time step [s] (default the constructor's).
        fx
            State transition for this call (default the constructor's).
        """
        from filterpy.kalman import unscented_transform

        dt = self.dt if dt is None else float(dt)
        fx = self.fx if fx is None else fx
        if fx is None:
            self._P = self._P + self._Q
        else:
            sigmas = self.sigma_points(self.x, self.P)
            moved = np.empty_like(sigmas)
            for i, s in enumerate(sigmas):
                moved[i] = fx(s, dt)
            self._x, self._P = unscented_transform(moved, self.points.Wm, self.points.Wc,
                                                   self._Q, self._mean_x, self._residual_x)
        self._x = self.wrap_states(self._x)
        self.condition()

    def _moments(self, sigmas_x: np.ndarray, sigmas_z: np.ndarray, R: np.ndarray,
                 idx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        from filterpy.kalman import unscented_transform

        mask = self._angle_z[idx]
        zs = sigmas_z[:, idx]
        wm, wc = self.points.Wm, self.points.Wc
        if np.any(mask):
            zp, S = unscented_transform(
                zs, wm, wc, R[np.ix_(idx, idx)],
                mean_fn=lambda s, w: _angle_mean(s, w, mask),
                residual_fn=lambda a, b: _angle_residual(a, b, mask))
        else:  # filterpy's vectorised path
            zp, S = unscented_transform(zs, wm, wc, R[np.ix_(idx, idx)])
        dx = self._residual_x(sigmas_x, self.x[None, :])
        dz = _angle_residual(zs, zp[None, :], mask)
        pxz = (dx * wc[:, None]).T @ dz
        return zp, 0.5 * (S + S.T), pxz

    def _finish(self, x: np.ndarray) -> None:
        """Project the updated mean, store it and condition the covariance."""
        if self.constrain is not None:
            x = np.asarray(self.constrain(x), dtype=float)
        self._x = x
        self.condition()

    def update_linear(self, z: ArrayLike, H: ArrayLike, R: ArrayLike,
                      angle_measurements: Sequence[int] = ()) -> UpdateInfo:
        """Kalman update with a linear measurement ``z = H x + v`` (the unscented update is exact
        for it, so it is done in closed form); residuals of the listed components wrap.

        Parameters
        ----------
        z
            (p,) measurement; NaN components are left out.
        H
            (p, dim_x) measurement matrix.
        R
            (p, p) measurement noise covariance.
        angle_measurements
            Indices of components that are angles [deg].

        Returns
        -------
        UpdateInfo
            The components used, their innovations and the NIS (no gating).
        """
        z = np.atleast_1d(np.asarray(z, dtype=float))
        H = np.atleast_2d(np.asarray(H, dtype=float))
        R = np.atleast_2d(np.asarray(R, dtype=float))
        p = z.size
        if H.shape != (p, self.dim_x) or R.shape != (p, p):
            raise InputError("H/R", f"shapes ({p}, {self.dim_x}) and ({p}, {p})",
                             (H.shape, R.shape))
        mask = _index_mask("angle_measurements", angle_measurements, p)
        idx = np.flatnonzero(np.isfinite(z))
        if idx.size == 0:
            return UpdateInfo.empty(p)
        h = H[idx]
        y = _angle_residual(z[idx], h @ self.x, mask[idx])
        pht = self.P @ h.T
        S = h @ pht + R[np.ix_(idx, idx)]
        gain = np.linalg.solve(S, pht.T).T
        x = self.add_x(self.x, gain @ y)
        self._P = self._P - gain @ S @ gain.T
        self._finish(x)
        return UpdateInfo.of(p, idx, y, S, np.zeros(p, dtype=bool), False,
                             float(y @ np.linalg.solve(S, y)))

    def _gate(self, z: np.ndarray, sigmas: np.ndarray, sigmas_z: np.ndarray, R: np.ndarray,
              idx: np.ndarray, gate: float | None, gate_mask: np.ndarray):
        """Moments and residual of the used components, after the gate."""
        zp, S, pxz = self._moments(sigmas, sigmas_z, R, idx)
        y = _angle_residual(z[idx], zp, self._angle_z[idx])
        gated = np.zeros(self.dim_z, dtype=bool)
        released = False
        if gate is not None:
            ratio = np.abs(y) / np.sqrt(np.clip(np.diag(S), 1e-300, None))
            fails = (ratio > gate) & gate_mask[idx]
            n_gateable = int(np.count_nonzero(gate_mask[idx]))
            if np.any(fails):
                if np.count_nonzero(fails) > self.max_gated_fraction * n_gateable:
                    released = True
                else:
                    gated[idx[fails]] = True
                    idx = idx[~fails]
                    zp, S, pxz = self._moments(sigmas, sigmas_z, R, idx)
                    y = _angle_residual(z[idx], zp, self._angle_z[idx])
        return idx, S, pxz, y, gated, released

    def update(self, z: ArrayLike | None, R: ArrayLike | float | None = None, *,
               hx_batch: Callable[[np.ndarray], np.ndarray] | None = None,
               gate_sigma: float | None | object = _DEFAULT,
               gateable: ArrayLike | None = None,
               consider: ArrayLike | None = None,
               extra_noise: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None
               ) -> UpdateInfo:
        """Update with measurement ``z`` (dim_z,); NaN components are left out.

        Parameters
        ----------
        z
            Measurement; ``None`` or all-NaN leaves the prediction unchanged.
        R
            (dim_z, dim_z) measurement noise (default ``self.R``); scalar means ``R * I``.
        hx_batch
            Overrides the constructor's batched measurement function for this call.
        gate_sigma
            Overrides the constructor's gate for this call (``None`` disables).
        gateable
            (dim_z,) bool mask of the components the gate may reject (default all).
        consider
            (dim_x,) bool mask of "consider" states (Schmidt-Kalman): their uncertainty
            enters the innovation covariance, but this measurement does not change them (their
            gain rows are zero) and the covariance follows the update formula valid for any
            gain, ``P - K Pxz^T - Pxz K^T + K S K^T``.
        extra_noise
            ``extra_noise(sigmas (N, dim_x), predictions (N, dim_z)) -> (dim_z, dim_z)``: a
            covariance added to ``R`` for this update, computed from the sigma points and their
            predictions (NaN entries count as zero).

        Returns
        -------
        UpdateInfo
            The components used and gated, their innovations and the NIS.
        """
        m = self.dim_z
        z = np.full(m, np.nan) if z is None else np.asarray(z, dtype=float).reshape(-1)
        if z.shape != (m,):
            raise InputError("z", f"a ({m},) measurement", z.shape)
        if R is None:
            R = self.R
        elif np.isscalar(R):
            R = np.eye(m) * R
        else:
            R = self._checked("R", R, (m, m))
        gate = self.gate_sigma if gate_sigma is _DEFAULT else gate_sigma
        gate_mask = np.ones(m, dtype=bool) if gateable is None else np.asarray(gateable, bool)
        hx_batch = self.hx_batch if hx_batch is None else hx_batch
        if hx_batch is None:
            raise InputError("hx_batch", "a batched measurement function (here or at "
                             "construction)", None)

        valid = np.isfinite(z)
        if not np.any(valid):
            return UpdateInfo.empty(m)
        sigmas = self.sigma_points(self.x, self.P)
        sigmas_z = np.asarray(hx_batch(sigmas), dtype=float)
        if sigmas_z.shape != (sigmas.shape[0], m):
            raise InputError("hx_batch", f"predictions shaped ({sigmas.shape[0]}, {m})",
                             sigmas_z.shape)
        valid &= np.all(np.isfinite(sigmas_z), axis=0)
        idx = np.flatnonzero(valid)
        if idx.size == 0:
            return UpdateInfo.empty(m)
        if extra_noise is not None:
            R = R + np.nan_to_num(np.asarray(extra_noise(sigmas, sigmas_z), dtype=float))

        idx, S, pxz, y, gated, released = self._gate(z, sigmas, sigmas_z, R, idx, gate,
                                                     gate_mask)
        import scipy.linalg

        try:
            factor = scipy.linalg.cho_factor(S, check_finite=False)
            gain = scipy.linalg.cho_solve(factor, pxz.T, check_finite=False).T
            s_inv_y = scipy.linalg.cho_solve(factor, y, check_finite=False)
        except (np.linalg.LinAlgError, scipy.linalg.LinAlgError):
            s_pinv = np.linalg.pinv(S)
            gain, s_inv_y = pxz @ s_pinv, s_pinv @ y
        nis = float(y @ s_inv_y)
        weight = self.farm_weight(nis, idx.size)
        if weight == 0.0:  # an infinite NIS: nothing of this measurement is believed
            return UpdateInfo.of(m, idx, y, S, gated, released, nis, weight)
        if weight < 1.0:
            gain = gain * weight
            S = S / weight
        if consider is not None and np.any(consider):
            gain = np.array(gain)
            gain[np.asarray(consider, dtype=bool)] = 0.0
            cross = gain @ pxz.T
            self._P = self._P - cross - cross.T + gain @ S @ gain.T
        else:
            self._P = self._P - gain @ S @ gain.T
        self._finish(self.add_x(self.x, gain @ y))

        return UpdateInfo.of(m, idx, y, S * weight, gated, released, nis, weight)

    def farm_weight(self, nis: float, n_used: int) -> float:
        """The weight of the farm-level gate: ``min(1, threshold / nis)`` with
        ``threshold = farm_gate_sigma**2 * n_used``; 1 when the gate is off.

        Parameters
        ----------
        nis
            Normalised innovation squared of the used components [-].
        n_used
            Number of components used.

        Returns
        -------
        float
            The weight in [0, 1] [-] (0 for an infinite ``nis``).
        """
        if self.farm_gate_sigma is None or np.isnan(nis) or n_used < 1:
            return 1.0
        threshold = self.farm_gate_sigma**2 * n_used
        return 1.0 if nis <= threshold else float(threshold / nis)
