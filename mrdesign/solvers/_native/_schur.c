/* The analysis LMI's operators 𝒜, 𝒜* and the Schur complement H(U) = 𝒜(U 𝒜*(·) U) of the
 * structured analysis' Newton steps: assembled block by block (the unknowns P_k couple only
 * P_k and P_{k+1}: H is block tridiagonal and cyclic, plus the γ² row), Jacobi-scaled, with a
 * ridge on its diagonal, factored by block Cholesky and solved, each KKT solve refined
 * against H applied exactly. Blocks of blas_from or more unknowns are factored and solved
 * with the BLAS and LAPACK the caller registers, the cycle cut into two chains (_chains.c);
 * the smaller ones (and all, when none is registered) by the loops here, in one chain.
 *
 * Blocks of single_from or more unknowns are factored in single precision first (half the
 * time of double on the BLAS), and each solve from that factor is refined against H (by
 * conjugate gradients, the factor the preconditioner) until its residual is single_rtol of
 * the right-hand side's. When that factor is not positive definite, or a solve does not reach
 * single_rtol within single_steps (H too ill-conditioned for single precision: the last
 * steps of a solve), H is factored again in double, and is for the rest of the call. */

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "_schur.h"

/* ---------------------------------------------------------------------------------------- */
/* the LMI's operators and the Schur complement */

/* y -> Z = 𝒜*(y) (without C) */
MRD_INTERNAL void schur_adj(Ctx *c, const double *y, double *Z)
{
    int M = c->M, N = c->N, s = c->s, np = c->np;
    double P[MAXS * MAXS], T[MAXS * MAXS];
    double g2 = y[c->nv - 1];
    for (int k = 0; k < M; k++) {
        int j = (k + 1) % M;
        const double *yj = y + (size_t)j * np, *yk = y + (size_t)k * np;
        for (int p = 0; p < np; p++) {
            P[c->pa[p] * N + c->pb[p]] = yj[p];
            P[c->pb[p] * N + c->pa[p]] = yj[p];
        }
        const double *Wk = c->W + (size_t)k * N * s;
        mm(N, N, s, P, Wk, T);                    /* P_{k+1} W_k */
        double *Zk = BLK(Z, k, s);
        mtm(s, N, s, Wk, T, Zk);                  /* W_k' P_{k+1} W_k */
        for (int i = 0; i < s * s; i++)
            Zk[i] = -Zk[i];
        for (int p = 0; p < np; p++) {
            int a = c->pa[p], b = c->pb[p];
            Zk[a * s + b] += yk[p];
            if (a != b)
                Zk[b * s + a] += yk[p];
        }
        for (int i = N; i < s; i++)
            Zk[i * s + i] += g2;
    }
}

/* Z (symmetric blocks) -> 𝒜(Z) */
MRD_INTERNAL void schur_op(Ctx *c, const double *X, double *out)
{
    int M = c->M, N = c->N, s = c->s, np = c->np;
    double T[MAXS * MAXS], Y[MAXS * MAXS];
    memset(out, 0, sizeof(double) * c->nv);
    double tr = 0.0;
    for (int k = 0; k < M; k++) {
        const double *Wk = c->W + (size_t)k * N * s, *Xk = BLK(X, k, s);
        mm(N, s, s, Wk, Xk, T);
        mmt(N, s, N, T, Wk, Y);                   /* W_k X_k W_k' */
        double *o1 = out + (size_t)((k + 1) % M) * np, *o0 = out + (size_t)k * np;
        for (int p = 0; p < np; p++) {
            int a = c->pa[p], b = c->pb[p];
            o1[p] -= 2.0 * c->pw[p] * Y[a * N + b];
            o0[p] += 2.0 * c->pw[p] * Xk[a * s + b];
        }
        for (int i = N; i < s; i++)
            tr += Xk[i * s + i];
    }
    out[c->nv - 1] = tr;
}

/* K[p, q] = tr(E_p X E_q X') (ipm._kron_sym), X n×n with leading dimension ld;
 * added (scaled by f) into K (np×np) */
static void kron_sym_add(Ctx *c, const double *X, int ld, double f, double *K)
{
    int np = c->np, N = c->N;
    for (int p = 0; p < np; p++) {
        int a = c->pa[p], b = c->pb[p];
        double fw = f * 2.0 * c->pw[p];
        const double *Xa = X + a * ld, *Xb = X + b * ld;
        double *Kp = K + (size_t)p * np;
        /* q = (cc, d), d = cc..N-1 contiguous in np.triu_indices order */
        for (int cc = 0, q = 0; cc < N; q += N - cc, cc++) {
            double xbc = Xb[cc], xac = Xa[cc];
            double *Kq = Kp + q - cc;
            Kq[cc] += 0.5 * fw * (xbc * Xa[cc] + Xb[cc] * xac);
            for (int d = cc + 1; d < N; d++)
                Kq[d] += fw * (xbc * Xa[d] + Xb[d] * xac);
        }
    }
}

/* X = B L^{-T} (n×n, L lower triangular), row by row (X L' = B); with ``transposed``, B' */
static void right_solve_lt(int n, const double *B, int transposed, const double *L, double *X)
{
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            double sum = transposed ? B[j * n + i] : B[i * n + j];
            for (int m = 0; m < j; m++)
                sum -= X[i * n + m] * L[j * n + m];
            X[i * n + j] = sum / L[j * n + j];
        }
}

/* S -= A A' on the lower triangle of S (A, S n×n row-major) */
static void sub_aat_lower(int n, const double *A, double *S)
{
    for (int i = 0; i < n; i++)
        for (int j = 0; j <= i; j++) {
            double sum = 0.0;
            for (int m = 0; m < n; m++)
                sum += A[i * n + m] * A[j * n + m];
            S[i * n + j] -= sum;
        }
}

/* the Schur complement H(U) factored (Jacobi-scaled, ridge on its diagonal) */
static int factor(Ctx *c)
{
    int M = c->M, N = c->N, s = c->s, np = c->np, nd = s - N;
    double WU[MAXS * MAXS], R[MAXS * MAXS], Xt[MAXS * MAXS], G[MAXS * MAXS];
    double *Hd = c->Ld;          /* the diagonal blocks D_k, factored in place */
    double *OT = c->Ls;          /* OT_k (k = 0..M-1) first, in Ls */
    double *h = c->h;
    double hgg = 0.0;
    memset(Hd, 0, sizeof(double) * M * np * np);
    memset(OT, 0, sizeof(double) * M * np * np);
    memset(h, 0, sizeof(double) * M * np);
    for (int k = 0; k < M; k++) {
        const double *Wk = c->W + (size_t)k * N * s, *Uk = BLK(c->U, k, s);
        int j = (k + 1) % M;
        mm(N, s, s, Wk, Uk, WU);
        mmt(N, s, N, WU, Wk, R);                  /* W U W' */
        kron_sym_add(c, R, N, 1.0, BLK(Hd, j, np));
        kron_sym_add(c, Uk, s, 1.0, BLK(Hd, k, np));
        for (int i = 0; i < N; i++)               /* X' with X = W U J1' = WU[:, :N] */
            for (int l = 0; l < N; l++)
                Xt[i * N + l] = WU[l * s + i];
        kron_sym_add(c, Xt, N, -1.0, BLK(OT, k, np));
        /* hg: -tr_sym(Zg Zg') at k+1, tr_sym(Ug1 Ug1') at k */
        for (int i = 0; i < N; i++)
            for (int l = 0; l < N; l++) {
                double sz = 0.0, su = 0.0;
                for (int m = 0; m < nd; m++) {
                    sz += WU[i * s + N + m] * WU[l * s + N + m];
                    su += Uk[i * s + N + m] * Uk[l * s + N + m];
                }
                G[i * N + l] = sz;
                R[i * N + l] = su;
            }
        for (int p = 0; p < np; p++) {
            int a = c->pa[p], b = c->pb[p];
            h[(size_t)j * np + p] -= 2.0 * c->pw[p] * G[a * N + b];
            h[(size_t)k * np + p] += 2.0 * c->pw[p] * R[a * N + b];
        }
        for (int i = N; i < s; i++)
            for (int l = N; l < s; l++)
                hgg += Uk[i * s + l] * Uk[i * s + l];
    }
    /* Jacobi scaling */
    double *d = c->d;
    for (int k = 0; k < M; k++)
        for (int p = 0; p < np; p++)
            d[(size_t)k * np + p] = 1.0 / sqrt(fmax(BLK(Hd, k, np)[p * np + p], 1e-300));
    c->dg = 1.0 / sqrt(fmax(hgg, 1e-300));
    for (int i = 0; i < M * np; i++)
        h[i] *= d[i] * c->dg;
    for (int k = 0; k < M; k++) {
        double *Dk = BLK(Hd, k, np), *Ok = BLK(OT, k, np);
        const double *dk = d + (size_t)k * np, *dj = d + (size_t)((k + 1) % M) * np;
        for (int p = 0; p < np; p++) {
            for (int q = 0; q < np; q++) {
                Dk[p * np + q] *= dk[p] * dk[q];
                Ok[p * np + q] *= dk[p] * dj[q];   /* OT_k = O_k': rows k, columns k+1 */
            }
            Dk[p * np + p] += c->ridge;
        }
    }
    if (chains_ready(0) && np >= c->blas_from) {
        c->single = 0;
        if (c->f32.Ld && !c->single_off) {
            size_t nb = (size_t)M * np * np;
            for (size_t i = 0; i < nb; i++) {
                c->f32.Ld[i] = (float)Hd[i];
                c->f32.Ls[i] = (float)OT[i];
            }
            if (factor_chains_f(c, &c->f32)) {
                c->single = 1;
                return 1;
            }
            c->single_off = 1;      /* not positive definite in single precision */
        }
        Fac_d f = {c->Ld, c->Ls, c->Ll, c->S, c->r3};
        return factor_chains_d(c, &f);
    }
    /* block Cholesky: O_k = OT_k' at (k+1, k), O_{M-1} at (0, M-1): H[M-1][0] = OT_{M-1} */
    double *Ll = c->Ll, *E = c->B;
    double *Lsave = (double *)malloc(sizeof(double) * (M > 2 ? M - 2 : 1) * np * np);
    double *Lk = (double *)malloc(sizeof(double) * np * np);
    if (!Lsave || !Lk) {
        free(Lsave);
        free(Lk);
        return 0;
    }
    memcpy(E, BLK(OT, M - 1, np), sizeof(double) * np * np);     /* the running H[M-1][k] */
    double *last = BLK(Hd, M - 1, np);
    int ok = 1;
    for (int k = 0; k < M - 1 && ok; k++) {
        double *Dk = BLK(Hd, k, np);
        if (!chol(np, Dk, Lk)) {
            ok = 0;
            break;
        }
        memcpy(Dk, Lk, sizeof(double) * np * np);
        if (k == M - 2) {                        /* H[M-1][M-2] = O_{M-2} = OT_{M-2}' */
            const double *O = BLK(OT, M - 2, np);
            for (int p = 0; p < np; p++)
                for (int q = 0; q < np; q++)
                    E[p * np + q] += O[q * np + p];
        }
        double *Lmk = BLK(Ll, k, np);
        right_solve_lt(np, E, 0, Lk, Lmk);               /* L[M-1][k] = E Lk^{-T} */
        sub_aat_lower(np, Lmk, last);                    /* last -= Lmk Lmk' */
        if (k < M - 2) {
            double *Lsk = BLK(Lsave, k, np);
            right_solve_lt(np, BLK(OT, k, np), 1, Lk, Lsk);   /* L[k+1][k] = O_k Lk^{-T} */
            sub_aat_lower(np, Lsk, BLK(Hd, k + 1, np));   /* lower triangle: all chol reads */
            /* E = -L[M-1][k] L[k+1][k]' */
            for (int i = 0; i < np; i++)
                for (int jj = 0; jj < np; jj++) {
                    double sum = 0.0;
                    for (int m = 0; m < np; m++)
                        sum += Lmk[i * np + m] * Lsk[jj * np + m];
                    E[i * np + jj] = -sum;
                }
        }
    }
    if (ok && !chol(np, last, Lk))
        ok = 0;
    if (ok) {
        memcpy(last, Lk, sizeof(double) * np * np);
        memcpy(c->Ls, Lsave, sizeof(double) * (M > 2 ? M - 2 : 0) * np * np);
    }
    free(Lsave);
    free(Lk);
    return ok;
}

/* t := L'^{-1} t in place (L lower, row-major): by rows of L, contiguous */
static void back_lt(int np, const double *L, double *t)
{
    for (int i = np - 1; i >= 0; i--) {
        double xi = t[i] / L[i * np + i];
        t[i] = xi;
        const double *Li = L + (size_t)i * np;
        for (int m = 0; m < i; m++)
            t[m] -= Li[m] * xi;
    }
}

/* t -= A' x (A np×np row-major): by rows of A, contiguous */
static void sub_atx(int np, const double *A, const double *x, double *t)
{
    for (int m = 0; m < np; m++) {
        double xm = x[m];
        const double *Am = A + (size_t)m * np;
        for (int i = 0; i < np; i++)
            t[i] -= Am[i] * xm;
    }
}

/* x = (P part of H)⁻¹ r in the scaled space, from the block factor */
static void solve_T(Ctx *c, const double *r, double *x)
{
    int M = c->M, np = c->np;
    if (c->single) {
        /* in single precision, r scaled to a largest entry of 1 */
        size_t n = (size_t)M * np;
        double amax = 0.0;
        for (size_t i = 0; i < n; i++)
            amax = fmax(amax, fabs(r[i]));
        if (!(amax > 0.0) || !isfinite(amax)) {
            for (size_t i = 0; i < n; i++)
                x[i] = amax == 0.0 ? 0.0 : NAN;
            return;
        }
        for (size_t i = 0; i < n; i++)
            c->fr[i] = (float)(r[i] / amax);
        solve_chains_f(c, &c->f32, c->fr, c->fx);
        for (size_t i = 0; i < n; i++)
            x[i] = amax * (double)c->fx[i];
        return;
    }
    if (chains_ready(0) && np >= c->blas_from) {
        Fac_d f = {c->Ld, c->Ls, c->Ll, c->S, c->r3};
        solve_chains_d(c, &f, r, x);
        return;
    }
    double *y = c->r3;
    double t[MAXS * (MAXS + 1) / 2];
    for (int k = 0; k < M - 1; k++) {
        const double *Lk = BLK(c->Ld, k, np);
        const double *Ls = k > 0 ? BLK(c->Ls, k - 1, np) : NULL;
        const double *yp = y + (size_t)(k - 1) * np;
        double *yk = y + (size_t)k * np;
        for (int i = 0; i < np; i++) {
            double sum = r[(size_t)k * np + i];
            if (Ls) {
                const double *Li = Ls + (size_t)i * np;
                for (int m = 0; m < np; m++)
                    sum -= Li[m] * yp[m];
            }
            const double *Li = Lk + (size_t)i * np;
            for (int m = 0; m < i; m++)
                sum -= Li[m] * yk[m];
            yk[i] = sum / Li[i];
        }
    }
    {
        int k = M - 1;
        const double *Lk = BLK(c->Ld, k, np);
        for (int i = 0; i < np; i++)
            t[i] = r[(size_t)k * np + i];
        for (int j = 0; j < M - 1; j++) {
            const double *Lm = BLK(c->Ll, j, np), *yj = y + (size_t)j * np;
            for (int i = 0; i < np; i++) {
                const double *Li = Lm + (size_t)i * np;
                double sum = 0.0;
                for (int m = 0; m < np; m++)
                    sum += Li[m] * yj[m];
                t[i] -= sum;
            }
        }
        double *xk = x + (size_t)k * np;
        for (int i = 0; i < np; i++) {
            const double *Li = Lk + (size_t)i * np;
            double sum = t[i];
            for (int m = 0; m < i; m++)
                sum -= Li[m] * xk[m];
            xk[i] = sum / Li[i];
        }
        back_lt(np, Lk, xk);
    }
    const double *xl = x + (size_t)(M - 1) * np;
    for (int k = M - 2; k >= 0; k--) {
        double *xk = x + (size_t)k * np;
        memcpy(xk, y + (size_t)k * np, sizeof(double) * np);
        sub_atx(np, BLK(c->Ll, k, np), xl, xk);
        if (k < M - 2)
            sub_atx(np, BLK(c->Ls, k, np), x + (size_t)(k + 1) * np, xk);
        back_lt(np, BLK(c->Ld, k, np), xk);
    }
}

MRD_INTERNAL int schur_factor(Ctx *c)
{
    size_t nr = sizeof(c->ridges) / sizeof(c->ridges[0]);
    for (size_t i = 0; i <= nr; i++) {
        if (i == 0)
            c->ridge = c->ridge0;
        else if (c->ridges[i - 1] > c->ridge0)
            c->ridge = c->ridges[i - 1];
        else
            continue;
        /* a single-precision factor whose bordered pivot is not positive is done again in
         * double, at the same ridge */
        for (int pass = 0; pass < 2; pass++) {
            if (!factor(c))
                break;
            solve_T(c, c->h, c->v);
            c->sg = 1.0 + c->ridge - dotv((size_t)c->M * c->np, c->h, c->v);
            if (c->sg > 0)
                return 1;
            if (!c->single)
                break;
            c->single_off = 1;
        }
    }
    return 0;
}

/* out = H⁻¹ r (BlockCyclic.solve) */
static void hsolve(Ctx *c, const double *r, double *out)
{
    size_t n = (size_t)c->M * c->np;
    double *r1 = c->r2;
    for (size_t i = 0; i < n; i++)
        r1[i] = r[i] * c->d[i];
    double r2 = r[n] * c->dg;
    solve_T(c, r1, out);
    double x2 = (r2 - dotv(n, c->h, out)) / c->sg;
    for (size_t i = 0; i < n; i++)
        out[i] = (out[i] - c->v[i] * x2) * c->d[i];
    out[n] = x2 * c->dg;
}

/* U X U per block into Y */
static void uxu(Ctx *c, const double *X, double *Y)
{
    int s = c->s;
    double T[MAXS * MAXS];
    for (int k = 0; k < c->M; k++) {
        mm(s, s, s, BLK(c->U, k, s), BLK(X, k, s), T);
        mm(s, s, s, T, BLK(c->U, k, s), BLK(Y, k, s));
    }
}

/* out = H u, H applied exactly: H u = 𝒜(U 𝒜*(u) U) */
static void happly(Ctx *c, const double *u, double *out)
{
    double *Z = c->wk1, *Y = c->wk2;
    schur_adj(c, u, Z);
    uxu(c, Z, Y);
    schur_op(c, Y, out);
}

/* ux from the single-precision factor's first solve on, by conjugate gradients preconditioned
 * with that factor, until the residual is single_rtol of the right-hand side's (1) or
 * single_steps are spent (0). The flexible (Polak-Ribière) β: the preconditioner is the
 * inverse of a single-precision factor, symmetric only to its rounding. */
static int refine_single(Ctx *c, const double *rhs, double *ux)
{
    const int nv = c->nv;
    double *r = c->cg, *z = r + nv, *p = z + nv, *q = p + nv;
    double goal = c->single_rtol * sqrt(dotv((size_t)nv, rhs, rhs));
    happly(c, ux, q);
    for (int i = 0; i < nv; i++)
        r[i] = rhs[i] - q[i];
    double res = sqrt(dotv((size_t)nv, r, r));
    if (res <= goal)
        return 1;
    hsolve(c, r, z);
    memcpy(p, z, sizeof(double) * nv);
    double rz = dotv((size_t)nv, r, z);
    for (int rep = 1; rep <= c->single_steps; rep++) {
        happly(c, p, q);
        double pq = dotv((size_t)nv, p, q);
        if (!(pq > 0.0) || !(rz > 0.0))
            return 0;
        double alpha = rz / pq;
        for (int i = 0; i < nv; i++) {
            ux[i] += alpha * p[i];
            r[i] -= alpha * q[i];
        }
        res = sqrt(dotv((size_t)nv, r, r));
        if (res <= goal) {
            /* the recurrence's residual confirmed against H */
            happly(c, ux, q);
            for (int i = 0; i < nv; i++)
                r[i] = rhs[i] - q[i];
            res = sqrt(dotv((size_t)nv, r, r));
            if (res <= goal)
                return 1;
        }
        /* z_new - z_old in q, for the flexible β */
        memcpy(q, z, sizeof(double) * nv);
        hsolve(c, r, z);
        double rzn = dotv((size_t)nv, r, z), beta = 0.0;
        for (int i = 0; i < nv; i++)
            beta += r[i] * (z[i] - q[i]);
        beta /= rz;
        rz = rzn;
        for (int i = 0; i < nv; i++)
            p[i] = z[i] + beta * p[i];
    }
    return 0;
}

/* the KKT solve f(bx, bz) -> (ux, W uz) of ipm.analysis (rti: the scaling) */
MRD_INTERNAL void schur_kkt_solve(Ctx *c, const double *rti, const double *bx, const double *bz,
                      double *ux, double *wuz)
{
    int M = c->M, s = c->s, nv = c->nv;
    double *rhs = c->r1;
    double *Z = c->wk1, *Y = c->wk2;
    uxu(c, bz, Y);
    schur_op(c, Y, rhs);
    for (int i = 0; i < nv; i++)
        rhs[i] = bx[i] - rhs[i];
    hsolve(c, rhs, ux);
    if (c->single && !refine_single(c, rhs, ux)) {
        /* the rest of this call in double precision */
        c->single_off = 1;
        if (!schur_factor(c)) {
            c->failed = 1;
            return;
        }
        hsolve(c, rhs, ux);
    }
    if (!c->single)
        for (int rep = 0; rep < c->refine; rep++) {
            double *tmp = c->r4, *du = c->r5;
            happly(c, ux, tmp);
            for (int i = 0; i < nv; i++)
                tmp[i] = rhs[i] - tmp[i];
            hsolve(c, tmp, du);
            for (int i = 0; i < nv; i++)
                ux[i] += du[i];
        }
    schur_adj(c, ux, Z);
    double T[MAXS * MAXS], V[MAXS * MAXS];
    for (int k = 0; k < M; k++) {
        double *Zk = BLK(Z, k, s);
        const double *bzk = BLK(bz, k, s), *rk = BLK(rti, k, s);
        for (int i = 0; i < s * s; i++)
            V[i] = -(Zk[i] + bzk[i]);
        mtm(s, s, s, rk, V, T);                  /* rti' v */
        mm(s, s, s, T, rk, BLK(wuz, k, s));      /* rti' v rti */
    }
}
