/* Test driver for the VehiclePlant binary: dlopen()s it, resolves every fmi2* function and runs
 *
 *   fmi_driver LIBRARY script         scripted call sequences: every function in every instance
 *                                     state (the FMI 2.0 Co-Simulation table), every error path
 *                                     of fmi2_wrapper.c and every refusal of vm_validate that
 *                                     in-range values can reach, and the legal paths
 *   fmi_driver LIBRARY sim SECONDS    one run from v0 = 20 m/s, 10 ms steps, steering and braking
 *   fmi_driver LIBRARY cycles N       N times instantiate, initialize, step, FMU state, free
 *   fmi_driver LIBRARY selftest-FAULT a deliberate fault, to show that the checker in use is live:
 *                                     overflow (a heap overflow in the driver), fmu-overflow
 *                                     (fmi2GetReal writing past a short array), signed-overflow
 *                                     (in the driver), fmu-misaligned (fmi2GetReal storing to a
 *                                     misaligned address), fmu-leak (an FMU state never freed)
 *
 * Each call's status is compared with the expected one; an expected error must also reach the
 * logger (status fmi2Error, category logStatusError, the expected words in the message). The run
 * ends with one line "fmi_driver: MODE: N checks, F failures" and exits 1 on any failure (2 on a
 * usage error). The GUID and the value references come from the generated vm_variables.h, the
 * variables' ranges from the generated table (vm_variables.c), so the driver always matches the
 * library built next to it. Everything the driver allocates is freed (the library is dlclose()d
 * at the end), so a leak report points at the FMU. No global mutable state: a Driver context is
 * passed around and is the logger's componentEnvironment.
 */
#define _POSIX_C_SOURCE 200809L

#include <dlfcn.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"
#include "vm_variables.h"

#define FMI2_FUNCTIONS(X)                                                                         \
    X(GetTypesPlatform) X(GetVersion) X(SetDebugLogging) X(Instantiate) X(FreeInstance)           \
    X(SetupExperiment) X(EnterInitializationMode) X(ExitInitializationMode) X(Terminate) X(Reset) \
    X(GetReal) X(GetInteger) X(GetBoolean) X(GetString) X(SetReal) X(SetInteger) X(SetBoolean)   \
    X(SetString) X(GetFMUstate) X(SetFMUstate) X(FreeFMUstate) X(SerializedFMUstateSize)         \
    X(SerializeFMUstate) X(DeSerializeFMUstate) X(GetDirectionalDerivative)                       \
    X(SetRealInputDerivatives) X(GetRealOutputDerivatives) X(DoStep) X(CancelStep) X(GetStatus)   \
    X(GetRealStatus) X(GetIntegerStatus) X(GetBooleanStatus) X(GetStringStatus)

typedef struct {
    void *handle;
#define X(name) fmi2##name##TYPE *name;
    FMI2_FUNCTIONS(X)
#undef X
} Api;

enum { LOG_MAGIC = 0x4c6f6721 };

/* What the logger has received (it finds this through componentEnvironment). */
typedef struct {
    unsigned magic;
    long messages, errors, unnamed;
    fmi2Status last_status;
    char last_category[40];
    char last_message[600];
    FILE *echo; /* every message is printed here too, unless NULL */
} LogBook;

typedef struct {
    Api api;
    LogBook log;
    fmi2CallbackFunctions cb;
    VmModel *starts; /* every parameter and input at its start value */
    fmi2ValueReference outputs[VM_N_VARIABLES];
    size_t n_outputs;
    long checks, failures;
} Driver;

/* The driver's instance states, in the order they are reached. */
typedef enum {
    S_INSTANTIATED,
    S_INITIALIZATION,
    S_STEP_COMPLETE,
    S_TERMINATED,
    S_ERROR,
    N_STATES
} State;
static const char *const STATE_NAMES[N_STATES] = {"instantiated", "initializationMode",
                                                  "stepComplete", "terminated", "error"};

typedef enum { WANT_OK, WANT_DISCARD, WANT_ERROR, WANT_ERROR_UNLOGGED } Want;

static const char RESOURCES[] = "file:///nonexistent/VehiclePlant/resources";
static const char ILLEGAL[] = "illegal call sequence";
static const double H = 0.01; /* communication step */

/* ---- logging and checking ---- */

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    LogBook *log = (LogBook *)env;
    if (log == NULL || log->magic != LOG_MAGIC) {
        fprintf(stderr, "fmi_driver: the logger got componentEnvironment %p, not the driver's\n",
                env);
        abort();
    }
    log->messages++;
    log->errors += status == fmi2Error;
    log->unnamed += instance == NULL || instance[0] == '\0';
    log->last_status = status;
    snprintf(log->last_category, sizeof log->last_category, "%s", category ? category : "(NULL)");
    snprintf(log->last_message, sizeof log->last_message, "%s", message ? message : "(NULL)");
    if (log->echo != NULL) {
        fprintf(log->echo, "log %d %s: %s\n", (int)status, log->last_category, log->last_message);
    }
}

static void *no_memory(size_t nobj, size_t size) {
    (void)nobj;
    (void)size;
    return NULL;
}

/* Serves an instance (the model, the callbacks and a 128-byte name) but not an FMU state (the
 * model and a few fields), to reach the FMU-state functions' out-of-memory answers. */
static void *no_memory_for_states(size_t nobj, size_t size) {
    return nobj * size < sizeof(VmModel) + 96 ? NULL : calloc(nobj, size);
}

#if defined(__GNUC__)
__attribute__((format(printf, 4, 5)))
#endif
static void failed(Driver *d, int line, const char *what, const char *fmt, ...) {
    d->failures++;
    fprintf(stderr, "FAIL fmi_driver.c:%d: %s: ", line, what);
    va_list args;
    va_start(args, fmt);
    vfprintf(stderr, fmt, args);
    va_end(args);
    fputc('\n', stderr);
}

static void check_true(Driver *d, int line, const char *what, int ok) {
    d->checks++;
    if (!ok) {
        failed(d, line, what, "is false");
    }
}

#define CHECK_TRUE(d, cond) check_true((d), __LINE__, #cond, (cond))

/* Compares a status with the expectation; an expected error must have been logged (unless the
 * call had no instance to log through) and the message must contain both fragments. */
static void check_status(Driver *d, int line, const char *what, fmi2Status got, Want want,
                         long errors_before, const char *fragment, const char *fragment2) {
    d->checks++;
    const long new_errors = d->log.errors - errors_before;
    const fmi2Status expected = want == WANT_OK        ? fmi2OK
                                : want == WANT_DISCARD ? fmi2Discard
                                                       : fmi2Error;
    if (got != expected) {
        failed(d, line, what, "status %d, expected %d (last message: '%s')", (int)got,
               (int)expected, new_errors ? d->log.last_message : "");
        return;
    }
    if (want == WANT_OK || want == WANT_DISCARD || want == WANT_ERROR_UNLOGGED) {
        if (new_errors != 0) {
            failed(d, line, what, "logged an error: '%s'", d->log.last_message);
        }
        return;
    }
    if (new_errors < 1 || d->log.last_status != fmi2Error ||
        strcmp(d->log.last_category, "logStatusError") != 0) {
        failed(d, line, what, "fmi2Error without a logged error message");
        return;
    }
    if ((fragment && !strstr(d->log.last_message, fragment)) ||
        (fragment2 && !strstr(d->log.last_message, fragment2))) {
        failed(d, line, what, "message '%s' lacks '%s'%s%s", d->log.last_message, fragment,
               fragment2 ? " / " : "", fragment2 ? fragment2 : "");
    }
}

#define CHECK(d, want, fragment, call)                                                      \
    do {                                                                                    \
        const long errors_before_ = (d)->log.errors;                                        \
        const fmi2Status got_ = (call);                                                     \
        check_status((d), __LINE__, #call, got_, (want), errors_before_, (fragment), NULL); \
    } while (0)
#define CHECK_OK(d, call) CHECK(d, WANT_OK, NULL, call)

/* fmi2Instantiate must refuse: NULL, with a logged error containing fragment unless unlogged. */
static void check_refused(Driver *d, int line, const char *what, fmi2Component got, int logged,
                          long errors_before, const char *fragment) {
    d->checks++;
    if (got != NULL) {
        failed(d, line, what, "returned an instance");
        d->api.FreeInstance(got);
        return;
    }
    if (logged && (d->log.errors == errors_before || !strstr(d->log.last_message, fragment))) {
        failed(d, line, what, "no logged error with '%s' (last: '%s')", fragment,
               d->log.last_message);
    }
}

#define CHECK_REFUSED(d, logged, fragment, call)                                         \
    do {                                                                                 \
        const long errors_before_ = (d)->log.errors;                                     \
        fmi2Component got_ = (call);                                                     \
        check_refused((d), __LINE__, #call, got_, (logged), errors_before_, (fragment)); \
    } while (0)

/* ---- helpers ---- */

static fmi2Component instantiate(Driver *d, const char *name) {
    const long errors_before = d->log.errors;
    fmi2Component c = d->api.Instantiate(name, fmi2CoSimulation, VM_GUID, RESOURCES, &d->cb,
                                         fmi2False, fmi2False);
    d->checks++;
    if (c == NULL || d->log.errors != errors_before) {
        failed(d, __LINE__, "fmi2Instantiate", "no instance (last message: '%s')",
               d->log.last_message);
        if (c != NULL) {
            d->api.FreeInstance(c);
        }
        return NULL;
    }
    return c;
}

static double start_value(const Driver *d, const VmVariable *v) {
    return *(const double *)((const char *)d->starts + v->offset);
}

static void set1(Driver *d, int line, fmi2Component c, fmi2ValueReference vr, double value,
                 Want want, const char *fragment) {
    const long errors_before = d->log.errors;
    const fmi2Status got = d->api.SetReal(c, &vr, 1, &value);
    char what[160];
    snprintf(what, sizeof what, "fmi2SetReal(vr %u = %.17g)", vr, value);
    check_status(d, line, what, got, want, errors_before, fragment, NULL);
}

static double get1(Driver *d, int line, fmi2Component c, fmi2ValueReference vr) {
    double value = NAN;
    const long errors_before = d->log.errors;
    const fmi2Status got = d->api.GetReal(c, &vr, 1, &value);
    char what[80];
    snprintf(what, sizeof what, "fmi2GetReal(vr %u)", vr);
    check_status(d, line, what, got, WANT_OK, errors_before, NULL, NULL);
    return value;
}

/* Setup at t = 0 (no stop time), initialization with the parameters set so far. */
static void initialize(Driver *d, fmi2Component c) {
    CHECK_OK(d, d->api.SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK_OK(d, d->api.EnterInitializationMode(c));
    CHECK_OK(d, d->api.ExitInitializationMode(c));
}

/* The manoeuvre's inputs at time t: a steering sine, then braking, then a little drive torque
 * (period 10 s). */
static void manoeuvre(double t, double u[3]) {
    const double phase = fmod(t, 10.0);
    u[0] = (phase >= 1.0 && phase < 5.0) ? 1.5 * sin(2.0 * 3.141592653589793 * (phase - 1.0) / 4.0)
                                         : 0.0;
    u[1] = (phase >= 6.0 && phase < 8.0) ? 6.0 : 0.0;
    u[2] = phase >= 8.0 ? 300.0 : 0.0;
}

static const fmi2ValueReference INPUT_VRS[3] = {VM_VR_STEERING_WHEEL_ANGLE_CMD,
                                                VM_VR_BRAKE_DECEL_DEMAND, VM_VR_DRIVE_TORQUE};

/* n steps of H from t with the manoeuvre; the outputs at the end go to y (every output). */
static double run_steps(Driver *d, fmi2Component c, double t, long n, double *y) {
    for (long k = 0; k < n; ++k) {
        double u[3];
        manoeuvre(t, u);
        CHECK_OK(d, d->api.SetReal(c, INPUT_VRS, 3, u));
        CHECK_OK(d, d->api.DoStep(c, t, H, fmi2True));
        t += H;
    }
    if (y != NULL) {
        CHECK_OK(d, d->api.GetReal(c, d->outputs, d->n_outputs, y));
    }
    return t;
}

static void check_same(Driver *d, int line, const char *what, const double *a, const double *b) {
    d->checks++;
    if (memcmp(a, b, d->n_outputs * sizeof(double)) != 0) {
        failed(d, line, what, "the outputs differ");
    }
}

/* Parameters within the table's ranges that vm_validate accepts but whose solution diverges:
 * a load sensitivity so strong for the nominal load that the peak friction is negative at the
 * static wheel loads; with steering, the solution grows without bound within 1 s. */
static const struct {
    fmi2ValueReference vr;
    double value;
} UNSTABLE[] = {{VM_VR_TIRE_LOAD_SENSITIVITY, -0.45}, {VM_VR_TIRE_NOMINAL_LOAD, 500.0},
                {VM_VR_V0, 20.0}};

typedef struct {
    fmi2Component c;
    double t;
} Inst;

/* A new instance brought into state s (c is NULL on failure, which is counted). */
static Inst reach(Driver *d, State s) {
    Inst inst = {instantiate(d, STATE_NAMES[s]), 0.0};
    if (inst.c == NULL) {
        return inst;
    }
    if (s == S_ERROR) {
        for (size_t i = 0; i < sizeof UNSTABLE / sizeof UNSTABLE[0]; ++i) {
            set1(d, __LINE__, inst.c, UNSTABLE[i].vr, UNSTABLE[i].value, WANT_OK, NULL);
        }
        initialize(d, inst.c);
        set1(d, __LINE__, inst.c, VM_VR_STEERING_WHEEL_ANGLE_CMD, 2.0, WANT_OK, NULL);
        fmi2Status status = fmi2OK;
        const long errors_before = d->log.errors;
        for (int k = 0; k < 100 && status == fmi2OK; ++k) {
            status = d->api.DoStep(inst.c, inst.t, H, fmi2True);
            inst.t += H;
        }
        check_status(d, __LINE__, "fmi2DoStep into a non-finite solution", status, WANT_ERROR,
                     errors_before, "not finite", NULL);
        return inst;
    }
    if (s >= S_INITIALIZATION) {
        CHECK_OK(d, d->api.SetupExperiment(inst.c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
        CHECK_OK(d, d->api.EnterInitializationMode(inst.c));
    }
    if (s >= S_STEP_COMPLETE) {
        CHECK_OK(d, d->api.ExitInitializationMode(inst.c));
        CHECK_OK(d, d->api.DoStep(inst.c, 0.0, H, fmi2True));
        inst.t = H;
    }
    if (s >= S_TERMINATED) {
        CHECK_OK(d, d->api.Terminate(inst.c));
    }
    return inst;
}

static fmi2FMUstate take_state(Driver *d, fmi2Component c) {
    fmi2FMUstate state = NULL;
    CHECK_OK(d, d->api.GetFMUstate(c, &state));
    return state;
}

static void drop_state(Driver *d, fmi2Component c, fmi2FMUstate state) {
    CHECK_OK(d, d->api.FreeFMUstate(c, &state));
    CHECK_TRUE(d, state == NULL);
}

/* ---- every function in every state (FMI 2.0 sec. 4.2.4) ---- */

typedef fmi2Status Probe(Driver *d, const Inst *inst);

static fmi2Status p_debug_logging(Driver *d, const Inst *i) {
    return d->api.SetDebugLogging(i->c, fmi2False, 0, NULL);
}
static fmi2Status p_setup(Driver *d, const Inst *i) {
    return d->api.SetupExperiment(i->c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
}
static fmi2Status p_enter_init(Driver *d, const Inst *i) {
    return d->api.EnterInitializationMode(i->c);
}
static fmi2Status p_exit_init(Driver *d, const Inst *i) {
    return d->api.ExitInitializationMode(i->c);
}
static fmi2Status p_terminate(Driver *d, const Inst *i) {
    return d->api.Terminate(i->c);
}
static fmi2Status p_reset(Driver *d, const Inst *i) {
    return d->api.Reset(i->c);
}

static fmi2Status p_get_real(Driver *d, const Inst *i) {
    const fmi2ValueReference vr = VM_VR_SPEED;
    double v;
    return d->api.GetReal(i->c, &vr, 1, &v);
}
static fmi2Status p_get_integer(Driver *d, const Inst *i) {
    return d->api.GetInteger(i->c, NULL, 0, NULL);
}
static fmi2Status p_get_boolean(Driver *d, const Inst *i) {
    return d->api.GetBoolean(i->c, NULL, 0, NULL);
}
static fmi2Status p_get_string(Driver *d, const Inst *i) {
    return d->api.GetString(i->c, NULL, 0, NULL);
}
static fmi2Status p_set_real(Driver *d, const Inst *i) {
    const fmi2ValueReference vr = VM_VR_STEERING_WHEEL_ANGLE_CMD;
    const double v = 0.0;
    return d->api.SetReal(i->c, &vr, 1, &v);
}
static fmi2Status p_set_integer(Driver *d, const Inst *i) {
    return d->api.SetInteger(i->c, NULL, 0, NULL);
}
static fmi2Status p_set_boolean(Driver *d, const Inst *i) {
    return d->api.SetBoolean(i->c, NULL, 0, NULL);
}
static fmi2Status p_set_string(Driver *d, const Inst *i) {
    return d->api.SetString(i->c, NULL, 0, NULL);
}

static fmi2Status p_get_state(Driver *d, const Inst *i) {
    fmi2FMUstate state = NULL;
    const fmi2Status status = d->api.GetFMUstate(i->c, &state);
    if (state != NULL) {
        drop_state(d, i->c, state);
    }
    return status;
}
static fmi2Status p_set_state(Driver *d, const Inst *i) {
    fmi2FMUstate state = take_state(d, i->c);
    const fmi2Status status = d->api.SetFMUstate(i->c, state);
    drop_state(d, i->c, state);
    return status;
}
static fmi2Status p_free_state(Driver *d, const Inst *i) {
    fmi2FMUstate state = take_state(d, i->c);
    const fmi2Status status = d->api.FreeFMUstate(i->c, &state);
    CHECK_TRUE(d, state == NULL);
    return status;
}
static fmi2Status p_state_size(Driver *d, const Inst *i) {
    fmi2FMUstate state = take_state(d, i->c);
    size_t size = 0;
    const fmi2Status status = d->api.SerializedFMUstateSize(i->c, state, &size);
    drop_state(d, i->c, state);
    return status;
}
static fmi2Status p_serialize(Driver *d, const Inst *i) {
    fmi2FMUstate state = take_state(d, i->c);
    size_t size = 0;
    CHECK_OK(d, d->api.SerializedFMUstateSize(i->c, state, &size));
    fmi2Byte *bytes = malloc(size ? size : 1);
    const fmi2Status status = d->api.SerializeFMUstate(i->c, state, bytes, size);
    free(bytes);
    drop_state(d, i->c, state);
    return status;
}
static fmi2Status p_deserialize(Driver *d, const Inst *i) {
    fmi2FMUstate state = take_state(d, i->c), copy = NULL;
    size_t size = 0;
    CHECK_OK(d, d->api.SerializedFMUstateSize(i->c, state, &size));
    fmi2Byte *bytes = malloc(size ? size : 1);
    CHECK_OK(d, d->api.SerializeFMUstate(i->c, state, bytes, size));
    const fmi2Status status = d->api.DeSerializeFMUstate(i->c, bytes, size, &copy);
    free(bytes);
    if (copy != NULL) {
        drop_state(d, i->c, copy);
    }
    drop_state(d, i->c, state);
    return status;
}
static fmi2Status p_directional(Driver *d, const Inst *i) {
    const fmi2ValueReference unknown = VM_VR_SPEED, known = VM_VR_DRIVE_TORQUE;
    const double dv_known = 1.0;
    double dv_unknown = 0.0;
    return d->api.GetDirectionalDerivative(i->c, &unknown, 1, &known, 1, &dv_known, &dv_unknown);
}
static fmi2Status p_input_derivatives(Driver *d, const Inst *i) {
    return d->api.SetRealInputDerivatives(i->c, NULL, 0, NULL, NULL);
}
static fmi2Status p_output_derivatives(Driver *d, const Inst *i) {
    return d->api.GetRealOutputDerivatives(i->c, NULL, 0, NULL, NULL);
}
static fmi2Status p_do_step(Driver *d, const Inst *i) {
    return d->api.DoStep(i->c, i->t, H, fmi2True);
}
static fmi2Status p_cancel_step(Driver *d, const Inst *i) {
    return d->api.CancelStep(i->c);
}
static fmi2Status p_status(Driver *d, const Inst *i) {
    fmi2Status v;
    return d->api.GetStatus(i->c, fmi2DoStepStatus, &v);
}
static fmi2Status p_real_status(Driver *d, const Inst *i) {
    fmi2Real v;
    return d->api.GetRealStatus(i->c, fmi2LastSuccessfulTime, &v);
}
static fmi2Status p_integer_status(Driver *d, const Inst *i) {
    fmi2Integer v;
    return d->api.GetIntegerStatus(i->c, fmi2PendingStatus, &v);
}
static fmi2Status p_boolean_status(Driver *d, const Inst *i) {
    fmi2Boolean v;
    return d->api.GetBooleanStatus(i->c, fmi2Terminated, &v);
}
static fmi2Status p_string_status(Driver *d, const Inst *i) {
    fmi2String v;
    return d->api.GetStringStatus(i->c, fmi2PendingStatus, &v);
}

#define IN (1u << S_INSTANTIATED)
#define INIT (1u << S_INITIALIZATION)
#define DONE (1u << S_STEP_COMPLETE)
#define TERM (1u << S_TERMINATED)
#define ERR (1u << S_ERROR)

/* Where each function is legal in the FMI 2.0 Co-Simulation state table (doStep is
 * synchronous: stepInProgress, stepFailed and stepCanceled never occur, so fmi2CancelStep is
 * legal nowhere) and what it answers there; an illegal call answers fmi2Error with a logged
 * "illegal call sequence" naming the function (fmi2CancelStep may say instead that there is no
 * step to cancel: the standard asks for fmi2Error and a message). fmi2FreeInstance ends every
 * case. */
static const struct {
    const char *name;
    unsigned legal;
    Want answer;
    const char *fragment; /* of the message of a legal call that answers fmi2Error */
    Probe *probe;
    int any_message; /* an illegal call may explain itself in other words than ILLEGAL */
} PROBES[] = {
    {"fmi2SetDebugLogging", IN | INIT | DONE | TERM | ERR, WANT_OK, NULL, p_debug_logging, 0},
    {"fmi2SetupExperiment", IN, WANT_OK, NULL, p_setup, 0},
    {"fmi2EnterInitializationMode", IN, WANT_OK, NULL, p_enter_init, 0},
    {"fmi2ExitInitializationMode", INIT, WANT_OK, NULL, p_exit_init, 0},
    {"fmi2Terminate", DONE, WANT_OK, NULL, p_terminate, 0},
    {"fmi2Reset", IN | INIT | DONE | TERM | ERR, WANT_OK, NULL, p_reset, 0},
    {"fmi2GetReal", INIT | DONE | TERM | ERR, WANT_OK, NULL, p_get_real, 0},
    {"fmi2GetInteger", INIT | DONE | TERM | ERR, WANT_OK, NULL, p_get_integer, 0},
    {"fmi2GetBoolean", INIT | DONE | TERM | ERR, WANT_OK, NULL, p_get_boolean, 0},
    {"fmi2GetString", INIT | DONE | TERM | ERR, WANT_OK, NULL, p_get_string, 0},
    {"fmi2SetReal", IN | INIT | DONE, WANT_OK, NULL, p_set_real, 0},
    {"fmi2SetInteger", IN | INIT | DONE, WANT_OK, NULL, p_set_integer, 0},
    {"fmi2SetBoolean", IN | INIT | DONE, WANT_OK, NULL, p_set_boolean, 0},
    {"fmi2SetString", IN | INIT | DONE, WANT_OK, NULL, p_set_string, 0},
    {"fmi2GetFMUstate", IN | INIT | DONE | TERM | ERR, WANT_OK, NULL, p_get_state, 0},
    {"fmi2SetFMUstate", IN | INIT | DONE | TERM | ERR, WANT_OK, NULL, p_set_state, 0},
    {"fmi2FreeFMUstate", IN | INIT | DONE | TERM | ERR, WANT_OK, NULL, p_free_state, 0},
    {"fmi2SerializedFMUstateSize", IN | INIT | DONE | TERM | ERR, WANT_OK, NULL, p_state_size, 0},
    {"fmi2SerializeFMUstate", IN | INIT | DONE | TERM | ERR, WANT_OK, NULL, p_serialize, 0},
    {"fmi2DeSerializeFMUstate", IN | INIT | DONE | TERM | ERR, WANT_OK, NULL, p_deserialize, 0},
    {"fmi2GetDirectionalDerivative", INIT | DONE | TERM | ERR, WANT_ERROR, "not provided",
     p_directional, 0},
    {"fmi2SetRealInputDerivatives", IN | INIT | DONE, WANT_OK, NULL, p_input_derivatives, 0},
    {"fmi2GetRealOutputDerivatives", DONE | TERM | ERR, WANT_OK, NULL, p_output_derivatives, 0},
    {"fmi2DoStep", DONE, WANT_OK, NULL, p_do_step, 0},
    {"fmi2CancelStep", 0, WANT_ERROR, NULL, p_cancel_step, 1},
    {"fmi2GetStatus", DONE | TERM, WANT_OK, NULL, p_status, 0},
    {"fmi2GetRealStatus", DONE | TERM, WANT_OK, NULL, p_real_status, 0},
    {"fmi2GetIntegerStatus", DONE | TERM, WANT_DISCARD, NULL, p_integer_status, 0},
    {"fmi2GetBooleanStatus", DONE | TERM, WANT_OK, NULL, p_boolean_status, 0},
    {"fmi2GetStringStatus", DONE | TERM, WANT_DISCARD, NULL, p_string_status, 0},
};

static void script_state_table(Driver *d) {
    for (int s = 0; s < N_STATES; ++s) {
        for (size_t k = 0; k < sizeof PROBES / sizeof PROBES[0]; ++k) {
            Inst inst = reach(d, (State)s);
            if (inst.c == NULL) {
                continue;
            }
            const int legal = (PROBES[k].legal >> s) & 1u;
            char what[120];
            snprintf(what, sizeof what, "%s in state %s (%s)", PROBES[k].name, STATE_NAMES[s],
                     legal ? "legal" : "illegal");
            const long errors_before = d->log.errors;
            const fmi2Status got = PROBES[k].probe(d, &inst);
            if (legal) {
                check_status(d, __LINE__, what, got, PROBES[k].answer, errors_before,
                             PROBES[k].fragment, NULL);
            } else {
                check_status(d, __LINE__, what, got, WANT_ERROR, errors_before,
                             PROBES[k].any_message ? NULL : ILLEGAL, PROBES[k].name);
            }
            d->api.FreeInstance(inst.c);
        }
    }
}

/* ---- error paths, function by function ---- */

static void script_inquiry(Driver *d) {
    CHECK_TRUE(d, strcmp(d->api.GetTypesPlatform(), "default") == 0);
    CHECK_TRUE(d, strcmp(d->api.GetVersion(), "2.0") == 0);
}

static void script_instantiate(Driver *d) {
    const Api *a = &d->api;
    fmi2CallbackFunctions cb = d->cb;
    CHECK_REFUSED(d, 0, NULL,
                  a->Instantiate("x", fmi2CoSimulation, VM_GUID, RESOURCES, NULL, 0, 0));
    cb.allocateMemory = NULL;
    CHECK_REFUSED(d, 1, "allocateMemory",
                  a->Instantiate("x", fmi2CoSimulation, VM_GUID, RESOURCES, &cb, 0, 0));
    cb = d->cb;
    cb.freeMemory = NULL;
    CHECK_REFUSED(d, 1, "freeMemory",
                  a->Instantiate("x", fmi2CoSimulation, VM_GUID, RESOURCES, &cb, 0, 0));
    cb = d->cb;
    cb.logger = NULL;
    CHECK_REFUSED(d, 0, NULL, a->Instantiate("x", fmi2CoSimulation, "{bad}", RESOURCES, &cb, 0, 0));
    CHECK_REFUSED(d, 1, "instanceName",
                  a->Instantiate(NULL, fmi2CoSimulation, VM_GUID, RESOURCES, &d->cb, 0, 0));
    CHECK_REFUSED(d, 1, "instanceName",
                  a->Instantiate("", fmi2CoSimulation, VM_GUID, RESOURCES, &d->cb, 0, 0));
    CHECK_REFUSED(d, 1, "Co-Simulation",
                  a->Instantiate("x", fmi2ModelExchange, VM_GUID, RESOURCES, &d->cb, 0, 0));
    CHECK_REFUSED(d, 1, "Co-Simulation",
                  a->Instantiate("x", (fmi2Type)7, VM_GUID, RESOURCES, &d->cb, 0, 0));
    CHECK_REFUSED(d, 1, "GUID",
                  a->Instantiate("x", fmi2CoSimulation, NULL, RESOURCES, &d->cb, 0, 0));
    CHECK_REFUSED(d, 1, "GUID", a->Instantiate("x", fmi2CoSimulation, "", RESOURCES, &d->cb, 0, 0));
    CHECK_REFUSED(d, 1, "GUID",
                  a->Instantiate("x", fmi2CoSimulation, "{00000000-0000-4000-8000-000000000000}",
                                 RESOURCES, &d->cb, 0, 0));
    char guid[64];
    snprintf(guid, sizeof guid, "%s", VM_GUID);
    guid[strlen(guid) - 2] ^= 1; /* one character off */
    CHECK_REFUSED(d, 1, "GUID",
                  a->Instantiate("x", fmi2CoSimulation, guid, RESOURCES, &d->cb, 0, 0));
    snprintf(guid, sizeof guid, "%s ", VM_GUID); /* a prefix match is not a match */
    CHECK_REFUSED(d, 1, "GUID",
                  a->Instantiate("x", fmi2CoSimulation, guid, RESOURCES, &d->cb, 0, 0));
    /* A message quoting '%' directives must reach the logger without them. */
    CHECK_REFUSED(d, 1, "GUID",
                  a->Instantiate("x", fmi2CoSimulation, "%s%n%s%n", RESOURCES, &d->cb, 0, 0));
    CHECK_TRUE(d, strchr(d->log.last_message, '%') == NULL);
    cb = d->cb;
    cb.allocateMemory = no_memory;
    CHECK_REFUSED(d, 1, "out of memory",
                  a->Instantiate("x", fmi2CoSimulation, VM_GUID, RESOURCES, &cb, 0, 0));

    /* Legal: no resource location, visible and logging on, a long name, two instances at once. */
    fmi2Component c =
        a->Instantiate("x", fmi2CoSimulation, VM_GUID, NULL, &d->cb, fmi2True, fmi2True);
    CHECK_TRUE(d, c != NULL);
    a->FreeInstance(c);
    char name[300];
    memset(name, 'n', sizeof name - 1);
    name[sizeof name - 1] = '\0';
    c = instantiate(d, name);
    fmi2Component c2 = instantiate(d, "second");
    if (c != NULL) {
        initialize(d, c);
        CHECK(d, WANT_ERROR, "communicationStepSize", a->DoStep(c, 0.0, -1.0, fmi2True));
        a->FreeInstance(c);
    }
    if (c2 != NULL) {
        initialize(d, c2);
        CHECK_OK(d, a->DoStep(c2, 0.0, H, fmi2True));
        a->FreeInstance(c2);
    }
    a->FreeInstance(NULL);
    CHECK_TRUE(d, d->log.unnamed == 0);
}

static void script_null_component(Driver *d) {
    const Api *a = &d->api;
    const fmi2ValueReference vr = VM_VR_SPEED;
    double v = 0.0;
    fmi2Integer iv = 0;
    fmi2Boolean bv = 0;
    fmi2String sv = NULL;
    fmi2Status st;
    fmi2FMUstate state = NULL;
    size_t size = 0;
    fmi2Byte bytes[8] = {0};
    const Want E = WANT_ERROR_UNLOGGED;
    CHECK(d, E, NULL, a->SetDebugLogging(NULL, fmi2False, 0, NULL));
    CHECK(d, E, NULL, a->SetupExperiment(NULL, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK(d, E, NULL, a->EnterInitializationMode(NULL));
    CHECK(d, E, NULL, a->ExitInitializationMode(NULL));
    CHECK(d, E, NULL, a->Terminate(NULL));
    CHECK(d, E, NULL, a->Reset(NULL));
    CHECK(d, E, NULL, a->GetReal(NULL, &vr, 1, &v));
    CHECK(d, E, NULL, a->GetInteger(NULL, &vr, 1, &iv));
    CHECK(d, E, NULL, a->GetBoolean(NULL, &vr, 1, &bv));
    CHECK(d, E, NULL, a->GetString(NULL, &vr, 1, &sv));
    CHECK(d, E, NULL, a->SetReal(NULL, &vr, 1, &v));
    CHECK(d, E, NULL, a->SetInteger(NULL, &vr, 1, &iv));
    CHECK(d, E, NULL, a->SetBoolean(NULL, &vr, 1, &bv));
    CHECK(d, E, NULL, a->SetString(NULL, &vr, 1, &sv));
    CHECK(d, E, NULL, a->GetFMUstate(NULL, &state));
    CHECK(d, E, NULL, a->SetFMUstate(NULL, state));
    CHECK(d, E, NULL, a->FreeFMUstate(NULL, &state));
    CHECK(d, E, NULL, a->SerializedFMUstateSize(NULL, state, &size));
    CHECK(d, E, NULL, a->SerializeFMUstate(NULL, state, bytes, sizeof bytes));
    CHECK(d, E, NULL, a->DeSerializeFMUstate(NULL, bytes, sizeof bytes, &state));
    CHECK(d, E, NULL, a->GetDirectionalDerivative(NULL, &vr, 1, &vr, 1, &v, &v));
    CHECK(d, E, NULL, a->SetRealInputDerivatives(NULL, &vr, 1, &iv, &v));
    CHECK(d, E, NULL, a->GetRealOutputDerivatives(NULL, &vr, 1, &iv, &v));
    CHECK(d, E, NULL, a->DoStep(NULL, 0.0, H, fmi2True));
    CHECK(d, E, NULL, a->CancelStep(NULL));
    CHECK(d, E, NULL, a->GetStatus(NULL, fmi2DoStepStatus, &st));
    CHECK(d, E, NULL, a->GetRealStatus(NULL, fmi2LastSuccessfulTime, &v));
    CHECK(d, E, NULL, a->GetIntegerStatus(NULL, fmi2PendingStatus, &iv));
    CHECK(d, E, NULL, a->GetBooleanStatus(NULL, fmi2Terminated, &bv));
    CHECK(d, E, NULL, a->GetStringStatus(NULL, fmi2PendingStatus, &sv));
    CHECK_TRUE(d, state == NULL);
}

static void script_logging(Driver *d) {
    const Api *a = &d->api;
    fmi2Component c = instantiate(d, "logging");
    if (c == NULL) {
        return;
    }
    const fmi2String unknown[] = {"nope"};
    const fmi2String with_null[] = {"logEvents", NULL};
    const fmi2String partly[] = {"logEvents", "logEverything"};
    const fmi2String events[] = {"logEvents"};
    const fmi2String all[] = {"logStatusWarning", "logStatusError", "logEvents", "logAll"};
    CHECK(d, WANT_ERROR, "categories is NULL", a->SetDebugLogging(c, fmi2True, 1, NULL));
    CHECK(d, WANT_ERROR, "unknown log category 'nope'",
          a->SetDebugLogging(c, fmi2True, 1, unknown));
    CHECK(d, WANT_ERROR, "unknown log category", a->SetDebugLogging(c, fmi2True, 2, with_null));
    CHECK(d, WANT_ERROR, "logEverything", a->SetDebugLogging(c, fmi2True, 2, partly));
    CHECK_OK(d, a->SetDebugLogging(c, fmi2True, 4, all));
    CHECK_OK(d, a->SetDebugLogging(c, fmi2True, 1, events));
    /* With logEvents on, initialization reports an event (status OK) to the logger. */
    long before = d->log.messages;
    initialize(d, c);
    CHECK_TRUE(d, d->log.messages > before && d->log.last_status == fmi2OK &&
                      strcmp(d->log.last_category, "logEvents") == 0 &&
                      strstr(d->log.last_message, "initialized") != NULL);
    /* Logging off: the same initialization says nothing, errors are still reported. */
    CHECK_OK(d, a->Reset(c));
    CHECK_OK(d, a->SetDebugLogging(c, fmi2False, 0, NULL));
    before = d->log.messages;
    initialize(d, c);
    CHECK_TRUE(d, d->log.messages == before);
    CHECK(d, WANT_ERROR, "communicationStepSize", a->DoStep(c, 0.0, 0.0, fmi2True));
    a->FreeInstance(c);
}

static void script_setup_experiment(Driver *d) {
    const Api *a = &d->api;
    fmi2Component c = instantiate(d, "setup");
    if (c == NULL) {
        return;
    }
    CHECK(d, WANT_ERROR, "not valid", a->SetupExperiment(c, fmi2False, 0.0, NAN, fmi2False, 0.0));
    CHECK(d, WANT_ERROR, "not valid",
          a->SetupExperiment(c, fmi2False, 0.0, INFINITY, fmi2False, 0.0));
    CHECK(d, WANT_ERROR, "not valid",
          a->SetupExperiment(c, fmi2False, 0.0, -INFINITY, fmi2False, 0.0));
    CHECK(d, WANT_ERROR, "not valid", a->SetupExperiment(c, fmi2False, 0.0, 2.0, fmi2True, 1.0));
    CHECK(d, WANT_ERROR, "not valid", a->SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, NAN));
    CHECK(d, WANT_ERROR, "not valid",
          a->SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, INFINITY));
    CHECK_OK(d, a->SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, NAN)); /* stop time unused */
    CHECK_OK(d, a->SetupExperiment(c, fmi2True, 1e-6, 2.0, fmi2True, 2.0));  /* empty interval */
    CHECK_OK(d, a->SetupExperiment(c, fmi2False, 0.0, 2.0, fmi2True, 3.0));
    CHECK_OK(d, a->EnterInitializationMode(c));
    CHECK_OK(d, a->ExitInitializationMode(c));
    /* The first step starts at the start time. */
    CHECK(d, WANT_ERROR, "currentCommunicationPoint", a->DoStep(c, 0.0, H, fmi2True));
    CHECK_OK(d, a->DoStep(c, 2.0, H, fmi2True));
    double t = 0.0;
    CHECK_OK(d, a->GetRealStatus(c, fmi2LastSuccessfulTime, &t));
    CHECK_TRUE(d, t == 2.0 + H);
    a->FreeInstance(c);
}

static void script_do_step(Driver *d) {
    const Api *a = &d->api;
    fmi2Component c = instantiate(d, "step");
    if (c == NULL) {
        return;
    }
    initialize(d, c);
    const char *size_msg = "communicationStepSize";
    CHECK(d, WANT_ERROR, size_msg, a->DoStep(c, 0.0, 0.0, fmi2True));
    CHECK(d, WANT_ERROR, size_msg, a->DoStep(c, 0.0, -H, fmi2True));
    CHECK(d, WANT_ERROR, size_msg, a->DoStep(c, 0.0, -0.0, fmi2True));
    CHECK(d, WANT_ERROR, size_msg, a->DoStep(c, 0.0, NAN, fmi2True));
    CHECK(d, WANT_ERROR, size_msg, a->DoStep(c, 0.0, INFINITY, fmi2True));
    CHECK(d, WANT_ERROR, size_msg, a->DoStep(c, 0.0, -INFINITY, fmi2True));
    /* More than 1e6 internal steps (1000 s at 1 ms) in one call. */
    CHECK(d, WANT_DISCARD, NULL, a->DoStep(c, 0.0, 1000.5, fmi2True));
    CHECK(d, WANT_DISCARD, NULL, a->DoStep(c, 0.0, 1e300, fmi2True));
    /* Discard computed nothing: the same instance takes the step cut shorter. */
    CHECK_OK(d, a->DoStep(c, 0.0, H, fmi2True));
    CHECK_OK(d, a->Reset(c));
    initialize(d, c);
    const char *point_msg = "currentCommunicationPoint";
    CHECK(d, WANT_ERROR, point_msg, a->DoStep(c, NAN, H, fmi2True));
    CHECK(d, WANT_ERROR, point_msg, a->DoStep(c, INFINITY, H, fmi2True));
    CHECK(d, WANT_ERROR, point_msg, a->DoStep(c, H, H, fmi2True));
    CHECK(d, WANT_ERROR, point_msg, a->DoStep(c, -H, H, fmi2True));
    CHECK(d, WANT_ERROR, point_msg, a->DoStep(c, 1e-6, H, fmi2True));
    /* After all that the instance still steps, from where it was. */
    CHECK_OK(d, a->DoStep(c, 0.0, H, fmi2False));
    CHECK_OK(d, a->DoStep(c, H, H, fmi2True));
    CHECK(d, WANT_ERROR, point_msg, a->DoStep(c, 0.0, H, fmi2True));
    a->FreeInstance(c);

    /* A defined stop time: steps up to it are fine, a step past it is an error. */
    c = instantiate(d, "stop");
    if (c == NULL) {
        return;
    }
    CHECK_OK(d, a->SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, 1.0));
    CHECK_OK(d, a->EnterInitializationMode(c));
    CHECK_OK(d, a->ExitInitializationMode(c));
    CHECK(d, WANT_ERROR, "stop time", a->DoStep(c, 0.0, 1.5, fmi2True));
    CHECK_OK(d, a->DoStep(c, 0.0, 0.5, fmi2True));
    CHECK_OK(d, a->DoStep(c, 0.5, 0.5, fmi2True));
    CHECK(d, WANT_ERROR, "stop time", a->DoStep(c, 1.0, H, fmi2True));
    CHECK_OK(d, a->Terminate(c));
    a->FreeInstance(c);
}

static void script_set_get(Driver *d) {
    const Api *a = &d->api;
    fmi2Component c = instantiate(d, "values");
    if (c == NULL) {
        return;
    }
    const fmi2ValueReference steer = VM_VR_STEERING_WHEEL_ANGLE_CMD;
    double v = 0.0;
    CHECK(d, WANT_ERROR, "NULL", a->SetReal(c, NULL, 1, &v));
    CHECK(d, WANT_ERROR, "NULL", a->SetReal(c, &steer, 1, NULL));
    CHECK_OK(d, a->SetReal(c, NULL, 0, NULL));
    /* Every value reference the table lacks, and a few far away. */
    for (unsigned vr = 0; vr < VM_VR_LIMIT + 8; ++vr) {
        if (vm_find_variable(vr) == NULL) {
            set1(d, __LINE__, c, vr, 0.0, WANT_ERROR, "unknown value reference");
        }
    }
    set1(d, __LINE__, c, 4096u, 0.0, WANT_ERROR, "unknown value reference");
    set1(d, __LINE__, c, UINT_MAX, 0.0, WANT_ERROR, "unknown value reference");
    /* Every variable: outputs cannot be set; inputs and parameters only to finite values in
     * their [min, max]. */
    for (size_t i = 0; i < VM_N_VARIABLES; ++i) {
        const VmVariable *var = &vm_variables[i];
        if (var->type == VM_BOOLEAN) {
            set1(d, __LINE__, c, var->vr, 1.0, WANT_ERROR, "use fmi2SetBoolean");
            continue;
        }
        if (var->causality == VM_OUTPUT) {
            set1(d, __LINE__, c, var->vr, 0.0, WANT_ERROR, "is an output");
            continue;
        }
        const double bad[] = {NAN, INFINITY, -INFINITY, nextafter(var->min, -INFINITY),
                              nextafter(var->max, INFINITY)};
        for (size_t k = 0; k < sizeof bad / sizeof bad[0]; ++k) {
            set1(d, __LINE__, c, var->vr, bad[k], WANT_ERROR, "not a finite value");
        }
        set1(d, __LINE__, c, var->vr, var->min, WANT_OK, NULL);
        set1(d, __LINE__, c, var->vr, var->max, WANT_OK, NULL);
        set1(d, __LINE__, c, var->vr, start_value(d, var), WANT_OK, NULL);
    }
    /* A refused call changes nothing, not even its valid part. */
    const fmi2ValueReference pair[2] = {VM_VR_MASS, VM_VR_V0};
    const double half_bad[2] = {1800.0, NAN};
    CHECK(d, WANT_ERROR, "not a finite value", a->SetReal(c, pair, 2, half_bad));
    /* Parameters may change in initialization mode, and are fixed after it. */
    CHECK_OK(d, a->SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK_OK(d, a->EnterInitializationMode(c));
    CHECK_TRUE(d, get1(d, __LINE__, c, VM_VR_MASS) == 1600.0);
    set1(d, __LINE__, c, VM_VR_V0, 15.0, WANT_OK, NULL);
    CHECK_OK(d, a->ExitInitializationMode(c));
    CHECK_TRUE(d, get1(d, __LINE__, c, VM_VR_SPEED) == 15.0);
    for (size_t i = 0; i < VM_N_VARIABLES; ++i) {
        const VmVariable *var = &vm_variables[i];
        if (var->type == VM_BOOLEAN) {
            const fmi2Boolean on = fmi2True;
            CHECK(d, WANT_ERROR, "fixed after initialization", a->SetBoolean(c, &var->vr, 1, &on));
        } else if (var->causality == VM_PARAMETER) {
            set1(d, __LINE__, c, var->vr, start_value(d, var), WANT_ERROR,
                 "fixed after initialization");
        } else if (var->causality == VM_INPUT) {
            set1(d, __LINE__, c, var->vr, start_value(d, var), WANT_OK, NULL);
        }
    }
    CHECK_TRUE(d, get1(d, __LINE__, c, VM_VR_MASS) == 1600.0);

    /* Getting: NULL arrays, unknown references, the whole table at once. */
    CHECK(d, WANT_ERROR, "NULL", a->GetReal(c, NULL, 1, &v));
    CHECK(d, WANT_ERROR, "NULL", a->GetReal(c, &steer, 1, NULL));
    CHECK_OK(d, a->GetReal(c, NULL, 0, NULL));
    for (unsigned vr = 0; vr < VM_VR_LIMIT + 8; ++vr) {
        if (vm_find_variable(vr) == NULL) {
            const long errors_before = d->log.errors;
            const fmi2Status got = a->GetReal(c, &vr, 1, &v);
            check_status(d, __LINE__, "fmi2GetReal(unknown vr)", got, WANT_ERROR, errors_before,
                         "unknown value reference", NULL);
        }
    }
    fmi2ValueReference every[VM_N_VARIABLES + 1];
    double values[VM_N_VARIABLES + 1];
    size_t n_real = 0;
    for (size_t i = 0; i < VM_N_VARIABLES; ++i) {
        if (vm_variables[i].type == VM_REAL) {
            every[n_real++] = vm_variables[i].vr;
        }
    }
    CHECK_OK(d, a->GetReal(c, every, n_real, values));
    int finite = 1;
    for (size_t i = 0; i < n_real; ++i) {
        finite &= isfinite(values[i]) != 0;
    }
    CHECK_TRUE(d, finite);
    every[n_real] = 99u;
    CHECK(d, WANT_ERROR, "unknown value reference 99", a->GetReal(c, every, n_real + 1, values));
    const fmi2ValueReference abs_vr = VM_VR_ABS_ENABLED;
    CHECK(d, WANT_ERROR, "use fmi2GetBoolean", a->GetReal(c, &abs_vr, 1, &v));

    /* Real and Boolean variables only; abs_enabled is the one Boolean. */
    fmi2Integer iv = 0;
    fmi2Boolean bv = 0;
    fmi2String sv = NULL;
    const char *only_real = "only Real and Boolean";
    const char *not_boolean = "not a Boolean variable";
    CHECK(d, WANT_ERROR, only_real, a->GetInteger(c, &steer, 1, &iv));
    CHECK(d, WANT_ERROR, not_boolean, a->GetBoolean(c, &steer, 1, &bv));
    CHECK(d, WANT_ERROR, only_real, a->GetString(c, &steer, 1, &sv));
    CHECK(d, WANT_ERROR, only_real, a->SetInteger(c, &steer, 1, &iv));
    CHECK(d, WANT_ERROR, not_boolean, a->SetBoolean(c, &steer, 1, &bv));
    CHECK(d, WANT_ERROR, only_real, a->SetString(c, &steer, 1, &sv));
    CHECK(d, WANT_ERROR, "NULL", a->GetBoolean(c, NULL, 1, NULL));
    CHECK(d, WANT_ERROR, "NULL", a->SetBoolean(c, NULL, 1, NULL));
    CHECK_OK(d, a->GetBoolean(c, &abs_vr, 1, &bv));
    CHECK_TRUE(d, bv == fmi2True);
    CHECK(d, WANT_ERROR, only_real, a->GetInteger(c, NULL, 1, NULL));
    CHECK(d, WANT_ERROR, only_real, a->SetString(c, NULL, 1, NULL));
    a->FreeInstance(c);
}

/* Parameter sets within the table's ranges that vm_validate refuses, with the words of each
 * refusal; every reachable check of vm_validate has one. */
static const struct {
    const char *reason;
    size_t n;
    struct {
        fmi2ValueReference vr;
        double value;
    } set[4];
} REFUSED[] = {
    {"sprung mass", 2, {{VM_VR_MASS, 400.0}, {VM_VR_UNSPRUNG_MASS_FRONT, 100.0}}},
    {"must contain the axles", 2, {{VM_VR_LF, 2.2}, {VM_VR_CG_TO_FRONT, 1.25}}},
    {"at least the track widths", 2, {{VM_VR_WIDTH, 1.6}, {VM_VR_TRACK_FRONT, 1.85}}},
    {"sprung-mass centre of gravity height",
     2,
     {{VM_VR_CG_HEIGHT, 0.05}, {VM_VR_WHEEL_RADIUS, 1.0}}},
    {"roll stiffness",
     4,
     {{VM_VR_SPRING_FRONT, 1000.0},
      {VM_VR_SPRING_REAR, 1000.0},
      {VM_VR_ARB_FRONT, 0.0},
      {VM_VR_ARB_REAR, 0.0}}},
    {"ABS thresholds", 2, {{VM_VR_ABS_SLIP_REAPPLY, 1.25}, {VM_VR_ABS_SLIP_RELEASE, 0.85}}},
    {"internal steps of history", 2, {{VM_VR_BRAKE_TAU1, 5.0}, {VM_VR_BRAKE_TAU2, 5.0}}},
    {"wheel-hop mode", 2, {{VM_VR_INTERNAL_STEP, 0.0025}, {VM_VR_TIRE_VERTICAL_STIFFNESS, 5.0e6}}},
    {"ixx = 20", 3, {{VM_VR_IXX, 20.0}, {VM_VR_DAMPER_FRONT, 15000.0}, {VM_VR_DAMPER_REAR, 15000.0}}},
    {"iyy = 50", 2, {{VM_VR_IYY, 50.0}, {VM_VR_SPRING_FRONT, 5.0e6}}},
    {"low-speed tire slip", 2, {{VM_VR_INTERNAL_STEP, 0.0025}, {VM_VR_TIRE_LONG_STIFFNESS_SCALE, 3.0}}},
};

static void script_parameters_refused(Driver *d) {
    const Api *a = &d->api;
    for (size_t k = 0; k < sizeof REFUSED / sizeof REFUSED[0]; ++k) {
        fmi2Component c = instantiate(d, "refused");
        if (c == NULL) {
            continue;
        }
        for (size_t i = 0; i < REFUSED[k].n; ++i) {
            set1(d, __LINE__, c, REFUSED[k].set[i].vr, REFUSED[k].set[i].value, WANT_OK, NULL);
        }
        CHECK_OK(d, a->SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
        CHECK_OK(d, a->EnterInitializationMode(c));
        const fmi2ValueReference vr = VM_VR_SPEED;
        double v = 0.0;
        long errors_before = d->log.errors;
        fmi2Status got = a->GetReal(c, &vr, 1, &v);
        check_status(d, __LINE__, "fmi2GetReal in initialization mode", got, WANT_ERROR,
                     errors_before, "parameters refused", REFUSED[k].reason);
        errors_before = d->log.errors;
        got = a->ExitInitializationMode(c);
        check_status(d, __LINE__, "fmi2ExitInitializationMode", got, WANT_ERROR, errors_before,
                     "parameters refused", REFUSED[k].reason);
        /* Still in initialization mode: put the values back and carry on. */
        for (size_t i = 0; i < REFUSED[k].n; ++i) {
            const VmVariable *var = vm_find_variable(REFUSED[k].set[i].vr);
            set1(d, __LINE__, c, var->vr, start_value(d, var), WANT_OK, NULL);
        }
        CHECK_OK(d, a->ExitInitializationMode(c));
        CHECK_OK(d, a->DoStep(c, 0.0, H, fmi2True));
        a->FreeInstance(c);
    }
}

static void script_derivatives_status(Driver *d) {
    const Api *a = &d->api;
    fmi2Component c = instantiate(d, "status");
    if (c == NULL) {
        return;
    }
    const fmi2ValueReference vr = VM_VR_STEERING_WHEEL_ANGLE_CMD, out = VM_VR_SPEED;
    const fmi2Integer order = 1;
    double v = 0.0;
    CHECK(d, WANT_ERROR, "does not interpolate", a->SetRealInputDerivatives(c, &vr, 1, &order, &v));
    initialize(d, c);
    CHECK(d, WANT_ERROR, "does not interpolate", a->SetRealInputDerivatives(c, &vr, 1, &order, &v));
    CHECK_OK(d, a->DoStep(c, 0.0, H, fmi2True));
    CHECK(d, WANT_ERROR, "no output derivatives",
          a->GetRealOutputDerivatives(c, &out, 1, &order, &v));
    CHECK(d, WANT_ERROR, "not provided", a->GetDirectionalDerivative(c, &out, 1, &vr, 1, &v, &v));
    CHECK(d, WANT_ERROR, "not provided",
          a->GetDirectionalDerivative(c, NULL, 0, NULL, 0, NULL, NULL));
    CHECK(d, WANT_ERROR, NULL, a->CancelStep(c));

    fmi2Status st = fmi2Fatal;
    fmi2Real t = -1.0;
    fmi2Boolean terminated = fmi2True;
    fmi2Integer iv = 0;
    fmi2String sv = NULL;
    CHECK(d, WANT_ERROR, "value is NULL", a->GetStatus(c, fmi2DoStepStatus, NULL));
    CHECK(d, WANT_ERROR, "value is NULL", a->GetRealStatus(c, fmi2LastSuccessfulTime, NULL));
    CHECK(d, WANT_ERROR, "value is NULL", a->GetBooleanStatus(c, fmi2Terminated, NULL));
    CHECK(d, WANT_ERROR, "value is NULL", a->GetIntegerStatus(c, fmi2PendingStatus, NULL));
    CHECK(d, WANT_ERROR, "value is NULL", a->GetStringStatus(c, fmi2PendingStatus, NULL));
    CHECK_OK(d, a->GetStatus(c, fmi2DoStepStatus, &st));
    CHECK_TRUE(d, st == fmi2OK);
    CHECK(d, WANT_DISCARD, NULL, a->GetStatus(c, fmi2PendingStatus, &st));
    CHECK_OK(d, a->GetRealStatus(c, fmi2LastSuccessfulTime, &t));
    CHECK_TRUE(d, t == H);
    CHECK(d, WANT_DISCARD, NULL, a->GetRealStatus(c, fmi2DoStepStatus, &t));
    CHECK_OK(d, a->GetBooleanStatus(c, fmi2Terminated, &terminated));
    CHECK_TRUE(d, terminated == fmi2False);
    CHECK(d, WANT_DISCARD, NULL, a->GetBooleanStatus(c, fmi2DoStepStatus, &terminated));
    CHECK(d, WANT_DISCARD, NULL, a->GetIntegerStatus(c, fmi2DoStepStatus, &iv));
    CHECK(d, WANT_DISCARD, NULL, a->GetStringStatus(c, fmi2PendingStatus, &sv));
    a->FreeInstance(c);
}

/* The bytes of a serialized state the corruption check changes: each of the first 128, then
 * every 509th, then the last. */
static size_t next_byte_to_change(size_t k, size_t size) {
    if (k < 128) {
        return k + 1;
    }
    if (k + 509 < size) {
        return k + 509;
    }
    return k + 1 < size ? size - 1 : size;
}

static void script_fmu_state(Driver *d) {
    const Api *a = &d->api;
    fmi2Component c = instantiate(d, "state"), other = instantiate(d, "other");
    double *y1 = calloc(4 * d->n_outputs, sizeof(double));
    double *y2 = y1 + d->n_outputs, *y3 = y2 + d->n_outputs, *y4 = y3 + d->n_outputs;
    if (c == NULL || other == NULL || y1 == NULL) {
        goto done;
    }
    fmi2FMUstate state = NULL;
    size_t size = 0;
    CHECK(d, WANT_ERROR, "FMUstate is NULL", a->GetFMUstate(c, NULL));
    CHECK(d, WANT_ERROR, "FMUstate is NULL", a->SetFMUstate(c, NULL));
    CHECK(d, WANT_ERROR, "FMUstate is NULL", a->FreeFMUstate(c, NULL));
    CHECK_OK(d, a->FreeFMUstate(c, &state)); /* freeing no state is fine */
    CHECK(d, WANT_ERROR, "NULL", a->SerializedFMUstateSize(c, NULL, &size));

    /* Run 1 s, keep the state, run 1 s more (y1); back to the state and again (y2); the same
     * from the serialized bytes in another instance (y3) and from bytes decoded into an existing
     * state (y4): every time the same outputs, bit for bit. */
    set1(d, __LINE__, c, VM_VR_V0, 20.0, WANT_OK, NULL);
    set1(d, __LINE__, other, VM_VR_MASS, 2000.0, WANT_OK, NULL);
    initialize(d, c);
    initialize(d, other);
    double t = run_steps(d, c, 0.0, 100, NULL);
    state = take_state(d, c);
    CHECK(d, WANT_ERROR, "NULL", a->SerializedFMUstateSize(c, state, NULL));
    CHECK_OK(d, a->SerializedFMUstateSize(c, state, &size));
    CHECK_TRUE(d, size > sizeof(VmModel));
    run_steps(d, c, t, 100, y1);
    CHECK_OK(d, a->SetFMUstate(c, state));
    run_steps(d, c, t, 100, y2);
    check_same(d, __LINE__, "continuation after fmi2SetFMUstate", y1, y2);

    fmi2Byte *bytes = calloc(size + 16, 1);
    fmi2Byte *bad = calloc(size + 16, 1);
    if (bytes == NULL || bad == NULL) {
        failed(d, __LINE__, "calloc", "out of memory");
        free(bytes);
        free(bad);
        drop_state(d, c, state);
        goto done;
    }
    CHECK(d, WANT_ERROR, "NULL", a->SerializeFMUstate(c, NULL, bytes, size));
    CHECK(d, WANT_ERROR, "NULL", a->SerializeFMUstate(c, state, NULL, size));
    CHECK(d, WANT_ERROR, "too small", a->SerializeFMUstate(c, state, bytes, size - 1));
    CHECK(d, WANT_ERROR, "too small", a->SerializeFMUstate(c, state, bytes, 0));
    CHECK_OK(d, a->SerializeFMUstate(c, state, bytes, size + 16)); /* a larger buffer is fine */
    CHECK_OK(d, a->SerializeFMUstate(c, state, bytes, size));

    fmi2FMUstate decoded = NULL;
    CHECK(d, WANT_ERROR, "NULL", a->DeSerializeFMUstate(c, NULL, size, &decoded));
    CHECK(d, WANT_ERROR, "NULL", a->DeSerializeFMUstate(c, bytes, size, NULL));
    CHECK(d, WANT_ERROR, "expected", a->DeSerializeFMUstate(c, bytes, size - 1, &decoded));
    CHECK(d, WANT_ERROR, "expected", a->DeSerializeFMUstate(c, bytes, size + 1, &decoded));
    CHECK(d, WANT_ERROR, "expected", a->DeSerializeFMUstate(c, bytes, 0, &decoded));
    CHECK(d, WANT_ERROR, "expected", a->DeSerializeFMUstate(c, bytes, size / 2, &decoded));
    /* A changed byte anywhere is refused (the header: magic, GUID, size, checksum). */
    for (size_t k = 0; k < size; k = next_byte_to_change(k, size)) {
        memcpy(bad, bytes, size);
        bad[k] = (fmi2Byte)(bad[k] ^ 0x5a);
        const long errors_before = d->log.errors;
        const fmi2Status got = a->DeSerializeFMUstate(c, bad, size, &decoded);
        char what[80];
        snprintf(what, sizeof what, "fmi2DeSerializeFMUstate with byte %zu of %zu changed", k,
                 size);
        check_status(d, __LINE__, what, got, WANT_ERROR, errors_before, "fmi2DeSerializeFMUstate",
                     NULL);
    }
    CHECK_TRUE(d, decoded == NULL);

    CHECK_OK(d, a->DeSerializeFMUstate(other, bytes, size, &decoded));
    CHECK_OK(d, a->SetFMUstate(other, decoded));
    run_steps(d, other, t, 100, y3);
    check_same(d, __LINE__, "continuation from the serialized state in another instance", y1, y3);
    /* Decoding into an existing state reuses it; getting into an existing state overwrites it. */
    fmi2FMUstate reused = decoded;
    CHECK_OK(d, a->GetFMUstate(other, &decoded));
    CHECK_TRUE(d, decoded == reused);
    CHECK_OK(d, a->DeSerializeFMUstate(other, bytes, size, &decoded));
    CHECK_TRUE(d, decoded == reused);
    CHECK_OK(d, a->SetFMUstate(other, decoded));
    run_steps(d, other, t, 100, y4);
    check_same(d, __LINE__, "continuation from bytes decoded into an existing state", y1, y4);
    drop_state(d, other, decoded);

    /* A state carries the instance state: a terminated instance set to a state taken while
     * instantiated may be set up again. */
    fmi2FMUstate early = NULL;
    CHECK_OK(d, a->Reset(other));
    CHECK_OK(d, a->GetFMUstate(other, &early));
    CHECK_OK(d, a->Terminate(c));
    CHECK(d, WANT_ERROR, ILLEGAL, a->SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK_OK(d, a->SetFMUstate(c, early));
    CHECK_OK(d, a->SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK_OK(d, a->SetFMUstate(c, state));
    CHECK(d, WANT_ERROR, ILLEGAL, a->SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK_OK(d, a->DoStep(c, t, H, fmi2True));
    drop_state(d, other, early);

    /* No memory for a new state: fmi2GetFMUstate and fmi2DeSerializeFMUstate say so. */
    fmi2CallbackFunctions starving = d->cb;
    starving.allocateMemory = no_memory_for_states;
    fmi2Component hungry = a->Instantiate("hungry", fmi2CoSimulation, VM_GUID, RESOURCES, &starving,
                                          fmi2False, fmi2False);
    CHECK_TRUE(d, hungry != NULL);
    if (hungry != NULL) {
        fmi2FMUstate none = NULL;
        CHECK(d, WANT_ERROR, "out of memory", a->GetFMUstate(hungry, &none));
        CHECK(d, WANT_ERROR, "out of memory", a->DeSerializeFMUstate(hungry, bytes, size, &none));
        CHECK_TRUE(d, none == NULL);
        a->FreeInstance(hungry);
    }
    free(bytes);
    free(bad);
    drop_state(d, c, state);
done:
    free(y1);
    if (c != NULL) {
        a->FreeInstance(c);
    }
    if (other != NULL) {
        a->FreeInstance(other);
    }
}

/* Reset from every state gives the start values back: the run after it equals a fresh one. */
static void script_reset(Driver *d) {
    const Api *a = &d->api;
    double *fresh = calloc(2 * d->n_outputs, sizeof(double));
    if (fresh == NULL) {
        failed(d, __LINE__, "calloc", "out of memory");
        return;
    }
    double *again = fresh + d->n_outputs;
    fmi2Component c = instantiate(d, "fresh");
    if (c != NULL) {
        set1(d, __LINE__, c, VM_VR_V0, 20.0, WANT_OK, NULL);
        initialize(d, c);
        run_steps(d, c, 0.0, 50, fresh);
        a->FreeInstance(c);
    }
    for (int s = 0; s < N_STATES; ++s) {
        Inst inst = reach(d, (State)s);
        if (inst.c == NULL) {
            continue;
        }
        CHECK_OK(d, a->Reset(inst.c));
        set1(d, __LINE__, inst.c, VM_VR_V0, 20.0, WANT_OK, NULL);
        initialize(d, inst.c);
        CHECK_TRUE(d, get1(d, __LINE__, inst.c, VM_VR_MASS) == 1600.0);
        run_steps(d, inst.c, 0.0, 50, again);
        check_same(d, __LINE__, STATE_NAMES[s], fresh, again);
        a->FreeInstance(inst.c);
    }
    free(fresh);
}

/* The legal path with everything on, and two instances side by side that do not interfere. */
static void script_full_run(Driver *d) {
    const Api *a = &d->api;
    double *ys = calloc(3 * d->n_outputs, sizeof(double));
    fmi2Component solo = instantiate(d, "solo"), x = instantiate(d, "x"), z = instantiate(d, "z");
    if (ys == NULL || solo == NULL || x == NULL || z == NULL) {
        goto done;
    }
    const fmi2String all[] = {"logStatusWarning", "logStatusError", "logEvents", "logAll"};
    CHECK_OK(d, a->SetDebugLogging(solo, fmi2True, 4, all));
    CHECK_OK(d, a->SetupExperiment(solo, fmi2True, 1e-4, 0.0, fmi2True, 2.0));
    set1(d, __LINE__, solo, VM_VR_V0, 20.0, WANT_OK, NULL);
    CHECK_OK(d, a->EnterInitializationMode(solo));
    set1(d, __LINE__, solo, VM_VR_MU_RL, 0.5, WANT_OK, NULL);
    CHECK_TRUE(d, get1(d, __LINE__, solo, VM_VR_SPEED) == 20.0);
    CHECK_OK(d, a->ExitInitializationMode(solo));
    run_steps(d, solo, 0.0, 200, ys);
    CHECK(d, WANT_ERROR, "stop time", a->DoStep(solo, 2.0, H, fmi2True));
    CHECK_OK(d, a->Terminate(solo));
    double after[VM_N_VARIABLES];
    CHECK_OK(d, a->GetReal(solo, d->outputs, d->n_outputs, after));
    check_same(d, __LINE__, "outputs after fmi2Terminate", ys, after);
    fmi2Status st;
    CHECK_OK(d, a->GetStatus(solo, fmi2DoStepStatus, &st));

    /* x repeats the solo run while z runs something else, step by step in turn. */
    fmi2Component pair[2] = {x, z};
    for (int k = 0; k < 2; ++k) {
        set1(d, __LINE__, pair[k], VM_VR_V0, 20.0, WANT_OK, NULL);
        set1(d, __LINE__, pair[k], VM_VR_MU_RL, 0.5, WANT_OK, NULL);
        initialize(d, pair[k]);
    }
    set1(d, __LINE__, z, VM_VR_MU_FL, 0.3, WANT_OK, NULL);
    double t = 0.0;
    for (int k = 0; k < 200; ++k) {
        run_steps(d, x, t, 1, NULL);
        run_steps(d, z, t, 1, NULL);
        t += H;
    }
    CHECK_OK(d, a->GetReal(x, d->outputs, d->n_outputs, ys + d->n_outputs));
    CHECK_OK(d, a->GetReal(z, d->outputs, d->n_outputs, ys + 2 * d->n_outputs));
    check_same(d, __LINE__, "an instance next to another one", ys, ys + d->n_outputs);
    CHECK_TRUE(d, memcmp(ys, ys + 2 * d->n_outputs, d->n_outputs * sizeof(double)) != 0);
done:
    free(ys);
    fmi2Component all_instances[3] = {solo, x, z};
    for (int k = 0; k < 3; ++k) {
        if (all_instances[k] != NULL) {
            a->FreeInstance(all_instances[k]);
        }
    }
}

static void mode_script(Driver *d) {
    script_inquiry(d);
    script_instantiate(d);
    script_null_component(d);
    script_logging(d);
    script_setup_experiment(d);
    script_do_step(d);
    script_set_get(d);
    script_parameters_refused(d);
    script_derivatives_status(d);
    script_fmu_state(d);
    script_reset(d);
    script_full_run(d);
    script_state_table(d);
}

/* ---- simulation and cycles ---- */

static void mode_sim(Driver *d, double seconds) {
    const Api *a = &d->api;
    fmi2Component c = instantiate(d, "sim");
    double *y = calloc(d->n_outputs, sizeof(double));
    if (c == NULL || y == NULL) {
        free(y);
        if (c != NULL) {
            a->FreeInstance(c);
        }
        return;
    }
    const long n = lround(seconds / H);
    CHECK_OK(d, a->SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, (double)n * H));
    set1(d, __LINE__, c, VM_VR_V0, 20.0, WANT_OK, NULL);
    CHECK_OK(d, a->EnterInitializationMode(c));
    CHECK_OK(d, a->ExitInitializationMode(c));
    double t = 0.0;
    for (long k = 0; k < n; ++k) {
        t = run_steps(d, c, (double)k * H, 1, y);
    }
    CHECK_OK(d, a->Terminate(c));
    printf("sim: %ld steps to t = %.2f s: x = %.3f m, y = %.3f m, speed = %.3f m/s\n", n, t,
           get1(d, __LINE__, c, VM_VR_X), get1(d, __LINE__, c, VM_VR_Y),
           get1(d, __LINE__, c, VM_VR_SPEED));
    a->FreeInstance(c);
    free(y);
}

static void mode_cycles(Driver *d, long n) {
    const Api *a = &d->api;
    for (long k = 0; k < n; ++k) {
        fmi2Component c = instantiate(d, "cycle");
        if (c == NULL) {
            continue;
        }
        set1(d, __LINE__, c, VM_VR_V0, 10.0, WANT_OK, NULL);
        initialize(d, c);
        const double t = run_steps(d, c, 0.0, 5, NULL);
        fmi2FMUstate state = take_state(d, c), decoded = NULL;
        size_t size = 0;
        CHECK_OK(d, a->SerializedFMUstateSize(c, state, &size));
        fmi2Byte *bytes = malloc(size ? size : 1);
        CHECK_OK(d, a->SerializeFMUstate(c, state, bytes, size));
        CHECK_OK(d, a->DeSerializeFMUstate(c, bytes, size, &decoded));
        CHECK_OK(d, a->SetFMUstate(c, decoded));
        free(bytes);
        drop_state(d, c, decoded);
        drop_state(d, c, state);
        CHECK_OK(d, a->DoStep(c, t, H, fmi2True));
        CHECK_OK(d, a->Terminate(c));
        a->FreeInstance(c);
    }
}

/* ---- self-tests: deliberate faults the checker in use must report ---- */

static int selftest(Driver *d, const char *kind) {
    if (strcmp(kind, "overflow") == 0) {
        volatile size_t n = 8; /* a size the compiler cannot see, so that ASan (not UBSan's
                                  object-size check) reports the overflow */
        volatile char *block = malloc(n);
        if (block != NULL) {
            block[n] = 1; /* one past the end */
            free((void *)block);
        }
    } else if (strcmp(kind, "signed-overflow") == 0) {
        volatile int big = INT_MAX;
        big = big + 1; /* signed overflow */
        printf("%d\n", big);
    } else if (strcmp(kind, "fmu-overflow") == 0 || strcmp(kind, "fmu-misaligned") == 0) {
        fmi2Component c = instantiate(d, "selftest");
        if (c == NULL) {
            return 1;
        }
        initialize(d, c);
        const fmi2ValueReference vrs[2] = {VM_VR_X, VM_VR_Y};
        if (strcmp(kind, "fmu-overflow") == 0) {
            double *one = malloc(sizeof(double)); /* fmi2GetReal writes two */
            d->api.GetReal(c, vrs, 2, one);
            free(one);
        } else {
            double room[3];
            double *misaligned = (double *)(void *)((char *)room + 1);
            d->api.GetReal(c, vrs, 1, misaligned);
        }
        d->api.FreeInstance(c);
    } else if (strcmp(kind, "fmu-leak") == 0) {
        fmi2Component c = instantiate(d, "selftest");
        if (c == NULL) {
            return 1;
        }
        fmi2FMUstate state = NULL;
        d->api.GetFMUstate(c, &state); /* and never freed */
        d->api.FreeInstance(c);
        memset(&state, 0, sizeof state);
        printf("selftest-fmu-leak: one FMU state left allocated\n");
        return 0;
    } else {
        fprintf(stderr, "fmi_driver: unknown selftest '%s'\n", kind);
        return 2;
    }
    printf("selftest-%s: the fault ran without a report\n", kind);
    return 3;
}

/* ---- main ---- */

static int load(Driver *d, const char *path) {
    d->api.handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (d->api.handle == NULL) {
        fprintf(stderr, "fmi_driver: cannot load %s: %s\n", path, dlerror());
        return 1;
    }
    int missing = 0;
#define X(name)                                                                  \
    d->api.name = (fmi2##name##TYPE *)dlsym(d->api.handle, "fmi2" #name);        \
    if (d->api.name == NULL) {                                                   \
        fprintf(stderr, "fmi_driver: %s does not export fmi2" #name "\n", path); \
        missing++;                                                               \
    }
    FMI2_FUNCTIONS(X)
#undef X
    return missing != 0;
}

static int usage(void) {
    fprintf(stderr, "usage: fmi_driver LIBRARY script | sim SECONDS | cycles N | "
                    "selftest-{overflow,fmu-overflow,signed-overflow,fmu-misaligned,fmu-leak}\n");
    return 2;
}

int main(int argc, char **argv) {
    if (argc < 3) {
        return usage();
    }
    const char *mode = argv[2];
    char *end = NULL;
    double number = 0.0;
    const int needs_number = strcmp(mode, "sim") == 0 || strcmp(mode, "cycles") == 0;
    if (needs_number) {
        if (argc != 4) {
            return usage();
        }
        number = strtod(argv[3], &end);
        if (*end != '\0' || !(number > 0.0 && number <= 1e7)) {
            fprintf(stderr, "fmi_driver: %s needs a number in (0, 1e7], not '%s'\n", mode, argv[3]);
            return 2;
        }
    } else if (argc != 3) {
        return usage();
    }
    Driver *d = calloc(1, sizeof(Driver));
    if (d == NULL) {
        return 2;
    }
    d->starts = calloc(1, sizeof(VmModel));
    if (d->starts == NULL || load(d, argv[1]) != 0) {
        free(d->starts);
        if (d->api.handle != NULL) {
            dlclose(d->api.handle);
        }
        free(d);
        return 2;
    }
    vm_set_start_values(d->starts);
    for (size_t i = 0; i < VM_N_VARIABLES; ++i) {
        if (vm_variables[i].causality == VM_OUTPUT) {
            d->outputs[d->n_outputs++] = vm_variables[i].vr;
        }
    }
    d->log.magic = LOG_MAGIC;
    d->cb.logger = logger;
    d->cb.allocateMemory = calloc;
    d->cb.freeMemory = free;
    d->cb.stepFinished = NULL;
    d->cb.componentEnvironment = &d->log;

    int rc = 0;
    if (strcmp(mode, "script") == 0) {
        d->log.echo = stdout; /* the test checks that every error message of the wrapper occurs */
        mode_script(d);
    } else if (strcmp(mode, "sim") == 0) {
        mode_sim(d, number);
    } else if (strcmp(mode, "cycles") == 0) {
        mode_cycles(d, lround(number));
    } else if (strncmp(mode, "selftest-", 9) == 0) {
        rc = selftest(d, mode + 9);
    } else {
        rc = usage();
    }
    if (rc == 0) {
        printf("fmi_driver: %s: %ld checks, %ld failures, %ld log messages\n", mode, d->checks,
               d->failures, d->log.messages);
        rc = d->failures != 0;
    }
    fflush(stdout);
    dlclose(d->api.handle);
    free(d->starts);
    free(d);
    return rc;
}
