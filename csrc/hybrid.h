/* The closed loop of docs/hybrid.md as a hybrid automaton integrated by Radau IIA.
 *
 * Continuous part: one smooth vector field per adaptor mode (generated vib_rhs).
 * Discrete part: modes grow_sq / grow_sqrt ("outside"), hold / decay ("inside") and the
 * events
 *   entry     (outside)            s falls below 0         -> hold, t_E := t
 *   exit      (inside)             s rises to +h           -> grow_sqrt (dual, s < dual_switch)
 *                                                             or grow_sq
 *   dwell     (hold; decay, dual)  t - t_E - t_d reaches 0 -> decay
 *   exponent  (outside; dual)      s crosses dual_switch   -> grow_sq above, grow_sqrt below
 * with s = |e| - lam. Entry fires when s < 0 (inside is open), exit when s >= h, the
 * exponent switch up when s >= dual_switch and down when s < dual_switch.
 *
 * Event handling after every accepted step [t0, t1]:
 *   - the watched switching functions of the current mode are sampled on the step's
 *     collocation polynomial at theta = 0, c1/2, c1, (c1+c2)/2, c2, (c2+1)/2, 1 (c_i the
 *     Radau nodes); a change from "not fired" to "fired" between samples brackets an event;
 *   - a graze in and out between samples is looked for wherever three consecutive samples
 *     show a local maximum of the (signed) switching function whose parabolic
 *     interpolant comes near zero: the maximum is then searched by golden section on the
 *     dense output and, if it fires, brackets the event; a maximum inside the first or
 *     last sub-interval is recognised from the slopes at the step's ends (finite
 *     differences over 1e-7 of the step), where a parabola would misplace it;
 *   - the midpoint samples (and the searches) are skipped when, at the nodes, every
 *     watched function stays further from firing than its own spread over the step
 *     (the cubic through four samples cannot overshoot by more than that);
 *   - the bracket is shrunk by the Illinois method on the dense output to a width of
 *     HYB_TTOL_REL * max(1, |t|) seconds; the event time is the bracket's right end, where
 *     the condition holds;
 *   - the earliest of the events found is taken, the step is recomputed from t0 to the
 *     event time with the full-order method (r5_redo), the mode changes there and the
 *     integration restarts from that point with the step-size proposal kept;
 *   - the dwell expiry depends on t only: steps in hold are clipped to end exactly at
 *     t_E + t_d;
 *   - steps are at most HYB_HMAX_FRACTION of the shortest period (or width) of the
 *     reference, noise and force signals, because the switching functions depend on t
 *     through them: where the state barely moves, its error would not keep a step from
 *     spanning whole oscillations of |e|.
 * A watched condition that already holds at the start of a step (right after an event,
 * when the recomputed state lies on the other side of a nearby threshold than the dense
 * output did) fires at once as a zero-length substep, so the mode always matches the
 * state; the conditions of each new mode exclude the state that led to it, so this
 * cannot ping-pong.
 *
 * Exit hysteresis h (HYB_DEFAULT_HYSTERESIS, rad). With h = 0 the automaton is the
 * paper's adaptor exactly, but numerically fragile: a state recomputed at an entry can
 * still lie at s >= 0 after the secant corrections, and then exits at once.
 * The square-root law holds the error in a quasi-steady sliding state just outside the
 * tube. With h above its offset every exit overshoots back inside and the loop chatters;
 * with h at or below it the sliding phases stay outside the tube and cost few events.
 * Measured numbers (passive dual, 40 s: h = 1e-7 ~54 000 entries, h = 1e-10 559) come
 * from benchmarks/hysteresis.py and are in docs/hybrid.md. Hence the default 1e-10 rad.
 *
 * Per-step observers: hyb_run calls an optional observer once at the start and once per
 * accepted (sub)step [t0, t1] (a step that ends in an event is cut at the event), with the
 * mode that was active on it and access to its dense output through hyb_dense. Recording
 * a trajectory, sampling at t_eval, or accumulating metrics are all observers; the
 * stepping logic does not know about them.
 */
#ifndef VIB_HYBRID_H
#define VIB_HYBRID_H

#include "radau5.h"
#include "vib_model.h"

#define HYB_DEFAULT_HYSTERESIS 1e-10
#define HYB_TTOL_REL 1e-12
#define HYB_NSAMPLE 7
/* steps are at most this fraction of the shortest signal time scale (see hybrid.c) */
#define HYB_HMAX_FRACTION 0.1

enum hyb_event {
    HYB_EV_NONE = 0,
    HYB_EV_ENTRY = 1,
    HYB_EV_EXIT = 2,
    HYB_EV_DWELL = 3,
    HYB_EV_EXPONENT = 4
};

enum hyb_status {
    HYB_OK = 0,
    HYB_STEP_TOO_SMALL = 1,
    HYB_MAX_STEPS = 2,
    HYB_NONFINITE = 3,
    HYB_BAD_INPUT = 4,
    HYB_K_MAX = 5,
    HYB_MAX_EVENTS = 6,
    HYB_OBSERVER_STOP = 7,
    HYB_NO_MEMORY = 8,
    HYB_MODEL_ERROR = 9
};

typedef struct {
    double rtol, atol;   /* integrator tolerances (atol for every state component) */
    double hysteresis;   /* exit hysteresis h >= 0, rad */
    double k_max;        /* stop when |k| exceeds this */
    long max_steps;      /* step attempts */
    long max_events;     /* located or dwell events */
    double h_init;       /* first step, <= 0: automatic */
} hyb_config;

void hyb_default_config(hyb_config *cfg);

/* A growable list of event times. */
typedef struct {
    double *t;
    long n, cap;
} hyb_times;

typedef struct {
    int status;           /* enum hyb_status */
    char message[200];
    double t;             /* where the run ended (t_end on success) */
    double x[VIB_NX];     /* state there */
    int mode;             /* mode there */
    r5_stats st;
    long n_entry, n_exit, n_dwell, n_exponent;
    long n_redo;          /* event steps recomputed to the event time */
    long n_redo_fallback; /* ... of which the state was taken from the dense output */
    long n_graze_search;  /* golden-section searches for grazes */
    long n_immediate;     /* events that fired at the start of a step (zero-length substeps) */
    hyb_times entries, exits, decay_starts, exponent_switches;
} hyb_result;

void hyb_result_free(hyb_result *r);

enum { HYB_OBS_START = 0, HYB_OBS_STEP = 1 };

typedef struct {
    int kind;               /* HYB_OBS_START (t0 = t1 = 0) or HYB_OBS_STEP */
    double t0, t1;          /* the (sub)step */
    int mode;               /* mode on [t0, t1] */
    const double *x0, *x1;  /* states at t0 and t1 */
    int event;              /* enum hyb_event ending the substep at t1, or HYB_EV_NONE */
    int new_mode;           /* mode after t1 */
    const double *p;        /* parameter vector */
    const r5_solver *solver;/* dense output on [t0, t1]; use hyb_dense */
} hyb_view;

/* Return nonzero to stop the run (status HYB_OBSERVER_STOP; HYB_NO_MEMORY if it is
 * negative). */
typedef int (*hyb_observer)(void *ctx, const hyb_view *v);

/* State at t in [v->t0, v->t1] from the substep's dense output (exact at the ends). */
void hyb_dense(const hyb_view *v, double t, double *x);

/* Integrate one scenario on [0, t_end]. p: VIB_NP parameters; adaptor: VIB_MONOTONE,
 * VIB_DECAY_ADAPTOR or VIB_DUAL; x0 = (phi, dphi, k) at t = 0. The result owns the event
 * lists (free with hyb_result_free). Returns res->status. */
int hyb_run(const hyb_config *cfg, const double *p, int adaptor, const double *x0, double t_end,
            hyb_observer obs, void *obs_ctx, hyb_result *res);

const char *hyb_status_name(int status);

#endif
