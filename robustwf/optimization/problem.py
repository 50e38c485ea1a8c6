"""The robust yaw problem: decision vector, bounds, frame, objective and one batched evaluation.

The decision vector ``x`` [deg] holds the yaw set-point of every turbine (T,), followed by its
pitch (T,) when pitch is optimised too. Yaw set-points are FLORIS-signed misalignments measured
from the scenarios' *nominal* wind direction. How a set-point acts in scenario ``s`` is the
frame:

- ``"heading"`` (default, physically right): the nacelle heading
  ``nominal_wind_direction - yaw`` is held while the wind direction varies, so the misalignment
  in scenario ``s`` is ``yaw + (wind_direction_s - nominal)``; evaluated as
  ``Controls(yaw=heading, yaw_frame="heading")``;
- ``"wind"``: the misalignment itself is held in every scenario (what the 2019 tutorial's code
  and FLORIS's ``UncertainFlorisModel`` with ``fix_yaw_to_nominal_direction=False`` do).

:meth:`YawProblem.evaluate` stacks K candidates x S scenarios into *one* call of
:func:`robustwf.solver.evaluate` (row ``k * S + s``); all solvers go through it, and it counts
calls and evaluations and remembers the best candidate it has seen.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from robustwf.conventions import heading_from_yaw
from robustwf.errors import InputError, check_finite, check_range
from robustwf.farm import Farm
from robustwf.optimization.objectives import make_objective
from robustwf.optimization.scenarios import Scenarios
from robustwf.optimization.settings import FD_SCHEMES, YAW_FRAMES
from robustwf.solver import Controls, RotorGrid, evaluate, rotate_to_wind_frame
from robustwf.wake.models import WakeModel, get_model

__all__ = ["YAW_FRAMES", "Counters", "YawProblem", "as_bounds"]


@dataclass
class Counters:
    """Work done on a problem: solver calls, candidate set-points and scenario evaluations.

    Parameters
    ----------
    calls
        Calls of the farm solver.
    candidates
        Candidate decision vectors evaluated.
    model_evaluations
        Candidate-scenario pairs evaluated.
    """

    calls: int = 0
    candidates: int = 0
    model_evaluations: int = 0


def as_bounds(name: str, bounds: ArrayLike, n: int, *, limit: float | None = None) -> np.ndarray:
    """Per-variable bounds (n, 2) [deg] from ``(low, high)`` or an ``(n, 2)`` array.

    Raises :class:`InputError` for NaN, inverted bounds (low > high) or values outside
    ``(-limit, limit)``.

    Parameters
    ----------
    name
        Name of the argument, shown in errors.
    bounds
        ``(low, high)`` for every variable, or an ``(n, 2)`` array [deg].
    n
        Number of variables.
    limit
        Every bound must lie strictly within ``(-limit, limit)``; ``None`` for no limit.
    """
    arr = np.asarray(bounds, dtype=float)
    if arr.shape == (2,):
        arr = np.broadcast_to(arr, (n, 2))
    if arr.shape != (n, 2):
        raise InputError(name, f"(low, high) or an array of shape ({n}, 2) [deg]", arr.shape)
    check_finite(name, arr)
    if np.any(arr[:, 0] > arr[:, 1]):
        raise InputError(name, "low <= high for every turbine (bounds are inverted)", bounds)
    if limit is not None and np.any(np.abs(arr) >= limit):
        raise InputError(name, f"bounds within (-{limit}, {limit}) [deg]", bounds)
    return np.array(arr)


class YawProblem:
    """A robust yaw (and optionally pitch) optimisation problem.

    Parameters
    ----------
    farm
        Layout and turbine.
    model
        Wake model or its name.
    scenarios
        Weighted ambient conditions and the nominal wind direction.
    objective
        A name of :data:`~robustwf.optimization.objectives.OBJECTIVES`: ``"expected"``,
        ``"cvar"`` or ``"worst"``; the objective object is :attr:`risk_measure`.
    alpha
        CVaR level in [0, 1] (used by ``"cvar"``).
    yaw_bounds
        ``(low, high)`` or per-turbine (T, 2) [deg]; default +-25 deg (the paper).
    pitch_bounds
        ``None`` (pitch held at ``pitch``) or ``(low, high)`` / (T, 2) [deg] to optimise pitch.
    pitch
        Fixed pitch [deg] (scalar or (T,)) when pitch is not optimised.
    yaw_frame
        ``"heading"`` or ``"wind"`` (module docstring).
    current_yaw
        Current yaw set-points [deg] (T,), measured from the nominal wind direction; the
        reference of the travel penalty (default zeros).
    yaw_travel_penalty
        Weight lambda >= 0 of the penalty ``lambda * sum_t (yaw_t - current_t)**2`` subtracted
        from the objective [W/deg^2].
    rotor_grid
        Rotor points of the solver (default 3 x 3).
    """

    def __init__(
        self,
        farm: Farm,
        model: str | WakeModel | None,
        scenarios: Scenarios,
        objective: str = "expected",
        alpha: float = 0.9,
        yaw_bounds: ArrayLike = (-25.0, 25.0),
        pitch_bounds: ArrayLike | None = None,
        pitch: ArrayLike = 0.0,
        yaw_frame: str = "heading",
        current_yaw: ArrayLike | None = None,
        yaw_travel_penalty: float = 0.0,
        rotor_grid: RotorGrid | None = None,
    ):
        if not isinstance(farm, Farm):
            raise InputError("farm", "a robustwf.farm.Farm", type(farm).__name__)
        if not isinstance(scenarios, Scenarios):
            raise InputError(
                "scenarios", "a robustwf.optimization.Scenarios", type(scenarios).__name__
            )
        if yaw_frame not in YAW_FRAMES:
            raise InputError("yaw_frame", f"one of {list(YAW_FRAMES)}", yaw_frame)
        self.farm = farm
        self.model = get_model(model)
        self.scenarios = scenarios
        self.risk_measure = make_objective(objective, alpha)
        self.objective = objective
        self.alpha = float(alpha)
        self.yaw_frame = yaw_frame
        self.rotor_grid = rotor_grid
        n_t = farm.n_turbines
        self.n_turbines = n_t
        self.yaw_bounds = as_bounds("yaw_bounds", yaw_bounds, n_t, limit=90.0)
        if yaw_frame == "heading":
            worst = np.abs(self.yaw_bounds).max() + np.abs(scenarios.wind_direction_offset).max()
            if worst >= 90.0:
                raise InputError(
                    "yaw_bounds",
                    "bounds that keep every scenario's misalignment "
                    "below 90 deg in the heading frame",
                    worst,
                )
        self.optimize_pitch = pitch_bounds is not None
        if self.optimize_pitch:
            self.pitch_bounds = as_bounds("pitch_bounds", pitch_bounds, n_t, limit=90.0)
            self.fixed_pitch = np.zeros(n_t)
        else:
            self.pitch_bounds = None
            fixed = np.asarray(pitch, dtype=float)
            check_finite("pitch", fixed)
            try:
                self.fixed_pitch = np.array(np.broadcast_to(fixed, (n_t,)))
            except ValueError as err:
                raise InputError("pitch", f"a scalar or ({n_t},) [deg]", fixed.shape) from err
        self.current_yaw = (
            np.zeros(n_t) if current_yaw is None else np.asarray(current_yaw, dtype=float)
        )
        if self.current_yaw.shape != (n_t,) or not np.all(np.isfinite(self.current_yaw)):
            raise InputError("current_yaw", f"({n_t},) finite yaw angles [deg]", current_yaw)
        try:
            self.yaw_travel_penalty = float(yaw_travel_penalty)
        except (TypeError, ValueError) as err:
            raise InputError(
                "yaw_travel_penalty", "a number >= 0 [W/deg^2]", yaw_travel_penalty
            ) from err
        check_range("yaw_travel_penalty", self.yaw_travel_penalty, 0.0, np.inf, closed="left")
        self.counters = Counters()
        self.best_x: np.ndarray | None = None
        self.best_value = -np.inf
        self.best_power_s: np.ndarray | None = None
        self.baseline_power_s: np.ndarray | None = None
        self._baseline = self.baseline()

    # ------------------------------------------------------------------ decision vector
    @property
    def n_variables(self) -> int:
        """Length of the decision vector: T, or 2T with pitch."""
        return self.n_turbines * (2 if self.optimize_pitch else 1)

    @property
    def bounds(self) -> np.ndarray:
        """Bounds of the decision vector (n, 2) [deg]."""
        if self.optimize_pitch:
            return np.vstack([self.yaw_bounds, self.pitch_bounds])
        return self.yaw_bounds

    def baseline(self) -> np.ndarray:
        """The zero-yaw decision vector (pitch at zero clipped into its bounds)."""
        x = np.zeros(self.n_variables)
        return np.clip(x, self.bounds[:, 0], self.bounds[:, 1]) if self.optimize_pitch else x

    def initial(self, x0: ArrayLike | None = None) -> np.ndarray:
        """A start vector, clipped into the bounds.

        Parameters
        ----------
        x0
            Yaw (T,) or a full decision vector (n,) [deg]; ``None`` is the baseline.
        """
        x = self.baseline()
        if x0 is not None:
            arr = np.asarray(x0, dtype=float)
            if arr.shape not in ((self.n_turbines,), (self.n_variables,)) or not np.all(
                np.isfinite(arr)
            ):
                raise InputError("x0", f"({self.n_turbines},) finite yaw angles [deg]", x0)
            x[: arr.size] = arr
        lo, hi = self.bounds.T
        return np.clip(x, lo, hi)

    def split(self, x_kn: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Yaw (K, T) and pitch (K, T) [deg] of candidates.

        Parameters
        ----------
        x_kn
            Candidate decision vectors, (K, n).
        """
        n_t = self.n_turbines
        yaw = x_kn[:, :n_t]
        pitch = (
            x_kn[:, n_t:] if self.optimize_pitch else np.broadcast_to(self.fixed_pitch, yaw.shape)
        )
        return yaw, pitch

    # ------------------------------------------------------------------ evaluation
    def scenario_power(self, x_kn: ArrayLike) -> np.ndarray:
        """Farm power [W] of K candidates in every scenario, (K, S): one solver call.

        Parameters
        ----------
        x_kn
            Candidate decision vectors, (K, n) or (n,).
        """
        x_kn = np.atleast_2d(np.asarray(x_kn, dtype=float))
        n_k, n_s = x_kn.shape[0], self.scenarios.n_scenarios
        yaw_kt, pitch_kt = self.split(x_kn)
        yaw_rt = np.repeat(yaw_kt, n_s, axis=0)
        pitch_rt = np.repeat(pitch_kt, n_s, axis=0)
        if self.yaw_frame == "heading":
            controls = Controls(
                yaw=heading_from_yaw(yaw_rt, self.scenarios.nominal_wind_direction),
                pitch=pitch_rt,
                yaw_frame="heading",
            )
        else:
            controls = Controls(yaw=yaw_rt, pitch=pitch_rt, yaw_frame="wind")
        result = evaluate(
            self.farm, self.scenarios.inflow(n_k), controls, self.model, self.rotor_grid
        )
        self.counters.calls += 1
        self.counters.candidates += n_k
        self.counters.model_evaluations += n_k * n_s
        return result.farm_power.reshape(n_k, n_s)

    def penalty(self, x_kn: np.ndarray) -> np.ndarray:
        """Yaw-travel penalty [W] of candidates, (K,).

        Parameters
        ----------
        x_kn
            Candidate decision vectors, (K, n).
        """
        if self.yaw_travel_penalty == 0.0:
            return np.zeros(x_kn.shape[0])
        d = x_kn[:, : self.n_turbines] - self.current_yaw[None, :]
        return self.yaw_travel_penalty * np.sum(d**2, axis=1)

    def values(self, p_ks: np.ndarray, x_kn: np.ndarray) -> np.ndarray:
        """Objective minus travel penalty [W] of candidates, (K,).

        Parameters
        ----------
        p_ks
            The candidates' farm power per scenario [W], (K, S).
        x_kn
            The candidate decision vectors, (K, n).
        """
        return self.risk_measure.value(p_ks, self.scenarios.weights) - self.penalty(x_kn)

    def evaluate(self, x_kn: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Objective values (K,) [W] and scenario powers (K, S) [W] of candidates (K, n).

        Remembers the best feasible candidate seen so far (:attr:`best_x`, :attr:`best_value`)
        and the scenario powers of the baseline when it is among the candidates
        (:attr:`baseline_power_s`).

        Parameters
        ----------
        x_kn
            Candidate decision vectors, (K, n) or (n,).
        """
        x_kn = np.atleast_2d(np.asarray(x_kn, dtype=float))
        p_ks = self.scenario_power(x_kn)
        val = self.values(p_ks, x_kn)
        lo, hi = self.bounds.T
        feasible = np.all((x_kn >= lo[None, :]) & (x_kn <= hi[None, :]), axis=1)
        if self.baseline_power_s is None:
            hit = np.flatnonzero(np.all(x_kn == self._baseline[None, :], axis=1))
            if hit.size:
                self.baseline_power_s = p_ks[hit[0]].copy()
        k = int(np.argmax(np.where(feasible, val, -np.inf)))
        if feasible[k] and val[k] > self.best_value:
            self.best_value = float(val[k])
            self.best_x = x_kn[k].copy()
            self.best_power_s = p_ks[k].copy()
        return val, p_ks

    def gradient_batch(
        self,
        x: np.ndarray,
        step: float = 0.01,
        scheme: str = "central",
        extra: np.ndarray | None = None,
    ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """Value, scenario powers and their Jacobian at ``x`` from one batched call.

        Parameters
        ----------
        x
            The decision vector, (n,).
        step
            Finite-difference step [deg] per variable; steps go inwards at the bounds.
        scheme
            ``"central"`` or ``"forward"`` differences.
        extra
            Further candidates (M, n) evaluated in the same call.

        Returns
        -------
        value
            Objective minus penalty at ``x`` [W].
        power_s
            Farm power per scenario at ``x`` [W], (S,).
        jac_sn
            d power_s / d x [W/deg], (S, n).
        extra_values
            Objective values of ``extra`` [W], (M,).
        """
        if scheme not in FD_SCHEMES:
            raise InputError("scheme", f"one of {list(FD_SCHEMES)}", scheme)
        n = x.size
        lo, hi = self.bounds.T
        upper = np.minimum(x + step, hi)
        if scheme == "central":
            lower = np.maximum(x - step, lo)
        else:
            lower = np.where(upper > x, x, np.maximum(x - step, lo))
        moves_up = np.flatnonzero(upper > x)
        moves_down = np.flatnonzero(lower < x)
        rows_up = np.repeat(x[None, :], moves_up.size, axis=0)
        rows_up[np.arange(moves_up.size), moves_up] = upper[moves_up]
        rows_down = np.repeat(x[None, :], moves_down.size, axis=0)
        rows_down[np.arange(moves_down.size), moves_down] = lower[moves_down]
        extra = np.empty((0, n)) if extra is None else np.atleast_2d(extra)
        val, p_ks = self.evaluate(np.vstack([x[None, :], rows_up, rows_down, extra]))
        p0 = p_ks[0]
        p_upper = np.repeat(p0[None, :], n, axis=0)
        p_lower = p_upper.copy()
        p_upper[moves_up] = p_ks[1 : 1 + moves_up.size]
        used = 1 + moves_up.size + moves_down.size
        p_lower[moves_down] = p_ks[1 + moves_up.size : used]
        width = upper - lower
        safe = np.where(width > 0, width, 1.0)
        jac_ns = np.where((width > 0)[:, None], (p_upper - p_lower) / safe[:, None], 0.0)
        return float(val[0]), p0, jac_ns.T, val[used:]

    # ------------------------------------------------------------------ geometry
    def streamwise_groups(self, tolerance: float = 1.0) -> list[np.ndarray]:
        """Turbine indices grouped by streamwise position in the nominal wind frame.

        Turbines are sorted upstream to downstream; a turbine joins the current group while its
        streamwise coordinate lies within ``tolerance`` rotor diameters of the group's first
        turbine (for an aligned grid: its columns).

        Parameters
        ----------
        tolerance
            Streamwise extent of a group [rotor diameters].
        """
        x_r, _ = rotate_to_wind_frame(
            self.farm.x, self.farm.y, np.array([self.scenarios.nominal_wind_direction])
        )
        x_r = x_r[0]
        order = np.argsort(x_r, kind="stable")
        limit = tolerance * self.farm.turbine.rotor_diameter
        groups: list[list[int]] = []
        start = -np.inf
        for t in order:
            if not groups or x_r[t] - start > limit:
                groups.append([])
                start = x_r[t]
            groups[-1].append(int(t))
        return [np.array(g) for g in groups]
