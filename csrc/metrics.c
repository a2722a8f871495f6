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

/* Extrema between the samples: where a substep's largest value of a max metric sets the
 * run's record and a peak of the signal is bracketed between samples, the maximum of the
 * dense output there is found by golden-section search (MET_PEAK_ITERS iterations, the
 * bracket shrinking to 0.618^40 = 4e-9 of its width), so that the metric converges with
 * the tolerance instead of with the step size (radau9 at rtol 1e-8 had u_max 1.8e-5
 * relative off, its samples being far apart). A peak is bracketed at an interior sample
 * larger than both neighbours, or at an end sample where the parabola through it and its
 * two neighbours peaks between it and the next sample. */
#define MET_PEAK_ITERS 40

/* What a max metric maximises from the signals q: q[signal], or |q[signal]| for max_abs. */
static double value_of(const met_spec *sp, const double *q) {
    return sp->kind == VIB_MK_MAX_ABS ? fabs(q[sp->signal]) : q[sp->signal];
}

/* The value of metric sp's signal at t in the substep. */
static double signal_at(const hyb_view *v, const met_spec *sp, double t) {
    double x[VIB_NX], q[NQ];
    hyb_dense(v, t, x);
    signals(v->mode, t, x, v->p, q);
    return value_of(sp, q);
}

/* The largest value of sp's signal on [a, b] (a maximum bracketed there), by golden-section
 * search; `best` is the record so far, kept if larger (or if the outputs fail: NaN). */
static double peak(const hyb_view *v, const met_spec *sp, double a, double b, double best) {
    const double r = 0.5 * (sqrt(5.0) - 1.0);
    double c = b - r * (b - a), d = a + r * (b - a);
    double fc = signal_at(v, sp, c), fd = signal_at(v, sp, d);
    for (int it = 0; it < MET_PEAK_ITERS; ++it) {
        if (fc >= fd) { b = d; d = c; fd = fc; c = b - r * (b - a); fc = signal_at(v, sp, c); }
        else { a = c; c = d; fc = fd; d = a + r * (b - a); fd = signal_at(v, sp, d); }
    }
    const double f = fmax(fc, fd);
    return f > best ? f : best;
}

/* Whether the parabola through (t[0], f[0]), (t[1], f[1]), (t[2], f[2]) has a maximum
 * strictly between t[0] and t[1] (t monotone, either direction). */
static int parabola_peaks_between(const double *t, const double *f) {
    const double d1 = (f[1] - f[0]) / (t[1] - t[0]), d2 = (f[2] - f[1]) / (t[2] - t[1]);
    const double c2 = (d2 - d1) / (t[2] - t[0]); /* f = ... + c2 t^2 */
    if (!(c2 < 0.0)) return 0;
    const double tv = 0.5 * (t[0] + t[1]) - d1 / (2.0 * c2); /* the vertex */
    return (tv - t[0]) * (tv - t[1]) < 0.0;
}

/* The peak refinement of the max metrics for one substep: ts[0..n-1] the sample times
 * (t0, the nodes, t1), q[i] the signals at ts[i + 1]; the signals at t0 from the last
 * substep's end when it was in the same mode, else computed. */
static void refine_peaks(met_acc *a, const hyb_view *v, const double *ts, int n, double q[][NQ]) {
    double q0[NQ];
    const double *start = NULL;
    for (int k = 0; k < VIB_NMET; ++k) {
        const met_spec *sp = &VIB_METRICS[k];
        met_one *m = &a->m[k];
        if (sp->kind != VIB_MK_MAX && sp->kind != VIB_MK_MAX_ABS) continue;
        if (sp->late && ts[0] < a->transient) continue; /* the window's start: samples only */
        double f[R5_SMAX + 1];
        int imax = 1;
        for (int i = 1; i < n; ++i) {
            f[i] = value_of(sp, q[i - 1]);
            if (f[i] > f[imax]) imax = i;
        }
        if (!start) {
            if (a->mode_last == v->mode && a->t_last == ts[0]) {
                start = a->q_end; /* free: the last substep's end */
            } else if (f[imax] >= m->value) {
                signals(v->mode, ts[0], v->x0, v->p, q0); /* after a mode change */
                start = q0;
            } else {
                continue; /* no record among the nodes, and the start was sampled below it */
            }
        }
        f[0] = value_of(sp, start);
        if (f[0] > f[imax]) imax = 0;
        if (!(f[imax] >= m->value)) continue; /* no new record in this substep */
        double lo, hi;
        if (imax > 0 && imax < n - 1) {
            if (!(f[imax - 1] < f[imax] && f[imax + 1] < f[imax])) continue; /* a plateau */
            lo = ts[imax - 1], hi = ts[imax + 1];
        } else {
            /* at an end: bracketed if the parabola through the end and its two neighbours
             * peaks before the next sample; else the end's value stands, or the peak lies
             * in the neighbouring substep, which refines it */
            const int d = imax == 0 ? 1 : -1;
            const double tt[3] = {ts[imax], ts[imax + d], ts[imax + 2 * d]};
            const double ff[3] = {f[imax], f[imax + d], f[imax + 2 * d]};
            if (n < 3 || !parabola_peaks_between(tt, ff)) continue;
            lo = fmin(tt[0], tt[1]), hi = fmax(tt[0], tt[1]);
        }
        m->value = peak(v, sp, lo, hi, m->value);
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
        memcpy(a->q_end, q[0], sizeof a->q_end);
        a->t_last = 0.0;
        a->mode_last = v->new_mode;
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
    {
        double ts[R5_SMAX + 1];
        ts[0] = t0;
        for (int i = 0; i < last; ++i) ts[i + 1] = t0 + MET_NODES(v)[i] * h;
        ts[ns] = t1;
        refine_peaks(a, v, ts, ns + 1, q);
        memcpy(a->q_end, q[last], sizeof a->q_end);
        a->t_last = t1;
        a->mode_last = v->mode;
    }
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
