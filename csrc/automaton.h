/* The data format of a hybrid automaton, as the runtime (hybrid.c) interprets it.
 *
 * The automata themselves are declared in Python (vibrissa.model.automaton) and written
 * as const tables of these types into generated/vib_tables.c by `make generate`; nothing
 * in csrc/ knows a mode, an adaptor, an event kind or a state component by name.
 *
 * Conventions:
 *   - g: the vector of VIB_NSW switching functions (generated vib_switch);
 *   - a condition (g, sign, strict, hysteresis) holds when G = sign * (g[g] - offset)
 *     satisfies G > 0 (strict) or G >= 0, with offset = the run's exit hysteresis if
 *     `hysteresis` is set, else 0;
 *   - event codes are 1..VIB_NEVENTS (0: none); clocks hold the times of past events and
 *     start at 0.
 */
#ifndef VIB_AUTOMATON_H
#define VIB_AUTOMATON_H

#include "vib_model.h"

#define HYB_MAX_WATCH 4   /* located events watched per mode */
#define HYB_MAX_TIMER 2   /* timed events per mode */
#define HYB_MAX_CHOICE 4  /* alternatives of a mode selection rule */
#define HYB_MAX_CHECK 2   /* step-end checks per mode */

typedef struct {
    int g;           /* index into the switching functions */
    double sign;     /* +1 or -1 */
    int strict;      /* G > 0 rather than G >= 0 */
    int hysteresis;  /* offset = the run's hysteresis (else 0) */
} hyb_cond;

/* One alternative of a mode selection: `mode` if `when` holds (always if !has_when). */
typedef struct {
    int mode;
    int has_when;
    hyb_cond when;
    int event;       /* initial rule only: event recorded at t = 0 (0: none) */
} hyb_choice;

/* A located event: fires where `cond` starts to hold. */
typedef struct {
    int event;
    hyb_cond cond;
} hyb_watch;

/* A timed event: fires at t = clock[clock] + p[delay]. */
typedef struct {
    int event;
    int clock;
    int delay;       /* parameter index */
} hyb_timer;

/* The mode selected by an event: the first alternative that holds; clocks whose bit is
 * set in `resets` become the event time. n_choice = 0: the event is not handled. */
typedef struct {
    int n_choice;
    hyb_choice choice[HYB_MAX_CHOICE];
    unsigned resets;
} hyb_target;

typedef struct {
    int n_watch;                    /* in priority order: earlier wins ties */
    hyb_watch watch[HYB_MAX_WATCH];
    int n_timer;
    hyb_timer timer[HYB_MAX_TIMER];
    int n_check;                    /* conditions tested at each accepted step's end (vib_check_T) */
    hyb_watch check[HYB_MAX_CHECK];
    hyb_target on[VIB_NEVENTS + 1]; /* indexed by event code */
} hyb_mode_spec;

/* A coordinate chart of the state (vibrissa.model.charts): the integrator integrates x
 * in these coordinates; observers see the physical state. A sided chart carries a
 * side sigma = +1/-1, which the runtime flips where the chart's side function is < 0. */
typedef struct {
    const char *name;
    int sided;
    double atol_scale[VIB_NX];      /* absolute tolerance per component / the run's atol */
    double hysteresis_scale[VIB_NX];/* ... at least this times the run's hysteresis */
    double atol_min;                /* the run's atol is taken as at least this (see charts.py) */
    double atol_rtol[VIB_NX];       /* > 0: the absolute tolerance is this times the run's rtol */
} hyb_chart;

typedef struct {
    const char *name;
    int chart;                      /* index into VIB_CHARTS */
    int mode_chart[VIB_NMODES];     /* the chart each mode is integrated in */
    int n_initial;
    hyb_choice initial[HYB_MAX_CHOICE];
    hyb_mode_spec mode[VIB_NMODES]; /* modes the automaton does not use: all empty */
} hyb_automaton;

extern const hyb_chart VIB_CHARTS[VIB_NCHARTS];
extern const hyb_automaton VIB_AUTOMATA[VIB_NAUTOMATA];
extern const int VIB_MODE_INSIDE[VIB_NMODES];               /* 1: the mode counts as inside */
extern const char *const VIB_MODE_NAMES[VIB_NMODES];
extern const char *const VIB_EVENT_RECORDS[VIB_NEVENTS + 1]; /* [0] = "" */
extern const char *const VIB_STATE_NAMES[VIB_NX];

#endif
