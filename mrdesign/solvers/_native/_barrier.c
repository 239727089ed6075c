/* Problem 1's barrier method (mrdesign/solvers/barrier.py, _newton) for one block at a time, in C.
 *
 * The same algorithm step for step as the numpy driver, which runs every block in lockstep
 * with masks; the blocks are independent, so here each runs to its end in turn. The numpy
 * path is the reference and the fallback: any trouble here (a non-finite value, a singular
 * Newton system, an eigenvalue iteration that does not converge, the interior left) returns
 * a non-zero status and the caller reruns the whole batch in numpy, which then behaves as it
 * always has. Built by setuptools as an optional extension and called through ctypes
 * (mrdesign/solvers/ckernel.py); it is a module only so that pip can build and place it.
 *
 * Row-major arrays: S0 (nb, s, s), a and b (nb, n, s), eff (nb, n) bytes, x (nb, n + 1). */

#include <Python.h>
#include <math.h>
#include <string.h>

#include "_dense.h"

#define MAXV 65

enum { OK = 0, E_START = 1, E_NUMERIC = 2, E_SINGULAR = 3, E_EIG = 4, E_LINE = 5,
       E_INTERIOR = 6, E_SIZE = 7 };

/* Solve A y = R (nv×nv, two right-hand sides in columns of R, nv×2) by LU with partial
 * pivoting, A destroyed; 0 for an exactly singular A (numpy's solve raises then) */
static int lu_solve2(int nv, double *A, double *R)
{
    for (int k = 0; k < nv; k++) {
        int p = k;
        double best = fabs(A[k * nv + k]);
        for (int i = k + 1; i < nv; i++)
            if (fabs(A[i * nv + k]) > best) {
                best = fabs(A[i * nv + k]);
                p = i;
            }
        if (best == 0.0)
            return 0;
        if (p != k) {
            for (int j = 0; j < nv; j++) {
                double t = A[k * nv + j];
                A[k * nv + j] = A[p * nv + j];
                A[p * nv + j] = t;
            }
            for (int j = 0; j < 2; j++) {
                double t = R[k * 2 + j];
                R[k * 2 + j] = R[p * 2 + j];
                R[p * 2 + j] = t;
            }
        }
        double piv = A[k * nv + k];
        for (int i = k + 1; i < nv; i++) {
            double f = A[i * nv + k] / piv;
            if (f == 0.0)
                continue;
            for (int j = k + 1; j < nv; j++)
                A[i * nv + j] -= f * A[k * nv + j];
            R[i * 2] -= f * R[k * 2];
            R[i * 2 + 1] -= f * R[k * 2 + 1];
        }
    }
    for (int k = nv - 1; k >= 0; k--) {
        for (int j = 0; j < 2; j++) {
            double sum = R[k * 2 + j];
            for (int i = k + 1; i < nv; i++)
                sum -= A[k * nv + i] * R[i * 2 + j];
            R[k * 2 + j] = sum / A[k * nv + k];
        }
    }
    return 1;
}

/* the linear part of the slack: v0 Jγ - (T + T'), T = Σ_i v_i a_i b_i' */
static void lin(int n, int s, int g0, int g1, const double *a, const double *b,
                const double *v, double *out)
{
    memset(out, 0, sizeof(double) * s * s);
    for (int i = 0; i < n; i++) {
        double vi = v[1 + i];
        if (vi == 0.0)
            continue;
        const double *ai = a + i * s, *bi = b + i * s;
        for (int p = 0; p < s; p++) {
            double f = vi * ai[p];
            if (f == 0.0)
                continue;
            for (int q = 0; q < s; q++)
                out[p * s + q] -= f * bi[q];
        }
    }
    for (int p = 0; p < s; p++)
        for (int q = 0; q < p; q++) {
            double t = out[p * s + q] + out[q * s + p];
            out[p * s + q] = t;
            out[q * s + p] = t;
        }
    for (int p = 0; p < s; p++)
        out[p * s + p] *= 2.0;
    for (int p = g0; p < g1; p++)
        out[p * s + p] += v[0];
}

static int finite_all(int k, const double *v)
{
    for (int i = 0; i < k; i++)
        if (!isfinite(v[i]))
            return 0;
    return 1;
}

/* _step_length of barrier.py for one block */
static double step_length(int s, const double *lam, double slope, double alpha0,
                          int line_steps, double step_cap)
{
    double lo = lam[0];
    for (int j = 1; j < s; j++)
        if (lam[j] < lo)
            lo = lam[j];
    double amax = lo < 0 ? -1.0 / fmin(lo, -1e-300) : INFINITY;
    double lo_b = 0.0, hi_b = fmin(amax, step_cap);
    double alpha = fmin(alpha0, 0.5 * hi_b);
    for (int it = 0; it < line_steps; it++) {
        double d1 = slope, d2 = 0.0;
        for (int j = 0; j < s; j++) {
            double q = lam[j] / (alpha * lam[j] + 1.0);
            d1 -= q;
            d2 += q * q;
        }
        if (d1 < 0)
            lo_b = alpha;
        else
            hi_b = alpha;
        double nw = alpha - d1 / fmax(d2, 1e-300);
        alpha = (nw > lo_b && nw < hi_b) ? nw : 0.5 * (lo_b + hi_b);
    }
    return alpha >= amax ? 0.5 * (lo_b + amax) : alpha;
}

/* One block: the barrier method from x (n + 1 entries, updated), as barrier._newton.
 * *steps: the step at which it finished (max_steps when it did not); *finished. */
static int newton_block(int n, int s, int g0, int g1, const double *S0, const double *a,
                        const double *b, const unsigned char *eff, double *x,
                        const double *opt, int *steps, int *finished)
{
    const double tol = opt[MRD_B_tol], centred = opt[MRD_B_centred], growth = opt[MRD_B_growth];
    const double step_cap = opt[MRD_B_step_cap], t_floor = opt[MRD_B_t_floor];
    const int max_steps = (int)opt[MRD_B_max_steps], line_steps = (int)opt[MRD_B_line_steps];
    const int halvings = (int)opt[MRD_B_halvings];
    const int nv = n + 1;
    const double m = (double)s;
    double S[MAXS * MAXS], L[MAXS * MAXS], Li[MAXS * MAXS], U[MAXS * MAXS];
    double dS[MAXS * MAXS], W[MAXS * MAXS], lam[MAXS];
    double Ua[MAXV * MAXS], Ub[MAXV * MAXS];
    double H[MAXV * MAXV], g[MAXV], R[MAXV * 2], d[MAXV], dx[MAXV];
    double t = -1.0;

    lin(n, s, g0, g1, a, b, x, S);
    for (int i = 0; i < s * s; i++)
        S[i] += S0[i];
    if (!chol(s, S, L))
        return E_START;
    *finished = 0;
    for (int step = 1; step <= max_steps; step++) {
        tri_inv(s, L, Li);
        /* U = Li' Li */
        for (int p = 0; p < s; p++)
            for (int q = 0; q <= p; q++) {
                double sum = 0.0;
                for (int k = p; k < s; k++)
                    sum += Li[k * s + p] * Li[k * s + q];
                U[p * s + q] = sum;
                U[q * s + p] = sum;
            }
        /* Ua = a U, Ub = b U */
        for (int i = 0; i < n; i++) {
            const double *ai = a + i * s, *bi = b + i * s;
            double *ua = Ua + i * s, *ub = Ub + i * s;
            for (int q = 0; q < s; q++) {
                ua[q] = 0.0;
                ub[q] = 0.0;
            }
            for (int p = 0; p < s; p++) {
                double fa = ai[p], fb = bi[p];
                if (fa == 0.0 && fb == 0.0)
                    continue;
                const double *Up = U + p * s;
                for (int q = 0; q < s; q++) {
                    ua[q] += fa * Up[q];
                    ub[q] += fb * Up[q];
                }
            }
        }
        /* the gradient and Hessian of -log det S (barrier.py, _Problem1.grad_hess) */
        double h00 = 0.0, g00 = 0.0;
        for (int p = g0; p < g1; p++) {
            g00 -= U[p * s + p];
            for (int q = g0; q < g1; q++)
                h00 += U[p * s + q] * U[p * s + q];
        }
        H[0] = h00;
        g[0] = g00;
        for (int i = 0; i < n; i++) {
            const double *ua = Ua + i * s, *ub = Ub + i * s;
            double hg = 0.0;
            for (int p = g0; p < g1; p++)
                hg += ub[p] * ua[p];
            hg *= -2.0;
            if (!eff[i])
                hg = 0.0;
            H[1 + i] = hg;
            H[(1 + i) * nv] = hg;
            for (int j = 0; j <= i; j++) {
                double aUa = 0.0, bUb = 0.0, aUb = 0.0, bUa = 0.0;
                if (eff[i] && eff[j]) {
                    const double *aj = a + j * s, *bj = b + j * s;
                    for (int p = 0; p < s; p++) {
                        aUa += ua[p] * aj[p];
                        bUb += ub[p] * bj[p];
                        aUb += ua[p] * bj[p];
                        bUa += ub[p] * aj[p];
                    }
                }
                double hij = 2.0 * (aUa * bUb + aUb * bUa);
                if (i == j) {
                    g[1 + i] = eff[i] ? 2.0 * aUb : 0.0;
                    if (!eff[i])
                        hij = 1.0;
                }
                H[(1 + i) * nv + 1 + j] = hij;
                H[(1 + j) * nv + 1 + i] = hij;
            }
        }
        if (!finite_all(nv * nv, H) || !finite_all(nv, g))
            return E_NUMERIC;
        /* (H⁻¹c, H⁻¹g), Jacobi-scaled (_Problem1.solve2) */
        double dmax = 0.0;
        for (int i = 0; i < nv; i++)
            if (H[i * nv + i] > dmax)
                dmax = H[i * nv + i];
        for (int i = 0; i < nv; i++)
            d[i] = 1.0 / sqrt(fmax(H[i * nv + i], 1e-30 * dmax + 1e-300));
        for (int i = 0; i < nv; i++) {
            for (int j = 0; j < nv; j++)
                H[i * nv + j] *= d[i] * d[j];
            H[i * nv + i] += 1e-13;
            R[i * 2] = i == 0 ? d[0] : 0.0;
            R[i * 2 + 1] = d[i] * g[i];
        }
        if (!lu_solve2(nv, H, R))
            return E_SINGULAR;
        double cHc, cHg, gHg = 0.0, gHc = 0.0;
        for (int i = 0; i < nv; i++) {
            R[i * 2] *= d[i];
            R[i * 2 + 1] *= d[i];
            gHc += g[i] * R[i * 2];
            gHg += g[i] * R[i * 2 + 1];
        }
        cHc = R[0];
        cHg = R[1];
        if (!finite_all(2 * nv, R))
            return E_NUMERIC;
        if (t < 0.0)
            t = fmax(-gHc / cHc, t_floor * m / fmax(fabs(x[0]), 1e-300));
        double lam2;
        for (;;) {
            lam2 = fmax(t * t * cHc + 2.0 * t * cHg + gHg, 0.0);
            if (!(lam2 / 2 <= centred))
                break;
            if (m / t <= tol * fmax(1.0, fabs(x[0]))) {
                *finished = 1;
                *steps = step;
                return OK;
            }
            t *= growth;
        }
        for (int i = 0; i < nv; i++)
            dx[i] = -(t * R[i * 2] + R[i * 2 + 1]);
        lin(n, s, g0, g1, a, b, dx, dS);
        /* eigenvalues of Li dS Li' (lower triangle: W = Li dS, then (W Li')_pq, q <= p) */
        double T[MAXS * MAXS];
        for (int p = 0; p < s; p++)
            for (int q = 0; q < s; q++) {
                double sum = 0.0;
                for (int k = 0; k <= p; k++)
                    sum += Li[p * s + k] * dS[k * s + q];
                T[p * s + q] = sum;
            }
        for (int p = 0; p < s; p++)
            for (int q = 0; q <= p; q++) {
                double sum = 0.0;
                for (int k = 0; k <= q; k++)
                    sum += T[p * s + k] * Li[q * s + k];
                W[p * s + q] = sum;
            }
        if (!eigvalsh(s, W, lam))
            return E_EIG;
        if (!finite_all(s, lam))
            return E_NUMERIC;
        double alpha = step_length(s, lam, t * dx[0], 1.0 / (1.0 + sqrt(lam2)), line_steps,
                                   step_cap);
        if (!isfinite(alpha))
            return E_LINE;
        int ok = 0;
        for (int h = 0; h < halvings; h++) {
            for (int i = 0; i < s * s; i++)
                W[i] = S[i] + alpha * dS[i];
            if (chol(s, W, L)) {
                ok = 1;
                break;
            }
            alpha *= 0.5;
        }
        if (!ok)
            return E_INTERIOR;
        memcpy(S, W, sizeof(double) * s * s);
        for (int i = 0; i < nv; i++)
            x[i] += alpha * dx[i];
        if (!finite_all(nv, x))
            return E_NUMERIC;
    }
    *steps = max_steps;
    return OK;
}

/* Every block of the batch; status[k] per block (0: ok). Returns the number of blocks
 * with a non-zero status. */
int mrd_newton_blocks(int nb, int n, int s, int g0, int g1, const double *S0,
                      const double *a, const double *b, const unsigned char *eff,
                      double *x, const double *opt, int n_opt, int *steps, int *finished,
                      int *status)
{
    int bad = 0;
    for (int k = 0; k < nb; k++) {
        if (n_opt != MRD_B_COUNT || s > MAXS || n + 1 > MAXV || s < 1 || g0 < 0 || g1 > s
                || g0 >= g1)
            status[k] = E_SIZE;
        else
            status[k] = newton_block(n, s, g0, g1, S0 + (size_t)k * s * s,
                                     a + (size_t)k * n * s, b + (size_t)k * n * s,
                                     eff + (size_t)k * n, x + (size_t)k * (n + 1), opt,
                                     steps + k, finished + k);
        bad += status[k] != OK;
    }
    return bad;
}

/* a module only so that pip builds and installs this file: the function above is reached
 * through ctypes */
static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_lib",
                                    "mrdesign's C kernels (called through ctypes)", -1, NULL,
                                    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__lib(void)
{
    return PyModule_Create(&module);
}
