/* Small dense linear algebra shared by mrdesign's C kernels (row-major, n <= MAXS). */

#ifndef MRDESIGN_DENSE_H
#define MRDESIGN_DENSE_H

#include <float.h>
#include <math.h>
#include <string.h>

#include "abi.h"

#define MAXS MRD_MAX_BLOCK

/* sqrt(a² + b²) without libm's hypot (a fifth of the QL iterations' time); scaled so that
 * it neither overflows nor underflows */
static inline double hyp(double a, double b)
{
    double x = fabs(a), y = fabs(b);
    double m = x > y ? x : y;
    if (m == 0.0)
        return 0.0;
    if (m > 1e150 || m < 1e-150) {
        x /= m;
        y /= m;
        return m * sqrt(x * x + y * y);
    }
    return sqrt(x * x + y * y);
}

/* lower Cholesky factor of symmetric A (its lower triangle); 0 when not positive definite */
static inline int chol(int s, const double *A, double *L)
{
    for (int i = 0; i < s; i++) {
        for (int j = 0; j <= i; j++) {
            double sum = A[i * s + j];
            for (int k = 0; k < j; k++)
                sum -= L[i * s + k] * L[j * s + k];
            if (i == j) {
                if (!(sum > 0.0))
                    return 0;
                L[i * s + i] = sqrt(sum);
            } else {
                L[i * s + j] = sum / L[j * s + j];
            }
        }
        for (int j = i + 1; j < s; j++)
            L[i * s + j] = 0.0;
    }
    return 1;
}

/* Li = L⁻¹ for lower-triangular L */
static inline void tri_inv(int s, const double *L, double *Li)
{
    memset(Li, 0, sizeof(double) * s * s);
    for (int j = 0; j < s; j++) {
        Li[j * s + j] = 1.0 / L[j * s + j];
        for (int i = j + 1; i < s; i++) {
            double sum = 0.0;
            for (int k = j; k < i; k++)
                sum += L[i * s + k] * Li[k * s + j];
            Li[i * s + j] = -sum / L[i * s + i];
        }
    }
}

/* Eigenvalues d of the symmetric matrix in the lower triangle of a (n×n, destroyed):
 * Householder tridiagonalisation and the implicit QL method (Numerical Recipes' tred2 and
 * tqli); with ``vectors``, the transformations are accumulated and a's columns end as the
 * eigenvectors. 0 when QL does not converge. */
static inline int tridiagonal_ql(int n, double *a, double *d, int vectors)
{
    double e[MAXS];
    for (int i = n - 1; i > 0; i--) {
        int l = i - 1;
        double h = 0.0, scale = 0.0;
        if (l > 0) {
            for (int k = 0; k <= l; k++)
                scale += fabs(a[i * n + k]);
            if (scale == 0.0) {
                e[i] = a[i * n + l];
            } else {
                for (int k = 0; k <= l; k++) {
                    a[i * n + k] /= scale;
                    h += a[i * n + k] * a[i * n + k];
                }
                double f = a[i * n + l];
                double g = f >= 0.0 ? -sqrt(h) : sqrt(h);
                e[i] = scale * g;
                h -= f * g;
                a[i * n + l] = f - g;
                f = 0.0;
                for (int j = 0; j <= l; j++) {
                    if (vectors)
                        a[j * n + i] = a[i * n + j] / h;
                    g = 0.0;
                    for (int k = 0; k <= j; k++)
                        g += a[j * n + k] * a[i * n + k];
                    for (int k = j + 1; k <= l; k++)
                        g += a[k * n + j] * a[i * n + k];
                    e[j] = g / h;
                    f += e[j] * a[i * n + j];
                }
                double hh = f / (h + h);
                for (int j = 0; j <= l; j++) {
                    f = a[i * n + j];
                    e[j] = g = e[j] - hh * f;
                    for (int k = 0; k <= j; k++)
                        a[j * n + k] -= f * e[k] + g * a[i * n + k];
                }
            }
        } else {
            e[i] = a[i * n + l];
        }
        d[i] = h;
    }
    d[0] = 0.0;
    for (int i = 0; i < n; i++) {
        if (vectors) {
            if (d[i] != 0.0) {
                for (int j = 0; j < i; j++) {
                    double g = 0.0;
                    for (int k = 0; k < i; k++)
                        g += a[i * n + k] * a[k * n + j];
                    for (int k = 0; k < i; k++)
                        a[k * n + j] -= g * a[k * n + i];
                }
            }
            d[i] = a[i * n + i];
            a[i * n + i] = 1.0;
            for (int j = 0; j < i; j++)
                a[j * n + i] = a[i * n + j] = 0.0;
        } else {
            d[i] = a[i * n + i];
        }
    }
    for (int i = 1; i < n; i++)
        e[i - 1] = e[i];
    e[n - 1] = 0.0;
    for (int l = 0; l < n; l++) {
        int iter = 0, m;
        do {
            for (m = l; m < n - 1; m++) {
                double dd = fabs(d[m]) + fabs(d[m + 1]);
                if (fabs(e[m]) <= DBL_EPSILON * dd)
                    break;
            }
            if (m != l) {
                if (iter++ == 60)
                    return 0;
                double g = (d[l + 1] - d[l]) / (2.0 * e[l]);
                double r = hyp(g, 1.0);
                g = d[m] - d[l] + e[l] / (g + copysign(r, g));
                double s = 1.0, c = 1.0, p = 0.0;
                int i;
                for (i = m - 1; i >= l; i--) {
                    double f = s * e[i], b = c * e[i];
                    e[i + 1] = (r = hyp(f, g));
                    if (r == 0.0) {
                        d[i + 1] -= p;
                        e[m] = 0.0;
                        break;
                    }
                    s = f / r;
                    c = g / r;
                    g = d[i + 1] - p;
                    r = (d[i] - g) * s + 2.0 * c * b;
                    d[i + 1] = g + (p = s * r);
                    g = c * r - b;
                    if (vectors)
                        for (int k = 0; k < n; k++) {
                            f = a[k * n + i + 1];
                            a[k * n + i + 1] = s * a[k * n + i] + c * f;
                            a[k * n + i] = c * a[k * n + i] - s * f;
                        }
                }
                if (r == 0.0 && i >= l)
                    continue;
                d[l] -= p;
                e[l] = g;
                e[m] = 0.0;
            }
        } while (m != l);
    }
    return 1;
}

/* eigenvalues d of symmetric A (its lower triangle; A is destroyed) */
static inline int eigvalsh(int n, double *A, double *d)
{
    return tridiagonal_ql(n, A, d, 0);
}

/* eigenvalues d and eigenvectors (the columns of Z) of symmetric A (its lower triangle) */
static inline int eigh(int n, const double *A, double *d, double *Z)
{
    for (int i = 0; i < n; i++)
        for (int j = 0; j <= i; j++)
            Z[i * n + j] = Z[j * n + i] = A[i * n + j];
    return tridiagonal_ql(n, Z, d, 1);
}

/* ---------------------------------------------------------------------------------------- */
/* small products (row-major) */

/* C = A (m×k) B (k×n) */
static inline void mm(int m, int k, int n, const double *A, const double *B, double *C)
{
    for (int i = 0; i < m; i++) {
        double acc[MAXS];
        for (int j = 0; j < n; j++)
            acc[j] = 0.0;
        for (int p = 0; p < k; p++) {
            double a = A[i * k + p];
            if (a == 0.0)
                continue;
            const double *Bp = B + p * n;
            for (int j = 0; j < n; j++)
                acc[j] += a * Bp[j];
        }
        double *Ci = C + i * n;
        for (int j = 0; j < n; j++)
            Ci[j] = acc[j];
    }
}

/* C = A' (A k×m) B (k×n) */
static inline void mtm(int m, int k, int n, const double *A, const double *B, double *C)
{
    for (int i = 0; i < m * n; i++)
        C[i] = 0.0;
    for (int p = 0; p < k; p++) {
        const double *Ap = A + p * m, *Bp = B + p * n;
        for (int i = 0; i < m; i++) {
            double a = Ap[i];
            if (a == 0.0)
                continue;
            double *Ci = C + i * n;
            for (int j = 0; j < n; j++)
                Ci[j] += a * Bp[j];
        }
    }
}

/* C = A (m×k) B' (B n×k) */
static inline void mmt(int m, int k, int n, const double *A, const double *B, double *C)
{
    for (int i = 0; i < m; i++)
        for (int j = 0; j < n; j++) {
            double sum = 0.0;
            for (int p = 0; p < k; p++)
                sum += A[i * k + p] * B[j * k + p];
            C[i * n + j] = sum;
        }
}

static inline double dotv(size_t n, const double *a, const double *b)
{
    double sum = 0.0;
    for (size_t i = 0; i < n; i++)
        sum += a[i] * b[i];
    return sum;
}

#endif
