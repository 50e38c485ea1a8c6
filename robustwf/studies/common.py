"""What the named studies share: the case, study sizes, one closed-loop case run through the real
link, the control schedule's windows, confidence intervals and figure plumbing."""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from robustwf.errors import InputError

if TYPE_CHECKING:
    import numpy as np
    import xarray as xr

    from robustwf.cases import Case

__all__ = [
    "SIZES",
    "cached_case",
    "case_with_controller",
    "check_size",
    "closed_loop_case",
    "control_windows",
    "mean_ci",
    "n_updates",
    "save_figure",
    "window_labels",
]

#: the sizes every named study defines
SIZES = ("tiny", "medium", "full")


def check_size(size: str, sizes: Mapping[str, Any]) -> None:
    """Raise :class:`InputError` unless ``size`` is a key of ``sizes``.

    Parameters
    ----------
    size
        The requested size.
    sizes
        The study's settings by size.
    """
    if size not in sizes:
        raise InputError("size", f"one of {sorted(sizes)}", size)


@functools.lru_cache(maxsize=8)
def cached_case(name: str) -> Case:
    """:func:`robustwf.cases.load_case`, loaded once per process (cases are immutable).

    Parameters
    ----------
    name
        A shipped case name or a case file.
    """
    from robustwf.cases import load_case

    return load_case(name)


def case_with_controller(name: str, **controller: Any) -> Case:
    """The case ``name`` with entries of its ``controller`` section replaced (e.g.
    ``estimator_weights``); the cached case itself is not changed.

    Parameters
    ----------
    name
        A shipped case name or a case file.
    **controller
        New entries of the ``controller`` section.
    """
    case = cached_case(name)
    sections = dict(case.sections)
    sections["controller"] = {**(sections.get("controller") or {}), **controller}
    return dataclasses.replace(case, sections=sections)


def n_updates(duration_s: float, first_update_s: float, control_period_s: float,
              dt_s: float = 0.5) -> int:
    """Number of controller updates in a run: at ``first_update_s + k control_period_s`` [s]
    for every such time before the last step (``duration_s - dt_s``).

    Parameters
    ----------
    duration_s
        Duration of the run [s].
    first_update_s
        Time of the first update [s].
    control_period_s
        Time between updates [s].
    dt_s
        Time step of the run [s].
    """
    last = duration_s - dt_s
    if last + 1e-9 < first_update_s:
        return 0
    return math.floor((last - first_update_s) / control_period_s + 1e-9) + 1


def control_windows(duration_s: float, first_update_s: float, control_period_s: float
                    ) -> list[tuple[float, float]]:
    """The windows [s] of a run: greedy start ``(0, first)``, one per control period after it
    (the last cut at ``duration_s``), the controlled part ``(first, duration)`` and the whole
    run ``(0, duration)``; each window once (with a single control period the controlled part
    is that period).

    Parameters
    ----------
    duration_s
        Duration of the run [s].
    first_update_s
        Time of the first update [s].
    control_period_s
        Time between updates [s].
    """
    windows = [(0.0, float(first_update_s))]
    t = float(first_update_s)
    while t < duration_s - 1e-9:
        windows.append((t, float(min(t + control_period_s, duration_s))))
        t += control_period_s
    windows.append((float(first_update_s), float(duration_s)))
    windows.append((0.0, float(duration_s)))
    return list(dict.fromkeys(windows))


def window_labels(windows: Sequence[tuple[float, float]]) -> list[str]:
    """``"a-b"`` labels [s] of windows.

    Parameters
    ----------
    windows
        ``(start, end)`` times [s].
    """
    return [f"{a:g}-{b:g}" for a, b in windows]


def closed_loop_case(case: str | Case, variant: str, seed: int,
                     windows: Sequence[tuple[float, float]],
                     emulator: Mapping[str, Any] | None = None,
                     controller: Mapping[str, Any] | None = None,
                     n_expected_updates: int | None = None,
                     time_series: bool = False, timeout_s: float = 900.0,
                     layout: str | None = None,
                     ) -> dict[str, float | np.ndarray]:
    """Run one controller in closed loop over the ZeroMQ link and reduce the run to numbers.

    The plant's seed (inflow, noise, direction-reading errors) and the controller's seed (its
    synthetic readings, where it synthesises them) are both ``seed``, as in
    ``robustwf run --seed``, so every controller of a study faces the same inflow and the same
    direction readings for a given seed. The plant sends its readings over the link
    (``layout`` default ``"2019+direction"``) and the controller uses them unless
    ``controller`` sets ``direction_readings="synthetic"`` (or ``layout="2019"``).

    Parameters
    ----------
    case
        Case name or case.
    variant
        Controller variant (:data:`robustwf.control.VARIANTS`).
    seed
        Plant and controller seed.
    windows
        Averaging windows ``(start, end)`` [s] of the true farm power.
    emulator
        Overrides of the case's plant settings (fields of
        :class:`~robustwf.plant.base.RunSettings` or
        :class:`~robustwf.plant.emulator.EmulatorPhysics`, e.g. ``duration_s``,
        ``direction_std``).
    controller
        Overrides of the controller settings (:class:`~robustwf.control.ControllerSettings`
        fields, e.g. ``sigma_deg``, ``first_update_s``).
    n_expected_updates
        Length of the per-update outputs (padded with NaN; a greedy run has none).
    time_series
        Also return the true farm power per time step.
    timeout_s
        Longest wall time of the run [s].
    layout
        The SOWFA field layout (:func:`robustwf.closed_loop.run_closed_loop`; ``None``: its
        default, ``"2019+direction"``).

    Returns
    -------
    dict
        ``window_power_W`` (window,) [W]; per update (update,): ``update_time_s`` [s],
        ``est_wind_speed_m_s``, ``est_turbulence_intensity``, ``est_wind_direction_deg``,
        ``sigma_deg`` (of the robust optimisation), ``expected_power_W`` (the optimiser's),
        ``update_wall_s`` [s], and the truth averaged over the estimation window before the
        update: ``true_wind_speed_m_s``, ``true_wind_direction_deg``; ``yaw_deg``
        (update, turbine) [deg]; ``run_wall_s`` [s]; with ``time_series`` also
        ``farm_power_W`` (time,) [W].
    """
    import numpy as np

    from robustwf.closed_loop import run_closed_loop, window_means
    from robustwf.control import ControllerSettings
    from robustwf.estimation.base import controller_settings
    from robustwf.plant.registry import plant_settings_from_case

    c = cached_case(case) if isinstance(case, str) else case
    run_settings, physics = plant_settings_from_case(
        c.sections, "emulator", **{**(emulator or {}), "seed": int(seed)})
    settings = ControllerSettings.from_case(c, variant=variant,
                                            **{**(controller or {}), "seed": int(seed)})
    run = run_closed_loop(c, variant, run_settings, settings, out_dir=None,
                          timeout_s=timeout_s, plant_options=physics, pool=_pool(),
                          layout=layout)
    n_u = len(run.updates) if n_expected_updates is None else int(n_expected_updates)
    if len(run.updates) > n_u:
        raise InputError("n_expected_updates", f"at least the {len(run.updates)} updates of "
                         "the run", n_expected_updates)
    n_t = c.n_turbines
    per_update = {k: np.full(n_u, np.nan) for k in (
        "update_time_s", "est_wind_speed_m_s", "est_turbulence_intensity",
        "est_wind_direction_deg", "sigma_deg", "expected_power_W", "update_wall_s",
        "true_wind_speed_m_s", "true_wind_direction_deg")}
    yaw = np.full((n_u, n_t), np.nan)
    window_s = controller_settings(c)["window_s"]
    t = run.plant["time"].values
    speed = run.plant["wind_speed"].values
    direction = run.plant["wind_direction"].values
    for i, u in enumerate(run.updates):
        inside = (t > u.time_s - window_s) & (t <= u.time_s)
        values = {"update_time_s": u.time_s, "est_wind_speed_m_s": u.wind_speed_m_s,
                  "est_turbulence_intensity": u.turbulence_intensity,
                  "est_wind_direction_deg": u.wind_direction_deg, "sigma_deg": u.sigma_deg,
                  "expected_power_W": u.expected_power_W, "update_wall_s": u.wall_s,
                  "true_wind_speed_m_s": float(speed[inside].mean()),
                  "true_wind_direction_deg": float(direction[inside].mean())}
        for k, v in values.items():
            per_update[k][i] = v
        yaw[i] = u.yaw_deg
    out: dict[str, float | np.ndarray] = {"window_power_W": window_means(run.plant, windows),
                                          **per_update, "yaw_deg": yaw,
                                          "run_wall_s": float(run.wall_s)}
    if time_series:
        out["farm_power_W"] = run.plant["true_power_W"].sum("turbine").values
    return out


def _pool() -> Any:
    """The process's shared plant pool (:func:`robustwf.plant.pool.shared_pool`), so that a
    worker's cases after the first skip the plant side's imports; ``None`` without
    :func:`os.fork`."""
    from robustwf.closed_loop import _plant_env
    from robustwf.plant.pool import pool_supported, shared_pool

    return shared_pool(_plant_env()) if pool_supported() else None


def mean_ci(da: xr.DataArray, dim: str, level: float = 0.95) -> xr.Dataset:
    """Mean over ``dim`` with a Student-t confidence interval of the mean.

    Parameters
    ----------
    da
        Samples; NaN (failed cases) are left out.
    dim
        The dimension of the independent samples (e.g. ``seed``).
    level
        Confidence level [-].

    Returns
    -------
    xarray.Dataset
        ``mean``, ``ci_low``, ``ci_high``, ``std`` (sample standard deviation) and ``n``
        (samples used); the interval is NaN with fewer than two samples.
    """
    import numpy as np
    import xarray as xr
    from scipy import stats

    if not 0 < level < 1:
        raise InputError("level", "a confidence level in (0, 1)", level)
    n = da.count(dim)
    mean = da.mean(dim)
    std = da.std(dim, ddof=1)
    t = xr.apply_ufunc(lambda k: stats.t.ppf(0.5 + level / 2, np.maximum(k - 1, 1)), n)
    half = xr.where(n >= 2, t * std / np.sqrt(n), np.nan)
    return xr.Dataset({"mean": mean, "ci_low": mean - half, "ci_high": mean + half,
                       "std": std, "n": n}, attrs={"confidence_level": level})


def save_figure(fig: Any, folder: str | Path, name: str) -> Path:
    """Save ``fig`` as ``folder/name`` (PNG, 120 dpi), close it and return the path.

    Parameters
    ----------
    fig
        A matplotlib figure.
    folder
        The folder; created if missing.
    name
        The file name.
    """
    path = Path(folder) / name
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path
