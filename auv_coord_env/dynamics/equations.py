"""The plant's equations, written once: for numpy arrays and for numba scalars.

Every function here is plain arithmetic (``+ - *``, the builtin ``abs``, no numpy
call, no import), so the same source serves both paths:

* :func:`~.plant.dynamics` (the numpy reference, ``f(t, x, u, params)``) calls
  :func:`derivative` with arrays of shape ``(...)``;
* :mod:`.kernel` registers these functions with numba (``register_jitable``) and
  its compiled step calls them with float scalars, inlined.

This is python-control's ``_rhs`` idea: the fast path wraps the reference instead of
rewriting it beside it.  Both paths evaluate the same IEEE operations in the same
order (numba compiles without ``fastmath``), so they agree to the last bit where
``np.sin``/``np.cos`` and libm's ``sin``/``cos`` agree (x86-64 with glibc: always
so far; ``tests/test_kernel.py`` allows 1e-12).  sin(theta) and cos(theta) are
computed by the caller (``np.sin`` or ``math.sin``) and passed in.

The coefficients ``cf`` are a tuple in the order of :data:`COLUMNS` (numpy: arrays
that broadcast over the batch, :attr:`~.plant.PlantCoefficients.columns`; kernel:
one row of floats of its packed table).  The derived columns (``net``,
``restore_s``, ``restore_c``, ``m_zg``, ``m_xg``, ``minvIJ``) are sub-expressions that
depend on parameters only (:func:`~.plant.PlantCoefficients.columns` computes them
once); the state layout is that of :mod:`.plant` (u, w, q, x, z, theta).

Equations (docs/plant.md): ``M v_dot = F(v_r, theta, delta) + tau_ext``,
``v = (u, w, q)``, ``v_r`` the velocity relative to the water, and the
kinematics (paper eqs. (2) and (8)) on the velocity over ground.
"""

from __future__ import annotations

__all__ = [
    "COLUMNS",
    "accelerations",
    "derivative",
    "forces",
    "rk4_combine",
    "solve",
    "x_rate",
    "z_rate",
]

#: The coefficient columns, in the order :func:`derivative` indexes them.
COLUMNS = (
    "thrust", "X_uu", "X_wq", "X_qq", "net", "mass", "x_g", "z_g",
    "Z_uw", "Z_uq", "Z_uud", "Z_ww", "Z_qq",
    "M_uw", "M_uq", "M_uud", "M_ww", "M_qq",
    "restore_s", "restore_c", "m_zg", "m_xg",
    "rudder_limit", "rudder_rate_limit",
    "minv00", "minv01", "minv02",
    "minv10", "minv11", "minv12",
    "minv20", "minv21", "minv22",
)
(
    C_THRUST, C_X_UU, C_X_WQ, C_X_QQ, C_NET, C_MASS, C_X_G, C_Z_G,
    C_Z_UW, C_Z_UQ, C_Z_UUD, C_Z_WW, C_Z_QQ,
    C_M_UW, C_M_UQ, C_M_UUD, C_M_WW, C_M_QQ,
    C_RESTORE_S, C_RESTORE_C, C_M_ZG, C_M_XG,
    C_RUDDER_LIMIT, C_RUDDER_RATE_LIMIT,
    C_MI00, C_MI01, C_MI02,
    C_MI10, C_MI11, C_MI12,
    C_MI20, C_MI21, C_MI22,
) = range(len(COLUMNS))
N_COLUMNS = len(COLUMNS)


def z_rate(u, w, s, c):
    """Depth rate ``dz/dt = -u sin(theta) + w cos(theta)`` [m/s], paper eqs. (2)/(8).

    ``u, w`` body velocities over ground [m/s], ``s, c`` = sin, cos of the pitch.
    The one definition of eq. (8): the plant's kinematics, the packets a vehicle
    sends (:func:`~.plant.depth_rate`) and the compiled kernels all call it.
    """
    return -u * s + w * c


def x_rate(u, w, s, c):
    """Along-track rate ``dx/dt = u cos(theta) + w sin(theta)`` [m/s], paper eq. (2)."""
    return u * c + w * s


def forces(cf, ur, wr, q, s, c, delta):
    """Generalised force ``(X, Z, M)`` [N, N, N m] without external forces.

    ``ur, wr`` the velocity relative to the water [m/s], ``q`` [rad/s], ``s, c`` sin
    and cos of the pitch, ``delta`` the actual rudder [rad].
    """
    uw = ur * wr
    uq = ur * q
    uu = ur * ur
    m = cf[C_MASS]
    net = cf[C_NET]
    # Surge: thrust, drag, the added-mass Coriolis terms X_wq w q + X_qq q^2
    # (= Z_wdot w q + Z_qdot q^2 for a hull), restoring, rigid-body Coriolis
    # m (w q - x_G q^2) moved to the right-hand side.
    fx = (
        cf[C_THRUST] + cf[C_X_UU] * ur * abs(ur) + cf[C_X_WQ] * wr * q + cf[C_X_QQ] * q * q
        - net * s - m * (wr * q - cf[C_X_G] * q * q)
    )
    # Heave: lumped lift (eq. 7's Z_delta delta is Z_uud u^2 delta), restoring,
    # rigid-body Coriolis m (u q + z_G q^2).
    fz = (
        cf[C_Z_UW] * uw + cf[C_Z_UQ] * uq + cf[C_Z_UUD] * uu * delta
        + cf[C_Z_WW] * wr * abs(wr) + cf[C_Z_QQ] * q * abs(q)
        + net * c + m * (uq + cf[C_Z_G] * q * q)
    )
    # Pitch: lumped moment (incl. the Munk moment), restoring moment g(theta) of
    # eq. (6), rigid-body coupling -m z_G w q - m x_G u q.
    fm = (
        cf[C_M_UW] * uw + cf[C_M_UQ] * uq + cf[C_M_UUD] * uu * delta
        + cf[C_M_WW] * wr * abs(wr) + cf[C_M_QQ] * q * abs(q)
        - cf[C_RESTORE_S] * s
        - cf[C_RESTORE_C] * c
        - cf[C_M_ZG] * wr * q - cf[C_M_XG] * uq
    )
    return fx, fz, fm


def derivative(cf, u, w, q, s, c, delta, ex, ez, em, has_ext, cn, cd, has_cur):
    """State derivative ``(u_dot, w_dot, q_dot, x_dot, z_dot, theta_dot)``.

    Parameters
    ----------
    cf
        Coefficients in :data:`COLUMNS` order.
    u, w, q
        Body velocities over ground [m/s, m/s, rad/s].
    s, c
        sin(theta), cos(theta).
    delta
        Actual rudder [rad].
    ex, ez, em, has_ext
        External body-frame force ``[X, Z, M]`` [N, N, N m], added only where
        ``has_ext`` (adding 0.0 would turn a -0.0 into +0.0).
    cn, cd, has_cur
        Earth-frame water velocity ``[north, down]`` [m/s], used only where
        ``has_cur`` (still water otherwise, bit for bit).

    The forces see the velocity relative to the water ``v_r = v - R(theta)^T v_c``;
    the kinematics the velocity over ground.  For a water velocity held over the
    step, ``v_dot = v_r_dot + d(v_c^b)/dt`` with ``d(v_c^b)/dt = [-q w_c, q u_c]``,
    the body's rotation only (Fossen 2011, sec. 8.3; docs/plant.md).
    """
    # (No variable is reassigned in a branch: numba's IR inliner warns about those.)
    if has_cur:
        # Body-frame water velocity v_c^b = R(theta)^T v_c^n.
        uc = c * cn - s * cd
        wc = s * cn + c * cd
        du, dw, dq = accelerations(cf, u - uc, w - wc, q, s, c, delta, ex, ez, em, has_ext)
        return du - q * wc, dw + q * uc, dq, x_rate(u, w, s, c), z_rate(u, w, s, c), q
    du, dw, dq = accelerations(cf, u, w, q, s, c, delta, ex, ez, em, has_ext)
    return du, dw, dq, x_rate(u, w, s, c), z_rate(u, w, s, c), q


def accelerations(cf, ur, wr, q, s, c, delta, ex, ez, em, has_ext):
    """``M^-1 (F(v_r) + tau_ext)``: ``(u_dot, w_dot, q_dot)`` of the relative velocity
    ``(ur, wr, q)`` (arguments as :func:`derivative`)."""
    fx, fz, fm = forces(cf, ur, wr, q, s, c, delta)
    if has_ext:
        return solve(cf, fx + ex, fz + ez, fm + em)
    return solve(cf, fx, fz, fm)


def solve(cf, fx, fz, fm):
    """``M^-1 [fx, fz, fm]`` with the precomputed inverse mass matrix."""
    return (
        cf[C_MI00] * fx + cf[C_MI01] * fz + cf[C_MI02] * fm,
        cf[C_MI10] * fx + cf[C_MI11] * fz + cf[C_MI12] * fm,
        cf[C_MI20] * fx + cf[C_MI21] * fz + cf[C_MI22] * fm,
    )


def rk4_combine(x, h6, k1, k2, k3, k4):
    """The classical RK4 update ``x + (h/6) (k1 + 2 (k2 + k3) + k4)``, ``h6 = h / 6``."""
    return x + h6 * (k1 + 2.0 * (k2 + k3) + k4)
