/*
 * fmi2_scaffold.h: what every FMI 2.0 Co-Simulation layer of the project shares, written once.
 *
 * Used by the Python FMUs' guard (fmi2_guard.c, and python_slave.c for its message formatting)
 * and by the native estimator's FMI layer (fmi2_estimator.c, which ships this header in its
 * sources/):
 *
 *   - the state machine (FMI 2.0 section 4.2.4): the states as bits, the table of the states in
 *     which the standard allows each function (ALLOWED_<function>), the transitions;
 *   - refusals: a call outside its states, or with arguments both layers check the same way (NULL
 *     arrays, a step that is not finite and > 0, fmi2Instantiate's instance name, fmuType and
 *     GUID), is logged with a message naming the function, returns fmi2Error and puts the
 *     instance in the error state, which only fmi2Reset and fmi2SetFMUstate leave;
 *   - logging: warnings and errors always reach the host; other messages only with loggingOn and
 *     their category (by status: logAll, logStatusWarning, ...) enabled. Messages are formatted
 *     here and passed to the host's logger as text ("%s"), so that a '%' in them is never read as
 *     a conversion; without a logger (some hosts pass NULL), they go to stderr.
 *
 * A header of static functions rather than a C file of its own: no symbol is exported (two FMUs
 * in one host process cannot bind to each other's copy), no build lists another file, and the
 * checks of the hot path (fmi2_refused, fmi2_arrays_refused, fmi2_step_refused) stay inline in
 * fmi2DoStep, fmi2SetReal and fmi2GetReal as they were. They are `static inline` so that a layer
 * that does not call one of them compiles without an unused-function warning; the compiler
 * decides what it inlines. C99.
 */
#ifndef FMI2_SCAFFOLD_H
#define FMI2_SCAFFOLD_H

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"

#define FMI2_MESSAGE_SIZE 16384  /* the longest message, every estimator parameter out of range, is about 9 kB */

/* -- the state machine ------------------------------------------------------------------------- */

/* FMI 2.0 Co-Simulation states, as bits so that a mask says where a function is allowed. */
typedef enum {
    STATE_INSTANTIATED = 1 << 0,
    STATE_INITIALIZATION = 1 << 1,
    STATE_STEP_COMPLETE = 1 << 2,
    STATE_TERMINATED = 1 << 3,
    STATE_ERROR = 1 << 4               /* until fmi2Reset or fmi2SetFMUstate */
} MachineState;

#define ANY_STATE (STATE_INSTANTIATED | STATE_INITIALIZATION | STATE_STEP_COMPLETE | STATE_TERMINATED | STATE_ERROR)
#define GETTER_STATES (STATE_INITIALIZATION | STATE_STEP_COMPLETE | STATE_TERMINATED | STATE_ERROR)
#define SETTER_STATES (STATE_INSTANTIATED | STATE_INITIALIZATION | STATE_STEP_COMPLETE)

/* Where the standard allows each function (fmi2Instantiate and fmi2FreeInstance: always). */
#define ALLOWED_fmi2SetDebugLogging ANY_STATE
#define ALLOWED_fmi2SetupExperiment STATE_INSTANTIATED   /* later, it would move the clock */
#define ALLOWED_fmi2EnterInitializationMode STATE_INSTANTIATED
#define ALLOWED_fmi2ExitInitializationMode STATE_INITIALIZATION
#define ALLOWED_fmi2Terminate (STATE_STEP_COMPLETE | STATE_ERROR)
#define ALLOWED_fmi2Reset ANY_STATE
#define ALLOWED_fmi2GetReal GETTER_STATES
#define ALLOWED_fmi2GetInteger GETTER_STATES
#define ALLOWED_fmi2GetBoolean GETTER_STATES
#define ALLOWED_fmi2GetString GETTER_STATES
#define ALLOWED_fmi2SetReal SETTER_STATES
#define ALLOWED_fmi2SetInteger SETTER_STATES
#define ALLOWED_fmi2SetBoolean SETTER_STATES
#define ALLOWED_fmi2SetString SETTER_STATES
#define ALLOWED_fmi2GetFMUstate ANY_STATE
#define ALLOWED_fmi2SetFMUstate ANY_STATE
#define ALLOWED_fmi2FreeFMUstate ANY_STATE
#define ALLOWED_fmi2SerializedFMUstateSize ANY_STATE
#define ALLOWED_fmi2SerializeFMUstate ANY_STATE
#define ALLOWED_fmi2DeSerializeFMUstate ANY_STATE
#define ALLOWED_fmi2GetDirectionalDerivative GETTER_STATES
#define ALLOWED_fmi2SetRealInputDerivatives SETTER_STATES
#define ALLOWED_fmi2GetRealOutputDerivatives (STATE_STEP_COMPLETE | STATE_TERMINATED | STATE_ERROR)
#define ALLOWED_fmi2DoStep STATE_STEP_COMPLETE
#define ALLOWED_fmi2CancelStep ANY_STATE
#define ALLOWED_fmi2GetStatus ANY_STATE
#define ALLOWED_fmi2GetRealStatus ANY_STATE
#define ALLOWED_fmi2GetIntegerStatus ANY_STATE
#define ALLOWED_fmi2GetBooleanStatus ANY_STATE
#define ALLOWED_fmi2GetStringStatus ANY_STATE

/* Where a call leaves the instance when it succeeds; one that returns fmi2Error leaves it in
 * STATE_ERROR. fmi2SetFMUstate goes back to the state the FMU state was saved in. */
#define AFTER_fmi2EnterInitializationMode STATE_INITIALIZATION
#define AFTER_fmi2ExitInitializationMode STATE_STEP_COMPLETE
#define AFTER_fmi2Reset STATE_INSTANTIATED

/* fmi2Terminate: terminated, unless in the error state, which it does not leave. */
static inline MachineState fmi2_after_terminate(MachineState state) {
    return state == STATE_ERROR ? STATE_ERROR : STATE_TERMINATED;
}

static inline const char *fmi2_state_name(MachineState state) {
    switch (state) {
    case STATE_INSTANTIATED: return "instantiated (before fmi2EnterInitializationMode)";
    case STATE_INITIALIZATION: return "initialization mode";
    case STATE_STEP_COMPLETE: return "stepping (after fmi2ExitInitializationMode)";
    case STATE_TERMINATED: return "terminated";
    default: return "the error state";
    }
}

/* -- what every instance has -------------------------------------------------------------------- */

/* The log categories of the model descriptions, by the status of a message. */
enum { CATEGORY_ALL, CATEGORY_WARNING, CATEGORY_DISCARD, CATEGORY_ERROR, CATEGORY_FATAL, CATEGORY_COUNT };
static const char *const CATEGORY_NAMES[CATEGORY_COUNT] = {"logAll", "logStatusWarning", "logStatusDiscard",
                                                           "logStatusError", "logStatusFatal"};
#define ALL_CATEGORIES ((1u << CATEGORY_COUNT) - 1u)

/* The host's logger, what it asked to be logged, and the state machine's state. */
typedef struct {
    fmi2CallbackLogger logger;            /* NULL: messages go to stderr */
    fmi2ComponentEnvironment environment;
    const char *name;                     /* the instance name the logger is given (the FMU owns the text) */
    int logging_on;                       /* loggingOn, or fmi2SetDebugLogging's */
    unsigned categories;                  /* bit k: CATEGORY_NAMES[k] enabled */
    MachineState state;
} Fmi2Common;

/* A new instance's: `name`, or `fallback` where the host gave none (NULL or empty); every category. */
static inline Fmi2Common fmi2_common(const fmi2CallbackFunctions *functions, fmi2String name, const char *fallback,
                                     fmi2Boolean logging_on) {
    Fmi2Common common;
    memset(&common, 0, sizeof common);
    if (functions != NULL) {
        common.logger = functions->logger;
        common.environment = functions->componentEnvironment;
    }
    common.name = name != NULL && name[0] != '\0' ? name : fallback;
    common.logging_on = logging_on != fmi2False;
    common.categories = ALL_CATEGORIES;
    common.state = STATE_INSTANTIATED;
    return common;
}

/* -- logging -------------------------------------------------------------------------------------- */

static inline int fmi2_category_of(fmi2Status status) {
    switch (status) {
    case fmi2Warning: return CATEGORY_WARNING;
    case fmi2Discard: return CATEGORY_DISCARD;
    case fmi2Error: return CATEGORY_ERROR;
    case fmi2Fatal: return CATEGORY_FATAL;
    default: return CATEGORY_ALL;
    }
}

/* Whether a message of `status` reaches the host: warnings and errors always. */
static inline int fmi2_wanted(const Fmi2Common *common, fmi2Status status) {
    return status >= fmi2Warning || (common->logging_on && (common->categories >> fmi2_category_of(status)) & 1u);
}

/* `text` to the host as it is, unfiltered. */
static inline void fmi2_log_text(const Fmi2Common *common, fmi2Status status, const char *category, const char *text) {
    if (common->logger != NULL)
        common->logger(common->environment, common->name, status, category, "%s", text);
    else
        fprintf(stderr, "[%s] %s\n", common->name != NULL ? common->name : "FMU", text);
}

/* Declares `message`, a buffer of FMI2_MESSAGE_SIZE, holding the text of a variadic function's `format`. */
#define FMI2_FORMAT(message, format) \
    char message[FMI2_MESSAGE_SIZE]; \
    do { \
        va_list arguments_; \
        va_start(arguments_, format); \
        vsnprintf(message, sizeof message, format, arguments_); \
        va_end(arguments_); \
    } while (0)

/* A message of `status`, if it is wanted, in the category of its status. */
static inline void fmi2_log(const Fmi2Common *common, fmi2Status status, const char *format, ...) {
    if (!fmi2_wanted(common, status)) return;
    FMI2_FORMAT(message, format);
    fmi2_log_text(common, status, CATEGORY_NAMES[fmi2_category_of(status)], message);
}

/* -- refusals ------------------------------------------------------------------------------------- */

/* Log the error, enter the error state, return fmi2Error. */
static inline fmi2Status fmi2_fail(Fmi2Common *common, const char *format, ...) {
    FMI2_FORMAT(message, format);
    fmi2_log_text(common, fmi2Error, CATEGORY_NAMES[CATEGORY_ERROR], message);
    common->state = STATE_ERROR;
    return fmi2Error;
}

/* The message of a call refused in the instance's state; the error state entered. */
static inline void fmi2_refuse_call(Fmi2Common *common, const char *function) {
    if (common->state == STATE_ERROR)
        fmi2_log(common, fmi2Error, "%s refused: the instance is in the error state: call fmi2Reset, fmi2SetFMUstate "
                 "with a state saved before, or fmi2FreeInstance", function);
    else
        fmi2_fail(common, "%s is not allowed while the instance is %s (FMI 2.0 state machine)", function,
                  fmi2_state_name(common->state));
}

/* 1 if `function` is not allowed in the instance's state (logged, the error state entered): the
 * caller returns fmi2Error. */
static inline int fmi2_refused(Fmi2Common *common, const char *function, int allowed) {
    if (common->state & allowed) return 0;
    fmi2_refuse_call(common, function);
    return 1;
}

/* fmi2_refused with the function's states from the table. */
#define FMI2_REFUSED(common, function) fmi2_refused(common, #function, ALLOWED_##function)

/* After a call that moves the state machine: `next`, unless it failed (then the error state). */
static inline fmi2Status fmi2_moved(Fmi2Common *common, fmi2Status status, MachineState next) {
    common->state = status == fmi2Error ? STATE_ERROR : next;
    return status;
}

/* A getter's or setter's arrays: NULL for nvr > 0 is refused (1, logged, the error state). */
static inline int fmi2_arrays_refused(Fmi2Common *common, const char *function, const fmi2ValueReference vr[],
                                      size_t nvr, const void *values) {
    if (nvr == 0 || (vr != NULL && values != NULL)) return 0;
    fmi2_fail(common, "%s: NULL value reference or value array for %zu variables", function, nvr);
    return 1;
}

/* fmi2DoStep's arguments: both finite, the step > 0 (else 1, logged, the error state). */
static inline int fmi2_step_refused(Fmi2Common *common, fmi2Real t, fmi2Real h) {
    if (isfinite(t) && isfinite(h) && h > 0.0 && isfinite(t + h)) return 0;
    fmi2_fail(common, "fmi2DoStep: communication point %g s and step %g s: both must be finite and the step > 0", t, h);
    return 1;
}

/* -- fmi2Instantiate ------------------------------------------------------------------------------ */

/* Refuse an fmi2Instantiate: log "fmi2Instantiate: <message>" through `probe` (the instance
 * that is not made), return NULL. */
static inline fmi2Component fmi2_refuse_instance(const Fmi2Common *probe, const char *format, ...) {
    FMI2_FORMAT(message, format);
    fmi2_log(probe, fmi2Error, "fmi2Instantiate: %s", message);
    return NULL;
}

/* The instance name (not NULL or empty) and fmuType (Co-Simulation) of `model`: 1 if refused (logged). */
static inline int fmi2_instance_refused(const Fmi2Common *probe, const char *model, fmi2String name, fmi2Type type) {
    if (name == NULL || name[0] == '\0') {
        fmi2_refuse_instance(probe, "the instance name is NULL or empty");
        return 1;
    }
    if (type != fmi2CoSimulation) {
        fmi2_refuse_instance(probe, "%s is a Co-Simulation FMU only (fmuType %d asked for)", model, (int)type);
        return 1;
    }
    return 0;
}

/* The host's GUID against the FMU's `expected`: 1 if it differs (logged). */
static inline int fmi2_guid_refused(const Fmi2Common *probe, fmi2String guid, const char *expected) {
    if (guid != NULL && strcmp(guid, expected) == 0) return 0;
    fmi2_refuse_instance(probe, "GUID %s does not match this FMU's %s (a model description of another FMU or build)",
                         guid != NULL ? guid : "(NULL)", expected);
    return 1;
}

#endif
