/*
 * estimator_core.c: the contact-force estimator in C99 (docs/method.md sections 4 and 5).
 *
 * A line-by-line port of fmu_src/truck_contact_forces/observers.py, springs.py, payload.py and
 * estimator.py, but for the equations listed in fmu_build/equations.py (GENERATED): those are not
 * written here; they are generated from the Python source at build time into
 * estimator_equations.h, included below, and called by their Python names. Every expression keeps the operations, their order and their association of the Python
 * source (Python evaluates a + b + c as (a + b) + c), written with explicit parentheses, so
 * that compiled with -ffp-contract=off and without fast-math each result is bitwise equal to
 * the Python core's (tests/test_native_core.py). Do not "simplify" an expression here: 0.0 + z
 * is not z for z = -0.0, and (a * b) * c is not a * (b * c).
 *
 * No allocation, no global state, no I/O.
 */
#include "estimator_core.h"
#include "estimator_equations.h"  /* generated from the Python source (fmu_build/equations.py) */

#include <math.h>
#include <string.h>

/* observers.py::_sign: 1.0, -1.0 or 0.0 (0.0 for NaN too). */
static double sign_of(double v)
{
    return v > 0.0 ? 1.0 : (v < 0.0 ? -1.0 : 0.0);
}

/* observers.py::_lerp for one channel: ai + s * (bi - ai). */
static double lerp(double a, double b, double s)
{
    return a + s * (b - a);
}

/* ---------------------------------------------------------------------------------------- */
/* Observers (observers.py)                                                                 */
/* ---------------------------------------------------------------------------------------- */

/* The observer's configuration, read from the settings as make_observer does. */
typedef struct {
    int first_order;   /* FirstOrderSlidingModeObserver, else SuperTwistingDifferentiator */
    int known;         /* super-twisting: use_known_input */
    int implicit;
    int n_substeps;
    int lead_compensation;
    double tau_eq;
    double K[CHANNEL_COUNT];
    double alpha[CHANNEL_COUNT];
    double lambda_[CHANNEL_COUNT];
} ObserverConfig;

static void observer_config(const ObserverSettings *s, ObserverConfig *c)
{
    c->first_order = s->observer == OBSERVER_FIRST_ORDER;
    c->known = s->observer == OBSERVER_SUPER_TWISTING_KNOWN_INPUT;
    c->implicit = s->discretisation == DISCRETISATION_IMPLICIT;
    c->n_substeps = s->n_substeps;
    c->lead_compensation = s->lead_compensation != 0;
    c->tau_eq = s->tau_eq;
    c->K[0] = s->K_r;
    c->K[1] = s->K_wf;
    c->K[2] = s->K_wr;
    /* ObserverSettings.alpha, .lambda_: a gain of 0 is derived from L by Levant's rule (section 4.4) */
    c->alpha[0] = s->alpha_r > 0.0 ? s->alpha_r : LEVANT_ALPHA * s->L_r;
    c->alpha[1] = s->alpha_wf > 0.0 ? s->alpha_wf : LEVANT_ALPHA * s->L_wf;
    c->alpha[2] = s->alpha_wr > 0.0 ? s->alpha_wr : LEVANT_ALPHA * s->L_wr;
    c->lambda_[0] = s->lambda_r > 0.0 ? s->lambda_r : LEVANT_LAMBDA * sqrt(s->L_r);
    c->lambda_[1] = s->lambda_wf > 0.0 ? s->lambda_wf : LEVANT_LAMBDA * sqrt(s->L_wf);
    c->lambda_[2] = s->lambda_wr > 0.0 ? s->lambda_wr : LEVANT_LAMBDA * sqrt(s->L_wr);
}

void estimator_super_twisting_gains(const ObserverSettings *settings, double alpha[CHANNEL_COUNT],
                                    double lambda_[CHANNEL_COUNT])
{
    ObserverConfig config;
    observer_config(settings, &config);
    memcpy(alpha, config.alpha, sizeof config.alpha);
    memcpy(lambda_, config.lambda_, sizeof config.lambda_);
}

/* observers.py::is_held_frame: a repeated value within hold_max (+ HOLD_TOLERANCE) is a held frame. */
static int is_held_frame(double value, double last, double held_time, double hold_max)
{
    return value == last && held_time <= (hold_max + HOLD_TOLERANCE);
}

/* observers.py::is_outlier: further than `limit` from the prediction, and the last new value was not one. */
static int is_outlier(double innovation, double limit, int after_outlier)
{
    return !after_outlier && fabs(innovation) > limit;
}

/* SingleTrackYawFilter.reset */
static void yaw_filter_reset(YawFilterState *k)
{
    int i;
    k->initialised = 0;
    for (i = 0; i < YAW_STATE_COUNT; ++i)
        k->x[i] = 0.0;
    for (i = 0; i < YAW_STATE_COUNT * YAW_STATE_COUNT; ++i)
        k->p[i] = 0.0;
    k->last = 0.0;
    k->held_time = 0.0;
    k->relaxed = 0.0;
    k->model_started = 0;
}

/* WheelTyreFilter.reset */
static void wheel_filter_reset(WheelFilterState *k)
{
    int i;
    k->initialised = 0;
    for (i = 0; i < WHEEL_STATE_COUNT; ++i)
        k->x[i] = 0.0;
    for (i = 0; i < WHEEL_STATE_COUNT * WHEEL_STATE_COUNT; ++i)
        k->p[i] = 0.0;
    k->last = 0.0;
    k->held_time = 0.0;
    k->last_load = 0.0;
}

/* _SlidingModeObserver.reset (with both subclasses' _reset_internal). */
static void observer_reset(ObserverState *o)
{
    int i;
    o->initialised = 0;
    for (i = 0; i < CHANNEL_COUNT; ++i) {
        o->x_last[i] = 0.0;
        o->f_last[i] = 0.0;
        o->x_hat[i] = 0.0;
        o->derivative[i] = 0.0;
        o->sliding[i] = 0;
        o->unknown_part[i] = 0.0;
        o->switching[i] = 0.0;
        o->switching_filtered[i] = 0.0;
        o->z[i] = 0.0;
    }
    o->h_last = 0.0;
    yaw_filter_reset(&o->yaw);
    wheel_filter_reset(&o->wheel[0]);
    wheel_filter_reset(&o->wheel[1]);
}

/* FirstOrderSlidingModeObserver._substep */
static void first_order_substep(const ObserverConfig *c, ObserverState *o, double h, const double x_a[],
                                const double x_b[], const double f_a[], const double f_b[])
{
    int i;
    for (i = 0; i < CHANNEL_COUNT; ++i) {
        const double K = c->K[i];
        double xh, sign_value;
        int on_surface;
        if (c->implicit) {
            /* implicit_first_order_step(h, x_hat, x_b, 0.5 * (f_a + f_b), K) */
            const double f_mean = 0.5 * (f_a[i] + f_b[i]);
            const double w = (x_b[i] - o->x_hat[i]) - (h * f_mean);
            const double threshold = h * K;
            if (fabs(w) <= threshold) {
                xh = x_b[i];
                sign_value = w / threshold;
                on_surface = 1;
            } else {
                const double sign_w = sign_of(w);
                xh = x_b[i] - (w - (threshold * sign_w));
                sign_value = sign_w;
                on_surface = 0;
            }
        } else {
            double e;
            xh = o->x_hat[i] + (h * (f_a[i] + (K * sign_of(x_a[i] - o->x_hat[i]))));
            e = x_b[i] - xh;
            sign_value = sign_of(e);
            on_surface = fabs(e) <= (h * K);
        }
        o->x_hat[i] = xh;
        o->switching[i] = K * sign_value;
        o->sliding[i] = on_surface;
    }
    if (c->tau_eq > 0.0) {
        const double decay = exp((-h) / c->tau_eq);
        for (i = 0; i < CHANNEL_COUNT; ++i)
            o->switching_filtered[i] = (decay * o->switching_filtered[i]) + ((1.0 - decay) * o->switching[i]);
    } else {
        for (i = 0; i < CHANNEL_COUNT; ++i)
            o->switching_filtered[i] = o->switching[i];
    }
    for (i = 0; i < CHANNEL_COUNT; ++i)
        o->derivative[i] = f_b[i] + o->switching_filtered[i];
}

/* SuperTwistingDifferentiator._substep */
static void super_twisting_substep(const ObserverConfig *c, ObserverState *o, double h, const double x_a[],
                                   const double x_b[], const double f_a[], const double f_b[])
{
    int i;
    for (i = 0; i < CHANNEL_COUNT; ++i) {
        const double alpha = c->alpha[i];
        const double lam = c->lambda_[i];
        double xh, zi;
        int on_surface;
        if (c->implicit) {
            /* implicit_super_twisting_step(h, x_hat, z, x_b, f_mean, alpha, lam) */
            const double f_mean = c->known ? 0.5 * (f_a[i] + f_b[i]) : 0.0;
            const double z = o->z[i];
            const double w = (x_b[i] - o->x_hat[i]) - (h * (f_mean + z));
            const double threshold = (h * h) * alpha;
            if (fabs(w) <= threshold) {
                xh = x_b[i];
                zi = z + (w / h);
                on_surface = 1;
            } else {
                const double sign_w = sign_of(w);
                const double hl = h * lam;
                const double root = 0.5 * (sqrt((hl * hl) + (4.0 * (fabs(w) - threshold))) - hl);
                xh = x_b[i] - ((sign_w * root) * root);
                zi = z + ((h * alpha) * sign_w);
                on_surface = 0;
            }
        } else {
            const double e = x_a[i] - o->x_hat[i];
            const double sign_e = sign_of(e);
            const double f_start = c->known ? f_a[i] : 0.0;
            xh = o->x_hat[i] + (h * ((f_start + o->z[i]) + ((lam * sqrt(fabs(e))) * sign_e)));
            zi = o->z[i] + ((h * alpha) * sign_e);
            on_surface = fabs(x_b[i] - xh) <= ((h * h) * alpha);
        }
        o->x_hat[i] = xh;
        o->z[i] = zi;
        o->sliding[i] = on_surface;
        o->derivative[i] = (c->known ? f_b[i] : 0.0) + zi;
    }
}

static void observer_substep(const ObserverConfig *c, ObserverState *o, double h, const double x_a[],
                             const double x_b[], const double f_a[], const double f_b[])
{
    if (c->first_order)
        first_order_substep(c, o, h, x_a, x_b, f_a, f_b);
    else
        super_twisting_substep(c, o, h, x_a, x_b, f_a, f_b);
}

/* SingleTrackYawFilter._predict: x = F x, P = F P F^T + Q over h [s]. */
static void yaw_filter_predict(const ObserverSettings *s, YawFilterState *k, double h)
{
    const int n = YAW_STATE_COUNT;
    double *x = k->x, *p = k->p;
    const double a = h, b = (0.5 * h) * h;
    const double h2 = h * h, h3 = h2 * h, q = s->q_r;
    int i, j;
    x[0] = (x[0] + (a * x[1])) + (b * x[2]);
    x[1] = x[1] + (a * x[2]);
    for (j = 0; j < n; ++j) {  /* M = F P: rows 0 and 1 */
        p[j] = (p[j] + (a * p[n + j])) + (b * p[2 * n + j]);
        p[n + j] = p[n + j] + (a * p[2 * n + j]);
    }
    /* F P F^T = M F^T: columns 0 and 1 change; their upper entries (0, 0), (0, 1), (1, 1) */
    p[0] = (p[0] + (a * p[1])) + (b * p[2]);
    p[1] = p[1] + (a * p[2]);
    p[n + 1] = p[n + 1] + (a * p[n + 2]);
    for (i = 0; i < n; ++i)
        for (j = 0; j < i; ++j)
            p[i * n + j] = p[j * n + i];
    p[0] += q * ((h3 * h2) / 20.0);
    p[1] += q * ((h2 * h2) / 8.0);
    p[2] += q * (h3 / 6.0);
    p[n + 1] += q * (h3 / 3.0);
    p[n + 2] += q * (h2 / 2.0);
    p[2 * n + 2] += q * h;
    p[3 * n + 3] += s->q_yaw_model_slip * h;
    p[4 * n + 4] += s->q_yaw_model_slip * h;
    p[5 * n + 5] += s->q_yaw_model_a_y * h;
    p[6 * n + 6] += s->q_yaw_model_bias * h;
    p[n] = p[1];
    p[2 * n] = p[2];
    p[2 * n + 1] = p[n + 2];
}

/* FullCovarianceFilter._correct: x += PH / s innovation, P -= (PH / s) PH^T, over n states (P full, n x n). */
static void full_covariance_correct(int n, double *x, double *p, const double PH[], double s, double innovation)
{
    const double inverse = 1.0 / s;  /* one division */
    int i, j;
    for (i = 0; i < n; ++i) {
        const double gain = PH[i] * inverse;
        x[i] += gain * innovation;
        for (j = i; j < n; ++j) {
            p[i * n + j] -= gain * PH[j];
            p[j * n + i] = p[i * n + j];
        }
    }
}

/* SingleTrackYawFilter._update: the scalar measurement z = sum(H[c] x[index[c]]) + noise. */
static void yaw_filter_update(YawFilterState *k, int count, const int index[], const double H[], double z,
                              double noise_variance)
{
    const int n = YAW_STATE_COUNT;
    double *x = k->x, *p = k->p;
    double PH[YAW_STATE_COUNT];
    double predicted = 0.0, s = noise_variance, innovation;
    int c, i;
    for (i = 0; i < n; ++i)
        PH[i] = 0.0;
    for (c = 0; c < count; ++c) {
        predicted += H[c] * x[index[c]];
        for (i = 0; i < n; ++i)
            PH[i] += p[i * n + index[c]] * H[c];
    }
    for (c = 0; c < count; ++c)
        s += H[c] * PH[index[c]];
    innovation = z - predicted;
    full_covariance_correct(n, x, p, PH, s, innovation);
}

/* SingleTrackYawFilter.step (section 4.6): the yaw rate [rad/s] taken h [s] after the previous sample,
 * with delta [rad], a_y [m/s2] and the speed [m/s]; returns the estimate of d yaw_rate/dt [rad/s2]. */
static double yaw_filter_step(const ObserverSettings *s, double wheelbase, double relaxation_length,
                              YawFilterState *k, double h, double yaw_rate, double delta, double a_y, double speed)
{
    static const int yaw_rate_index[1] = {0};
    static const double yaw_rate_row[1] = {1.0};
    static const int model_index[5] = {1, 3, 4, 5, 6};
    const int n = YAW_STATE_COUNT;
    double frame_time, slip, model_row[5];
    int i;
    if (!k->initialised) {
        k->initialised = 1;
        k->x[0] = yaw_rate;
        k->p[0] = s->noise_r * s->noise_r;
        for (i = 1; i < n; ++i)
            k->p[i * n + i] = YAW_INITIAL_VARIANCES[i - 1];
        k->last = yaw_rate;
        k->held_time = 0.0;
        return k->x[1];
    }
    if (!(h > 0.0))
        return k->x[1];
    yaw_filter_predict(s, k, h);
    k->held_time += h;
    if (is_held_frame(yaw_rate, k->last, k->held_time, s->hold_max))
        return k->x[1];  /* a held frame (section 4.5) */
    frame_time = k->held_time;
    k->last = yaw_rate;
    k->held_time = 0.0;
    yaw_filter_update(k, 1, yaw_rate_index, yaw_rate_row, yaw_rate, s->noise_r * s->noise_r);
    if (!(s->yaw_model && speed >= YAW_MODEL_MIN_SPEED)) {
        k->model_started = 0;
        return k->x[1];
    }
    slip = delta - ((wheelbase * yaw_rate) / speed);
    if (k->model_started) {
        k->relaxed += (slip - k->relaxed) * (1.0 - exp(((-speed) * frame_time) / relaxation_length));
    } else {
        k->relaxed = slip;
        k->model_started = 1;
    }
    model_row[0] = 1.0;
    model_row[1] = -slip;
    model_row[2] = -k->relaxed;
    model_row[3] = a_y;
    model_row[4] = -1.0;
    yaw_filter_update(k, 5, model_index, model_row, 0.0, s->noise_yaw_model * s->noise_yaw_model);
    return k->x[1];
}

static WheelAxle wheel_axle(double I_w, double r_w, double slip_stiffness, double relaxation_length)
{
    WheelAxle w;
    w.r_w = r_w;
    wheel_constants(I_w, r_w, slip_stiffness, relaxation_length, &w.inverse_inertia, &w.inverse_radius,
                    &w.inertia_over_radius_squared, &w.stiffness_per_load, &w.inverse_sigma, &w.half_radius_over_inertia);
    return w;
}

/* WheelTyreFilter._quasi_static_force: T / r_w - I_w a_x / r_w^2 [N]. */
static double wheel_quasi_static_force(const WheelAxle *w, double torque, double a_x)
{
    return (torque * w->inverse_radius) - (w->inertia_over_radius_squared * a_x);
}

/* WheelTyreFilter.angular_acceleration: (T - r_w F) / I_w [rad/s2]. */
static double wheel_angular_acceleration(const WheelAxle *w, const WheelFilterState *k, double torque)
{
    return (torque - (w->r_w * k->x[1])) * w->inverse_inertia;
}

/* WheelTyreFilter._follow_load (section 4.8): F, dF/dt and their rows and columns of P times load / last_load. */
static void wheel_filter_follow_load(WheelFilterState *k, double load)
{
    const double ratio = (k->last_load > 0.0 && load > 0.0) ? load / k->last_load : 1.0;
    const double square = ratio * ratio;
    double *p = k->p;
    k->last_load = load;
    if (ratio == 1.0)
        return;
    k->x[1] *= ratio;
    k->x[2] *= ratio;
    /* P times diag(1, r, r, 1) on both sides */
    p[1] *= ratio;
    p[2] *= ratio;
    p[4] *= ratio;
    p[5] *= square;
    p[6] *= square;
    p[7] *= ratio;
    p[8] *= ratio;
    p[9] *= square;
    p[10] *= square;
    p[11] *= ratio;
    p[13] *= ratio;
    p[14] *= ratio;
}

/* WheelTyreFilter._predict: the trapezoidal rule over h [s]. */
static void wheel_filter_predict(const ObserverSettings *s, const WheelAxle *w, WheelFilterState *k, double h,
                                 double torque, double a_x, double load, double speed)
{
    double *x = k->x, *p = k->p;
    const double wn2 = w->stiffness_per_load * (load > 0.0 ? load : 0.0);  /* no load, no tyre stiffness */
    double v = fabs(speed);
    double half_hd, hw, hh_w, inverse_det, a, b, c, e, a_b, kk, f1, f2, f3, deviation, force;
    double p00, p01, p02, p03, p11, p12, p13, p22, p23, p33;
    double m00, m01, m02, m03, m11, m12, m13, m21, m22, m23, g0, g1, g2, tv, q, q_offset;
    if (!(v > WHEEL_MIN_SPEED))
        v = WHEEL_MIN_SPEED;  /* Python: max(abs(speed), MIN_SPEED) */
    half_hd = (0.5 * h) * (v * w->inverse_sigma);
    hw = h * wn2;
    hh_w = (0.25 * h) * hw;
    inverse_det = 1.0 / ((1.0 + half_hd) + hh_w);
    a = ((1.0 + half_hd) - hh_w) * inverse_det;
    b = ((1.0 - half_hd) - hh_w) * inverse_det;
    c = h * inverse_det;
    e = (-hw) * inverse_det;
    a_b = 1.0 - a;
    kk = w->half_radius_over_inertia * h;
    f1 = (-kk) * (1.0 + a);
    f2 = (-kk) * c;
    f3 = (-kk) * a_b;
    deviation = x[1] - (wheel_quasi_static_force(w, torque, a_x) + x[3]);
    force = (x[1] - deviation) + ((a * deviation) + (c * x[2]));
    x[0] = (x[0] + ((h * torque) * w->inverse_inertia)) - (kk * (x[1] + force));
    x[2] = (e * deviation) + (b * x[2]);
    x[1] = force;
    p00 = p[0];
    p01 = p[1];
    p02 = p[2];
    p03 = p[3];
    p11 = p[5];
    p12 = p[6];
    p13 = p[7];
    p22 = p[10];
    p23 = p[11];
    p33 = p[15];
    m00 = ((p00 + (f1 * p01)) + (f2 * p02)) + (f3 * p03);
    m01 = ((p01 + (f1 * p11)) + (f2 * p12)) + (f3 * p13);
    m02 = ((p02 + (f1 * p12)) + (f2 * p22)) + (f3 * p23);
    m03 = ((p03 + (f1 * p13)) + (f2 * p23)) + (f3 * p33);
    m11 = ((a * p11) + (c * p12)) + (a_b * p13);
    m12 = ((a * p12) + (c * p22)) + (a_b * p23);
    m13 = ((a * p13) + (c * p23)) + (a_b * p33);
    m21 = ((e * p11) + (b * p12)) - (e * p13);
    m22 = ((e * p12) + (b * p22)) - (e * p23);
    m23 = ((e * p13) + (b * p23)) - (e * p33);
    g1 = a_b * w->inverse_radius;
    g0 = (h * w->inverse_inertia) - (kk * g1);
    g2 = (-e) * w->inverse_radius;
    tv = s->noise_T * s->noise_T;
    q = (s->q_wheel_model * load) * load;
    q_offset = (s->q_wheel_model_bias * load) * load;
    p00 = (((m00 + (f1 * m01)) + (f2 * m02)) + (f3 * m03)) + (tv * (g0 * g0));
    p01 = (((a * m01) + (c * m02)) + (a_b * m03)) + (tv * (g0 * g1));
    p02 = (((e * m01) + (b * m02)) - (e * m03)) + (tv * (g0 * g2));
    p11 = ((((a * m11) + (c * m12)) + (a_b * m13)) + (tv * (g1 * g1))) + (q * (((h * h) * h) / 3.0));
    p12 = ((((e * m11) + (b * m12)) - (e * m13)) + (tv * (g1 * g2))) + (q * ((h * h) / 2.0));
    p22 = ((((e * m21) + (b * m22)) - (e * m23)) + (tv * (g2 * g2))) + (q * h);
    p33 = p33 + (q_offset * h);
    p[0] = p00;
    p[1] = p01;
    p[2] = p02;
    p[3] = m03;
    p[4] = p01;
    p[5] = p11;
    p[6] = p12;
    p[7] = m13;
    p[8] = p02;
    p[9] = p12;
    p[10] = p22;
    p[11] = m23;
    p[12] = m03;
    p[13] = m13;
    p[14] = m23;
    p[15] = p33;
}

/* WheelTyreFilter._update: the measurement omega [rad/s]. */
static void wheel_filter_update(const ObserverSettings *s, WheelFilterState *k, double omega)
{
    const int n = WHEEL_STATE_COUNT;
    double *x = k->x, *p = k->p;
    const double sv = p[0] + (s->noise_omega * s->noise_omega);
    const double innovation = omega - x[0];
    double PH[WHEEL_STATE_COUNT];
    PH[0] = p[0];
    PH[1] = p[n];
    PH[2] = p[2 * n];
    PH[3] = p[3 * n];
    full_covariance_correct(n, x, p, PH, sv, innovation);
}

/* WheelTyreFilter.step (section 4.7): the wheel speed [rad/s] taken h [s] after the previous sample, with
 * the axle's torque [N.m], a_x [m/s2], the axle load [N] and the speed [m/s]; returns domega/dt [rad/s2]. */
static double wheel_filter_step(const ObserverSettings *s, const WheelAxle *w, WheelFilterState *k, double h,
                                double omega, double torque, double a_x, double load, double speed)
{
    if (!k->initialised) {
        k->initialised = 1;
        k->x[0] = omega;
        k->x[1] = wheel_quasi_static_force(w, torque, a_x);
        k->x[2] = 0.0;
        k->x[3] = 0.0;
        k->p[0] = s->noise_omega * s->noise_omega;
        k->p[5] = (WHEEL_INITIAL_FORCE_SHARE * load) * (WHEEL_INITIAL_FORCE_SHARE * load);
        k->p[10] = (WHEEL_INITIAL_FORCE_RATE * load) * (WHEEL_INITIAL_FORCE_RATE * load);
        k->p[15] = (WHEEL_INITIAL_OFFSET_SHARE * load) * (WHEEL_INITIAL_OFFSET_SHARE * load);
        k->last = omega;
        k->held_time = 0.0;
        k->last_load = load;
        return wheel_angular_acceleration(w, k, torque);
    }
    if (!(h > 0.0))
        return wheel_angular_acceleration(w, k, torque);
    wheel_filter_follow_load(k, load);
    wheel_filter_predict(s, w, k, h, torque, a_x, load, speed);
    k->held_time += h;
    if (is_held_frame(omega, k->last, k->held_time, s->hold_max))
        return wheel_angular_acceleration(w, k, torque);  /* a held frame (section 4.5) */
    k->last = omega;
    k->held_time = 0.0;
    wheel_filter_update(s, k, omega);
    return wheel_angular_acceleration(w, k, torque);
}

/* _SlidingModeObserver.step: the sample x taken h seconds after the previous one, known input f. */
static void observer_step(const ObserverConfig *c, ObserverState *o, double h, const double x[CHANNEL_COUNT],
                          const double f[CHANNEL_COUNT])
{
    int i;
    if (!o->initialised) {
        o->initialised = 1;
        for (i = 0; i < CHANNEL_COUNT; ++i) {
            o->x_hat[i] = x[i];
            /* _initialise: first order f; super-twisting f if use_known_input else z */
            o->derivative[i] = (c->first_order || c->known) ? f[i] : o->z[i];
        }
    } else if (h > 0.0) {
        double unknown[CHANNEL_COUNT];
        const int n = c->n_substeps;
        if (n == 1) {
            observer_substep(c, o, h, o->x_last, x, o->f_last, f);
        } else {
            double x0[CHANNEL_COUNT], f0[CHANNEL_COUNT];
            double x_a[CHANNEL_COUNT], x_b[CHANNEL_COUNT], f_a[CHANNEL_COUNT], f_b[CHANNEL_COUNT];
            const double h_sub = h / (double)n;
            int j;
            memcpy(x0, o->x_last, sizeof x0);
            memcpy(f0, o->f_last, sizeof f0);
            for (j = 0; j < n; ++j) {
                const double a = (double)j / (double)n;
                const double b = (double)(j + 1) / (double)n;
                for (i = 0; i < CHANNEL_COUNT; ++i) {
                    x_a[i] = lerp(x0[i], x[i], a);
                    x_b[i] = lerp(x0[i], x[i], b);
                    f_a[i] = lerp(f0[i], f[i], a);
                    f_b[i] = lerp(f0[i], f[i], b);
                }
                observer_substep(c, o, h_sub, x_a, x_b, f_a, f_b);
            }
        }
        for (i = 0; i < CHANNEL_COUNT; ++i)
            unknown[i] = o->derivative[i] - f[i];
        if (c->lead_compensation && c->implicit && o->h_last > 0.0) {
            /* extrapolate the step's mean of the unknown part to the sample time */
            const double gain = h / (h + o->h_last);
            for (i = 0; i < CHANNEL_COUNT; ++i)
                o->derivative[i] = (f[i] + unknown[i]) + ((unknown[i] - o->unknown_part[i]) * gain);
        }
        memcpy(o->unknown_part, unknown, sizeof unknown);
        o->h_last = h;
    }
    memcpy(o->x_last, x, sizeof o->x_last);
    memcpy(o->f_last, f, sizeof o->f_last);
}

/* ---------------------------------------------------------------------------------------- */
/* Reconstruction (reconstruction.py, vehicle_model.py)                                     */
/* ---------------------------------------------------------------------------------------- */

/* SpringForceTracker.damper_time_constants_at: tau (front, rear) [s] at the spring loads [N], section 5.6. */
static void damper_time_constants_at(const VehicleParameters *v, const double spring_loads[2], double taus[2])
{
    double springs[2];
    static_spring_loads(v, &springs[0], &springs[1]);
    taus[0] = springs[0] > 0.0 ? v->damper_time_constant_f * sqrt(springs[0] / spring_loads[0])
                               : v->damper_time_constant_f;
    taus[1] = springs[1] > 0.0 ? v->damper_time_constant_r * sqrt(springs[1] / spring_loads[1])
                               : v->damper_time_constant_r;
}

/* ---------------------------------------------------------------------------------------- */
/* Lateral force filter (lateral_filter.py::LateralForceFilter, section 5.8)                */
/* ---------------------------------------------------------------------------------------- */

/* LateralForceFilter.predict: the ratio over h [s] without a measurement. */
static void lateral_filter_predict(double q, LateralFilterState *k, double h)
{
    double p00, p01, p11, h2;
    if (!k->initialised || !(h > 0.0))
        return;
    p00 = k->p[0];
    p01 = k->p[1];
    p11 = k->p[2];
    h2 = h * h;
    k->ratio = k->ratio + (h * k->rate);
    k->p[0] = ((p00 + ((2.0 * h) * p01)) + (h2 * p11)) + (q * ((h2 * h) / 3.0));
    k->p[1] = (p01 + (h * p11)) + (q * (h2 / 2.0));
    k->p[2] = p11 + (q * h);
}

/* LateralForceFilter.step: the balance's force [N] at the axle load `load` [N] with its noise [N]; returns
 * load times the filtered ratio [N]. */
static double lateral_filter_step(double q, LateralFilterState *k, double h, double force, double load, double noise)
{
    const double r = noise * noise;
    if (!k->initialised) {
        k->initialised = 1;
        k->ratio = force / load;
        k->rate = 0.0;
        k->p[0] = r / (load * load);
        k->p[1] = 0.0;
        k->p[2] = LATERAL_START_RATE_DEVIATION * LATERAL_START_RATE_DEVIATION;
        return force;
    }
    if (h > 0.0) {
        double p00, p01, p11, n0, n1, s, inverse, k0, k1, innovation;
        lateral_filter_predict(q, k, h);
        p00 = k->p[0];
        p01 = k->p[1];
        p11 = k->p[2];
        /* update with z = load mu: n = P H^T, s = H P H^T + noise^2, gains k = n / s */
        n0 = load * p00;
        n1 = load * p01;
        s = (load * n0) + r;
        inverse = 1.0 / s;
        k0 = n0 * inverse;
        k1 = n1 * inverse;
        innovation = force - (load * k->ratio);
        k->ratio = k->ratio + (k0 * innovation);
        k->rate = k->rate + (k1 * innovation);
        k->p[0] = p00 - (k0 * n0);
        k->p[1] = p01 - (k0 * n1);
        k->p[2] = p11 - (k1 * n1);
    }
    return load * k->ratio;
}

/* ContactForceEstimator._reconstruct: sections 5 and 3.2 for one sample; returns the status bits. h [s]: the time
 * since the previous sample, `loads` [N] the static axle loads as weighed, for the lateral force filters (5.8). */
static int reconstruct(const EstimatorCore *core, const double u[INPUT_COUNT], double yaw_acc, double omega_f_dot,
                       double omega_r_dot, const double dampers[4], double roll_acceleration,
                       const double axle_load[2], double h, const double loads[2], LateralFilterState lateral[2],
                       double forces[FORCE_COUNT])
{
    const VehicleParameters *p = &core->vehicle;
    const ObserverSettings *st = &core->settings;
    const double delta = u[INPUT_delta], T_f = u[INPUT_T_f], T_r = u[INPUT_T_r];
    const double omega_f = u[INPUT_omega_f], omega_r = u[INPUT_omega_r];
    const double a_x = u[INPUT_a_x], a_y = u[INPUT_a_y];
    const double F_s_fl = u[INPUT_F_s_fl], F_s_fr = u[INPUT_F_s_fr];
    const double F_s_rl = u[INPUT_F_s_rl], F_s_rr = u[INPUT_F_s_rr];
    const double a_z_f = u[INPUT_a_z_f], a_z_r = u[INPUT_a_z_r];
    const double a_phi_f = u[INPUT_a_phi_f], a_phi_r = u[INPUT_a_phi_r];
    const PayloadState *body = &core->now.payload;  /* m, l_f, l_r, I_z (section 5.5) */
    const double damper_sum_f = dampers[0], damper_sum_r = dampers[1], damper_f = dampers[2], damper_r = dampers[3];
    const double F_z_front = axle_load[0], F_z_rear = axle_load[1];  /* N, axle_loads */
    double F_x_f, F_x_r, F_y_f, F_y_r, front_lateral, v_f, v_r, v_max;
    int status = 0;

    v_f = fabs(omega_f) * p->r_w_f;
    v_r = fabs(omega_r) * p->r_w_r;
    v_max = v_r > v_f ? v_r : v_f;  /* Python max(v_f, v_r) */
    if (v_max < st->v_standstill) {
        /* standstill: the body equation split by static axle load */
        const double front_share = body->l_r / (body->l_f + body->l_r);
        status |= STATUS_STANDSTILL;
        F_x_f = (body->m * a_x) * front_share;
        F_x_r = (body->m * a_x) * (1.0 - front_share);
    } else {
        /* the wheel equations, axle loads signed by the wheel speeds */
        longitudinal_forces(p, T_f, T_r, omega_f_dot, omega_r_dot, copysign(F_z_front, omega_f),
                            copysign(F_z_rear, omega_r), &F_x_f, &F_x_r);
    }

    if (fabs(delta) >= st->delta_max) {
        /* lateral and vertical forces held from the previous forces */
        int k;
        status |= STATUS_STEERING_OUT_OF_RANGE;
        lateral_filter_predict(st->q_lateral_filter, &lateral[0], h);
        lateral_filter_predict(st->q_lateral_filter, &lateral[1], h);
        forces[FORCE_F_x_f] = F_x_f;
        forces[FORCE_F_x_r] = F_x_r;
        for (k = 2; k < FORCE_COUNT; ++k)
            forces[k] = core->now.forces[k];
        return status;
    }
    if (st->lateral_mode == LATERAL_MODE_PAPER) {
        if (fabs(delta) < st->delta_min) {
            status |= STATUS_STRAIGHT_LINE_PAPER_MODE;
            F_y_f = 0.0;
            F_y_r = 0.0;
        } else {
            lateral_forces_paper_mode(body, delta, F_x_f, F_x_r, a_x, yaw_acc, &F_y_f, &F_y_r);
        }
    } else {
        /* lateral_forces_lateral_mode, with the axles' share of the body's roll acceleration (section 5.2) */
        const double roll_force = ((p->m_a_f + p->m_a_r) * payload_roll_lever(p, body->m)) * roll_acceleration;
        lateral_forces_lateral_mode(body, delta, F_x_f, a_y, yaw_acc, roll_force, &F_y_f, &F_y_r);
        if (st->lateral_filter) {
            /* each axle's force as its load times a smooth force-to-load ratio (section 5.8) */
            const double noise = body->m * st->noise_a_y;  /* N, of m a_y */
            F_y_f = lateral_filter_step(st->q_lateral_filter, &lateral[0], h, F_y_f,
                                        wheel_filter_load(F_z_front, loads[0]), noise);
            F_y_r = lateral_filter_step(st->q_lateral_filter, &lateral[1], h, F_y_r,
                                        wheel_filter_load(F_z_rear, loads[1]), noise);
        }
    }

    forces[FORCE_F_x_f] = F_x_f;
    forces[FORCE_F_x_r] = F_x_r;
    forces[FORCE_F_y_f] = F_y_f;
    forces[FORCE_F_y_r] = F_y_r;
    front_lateral = front_axle_lateral_force(delta, F_x_f, F_y_f);
    axle_vertical_forces(p->m_a_f, p->I_a_f, p->l_t_f, p->l_s_f, p->h_rc_f, F_s_fl, F_s_fr, a_z_f, a_phi_f,
                         front_lateral, p->roll_stiffness_ratio_f, a_y, p->h_a_f, damper_f,
                         damper_sum_f, &forces[FORCE_F_z_fl], &forces[FORCE_F_z_fr]);
    axle_vertical_forces(p->m_a_r, p->I_a_r, p->l_t_r, p->l_s_r, p->h_rc_r, F_s_rl, F_s_rr, a_z_r, a_phi_r,
                         F_y_r, p->roll_stiffness_ratio_r, a_y, p->h_a_r, damper_r, damper_sum_r,
                         &forces[FORCE_F_z_rl], &forces[FORCE_F_z_rr]);
    return status;
}

/* ---------------------------------------------------------------------------------------- */
/* Payload adaptation (payload.py::PayloadAdaptation, section 5.5)                          */
/* ---------------------------------------------------------------------------------------- */

static void payload_reset(const VehicleParameters *v, PayloadState *b)
{
    double springs[2];
    static_spring_loads(v, &springs[0], &springs[1]);
    b->m = v->m;
    b->l_f = v->l_f;
    b->l_r = v->l_r;
    b->I_z = v->I_z;
    b->spring_front = springs[0];
    b->spring_rear = springs[1];
    b->averaged_time = 0.0;
}

/* PayloadAdaptation.axle_loads: the front and rear axle loads [N], the averaged spring forces plus the axles. */
static void payload_axle_loads(const VehicleParameters *v, const PayloadState *b, double loads[2])
{
    loads[0] = b->spring_front + (v->m_a_f * GRAVITY);
    loads[1] = b->spring_rear + (v->m_a_r * GRAVITY);
}

static void payload_update(const VehicleParameters *v, const ObserverSettings *st, PayloadState *b, double h,
                           double a_x, double spring_front, double spring_rear)
{
    double mass, sum_time, weight, rear_load, total, wheelbase, mass_change, offset, limit, m_new, off, inertia,
        floor, loads[2];
    if (!(h > 0.0 && fabs(a_x) <= st->payload_a_x_max && spring_front > 0.0 && spring_rear > 0.0))
        return;
    mass = (((spring_front + spring_rear) / GRAVITY) + v->m_a_f) + v->m_a_r;
    if (!((PAYLOAD_MASS_MIN * v->m) <= mass && mass <= (PAYLOAD_MASS_MAX * v->m)))
        return;
    sum_time = b->averaged_time + h;
    b->averaged_time = st->payload_time_constant < sum_time ? st->payload_time_constant : sum_time;  /* min */
    weight = h / b->averaged_time;
    b->spring_front += weight * (spring_front - b->spring_front);
    b->spring_rear += weight * (spring_rear - b->spring_rear);
    payload_axle_loads(v, b, loads);
    rear_load = loads[1];
    total = loads[0] + rear_load;
    wheelbase = v->l_f + v->l_r;
    b->m = total / GRAVITY;
    b->l_f = (wheelbase * rear_load) / total;
    b->l_r = wheelbase - b->l_f;
    mass_change = b->m - v->m;
    offset = mass_change != 0.0 ? (b->m * (b->l_f - v->l_f)) / mass_change : 0.0;
    limit = PAYLOAD_OFFSET_LIMIT * wheelbase;
    offset = limit < offset ? limit : offset;      /* min(limit, offset) */
    offset = offset > -limit ? offset : -limit;    /* max(-limit, offset) */
    /* truck_contract.vehicle_model.payload_changed_body(v.m, v.l_f, v.I_z, mass_change, v.l_f + offset, k) */
    m_new = v->m + mass_change;
    off = (v->l_f + offset) - v->l_f;
    inertia = v->I_z + (mass_change * ((v->payload_gyration_radius * v->payload_gyration_radius)
                                       + (((v->m * off) * off) / m_new)));
    floor = PAYLOAD_INERTIA_FLOOR * v->I_z;
    b->I_z = floor > inertia ? floor : inertia;    /* max(inertia, floor) */
}

/* PayloadAdaptation.pitch_inertia (section 5.7): I_y_s changed as I_z is, at least PAYLOAD_INERTIA_FLOOR of it; 0 if
 * I_y_s is 0 [kg.m2]. */
static double payload_pitch_inertia(const VehicleParameters *v, const PayloadState *b)
{
    double inertia, floor;
    if (!(v->I_y_s > 0.0))
        return 0.0;
    inertia = v->I_y_s + (b->I_z - v->I_z);
    floor = PAYLOAD_INERTIA_FLOOR * v->I_y_s;
    return floor > inertia ? floor : inertia;  /* max(inertia, floor) */
}

/* ---------------------------------------------------------------------------------------- */
/* Spring forces between their frames (springs.py, section 5.6)                             */
/* ---------------------------------------------------------------------------------------- */

/* springs.py oscillator_step: one Tustin step of x'' = a - w^2 x - 2 zeta w x': m = (m00, m01, m10, m11),
 * g = (g0, g1). */
static void oscillator_step(double h, double omega, double zeta, double m[4], double g[2])
{
    const double half = 0.5 * h, w2 = omega * omega;
    const double damping = (h * zeta) * omega;
    const double inverse = 1.0 / ((1.0 + damping) + ((half * half) * w2));  /* 1 / det */
    m[0] = ((1.0 + damping) - ((half * half) * w2)) * inverse;
    m[1] = h * inverse;
    m[2] = -(h * w2) * inverse;
    m[3] = ((1.0 - damping) - ((half * half) * w2)) * inverse;
    g[0] = (half * h) * inverse;
    g[1] = m[1];
}

/* What a SuspensionModeFilter subclass adds: its c states at the first sample, their start variances, the
 * outlier limit [N], Fe's (fa, fb, fc) and the c states' process noise (six upper entries) over the step; and the
 * mode's input_error and unmodelled_error, and its oscillator_step (m, g) over the step at its omega and zeta (the
 * caller's: both roll filters of an axle share it). */
typedef struct {
    double input_error, unmodelled_error;
    double m[4], g[2];
    double start[3];
    double start_variances[3];
    double outlier_limit;
    double fe[3];
    double q[6];
} ModeExtras;

/* What the spring tracking's filters compute from the step h [s] alone (the same expressions as springs.py's), once
 * per sample for all six: the powers h^2, h^5 / 20, h^4 / 8, h^3 / 6, h^3 / 3, h^2 / 2 [s^k] of their process noise
 * and the running mean squares' weight h / (MEAN_SQUARE_TIME + h) [-]. */
typedef struct {
    double h, h2, h5_twentieth, h4_eighth, h3_sixth, h3_third, h2_half, weight;
} ModeStep;

static ModeStep mode_step_constants(double h)
{
    ModeStep c;
    const double h2 = h * h, h3 = h2 * h;
    c.h = h;
    c.h2 = h2;
    c.h5_twentieth = (h3 * h2) / 20.0;
    c.h4_eighth = (h2 * h2) / 8.0;
    c.h3_sixth = h3 / 6.0;
    c.h3_third = h3 / 3.0;
    c.h2_half = h2 / 2.0;
    c.weight = h / (MEAN_SQUARE_TIME + h);
    return c;
}

/* SuspensionModeFilter.value: k e + u0 c0 + u1 c1. */
static double mode_filter_value(const ModeFilterState *k, double stiffness, double u0, double u1)
{
    return ((stiffness * k->x[0]) + (u0 * k->x[2])) + (u1 * k->x[3]);
}

/* SuspensionModeFilter.step: z [N] and the axle's acceleration a sampled step->h [s] after the previous sample, the
 * springs' stiffness, the mode's omega [rad/s], the regressors (u0, u1) and the acceleration the mode does not take
 * as input (unmodelled); returns the tracked value [N]. c->m, c->g must be oscillator_step(step->h, omega, zeta) of
 * the same omega (the caller's, so that the filters of one mode share it). */
static double mode_filter_step(ModeFilterState *k, const ModeExtras *c, double noise, double hold_max,
                               const ModeStep *step, double z, double a, double stiffness, double omega, double u0,
                               double u1, double unmodelled)
{
    const double r = noise * noise, h = step->h;
    double e, rate, c0, c1, c2, p00, p01, p02, p03, p04, p11, p12, p13, p14, p22, p23, p24, p33, p34, p44;
    if (!k->initialised) {
        const double rate_deviation = MODE_START_DEVIATION * omega;
        int i;
        k->initialised = 1;
        k->x[0] = 0.0;
        k->x[1] = 0.0;
        k->x[2] = c->start[0];
        k->x[3] = c->start[1];
        k->x[4] = c->start[2];
        for (i = 0; i < 15; ++i)
            k->p[i] = 0.0;
        k->p[0] = MODE_START_DEVIATION * MODE_START_DEVIATION;
        k->p[5] = rate_deviation * rate_deviation;
        k->p[9] = c->start_variances[0];
        k->p[12] = c->start_variances[1];
        k->p[14] = c->start_variances[2];
        k->last = z;
        k->held_time = 0.0;
        k->after_outlier = 0;
        k->input_last = a;
        k->mean_square = a * a;
        k->unmodelled_mean_square = unmodelled * unmodelled;
        return mode_filter_value(k, stiffness, u0, u1);
    }
    if (h > 0.0) {
        const double fa = c->fe[0], fb = c->fe[1], fc = c->fe[2];
        const double weight = step->weight;
        double b22, b23, b24, b33, b34, t0, t1, t2, t3, t4;
        e = k->x[0];
        rate = k->x[1];
        c0 = k->x[2];
        c1 = k->x[3];
        c2 = k->x[4];
        p00 = k->p[0];
        p01 = k->p[1];
        p02 = k->p[2];
        p03 = k->p[3];
        p04 = k->p[4];
        p11 = k->p[5];
        p12 = k->p[6];
        p13 = k->p[7];
        p14 = k->p[8];
        p22 = k->p[9];
        p23 = k->p[10];
        p24 = k->p[11];
        p33 = k->p[12];
        p34 = k->p[13];
        p44 = k->p[14];
        k->mean_square = k->mean_square + (((a * a) - k->mean_square) * weight);
        k->unmodelled_mean_square = k->unmodelled_mean_square
                                    + (((unmodelled * unmodelled) - k->unmodelled_mean_square) * weight);
        if (omega > 0.0 && stiffness != 0.0) {
            /* the mode: (e, de/dt) = M (e, de/dt) + g a_mean; P11 = M P11 M^T + Q11, P12 = M P12 */
            const double *m = c->m, *g = c->g;
            double q, a00, a01, a10, a11;
            const double a_mean = 0.5 * (k->input_last + a);
            t0 = ((m[0] * e) + (m[1] * rate)) + (g[0] * a_mean);
            rate = ((m[2] * e) + (m[3] * rate)) + (g[1] * a_mean);
            e = t0;
            q = (((c->input_error * c->input_error) * k->mean_square)
                 + ((c->unmodelled_error * c->unmodelled_error) * k->unmodelled_mean_square)) / omega;
            a00 = (m[0] * p00) + (m[1] * p01);
            a01 = (m[0] * p01) + (m[1] * p11);
            a10 = (m[2] * p00) + (m[3] * p01);
            a11 = (m[2] * p01) + (m[3] * p11);
            p00 = ((a00 * m[0]) + (a01 * m[1])) + (q * step->h3_third);
            p01 = ((a00 * m[2]) + (a01 * m[3])) + (q * step->h2_half);
            p11 = ((a10 * m[2]) + (a11 * m[3])) + (q * h);
            t0 = (m[0] * p02) + (m[1] * p12);
            t1 = (m[0] * p03) + (m[1] * p13);
            t2 = (m[0] * p04) + (m[1] * p14);
            t3 = (m[2] * p02) + (m[3] * p12);
            t4 = (m[2] * p03) + (m[3] * p13);
            p14 = (m[2] * p04) + (m[3] * p14);
            p02 = t0;
            p03 = t1;
            p04 = t2;
            p12 = t3;
            p13 = t4;
        }
        /* the c states: c = Fe c; P12 = P12 Fe^T; P22 = Fe P22 Fe^T + Q22 */
        c0 = (c0 + (fa * c1)) + (fb * c2);
        c1 = c1 + (fc * c2);
        p02 = (p02 + (fa * p03)) + (fb * p04);
        p03 = p03 + (fc * p04);
        p12 = (p12 + (fa * p13)) + (fb * p14);
        p13 = p13 + (fc * p14);
        b22 = (p22 + (fa * p23)) + (fb * p24);
        b23 = (p23 + (fa * p33)) + (fb * p34);
        b24 = (p24 + (fa * p34)) + (fb * p44);
        b33 = p33 + (fc * p34);
        b34 = p34 + (fc * p44);
        p22 = ((b22 + (fa * b23)) + (fb * b24)) + c->q[0];
        p23 = (b23 + (fc * b24)) + c->q[1];
        p24 = b24 + c->q[2];
        p33 = (b33 + (fc * b34)) + c->q[3];
        p34 = b34 + c->q[4];
        p44 = p44 + c->q[5];
        k->held_time += h;
        if (!is_held_frame(z, k->last, k->held_time, hold_max)) {
            /* update with z = k e + u0 c0 + u1 c1: n = P H^T, s = H P H^T + noise^2 */
            const double n0 = ((stiffness * p00) + (u0 * p02)) + (u1 * p03);
            const double n1 = ((stiffness * p01) + (u0 * p12)) + (u1 * p13);
            const double n2 = ((stiffness * p02) + (u0 * p22)) + (u1 * p23);
            const double n3 = ((stiffness * p03) + (u0 * p23)) + (u1 * p33);
            const double n4 = ((stiffness * p04) + (u0 * p24)) + (u1 * p34);
            const double s = (((stiffness * n0) + (u0 * n2)) + (u1 * n3)) + r;
            const double innovation = z - (((stiffness * e) + (u0 * c0)) + (u1 * c1));
            const int outlier = is_outlier(innovation, c->outlier_limit, k->after_outlier);
            if (!outlier) {
                /* the gains k = n / s and the state's gain innovation / s: one division */
                const double inverse = 1.0 / s;
                const double gain = innovation * inverse;
                e = e + (n0 * gain);
                rate = rate + (n1 * gain);
                c0 = c0 + (n2 * gain);
                c1 = c1 + (n3 * gain);
                c2 = c2 + (n4 * gain);
                /* P -= k n^T */
                const double k0 = n0 * inverse, k1 = n1 * inverse, k2 = n2 * inverse, k3 = n3 * inverse;
                const double k4 = n4 * inverse;
                p00 = p00 - (k0 * n0);
                p01 = p01 - (k0 * n1);
                p02 = p02 - (k0 * n2);
                p03 = p03 - (k0 * n3);
                p04 = p04 - (k0 * n4);
                p11 = p11 - (k1 * n1);
                p12 = p12 - (k1 * n2);
                p13 = p13 - (k1 * n3);
                p14 = p14 - (k1 * n4);
                p22 = p22 - (k2 * n2);
                p23 = p23 - (k2 * n3);
                p24 = p24 - (k2 * n4);
                p33 = p33 - (k3 * n3);
                p34 = p34 - (k3 * n4);
                p44 = p44 - (k4 * n4);
            }
            k->last = z;
            k->held_time = 0.0;
            k->after_outlier = outlier;
        }
        k->x[0] = e;
        k->x[1] = rate;
        k->x[2] = c0;
        k->x[3] = c1;
        k->x[4] = c2;
        k->p[0] = p00;
        k->p[1] = p01;
        k->p[2] = p02;
        k->p[3] = p03;
        k->p[4] = p04;
        k->p[5] = p11;
        k->p[6] = p12;
        k->p[7] = p13;
        k->p[8] = p14;
        k->p[9] = p22;
        k->p[10] = p23;
        k->p[11] = p24;
        k->p[12] = p33;
        k->p[13] = p34;
        k->p[14] = p44;
    }
    k->input_last = a;
    return mode_filter_value(k, stiffness, u0, u1);
}

/* springs.py body_roll_damping_ratio: zeta = pi f C / K of the body's roll mode at the roll frequency f [Hz] and the
 * spring loads [N], with the damper time constants there [s], section 5.6. */
static double body_roll_damping_ratio(const VehicleParameters *v, const double spring_loads[2], const double taus[2],
                                      double frequency)
{
    const double w_f = ((spring_loads[0] > 0.0 ? spring_loads[0] : 0.0) * v->l_s_f) * v->l_s_f;
    const double w_r = ((spring_loads[1] > 0.0 ? spring_loads[1] : 0.0) * v->l_s_r) * v->l_s_r;
    const double damping = (taus[0] * w_f) + (taus[1] * w_r);
    const double stiffness = ((1.0 + v->roll_stiffness_ratio_f) * w_f) + ((1.0 + v->roll_stiffness_ratio_r) * w_r);
    return stiffness > 0.0 ? ((PI * frequency) * damping) / stiffness : 0.0;
}

double estimator_static_roll_damping_ratio(const VehicleParameters *v)
{
    double springs[2];
    const double taus[2] = {v->damper_time_constant_f, v->damper_time_constant_r};
    static_spring_loads(v, &springs[0], &springs[1]);
    return body_roll_damping_ratio(v, springs, taus, v->body_roll_frequency);
}

/* BodyRollModel.step: a_y [m/s2] sampled h [s] after the previous sample, zeta [-] over the step;
 * returns y [m/s2], with dy/dt [m/s3] in b->rate (Tustin in closed form; frequency 0: y = a_y, the
 * state left at rest). */
static double body_roll_step(double omega, BodyRollState *b, double h, double a_y, double damping_ratio)
{
    if (omega == 0.0)
        return a_y;
    if (!b->initialised) {
        b->initialised = 1;
        b->y = a_y;
        b->rate = 0.0;
    } else if (h > 0.0) {
        /* (I - h A / 2) x_new = (I + h A / 2) x + h B (a_y_last + a_y) / 2 */
        const double w2 = omega * omega, half = 0.5 * h;
        const double damping = (h * damping_ratio) * omega;
        const double r0 = b->y + (half * b->rate);
        const double r1 = ((b->rate - (damping * b->rate)) - ((half * w2) * b->y))
                          + ((h * w2) * (0.5 * (b->a_y_last + a_y)));
        const double det = (1.0 + damping) + ((half * half) * w2);
        b->y = (((1.0 + damping) * r0) + (half * r1)) / det;
        b->rate = (r1 - ((half * w2) * r0)) / det;
    }
    b->a_y_last = a_y;
    return b->y;
}

/* springs.py BodyRollModel.acceleration: d2y/dt2 [m/s4] at the state and the sample's a_y [m/s2], w^2 (a_y - y) -
 * 2 zeta w dy/dt; 0 without the roll mode (w = 0). */
static double body_roll_y_acceleration(double omega, const BodyRollState *b, double a_y, double zeta)
{
    if (omega == 0.0)
        return 0.0;
    return ((omega * omega) * (a_y - b->y)) - (((2.0 * zeta) * omega) * b->rate);
}

/* springs.py lateral_roll_share: the relative roll per unit of y [rad/(m/s2)], G / kappa; 0 without kappa [N/rad]. */
static double lateral_roll_share(const ModeFilterState *difference, double roll_k)
{
    return roll_k != 0.0 ? difference->x[2] / roll_k : 0.0;
}

/* springs.py body_roll_acceleration: what an axle's roll mode gives the body [rad/s2], w^2 e + 2 zeta w de/dt. */
static double body_roll_acceleration(const ModeFilterState *difference, double omega, double zeta)
{
    return ((omega * omega) * difference->x[0]) + (((2.0 * zeta) * omega) * difference->x[1]);
}

/* SpringForceTracker.spring_stiffnesses: both springs' heave stiffness per axle [N/m] at the spring loads [N]. */
static void spring_stiffnesses(const VehicleParameters *v, const double spring_loads[2], double stiffness[2])
{
    const double frequencies[2] = {v->spring_frequency_f, v->spring_frequency_r};
    int axle;
    for (axle = 0; axle < 2; ++axle) {
        const double omega = (2.0 * PI) * frequencies[axle];
        const double load = spring_loads[axle] > 0.0 ? spring_loads[axle] : 0.0;  /* Python max(load, 0.0) */
        stiffness[axle] = ((omega * omega) * load) / GRAVITY;
    }
}

/* SpringForceTracker.roll_stiffnesses (section 5.7): the axles' roll stiffnesses (1 + q) 2 k_s l_s^2 [N.m/rad] from
 * the springs' heave stiffness 2 k_s [N/m], front and rear. */
static void roll_stiffnesses(const VehicleParameters *v, const double heave_stiffness[2], double roll[2])
{
    roll[0] = (1.0 + v->roll_stiffness_ratio_f) * ((heave_stiffness[0] * v->l_s_f) * v->l_s_f);
    roll[1] = (1.0 + v->roll_stiffness_ratio_r) * ((heave_stiffness[1] * v->l_s_r) * v->l_s_r);
}

/* SpringForceTracker.roll_margin (section 5.5): K - m_s g h_s [N.m/rad] of the body with the roll stiffness K
 * [N.m/rad] at the spring loads [N] and the roll lever [m]; its sprung mass m_s [kg] into *sprung. */
static double roll_margin(double stiffness, const double spring_loads[2], double roll_lever, double *sprung)
{
    *sprung = (spring_loads[0] + spring_loads[1]) / GRAVITY;
    return stiffness - ((*sprung * GRAVITY) * roll_lever);
}

void estimator_roll_reference(const VehicleParameters *v, RollReference *reference)
{
    double heave[2], roll[2], sprung, omega, moment, own;
    memset(reference, 0, sizeof *reference);
    static_spring_loads(v, &reference->statics[0], &reference->statics[1]);
    if (!(v->body_roll_frequency > 0.0))
        return;
    spring_stiffnesses(v, reference->statics, heave);
    roll_stiffnesses(v, heave, roll);
    reference->margin = roll_margin(roll[0] + roll[1], reference->statics, v->roll_lever, &sprung);
    if (!(reference->margin > 0.0)) {
        reference->margin = 0.0;
        return;
    }
    omega = (2.0 * PI) * v->body_roll_frequency;
    reference->inertia = reference->margin / (omega * omega);
    moment = sprung * v->roll_lever;  /* kg.m */
    own = (reference->inertia - (moment * v->roll_lever)) + ((moment * moment) / (sprung + (v->m_a_f + v->m_a_r)));
    reference->gyration_square = own / sprung;
    reference->valid = 1;
}

/* SpringForceTracker.roll_frequency (section 5.5): the body's roll frequency [Hz] at the spring loads [N], with the
 * roll stiffness K [N.m/rad] there, and the roll lever [m] the payload adaptation weighs; the parameter at its static
 * loads and lever. */
static double roll_frequency(const EstimatorCore *core, double stiffness, const double spring_loads[2],
                             double roll_lever)
{
    const VehicleParameters *v = &core->vehicle;
    const RollReference *reference = &core->roll_reference;
    const double *statics = reference->statics;  /* N */
    double margin, sprung, moment, inertia, floor;
    if (!reference->valid
        || (spring_loads[0] == statics[0] && spring_loads[1] == statics[1] && roll_lever == v->roll_lever))
        return v->body_roll_frequency;
    margin = roll_margin(stiffness, spring_loads, roll_lever, &sprung);
    moment = sprung * roll_lever;  /* kg.m */
    inertia = ((reference->gyration_square * sprung) + (moment * roll_lever))
              - ((moment * moment) / (sprung + (v->m_a_f + v->m_a_r)));
    floor = PAYLOAD_INERTIA_FLOOR * reference->margin;
    margin = floor > margin ? floor : margin;  /* Python max(margin, floor) */
    floor = PAYLOAD_INERTIA_FLOOR * reference->inertia;
    inertia = floor > inertia ? floor : inertia;
    return v->body_roll_frequency * sqrt((margin * reference->inertia) / (reference->margin * inertia));
}

/* SpringForceTracker.step (with _scale): u's four spring forces replaced by the tracked ones; the dampers'
 * forces (sum front, sum rear, difference front, difference rear) [N] and the body's roll acceleration
 * [rad/s2] into `dampers` and `roll_acceleration`. */
/* SpringForceTracker.body_lever_arms (section 5.7): the sprung CG's distances from the axles [m] at the spring
 * loads [N] (both > 0). */
static void body_lever_arms(const VehicleParameters *v, const double spring_loads[2], double *d_f, double *d_r)
{
    const double wheelbase = v->l_f + v->l_r;
    *d_f = (wheelbase * spring_loads[1]) / (spring_loads[0] + spring_loads[1]);
    *d_r = wheelbase - *d_f;
}

/* SpringForceTracker.body_compliance (section 5.7): the own-mode factors c_ii m_i [-] of the body in heave and pitch
 * and its cross compliance c_fr [1/kg], at the spring loads [N] and the pitch inertia [kg.m2]; (1, 1, 0) without. */
static void body_compliance(const VehicleParameters *v, const double spring_loads[2], double pitch_inertia,
                            double own[2], double *cross)
{
    const double front = spring_loads[0], rear = spring_loads[1];
    double d_f, d_r, inverse_mass;
    if (!(pitch_inertia > 0.0 && front > 0.0 && rear > 0.0)) {
        own[0] = 1.0;
        own[1] = 1.0;
        *cross = 0.0;
        return;
    }
    body_lever_arms(v, spring_loads, &d_f, &d_r);
    inverse_mass = GRAVITY / (front + rear);
    own[0] = (inverse_mass + ((d_f * d_f) / pitch_inertia)) * (front / GRAVITY);
    own[1] = (inverse_mass + ((d_r * d_r) / pitch_inertia)) * (rear / GRAVITY);
    *cross = inverse_mass - ((d_f * d_r) / pitch_inertia);
}

/* SpringForceTracker.heave_forces (section 5.7): K (e + tau de/dt) [N] of both axles at the filters' states. */
static void heave_forces(const SpringTrackerState *t, const double heave_stiffness[2], const double taus[2],
                         double forces[2])
{
    int axle;
    for (axle = 0; axle < 2; ++axle)
        forces[axle] = heave_stiffness[axle] * (t->sum[axle].x[0] + (taus[axle] * t->sum[axle].x[1]));
}

/* SpringForceTracker.pitch_acceleration (section 5.7): (d_r dF_r - d_f dF_f) / I_y [rad/s2, nose down positive]; 0
 * without the pitch inertia or the spring loads. */
static double pitch_acceleration(const VehicleParameters *v, const SpringTrackerState *t, const double spring_loads[2],
                                 double pitch_inertia, const double heave_stiffness[2], const double taus[2])
{
    const double front = spring_loads[0], rear = spring_loads[1];
    double d_f, d_r, forces[2];
    if (!(pitch_inertia > 0.0 && front > 0.0 && rear > 0.0))
        return 0.0;
    body_lever_arms(v, spring_loads, &d_f, &d_r);
    heave_forces(t, heave_stiffness, taus, forces);
    return ((d_r * forces[1]) - (d_f * forces[0])) / pitch_inertia;
}

static void spring_tracker_step(const EstimatorCore *core, SpringTrackerState *t, double h, double u[INPUT_COUNT],
                                const double loads[2], const double spring_loads[2], double pitch_inertia,
                                double roll_lever, double dampers[4], double *roll_acceleration, double *pitch)
{
    const VehicleParameters *v = &core->vehicle;
    const ObserverSettings *st = &core->settings;
    const double ratios[2] = {v->roll_stiffness_ratio_f, v->roll_stiffness_ratio_r};
    const double frequencies[2] = {v->spring_frequency_f, v->spring_frequency_r};
    const double levers[2] = {v->l_s_f, v->l_s_r};
    const int left_index[2] = {INPUT_F_s_fl, INPUT_F_s_rl}, right_index[2] = {INPUT_F_s_fr, INPUT_F_s_rr};
    const int heave_index[2] = {INPUT_a_z_f, INPUT_a_z_r}, roll_index[2] = {INPUT_a_phi_f, INPUT_a_phi_r};
    const double pair_noise = sqrt(2.0) * st->noise_F_s;
    double taus[2], heave_stiffness[2], weights[2], shares[2], body[2], forces_modes[2], body_modes[2];
    double roll_damping, roll, tracked[4];
    double stiffness_sum, heave_own[2], forces_before[2], cross, frequency, roll_omega, y_acceleration, roll_ks[2];
    ModeStep step;
    int axle;
    damper_time_constants_at(v, spring_loads, taus);
    spring_stiffnesses(v, spring_loads, heave_stiffness);
    /* the axles' shares of the roll stiffness, and what each roll mode gives the body before this sample */
    roll_stiffnesses(v, heave_stiffness, weights);
    stiffness_sum = weights[0] + weights[1];
    frequency = roll_frequency(core, stiffness_sum, spring_loads, roll_lever);  /* Hz (section 5.5) */
    roll_omega = (2.0 * PI) * frequency;  /* BodyRollModel.omega */
    roll_damping = body_roll_damping_ratio(v, spring_loads, taus, frequency);
    roll = body_roll_step(roll_omega, &t->roll, h, u[INPUT_a_y], roll_damping);
    y_acceleration = body_roll_y_acceleration(roll_omega, &t->roll, u[INPUT_a_y], roll_damping);  /* m/s4 */
    for (axle = 0; axle < 2; ++axle) {
        forces_modes[axle] = body_roll_acceleration(&t->difference[axle], roll_omega, roll_damping);
        body_modes[axle] = body_roll_acceleration(&t->body_difference[axle], roll_omega, roll_damping);
    }
    shares[0] = stiffness_sum > 0.0 ? weights[0] / stiffness_sum : 0.0;
    shares[1] = stiffness_sum > 0.0 ? weights[1] / stiffness_sum : 0.0;
    /* the body's heave and pitch: the other axle's spring and damper force before this sample through the cross
     * compliance, the own mode through c_ii */
    body_compliance(v, spring_loads, pitch_inertia, heave_own, &cross);
    heave_own[0] = sqrt(heave_own[0]);  /* 1 exactly without the pitch */
    heave_own[1] = sqrt(heave_own[1]);
    heave_forces(t, heave_stiffness, taus, forces_before);  /* N, before this sample */
    roll_ks[0] = heave_stiffness[0] * levers[0];  /* N/rad, 2 k_s l_s */
    roll_ks[1] = heave_stiffness[1] * levers[1];
    step = mode_step_constants(h);  /* once for both axles */
    for (axle = 0; axle < 2; ++axle) {
        const double load = loads[axle];
        const double roll_load = load / (1.0 + ratios[axle]);
        const double roll_square = roll_load * roll_load;
        const double limit = OUTLIER_LOAD_SHARE * load;
        const double gain_deviation = (ROLL_GAIN_SCALE * roll_load) / GRAVITY;  /* N/(m/s2) */
        const double left = u[left_index[axle]], right = u[right_index[axle]];
        const double heave_k = heave_stiffness[axle], roll_k = roll_ks[axle];
        const double q = (st->q_F_s_sum * load) * load;
        const double q_gain = st->q_F_s_gain * roll_square, q_level = st->q_F_s_level * roll_square;
        const double q_rate = st->q_F_s_rate * roll_square;
        const ModeFilterState *d = &t->difference[axle];
        const double roll_rate = t->roll.rate;  /* dy/dt [m/s3]; 0 with the roll mode off (state left at rest) */
        const double coupling = ROLL_COUPLING * shares[1 - axle];
        const double own = sqrt(1.0 - coupling);
        const double mode_omega = roll_omega * own, mode_zeta = roll_damping * own;
        const double a_phi = u[roll_index[axle]];  /* rad/s2 */
        ModeExtras sum_extras, difference_extras;
        double total, difference;
        const double heave_omega = ((2.0 * PI) * frequencies[axle]) * heave_own[axle];
        const double heave_zeta = ((PI * frequencies[axle]) * taus[axle]) * heave_own[axle];
        /* SpringSumFilter: c = (S_b, dS_b/dt, d2S_b/dt2), constant jerk */
        oscillator_step(h, heave_omega, heave_zeta, sum_extras.m, sum_extras.g);
        sum_extras.input_error = MODE_INPUT_ERROR;
        sum_extras.unmodelled_error = 0.0;
        sum_extras.start[0] = left + right;
        sum_extras.start[1] = 0.0;
        sum_extras.start[2] = 0.0;
        sum_extras.start_variances[0] = pair_noise * pair_noise;
        sum_extras.start_variances[1] = load * load;
        sum_extras.start_variances[2] = load * load;
        sum_extras.outlier_limit = limit;
        sum_extras.fe[0] = h;
        sum_extras.fe[1] = 0.5 * step.h2;
        sum_extras.fe[2] = h;
        sum_extras.q[0] = q * step.h5_twentieth;
        sum_extras.q[1] = q * step.h4_eighth;
        sum_extras.q[2] = q * step.h3_sixth;
        sum_extras.q[3] = q * step.h3_third;
        sum_extras.q[4] = q * step.h2_half;
        sum_extras.q[5] = q * h;
        /* SpringDifferenceFilter: c = (G, r, dr/dt) */
        oscillator_step(h, mode_omega, mode_zeta, difference_extras.m, difference_extras.g);
        difference_extras.start[0] = 0.0;
        difference_extras.start[1] = left - right;
        difference_extras.start[2] = 0.0;
        difference_extras.start_variances[0] = gain_deviation * gain_deviation;
        difference_extras.start_variances[1] = pair_noise * pair_noise;
        difference_extras.start_variances[2] = roll_square;
        difference_extras.outlier_limit = limit;
        difference_extras.fe[0] = 0.0;
        difference_extras.fe[1] = 0.0;
        difference_extras.fe[2] = h;
        difference_extras.q[0] = q_gain * h;
        difference_extras.q[1] = 0.0;
        difference_extras.q[2] = 0.0;
        difference_extras.q[3] = (q_level * h) + (q_rate * step.h3_third);
        difference_extras.q[4] = q_rate * step.h2_half;
        difference_extras.q[5] = q_rate * h;
        total = mode_filter_step(&t->sum[axle], &sum_extras, pair_noise, st->hold_max, &step, left + right,
                                 u[heave_index[axle]] - (cross * forces_before[1 - axle]), heave_k, heave_omega,
                                 1.0, 0.0, 0.0);
        /* the roll mode: ROLL_COUPLING of the other axle's share an input, the rest this mode's own; the body's roll
         * with a_y what the mode does not take. Two filters: the spring forces' and the body's (section 5.7) */
        difference_extras.input_error = FORCE_ROLL_INPUT_ERROR;
        difference_extras.unmodelled_error = FORCE_ROLL_LATERAL_ERROR;
        difference = mode_filter_step(&t->difference[axle], &difference_extras, pair_noise, st->hold_max, &step,
                                      left - right, a_phi - (coupling * forces_modes[1 - axle]), roll_k,
                                      mode_omega, roll, 1.0,
                                      lateral_roll_share(&t->difference[axle], roll_k) * y_acceleration);
        difference_extras.input_error = MODE_INPUT_ERROR;
        difference_extras.unmodelled_error = 0.0;
        (void)mode_filter_step(&t->body_difference[axle], &difference_extras, pair_noise, st->hold_max, &step,
                               left - right, a_phi - (coupling * body_modes[1 - axle]), roll_k, mode_omega, roll,
                               1.0, 0.0);
        tracked[2 * axle] = 0.5 * (total + difference);
        tracked[2 * axle + 1] = 0.5 * (total - difference);
        /* the dampers: tau times the springs' rate (section 3.2) */
        dampers[axle] = taus[axle] * (heave_k * t->sum[axle].x[1]);
        dampers[2 + axle] = taus[axle] * (((roll_k * d->x[1]) + (d->x[2] * roll_rate)) + d->x[4]);
    }
    /* the body's roll acceleration: the axles' roll modes and the roll with the lateral acceleration (the relative
     * roll G y / kappa), weighted by their shares of the roll stiffness */
    for (axle = 0; axle < 2; ++axle)
        body[axle] = body_roll_acceleration(&t->body_difference[axle], roll_omega, roll_damping)
                     - (lateral_roll_share(&t->body_difference[axle], roll_ks[axle]) * y_acceleration);
    *roll_acceleration = (shares[0] * body[0]) + (shares[1] * body[1]);
    *pitch = pitch_acceleration(v, t, spring_loads, pitch_inertia, heave_stiffness, taus);
    u[INPUT_F_s_fl] = tracked[0];
    u[INPUT_F_s_fr] = tracked[1];
    u[INPUT_F_s_rl] = tracked[2];
    u[INPUT_F_s_rr] = tracked[3];
}

/* ---------------------------------------------------------------------------------------- */
/* Estimator (estimator.py::ContactForceEstimator)                                          */
/* ---------------------------------------------------------------------------------------- */

/* Section 5.4 (estimator.py _plausible): every force within what the vehicle can carry. */
static int plausible(const EstimatorCore *core, const double forces[FORCE_COUNT])
{
    const VehicleParameters *p = &core->vehicle;
    const double front_share = p->l_r / (p->l_f + p->l_r);
    const double weight = p->m * GRAVITY;
    const double front = weight * front_share, rear = weight * (1.0 - front_share);  /* static axle loads [N] */
    const double plane_f = (FRICTION_LIMIT * LOAD_FACTOR) * front, plane_r = (FRICTION_LIMIT * LOAD_FACTOR) * rear;
    const double wheel_f = (LOAD_FACTOR * front) / 2.0, wheel_r = (LOAD_FACTOR * rear) / 2.0;
    return fabs(forces[FORCE_F_x_f]) <= plane_f && fabs(forces[FORCE_F_y_f]) <= plane_f
        && fabs(forces[FORCE_F_x_r]) <= plane_r && fabs(forces[FORCE_F_y_r]) <= plane_r
        && fabs(forces[FORCE_F_z_fl]) <= wheel_f && fabs(forces[FORCE_F_z_fr]) <= wheel_f
        && fabs(forces[FORCE_F_z_rl]) <= wheel_r && fabs(forces[FORCE_F_z_rr]) <= wheel_r;
}

void estimator_wheel_constants(const VehicleParameters *v, WheelAxle wheels[2])
{
    wheels[0] = wheel_axle(v->I_w_f, v->r_w_f, v->tyre_slip_stiffness_f, v->tyre_relaxation_length_f);
    wheels[1] = wheel_axle(v->I_w_r, v->r_w_r, v->tyre_slip_stiffness_r, v->tyre_relaxation_length_r);
}

void estimator_init(EstimatorCore *core, const VehicleParameters *vehicle, const ObserverSettings *settings)
{
    memset(core, 0, sizeof *core);  /* padding too, so that cores compare byte for byte */
    core->vehicle = *vehicle;
    core->settings = *settings;
    /* VehicleParameters: a NaN (FMU: negative) roll-centre height means the axle CG height */
    if (!(core->vehicle.h_rc_f >= 0.0))
        core->vehicle.h_rc_f = core->vehicle.h_a_f;
    if (!(core->vehicle.h_rc_r >= 0.0))
        core->vehicle.h_rc_r = core->vehicle.h_a_r;
    estimator_roll_reference(&core->vehicle, &core->roll_reference);
    estimator_wheel_constants(&core->vehicle, core->wheels);
    estimator_reset(core);
}

void estimator_reset(EstimatorCore *core)
{
    int k;
    memset(&core->now, 0, sizeof core->now);
    observer_reset(&core->now.observer);
    payload_reset(&core->vehicle, &core->now.payload);
    /* the spring tracking's filters and roll mode: all zero (memset above), as their reset() leaves them */
    core->now.has_t_last = 0;
    core->now.t_last = 0.0;
    core->now.has_t_observed = 0;
    core->now.t_observed = 0.0;
    for (k = 0; k < FORCE_COUNT; ++k)
        core->now.forces[k] = 0.0;
    core->now.status = 0;
    core->now.bad_inputs = 0u;
    /* Python: _before_last_sample = None; it is never read before the first sample sets it */
    memcpy(&core->before_last_sample, &core->now, sizeof core->now);
}

int estimator_has_sample_at(const EstimatorCore *core, double t)
{
    return core->now.has_t_last && fabs(t - core->now.t_last) <= (1e-9 + (1e-12 * fabs(t)));
}

int estimator_update(EstimatorCore *core, double t, const double inputs[INPUT_COUNT])
{
    EstimatorState *now = &core->now;
    ObserverConfig config;
    double u[INPUT_COUNT], x[CHANNEL_COUNT], f[CHANNEL_COUNT], forces[FORCE_COUNT], loads[2], axle_load[2];
    double dampers[4] = {0.0, 0.0, 0.0, 0.0}, roll_acceleration = 0.0, pitch = 0.0;  /* N; rad/s2 (5.6, 5.7) */
    double a_x_ground;  /* m/s2, the wheels' ground acceleration: a_x less the body's pitch (5.7) */
    double h;
    unsigned bad = 0u;
    int i, status, finite, sliding;

    if (estimator_has_sample_at(core, t)) {
        /* a sample at the time of the last one replaces it */
        t = now->t_last;
        memcpy(now, &core->before_last_sample, sizeof *now);
    } else if (now->has_t_last && t < now->t_last) {
        return -1;  /* before the last sample: nothing changed */
    }
    memcpy(&core->before_last_sample, now, sizeof *now);
    now->has_t_last = 1;
    now->t_last = t;

    memcpy(u, inputs, sizeof u);
    for (i = 0; i < INPUT_COUNT; ++i)
        if (!(fabs(u[i]) <= INPUT_LIMITS[i]))  /* true for NaN too */
            bad |= 1u << i;
    if (bad) {
        now->bad_inputs = bad;
        now->status = STATUS_INPUT_NOT_FINITE;
        return 0;  /* forces held, observers untouched */
    }
    now->bad_inputs = 0u;

    h = now->has_t_observed ? t - now->t_observed : 0.0;
    x[0] = u[INPUT_yaw_rate];
    x[1] = u[INPUT_omega_f];
    x[2] = u[INPUT_omega_r];
    if (core->settings.observer == OBSERVER_FIRST_ORDER
        || core->settings.observer == OBSERVER_SUPER_TWISTING_KNOWN_INPUT) {
        f[0] = 0.0;
        f[1] = u[INPUT_T_f] / core->vehicle.I_w_f;
        f[2] = u[INPUT_T_r] / core->vehicle.I_w_r;
    } else {
        f[0] = 0.0;
        f[1] = 0.0;
        f[2] = 0.0;
    }
    payload_axle_loads(&core->vehicle, &now->payload, loads);  /* N, as weighed before this sample (5.5) */
    if (core->settings.spring_tracking) {
        const double spring_loads[2] = {now->payload.spring_front, now->payload.spring_rear};  /* N, 5.5 */
        spring_tracker_step(core, &now->springs, h, u, loads, spring_loads,
                            payload_pitch_inertia(&core->vehicle, &now->payload),
                            payload_roll_lever(&core->vehicle, now->payload.m), dampers, &roll_acceleration, &pitch);
    }
    axle_loads(&core->vehicle, u[INPUT_F_s_fl], u[INPUT_F_s_fr], u[INPUT_F_s_rl], u[INPUT_F_s_rr], u[INPUT_a_z_f],
               u[INPUT_a_z_r], dampers[0], dampers[1], &axle_load[0], &axle_load[1]);  /* N, this sample's (5.1) */
    if (!(core->settings.observer == OBSERVER_KALMAN_YAW && core->settings.wheel_model)) {
        observer_config(&core->settings, &config);
        observer_step(&config, &now->observer, h, x, f);  /* observer 4's wheel filters replace it */
    }
    if (core->settings.observer == OBSERVER_KALMAN_YAW) {
        /* yaw_model.py KalmanYawObserver: the yaw channel from the single-track yaw filter */
        const VehicleParameters *p = &core->vehicle;
        const int first = !now->observer.yaw.initialised;
        const double speed = 0.5 * ((u[INPUT_omega_f] * p->r_w_f) + (u[INPUT_omega_r] * p->r_w_r));
        now->observer.derivative[0] = yaw_filter_step(&core->settings, p->l_f + p->l_r,
                                                      (YAW_RELAXATION_RADII * 0.5) * (p->r_w_f + p->r_w_r),
                                                      &now->observer.yaw, h, x[0], u[INPUT_delta], u[INPUT_a_y],
                                                      speed);
        now->observer.sliding[0] = !first;
        if (core->settings.wheel_model) {
            /* the wheel and tyre filters (section 4.7) at the axles' dynamic loads (4.8) */
            a_x_ground = u[INPUT_a_x] - (payload_roll_lever(p, now->payload.m) * pitch);
            now->observer.derivative[1] = wheel_filter_step(&core->settings, &core->wheels[0],
                                                            &now->observer.wheel[0], h, x[1], u[INPUT_T_f], a_x_ground,
                                                            wheel_filter_load(axle_load[0], loads[0]), speed);
            now->observer.derivative[2] = wheel_filter_step(&core->settings, &core->wheels[1],
                                                            &now->observer.wheel[1], h, x[2], u[INPUT_T_r], a_x_ground,
                                                            wheel_filter_load(axle_load[1], loads[1]), speed);
            now->observer.sliding[1] = !first;
            now->observer.sliding[2] = !first;
        }
    }
    if (core->settings.payload_adaptation)
        payload_update(&core->vehicle, &core->settings, &now->payload, h, u[INPUT_a_x],
                       u[INPUT_F_s_fl] + u[INPUT_F_s_fr], u[INPUT_F_s_rl] + u[INPUT_F_s_rr]);

    status = reconstruct(core, u, now->observer.derivative[0], now->observer.derivative[1],
                         now->observer.derivative[2], dampers, roll_acceleration, axle_load, h, loads, now->lateral,
                         forces);
    finite = 1;
    for (i = 0; i < FORCE_COUNT; ++i)
        if (!isfinite(forces[i]))
            finite = 0;
    for (i = 0; i < CHANNEL_COUNT; ++i)
        if (!isfinite(now->observer.derivative[i]))
            finite = 0;
    if (!finite) {
        /* a last guard: never output a non-finite force, whatever the cause */
        memcpy(&now->observer, &core->before_last_sample.observer, sizeof now->observer);
        memcpy(&now->payload, &core->before_last_sample.payload, sizeof now->payload);
        memcpy(&now->springs, &core->before_last_sample.springs, sizeof now->springs);
        memcpy(now->lateral, core->before_last_sample.lateral, sizeof now->lateral);
        now->bad_inputs = (1u << INPUT_COUNT) - 1u;
        now->status = STATUS_INPUT_NOT_FINITE;
        return 0;
    }
    sliding = 1;
    for (i = 0; i < CHANNEL_COUNT; ++i)
        if (!now->observer.sliding[i])
            sliding = 0;
    if (!sliding)
        status |= STATUS_OBSERVER_NOT_SLIDING;
    if (!plausible(core, forces))
        status |= STATUS_FORCE_IMPLAUSIBLE;
    now->has_t_observed = 1;
    now->t_observed = t;
    memcpy(now->forces, forces, sizeof forces);
    now->status = status;
    return 0;
}
