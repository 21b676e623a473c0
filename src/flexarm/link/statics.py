"""Statics of one flexible link: linear theory, Morris's correction factor, exact elastica.

Morris & Madani 1995, §2 (eq. 1-8) and §4.2-4.3.1. Three models of a uniform, inextensible
cantilever clamped at its root, loaded by dead loads acting in one fixed direction (gravity):
a distributed load ``q`` per unit length (self-weight, ``q = rho g``), a tip force ``P`` and a
tip moment ``M``.

* :func:`linear_deflection`: small-deflection beam theory, eq. 1-4 (transverse load component only).
* :func:`corrected_deflection`: Morris's correction factor with ``n`` equal sections, eq. 5-8.
* :func:`elastica_deflection`: the exact large-deflection solution (inextensible elastica,
  shooting on the tip angle).
* :func:`morris_arm_statics`: link 1 of the Morris & Madani arm under gravity (§4.3.1 loads).

Frames and signs (docs/conventions.md): link frame with x along the undeformed link, y in the
arm's plane; angles counter-clockwise; ``direction`` is the unit vector, in the link frame, in
which the dead loads act (default ``(0, -1)``: gravity perpendicular to the link, towards -y).
The holding torque is the torque the joint applies to the link (counter-clockwise positive):
minus the bending moment ``EI theta'(0)`` at the root. See docs/statics.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from flexarm.errors import ModelError, OptionError

__all__ = [
    "LinearDeflection",
    "CorrectedDeflection",
    "ElasticaDeflection",
    "ArmLinkStatics",
    "linear_deflection",
    "corrected_deflection",
    "elastica_deflection",
    "gravity_in_link_frame",
    "morris_arm_statics",
    "morris_eq38_holding_torque",
]

_DOWN = (0.0, -1.0)


# ----------------------------------------------------------------------------- results


@dataclass(frozen=True)
class LinearDeflection:
    """Small-deflection (Euler-Bernoulli) solution, Morris & Madani eq. 1-4.

    Attributes
    ----------
    x : (m,) ndarray
        Stations along the undeformed link (m).
    w : (m,) ndarray
        Transverse deflection w(x) along the link-frame y axis (m).
    slope : (m,) ndarray
        dw/dx (dimensionless; equal to the rotation in linear theory).
    tip : (2,) ndarray
        Tip position in the link frame, ``(l, w(l))`` (m): linear theory moves the tip
        perpendicular to the link.
    tip_deflection : float
        Tip displacement component along the load direction (m, positive with the load).
    tip_shortening : float
        ``l - tip[0]``; always 0 in linear theory (m).
    tip_angle : float
        Tip rotation ``w'(l)`` (rad).
    holding_torque : float
        Torque the joint applies to hold the link, computed on the undeformed geometry (N m).
    """

    x: np.ndarray
    w: np.ndarray
    slope: np.ndarray
    tip: np.ndarray
    tip_deflection: float
    tip_shortening: float
    tip_angle: float
    holding_torque: float


@dataclass(frozen=True)
class CorrectedDeflection:
    """Morris's large-deflection correction of the linear solution, eq. 5-8 (``sections`` = n).

    Attributes
    ----------
    sections : int
        Number n of equal sections.
    nodes : (n+1, 2) ndarray
        Start of each section and the corrected tip, as points ``(a_i, w(a_i))`` on the linear
        deflection curve, link frame (m); ``nodes[-1]`` is the tip under ``tip_rule="curve"``.
    shortening : (n,) ndarray
        Horizontal shortening ``w_i`` contributed by each section (eq. 7) (m).
    tip : (2,) ndarray
        Corrected tip position ``(x_e, y_e)`` in the link frame (m), eq. 5 or eq. 8.
    tip_deflection : float
        Tip displacement component along the load direction (m, positive with the load).
    tip_shortening : float
        ``s = l - x_e`` (eq. 6) (m).
    tip_angle : float
        ``arctan w'(x_e)``, the tangent angle of the linear curve at the corrected tip (rad).
    tip_rule : str
        ``"curve"`` (eq. 5: ``y_e = w(x_e)``) or ``"eq8"`` (eq. 8 as printed).
    """

    sections: int
    nodes: np.ndarray
    shortening: np.ndarray
    tip: np.ndarray
    tip_deflection: float
    tip_shortening: float
    tip_angle: float
    tip_rule: str


@dataclass(frozen=True)
class ElasticaDeflection:
    """Exact large-deflection solution of the inextensible elastica.

    Attributes
    ----------
    s : (m,) ndarray
        Arc length from the root, 0..l (m).
    x, y : (m,) ndarray
        Deflected centre line in the link frame (m).
    angle : (m,) ndarray
        Tangent angle theta(s) from the link-frame x axis (rad).
    tip : (2,) ndarray
        Tip position ``(x(l), y(l))`` in the link frame (m).
    tip_deflection : float
        Tip displacement component along the load direction (m, positive with the load);
        Bisshopp & Drucker's ``w`` for a load perpendicular to the link.
    tip_shortening : float
        ``l - x(l)``: shortening of the projection on the undeformed link direction (m);
        Bisshopp & Drucker's ``u``.
    tip_angle : float
        theta(l) (rad).
    holding_torque : float
        Torque the joint applies to hold the link, on the deflected geometry (N m):
        ``-EI theta'(0)``.
    root_curvature : float
        theta'(0) (1/m).
    newton_iterations : int
        Newton iterations used in all continuation steps.
    """

    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    angle: np.ndarray
    tip: np.ndarray
    tip_deflection: float
    tip_shortening: float
    tip_angle: float
    holding_torque: float
    root_curvature: float
    newton_iterations: int


@dataclass(frozen=True)
class ArmLinkStatics:
    """Static equilibrium of link 1 of the Morris & Madani arm under gravity (§4.2, §4.3.1).

    Attributes
    ----------
    tip : (2,) ndarray
        Link-1 tip in the world frame, joint 1 at the origin, gravity along -y (m).
    tip_angle : float
        Absolute tangent angle of link 1 at its tip (rad).
    holding_torque : float
        Joint-1 torque holding the arm against gravity, on the deflected geometry (N m).
    holding_torque_rigid : float
        The same for rigid, undeformed links (N m).
    tip_mass : float
        Mass treated as lumped at the link-1 tip (kg): motor, plus next link and payload
        when ``next_link="lumped"`` (Morris & Madani's m_l of eq. 47, 51).
    link1 : LinearDeflection | CorrectedDeflection | ElasticaDeflection
        The link-1 solution in its own frame.
    link2 : ElasticaDeflection | None
        The link-2 solution in its own frame (``next_link="elastic"`` only).
    """

    tip: np.ndarray
    tip_angle: float
    holding_torque: float
    holding_torque_rigid: float
    tip_mass: float
    link1: LinearDeflection | CorrectedDeflection | ElasticaDeflection
    link2: ElasticaDeflection | None


# ----------------------------------------------------------------------------- input checks


def _positive(name: str, value: object) -> float:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise OptionError(name, value, "expected a finite number > 0") from None
    if not (math.isfinite(v) and v > 0.0):
        raise OptionError(name, value, "expected a finite number > 0")
    return v


def _nonnegative(name: str, value: object) -> float:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise OptionError(name, value, "expected a finite number >= 0") from None
    if not (math.isfinite(v) and v >= 0.0):
        raise OptionError(name, value, "expected a finite number >= 0")
    return v


def _finite(name: str, value: object) -> float:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise OptionError(name, value, "expected a finite number") from None
    if not math.isfinite(v):
        raise OptionError(name, value, "expected a finite number")
    return v


def _count(name: str, value: object, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or int(value) < low:
        raise OptionError(name, value, f"expected an integer >= {low}")
    return int(value)


def _unit(name: str, value: object) -> np.ndarray:
    try:
        d = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise OptionError(name, value, "expected a finite nonzero 2-vector") from None
    if d.shape != (2,) or not np.all(np.isfinite(d)) or float(np.hypot(*d)) == 0.0:
        raise OptionError(name, value, "expected a finite nonzero 2-vector")
    return d / float(np.hypot(*d))


def _common(length, EI, q, P, M, direction):
    return (
        _positive("length", length),
        _positive("EI", EI),
        _finite("q", q),
        _finite("P", P),
        _finite("M", M),
        _unit("direction", direction),
    )


def gravity_in_link_frame(gravity, link_angle: float) -> tuple[np.ndarray, float]:
    """Gravity seen from a link at an absolute angle: unit direction and magnitude.

    Parameters
    ----------
    gravity : (2,) array_like
        Gravity vector (gx, gy) in the arm's plane, world frame (m/s^2), e.g. ``ArmSpec.gravity``.
    link_angle : float
        Absolute angle of the link's undeformed x axis from the world x axis (rad).

    Returns
    -------
    direction : (2,) ndarray
        Unit vector of gravity in the link frame, ``R(-link_angle) g / |g|``.
    g : float
        ``|g|`` (m/s^2). A zero gravity vector returns direction ``(0, -1)`` and ``g = 0``.
    """
    gv = np.asarray(gravity, dtype=float)
    if gv.shape != (2,) or not np.all(np.isfinite(gv)):
        raise OptionError("gravity", gravity, "expected a finite 2-vector (gx, gy) in m/s^2")
    a = _finite("link_angle", link_angle)
    g = float(np.hypot(*gv))
    if g == 0.0:
        return np.array(_DOWN), 0.0
    c, s = math.cos(a), math.sin(a)
    d = np.array([c * gv[0] + s * gv[1], -s * gv[0] + c * gv[1]]) / g
    return d, g


# ----------------------------------------------------------------------------- linear theory


def _linear_w(x, l, EI, qt, Pt, M):
    """Transverse deflection and slope, eq. 1-3 generalised (x may be an array)."""
    w = (qt * (l * l * x**2 / 4 - l * x**3 / 6 + x**4 / 24) + Pt * (l * x**2 / 2 - x**3 / 6)
         + M * x**2 / 2) / EI
    dw = (qt * (l * l * x / 2 - l * x**2 / 2 + x**3 / 6) + Pt * (l * x - x**2 / 2) + M * x) / EI
    return w, dw


def linear_deflection(length, EI, *, q=0.0, P=0.0, M=0.0, direction=_DOWN, x=None,
                      samples: int = 101) -> LinearDeflection:
    """Slope and deflection of a uniform cantilever in linear theory (Morris & Madani eq. 1-4).

    Only the transverse components ``q_t = q d_y`` and ``P_t = P d_y`` of the loads bend the link
    (the axial components only stretch it, neglected). With ``d = (0, -1)``, ``q = m g / l`` and
    ``P = m_t g`` this is eq. 3 (eq. 1 + eq. 2); at ``x = l`` it is eq. 4:

        w(x)  = [q_t (l^2 x^2/4 - l x^3/6 + x^4/24) + P_t (l x^2/2 - x^3/6) + M x^2/2] / EI
        w(l)  = q_t l^4/(8 EI) + P_t l^3/(3 EI) + M l^2/(2 EI)
        w'(l) = q_t l^3/(6 EI) + P_t l^2/(2 EI) + M l/EI

    Parameters
    ----------
    length : float
        Link length l (m), > 0.
    EI : float
        Flexural stiffness (N m^2), > 0.
    q : float
        Distributed load per unit length along ``direction`` (N/m); self-weight ``rho g``.
    P : float
        Tip force along ``direction`` (N).
    M : float
        Tip moment, counter-clockwise positive (N m).
    direction : (2,) array_like
        Direction of ``q`` and ``P`` in the link frame (normalised here); default (0, -1).
    x : (m,) array_like, optional
        Stations (m), each in [0, l]. Default: ``samples`` equally spaced stations.
    samples : int
        Number of stations when ``x`` is not given (>= 2).

    Returns
    -------
    LinearDeflection
    """
    l, EI, q, P, M, d = _common(length, EI, q, P, M, direction)
    if x is None:
        xs = np.linspace(0.0, l, _count("samples", samples, 2))
    else:
        xs = np.atleast_1d(np.asarray(x, dtype=float))
        if not np.all(np.isfinite(xs)) or np.any(xs < 0.0) or np.any(xs > l * (1 + 1e-12)):
            raise OptionError("x", x, f"expected stations within [0, {l:g}] m")
    qt, Pt = q * d[1], P * d[1]
    w, dw = _linear_w(xs, l, EI, qt, Pt, M)
    wl, dwl = _linear_w(l, l, EI, qt, Pt, M)
    tip = np.array([l, wl])
    return LinearDeflection(
        x=xs, w=w, slope=dw, tip=tip,
        tip_deflection=float(wl * d[1]),
        tip_shortening=0.0,
        tip_angle=float(dwl),
        holding_torque=float(-(qt * l * l / 2 + Pt * l + M)),
    )


# ----------------------------------------------------------------------------- correction factor


def corrected_deflection(length, EI, *, sections: int, q=0.0, P=0.0, M=0.0, direction=_DOWN,
                         tip_rule: str = "curve") -> CorrectedDeflection:
    """Morris's large-deflection correction factor with n equal sections (eq. 5-8).

    The linear curve ``y = w(x)`` (eq. 3) is longer than the link; the correction walks along it
    in n sections of horizontal width ``h = l/n``, each shortened to the length h along its chord.
    Starting at ``a_0 = 0``, section i spans ``[a_{i-1}, a_{i-1} + h]`` on the curve and

        L_i = sqrt((w(a_{i-1} + h) - w(a_{i-1}))^2 + h^2)           (eq. 7)
        v_i = L_i - h,   w_i = v_i h / L_i,   a_i = a_{i-1} + h - w_i  (eq. 7)
        s   = sum_i w_i,  x_e = l - s,  y_e = w(x_e)                  (eq. 5, 6)

    (eq. 7 written for the last section: ``a_{n-1} = (n-1) l/n - s_{n-1}``). As n grows, x_e tends
    to the abscissa at which the arc length of the linear curve equals l; it does not tend to the
    exact elastica (see docs/statics.md). ``tip_rule="eq8"`` uses eq. 8 as printed instead of
    eq. 5 for the tip deflection: ``y_e = (h / L_n) w(l - s_{n-1})``.

    Parameters
    ----------
    length, EI, q, P, M, direction
        As in :func:`linear_deflection`.
    sections : int
        Number n of equal sections, >= 1 (the paper's simulation uses 6).
    tip_rule : {"curve", "eq8"}
        Which of eq. 5 / eq. 8 gives the corrected tip deflection.

    Returns
    -------
    CorrectedDeflection
    """
    l, EI, q, P, M, d = _common(length, EI, q, P, M, direction)
    n = _count("sections", sections, 1)
    if tip_rule not in ("curve", "eq8"):
        raise OptionError("tip_rule", tip_rule, "expected 'curve' or 'eq8'")
    qt, Pt = q * d[1], P * d[1]
    h = l / n
    a = np.empty(n + 1)
    a[0] = 0.0
    short = np.empty(n)
    L_last = h
    for i in range(n):
        w0, _ = _linear_w(a[i], l, EI, qt, Pt, M)
        w1, _ = _linear_w(a[i] + h, l, EI, qt, Pt, M)
        L = math.hypot(h, w1 - w0)
        short[i] = (L - h) * h / L
        a[i + 1] = a[i] + h - short[i]
        L_last = L
    xe = float(a[-1])
    ya, _ = _linear_w(a, l, EI, qt, Pt, M)
    if tip_rule == "curve":
        ye = float(ya[-1])
    else:
        w_end, _ = _linear_w(a[-2] + h, l, EI, qt, Pt, M)
        ye = float(h / L_last * w_end)
    _, dwe = _linear_w(xe, l, EI, qt, Pt, M)
    tip = np.array([xe, ye])
    return CorrectedDeflection(
        sections=n,
        nodes=np.column_stack([a, ya]),
        shortening=short,
        tip=tip,
        tip_deflection=float((tip - (l, 0.0)) @ d),
        tip_shortening=float(l - xe),
        tip_angle=float(math.atan(dwe)),
        tip_rule=tip_rule,
    )


# ----------------------------------------------------------------------------- exact elastica


def _rhs(s, y, a, b, dx, dy):
    # y = (theta, kappa, X, Y, dtheta, dkappa) in units of l; d()/d theta_tip in the last two.
    th, ka, _, _, dth, _ = y
    load = a + b * (1.0 - s)
    c, sn = math.cos(th), math.sin(th)
    return (ka, -load * (c * dy - sn * dx), c, sn, y[5], load * (sn * dy + c * dx) * dth)


def _shoot(theta_tip, a, b, c, d, rtol, s_eval=None):
    """Integrate from the tip (s = 1) to the root (s = 0) for a guessed tip angle."""
    sol = solve_ivp(_rhs, (1.0, 0.0), (theta_tip, c, 0.0, 0.0, 1.0, 0.0), method="DOP853",
                    rtol=rtol, atol=rtol * 1e-2, args=(a, b, d[0], d[1]), t_eval=s_eval)
    if not sol.success:  # pragma: no cover - DOP853 on a smooth bounded field
        raise ModelError(f"elastica integration failed: {sol.message}")
    return sol


def elastica_deflection(length, EI, *, q=0.0, P=0.0, M=0.0, direction=_DOWN, samples: int = 101,
                        rtol: float = 1e-12) -> ElasticaDeflection:
    """Exact large deflection of an inextensible cantilever under dead loads (elastica).

    With arc length s, tangent angle theta(s) and the loads ``q`` (per unit arc length), ``P``
    (tip) along the fixed unit vector d and the tip moment M, the internal force is
    ``n(s) = (P + q (l - s)) d`` and the bending moment ``m = EI theta'`` satisfies
    ``m' = -t x n`` (t the unit tangent), i.e.

        EI theta'' = -(P + q (l - s)) (d_y cos theta - d_x sin theta)
        theta(0) = 0,   EI theta'(l) = M,   x' = cos theta,   y' = sin theta.

    Solved by shooting on the tip angle: integrate from the tip to the root (DOP853,
    relative tolerance ``rtol``) with the variational equations, Newton on theta(0) = 0, and
    continuation in the load from zero so that the branch connected to the unloaded link is
    followed. The root-end Jacobi field must stay positive (stability); past a buckling or
    limit point (a link pointing up into the load) a :class:`ModelError` is raised.

    Parameters
    ----------
    length, EI, q, P, M, direction
        As in :func:`linear_deflection`; here the axial components act too.
    samples : int
        Number of points of the sampled shape (>= 2), equally spaced in arc length.
    rtol : float
        Integration tolerance; the default gives tip positions to about 1e-10 relative.

    Returns
    -------
    ElasticaDeflection
    """
    l, EI, q, P, M, d = _common(length, EI, q, P, M, direction)
    m = _count("samples", samples, 2)
    rtol = _positive("rtol", rtol)
    a, b, c = P * l * l / EI, q * l**3 / EI, M * l / EI  # dimensionless loads
    # linear-theory tip angle per unit load factor (predictor) and a load measure for the steps
    lin_tip = d[1] * (b / 6 + a / 2) + c
    measure = abs(a) + abs(b) / 2 + abs(c)
    steps = max(1, math.ceil(measure / 0.5))
    lam_prev, th_prev, slope_prev = 0.0, 0.0, lin_tip
    lam, dlam = 0.0, 1.0 / steps
    iterations = 0
    tol = max(1e-14, 10.0 * rtol)  # Newton tolerance on the tip angle (rad)
    while lam < 1.0:
        target = min(1.0, lam + dlam)
        th = th_prev + slope_prev * (target - lam_prev)
        ok = False
        for _ in range(40):
            sol = _shoot(th, target * a, target * b, target * c, d, rtol)
            r, jac = sol.y[0, -1], sol.y[4, -1]
            iterations += 1
            if not (jac > 0.0):
                break
            step = -r / jac
            step = max(-0.5, min(0.5, step))
            th += step
            if abs(step) < tol * (1.0 + abs(th)):
                ok = True
                break
        if not ok:
            if jac <= 0.0 and dlam < 1e-3:
                raise ModelError(
                    f"elastica: no stable equilibrium connected to the unloaded link at "
                    f"{target:.3g} x the load (buckling or limit point)")
            if dlam < 1e-6:
                raise ModelError("elastica: Newton iteration did not converge")
            dlam /= 4.0
            continue
        slope_prev = (th - th_prev) / (target - lam_prev)
        lam_prev, th_prev, lam = target, th, target
        dlam = min(1.0 / steps, 2 * dlam)
    s_eval = np.linspace(1.0, 0.0, m)
    sol = _shoot(th_prev, a, b, c, d, rtol, s_eval=s_eval)
    if not sol.y[4, -1] > 0.0:
        raise ModelError("elastica: the equilibrium found is unstable (buckling)")
    y = sol.y[:, ::-1]
    X, Y = (y[2] - y[2, 0]) * l, (y[3] - y[3, 0]) * l
    tip = np.array([X[-1], Y[-1]])
    kappa0 = y[1, 0] / l
    return ElasticaDeflection(
        s=np.linspace(0.0, l, m), x=X, y=Y, angle=y[0].copy(),
        tip=tip,
        tip_deflection=float((tip - (l, 0.0)) @ d),
        tip_shortening=float(l - tip[0]),
        tip_angle=float(th_prev),
        holding_torque=float(-EI * kappa0),
        root_curvature=float(kappa0),
        newton_iterations=iterations,
    )


# ----------------------------------------------------------------------------- the Morris arm


def morris_eq38_holding_torque(length, *, link_mass=0.4, motor_mass=0.2, next_link_mass=0.4,
                               payload_mass=0.2, g=9.81, theta1=0.0, theta2=0.0) -> float:
    """Joint-1 gravity term c_1 of Morris & Madani eq. 38 (rigid two-link arm), as printed.

    ``c_1 = g l [m1 (m1 + mm)/(2 m1 + mm) cos th1 + m2 (m2 + mt)/(2 m2 + mt) cos(th1 + th2)
    + (m2 + mt) cos th1]`` (both links of length l; ``m_4`` of the print read as ``m_t``).
    Returned for comparison with the paper's 4.8 N m; it is not the physical gravity torque of a
    uniform rigid arm, ``g l [(m1/2 + mm + m2 + mt) cos th1 + (m2/2 + mt) cos(th1 + th2)]``.

    Returns
    -------
    float
        c_1 (N m).
    """
    l = _positive("length", length)
    m1, mm = _positive("link_mass", link_mass), _nonnegative("motor_mass", motor_mass)
    m2, mt = _positive("next_link_mass", next_link_mass), _nonnegative("payload_mass", payload_mass)
    g = _nonnegative("g", g)
    t1, t2 = _finite("theta1", theta1), _finite("theta2", theta2)
    return g * l * (m1 * (m1 + mm) / (2 * m1 + mm) * math.cos(t1)
                    + m2 * (m2 + mt) / (2 * m2 + mt) * math.cos(t1 + t2)
                    + (m2 + mt) * math.cos(t1))


def _rot(angle: float, v: np.ndarray) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def morris_arm_statics(length, EI, *, link_mass=0.4, motor_mass=0.2, next_link_mass=0.4,
                       payload_mass=0.2, g=9.81, theta1=0.0, next_link: str = "lumped",
                       method: str = "exact", sections: int = 6, length2=None,
                       EI2=None) -> ArmLinkStatics:
    """Link-1 tip and joint-1 holding torque of the Morris & Madani arm under gravity.

    Gravity is ``(0, -g)``; link 1's root frame is at ``theta1`` above the horizontal (the paper's
    §4.4 start: ``theta1 = 0``, link 2 aligned with the tangent at link 1's tip). Loads on link 1:

    * ``next_link="lumped"`` (§4.2 eq. 40, §4.3.1 eq. 47/51): its self-weight ``m1 g / l`` and a
      tip mass ``m_l = mm + m2 + mt``.
    * ``next_link="elastic"``: the tip mass ``mm`` plus the root reaction of link 2 (force
      ``(m2 + mt) g`` and the moment of its weight), link 2 solved as an elastica clamped along
      link 1's tip tangent (fixed point on link 1's tip angle).

    Parameters
    ----------
    length, EI : float
        Link length (m) and flexural stiffness (N m^2) of link 1 (and of link 2 unless
        ``length2``/``EI2`` are given: the paper uses the same l and EI for both).
    link_mass, motor_mass, next_link_mass, payload_mass : float
        m1, mm (motor of joint 2 at link 1's tip), m2, mt (kg). Defaults: §4.3.1.
    g : float
        Gravity (m/s^2).
    theta1 : float
        Joint-1 angle of link 1's root frame above the horizontal (rad).
    next_link : {"lumped", "elastic"}
    method : {"exact", "corrected", "linear"}
        Link-1 model with lumped loads: elastica, Morris's correction (``sections``), or linear.
        The holding torque is always taken from the exact elastica on the same loads.
    sections : int
        n for ``method="corrected"``.

    Returns
    -------
    ArmLinkStatics
    """
    l, EI = _positive("length", length), _positive("EI", EI)
    l2 = l if length2 is None else _positive("length2", length2)
    EI2 = EI if EI2 is None else _positive("EI2", EI2)
    m1 = _positive("link_mass", link_mass)
    mm = _nonnegative("motor_mass", motor_mass)
    m2 = _nonnegative("next_link_mass", next_link_mass)
    mt = _nonnegative("payload_mass", payload_mass)
    g = _nonnegative("g", g)
    th1 = _finite("theta1", theta1)
    if next_link not in ("lumped", "elastic"):
        raise OptionError("next_link", next_link, "expected 'lumped' or 'elastic'")
    if method not in ("exact", "corrected", "linear"):
        raise OptionError("method", method, "expected 'exact', 'corrected' or 'linear'")
    d1, _ = gravity_in_link_frame((0.0, -g if g > 0 else -1.0), th1)
    q1 = m1 * g / l
    rigid = g * math.cos(th1) * l * (m1 / 2 + mm + m2 + mt)
    if next_link == "lumped":
        ml = mm + m2 + mt
        exact = elastica_deflection(l, EI, q=q1, P=ml * g, direction=d1)
        if method == "exact":
            sol = exact
        elif method == "corrected":
            sol = corrected_deflection(l, EI, q=q1, P=ml * g, direction=d1, sections=sections)
        else:
            sol = linear_deflection(l, EI, q=q1, P=ml * g, direction=d1)
        tip_angle = th1 + sol.tip_angle
        return ArmLinkStatics(tip=_rot(th1, sol.tip), tip_angle=tip_angle,
                              holding_torque=exact.holding_torque, holding_torque_rigid=rigid,
                              tip_mass=ml, link1=sol, link2=None)
    if method != "exact":
        raise OptionError("method", method, "expected 'exact' with next_link='elastic'")
    rigid = g * math.cos(th1) * (l * (m1 / 2 + mm + m2 + mt) + l2 * (m2 / 2 + mt))
    phi2 = th1  # absolute angle of link 2's root frame (= link-1 tip tangent)
    for _ in range(100):
        d2, _ = gravity_in_link_frame((0.0, -g if g > 0 else -1.0), phi2)
        link2 = elastica_deflection(l2, EI2, q=m2 * g / l2, P=mt * g, direction=d2)
        # link 2's root reaction on link 1's tip: its weight and minus its holding torque
        sol = elastica_deflection(l, EI, q=q1, P=(mm + m2 + mt) * g, M=-link2.holding_torque,
                                  direction=d1)
        new = th1 + sol.tip_angle
        if abs(new - phi2) < 1e-12:
            phi2 = new
            break
        phi2 = new
    else:  # pragma: no cover
        raise ModelError("arm statics: the link-1/link-2 fixed point did not converge")
    return ArmLinkStatics(tip=_rot(th1, sol.tip), tip_angle=phi2,
                          holding_torque=sol.holding_torque, holding_torque_rigid=rigid,
                          tip_mass=mm, link1=sol, link2=link2)
