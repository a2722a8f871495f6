/* Run metrics accumulated by a hyb_run observer; see metrics.h and docs/metrics.md. */
#include "metrics.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Radau IIA nodes and weights (the quadrature of the method, order 5). */
static const double MET_C[3] = {0.15505102572168219018, 0.64494897427831780982, 1.0};
static const double MET_B[3] = {0.37640306270046727606, 0.51248582618842161283,
                                0.11111111111111111111};

static int is_outside(int mode) { return mode == VIB_GROW_SQ || mode == VIB_GROW_SQRT; }

int met_init(met_acc *a, const double *p, double t_end, double transient) {
    memset(a, 0, sizeof *a);
    a->transient = transient;
    a->t_end = t_end;
    a->k_max = -INFINITY;
    const double tg = p[VIB_P_GUST_TIME], wg = p[VIB_P_GUST_WIDTH];
    a->W = 6.0 * wg;
    const double g0 = tg - 3.0 * wg; /* start of the gust window */
    /* translates g0 + j W, j in [jlo, jhi], lying inside [transient, t_end] */
    const double jlo = ceil((transient - g0) / a->W), jhi = floor((t_end - g0) / a->W) - 1.0;
    if (!(jhi >= jlo) || jlo > 0.0 || jhi < 0.0 || jhi - jlo + 1.0 > 1e6) {
        a->nwin = 0; /* the gust window itself does not fit, or too many: D is NaN */
        return 0;
    }
    a->nwin = (long)(jhi - jlo + 1.0);
    a->jg = (long)(-jlo);
    a->w0 = g0 + jlo * a->W;
    a->wmin = malloc(sizeof(double) * (size_t)a->nwin * MET_NOBS);
    a->wmax = malloc(sizeof(double) * (size_t)a->nwin * MET_NOBS);
    if (!a->wmin || !a->wmax) { met_free(a); a->failed_alloc = 1; return -1; }
    for (long i = 0; i < a->nwin * MET_NOBS; ++i) { a->wmin[i] = INFINITY; a->wmax[i] = -INFINITY; }
    return 0;
}

void met_free(met_acc *a) {
    free(a->wmin); free(a->wmax);
    a->wmin = a->wmax = NULL;
}

static void window_sample(met_acc *a, double t, const double *q) {
    if (a->nwin == 0) return;
    const double s = (t - a->w0) / a->W;
    if (s < 0.0 || s > (double)a->nwin) return;
    /* a sample on the boundary of two windows belongs to both (closed windows) */
    long j = (long)floor(s);
    for (long jj = j - 1; jj <= j; ++jj) {
        if (jj < 0 || jj >= a->nwin) continue;
        const double lo = a->w0 + (double)jj * a->W, hi = lo + a->W;
        if (t < lo || t > hi) continue;
        for (int o = 0; o < MET_NOBS; ++o) {
            double *mn = &a->wmin[jj * MET_NOBS + o], *mx = &a->wmax[jj * MET_NOBS + o];
            if (q[o] < *mn) *mn = q[o];
            if (q[o] > *mx) *mx = q[o];
        }
    }
}

/* Extrema and window ranges at one sample; returns the outputs (e, u) in y. */
static void sample(met_acc *a, int mode, double t, const double *x, const double *p, double *y) {
    vib_out(mode, t, x, p, y);
    const double e = y[0], u = y[1];
    if (x[2] > a->k_max) a->k_max = x[2];
    if (fabs(u) > a->u_max) a->u_max = fabs(u);
    if (t >= a->transient && fabs(e) > a->e_max) a->e_max = fabs(e);
    const double q[MET_NOBS] = {x[0], u, x[2]};
    window_sample(a, t, q);
}

/* Radau quadrature of e^2 and u^2 over [lo, hi] within the substep. */
static void integrate(const hyb_view *v, double lo, double hi, double *ie2, double *iu2) {
    double x[VIB_NX], y[VIB_NOUT];
    *ie2 = *iu2 = 0.0;
    if (!(hi > lo)) return;
    for (int i = 0; i < 3; ++i) {
        const double t = lo + MET_C[i] * (hi - lo);
        hyb_dense(v, t, x);
        vib_out(v->mode, t, x, v->p, y);
        *ie2 += MET_B[i] * y[0] * y[0];
        *iu2 += MET_B[i] * y[1] * y[1];
    }
    *ie2 *= hi - lo;
    *iu2 *= hi - lo;
}

int met_observe(void *ctx, const hyb_view *v) {
    met_acc *a = ctx;
    if (v->kind == HYB_OBS_START) {
        double y[VIB_NOUT];
        sample(a, v->new_mode, 0.0, v->x1, v->p, y);
        a->k_last = v->x1[2];
        return 0;
    }
    const double t0 = v->t0, t1 = v->t1, h = t1 - t0;
    double x[VIB_NX], y[3][VIB_NOUT];
    /* samples at the Radau nodes (the last one is the end point), in the substep's mode;
     * their outputs also serve the quadrature over the whole substep */
    for (int i = 0; i < 2; ++i) {
        const double t = t0 + MET_C[i] * h;
        hyb_dense(v, t, x);
        sample(a, v->mode, t, x, v->p, y[i]);
    }
    sample(a, v->mode, t1, v->x1, v->p, y[2]);
    /* at an event, the state also counts with the new mode's output (k' jumps) */
    if (v->event != HYB_EV_NONE && v->new_mode != v->mode) {
        double y_new[VIB_NOUT];
        sample(a, v->new_mode, t1, v->x1, v->p, y_new);
    }
    a->k_last = v->x1[2];
    double ie2 = 0.0, iu2 = 0.0;
    for (int i = 0; i < 3; ++i) {
        ie2 += MET_B[i] * y[i][0] * y[i][0];
        iu2 += MET_B[i] * y[i][1] * y[i][1];
    }
    a->int_u2 += iu2 * h;
    if (t0 >= a->transient) {
        a->int_e2 += ie2 * h;
        if (is_outside(v->mode)) a->t_out += h;
    } else if (t1 > a->transient) {
        /* the substep straddles the end of the transient: integrate its later part */
        double dummy;
        integrate(v, a->transient, t1, &ie2, &dummy);
        a->int_e2 += ie2;
        if (is_outside(v->mode)) a->t_out += t1 - a->transient;
    }
    return 0;
}

/* D of observable o (docs/metrics.md): ranges up to MET_PTP_FLOOR * max |q| over the
 * windows count as zero; 0 when q is constant everywhere, inf when only G moves it. */
#define MET_PTP_FLOOR 1e-12
static double detectability(const met_acc *a, int o) {
    if (a->nwin < 2 || !a->wmin) return NAN;
    double ref = -INFINITY, qmax = 0.0;
    for (long j = 0; j < a->nwin; ++j) {
        const double lo = a->wmin[j * MET_NOBS + o], hi = a->wmax[j * MET_NOBS + o];
        if (!(hi >= lo)) return NAN; /* a window got no sample */
        if (fabs(lo) > qmax) qmax = fabs(lo);
        if (fabs(hi) > qmax) qmax = fabs(hi);
        if (j != a->jg && hi - lo > ref) ref = hi - lo;
    }
    const double floor = MET_PTP_FLOOR * qmax;
    double g = a->wmax[a->jg * MET_NOBS + o] - a->wmin[a->jg * MET_NOBS + o];
    if (g <= floor) g = 0.0;
    if (ref <= floor) return g == 0.0 ? 0.0 : INFINITY;
    return g / ref;
}

void met_finish(const met_acc *a, const hyb_result *r, double *out) {
    const double span = a->t_end - a->transient;
    out[MET_K_FINAL] = a->k_last;
    out[MET_K_MAX] = a->k_max;
    out[MET_FRACTION_OUTSIDE] = span > 0.0 ? a->t_out / span : NAN;
    out[MET_E_MAX] = span > 0.0 ? a->e_max : NAN;
    out[MET_E_RMS] = span > 0.0 ? sqrt(a->int_e2 / span) : NAN;
    out[MET_EFFORT] = a->int_u2;
    out[MET_U_MAX] = a->u_max;
    out[MET_EXITS] = (double)r->n_exit;
    out[MET_GUST_PHI] = detectability(a, 0);
    out[MET_GUST_U] = detectability(a, 1);
    out[MET_GUST_K] = detectability(a, 2);
    out[MET_ACCEPTED] = (double)r->st.accepted;
    out[MET_REJECTED] = (double)r->st.rejected;
    out[MET_NFEV] = (double)r->st.nfev;
    out[MET_NJEV] = (double)r->st.njev;
    out[MET_NLU] = (double)r->st.nlu;
    out[MET_EVENTS] = (double)(r->n_entry + r->n_exit + r->n_dwell + r->n_exponent);
}
