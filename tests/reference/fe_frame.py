"""An independent finite-element model of a planar flexible arm, for the tests only.

Each link is a chain of Hermite-cubic Euler-Bernoulli frame elements (nodes carry u, v, rotation)
with consistent mass and a very stiff axial bar (the assumed-mode model treats links as
inextensible). Joints are hinges: the two sides share translations and own separate rotations
(free joints), or share the rotation too (locked joints). Tip bodies sit on the link's last node;
rotors add 1/2 J_r psi'^2 with psi = (carrying link's tip rotation) + N (joint rotation), the
motor model of docs/conventions.md. Nothing here uses flexarm's modal code.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg


def _element_matrices(length, EI, EA, rho):
    L = length
    k = np.zeros((6, 6))
    m = np.zeros((6, 6))
    axial, bend = [0, 3], [1, 2, 4, 5]
    k[np.ix_(axial, axial)] = EA / L * np.array([[1, -1], [-1, 1]])
    k[np.ix_(bend, bend)] = EI / L ** 3 * np.array([
        [12, 6 * L, -12, 6 * L], [6 * L, 4 * L * L, -6 * L, 2 * L * L],
        [-12, -6 * L, 12, -6 * L], [6 * L, 2 * L * L, -6 * L, 4 * L * L]])
    m[np.ix_(axial, axial)] = rho * L / 6 * np.array([[2, 1], [1, 2]])
    m[np.ix_(bend, bend)] = rho * L / 420 * np.array([
        [156, 22 * L, 54, -13 * L], [22 * L, 4 * L * L, 13 * L, -3 * L * L],
        [54, 13 * L, 156, -22 * L], [-13 * L, -3 * L * L, -22 * L, 4 * L * L]])
    return k, m


def _rotation(angle):
    c, s = np.cos(angle), np.sin(angle)
    node = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1.0]])
    return scipy.linalg.block_diag(node, node)


def arm_frequencies_hz(links, theta, joints="free", elements=24, axial_ratio=1e7):
    """Natural frequencies (Hz, ascending, rigid zero modes removed) of a planar arm.

    links : list of dicts with length, EI, mass, tip_mass, tip_inertia, rotor_inertia (of the
    motor at this link's joint), gear_ratio; theta : relative joint angles (rad); joints :
    'free' (hinges, unconstrained modes) or 'locked' (clamped joints, constrained modes).
    """
    # global rotation dofs: per node; translations shared at joints
    n_links = len(links)
    dof_count = 0
    node_dofs = []  # per link: list of (u, v, rot) global indices for its nodes
    prev_tip = None
    for i, link in enumerate(links):
        nodes = []
        for k in range(elements + 1):
            if k == 0 and prev_tip is not None:
                u, v = prev_tip[0], prev_tip[1]
                rot = prev_tip[2] if joints == "locked" else dof_count
                dof_count += 0 if joints == "locked" else 1
            elif k == 0:
                u, v = -1, -1  # base: translations fixed
                rot = -1 if joints == "locked" else dof_count
                dof_count += 0 if joints == "locked" else 1
            else:
                u, v, rot = dof_count, dof_count + 1, dof_count + 2
                dof_count += 3
            nodes.append((u, v, rot))
        node_dofs.append(nodes)
        prev_tip = nodes[-1]
    K = np.zeros((dof_count, dof_count))
    M = np.zeros((dof_count, dof_count))
    angle = 0.0
    for i, link in enumerate(links):
        angle += theta[i]
        L = link["length"] / elements
        rho = link["mass"] / link["length"]
        EA = axial_ratio * link["EI"] / link["length"] ** 2
        k_loc, m_loc = _element_matrices(L, link["EI"], EA, rho)
        T = _rotation(angle)
        k_glob, m_glob = T.T @ k_loc @ T, T.T @ m_loc @ T
        for e in range(elements):
            idx = list(node_dofs[i][e]) + list(node_dofs[i][e + 1])
            for a, ga in enumerate(idx):
                if ga < 0:
                    continue
                for b, gb in enumerate(idx):
                    if gb >= 0:
                        K[ga, gb] += k_glob[a, b]
                        M[ga, gb] += m_glob[a, b]
        tip = node_dofs[i][-1]
        for dof in tip[:2]:
            M[dof, dof] += link.get("tip_mass", 0.0)
        M[tip[2], tip[2]] += link.get("tip_inertia", 0.0)
    # rotors: psi_k = (rotation of link k-1's tip) + N (root rotation of k - tip rotation of k-1)
    for i, link in enumerate(links):
        J_r, N = link.get("rotor_inertia", 0.0), link.get("gear_ratio", 1.0)
        if J_r == 0.0:
            continue
        c = np.zeros(dof_count)
        root = node_dofs[i][0][2]
        carrier = node_dofs[i - 1][-1][2] if i > 0 else -1
        if joints == "locked":
            if carrier >= 0:
                c[carrier] += 1.0  # the joint is locked: the rotor turns with its stator
        else:
            c[root] += N
            if carrier >= 0:
                c[carrier] += 1.0 - N
        M += J_r * np.outer(c, c)
    eigenvalues = scipy.linalg.eigh(K, M, eigvals_only=True)
    omega = np.sqrt(np.clip(eigenvalues, 0.0, None))
    rigid_modes = n_links if joints == "free" else 0  # one zero-frequency mode per free joint
    return omega[rigid_modes:] / (2 * np.pi)


def carriage_beam_frequencies_hz(length, EI, mass, carriage_mass, tip_mass=0.0, tip_inertia=0.0,
                                 elements=60):
    """Bending frequencies (Hz, ascending, the free translation's zero removed) of a uniform beam
    whose root is clamped in rotation to a carriage that translates freely across the beam
    (a gantry's hanging beam on a prismatic joint), with a tip body.

    Hermite-cubic elements (the bending block of the frame element above): node dofs (w, w');
    the root node keeps w (the carriage's translation, with the carriage's mass on it) and loses
    w' (clamped rotation).
    """
    bend = [1, 2, 4, 5]
    h = length / elements
    k_el, m_el = _element_matrices(h, EI, 1.0, mass / length)
    k_el, m_el = k_el[np.ix_(bend, bend)], m_el[np.ix_(bend, bend)]
    n = 2 * (elements + 1)
    K = np.zeros((n, n))
    M = np.zeros((n, n))
    for e in range(elements):
        idx = slice(2 * e, 2 * e + 4)
        K[idx, idx] += k_el
        M[idx, idx] += m_el
    M[0, 0] += carriage_mass
    M[-2, -2] += tip_mass
    M[-1, -1] += tip_inertia
    keep = [i for i in range(n) if i != 1]          # the root rotation is clamped
    eigenvalues = scipy.linalg.eigh(K[np.ix_(keep, keep)], M[np.ix_(keep, keep)], eigvals_only=True)
    return np.sqrt(np.clip(eigenvalues, 0.0, None))[1:] / (2 * np.pi)
