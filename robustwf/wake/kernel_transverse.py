"""The sweep template of formulations with transverse velocities (FLORIS's Gauss-Curl hybrid).

:func:`robustwf.wake.kernel.make_sweep` compiles it for pieces with ``transverse=True``; its
signature is that of the plain sweep. Per scenario and for k = 0 .. T-1 (upstream to downstream)
it follows FLORIS 4.7's ``sequential_solver``:

1. the k-th turbine's rotor averages, thrust and induction, as in the plain sweep;
2. the strengths of its vortices (``transverse_source``), from the unweighted cubic mean
   ``u_rotor`` of its rotor points and the mean free stream ``u_inf`` over them;
3. the secondary steering: ``yaw_eff = yaw + added_yaw`` from the rotor mean of the lateral
   velocity ``v`` the turbines upstream induce there and its own vortices' ``steering_velocity``;
4. its own transverse field on its own rotor (``dx = 0``) and the yaw-added ``mixing``, added to
   its TI at every rotor point;
5. its wake on every turbine after it: deflection with ``yaw_eff`` and the TI before mixing,
   deficit with ``yaw`` and the TI after it (point p of the source pairs with point p of the
   target, as FLORIS's per-point TI does), added turbulence as in the plain sweep, and its
   transverse velocities added to ``v, w`` at every rotor point with ``dx >= 0``.
"""

from __future__ import annotations

import types

import numpy as np

from robustwf.wake.kernel import _rotor_means, _weight_sums, ct_lookup

__all__: list[str] = []

#: Placeholder of the pieces in the template; each specialisation binds its own.
pieces = types.ModuleType("robustwf.wake.kernel_transverse.pieces")


def _sweep_transverse(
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
    """Solve every scenario in place, with transverse velocities; arguments as for the plain
    sweep (:func:`robustwf.wake.kernel.make_sweep`).

    Parameters
    ----------
    params, order, n_solve_s, x_st, y_st, yaw_st, pitch_st, u_init_sp, dy_p, dz_p
        As for the plain sweep.
    w_ct_p, ct_cubic, w_pw_p, ti_s, diameter, ti_range
        As for the plain sweep.
    ws_tab, ct_tab, pitch_grid, pws_grid, ct_ratio
        As for the plain sweep.
    dudz_sp, hub_height, shear
        Free-stream ``du/dz`` at the rotor points [1/s], (S, P), hub height [m], shear [-].
    xf_st, xm_st
        Wind-frame x [m] of each rotor as FLORIS rotates it, and as FLORIS takes a source's x,
        the mean of its rotor points' (S, T): they differ by rounding, and the transverse field
        acts where ``xf - xm >= 0`` (on its own rotor too, where the difference is 0 or an ulp).
    rotor_speed, thrust_speed, ct_out, ai_out, ti_out
        Outputs as for the plain sweep; ``ti_out`` is the TI after the yaw-added mixing.
    yaw_eff_out, ti_pre_out
        Outputs: the steered yaw [deg] and the TI before mixing [-] the deflection used.
    """
    n_s, n_t = x_st.shape
    n_p = dy_p.size
    lateral = pieces.ti_lateral_reach * diameter
    wsum_ct, wsum_pw = _weight_sums(w_ct_p, w_pw_p)
    wake = np.empty((n_t, n_p))
    ti = np.empty((n_t, n_p))
    v = np.empty((n_t, n_p))
    w = np.empty((n_t, n_p))
    ti_pre = np.empty(n_p)
    for s in range(n_s):
        prm = pieces.unpack(params[s])
        amb = ti_s[s]
        wake[:, :] = 0.0
        ti[:, :] = amb
        v[:, :] = 0.0
        w[:, :] = 0.0
        u_inf = 0.0
        for p in range(n_p):
            u_inf += u_init_sp[s, p]
        u_inf /= n_p
        n_solve = n_solve_s[s]
        for k in range(n_solve):
            ik = order[s, k]
            acc = 0.0
            acc_ct = 0.0
            acc_un = 0.0
            for p in range(n_p):
                u = u_init_sp[s, p] - pieces.combined_deficit(wake[k, p])
                u3 = u * u * u
                acc += w_pw_p[p] * u3
                acc_ct += w_ct_p[p] * (u3 if ct_cubic else u)
                acc_un += u3
            rs, rs_ct = _rotor_means(acc, acc_ct, wsum_pw, wsum_ct, ct_cubic)
            u_rotor = np.cbrt(acc_un / n_p)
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
            tsrc = pieces.transverse_source(prm, yaw, ct, ai, u_rotor, u_inf, diameter,
                                            hub_height, shear)
            # secondary steering from the upstream v and the own vortices
            v_up = 0.0
            v_top = 0.0
            v_bottom = 0.0
            v_core = 0.0
            for p in range(n_p):
                a, b, c = pieces.steering_velocity(tsrc, dy_p[p], hub_height + dz_p[p],
                                                   hub_height, diameter)
                v_top += a
                v_bottom += b
                v_core += c
                v_up += v[k, p]
            yaw_eff = yaw + pieces.added_yaw(v_up / n_p, v_top / n_p, v_bottom / n_p,
                                             v_core / n_p)
            # yaw-added mixing from the upstream and the own transverse velocities
            v_sum = 0.0
            w_sum = 0.0
            dx_own = xf_st[s, ik] - xm_st[s, ik]  # 0, or -+ an ulp of the mean
            for p in range(n_p):
                ov, ow = pieces.transverse_velocity(tsrc, dx_own, dy_p[p], hub_height + dz_p[p],
                                                    hub_height, diameter, u_inf, dudz_sp[s, p])
                v_sum += v[k, p] + ov
                w_sum += w[k, p] + ow
            d_mix = pieces.mixing(u_rotor, ti[k, 0], v_sum / n_p, w_sum / n_p)
            pre_sum = 0.0
            post_sum = 0.0
            for p in range(n_p):
                ti_pre[p] = ti[k, p]
                ti[k, p] = ti[k, p] + d_mix
                pre_sum += ti_pre[p]
                post_sum += ti[k, p]
            ti_rotor = post_sum / n_p
            ti_out[s, ik] = ti_rotor
            yaw_eff_out[s, ik] = yaw_eff
            ti_pre_out[s, ik] = pre_sum / n_p
            for j in range(k + 1, n_solve):
                ij = order[s, j]
                dx = x_st[s, ij] - x_st[s, ik]
                dyc = y_st[s, ij] - y_st[s, ik]
                dxm = xf_st[s, ij] - xm_st[s, ik]
                if dxm >= 0.0:
                    for p in range(n_p):
                        tv, tw = pieces.transverse_velocity(
                            tsrc, dxm, dyc + dy_p[p], hub_height + dz_p[p], hub_height, diameter,
                            u_inf, dudz_sp[s, p],
                        )
                        v[j, p] += tv
                        w[j, p] += tw
                if dx <= 0.1:
                    continue
                hits = 0
                t_d = ti_pre[0]
                src_d = pieces.source(prm, yaw_eff, ct, t_d, diameter)
                delta = pieces.deflection(prm, src_d, dx, yaw_eff, ct, t_d, diameter)
                t_v = ti[k, 0]
                src = pieces.source(prm, yaw, ct, t_v, diameter)
                for p in range(n_p):
                    if ti_pre[p] != t_d:  # the TI varies over the rotor: recompute
                        t_d = ti_pre[p]
                        src_d = pieces.source(prm, yaw_eff, ct, t_d, diameter)
                        delta = pieces.deflection(prm, src_d, dx, yaw_eff, ct, t_d, diameter)
                    if ti[k, p] != t_v:
                        t_v = ti[k, p]
                        src = pieces.source(prm, yaw, ct, t_v, diameter)
                    dfc = pieces.deficit(prm, src, dx, dyc + dy_p[p] - delta, dz_p[p], yaw, ct,
                                         t_v, diameter)
                    vel = dfc * u_init_sp[s, p]
                    wake[j, p] = pieces.add_deficit(wake[j, p], vel)
                    if vel > pieces.in_wake_deficit:
                        hits += 1
                fraction = pieces.rotor_fraction(src, dx, dyc, delta, yaw, diameter, hits, n_p)
                if fraction > 0.0:
                    d_ti = pieces.added_ti(prm, ai, amb, ti_rotor, dx, diameter, ti_range)
                    if d_ti > 0.0:
                        added = fraction * d_ti
                        for q in range(n_p):
                            if abs(dyc + dy_p[q]) < lateral:
                                ti[j, q] = pieces.combine_ti(ti[j, q], added, amb)
