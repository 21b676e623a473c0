"""Forward kinematics of the flexible chain: points along the links, link tips, the end effector,
their velocities and Jacobians (Damaren 1998 eq. 16-19), the mu-tip (eq. 3) and root strains.

Links are numbered from 0 in this API (``link=0`` is the first link); coordinate names stay
'theta1', 'q1.1' (docs/conventions.md). Every function takes the full q (and v) of the model. The
kinematics is exact (no linearisation in q_e): point ``x`` of link i sits at
``p_i + R(phi_i) (x + u(x), w(x))`` with ``u = -1/2 q^T S(x) q`` when the model has geometric
stiffening (else ``u = 0``), and its tangent angle is ``phi_i + w'(x)`` (linear in q, like the tip
rotation ``alpha_i``). ``deflected=False`` evaluates the undeformed arm (q_e = 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexarm.link.beam import foreshortening_matrix
from flexarm.errors import ModelError
from flexarm.engine.inputs import vector
from flexarm.engine.model import Model

__all__ = [
    "in_world",
    "Frames",
    "link_frames",
    "point_position",
    "base_point_position",
    "base_point_jacobian",
    "chain_polylines",
    "tip_deflections",
    "point_angle",
    "point_velocity",
    "point_jacobian",
    "tip_positions",
    "end_effector",
    "end_effector_angle",
    "end_effector_velocity",
    "end_effector_jacobians",
    "mu_tip_position",
    "mu_tip_rate",
    "root_curvature",
    "root_curvatures",
    "root_strain",
    "section_y_max",
]


@dataclass(frozen=True)
class Frames:
    """Link frames at one configuration (world coordinates, links 0..n-1).

    origins (n, 2): joint positions p_i; angles (n,): absolute link angles phi_i;
    tips (n, 2): link tip positions p_{i+1}; tip_angles (n,): phi_i + alpha_i;
    tip_vectors (n, 2): d_i in the link frame; alphas (n,): tip rotations alpha_i.
    """

    origins: np.ndarray
    angles: np.ndarray
    tips: np.ndarray
    tip_angles: np.ndarray
    tip_vectors: np.ndarray
    alphas: np.ndarray


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------
def _q(model: Model, q, name: str = "q") -> np.ndarray:
    return vector(model, q, name)


def _undeformed(model: Model, q: np.ndarray) -> np.ndarray:
    out = q.copy()
    out[model.n_links:] = 0.0
    return out


def _link_index(model: Model, link) -> int:
    if isinstance(link, bool) or not isinstance(link, (int, np.integer)) or not 0 <= link < model.n_links:
        raise ModelError(f"link={link!r}: expected a link index 0..{model.n_links - 1} (0-based)")
    return int(link)


def _stations(model: Model, link: int, x) -> np.ndarray:
    return _checked_stations(float(model.spec.links[link].length), f"link {link}", x)


def _checked_stations(length: float, body: str, x) -> np.ndarray:
    """Stations x as a flat array within [0, length] (round-off clipped), else ModelError."""
    xs = np.atleast_1d(np.asarray(x, dtype=float)).ravel()
    if not np.all(np.isfinite(xs)) or np.any(xs < -1e-12 * length) or np.any(xs > length * (1 + 1e-12)):
        raise ModelError(f"{body}: station x = {np.asarray(x)!r}: expected 0 <= x <= {length:g} m")
    return np.clip(xs, 0.0, length)


def _base_stations(model: Model, x) -> np.ndarray:
    """Stations x of the flexible base (model.bodies[0]), or ModelError for an arm without one."""
    if model.spec.base is None:
        raise ModelError("base: the arm has no flexible [base]")
    return _checked_stations(float(model.bodies[0].length), "base", x)


def _pieces(model: Model, link: int, x) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """Stations x (0 <= x <= l) of ``link`` cut by its segments: (body, which stations, their x
    in that segment's frame) for each segment that holds some (one piece for an uncut link)."""
    xs = _stations(model, link, x)
    group = model.link_bodies[link]
    if len(group) == 1:
        return [(group[0], np.arange(xs.size), xs)]
    h = model.bodies[group[0]].length
    k = np.minimum((xs / h).astype(int), len(group) - 1)
    return [(group[j], np.flatnonzero(k == j), np.clip(xs[k == j] - j * h, 0.0, h))
            for j in range(len(group)) if np.any(k == j)]


def _qe(model: Model, q: np.ndarray, b: int) -> np.ndarray:
    body = model.bodies[b]
    return q[body.q_offset:body.q_offset + body.n_modes]


def _body(model: Model, link: int) -> int:
    """Index in model.bodies of link ``link``'s (first) segment (0-based)."""
    return model.link_bodies[link][0]


def _rot(phi: float) -> np.ndarray:
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, -s], [s, c]])


def _tip_local(model: Model, q: np.ndarray, b: int) -> tuple[np.ndarray, float, np.ndarray]:
    """d_b (body frame), alpha_b and dd/dq (2, n) of body b."""
    body = model.bodies[b]
    mi = body.integrals
    qe = _qe(model, q, b)
    length = body.length
    n = qe.size
    if n == 0:
        return np.array([length, 0.0]), 0.0, np.zeros((2, 0))
    Sq = mi.S_tip @ qe if model.geometric_stiffening else np.zeros(n)
    d = np.array([length - 0.5 * qe @ Sq, mi.phi_tip @ qe])
    return d, float(mi.dphi_tip @ qe), np.vstack([-Sq, mi.phi_tip])


def _frames(model: Model, q: np.ndarray) -> tuple[Frames, np.ndarray]:
    """Frames of every body (the base first) and the mounting angle of each (the previous tip
    angle: the direction of a prismatic joint's slide is (cos, sin) of it)."""
    nb = len(model.bodies)
    origins = np.zeros((nb, 2))
    tips = np.zeros((nb, 2))
    angles = np.zeros(nb)
    tip_angles = np.zeros(nb)
    dvec = np.zeros((nb, 2))
    alphas = np.zeros(nb)
    mounts = np.zeros(nb)
    p = np.zeros(2)
    prev = 0.0
    for b, body in enumerate(model.bodies):
        mounts[b] = prev
        phi = prev + body.joint_angle + (q[body.joint] if body.kind == "revolute" else 0.0)
        if body.kind == "prismatic":
            p = p + q[body.joint] * np.array([np.cos(prev), np.sin(prev)])
        d, alpha, _ = _tip_local(model, q, b)
        origins[b], angles[b] = p, phi
        p = p + _rot(phi) @ d
        tips[b], tip_angles[b], dvec[b], alphas[b] = p, phi + alpha, d, alpha
        prev = phi + alpha
    return Frames(origins, angles, tips, tip_angles, dvec, alphas), mounts


def _link_rows(model: Model, fr: Frames) -> Frames:
    """The frames of the links only (without the flexible base): a segmented link from its
    first segment's origin to its last segment's tip, its tip vector and rotation relative to
    the first segment's frame."""
    first = np.array([group[0] for group in model.link_bodies])
    last = np.array([group[-1] for group in model.link_bodies])
    tip_vectors = fr.tip_vectors[first].copy()
    alphas = fr.alphas[first].copy()
    for i, group in enumerate(model.link_bodies):
        if len(group) > 1:
            tip_vectors[i] = _rot(-fr.angles[first[i]]) @ (fr.tips[last[i]] - fr.origins[first[i]])
            alphas[i] = fr.tip_angles[last[i]] - fr.angles[first[i]]
    return Frames(fr.origins[first], fr.angles[first], fr.tips[last], fr.tip_angles[last],
                  tip_vectors, alphas)


def _local_points(model: Model, q: np.ndarray, b: int, xs: np.ndarray):
    """r(x) (m, 2) in body frame, w'(x) (m,), and dr/dq_e (m, 2, n)."""
    qe = _qe(model, q, b)
    n = qe.size
    if n == 0:
        return np.stack([xs, np.zeros_like(xs)], axis=-1), np.zeros_like(xs), np.zeros((xs.size, 2, 0))
    basis = model.bodies[b].basis
    phi = basis.shapes(xs)                   # (n, m)
    dphi = basis.shapes(xs, 1)
    w = qe @ phi
    if model.geometric_stiffening:
        S = foreshortening_matrix(basis, xs)  # (m, n, n)
        Sq = S @ qe                           # (m, n)
        u = -0.5 * Sq @ qe
    else:
        Sq = np.zeros((xs.size, n))
        u = np.zeros_like(xs)
    r = np.stack([xs + u, w], axis=-1)
    dr = np.stack([-Sq, phi.T], axis=1)       # (m, 2, n)
    return r, qe @ dphi, dr


# --------------------------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------------------------
def link_frames(model: Model, q, deflected: bool = True) -> Frames:
    """Joint positions, link angles, tip positions and tip angles of every link (a flexible
    base's own frame is not listed: link 1's origin is the base's tip)."""
    q = _q(model, q)
    return _link_rows(model, _frames(model, q if deflected else _undeformed(model, q))[0])


def tip_positions(model: Model, q, deflected: bool = True, base=None) -> np.ndarray:
    """World positions of all link tips, shape (n_links, 2) (the last row is the end effector);
    on a moving base, ``base`` (a :class:`flexarm.engine.base_motion.BaseState`) places them."""
    return in_world(link_frames(model, q, deflected).tips, base)


def in_world(points, base=None) -> np.ndarray:
    """Points (..., 2) of the base frame in the world: ``P + R(angle) p`` for the base pose
    ``base.position = (P_x, P_y, angle)``; unchanged (a copy) for base None (a fixed base)."""
    points = np.array(points, dtype=float)
    if base is None:
        return points
    x, y, angle = np.asarray(base.position, dtype=float)
    return np.array([x, y]) + points @ _rot(angle).T


def point_position(model: Model, q, link: int, x, deflected: bool = True) -> np.ndarray:
    """World position of station x (scalar or array, 0 <= x <= l) of ``link`` (0-based):
    shape (2,) for scalar x, (len(x), 2) otherwise."""
    q = _q(model, q)
    pieces = _pieces(model, _link_index(model, link), x)
    q = q if deflected else _undeformed(model, q)
    fr = _frames(model, q)[0]
    out = np.zeros((sum(idx.size for _, idx, _ in pieces), 2))
    for b, idx, xs in pieces:
        r, _, _ = _local_points(model, q, b, xs)
        out[idx] = fr.origins[b] + r @ _rot(fr.angles[b]).T
    return out[0] if np.ndim(x) == 0 else out


def base_point_position(model: Model, q, x) -> np.ndarray:
    """World positions (len(x), 2) of stations x (0 <= x <= l_b) of the flexible base, from
    its clamp at the origin (ModelError for an arm without one)."""
    q = _q(model, q)
    xs = _base_stations(model, x)
    fr = _frames(model, q)[0]
    r, _, _ = _local_points(model, q, 0, xs)
    return fr.origins[0] + r @ _rot(fr.angles[0]).T


def base_point_jacobian(model: Model, q, x) -> np.ndarray:
    """d(position)/dq (len(x), 2, nq) of stations x of the flexible base (only its own elastic
    coordinates move it)."""
    q = _q(model, q)
    xs = _base_stations(model, x)
    fr, mounts = _frames(model, q)
    return _body_jacobian(model, q, fr, mounts, 0, xs)[:, :2]


def chain_polylines(model: Model, q, points: int = 25) -> list[np.ndarray]:
    """Polylines (m, 2) that draw the arm at q, base first: the flexible base, and for every
    link the travel of a prismatic joint (its mounting point to the link's root: the slide's
    extension, drawn as a segment) followed by the deflected link."""
    q = _q(model, q)
    fr, _ = _frames(model, q)
    lines = []
    for b, body in enumerate(model.bodies):
        if body.kind == "prismatic":
            mount = fr.tips[b - 1] if b else np.zeros(2)
            lines.append(np.stack([mount, fr.origins[b]]))
        r, _, _ = _local_points(model, q, b, np.linspace(0.0, body.length, points))
        line = fr.origins[b] + r @ _rot(fr.angles[b]).T
        # a welded segment continues its link's polyline (its first point is the previous tip)
        lines.append(np.vstack([lines.pop(), line[1:]]) if body.segment else line)
    return lines


def point_angle(model: Model, q, link: int, x, deflected: bool = True):
    """Absolute tangent angle ``phi_i + w'(x)`` at station x of ``link``: float or (len(x),)."""
    q = _q(model, q)
    pieces = _pieces(model, _link_index(model, link), x)
    q = q if deflected else _undeformed(model, q)
    fr = _frames(model, q)[0]
    out = np.zeros(sum(idx.size for _, idx, _ in pieces))
    for b, idx, xs in pieces:
        out[idx] = fr.angles[b] + _local_points(model, q, b, xs)[1]
    return float(out[0]) if np.ndim(x) == 0 else out


def point_jacobian(model: Model, q, link: int, x, angle: bool = False) -> np.ndarray:
    """d(position)/dq of station x of ``link``: (2, nq) for scalar x, (len(x), 2, nq) otherwise;
    with ``angle=True`` a third row d(tangent angle)/dq is added. A revolute joint's column is
    ``k x (P - p_k)`` (angle row 1), a prismatic joint's the unit vector of its slide."""
    q = _q(model, q)
    pieces = _pieces(model, _link_index(model, link), x)
    fr, mounts = _frames(model, q)
    J = np.zeros((sum(idx.size for _, idx, _ in pieces), 3, model.nq))
    for b, idx, xs in pieces:
        J[idx] = _body_jacobian(model, q, fr, mounts, b, xs)
    J = J if angle else J[:, :2]
    return J[0] if np.ndim(x) == 0 else J


def _body_jacobian(model: Model, q: np.ndarray, fr: Frames, mounts: np.ndarray, b: int,
                   xs: np.ndarray) -> np.ndarray:
    """(m, 3, nq): d(position, tangent angle)/dq of stations xs of body b."""
    r, _, dr = _local_points(model, q, b, xs)
    R = _rot(fr.angles[b])
    P = fr.origins[b] + r @ R.T                               # (m, 2)
    m = xs.size
    J = np.zeros((m, 3, model.nq))
    for k in range(b + 1):
        body = model.bodies[k]
        if body.kind == "revolute":
            rel = P - fr.origins[k]
            J[:, 0, body.joint] = -rel[:, 1]
            J[:, 1, body.joint] = rel[:, 0]
            J[:, 2, body.joint] = 1.0
        elif body.kind == "prismatic":
            J[:, 0, body.joint] = np.cos(mounts[k])
            J[:, 1, body.joint] = np.sin(mounts[k])
    for k in range(b):
        body = model.bodies[k]
        if body.n_modes == 0:
            continue
        sl = slice(body.q_offset, body.q_offset + body.n_modes)
        _, _, dd = _tip_local(model, q, k)
        Rk = _rot(fr.angles[k])
        rel = P - fr.tips[k]
        dphi = body.integrals.dphi_tip
        J[:, 0:2, sl] = (Rk @ dd)[None, :, :] + np.stack([-rel[:, 1], rel[:, 0]], axis=1)[:, :, None] * dphi
        J[:, 2, sl] = dphi
    body = model.bodies[b]
    if body.n_modes:
        sl = slice(body.q_offset, body.q_offset + body.n_modes)
        J[:, 0:2, sl] = np.einsum("ab,mbn->man", R, dr)
        J[:, 2, sl] = body.basis.shapes(xs, 1).T
    return J


def point_velocity(model: Model, q, v, link: int, x, deflected: bool = True) -> np.ndarray:
    """World velocity of station x of ``link``: (2,) or (len(x), 2). ``deflected=False``: the
    undeformed arm moving with the joint rates only (q_e = q_e' = 0)."""
    q = _q(model, q)
    v = _q(model, v, "v")
    if not deflected:
        q, v = _undeformed(model, q), _undeformed(model, v)
    J = point_jacobian(model, q, link, x)
    return J @ v


def end_effector(model: Model, q, deflected: bool = True, base=None) -> np.ndarray:
    """World position (2,) of the tip of the last link, ``F(theta, q_e)`` (Damaren eq. 3), on
    the base frame ``base`` (None: fixed at the origin)."""
    return in_world(link_frames(model, q, deflected).tips[-1], base)


def end_effector_angle(model: Model, q, deflected: bool = True) -> float:
    """Absolute angle of the last link's tip tangent, ``phi_n + alpha_n``."""
    return float(link_frames(model, q, deflected).tip_angles[-1])


def end_effector_jacobians(model: Model, q, angle: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """``(J_theta, J_e)``: d(end effector)/d theta (2, n) and d/d q_e (2, nq - n), exact at q
    (Damaren eq. 16-19 are these at q_e = 0); with ``angle=True`` each has a third row for the
    end-effector angle. ``rho_dot = J_theta theta_dot + J_e q_e_dot``."""
    i = model.n_links - 1
    J = point_jacobian(model, q, i, model.spec.links[i].length, angle=angle)
    return J[:, : model.n_links].copy(), J[:, model.n_links:].copy()


def end_effector_velocity(model: Model, q, v) -> np.ndarray:
    """World velocity (2,) of the end effector."""
    v = _q(model, v, "v")
    Jt, Je = end_effector_jacobians(model, q)
    return Jt @ v[: model.n_links] + Je @ v[model.n_links:]


def mu_tip_position(model: Model, q, mu: float) -> np.ndarray:
    """Damaren's mu-tip ``rho_mu = F(theta, 0) + mu (F(theta, q_e) - F(theta, 0))``: the rigid
    kinematics plus mu times the elastic part (mu = 1: true tip, mu = 0: joint-based tip)."""
    mu = _mu(mu)
    q = _q(model, q)
    rigid = _frames(model, _undeformed(model, q))[0].tips[-1]
    true = _frames(model, q)[0].tips[-1]
    return rigid + mu * (true - rigid)


def mu_tip_rate(model: Model, q, v, mu: float, consistent: bool = False) -> np.ndarray:
    """The mu-tip rate (2,).

    ``consistent=False`` (default): Damaren eq. 3, ``J_theta(q) theta_dot + mu J_e(q) q_e_dot``.
    ``consistent=True``: the exact time derivative of :func:`mu_tip_position`,
    ``(1 - mu) J_theta(theta, 0) theta_dot + mu rho_dot`` (the two agree to first order in q_e).
    """
    mu = _mu(mu)
    q = _q(model, q)
    v = _q(model, v, "v")
    n = model.n_links
    Jt, Je = end_effector_jacobians(model, q)
    if not consistent:
        return Jt @ v[:n] + mu * (Je @ v[n:])
    Jt0, _ = end_effector_jacobians(model, _undeformed(model, q))
    return (1.0 - mu) * (Jt0 @ v[:n]) + mu * (Jt @ v[:n] + Je @ v[n:])


def _mu(mu) -> float:
    try:
        val = float(mu)
    except (TypeError, ValueError):
        raise ModelError(f"mu = {mu!r}: expected a finite number") from None
    if not np.isfinite(val):
        raise ModelError(f"mu = {mu!r}: expected a finite number")
    return val


def root_curvature(model: Model, q) -> np.ndarray:
    """Bending curvature ``w''(0)`` at each link's root (1/m), shape (n_links,) (0 for rigid
    links and for pinned-free modes)."""
    return root_curvatures(model, _q(model, q)[None])[0]


def root_curvatures(model: Model, rows) -> np.ndarray:
    """(nt, n_links) root curvatures ``w''(0)`` (of each link's first segment) at every row of
    ``rows`` (nt, nq)."""
    rows = np.asarray(rows, dtype=float)
    out = np.zeros((rows.shape[0], model.n_links))
    for i in range(model.n_links):
        body = model.bodies[_body(model, i)]
        if body.n_modes:
            qe = rows[:, body.q_offset:body.q_offset + body.n_modes]
            out[:, i] = qe @ body.basis.shapes([0.0], 2)[:, 0]
    return out


def tip_deflections(model: Model, q) -> np.ndarray:
    """Each link's signed transverse tip deflection in its own frame, ``w_i(l_i) = phi_i(l_i) .
    q_e,i`` (m): shape (n_links,) for q : (nq,), (nt, n_links) for rows q : (nt, nq); 0 for rigid
    links. Positive towards the link frame's y axis (counter-clockwise from the link). A
    segmented link: its tip's offset normal to its first segment's root tangent."""
    rows = np.atleast_2d(np.asarray(q, dtype=float))
    out = np.zeros((rows.shape[0], model.n_links))
    for i, group in enumerate(model.link_bodies):
        if len(group) == 1:
            body = model.bodies[group[0]]
            qe = rows[:, body.q_offset:body.q_offset + body.n_modes]
            out[:, i] = qe @ body.integrals.phi_tip if body.n_modes else 0.0
        else:
            out[:, i] = _segmented_tip_vectors(model, rows, group)[:, 1]
    return out[0] if np.ndim(q) == 1 else out


def _segmented_tip_vectors(model: Model, rows: np.ndarray, group) -> np.ndarray:
    """(nt, 2): a segmented link's tip relative to its root, in its first segment's frame, at
    every row of q (the welded chain of its segments' tip vectors d and rotations alpha)."""
    tip = np.zeros((rows.shape[0], 2))
    turn = np.zeros(rows.shape[0])
    for b in group:
        body = model.bodies[b]
        qe = rows[:, body.q_offset:body.q_offset + body.n_modes]
        mi = body.integrals
        dx = np.full(rows.shape[0], body.length)
        dy = np.zeros(rows.shape[0])
        if body.n_modes:
            dy = qe @ mi.phi_tip
            if model.geometric_stiffening:
                dx = dx - 0.5 * np.einsum("tj,jk,tk->t", qe, mi.S_tip, qe)
        c, s = np.cos(turn), np.sin(turn)
        tip += np.stack([c * dx - s * dy, s * dx + c * dy], axis=1)
        if body.n_modes:
            turn = turn + qe @ mi.dphi_tip
    return tip


def section_y_max(model: Model) -> np.ndarray:
    """Distance from the neutral axis to the extreme fibre of each link (m); nan without a section
    (rectangle: height/2; circle and tube: diameter/2)."""
    out = np.full(model.n_links, np.nan)
    for i, link in enumerate(model.spec.links):
        sec = link.section
        if sec is None:
            continue
        out[i] = 0.5 * (sec.height if sec.shape == "rectangle" else sec.diameter)
    return out


def root_strain(model: Model, q, y_max=None) -> np.ndarray:
    """Root bending strain ``y_max w''(0)`` of each link, shape (n_links,): the signed axial strain
    of the extreme fibre on the link's -y face (positive = tension for positive curvature).

    ``y_max``: scalar or (n_links,) override; by default from each link's section
    (:func:`section_y_max`). A link with neither raises ModelError.
    """
    kappa = root_curvature(model, q)
    if y_max is None:
        ym = section_y_max(model)
    else:
        ym = np.broadcast_to(np.asarray(y_max, dtype=float), (model.n_links,)).copy()
    bad = np.flatnonzero(~np.isfinite(ym) | (ym < 0))
    if bad.size:
        i = int(bad[0])
        raise ModelError(f"link {i + 1}: root strain needs y_max: the link has no section; "
                         "pass y_max= (m) or give the link a section")
    return ym * kappa
