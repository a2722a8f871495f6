/* Run metrics of docs/metrics.md, accumulated during the integration by a hyb_run
 * observer, so that parameter sweeps store no trajectory.
 *
 * Samples: each substep's end points and its dense output at the Radau nodes.
 * Extrema (max |e|, max |M_u|, max k, window min/max) are taken over the samples;
 * integrals (of e^2 and M_u^2) use the Radau IIA quadrature on each substep, clipped to
 * the integration range of the metric; the time outside the tube is the length of the
 * substeps spent in an outside mode. */
#ifndef VIB_METRICS_H
#define VIB_METRICS_H

#include "hybrid.h"

/* Column order; keep in sync with vibrissa.sweep_backend.METRICS. */
enum {
    MET_K_FINAL = 0, MET_K_MAX, MET_FRACTION_OUTSIDE, MET_E_MAX, MET_E_RMS, MET_EFFORT,
    MET_U_MAX, MET_EXITS, MET_GUST_PHI, MET_GUST_U, MET_GUST_K,
    MET_ACCEPTED, MET_REJECTED, MET_NFEV, MET_NJEV, MET_NLU, MET_EVENTS,
    MET_COUNT
};

#define MET_NOBS 3 /* observables of the gust detectability: phi, M_u, k */

typedef struct {
    double transient;          /* T_tr, s */
    double t_end;
    /* gust windows: window j covers [w0 + j W, w0 + (j+1) W]; j = jg is the gust window */
    double w0, W;
    long nwin, jg;
    double *wmin, *wmax;       /* nwin * MET_NOBS, or NULL when no window fits */
    /* accumulators */
    double k_max, e_max, u_max, t_out, int_e2, int_u2;
    double k_last;
    int failed_alloc;
} met_acc;

/* Prepare for one run of parameters p on [0, t_end]. Returns 0, or -1 if out of memory. */
int met_init(met_acc *a, const double *p, double t_end, double transient);
void met_free(met_acc *a);

/* The observer to pass to hyb_run with ctx = a met_acc *. */
int met_observe(void *ctx, const hyb_view *v);

/* Fill out[MET_COUNT] from the accumulators and the run's result. */
void met_finish(const met_acc *a, const hyb_result *r, double *out);

#endif
