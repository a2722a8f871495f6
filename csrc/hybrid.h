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
 *     dense output and, if it fires, brackets the event;
 *   - the bracket is shrunk by the Illinois method on the dense output to a width of
 *     HYB_TTOL_REL * max(1, |t|) seconds; the event time is the bracket's right end, where
 *     the condition holds;
 *   - the earliest of the events found is taken, the step is recomputed from t0 to the
 *     event time with the full-order method (r5_redo), the mode changes there and the
 *     integration restarts from that point with the step-size proposal kept;
 *   - the dwell expiry depends on t only: steps in hold are clipped to end exactly at
 *     t_E + t_d.
 * A switching function that is already "fired" at the start of a step (possible only
 * through round-off right after its own mode change) must first be seen "not fired"
 * before it can fire: no zero-length ping-pong between modes.
 *
 * Exit hysteresis h (HYB_DEFAULT_HYSTERESIS, rad). With h = 0 the automaton is the
 * paper's adaptor exactly, but along |e| = lam the square-root law produces grazes of
 * every size: each graze is an exit + entry pair, each pair two located events and two
 * restarts of the integrator, and their number per second is limited only by the
 * resolution of the event location. h > 0 counts an excursion as an exit only once it
 * reaches s = h, which bounds the events per unit of variation of s. The default
 * 1e-7 rad was chosen by measurement on the paper's cases (passive / exploratory /
 * foveal with the dual adaptor, 40 s, rtol 1e-6): the gain k(40 s) and the control
 * torque differ from the h -> 0 limit (h = 1e-10) by less than the integration
 * tolerance, while the events and steps are bounded; see simulate() for the
 * numbers.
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

#define HYB_DEFAULT_HYSTERESIS 1e-7
#define HYB_TTOL_REL 1e-12
#define HYB_NSAMPLE 7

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
