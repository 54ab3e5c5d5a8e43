/* FMI 3.0 Co-Simulation interface of the vehicle model: the same model (vm_model.c) and the same
 * variable table (vm_variables.c) as fmi2_wrapper.c, so both FMUs compute bit-identical outputs.
 *
 * As in the FMI 2.0 wrapper, every entry point first checks that the call is legal in the
 * instance's state (FMI 3.0 Co-Simulation without event mode, sec. 4.2), then its arguments
 * (NULL pointers, unknown value references, array sizes, NaN/Inf and values outside the table's
 * [min, max]); a bad call answers fmi3Error with a logged message and leaves the instance as it
 * was. A step of more than 1e6 internal steps answers fmi3Discard (nothing computed, retry with
 * shorter steps). A step whose result is not finite puts the instance into the error state.
 * Only Float64 and Boolean variables exist; the other types, Model Exchange, Scheduled
 * Execution, clocks, event mode and derivatives answer fmi3Error. No global mutable state.
 */
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "vm_model.h"
#include "vm_variables.h"

typedef enum {
    ST_INSTANTIATED = 1 << 0,
    ST_INITIALIZATION = 1 << 1,
    ST_STEP_MODE = 1 << 2,
    ST_TERMINATED = 1 << 3,
    ST_ERROR = 1 << 4,
} InstanceState;

#define ANY_STATE (ST_INSTANTIATED | ST_INITIALIZATION | ST_STEP_MODE | ST_TERMINATED | ST_ERROR)
#define AFTER_INIT (ST_INITIALIZATION | ST_STEP_MODE | ST_TERMINATED | ST_ERROR)
#define SETTABLE (ST_INSTANTIATED | ST_INITIALIZATION | ST_STEP_MODE)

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

typedef struct {
    fmi3LogMessageCallback log_message;
    fmi3InstanceEnvironment env;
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

static const double MAX_INTERNAL_STEPS_PER_CALL = 1e6;
static const char SERIAL_MAGIC[8] = {'V', 'M', 'S', 'T', 'A', 'T', 'E', '3'};

static void log_message(const LogContext *lc, fmi3Status status, unsigned category, const char *fmt, ...) {
    if (lc == NULL || lc->log_message == NULL) {
        return;
    }
    const int always = status == fmi3Error || status == fmi3Fatal;
    if (!always && !(lc->logging_on && (lc->categories & (category | CAT_ALL)))) {
        return;
    }
    char buf[512];
    const int head = snprintf(buf, sizeof buf, "%s: ", lc->name);
    va_list args;
    va_start(args, fmt);
    vsnprintf(buf + head, sizeof buf - (size_t)head, fmt, args);
    va_end(args);
    const char *cat = category == CAT_WARNING   ? "logStatusWarning"
                      : category == CAT_EVENTS  ? "logEvents"
                      : category == CAT_ERROR   ? "logStatusError"
                      : category == CAT_DISCARD ? "logStatusDiscard"
                                                : "logAll";
    lc->log_message(lc->env, status, cat, buf);
}

#define ERROR_MSG(inst, ...) log_message(&(inst)->log, fmi3Error, CAT_ERROR, __VA_ARGS__)

static const char *state_name(InstanceState s) {
    switch (s) {
    case ST_INSTANTIATED: return "instantiated";
    case ST_INITIALIZATION: return "initialization mode";
    case ST_STEP_MODE: return "step mode";
    case ST_TERMINATED: return "terminated";
    default: return "error";
    }
}

static Instance *checked(fmi3Instance c, const char *function, unsigned mask) {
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

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    Instance *inst = checked(instance, "fmi3SetDebugLogging", ANY_STATE);
    if (inst == NULL) {
        return fmi3Error;
    }
    if (nCategories > 0 && categories == NULL) {
        ERROR_MSG(inst, "fmi3SetDebugLogging: categories is NULL");
        return fmi3Error;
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
            ERROR_MSG(inst, "fmi3SetDebugLogging: unknown log category '%s'",
                      categories[i] ? categories[i] : "(NULL)");
            return fmi3Error;
        }
        mask |= bit;
    }
    inst->log.logging_on = loggingOn ? 1 : 0;
    inst->log.categories = nCategories == 0 ? ALL_CATEGORIES : mask;
    return fmi3OK;
}

static void reset_run(Instance *inst) {
    memset(&inst->run, 0, sizeof inst->run);
    vm_set_start_values(&inst->run.model);
    inst->run.state = ST_INSTANTIATED;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    const char *name = (instanceName != NULL && instanceName[0] != '\0') ? instanceName : NULL;
    LogContext scratch;
    memset(&scratch, 0, sizeof scratch);
    scratch.log_message = logMessage;
    scratch.env = instanceEnvironment;
    snprintf(scratch.name, sizeof scratch.name, "%s", name ? name : "(unnamed)");
    if (name == NULL) {
        log_message(&scratch, fmi3Error, CAT_ERROR, "fmi3InstantiateCoSimulation: instanceName is NULL or empty");
        return NULL;
    }
    if (instantiationToken == NULL || strcmp(instantiationToken, VM_GUID) != 0) {
        log_message(&scratch, fmi3Error, CAT_ERROR,
                    "fmi3InstantiateCoSimulation: instantiationToken '%s' does not match this binary's '%s'",
                    instantiationToken ? instantiationToken : "(NULL)", VM_GUID);
        return NULL;
    }
    if (eventModeUsed) {
        log_message(&scratch, fmi3Error, CAT_ERROR,
                    "fmi3InstantiateCoSimulation: the FMU has no event mode (hasEventMode = false)");
        return NULL;
    }
    if (nRequiredIntermediateVariables > 0) {
        log_message(&scratch, fmi3Error, CAT_ERROR,
                    "fmi3InstantiateCoSimulation: the FMU provides no intermediate update");
        return NULL;
    }
    Instance *inst = (Instance *)calloc(1, sizeof(Instance));
    if (inst == NULL) {
        log_message(&scratch, fmi3Error, CAT_ERROR, "fmi3InstantiateCoSimulation: out of memory");
        return NULL;
    }
    scratch.logging_on = loggingOn ? 1 : 0;
    scratch.categories = ALL_CATEGORIES;
    inst->log = scratch;
    reset_run(inst);
    return inst;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    LogContext lc = {logMessage, instanceEnvironment, "", 0, ALL_CATEGORIES};
    snprintf(lc.name, sizeof lc.name, "%s", instanceName ? instanceName : "(unnamed)");
    log_message(&lc, fmi3Error, CAT_ERROR, "fmi3InstantiateModelExchange: only Co-Simulation is supported");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    LogContext lc = {logMessage, instanceEnvironment, "", 0, ALL_CATEGORIES};
    snprintf(lc.name, sizeof lc.name, "%s", instanceName ? instanceName : "(unnamed)");
    log_message(&lc, fmi3Error, CAT_ERROR, "fmi3InstantiateScheduledExecution: only Co-Simulation is supported");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { free(instance); }

/* ---- initialization, termination, reset ---- */

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    Instance *inst = checked(instance, "fmi3EnterInitializationMode", ST_INSTANTIATED);
    if (inst == NULL) {
        return fmi3Error;
    }
    if (!isfinite(startTime) || (stopTimeDefined && (!isfinite(stopTime) || stopTime < startTime))) {
        ERROR_MSG(inst, "fmi3EnterInitializationMode: startTime %g / stopTime %g are not valid",
                  startTime, stopTime);
        return fmi3Error;
    }
    inst->run.start_time = startTime;
    inst->run.stop_time_defined = stopTimeDefined ? 1 : 0;
    inst->run.stop_time = stopTime;
    inst->run.model.s.t = startTime;
    inst->run.state = ST_INITIALIZATION;
    return fmi3OK;
}

static fmi3Status initialize_model(Instance *inst, const char *function) {
    char msg[400];
    if (vm_validate(&inst->run.model.p, msg, sizeof msg) != 0) {
        ERROR_MSG(inst, "%s: parameters refused: %s", function, msg);
        return fmi3Error;
    }
    if (vm_footprint_warning(&inst->run.model.p, msg, sizeof msg) != 0) {
        log_message(&inst->log, fmi3Warning, CAT_WARNING, "%s: %s", function, msg);
    }
    vm_initialize(&inst->run.model, inst->run.start_time);
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    Instance *inst = checked(instance, "fmi3ExitInitializationMode", ST_INITIALIZATION);
    if (inst == NULL) {
        return fmi3Error;
    }
    if (initialize_model(inst, "fmi3ExitInitializationMode") != fmi3OK) {
        return fmi3Error;
    }
    log_message(&inst->log, fmi3OK, CAT_EVENTS, "initialized: mass %g kg, internal step %g s, v0 %g m/s",
                inst->run.model.p.mass, inst->run.model.p.internal_step, inst->run.model.p.v0);
    inst->run.state = ST_STEP_MODE;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    Instance *inst = checked(instance, "fmi3EnterEventMode", ANY_STATE);
    if (inst != NULL) {
        ERROR_MSG(inst, "fmi3EnterEventMode: the FMU has no event mode");
    }
    return fmi3Error;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    Instance *inst = checked(instance, "fmi3Terminate", ST_STEP_MODE);
    if (inst == NULL) {
        return fmi3Error;
    }
    inst->run.state = ST_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    Instance *inst = checked(instance, "fmi3Reset", ANY_STATE);
    if (inst == NULL) {
        return fmi3Error;
    }
    reset_run(inst);
    return fmi3OK;
}

/* ---- getting and setting values ---- */

/* Checks the common arguments of a getter or setter: NULL arrays, nValues == nValueReferences. */
static Instance *access_call(fmi3Instance instance, const char *function, unsigned mask,
                             const fmi3ValueReference vr[], size_t nvr, const void *values,
                             size_t nValues) {
    Instance *inst = checked(instance, function, mask);
    if (inst == NULL) {
        return NULL;
    }
    if (nvr > 0 && (vr == NULL || values == NULL)) {
        ERROR_MSG(inst, "%s: valueReferences or values is NULL", function);
        return NULL;
    }
    if (nValues != nvr) {
        ERROR_MSG(inst, "%s: nValues = %zu, expected %zu (the FMU has no arrays)", function,
                  nValues, nvr);
        return NULL;
    }
    return inst;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    Instance *inst = access_call(instance, "fmi3GetFloat64", AFTER_INIT, valueReferences,
                                 nValueReferences, values, nValues);
    if (inst == NULL) {
        return fmi3Error;
    }
    if (inst->run.state == ST_INITIALIZATION && initialize_model(inst, "fmi3GetFloat64") != fmi3OK) {
        return fmi3Error;
    }
    for (size_t i = 0; i < nValueReferences; ++i) {
        if (valueReferences[i] == 0u) {
            values[i] = inst->run.model.s.t;
            continue;
        }
        const VmVariable *v = vm_find_variable(valueReferences[i]);
        if (v == NULL || v->type != VM_REAL) {
            ERROR_MSG(inst, "fmi3GetFloat64: unknown value reference %u%s", valueReferences[i],
                      v == NULL ? "" : " (a Boolean variable: use fmi3GetBoolean)");
            return fmi3Error;
        }
        values[i] = *field(inst, v);
    }
    return fmi3OK;
}

/* The variable behind vr if it may be set now with the given type, else NULL (with a message). */
static const VmVariable *settable(Instance *inst, const char *function, fmi3ValueReference vr,
                                  VmType type) {
    const VmVariable *v = vm_find_variable(vr);
    if (v == NULL || v->type != type) {
        ERROR_MSG(inst, "%s: unknown value reference %u%s", function, vr,
                  v == NULL ? "" : " (a variable of another type)");
        return NULL;
    }
    if (v->causality == VM_OUTPUT) {
        ERROR_MSG(inst, "%s: '%s' is an output and cannot be set", function, v->name);
        return NULL;
    }
    if (v->causality == VM_PARAMETER && inst->run.state == ST_STEP_MODE) {
        ERROR_MSG(inst, "%s: parameter '%s' is fixed after initialization (use fmi3Reset)", function,
                  v->name);
        return NULL;
    }
    return v;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
    Instance *inst = access_call(instance, "fmi3SetFloat64", SETTABLE, valueReferences,
                                 nValueReferences, values, nValues);
    if (inst == NULL) {
        return fmi3Error;
    }
    for (size_t i = 0; i < nValueReferences; ++i) {
        const VmVariable *v = settable(inst, "fmi3SetFloat64", valueReferences[i], VM_REAL);
        if (v == NULL) {
            return fmi3Error;
        }
        if (!(values[i] >= v->min && values[i] <= v->max)) {
            ERROR_MSG(inst, "fmi3SetFloat64: %s = %g is not a finite value in [%g, %g]", v->name,
                      values[i], v->min, v->max);
            return fmi3Error;
        }
    }
    for (size_t i = 0; i < nValueReferences; ++i) {
        *field(inst, vm_find_variable(valueReferences[i])) = values[i];
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Boolean values[], size_t nValues) {
    Instance *inst = access_call(instance, "fmi3GetBoolean", AFTER_INIT, valueReferences,
                                 nValueReferences, values, nValues);
    if (inst == NULL) {
        return fmi3Error;
    }
    for (size_t i = 0; i < nValueReferences; ++i) {
        const VmVariable *v = vm_find_variable(valueReferences[i]);
        if (v == NULL || v->type != VM_BOOLEAN) {
            ERROR_MSG(inst, "fmi3GetBoolean: unknown value reference %u (not a Boolean variable)",
                      valueReferences[i]);
            return fmi3Error;
        }
        values[i] = *field(inst, v) != 0.0;
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Boolean values[], size_t nValues) {
    Instance *inst = access_call(instance, "fmi3SetBoolean", SETTABLE, valueReferences,
                                 nValueReferences, values, nValues);
    if (inst == NULL) {
        return fmi3Error;
    }
    for (size_t i = 0; i < nValueReferences; ++i) {
        if (settable(inst, "fmi3SetBoolean", valueReferences[i], VM_BOOLEAN) == NULL) {
            return fmi3Error;
        }
    }
    for (size_t i = 0; i < nValueReferences; ++i) {
        *field(inst, vm_find_variable(valueReferences[i])) = values[i] ? 1.0 : 0.0;
    }
    return fmi3OK;
}

/* Getters and setters of the types the FMU has no variable of: fine for no value reference. */
static fmi3Status no_such_type(fmi3Instance instance, const char *function, unsigned mask,
                               const fmi3ValueReference vr[], size_t nvr) {
    Instance *inst = checked(instance, function, mask);
    if (inst == NULL) {
        return fmi3Error;
    }
    if (nvr > 0) {
        ERROR_MSG(inst, "%s: unknown value reference %u (the FMU has only Float64 and Boolean variables)",
                  function, vr ? vr[0] : 0u);
        return fmi3Error;
    }
    return fmi3OK;
}

#define NO_SUCH_GETTER(NAME, TYPE)                                                                  \
    fmi3Status fmi3Get##NAME(fmi3Instance instance, const fmi3ValueReference valueReferences[],     \
                             size_t nValueReferences, TYPE values[], size_t nValues) {              \
        (void)values;                                                                               \
        (void)nValues;                                                                              \
        return no_such_type(instance, "fmi3Get" #NAME, AFTER_INIT, valueReferences, nValueReferences); \
    }
#define NO_SUCH_SETTER(NAME, TYPE)                                                                  \
    fmi3Status fmi3Set##NAME(fmi3Instance instance, const fmi3ValueReference valueReferences[],     \
                             size_t nValueReferences, const TYPE values[], size_t nValues) {        \
        (void)values;                                                                               \
        (void)nValues;                                                                              \
        return no_such_type(instance, "fmi3Set" #NAME, SETTABLE, valueReferences, nValueReferences); \
    }

NO_SUCH_GETTER(Float32, fmi3Float32)
NO_SUCH_GETTER(Int8, fmi3Int8)
NO_SUCH_GETTER(UInt8, fmi3UInt8)
NO_SUCH_GETTER(Int16, fmi3Int16)
NO_SUCH_GETTER(UInt16, fmi3UInt16)
NO_SUCH_GETTER(Int32, fmi3Int32)
NO_SUCH_GETTER(UInt32, fmi3UInt32)
NO_SUCH_GETTER(Int64, fmi3Int64)
NO_SUCH_GETTER(UInt64, fmi3UInt64)
NO_SUCH_GETTER(String, fmi3String)
NO_SUCH_SETTER(Float32, fmi3Float32)
NO_SUCH_SETTER(Int8, fmi3Int8)
NO_SUCH_SETTER(UInt8, fmi3UInt8)
NO_SUCH_SETTER(Int16, fmi3Int16)
NO_SUCH_SETTER(UInt16, fmi3UInt16)
NO_SUCH_SETTER(Int32, fmi3Int32)
NO_SUCH_SETTER(UInt32, fmi3UInt32)
NO_SUCH_SETTER(Int64, fmi3Int64)
NO_SUCH_SETTER(UInt64, fmi3UInt64)
NO_SUCH_SETTER(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[],
                         size_t nValues) {
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_such_type(instance, "fmi3GetBinary", AFTER_INIT, valueReferences, nValueReferences);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_such_type(instance, "fmi3SetBinary", SETTABLE, valueReferences, nValueReferences);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[]) {
    (void)values;
    return no_such_type(instance, "fmi3GetClock", AFTER_INIT, valueReferences, nValueReferences);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[]) {
    (void)values;
    return no_such_type(instance, "fmi3SetClock", SETTABLE, valueReferences, nValueReferences);
}

/* ---- functions of features the FMU does not have ---- */

static fmi3Status not_provided(fmi3Instance instance, const char *function) {
    Instance *inst = checked(instance, function, ANY_STATE);
    if (inst != NULL) {
        ERROR_MSG(inst, "%s: not provided by this FMU (Co-Simulation without event mode, "
                  "clocks or derivatives)", function);
    }
    return fmi3Error;
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference;
    (void)nDependencies;
    return not_provided(instance, "fmi3GetNumberOfVariableDependencies");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    return not_provided(instance, "fmi3GetVariableDependencies");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return not_provided(instance, "fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return not_provided(instance, "fmi3GetAdjointDerivative");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    return not_provided(instance, "fmi3EnterConfigurationMode");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    return not_provided(instance, "fmi3ExitConfigurationMode");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    (void)qualifiers;
    return not_provided(instance, "fmi3GetIntervalDecimal");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[],
                                   fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    return not_provided(instance, "fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    return not_provided(instance, "fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[],
                                fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return not_provided(instance, "fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    return not_provided(instance, "fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return not_provided(instance, "fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    return not_provided(instance, "fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return not_provided(instance, "fmi3SetShiftFraction");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    return not_provided(instance, "fmi3EvaluateDiscreteStates");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate;
    (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined;
    (void)nextEventTime;
    return not_provided(instance, "fmi3UpdateDiscreteStates");
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    return not_provided(instance, "fmi3EnterContinuousTimeMode");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    (void)enterEventMode;
    (void)terminateSimulation;
    return not_provided(instance, "fmi3CompletedIntegratorStep");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    (void)time;
    return not_provided(instance, "fmi3SetTime");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    (void)continuousStates;
    (void)nContinuousStates;
    return not_provided(instance, "fmi3SetContinuousStates");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    (void)derivatives;
    (void)nContinuousStates;
    return not_provided(instance, "fmi3GetContinuousStateDerivatives");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators) {
    (void)eventIndicators;
    (void)nEventIndicators;
    return not_provided(instance, "fmi3GetEventIndicators");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    (void)continuousStates;
    (void)nContinuousStates;
    return not_provided(instance, "fmi3GetContinuousStates");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    (void)nominals;
    (void)nContinuousStates;
    return not_provided(instance, "fmi3GetNominalsOfContinuousStates");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    (void)nEventIndicators;
    return not_provided(instance, "fmi3GetNumberOfEventIndicators");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    (void)nContinuousStates;
    return not_provided(instance, "fmi3GetNumberOfContinuousStates");
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    return not_provided(instance, "fmi3EnterStepMode");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference;
    (void)activationTime;
    return not_provided(instance, "fmi3ActivateModelPartition");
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

#define SNAPSHOT_FIELD(dst, bytes, member) \
    memcpy(&(dst), (bytes) + offsetof(Snapshot, member), sizeof(dst))

/* Serialized bytes must not make a later call index the brake delay line out of bounds. */
static int snapshot_is_sane(const fmi3Byte *bytes) {
    InstanceState s;
    SNAPSHOT_FIELD(s, bytes, state);
    if (s != ST_INSTANTIATED && s != ST_INITIALIZATION && s != ST_STEP_MODE && s != ST_TERMINATED &&
        s != ST_ERROR) {
        return 0;
    }
    if (s != ST_STEP_MODE) {
        return 1;
    }
    int n_dead, n_build;
    int32_t head, n_events;
    double phase, dt;
    SNAPSHOT_FIELD(n_dead, bytes, model.d.n_dead);
    SNAPSHOT_FIELD(n_build, bytes, model.d.n_build);
    SNAPSHOT_FIELD(head, bytes, model.s.brake_head);
    SNAPSHOT_FIELD(n_events, bytes, model.events.n);
    SNAPSHOT_FIELD(phase, bytes, model.s.grid_phase);
    SNAPSHOT_FIELD(dt, bytes, model.p.internal_step);
    return n_dead >= 0 && n_build >= 1 && n_dead + n_build < VM_BRAKE_HISTORY && head >= 0 &&
           head < VM_BRAKE_HISTORY && n_events >= 0 && n_events <= VM_MAX_EVENTS && phase >= 0.0 &&
           phase < dt;
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    Instance *inst = checked(instance, "fmi3GetFMUState", ANY_STATE);
    if (inst == NULL) {
        return fmi3Error;
    }
    if (FMUState == NULL) {
        ERROR_MSG(inst, "fmi3GetFMUState: FMUState is NULL");
        return fmi3Error;
    }
    Snapshot *snap = (Snapshot *)*FMUState;
    if (snap == NULL) {
        snap = (Snapshot *)malloc(sizeof(Snapshot));
        if (snap == NULL) {
            ERROR_MSG(inst, "fmi3GetFMUState: out of memory");
            return fmi3Error;
        }
    }
    memcpy(snap, &inst->run, sizeof(Snapshot));
    *FMUState = snap;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    Instance *inst = checked(instance, "fmi3SetFMUState", ANY_STATE);
    if (inst == NULL) {
        return fmi3Error;
    }
    if (FMUState == NULL) {
        ERROR_MSG(inst, "fmi3SetFMUState: FMUState is NULL");
        return fmi3Error;
    }
    memcpy(&inst->run, FMUState, sizeof(Snapshot));
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    Instance *inst = checked(instance, "fmi3FreeFMUState", ANY_STATE);
    if (inst == NULL) {
        return fmi3Error;
    }
    if (FMUState == NULL) {
        ERROR_MSG(inst, "fmi3FreeFMUState: FMUState is NULL");
        return fmi3Error;
    }
    free(*FMUState);
    *FMUState = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    Instance *inst = checked(instance, "fmi3SerializedFMUStateSize", ANY_STATE);
    if (inst == NULL) {
        return fmi3Error;
    }
    if (FMUState == NULL || size == NULL) {
        ERROR_MSG(inst, "fmi3SerializedFMUStateSize: FMUState or size is NULL");
        return fmi3Error;
    }
    *size = sizeof(SerialHeader) + sizeof(Snapshot);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
    Instance *inst = checked(instance, "fmi3SerializeFMUState", ANY_STATE);
    if (inst == NULL) {
        return fmi3Error;
    }
    if (FMUState == NULL || serializedState == NULL) {
        ERROR_MSG(inst, "fmi3SerializeFMUState: FMUState or serializedState is NULL");
        return fmi3Error;
    }
    if (size < sizeof(SerialHeader) + sizeof(Snapshot)) {
        ERROR_MSG(inst, "fmi3SerializeFMUState: buffer of %zu bytes is too small", size);
        return fmi3Error;
    }
    SerialHeader header;
    memset(&header, 0, sizeof header);
    memcpy(header.magic, SERIAL_MAGIC, sizeof SERIAL_MAGIC);
    snprintf(header.guid, sizeof header.guid, "%s", VM_GUID);
    header.size = sizeof(Snapshot);
    header.checksum = fnv1a((const unsigned char *)FMUState, sizeof(Snapshot));
    memcpy(serializedState, &header, sizeof header);
    memcpy(serializedState + sizeof header, FMUState, sizeof(Snapshot));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
    Instance *inst = checked(instance, "fmi3DeserializeFMUState", ANY_STATE);
    if (inst == NULL) {
        return fmi3Error;
    }
    if (serializedState == NULL || FMUState == NULL) {
        ERROR_MSG(inst, "fmi3DeserializeFMUState: serializedState or FMUState is NULL");
        return fmi3Error;
    }
    SerialHeader header;
    if (size != sizeof header + sizeof(Snapshot)) {
        ERROR_MSG(inst, "fmi3DeserializeFMUState: %zu bytes, expected %zu", size,
                  sizeof header + sizeof(Snapshot));
        return fmi3Error;
    }
    memcpy(&header, serializedState, sizeof header);
    char guid[sizeof header.guid];
    memset(guid, 0, sizeof guid);
    snprintf(guid, sizeof guid, "%s", VM_GUID);
    if (memcmp(header.magic, SERIAL_MAGIC, sizeof SERIAL_MAGIC) != 0 ||
        memcmp(header.guid, guid, sizeof guid) != 0 || header.size != sizeof(Snapshot)) {
        ERROR_MSG(inst, "fmi3DeserializeFMUState: the bytes are not a state of this FMU build");
        return fmi3Error;
    }
    const fmi3Byte *payload = serializedState + sizeof header;
    if (header.checksum != fnv1a((const unsigned char *)payload, sizeof(Snapshot)) ||
        !snapshot_is_sane(payload)) {
        ERROR_MSG(inst, "fmi3DeserializeFMUState: the bytes are corrupted (checksum or contents)");
        return fmi3Error;
    }
    Snapshot *snap = (Snapshot *)*FMUState;
    if (snap == NULL) {
        snap = (Snapshot *)malloc(sizeof(Snapshot));
        if (snap == NULL) {
            ERROR_MSG(inst, "fmi3DeserializeFMUState: out of memory");
            return fmi3Error;
        }
    }
    memcpy(snap, payload, sizeof(Snapshot));
    *FMUState = snap;
    return fmi3OK;
}

/* ---- co-simulation ---- */

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t nValues) {
    (void)valueReferences;
    (void)orders;
    (void)values;
    (void)nValues;
    Instance *inst = checked(instance, "fmi3GetOutputDerivatives", ST_STEP_MODE | ST_TERMINATED | ST_ERROR);
    if (inst != NULL && nValueReferences > 0) {
        ERROR_MSG(inst, "fmi3GetOutputDerivatives: the FMU provides no output derivatives");
        return fmi3Error;
    }
    return inst == NULL ? fmi3Error : fmi3OK;
}

/* Logs what the model recorded during a step: ABS activity (logEvents) and wheels leaving or
 * touching the road (logStatusWarning). */
static void log_events(const LogContext *lc, const VmEventLog *events) {
    for (int32_t k = 0; k < events->n; ++k) {
        const VmEvent *e = &events->e[k];
        const char *wheel = vm_wheel_name(e->wheel);
        switch (e->kind) {
        case VM_EV_ABS_ON:
            log_message(lc, fmi3OK, CAT_EVENTS, "t = %.3f s: ABS releases brake pressure on %s", e->t, wheel);
            break;
        case VM_EV_ABS_OFF:
            log_message(lc, fmi3OK, CAT_EVENTS, "t = %.3f s: ABS back to full pressure on %s", e->t, wheel);
            break;
        case VM_EV_LIFT_OFF:
            log_message(lc, fmi3Warning, CAT_WARNING, "t = %.3f s: wheel %s lifted off the road (Fz = 0)",
                        e->t, wheel);
            break;
        default:
            log_message(lc, fmi3Warning, CAT_WARNING, "t = %.3f s: wheel %s is back on the road", e->t, wheel);
            break;
        }
    }
    if (events->dropped > 0) {
        log_message(lc, fmi3OK, CAT_EVENTS, "%d more ABS or wheel-lift events in this step not listed",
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

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    (void)noSetFMUStatePriorToCurrentPoint;
    Instance *inst = checked(instance, "fmi3DoStep", ST_STEP_MODE);
    if (inst == NULL) {
        return fmi3Error;
    }
    if (eventHandlingNeeded == NULL || terminateSimulation == NULL || earlyReturn == NULL ||
        lastSuccessfulTime == NULL) {
        ERROR_MSG(inst, "fmi3DoStep: an output argument is NULL");
        return fmi3Error;
    }
    const double t = inst->run.model.s.t;
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = t;
    if (!(communicationStepSize > 0.0) || !isfinite(communicationStepSize)) {
        ERROR_MSG(inst, "fmi3DoStep: communicationStepSize %g must be finite and > 0",
                  communicationStepSize);
        return fmi3Error;
    }
    if (communicationStepSize > MAX_INTERNAL_STEPS_PER_CALL * inst->run.model.p.internal_step) {
        log_message(&inst->log, fmi3Discard, CAT_DISCARD,
                    "fmi3DoStep: communicationStepSize %g s is more than %g internal steps of %g s; "
                    "nothing computed, retry with shorter steps", communicationStepSize,
                    MAX_INTERNAL_STEPS_PER_CALL, inst->run.model.p.internal_step);
        return fmi3Discard;
    }
    if (!(fabs(currentCommunicationPoint - t) <= 1e-9 * (1.0 + fabs(t)))) {
        ERROR_MSG(inst, "fmi3DoStep: currentCommunicationPoint %.17g is not the FMU's time %.17g",
                  currentCommunicationPoint, t);
        return fmi3Error;
    }
    if (inst->run.stop_time_defined &&
        t + communicationStepSize > inst->run.stop_time + 1e-9 * (1.0 + fabs(t))) {
        ERROR_MSG(inst, "fmi3DoStep: the step to %g passes the stop time %g",
                  t + communicationStepSize, inst->run.stop_time);
        return fmi3Error;
    }
    inst->run.model.events.n = 0;
    inst->run.model.events.dropped = 0;
    vm_advance(&inst->run.model, communicationStepSize);
    log_events(&inst->log, &inst->run.model.events);
    if (!outputs_finite(&inst->run.model.y)) {
        ERROR_MSG(inst, "fmi3DoStep: the solution is not finite at t = %g", inst->run.model.s.t);
        inst->run.state = ST_ERROR;
        return fmi3Error;
    }
    *lastSuccessfulTime = inst->run.model.s.t;
    return fmi3OK;
}
