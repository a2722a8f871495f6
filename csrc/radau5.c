/* Radau IIA with 3 or 5 stages; see radau5.h for the method and its sources. */
#include "radau5.h"

#include <complex.h>
#include <pthread.h>
#include <float.h>
#include <math.h>
#include <string.h>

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

/* ------------------------------------------------------------------ tableau */

/* Value of the polynomial sum_k p[k] x^k (degree d) at complex x. */
static double complex cpoly_eval(const double *p, int d, double complex x) {
    double complex v = p[d];
    for (int k = d - 1; k >= 0; --k) v = v * x + p[k];
    return v;
}

/* x = M^{-1} b for the row-major m x m matrix M (copied), by the LU above. */
static int solve_small(const double *M, int m, double *b) {
    double a[R5_SMAX * R5_SMAX];
    int piv[R5_SMAX];
    memcpy(a, M, sizeof(double) * m * m);
    if (lu_factor_inl(a, m, piv)) return 1;
    lu_solve_inl(a, m, piv, b);
    return 0;
}

/* inv = M^{-1}, row-major m x m. */
static int invert_small(const double *M, int m, double *inv) {
    double col[R5_SMAX];
    for (int j = 0; j < m; ++j) {
        for (int i = 0; i < m; ++i) col[i] = (i == j);
        if (solve_small(M, m, col)) return 1;
        for (int i = 0; i < m; ++i) inv[i * m + j] = col[i];
    }
    return 0;
}

/* Eigenvector v of the row-major s x s matrix M for the eigenvalue mu, normalized to
 * v[s-1] = 1: the first s - 1 rows of (M - mu I) v = 0 solved for v[0..s-2]; *res is the
 * last row's residual (M v)[s-1] - mu, zero for an exact eigenpair. */
static int eigenvector(const double *M, int s, double complex mu, double complex *v, double complex *res) {
    double complex a[R5_SMAX * R5_SMAX];
    int piv[R5_SMAX];
    const int m = s - 1;
    for (int r = 0; r < m; ++r) {
        for (int c = 0; c < m; ++c) a[r * m + c] = M[r * s + c] - (r == c ? mu : 0.0);
        v[r] = -M[r * s + m];
    }
    if (clu_factor(a, m, piv)) return 1;
    clu_solve(a, m, piv, v);
    v[m] = 1.0;
    double complex acc = 0.0;
    for (int c = 0; c < s; ++c) acc += M[m * s + c] * v[c];
    *res = acc - mu;
    return 0;
}

/* An eigenpair (mu, v) of M near mu0, consistent with M to rounding: the secant method on
 * the last row's residual of eigenvector(), from mu0 (the root of the stability
 * function's denominator, which M reproduces only up to its own rounding). */
static int eigenpair(const double *M, int s, double complex *mu, double complex *v) {
    double complex m0 = *mu, m1 = *mu * (1.0 + 1e-9), r0, r1;
    if (eigenvector(M, s, m0, v, &r0)) return 1;
    for (int it = 0; it < 8; ++it) {
        if (eigenvector(M, s, m1, v, &r1)) return 1;
        if (r1 == r0 || r1 == 0.0) break;
        double complex m2 = m1 - r1 * (m1 - m0) / (r1 - r0);
        m0 = m1; r0 = r1; m1 = m2;
        if (cabs(m1 - m0) <= 4.0 * DBL_EPSILON * cabs(m1)) break;
    }
    *mu = m1;
    return eigenvector(M, s, m1, v, &r1);
}

/* P_s(u) - P_{s-1}(u) (Legendre polynomials, by their three-term recurrence) at
 * u = 2x - 1: its zeros are the nodes of Radau IIA with s stages. */
static double radau_node_poly(int s, double x) {
    const double u = 2.0 * x - 1.0;
    double pm = 1.0, p = u; /* P_0, P_1 */
    for (int k = 1; k < s; ++k) {
        double pn = ((2 * k + 1) * u * p - k * pm) / (k + 1);
        pm = p;
        p = pn;
    }
    return p - pm;
}

/* Nodes: the zeros of P_s(2x-1) - P_{s-1}(2x-1), all simple and in (0, 1]; c[s-1] = 1
 * exactly, the others by bisection between the sign changes on a grid. A = C V^{-1} with
 * C_iq = c_i^(q+1)/(q+1), V_jq = c_j^q (the collocation conditions). The eigenvalues of
 * A^{-1} are the roots of det(I - z A) = sum_j q_j z^j, the denominator of the method's
 * stability function, the (s-1, s) Pade approximant of exp:
 * q_j = (-1)^j (2s-1-j)! s! / ((2s-1)! j! (s-j)!); found by Durand-Kerner iteration,
 * then each made an eigenpair of the computed A^{-1} (eigenpair()). Error weights: the embedded formula y0 + h (g0 f(t0, y0) +
 * sum bh_i f(Y_i)) of order s (sum_i bh_i c_i^q = 1/(q+1) - g0 [q = 0], q < s) gives
 * e = (bh - b) A^{-1}, b the last row of A. */
int r5_make_tableau(int s, r5_tableau *tab) {
    if (s != 3 && s != 5) return 1;
    memset(tab, 0, sizeof *tab);
    tab->s = s;
    tab->npair = (s - 1) / 2;
    double fact[2 * R5_SMAX + 1];
    fact[0] = 1.0;
    for (int k = 1; k <= 2 * R5_SMAX; ++k) fact[k] = fact[k - 1] * k;
    /* nodes */
    const int grid = 4096;
    int nc = 0;
    double xl = 0.0, fl = radau_node_poly(s, 0.0);
    for (int g = 1; g < grid && nc < s - 1; ++g) {
        double xr = (double)g / grid, fr = radau_node_poly(s, xr);
        if ((fl < 0.0) != (fr < 0.0)) {
            double a = xl, b = xr, fa = fl;
            for (;;) {
                double mid = 0.5 * (a + b);
                if (mid <= a || mid >= b) break;
                double fm = radau_node_poly(s, mid);
                if (fm == 0.0) { a = b = mid; break; }
                if ((fm < 0.0) == (fa < 0.0)) { a = mid; fa = fm; } else b = mid;
            }
            tab->c[nc++] = fabs(radau_node_poly(s, a)) <= fabs(radau_node_poly(s, b)) ? a : b;
        }
        xl = xr; fl = fr;
    }
    if (nc != s - 1) return 1;
    tab->c[s - 1] = 1.0;
    /* Butcher matrix and its inverse */
    double V[R5_SMAX * R5_SMAX], Vi[R5_SMAX * R5_SMAX], Ai[R5_SMAX * R5_SMAX];
    for (int j = 0; j < s; ++j)
        for (int q = 0; q < s; ++q) V[j * s + q] = pow(tab->c[j], q);
    if (invert_small(V, s, Vi)) return 1;
    for (int i = 0; i < s; ++i)
        for (int j = 0; j < s; ++j) {
            double acc = 0.0;
            for (int q = 0; q < s; ++q) acc += pow(tab->c[i], q + 1) / (q + 1) * Vi[q * s + j];
            tab->A[i * s + j] = acc;
        }
    if (invert_small(tab->A, s, Ai)) return 1;
    /* eigenvalues of A^{-1}: roots of the monic q(z) / q_s */
    double q[R5_SMAX + 1];
    for (int j = 0; j <= s; ++j)
        q[j] = ((j % 2) ? -1.0 : 1.0) * fact[2 * s - 1 - j] * fact[s] / (fact[2 * s - 1] * fact[j] * fact[s - j]);
    const double qs = q[s];
    for (int j = 0; j <= s; ++j) q[j] /= qs;
    double complex z[R5_SMAX];
    const double complex w0 = 0.4 + 0.9 * I;
    double complex w = 1.0;
    for (int k = 0; k < s; ++k) { w *= w0; z[k] = 5.0 * w; }
    for (int it = 0; it < 500; ++it) {
        double change = 0.0;
        for (int k = 0; k < s; ++k) {
            double complex den = 1.0;
            for (int l = 0; l < s; ++l)
                if (l != k) den *= z[k] - z[l];
            double complex dz = cpoly_eval(q, s, z[k]) / den;
            z[k] -= dz;
            change = fmax(change, cabs(dz) / cabs(z[k]));
        }
        if (change < 1e-15) break;
    }
    /* the real root (smallest |imaginary part|), then the roots with positive imaginary
     * parts, by increasing imaginary part */
    int kr = 0;
    for (int k = 1; k < s; ++k)
        if (fabs(cimag(z[k])) < fabs(cimag(z[kr]))) kr = k;
    double gam = creal(z[kr]);
    double complex mus[(R5_SMAX - 1) / 2];
    int np = 0;
    for (int k = 0; k < s; ++k)
        if (k != kr && cimag(z[k]) > 0.0) mus[np++] = z[k];
    if (np != tab->npair) return 1;
    for (int a = 0; a < np; ++a)
        for (int b = a + 1; b < np; ++b)
            if (cimag(mus[b]) < cimag(mus[a])) { double complex t = mus[a]; mus[a] = mus[b]; mus[b] = t; }
    /* eigenbasis T = [v_real, Re v_1, Im v_1, ...] */
    double complex v[R5_SMAX], mu = gam;
    if (eigenpair(Ai, s, &mu, v)) return 1;
    gam = creal(mu);
    for (int r = 0; r < s; ++r) tab->T[r * s] = creal(v[r]);
    for (int a = 0; a < np; ++a) {
        if (eigenpair(Ai, s, &mus[a], v)) return 1;
        for (int r = 0; r < s; ++r) {
            tab->T[r * s + 1 + 2 * a] = creal(v[r]);
            tab->T[r * s + 2 + 2 * a] = cimag(v[r]);
        }
        tab->alp[a] = creal(mus[a]);
        tab->bet[a] = cimag(mus[a]);
    }
    if (invert_small(tab->T, s, tab->Ti)) return 1;
    tab->gam = gam;
    tab->g0 = 1.0 / gam;
    /* error weights */
    double M[R5_SMAX * R5_SMAX], bh[R5_SMAX];
    for (int r = 0; r < s; ++r) {
        for (int i = 0; i < s; ++i) M[r * s + i] = pow(tab->c[i], r);
        bh[r] = 1.0 / (r + 1) - (r == 0 ? tab->g0 : 0.0);
    }
    if (solve_small(M, s, bh)) return 1;
    for (int j = 0; j < s; ++j) {
        double acc = 0.0;
        for (int i = 0; i < s; ++i) acc += (bh[i] - tab->A[(s - 1) * s + i]) * Ai[i * s + j];
        tab->e[j] = acc;
    }
    /* the defect estimate: for the 5-stage method only (radau5.h); the 3-stage method's
     * embedded estimate (of order 3, two orders below the method) holds non-smooth steps
     * to the tolerance on its own */
    tab->defect_weight = s == 5 ? 1.0 : 0.0;
    tab->defect_theta = 0.5;
    /* dense output: V_kj = c_k^(j+1) */
    for (int k = 0; k < s; ++k)
        for (int j = 0; j < s; ++j) V[k * s + j] = pow(tab->c[k], j + 1);
    if (invert_small(V, s, tab->vinv)) return 1;
    for (int k = 0; k < s; ++k) {
        double u = 0.0, du = 0.0;
        for (int j = 0; j < s; ++j) {
            u += pow(tab->defect_theta, j + 1) * tab->vinv[j * s + k];
            du += (j + 1) * pow(tab->defect_theta, j) * tab->vinv[j * s + k];
        }
        tab->defect_u[k] = u;
        tab->defect_du[k] = du;
    }
    return 0;
}

/* The stage system (I - h A (x) J) dZ = r is solved in the eigenbasis of A^{-1}:
 * A^{-1} = T diag(gam, [[alp_p, bet_p], [-bet_p, alp_p]]) T^{-1} splits it (Hairer &
 * Wanner II, IV.8) into one real system (gam/h I - J) and one complex system
 * ((alp_p - i bet_p)/h I - J) per pair p, each of size n. Build and factor them. */
static int factor(r5_solver *s, double h) {
    const int n = s->n, np = s->tab.npair;
    double g = s->tab.gam / h;
    for (int r = 0; r < n; ++r)
        for (int k = 0; k < n; ++k) s->M1[r * n + k] = (r == k ? g : 0.0) - s->J[r + n * k];
    s->st.nlu++;
    int bad = lu_factor(s->M1, n, s->piv1);
    for (int p = 0; p < np && !bad; ++p) {
        double complex c = (s->tab.alp[p] - I * s->tab.bet[p]) / h;
        for (int r = 0; r < n; ++r)
            for (int k = 0; k < n; ++k) s->M2[p][r * n + k] = (r == k ? c : 0.0) - s->J[r + n * k];
        bad = clu_factor(s->M2[p], n, s->piv2[p]);
    }
    if (bad) {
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
    const int n = s->n, ns = s->tab.s;
    const double *vi = s->tab.vinv;
    for (int j = 0; j < ns; ++j)
        for (int i = 0; i < n; ++i) {
            double acc = 0.0;
            for (int k = 0; k < ns; ++k) acc += vi[j * ns + k] * z[k * n + i];
            s->b[j * n + i] = acc;
        }
}

/* sum_j b_j theta^(j+1) for component i of the last step's polynomial (Horner). */
static inline double dense_poly(const r5_solver *s, double th, int i) {
    const int n = s->n;
    double v = 0.0;
    for (int j = s->tab.s - 1; j >= 0; --j) v = (v + s->b[j * n + i]) * th;
    return v;
}

void r5_dense(const r5_solver *s, double t, double *y) {
    double th = (t - s->t_prev) / s->h_dense;
    for (int i = 0; i < s->n; ++i) y[i] = s->y_prev[i] + dense_poly(s, th, i);
}

/* Simplified Newton iteration for the stage increments z (s n, in/out) of the step
 * (t0, y0, h), with the factors of factor(). Returns 0 when converged (nit = iterations used),
 * 1 when it diverges or converges too slowly (*hfac: suggested step factor), 2 when f
 * fails or gives non-finite values. ns: the stage count, a constant in each caller
 * (newton() below), so that the stage loops unroll. */
static inline __attribute__((always_inline)) int newton_ns(r5_solver *s, double t0, const double *y0,
                                                           double h, double *z, int *nit, double *hfac,
                                                           const int ns) {
    const int n = s->n, m = ns * n, itmax = s->opt.newton_max, np = (ns - 1) / 2;
    const double *T = s->tab.T, *Ti = s->tab.Ti;
    double scal[R5_NMAX], F[R5_SMAX * R5_NMAX], w[R5_SMAX * R5_NMAX], dw[R5_SMAX * R5_NMAX];
    double dz[R5_SMAX * R5_NMAX], yk[R5_NMAX], scal3[R5_SMAX * R5_NMAX];
    double complex u[R5_NMAX];
    const double gh = s->tab.gam / h;
    for (int i = 0; i < n; ++i) scal[i] = s->atol_int[i] + s->rtol_int * fabs(y0[i]);
    for (int k = 0; k < ns; ++k)
        for (int i = 0; i < n; ++i) scal3[k * n + i] = scal[i];
    /* W = (T^{-1} (x) I) Z */
    for (int k = 0; k < ns; ++k)
        for (int i = 0; i < n; ++i) {
            double acc = 0.0;
            for (int l = 0; l < ns; ++l) acc += Ti[k * ns + l] * z[l * n + i];
            w[k * n + i] = acc;
        }
    double faccon = pow(fmax(s->faccon, DBL_EPSILON), 0.8);
    double theta = s->opt.theta_jac, dyno_old = 1.0, thq_old = 1.0;
    for (int it = 0; it < itmax; ++it) {
        for (int k = 0; k < ns; ++k) {
            for (int i = 0; i < n; ++i) yk[i] = y0[i] + z[k * n + i];
            if (eval_f(s, t0 + s->tab.c[k] * h, yk, F + k * n)) return 2;
        }
        /* residual in W coordinates: (T^{-1} (x) I) F - (Lambda/h (x) I) W, then the
         * real block and the complex blocks solved */
        for (int k = 0; k < ns; ++k)
            for (int i = 0; i < n; ++i) {
                double acc = 0.0;
                for (int l = 0; l < ns; ++l) acc += Ti[k * ns + l] * F[l * n + i];
                dw[k * n + i] = acc;
            }
        for (int i = 0; i < n; ++i) dw[i] -= gh * w[i];
        lu_solve(s->M1, n, s->piv1, dw);
        for (int p = 0; p < np; ++p) {
            const double ah = s->tab.alp[p] / h, bh = s->tab.bet[p] / h;
            double *d2 = dw + (1 + 2 * p) * n, *d3 = d2 + n;
            const double *w2 = w + (1 + 2 * p) * n, *w3 = w2 + n;
            for (int i = 0; i < n; ++i)
                u[i] = (d2[i] - ah * w2[i] - bh * w3[i]) + I * (d3[i] + bh * w2[i] - ah * w3[i]);
            clu_solve(s->M2[p], n, s->piv2[p], u);
            for (int i = 0; i < n; ++i) {
                d2[i] = creal(u[i]);
                d3[i] = cimag(u[i]);
            }
        }
        for (int k = 0; k < ns; ++k)
            for (int i = 0; i < n; ++i) {
                double acc = 0.0;
                for (int l = 0; l < ns; ++l) acc += T[k * ns + l] * dw[l * n + i];
                dz[k * n + i] = acc;
            }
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
                    *hfac = 0.8 * pow(qnewt, -1.0 / (ns + 1.0 + itmax - 1 - it));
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

static int newton(r5_solver *s, double t0, const double *y0, double h, double *z, int *nit,
                  double *hfac) {
    if (s->tab.s == 3) return newton_ns(s, t0, y0, h, z, nit, hfac, 3);
    return newton_ns(s, t0, y0, h, z, nit, hfac, 5);
}

/* Full Newton on the coupled 3n x 3n stage system, for small n: each iteration takes
 * the Jacobian at every stage value, R5_FULL_NMAX bounds n. Used when simplified Newton
 * (one J at y0 for all stages) fails: near a point where the Jacobian varies by factors
 * over the stage values (e.g. a square-root law close to its branch point), simplified
 * Newton diverges at step sizes whose error would be acceptable, while Newton with the
 * stages' own Jacobians converges. Same collocation equations, same convergence
 * tolerance; z (s n) in/out. Returns 0 when converged (*nit iterations), 1 otherwise,
 * 2 when f or J fails. */
#define R5_FULL_NMAX 5
#define R5_FULL_ITMAX 8
static int newton_full(r5_solver *s, double t0, const double *y0, double h, double *z, int *nit) {
    const int n = s->n, ns = s->tab.s, m = ns * n;
    const double *A = s->tab.A;
    if (n > R5_FULL_NMAX) return 1;
    double scal[R5_NMAX], F[R5_SMAX * R5_FULL_NMAX], Jk[R5_SMAX][R5_FULL_NMAX * R5_FULL_NMAX];
    double M[R5_SMAX * R5_SMAX * R5_FULL_NMAX * R5_FULL_NMAX], r[R5_SMAX * R5_FULL_NMAX], yk[R5_FULL_NMAX];
    int piv[R5_SMAX * R5_FULL_NMAX];
    for (int i = 0; i < n; ++i) scal[i] = s->atol_int[i] + s->rtol_int * fabs(y0[i]);
    double dyno_old = 0.0;
    int rises = 0;
    for (int it = 0; it < R5_FULL_ITMAX; ++it) {
        for (int k = 0; k < ns; ++k) {
            double tk = t0 + s->tab.c[k] * h;
            for (int i = 0; i < n; ++i) yk[i] = y0[i] + z[k * n + i];
            if (eval_f(s, tk, yk, F + k * n)) return 2;
            s->st.njev++;
            if (s->jac(s->ctx, tk, yk, Jk[k]) != 0 || !all_finite(Jk[k], n * n)) return 2;
        }
        /* residual r = h (A (x) I) F - Z and matrix I - h (A (x) I) diag(J_k), row-major */
        for (int k = 0; k < ns; ++k)
            for (int i = 0; i < n; ++i) {
                const int row = k * n + i;
                double acc = 0.0;
                for (int l = 0; l < ns; ++l) acc += A[k * ns + l] * F[l * n + i];
                r[row] = h * acc - z[row];
                for (int l = 0; l < ns; ++l) {
                    const double ha = h * A[k * ns + l];
                    for (int j = 0; j < n; ++j)
                        M[row * m + l * n + j] = (row == l * n + j ? 1.0 : 0.0) - ha * Jk[l][i + n * j];
                }
            }
        s->st.nlu++;
        if (lu_factor(M, m, piv)) return 1;
        lu_solve(M, m, piv, r);
        double acc = 0.0;
        for (int k = 0; k < ns; ++k)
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

/* Scaled defect estimate of a converged step: (I - h g0 J)^{-1} h (u'(t) - f(t, u(t))) at
 * t = t0 + theta h, u the collocation polynomial through the stages z (zero at the nodes;
 * its size between them is the step's error, of order h^(s+1) where the solution is
 * smooth and detected where it is not). Returns -1 if f fails there. */
static double estimate_defect(r5_solver *s, double t0, const double *y0, double h, const double *z,
                              const double *scal) {
    const int n = s->n, ns = s->tab.s;
    double u[R5_NMAX], du[R5_NMAX], fu[R5_NMAX], v[R5_NMAX];
    for (int i = 0; i < n; ++i) {
        double val = 0.0, der = 0.0;
        for (int k = 0; k < ns; ++k) {
            val += s->tab.defect_u[k] * z[k * n + i];
            der += s->tab.defect_du[k] * z[k * n + i];
        }
        u[i] = y0[i] + val;
        du[i] = der; /* h u' */
    }
    if (eval_f(s, t0 + s->tab.defect_theta * h, u, fu)) return -1.0;
    const double sc = 1.0 / (h * s->tab.g0); /* h (u' - f) scaled as in estimate_error */
    for (int i = 0; i < n; ++i) v[i] = (du[i] - h * fu[i]) * sc;
    lu_solve(s->M1, n, s->piv1, v);
    return rms_scaled(v, scal, n);
}

/* Scaled error estimate of a converged step (Hairer's filtered estimate, and for the
 * 5-stage method the larger of it and the defect estimate). */
static double estimate_error(r5_solver *s, double t0, const double *y0, const double *f0, double h,
                             const double *z, int refine) {
    const int n = s->n;
    double v[R5_NMAX], ez[R5_NMAX], scal[R5_NMAX], tmp[R5_NMAX], ft[R5_NMAX];
    const int ns = s->tab.s;
    const double g0 = s->tab.g0;
    for (int i = 0; i < n; ++i) {
        double acc = 0.0;
        for (int k = 0; k < ns; ++k) acc += s->tab.e[k] * z[k * n + i];
        ez[i] = acc;
        v[i] = g0 * h * f0[i] + ez[i];
        double y1 = y0[i] + z[(ns - 1) * n + i];
        scal[i] = s->atol_int[i] + s->rtol_int * fmax(fmax(fabs(y0[i]), fabs(y1)), s->wfloor[i]);
    }
    /* I - h g0 J = h g0 (gam/h I - J) with gam = 1/g0: reuse the real factor */
    const double sc = 1.0 / (h * g0);
    for (int i = 0; i < n; ++i) v[i] *= sc;
    lu_solve(s->M1, n, s->piv1, v);
    double err = rms_scaled(v, scal, n);
    if (refine && err >= 1.0 && isfinite(err)) {
        /* a second filtering, through f at the perturbed point, removes the growth of
         * the estimate for very stiff components (Hairer & Wanner II, IV.8) */
        for (int i = 0; i < n; ++i) tmp[i] = y0[i] + v[i];
        if (eval_f(s, t0, tmp, ft) == 0) {
            for (int i = 0; i < n; ++i) v[i] = (g0 * h * ft[i] + ez[i]) * sc;
            lu_solve(s->M1, n, s->piv1, v);
            err = rms_scaled(v, scal, n);
        }
    }
    if (s->tab.defect_weight > 0.0 && isfinite(err)) {
        const double ed = estimate_defect(s, t0, y0, h, z, scal);
        err = ed < 0.0 ? INFINITY : fmax(err, s->tab.defect_weight * ed);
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
    opt->stages = 3;
    opt->max_steps = 1000000;
    (void)n;
}

/* The tableaux, computed once per process (the same numbers for every run; 16-51 us each,
 * against ~1 ms for the shortest paper run). */
static r5_tableau TABLEAU[2];
static int TABLEAU_OK[2];
static pthread_once_t TABLEAU_ONCE = PTHREAD_ONCE_INIT;

static void tableaux_init(void) {
    TABLEAU_OK[0] = r5_make_tableau(3, &TABLEAU[0]) == 0;
    TABLEAU_OK[1] = r5_make_tableau(5, &TABLEAU[1]) == 0;
}

static const r5_tableau *tableau_of(int stages) {
    pthread_once(&TABLEAU_ONCE, tableaux_init);
    const int k = stages == 3 ? 0 : stages == 5 ? 1 : -1;
    return k >= 0 && TABLEAU_OK[k] ? &TABLEAU[k] : NULL;
}

int r5_init(r5_solver *s, int n, r5_fun f, r5_jac jac, void *ctx, const r5_options *opt,
            double t0, const double *y0) {
    memset(s, 0, sizeof *s);
    s->status = R5_BAD_INPUT;
    if (n < 1 || n > R5_NMAX || !f || !jac || !opt) return R5_BAD_INPUT;
    if (!(opt->rtol > 0.0) || !isfinite(opt->rtol) || opt->newton_max < 1 || opt->max_steps < 1)
        return R5_BAD_INPUT;
    const r5_tableau *tab = tableau_of(opt->stages);
    if (!tab) return R5_BAD_INPUT;
    s->tab = *tab;
    for (int i = 0; i < n; ++i)
        if (!(opt->atol[i] > 0.0) || !isfinite(opt->atol[i])) return R5_BAD_INPUT;
    if (!isfinite(t0) || !all_finite(y0, n)) return R5_BAD_INPUT;
    s->n = n; s->f = f; s->jac = jac; s->ctx = ctx; s->opt = *opt;
    s->t = t0;
    memcpy(s->y, y0, sizeof(double) * n);
    s->t_prev = t0;
    memcpy(s->y_prev, y0, sizeof(double) * n);
    s->h_dense = 1.0;
    /* The local error estimate is held to rtol/atol as given, as scipy's Radau does.
     * (Hairer's RADAU5 relaxes them to rtol' = 0.1 rtol^(2/3); on the closed loop that
     * made the error at a given rtol ~10x that of scipy at the same rtol, and the
     * square-root law amplifies state errors further, so rtol is taken literally.) */
    s->rtol_int = opt->rtol;
    for (int i = 0; i < n; ++i) s->atol_int[i] = opt->atol[i];
    s->fnewt = fmax(10.0 * DBL_EPSILON / s->rtol_int, fmin(0.03, sqrt(s->rtol_int)));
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
        /* the error estimate is of order s: local error ~ h^(s+1) */
        h1 = dm <= 1e-15 ? fmax(1e-6, h0 * 1e-3) : pow(0.01 / dm, 1.0 / (s->tab.s + 1));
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
    memset(s->b, 0, sizeof(double) * s->tab.s * n);
    for (int i = 0; i < n; ++i) s->b[i] = y1[i] - s->y[i];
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

/* step_floors: the error norm's floors w at the current point (0 without r5_floor, or
 * where it fails or gives a value that is not finite). */
static void step_floors(r5_solver *s) {
    const int n = s->n;
    if (!s->floor || s->floor(s->ctx, s->t, s->y, s->wfloor) != 0) {
        memset(s->wfloor, 0, sizeof(double) * n);
        return;
    }
    for (int i = 0; i < n; ++i)
        if (!(isfinite(s->wfloor[i]) && s->wfloor[i] > 0.0)) s->wfloor[i] = 0.0;
}

int r5_step(r5_solver *s, double t_stop) {
    if (s->status != R5_OK) return s->status;
    const int n = s->n, ns = s->tab.s;
    const double expo = 1.0 / (ns + 1); /* of the step-size control: err ~ h^(s+1) */
    double z[R5_SMAX * R5_NMAX];
    int jac_fresh = 0; /* J was evaluated at the current point in this call */
    int at_floor = 0;  /* a step at the floor was attempted in this call */
    s->hit_stop = 0;
    if (!(s->h > 0.0)) s->h = r5_initial_step(s, t_stop - s->t);
    step_floors(s);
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
        double hmin = r5_step_floor(s->t);
        if (!clip && h < hmin) {
            /* a proposal below the floor (e.g. kept from a field's square-root
             * approach across an event) is tried once at the floor; the run stops
             * only when the error control rejects a step at the floor itself */
            if (at_floor) return s->status = R5_STEP_TOO_SMALL;
            h = hmin;
            at_floor = 1;
        }
        if (!(h > 0.0)) return s->status = R5_STEP_TOO_SMALL;
        if (clip && !isfinite(s->tab.gam / h)) return tiny_step(s, t_stop, h);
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
            for (int k = 0; k < ns; ++k) {
                double th = (s->t + s->tab.c[k] * h - s->t_prev) / s->h_dense;
                for (int i = 0; i < n; ++i) z[k * n + i] = dense_poly(s, th, i) + s->y_prev[i] - s->y[i];
            }
        } else {
            memset(z, 0, sizeof(double) * ns * n);
        }
        int nit = 0;
        double hfac = 0.5;
        double z_start[R5_SMAX * R5_NMAX];
        memcpy(z_start, z, sizeof(double) * ns * n);
        int rc = newton(s, s->t, s->y, h, z, &nit, &hfac);
        if (rc == 1 && n <= R5_FULL_NMAX) {
            memcpy(z, z_start, sizeof(double) * ns * n);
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
        double quot = fmax(qmin, fmin(qmax, pow(err, expo) / fac));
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
                double facgus = (s->h_acc / h) * pow(err * err / s->err_acc, expo) / s->opt.safe;
                facgus = fmax(qmin, fmin(qmax, facgus));
                quot = fmax(quot, facgus);
                hnew = h / quot;
            }
            s->h_acc = h;
            s->err_acc = fmax(1e-2, err);
            s->gus_ok = 1;
            double y1[R5_NMAX], f1[R5_NMAX];
            for (int i = 0; i < n; ++i) y1[i] = s->y[i] + z[(ns - 1) * n + i];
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
    const int n = s->n, ns = s->tab.s;
    if (t_new > s->t_step_end) t_new = s->t_step_end; /* before h: the step must end at s->t */
    double h = t_new - s->t_prev;
    double z[R5_SMAX * R5_NMAX], ynew[R5_NMAX], fnew[R5_NMAX];
    if (t_new == s->t) return 1; /* nothing to change */
    if (!s->redone) {
        memcpy(s->b_step, s->b, sizeof(double) * ns * n);
        s->h_step = s->h_dense;
        s->redone = 1;
    }
    int recomputed = 0;
    if (h > 0.0 && factor(s, h) == 0) {
        for (int k = 0; k < ns; ++k) {
            double tk = s->t_prev + s->tab.c[k] * h;
            r5_dense(s, tk, ynew);
            for (int i = 0; i < n; ++i) z[k * n + i] = ynew[i] - s->y_prev[i];
        }
        int nit = 0;
        double hfac = 0.5;
        double faccon = s->faccon, theta = s->theta;
        if (newton(s, s->t_prev, s->y_prev, h, z, &nit, &hfac) == 0) {
            for (int i = 0; i < n; ++i) ynew[i] = s->y_prev[i] + z[(ns - 1) * n + i];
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
        memcpy(s->b, s->b_step, sizeof(double) * ns * n);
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
