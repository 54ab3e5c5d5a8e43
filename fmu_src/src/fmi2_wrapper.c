/* FMI 2.0 Co-Simulation interface of the vehicle model.
 *
 * Every entry point first checks that the call is legal in the instance's state (a mask per
 * function), then its arguments (NULL pointers, unknown value references, NaN/Inf and values
 * outside the variable table's [min, max]); a bad call answers fmi2Error with a logged message
 * and leaves the instance as it was. A step whose result is not finite puts the instance into
 * the error state (only reset, FMU-state calls, getters and freeInstance remain legal).
 * No global mutable state: everything lives in the instance.
 */
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "vm_model.h"
#include "vm_variables.h"

typedef enum {
    ST_INSTANTIATED = 1 << 0,
    ST_INITIALIZATION = 1 << 1,
    ST_STEP_COMPLETE = 1 << 2,
    ST_TERMINATED = 1 << 3,
    ST_ERROR = 1 << 4,
} InstanceState;

/* Where each call is legal: the FMI 2.0 Co-Simulation state table (sec. 4.2.4). doStep is
 * synchronous, so stepInProgress and stepCanceled never occur, and a failed step is reported as
 * fmi2Error (state error), so stepFailed does not either. */
#define ANY_STATE (ST_INSTANTIATED | ST_INITIALIZATION | ST_STEP_COMPLETE | ST_TERMINATED | ST_ERROR)
#define AFTER_INIT (ST_INITIALIZATION | ST_STEP_COMPLETE | ST_TERMINATED | ST_ERROR)
#define SETTABLE (ST_INSTANTIATED | ST_INITIALIZATION | ST_STEP_COMPLETE)
#define STEPPED (ST_STEP_COMPLETE | ST_TERMINATED | ST_ERROR)
#define STATUS_STATES (ST_STEP_COMPLETE | ST_TERMINATED)

enum { CAT_WARNING = 1, CAT_ERROR = 2, CAT_EVENTS = 4, CAT_ALL = 8, CAT_DISCARD = 16 };
#define N_CATEGORIES 5
#define ALL_CATEGORIES (CAT_WARNING | CAT_ERROR | CAT_EVENTS | CAT_ALL | CAT_DISCARD)
static const char *const CATEGORY_NAMES[N_CATEGORIES] = {
    "logStatusWarning", "logStatusError", "logEvents", "logAll", "logStatusDiscard"};

typedef struct {
    VmModel model;
    InstanceState state;
    double start_time, stop_time;
    int stop_time_defined;
} Snapshot;

/* The importer's callbacks, copied field by field: FMI 2.0.0 headers declare the fields of
 * fmi2CallbackFunctions const, so the struct itself cannot be assigned. */
typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2ComponentEnvironment componentEnvironment;
} Callbacks;

/* What logging needs; small, so that fmi2Instantiate can report before any instance exists. */
typedef struct {
    Callbacks cb;
    char name[128];
    int logging_on;
    unsigned categories;
} LogContext;

typedef struct {
    LogContext log;
    Snapshot run;
} Instance;

typedef struct {
    char magic[8];
    char guid[40];
    unsigned long long size;
    unsigned long long checksum; /* fnv1a (by words) of the snapshot bytes that follow */
} SerialHeader;

/* One doStep may take at most this many internal steps (1000 s at the default 1 ms), so that
 * no single call can run for minutes. */
static const double MAX_INTERNAL_STEPS_PER_CALL = 1e6;

static const char SERIAL_MAGIC[8] = {'V', 'M', 'S', 'T', 'A', 'T', 'E', '2'};

static void log_message(const LogContext *lc, fmi2Status status, unsigned category, const char *fmt, ...) {
    if (lc == NULL || lc->cb.logger == NULL) {
        return;
    }
    const int always = status == fmi2Error || status == fmi2Fatal;
    if (!always && !(lc->logging_on && (lc->categories & (category | CAT_ALL)))) {
        return;
    }
    char buf[512];
    va_list args;
    va_start(args, fmt);
    vsnprintf(buf, sizeof buf, fmt, args);
    va_end(args);
    for (char *c = buf; *c; ++c) {
        if (*c == '%') {
            *c = ' '; /* the message is a printf format for some loggers */
        }
    }
    const char *cat = category == CAT_WARNING   ? "logStatusWarning"
                      : category == CAT_EVENTS  ? "logEvents"
                      : category == CAT_ERROR   ? "logStatusError"
                      : category == CAT_DISCARD ? "logStatusDiscard"
                                                : "logAll";
    lc->cb.logger(lc->cb.componentEnvironment, lc->name, status, cat, buf);
}

#define ERROR_MSG(inst, ...) log_message(&(inst)->log, fmi2Error, CAT_ERROR, __VA_ARGS__)
#define CONTEXT_ERROR(lc, ...) log_message((lc), fmi2Error, CAT_ERROR, __VA_ARGS__)

static const char *state_name(InstanceState s) {
    switch (s) {
    case ST_INSTANTIATED: return "instantiated";
    case ST_INITIALIZATION: return "initialization mode";
    case ST_STEP_COMPLETE: return "step complete";
    case ST_TERMINATED: return "terminated";
    default: return "error";
    }
}

/* Returns the instance if the call is legal in its state, else NULL (with a message). */
static Instance *checked(fmi2Component c, const char *function, unsigned mask) {
    Instance *inst = (Instance *)c;
    if (inst == NULL) {
        return NULL;
    }
    if (!(inst->run.state & mask)) {
        ERROR_MSG(inst, "%s: illegal call sequence: not allowed in state '%s'", function,
                  state_name(inst->run.state));
        return NULL;
    }
    return inst;
}

static double *field(Instance *inst, const VmVariable *v) {
    return (double *)((char *)&inst->run.model + v->offset);
}

/* ---- inquiry, logging, creation ---- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *inst = checked(c, "fmi2SetDebugLogging", ANY_STATE);
    if (inst == NULL) {
        return fmi2Error;
    }
    if (nCategories > 0 && categories == NULL) {
        ERROR_MSG(inst, "fmi2SetDebugLogging: categories is NULL");
        return fmi2Error;
    }
    unsigned mask = 0;
    for (size_t i = 0; i < nCategories; ++i) {
        unsigned bit = 0;
        for (unsigned k = 0; k < N_CATEGORIES; ++k) {
            if (categories[i] != NULL && strcmp(categories[i], CATEGORY_NAMES[k]) == 0) {
                bit = 1u << k;
            }
        }
        if (bit == 0) {
            ERROR_MSG(inst, "fmi2SetDebugLogging: unknown log category '%s'",
                      categories[i] ? categories[i] : "(NULL)");
            return fmi2Error;
        }
        mask |= bit;
    }
    inst->log.logging_on = loggingOn ? 1 : 0;
    inst->log.categories = nCategories == 0 ? ALL_CATEGORIES : mask;
    return fmi2OK;
}

static void reset_run(Instance *inst) {
    memset(&inst->run, 0, sizeof inst->run);
    vm_set_start_values(&inst->run.model);
    inst->run.state = ST_INSTANTIATED;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL) {
        return NULL; /* no logger to tell */
    }
    const char *name = (instanceName != NULL && instanceName[0] != '\0') ? instanceName : NULL;
    LogContext scratch;
    memset(&scratch, 0, sizeof scratch);
    scratch.cb.logger = functions->logger;
    scratch.cb.allocateMemory = functions->allocateMemory;
    scratch.cb.freeMemory = functions->freeMemory;
    scratch.cb.componentEnvironment = functions->componentEnvironment;
    snprintf(scratch.name, sizeof scratch.name, "%s", name ? name : "(unnamed)");
    if (functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        CONTEXT_ERROR(&scratch, "fmi2Instantiate: allocateMemory or freeMemory is NULL");
        return NULL;
    }
    if (name == NULL) {
        CONTEXT_ERROR(&scratch, "fmi2Instantiate: instanceName is NULL or empty");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        CONTEXT_ERROR(&scratch, "fmi2Instantiate: only Co-Simulation is supported");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, VM_GUID) != 0) {
        CONTEXT_ERROR(&scratch, "fmi2Instantiate: GUID '%s' does not match this binary's '%s'",
                      fmuGUID ? fmuGUID : "(NULL)", VM_GUID);
        return NULL;
    }
    Instance *inst = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (inst == NULL) {
        CONTEXT_ERROR(&scratch, "fmi2Instantiate: out of memory");
        return NULL;
    }
    scratch.logging_on = loggingOn ? 1 : 0;
    scratch.categories = ALL_CATEGORIES;
    inst->log = scratch;
    reset_run(inst);
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (inst != NULL) {
        inst->log.cb.freeMemory(inst);
    }
}

/* ---- initialization, termination, reset ---- */

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    Instance *inst = checked(c, "fmi2SetupExperiment", ST_INSTANTIATED);
    if (inst == NULL) {
        return fmi2Error;
    }
    if (!isfinite(startTime) || (stopTimeDefined && (!isfinite(stopTime) || stopTime < startTime))) {
        ERROR_MSG(inst, "fmi2SetupExperiment: startTime %g / stopTime %g are not valid", startTime,
                  stopTime);
        return fmi2Error;
    }
    inst->run.start_time = startTime;
    inst->run.stop_time_defined = stopTimeDefined ? 1 : 0;
    inst->run.stop_time = stopTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *inst = checked(c, "fmi2EnterInitializationMode", ST_INSTANTIATED);
    if (inst == NULL) {
        return fmi2Error;
    }
    inst->run.state = ST_INITIALIZATION;
    return fmi2OK;
}

/* Validates the parameters and computes the initial state and outputs. */
static fmi2Status initialize_model(Instance *inst, const char *function) {
    char msg[400];
    if (vm_validate(&inst->run.model.p, msg, sizeof msg) != 0) {
        ERROR_MSG(inst, "%s: parameters refused: %s", function, msg);
        return fmi2Error;
    }
    if (vm_footprint_warning(&inst->run.model.p, msg, sizeof msg) != 0) {
        log_message(&inst->log, fmi2Warning, CAT_WARNING, "%s: %s", function, msg);
    }
    vm_initialize(&inst->run.model, inst->run.start_time);
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *inst = checked(c, "fmi2ExitInitializationMode", ST_INITIALIZATION);
    if (inst == NULL) {
        return fmi2Error;
    }
    if (initialize_model(inst, "fmi2ExitInitializationMode") != fmi2OK) {
        return fmi2Error;
    }
    log_message(&inst->log, fmi2OK, CAT_EVENTS, "initialized: mass %g kg, internal step %g s, v0 %g m/s",
                inst->run.model.p.mass, inst->run.model.p.internal_step, inst->run.model.p.v0);
    inst->run.state = ST_STEP_COMPLETE;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Instance *inst = checked(c, "fmi2Terminate", ST_STEP_COMPLETE);
    if (inst == NULL) {
        return fmi2Error;
    }
    inst->run.state = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *inst = checked(c, "fmi2Reset", ANY_STATE);
    if (inst == NULL) {
        return fmi2Error;
    }
    reset_run(inst);
    return fmi2OK;
}

/* ---- getting and setting values ---- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *inst = checked(c, "fmi2GetReal", AFTER_INIT);
    if (inst == NULL) {
        return fmi2Error;
    }
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        ERROR_MSG(inst, "fmi2GetReal: vr or value is NULL");
        return fmi2Error;
    }
    if (inst->run.state == ST_INITIALIZATION && initialize_model(inst, "fmi2GetReal") != fmi2OK) {
        return fmi2Error;
    }
    for (size_t i = 0; i < nvr; ++i) {
        const VmVariable *v = vm_find_variable(vr[i]);
        if (v == NULL || v->type != VM_REAL) {
            ERROR_MSG(inst, "fmi2GetReal: unknown value reference %u%s", vr[i],
                      v == NULL ? "" : " (a Boolean variable: use fmi2GetBoolean)");
            return fmi2Error;
        }
        value[i] = *field(inst, v);
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    Instance *inst = checked(c, "fmi2SetReal", SETTABLE);
    if (inst == NULL) {
        return fmi2Error;
    }
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        ERROR_MSG(inst, "fmi2SetReal: vr or value is NULL");
        return fmi2Error;
    }
    /* Check everything first, so that a refused call changes nothing. */
    for (size_t i = 0; i < nvr; ++i) {
        const VmVariable *v = vm_find_variable(vr[i]);
        if (v == NULL || v->type != VM_REAL) {
            ERROR_MSG(inst, "fmi2SetReal: unknown value reference %u%s", vr[i],
                      v == NULL ? "" : " (a Boolean variable: use fmi2SetBoolean)");
            return fmi2Error;
        }
        if (v->causality == VM_OUTPUT) {
            ERROR_MSG(inst, "fmi2SetReal: '%s' is an output and cannot be set", v->name);
            return fmi2Error;
        }
        if (v->causality == VM_PARAMETER && inst->run.state == ST_STEP_COMPLETE) {
            ERROR_MSG(inst, "fmi2SetReal: parameter '%s' is fixed after initialization (use fmi2Reset)",
                      v->name);
            return fmi2Error;
        }
        if (!(value[i] >= v->min && value[i] <= v->max)) {
            ERROR_MSG(inst, "fmi2SetReal: %s = %g is not a finite value in [%g, %g]", v->name,
                      value[i], v->min, v->max);
            return fmi2Error;
        }
    }
    for (size_t i = 0; i < nvr; ++i) {
        *field(inst, vm_find_variable(vr[i])) = value[i];
    }
    return fmi2OK;
}

static fmi2Status no_such_type(fmi2Component c, const char *function, unsigned mask, size_t nvr,
                               const fmi2ValueReference vr[]) {
    Instance *inst = checked(c, function, mask);
    if (inst == NULL) {
        return fmi2Error;
    }
    if (nvr > 0) {
        ERROR_MSG(inst, "%s: unknown value reference %u (the FMU has only Real and Boolean variables)", function,
                  vr ? vr[0] : 0u);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    (void)value;
    return no_such_type(c, "fmi2GetInteger", AFTER_INIT, nvr, vr);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    Instance *inst = checked(c, "fmi2GetBoolean", AFTER_INIT);
    if (inst == NULL) {
        return fmi2Error;
    }
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        ERROR_MSG(inst, "fmi2GetBoolean: vr or value is NULL");
        return fmi2Error;
    }
    for (size_t i = 0; i < nvr; ++i) {
        const VmVariable *v = vm_find_variable(vr[i]);
        if (v == NULL || v->type != VM_BOOLEAN) {
            ERROR_MSG(inst, "fmi2GetBoolean: unknown value reference %u (not a Boolean variable)",
                      vr[i]);
            return fmi2Error;
        }
        value[i] = *field(inst, v) != 0.0 ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    (void)value;
    return no_such_type(c, "fmi2GetString", AFTER_INIT, nvr, vr);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    (void)value;
    return no_such_type(c, "fmi2SetInteger", SETTABLE, nvr, vr);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    Instance *inst = checked(c, "fmi2SetBoolean", SETTABLE);
    if (inst == NULL) {
        return fmi2Error;
    }
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        ERROR_MSG(inst, "fmi2SetBoolean: vr or value is NULL");
        return fmi2Error;
    }
    for (size_t i = 0; i < nvr; ++i) {
        const VmVariable *v = vm_find_variable(vr[i]);
        if (v == NULL || v->type != VM_BOOLEAN) {
            ERROR_MSG(inst, "fmi2SetBoolean: unknown value reference %u (not a Boolean variable)",
                      vr[i]);
            return fmi2Error;
        }
        if (v->causality == VM_PARAMETER && inst->run.state == ST_STEP_COMPLETE) {
            ERROR_MSG(inst, "fmi2SetBoolean: parameter '%s' is fixed after initialization (use fmi2Reset)",
                      v->name);
            return fmi2Error;
        }
    }
    for (size_t i = 0; i < nvr; ++i) {
        *field(inst, vm_find_variable(vr[i])) = value[i] ? 1.0 : 0.0;
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    (void)value;
    return no_such_type(c, "fmi2SetString", SETTABLE, nvr, vr);
}

/* ---- FMU state ---- */

/* 64-bit FNV-1a taken over the bytes' 8-byte words (native byte order; the last n % 8 bytes
 * one by one): an eighth of the byte-wise multiplications on a state of 68 kB, and still any
 * change confined to one word changes the result (xor and the odd multiplier are bijective). */
static unsigned long long fnv1a(const unsigned char *bytes, size_t n) {
    unsigned long long h = 14695981039346656037ull;
    size_t i = 0;
    for (; i + 8 <= n; i += 8) {
        unsigned long long word;
        memcpy(&word, bytes + i, sizeof word);
        h = (h ^ word) * 1099511628211ull;
    }
    for (; i < n; ++i) {
        h = (h ^ bytes[i]) * 1099511628211ull;
    }
    return h;
}

/* Reads one member of a Snapshot from (possibly unaligned) serialized bytes. */
#define SNAPSHOT_FIELD(dst, bytes, member) \
    memcpy(&(dst), (bytes) + offsetof(Snapshot, member), sizeof(dst))

/* What serialized snapshot bytes must satisfy so that no later call can index the brake delay
 * line out of bounds or loop without end (the checksum already refuses corrupted bytes). Only a
 * step-complete state is stepped as it is; the other states re-initialize or reset first. */
static int snapshot_is_sane(const fmi2Byte *bytes) {
    InstanceState s;
    SNAPSHOT_FIELD(s, bytes, state);
    if (s != ST_INSTANTIATED && s != ST_INITIALIZATION && s != ST_STEP_COMPLETE &&
        s != ST_TERMINATED && s != ST_ERROR) {
        return 0;
    }
    if (s != ST_STEP_COMPLETE) {
        return 1;
    }
    int n_dead, n_build;
    int32_t head;
    double phase, dt;
    SNAPSHOT_FIELD(n_dead, bytes, model.d.n_dead);
    SNAPSHOT_FIELD(n_build, bytes, model.d.n_build);
    SNAPSHOT_FIELD(head, bytes, model.s.brake_head);
    SNAPSHOT_FIELD(phase, bytes, model.s.grid_phase);
    SNAPSHOT_FIELD(dt, bytes, model.p.internal_step);
    return n_dead >= 0 && n_build >= 1 && n_dead + n_build < VM_BRAKE_HISTORY && head >= 0 &&
           head < VM_BRAKE_HISTORY && phase >= 0.0 && phase < dt;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = checked(c, "fmi2GetFMUstate", ANY_STATE);
    if (inst == NULL) {
        return fmi2Error;
    }
    if (FMUstate == NULL) {
        ERROR_MSG(inst, "fmi2GetFMUstate: FMUstate is NULL");
        return fmi2Error;
    }
    Snapshot *snap = (Snapshot *)*FMUstate;
    if (snap == NULL) {
        snap = (Snapshot *)inst->log.cb.allocateMemory(1, sizeof(Snapshot));
        if (snap == NULL) {
            ERROR_MSG(inst, "fmi2GetFMUstate: out of memory");
            return fmi2Error;
        }
    }
    memcpy(snap, &inst->run, sizeof(Snapshot));
    *FMUstate = snap;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    Instance *inst = checked(c, "fmi2SetFMUstate", ANY_STATE);
    if (inst == NULL) {
        return fmi2Error;
    }
    if (FMUstate == NULL) {
        ERROR_MSG(inst, "fmi2SetFMUstate: FMUstate is NULL");
        return fmi2Error;
    }
    memcpy(&inst->run, FMUstate, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = checked(c, "fmi2FreeFMUstate", ANY_STATE);
    if (inst == NULL) {
        return fmi2Error;
    }
    if (FMUstate == NULL) {
        ERROR_MSG(inst, "fmi2FreeFMUstate: FMUstate is NULL");
        return fmi2Error;
    }
    if (*FMUstate != NULL) {
        inst->log.cb.freeMemory(*FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    Instance *inst = checked(c, "fmi2SerializedFMUstateSize", ANY_STATE);
    if (inst == NULL) {
        return fmi2Error;
    }
    if (FMUstate == NULL || size == NULL) {
        ERROR_MSG(inst, "fmi2SerializedFMUstateSize: FMUstate or size is NULL");
        return fmi2Error;
    }
    *size = sizeof(SerialHeader) + sizeof(Snapshot);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    Instance *inst = checked(c, "fmi2SerializeFMUstate", ANY_STATE);
    if (inst == NULL) {
        return fmi2Error;
    }
    if (FMUstate == NULL || serializedState == NULL) {
        ERROR_MSG(inst, "fmi2SerializeFMUstate: FMUstate or serializedState is NULL");
        return fmi2Error;
    }
    if (size < sizeof(SerialHeader) + sizeof(Snapshot)) {
        ERROR_MSG(inst, "fmi2SerializeFMUstate: buffer of %zu bytes is too small", size);
        return fmi2Error;
    }
    SerialHeader header;
    memset(&header, 0, sizeof header);
    memcpy(header.magic, SERIAL_MAGIC, sizeof SERIAL_MAGIC);
    snprintf(header.guid, sizeof header.guid, "%s", VM_GUID);
    header.size = sizeof(Snapshot);
    header.checksum = fnv1a((const unsigned char *)FMUstate, sizeof(Snapshot));
    memcpy(serializedState, &header, sizeof header);
    memcpy(serializedState + sizeof header, FMUstate, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    Instance *inst = checked(c, "fmi2DeSerializeFMUstate", ANY_STATE);
    if (inst == NULL) {
        return fmi2Error;
    }
    if (serializedState == NULL || FMUstate == NULL) {
        ERROR_MSG(inst, "fmi2DeSerializeFMUstate: serializedState or FMUstate is NULL");
        return fmi2Error;
    }
    SerialHeader header;
    if (size != sizeof header + sizeof(Snapshot)) {
        ERROR_MSG(inst, "fmi2DeSerializeFMUstate: %zu bytes, expected %zu", size,
                  sizeof header + sizeof(Snapshot));
        return fmi2Error;
    }
    memcpy(&header, serializedState, sizeof header);
    char guid[sizeof header.guid];
    memset(guid, 0, sizeof guid);
    snprintf(guid, sizeof guid, "%s", VM_GUID);
    if (memcmp(header.magic, SERIAL_MAGIC, sizeof SERIAL_MAGIC) != 0 ||
        memcmp(header.guid, guid, sizeof guid) != 0 || header.size != sizeof(Snapshot)) {
        ERROR_MSG(inst, "fmi2DeSerializeFMUstate: the bytes are not a state of this FMU build");
        return fmi2Error;
    }
    const fmi2Byte *payload = serializedState + sizeof header;
    if (header.checksum != fnv1a((const unsigned char *)payload, sizeof(Snapshot)) ||
        !snapshot_is_sane(payload)) {
        ERROR_MSG(inst, "fmi2DeSerializeFMUstate: the bytes are corrupted (checksum or contents)");
        return fmi2Error;
    }
    Snapshot *snap = (Snapshot *)*FMUstate;
    if (snap == NULL) {
        snap = (Snapshot *)inst->log.cb.allocateMemory(1, sizeof(Snapshot));
        if (snap == NULL) {
            ERROR_MSG(inst, "fmi2DeSerializeFMUstate: out of memory");
            return fmi2Error;
        }
    }
    memcpy(snap, payload, sizeof(Snapshot));
    *FMUstate = snap;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    Instance *inst = checked(c, "fmi2GetDirectionalDerivative", AFTER_INIT);
    if (inst != NULL) {
        ERROR_MSG(inst, "fmi2GetDirectionalDerivative: not provided by this FMU");
    }
    return fmi2Error;
}

/* ---- co-simulation ---- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr;
    (void)order;
    (void)value;
    Instance *inst = checked(c, "fmi2SetRealInputDerivatives", SETTABLE);
    if (inst != NULL && nvr > 0) {
        ERROR_MSG(inst, "fmi2SetRealInputDerivatives: the FMU does not interpolate inputs");
        return fmi2Error;
    }
    return inst == NULL ? fmi2Error : fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr;
    (void)order;
    (void)value;
    Instance *inst = checked(c, "fmi2GetRealOutputDerivatives", STEPPED);
    if (inst != NULL && nvr > 0) {
        ERROR_MSG(inst, "fmi2GetRealOutputDerivatives: the FMU provides no output derivatives");
        return fmi2Error;
    }
    return inst == NULL ? fmi2Error : fmi2OK;
}

/* Logs what the model recorded during a step: ABS activity (logEvents) and wheels leaving or
 * touching the road (logStatusWarning). */
static void log_events(const LogContext *lc, const VmEventLog *events) {
    for (int32_t k = 0; k < events->n; ++k) {
        const VmEvent *e = &events->e[k];
        const char *wheel = vm_wheel_name(e->wheel);
        switch (e->kind) {
        case VM_EV_ABS_ON:
            log_message(lc, fmi2OK, CAT_EVENTS, "t = %.3f s: ABS releases brake pressure on %s", e->t, wheel);
            break;
        case VM_EV_ABS_OFF:
            log_message(lc, fmi2OK, CAT_EVENTS, "t = %.3f s: ABS back to full pressure on %s", e->t, wheel);
            break;
        case VM_EV_LIFT_OFF:
            log_message(lc, fmi2Warning, CAT_WARNING, "t = %.3f s: wheel %s lifted off the road (Fz = 0)",
                        e->t, wheel);
            break;
        default:
            log_message(lc, fmi2Warning, CAT_WARNING, "t = %.3f s: wheel %s is back on the road", e->t, wheel);
            break;
        }
    }
    if (events->dropped > 0) {
        log_message(lc, fmi2OK, CAT_EVENTS, "%d more ABS or wheel-lift events in this step not listed",
                    (int)events->dropped);
    }
}

static int outputs_finite(const VmOutputs *y) {
    const double *v = (const double *)y;
    for (size_t i = 0; i < sizeof(VmOutputs) / sizeof(double); ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    Instance *inst = checked(c, "fmi2DoStep", ST_STEP_COMPLETE);
    if (inst == NULL) {
        return fmi2Error;
    }
    const double t = inst->run.model.s.t;
    if (!(communicationStepSize > 0.0) || !isfinite(communicationStepSize)) {
        ERROR_MSG(inst, "fmi2DoStep: communicationStepSize %g must be finite and > 0",
                  communicationStepSize);
        return fmi2Error;
    }
    if (communicationStepSize > MAX_INTERNAL_STEPS_PER_CALL * inst->run.model.p.internal_step) {
        /* Nothing was computed and the instance is unchanged: the importer may retry with a
         * shorter step (fmi2Discard, not fmi2Error, which would end its simulation). */
        log_message(&inst->log, fmi2Discard, CAT_DISCARD,
                    "fmi2DoStep: communicationStepSize %g s is more than %g internal steps of %g s; "
                    "nothing computed, retry with shorter steps", communicationStepSize,
                    MAX_INTERNAL_STEPS_PER_CALL, inst->run.model.p.internal_step);
        return fmi2Discard;
    }
    if (!(fabs(currentCommunicationPoint - t) <= 1e-9 * (1.0 + fabs(t)))) {
        ERROR_MSG(inst, "fmi2DoStep: currentCommunicationPoint %.17g is not the FMU's time %.17g",
                  currentCommunicationPoint, t);
        return fmi2Error;
    }
    if (inst->run.stop_time_defined &&
        t + communicationStepSize > inst->run.stop_time + 1e-9 * (1.0 + fabs(t))) {
        ERROR_MSG(inst, "fmi2DoStep: the step to %g passes the stop time %g",
                  t + communicationStepSize, inst->run.stop_time);
        return fmi2Error;
    }
    inst->run.model.events.n = 0;
    inst->run.model.events.dropped = 0;
    vm_advance(&inst->run.model, communicationStepSize);
    log_events(&inst->log, &inst->run.model.events);
    if (!outputs_finite(&inst->run.model.y)) {
        ERROR_MSG(inst, "fmi2DoStep: the solution is not finite at t = %g", inst->run.model.s.t);
        inst->run.state = ST_ERROR;
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    Instance *inst = checked(c, "fmi2CancelStep", ST_STEP_COMPLETE);
    if (inst != NULL) {
        ERROR_MSG(inst, "fmi2CancelStep: doStep is synchronous, there is nothing to cancel");
    }
    return fmi2Error;
}

/* The instance of a status call if it is legal in its state and `value` is not NULL, else NULL
 * (with a message). */
static Instance *status_call(fmi2Component c, const char *function, const void *value) {
    Instance *inst = checked(c, function, STATUS_STATES);
    if (inst != NULL && value == NULL) {
        ERROR_MSG(inst, "%s: value is NULL", function);
        return NULL;
    }
    return inst;
}

/* Status kinds this FMU does not provide answer fmi2Discard, as the standard allows. */
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    if (status_call(c, "fmi2GetStatus", value) == NULL) {
        return fmi2Error;
    }
    if (s == fmi2DoStepStatus) {
        *value = fmi2OK;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *inst = status_call(c, "fmi2GetRealStatus", value);
    if (inst == NULL) {
        return fmi2Error;
    }
    if (s == fmi2LastSuccessfulTime) {
        *value = inst->run.model.s.t;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s;
    return status_call(c, "fmi2GetIntegerStatus", value) == NULL ? fmi2Error : fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (status_call(c, "fmi2GetBooleanStatus", value) == NULL) {
        return fmi2Error;
    }
    if (s == fmi2Terminated) {
        *value = fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    return status_call(c, "fmi2GetStringStatus", value) == NULL ? fmi2Error : fmi2Discard;
}
