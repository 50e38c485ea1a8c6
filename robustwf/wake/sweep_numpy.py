"""The solver's sweep in NumPy: the compiled kernels' algorithm without numba, for one-shot
small evaluations.

:func:`make_sweep` returns, for a formulation's pieces, a function with the signature of the
compiled sweep (:func:`robustwf.wake.kernel.make_sweep`; the plain template and, for
``transverse=True``, that of :mod:`robustwf.wake.kernel_transverse`). It runs the same steps
in the same order, but vectorised: one Python iteration per position k in the
upstream-to-downstream order, every scenario, every turbine after k and every rotor point at
once, as arrays (S, J, P); the pieces are their NumPy twins (:func:`robustwf.wake._jit.twin`,
:mod:`robustwf.wake.vectorised`). Sums over rotor points are taken one point after the other,
as the kernels do. Importing this module does not import numba, and a call costs a few
milliseconds for a 9-turbine farm, against numba's ~0.5-1 s of import and first-call set-up in a
fresh process; for many scenarios or many calls the compiled sweep is far faster.

The results equal the compiled sweep's to rounding (NumPy's elementary functions may differ by
an ulp from those numba calls): ``tests/test_sweep_numpy.py`` holds every output to 1e-12
relative for every registered formulation. :func:`available` says whether a set of pieces has
every twin the sweep needs.
"""

from __future__ import annotations

from functools import lru_cache
from types import SimpleNamespace
from typing import Callable

import numpy as np

from robustwf.wake import vectorised  # noqa: F401  (registers the physics modules' twins)
from robustwf.wake._jit import vectorised_of
from robustwf.wake.formulation import Pieces

__all__ = ["available", "make_sweep", "ct_lookup"]

_PLAIN = ("thrust", "source", "deflection", "deficit", "add_deficit", "combined_deficit",
          "rotor_fraction", "added_ti", "combine_ti")
_TRANSVERSE = ("transverse_source", "transverse_velocity", "steering_velocity", "added_yaw",
               "mixing")


def _names(p: Pieces) -> tuple[str, ...]:
    return _PLAIN + (_TRANSVERSE if p.transverse else ())


def available(p: Pieces) -> bool:
    """Whether every piece the sweep of ``p`` calls has a NumPy twin.

    Parameters
    ----------
    p
        A formulation's pieces.
    """
    return all(vectorised_of(getattr(p, name)) is not None for name in _names(p))


@lru_cache(maxsize=None)
def make_sweep(p: Pieces) -> Callable:
    """The NumPy sweep of ``p``, called as the compiled sweep is
    (:func:`robustwf.wake.kernel.make_sweep`).

    Parameters
    ----------
    p
        A formulation's pieces; every piece needs a NumPy twin (:func:`available`).

    Raises
    ------
    robustwf.errors.ConfigError
        A piece without a NumPy twin (field ``pieces.<name>``).
    """
    from robustwf.errors import ConfigError

    twins = {}
    for name in _names(p):
        fn = vectorised_of(getattr(p, name))
        if fn is None:
            raise ConfigError(f"pieces.{name}", "a function with a NumPy twin", getattr(p, name))
        twins[name] = fn
    q = SimpleNamespace(**twins, per_point_ti=p.per_point_ti,
                        ti_lateral_reach=p.ti_lateral_reach, in_wake_deficit=p.in_wake_deficit)
    template = _sweep_transverse if p.transverse else _sweep

    def sweep(*args):
        with np.errstate(all="ignore"):
            template(q, *args)

    sweep.__doc__ = f"The NumPy sweep of the pieces {p.label!r}."
    return sweep


def _bilinear(xg, yg, table, x, y):
    """Bilinear interpolation in ``table[len(xg), len(yg)]``, clamped to the grid."""
    x = np.clip(x, xg[0], xg[-1])
    y = np.clip(y, yg[0], yg[-1])
    i = np.clip(np.searchsorted(xg, x) - 1, 0, xg.size - 2)
    j = np.clip(np.searchsorted(yg, y) - 1, 0, yg.size - 2)
    tx = (x - xg[i]) / (xg[i + 1] - xg[i])
    ty = (y - yg[j]) / (yg[j + 1] - yg[j])
    return ((1 - tx) * (1 - ty) * table[i, j] + tx * (1 - ty) * table[i + 1, j]
            + (1 - tx) * ty * table[i, j + 1] + tx * ty * table[i + 1, j + 1])


def ct_lookup(u, yaw_deg, pitch, ws_tab, ct_tab, pitch_grid, pws_grid, ct_ratio):
    """Projected thrust coefficient [-] of :func:`robustwf.wake.kernel.ct_lookup`, on arrays.

    Parameters
    ----------
    u
        Rotor-averaged wind speed [m/s].
    yaw_deg, pitch
        Yaw misalignment [deg] and blade pitch [deg].
    ws_tab, ct_tab
        The thrust table: wind speeds [m/s] and Ct [-].
    pitch_grid, pws_grid, ct_ratio
        The Ct derating table (pitch [deg], wind speed [m/s], ratios [-]).
    """
    ct = np.where((u < ws_tab[0]) | (u > ws_tab[-1]), 1e-4, np.interp(u, ws_tab, ct_tab))
    if pitch_grid.size > 1:
        ct = np.where(pitch != 0.0, ct * _bilinear(pitch_grid, pws_grid, ct_ratio, pitch, u), ct)
    return np.clip(ct, 1e-4, 0.9999) * np.cos(np.radians(yaw_deg))


def _sum_points(a):
    """Sum over the last axis, one element after the other (the kernels' order), kept as 1."""
    total = a[..., 0:1]
    for i in range(1, a.shape[-1]):
        total = total + a[..., i:i + 1]
    return total


def _last(src):
    """Every per-point term of a source's tuple at the last rotor point (as the kernels keep
    them after their loop over the points)."""
    return tuple(np.asarray(a)[..., -1:] if np.ndim(a) else a for a in src)


def _positions(order, *arrays):
    """(S, T) arrays reordered from upstream to downstream."""
    return [np.take_along_axis(a, order, axis=1) for a in arrays]


def _rotor(q, u_init, wake_k, w_pw_p, w_ct_p, ct_cubic, wsum_pw, wsum_ct):
    """Rotor speeds of the power and the thrust and the sum of ``u**3``, (S, 1, 1) each."""
    u = u_init - q.combined_deficit(wake_k)
    u3 = u * u * u
    acc = _sum_points(w_pw_p * u3)
    acc_ct = _sum_points(w_ct_p * (u3 if ct_cubic else u))
    rs = np.cbrt(acc / wsum_pw)
    rs_ct = np.cbrt(acc_ct / wsum_ct) if ct_cubic else acc_ct / wsum_ct
    return rs, rs_ct, _sum_points(u3)


def _write(act, order_k, outputs):
    """Write (S, 1, 1) values into (S, T) outputs at each active scenario's turbine."""
    rows = np.flatnonzero(act)
    cols = order_k[rows]
    for out, value in outputs:
        out[rows, cols] = np.broadcast_to(value, act.shape + (1, 1))[rows, 0, 0]


def _wake_on_targets(q, prm, wake, ti, k, dx, dyc, dyp, dzp, yaw, ct, ai, amb, u_init,
                     src_d, yaw_d, ti_d, src, ti_v, ti_rotor, diameter, ti_range, n_p, lateral):
    """The k-th source's deficit and added TI on every turbine after it, in place."""
    valid = dx > 0.1
    delta = q.deflection(prm, src_d, dx, yaw_d, ct, ti_d, diameter)
    dfc = q.deficit(prm, src, dx, dyc + dyp - delta, dzp, yaw, ct, ti_v, diameter)
    vel = dfc * u_init
    after = wake[:, k + 1:, :]
    wake[:, k + 1:, :] = np.where(valid, q.add_deficit(after, vel), after)
    hits = np.count_nonzero(vel > q.in_wake_deficit, axis=2)[..., None]
    fraction = q.rotor_fraction(_last(src), dx, dyc, np.asarray(delta)[..., -1:], yaw,
                                diameter, hits, n_p)
    d_ti = q.added_ti(prm, ai, amb, ti_rotor, dx, diameter, ti_range)
    apply = valid & (fraction > 0.0) & (d_ti > 0.0)
    dyq = dyc + dyp if ti.shape[2] > 1 else dyc
    apply = apply & (np.abs(dyq) < lateral)
    after = ti[:, k + 1:, :]
    ti[:, k + 1:, :] = np.where(apply, q.combine_ti(after, fraction * d_ti, amb), after)


def _sweep(q, params, order, n_solve_s, x_st, y_st, yaw_st, pitch_st, u_init_sp, dy_p, dz_p,
           w_ct_p, ct_cubic, w_pw_p, ti_s, diameter, ti_range, ws_tab, ct_tab, pitch_grid,
           pws_grid, ct_ratio, dudz_sp, hub_height, shear, xf_st, xm_st, rotor_speed,
           thrust_speed, ct_out, ai_out, ti_out, yaw_eff_out, ti_pre_out):
    """The plain sweep (:func:`robustwf.wake.kernel._sweep`) on arrays."""
    n_s, n_t = x_st.shape
    n_p = dy_p.size
    n_q = n_p if q.per_point_ti else 1
    lateral = q.ti_lateral_reach * diameter
    wsum_ct, wsum_pw = _sum_points(w_ct_p)[0], _sum_points(w_pw_p)[0]
    x, y, yaw, pitch = _positions(order, x_st, y_st, yaw_st, pitch_st)
    prm = tuple(params[:, i, None, None] for i in range(params.shape[1]))
    amb = ti_s[:, None, None]
    u_init = u_init_sp[:, None, :]
    dyp, dzp = dy_p[None, None, :], dz_p[None, None, :]
    wake = np.zeros((n_s, n_t, n_p))
    ti = np.empty((n_s, n_t, n_q))
    ti[:] = amb
    for k in range(n_t):
        act = k < n_solve_s
        if not act.any():
            break
        rs, rs_ct, _ = _rotor(q, u_init, wake[:, k:k + 1, :], w_pw_p, w_ct_p, ct_cubic,
                              wsum_pw, wsum_ct)
        yk = yaw[:, k, None, None]
        ct, ai = q.thrust(ct_lookup(rs_ct, yk, pitch[:, k, None, None], ws_tab, ct_tab,
                                    pitch_grid, pws_grid, ct_ratio), yk)
        ti_k = ti[:, k:k + 1, :]
        ti_rotor = _sum_points(ti_k) / n_q
        _write(act, order[:, k], [(rotor_speed, rs), (thrust_speed, rs_ct), (ct_out, ct),
                                  (ai_out, ai), (ti_out, ti_rotor), (yaw_eff_out, yk),
                                  (ti_pre_out, ti_rotor)])
        if k + 1 == n_t:
            break
        dx = x[:, k + 1:, None] - x[:, k, None, None]
        dyc = y[:, k + 1:, None] - y[:, k, None, None]
        src = q.source(prm, yk, ct, ti_k, diameter)
        _wake_on_targets(q, prm, wake, ti, k, dx, dyc, dyp, dzp, yk, ct, ai, amb, u_init,
                         src, yk, ti_k, src, ti_k, ti_rotor, diameter, ti_range, n_p, lateral)


def _sweep_transverse(q, params, order, n_solve_s, x_st, y_st, yaw_st, pitch_st, u_init_sp,
                      dy_p, dz_p, w_ct_p, ct_cubic, w_pw_p, ti_s, diameter, ti_range, ws_tab,
                      ct_tab, pitch_grid, pws_grid, ct_ratio, dudz_sp, hub_height, shear, xf_st,
                      xm_st, rotor_speed, thrust_speed, ct_out, ai_out, ti_out, yaw_eff_out,
                      ti_pre_out):
    """The sweep with transverse velocities
    (:func:`robustwf.wake.kernel_transverse._sweep_transverse`) on arrays."""
    n_s, n_t = x_st.shape
    n_p = dy_p.size
    lateral = q.ti_lateral_reach * diameter
    wsum_ct, wsum_pw = _sum_points(w_ct_p)[0], _sum_points(w_pw_p)[0]
    x, y, yaw, pitch, xf, xm = _positions(order, x_st, y_st, yaw_st, pitch_st, xf_st, xm_st)
    prm = tuple(params[:, i, None, None] for i in range(params.shape[1]))
    amb = ti_s[:, None, None]
    u_init = u_init_sp[:, None, :]
    dudz = dudz_sp[:, None, :]
    dyp, dzp = dy_p[None, None, :], dz_p[None, None, :]
    zp = hub_height + dzp
    u_inf = _sum_points(u_init) / n_p
    wake = np.zeros((n_s, n_t, n_p))
    v = np.zeros((n_s, n_t, n_p))
    w = np.zeros((n_s, n_t, n_p))
    ti = np.empty((n_s, n_t, n_p))
    ti[:] = amb
    for k in range(n_t):
        act = k < n_solve_s
        if not act.any():
            break
        rs, rs_ct, acc_un = _rotor(q, u_init, wake[:, k:k + 1, :], w_pw_p, w_ct_p, ct_cubic,
                                   wsum_pw, wsum_ct)
        u_rotor = np.cbrt(acc_un / n_p)
        yk = yaw[:, k, None, None]
        ct, ai = q.thrust(ct_lookup(rs_ct, yk, pitch[:, k, None, None], ws_tab, ct_tab,
                                    pitch_grid, pws_grid, ct_ratio), yk)
        tsrc = q.transverse_source(prm, yk, ct, ai, u_rotor, u_inf, diameter, hub_height, shear)
        v_top, v_bottom, v_core = (_sum_points(np.broadcast_to(a, (n_s, 1, n_p)))
                                   for a in q.steering_velocity(tsrc, dyp, zp, hub_height,
                                                                diameter))
        v_up = _sum_points(v[:, k:k + 1, :])
        yaw_eff = yk + q.added_yaw(v_up / n_p, v_top / n_p, v_bottom / n_p, v_core / n_p)
        dx_own = xf[:, k, None, None] - xm[:, k, None, None]
        ov, ow = q.transverse_velocity(tsrc, dx_own, dyp, zp, hub_height, diameter, u_inf, dudz)
        v_sum = _sum_points(v[:, k:k + 1, :] + ov)
        w_sum = _sum_points(w[:, k:k + 1, :] + ow)
        d_mix = q.mixing(u_rotor, ti[:, k:k + 1, 0:1], v_sum / n_p, w_sum / n_p)
        ti_pre = ti[:, k:k + 1, :].copy()
        ti[:, k:k + 1, :] = ti_pre + d_mix
        ti_post = ti[:, k:k + 1, :]
        ti_rotor = _sum_points(ti_post) / n_p
        _write(act, order[:, k], [(rotor_speed, rs), (thrust_speed, rs_ct), (ct_out, ct),
                                  (ai_out, ai), (ti_out, ti_rotor), (yaw_eff_out, yaw_eff),
                                  (ti_pre_out, _sum_points(ti_pre) / n_p)])
        if k + 1 == n_t:
            break
        dx = x[:, k + 1:, None] - x[:, k, None, None]
        dyc = y[:, k + 1:, None] - y[:, k, None, None]
        dxm = xf[:, k + 1:, None] - xm[:, k, None, None]
        tv, tw = q.transverse_velocity(tsrc, dxm, dyc + dyp, zp, hub_height, diameter, u_inf,
                                       dudz)
        front = dxm >= 0.0
        v[:, k + 1:, :] = np.where(front, v[:, k + 1:, :] + tv, v[:, k + 1:, :])
        w[:, k + 1:, :] = np.where(front, w[:, k + 1:, :] + tw, w[:, k + 1:, :])
        src_d = q.source(prm, yaw_eff, ct, ti_pre, diameter)
        src = q.source(prm, yk, ct, ti_post, diameter)
        _wake_on_targets(q, prm, wake, ti, k, dx, dyc, dyp, dzp, yk, ct, ai, amb, u_init,
                         src_d, yaw_eff, ti_pre, src, ti_post, ti_rotor, diameter, ti_range,
                         n_p, lateral)
