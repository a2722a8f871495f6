/* Run metrics accumulated by a hyb_run observer; see metrics.h and docs/metrics.md. */
#include "metrics.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define NQ (VIB_NX + VIB_NOUT)

/* The quadrature of the run's method: its Radau IIA nodes c_i and weights b_i (the last
 * row of A; order 2s - 1), from the solver's tableau. */
#define MET_NODES(v) ((v)->solver->tab.c)
#define MET_WEIGHT(v, i) ((v)->solver->tab.A[((v)->solver->tab.s - 1) * (v)->solver->tab.s + (i)])

/* A window that ends at t_end or starts at the transient to within this fraction of its
 * width W counts: (t_end - g0) / W rounds to either side of a whole number (2.9999999999999996
 * for t_end = 2.5, a gust window [0.7, 1.3]), and without the slack such a window was
 * dropped, which made D the ratio to the remaining windows only. */
#define MET_WINDOW_SLACK 1e-9

/* The gust windows of metric m: translates g0 + j W (j in [jlo, jhi]) of the gust window
 * inside [transient, t_end] (before the gust only: j <= 0). Returns 0, -1 out of memory. */
static int windows_init(met_one *m, const met_spec *sp, const double *p, double t_end,
                        double transient) {
    const double tg = p[VIB_MET_GUST_CENTRE], wg = p[VIB_MET_GUST_WIDTH];
    m->W = VIB_MET_GUST_SPAN * wg;
    const double g0 = tg - 0.5 * VIB_MET_GUST_SPAN * wg; /* start of the gust window */
    const double jlo = ceil((transient - g0) / m->W - MET_WINDOW_SLACK);
    double jhi = floor((t_end - g0) / m->W + MET_WINDOW_SLACK) - 1.0;
    if (sp->before && jhi > 0.0) jhi = 0.0;
    if (!(jhi >= jlo) || jlo > 0.0 || jhi < 0.0 || jhi - jlo + 1.0 > 1e6) {
        m->nwin = 0; /* the gust window itself does not fit, or too many: D is NaN */
        return 0;
    }
    m->nwin = (long)(jhi - jlo + 1.0);
    m->jg = (long)(-jlo);
    m->w0 = g0 + jlo * m->W;
    m->wmin = malloc(sizeof(double) * (size_t)m->nwin);
    m->wmax = malloc(sizeof(double) * (size_t)m->nwin);
    if (!m->wmin || !m->wmax) return -1;
    for (long i = 0; i < m->nwin; ++i) { m->wmin[i] = INFINITY; m->wmax[i] = -INFINITY; }
    return 0;
}

int met_init(met_acc *a, const double *p, double t_end, double transient) {
    memset(a, 0, sizeof *a);
    a->transient = transient;
    a->t_end = t_end;
    for (int k = 0; k < VIB_NMET; ++k) {
        met_one *m = &a->m[k];
        const met_spec *sp = &VIB_METRICS[k];
        m->value = sp->kind == VIB_MK_MAX ? -INFINITY : 0.0;
        if (sp->kind == VIB_MK_GUST && windows_init(m, sp, p, t_end, transient) != 0) {
            met_free(a);
            a->failed_alloc = 1;
            return -1;
        }
    }
    return 0;
}

void met_free(met_acc *a) {
    for (int k = 0; k < VIB_NMET; ++k) {
        free(a->m[k].wmin);
        free(a->m[k].wmax);
        a->m[k].wmin = a->m[k].wmax = NULL;
    }
}

static void window_sample(met_one *m, double t, double q) {
    if (m->nwin == 0) return;
    const double s = (t - m->w0) / m->W;
    if (s < 0.0 || s > (double)m->nwin) return;
    /* a sample on the boundary of two windows belongs to both (closed windows) */
    long j = (long)floor(s);
    for (long jj = j - 1; jj <= j; ++jj) {
        if (jj < 0 || jj >= m->nwin) continue;
        const double lo = m->w0 + (double)jj * m->W, hi = lo + m->W;
        if (t < lo || t > hi) continue;
        if (q < m->wmin[jj]) m->wmin[jj] = q;
        if (q > m->wmax[jj]) m->wmax[jj] = q;
    }
}

/* The signals q at one point, in `mode`. Returns 0 on success; on a failure of the
 * generated outputs they are NaN (so the metrics that use them are NaN, never values
 * read from uninitialised memory). */
static int signals(int mode, double t, const double *x, const double *p, double *q) {
    memcpy(q, x, sizeof(double) * VIB_NX);
    int rc = vib_out(mode, t, x, p, q + VIB_NX);
    if (rc != 0)
        for (int i = VIB_NX; i < NQ; ++i) q[i] = NAN;
    return rc;
}

/* Extrema, final values and window ranges at one sample; q as from signals(). */
static void sample(met_acc *a, double t, const double *q) {
    for (int k = 0; k < VIB_NMET; ++k) {
        const met_spec *sp = &VIB_METRICS[k];
        met_one *m = &a->m[k];
        const double v = q[sp->signal];
        switch (sp->kind) {
        case VIB_MK_FINAL: m->value = v; break;
        case VIB_MK_MAX:
            if ((!sp->late || t >= a->transient) && v > m->value) m->value = v;
            break;
        case VIB_MK_MAX_ABS:
            if ((!sp->late || t >= a->transient) && fabs(v) > m->value) m->value = fabs(v);
            break;
        case VIB_MK_GUST: window_sample(m, t, v); break;
        default: break;
        }
    }
}

/* Radau quadrature of q_signal^2 over [lo, hi] within the substep. */
static double integrate_sq(const hyb_view *v, int signal, double lo, double hi) {
    double x[VIB_NX], q[NQ];
    double s = 0.0;
    if (!(hi > lo)) return 0.0;
    for (int i = 0; i < v->solver->tab.s; ++i) {
        const double t = lo + MET_NODES(v)[i] * (hi - lo);
        hyb_dense(v, t, x);
        signals(v->mode, t, x, v->p, q);
        s += MET_WEIGHT(v, i) * q[signal] * q[signal];
    }
    return s * (hi - lo);
}

int met_observe(void *ctx, const hyb_view *v) {
    met_acc *a = ctx;
    double q[R5_SMAX][NQ];
    if (v->kind == HYB_OBS_START) {
        signals(v->new_mode, 0.0, v->x1, v->p, q[0]);
        sample(a, 0.0, q[0]);
        return 0;
    }
    const double t0 = v->t0, t1 = v->t1, h = t1 - t0;
    const int ns = v->solver->tab.s, last = ns - 1;
    double x[VIB_NX];
    /* samples at the Radau nodes (the last one is the end point), in the substep's mode;
     * they also serve the quadrature over the whole substep */
    for (int i = 0; i < last; ++i) {
        const double t = t0 + MET_NODES(v)[i] * h;
        hyb_dense(v, t, x);
        signals(v->mode, t, x, v->p, q[i]);
        sample(a, t, q[i]);
    }
    signals(v->mode, t1, v->x1, v->p, q[last]);
    sample(a, t1, q[last]);
    /* at an event, the state also counts with the new mode's outputs (k' jumps); a
     * final value stays the one of the substep's mode */
    if (v->event != 0 && v->new_mode != v->mode) {
        double q_new[NQ];
        signals(v->new_mode, t1, v->x1, v->p, q_new);
        for (int k = 0; k < VIB_NMET; ++k)
            if (VIB_METRICS[k].kind == VIB_MK_FINAL) q_new[VIB_METRICS[k].signal] = q[last][VIB_METRICS[k].signal];
        sample(a, t1, q_new);
    }
    const int outside = !VIB_MODE_INSIDE[v->mode];
    for (int k = 0; k < VIB_NMET; ++k) {
        const met_spec *sp = &VIB_METRICS[k];
        met_one *m = &a->m[k];
        const double lo = sp->late ? a->transient : 0.0;
        if (sp->kind == VIB_MK_INTEGRAL_SQ || sp->kind == VIB_MK_RMS) {
            if (t0 >= lo) {
                double s = 0.0;
                for (int i = 0; i < ns; ++i) s += MET_WEIGHT(v, i) * q[i][sp->signal] * q[i][sp->signal];
                m->value += s * h;
            } else if (t1 > lo) {
                /* the substep straddles the window's start: integrate its later part */
                m->value += integrate_sq(v, sp->signal, lo, t1);
            }
        } else if (sp->kind == VIB_MK_TIME_OUTSIDE && outside) {
            if (t0 >= lo) m->value += h;
            else if (t1 > lo) m->value += t1 - lo;
        }
    }
    return 0;
}

/* D of one metric's signal (docs/metrics.md): ranges up to VIB_MET_PTP_FLOOR * max |q|
 * over the windows count as zero; 0 when q is constant everywhere, inf when only the
 * gust moves it. */
static double detectability(const met_one *m) {
    if (m->nwin < 2 || !m->wmin) return NAN;
    double ref = -INFINITY, qmax = 0.0;
    for (long j = 0; j < m->nwin; ++j) {
        const double lo = m->wmin[j], hi = m->wmax[j];
        if (!(hi >= lo)) return NAN; /* a window got no sample */
        if (fabs(lo) > qmax) qmax = fabs(lo);
        if (fabs(hi) > qmax) qmax = fabs(hi);
        if (j != m->jg && hi - lo > ref) ref = hi - lo;
    }
    const double floor = VIB_MET_PTP_FLOOR * qmax;
    double g = m->wmax[m->jg] - m->wmin[m->jg];
    if (g <= floor) g = 0.0;
    if (ref <= floor) return g == 0.0 ? 0.0 : INFINITY;
    return g / ref;
}

void met_finish(const met_acc *a, const hyb_result *r, double *out) {
    for (int k = 0; k < VIB_NMET; ++k) {
        const met_spec *sp = &VIB_METRICS[k];
        const met_one *m = &a->m[k];
        const double span = a->t_end - (sp->late ? a->transient : 0.0);
        double v;
        switch (sp->kind) {
        case VIB_MK_RMS: v = sqrt(m->value / span); break;
        case VIB_MK_TIME_OUTSIDE: v = m->value / span; break;
        case VIB_MK_EVENT_COUNT: v = (double)r->n_event[sp->event]; break;
        case VIB_MK_GUST: v = detectability(m); break;
        default: v = m->value; break;
        }
        out[k] = (sp->late && !(span > 0.0)) ? NAN : v;
    }
}
