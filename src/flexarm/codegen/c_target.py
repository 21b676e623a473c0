"""C target: one self-contained C99 file and header per arm, a Makefile, and a ctypes loader.

Layout of a generated directory::

    flexarm_model.h      declarations and documentation of every function
    flexarm_model.c      the straight-line code (no dependency but <math.h>)
    Makefile             builds libflexarm_model.so with the system compiler
    model.json           arm name, options, sizes, coordinate names, operation counts

:func:`load` compiles the library where it is missing or older than the source (the same
command as the Makefile, without needing ``make``) and returns a :class:`CompiledModel`.
"""

from __future__ import annotations

import ctypes
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from flexarm.choices import FEEDBACKS
from flexarm.errors import ModelError, OptionError
from flexarm.native import c_compiler

if TYPE_CHECKING:
    from flexarm.codegen.program import Code

__all__ = ["write_c", "load", "CompiledModel", "C_FLAGS", "BASENAME", "model_source", "start_state",
           "default_flags"]

BASENAME = "flexarm_model"
C_FLAGS = ("-std=c99", "-O2", "-fPIC")
C_FLAGS_LARGE = ("-std=c99", "-O0", "-fPIC")
LARGE_SOURCE = 1_000_000
"""Sources above this many bytes build with C_FLAGS_LARGE: gcc's register allocation is
superlinear in one huge block (oakley_cannon, ten modes per link with stiffening, 2.7 MB: 140 s
at -O2, 10-20 s at -O0), and there the -O0 code is within 20 % of -O2 (40 vs 34 us per forward
dynamics call; the engine: 220 us)."""
LIBRARY = f"lib{BASENAME}.so"
MANIFEST = "model.json"

# name -> (C argument list, output array and its length expression, doc lines)
_SIGNATURES = {
    "inverse_dynamics": ("const double *q, const double *v, const double *a", "tau", "FA_NQ",
                         "Generalised forces M(q) a + c(q, v) + K q + D v - Q_g(q) (gravity on);\n"
                         " * tau[0..FA_N_LINKS-1] are the joint torques, the elastic entries vanish\n"
                         " * for a physically possible motion."),
    "mass_matrix": ("const double *q", "M", "FA_NQ * FA_NQ",
                    "The symmetric mass matrix M(q), row-major (M[i*FA_NQ + j])."),
    "bias_forces": ("const double *q, const double *v", "h", "FA_NQ",
                    "inverse_dynamics(q, v, 0): Coriolis/centrifugal + K q + D v + gravity."),
    "gravity_forces": ("const double *q", "g", "FA_NQ",
                       "The gravity term g(q) = dV_g/dq (the generalised force gravity needs\n"
                       " * balanced at rest)."),
    "energy": ("const double *q, const double *v", "e", "3",
               "Kinetic, elastic and gravitational energy (J): e[0], e[1], e[2]."),
    "end_effector": ("const double *q", "xy", "2",
                     "World position (m) of the tip of the last link."),
    "undeformed_gravity": ("const double *q", "g", "FA_N_LINKS",
                           "Joint rows of the gravity term at (theta, q_e = 0): the joint-PD\n"
                           " * gravity compensation (reads q[0..FA_N_LINKS-1])."),
    "mu_tip_feedback": ("const double *q, const double *v, const double *r, const double *rd, "
                        "const double *Kp, const double *Kd, double mu", "tau", "FA_N_LINKS",
                        "Damaren's mu-tip feedback -J(theta, 0)^T [Kd (rho_mu' - rho_d') +\n"
                        " * Kp (rho_mu - rho_d)], rho_mu = mu rho + (1 - mu) F(theta, 0); r, rd: the\n"
                        " * reference joint angles and rates; Kp, Kd: 2x2 Cartesian gains, row-major."),
    "rigid_inverse_dynamics": ("const double *q, const double *v, const double *a", "tau",
                               "FA_N_LINKS",
                               "Inverse dynamics of the controller's rigid model (links made rigid),\n"
                               " * with gravity, at joint angles q, rates v, accelerations a [FA_N_LINKS]."),
}
CONTROL_LAW = "control_law"
_CONTROL_ARGS = ("const double *q, const double *v, const double *theta_d, const double *rate_d, "
                 "const double *accel_d, int feedback, int inverse_dynamics, "
                 "int gravity_compensation, double mu, const double *Kp, const double *Kd, "
                 "double *tau")
_CONTROL_DOC = ("The controller law of flexarm.sim.controller.Controller, ADDED to tau[FA_N_LINKS]:\n"
                " * the rigid inverse dynamics along the reference (theta_d, rate_d, accel_d) when\n"
                " * inverse_dynamics, then the feedback: FA_FEEDBACK_JOINT_PD, Kp (theta_d - theta) +\n"
                " * Kd (rate_d - theta') (Kp, Kd: FA_N_LINKS^2, row-major) plus the undeformed arm's\n"
                " * gravity torque when gravity_compensation; FA_FEEDBACK_MU_TIP, fa_mu_tip_feedback;\n"
                " * FA_FEEDBACK_NONE, nothing.")
_FD_ARGS = "const double *q, const double *v, const double *tau"
_FD_DOC = ("Accelerations acc = M^{-1}([tau; 0] - bias(q, v)) by an unrolled LDL^T factorisation;\n"
           " * tau has FA_N_LINKS joint torques. Returns 0, or 1 + j when the pivot of coordinate j\n"
           " * is <= FA_PIVOT_RTOL x M[j][j] (M not positive definite; acc is then left unchanged).")


def _c_text(expression) -> str:
    """An expression as C (SymEngine's printer: imported when code is written, not when a
    compiled model is loaded)."""
    from flexarm.codegen.program import print_expr

    return print_expr(expression, "c")


def _body(code: Code) -> list[str]:
    # (void) every input: some functions read not all of them (gravity forces without gravity)
    unused = [f"    (void){syms[0].name.split('[')[0]};" for syms in code.inputs]
    return unused + [f"    const double {s.name} = {_c_text(e)};" for s, e in code.assignments]


def _function(name: str, code: Code) -> str:
    args, out, _, _ = _SIGNATURES[name]
    lines = [f"void fa_{name}({args}, double *{out})", "{"] + _body(code)
    lines += [f"    {out}[{k}] = {_c_text(e)};" for k, e in enumerate(code.outputs)]
    return "\n".join(lines + ["}"])


def _forward_dynamics(code: Code, nq: int) -> str:
    acc, piv, diag = code.outputs[:nq], code.outputs[nq:2 * nq], code.outputs[2 * nq:]
    lines = [f"int fa_forward_dynamics({_FD_ARGS}, double *acc)", "{"] + _body(code)
    for j in range(nq):
        lines.append(f"    if (!({_c_text(piv[j])} > FA_PIVOT_RTOL * "
                     f"{_c_text(diag[j])})) return {j + 1};")
    lines += [f"    acc[{k}] = {_c_text(e)};" for k, e in enumerate(acc)]
    return "\n".join(lines + ["    return 0;", "}"])


def _header(derivation, title: str) -> str:
    m = derivation.model
    guard = BASENAME.upper() + "_H"
    names = ", ".join(m.q_names)
    out = [f"/* {title}", " *", f" * Coordinates q = ({names}),",
           " * v = dq/dt, a = d2q/dt2 (SI units, radians); generated by `flexarm codegen`.",
           " * Every function is reentrant, allocates nothing and reads/writes plain arrays. */",
           f"#ifndef {guard}", f"#define {guard}", "",
           f"#define FA_NQ {m.nq}", f"#define FA_N_LINKS {m.n_links}",
           "#define FA_PIVOT_RTOL 1e-11", ""]
    for name in derivation.codes:
        if name == "forward_dynamics":
            out += [f"/* {_FD_DOC} */", f"int fa_forward_dynamics({_FD_ARGS}, double *acc);", ""]
        else:
            args, o, size, doc = _SIGNATURES[name]
            out += [f"/* {doc}\n * Output {o}[{size}]. */", f"void fa_{name}({args}, double *{o});", ""]
    if has_control_law(derivation):
        out += [f"#define FA_FEEDBACK_{kind.upper().replace('-', '_')} {code}"
                for code, kind in enumerate(FEEDBACKS)]
        out += [f"/* {_CONTROL_DOC} */", f"void fa_{CONTROL_LAW}({_CONTROL_ARGS});", ""]
    return "\n".join(out + [f"#endif /* {guard} */", ""])


def has_control_law(derivation) -> bool:
    """Whether ``derivation`` holds the pieces of fa_control_law (symbolic.CONTROL_FUNCTIONS;
    the rigid inverse dynamics is optional)."""
    return {"undeformed_gravity", "mu_tip_feedback"} <= set(derivation.codes)


def _control_law(derivation) -> str:
    """fa_control_law: the controller law's sums around the generated pieces (the loops are
    the engine's flexarm.sim.closed_loop.controller_torque, over the arm's size)."""
    rigid = "rigid_inverse_dynamics" in derivation.codes
    lines = [f"void fa_{CONTROL_LAW}({_CONTROL_ARGS})", "{", "    double w[FA_N_LINKS];",
             "    int j, k;"]
    if rigid:
        lines += ["    if (inverse_dynamics) {",
                  "        fa_rigid_inverse_dynamics(theta_d, rate_d, accel_d, w);",
                  "        for (j = 0; j < FA_N_LINKS; j++) tau[j] += w[j];", "    }"]
    else:       # generated without the controller's rigid model: the caller must not ask for it
        lines += ["    (void)accel_d;", "    (void)inverse_dynamics;"]
    lines += ["    if (feedback == FA_FEEDBACK_JOINT_PD) {",
              "        for (j = 0; j < FA_N_LINKS; j++)",
              "            for (k = 0; k < FA_N_LINKS; k++)",
              "                tau[j] += Kp[j * FA_N_LINKS + k] * (theta_d[k] - q[k])",
              "                          + Kd[j * FA_N_LINKS + k] * (rate_d[k] - v[k]);",
              "        if (gravity_compensation) {",
              "            fa_undeformed_gravity(q, w);",
              "            for (j = 0; j < FA_N_LINKS; j++) tau[j] += w[j];", "        }",
              "    } else if (feedback == FA_FEEDBACK_MU_TIP) {",
              "        fa_mu_tip_feedback(q, v, theta_d, rate_d, Kp, Kd, mu, w);",
              "        for (j = 0; j < FA_N_LINKS; j++) tau[j] += w[j];", "    }", "}"]
    return "\n".join(lines)


def model_source(derivation) -> str:
    """The C99 source of all generated functions (includes flexarm_model.h)."""
    parts = [f'/* Generated by flexarm codegen for "{derivation.model.spec.name or "arm"}"; '
             "do not edit. */", "#include <math.h>", f'#include "{BASENAME}.h"', ""]
    for name, code in derivation.codes.items():
        if name == "forward_dynamics":
            parts.append(_forward_dynamics(code, derivation.model.nq))
        else:
            parts.append(_function(name, code))
        parts.append("")
    if has_control_law(derivation):
        parts += [_control_law(derivation), ""]
    return "\n".join(parts)


def start_state(model) -> list[float]:
    """The default initial state (q, v) of the FMU and S-function: the arm file's initial_theta
    (zero if absent), undeformed, at rest."""
    theta = list(model.spec.initial_theta or []) + [0.0] * model.n_links
    return [float(t) for t in theta[:model.n_links]] + [0.0] * (2 * model.nq - model.n_links)


def default_flags(source_bytes: int) -> tuple:
    """The compiler flags for a generated source of this size."""
    return C_FLAGS_LARGE if source_bytes > LARGE_SOURCE else C_FLAGS


def _makefile(source_bytes: int) -> str:
    flags = " ".join(default_flags(source_bytes))
    return (f"# Builds the generated model with the system C compiler.\nCC ?= cc\nCFLAGS ?= {flags}\n\n"
            f"{LIBRARY}: {BASENAME}.c {BASENAME}.h\n\t$(CC) $(CFLAGS) -shared -o $@ {BASENAME}.c -lm\n\n"
            f"clean:\n\trm -f {LIBRARY}\n\n.PHONY: clean\n")


def manifest(derivation, options: dict) -> dict:
    """What model.json holds: the arm, the options, sizes, names, operation counts."""
    m = derivation.model
    return {"arm": m.spec.name, "n_links": m.n_links, "nq": m.nq, "q_names": list(m.q_names),
            "options": options, "control_law": has_control_law(derivation),
            "rigid_inverse_dynamics": "rigid_inverse_dynamics" in derivation.codes,
            "ops": {k: c.ops.as_dict() for k, c in derivation.codes.items()},
            "derive_seconds": {k: round(t, 4) for k, t in derivation.seconds.items()}}


def write_c(derivation, out_dir, options: dict | None = None) -> list[Path]:
    """Write the C target of ``derivation`` into ``out_dir``; returns the files written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    title = f"Dynamics of \"{derivation.model.spec.name or 'arm'}\" ({derivation.model!r})"
    source = model_source(derivation)
    files = {f"{BASENAME}.h": _header(derivation, title), f"{BASENAME}.c": source,
             "Makefile": _makefile(len(source)),
             MANIFEST: json.dumps(manifest(derivation, options or {}), indent=1) + "\n"}
    for name, text in files.items():
        (out / name).write_text(text)
    return [out / n for n in files]


# --------------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------------
def compiler() -> str:
    """The system C compiler ($CC, else cc/gcc/clang), or OptionError."""
    found = c_compiler()
    if found is not None:
        return found
    raise OptionError("CC", os.environ.get("CC", "(unset)"), "no C compiler found (set CC or install cc)")


def build(directory: Path, cflags=None) -> Path:
    """Compile ``directory``'s library if it is missing or older than its source (``cflags``
    None: :func:`default_flags`)."""
    src, lib = directory / f"{BASENAME}.c", directory / LIBRARY
    if not src.is_file():
        raise OptionError("directory", repr(str(directory)), f"no {src.name} (generate the model first)")
    if lib.is_file() and lib.stat().st_mtime >= src.stat().st_mtime:
        return lib
    import subprocess

    cflags = default_flags(src.stat().st_size) if cflags is None else tuple(cflags)
    cmd = [compiler(), *cflags, "-shared", "-o", str(lib), str(src), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise ModelError(f"compiling {src}: {res.stderr.strip().splitlines()[-1] if res.stderr else 'failed'}")
    return lib


def _argtypes(arguments: str) -> list:
    """The ctypes argument types of a C argument list (pointers, int, double)."""
    kinds = []
    for arg in arguments.split(","):
        kinds.append(ctypes.c_void_p if "*" in arg else
                     ctypes.c_int if arg.split()[0] == "int" else ctypes.c_double)
    return kinds


def argument_types(name: str) -> list:
    """The ctypes types of fa_<name>'s arguments, its output included (``c_void_p`` for the
    arrays, ``c_int``, ``c_double``)."""
    return _argtypes(_c_arguments(name))


def _c_arguments(name: str) -> str:
    """fa_<name>'s C argument list, its output included."""
    if name == "forward_dynamics":
        return _FD_ARGS + ", double *acc"
    if name == CONTROL_LAW:
        return _CONTROL_ARGS
    args, out, _, _ = _SIGNATURES[name]
    return f"{args}, double *{out}"


class CompiledModel:
    """The generated functions of one arm, backed by the compiled C library (ctypes).

    Attributes
    ----------
    nq, n_links : int
    q_names : tuple of str
    info : dict
        The directory's model.json (options, operation counts).
    library : ctypes.CDLL
        The raw functions ``fa_*`` (pointers to double arrays; see flexarm_model.h).

    The methods reuse internal buffers: use one CompiledModel per thread.
    """

    def __init__(self, directory: Path, info: dict, library: ctypes.CDLL):
        self.directory = directory
        self.info = info
        self.nq, self.n_links = int(info["nq"]), int(info["n_links"])
        self.q_names = tuple(info["q_names"])
        self.library = library
        self._funcs = {}
        for name in info["ops"]:
            f = getattr(library, f"fa_{name}")
            f.restype = ctypes.c_int if name == "forward_dynamics" else None
            f.argtypes = argument_types(name)
            self._funcs[name] = f
        # input and output buffers with their addresses, reused by every call (one
        # CompiledModel per thread, like flexarm.model.Data)
        self._buf, self._out = np.zeros(3 * self.nq), np.zeros(self.nq * self.nq + 3)
        self._buf_ptr, self._out_ptr = self._buf.ctypes.data, self._out.ctypes.data

    def _call(self, name: str, out_size: int, *inputs) -> tuple[np.ndarray, int]:
        """Copy ``inputs`` ((label, array, size) each) into the cached input buffer, check them
        (shape, finite), run fa_<name>; returns a copy of its output and its status."""
        off, ptrs = 0, []
        for label, x, size in inputs:
            arr = np.asarray(x, dtype=np.float64)
            if arr.shape != (size,):
                raise ModelError(f"{label}: expected shape ({size},), got {arr.shape}")
            self._buf[off:off + size] = arr
            ptrs.append(self._buf_ptr + 8 * off)
            off += size
        if not np.isfinite(self._buf[:off]).all():
            self._raise_nonfinite(inputs)
        status = self._funcs[name](*ptrs, self._out_ptr)
        return self._out[:out_size].copy(), status

    @staticmethod
    def _raise_nonfinite(inputs):
        for label, x, _ in inputs:
            arr = np.asarray(x, dtype=np.float64)
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                k = int(bad[0])
                raise ModelError(f"{label}[{k}] = {float(arr[k])!r}: expected a finite number")

    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        """(nq,) generalised forces (flexarm.dynamics.rnea with gravity)."""
        n = self.nq
        return self._call("inverse_dynamics", n, ("q", q, n), ("v", v, n), ("a", a, n))[0]

    def mass_matrix(self, q) -> np.ndarray:
        """(nq, nq) mass matrix."""
        n = self.nq
        return self._call("mass_matrix", n * n, ("q", q, n))[0].reshape(n, n)

    def bias_forces(self, q, v) -> np.ndarray:
        """(nq,) ``inverse_dynamics(q, v, 0)``."""
        n = self.nq
        return self._call("bias_forces", n, ("q", q, n), ("v", v, n))[0]

    def gravity_forces(self, q) -> np.ndarray:
        """(nq,) gravity term g(q)."""
        return self._call("gravity_forces", self.nq, ("q", q, self.nq))[0]

    def energy(self, q, v) -> np.ndarray:
        """(3,) kinetic, elastic, gravitational energy."""
        n = self.nq
        return self._call("energy", 3, ("q", q, n), ("v", v, n))[0]

    def end_effector(self, q) -> np.ndarray:
        """(2,) world position of the last link's tip."""
        return self._call("end_effector", 2, ("q", q, self.nq))[0]

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        """(nq,) accelerations for joint torques ``tau`` (n_links,); ModelError if M is not
        positive definite."""
        n = self.nq
        out, status = self._call("forward_dynamics", n, ("q", q, n), ("v", v, n),
                                 ("tau", tau, self.n_links))
        if status:
            name = self.q_names[status - 1]
            raise ModelError(f"mass matrix is not positive definite at coordinate {name!r}")
        return out

    def address(self, function: str) -> int:
        """The address of ``fa_<function>`` in the loaded library ('forward_dynamics',
        'control_law'), for compiled code that calls it by address (the closed loop of
        ``simulate(engine='generated')``: :mod:`flexarm.sim.c_calls`); valid while this object
        lives (ctypes keeps a loaded library for the rest of the process). ModelError for a
        control law the library was generated without."""
        if function == CONTROL_LAW and not self.info.get("control_law"):
            raise ModelError(f"{self.directory}: generated without the controller law")
        return ctypes.cast(getattr(self.library, f"fa_{function}"), ctypes.c_void_p).value

    def forward_dynamics_cfunc(self):
        """The C ``fa_forward_dynamics(q, v, tau, acc) -> int`` as a ctypes function of four
        ``void *``, callable from @njit code with ``x.ctypes.data`` arguments (C-contiguous
        float64 arrays; no checks: the caller's loop owns the shapes)."""
        proto = ctypes.CFUNCTYPE(ctypes.c_int, *argument_types("forward_dynamics"))
        return proto(self.address("forward_dynamics"))

    def control_law_cfunc(self):
        """The C ``fa_control_law`` (flexarm_model.h) as a ctypes function, for @njit loops
        (arrays as ``x.ctypes.data``; no checks); ModelError if the library was generated
        without the controller law (:func:`flexarm.codegen.compiled_model` generates it)."""
        proto = ctypes.CFUNCTYPE(None, *argument_types(CONTROL_LAW))
        return proto(self.address(CONTROL_LAW))

    def __repr__(self) -> str:
        return f"CompiledModel({self.info.get('arm')!r}, nq={self.nq}, dir={str(self.directory)!r})"


def load(directory, cflags=None) -> CompiledModel:
    """Build (where needed) and load the C target in ``directory``; ``cflags``: the compiler
    flags (default :func:`default_flags`: -O2, or -O0 for sources over LARGE_SOURCE bytes)."""
    d = Path(directory)
    info_path = d / MANIFEST
    if not info_path.is_file():
        raise OptionError("directory", repr(str(d)), f"no {MANIFEST}: expected a generated C target")
    info = json.loads(info_path.read_text())
    lib = build(d, cflags)
    return CompiledModel(d, info, ctypes.CDLL(str(lib.resolve())))
