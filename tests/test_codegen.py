"""Generated models (flexarm.codegen) against the recursive engine, operation counts, C target.

The generated code is derived over symbols in link frames (relative rotations across each joint)
while the engine recurses numerically in the world frame; the plain Euler-Lagrange expansion is a
third formulation (differentiation of the energy). Agreement at random states is therefore a
check of the derivation, not of the code with itself.
"""

from __future__ import annotations

import dataclasses
import re
import shutil

import numpy as np
import pytest

pytest.importorskip("symengine")

from flexarm.engine import dynamics as dyn  # noqa: E402
from flexarm.codegen.symbolic import derive  # noqa: E402
from flexarm.codegen.flexrob import FLEXROB_OPS, flexrob_model, without_motors  # noqa: E402
from flexarm.codegen.lagrange_count import lagrange_equations, lagrange_ops  # noqa: E402
from flexarm.codegen.program import count_ops, print_expr, python_function  # noqa: E402
from flexarm.arm.examples import list_examples, load_example  # noqa: E402
from flexarm.engine.kinematics import end_effector  # noqa: E402
from flexarm.engine.model import build_model, make_data  # noqa: E402
from flexarm.arm.spec import Motor, TipBody  # noqa: E402

# Both sides evaluate the same sums in a different order and frame: round-off of a few hundred
# operations, ~1e-15 relative to the largest entry of the result (measured 1e-16..2e-14,
# the larger figures for the 10-mode arm). 1e-12 is the brief's bound.
RTOL = 1e-12


def three_by_three(gravity=(0.0, -9.81)):
    """3 links x 3 clamped-free modes, geared motors, tip bodies, damping, gravity."""
    base = load_example("damaren1998").links[0]
    links = tuple(dataclasses.replace(
        base, modes=3, damping_ratio=0.01,
        motor=Motor(rotor_inertia=1e-3 * (i + 1), gear_ratio=20.0 + 10 * i, stator_mass=0.5,
                    stator_inertia=0.01),
        tip=TipBody(mass=0.3, inertia=0.002)) for i in range(3))
    return dataclasses.replace(load_example("damaren1998"), name="3x3", links=links, gravity=gravity,
                               initial_theta=(0.0, 0.0, 0.0))


VARIANTS = [("stiff", True, "complete"), ("flat", False, "approximate"), ("bare", True, None)]
# the 10-mode arm with stiffening (n^4 terms per link) is derived once, to keep the test short
# the generator covers revolute chains on a fixed base; the gantry and the mast arm are refused
UNSUPPORTED = ("gantry_beam", "mast_arm")
SPATIAL = ("spatial_waist",)   # the generator derives planar arms only
CASES = [(arm, *v) for arm in list_examples() if arm not in UNSUPPORTED + SPATIAL for v in VARIANTS
         if not (arm == "oakley_cannon" and v[0] == "bare")] + [("3x3", *v) for v in VARIANTS]


@pytest.mark.parametrize("arm", UNSUPPORTED)
def test_chains_the_generator_does_not_cover_are_refused(arm):

    from flexarm.errors import ModelError

    with pytest.raises(ModelError, match="revolute chains on a fixed base"):
        derive(build_model(load_example(arm)))


def _model(arm, stiff, motor):
    spec = three_by_three() if arm == "3x3" else load_example(arm)
    if motor is None:
        spec, motor = without_motors(spec), "complete"
    return build_model(spec, geometric_stiffening=stiff, motor_model=motor)


def _state(model, rng):
    """Random state: joint angles over the whole circle, deflections ~ 1 % of the link length."""
    n = model.n_links
    q = rng.uniform(-np.pi, np.pi, model.nq)
    for i in range(n):
        q[model.elastic_slice(i)] = 0.01 * model.spec.links[i].length * rng.normal(size=model.n_modes[i])
    return q, rng.normal(size=model.nq), rng.normal(size=model.nq), rng.normal(size=n)


def _rel(got, ref, scale=None):
    got, ref = np.asarray(got, float), np.asarray(ref, float)
    return float(np.max(np.abs(got - ref)) / (np.max(np.abs(ref)) if scale is None else scale))


def _check_against_engine(model, funcs, rng, trials=3):
    data, nq = make_data(model), model.nq
    for _ in range(trials):
        q, v, a, tau = _state(model, rng)
        assert _rel(funcs["inverse_dynamics"](q, v, a), dyn.rnea(model, data, q, v, a)) < RTOL
        M = dyn.mass_matrix(model, data, q)
        assert _rel(np.reshape(funcs["mass_matrix"](q), (nq, nq)), M) < RTOL
        assert _rel(funcs["bias_forces"](q, v), dyn.bias_forces(model, data, q, v)) < RTOL
        # g = rnea(q, 0, 0) - K q in the engine: its round-off is relative to |K q| + |g|
        static = dyn.rnea(model, data, q, np.zeros(nq), np.zeros(nq))
        g_scale = max(np.max(np.abs(static)), np.max(np.abs(model.K @ q)))
        assert _rel(funcs["gravity_forces"](q), dyn.gravity_forces(model, data, q), g_scale) < RTOL
        E = dyn.energy(model, data, q, v)
        e_scale = abs(E.kinetic) + abs(E.elastic) + abs(E.gravitational)
        assert _rel(funcs["energy"](q, v)[:3], [E.kinetic, E.elastic, E.gravitational], e_scale) < RTOL
        assert _rel(funcs["end_effector"](q)[:2], end_effector(model, q)) < RTOL
        # forward dynamics: both solve M a = r with round-off ~ eps kappa(M); the residual in the
        # engine's own M and bias is the condition-free measure (backward error, 1e-13 in
        # docs/dynamics.md), and it must equal the engine's accelerations to that accuracy.
        acc = np.asarray(funcs["forward_dynamics"](q, v, tau)[:nq])
        h = dyn.bias_forces(model, data, q, v)
        rhs = np.concatenate([tau, np.zeros(nq - model.n_links)]) - h
        resid = M @ acc - rhs
        assert np.max(np.abs(resid)) < 1e-13 * (np.max(np.abs(M)) * np.max(np.abs(acc))
                                                + np.max(np.abs(rhs)))
        ref = dyn.forward_dynamics(model, data, q, v, tau)
        kappa = np.linalg.cond(M / np.sqrt(np.outer(np.diag(M), np.diag(M))))
        assert _rel(acc, ref) < max(RTOL, 50 * np.finfo(float).eps * kappa)


@pytest.mark.parametrize("arm, label, stiff, motor", CASES,
                         ids=[f"{c[0]}-{c[1]}" for c in CASES])
def test_generated_equals_engine(arm, label, stiff, motor):
    model = _model(arm, stiff, motor)
    if stiff and max(model.n_modes) > 5:
        # 10 modes with stiffening: n^4 terms per link, ~10 s to derive everything; the test
        # keeps the two functions that hold every term (the rest share their code paths)
        d = derive(model, ("inverse_dynamics", "mass_matrix"))
        funcs = {k: python_function(c, k) for k, c in d.codes.items()}
        data = make_data(model)
        for q, v, a, _ in (_state(model, np.random.default_rng(s)) for s in range(2)):
            assert _rel(funcs["inverse_dynamics"](q, v, a), dyn.rnea(model, data, q, v, a)) < RTOL
            M = dyn.mass_matrix(model, data, q)
            assert _rel(np.reshape(funcs["mass_matrix"](q), M.shape), M) < RTOL
        return
    d = derive(model)
    funcs = {k: python_function(c, k) for k, c in d.codes.items()}
    _check_against_engine(model, funcs, np.random.default_rng(len(arm) + 7 * len(label)))


def test_three_by_three_is_generated_within_seconds():
    d = derive(_model("3x3", True, "complete"))
    # brief: within a minute; measured ~0.3 s on the 2-core machine, so 20 s leaves room for load
    assert sum(d.seconds.values()) < 20.0


# ------------------------------------------------------------------ simplification, counts
def test_one_sine_and_cosine_per_relative_angle():
    """Without gravity the whole arm can be turned about the base: theta_1 must not appear in
    the inverse dynamics, and each further joint costs one sin and one cos."""
    d = derive(flexrob_model(), ("inverse_dynamics", "mass_matrix"))
    for code in d.codes.values():
        assert code.ops.trig == 2
        used = set().union(*(e.free_symbols for _, e in code.assignments))
        assert "q[0]" not in {s.name for s in used}


def test_inverse_dynamics_costs_at_most_flexrob():
    """Bascetta's prototype without motors, 2 modes per link, no gravity, no stiffening."""
    ops = derive(flexrob_model(), ("inverse_dynamics",)).codes["inverse_dynamics"].ops
    for key in ("trig", "add", "mul", "div"):
        assert getattr(ops, key) <= FLEXROB_OPS[key], (key, ops)


def test_plain_lagrange_agrees_and_costs_more():
    """Euler-Lagrange on the energy is an independent derivation: it must give the engine's
    forces; expanded without common subexpressions it is far dearer than the recursion."""
    model = flexrob_model()
    eqs, b = lagrange_equations(model)
    rng = np.random.default_rng(3)
    q, v, a, _ = _state(model, rng)
    subs = {**dict(zip(b.q, q)), **dict(zip(b.v, v)), **dict(zip(b.a, a))}
    got = [float(e.subs(subs)) for e in eqs]
    assert _rel(got, dyn.rnea(model, make_data(model), q, v, a)) < RTOL
    el = lagrange_ops(model)
    gen = derive(model, ("inverse_dynamics",)).codes["inverse_dynamics"].ops
    assert el.trig > 100 * gen.trig and el.mul > 10 * gen.mul


def test_counting_rule_on_small_expressions():
    import symengine as se
    x, y, z = se.symbols("x y z")
    cases = [(x * y + z, dict(add=1, mul=1)), (x - y, dict(add=1)), (x**3, dict(mul=2)),
             (2.5 * x * y, dict(mul=2)), (-x * y, dict(mul=1, neg=1)), (x / (y * z), dict(mul=1, div=1)),
             (se.sin(x) * se.cos(x) - 3.0 * y, dict(trig=2, mul=2, add=1)), (se.sqrt(x + y), dict(add=1, sqrt=1))]
    for expr, want in cases:
        got = count_ops(expr).as_dict()
        assert got == {**dict(trig=0, add=0, mul=0, div=0, sqrt=0, neg=0), **want}, (expr, got)


def test_counts_are_those_of_the_printed_code():
    """Count the operators in the emitted C text: the same figures as count_ops."""
    code = derive(_model("damaren1998", True, "complete"), ("inverse_dynamics",)).codes["inverse_dynamics"]
    text = "\n".join(print_expr(e, "c") for _, e in code.assignments) + "\n" \
        + "\n".join(print_expr(e, "c") for e in code.outputs)
    assert text.count("*") == code.ops.mul
    assert text.count(" + ") + text.count(" - ") == code.ops.add
    assert text.count("/") == code.ops.div
    assert len(re.findall(r"\b(sin|cos)\(", text)) == code.ops.trig


# ------------------------------------------------------------------ C target
needs_cc = pytest.mark.skipif(not (shutil.which("cc") or shutil.which("gcc")), reason="no C compiler")


@needs_cc
def test_c_library_equals_engine(tmp_path):
    from flexarm.codegen.c_target import load, write_c
    model = _model("morris_madani", True, "complete")      # gravity, motor, payload, 3 modes
    write_c(derive(model), tmp_path)
    cm = load(tmp_path)
    funcs = {"inverse_dynamics": cm.inverse_dynamics, "mass_matrix": cm.mass_matrix,
             "bias_forces": cm.bias_forces, "gravity_forces": cm.gravity_forces,
             "energy": cm.energy, "end_effector": cm.end_effector,
             "forward_dynamics": cm.forward_dynamics}
    _check_against_engine(model, funcs, np.random.default_rng(11))


@needs_cc
def test_c_source_is_warning_free_and_makefile_builds(tmp_path):
    import subprocess
    from flexarm.codegen.c_target import write_c
    write_c(derive(_model("damaren1998", True, "complete")), tmp_path)
    cc = shutil.which("cc") or shutil.which("gcc")
    res = subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-c",
                          "flexarm_model.c", "-o", "x.o"], cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    if shutil.which("make"):
        res = subprocess.run(["make", "-s"], cwd=tmp_path, capture_output=True, text=True)
        assert res.returncode == 0 and (tmp_path / "libflexarm_model.so").is_file(), res.stderr


@needs_cc
def test_c_loader_rejects_bad_input(tmp_path):
    from flexarm.codegen.c_target import load, write_c
    from flexarm.errors import ModelError, OptionError
    model = _model("damaren1998", False, "complete")
    write_c(derive(model, ("inverse_dynamics", "mass_matrix", "forward_dynamics")), tmp_path)
    cm = load(tmp_path)
    with pytest.raises(ModelError, match=r"q: expected shape \(6,\)"):
        cm.mass_matrix(np.zeros(5))
    with pytest.raises(ModelError, match=r"tau\[1\] = nan"):
        cm.forward_dynamics(np.zeros(6), np.zeros(6), [0.0, np.nan])
    with pytest.raises(OptionError, match="model.json"):
        load(tmp_path / "nowhere")


@needs_cc
def test_c_forward_dynamics_from_njit(tmp_path):
    """The raw C function runs inside compiled loops (what a generated closed loop would use)."""
    from numba import njit
    from flexarm.codegen.c_target import load, write_c
    model = _model("damaren1998", True, "complete")
    write_c(derive(model, ("forward_dynamics",)), tmp_path)
    cm = load(tmp_path)
    cfunc = cm.forward_dynamics_cfunc()

    @njit
    def call(q, v, tau, out):
        return cfunc(q.ctypes.data, v.ctypes.data, tau.ctypes.data, out.ctypes.data)

    q, v, _, tau = _state(model, np.random.default_rng(2))
    out = np.empty(model.nq)
    assert call(q, v, tau, out) == 0
    assert np.array_equal(out, cm.forward_dynamics(q, v, tau))


@needs_cc
def test_compiled_model_is_cached_per_arm_and_options(tmp_path):
    from flexarm.codegen import compiled_model
    a = build_model(load_example("damaren1998"), geometric_stiffening=False)
    b = build_model(load_example("damaren1998"), geometric_stiffening=True)
    ca, cb = compiled_model(a, tmp_path), compiled_model(b, tmp_path)
    assert ca.directory != cb.directory and ca.directory.parent == tmp_path
    mtime = (ca.directory / "flexarm_model.c").stat().st_mtime_ns
    again = compiled_model(a, tmp_path)            # from the cache: nothing regenerated
    assert again.directory == ca.directory
    assert (ca.directory / "flexarm_model.c").stat().st_mtime_ns == mtime
    q, v, _, tau = _state(a, np.random.default_rng(4))
    assert _rel(ca.mass_matrix(q), dyn.mass_matrix(a, make_data(a), q)) < RTOL
