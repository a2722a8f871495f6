/* A hybrid automaton (automaton.h, tables generated from vibrissa.model.automaton)
 * integrated by Radau IIA; docs/hybrid.md states the contract.
 *
 * Continuous part: one smooth vector field per mode (generated vib_rhs / vib_jac).
 * Discrete part: the current automaton's tables: per mode the watched conditions on the
 * switching functions g (located events), the timers (events at clock + parameter), and
 * per event the transition (new mode by an ordered choice, clock resets); the initial
 * mode by an ordered choice at t = 0.
 *
 * One run, hyb_run, in named phases (hybrid.c):
 *   run_start        initial mode, solver, the observer's start call
 *   immediate_event  a watched condition that already holds where we stand, or a timer
 *                    that has expired, fires at once as a zero-length substep
 *   take_step        one accepted Radau step, clipped at t_end and the next timer
 *   sample_step      the watched switching functions on the step's collocation polynomial
 *                    at theta = 0, c1/2, c1, (c1+c2)/2, c2, (c2+1)/2, 1 (c_i the Radau
 *                    nodes); the midpoints only where some watched function comes within
 *                    its own spread over the step of firing
 *   first_firing     per watch: the earliest change from "not fired" to "fired" between
 *                    samples, or a graze (in and out between samples: a local maximum of
 *                    the signed function whose parabolic interpolant comes near zero,
 *                    searched by golden section; near the step's ends recognised from the
 *                    slopes there), shrunk by the Illinois method on the dense output to
 *                    HYB_TTOL_REL * max(1, |t|) s; the event time is the bracket's right
 *                    end, where the condition holds. The earliest watch wins (ties: the
 *                    earlier in the table)
 *   relocate         the step is recomputed to the event time with the full method
 *                    (r5_redo); if the condition does not hold yet in the recomputed
 *                    state, the event is moved a little later by secant corrections
 *   transition       observer report of the substep, the new mode, clock resets, the
 *                    event record, solver reset (the step proposal kept, bounded by the
 *                    starting-step estimate of the new field)
 *   rechart          a sided chart whose side function is < 0 flips its side (a change
 *                    of coordinates, not an event)
 *   run_finish       status and message
 *
 * Steps are at most HYB_HMAX_FRACTION of the shortest time scale of the time signals
 * that act at the step's start (generated vib_time_scale(t, p)): the switching functions
 * depend on t through them, and where the state barely moves its error would not keep a
 * step from spanning whole oscillations of g. A signal that acts only on an interval
 * (the gust, within GUST_REACH widths of its centre) caps the steps only there: a step
 * ends at the start of that interval, like at a stop time, instead of crossing it.
 *
 * Exit hysteresis h (hyb_config.hysteresis, rad): the offset of conditions marked
 * `hysteresis` (the tube exit). Its default and the measurements behind it are in
 * vibrissa.options and docs/hybrid.md.
 *
 * Coordinates: the integrator integrates x in the automaton's chart (automaton.h,
 * vibrissa.model.charts), with per-component absolute tolerances
 * max(max(atol, atol_min) * atol_scale, hysteresis * hysteresis_scale) of the chart; the switching functions are evaluated in it (the tube chart carries
 * s = |e| - lam itself). Observers, hyb_dense and the result see the physical state.
 * A mode in another chart maps the state at the switch: through the tube coordinates
 * where both charts have maps to them (they keep s, which the physical error e =
 * sigma (lam + s) rounds to lam's ulp), else through the physical state.
 *
 * Per-step observers: hyb_run calls an optional observer once at the start and once per
 * accepted (sub)step [t0, t1] (a step that ends in an event is cut at the event), with the
 * mode that was active on it and access to its dense output through hyb_dense. Recording
 * a trajectory, sampling at t_eval, or accumulating metrics are all observers; the
 * stepping logic does not know about them.
 */
#ifndef VIB_HYBRID_H
#define VIB_HYBRID_H

#include "automaton.h"
#include "radau5.h"
#include "vib_model.h"

/* ------------------------------------------------------------------ tunables */
#define HYB_TTOL_REL 1e-12        /* event time tolerance, relative to max(1, |t|) (s) */
#define HYB_NSAMPLE 7             /* samples of the switching functions per step */
#define HYB_HMAX_FRACTION 0.1     /* largest step / shortest time-signal time scale */
#define HYB_EDGE_EPS 1e-7         /* theta offset of the end slopes (grazes near the ends) */
#define HYB_LOCATE_MAXIT 200      /* Illinois iterations per event */
#define HYB_LOCATE_BISECT 4       /* every this-th Illinois iterate is a bisection */
#define HYB_LOCATE_MARGIN 0.01    /* iterates stay this fraction of the bracket inside it */
#define HYB_GRAZE_MAXIT 60        /* golden-section iterations per graze search */
#define HYB_GRAZE_TOL 1e-9        /* ... down to this bracket width in theta */
#define HYB_CORRECT_MAXIT 3       /* secant corrections of an event time after the redo */
#define HYB_CORRECT_OVERSHOOT 1.5 /* ... each moving this multiple of the secant estimate */
#define HYB_FIELD_TCACHE 8        /* time-signal vectors cached per stage time */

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
    HYB_MODEL_ERROR = 9,
    HYB_INTERRUPTED = 10,  /* *cfg->cancel became nonzero */
    HYB_NSTATUS = 11
};

/* Every run option; the caller sets all of them (defaults: vibrissa.options). */
typedef struct {
    double rtol, atol;   /* integrator tolerances (atol for every state component) */
    double hysteresis;   /* exit hysteresis h >= 0, rad */
    double k_max;        /* stop when |x[VIB_X_GAIN]| exceeds this */
    long max_steps;      /* step attempts */
    long max_events;     /* located or timed events */
    double h_init;       /* first step, <= 0: automatic */
    int chart;           /* coordinates: index into VIB_CHARTS, or -1 for the automaton's own */
    unsigned events_off; /* bit e set: event code e is never watched (a run option off) */
    int floors;          /* 1: the error norm takes the charts' rate floors (vib_floor_T) */
    int stages;          /* Radau IIA stages: 3 (order 5) or 5 (order 9) */
    const volatile int *cancel; /* NULL, or a flag another thread may set: the run stops
                                 * after the current step with HYB_INTERRUPTED */
} hyb_config;

/* A growable list of event times. */
typedef struct {
    double *t;
    long n, cap;
} hyb_times;

/* The mode sequence: mode[i] holds from t[i] on (t[0] = 0, the initial mode). */
typedef struct {
    double *t;
    int *mode;
    long n, cap;
} hyb_modelog;

/* Run counters besides the integrator's r5_stats, in the order of HYB_COUNTER_NAMES. */
enum {
    HYB_C_REDO = 0,          /* event steps recomputed to the event time */
    HYB_C_REDO_FALLBACK,     /* ... of which the state was taken from the dense output */
    HYB_C_GRAZE_SEARCH,      /* golden-section searches for grazes */
    HYB_C_IMMEDIATE,         /* events that fired at the start of a step */
    HYB_C_SIDE_FLIP,         /* side changes of a sided chart (rechart) */
    HYB_NCOUNTERS
};
extern const char *const HYB_COUNTER_NAMES[HYB_NCOUNTERS];

typedef struct {
    int status;           /* enum hyb_status */
    char message[200];
    double t;             /* where the run ended (t_end on success) */
    double x[VIB_NX];     /* physical state there */
    int mode;             /* mode there */
    r5_stats st;
    long counter[HYB_NCOUNTERS];
    long n_event[VIB_NEVENTS + 1];      /* per event code; [0] unused */
    hyb_times times[VIB_NEVENTS + 1];   /* event times per code; [0] unused */
    hyb_modelog modes;
} hyb_result;

void hyb_result_free(hyb_result *r);

enum { HYB_OBS_START = 0, HYB_OBS_STEP = 1 };

typedef struct {
    int kind;               /* HYB_OBS_START (t0 = t1 = 0) or HYB_OBS_STEP */
    double t0, t1;          /* the (sub)step */
    int mode;               /* mode on [t0, t1] */
    const double *x0, *x1;  /* physical states at t0 and t1 */
    int event;              /* event code ending the substep at t1, or 0 */
    int new_mode;           /* mode after t1 */
    const double *p;        /* parameter vector */
    const r5_solver *solver;/* dense output on [t0, t1] in the chart's coordinates */
    void *field;            /* the run's vector field (chart, side); used by hyb_dense */
} hyb_view;

/* Return nonzero to stop the run (status HYB_OBSERVER_STOP; HYB_NO_MEMORY if it is
 * negative). */
typedef int (*hyb_observer)(void *ctx, const hyb_view *v);

/* Physical state at t in [v->t0, v->t1] from the substep's dense output (exact at the
 * ends). */
void hyb_dense(const hyb_view *v, double t, double *x);

/* The outputs y (VIB_NOUT) at (t, x) in `mode`, x physical: vib_out, with the time
 * signals taken from the run's cache of the stage times (bitwise the same values).
 * Returns nonzero if they fail. */
int hyb_outputs(const hyb_view *v, int mode, double t, const double *x, double *y);

/* The time of node i (0-based; the Radau IIA nodes c_i) of the substep: the stage time
 * of the solver's step where the substep is that step (the time signals there are
 * cached), else t0 + c_i (t1 - t0). */
double hyb_node_time(const hyb_view *v, int i);

/* Integrate one scenario on [0, t_end]. p: VIB_NP parameters; automaton: index into
 * VIB_AUTOMATA; x0: the state at t = 0. The result owns its lists (free with
 * hyb_result_free). Returns res->status. */
int hyb_run(const hyb_config *cfg, const double *p, int automaton, const double *x0, double t_end,
            hyb_observer obs, void *obs_ctx, hyb_result *res);

const char *hyb_status_name(int status);

#endif
