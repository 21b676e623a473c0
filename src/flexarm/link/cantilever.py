"""One link as a cantilever: natural frequencies (tip body, clamped-free, shear-corrected and
Timoshenko) and the static deflection under gravity by linear theory, Morris & Madani's correction
(eq. 5-8) and the exact elastica, in one JSON-ready dict (what ``flexarm beam`` prints)."""

from __future__ import annotations

import math

from flexarm.arm.spec import ArmSpec
from flexarm.errors import ModelError

__all__ = ["TIP_CHOICES", "beam_analysis", "tip_load"]


TIP_CHOICES = ("own", "total", "outboard")
MAX_TIP_RATIO = 1e10        # beam.tip_body_roots scans from beta l = 1e-3: m_t/m up to ~3e12 is resolved
MAX_ELASTICA_LOAD = 100.0   # dimensionless load; the elastica takes ~2 s there and grows linearly
MAX_BEAM_RATIO = 1.0        # I/(A l^2) and EI/(kappa A G l^2) beyond which a link is not a beam


def tip_load(spec: ArmSpec, k: int, which: str) -> tuple[float, float]:
    """(mass, inertia) at link k's tip.

    own: the link's [link.tip]; total: plus the next joint's stator (or the payload for the last
    link), the "total tip body" of docs/conventions.md; outboard: the total inertia, and as mass
    everything outboard of the tip lumped there (Morris & Madani's m_l, eq. 40, 47).
    """
    link = spec.links[k - 1]
    mass = link.tip.mass if link.tip else 0.0
    inertia = link.tip.inertia if link.tip else 0.0
    if which == "outboard":
        _, inertia = tip_load(spec, k, "total")
        for j, other in enumerate(spec.links[k:], start=k + 1):
            mass += other.mass + (other.tip.mass if other.tip else 0.0)
            mass += other.motor.stator_mass if other.motor else 0.0
        return mass + spec.payload.mass, inertia
    if which == "total":
        if k < spec.n_links and spec.links[k].motor is not None:
            mass += spec.links[k].motor.stator_mass
            inertia += spec.links[k].motor.stator_inertia
        if k == spec.n_links:
            mass += spec.payload.mass
            inertia += spec.payload.inertia
    return mass, inertia


def beam_analysis(spec: ArmSpec, k: int, modes: int | None = None, sections: int = 6,
                  tip: str = "own", gravity: float | None = None, samples: int = 101) -> dict:
    """Link k (1-based) of ``spec`` as a cantilever: frequencies and static deflection.

    Returns the JSON-ready dict that ``flexarm beam`` prints (see its help); the
    sampled shapes for a plot are under the private key ``"_curves"``.
    """
    from flexarm.link import beam as fb
    from flexarm.link import statics as st

    link = spec.links[k - 1]
    n = modes if modes is not None else (link.modes or 3)
    m_t, j_t = tip_load(spec, k, tip)
    l, EI, m = link.length, link.EI, link.mass
    mu, iota = m_t / m, j_t / (m * l * l)
    if not (mu <= MAX_TIP_RATIO and iota <= MAX_TIP_RATIO):
        raise ModelError(f"link {k}: tip body / link ratios m_t/m = {mu:.3g}, J_t/(m l^2) = {iota:.3g} exceed "
                         f"{MAX_TIP_RATIO:g}; the link is negligible next to its tip body (model it as rigid, modes = 0)")
    scale = math.sqrt(EI / (m * l**3)) / (2.0 * math.pi)    # f = (beta l)^2 sqrt(EI / (rho l^4)) / 2 pi
    beta_tip = fb.tip_body_roots(n, mu, iota)
    beta_cf = fb.clamped_free_roots(n)
    freqs = [float(b * b * scale) for b in beta_tip]
    shear = _shear_frequencies(link, n, mu, iota, beta_tip, freqs)

    # statics: the link held along the world x axis in the arm's gravity (or ``gravity`` g along -y)
    if gravity is None:
        direction, g = st.gravity_in_link_frame(spec.gravity, 0.0)
    else:
        direction, g = (0.0, -1.0), gravity
    q, P = m / l * g, m_t * g
    load = (P * l * l + q * l**3 / 2) / EI     # the elastica's continuation measure
    if load > MAX_ELASTICA_LOAD:
        raise ModelError(f"link {k}: load too large for the exact elastica: (P l^2 + q l^3/2) / EI = {load:.3g} > "
                         f"{MAX_ELASTICA_LOAD:g} (the link would hang almost along gravity); lower the gravity or "
                         "stiffen the link")
    lin = st.linear_deflection(l, EI, q=q, P=P, direction=direction, samples=samples)
    cor = st.corrected_deflection(l, EI, q=q, P=P, direction=direction, sections=sections)
    exa = st.elastica_deflection(l, EI, q=q, P=P, direction=direction, samples=samples)
    result = {
        "arm": spec.name, "source": spec.source, "link": k,
        "length_m": l, "EI_Nm2": EI, "mass_kg": m, "modes": n,
        "tip": tip, "tip_mass_kg": m_t, "tip_inertia_kgm2": j_t,
        "tip_mass_ratio": mu, "tip_inertia_ratio": iota,
        "beta_l": [float(b) for b in beta_tip],
        "frequencies_hz": freqs,
        "frequencies_clamped_free_hz": [float(b * b * scale) for b in beta_cf],
        "frequencies_shear_corrected_hz": shear["corrected"],
        "frequencies_timoshenko_hz": shear["timoshenko"],
        "shear": shear["info"],
        **_out_of_plane_and_torsion(link, n, mu),
        "static": {
            "gravity_mps2": float(g), "load_direction": [float(direction[0]), float(direction[1])],
            "sections": sections,
            "tip_deflection_m": {"linear": lin.tip_deflection, "corrected": cor.tip_deflection,
                                 "exact": exa.tip_deflection},
            "tip_slope_rad": {"linear": lin.tip_angle, "corrected": cor.tip_angle, "exact": exa.tip_angle},
            "tip_position_m": {"linear": [float(v) for v in lin.tip], "corrected": [float(v) for v in cor.tip],
                               "exact": [float(v) for v in exa.tip]},
            "horizontal_m": float(exa.tip[0]),
            "holding_torque_Nm": exa.holding_torque,
        },
        "_curves": {"linear": (lin.x, lin.w), "corrected": (cor.nodes[:, 0], cor.nodes[:, 1]),
                    "exact": (exa.x, exa.y), "basis": (fb, n, mu, iota)},
    }
    return result


def _out_of_plane_and_torsion(link, n: int, mu: float) -> dict:
    """Out-of-plane bending and torsion frequencies (Hz) of the link as a cantilever, each None
    where the arm file does not give what it needs.

    ``out_of_plane_frequencies_hz`` (a section and E): the cantilever with ``E I_out`` (the
    section's second moment about its in-plane axis) carrying the tip body's mass; its rotary
    inertia about an in-plane axis is not in the arm file and is taken as 0.
    ``torsion_frequencies_hz`` (a section, density and shear_modulus): the clamped-free shaft,
    ``f_k = (2k - 1) / (4 l) sqrt(G J / (rho I_p))``, J the Saint-Venant torsion constant and
    I_p the polar moment of the section (:class:`flexarm.arm.spec.Section`); the tip body's
    torsional inertia is not known either: the bare shaft.
    """
    from flexarm.link import beam as fb

    sec, l = link.section, link.length
    out = {"out_of_plane_frequencies_hz": None, "torsion_frequencies_hz": None}
    if sec is None:
        return out
    if link.E is not None:
        scale = math.sqrt(link.E * sec.out_of_plane_moment / (link.mass * l**3)) / (2.0 * math.pi)
        out["out_of_plane_frequencies_hz"] = [float(b * b * scale) for b in fb.tip_body_roots(n, mu, 0.0)]
    if link.shear_modulus is not None and link.density is not None:
        speed = math.sqrt(link.shear_modulus * sec.torsion_constant / (link.density * sec.polar_moment))
        out["torsion_frequencies_hz"] = [(2 * k - 1) * speed / (4.0 * l) for k in range(1, n + 1)]
    return out


def _shear_frequencies(link, n, mu, iota, beta_tip, freqs) -> dict:
    """Shear-corrected (Morris & Madani eq. 29) and Timoshenko frequencies (Hz), via flexarm.link.vibration.

    Both None when the link has no shear modulus or no section (A and kappa unknown). The
    shear correction is applied to the tip-body modes of ``frequencies_hz``; the exact
    Timoshenko cantilever (shear and rotary inertia) is the bare clamped-free link.
    """
    info: dict = {"available": False, "reason": None}
    if link.shear_modulus is None or link.section is None:
        info["reason"] = "the link has no shear_modulus and [link.section]"
        return {"corrected": None, "timoshenko": None, "info": info}
    import numpy as np

    from flexarm.link import vibration

    area, moment = link.section.area, link.section.area_moment
    kappa = link.shear_factor
    shear_stiffness = kappa * area * link.shear_modulus                # kappa A G (N)
    slender = moment / (area * link.length**2)                         # r^2 / l^2
    shear_flex = link.EI / (shear_stiffness * link.length**2)          # EI / (kappa A G l^2)
    if not (slender <= MAX_BEAM_RATIO and shear_flex <= MAX_BEAM_RATIO):
        info["reason"] = (f"outside the beam model: I/(A l^2) = {slender:.3g}, EI/(kappa A G l^2) = {shear_flex:.3g} "
                          f"(each must be <= {MAX_BEAM_RATIO:g})")
        return {"corrected": None, "timoshenko": None, "info": info}
    omega = 2.0 * math.pi * np.asarray(freqs)
    corrected = vibration.shear_corrected_frequencies(omega, np.asarray(beta_tip) / link.length, link.EI,
                                                      shear_stiffness) / (2.0 * math.pi)
    rho = link.mass / link.length
    timoshenko = vibration.timoshenko_cantilever_frequencies(n, link.length, link.EI, rho, shear_stiffness,
                                                             rho * moment / area) / (2.0 * math.pi)
    info.update(available=True, shear_factor=kappa, area_m2=area, area_moment_m4=moment,
                shear_modulus_Pa=link.shear_modulus, shear_stiffness_N=shear_stiffness,
                timoshenko_includes_tip_body=False)
    del info["reason"]
    return {"corrected": [float(f) for f in corrected], "timoshenko": [float(f) for f in timoshenko],
            "info": info}
