/* Radau IIA with s = 3 stages (order 5) or s = 5 stages (order 9): collocation at the
 * Radau right points, an implicit, L-stable Runge-Kutta method for stiff ODEs
 * y' = f(t, y), following the published description in Hairer & Wanner, "Solving
 * Ordinary Differential Equations II", Section IV.8 (RADAU5 for s = 3; the s = 5 method
 * of their variable-order RADAU, at a fixed order):
 *
 *   - the tableau (nodes, A, the eigenbasis of A^{-1}, the error-estimate and dense-output
 *     weights) is computed from s at initialisation (r5_tableau), in the same arithmetic
 *     for both stage counts;
 *   - stage equations in the increments Z_i = Y_i - y0 solved by simplified Newton
 *     with one Jacobian J per step (or reused across steps while Newton converges
 *     fast); the linear systems (I - h A (x) J) dZ = r are transformed to the
 *     eigenbasis of A^{-1} (one real eigenvalue, (s-1)/2 complex pairs), which splits
 *     them into one real and (s-1)/2 complex n x n systems, each solved by LU with
 *     partial pivoting;
 *   - the embedded error estimate err = (I - h g0 J)^{-1} (g0 h f(t0, y0) + sum e_i Z_i):
 *     the difference to an embedded formula of order s with the extra node 0 and weight
 *     g0 = 1 / (the real eigenvalue of A^{-1}), so err ~ h^(s+1); the filtering by
 *     (I - h g0 J)^{-1} keeps it bounded for stiff components, with the second, refined
 *     estimate on the first step and after rejections; for s = 5 also the defect of the
 *     collocation polynomial u between its nodes, (I - h g0 J)^{-1} h (u' - f(t, u)) at
 *     theta = 1/2, an estimate of the same order h^(s+1) that does not rely on the
 *     solution's smoothness: where the field is not smooth (the square-root law where s
 *     reaches 0) the embedded estimate of the 5-stage method alone let errors of 13x rtol
 *     through, the larger of the two keeps them below rtol (tests/test_radau_stages.py);
 *   - mixed error norm sqrt(mean((err_i / (atol_i + rtol max(|y0_i|, |y1_i|, w_i)))^2)),
 *     with rtol and atol taken literally (as scipy's Radau does; Hairer's RADAU5 relaxes
 *     them to 0.1 rtol^(2/3), which on the closed loop gave ~10x the error of scipy at
 *     the same rtol); w_i >= 0 an optional floor of the component's size, from the
 *     caller's r5_floor at the step's start (0 without one: a component whose size
 *     oscillates through 0 about a scale the caller knows is weighed against that scale);
 *   - step control h_new = h * fac * err^{-1/(s+1)} with the Newton-dependent safety factor,
 *     limits, and the predictive (Gustafsson) controller;
 *   - Newton divergence or a non-finite right-hand side shrinks the step;
 *   - dense output: the collocation polynomial u(t0 + theta h), theta in [0, 1], of
 *     degree s through (0, y0) and (c_i, y0 + Z_i).
 *
 * The solver state is one struct with fixed-size arrays: no allocation anywhere.
 */
#ifndef VIB_RADAU5_H
#define VIB_RADAU5_H

#include <float.h>
#include <math.h>

#define R5_NMAX 16
#define R5_SMAX 5 /* most stages (the stage counts: 3 and 5) */

/* A step at the floor 16 eps |t| (below it t + h would no longer advance) is accepted
 * with a scaled error estimate up to R5_FLOOR_ERR, up to R5_FLOOR_RUN times in a row: a
 * field that is not smooth at a point (the square-root law where s reaches 0 at speed,
 * an error ~ h^(3/2) there) can ask for steps the time cannot resolve within a few floor
 * steps of that point. Such steps are counted (r5_stats.floor_steps); one above
 * R5_FLOOR_ERR, or one more in a row, stops the run (R5_STEP_TOO_SMALL). */
#define R5_FLOOR_ERR 100.0
#define R5_FLOOR_RUN 8

/* The step floor at time t (s): 16 eps |t|. */
static inline double r5_step_floor(double t) { return 16.0 * DBL_EPSILON * fabs(t); }

/* Right-hand side and Jacobian (column-major n x n: J[i + n*j] = d f_i / d y_j).
 * Return 0 on success; anything else is treated like a non-finite value (the step
 * is retried smaller). */
typedef int (*r5_fun)(void *ctx, double t, const double *y, double *f);
typedef int (*r5_jac)(void *ctx, double t, const double *y, double *J);
/* Optional floors w of the components' sizes in the error norm at (t, y), the start of a
 * step. Return 0 on success; otherwise, or for a w_i that is not finite, there is no
 * floor (w_i = 0). */
typedef int (*r5_floor)(void *ctx, double t, const double *y, double *w);

enum r5_status {
    R5_OK = 0,
    R5_STEP_TOO_SMALL = 1, /* the step size fell below the floor 16 eps |t| (t: the current time) */
    R5_MAX_STEPS = 2,      /* step attempts exceeded max_steps */
    R5_NONFINITE = 3,      /* the accepted state is not finite */
    R5_BAD_INPUT = 4       /* invalid options or initial values */
};

typedef struct {
    double rtol;              /* > 0 */
    double atol[R5_NMAX];     /* > 0 per component */
    double h_init;            /* first step; <= 0: automatic */
    double h_max;             /* <= 0: unlimited */
    double safe;              /* safety factor of the step control (0.9) */
    double fac_min, fac_max;  /* limits of h_new / h (0.2, 8) */
    double theta_jac;         /* reuse J after an accepted step while theta <= this (0.001) */
    double keep_lo, keep_hi;  /* keep h (and LU) if h_new/h lies in [keep_lo, keep_hi] (1, 1.2) */
    int newton_max;           /* Newton iterations per step (7) */
    int stages;               /* 3 (order 5) or 5 (order 9) */
    long max_steps;           /* step attempts, accepted + rejected */
} r5_options;

typedef struct {
    long nfev, njev, nlu;     /* right-hand sides, Jacobians, LU decompositions */
    long accepted, rejected;  /* rejected includes Newton failures */
    long newton_fail;         /* steps shrunk because Newton diverged / f failed */
    long steps;               /* attempts */
    long full_newton;         /* steps whose stages were solved by full Newton after simplified Newton failed */
    long floor_steps;         /* steps at the floor accepted with an error estimate in [1, R5_FLOOR_ERR] */
} r5_stats;

/* The method's coefficients for s stages (r5_tableau): nodes c, Butcher matrix A
 * (row-major), A^{-1} = T Lambda T^{-1} with Lambda = diag(gam, [[alp_p, bet_p],
 * [-bet_p, alp_p]] for each complex pair p), error-estimate weights e (with g0 = 1/gam),
 * and vinv, the inverse of V_kj = c_k^(j+1) (row j of vinv gives the dense output's
 * coefficient of theta^(j+1) from the stage increments). */
typedef struct {
    int s, npair;             /* stages, complex pairs (s - 1) / 2 */
    double c[R5_SMAX], A[R5_SMAX * R5_SMAX];
    double T[R5_SMAX * R5_SMAX], Ti[R5_SMAX * R5_SMAX];
    double gam, alp[(R5_SMAX - 1) / 2], bet[(R5_SMAX - 1) / 2];
    double g0, e[R5_SMAX];
    double vinv[R5_SMAX * R5_SMAX];
    double defect_weight;     /* weight of the defect estimate (0: none; see estimate_error) */
    double defect_theta;      /* where in the step the defect is taken, theta in (0, 1) */
    double defect_u[R5_SMAX]; /* u(t0 + theta h) = y0 + sum_k defect_u[k] Z_k */
    double defect_du[R5_SMAX];/* h u'(t0 + theta h) = sum_k defect_du[k] Z_k (weights of
                               * modest size: through the polynomial's coefficients the
                               * rounding of Z would be amplified ~1000x for s = 5) */
} r5_tableau;

/* The tableau of Radau IIA with s stages (3 or 5). Returns 0, or 1 for another s. */
int r5_make_tableau(int s, r5_tableau *tab);

typedef struct {
    /* problem */
    int n;
    r5_fun f;
    r5_jac jac;
    r5_floor floor;           /* NULL: no floors (set after r5_init; may change between steps) */
    void *ctx;
    r5_options opt;
    r5_stats st;

    /* current point: the end of the last accepted step */
    double t, y[R5_NMAX], f0[R5_NMAX];
    double h;                 /* proposal for the next step */

    /* last accepted step: dense output u(t_prev + theta*h_dense) = y_prev + sum_j b_j theta^j,
     * valid for t in [t_prev, t] */
    double t_prev, h_dense, y_prev[R5_NMAX], f_prev[R5_NMAX];
    double t_step_end;        /* end of the last accepted step before any r5_redo */
    double b[R5_SMAX * R5_NMAX]; /* b[j*n + i], j = 0..s-1 for theta^1..theta^s */
    int dense_ok;             /* extrapolation of the last polynomial is usable for starting values */
    int hit_stop;             /* the last step ended exactly at its t_stop */

    /* linear algebra */
    double J[R5_NMAX * R5_NMAX];
    /* LU of gam/h I - J and of (alp_p - i bet_p)/h I - J (stage system in A's eigenbasis) */
    double M1[R5_NMAX * R5_NMAX]; int piv1[R5_NMAX];
    double _Complex M2[(R5_SMAX - 1) / 2][R5_NMAX * R5_NMAX]; int piv2[(R5_SMAX - 1) / 2][R5_NMAX];
    r5_tableau tab;
    int jac_ok, lu_ok;
    double h_lu;

    /* controller and Newton memory */
    double rtol_int, atol_int[R5_NMAX]; /* tolerances the error estimate is held to */
    double wfloor[R5_NMAX];   /* the floors w at the current step's start */
    double faccon, theta, h_acc, err_acc, fnewt;
    int gus_ok;               /* predictive controller has history */
    int first;                /* no step accepted since init/reset */
    int last_rejected;
    int floor_run;            /* floor steps above the tolerance accepted in a row */
    double floor_err_max;     /* largest scaled error estimate of those steps */
    int status;
    double h_nfail;           /* step of the last Newton failure (0: none), a soft cap on growth */
    double err_last;          /* scaled error of the last attempted step */

    /* r5_redo's memory of the last accepted step (after the hot fields above) */
    int redone;               /* r5_redo has changed the last accepted step */
    double h_step, b_step[R5_SMAX * R5_NMAX]; /* that step's own dense output (h_dense, b), kept
                                         * by the first r5_redo for the fallback */
} r5_solver;

/* Default options (rtol 1e-6, atol 1e-9 for all components, 3 stages). */
void r5_default_options(r5_options *opt, int n);

/* Start at (t0, y0). Returns R5_OK or R5_BAD_INPUT (n, stages, tolerances, non-finite y0,
 * f failing). */
int r5_init(r5_solver *s, int n, r5_fun f, r5_jac jac, void *ctx, const r5_options *opt,
            double t0, const double *y0);

/* Take one accepted step, never past t_stop (the step is clipped so that it ends
 * exactly at t_stop; then s->hit_stop = 1). On R5_OK, [s->t_prev, s->t] is the step and
 * r5_dense is valid on it. Other statuses leave the state at the last accepted point. */
int r5_step(r5_solver *s, double t_stop);

/* Recompute the last accepted step from s->t_prev to t_new in (t_prev, t_step_end]
 * (it may be called again with a later t_new) with the full-order method, so that the
 * state at t_new (an event) is accurate to the step's order rather than the dense
 * output's. Falls back to the dense output if Newton
 * fails. The step proposal s->h is kept. Returns 1 if recomputed, 0 if interpolated. */
int r5_redo(r5_solver *s, double t_new);

/* Dense output of the last accepted step at t (t in [t_prev, t] for interpolation). */
void r5_dense(const r5_solver *s, double t, double *y);

/* The problem changed at the current point (e.g. a mode switch): recompute f0,
 * discard the Jacobian, LU, extrapolation and controller history, keep s->h. */
int r5_reset(r5_solver *s);

/* Starting step size from the local behaviour of f (Hairer & Wanner I, II.4). */
double r5_initial_step(r5_solver *s, double t_span);

#endif
