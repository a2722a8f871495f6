/* Radau IIA order 5; see radau5.h for the method and its sources. */
#include "radau5.h"

#include <complex.h>
#include <float.h>
#include <math.h>
#include <string.h>

#define S6 2.4494897427831780982 /* sqrt(6) */

/* Nodes and Butcher matrix of Radau IIA (s = 3). */
static const double C1 = (4.0 - S6) / 10.0;
static const double C2 = (4.0 + S6) / 10.0;
static const double A[3][3] = {
    {(88.0 - 7.0 * S6) / 360.0, (296.0 - 169.0 * S6) / 1800.0, (-2.0 + 3.0 * S6) / 225.0},
    {(296.0 + 169.0 * S6) / 1800.0, (88.0 + 7.0 * S6) / 360.0, (-2.0 - 3.0 * S6) / 225.0},
    {(16.0 - S6) / 36.0, (16.0 + S6) / 36.0, 1.0 / 9.0},
};
/* g0 = 1 / (real eigenvalue of A^{-1}), 1/g0 = 30 / (6 + 81^(1/3) - 9^(1/3)). */
static const double G0 = 0.27488882959567734;
/* Error-estimate weights e_i = g0 * d_i with d = (-(13 + 7 sqrt6)/3, (-13 + 7 sqrt6)/3, -1/3):
 * then g0 h f(t0, y0) + sum e_i Z_i is the difference of the solution and an
 * embedded formula of order 3. */
static const double D1 = -(13.0 + 7.0 * S6) / 3.0;
static const double D2 = (-13.0 + 7.0 * S6) / 3.0;
static const double D3 = -1.0 / 3.0;

static double node(int k) { return k == 0 ? C1 : (k == 1 ? C2 : 1.0); }

static int all_finite(const double *v, int n) {
    for (int i = 0; i < n; ++i)
        if (!isfinite(v[i])) return 0;
    return 1;
}

/* ------------------------------------------------------------------ dense LU */

/* In-place LU with partial pivoting of the row-major m x m matrix a; the diagonal holds
 * the reciprocals of U's pivots. Returns 1 if a pivot is exactly zero or not finite. */
static inline __attribute__((always_inline)) int lu_factor_inl(double *a, int m, int *piv) {
    for (int k = 0; k < m; ++k) {
        int p = k;
        double best = fabs(a[k * m + k]);
        for (int r = k + 1; r < m; ++r) {
            double v = fabs(a[r * m + k]);
            if (v > best) { best = v; p = r; }
        }
        piv[k] = p;
        if (!(best > 0.0) || !isfinite(best)) return 1;
        if (p != k)
            for (int c = 0; c < m; ++c) {
                double tmp = a[k * m + c]; a[k * m + c] = a[p * m + c]; a[p * m + c] = tmp;
            }
        double inv = 1.0 / a[k * m + k];
        for (int r = k + 1; r < m; ++r) {
            double l = a[r * m + k] * inv;
            a[r * m + k] = l;
            if (l != 0.0)
                for (int c = k + 1; c < m; ++c) a[r * m + c] -= l * a[k * m + c];
        }
        a[k * m + k] = inv; /* the solves multiply by the reciprocal pivot */
    }
    return 0;
}

static inline __attribute__((always_inline)) void lu_solve_inl(const double *a, int m, const int *piv, double *b) {
    /* PA = LU with whole rows swapped during the factorization: permute b first */
    for (int k = 0; k < m; ++k) {
        int p = piv[k];
        if (p != k) { double tmp = b[k]; b[k] = b[p]; b[p] = tmp; }
    }
    for (int k = 0; k < m; ++k) {
        double v = b[k];
        for (int r = k + 1; r < m; ++r) b[r] -= a[r * m + k] * v;
    }
    for (int k = m - 1; k >= 0; --k) {
        double v = b[k];
        for (int c = k + 1; c < m; ++c) v -= a[k * m + c] * b[c];
        b[k] = v * a[k * m + k];
    }
}

/* The closed loop has n = 3 (m = 9; the error system m = 3): versions with the size
 * known at compile time let the compiler unroll the loops. */
static int lu_factor(double *a, int m, int *piv) {
    if (m == 9) return lu_factor_inl(a, 9, piv);
    if (m == 3) return lu_factor_inl(a, 3, piv);
    return lu_factor_inl(a, m, piv);
}

static void lu_solve(const double *a, int m, const int *piv, double *b) {
    if (m == 9) lu_solve_inl(a, 9, piv, b);
    else if (m == 3) lu_solve_inl(a, 3, piv, b);
    else lu_solve_inl(a, m, piv, b);
}

/* Complex LU with partial pivoting (pivot by |re| + |im|), row-major n x n. */
static int clu_factor(double complex *a, int m, int *piv) {
    for (int k = 0; k < m; ++k) {
        int p = k;
        double best = fabs(creal(a[k * m + k])) + fabs(cimag(a[k * m + k]));
        for (int r = k + 1; r < m; ++r) {
            double v = fabs(creal(a[r * m + k])) + fabs(cimag(a[r * m + k]));
            if (v > best) { best = v; p = r; }
        }
        piv[k] = p;
        if (!(best > 0.0) || !isfinite(best)) return 1;
        if (p != k)
            for (int c = 0; c < m; ++c) {
                double complex tmp = a[k * m + c]; a[k * m + c] = a[p * m + c]; a[p * m + c] = tmp;
            }
        /* 1 / (x + i y) = (x - i y) / (x^2 + y^2) written out: the C complex division
         * goes through libgcc's __divdc3 (scaling for extreme exponents, which the
         * shifted matrices of the stage system do not reach) */
        const double px = creal(a[k * m + k]), py = cimag(a[k * m + k]);
        const double pd = 1.0 / (px * px + py * py);
        if (!isfinite(pd)) return 1;
        double complex inv = CMPLX(px * pd, -py * pd);
        for (int r = k + 1; r < m; ++r) {
            double complex l = a[r * m + k] * inv;
            a[r * m + k] = l;
            for (int c = k + 1; c < m; ++c) a[r * m + c] -= l * a[k * m + c];
        }
        a[k * m + k] = inv; /* reciprocal pivot: no complex division in the solves */
    }
    return 0;
}

static void clu_solve(const double complex *a, int m, const int *piv, double complex *b) {
    for (int k = 0; k < m; ++k) {
        int p = piv[k];
        if (p != k) { double complex tmp = b[k]; b[k] = b[p]; b[p] = tmp; }
    }
    for (int k = 0; k < m; ++k)
        for (int r = k + 1; r < m; ++r) b[r] -= a[r * m + k] * b[k];
    for (int k = m - 1; k >= 0; --k) {
        double complex v = b[k];
        for (int c = k + 1; c < m; ++c) v -= a[k * m + c] * b[c];
        b[k] = v * a[k * m + k];
    }
}

/* The stage system (I - h A (x) J) dZ = r is solved in the eigenbasis of A^{-1}:
 * A^{-1} = T diag(gam, [[alp, bet], [-bet, alp]]) T^{-1} splits it (Hairer & Wanner II,
 * IV.8) into one real system (gam/h I - J) and one complex system ((alp - i bet)/h I - J)
 * of size n. Build and factor both. */
static int factor(r5_solver *s, double h) {
    const int n = s->n;
    double g = s->gam / h;
    double complex c = (s->alp - I * s->bet) / h;
    for (int r = 0; r < n; ++r)
        for (int k = 0; k < n; ++k) {
            double j = s->J[r + n * k];
            s->M1[r * n + k] = (r == k ? g : 0.0) - j;
            s->M2[r * n + k] = (r == k ? c : 0.0) - j;
        }
    s->st.nlu++;
    if (lu_factor(s->M1, n, s->piv1) || clu_factor(s->M2, n, s->piv2)) {
        s->lu_ok = 0;
        return 1;
    }
    s->lu_ok = 1;
    s->h_lu = h;
    return 0;
}

/* ------------------------------------------------------------------ helpers */

static double rms_scaled(const double *v, const double *scal, int n) {
    double acc = 0.0;
    for (int i = 0; i < n; ++i) {
        double q = v[i] / scal[i];
        acc += q * q;
    }
    return sqrt(acc / n);
}

static int eval_f(r5_solver *s, double t, const double *y, double *out) {
    s->st.nfev++;
    if (s->f(s->ctx, t, y, out) != 0) return 1;
    return all_finite(out, s->n) ? 0 : 1;
}

/* Coefficients b of the collocation polynomial from the stage increments z. */
static void dense_coeffs(r5_solver *s, const double *z) {
    const int n = s->n;
    for (int j = 0; j < 3; ++j)
        for (int i = 0; i < n; ++i)
            s->b[j * n + i] = s->vinv[j * 3 + 0] * z[i] + s->vinv[j * 3 + 1] * z[n + i] +
                              s->vinv[j * 3 + 2] * z[2 * n + i];
}

void r5_dense(const r5_solver *s, double t, double *y) {
    const int n = s->n;
    double th = (t - s->t_prev) / s->h_dense;
    for (int i = 0; i < n; ++i)
        y[i] = s->y_prev[i] + th * (s->b[i] + th * (s->b[n + i] + th * s->b[2 * n + i]));
}

/* Simplified Newton iteration for the stage increments z (3n, in/out) of the step
 * (t0, y0, h), with the factors of factor(). Returns 0 when converged (nit = iterations used),
 * 1 when it diverges or converges too slowly (*hfac: suggested step factor), 2 when f
 * fails or gives non-finite values. */
static int newton(r5_solver *s, double t0, const double *y0, double h, double *z, int *nit,
                  double *hfac) {
    const int n = s->n, m = 3 * n, itmax = s->opt.newton_max;
    const double *T = s->T, *Ti = s->Ti;
    double scal[R5_NMAX], F[3 * R5_NMAX], w[3 * R5_NMAX], dw[3 * R5_NMAX], dz[3 * R5_NMAX];
    double yk[R5_NMAX], scal3[3 * R5_NMAX];
    double complex u[R5_NMAX];
    const double gh = s->gam / h, ah = s->alp / h, bh = s->bet / h;
    for (int i = 0; i < n; ++i) scal[i] = s->atol_int[i] + s->rtol_int * fabs(y0[i]);
    for (int k = 0; k < 3; ++k)
        for (int i = 0; i < n; ++i) scal3[k * n + i] = scal[i];
    /* W = (T^{-1} (x) I) Z */
    for (int k = 0; k < 3; ++k)
        for (int i = 0; i < n; ++i)
            w[k * n + i] = Ti[k * 3 + 0] * z[i] + Ti[k * 3 + 1] * z[n + i] + Ti[k * 3 + 2] * z[2 * n + i];
    double faccon = pow(fmax(s->faccon, DBL_EPSILON), 0.8);
    double theta = s->opt.theta_jac, dyno_old = 1.0, thq_old = 1.0;
    for (int it = 0; it < itmax; ++it) {
        for (int k = 0; k < 3; ++k) {
            for (int i = 0; i < n; ++i) yk[i] = y0[i] + z[k * n + i];
            if (eval_f(s, t0 + node(k) * h, yk, F + k * n)) return 2;
        }
        /* residual in W coordinates: (T^{-1} (x) I) F - (Lambda/h (x) I) W */
        for (int i = 0; i < n; ++i) {
            double f1 = Ti[0] * F[i] + Ti[1] * F[n + i] + Ti[2] * F[2 * n + i];
            double f2 = Ti[3] * F[i] + Ti[4] * F[n + i] + Ti[5] * F[2 * n + i];
            double f3 = Ti[6] * F[i] + Ti[7] * F[n + i] + Ti[8] * F[2 * n + i];
            dw[i] = f1 - gh * w[i];
            u[i] = (f2 - ah * w[n + i] - bh * w[2 * n + i]) +
                   I * (f3 + bh * w[n + i] - ah * w[2 * n + i]);
        }
        lu_solve(s->M1, n, s->piv1, dw);
        clu_solve(s->M2, n, s->piv2, u);
        for (int i = 0; i < n; ++i) {
            dw[n + i] = creal(u[i]);
            dw[2 * n + i] = cimag(u[i]);
        }
        for (int k = 0; k < 3; ++k)
            for (int i = 0; i < n; ++i)
                dz[k * n + i] = T[k * 3 + 0] * dw[i] + T[k * 3 + 1] * dw[n + i] + T[k * 3 + 2] * dw[2 * n + i];
        double dyno = rms_scaled(dz, scal3, m);
        if (!isfinite(dyno)) return 2;
        if (it >= 1) {
            double thq = dyno / dyno_old;
            theta = (it == 1) ? thq : sqrt(thq * thq_old);
            thq_old = thq;
            if (theta < 0.99) {
                faccon = theta / (1.0 - theta);
                /* predicted size of the remaining correction after the last allowed iteration */
                double thp = 1.0;
                for (int q = 0; q < itmax - 1 - it; ++q) thp *= theta;
                double dyth = faccon * dyno * thp / s->fnewt;
                if (dyth >= 1.0) {
                    double qnewt = fmax(1e-4, fmin(20.0, dyth));
                    *hfac = 0.8 * pow(qnewt, -1.0 / (4.0 + itmax - 1 - it));
                    return 1;
                }
            } else {
                *hfac = 0.5;
                return 1;
            }
        }
        dyno_old = fmax(dyno, DBL_EPSILON);
        for (int q = 0; q < m; ++q) { z[q] += dz[q]; w[q] += dw[q]; }
        if (faccon * dyno <= s->fnewt) {
            *nit = it + 1;
            s->faccon = faccon;
            s->theta = theta;
            return 0;
        }
    }
    *hfac = 0.5;
    return 1;
}

/* Full Newton on the coupled 3n x 3n stage system, for small n: each iteration takes
 * the Jacobian at every stage value, R5_FULL_NMAX bounds n. Used when simplified Newton
 * (one J at y0 for all stages) fails: near a point where the Jacobian varies by factors
 * over the stage values (e.g. a square-root law close to its branch point), simplified
 * Newton diverges at step sizes whose error would be acceptable, while Newton with the
 * stages' own Jacobians converges. Same collocation equations, same convergence
 * tolerance; z (3n) in/out. Returns 0 when converged (*nit iterations), 1 otherwise,
 * 2 when f or J fails. */
#define R5_FULL_NMAX 5
#define R5_FULL_ITMAX 8
static int newton_full(r5_solver *s, double t0, const double *y0, double h, double *z, int *nit) {
    const int n = s->n, m = 3 * n;
    if (n > R5_FULL_NMAX) return 1;
    double scal[R5_NMAX], F[3 * R5_FULL_NMAX], Jk[3][R5_FULL_NMAX * R5_FULL_NMAX];
    double M[9 * R5_FULL_NMAX * R5_FULL_NMAX], r[3 * R5_FULL_NMAX], yk[R5_FULL_NMAX];
    int piv[3 * R5_FULL_NMAX];
    for (int i = 0; i < n; ++i) scal[i] = s->atol_int[i] + s->rtol_int * fabs(y0[i]);
    double dyno_old = 0.0;
    int rises = 0;
    for (int it = 0; it < R5_FULL_ITMAX; ++it) {
        for (int k = 0; k < 3; ++k) {
            double tk = t0 + node(k) * h;
            for (int i = 0; i < n; ++i) yk[i] = y0[i] + z[k * n + i];
            if (eval_f(s, tk, yk, F + k * n)) return 2;
            s->st.njev++;
            if (s->jac(s->ctx, tk, yk, Jk[k]) != 0 || !all_finite(Jk[k], n * n)) return 2;
        }
        /* residual r = h (A (x) I) F - Z and matrix I - h (A (x) I) diag(J_k), row-major */
        for (int k = 0; k < 3; ++k)
            for (int i = 0; i < n; ++i) {
                const int row = k * n + i;
                r[row] = h * (A[k][0] * F[i] + A[k][1] * F[n + i] + A[k][2] * F[2 * n + i]) - z[row];
                for (int l = 0; l < 3; ++l) {
                    const double ha = h * A[k][l];
                    for (int j = 0; j < n; ++j)
                        M[row * m + l * n + j] = (row == l * n + j ? 1.0 : 0.0) - ha * Jk[l][i + n * j];
                }
            }
        s->st.nlu++;
        if (lu_factor(M, m, piv)) return 1;
        lu_solve(M, m, piv, r);
        double acc = 0.0;
        for (int k = 0; k < 3; ++k)
            for (int i = 0; i < n; ++i) {
                double q = r[k * n + i] / scal[i];
                acc += q * q;
            }
        double dyno = sqrt(acc / m);
        if (!isfinite(dyno)) return 2;
        for (int q = 0; q < m; ++q) z[q] += r[q];
        if (it >= 1) {
            double theta = dyno / dyno_old;
            if (theta >= 0.99) {
                if (++rises > 2) return 1; /* far from the solution: allow a few rises */
            } else if (dyno * theta / (1.0 - theta) <= s->fnewt) {
                *nit = it + 1;
                return 0;
            }
        }
        if (dyno <= 1e-3 * s->fnewt) { *nit = it + 1; return 0; }
        dyno_old = fmax(dyno, DBL_EPSILON);
    }
    return 1;
}

/* Scaled error estimate of a converged step (Hairer's filtered estimate). */
static double estimate_error(r5_solver *s, double t0, const double *y0, const double *f0, double h,
                             const double *z, int refine) {
    const int n = s->n;
    double v[R5_NMAX], ez[R5_NMAX], scal[R5_NMAX], tmp[R5_NMAX], ft[R5_NMAX];
    for (int i = 0; i < n; ++i) {
        ez[i] = G0 * (D1 * z[i] + D2 * z[n + i] + D3 * z[2 * n + i]);
        v[i] = G0 * h * f0[i] + ez[i];
        double y1 = y0[i] + z[2 * n + i];
        scal[i] = s->atol_int[i] + s->rtol_int * fmax(fabs(y0[i]), fabs(y1));
    }
    /* I - h g0 J = h g0 (gam/h I - J) with gam = 1/g0: reuse the real factor */
    const double sc = 1.0 / (h * G0);
    for (int i = 0; i < n; ++i) v[i] *= sc;
    lu_solve(s->M1, n, s->piv1, v);
    double err = rms_scaled(v, scal, n);
    if (refine && err >= 1.0 && isfinite(err)) {
        /* a second filtering, through f at the perturbed point, removes the growth of
         * the estimate for very stiff components (Hairer & Wanner II, IV.8) */
        for (int i = 0; i < n; ++i) tmp[i] = y0[i] + v[i];
        if (eval_f(s, t0, tmp, ft) == 0) {
            for (int i = 0; i < n; ++i) v[i] = (G0 * h * ft[i] + ez[i]) * sc;
            lu_solve(s->M1, n, s->piv1, v);
            err = rms_scaled(v, scal, n);
        }
    }
    return fmax(err, 1e-10);
}

/* ------------------------------------------------------------------ public */

void r5_default_options(r5_options *opt, int n) {
    memset(opt, 0, sizeof *opt);
    opt->rtol = 1e-6;
    for (int i = 0; i < R5_NMAX; ++i) opt->atol[i] = 1e-9;
    opt->h_init = 0.0;
    opt->h_max = 0.0;
    opt->safe = 0.9;
    opt->fac_min = 0.2;
    opt->fac_max = 8.0;
    opt->theta_jac = 0.001;
    opt->keep_lo = 1.0;
    opt->keep_hi = 1.2;
    opt->newton_max = 7;
    opt->max_steps = 1000000;
    (void)n;
}

static void invert3(const double *a, double *inv) {
    double det = a[0] * (a[4] * a[8] - a[5] * a[7]) - a[1] * (a[3] * a[8] - a[5] * a[6]) +
                 a[2] * (a[3] * a[7] - a[4] * a[6]);
    inv[0] = (a[4] * a[8] - a[5] * a[7]) / det;
    inv[1] = (a[2] * a[7] - a[1] * a[8]) / det;
    inv[2] = (a[1] * a[5] - a[2] * a[4]) / det;
    inv[3] = (a[5] * a[6] - a[3] * a[8]) / det;
    inv[4] = (a[0] * a[8] - a[2] * a[6]) / det;
    inv[5] = (a[2] * a[3] - a[0] * a[5]) / det;
    inv[6] = (a[3] * a[7] - a[4] * a[6]) / det;
    inv[7] = (a[1] * a[6] - a[0] * a[7]) / det;
    inv[8] = (a[0] * a[4] - a[1] * a[3]) / det;
}

/* Eigen-decomposition of A^{-1}: real eigenvalue gam = 1/g0, complex pair alp +- i bet
 * (from the trace and determinant), eigenvectors as null vectors (cross products of two
 * rows of A^{-1} - mu I); T = [v1, Re v2, Im v2] so that A^{-1} T = T Lambda with
 * Lambda = diag(gam, [[alp, bet], [-bet, alp]]). */
static void eigenbasis(r5_solver *s) {
    double Ar[9], Ai[9];
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) Ar[r * 3 + c] = A[r][c];
    invert3(Ar, Ai);
    double tr = Ai[0] + Ai[4] + Ai[8];
    double det = Ai[0] * (Ai[4] * Ai[8] - Ai[5] * Ai[7]) - Ai[1] * (Ai[3] * Ai[8] - Ai[5] * Ai[6]) +
                 Ai[2] * (Ai[3] * Ai[7] - Ai[4] * Ai[6]);
    double gam = 1.0 / G0;
    double alp = 0.5 * (tr - gam);
    double bet = sqrt(det / gam - alp * alp);
    double complex mu = alp + I * bet;
    double v1[3], B[9];
    double complex C[9], v2[3];
    for (int k = 0; k < 9; ++k) { B[k] = Ai[k]; C[k] = Ai[k]; }
    for (int k = 0; k < 3; ++k) { B[k * 4] -= gam; C[k * 4] -= mu; }
    v1[0] = B[1] * B[5] - B[2] * B[4];
    v1[1] = B[2] * B[3] - B[0] * B[5];
    v1[2] = B[0] * B[4] - B[1] * B[3];
    v2[0] = C[1] * C[5] - C[2] * C[4];
    v2[1] = C[2] * C[3] - C[0] * C[5];
    v2[2] = C[0] * C[4] - C[1] * C[3];
    for (int r = 0; r < 3; ++r) {
        s->T[r * 3 + 0] = v1[r];
        s->T[r * 3 + 1] = creal(v2[r]);
        s->T[r * 3 + 2] = cimag(v2[r]);
    }
    invert3(s->T, s->Ti);
    s->gam = gam;
    s->alp = alp;
    s->bet = bet;
}

int r5_init(r5_solver *s, int n, r5_fun f, r5_jac jac, void *ctx, const r5_options *opt,
            double t0, const double *y0) {
    memset(s, 0, sizeof *s);
    s->status = R5_BAD_INPUT;
    if (n < 1 || n > R5_NMAX || !f || !jac || !opt) return R5_BAD_INPUT;
    if (!(opt->rtol > 0.0) || !isfinite(opt->rtol) || opt->newton_max < 1 || opt->max_steps < 1)
        return R5_BAD_INPUT;
    for (int i = 0; i < n; ++i)
        if (!(opt->atol[i] > 0.0) || !isfinite(opt->atol[i])) return R5_BAD_INPUT;
    if (!isfinite(t0) || !all_finite(y0, n)) return R5_BAD_INPUT;
    s->n = n; s->f = f; s->jac = jac; s->ctx = ctx; s->opt = *opt;
    s->t = t0;
    memcpy(s->y, y0, sizeof(double) * n);
    s->t_prev = t0;
    memcpy(s->y_prev, y0, sizeof(double) * n);
    s->h_dense = 1.0;
    /* V_kj = c_k^(j+1): z_k = sum_j b_j c_k^(j+1) */
    double V[9];
    for (int k = 0; k < 3; ++k) {
        double c = node(k);
        V[k * 3 + 0] = c; V[k * 3 + 1] = c * c; V[k * 3 + 2] = c * c * c;
    }
    double Vi[9];
    invert3(V, Vi);
    /* b = Vi z: row j of Vi gives coefficient j */
    memcpy(s->vinv, Vi, sizeof Vi);
    /* The local error estimate is held to rtol/atol as given, as scipy's Radau does.
     * (Hairer's RADAU5 relaxes them to rtol' = 0.1 rtol^(2/3); on the closed loop that
     * made the error at a given rtol ~10x that of scipy at the same rtol, and the
     * square-root law amplifies state errors further, so rtol is taken literally.) */
    s->rtol_int = opt->rtol;
    for (int i = 0; i < n; ++i) s->atol_int[i] = opt->atol[i];
    s->fnewt = fmax(10.0 * DBL_EPSILON / s->rtol_int, fmin(0.03, sqrt(s->rtol_int)));
    eigenbasis(s);
    s->faccon = 1.0;
    s->theta = 1.0;
    s->first = 1;
    if (eval_f(s, t0, s->y, s->f0)) return R5_BAD_INPUT;
    memcpy(s->f_prev, s->f0, sizeof(double) * n);
    s->h = opt->h_init;
    s->status = R5_OK;
    return R5_OK;
}

double r5_initial_step(r5_solver *s, double t_span) {
    const int n = s->n;
    double scal[R5_NMAX], y1[R5_NMAX], f1[R5_NMAX], df[R5_NMAX];
    double span = fabs(t_span);
    for (int i = 0; i < n; ++i) scal[i] = s->atol_int[i] + s->rtol_int * fabs(s->y[i]);
    double d0 = rms_scaled(s->y, scal, n), d1 = rms_scaled(s->f0, scal, n);
    double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    if (span > 0.0) h0 = fmin(h0, span);
    for (int i = 0; i < n; ++i) y1[i] = s->y[i] + h0 * s->f0[i];
    double h1;
    if (eval_f(s, s->t + h0, y1, f1)) {
        h1 = h0 * 1e-3;
    } else {
        for (int i = 0; i < n; ++i) df[i] = f1[i] - s->f0[i];
        double d2 = rms_scaled(df, scal, n) / h0;
        double dm = fmax(d1, d2);
        /* the error estimate is of order 3: local error ~ h^4 */
        h1 = dm <= 1e-15 ? fmax(1e-6, h0 * 1e-3) : pow(0.01 / dm, 0.25);
    }
    double h = fmin(100.0 * h0, h1);
    if (span > 0.0) h = fmin(h, span);
    if (s->opt.h_max > 0.0) h = fmin(h, s->opt.h_max);
    return h;
}

int r5_reset(r5_solver *s) {
    if (s->status != R5_OK) return s->status;
    if (eval_f(s, s->t, s->y, s->f0)) return s->status = R5_NONFINITE;
    s->jac_ok = 0;
    s->lu_ok = 0;
    s->dense_ok = 0;
    s->gus_ok = 0;
    s->faccon = 1.0;
    s->theta = 1.0;
    return R5_OK;
}

#define NFAIL_SAFE 0.8
#define NFAIL_RELAX 1.1

/* The last piece of a step cut at t_stop can be so short (h < ~2e-308 s) that gam/h
 * overflows and the stage system cannot be formed; over it y changes by h f0 to all
 * digits, so it is taken as an explicit Euler step (linear dense output). */
static int tiny_step(r5_solver *s, double t_stop, double h) {
    const int n = s->n;
    double y1[R5_NMAX], f1[R5_NMAX];
    s->st.steps++;
    for (int i = 0; i < n; ++i) y1[i] = s->y[i] + h * s->f0[i];
    if (!all_finite(y1, n) || eval_f(s, t_stop, y1, f1)) return s->status = R5_NONFINITE;
    s->t_prev = s->t;
    s->h_dense = h;
    memcpy(s->y_prev, s->y, sizeof(double) * n);
    memcpy(s->f_prev, s->f0, sizeof(double) * n);
    for (int i = 0; i < n; ++i) {
        s->b[i] = y1[i] - s->y[i];
        s->b[n + i] = 0.0;
        s->b[2 * n + i] = 0.0;
    }
    s->t = t_stop;
    s->t_step_end = t_stop;
    s->redone = 0;
    memcpy(s->y, y1, sizeof(double) * n);
    memcpy(s->f0, f1, sizeof(double) * n);
    s->st.accepted++;
    s->hit_stop = 1;
    s->dense_ok = 0;
    s->lu_ok = 0;
    return R5_OK;
}

int r5_step(r5_solver *s, double t_stop) {
    if (s->status != R5_OK) return s->status;
    const int n = s->n;
    double z[3 * R5_NMAX];
    int jac_fresh = 0; /* J was evaluated at the current point in this call */
    int at_floor = 0;  /* a step at the floor was attempted in this call */
    s->hit_stop = 0;
    if (!(s->h > 0.0)) s->h = r5_initial_step(s, t_stop - s->t);
    const double nmax = (double)(2 * s->opt.newton_max);
    for (;;) {
        if (s->st.steps >= s->opt.max_steps) return s->status = R5_MAX_STEPS;
        double h = s->h;
        if (s->opt.h_max > 0.0 && h > s->opt.h_max) h = s->opt.h_max;
        double rem = t_stop - s->t;
        int clip = 0;
        if (h * 1.0001 >= rem) { h = rem; clip = 1; }
        /* below this the time would no longer advance in floating point: relative to the
         * current time only, so that the floor does not depend on how far away t_stop
         * is (a step that reaches t_stop is clipped to end exactly there, and is exempt) */
        double hmin = 16.0 * DBL_EPSILON * fabs(s->t);
        if (!clip && h < hmin) {
            /* a proposal below the floor (e.g. kept from a field's square-root
             * approach across an event) is tried once at the floor; the run stops
             * only when the error control rejects a step at the floor itself */
            if (at_floor) return s->status = R5_STEP_TOO_SMALL;
            h = hmin;
            at_floor = 1;
        }
        if (!(h > 0.0)) return s->status = R5_STEP_TOO_SMALL;
        if (clip && !isfinite(s->gam / h)) return tiny_step(s, t_stop, h);
        s->st.steps++;
        if (!s->jac_ok) {
            s->st.njev++;
            if (s->jac(s->ctx, s->t, s->y, s->J) != 0 || !all_finite(s->J, n * n))
                return s->status = R5_NONFINITE;
            s->jac_ok = 1;
            s->lu_ok = 0;
            jac_fresh = 1;
        }
        if (!s->lu_ok || h != s->h_lu) {
            if (factor(s, h)) {
                s->st.rejected++;
                s->st.newton_fail++;
                s->h = 0.5 * h;
                s->last_rejected = 1;
                continue;
            }
        }
        /* starting values: the previous collocation polynomial extrapolated */
        if (s->dense_ok) {
            for (int k = 0; k < 3; ++k) {
                double th = (s->t + node(k) * h - s->t_prev) / s->h_dense;
                for (int i = 0; i < n; ++i)
                    z[k * n + i] = th * (s->b[i] + th * (s->b[n + i] + th * s->b[2 * n + i])) +
                                   s->y_prev[i] - s->y[i];
            }
        } else {
            memset(z, 0, sizeof(double) * 3 * n);
        }
        int nit = 0;
        double hfac = 0.5;
        double z_start[3 * R5_NMAX];
        memcpy(z_start, z, sizeof(double) * 3 * n);
        int rc = newton(s, s->t, s->y, h, z, &nit, &hfac);
        if (rc == 1 && n <= R5_FULL_NMAX) {
            memcpy(z, z_start, sizeof(double) * 3 * n);
            if (newton_full(s, s->t, s->y, h, z, &nit) == 0) {
                rc = 0;
                s->st.full_newton++;
                s->theta = 1.0; /* J at y0 did not serve: take a fresh one next step */
            }
        }
        if (rc != 0) {
            s->st.rejected++;
            s->st.newton_fail++;
            s->last_rejected = 1;
            s->h_nfail = h;
            s->h = h * hfac;
            if (!jac_fresh) s->jac_ok = 0;
            continue;
        }
        double err = estimate_error(s, s->t, s->y, s->f0, h, z,
                                    s->first || s->last_rejected);
        s->err_last = err;
        if (!isfinite(err)) {
            s->st.rejected++;
            s->last_rejected = 1;
            s->h = 0.5 * h;
            if (!jac_fresh) s->jac_ok = 0;
            continue;
        }
        double fac = fmin(s->opt.safe, s->opt.safe * (nmax + 1.0) / (nit + nmax));
        double qmin = 1.0 / s->opt.fac_max, qmax = 1.0 / s->opt.fac_min;
        double quot = fmax(qmin, fmin(qmax, sqrt(sqrt(err)) / fac));
        double hnew = h / quot;
        /* at the floor, a step above the tolerance but within R5_FLOOR_ERR is taken, up
         * to R5_FLOOR_RUN in a row */
        const int floor_step = err >= 1.0 && at_floor && err <= R5_FLOOR_ERR &&
                               s->floor_run < R5_FLOOR_RUN;
        if (err < 1.0 || floor_step) {
            s->floor_run = floor_step ? s->floor_run + 1 : 0;
            if (floor_step) {
                s->st.floor_steps++;
                s->floor_err_max = fmax(s->floor_err_max, err);
            }
            if (s->gus_ok) {
                /* predictive controller (Gustafsson) */
                double facgus = (s->h_acc / h) * sqrt(sqrt(err * err / s->err_acc)) / s->opt.safe;
                facgus = fmax(qmin, fmin(qmax, facgus));
                quot = fmax(quot, facgus);
                hnew = h / quot;
            }
            s->h_acc = h;
            s->err_acc = fmax(1e-2, err);
            s->gus_ok = 1;
            double y1[R5_NMAX], f1[R5_NMAX];
            for (int i = 0; i < n; ++i) y1[i] = s->y[i] + z[2 * n + i];
            double t1 = clip ? t_stop : s->t + h;
            if (!all_finite(y1, n)) return s->status = R5_NONFINITE;
            if (eval_f(s, t1, y1, f1)) {
                /* the new point is finite but f is not: nothing to continue from */
                s->t_prev = s->t; s->h_dense = h;
                memcpy(s->y_prev, s->y, sizeof(double) * n);
                dense_coeffs(s, z);
                s->t = t1;
                memcpy(s->y, y1, sizeof(double) * n);
                return s->status = R5_NONFINITE;
            }
            s->t_prev = s->t;
            s->h_dense = h;
            memcpy(s->y_prev, s->y, sizeof(double) * n);
            memcpy(s->f_prev, s->f0, sizeof(double) * n);
            dense_coeffs(s, z);
            s->t = t1;
            s->t_step_end = t1;
            s->redone = 0;
            memcpy(s->y, y1, sizeof(double) * n);
            memcpy(s->f0, f1, sizeof(double) * n);
            s->st.accepted++;
            s->hit_stop = clip;
            if (s->last_rejected) hnew = fmin(hnew, h);
            /* Newton failed at h_nfail recently: approach that step size again only
             * gradually (the cap relaxes by NFAIL_RELAX per accepted step), instead of
             * growing into the same failure and halving again */
            if (s->h_nfail > 0.0) {
                hnew = fmin(hnew, fmax(h, NFAIL_SAFE * s->h_nfail));
                s->h_nfail *= NFAIL_RELAX;
                if (s->h_nfail > 1e3 * h) s->h_nfail = 0.0;
            }
            s->first = 0;
            s->last_rejected = 0;
            s->dense_ok = 1;
            /* keep J while Newton converges fast; keep h (and the LU) for small changes */
            s->jac_ok = s->theta <= s->opt.theta_jac;
            double qt = hnew / h;
            if (s->jac_ok && qt >= s->opt.keep_lo && qt <= s->opt.keep_hi) hnew = h;
            /* a step shortened to hit t_stop says little about the next one: keep the
             * earlier proposal unless the error asks for less than the shortened step */
            if (clip && h < s->h && hnew >= h) hnew = fmax(hnew, s->h);
            s->h = hnew;
            return R5_OK;
        }
        /* rejected */
        s->st.rejected++;
        s->h = s->first ? 0.1 * h : hnew;
        s->last_rejected = 1;
        if (!jac_fresh) s->jac_ok = 0;
    }
}

int r5_redo(r5_solver *s, double t_new) {
    const int n = s->n;
    if (t_new > s->t_step_end) t_new = s->t_step_end; /* before h: the step must end at s->t */
    double h = t_new - s->t_prev;
    double z[3 * R5_NMAX], ynew[R5_NMAX], fnew[R5_NMAX];
    if (t_new == s->t) return 1; /* nothing to change */
    if (!s->redone) {
        memcpy(s->b_step, s->b, sizeof(double) * 3 * n);
        s->h_step = s->h_dense;
        s->redone = 1;
    }
    int recomputed = 0;
    if (h > 0.0 && factor(s, h) == 0) {
        for (int k = 0; k < 3; ++k) {
            double tk = s->t_prev + node(k) * h;
            r5_dense(s, tk, ynew);
            for (int i = 0; i < n; ++i) z[k * n + i] = ynew[i] - s->y_prev[i];
        }
        int nit = 0;
        double hfac = 0.5;
        double faccon = s->faccon, theta = s->theta;
        if (newton(s, s->t_prev, s->y_prev, h, z, &nit, &hfac) == 0) {
            for (int i = 0; i < n; ++i) ynew[i] = s->y_prev[i] + z[2 * n + i];
            if (all_finite(ynew, n)) recomputed = 1;
        }
        s->faccon = faccon;
        s->theta = theta;
    }
    if (recomputed) {
        dense_coeffs(s, z);
        s->h_dense = h;
    } else {
        /* interpolate the accepted step itself, not a polynomial of an earlier redo */
        memcpy(s->b, s->b_step, sizeof(double) * 3 * n);
        s->h_dense = s->h_step;
        r5_dense(s, t_new, ynew);
    }
    s->t = t_new;
    memcpy(s->y, ynew, sizeof(double) * n);
    if (eval_f(s, s->t, s->y, fnew) == 0) memcpy(s->f0, fnew, sizeof(double) * n);
    else s->status = R5_NONFINITE;
    s->lu_ok = 0;
    return recomputed;
}
