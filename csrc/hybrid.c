/* The closed-loop hybrid automaton; see hybrid.h. */
#include "hybrid.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define S6 2.4494897427831780982
static const double SAMPLE_THETA[HYB_NSAMPLE] = {
    0.0,
    0.5 * (4.0 - S6) / 10.0,
    (4.0 - S6) / 10.0,
    0.4,                       /* (c1 + c2) / 2 */
    (4.0 + S6) / 10.0,
    0.5 * (1.0 + (4.0 + S6) / 10.0),
    1.0,
};

void hyb_default_config(hyb_config *cfg) {
    cfg->rtol = 1e-6;
    cfg->atol = 1e-9;
    cfg->hysteresis = HYB_DEFAULT_HYSTERESIS;
    cfg->k_max = 1e12;
    cfg->max_steps = 10000000;
    cfg->max_events = 1000000;
    cfg->h_init = 0.0;
}

const char *hyb_status_name(int status) {
    switch (status) {
    case HYB_OK: return "ok";
    case HYB_STEP_TOO_SMALL: return "step_too_small";
    case HYB_MAX_STEPS: return "max_steps";
    case HYB_NONFINITE: return "nonfinite";
    case HYB_BAD_INPUT: return "bad_input";
    case HYB_K_MAX: return "k_max";
    case HYB_MAX_EVENTS: return "max_events";
    case HYB_OBSERVER_STOP: return "observer_stop";
    case HYB_NO_MEMORY: return "no_memory";
    case HYB_MODEL_ERROR: return "model_error";
    default: return "unknown";
    }
}

static int times_push(hyb_times *l, double t) {
    if (l->n == l->cap) {
        long cap = l->cap ? 2 * l->cap : 16;
        double *p = realloc(l->t, sizeof(double) * (size_t)cap);
        if (!p) return 1;
        l->t = p;
        l->cap = cap;
    }
    l->t[l->n++] = t;
    return 0;
}

void hyb_result_free(hyb_result *r) {
    free(r->entries.t);
    free(r->exits.t);
    free(r->decay_starts.t);
    free(r->exponent_switches.t);
    r->entries = r->exits = r->decay_starts = r->exponent_switches = (hyb_times){0};
}

void hyb_dense(const hyb_view *v, double t, double *x) {
    if (t >= v->t1) { memcpy(x, v->x1, sizeof(double) * VIB_NX); return; }
    if (t <= v->t0) { memcpy(x, v->x0, sizeof(double) * VIB_NX); return; }
    r5_dense(v->solver, t, x);
}

/* ------------------------------------------------------------------ vector field */

/* The time signals depend on t only; Radau evaluates f repeatedly at the same stage
 * times (Newton iterations, error estimate), so the last few are cached by exact t.
 * A cached vector is the one vib_time returns: results are unchanged bit for bit. */
#define FIELD_TCACHE 8

typedef struct {
    const double *p;
    int mode;
    double tc[FIELD_TCACHE];
    double Tc[FIELD_TCACHE][VIB_NT];
    int next;
} field_ctx;

static void field_init(field_ctx *c, const double *p, int mode) {
    c->p = p;
    c->mode = mode;
    for (int i = 0; i < FIELD_TCACHE; ++i) c->tc[i] = NAN; /* matches no t */
    c->next = 0;
}

static const double *field_time(field_ctx *c, double t) {
    for (int i = 0; i < FIELD_TCACHE; ++i)
        if (c->tc[i] == t) return c->Tc[i];
    const int i = c->next;
    c->next = (i + 1) % FIELD_TCACHE;
    if (vib_time(t, c->p, c->Tc[i]) != 0) { c->tc[i] = NAN; return NULL; }
    c->tc[i] = t;
    return c->Tc[i];
}

static int field_rhs(void *ctx, double t, const double *x, double *f) {
    field_ctx *c = ctx;
    const double *T = field_time(c, t);
    return T ? vib_rhs_T(c->mode, T, x, c->p, f) : -1;
}

static int field_jac(void *ctx, double t, const double *x, double *J) {
    field_ctx *c = ctx;
    const double *T = field_time(c, t);
    return T ? vib_jac_T(c->mode, T, x, c->p, J) : -1;
}

/* Switching functions at (t, x), with the cached time signals. */
static int field_switch(field_ctx *c, double t, const double *x, double tE, double *g) {
    const double *T = field_time(c, t);
    return T ? vib_switch_T(t, T, x, c->p, tE, g) : -1;
}

/* ------------------------------------------------------------------ watched events */

/* A root-located event: G = sign * (g[idx] - offset) fires when G > 0 (strict) or G >= 0. */
typedef struct {
    int kind;
    int idx;
    double sign, offset;
    int strict;
} watch;

static int fired(const watch *w, double G) { return w->strict ? G > 0.0 : G >= 0.0; }

static int outside(int mode) { return mode == VIB_GROW_SQ || mode == VIB_GROW_SQRT; }

/* Mode entered on leaving the tube or when outside at t = 0. */
static int outside_mode(int adaptor, double s, double dual_switch) {
    if (adaptor == VIB_DUAL && s < dual_switch) return VIB_GROW_SQRT;
    return VIB_GROW_SQ;
}

static int watches_of(int mode, int adaptor, double h, watch *w) {
    int n = 0;
    if (outside(mode)) {
        w[n++] = (watch){HYB_EV_ENTRY, 0, -1.0, 0.0, 1};
        if (adaptor == VIB_DUAL) {
            if (mode == VIB_GROW_SQRT) w[n++] = (watch){HYB_EV_EXPONENT, 1, 1.0, 0.0, 0};
            else w[n++] = (watch){HYB_EV_EXPONENT, 1, -1.0, 0.0, 1};
        }
    } else {
        w[n++] = (watch){HYB_EV_EXIT, 0, 1.0, h, 0};
    }
    return n;
}

/* Everything the search on one step needs. */
typedef struct {
    const r5_solver *s;
    field_ctx *fc;
    double tE;
    double t0, h;        /* the step: t = t0 + theta h */
    const double *x0, *x1;
    long graze_searches;
    int model_error;
} step_probe;

static void probe_g(step_probe *q, double theta, double *g) {
    double x[VIB_NX];
    const double *xp = x;
    double t;
    if (theta <= 0.0) { xp = q->x0; t = q->t0; }
    else if (theta >= 1.0) { xp = q->x1; t = q->t0 + q->h; }
    else { t = q->t0 + theta * q->h; r5_dense(q->s, t, x); }
    if (field_switch(q->fc, t, xp, q->tE, g) != 0) {
        q->model_error = 1;
        g[0] = g[1] = g[2] = NAN;
    }
}

static double probe_G(step_probe *q, const watch *w, double theta) {
    double g[VIB_NSW];
    probe_g(q, theta, g);
    return w->sign * (g[w->idx] - w->offset);
}

/* Illinois (modified regula falsi) on [a, b] with G(a) not fired and G(b) fired;
 * returns the final right end (where the event condition holds). */
static double locate(step_probe *q, const watch *w, double a, double Ga, double b, double Gb,
                     double tol) {
    int side = 0;
    for (int it = 0; it < 200 && (b - a) > tol; ++it) {
        double x;
        double den = Gb - Ga;
        if (it % 4 == 3 || !(den > 0.0) || !isfinite(den)) x = 0.5 * (a + b);
        else x = b - Gb * (b - a) / den;
        /* stay strictly inside and make some progress */
        double m = 0.01 * (b - a);
        if (!(x > a + m)) x = a + m;
        if (!(x < b - m)) x = b - m;
        if (tol > 0.0 && (b - a) < 4.0 * tol) x = 0.5 * (a + b);
        double G = probe_G(q, w, x);
        if (!isfinite(G)) { q->model_error = 1; return b; }
        if (fired(w, G)) {
            b = x; Gb = G;
            if (side == 1) Ga *= 0.5;
            side = 1;
        } else {
            a = x; Ga = G;
            if (side == -1) Gb *= 0.5;
            side = -1;
        }
    }
    return b;
}

/* Golden-section search for the maximum of G on [a, b]; stops early at a point that
 * fires. Returns 1 and *theta_f if one was found. */
static int graze_search(step_probe *q, const watch *w, double a, double b, double *theta_f) {
    const double r = 0.6180339887498949;
    q->graze_searches++;
    double x1 = b - r * (b - a), x2 = a + r * (b - a);
    double G1 = probe_G(q, w, x1), G2 = probe_G(q, w, x2);
    for (int it = 0; it < 60; ++it) {
        if (fired(w, G1)) { *theta_f = x1; return 1; }
        if (fired(w, G2)) { *theta_f = x2; return 1; }
        if (!isfinite(G1) || !isfinite(G2)) return 0;
        if ((b - a) < 1e-9) break;
        if (G1 >= G2) {
            b = x2; x2 = x1; G2 = G1;
            x1 = b - r * (b - a); G1 = probe_G(q, w, x1);
        } else {
            a = x1; x1 = x2; G1 = G2;
            x2 = a + r * (b - a); G2 = probe_G(q, w, x2);
        }
    }
    return 0;
}

/* Earliest firing of w on the step, as theta in (0, 1], or -1 if none. Gs: samples;
 * G_eps, G_1eps: values at theta = EDGE_EPS and 1 - EDGE_EPS (slopes at the ends). */
#define EDGE_EPS 1e-7
static double first_firing(step_probe *q, const watch *w, const double *Gs, double G_eps,
                           double G_1eps, double tol) {
    int jb = -1;
    for (int j = 0; j + 1 < HYB_NSAMPLE; ++j)
        if (!fired(w, Gs[j]) && fired(w, Gs[j + 1])) { jb = j; break; }
    int jlimit = jb < 0 ? HYB_NSAMPLE - 1 : jb; /* grazes only before the first bracket */
    /* a maximum inside the first or the last sub-interval shows in the slope at the
     * step's end: rising at the start but lower at the first sample, or higher at the
     * end than at the last sample but falling there (parabolas through three samples
     * misplace such a peak outside the step) */
    const int L = HYB_NSAMPLE - 1;
    double th_end = -1.0;
    for (int e = 0; e < 2; ++e) {
        double ta = e ? SAMPLE_THETA[L - 1] : 0.0, tc = e ? 1.0 : SAMPLE_THETA[1];
        double Ga = e ? Gs[L - 1] : Gs[0], Gc = e ? Gs[L] : Gs[1];
        if (e && jb >= 0 && jb < L - 1) continue;
        if (!e && jb == 0) continue;
        if (fired(w, Ga) || fired(w, Gc)) continue;
        int peak_inside = e ? (G_1eps > Gc && Gc >= Ga) : (G_eps > Ga && Gc <= Ga);
        if (!peak_inside || !isfinite(G_eps) || !isfinite(G_1eps)) continue;
        double top = fmax(Ga, Gc);
        if (top + fabs(Gc - Ga) < 0.0) continue;
        double tf;
        if (graze_search(q, w, ta, tc, &tf)) {
            double Gf = probe_G(q, w, tf);
            double th = locate(q, w, ta, Ga, tf, Gf, tol);
            if (!e) return th; /* earliest possible */
            th_end = th;       /* latest possible: only if nothing comes before */
        }
    }
    for (int j = 1; j < HYB_NSAMPLE - 1 && j <= jlimit; ++j) {
        double Ga = Gs[j - 1], Gm = Gs[j], Gc = Gs[j + 1];
        if (fired(w, Ga) || fired(w, Gm) || fired(w, Gc)) continue;
        double ta = SAMPLE_THETA[j - 1], tm = SAMPLE_THETA[j], tc = SAMPLE_THETA[j + 1];
        /* parabola through the three samples: its maximum, if it is concave and the
         * vertex lies in [ta, tc] */
        double d1 = (Gm - Ga) / (tm - ta), d2 = (Gc - Gm) / (tc - tm);
        double curv = (d2 - d1) / (tc - ta);
        if (!(curv < 0.0)) continue;
        double tv = 0.5 * (ta + tm) - d1 / (2.0 * curv);
        if (tv < ta || tv > tc) continue;
        double peak = Gm + d1 * (tv - tm) + curv * (tv - ta) * (tv - tm);
        double spread = fmax(fabs(Gm - Ga), fabs(Gm - Gc));
        if (peak + spread < 0.0) continue;
        double tf;
        if (graze_search(q, w, ta, tc, &tf)) {
            double Gf = probe_G(q, w, tf);
            return locate(q, w, ta, Ga, tf, Gf, tol);
        }
    }
    if (jb < 0) return th_end;
    return locate(q, w, SAMPLE_THETA[jb], Gs[jb], SAMPLE_THETA[jb + 1], Gs[jb + 1], tol);
}

/* ------------------------------------------------------------------ the run */

/* Largest step: HYB_HMAX_FRACTION of the shortest time scale among the signals that are
 * switched on (reference period, noise and force periods, gust width). The switching
 * functions depend on t through y_ref and n directly, so the state's error alone does
 * not bound the step: where the loop barely moves (e.g. a resting rod), one step could
 * otherwise span whole periods of |e| and hide crossings from the sampling. */
static double signal_step_limit(const double *p) {
    double T = INFINITY;
    const double two_pi = 6.283185307179586;
    if (p[VIB_P_REF_AMP] != 0.0 && p[VIB_P_REF_FREQ] > 0.0) T = fmin(T, 1.0 / p[VIB_P_REF_FREQ]);
    if (p[VIB_P_F_AMP] != 0.0 && p[VIB_P_F_OMEGA] > 0.0) T = fmin(T, two_pi / p[VIB_P_F_OMEGA]);
    if (p[VIB_P_GUST_AMP] != 0.0 && p[VIB_P_GUST_WIDTH] > 0.0) T = fmin(T, p[VIB_P_GUST_WIDTH]);
    for (int i = 0; i < VIB_NOISE_MAX; ++i) {
        double w = fabs(p[VIB_P_NOISE_OMEGA + i]);
        if (p[VIB_P_NOISE_AMP + i] != 0.0 && w > 0.0) T = fmin(T, two_pi / w);
    }
    return isfinite(T) ? HYB_HMAX_FRACTION * T : 0.0;
}

static void set_msg(hyb_result *r, const char *fmt, double a, double b) {
    snprintf(r->message, sizeof r->message, fmt, a, b);
}

static int map_r5(int st) {
    switch (st) {
    case R5_OK: return HYB_OK;
    case R5_STEP_TOO_SMALL: return HYB_STEP_TOO_SMALL;
    case R5_MAX_STEPS: return HYB_MAX_STEPS;
    case R5_NONFINITE: return HYB_NONFINITE;
    default: return HYB_BAD_INPUT;
    }
}

int hyb_run(const hyb_config *cfg, const double *p, int adaptor, const double *x0, double t_end,
            hyb_observer obs, void *obs_ctx, hyb_result *res) {
    memset(res, 0, sizeof *res);
    res->status = HYB_BAD_INPUT;
    res->t = 0.0;
    for (int i = 0; i < VIB_NX; ++i) res->x[i] = x0[i];
    if (adaptor < 0 || adaptor >= VIB_NADAPTORS) {
        set_msg(res, "unknown adaptor code", 0, 0);
        return res->status;
    }
    if (!(t_end > 0.0) || !isfinite(t_end)) {
        set_msg(res, "t_end must be finite and > 0", 0, 0);
        return res->status;
    }
    if (!(cfg->hysteresis >= 0.0) || !isfinite(cfg->hysteresis)) {
        set_msg(res, "hysteresis must be finite and >= 0", 0, 0);
        return res->status;
    }
    const double h_hyst = cfg->hysteresis;
    const double ds = p[VIB_P_DUAL_SWITCH], td = p[VIB_P_T_D];

    r5_options opt;
    r5_default_options(&opt, VIB_NX);
    opt.rtol = cfg->rtol;
    for (int i = 0; i < VIB_NX; ++i) opt.atol[i] = cfg->atol;
    opt.max_steps = cfg->max_steps;
    opt.h_init = cfg->h_init;
    opt.h_max = signal_step_limit(p);

    /* initial mode (docs/hybrid.md) */
    double g[VIB_NSW];
    double tE = 0.0;
    if (vib_switch(0.0, x0, p, 0.0, g) != 0 || !isfinite(g[0]) || !isfinite(g[1])) {
        res->status = HYB_MODEL_ERROR;
        set_msg(res, "switching functions not finite at t = 0", 0, 0);
        return res->status;
    }
    int mode;
    if (g[0] < 0.0) {
        mode = VIB_HOLD;
        if (times_push(&res->entries, 0.0)) goto nomem;
        res->n_entry++;
    } else {
        mode = outside_mode(adaptor, g[0], ds);
    }
    res->mode = mode;

    field_ctx fc;
    field_init(&fc, p, mode);
    r5_solver *s = malloc(sizeof *s);
    if (!s) goto nomem;
    if (r5_init(s, VIB_NX, field_rhs, field_jac, &fc, &opt, 0.0, x0) != R5_OK) {
        free(s);
        res->status = HYB_BAD_INPUT;
        set_msg(res, "invalid tolerances, or the vector field is not finite at t = 0", 0, 0);
        return res->status;
    }

    if (obs) {
        hyb_view v = {HYB_OBS_START, 0.0, 0.0, mode, x0, x0, HYB_EV_NONE, mode, p, s};
        int rc = obs(obs_ctx, &v);
        if (rc) {
            res->status = rc < 0 ? HYB_NO_MEMORY : HYB_OBSERVER_STOP;
            set_msg(res, "stopped by the observer at t = %.17g", 0.0, 0);
            free(s);
            return res->status;
        }
    }

    double g_start[VIB_NSW];
    memcpy(g_start, g, sizeof g);
    long n_events = 0;
    int status = HYB_OK;
    watch w[2];
    double x_prev[VIB_NX];

    while (s->t < t_end) {
        int dwell_watch = (mode == VIB_HOLD && adaptor != VIB_MONOTONE);
        double t_dwell = tE + td;
        double t_stop = t_end;
        if (dwell_watch && t_dwell < t_stop) t_stop = t_dwell;
        int ev = HYB_EV_NONE;
        double t_ev = s->t;
        memcpy(x_prev, s->y, sizeof x_prev);
        double t0 = s->t;
        double g_end[VIB_NSW];
        int have_g_end = 0;
        /* A watched condition that already holds where we stand fires at once, as a
         * zero-length substep. This happens right after an event: the event time is
         * located on the dense output, whose error (of the order of the local error
         * tolerance) can put the recomputed state at the event on the other side of a
         * nearby threshold (e.g. past s = h just after an entry). Firing here keeps the
         * mode consistent with the state, so no crossing is ever lost; it cannot loop,
         * because each event leads to a mode whose conditions exclude the state's. */
        int nw0 = watches_of(mode, adaptor, h_hyst, w);
        for (int k = 0; k < nw0; ++k)
            if (fired(&w[k], w[k].sign * (g_start[w[k].idx] - w[k].offset))) {
                ev = w[k].kind;
                break;
            }
        if (ev == HYB_EV_NONE && dwell_watch && s->t >= t_dwell) {
            /* the dwell ends where we stand (t_d below the time resolution) */
            ev = HYB_EV_DWELL;
        }
        if (ev != HYB_EV_NONE) {
            res->n_immediate++;
        } else {
            int rc = r5_step(s, t_stop);
            if (rc != R5_OK) {
                status = map_r5(rc);
                break;
            }
            t0 = s->t_prev;
            memcpy(x_prev, s->y_prev, sizeof x_prev);
            /* sample the watched switching functions on the step */
            step_probe q = {s, &fc, tE, s->t_prev, s->t - s->t_prev, s->y_prev, s->y, 0, 0};
            double gs[HYB_NSAMPLE][VIB_NSW];
            memcpy(gs[0], g_start, sizeof g_start);
            int nw = watches_of(mode, adaptor, h_hyst, w);
            /* first the collocation nodes and the end (the points the step's accuracy
             * refers to); the midpoints only where a watched function comes within its
             * own variation over the step of firing */
            for (int j = 2; j < HYB_NSAMPLE; j += 2) probe_g(&q, SAMPLE_THETA[j], gs[j]);
            int near = 0;
            for (int k = 0; k < nw && !near; ++k) {
                double lo = INFINITY, hi = -INFINITY;
                for (int j = 0; j < HYB_NSAMPLE; j += 2) {
                    double G = w[k].sign * (gs[j][w[k].idx] - w[k].offset);
                    lo = fmin(lo, G);
                    hi = fmax(hi, G);
                }
                if (!(hi + (hi - lo) < 0.0)) near = 1;
            }
            if (near) {
                for (int j = 1; j < HYB_NSAMPLE; j += 2) probe_g(&q, SAMPLE_THETA[j], gs[j]);
            }
            double best = 2.0;
            int best_kind = HYB_EV_NONE, best_k = -1;
            double tol = HYB_TTOL_REL * fmax(1.0, fabs(s->t));
            tol = fmax(tol, 4.0 * DBL_EPSILON * fabs(s->t));
            double ttol = q.h > 0.0 ? tol / q.h : 1.0;
            double g_eps[VIB_NSW], g_1eps[VIB_NSW];
            if (near) {
                probe_g(&q, EDGE_EPS, g_eps);
                probe_g(&q, 1.0 - EDGE_EPS, g_1eps);
            }
            for (int k = 0; k < nw && near; ++k) {
                double Gs[HYB_NSAMPLE];
                for (int j = 0; j < HYB_NSAMPLE; ++j)
                    Gs[j] = w[k].sign * (gs[j][w[k].idx] - w[k].offset);
                double th = first_firing(&q, &w[k], Gs,
                                         w[k].sign * (g_eps[w[k].idx] - w[k].offset),
                                         w[k].sign * (g_1eps[w[k].idx] - w[k].offset), ttol);
                if (th >= 0.0 && th < best) { best = th; best_kind = w[k].kind; best_k = k; }
            }
            res->n_graze_search += q.graze_searches;
            if (q.model_error) {
                status = HYB_MODEL_ERROR;
                break;
            }
            if (best_kind == HYB_EV_NONE && isfinite(gs[HYB_NSAMPLE - 1][0]) &&
                isfinite(gs[HYB_NSAMPLE - 1][1])) {
                memcpy(g_end, gs[HYB_NSAMPLE - 1], sizeof g_end);
                have_g_end = 1;
            }
            if (best_kind != HYB_EV_NONE) {
                ev = best_kind;
                t_ev = best >= 1.0 ? s->t : s->t_prev + best * q.h;
                if (t_ev < s->t) {
                    /* slope of the event function on the dense output at the root */
                    const watch *we = &w[best_k];
                    double dth = fmin(1e-6, best);
                    double dGdt = dth > 0.0 && q.h > 0.0
                        ? (probe_G(&q, we, best) - probe_G(&q, we, best - dth)) / (dth * q.h) : 0.0;
                    double t_cap = s->t;
                    res->n_redo++;
                    if (!r5_redo(s, t_ev)) res->n_redo_fallback++;
                    if (s->status != R5_OK) { status = map_r5(s->status); break; }
                    /* The recomputed state differs from the dense output by the latter's
                     * error; if the event condition does not yet hold there, the crossing
                     * of the accurate solution is a little later: move the event there
                     * (a few secant corrections), so that the new mode does not start on
                     * the wrong side and fire back at once. */
                    for (int it = 0; it < 3 && dGdt > 0.0 && isfinite(dGdt); ++it) {
                        double gr[VIB_NSW];
                        if (field_switch(&fc, s->t, s->y, tE, gr) != 0) break;
                        double G = we->sign * (gr[we->idx] - we->offset);
                        if (!isfinite(G) || fired(we, G)) break;
                        double dt = 1.5 * (-G) / dGdt;
                        dt = fmax(dt, 4.0 * DBL_EPSILON * fmax(1.0, fabs(s->t)));
                        double t_new = s->t + dt;
                        if (!(t_new < t_cap)) break;
                        res->n_redo++;
                        if (!r5_redo(s, t_new)) res->n_redo_fallback++;
                        if (s->status != R5_OK) break;
                        t_ev = t_new;
                    }
                    if (s->status != R5_OK) { status = map_r5(s->status); break; }
                }
            } else if (dwell_watch && s->hit_stop && t_stop == t_dwell) {
                ev = HYB_EV_DWELL;
                t_ev = s->t;
            }
        }
        /* switching functions at the new point, and the mode after it */
        if (have_g_end) {
            memcpy(g, g_end, sizeof g);
        } else if (field_switch(&fc, s->t, s->y, tE, g) != 0 || !isfinite(g[0]) || !isfinite(g[1])) {
            status = HYB_MODEL_ERROR;
            break;
        }
        int new_mode = mode;
        switch (ev) {
        case HYB_EV_ENTRY: new_mode = VIB_HOLD; break;
        case HYB_EV_EXIT: new_mode = outside_mode(adaptor, g[0], ds); break;
        case HYB_EV_DWELL: new_mode = VIB_DECAY; break;
        case HYB_EV_EXPONENT: new_mode = (mode == VIB_GROW_SQRT) ? VIB_GROW_SQ : VIB_GROW_SQRT; break;
        default: break;
        }
        /* report the (sub)step */
        if (obs) {
            hyb_view v = {HYB_OBS_STEP, t0, s->t, mode, x_prev, s->y, ev, new_mode, p, s};
            int rc = obs(obs_ctx, &v);
            if (rc) { status = rc < 0 ? HYB_NO_MEMORY : HYB_OBSERVER_STOP; break; }
        }
        if (!(fabs(s->y[2]) <= cfg->k_max)) {
            status = HYB_K_MAX;
            break;
        }
        if (ev != HYB_EV_NONE) {
            hyb_times *list = NULL;
            switch (ev) {
            case HYB_EV_ENTRY: tE = t_ev; list = &res->entries; res->n_entry++; break;
            case HYB_EV_EXIT: list = &res->exits; res->n_exit++; break;
            case HYB_EV_DWELL: list = &res->decay_starts; res->n_dwell++; break;
            default: list = &res->exponent_switches; res->n_exponent++; break;
            }
            if (times_push(list, t_ev)) { status = HYB_NO_MEMORY; break; }
            if (++n_events > cfg->max_events) {
                status = HYB_MAX_EVENTS;
                break;
            }
            mode = new_mode;
            fc.mode = mode;
            if (r5_reset(s) != R5_OK) { status = map_r5(s->status); break; }
            /* the new mode's field can be much stiffer than the old one (e.g. the
             * square-root law just outside the tube): bound the kept proposal by the
             * starting-step estimate from the new field */
            {
                double h0 = r5_initial_step(s, t_end - s->t);
                if (h0 > 0.0 && h0 < s->h) s->h = h0;
            }
            /* the dwell clock may have restarted */
            if (field_switch(&fc, s->t, s->y, tE, g) != 0) { status = HYB_MODEL_ERROR; break; }
        }
        memcpy(g_start, g, sizeof g);
    }

    res->status = status;
    res->t = s->t;
    for (int i = 0; i < VIB_NX; ++i) res->x[i] = s->y[i];
    res->mode = mode;
    res->st = s->st;
    switch (status) {
    case HYB_OK: set_msg(res, "ok", 0, 0); break;
    case HYB_STEP_TOO_SMALL:
        set_msg(res, "step size %.3g fell below the floor at t = %.17g", s->h, s->t); break;
    case HYB_MAX_STEPS:
        set_msg(res, "more than max_steps = %.0f step attempts, at t = %.17g",
                (double)cfg->max_steps, s->t); break;
    case HYB_NONFINITE:
        set_msg(res, "state or vector field not finite after t = %.17g", s->t, 0); break;
    case HYB_K_MAX:
        set_msg(res, "gain k = %.6g exceeded k_max = %.6g", s->y[2], cfg->k_max);
        snprintf(res->message + strlen(res->message), sizeof res->message - strlen(res->message),
                 " at t = %.17g", s->t);
        break;
    case HYB_MAX_EVENTS:
        set_msg(res, "more than max_events = %.0f events, at t = %.17g", (double)cfg->max_events, s->t);
        break;
    case HYB_OBSERVER_STOP: set_msg(res, "stopped by the observer at t = %.17g", s->t, 0); break;
    case HYB_NO_MEMORY: set_msg(res, "out of memory at t = %.17g", s->t, 0); break;
    case HYB_MODEL_ERROR: set_msg(res, "generated model function failed at t = %.17g", s->t, 0); break;
    default: set_msg(res, "failed at t = %.17g", s->t, 0); break;
    }
    free(s);
    return res->status;

nomem:
    res->status = HYB_NO_MEMORY;
    set_msg(res, "out of memory", 0, 0);
    return res->status;
}
