/*
 * core_shim.c: a test-only wrapper of estimator_core.c for ctypes (tests/test_native_core.py).
 *
 * core_run builds the parameter structs from arrays of doubles in the dataclass field order
 * (VehicleParameters, ObserverSettings; ints and bools as doubles), runs estimator_init and
 * then estimator_update on each of the n rows, and writes per row: the forces (FORCE_COUNT),
 * the derivative estimates (CHANNEL_COUNT), the status, the bad-input mask and the return code
 * of estimator_update (0, -1; -2 if a refused sample changed the core, byte for byte).
 */
#include <string.h>

#include "estimator_core.h"

#define SHIM_EXPORT __attribute__((visibility("default")))

SHIM_EXPORT int core_sizeof(void) { return (int)sizeof(EstimatorCore); }
SHIM_EXPORT int core_input_count(void) { return INPUT_COUNT; }
SHIM_EXPORT int core_force_count(void) { return FORCE_COUNT; }

static void vehicle_from(const double *v, VehicleParameters *p)
{
    p->m = v[0];
    p->I_z = v[1];
    p->l_f = v[2];
    p->l_r = v[3];
    p->I_w_f = v[4];
    p->I_w_r = v[5];
    p->r_w_f = v[6];
    p->r_w_r = v[7];
    p->m_a_f = v[8];
    p->m_a_r = v[9];
    p->I_a_f = v[10];
    p->I_a_r = v[11];
    p->l_t_f = v[12];
    p->l_t_r = v[13];
    p->l_s_f = v[14];
    p->l_s_r = v[15];
    p->h_a_f = v[16];
    p->h_a_r = v[17];
    p->h_rc_f = v[18];
    p->h_rc_r = v[19];
    p->f_rr = v[20];
    p->roll_stiffness_ratio_f = v[21];
    p->roll_stiffness_ratio_r = v[22];
    p->payload_gyration_radius = v[23];
    p->damper_time_constant_f = v[24];
    p->damper_time_constant_r = v[25];
    p->tyre_slip_stiffness_f = v[26];
    p->tyre_slip_stiffness_r = v[27];
    p->tyre_relaxation_length_f = v[28];
    p->tyre_relaxation_length_r = v[29];
    p->body_roll_frequency = v[30];
    p->spring_frequency_f = v[31];
    p->spring_frequency_r = v[32];
    p->roll_lever = v[33];
    p->I_y_s = v[34];
    p->payload_roll_lever = v[35];
    p->twin_spacing_r = v[36];
}

static void settings_from(const double *v, ObserverSettings *s)
{
    s->observer = (int)v[0];
    s->lateral_mode = (int)v[1];
    s->discretisation = (int)v[2];
    s->lead_compensation = (int)v[3];
    s->n_substeps = (int)v[4];
    s->K_r = v[5];
    s->K_wf = v[6];
    s->K_wr = v[7];
    s->tau_eq = v[8];
    s->alpha_r = v[9];
    s->alpha_wf = v[10];
    s->alpha_wr = v[11];
    s->lambda_r = v[12];
    s->lambda_wf = v[13];
    s->lambda_wr = v[14];
    s->delta_min = v[15];
    s->delta_max = v[16];
    s->v_standstill = v[17];
    s->L_r = v[18];
    s->L_wf = v[19];
    s->L_wr = v[20];
    s->payload_adaptation = (int)v[21];
    s->payload_time_constant = v[22];
    s->payload_a_x_max = v[23];
    s->q_r = v[24];
    s->noise_r = v[25];
    s->hold_max = v[26];
    s->spring_tracking = (int)v[27];
    s->noise_F_s = v[28];
    s->q_F_s_sum = v[29];
    s->q_F_s_gain = v[30];
    s->q_F_s_level = v[31];
    s->q_F_s_rate = v[32];
    s->yaw_model = (int)v[33];
    s->noise_yaw_model = v[34];
    s->q_yaw_model_slip = v[35];
    s->q_yaw_model_a_y = v[36];
    s->q_yaw_model_bias = v[37];
    s->wheel_model = (int)v[38];
    s->q_wheel_model = v[39];
    s->noise_T = v[40];
    s->noise_omega = v[41];
    s->q_wheel_model_bias = v[42];
    s->lateral_filter = (int)v[43];
    s->q_lateral_filter = v[44];
    s->noise_a_y = v[45];
    s->wheel_moments = (int)v[46];
}

SHIM_EXPORT int core_run(const double *vehicle_values, const double *settings_values, int n, const double *times,
                         const double *inputs, double *forces, double *derivatives, int *status,
                         unsigned *bad_inputs, int *codes)
{
    VehicleParameters vehicle;
    ObserverSettings settings;
    EstimatorCore core, before;
    int k, i;

    memset(&vehicle, 0, sizeof vehicle);
    memset(&settings, 0, sizeof settings);
    vehicle_from(vehicle_values, &vehicle);
    settings_from(settings_values, &settings);
    estimator_init(&core, &vehicle, &settings);
    for (k = 0; k < n; ++k) {
        memcpy(&before, &core, sizeof core);
        codes[k] = estimator_update(&core, times[k], inputs + (size_t)k * INPUT_COUNT);
        if (codes[k] == -1 && memcmp(&before, &core, sizeof core) != 0)
            codes[k] = -2;
        for (i = 0; i < FORCE_COUNT; ++i)
            forces[(size_t)k * FORCE_COUNT + i] = core.state.x[X_FORCES + i];
        for (i = 0; i < CHANNEL_COUNT; ++i)
            derivatives[(size_t)k * CHANNEL_COUNT + i] = core.state.x[X_DERIVATIVE + i];
        status[k] = (int)core.state.x[X_STATUS];
        bad_inputs[k] = (unsigned)core.state.x[X_BAD_INPUTS];
    }
    return 0;
}

/* 1 if estimator_has_sample_at(t) after one sample at t_sample, for the tolerance's own test. */
SHIM_EXPORT int core_has_sample_at(const double *vehicle_values, const double *settings_values, double t_sample,
                                   const double *sample, double t)
{
    VehicleParameters vehicle;
    ObserverSettings settings;
    EstimatorCore core;
    memset(&vehicle, 0, sizeof vehicle);
    memset(&settings, 0, sizeof settings);
    vehicle_from(vehicle_values, &vehicle);
    settings_from(settings_values, &settings);
    estimator_init(&core, &vehicle, &settings);
    if (estimator_has_sample_at(&core, t))
        return -1;  /* no sample yet: never */
    estimator_update(&core, t_sample, sample);
    return estimator_has_sample_at(&core, t);
}
