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

/* The gust windows of metric m: the gust window G = [g0, g0 + W] and its translates
 * g0 + j W (j in [jlo, jhi], j != 0) inside [transient, t_end] (before the gust only:
 * j < 0) as comparison windows. They are held on one grid from min(jlo, 0) to jhi; G
 * need not lie after the transient, and the grid's windows between G and a first
 * comparison window after it (G before the transient) are not counted. */
static void windows_init(met_one *m, const met_spec *sp, const double *p, double t_end,
                         double transient) {
    const double tg = p[VIB_MET_GUST_CENTRE], wg = p[VIB_MET_GUST_WIDTH];
    m->W = VIB_MET_GUST_SPAN * wg;
    const double g0 = tg - 0.5 * VIB_MET_GUST_SPAN * wg; /* start of the gust window */
    const double jlo = ceil((transient - g0) / m->W - MET_WINDOW_SLACK);
    double jhi = floor((t_end - g0) / m->W + MET_WINDOW_SLACK) - 1.0;
    if (sp->before && jhi > 0.0) jhi = 0.0;
    const double first = fmin(jlo, 0.0);
    /* counts beyond a long's range cannot be sampled either (each window gets its ends) */
    if (!(jhi >= jlo) || jhi < 0.0 || jhi - first + 1.0 > 0x1p62) {
        m->nwin = 0; /* no comparison window, or G itself does not end by t_end: D is NaN */
        return;
    }
    m->nwin = (long)(jhi - first + 1.0);
    m->jg = (long)(-first);
    m->skip_from = m->jg + 1; /* windows after G and before the first comparison window */
    m->skip_to = m->jg + (long)fmax(jlo, 1.0);
    m->counted = m->nwin - (m->skip_to - m->skip_from);
    m->w0 = g0 + first * m->W;
    for (int i = 0; i < MET_OPEN_WINDOWS; ++i) m->open_j[i] = -1;
    m->closed.all = m->closed.upto_gust = (met_span){0.0, -INFINITY, 0};
    m->closed.gust_lo = INFINITY;
    m->closed.gust_hi = -INFINITY;
}

/* The gust metric k's windows are the first ones of an earlier metric of the same signal
 * (gust_u_before those of gust_u: the same grid, ending at the gust): its ranges are
 * those, computed once. Returns that metric's index, or -1. */
static int windows_alias(const met_acc *a, int k) {
    const met_one *m = &a->m[k];
    for (int k0 = 0; k0 < k; ++k0) {
        const met_one *m0 = &a->m[k0];
        if (VIB_METRICS[k0].kind == VIB_MK_GUST && m0->alias < 0 && VIB_METRICS[k0].signal == VIB_METRICS[k].signal
            && m0->nwin >= m->nwin && m0->w0 == m->w0 && m0->W == m->W && m0->jg == m->jg)
            return k0;
    }
    return -1;
}

void met_init(met_acc *a, const double *p, double t_end, double transient) {
    memset(a, 0, sizeof *a);
    a->transient = transient;
    a->t_end = t_end;
    for (int k = 0; k < VIB_NMET; ++k) {
        met_one *m = &a->m[k];
        const met_spec *sp = &VIB_METRICS[k];
        m->value = sp->kind == VIB_MK_MAX ? -INFINITY : 0.0;
        m->alias = -1;
        if (sp->kind == VIB_MK_GUST) windows_init(m, sp, p, t_end, transient);
        if (sp->kind == VIB_MK_GUST && m->nwin > 0) m->alias = windows_alias(a, k);
    }
}

/* close_into: fold window j's range [lo, hi] into the span s (j != jg counts towards the
 * largest range). */
static void close_into(met_span *s, long j, long jg, double lo, double hi) {
    s->qmax = fmax(s->qmax, fmax(fabs(lo), fabs(hi)));
    if (j != jg && hi - lo > s->ref) s->ref = hi - lo;
    s->closed++;
}

/* fold: window j of m's grid, with its range [lo, hi], into c. A window without a sample
 * (lo > hi) is not counted, so D comes out NaN as for a missing one; nor are the windows
 * between G and the first comparison window. */
static void fold(met_closed *c, const met_one *m, long j, double lo, double hi) {
    if (!(hi >= lo) || (j >= m->skip_from && j < m->skip_to)) return;
    close_into(&c->all, j, m->jg, lo, hi);
    if (j <= m->jg) close_into(&c->upto_gust, j, m->jg, lo, hi);
    if (j == m->jg) { c->gust_lo = lo; c->gust_hi = hi; }
}

/* window_close: window j receives no more samples. */
static void window_close(met_one *m, long j, double lo, double hi) {
    fold(&m->closed, m, j, lo, hi);
}

/* window_slot: the ring slot holding window j, opened (and the window it held before
 * closed) if needed. */
static int window_slot(met_one *m, long j) {
    const int i = (int)(j % MET_OPEN_WINDOWS);
    if (m->open_j[i] != j) {
        if (m->open_j[i] > j) m->disorder = 1; /* j closed already: samples out of order */
        if (m->open_j[i] >= 0) window_close(m, m->open_j[i], m->open_lo[i], m->open_hi[i]);
        m->open_j[i] = j;
        m->open_lo[i] = INFINITY;
        m->open_hi[i] = -INFINITY;
    }
    return i;
}

/* window_extend: window j's range now includes [lo, hi]. */
static void window_extend(met_one *m, long j, double lo, double hi) {
    const int i = window_slot(m, j);
    if (lo < m->open_lo[i]) m->open_lo[i] = lo;
    if (hi > m->open_hi[i]) m->open_hi[i] = hi;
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
        window_extend(m, jj, q, q);
    }
}

/* The signals q at one point, in `mode` (the outputs from the run's cached time signals:
 * at the stage times of a step they are computed already). Returns 0 on success; on a
 * failure of the generated outputs they are NaN (so the metrics that use them are NaN,
 * never values read from uninitialised memory). */
static int signals(const hyb_view *v, int mode, double t, const double *x, double *q) {
    memcpy(q, x, sizeof(double) * VIB_NX);
    int rc = hyb_outputs(v, mode, t, x, q + VIB_NX);
    if (rc != 0)
        for (int i = VIB_NX; i < NQ; ++i) q[i] = NAN;
    return rc;
}

/* Extrema, final values and, with `windows`, the gust windows' ranges at one sample; q
 * as from signals(). A substep's own samples reach the windows through refine_windows,
 * which takes them window by window in time order (the ring of open windows needs that
 * order); only the run's start and the new mode's outputs at an event go in here. */
static void sample(met_acc *a, double t, const double *q, int windows) {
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
        case VIB_MK_GUST:
            if (windows && m->alias < 0) window_sample(m, t, v);
            break;
        default: break;
        }
    }
}

/* Extrema between the samples. The max metrics and the gust windows' ranges are extrema
 * of a signal; taken over the samples only (step points, event points, nodes) their error
 * follows the step size, not the tolerance (radau9 at rtol 1e-8: u_max 1.8e-5 relative
 * off, gust detectabilities 1e-4 ... 1e-2 at every rtol). So: where a substep's samples
 * set a record and bracket a peak (an interior sample above both neighbours, or an end
 * sample whose parabola with its two neighbours peaks before the next one), the peak of
 * the dense output is found by successive parabolic interpolation (search_peak); and a
 * gust window's ends are sampled where a substep crosses them. */
#define MET_PEAK_ITERS 8
#define MET_PEAK_TOL 1e-9

/* What is maximised: sign * q[signal], or |q[signal]| (absval). */
typedef struct {
    int signal, absval;
    double sign;
} met_objective;

static double objective(const met_objective *o, const double *q) {
    return o->absval ? fabs(q[o->signal]) : o->sign * q[o->signal];
}

/* The objective at t in the substep, from its dense output. */
static double objective_at(const hyb_view *v, const met_objective *o, double t) {
    double x[VIB_NX], q[NQ];
    hyb_dense(v, t, x);
    signals(v, v->mode, t, x, q);
    return objective(o, q);
}

/* The vertex tv and top value of the parabola through (t[i], f[i]), i = 0, 1, 2; returns
 * 0 if it is not concave (no maximum). */
static int parabola_vertex(const double *t, const double *f, double *tv, double *top) {
    const double d1 = (f[1] - f[0]) / (t[1] - t[0]), d2 = (f[2] - f[1]) / (t[2] - t[1]);
    const double c2 = (d2 - d1) / (t[2] - t[0]); /* f = ... + c2 t^2 */
    if (!(c2 < 0.0)) return 0;
    *tv = 0.5 * (t[0] + t[1]) - d1 / (2.0 * c2);
    *top = f[0] + d1 * (*tv - t[0]) + c2 * (*tv - t[0]) * (*tv - t[1]);
    return 1;
}

/* The largest value of the objective near three samples (t[i], f[i]) that bracket a peak,
 * on [lo, hi]: successive parabolic interpolation on the dense output, each step keeping
 * the best point and its neighbours in time, at most MET_PEAK_ITERS evaluations, until
 * the vertex moves by less than MET_PEAK_TOL of the points' span. */
static double search_peak(const hyb_view *v, const met_objective *o, const double *t3, const double *f3,
                          double lo, double hi) {
    double t[4], f[4];
    for (int i = 0; i < 3; ++i) t[i] = t3[i], f[i] = f3[i];
    /* sorted in time */
    for (int i = 1; i < 3; ++i)
        for (int j = i; j > 0 && t[j] < t[j - 1]; --j) {
            double x = t[j]; t[j] = t[j - 1]; t[j - 1] = x;
            x = f[j]; f[j] = f[j - 1]; f[j - 1] = x;
        }
    double best = fmax(f[0], fmax(f[1], f[2]));
    for (int it = 0; it < MET_PEAK_ITERS; ++it) {
        double tv, top;
        if (!parabola_vertex(t, f, &tv, &top)) break;
        tv = fmin(fmax(tv, fmax(t[0], lo)), fmin(t[2], hi));
        const int ib = f[0] >= f[1] && f[0] >= f[2] ? 0 : (f[1] >= f[2] ? 1 : 2);
        if (fabs(tv - t[ib]) <= MET_PEAK_TOL * (t[2] - t[0])) break;
        const double fv = objective_at(v, o, tv);
        if (!(fv == fv)) break; /* the outputs failed */
        if (fv > best) best = fv;
        /* insert, then keep the best of the four and its neighbours */
        int j = 3;
        t[3] = tv, f[3] = fv;
        while (j > 0 && t[j] < t[j - 1]) {
            double x = t[j]; t[j] = t[j - 1]; t[j - 1] = x;
            x = f[j]; f[j] = f[j - 1]; f[j - 1] = x;
            --j;
        }
        int im = 0;
        for (int i = 1; i < 4; ++i)
            if (f[i] > f[im]) im = i;
        const int first = im == 0 ? 0 : (im == 3 ? 1 : im - 1);
        for (int i = 0; i < 3; ++i) t[i] = t[first + i], f[i] = f[first + i];
    }
    return best;
}

/* The record `best` of the objective over [lo, hi] updated by the samples f[0..n-1] at the
 * increasing times t[0..n-1] (within one substep; those outside [lo, hi] only bracket)
 * and, where they bracket a peak, by the peak's value on [lo, hi] (search_peak): searched
 * where a sample sets the record, or where the parabola through the three samples peaks
 * above it by more than rtol (a peak higher than an earlier one, sampled lower). NaN
 * samples leave it. */
static double refine_max(const hyb_view *v, const met_objective *o, const double *t, const double *f,
                         int n, double lo, double hi, double best) {
    int imax = -1;
    double fmin_s = INFINITY;
    for (int i = 0; i < n; ++i) {
        if (f[i] < fmin_s) fmin_s = f[i];
        if (t[i] >= lo && t[i] <= hi && (imax < 0 || f[i] > f[imax])) imax = i;
    }
    if (imax < 0) return best;
    const double sampled = f[imax] > best ? f[imax] : best;
    /* a smooth signal overshoots its samples within a substep by less than their spread:
     * far below the record, there is nothing to search (most substeps) */
    if (n < 3 || f[imax] + (f[imax] - fmin_s) < best) return sampled;
    double tt[3], ff[3];
    if (imax > 0 && imax < n - 1) {
        if (!(f[imax - 1] < f[imax] && f[imax + 1] < f[imax])) return sampled; /* a plateau */
        for (int i = 0; i < 3; ++i) tt[i] = t[imax - 1 + i], ff[i] = f[imax - 1 + i];
    } else {
        /* at an end: else the end's value stands, or the peak lies beyond it (the
         * neighbouring substep's, or outside the window) */
        const int d = imax == 0 ? 1 : -1;
        for (int i = 0; i < 3; ++i) tt[i] = t[imax + i * d], ff[i] = f[imax + i * d];
    }
    double tv, top;
    const int concave = parabola_vertex(tt, ff, &tv, &top);
    /* at an end the peak must lie before the next sample */
    if (!(imax > 0 && imax < n - 1) && !(concave && (tv - tt[0]) * (tv - tt[1]) < 0.0)) return sampled;
    /* a peak sampled below the record is searched only if its parabola tops the record by
     * more than the run's rtol (equal peaks of an oscillation would be searched every time) */
    if (!(f[imax] >= best) && !(concave && top > best + v->solver->opt.rtol * fabs(best))) return sampled;
    const double peak = search_peak(v, o, tt, ff, lo, hi);
    return peak > sampled ? peak : sampled;
}

/* The signals at the substep's start: the last substep's end when it was in the same
 * mode, else computed (after a mode change the outputs differ). */
static const double *start_signals(met_acc *a, const hyb_view *v, double *q0) {
    if (a->mode_last == v->mode && a->t_last == v->t0) return a->q_end;
    signals(v, v->mode, v->t0, v->x0, q0);
    return q0;
}

/* The refinement of the max metrics for one substep: ts[0..n-1] the sample times (t0, the
 * nodes, t1), q[i] the signals at ts[i + 1], start those at t0. */
static void refine_peaks(met_acc *a, const hyb_view *v, const double *ts, int n, double q[][NQ],
                         const double *start) {
    for (int k = 0; k < VIB_NMET; ++k) {
        const met_spec *sp = &VIB_METRICS[k];
        met_one *m = &a->m[k];
        if (sp->kind != VIB_MK_MAX && sp->kind != VIB_MK_MAX_ABS) continue;
        const met_objective o = {sp->signal, sp->kind == VIB_MK_MAX_ABS, 1.0};
        if (sp->late && ts[0] < a->transient) {
            if (!(ts[n - 1] > a->transient)) continue; /* before the window */
            /* the substep straddles the window's start T_tr: its samples with T_tr among
             * them (from the dense output: the maximum may lie there); those before T_tr
             * only bracket */
            double tt[R5_SMAX + 2], ff[R5_SMAX + 2];
            int c = 0;
            for (int i = 0; i < n; ++i) {
                if (i > 0 && a->transient > ts[i - 1] && a->transient < ts[i]) {
                    tt[c] = a->transient;
                    ff[c++] = objective_at(v, &o, a->transient);
                }
                tt[c] = ts[i];
                ff[c++] = objective(&o, i == 0 ? start : q[i - 1]);
            }
            m->value = refine_max(v, &o, tt, ff, c, a->transient, ts[n - 1], m->value);
            continue;
        }
        double f[R5_SMAX + 1];
        f[0] = objective(&o, start);
        for (int i = 1; i < n; ++i) f[i] = objective(&o, q[i - 1]);
        m->value = refine_max(v, &o, ts, f, n, ts[0], ts[n - 1], m->value);
    }
}

/* The gust windows' ranges for one substep: each window's ends inside the substep are
 * sampled, and its minimum and maximum refined from the samples that lie in it. */
static void refine_windows(met_acc *a, const hyb_view *v, const double *ts, int n, double q[][NQ],
                           const double *start) {
    const double t0 = ts[0], t1 = ts[n - 1];
    for (int k = 0; k < VIB_NMET; ++k) {
        const met_spec *sp = &VIB_METRICS[k];
        met_one *m = &a->m[k];
        if (sp->kind != VIB_MK_GUST || m->nwin == 0 || m->alias >= 0) continue;
        const double end = m->w0 + (double)m->nwin * m->W;
        if (t1 < m->w0 || t0 > end) continue;
        const long j0 = (long)fmax(0.0, floor((t0 - m->w0) / m->W));
        const long j1 = (long)fmin((double)m->nwin - 1.0, floor((t1 - m->w0) / m->W));
        for (long j = j0; j <= j1; ++j) {
            const double lo = m->w0 + (double)j * m->W, hi = lo + m->W;
            /* every sample of the substep (those outside the window bracket a peak at its
             * edge), with the window's ends where the substep crosses them */
            const met_objective up = {sp->signal, 0, 1.0}, down = {sp->signal, 0, -1.0};
            double t[R5_SMAX + 3], qv[R5_SMAX + 3];
            int c = 0;
            for (int i = 0; i < n; ++i) {
                const double b = i == 0 ? -INFINITY : ts[i - 1];
                if (lo > b && lo < ts[i] && lo > t0) { t[c] = lo; qv[c++] = objective_at(v, &up, lo); }
                if (hi > b && hi < ts[i] && hi > t0) { t[c] = hi; qv[c++] = objective_at(v, &up, hi); }
                t[c] = ts[i];
                qv[c++] = i == 0 ? start[sp->signal] : q[i - 1][sp->signal];
            }
            double f[R5_SMAX + 3];
            for (int i = 0; i < c; ++i) f[i] = qv[i];
            const int slot = window_slot(m, j);
            const double mx = refine_max(v, &up, t, f, c, lo, hi, m->open_hi[slot]);
            for (int i = 0; i < c; ++i) f[i] = -qv[i];
            const double mn = -refine_max(v, &down, t, f, c, lo, hi, -m->open_lo[slot]);
            window_extend(m, j, mn, mx);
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
        signals(v, v->mode, t, x, q);
        s += MET_WEIGHT(v, i) * q[signal] * q[signal];
    }
    return s * (hi - lo);
}

int met_observe(void *ctx, const hyb_view *v) {
    met_acc *a = ctx;
    double q[R5_SMAX][NQ];
    if (v->kind == HYB_OBS_START) {
        signals(v, v->new_mode, 0.0, v->x1, q[0]);
        sample(a, 0.0, q[0], 1);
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
    double ts[R5_SMAX + 1];
    ts[0] = t0;
    for (int i = 0; i < last; ++i) {
        const double t = ts[i + 1] = hyb_node_time(v, i);
        hyb_dense(v, t, x);
        signals(v, v->mode, t, x, q[i]);
        sample(a, t, q[i], 0);
    }
    signals(v, v->mode, t1, v->x1, q[last]);
    sample(a, t1, q[last], 0);
    {
        ts[ns] = t1;
        double q0[NQ];
        const double *start = start_signals(a, v, q0);
        refine_peaks(a, v, ts, ns + 1, q, start);
        refine_windows(a, v, ts, ns + 1, q, start);
        memcpy(a->q_end, q[last], sizeof a->q_end);
        a->t_last = t1;
        a->mode_last = v->mode;
    }
    /* at an event, the state also counts with the new mode's outputs (k' jumps); a
     * final value stays the one of the substep's mode */
    if (v->event != 0 && v->new_mode != v->mode) {
        double q_new[NQ];
        signals(v, v->new_mode, t1, v->x1, q_new);
        for (int k = 0; k < VIB_NMET; ++k)
            if (VIB_METRICS[k].kind == VIB_MK_FINAL) q_new[VIB_METRICS[k].signal] = q[last][VIB_METRICS[k].signal];
        sample(a, t1, q_new, 1);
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
 * gust moves it; NaN when fewer than two windows fit or one got no sample. */
static double detectability(const met_acc *a, const met_one *m) {
    const met_one *src = m->alias >= 0 ? &a->m[m->alias] : m; /* where the ranges are */
    if (m->counted < 2 || src->disorder) return NAN;
    /* the windows still open at the end close here, on a copy */
    met_closed c = src->closed;
    for (int i = 0; i < MET_OPEN_WINDOWS; ++i)
        if (src->open_j[i] >= 0) fold(&c, src, src->open_j[i], src->open_lo[i], src->open_hi[i]);
    /* these windows are src's first m->nwin: all of them, or those up to the gust's */
    const met_span *w = m->nwin == src->nwin ? &c.all : m->nwin == src->jg + 1 ? &c.upto_gust : NULL;
    if (!w || w->closed != m->counted) return NAN;
    const double floor = VIB_MET_PTP_FLOOR * w->qmax;
    double g = c.gust_hi - c.gust_lo;
    if (g <= floor) g = 0.0;
    if (w->ref <= floor) return g == 0.0 ? 0.0 : INFINITY;
    return g / w->ref;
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
        case VIB_MK_GUST: v = detectability(a, m); break;
        default: v = m->value; break;
        }
        out[k] = (sp->late && !(span > 0.0)) ? NAN : v;
    }
}
