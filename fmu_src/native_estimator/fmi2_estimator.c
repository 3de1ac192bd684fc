/*
 * fmi2_estimator.c: the FMI 2.0 Co-Simulation layer of ContactForceEstimatorNative.
 *
 * Every FMI function is here; the state machine, the refusals and the logging are fmi2_scaffold.h's, which the Python
 * FMUs' guard shares (fmu_src/native/); the equations (docs/method.md sections 4 and 5) are generated from the Python
 * source, driven by estimator_core.c, and the variable table is the generated model_variables.h, so this file knows no
 * signal or parameter by name. It behaves as the Python FMU (fmu_src/contact_force_estimator_fmu.py):
 *
 *   - direct feedthrough: reading an output after new inputs evaluates the core for the current
 *     communication point; fmi2DoStep(t, h) commits the sample at t and moves the clock to t + h;
 *   - bad parameters make fmi2ExitInitializationMode return fmi2Error, the log naming every one
 *     with its admissible range (the same text as the Python FMU's);
 *   - status changes of the estimate (bad input, steering, standstill, paper straight line) are
 *     logged as warnings when they start and as info when they end;
 *   - the FMI 2.0 state machine (section 4.2.4 of the standard) is checked on every call: a call
 *     in the wrong state, a wrong variable, type or causality, a setter on a fixed parameter after
 *     initialisation or a bad step returns fmi2Error with a message and puts the instance in the
 *     error state, where only getters, fmi2Terminate, fmi2Reset, fmi2SetFMUstate and
 *     fmi2FreeInstance are accepted; fmi2Reset or fmi2SetFMUstate with a state saved earlier
 *     leave it; the functions the FMU does not provide (fmi2CancelStep, derivatives, the
 *     asynchronous status) say so in any state;
 *   - warnings and errors are always logged; other messages only with loggingOn and when their
 *     category is enabled by fmi2SetDebugLogging;
 *   - fmi2GetFMUstate/fmi2SetFMUstate copy the whole instance state; its serialised form is a
 *     checked byte layout (magic, format version, GUID, size, checksum), refused with a message
 *     when any of them is wrong.
 *
 * C99, no allocation in fmi2DoStep, no global state (any number of instances per process).
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmi2_scaffold.h"
#include "estimator_core.h"
#include "model_variables.h"

#define MODEL_NAME "ContactForceEstimatorNative"

/* Everything fmi2GetFMUstate saves with the state machine's state: the instance's state apart from what the host
 * gave it. */
typedef struct {
    double time;                   /* current communication point [s] */
    double value[VARIABLE_COUNT];  /* every variable by value reference (Integer, Boolean as double) */
    int dirty;                     /* inputs changed since the core was last evaluated */
    int core_ready;                /* fmi2ExitInitializationMode built the core */
    EstimatorCore core;
    int committed_status;          /* status at the last fmi2DoStep (for the log of changes) */
    unsigned committed_bad_inputs;
} InstanceState;

typedef struct {
    Fmi2Common fmu;                /* the logger, the log settings, the state machine's state */
    char *name;                    /* the instance name (fmu.name) */
    InstanceState s;
} Instance;

/* A NULL instance (fmi2Error, nothing to log through), or the call not allowed in its state (logged). */
#define REFUSED(in, function) ((in) == NULL || FMI2_REFUSED(&(in)->fmu, function))

/* -- values --------------------------------------------------------------------------------------- */

static void set_start_values(InstanceState *s) {
    size_t i;
    memset(s, 0, sizeof *s);
    for (i = 0; i < VARIABLE_COUNT; i++) s->value[i] = VARIABLES[i].start;
    s->dirty = 1;
}

static fmi2Status evaluate(Instance *in, double t, const char *function) {
    double inputs[INPUT_COUNT];
    int i, status;
    for (i = 0; i < INPUT_COUNT; i++) inputs[i] = in->s.value[INPUT_VR[i]];
    if (estimator_update(&in->s.core, t, inputs) != 0)
        return fmi2_fail(&in->fmu, "%s: sample time %.17g s is before the previous sample at %.17g s", function, t,
                         in->s.core.state.t_last);
    for (i = 0; i < FORCE_COUNT; i++) in->s.value[FORCE_VR[i]] = in->s.core.state.x[X_FORCES + i];
    for (i = 0; i < DERIVATIVE_COUNT; i++) in->s.value[DERIVATIVE_VR[i]] = in->s.core.state.x[X_DERIVATIVE + i];
    in->s.value[VR_m_est] = in->s.core.state.x[X_PAYLOAD_M];
    in->s.value[VR_l_f_est] = in->s.core.state.x[X_PAYLOAD_L_F];
    in->s.value[VR_I_z_est] = in->s.core.state.x[X_PAYLOAD_I_Z];
    status = (int)in->s.core.state.x[X_STATUS];
    in->s.value[VR_estimator_status] = status;
    in->s.value[VR_estimate_valid] = (status & STATUS_INVALID) == 0;
    in->s.dirty = 0;
    return fmi2OK;
}

/* Check the value references of a getter or setter: known and of the right type. `has_output` (if not NULL):
 * set to whether one of them is an output, in the same pass. */
static int bad_references(Instance *in, const char *function, const fmi2ValueReference vr[], size_t nvr,
                          VariableType type, const void *values, int *has_output) {
    size_t i;
    int output = 0;
    if (fmi2_arrays_refused(&in->fmu, function, vr, nvr, values)) return 1;
    for (i = 0; i < nvr; i++) {
        const Variable *variable;
        if (vr[i] >= VARIABLE_COUNT)
            return fmi2_fail(&in->fmu, "%s: no variable has the value reference %u", function, (unsigned)vr[i]), 1;
        variable = &VARIABLES[vr[i]];
        if (variable->type != type)
            return fmi2_fail(&in->fmu, "%s: variable '%s' (value reference %u) is not of this type", function,
                             variable->name, (unsigned)vr[i]), 1;
        output |= variable->causality == CAUSALITY_OUTPUT;
    }
    if (has_output != NULL) *has_output = output;
    return 0;
}

/* The checks of a getter (state, references, types); outputs read after new inputs evaluate the core. */
static fmi2Status prepare_read(Instance *in, const char *function, const fmi2ValueReference vr[], size_t nvr,
                               VariableType type, const void *out) {
    int has_output = 0;
    if (in == NULL || fmi2_refused(&in->fmu, function, GETTER_STATES)) return fmi2Error;
    if (bad_references(in, function, vr, nvr, type, out, &has_output)) return fmi2Error;
    if (has_output && in->s.dirty && in->s.core_ready && in->fmu.state == STATE_STEP_COMPLETE)
        return evaluate(in, in->s.time, function);
    return fmi2OK;
}

static fmi2Status set_value(Instance *in, const char *function, fmi2ValueReference vr, double value) {
    const Variable *variable = &VARIABLES[vr];
    if (variable->causality == CAUSALITY_OUTPUT)
        return fmi2_fail(&in->fmu, "%s: '%s' is an output: it cannot be set", function, variable->name);
    if (variable->causality == CAUSALITY_PARAMETER && in->fmu.state == STATE_STEP_COMPLETE)
        return fmi2_fail(&in->fmu, "%s: parameter '%s' is fixed: set it before fmi2ExitInitializationMode (or call "
                         "fmi2Reset)", function, variable->name);
    in->s.value[vr] = value;
    if (variable->causality == CAUSALITY_INPUT) in->s.dirty = 1;
    return fmi2OK;
}

/* -- parameters ----------------------------------------------------------------------------------- */

static void format_value(char *text, size_t size, const ParameterRange *range, double value) {
    if (isnan(value)) snprintf(text, size, "nan");
    else if (range->kind == RANGE_QUANTITY) snprintf(text, size, "%g", value);
    else snprintf(text, size, "%d", (int)value);
}

static int admissible(const ParameterRange *range, double value) {
    switch (range->kind) {
    case RANGE_SWITCH: return 1;
    case RANGE_CHOICE: return value >= 0.0 && value < 32.0 && ((range->allowed >> (int)value) & 1u);
    case RANGE_COUNT: return value >= range->minimum && value <= range->maximum;
    default:
        if (!isfinite(value)) return 0;
        if (value == 0.0 && range->zero_allowed) return 1;  /* 0: derived by the core (zero_means) */
        return (range->strict ? value > range->minimum : value >= range->minimum) && value <= range->maximum;
    }
}

/* Every parameter outside its range, in one message as the Python FMU writes it; 0 if none. With
 * every vehicle parameter in range, the check across them (VehicleParameters.__post_init__). */
static int parameter_errors(const InstanceState *s, char *message, size_t size) {
    size_t used = 0;
    int count = 0, i;
    for (i = 0; i < PARAMETER_COUNT; i++) {
        const ParameterRange *range = &PARAMETER_RANGES[i];
        double value = parameter_value(s->value, range->vr);
        char shown[64];
        if (i == VEHICLE_PARAMETER_COUNT && count == 0) {
            const double axles = s->value[VR_m_a_f] + s->value[VR_m_a_r], mass = s->value[VR_m];  /* kg */
            if (!(axles < mass)) {
                used += (size_t)snprintf(message, size, "parameters 'm_a_f' + 'm_a_r' = %g kg must be less than 'm' = "
                                         "%g kg: the axles' (unsprung) masses are part of the total mass", axles, mass);
                count++;
            }
        }
        if (admissible(range, value)) continue;
        format_value(shown, sizeof shown, range, value);
        if (used < size)
            used += (size_t)snprintf(message + used, size - used, "%sparameter '%s' = %s%s%s %s: %s must be %s",
                                     count ? "; " : "", VARIABLES[range->vr].name, shown, range->unit[0] ? " " : "",
                                     range->unit, range->kind == RANGE_QUANTITY && !isfinite(value) ?
                                     "is not a finite number" : "is out of range", range->description,
                                     range->admissible);
        count++;
    }
    return count;
}

/* The bad inputs of the last sample, bit i for input i. */
static unsigned bad_inputs(const EstimatorCore *core) {
    return (unsigned)core->state.x[X_BAD_INPUTS];
}

/* -- the log of status changes --------------------------------------------------------------------- */

static void condition_detail(const Instance *in, int bit, char *text, size_t size) {
    const double *value = in->s.value;
    const ObserverSettings *settings = &in->s.core.settings;
    size_t used = 0;
    int i;
    text[0] = '\0';
    if (bit == STATUS_INPUT_NOT_FINITE) {
        for (i = 0; i < INPUT_COUNT; i++)
            if ((bad_inputs(&in->s.core) >> i) & 1u && used < size)
                used += (size_t)snprintf(text + used, size - used, "%s%s = %g %s, limit %g", used ? ", " : "",
                                         INPUT_NAMES[i], value[INPUT_VR[i]], INPUT_UNITS[i], INPUT_LIMITS[i]);
    } else if (bit == STATUS_STEERING_OUT_OF_RANGE) {
        snprintf(text, size, "delta = %.4g rad, delta_max = %.4g rad", value[INPUT_VR[INPUT_delta]], settings->delta_max);
    } else if (bit == STATUS_STANDSTILL) {
        snprintf(text, size, "omega_f = %.4g rad/s, omega_r = %.4g rad/s, v_standstill = %.4g m/s",
                 value[INPUT_VR[INPUT_omega_f]], value[INPUT_VR[INPUT_omega_r]], settings->v_standstill);
    } else {
        snprintf(text, size, "delta = %.4g rad, delta_min = %.4g rad", value[INPUT_VR[INPUT_delta]], settings->delta_min);
    }
}

static void log_status_changes(Instance *in, double t) {
    int previous = in->s.committed_status, current = (int)in->s.core.state.x[X_STATUS], k;
    unsigned bad = bad_inputs(&in->s.core);
    if (current == previous && bad == in->s.committed_bad_inputs) return;  /* nothing started or ended */
    for (k = 0; k < STATUS_LOGGED_COUNT; k++) {
        int bit = STATUS_LOGGED[k], position = 0;
        int started = (current & bit) && !(previous & bit), ended = (previous & bit) && !(current & bit);
        while ((1 << position) != bit) position++;
        if (bit == STATUS_INPUT_NOT_FINITE && (current & bit) && bad != in->s.committed_bad_inputs) started = 1;
        if (started) {
            char detail[FMI2_MESSAGE_SIZE / 2];
            condition_detail(in, bit, detail, sizeof detail);
            fmi2_log(&in->fmu, fmi2Warning, "t = %g s: %s (%s)", t, STATUS_DESCRIPTIONS[position], detail);
        } else if (ended) {
            fmi2_log(&in->fmu, fmi2OK, "t = %g s: cleared: %s", t, STATUS_DESCRIPTIONS[position]);
        }
    }
    in->s.committed_status = current;
    in->s.committed_bad_inputs = bad;
}

/* -- FMI 2.0: common functions ---------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[]) {
    Instance *in = (Instance *)c;
    size_t i;
    int k;
    if (REFUSED(in, fmi2SetDebugLogging)) return fmi2Error;
    if (nCategories > 0 && categories == NULL)
        return fmi2_fail(&in->fmu, "fmi2SetDebugLogging: NULL categories for %u names", (unsigned)nCategories);
    in->fmu.logging_on = loggingOn != fmi2False;
    in->fmu.categories = nCategories == 0 ? ALL_CATEGORIES : 0u;
    for (i = 0; i < nCategories; i++) {
        for (k = 0; k < CATEGORY_COUNT; k++)
            if (categories[i] != NULL && strcmp(categories[i], CATEGORY_NAMES[k]) == 0) break;
        if (k == CATEGORY_COUNT)
            fmi2_log(&in->fmu, fmi2Warning, "fmi2SetDebugLogging: unknown log category '%s'; the categories are "
                     "logAll, logStatusWarning, logStatusDiscard, logStatusError, logStatusFatal",
                     categories[i] ? categories[i] : "(NULL)");
        else
            in->fmu.categories |= k == CATEGORY_ALL ? ALL_CATEGORIES : 1u << k;
    }
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Fmi2Common probe = fmi2_common(functions, instanceName, MODEL_NAME, loggingOn);
    Instance *in;
    (void)visible;
    if (probe.logger == NULL) return NULL;  /* nothing to report through */
    if (fmi2_instance_refused(&probe, MODEL_NAME, instanceName, fmuType)) return NULL;
    if (fmi2_guid_refused(&probe, fmuGUID, MODEL_GUID)) return NULL;
    if (fmuResourceLocation == NULL || strncmp(fmuResourceLocation, "file:", 5) != 0)
        return fmi2_refuse_instance(&probe, "the resource location %s is not a file: URI",
                                    fmuResourceLocation ? fmuResourceLocation : "(NULL)");
    in = (Instance *)calloc(1, sizeof *in);
    if (in != NULL) in->name = (char *)malloc(strlen(instanceName) + 1);
    if (in == NULL || in->name == NULL) {
        free(in);
        return fmi2_refuse_instance(&probe, "out of memory");
    }
    strcpy(in->name, instanceName);
    in->fmu = probe;
    in->fmu.name = in->name;
    set_start_values(&in->s);
    return in;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *in = (Instance *)c;
    if (in == NULL) return;
    free(in->name);
    free(in);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *in = (Instance *)c;
    (void)toleranceDefined, (void)tolerance;
    if (REFUSED(in, fmi2SetupExperiment)) return fmi2Error;
    if (!isfinite(startTime))
        return fmi2_fail(&in->fmu, "fmi2SetupExperiment: start time %g s is not finite", startTime);
    if (stopTimeDefined && !(stopTime >= startTime))
        return fmi2_fail(&in->fmu, "fmi2SetupExperiment: stop time %g s is before the start time %g s", stopTime,
                         startTime);
    in->s.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *in = (Instance *)c;
    if (REFUSED(in, fmi2EnterInitializationMode)) return fmi2Error;
    in->fmu.state = AFTER_fmi2EnterInitializationMode;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *in = (Instance *)c;
    VehicleParameters vehicle;
    ObserverSettings settings;
    char errors[FMI2_MESSAGE_SIZE];
    if (REFUSED(in, fmi2ExitInitializationMode)) return fmi2Error;
    if (parameter_errors(&in->s, errors, sizeof errors)) {
        in->s.value[VR_estimator_status] = STATUS_PARAMETER_ERROR;
        return fmi2_fail(&in->fmu, "ContactForceEstimator cannot run: %s. Correct the parameters, then call fmi2Reset "
                         "or instantiate again.", errors);
    }
    memset(&vehicle, 0, sizeof vehicle);  /* padding too: a restored state's core is compared byte for byte */
    memset(&settings, 0, sizeof settings);
    parameters_from_values(in->s.value, &vehicle, &settings);
    estimator_init(&in->s.core, &vehicle, &settings);
    if (settings.observer == OBSERVER_KALMAN_YAW) {
        double alpha[CHANNEL_COUNT], lambda_[CHANNEL_COUNT];
        estimator_super_twisting_gains(&settings, alpha, lambda_);
        char model[80], wheels[256];
        if (settings.yaw_model)
            snprintf(model, sizeof model, "single-track model, noise_yaw_model %g rad/s2", settings.noise_yaw_model);
        else
            snprintf(model, sizeof model, "no single-track model");
        if (settings.wheel_model)
            snprintf(wheels, sizeof wheels, "Kalman filters with the torques and a tyre model (q_wheel_model %g 1/s3, "
                     "q_wheel_model_bias %g 1/s, noise_T %g N.m, noise_omega %g rad/s)", settings.q_wheel_model,
                     settings.q_wheel_model_bias, settings.noise_T, settings.noise_omega);
        else
            snprintf(wheels, sizeof wheels, "super-twisting gains satisfy Levant's condition for |d2x/dt2| up to: "
                     "omega_f %.3g rad/s3, omega_r %.3g rad/s3", estimator_levant_bound(alpha[1], lambda_[1]),
                     estimator_levant_bound(alpha[2], lambda_[2]));
        fmi2_log(&in->fmu, fmi2OK, "yaw rate: Kalman differentiator (q_r %g rad2/s7, noise_r %g rad/s; %s); wheel "
                 "speeds: %s", settings.q_r, settings.noise_r, model, wheels);
    } else if (settings.observer != OBSERVER_FIRST_ORDER) {
        double alpha[CHANNEL_COUNT], lambda_[CHANNEL_COUNT];
        estimator_super_twisting_gains(&settings, alpha, lambda_);
        fmi2_log(&in->fmu, fmi2OK, "super-twisting gains satisfy Levant's condition for |d2x/dt2| up to: yaw_rate %.3g "
                 "rad/s3, omega_f %.3g rad/s3, omega_r %.3g rad/s3", estimator_levant_bound(alpha[0], lambda_[0]),
                 estimator_levant_bound(alpha[1], lambda_[1]), estimator_levant_bound(alpha[2], lambda_[2]));
    }
    if (!settings.spring_tracking) {
        fmi2_log(&in->fmu, fmi2OK, "spring forces: read as they come (spring_tracking off)");
    } else {
        const VehicleParameters *v = &in->s.core.vehicle;
        char roll[160], axles[160], pitch[160];
        if (v->body_roll_frequency > 0.0)
            snprintf(roll, sizeof roll, "body roll mode %g Hz, damping ratio %.3g at the parameters' spring loads",
                     v->body_roll_frequency, estimator_static_roll_damping_ratio(v));
        else
            snprintf(roll, sizeof roll, "no body roll mode");
        if (v->spring_frequency_f > 0.0 || v->spring_frequency_r > 0.0)
            snprintf(axles, sizeof axles, "the axle accelerometers between frames, springs at %g / %g Hz",
                     v->spring_frequency_f, v->spring_frequency_r);
        else
            snprintf(axles, sizeof axles, "no axle accelerometers (spring frequencies 0)");
        if (v->I_y_s > 0.0)
            snprintf(pitch, sizeof pitch, "the body's heave and pitch on both axles, I_y_s %g kg.m2", v->I_y_s);
        else
            snprintf(pitch, sizeof pitch, "each axle's springs carry a body of their own (I_y_s 0)");
        fmi2_log(&in->fmu, fmi2OK, "spring forces: tracked between their frames (noise_F_s %g N); %s; %s; %s",
                 settings.noise_F_s, roll, axles, pitch);
    }
    if (settings.lateral_mode == LATERAL_MODE_PAPER)
        fmi2_log(&in->fmu, fmi2OK, "lateral forces: the paper's a_x and yaw equations (lateral_mode 1, no filter)");
    else if (!settings.lateral_filter)
        fmi2_log(&in->fmu, fmi2OK, "lateral forces: the a_y and yaw balance, as it comes (lateral_filter off)");
    else
        fmi2_log(&in->fmu, fmi2OK, "lateral forces: the a_y and yaw balance, each axle's as its load times a smooth "
                 "force-to-load ratio (q_lateral_filter %g 1/s3, noise_a_y %g m/s2)", settings.q_lateral_filter,
                 settings.noise_a_y);
    in->s.core_ready = 1;
    in->s.dirty = 1;
    in->fmu.state = AFTER_fmi2ExitInitializationMode;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Instance *in = (Instance *)c;
    if (REFUSED(in, fmi2Terminate)) return fmi2Error;
    in->fmu.state = fmi2_after_terminate(in->fmu.state);
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *in = (Instance *)c;
    if (REFUSED(in, fmi2Reset)) return fmi2Error;
    set_start_values(&in->s);
    in->fmu.state = AFTER_fmi2Reset;
    return fmi2OK;
}

/* -- getters and setters ----------------------------------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *in = (Instance *)c;
    size_t i;
    fmi2Status status = prepare_read(in, "fmi2GetReal", vr, nvr, TYPE_REAL, value);
    if (status == fmi2OK) for (i = 0; i < nvr; i++) value[i] = in->s.value[vr[i]];
    return status;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    Instance *in = (Instance *)c;
    size_t i;
    fmi2Status status = prepare_read(in, "fmi2GetInteger", vr, nvr, TYPE_INTEGER, value);
    if (status == fmi2OK) for (i = 0; i < nvr; i++) value[i] = (fmi2Integer)in->s.value[vr[i]];  /* integral */
    return status;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    Instance *in = (Instance *)c;
    size_t i;
    fmi2Status status = prepare_read(in, "fmi2GetBoolean", vr, nvr, TYPE_BOOLEAN, value);
    if (status == fmi2OK) for (i = 0; i < nvr; i++) value[i] = in->s.value[vr[i]] != 0.0 ? fmi2True : fmi2False;
    return status;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    Instance *in = (Instance *)c;
    (void)vr, (void)value;
    if (REFUSED(in, fmi2GetString)) return fmi2Error;
    return nvr == 0 ? fmi2OK : fmi2_fail(&in->fmu, "fmi2GetString: the FMU has no String variables");
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *in = (Instance *)c;
    size_t i;
    if (REFUSED(in, fmi2SetReal)) return fmi2Error;
    if (bad_references(in, "fmi2SetReal", vr, nvr, TYPE_REAL, value, NULL)) return fmi2Error;
    for (i = 0; i < nvr; i++)
        if (set_value(in, "fmi2SetReal", vr[i], value[i]) != fmi2OK) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    Instance *in = (Instance *)c;
    size_t i;
    if (REFUSED(in, fmi2SetInteger)) return fmi2Error;
    if (bad_references(in, "fmi2SetInteger", vr, nvr, TYPE_INTEGER, value, NULL)) return fmi2Error;
    for (i = 0; i < nvr; i++)
        if (set_value(in, "fmi2SetInteger", vr[i], (double)value[i]) != fmi2OK) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    Instance *in = (Instance *)c;
    size_t i;
    if (REFUSED(in, fmi2SetBoolean)) return fmi2Error;
    if (bad_references(in, "fmi2SetBoolean", vr, nvr, TYPE_BOOLEAN, value, NULL)) return fmi2Error;
    for (i = 0; i < nvr; i++)
        if (set_value(in, "fmi2SetBoolean", vr[i], value[i] != fmi2False ? 1.0 : 0.0) != fmi2OK) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    Instance *in = (Instance *)c;
    (void)vr, (void)value;
    if (REFUSED(in, fmi2SetString)) return fmi2Error;
    return nvr == 0 ? fmi2OK : fmi2_fail(&in->fmu, "fmi2SetString: the FMU has no String variables");
}

/* -- FMU state ----------------------------------------------------------------------------------------- */

/* The bytes: the Python FMUs' binary's header (GUARD_MAGIC and the state machine's state as one byte), then the
 * values of truck_contact_forces/fmu_state.py (FMU_STATE_MAGIC, version, count, layout hash, the values as
 * little-endian float64, an FNV-1a checksum), so that the Python and the native FMU read each other's states. */
#define GUARD_MAGIC "TGSTATE"
#define GUARD_HEADER 8
#define VALUES_AT (GUARD_HEADER + 24)
#define STATE_BYTES (VALUES_AT + 8 * FMU_STATE_VALUE_COUNT + 8)
/* time, the variables, 4 flags, the core's state: the count the layout gives */
typedef char state_layout_is_the_pythons[(1 + VARIABLE_COUNT + 4 + 2 + 2 * X_LENGTH == FMU_STATE_VALUE_COUNT) ? 1 : -1];

static void put_u64(unsigned char *p, uint64_t v, int n) {
    int i;
    for (i = 0; i < n; i++) p[i] = (unsigned char)(v >> (8 * i));
}

static uint64_t get_u64(const unsigned char *p, int n) {
    uint64_t v = 0;
    int i;
    for (i = 0; i < n; i++) v |= (uint64_t)p[i] << (8 * i);
    return v;
}

static void put_f64(unsigned char *p, double value) {
    uint64_t bits;
    memcpy(&bits, &value, sizeof bits);
    put_u64(p, bits, 8);
}

static double get_f64(const unsigned char *p) {
    uint64_t bits = get_u64(p, 8);
    double value;
    memcpy(&value, &bits, sizeof value);
    return value;
}

static uint64_t fnv1a(const unsigned char *bytes, size_t size) {
    uint64_t hash = 14695981039346656037ull;
    size_t i;
    for (i = 0; i < size; i++) hash = (hash ^ bytes[i]) * 1099511628211ull;
    return hash;
}

/* What fmi2GetFMUstate hands out: the instance state and the state machine's behind a tag, so that a pointer the
   FMU did not make (or has freed) is refused instead of read. */
#define SAVED_TAG 0x54434645535441ull  /* "TCFESTA" */
typedef struct {
    uint64_t tag;
    MachineState state;
    InstanceState s;
} SavedState;

static SavedState *saved_state(Instance *in, const char *function, fmi2FMUstate state) {
    SavedState *saved = (SavedState *)state;
    if (saved == NULL || saved->tag != SAVED_TAG) {
        fmi2_fail(&in->fmu, "%s: this is not an FMU state that fmi2GetFMUstate or fmi2DeSerializeFMUstate gave (or it "
                  "was freed)", function);
        return NULL;
    }
    return saved;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *in = (Instance *)c;
    SavedState *saved;
    if (REFUSED(in, fmi2GetFMUstate)) return fmi2Error;
    if (FMUstate == NULL) return fmi2_fail(&in->fmu, "fmi2GetFMUstate: NULL state pointer");
    if (*FMUstate != NULL) {  /* FMI 2.0: a state given back is overwritten */
        if ((saved = saved_state(in, "fmi2GetFMUstate", *FMUstate)) == NULL) return fmi2Error;
    } else if ((saved = (SavedState *)malloc(sizeof *saved)) == NULL) {
        return fmi2_fail(&in->fmu, "fmi2GetFMUstate: out of memory");
    }
    saved->tag = SAVED_TAG;
    saved->state = in->fmu.state;
    saved->s = in->s;
    *FMUstate = saved;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    Instance *in = (Instance *)c;
    SavedState *saved;
    if (REFUSED(in, fmi2SetFMUstate)) return fmi2Error;
    if ((saved = saved_state(in, "fmi2SetFMUstate", FMUstate)) == NULL) return fmi2Error;
    in->fmu.state = saved->state;
    in->s = saved->s;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *in = (Instance *)c;
    SavedState *saved;
    if (REFUSED(in, fmi2FreeFMUstate)) return fmi2Error;
    if (FMUstate == NULL || *FMUstate == NULL) return fmi2OK;
    if ((saved = saved_state(in, "fmi2FreeFMUstate", *FMUstate)) == NULL) return fmi2Error;
    saved->tag = 0;  /* a second free is refused, not a double free */
    free(saved);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    Instance *in = (Instance *)c;
    if (REFUSED(in, fmi2SerializedFMUstateSize)) return fmi2Error;
    if (size == NULL) return fmi2_fail(&in->fmu, "fmi2SerializedFMUstateSize: NULL size");
    if (saved_state(in, "fmi2SerializedFMUstateSize", FMUstate) == NULL) return fmi2Error;
    *size = STATE_BYTES;
    return fmi2OK;
}

/* The values of fmu_state.slots() of an instance state. */
static void state_values(const InstanceState *s, double values[FMU_STATE_VALUE_COUNT]) {
    int i, k = 0;
    values[k++] = s->time;
    for (i = 0; i < VARIABLE_COUNT; i++) values[k++] = s->value[i];
    values[k++] = s->dirty;
    values[k++] = s->core_ready;
    values[k++] = s->committed_status;
    values[k++] = s->committed_bad_inputs;
    values[k++] = s->core.state.taken;
    values[k++] = s->core.state.t_last;
    for (i = 0; i < X_LENGTH; i++) values[k++] = s->core.state.x[i];
    for (i = 0; i < X_LENGTH; i++) values[k++] = s->core.state.before[i];
}

static int is_flag(double v) { return v == 0.0 || v == 1.0; }

/* A whole number in [0, end): a status or a bit mask kept as a double. */
static int is_code(double v, double end) { return v == floor(v) && v >= 0.0 && v < end; }

/* The instance state of `values`, or NULL and what is wrong with them: the checks of the
 * Python FMU's (contact_force_estimator_fmu.py _restored), in its order; the core is built from the parameter values,
 * so that a crafted state cannot give it others. */
static const char *state_of_values(const double values[FMU_STATE_VALUE_COUNT], InstanceState *s) {
    VehicleParameters vehicle;
    ObserverSettings settings;
    const double *x, *before;
    char errors[64];
    int i, k = 1 + VARIABLE_COUNT;
    for (i = 0; i < FMU_STATE_VALUE_COUNT; i++)
        if (!isfinite(values[i])) return "a value that is not finite";
    for (i = 0; i < VARIABLE_COUNT; i++) {
        double v = values[1 + i];
        if (VARIABLES[i].type == TYPE_BOOLEAN && v != 0.0 && v != 1.0) return "a Boolean that is not 0 or 1";
        if (VARIABLES[i].type == TYPE_INTEGER && !(v == floor(v) && v >= -2147483648.0 && v <= 2147483647.0))
            return "an Integer that is not a 32-bit integer";
    }
    if (!is_flag(values[k]) || !is_flag(values[k + 1])) return "a flag that is not 0 or 1";
    if (!is_code(values[k + 2], 2147483648.0) || !is_code(values[k + 3], (double)(1u << INPUT_COUNT)))
        return "a status or an input mask that is not one of this FMU";
    x = values + k + 6;
    before = x + X_LENGTH;
    if (!is_code(x[X_STATUS], 2147483648.0) || !is_code(x[X_BAD_INPUTS], (double)(1u << INPUT_COUNT))
        || !is_code(before[X_STATUS], 2147483648.0) || !is_code(before[X_BAD_INPUTS], (double)(1u << INPUT_COUNT)))
        return "a status or an input mask that is not one of this FMU";
    memset(s, 0, sizeof *s);
    s->time = values[0];
    memcpy(s->value, values + 1, sizeof s->value);
    s->dirty = (int)values[k];
    s->core_ready = (int)values[k + 1];
    s->committed_status = (int)values[k + 2];
    s->committed_bad_inputs = (unsigned)values[k + 3];
    if (!s->core_ready) return NULL;
    if (parameter_errors(s, errors, sizeof errors)) return "parameters out of their ranges";
    memset(&vehicle, 0, sizeof vehicle);  /* padding too: cores compare byte for byte */
    memset(&settings, 0, sizeof settings);
    parameters_from_values(s->value, &vehicle, &settings);
    estimator_init(&s->core, &vehicle, &settings);
    s->core.state.taken = values[k + 4];
    s->core.state.t_last = values[k + 5];
    memcpy(s->core.state.x, x, sizeof s->core.state.x);
    memcpy(s->core.state.before, before, sizeof s->core.state.before);
    return NULL;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    Instance *in = (Instance *)c;
    SavedState *saved;
    double values[FMU_STATE_VALUE_COUNT];
    unsigned char *bytes = (unsigned char *)serializedState;
    int i;
    if (REFUSED(in, fmi2SerializeFMUstate)) return fmi2Error;
    if ((saved = saved_state(in, "fmi2SerializeFMUstate", FMUstate)) == NULL) return fmi2Error;
    if (serializedState == NULL) return fmi2_fail(&in->fmu, "fmi2SerializeFMUstate: NULL buffer");
    if (size < STATE_BYTES)
        return fmi2_fail(&in->fmu, "fmi2SerializeFMUstate: buffer of %zu bytes, %d needed (fmi2SerializedFMUstateSize)",
                         size, STATE_BYTES);
    memcpy(bytes, GUARD_MAGIC, GUARD_HEADER - 1);
    bytes[GUARD_HEADER - 1] = (unsigned char)saved->state;
    memcpy(bytes + GUARD_HEADER, FMU_STATE_MAGIC, 8);
    put_u64(bytes + GUARD_HEADER + 8, FMU_STATE_VERSION, 4);
    put_u64(bytes + GUARD_HEADER + 12, FMU_STATE_VALUE_COUNT, 4);
    put_u64(bytes + GUARD_HEADER + 16, FMU_STATE_LAYOUT_HASH, 8);
    state_values(&saved->s, values);
    for (i = 0; i < FMU_STATE_VALUE_COUNT; i++) put_f64(bytes + VALUES_AT + 8 * i, values[i]);
    put_u64(bytes + STATE_BYTES - 8, fnv1a(bytes + GUARD_HEADER, STATE_BYTES - 8 - GUARD_HEADER), 8);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    Instance *in = (Instance *)c;
    const unsigned char *bytes = (const unsigned char *)serializedState;
    Fmi2Common *fmu;
    SavedState *saved;
    InstanceState candidate;
    double values[FMU_STATE_VALUE_COUNT];
    const char *wrong;
    int i, machine;
    if (REFUSED(in, fmi2DeSerializeFMUstate)) return fmi2Error;
    fmu = &in->fmu;
    if (serializedState == NULL || FMUstate == NULL)
        return fmi2_fail(fmu, "fmi2DeSerializeFMUstate: NULL bytes or state");
    if (*FMUstate != NULL && saved_state(in, "fmi2DeSerializeFMUstate", *FMUstate) == NULL) return fmi2Error;
    if (size < GUARD_HEADER || memcmp(bytes, GUARD_MAGIC, GUARD_HEADER - 1) != 0)
        return fmi2_fail(fmu, "fmi2DeSerializeFMUstate: refused: not a state of the estimator FMUs (%zu bytes without "
                         "the FMU's header)", size);
    machine = bytes[GUARD_HEADER - 1];
    if (!(machine & ANY_STATE) || (machine & (machine - 1)) != 0)
        return fmi2_fail(fmu, "fmi2DeSerializeFMUstate: refused: state machine code %d", machine);
    if (size < VALUES_AT + 8)
        return fmi2_fail(fmu, "fmi2DeSerializeFMUstate: refused: truncated: %zu bytes, shorter than a state's header",
                         size - GUARD_HEADER);
    if (memcmp(bytes + GUARD_HEADER, FMU_STATE_MAGIC, 8) != 0)
        return fmi2_fail(fmu, "fmi2DeSerializeFMUstate: refused: not a state of the estimator FMUs (the bytes do not "
                         "start with %s)", FMU_STATE_MAGIC);
    if (get_u64(bytes + GUARD_HEADER + 8, 4) != FMU_STATE_VERSION)
        return fmi2_fail(fmu, "fmi2DeSerializeFMUstate: refused: state format version %u; this FMU reads version %u",
                         (unsigned)get_u64(bytes + GUARD_HEADER + 8, 4), FMU_STATE_VERSION);
    if (get_u64(bytes + GUARD_HEADER + 16, 8) != FMU_STATE_LAYOUT_HASH
        || get_u64(bytes + GUARD_HEADER + 12, 4) != FMU_STATE_VALUE_COUNT)
        return fmi2_fail(fmu, "fmi2DeSerializeFMUstate: refused: a state of another build of the estimator");
    if (size != STATE_BYTES)
        return fmi2_fail(fmu, "fmi2DeSerializeFMUstate: refused: %zu bytes, a state has %d (truncated or extended)",
                         size - GUARD_HEADER, STATE_BYTES - GUARD_HEADER);
    if (fnv1a(bytes + GUARD_HEADER, STATE_BYTES - 8 - GUARD_HEADER) != get_u64(bytes + STATE_BYTES - 8, 8))
        return fmi2_fail(fmu, "fmi2DeSerializeFMUstate: refused: checksum does not match: the bytes were changed after "
                         "fmi2SerializeFMUstate");
    for (i = 0; i < FMU_STATE_VALUE_COUNT; i++) values[i] = get_f64(bytes + VALUES_AT + 8 * i);
    if ((wrong = state_of_values(values, &candidate)) != NULL)
        return fmi2_fail(fmu, "fmi2DeSerializeFMUstate: the bytes are not a state this FMU can be in (%s)", wrong);
    saved = *FMUstate != NULL ? (SavedState *)*FMUstate : (SavedState *)malloc(sizeof *saved);
    if (saved == NULL) return fmi2_fail(fmu, "fmi2DeSerializeFMUstate: out of memory");
    saved->tag = SAVED_TAG;
    saved->state = (MachineState)machine;
    saved->s = candidate;
    *FMUstate = saved;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    Instance *in = (Instance *)c;
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    if (in == NULL) return fmi2Error;
    return fmi2_fail(&in->fmu, "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative is false)");
}

/* -- Co-Simulation ---------------------------------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    Instance *in = (Instance *)c;
    (void)vr, (void)nvr, (void)order, (void)value;
    if (in == NULL) return fmi2Error;
    return fmi2_fail(&in->fmu, "fmi2SetRealInputDerivatives: not provided (canInterpolateInputs is false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    Instance *in = (Instance *)c;
    (void)vr, (void)nvr, (void)order, (void)value;
    if (in == NULL) return fmi2Error;
    return fmi2_fail(&in->fmu, "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder is 0)");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *in = (Instance *)c;
    double t = currentCommunicationPoint, h = communicationStepSize;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (REFUSED(in, fmi2DoStep) || fmi2_step_refused(&in->fmu, t, h)) return fmi2Error;
    if (in->s.dirty || !estimator_has_sample_at(&in->s.core, t)) {
        fmi2Status status = evaluate(in, t, "fmi2DoStep");
        if (status != fmi2OK) return status;
    }
    log_status_changes(in, t);
    in->s.time = t + h;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    Instance *in = (Instance *)c;
    if (REFUSED(in, fmi2CancelStep)) return fmi2Error;
    return fmi2_fail(&in->fmu, "fmi2CancelStep: fmi2DoStep always completes (canRunAsynchronuously is false)");
}

static fmi2Status no_status(fmi2Component c, const char *function) {
    Instance *in = (Instance *)c;
    if (in == NULL) return fmi2Error;
    fmi2_log(&in->fmu, fmi2Warning, "%s: no asynchronous step to report on (canRunAsynchronuously is false)", function);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s, (void)value;
    return no_status(c, "fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    (void)s, (void)value;
    return no_status(c, "fmi2GetRealStatus");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s, (void)value;
    return no_status(c, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s, (void)value;
    return no_status(c, "fmi2GetBooleanStatus");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s, (void)value;
    return no_status(c, "fmi2GetStringStatus");
}
