/*
 * fmi2_guard.c: the native front of the project's pythonfmu FMUs (FMI 2.0 Co-Simulation).
 *
 * pythonfmu's binary (shipped inside the FMU as binaries/linux64/pythonfmu-export.so) runs the
 * Python slave. This library is the FMU's own binary (<modelIdentifier>.so); it forwards every
 * FMI call to pythonfmu's and mends what pythonfmu 0.7 does not do as FMI 2.0 asks:
 *
 *   - libpython: pythonfmu's binary does not link it, so a host that is not Python cannot load
 *     it. The guard loads libpython (PYTHON_SONAME, then the build machine's PYTHON_LIBDIR)
 *     before pythonfmu's binary, and starts the interpreter with Py_InitializeFromConfig, which
 *     reports a missing standard library instead of aborting the host. Each failure is logged
 *     through the host's logger with what to set, and fmi2Instantiate returns NULL.
 *   - status: pythonfmu cannot return fmi2Error (a Python exception gives fmi2Fatal, through a
 *     path that corrupts the interpreter's memory, so the Python side never lets one through:
 *     fmu_slave_base.TableSlave logs it instead). A message logged with status error during a
 *     call makes the guard return fmi2Error for that call; fmi2Fatal from pythonfmu also
 *     becomes fmi2Error. Either way the instance enters the error state (FMI 2.0 section
 *     2.1.3): steps and setters are refused until fmi2Reset, or fmi2SetFMUstate with a state
 *     saved before; getters, fmi2Terminate and fmi2FreeInstance stay allowed.
 *   - logging: pythonfmu drops every message when loggingOn is false. The guard runs it with
 *     logging on and forwards warnings and errors always, the rest only when the host asked
 *     (by status; log categories are not filtered). Messages are passed on as text.
 *   - resource URI: "file:/path" and "file://localhost/path" (FMI 2.0.5, RFC 8089) are given to
 *     pythonfmu as "file:///path", the only form it reads.
 *
 * Built by build_fmu.py with -DPYTHON_SONAME=... -DPYTHON_LIBDIR=... -I<Python include>
 * -I<FMI 2.0 headers>; the Python headers give the PyConfig layout, but no Python symbol is
 * linked: all are looked up with dlsym once libpython is loaded.
 */

#define _GNU_SOURCE
#include <Python.h>
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define INNER_LIBRARY "pythonfmu-export.so"
#define MESSAGE_SIZE 4096

/* pythonfmu's FMI functions, looked up once per process. */
#define INNER_FUNCTIONS(X) \
    X(fmi2SetDebugLogging) X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetupExperiment) \
    X(fmi2EnterInitializationMode) X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset) \
    X(fmi2GetReal) X(fmi2GetInteger) X(fmi2GetBoolean) X(fmi2GetString) \
    X(fmi2SetReal) X(fmi2SetInteger) X(fmi2SetBoolean) X(fmi2SetString) \
    X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate) X(fmi2SerializedFMUstateSize) \
    X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate) X(fmi2GetDirectionalDerivative) \
    X(fmi2SetRealInputDerivatives) X(fmi2GetRealOutputDerivatives) X(fmi2DoStep) X(fmi2CancelStep) \
    X(fmi2GetStatus) X(fmi2GetRealStatus) X(fmi2GetIntegerStatus) X(fmi2GetBooleanStatus) \
    X(fmi2GetStringStatus)

static struct {
#define DECLARE(name) name##TYPE *name;
    INNER_FUNCTIONS(DECLARE)
#undef DECLARE
} inner;

typedef struct {
    fmi2Component inner;                 /* pythonfmu's instance */
    fmi2CallbackFunctions host;          /* the host's callbacks */
    fmi2CallbackFunctions for_inner;     /* ours, given to pythonfmu */
    char *instance_name;
    fmi2Boolean logging_on;              /* what the host asked for */
    int error_logged;                    /* an error message arrived during the current call */
    int failed;                          /* error state until fmi2Reset or fmi2SetFMUstate */
} Guard;

/* Log through the host's logger; without one (some hosts pass NULL), to stderr. */
static void host_log(const fmi2CallbackFunctions *host, fmi2ComponentEnvironment env, const char *instance,
                     fmi2Status status, const char *format, ...) {
    char message[MESSAGE_SIZE];
    va_list args;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    if (host != NULL && host->logger != NULL) {
        host->logger(env, instance, status, status >= fmi2Error ? "logStatusError" : "logAll", "%s", message);
    } else {
        fprintf(stderr, "[%s] %s\n", instance != NULL ? instance : "FMU", message);
    }
}

#define GUARD_LOG(g, status, ...) \
    host_log(&(g)->host, (g)->host.componentEnvironment, (g)->instance_name, status, __VA_ARGS__)

/* pythonfmu's messages reach the host through here: fatal (a Python exception) becomes error.
 * pythonfmu 0.7 passes each message as the format string with no arguments, so it is used as
 * text, never formatted: a '%' in a Python message (a user's string, say) must not be read
 * as a conversion. */
static void inner_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                         fmi2String category, fmi2String message, ...) {
    Guard *g = (Guard *)env;
    static const char fatal_prefix[] = "Fatal py exception encountered: ";
    const char *text = message != NULL ? message : "";
    if (category == NULL) category = "logAll";
    if (status >= fmi2Error) g->error_logged = 1;
    if (status == fmi2Fatal) {
        status = fmi2Error;
        category = "logStatusError";
        if (strncmp(text, fatal_prefix, sizeof fatal_prefix - 1) == 0) text += sizeof fatal_prefix - 1;
    }
    if (status < fmi2Warning && !g->logging_on) return;
    const char *prefix = text == message ? "" : "Python exception in ";
    if (g->host.logger != NULL) {
        g->host.logger(g->host.componentEnvironment, instance, status, category, "%s%s", prefix, text);
    } else {
        fprintf(stderr, "[%s] %s%s\n", instance, prefix, text);
    }
}

/* The folder of this library, with a trailing '/'. */
static int own_folder(char *folder, size_t size) {
    Dl_info info;
    if (dladdr((void *)&own_folder, &info) == 0 || info.dli_fname == NULL) return 0;
    snprintf(folder, size, "%s", info.dli_fname);
    char *slash = strrchr(folder, '/');
    if (slash == NULL) return 0;
    slash[1] = '\0';
    return 1;
}

/* Load libpython (unless the host already has it) and start the interpreter. */
static int start_python(const fmi2CallbackFunctions *host, const char *instance) {
    fmi2ComponentEnvironment env = host != NULL ? host->componentEnvironment : NULL;
    void *python = RTLD_DEFAULT;
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized") == NULL) {
        python = dlopen(PYTHON_SONAME, RTLD_NOW | RTLD_GLOBAL);
        if (python == NULL) python = dlopen(PYTHON_LIBDIR "/" PYTHON_SONAME, RTLD_NOW | RTLD_GLOBAL);
        if (python == NULL) {
            host_log(host, env, instance, fmi2Error,
                     "this FMU runs Python %d.%d and cannot load %s (%s). Put the folder of %s on "
                     "LD_LIBRARY_PATH or start the host with LD_PRELOAD=/path/to/%s "
                     "(documentation/externalDependencies.txt in the FMU; `truck-fmu-host env` prints it)",
                     PY_MAJOR_VERSION, PY_MINOR_VERSION, PYTHON_SONAME, dlerror(), PYTHON_SONAME, PYTHON_SONAME);
            return 0;
        }
    }
    __typeof__(Py_IsInitialized) *is_initialized = dlsym(python, "Py_IsInitialized");
    if (is_initialized == NULL) {
        host_log(host, env, instance, fmi2Error, "the loaded libpython has no Py_IsInitialized");
        return 0;
    }
    if (is_initialized()) return 1;  /* a Python host (FMPy), or another instance started it */

    __typeof__(PyConfig_InitPythonConfig) *init_config = dlsym(python, "PyConfig_InitPythonConfig");
    __typeof__(Py_InitializeFromConfig) *initialize = dlsym(python, "Py_InitializeFromConfig");
    __typeof__(PyConfig_Clear) *clear_config = dlsym(python, "PyConfig_Clear");
    __typeof__(PyStatus_Exception) *is_exception = dlsym(python, "PyStatus_Exception");
    __typeof__(PyEval_SaveThread) *save_thread = dlsym(python, "PyEval_SaveThread");
    if (!init_config || !initialize || !clear_config || !is_exception || !save_thread) {
        host_log(host, env, instance, fmi2Error, "the loaded libpython is not Python %d.%d",
                 PY_MAJOR_VERSION, PY_MINOR_VERSION);
        return 0;
    }
    PyConfig config;
    init_config(&config);            /* reads PYTHONHOME and PYTHONPATH from the environment */
    config.install_signal_handlers = 0;
    PyStatus status = initialize(&config);
    clear_config(&config);
    if (is_exception(status)) {
        const char *home = getenv("PYTHONHOME");
        host_log(host, env, instance, fmi2Error,
                 "Python %d.%d could not start: %s%s%s (PYTHONHOME=%s). Set PYTHONHOME to the prefix "
                 "of a Python %d.%d installation (python -c \"import sys; print(sys.base_prefix)\")",
                 PY_MAJOR_VERSION, PY_MINOR_VERSION, status.func ? status.func : "",
                 status.func ? ": " : "", status.err_msg ? status.err_msg : "unknown error",
                 home ? home : "(not set)", PY_MAJOR_VERSION, PY_MINOR_VERSION);
        return 0;
    }
    save_thread();  /* pythonfmu takes the GIL with PyGILState_Ensure on every call */
    return 1;
}

static void *inner_library = NULL;

/* When the host unloads this library, unload pythonfmu's with it, while Python still runs. */
__attribute__((destructor)) static void unload_inner(void) {
    if (inner_library != NULL) dlclose(inner_library);
    inner_library = NULL;
}

/* Load pythonfmu's binary from beside this library, once per process. */
static int load_inner(const fmi2CallbackFunctions *host, const char *instance) {
    if (inner_library != NULL) return 1;
    fmi2ComponentEnvironment env = host != NULL ? host->componentEnvironment : NULL;
    char path[4096];
    if (!own_folder(path, sizeof path - strlen(INNER_LIBRARY))) {
        host_log(host, env, instance, fmi2Error, "cannot find the FMU's binaries folder");
        return 0;
    }
    strcat(path, INNER_LIBRARY);
    void *handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (handle == NULL) {
        host_log(host, env, instance, fmi2Error, "cannot load %s: %s", path, dlerror());
        return 0;
    }
#define LOOKUP(name) \
    if ((inner.name = (name##TYPE *)dlsym(handle, #name)) == NULL) { \
        host_log(host, env, instance, fmi2Error, "%s has no %s", path, #name); \
        return 0; \
    }
    INNER_FUNCTIONS(LOOKUP)
#undef LOOKUP
    inner_library = handle;
    return 1;
}

/* "file:/p", "file://localhost/p" and "file:///p" -> "file:///p" (malloc'd), else a copy. */
static char *normalised_uri(const char *uri) {
    if (uri == NULL) return NULL;
    const char *path = NULL;
    if (strncmp(uri, "file://localhost/", 17) == 0) path = uri + 16;
    else if (strncmp(uri, "file:///", 8) == 0) path = uri + 7;
    else if (strncmp(uri, "file:/", 6) == 0 && uri[6] != '/') path = uri + 5;
    if (path == NULL) return strdup(uri);
    char *result = malloc(strlen(path) + 8);
    if (result != NULL) sprintf(result, "file://%s", path);
    return result;
}

/* ---------------------------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

/* Hosts may instantiate from several threads: Python and pythonfmu's binary start once. */
static pthread_mutex_t start_lock = PTHREAD_MUTEX_INITIALIZER;

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    pthread_mutex_lock(&start_lock);
    int ready = start_python(functions, instanceName) && load_inner(functions, instanceName);
    pthread_mutex_unlock(&start_lock);
    if (!ready) return NULL;
    Guard *g = calloc(1, sizeof *g);
    if (g == NULL) return NULL;
    if (functions != NULL) g->host = *functions;
    g->for_inner = g->host;
    g->for_inner.logger = inner_logger;
    g->for_inner.componentEnvironment = g;
    g->instance_name = strdup(instanceName != NULL ? instanceName : "");
    g->logging_on = loggingOn;
    char *resources = normalised_uri(fmuResourceLocation);
    g->inner = inner.fmi2Instantiate(instanceName, fmuType, fmuGUID, resources, &g->for_inner, visible, fmi2True);
    free(resources);
    if (g->inner == NULL) {
        GUARD_LOG(g, fmi2Error, "the FMU's Python side did not start (see the messages above). Is every "
                  "package of documentation/externalDependencies.txt importable (PYTHONPATH)?");
        free(g->instance_name);
        free(g);
        return NULL;
    }
    return g;
}

void fmi2FreeInstance(fmi2Component c) {
    Guard *g = (Guard *)c;
    if (g == NULL) return;
    inner.fmi2FreeInstance(g->inner);
    free(g->instance_name);
    free(g);
}

/* The status of a call: fmi2Error (and the error state) if pythonfmu said fatal or the Python
 * side logged an error during the call. Call begin_call() before the inner call. */
static void begin_call(Guard *g) { g->error_logged = 0; }

static fmi2Status checked(Guard *g, fmi2Status status, const char *function) {
    if (status != fmi2Fatal && status != fmi2Error && !g->error_logged) return status;
    g->failed = 1;
    GUARD_LOG(g, fmi2Error, "%s failed (message above); this instance is in the error state: call "
              "fmi2Reset, fmi2SetFMUstate with a state saved before, or fmi2FreeInstance", function);
    return fmi2Error;
}

/* Calls that change the instance are refused in the error state. */
#define REFUSE_IF_FAILED(g, function) \
    if ((g)->failed) { \
        GUARD_LOG(g, fmi2Error, "%s refused: the instance is in the error state; call fmi2Reset, " \
                  "fmi2SetFMUstate or fmi2FreeInstance", function); \
        return fmi2Error; \
    }

#define CALL_INNER(g, function, ...) \
    (begin_call(g), checked(g, inner.function((g)->inner, ##__VA_ARGS__), #function))

#define FORWARD(function, ...) \
    Guard *g = (Guard *)c; \
    if (g == NULL) return fmi2Error; \
    return CALL_INNER(g, function, ##__VA_ARGS__)

#define FORWARD_UNLESS_FAILED(function, ...) \
    Guard *g = (Guard *)c; \
    if (g == NULL) return fmi2Error; \
    REFUSE_IF_FAILED(g, #function) \
    return CALL_INNER(g, function, ##__VA_ARGS__)

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Guard *g = (Guard *)c;
    if (g == NULL) return fmi2Error;
    /* pythonfmu keeps logging every category (it would drop warnings and errors otherwise);
     * inner_logger filters by status: warnings and errors always, the rest when asked for. */
    g->logging_on = loggingOn;
    return CALL_INNER(g, fmi2SetDebugLogging, fmi2True, 0, NULL);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    FORWARD_UNLESS_FAILED(fmi2SetupExperiment, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { FORWARD_UNLESS_FAILED(fmi2EnterInitializationMode); }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { FORWARD_UNLESS_FAILED(fmi2ExitInitializationMode); }
fmi2Status fmi2Terminate(fmi2Component c) { FORWARD(fmi2Terminate); }
fmi2Status fmi2CancelStep(fmi2Component c) { FORWARD(fmi2CancelStep); }

/* pythonfmu makes a new Python instance; a success leaves the error state. */
fmi2Status fmi2Reset(fmi2Component c) {
    Guard *g = (Guard *)c;
    if (g == NULL) return fmi2Error;
    g->failed = 0;
    return CALL_INNER(g, fmi2Reset);
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    FORWARD(fmi2GetReal, vr, nvr, value);
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    FORWARD(fmi2GetInteger, vr, nvr, value);
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    FORWARD(fmi2GetBoolean, vr, nvr, value);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    FORWARD(fmi2GetString, vr, nvr, value);
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    FORWARD_UNLESS_FAILED(fmi2SetReal, vr, nvr, value);
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    FORWARD_UNLESS_FAILED(fmi2SetInteger, vr, nvr, value);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    FORWARD_UNLESS_FAILED(fmi2SetBoolean, vr, nvr, value);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    FORWARD_UNLESS_FAILED(fmi2SetString, vr, nvr, value);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    FORWARD_UNLESS_FAILED(fmi2GetFMUstate, state);
}
/* Restoring a state saved before the failure is a way out of the error state. */
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    Guard *g = (Guard *)c;
    if (g == NULL) return fmi2Error;
    g->failed = 0;
    return CALL_INNER(g, fmi2SetFMUstate, state);
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    FORWARD(fmi2FreeFMUstate, state);
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    FORWARD(fmi2SerializedFMUstateSize, state, size);
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    FORWARD(fmi2SerializeFMUstate, state, bytes, size);
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    FORWARD(fmi2DeSerializeFMUstate, bytes, size, state);
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference unknowns[], size_t nUnknown,
                                        const fmi2ValueReference knowns[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    FORWARD(fmi2GetDirectionalDerivative, unknowns, nUnknown, knowns, nKnown, dvKnown, dvUnknown);
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    FORWARD_UNLESS_FAILED(fmi2SetRealInputDerivatives, vr, nvr, order, value);
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    FORWARD(fmi2GetRealOutputDerivatives, vr, nvr, order, value);
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    FORWARD_UNLESS_FAILED(fmi2DoStep, currentCommunicationPoint, communicationStepSize,
                          noSetFMUStatePriorToCurrentPoint);
}
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    FORWARD(fmi2GetStatus, s, value);
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    FORWARD(fmi2GetRealStatus, s, value);
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    FORWARD(fmi2GetIntegerStatus, s, value);
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    FORWARD(fmi2GetBooleanStatus, s, value);
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    FORWARD(fmi2GetStringStatus, s, value);
}
