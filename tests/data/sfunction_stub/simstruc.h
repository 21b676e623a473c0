/* A stand-in for Simulink's simstruc.h, written for flexarm's tests: just enough of the level-2
 * S-function API (as documented by MathWorks) for the generated S-function to compile and run
 * as plain C, so that it cannot rot where MATLAB is absent. Not a Simulink replacement. */
#ifndef FLEXARM_SIMSTRUC_STUB_H
#define FLEXARM_SIMSTRUC_STUB_H
#include <stddef.h>

typedef double real_T;
typedef int int_T;
typedef const real_T *const *InputRealPtrsType;

typedef struct { size_t n; double *pr; } mxArray;
static size_t mxGetNumberOfElements(const mxArray *a) { return a->n; }
static double *mxGetPr(const mxArray *a) { return a->pr; }

typedef struct SimStruct {
    int n_params, n_params_given, n_cont, n_disc, n_in, n_out, n_sample_times, options;
    int in_width[4], out_width[4], feedthrough[4];
    const mxArray *params[4];
    double *x, *dx, sample_time, offset_time;
    const real_T *in_ptrs[64];
    real_T *out[4];
    const char *error;
} SimStruct;

#define SS_OPTION_EXCEPTION_FREE_CODE 1
#define CONTINUOUS_SAMPLE_TIME 0.0
#define ssSetNumSFcnParams(S, n) ((S)->n_params = (n))
#define ssGetNumSFcnParams(S) ((S)->n_params)
#define ssGetSFcnParamsCount(S) ((S)->n_params_given)
#define ssGetSFcnParam(S, i) ((S)->params[i])
#define ssSetNumContStates(S, n) ((S)->n_cont = (n))
#define ssSetNumDiscStates(S, n) ((S)->n_disc = (n))
#define ssSetNumInputPorts(S, n) ((S)->n_in = (n), 1)
#define ssSetInputPortWidth(S, p, w) ((S)->in_width[p] = (w))
#define ssSetInputPortDirectFeedThrough(S, p, f) ((S)->feedthrough[p] = (f))
#define ssSetNumOutputPorts(S, n) ((S)->n_out = (n), 1)
#define ssSetOutputPortWidth(S, p, w) ((S)->out_width[p] = (w))
#define ssSetNumSampleTimes(S, n) ((S)->n_sample_times = (n))
#define ssSetOptions(S, o) ((S)->options = (o))
#define ssSetSampleTime(S, i, t) ((void)(i), (S)->sample_time = (t))
#define ssSetOffsetTime(S, i, t) ((void)(i), (S)->offset_time = (t))
#define ssGetContStates(S) ((S)->x)
#define ssGetdX(S) ((S)->dx)
#define ssGetInputPortRealSignalPtrs(S, p) ((void)(p), (InputRealPtrsType)(S)->in_ptrs)
#define ssGetOutputPortRealSignal(S, p) ((S)->out[p])
#define ssSetErrorStatus(S, msg) ((S)->error = (msg))
#endif
