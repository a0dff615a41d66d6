/* The tail-body model of rig-model (eq. 7 as derived, the piecewise-linear
 * motor of Fig. 5, Coulomb sliding friction of eq. 11) written again in C for
 * GSL's adaptive Runge-Kutta drivers: the strongest alternative a lab would
 * pick for speed, timed by benches/model_vs_scipy.rs on the same equations
 * and the same accuracy rule as rig.
 *
 * For each trial (the 150 ms free-fall flick, the 150 ms flick sliding on
 * mu = 0.1) and each of GSL's explicit adaptive steppers (rkf45, rkck,
 * rk8pd), it finds the loosest relative tolerance (absolute = relative /
 * 1000) whose mean yaw rate lies within TOLERANCE of the reference rig hands
 * in, and times BATCH flicks at it, REPEATS times, reusing one driver (reset
 * between flicks, as a user would). Prints one JSON object.
 *
 * Usage: gsl_model P1 ... P11 TOLERANCE REF_FREEFALL REF_FRICTION BATCH REPEATS
 * with P = plateau_Nm knee_rad_s no_load_rad_s gain ratio k b l inertia
 *          friction_arm stop_max_rad.
 * Build: cc -O3 -march=native gsl_model.c -lgsl -lgslcblas -lm
 */
#include <gsl/gsl_errno.h>
#include <gsl/gsl_version.h>
#include <gsl/gsl_odeiv2.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

struct params {
    double plateau, knee, no_load, gain, ratio, k, b, l, inertia, friction_arm, stop_max;
    double mu;
};

static int rhs(double t, const double x[], double dx[], void *vp) {
    (void)t;
    const struct params *p = vp;
    double wt = x[2], wp = x[3];
    double psi = x[0] - x[1];
    double s = sin(psi), c = cos(psi);
    double m11 = p->inertia + p->k * p->b * p->b, m22 = p->k * p->l * p->l;
    double m12 = p->k * p->b * p->l * c;
    double slope = p->plateau / (p->no_load - p->knee);
    double speed = p->ratio * (wp - wt);
    double line = slope * (p->no_load - speed);
    double torque = p->gain * (line < 0 ? 0 : (line > p->plateau ? p->plateau : line));
    double friction = p->mu * p->friction_arm;
    double f1 = -torque + friction - p->k * p->b * p->l * s * wp * wp;
    double f2 = torque + p->k * p->b * p->l * s * wt * wt;
    double det = m11 * m22 - m12 * m12;
    dx[0] = wt;
    dx[1] = wp;
    dx[2] = (m22 * f1 - m12 * f2) / det;
    dx[3] = (m11 * f2 - m12 * f1) / det;
    return GSL_SUCCESS;
}

static double flick(gsl_odeiv2_driver *d, const struct params *p) {
    double x[4] = {0.0, -p->stop_max, 0.0, 0.0};
    double t = 0.0;
    gsl_odeiv2_driver_reset(d);
    if (gsl_odeiv2_driver_apply(d, &t, 0.150, x) != GSL_SUCCESS) return NAN;
    return -x[0] / 0.150 * 180.0 / M_PI;
}

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv) {
    if (argc != 17) {
        fprintf(stderr, "usage: gsl_model P1..P11 TOLERANCE REF_FREEFALL REF_FRICTION BATCH REPEATS\n");
        return 2;
    }
    struct params base;
    double *fields[] = {&base.plateau, &base.knee, &base.no_load, &base.gain, &base.ratio, &base.k,
                        &base.b, &base.l, &base.inertia, &base.friction_arm, &base.stop_max};
    for (int i = 0; i < 11; i++) *fields[i] = atof(argv[1 + i]);
    double tolerance = atof(argv[12]);
    double refs[2] = {atof(argv[13]), atof(argv[14])};
    int batch = atoi(argv[15]), repeats = atoi(argv[16]);
    const char *trials[2] = {"free_fall", "friction_0.1"};
    double mus[2] = {0.0, 0.1};
    const gsl_odeiv2_step_type *steppers[3] = {gsl_odeiv2_step_rkf45, gsl_odeiv2_step_rkck,
                                                gsl_odeiv2_step_rk8pd};
    const char *names[3] = {"rkf45", "rkck", "rk8pd"};
    double rtols[] = {1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 3e-8, 1e-8,
                      3e-9, 1e-9, 1e-10, 1e-11, 1e-12};
    int n_rtols = sizeof rtols / sizeof rtols[0];
    gsl_set_error_handler_off();
    printf("{\"gsl\": \"%s\", \"trials\": {", GSL_VERSION);
    for (int trial = 0; trial < 2; trial++) {
        struct params p = base;
        p.mu = mus[trial];
        gsl_odeiv2_system sys = {rhs, NULL, 4, &p};
        printf("%s\"%s\": {", trial ? ", " : "", trials[trial]);
        /* GSL's own high-accuracy answer, to show the equations agree. */
        gsl_odeiv2_driver *fine = gsl_odeiv2_driver_alloc_y_new(&sys, gsl_odeiv2_step_rk8pd, 1e-6, 1e-16, 1e-13);
        printf("\"reference_deg_s\": %.15g", flick(fine, &p));
        gsl_odeiv2_driver_free(fine);
        for (int s = 0; s < 3; s++) {
            double chosen = 0;
            for (int r = 0; r < n_rtols && !chosen; r++) {
                gsl_odeiv2_driver *d = gsl_odeiv2_driver_alloc_y_new(&sys, steppers[s], 1e-6, rtols[r] * 1e-3, rtols[r]);
                double v = flick(d, &p);
                gsl_odeiv2_driver_free(d);
                if (fabs(v - refs[trial]) <= tolerance * fabs(refs[trial])) chosen = rtols[r];
            }
            printf(", \"%s\": {", names[s]);
            if (!chosen) {
                printf("\"error\": \"no rtol down to 1e-12 met the tolerance\"}");
                continue;
            }
            gsl_odeiv2_driver *d = gsl_odeiv2_driver_alloc_y_new(&sys, steppers[s], 1e-6, chosen * 1e-3, chosen);
            double value = flick(d, &p);
            double *times = malloc(sizeof(double) * repeats);
            volatile double sink = 0;
            for (int i = 0; i < repeats; i++) {
                double t0 = now();
                for (int j = 0; j < batch; j++) sink += flick(d, &p);
                times[i] = (now() - t0) / batch;
            }
            (void)sink;
            qsort(times, repeats, sizeof(double), cmp);
            printf("\"rtol\": %g, \"result_deg_s\": %.15g, \"median_s\": %.6e, \"min_s\": %.6e, \"max_s\": %.6e}",
                   chosen, value, times[repeats / 2], times[0], times[repeats - 1]);
            free(times);
            gsl_odeiv2_driver_free(d);
        }
        printf("}");
    }
    printf("}}\n");
    return 0;
}
