"""FMU target: an FMI 2.0 FMU (model exchange and co-simulation) around the generated C model.

Variables (value references; ``nq`` coordinates, ``n`` links):

| vr | name | causality | meaning |
|---|---|---|---|
| 0 .. nq-1 | ``theta1``.., ``q1.1``.. | output, state | joint angles (rad), elastic coordinates (m) |
| nq .. 2nq-1 | ``rate.theta1``.. | output, state | their rates |
| 2nq .. 4nq-1 | ``der(..)`` | local | state derivatives |
| 4nq .. 4nq+n-1 | ``tau1``.. | input | joint torques (N m) |
| 4nq+n, +1 | ``ee.x``, ``ee.y`` | output | end-effector position (m, world) |
| 4nq+n+2 | ``step_size`` | parameter | co-simulation: largest internal RK4 step (s) |

Model exchange hands ``dx/dt = (v, forward_dynamics(q, v, tau))`` to the importer's solver;
co-simulation integrates each communication step with classical Runge-Kutta 4 in substeps of at
most ``step_size``. The FMI types and function signatures are declared in the generated glue
file itself (written from the FMI 2.0 standard), so nothing but a C compiler is needed.
"""

from __future__ import annotations

import hashlib
import platform
import re
import shutil
import subprocess
import sys
import uuid
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

from flexarm.errors import ModelError, OptionError
from flexarm.codegen.c_target import BASENAME, compiler, default_flags, start_state

__all__ = ["write_fmu", "DEFAULT_STEP", "platform_folder"]

DEFAULT_STEP = 1e-4
"""Default largest internal step of the co-simulation (s)."""

GLUE = "fmu_glue.c"

_FMI_DECLARATIONS = r"""
/* FMI 2.0 types (fmi2TypesPlatform.h, fmi2FunctionTypes.h of the standard, re-declared). */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
#define fmi2True 1
#define fmi2False 0
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {
    const fmi2CallbackLogger logger;
    const fmi2CallbackAllocateMemory allocateMemory;
    const fmi2CallbackFreeMemory freeMemory;
    const fmi2StepFinished stepFinished;
    const fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;
typedef struct {
    fmi2Boolean newDiscreteStatesNeeded;
    fmi2Boolean terminateSimulation;
    fmi2Boolean nominalsOfContinuousStatesChanged;
    fmi2Boolean valuesOfContinuousStatesChanged;
    fmi2Boolean nextEventTimeDefined;
    fmi2Real nextEventTime;
} fmi2EventInfo;
#if defined(_WIN32)
#define FMI2_EXPORT __declspec(dllexport)
#else
#define FMI2_EXPORT __attribute__((visibility("default")))
#endif
"""

_GLUE_BODY = r"""
#define NX (2 * FA_NQ)
#define VR_DER NX
#define VR_TAU (2 * NX)
#define VR_EE (VR_TAU + FA_N_LINKS)
#define VR_STEP (VR_EE + 2)
#define N_VR (VR_STEP + 1)

typedef struct {
    fmi2CallbackFunctions cb;
    char name[64];
    fmi2Type type;
    double time, step_size;
    double x[NX], dx[NX], tau[FA_N_LINKS], ee[2];
    int dirty;                 /* derivatives and outputs need recomputing */
} Instance;

static void say(Instance *c, fmi2Status s, const char *msg)
{
    if (c->cb.logger) c->cb.logger(c->cb.componentEnvironment, c->name, s, "error", "%s", msg);
}

/* dx = (v, acc(q, v, tau)); returns 0 or the forward dynamics' status */
static int rhs(const double *tau, const double *x, double *dx)
{
    memcpy(dx, x + FA_NQ, FA_NQ * sizeof(double));
    return fa_forward_dynamics(x, x + FA_NQ, tau, dx + FA_NQ);
}

static fmi2Status refresh(Instance *c)
{
    if (!c->dirty) return fmi2OK;
    if (rhs(c->tau, c->x, c->dx)) {
        say(c, fmi2Error, "mass matrix is not positive definite");
        return fmi2Error;
    }
    fa_end_effector(c->x, c->ee);
    c->dirty = 0;
    return fmi2OK;
}

static void reset_values(Instance *c)
{
    static const double start[NX] = START_STATE;
    memcpy(c->x, start, sizeof start);
    memset(c->tau, 0, sizeof c->tau);
    c->time = 0.0;
    c->step_size = DEFAULT_STEP;
    c->dirty = 1;
}

FMI2_EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
FMI2_EXPORT const char *fmi2GetVersion(void) { return "2.0"; }
FMI2_EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[])
{ (void)c; (void)on; (void)n; (void)cat; return fmi2OK; }

FMI2_EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
    fmi2String location, const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging)
{
    Instance *c;
    (void)location; (void)visible; (void)logging;
    if (!guid || strcmp(guid, MODEL_GUID) != 0) return NULL;
    c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    if (cb) memcpy((void *)&c->cb, cb, sizeof *cb);
    strncpy(c->name, name ? name : "flexarm", sizeof c->name - 1);
    c->type = type;
    reset_values(c);
    return c;
}

FMI2_EXPORT void fmi2FreeInstance(fmi2Component c) { free(c); }
FMI2_EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_on, fmi2Real tol,
    fmi2Real t0, fmi2Boolean stop_on, fmi2Real t1)
{ (void)tol_on; (void)tol; (void)stop_on; (void)t1; ((Instance *)c)->time = t0; return fmi2OK; }
FMI2_EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
FMI2_EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return refresh((Instance *)c); }
FMI2_EXPORT fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
FMI2_EXPORT fmi2Status fmi2Reset(fmi2Component c) { reset_values((Instance *)c); return fmi2OK; }

FMI2_EXPORT fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Real value[])
{
    Instance *c = (Instance *)comp;
    size_t i;
    for (i = 0; i < n; i++) {
        unsigned r = vr[i];
        if (r >= N_VR) return fmi2Error;
        if ((r >= VR_DER && r < VR_TAU) || r == VR_EE || r == VR_EE + 1)
            if (refresh(c) != fmi2OK) return fmi2Error;
        if (r < NX) value[i] = c->x[r];
        else if (r < VR_TAU) value[i] = c->dx[r - VR_DER];
        else if (r < VR_EE) value[i] = c->tau[r - VR_TAU];
        else if (r < VR_STEP) value[i] = c->ee[r - VR_EE];
        else value[i] = c->step_size;
    }
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Real value[])
{
    Instance *c = (Instance *)comp;
    size_t i;
    for (i = 0; i < n; i++) {
        unsigned r = vr[i];
        if (r < NX) c->x[r] = value[i];
        else if (r >= VR_TAU && r < VR_EE) c->tau[r - VR_TAU] = value[i];
        else if (r == VR_STEP && value[i] > 0.0) c->step_size = value[i];
        else return fmi2Error;
        c->dirty = 1;
    }
    return fmi2OK;
}

#define NOT_USED_GET(T, name) FMI2_EXPORT fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t n, T v[]) \
    { (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK; }
#define NOT_USED_SET(T, name) FMI2_EXPORT fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t n, const T v[]) \
    { (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK; }
NOT_USED_GET(fmi2Integer, fmi2GetInteger)
NOT_USED_GET(fmi2Boolean, fmi2GetBoolean)
NOT_USED_GET(fmi2String, fmi2GetString)
NOT_USED_SET(fmi2Integer, fmi2SetInteger)
NOT_USED_SET(fmi2Boolean, fmi2SetBoolean)
NOT_USED_SET(fmi2String, fmi2SetString)

/* FMU state (copies of the instance) */
FMI2_EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s)
{
    if (!*s) *s = malloc(sizeof(Instance));
    if (!*s) return fmi2Error;
    memcpy(*s, c, sizeof(Instance));
    return fmi2OK;
}
FMI2_EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { memcpy(c, s, sizeof(Instance)); return fmi2OK; }
FMI2_EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; free(*s); *s = NULL; return fmi2OK; }
FMI2_EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size)
{ (void)c; (void)s; *size = sizeof(Instance); return fmi2OK; }
FMI2_EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size)
{ (void)c; if (size < sizeof(Instance)) return fmi2Error; memcpy(b, s, sizeof(Instance)); return fmi2OK; }
FMI2_EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate *s)
{
    (void)c;
    if (size < sizeof(Instance)) return fmi2Error;
    if (!*s) *s = malloc(sizeof(Instance));
    if (!*s) return fmi2Error;
    memcpy(*s, b, sizeof(Instance));
    return fmi2OK;
}
FMI2_EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
    const fmi2ValueReference z[], size_t nz, const fmi2Real du[], fmi2Real dz[])
{ (void)c; (void)u; (void)nu; (void)z; (void)nz; (void)du; (void)dz; return fmi2Error; }

/* ---- model exchange ---- */
FMI2_EXPORT fmi2Status fmi2EnterEventMode(fmi2Component c) { (void)c; return fmi2OK; }
FMI2_EXPORT fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *e)
{
    (void)c;
    e->newDiscreteStatesNeeded = fmi2False; e->terminateSimulation = fmi2False;
    e->nominalsOfContinuousStatesChanged = fmi2False; e->valuesOfContinuousStatesChanged = fmi2False;
    e->nextEventTimeDefined = fmi2False; e->nextEventTime = 0.0;
    return fmi2OK;
}
FMI2_EXPORT fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { (void)c; return fmi2OK; }
FMI2_EXPORT fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean no_set_state,
    fmi2Boolean *enter_event, fmi2Boolean *terminate)
{ (void)c; (void)no_set_state; *enter_event = fmi2False; *terminate = fmi2False; return fmi2OK; }
FMI2_EXPORT fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) { ((Instance *)c)->time = t; return fmi2OK; }
FMI2_EXPORT fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx)
{
    Instance *c = (Instance *)comp;
    if (nx != NX) return fmi2Error;
    memcpy(c->x, x, sizeof c->x);
    c->dirty = 1;
    return fmi2OK;
}
FMI2_EXPORT fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real dx[], size_t nx)
{
    Instance *c = (Instance *)comp;
    if (nx != NX || refresh(c) != fmi2OK) return fmi2Error;
    memcpy(dx, c->dx, sizeof c->dx);
    return fmi2OK;
}
FMI2_EXPORT fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real g[], size_t n)
{ (void)c; (void)g; return n ? fmi2Error : fmi2OK; }
FMI2_EXPORT fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx)
{
    Instance *c = (Instance *)comp;
    if (nx != NX) return fmi2Error;
    memcpy(x, c->x, sizeof c->x);
    return fmi2OK;
}
FMI2_EXPORT fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{ size_t i; (void)c; for (i = 0; i < nx; i++) x[i] = 1.0; return fmi2OK; }

/* ---- co-simulation: RK4 substeps of at most step_size ---- */
static int rk4(Instance *c, double h)
{
    double k1[NX], k2[NX], k3[NX], k4[NX], y[NX];
    int i;
    if (rhs(c->tau, c->x, k1)) return 1;
    for (i = 0; i < NX; i++) y[i] = c->x[i] + 0.5 * h * k1[i];
    if (rhs(c->tau, y, k2)) return 1;
    for (i = 0; i < NX; i++) y[i] = c->x[i] + 0.5 * h * k2[i];
    if (rhs(c->tau, y, k3)) return 1;
    for (i = 0; i < NX; i++) y[i] = c->x[i] + h * k3[i];
    if (rhs(c->tau, y, k4)) return 1;
    for (i = 0; i < NX; i++) c->x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    return 0;
}

FMI2_EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
    const fmi2Integer order[], const fmi2Real value[])
{ (void)c; (void)vr; (void)order; (void)value; return n ? fmi2Error : fmi2OK; }
FMI2_EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
    const fmi2Integer order[], fmi2Real value[])
{ (void)c; (void)vr; (void)order; (void)value; return n ? fmi2Error : fmi2OK; }
FMI2_EXPORT fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean no_prior)
{
    Instance *c = (Instance *)comp;
    long k, steps = (long)ceil(h / c->step_size - 1e-9);
    (void)no_prior;
    if (steps < 1) steps = 1;
    for (k = 0; k < steps; k++) {
        if (rk4(c, h / (double)steps)) {
            say(c, fmi2Error, "mass matrix is not positive definite");
            return fmi2Error;
        }
    }
    c->time = t + h;
    c->dirty = 1;
    return refresh(c);
}
FMI2_EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
FMI2_EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v)
{ (void)c; (void)s; *v = fmi2OK; return fmi2OK; }
FMI2_EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v)
{ (void)s; *v = ((Instance *)c)->time; return fmi2OK; }
FMI2_EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v)
{ (void)c; (void)s; (void)v; return fmi2Discard; }
FMI2_EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v)
{ (void)c; (void)s; *v = fmi2False; return fmi2OK; }
FMI2_EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v)
{ (void)c; (void)s; (void)v; return fmi2Discard; }
"""


def platform_folder() -> str:
    """The FMI 2.0 binaries folder of this machine (linux64, darwin64, win64)."""
    bits = "64" if sys.maxsize > 2**32 else "32"
    system = {"Linux": "linux", "Darwin": "darwin", "Windows": "win"}.get(platform.system())
    if system is None:
        raise OptionError("target", "fmu", f"expected Linux, macOS or Windows, not {platform.system()}")
    return system + bits


def model_identifier(name: str | None) -> str:
    """A C identifier for the FMU from the arm's name."""
    slug = re.sub(r"[^A-Za-z0-9]+", "_", name or "arm").strip("_")[:40]
    return "flexarm_" + (slug or "arm")


def glue_source(model, guid: str) -> str:
    """The FMI 2.0 C source (includes flexarm_model.c)."""
    start = ", ".join(repr(x) for x in start_state(model))
    head = ["/* FMI 2.0 model exchange / co-simulation wrapper; generated by flexarm codegen. */",
            "#include <stdlib.h>", "#include <string.h>", "#include <math.h>",
            f'#include "{BASENAME}.c"', _FMI_DECLARATIONS,
            f'#define MODEL_GUID "{guid}"', f"#define START_STATE {{{start}}}",
            f"#define DEFAULT_STEP {DEFAULT_STEP!r}"]
    return "\n".join(head) + _GLUE_BODY


def _variable(name, vr, causality, variability, initial, desc, real_attrs) -> str:
    init = f" initial={quoteattr(initial)}" if initial else ""
    attrs = "".join(f" {k}={quoteattr(str(v))}" for k, v in real_attrs.items())
    return (f"    <ScalarVariable name={quoteattr(name)} valueReference=\"{vr}\" "
            f"description={quoteattr(desc)} causality=\"{causality}\" variability=\"{variability}\"{init}>"
            f"<Real{attrs}/></ScalarVariable>")


def model_description(model, identifier: str, guid: str) -> str:
    """modelDescription.xml (variables in the order of the table in the module docstring)."""
    nq, n = model.nq, model.n_links
    start = start_state(model)
    names = list(model.q_names) + [f"rate.{s}" for s in model.q_names]
    var = []
    for k, nm in enumerate(names):
        what = "joint angle (rad)" if k % nq < n else "elastic coordinate (m)"
        var.append(_variable(nm, k, "output", "continuous", "exact",
                             ("rate of " if k >= nq else "") + what, {"start": start[k]}))
    for k, nm in enumerate(names):
        var.append(_variable(f"der({nm})", 2 * nq + k, "local", "continuous", "calculated",
                             f"time derivative of {nm}", {"derivative": k + 1}))
    for i in range(n):
        var.append(_variable(f"tau{i + 1}", 4 * nq + i, "input", "continuous", None,
                             f"torque of joint {i + 1} (N m)", {"start": 0.0}))
    for j, axis in enumerate("xy"):
        var.append(_variable(f"ee.{axis}", 4 * nq + n + j, "output", "continuous", "calculated",
                             f"end-effector {axis} (m, world)", {}))
    var.append(_variable("step_size", 4 * nq + n + 2, "parameter", "fixed", "exact",
                         "co-simulation: largest internal Runge-Kutta 4 step (s)",
                         {"start": DEFAULT_STEP}))
    index = {k: k + 1 for k in range(len(var))}
    outputs = list(range(2 * nq)) + [4 * nq + n, 4 * nq + n + 1]
    derivs = list(range(2 * nq, 4 * nq))
    initial = sorted(derivs + [4 * nq + n, 4 * nq + n + 1])

    def unknowns(ks):
        return "\n".join(f"      <Unknown index=\"{index[k]}\"/>" for k in ks)

    title = quoteattr(model.spec.name or "arm")
    return "\n".join([
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="2.0" modelName={title} guid="{guid}" '
        f'description="flexible-link arm, generated by flexarm codegen" generationTool="flexarm" '
        f'numberOfEventIndicators="0">',
        f'  <ModelExchange modelIdentifier="{identifier}" canNotUseMemoryManagementFunctions="true" '
        f'canGetAndSetFMUstate="true" canSerializeFMUstate="true"/>',
        f'  <CoSimulation modelIdentifier="{identifier}" canHandleVariableCommunicationStepSize="true" '
        f'canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true"/>',
        '  <DefaultExperiment startTime="0.0" stopTime="1.0"/>',
        "  <ModelVariables>", *var, "  </ModelVariables>",
        "  <ModelStructure>",
        "    <Outputs>", unknowns(outputs), "    </Outputs>",
        "    <Derivatives>", unknowns(derivs), "    </Derivatives>",
        "    <InitialUnknowns>", unknowns(initial), "    </InitialUnknowns>",
        "  </ModelStructure>", "</fmiModelDescription>", ""])


def write_fmu(derivation, out_dir) -> Path:
    """Build ``<identifier>.fmu`` in ``out_dir`` (which already holds the C target)."""
    out = Path(out_dir)
    model = derivation.model
    identifier = model_identifier(model.spec.name)
    source = (out / f"{BASENAME}.c").read_text()
    guid = "{" + str(uuid.UUID(hashlib.sha256(source.encode()).hexdigest()[:32])) + "}"
    (out / GLUE).write_text(glue_source(model, guid))
    build = out / "fmu_build"
    shutil.rmtree(build, ignore_errors=True)
    binaries = build / "binaries" / platform_folder()
    binaries.mkdir(parents=True)
    ext = {"linux": ".so", "darwin": ".dylib", "win": ".dll"}[re.sub(r"\d+", "", platform_folder())]
    lib = binaries / (identifier + ext)
    cmd = [compiler(), *default_flags(len(source)), "-shared", "-o", str(lib), str(out / GLUE), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=out)
    if res.returncode != 0:
        raise ModelError(f"compiling the FMU: {res.stderr.strip()[-400:]}")
    fmu = out / f"{identifier}.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", model_description(model, identifier, guid))
        z.write(lib, f"binaries/{platform_folder()}/{lib.name}")
        for name in (GLUE, f"{BASENAME}.c", f"{BASENAME}.h"):
            z.write(out / name, f"sources/{name}")
    shutil.rmtree(build, ignore_errors=True)
    return fmu
