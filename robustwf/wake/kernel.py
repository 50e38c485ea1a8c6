"""The compiled kernels of :func:`robustwf.solver.evaluate` and of the flow sampling, built
per wake formulation.

The loops are written once, here, as templates over the compiled pieces of a formulation
(:class:`robustwf.wake.formulation.Pieces`); :func:`make_sweep` and :func:`make_sample` compile
one specialisation per set of pieces. Inside a specialisation the pieces are compile-time
constants, so numba inlines them as if the kernel were written for that formulation alone. Each
specialisation is cached on disk (numba ``cache=True``) under a name that includes a digest of
the sources of :mod:`robustwf.wake` and of the modules defining the pieces, so that an edited
formulation is compiled again instead of loaded stale.

The sweep solves all S scenarios in one call. For each scenario the turbines arrive sorted from
upstream to downstream; for k = 0 .. T-1 the k-th turbine's rotor speed (weighted cubic mean
over P rotor points) is final, its thrust and induction follow, and its wake -- deficit and added
turbulence -- is applied to every turbine after it; the deficits combine as the formulation
says (the Katic root sum of squares of ``deficit * u_initial`` for both registered ones).
"""

from __future__ import annotations

import hashlib
import math
import re
import sys
import types
from functools import lru_cache
from pathlib import Path
from typing import Callable

import numba
import numpy as np
from numba.np.unsafe.ndarray import to_fixed_tuple

from robustwf.errors import ConfigError
from robustwf.wake import _jit
from robustwf.wake.formulation import Pieces

__all__ = ["make_sweep", "make_sample", "ct_lookup"]

_jit.activate()  # the physics modules' compiled functions in place before anything compiles

#: Placeholder of the pieces in the templates; each specialisation binds its own.
pieces = types.ModuleType("robustwf.wake.kernel.pieces")


@numba.njit(cache=True)
def _bilinear(xg, yg, table, x, y):
    """Bilinear interpolation in ``table[len(xg), len(yg)]``, clamped to the grid."""
    x = min(max(x, xg[0]), xg[-1])
    y = min(max(y, yg[0]), yg[-1])
    i = min(max(np.searchsorted(xg, x) - 1, 0), xg.size - 2)
    j = min(max(np.searchsorted(yg, y) - 1, 0), yg.size - 2)
    tx = (x - xg[i]) / (xg[i + 1] - xg[i])
    ty = (y - yg[j]) / (yg[j + 1] - yg[j])
    return (
        (1 - tx) * (1 - ty) * table[i, j]
        + tx * (1 - ty) * table[i + 1, j]
        + (1 - tx) * ty * table[i, j + 1]
        + tx * ty * table[i + 1, j + 1]
    )


@numba.njit(cache=True)
def ct_lookup(u, yaw_deg, pitch, ws_tab, ct_tab, pitch_grid, pws_grid, ct_ratio):
    """Projected thrust coefficient ``Ct(u) r_Ct(pitch, u) cos(gamma)`` [-].

    Ct is clipped to [1e-4, 0.9999] and 1e-4 outside the table (FLORIS's cosine-loss operation
    model).

    Parameters
    ----------
    u
        Rotor-averaged wind speed [m/s].
    yaw_deg
        Yaw misalignment gamma [deg].
    pitch
        Blade pitch [deg].
    ws_tab, ct_tab
        The thrust table: wind speeds [m/s] and Ct [-].
    pitch_grid, pws_grid, ct_ratio
        The Ct derating table ``r_Ct``: pitch [deg] and wind-speed [m/s] grids and the ratios
        [-], shape (pitch, wind speed); a single pitch disables derating.
    """
    if u < ws_tab[0] or u > ws_tab[-1]:
        ct = 1e-4
    else:
        ct = np.interp(u, ws_tab, ct_tab)
    if pitch != 0.0 and pitch_grid.size > 1:
        ct *= _bilinear(pitch_grid, pws_grid, ct_ratio, pitch, u)
    ct = min(max(ct, 1e-4), 0.9999)
    return ct * math.cos(math.radians(yaw_deg))


@numba.njit(cache=True, inline="always")
def _weight_sums(w_ct_p, w_pw_p):
    """Sums of the rotor points' thrust and power weights [-] (the sweeps' denominators)."""
    wsum_ct = 0.0
    wsum_pw = 0.0
    for p in range(w_ct_p.size):
        wsum_ct += w_ct_p[p]
        wsum_pw += w_pw_p[p]
    return wsum_ct, wsum_pw


@numba.njit(cache=True, inline="always")
def _rotor_means(acc_pw, acc_ct, wsum_pw, wsum_ct, ct_cubic):
    """Rotor speeds of the power and of the thrust [m/s] from the weighted sums over the rotor
    points (of ``u**3`` for the power; of ``u**3`` or ``u`` for the thrust, as ``ct_cubic``)."""
    rs = np.cbrt(acc_pw / wsum_pw)
    rs_ct = np.cbrt(acc_ct / wsum_ct) if ct_cubic else acc_ct / wsum_ct
    return rs, rs_ct


def _sweep(
    params,
    order,
    n_solve_s,
    x_st,
    y_st,
    yaw_st,
    pitch_st,
    u_init_sp,
    dy_p,
    dz_p,
    w_ct_p,
    ct_cubic,
    w_pw_p,
    ti_s,
    diameter,
    ti_range,
    ws_tab,
    ct_tab,
    pitch_grid,
    pws_grid,
    ct_ratio,
    dudz_sp,
    hub_height,
    shear,
    xf_st,
    xm_st,
    rotor_speed,
    thrust_speed,
    ct_out,
    ai_out,
    ti_out,
    yaw_eff_out,
    ti_pre_out,
):
    """Solve every scenario in place.

    Every (S, T) array, inputs and outputs, is in the turbines' own order; the work arrays
    inside are indexed by position in the upstream-to-downstream order.

    Parameters
    ----------
    params
        Wake parameters per scenario, (S, N) in the formulation's order.
    order
        Turbine indices sorted from upstream to downstream, (S, T).
    n_solve_s
        How many turbines of ``order`` to solve per scenario, (S,) integers in [0, T]: the
        first ``n_solve_s[s]`` (their wakes act on each other only); the outputs of the others
        are left as they are. ``T`` solves the whole farm. A turbine's state depends only on the
        turbines upstream of it, so the solved ones are the same as in a full solve, bit for bit.
    x_st, y_st
        Wind-frame positions [m], (S, T).
    yaw_st, pitch_st
        Yaw [deg] and pitch [deg], (S, T).
    u_init_sp
        Free-stream speed at the rotor points [m/s], (S, P).
    dy_p, dz_p
        Rotor-point offsets from the hub [m], (P,).
    w_ct_p, ct_cubic, w_pw_p
        Rotor averaging (:meth:`robustwf.wake.rotor_grids.RotorGrid.averaging`): weights of the
        thrust average (P,), whether it is a cubic mean (else arithmetic), and weights of the
        cubic mean of the power (P,) [-].
    ti_s
        Ambient turbulence intensity [-], (S,).
    diameter
        Rotor diameter D [m].
    ti_range
        Reach of the added turbulence [D].
    ws_tab, ct_tab
        The thrust table, as for :func:`ct_lookup`.
    pitch_grid, pws_grid, ct_ratio
        The Ct derating table, as for :func:`ct_lookup`.
    dudz_sp, hub_height, shear, xf_st, xm_st
        Free-stream shear ``du/dz`` at the rotor points [1/s], (S, P), hub height [m], shear
        exponent [-], and the wind-frame x [m] of each rotor as FLORIS rotates it and as the mean
        of its points, (S, T) (used by formulations with transverse velocities only).
    rotor_speed, thrust_speed, ct_out, ai_out, ti_out
        Outputs, (S, T): rotor speed of the power and of the thrust [m/s], thrust coefficient,
        axial induction and turbulence intensity [-].
    yaw_eff_out, ti_pre_out
        Outputs, (S, T): the yaw [deg] and rotor-mean TI [-] the deflection used (the yaw and
        the TI here; they differ with secondary steering and yaw-added mixing).
    """
    n_s, n_t = x_st.shape
    n_p = dy_p.size
    n_q = n_p if pieces.per_point_ti else 1
    lateral = pieces.ti_lateral_reach * diameter
    wsum_ct, wsum_pw = _weight_sums(w_ct_p, w_pw_p)
    wake = np.empty((n_t, n_p))
    ti = np.empty((n_t, n_q))
    for s in range(n_s):
        prm = pieces.unpack(params[s])
        amb = ti_s[s]
        wake[:, :] = 0.0
        ti[:, :] = amb
        n_solve = n_solve_s[s]
        for k in range(n_solve):
            ik = order[s, k]
            acc = 0.0
            acc_ct = 0.0
            for p in range(n_p):
                u = u_init_sp[s, p] - pieces.combined_deficit(wake[k, p])
                u3 = u * u * u
                acc += w_pw_p[p] * u3
                acc_ct += w_ct_p[p] * (u3 if ct_cubic else u)
            rs, rs_ct = _rotor_means(acc, acc_ct, wsum_pw, wsum_ct, ct_cubic)
            yaw = yaw_st[s, ik]
            ct, ai = pieces.thrust(
                ct_lookup(rs_ct, yaw, pitch_st[s, ik], ws_tab, ct_tab, pitch_grid, pws_grid,
                          ct_ratio),
                yaw,
            )
            rotor_speed[s, ik] = rs
            thrust_speed[s, ik] = rs_ct
            ct_out[s, ik] = ct
            ai_out[s, ik] = ai
            tsum = 0.0
            for q in range(n_q):
                tsum += ti[k, q]
            ti_rotor = tsum / n_q
            ti_out[s, ik] = ti_rotor
            yaw_eff_out[s, ik] = yaw
            ti_pre_out[s, ik] = ti_rotor
            for j in range(k + 1, n_solve):
                ij = order[s, j]
                dx = x_st[s, ij] - x_st[s, ik]
                if dx <= 0.1:
                    continue
                dyc = y_st[s, ij] - y_st[s, ik]
                t_prev = ti[k, 0]
                src = pieces.source(prm, yaw, ct, t_prev, diameter)
                delta = pieces.deflection(prm, src, dx, yaw, ct, t_prev, diameter)
                hits = 0
                for p in range(n_p):
                    t_src = ti[k, p if n_q > 1 else 0]
                    if n_q > 1 and t_src != t_prev:
                        src = pieces.source(prm, yaw, ct, t_src, diameter)
                        delta = pieces.deflection(prm, src, dx, yaw, ct, t_src, diameter)
                        t_prev = t_src
                    dfc = pieces.deficit(
                        prm, src, dx, dyc + dy_p[p] - delta, dz_p[p], yaw, ct, t_src, diameter
                    )
                    vel = dfc * u_init_sp[s, p]
                    wake[j, p] = pieces.add_deficit(wake[j, p], vel)
                    if vel > pieces.in_wake_deficit:
                        hits += 1
                fraction = pieces.rotor_fraction(src, dx, dyc, delta, yaw, diameter, hits, n_p)
                if fraction > 0.0:
                    d_ti = pieces.added_ti(prm, ai, amb, ti_rotor, dx, diameter, ti_range)
                    if d_ti > 0.0:
                        added = fraction * d_ti
                        for q in range(n_q):
                            dyq = dyc + dy_p[q] if n_q > 1 else dyc
                            if abs(dyq) < lateral:
                                ti[j, q] = pieces.combine_ti(ti[j, q], added, amb)


def _sample(
    params,
    x_st,
    y_st,
    yaw_st,
    ct_st,
    ti_st,
    yaw_defl_st,
    ti_defl_st,
    xp_sn,
    yp_sn,
    zp_n,
    u_init_sn,
    hub_height,
    diameter,
    u_out,
):
    """Streamwise speed [m/s] at N points per scenario, in place in ``u_out`` (S, N).

    Every turbine's wake acts on every point downstream of it; deficits combine as in the
    sweep.

    Parameters
    ----------
    params
        As for the sweep.
    x_st, y_st
        Wind-frame turbine positions [m], (S, T).
    yaw_st, ct_st, ti_st
        The solved turbine states, (S, T): yaw [deg], thrust coefficient [-] and rotor-mean
        turbulence intensity [-].
    yaw_defl_st, ti_defl_st
        The yaw [deg] and rotor-mean TI [-] of the deflection, (S, T) (``yaw_eff_out`` and
        ``ti_pre_out`` of the sweep).
    xp_sn, yp_sn
        Wind-frame point positions [m], (S, N).
    zp_n
        Point heights [m], (N,).
    u_init_sn
        Free-stream speed at the points [m/s], (S, N).
    hub_height
        Hub height [m].
    diameter
        Rotor diameter D [m].
    u_out
        Output, (S, N).
    """
    n_s, n_t = x_st.shape
    n_n = zp_n.size
    for s in range(n_s):
        prm = pieces.unpack(params[s])
        for n in range(n_n):
            u_out[s, n] = 0.0
        for t in range(n_t):
            yaw, ct, ti = yaw_st[s, t], ct_st[s, t], ti_st[s, t]
            yaw_d, ti_d = yaw_defl_st[s, t], ti_defl_st[s, t]
            src = pieces.source(prm, yaw, ct, ti, diameter)
            src_d = pieces.source(prm, yaw_d, ct, ti_d, diameter)
            for n in range(n_n):
                dx = xp_sn[s, n] - x_st[s, t]
                if dx <= 0.1:
                    continue
                dy = yp_sn[s, n] - y_st[s, t]
                dz = zp_n[n] - hub_height
                delta = pieces.deflection(prm, src_d, dx, yaw_d, ct, ti_d, diameter)
                dfc = pieces.deficit(prm, src, dx, dy - delta, dz, yaw, ct, ti, diameter)
                u_out[s, n] = pieces.add_deficit(u_out[s, n], dfc * u_init_sn[s, n])
        for n in range(n_n):
            u_out[s, n] = u_init_sn[s, n] - pieces.combined_deficit(u_out[s, n])


@lru_cache(maxsize=None)
def _unpacker(n: int) -> Callable:
    """A compiled ``row -> tuple`` of the first ``n`` values of a 1-D array."""

    @numba.njit(cache=True)
    def unpack(row):
        return to_fixed_tuple(row, n)

    return unpack


@lru_cache(maxsize=None)
def _source_digest(modules: tuple[str, ...]) -> str:
    """Digest of the sources of robustwf.wake and of the given modules (first 12 hex digits)."""
    wake_dir = Path(__file__).resolve().parent
    files = set(wake_dir.rglob("*.py"))
    for name in modules:
        path = getattr(sys.modules.get(name), "__file__", None)
        if path is not None:
            files.add(Path(path).resolve())
    h = hashlib.sha256()
    for path in sorted(files):
        h.update(str(path.relative_to(path.anchor)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:12]


def _specialise(template: Callable, p: Pieces) -> Callable:
    """Compile ``template`` with its ``pieces`` bound to ``p`` (cached on disk)."""
    if p.n_params is None:
        raise ConfigError("pieces.n_params", "the length of the parameter vector", None)
    namespace = types.ModuleType(f"{__name__}.pieces[{p.label}]")
    values = {**{k: _jit.compiled(v) for k, v in p.namespace().items()},
              "unpack": _unpacker(p.n_params)}
    for name, value in values.items():
        setattr(namespace, name, value)
    modules = tuple(sorted({getattr(v, "__module__", "") or "" for v in values.values()} - {""}))
    identity = repr(
        [(k, getattr(v, "__module__", None), getattr(v, "__qualname__", getattr(v, "__name__", v)))
         for k, v in values.items()]
    )
    digest = hashlib.sha256((identity + _source_digest(modules)).encode()).hexdigest()[:16]
    glb = dict(template.__globals__)
    glb["pieces"] = namespace
    fn = types.FunctionType(template.__code__, glb, template.__name__, template.__defaults__)
    label = re.sub(r"[^A-Za-z0-9]", "_", p.label)
    fn.__qualname__ = f"{template.__name__.lstrip('_')}_{label}_{digest}"
    fn.__doc__ = template.__doc__
    return numba.njit(cache=True)(fn)


@lru_cache(maxsize=None)
def make_sweep(p: Pieces) -> Callable:
    """The compiled sweep of :func:`robustwf.solver.evaluate` for one set of pieces.

    Called as ``sweep(params, order, n_solve_s, x_st, y_st, yaw_st, pitch_st, u_init_sp, dy_p, dz_p,
    w_ct_p, ct_cubic, w_pw_p, ti_s, diameter, ti_range, ws_tab, ct_tab, pitch_grid, pws_grid,
    ct_ratio, dudz_sp, hub_height, shear, xf_st, xm_st, rotor_speed, thrust_speed, ct_out, ai_out,
    ti_out, yaw_eff_out, ti_pre_out)``; it solves every scenario in place (the seven outputs,
    (S, T)), the first ``n_solve_s[s]`` turbines of ``order`` in scenario s.
    Pieces with ``transverse=True`` get the template of :mod:`robustwf.wake.kernel_transverse`.

    Parameters
    ----------
    p
        The formulation's pieces (``formulation.pieces``).
    """
    if p.transverse:
        from robustwf.wake.kernel_transverse import _sweep_transverse

        return _specialise(_sweep_transverse, p)
    return _specialise(_sweep, p)


@lru_cache(maxsize=None)
def make_sample(p: Pieces) -> Callable:
    """The compiled flow sampling of :mod:`robustwf.flowfield` for one set of pieces.

    Called as ``sample(params, x_st, y_st, yaw_st, ct_st, ti_st, yaw_defl_st, ti_defl_st,
    xp_sn, yp_sn, zp_n, u_init_sn, hub_height, diameter, u_out)``; it writes the streamwise
    speed [m/s] at N points per scenario into ``u_out`` (S, N).

    Parameters
    ----------
    p
        The formulation's pieces (``formulation.pieces``).
    """
    return _specialise(_sample, p)
