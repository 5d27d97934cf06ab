"""The grouped SMC / adaptive SMC step (:class:`~.smc.GroupedSlidingModeController`)
compiled with numba: two calls per control step instead of ~100 numpy calls.

What for: the scripted controllers' numpy costs its call overhead, not its arithmetic
(the reproduction: 5 worlds x 3 vehicles, ~240 us a step of which the arithmetic is
well under 1 us), and the controller is most of the reproduction's run time.  The numpy
code in :mod:`.smc` stays the reference and the one place where the laws are argued;
these kernels restate it per vehicle, in the same order of operations, and
``tests/test_control.py`` checks both on random inputs and over whole runs.

* :func:`loop_terms` -- :meth:`~.smc.SlidingModeController.loop_terms`: the depth loop
  (15)-(26), the coordinated pitch error (27)/(30)-(31), the surface (33), xi (48) and
  the regressor Y of (32);
* :func:`grouped_law` -- the rest of :meth:`~.smc.GroupedSlidingModeController.compute`:
  the rudder of (37) (fixed gains) or (64) (adaptive), the sign-corrected adaptation
  (65) with projection, dead zone and anti-windup, and the exact step of the reference
  filter (26).

The adaptation signal of the ``"centralised"`` worlds is computed between the two calls
by the numpy code (it needs every vehicle's surface).  Without numba,
``COMPILED_AVAILABLE`` is False and the controller stays on numpy.
"""

from __future__ import annotations

import math

from ..dynamics.kernel import NUMBA_AVAILABLE

__all__ = ["COMPILED_AVAILABLE", "LOOP_TERMS", "W_PARAMS", "grouped_law", "loop_terms"]

COMPILED_AVAILABLE = NUMBA_AVAILABLE

#: Rows of the ``terms`` array (7, B, N) that :func:`loop_terms` fills.
LOOP_TERMS = ("z_tilde", "theta_f", "theta_d_acc", "e", "e_rate", "s", "xi")
(_ZT, _TF, _TDA, _E, _ER, _S, _XI) = range(len(LOOP_TERMS))

#: Columns of the per-world parameter matrix ``wpar`` (B, P) of :func:`grouped_law`
#: (the flags as 0.0 / 1.0); k1 takes the last five columns.
W_PARAMS = ("lam", "t", "k", "n", "sgn", "phi", "adaptive", "k2", "k3", "n_max",
            "deadzone", "windup", "windup_on", "use_xi", "use_surface", "c_lo", "c_hi",
            "k1_1", "k1_2", "k1_3", "k1_4", "k1_5")
(_LAM, _T, _K, _N, _SGN, _PHI, _ADAPTIVE, _K2, _K3, _NMAX, _DEADZONE, _WINDUP,
 _WINDUP_ON, _USE_XI, _USE_SURFACE, _C_LO, _C_HI, _K1) = range(18)

if NUMBA_AVAILABLE:
    from numba import njit

    from ..dynamics.kernel import clip_scalar as _clip  # np.clip for one float

    @njit(cache=True, inline="always")
    def _sign(v):  # pragma: no cover
        """``np.sign`` for one float (NaN passes through)."""
        if v > 0.0:
            return 1.0
        if v < 0.0:
            return -1.0
        return v  # 0.0, -0.0 or NaN

    @njit(cache=True)
    def loop_terms(u, w, q, z, theta, lw, ld, ldr, weight, depth, depth_rate, pitch,
                   pitch_rate, message, theta_d, theta_d_rate, lam, gains, scale,
                   terms, y):  # pragma: no cover
        """The loop terms of every vehicle of every world, into ``terms`` and ``y``.

        ``u .. theta``, ``lw, ld, ldr`` (the leader's weight, depth and rate),
        ``theta_d, theta_d_rate``: (B, N); ``weight .. pitch_rate``: (B, N, K);
        ``message``: (B, N, K, >= 2); ``lam``: (B,) the worlds' surface slopes;
        ``gains``: (lambda_z, phi_z, omega_theta, sin(max_path_angle));
        ``scale``: the message scale (2,).  ``terms`` (7, B, N) receives
        :data:`LOOP_TERMS`, ``y`` (B, N, 5) the regressor.
        """
        B, N = u.shape
        K = weight.shape[2]
        lz, phi_z, om, mu_max = gains[0], gains[1], gains[2], gains[3]
        lzpz = lz * phi_z
        om2 = om * om
        om_2 = 2.0 * om
        for b in range(B):
            lb = lam[b]
            for i in range(N):
                # (15)-(16): the depth reference over the leader and the slots
                sd = 0.0
                sdr = 0.0
                se = 0.0
                ser = 0.0
                for k in range(K):
                    wk = weight[b, i, k]
                    sd += wk * depth[b, i, k]
                    sdr += wk * depth_rate[b, i, k]
                    se += wk * (pitch[b, i, k] - message[b, i, k, 0] * scale[0])
                    ser += wk * (pitch_rate[b, i, k] - message[b, i, k, 1] * scale[1])
                z_ref = lw[b, i] * ld[b, i] + sd
                z_ref_rate = lw[b, i] * ldr[b, i] + sdr
                zt = z[b, i] - z_ref
                # (23)-(25) and the kinematic inversion (24) with its guard
                rate_cmd = z_ref_rate - lzpz * _clip(zt / phi_z, -1.0, 1.0)
                ub, wb = u[b, i], w[b, i]
                speed = math.hypot(ub, wb)
                if speed < 1e-6:
                    speed = 1e-6
                mu = _clip(rate_cmd / speed, -mu_max, mu_max)
                tf = math.atan2(wb, ub) - math.asin(mu)
                # (26)
                td, tdr = theta_d[b, i], theta_d_rate[b, i]
                tda = om2 * (tf - td) - om_2 * tdr
                # (27)/(30)-(31), (33), (48)
                eps = theta[b, i] - td
                eps_rate = q[b, i] - tdr
                e = eps - se
                e_rate = eps_rate - ser
                terms[_ZT, b, i] = zt
                terms[_TF, b, i] = tf
                terms[_TDA, b, i] = tda
                terms[_E, b, i] = e
                terms[_ER, b, i] = e_rate
                terms[_S, b, i] = e_rate + lb * e
                terms[_XI, b, i] = eps_rate + lb * eps
                # the regressor Y of (32)
                qb, th = q[b, i], theta[b, i]
                y[b, i, 0] = ub * wb
                y[b, i, 1] = qb
                y[b, i, 2] = qb * abs(qb)
                y[b, i, 3] = math.sin(th)
                y[b, i, 4] = math.cos(th)

    @njit(cache=True)
    def grouped_law(terms, y, sigma, wpar, model_a, model_b, om, dt, theta_d,
                    theta_d_rate, a_hat, c_hat, n_hat, rudder):  # pragma: no cover
        """(37)/(64) into ``rudder``, then (65) and the filter (26) advanced in place.

        ``terms``, ``y``: :func:`loop_terms`' output; ``sigma`` (B, N): the adaptation
        signal of the ``"centralised"`` worlds (read only where a world adapts on
        neither xi nor s); ``wpar`` (B, P): :data:`W_PARAMS`; ``model_a`` (5,),
        ``model_b``: the nominal pitch model; ``om``: omega_theta; ``theta_d ..
        n_hat``: the controller state (updated; a fixed-gain world's estimates are
        left as they are).
        """
        B, N = rudder.shape
        sgn_b = math.copysign(1.0, model_b)
        ex = math.exp(-om * dt)
        om2 = om * om
        om_2 = 2.0 * om
        for b in range(B):
            lam, t, kk, nn = wpar[b, _LAM], wpar[b, _T], wpar[b, _K], wpar[b, _N]
            adaptive = wpar[b, _ADAPTIVE] > 0.5
            for i in range(N):
                s = terms[_S, b, i]
                if wpar[b, _SGN] > 0.5:
                    sw = _sign(s)
                else:
                    sw = _clip(s / wpar[b, _PHI], -1.0, 1.0)
                if adaptive:  # (64)
                    ya = 0.0
                    for j in range(5):
                        ya += y[b, i, j] * a_hat[b, i, j]
                    x_br = ((-t * s - (kk + n_hat[b, i]) * sw) - ya + terms[_TDA, b, i]
                            - lam * terms[_ER, b, i])
                    r = c_hat[b, i] * x_br
                else:  # (37)
                    ya = 0.0
                    for j in range(5):
                        ya += y[b, i, j] * model_a[j]
                    x_br = ((-t * s - (kk + nn) * sw) - ya + terms[_TDA, b, i]
                            - lam * terms[_ER, b, i])
                    r = x_br / model_b
                rudder[b, i] = r
                if adaptive:  # (65), sign-corrected, with projection
                    if wpar[b, _USE_XI] > 0.5:
                        sig = terms[_XI, b, i]
                    elif wpar[b, _USE_SURFACE] > 0.5:
                        sig = s
                    else:
                        sig = sigma[b, i]
                    active = abs(s) >= wpar[b, _DEADZONE]
                    if wpar[b, _WINDUP_ON] > 0.5 and not abs(r) <= wpar[b, _WINDUP]:
                        active = False
                    sig = sig * (1.0 if active else 0.0)
                    for j in range(5):
                        a_hat[b, i, j] = a_hat[b, i, j] + dt * wpar[b, _K1 + j] * sig * y[b, i, j]
                    c_new = c_hat[b, i] - dt * wpar[b, _K2] * sgn_b * sig * x_br
                    c_hat[b, i] = _clip(c_new, wpar[b, _C_LO], wpar[b, _C_HI])
                    n_hat[b, i] = _clip(n_hat[b, i] + dt * wpar[b, _K3] * sig * sw, 0.0,
                                        wpar[b, _NMAX])
                # the reference filter's exact step under the held theta_f
                td, tdr = theta_d[b, i], theta_d_rate[b, i]
                target = td + (terms[_TDA, b, i] + om_2 * tdr) / om2
                d = td - target
                c1 = tdr + om * d
                theta_d[b, i] = target + (d + c1 * dt) * ex
                theta_d_rate[b, i] = (c1 - om * (d + c1 * dt)) * ex
