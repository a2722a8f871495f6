/* Run metrics (docs/metrics.md), accumulated during the integration by a hyb_run
 * observer, so that parameter sweeps store no trajectory.
 *
 * The metrics are declared in vibrissa.model.metrics and written by `make generate` as
 * the table VIB_METRICS of met_spec (generated/vib_tables.c); this observer interprets
 * it and knows no metric, state component or output by name.
 *
 * Signals: q = (x[0..VIB_NX-1], y[0..VIB_NOUT-1]), the state and the outputs of the mode
 * active at the sample. Samples: each substep's end points and its dense output at the
 * interior Radau nodes; at an event the state once more with the new mode's outputs.
 * Extrema are taken over the samples and refined between them on the dense output;
 * gust metrics of one signal share their common windows; integrals use the Radau IIA quadrature on each
 * substep, clipped to the metric's window; times in modes are substep lengths. */
#ifndef VIB_METRICS_H
#define VIB_METRICS_H

#include "hybrid.h"

typedef struct {
    int kind;     /* VIB_MK_* */
    int signal;   /* index into q */
    int late;     /* window [transient, t_end] instead of [0, t_end] */
    int event;    /* event code (VIB_MK_EVENT_COUNT) */
    int before;   /* gust: only the comparison windows before the gust */
} met_spec;

extern const met_spec VIB_METRICS[VIB_NMET];

/* The gust windows' ranges are folded into these as each window closes (the samples come
 * in time order), so any number of windows takes constant memory. */
#define MET_OPEN_WINDOWS 4     /* windows held open at once (a ring; samples on a boundary
                                * and a substep's first window reach back one or two) */

/* What D needs of a run of windows 0 .. n-1 (docs/metrics.md): the largest |q| over
 * them, the largest range over those other than the gust's, and how many closed. */
typedef struct {
    double qmax, ref;
    long closed;
} met_span;

/* The closed windows of a grid: spans of windows 0 .. nwin-1 and 0 .. jg (the gust's
 * included), and the gust window's range once closed. */
typedef struct {
    met_span all, upto_gust;
    double gust_lo, gust_hi;
} met_closed;

/* Accumulator of one metric. */
typedef struct {
    double value;              /* running extremum, integral or time */
    /* gust windows: window j covers [w0 + j W, w0 + (j+1) W]; j = jg is the gust's */
    double w0, W;
    long nwin, jg;             /* nwin = 0 when no window fits */
    long skip_from, skip_to;   /* windows [skip_from, skip_to) of the grid are not counted */
    long counted;              /* the gust window and the comparison windows */
    long open_j[MET_OPEN_WINDOWS];      /* the window in each ring slot, or -1 */
    double open_lo[MET_OPEN_WINDOWS], open_hi[MET_OPEN_WINDOWS];
    met_closed closed;         /* what the windows closed so far make up */
    int disorder;              /* a window was reached after its ring slot moved on */
    int alias;                 /* gust: index of an earlier metric of the same signal whose
                                * windows begin with these (the ranges are read from it), or -1 */
} met_one;

typedef struct {
    double transient;          /* T_tr, s */
    double t_end;
    met_one m[VIB_NMET];
    /* the signals at the end of the last substep (its mode, its end time): the next
     * substep's start sample for the peak refinement, unless the mode changed there */
    double q_end[VIB_NX + VIB_NOUT], t_last;
    int mode_last;
} met_acc;

/* Prepare for one run of parameters p on [0, t_end]. */
void met_init(met_acc *a, const double *p, double t_end, double transient);

/* The observer to pass to hyb_run with ctx = a met_acc *. */
int met_observe(void *ctx, const hyb_view *v);

/* Fill out[VIB_NMET] from the accumulators and the run's result. */
void met_finish(const met_acc *a, const hyb_result *r, double *out);

#endif
