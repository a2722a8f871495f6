/* The hybrid automaton's runtime; see hybrid.h for the phases and automaton.h for the
 * tables it interprets. */
#include "hybrid.h"

_Static_assert(VIB_NX <= R5_NMAX, "the closed loop's state (VIB_NX) exceeds the integrator's limit R5_NMAX");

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

const char *const HYB_COUNTER_NAMES[HYB_NCOUNTERS] = {
    [HYB_C_REDO] = "event_redos",
    [HYB_C_REDO_FALLBACK] = "event_redo_fallbacks",
    [HYB_C_GRAZE_SEARCH] = "graze_searches",
    [HYB_C_IMMEDIATE] = "immediate_events",
    [HYB_C_SIDE_FLIP] = "side_flips",
};

static const char *const STATUS_NAMES[HYB_NSTATUS] = {
    [HYB_OK] = "ok",
    [HYB_STEP_TOO_SMALL] = "step_too_small",
    [HYB_MAX_STEPS] = "max_steps",
    [HYB_NONFINITE] = "nonfinite",
    [HYB_BAD_INPUT] = "bad_input",
    [HYB_K_MAX] = "k_max",
    [HYB_MAX_EVENTS] = "max_events",
    [HYB_OBSERVER_STOP] = "observer_stop",
    [HYB_NO_MEMORY] = "no_memory",
    [HYB_MODEL_ERROR] = "model_error",
    [HYB_INTERRUPTED] = "interrupted",
};

const char *hyb_status_name(int status) {
    return (status >= 0 && status < HYB_NSTATUS) ? STATUS_NAMES[status] : "unknown";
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

static int modelog_push(hyb_modelog *l, double t, int mode) {
    if (l->n == l->cap) {
        long cap = l->cap ? 2 * l->cap : 16;
        double *p = realloc(l->t, sizeof(double) * (size_t)cap);
        if (!p) return 1;
        l->t = p;
        int *m = realloc(l->mode, sizeof(int) * (size_t)cap);
        if (!m) return 1;
        l->mode = m;
        l->cap = cap;
    }
    l->t[l->n] = t;
    l->mode[l->n++] = mode;
    return 0;
}

void hyb_result_free(hyb_result *r) {
    for (int e = 0; e <= VIB_NEVENTS; ++e) {
        free(r->times[e].t);
        r->times[e] = (hyb_times){0};
    }
    free(r->modes.t);
    free(r->modes.mode);
    r->modes = (hyb_modelog){0};
}

/* ------------------------------------------------------------------ vector field */

/* The time signals depend on t only; Radau evaluates f repeatedly at the same stage
 * times (Newton iterations, error estimate), so the last few are cached by exact t.
 * A cached vector is the one vib_time returns: results are unchanged bit for bit. */
typedef struct {
    const double *p;
    int chart;           /* index into VIB_CHARTS: the coordinates of x */
    double sigma;        /* the chart's side (+1/-1; 1 for an unsided chart) */
    int mode;
    double rtol;         /* the run's, for the rate floors */
    double tc[HYB_FIELD_TCACHE];
    double Tc[HYB_FIELD_TCACHE][VIB_NT];
    int next;
} field_ctx;

static void field_init(field_ctx *c, const double *p, int chart, int mode) {
    c->p = p;
    c->chart = chart;
    c->sigma = 1.0;
    c->mode = mode;
    for (int i = 0; i < HYB_FIELD_TCACHE; ++i) c->tc[i] = NAN; /* matches no t */
    c->next = 0;
}

static const double *field_time(field_ctx *c, double t) {
    for (int i = 0; i < HYB_FIELD_TCACHE; ++i)
        if (c->tc[i] == t) return c->Tc[i];
    const int i = c->next;
    c->next = (i + 1) % HYB_FIELD_TCACHE;
    if (vib_time(t, c->p, c->Tc[i]) != 0) { c->tc[i] = NAN; return NULL; }
    c->tc[i] = t;
    return c->Tc[i];
}

static int field_rhs(void *ctx, double t, const double *x, double *f) {
    field_ctx *c = ctx;
    const double *T = field_time(c, t);
    return T ? vib_rhs_T(c->chart, c->mode, T, x, c->p, c->sigma, f) : -1;
}

static int field_jac(void *ctx, double t, const double *x, double *J) {
    field_ctx *c = ctx;
    const double *T = field_time(c, t);
    return T ? vib_jac_T(c->chart, c->mode, T, x, c->p, c->sigma, J) : -1;
}

/* The error norm's floors at (t, x) in the current chart and mode (r5_floor): none (-2)
 * unless the mode's law oscillates about a sliding offset in a chart with s'. */
static int field_floor(void *ctx, double t, const double *x, double *w) {
    field_ctx *c = ctx;
    const double *T = field_time(c, t);
    const double run[3] = {c->rtol, t, r5_step_floor(t)};
    return T ? vib_floor_T(c->chart, c->mode, T, x, c->p, c->sigma, run, w) : -1;
}

/* floor_for_field: the solver takes the floors only where the field's chart and mode
 * have them (and the run option allows them), so that the other fields' steps do not
 * call field_floor at all. */
static r5_floor floor_for_field(const field_ctx *c, const hyb_config *cfg) {
    return cfg->floors && vib_has_floor(c->chart, c->mode) ? field_floor : NULL;
}

/* Switching functions at (t, x) with the clocks, from the cached time signals. */
static int field_switch(field_ctx *c, double t, const double *x, const double *clk, double *g) {
    const double *T = field_time(c, t);
    return T ? vib_switch_T(c->chart, t, T, x, c->p, clk, c->sigma, g) : -1;
}

/* The physical state of the chart's x at t. */
static int field_phys(field_ctx *c, double t, const double *x, double *xp) {
    const double *T = field_time(c, t);
    return T ? vib_phys_T(c->chart, T, x, c->p, c->sigma, xp) : -1;
}

/* The chart's coordinates (side sigma) of a physical state xp at t. */
static int field_chart(field_ctx *c, double t, const double *xp, double sigma, double *x) {
    const double *T = field_time(c, t);
    return T ? vib_chart_T(c->chart, T, xp, c->p, sigma, x) : -1;
}

/* The chart's side function at (t, x) for the side sigma. */
static int field_side(field_ctx *c, double t, const double *x, double sigma, double *side) {
    const double *T = field_time(c, t);
    return T ? vib_side_T(c->chart, T, x, c->p, sigma, side) : -1;
}

void hyb_dense(const hyb_view *v, double t, double *x) {
    if (t >= v->t1) { memcpy(x, v->x1, sizeof(double) * VIB_NX); return; }
    if (t <= v->t0) { memcpy(x, v->x0, sizeof(double) * VIB_NX); return; }
    double xc[VIB_NX];
    r5_dense(v->solver, t, xc);
    if (field_phys(v->field, t, xc, x) != 0)
        for (int i = 0; i < VIB_NX; ++i) x[i] = NAN;
}

int hyb_outputs(const hyb_view *v, int mode, double t, const double *x, double *y) {
    const double *T = field_time(v->field, t);
    return T ? vib_out_T(mode, T, x, v->p, y) : -1;
}

double hyb_node_time(const hyb_view *v, int i) {
    const r5_solver *s = v->solver;
    /* the substep is the solver's step when it starts at t_prev and the step's length
     * h_dense ends it (to rounding); a step that r5_redo could not recompute keeps the
     * original step's longer polynomial, whose stage times lie beyond t1 */
    const double end = s->t_prev + s->h_dense;
    if (v->t0 == s->t_prev && v->t1 == s->t && fabs(end - v->t1) <= 4.0 * DBL_EPSILON * fabs(v->t1))
        return s->t_prev + s->tab.c[i] * s->h_dense;
    return v->t0 + s->tab.c[i] * (v->t1 - v->t0);
}

static int all_finite_x(const double *x) {
    for (int i = 0; i < VIB_NX; ++i)
        if (!isfinite(x[i])) return 0;
    return 1;
}

static int all_finite(const double *g) {
    for (int i = 0; i < VIB_NSW; ++i)
        if (!isfinite(g[i])) return 0;
    return 1;
}

/* ------------------------------------------------------------------ conditions */

/* The signed value G of a condition; it holds when G > 0 (strict) or G >= 0. */
static double cond_G(const hyb_cond *c, const double *g, double h) {
    return c->sign * (g[c->g] - (c->hysteresis ? h : 0.0));
}

static int holds(const hyb_cond *c, double G) { return c->strict ? G > 0.0 : G >= 0.0; }

/* The first alternative of a selection rule that holds at g (-1 if none). */
static int choose(const hyb_choice *ch, int n, const double *g, double h) {
    for (int i = 0; i < n; ++i)
        if (!ch[i].has_when || holds(&ch[i].when, cond_G(&ch[i].when, g, h))) return i;
    return -1;
}

/* ------------------------------------------------------------------ one step's probe */

/* Everything the search on one step needs. */
typedef struct {
    const r5_solver *s;
    field_ctx *fc;
    const double *clk;
    double hyst;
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
    if (field_switch(q->fc, t, xp, q->clk, g) != 0) {
        q->model_error = 1;
        for (int i = 0; i < VIB_NSW; ++i) g[i] = NAN;
    }
}

static double probe_G(step_probe *q, const hyb_watch *w, double theta) {
    double g[VIB_NSW];
    probe_g(q, theta, g);
    return cond_G(&w->cond, g, q->hyst);
}

/* Illinois (modified regula falsi) on [a, b] with G(a) not holding and G(b) holding;
 * returns the final right end (where the condition holds). */
static double locate(step_probe *q, const hyb_watch *w, double a, double Ga, double b, double Gb,
                     double tol) {
    int side = 0;
    for (int it = 0; it < HYB_LOCATE_MAXIT && (b - a) > tol; ++it) {
        double x;
        double den = Gb - Ga;
        if (it % HYB_LOCATE_BISECT == HYB_LOCATE_BISECT - 1 || !(den > 0.0) || !isfinite(den))
            x = 0.5 * (a + b);
        else x = b - Gb * (b - a) / den;
        /* stay strictly inside and make some progress */
        double m = HYB_LOCATE_MARGIN * (b - a);
        if (!(x > a + m)) x = a + m;
        if (!(x < b - m)) x = b - m;
        if (tol > 0.0 && (b - a) < 4.0 * tol) x = 0.5 * (a + b);
        double G = probe_G(q, w, x);
        if (!isfinite(G)) { q->model_error = 1; return b; }
        if (holds(&w->cond, G)) {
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

/* Golden-section search for the maximum of G on [a, b]; stops early at a point where
 * the condition holds. Returns 1 and *theta_f if one was found. */
static int graze_search(step_probe *q, const hyb_watch *w, double a, double b, double *theta_f) {
    const double r = 0.6180339887498949;
    q->graze_searches++;
    double x1 = b - r * (b - a), x2 = a + r * (b - a);
    double G1 = probe_G(q, w, x1), G2 = probe_G(q, w, x2);
    for (int it = 0; it < HYB_GRAZE_MAXIT; ++it) {
        if (holds(&w->cond, G1)) { *theta_f = x1; return 1; }
        if (holds(&w->cond, G2)) { *theta_f = x2; return 1; }
        if (!isfinite(G1) || !isfinite(G2)) return 0;
        if ((b - a) < HYB_GRAZE_TOL) break;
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

/* first_firing: earliest firing of w on the step, as theta in (0, 1], or -1 if none.
 * Gs: the samples; G_eps, G_1eps: values at theta = HYB_EDGE_EPS and 1 - HYB_EDGE_EPS. */
static double first_firing(step_probe *q, const hyb_watch *w, const double *Gs, double G_eps,
                           double G_1eps, double tol) {
    const hyb_cond *c = &w->cond;
    int jb = -1;
    for (int j = 0; j + 1 < HYB_NSAMPLE; ++j)
        if (!holds(c, Gs[j]) && holds(c, Gs[j + 1])) { jb = j; break; }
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
        if (holds(c, Ga) || holds(c, Gc)) continue;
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
        if (holds(c, Ga) || holds(c, Gm) || holds(c, Gc)) continue;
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

/* Everything one run carries from phase to phase. */
typedef struct {
    const hyb_config *cfg;
    const double *p;
    const hyb_automaton *A;
    int chart;              /* the coordinates integrated in */
    double t_end;
    hyb_observer obs;
    void *obs_ctx;
    hyb_result *res;
    r5_solver *s;
    field_ctx fc;
    int mode;
    double clk[VIB_NCLOCKS];
    double g[VIB_NSW];      /* switching functions where we stand */
    long n_events;          /* events counted against max_events */
} run;

/* What one pass of the loop found. */
typedef struct {
    int event;              /* code, 0: none */
    double t;               /* event time */
    double t0;              /* start of the substep */
    double x0[VIB_NX];      /* state there */
    double g_end[VIB_NSW];  /* switching functions at the step's end, if have_g_end */
    int have_g_end;
} pass;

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

static int record_event(hyb_result *res, int ev, double t) {
    res->n_event[ev]++;
    return times_push(&res->times[ev], t);
}

static const hyb_mode_spec *spec(const run *R) { return &R->A->mode[R->mode]; }

/* The earliest timer of the current mode (its index, or -1) and its firing time. */
static int next_timer(const run *R, double *t_fire) {
    const hyb_mode_spec *m = spec(R);
    int best = -1;
    for (int i = 0; i < m->n_timer; ++i) {
        double t = R->clk[m->timer[i].clock] + R->p[m->timer[i].delay];
        if (best < 0 || t < *t_fire) { best = i; *t_fire = t; }
    }
    return best;
}

/* The chart's coordinates of the physical start state x0; a sided chart takes the side
 * with the larger side function (the nearer tube boundary; +1 on a tie). */
static int start_chart(run *R, const double *x0, double *xc) {
    double alt[VIB_NX], side_p, side_m;
    R->fc.sigma = 1.0;
    if (field_chart(&R->fc, 0.0, x0, 1.0, xc) != 0) return -1;
    if (!VIB_CHARTS[R->fc.chart].sided) return 0;
    if (field_chart(&R->fc, 0.0, x0, -1.0, alt) != 0 || field_side(&R->fc, 0.0, xc, 1.0, &side_p) != 0 ||
        field_side(&R->fc, 0.0, alt, -1.0, &side_m) != 0)
        return -1;
    if (side_m > side_p) {
        R->fc.sigma = -1.0;
        memcpy(xc, alt, sizeof alt);
    }
    return 0;
}

/* run_start: validate, choose the initial mode, start the solver and the observer.
 * Returns HYB_OK or the status to stop with (res->message set). */
static int run_start(run *R, const double *x0, const r5_options *opt) {
    hyb_result *res = R->res;
    for (int i = 0; i < VIB_NCLOCKS; ++i) R->clk[i] = 0.0;
    field_init(&R->fc, R->p, R->chart, 0);
    R->fc.rtol = R->cfg->rtol;
    double xc[VIB_NX];
    if (start_chart(R, x0, xc) != 0 || field_switch(&R->fc, 0.0, xc, R->clk, R->g) != 0 ||
        !all_finite(R->g)) {
        set_msg(res, "switching functions not finite at t = 0", 0, 0);
        return HYB_MODEL_ERROR;
    }
    int i = choose(R->A->initial, R->A->n_initial, R->g, R->cfg->hysteresis);
    if (i < 0) { set_msg(res, "no initial mode applies", 0, 0); return HYB_MODEL_ERROR; }
    R->mode = R->A->initial[i].mode;
    res->mode = R->mode;
    if (R->A->initial[i].event && record_event(res, R->A->initial[i].event, 0.0)) goto nomem;
    if (modelog_push(&res->modes, 0.0, R->mode)) goto nomem;
    R->fc.mode = R->mode;
    R->s = malloc(sizeof *R->s);
    if (!R->s) goto nomem;
    if (!all_finite_x(xc)) {
        set_msg(res, "the start state is not finite in the integrator's coordinates (initial values "
                     "or parameters beyond double range)", 0, 0);
        return HYB_BAD_INPUT;
    }
    if (r5_init(R->s, VIB_NX, field_rhs, field_jac, &R->fc, opt, 0.0, xc) != R5_OK) {
        /* the callers validate the options: what is left is the field at the start */
        set_msg(res, "the vector field is not finite at t = 0 (the initial values or the parameters "
                     "give NaN or inf in the plant's equations or the controller)", 0, 0);
        return HYB_BAD_INPUT;
    }
    R->s->floor = floor_for_field(&R->fc, R->cfg);
    if (R->obs) {
        hyb_view v = {.kind = HYB_OBS_START, .t0 = 0.0, .t1 = 0.0, .mode = R->mode, .x0 = x0,
                      .x1 = x0, .event = 0, .new_mode = R->mode, .p = R->p, .solver = R->s,
                      .field = &R->fc};
        int rc = R->obs(R->obs_ctx, &v);
        if (rc) {
            set_msg(res, "stopped by the observer at t = %.17g", 0.0, 0);
            return rc < 0 ? HYB_NO_MEMORY : HYB_OBSERVER_STOP;
        }
    }
    return HYB_OK;
nomem:
    set_msg(res, "out of memory", 0, 0);
    return HYB_NO_MEMORY;
}

/* watched: whether the run watches w (its event not switched off by a run option). */
static int watched(const run *R, const hyb_watch *w) {
    return !(R->cfg->events_off & (1u << w->event));
}

/* immediate_event: the event that fires where we stand (0: none): a watched condition
 * that already holds (right after an event, the state recomputed at the event can lie
 * across a nearby threshold; firing keeps the mode consistent with the state, and it
 * cannot loop because each new mode's conditions exclude the state that led to it), or
 * a timer already expired or due within the event time tolerance (a dwell t_d below it). */
static int immediate_event(const run *R, int timer, double t_timer) {
    const hyb_mode_spec *m = spec(R);
    for (int k = 0; k < m->n_watch; ++k)
        if (watched(R, &m->watch[k]) && holds(&m->watch[k].cond, cond_G(&m->watch[k].cond, R->g, R->cfg->hysteresis)))
            return m->watch[k].event;
    /* due within the event time tolerance: a step that short may not even be representable
     * by the method (t_d = 1e-300 s after t_E = 0) */
    if (timer >= 0 && R->s->t >= t_timer - HYB_TTOL_REL * fmax(1.0, fabs(t_timer)))
        return m->timer[timer].event;
    return 0;
}

/* sample_step: the switching functions at the samples of the step just taken (gs[0] is
 * the start); returns whether any watch comes near firing (then all samples are set). */
static int sample_step(const run *R, step_probe *q, double gs[HYB_NSAMPLE][VIB_NSW]) {
    const hyb_mode_spec *m = spec(R);
    memcpy(gs[0], R->g, sizeof R->g);
    /* first the collocation nodes and the end (the points the step's accuracy refers
     * to); the midpoints only where a watched function comes within its own variation
     * over the step of firing */
    for (int j = 2; j < HYB_NSAMPLE; j += 2) probe_g(q, SAMPLE_THETA[j], gs[j]);
    int near = 0;
    for (int k = 0; k < m->n_watch && !near; ++k) {
        if (!watched(R, &m->watch[k])) continue;
        double lo = INFINITY, hi = -INFINITY;
        for (int j = 0; j < HYB_NSAMPLE; j += 2) {
            double G = cond_G(&m->watch[k].cond, gs[j], q->hyst);
            lo = fmin(lo, G);
            hi = fmax(hi, G);
        }
        if (!(hi + (hi - lo) < 0.0)) near = 1;
    }
    if (near)
        for (int j = 1; j < HYB_NSAMPLE; j += 2) probe_g(q, SAMPLE_THETA[j], gs[j]);
    return near;
}

/* earliest_watch: the watch that fires first on the step (-1: none) and its theta. */
static int earliest_watch(const run *R, step_probe *q, double gs[HYB_NSAMPLE][VIB_NSW],
                          double *theta) {
    const hyb_mode_spec *m = spec(R);
    const r5_solver *s = R->s;
    double tol = HYB_TTOL_REL * fmax(1.0, fabs(s->t));
    tol = fmax(tol, 4.0 * DBL_EPSILON * fabs(s->t));
    const double ttol = q->h > 0.0 ? tol / q->h : 1.0;
    double g_eps[VIB_NSW], g_1eps[VIB_NSW];
    probe_g(q, HYB_EDGE_EPS, g_eps);
    probe_g(q, 1.0 - HYB_EDGE_EPS, g_1eps);
    double best = 2.0;
    int best_k = -1;
    for (int k = 0; k < m->n_watch; ++k) {
        if (!watched(R, &m->watch[k])) continue;
        const hyb_cond *c = &m->watch[k].cond;
        double Gs[HYB_NSAMPLE];
        for (int j = 0; j < HYB_NSAMPLE; ++j) Gs[j] = cond_G(c, gs[j], q->hyst);
        double th = first_firing(q, &m->watch[k], Gs, cond_G(c, g_eps, q->hyst),
                                 cond_G(c, g_1eps, q->hyst), ttol);
        if (th >= 0.0 && th < best) { best = th; best_k = k; }
    }
    *theta = best;
    return best_k;
}

/* relocate: recompute the step to the event at theta (watch w), then, while the
 * condition does not hold in the recomputed state, move the event later by secant
 * corrections. Returns HYB_OK or a status; *t_ev is the event time. */
static int relocate(run *R, step_probe *q, const hyb_watch *w, double theta, double *t_ev) {
    r5_solver *s = R->s;
    hyb_result *res = R->res;
    /* slope of the event function on the dense output at the root */
    double dth = fmin(1e-6, theta);
    double dGdt = dth > 0.0 && q->h > 0.0
        ? (probe_G(q, w, theta) - probe_G(q, w, theta - dth)) / (dth * q->h) : 0.0;
    double t_cap = s->t;
    res->counter[HYB_C_REDO]++;
    if (!r5_redo(s, *t_ev)) res->counter[HYB_C_REDO_FALLBACK]++;
    if (s->status != R5_OK) return map_r5(s->status);
    for (int it = 0; it < HYB_CORRECT_MAXIT && dGdt > 0.0 && isfinite(dGdt); ++it) {
        double gr[VIB_NSW];
        if (field_switch(&R->fc, s->t, s->y, R->clk, gr) != 0) break;
        double G = cond_G(&w->cond, gr, q->hyst);
        if (!isfinite(G) || holds(&w->cond, G)) break;
        double dt = HYB_CORRECT_OVERSHOOT * (-G) / dGdt;
        dt = fmax(dt, 4.0 * DBL_EPSILON * fmax(1.0, fabs(s->t)));
        double t_new = s->t + dt;
        if (!(t_new < t_cap)) break;
        res->counter[HYB_C_REDO]++;
        if (!r5_redo(s, t_new)) res->counter[HYB_C_REDO_FALLBACK]++;
        if (s->status != R5_OK) break;
        *t_ev = t_new;
    }
    return s->status != R5_OK ? map_r5(s->status) : HYB_OK;
}

/* step_end_check: the event of the first of the mode's step-end checks that holds at the
 * step's end (0: none; -1: the check function failed). */
static int step_end_check(run *R, const hyb_mode_spec *m) {
    int n = 0;
    for (int k = 0; k < m->n_check; ++k) n += watched(R, &m->check[k]);
    if (!n) return 0;
    const r5_solver *s = R->s;
    const double *T = field_time(&R->fc, s->t);
    double g[VIB_NSW];
    if (!T || vib_check_T(R->fc.chart, s->t, T, s->y, R->p, R->clk, R->fc.sigma, g) != 0) return -1;
    for (int k = 0; k < m->n_check; ++k)
        if (watched(R, &m->check[k]) && holds(&m->check[k].cond, cond_G(&m->check[k].cond, g, R->cfg->hysteresis)))
            return m->check[k].event;
    return 0;
}

/* take_step: one step to at most t_stop, then the event on it, if any, located and the
 * step cut there; a step that ends on its timer's time fires the timer. */
static int take_step(run *R, double t_stop, int timer, double t_timer, pass *P) {
    r5_solver *s = R->s;
    const hyb_mode_spec *m = spec(R);
    int rc = r5_step(s, t_stop);
    if (rc != R5_OK) return map_r5(rc);
    P->t0 = s->t_prev;
    memcpy(P->x0, s->y_prev, sizeof P->x0);
    step_probe q = {.s = s, .fc = &R->fc, .clk = R->clk, .hyst = R->cfg->hysteresis,
                    .t0 = s->t_prev, .h = s->t - s->t_prev, .x0 = s->y_prev, .x1 = s->y};
    double gs[HYB_NSAMPLE][VIB_NSW];
    int k = -1;
    double theta = 2.0;
    if (sample_step(R, &q, gs)) k = earliest_watch(R, &q, gs, &theta);
    R->res->counter[HYB_C_GRAZE_SEARCH] += q.graze_searches;
    if (q.model_error) return HYB_MODEL_ERROR;
    if (k < 0) {
        if (all_finite(gs[HYB_NSAMPLE - 1])) {
            memcpy(P->g_end, gs[HYB_NSAMPLE - 1], sizeof P->g_end);
            P->have_g_end = 1;
        }
        if (timer >= 0 && s->hit_stop && t_stop == t_timer) {
            P->event = m->timer[timer].event;
            P->t = s->t;
        }
        if (!P->event) P->event = step_end_check(R, m);
        if (P->event < 0) return HYB_MODEL_ERROR;
        if (P->event) P->t = s->t;
        return HYB_OK;
    }
    P->event = m->watch[k].event;
    P->t = theta >= 1.0 ? s->t : s->t_prev + theta * q.h;
    if (P->t < s->t) return relocate(R, &q, &m->watch[k], theta, &P->t);
    return HYB_OK;
}

/* chart_atol: the absolute tolerances of the chart's components for the run's options. */
static void chart_atol(const hyb_config *cfg, int chart, double *atol) {
    const hyb_chart *c = &VIB_CHARTS[chart];
    for (int i = 0; i < VIB_NX; ++i)
        atol[i] = c->atol_rtol[i] > 0.0 ? c->atol_rtol[i] * cfg->rtol
                  : fmax(fmax(cfg->atol, c->atol_min) * c->atol_scale[i], cfg->hysteresis * c->hysteresis_scale[i]);
}

/* recoordinate: where the new mode is integrated in another chart (the run option
 * `coordinates` unset), map the state through physical coordinates into it, on the same
 * side, and take that chart's tolerances. Returns HYB_OK or HYB_MODEL_ERROR. */
static int recoordinate(run *R) {
    const int chart = R->cfg->chart >= 0 ? R->chart : R->A->mode_chart[R->mode];
    if (chart == R->fc.chart) return HYB_OK;
    r5_solver *s = R->s;
    const double *T = field_time(&R->fc, s->t);
    if (!T) return HYB_MODEL_ERROR;
    double xp[VIB_NX], xc[VIB_NX];
    /* between charts with tube maps through the tube coordinates, which keep s exactly;
     * otherwise through the physical state */
    int rc = vib_totube_T(R->fc.chart, T, s->y, R->p, R->fc.sigma, xp);
    if (rc == 0) rc = vib_fromtube_T(chart, T, xp, R->p, R->fc.sigma, xc);
    if (rc == -2) {
        rc = vib_phys_T(R->fc.chart, T, s->y, R->p, R->fc.sigma, xp);
        if (rc == 0) rc = vib_chart_T(chart, T, xp, R->p, R->fc.sigma, xc);
    }
    R->fc.chart = chart;
    if (rc != 0 || !all_finite_x(xc)) return HYB_MODEL_ERROR;
    memcpy(s->y, xc, sizeof xc);
    chart_atol(R->cfg, chart, s->atol_int);
    return HYB_OK;
}

/* transition: report the substep, check the gain limit, then on an event switch mode,
 * reset clocks, record it and restart the solver. Returns HYB_OK or a status. */
static int transition(run *R, const pass *P) {
    r5_solver *s = R->s;
    hyb_result *res = R->res;
    const hyb_config *cfg = R->cfg;
    /* switching functions at the new point, and the mode after it */
    if (P->have_g_end) memcpy(R->g, P->g_end, sizeof R->g);
    else if (field_switch(&R->fc, s->t, s->y, R->clk, R->g) != 0 || !all_finite(R->g))
        return HYB_MODEL_ERROR;
    int new_mode = R->mode;
    const hyb_target *tr = NULL;
    if (P->event) {
        tr = &spec(R)->on[P->event];
        int i = choose(tr->choice, tr->n_choice, R->g, cfg->hysteresis);
        if (i < 0) return HYB_MODEL_ERROR; /* the tables lack a transition */
        new_mode = tr->choice[i].mode;
    }
    if (R->obs) {
        double xp0[VIB_NX], xp1[VIB_NX];
        if (field_phys(&R->fc, P->t0, P->x0, xp0) != 0 || field_phys(&R->fc, s->t, s->y, xp1) != 0)
            return HYB_MODEL_ERROR;
        hyb_view v = {.kind = HYB_OBS_STEP, .t0 = P->t0, .t1 = s->t, .mode = R->mode, .x0 = xp0,
                      .x1 = xp1, .event = P->event, .new_mode = new_mode, .p = R->p, .solver = s,
                      .field = &R->fc};
        int rc = R->obs(R->obs_ctx, &v);
        if (rc) return rc < 0 ? HYB_NO_MEMORY : HYB_OBSERVER_STOP;
    }
    if (!(fabs(s->y[VIB_X_GAIN]) <= cfg->k_max)) return HYB_K_MAX;
    if (!P->event) return HYB_OK;
    for (int c = 0; c < VIB_NCLOCKS; ++c)
        if (tr->resets & (1u << c)) R->clk[c] = P->t;
    if (record_event(res, P->event, P->t)) return HYB_NO_MEMORY;
    if (++R->n_events > cfg->max_events) return HYB_MAX_EVENTS;
    R->mode = new_mode;
    R->fc.mode = new_mode;
    if (new_mode != res->modes.mode[res->modes.n - 1] && modelog_push(&res->modes, P->t, new_mode))
        return HYB_NO_MEMORY;
    if (recoordinate(R) != HYB_OK) return HYB_MODEL_ERROR;
    s->floor = floor_for_field(&R->fc, cfg);
    if (r5_reset(s) != R5_OK) return map_r5(s->status);
    /* the new mode's field can be much stiffer than the old one (e.g. the square-root
     * law just outside the tube): bound the kept proposal by the starting-step estimate
     * from the new field */
    double h0 = r5_initial_step(s, R->t_end - s->t);
    if (h0 > 0.0 && h0 < s->h) s->h = h0;
    /* the clocks may have been reset */
    if (field_switch(&R->fc, s->t, s->y, R->clk, R->g) != 0) return HYB_MODEL_ERROR;
    return HYB_OK;
}

/* rechart: where a sided chart's side function is < 0 (the error has moved far across
 * e = 0 inside the tube), the chart flips its side: the state is mapped through the
 * physical coordinates to the other side's and the solver restarted with its step
 * proposal. A change of coordinates, not an event. Returns HYB_OK or a status. */
static int rechart(run *R) {
    if (!VIB_CHARTS[R->fc.chart].sided) return HYB_OK;
    r5_solver *s = R->s;
    double side, xp[VIB_NX], xc[VIB_NX];
    if (field_side(&R->fc, s->t, s->y, R->fc.sigma, &side) != 0 || isnan(side)) return HYB_MODEL_ERROR;
    if (side >= 0.0) return HYB_OK;
    if (field_phys(&R->fc, s->t, s->y, xp) != 0 || field_chart(&R->fc, s->t, xp, -R->fc.sigma, xc) != 0)
        return HYB_MODEL_ERROR;
    R->fc.sigma = -R->fc.sigma;
    memcpy(s->y, xc, sizeof xc);
    R->res->counter[HYB_C_SIDE_FLIP]++;
    if (r5_reset(s) != R5_OK) return map_r5(s->status);
    if (field_switch(&R->fc, s->t, s->y, R->clk, R->g) != 0) return HYB_MODEL_ERROR;
    return HYB_OK;
}

/* run_finish: the result's end point, counters and message for `status`. */
static void run_finish(run *R, int status) {
    hyb_result *res = R->res;
    const r5_solver *s = R->s;
    const hyb_config *cfg = R->cfg;
    res->status = status;
    res->t = s->t;
    if (field_phys(&R->fc, s->t, s->y, res->x) != 0)
        for (int i = 0; i < VIB_NX; ++i) res->x[i] = s->y[i];
    res->mode = R->mode;
    res->st = s->st;
    switch (status) {
    case HYB_OK:
        if (s->st.floor_steps > 0)
            set_msg(res, "ok; %.0f steps at the floor 16 eps |t| were taken above the tolerance "
                    "(scaled error estimate up to %.3g)", (double)s->st.floor_steps, s->floor_err_max);
        else
            set_msg(res, "ok", 0, 0);
        break;
    case HYB_STEP_TOO_SMALL:
        set_msg(res, "step size %.3g fell below the floor at t = %.17g", s->h, s->t); break;
    case HYB_MAX_STEPS:
        set_msg(res, "more than max_steps = %.0f step attempts, at t = %.17g",
                (double)cfg->max_steps, s->t); break;
    case HYB_NONFINITE:
        set_msg(res, "state or vector field not finite after t = %.17g", s->t, 0); break;
    case HYB_K_MAX: {
        int n = snprintf(res->message, sizeof res->message, "gain %s = %.6g exceeded k_max = %.6g",
                         VIB_STATE_NAMES[VIB_X_GAIN], s->y[VIB_X_GAIN], cfg->k_max);
        if (n > 0 && (size_t)n < sizeof res->message)
            snprintf(res->message + n, sizeof res->message - (size_t)n, " at t = %.17g", s->t);
        break;
    }
    case HYB_MAX_EVENTS:
        set_msg(res, "more than max_events = %.0f events, at t = %.17g", (double)cfg->max_events, s->t);
        break;
    case HYB_OBSERVER_STOP: set_msg(res, "stopped by the observer at t = %.17g", s->t, 0); break;
    case HYB_NO_MEMORY: set_msg(res, "out of memory at t = %.17g", s->t, 0); break;
    case HYB_MODEL_ERROR: set_msg(res, "generated model function failed at t = %.17g", s->t, 0); break;
    case HYB_INTERRUPTED: set_msg(res, "interrupted at t = %.17g", s->t, 0); break;
    default: set_msg(res, "failed at t = %.17g", s->t, 0); break;
    }
}

/* The signals' time scale, kept while it holds: (tau, t_next) from the generated
 * vib_time_scale at some t0, valid for t in [t0, t_valid). */
typedef struct {
    double tau, t_next, t_from, t_valid;
} scale_cache;

/* The step cap at t (0: none): HYB_HMAX_FRACTION of the shortest time scale of the time
 * signals that act at t (generated vib_time_scale, re-evaluated only where the cached one
 * may no longer hold), never below twice the step floor at t; *t_next (> t, or inf) is
 * where a shorter scale may start, which a step must not cross. Returns nonzero if the
 * generated function fails. */
static int signal_step_limit(scale_cache *c, const double *p, double t, double *h_max, double *t_next) {
    if (!(t >= c->t_from && t < c->t_valid)) {
        c->tau = INFINITY;
        c->t_next = INFINITY;
        if (vib_time_scale(t, p, &c->tau, &c->t_next, &c->t_valid) != 0 || isnan(c->tau) ||
            isnan(c->t_next) || isnan(c->t_valid)) {
            c->t_valid = -INFINITY;
            return 1;
        }
        c->t_from = t;
    }
    *h_max = 0.0;
    *t_next = c->t_next > t ? c->t_next : INFINITY;
    if (isfinite(c->tau)) *h_max = fmax(HYB_HMAX_FRACTION * c->tau, fmax(32.0 * DBL_EPSILON * fabs(t), DBL_MIN));
    return 0;
}

int hyb_run(const hyb_config *cfg, const double *p, int automaton, const double *x0, double t_end,
            hyb_observer obs, void *obs_ctx, hyb_result *res) {
    memset(res, 0, sizeof *res);
    res->status = HYB_BAD_INPUT;
    for (int i = 0; i < VIB_NX; ++i) res->x[i] = x0[i];
    if (automaton < 0 || automaton >= VIB_NAUTOMATA) {
        set_msg(res, "unknown automaton code", 0, 0);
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
    r5_options opt;
    r5_default_options(&opt, VIB_NX);
    opt.rtol = cfg->rtol;
    if (cfg->chart < -1 || cfg->chart >= VIB_NCHARTS) {
        set_msg(res, "unknown chart code", 0, 0);
        return res->status;
    }
    const int chart = cfg->chart >= 0 ? cfg->chart : VIB_AUTOMATA[automaton].chart;
    chart_atol(cfg, chart, opt.atol);
    opt.max_steps = cfg->max_steps;
    opt.h_init = cfg->h_init;
    opt.stages = cfg->stages;
    if (opt.stages != 3 && opt.stages != 5) {
        set_msg(res, "stages must be 3 or 5", 0, 0);
        return res->status;
    }
    double t_cap;
    scale_cache sc = {.t_from = INFINITY, .t_valid = -INFINITY};
    if (signal_step_limit(&sc, p, 0.0, &opt.h_max, &t_cap)) {
        set_msg(res, "generated model function failed at t = %.17g", 0.0, 0);
        return res->status = HYB_MODEL_ERROR;
    }

    run R = {.cfg = cfg, .p = p, .A = &VIB_AUTOMATA[automaton], .chart = chart, .t_end = t_end,
             .obs = obs, .obs_ctx = obs_ctx, .res = res};
    int status = run_start(&R, x0, &opt);
    if (status != HYB_OK) {
        res->status = status;
        free(R.s);
        return status;
    }
    /* the first step from the whole horizon, not from the first stop (a dwell timer at
     * t_d = 1e-15 s would make it that small) */
    if (!(R.s->h > 0.0)) R.s->h = r5_initial_step(R.s, t_end);
    while (R.s->t < t_end && status == HYB_OK) {
        if (cfg->cancel && *cfg->cancel) { status = HYB_INTERRUPTED; break; }
        double t_timer = INFINITY;
        const int timer = next_timer(&R, &t_timer);
        double t_stop = (timer >= 0 && t_timer < t_end) ? t_timer : t_end;
        /* the signals' step cap where we stand; a step ends where a tighter one starts */
        if (signal_step_limit(&sc, p, R.s->t, &R.s->opt.h_max, &t_cap)) { status = HYB_MODEL_ERROR; break; }
        /* a tighter cap that starts within the event time tolerance applies now */
        if (isfinite(t_cap) && t_cap - R.s->t <= HYB_TTOL_REL * fmax(1.0, fabs(R.s->t)) &&
            signal_step_limit(&sc, p, t_cap, &R.s->opt.h_max, &t_cap)) { status = HYB_MODEL_ERROR; break; }
        if (t_cap < t_stop) t_stop = t_cap;
        pass P = {.event = 0, .t = R.s->t, .t0 = R.s->t, .have_g_end = 0};
        memcpy(P.x0, R.s->y, sizeof P.x0);
        P.event = immediate_event(&R, timer, t_timer);
        if (P.event) res->counter[HYB_C_IMMEDIATE]++;
        else status = take_step(&R, t_stop, timer, t_timer, &P);
        if (status == HYB_OK) status = transition(&R, &P);
        if (status == HYB_OK) status = rechart(&R);
    }
    run_finish(&R, status);
    free(R.s);
    return res->status;
}
