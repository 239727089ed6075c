/* The analysis LMI's operators 𝒜, 𝒜* and the Schur complement H(U) = 𝒜(U 𝒜*(·) U) of the
 * structured analysis' Newton steps: assembled block by block (the unknowns P_k couple only
 * P_k and P_{k+1}: H is block tridiagonal and cyclic, plus the γ² row), Jacobi-scaled, with a
 * ridge on its diagonal, factored by block Cholesky and solved, each KKT solve refined
 * against H applied exactly. Blocks of blas_from or more unknowns are factored and solved
 * with the BLAS and LAPACK the caller registers (mrd_set_blas: scipy's, from its Cython
 * capsules), the cycle cut into two chains, on two threads when the caller asks
 * (factor_chains); the smaller ones (and all, when none is registered) by the loops here, in
 * one chain. */

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "_schur.h"

/* BLAS and LAPACK from the caller (scipy's Cython capsules, Fortran interface, 32-bit
 * integers: mrdesign.solvers.ckernel registers them); when set, the Schur complement's block
 * Cholesky runs on them for blocks of at least blas_from unknowns, where the naive loops
 * below fall behind a tuned BLAS (N = 12: 78x78 blocks) */
typedef void (*gemm_t)(const char *, const char *, const int *, const int *, const int *,
                       const double *, const double *, const int *, const double *,
                       const int *, const double *, double *, const int *);
typedef void (*syrk_t)(const char *, const char *, const int *, const int *, const double *,
                       const double *, const int *, const double *, double *, const int *);
typedef void (*trsm_t)(const char *, const char *, const char *, const char *, const int *,
                       const int *, const double *, const double *, const int *, double *,
                       const int *);
typedef void (*potrf_t)(const char *, const int *, double *, const int *, int *);
typedef void (*gemv_t)(const char *, const int *, const int *, const double *, const double *,
                       const int *, const double *, const int *, const double *, double *,
                       const int *);
typedef void (*trsv_t)(const char *, const char *, const char *, const int *, const double *,
                       const int *, double *, const int *);
static gemv_t x_gemv;
static trsv_t x_trsv;
static gemm_t x_gemm;
static syrk_t x_syrk;
static trsm_t x_trsm;
static potrf_t x_potrf;

/* register (all four) or clear (any NULL) the external BLAS */
void mrd_set_blas(void *gemm, void *syrk, void *trsm, void *potrf, void *gemv, void *trsv)
{
    if (gemm && syrk && trsm && potrf && gemv && trsv) {
        x_gemm = (gemm_t)gemm;
        x_syrk = (syrk_t)syrk;
        x_trsm = (trsm_t)trsm;
        x_potrf = (potrf_t)potrf;
        x_gemv = (gemv_t)gemv;
        x_trsv = (trsv_t)trsv;
    } else {
        x_gemv = NULL;
        x_trsv = NULL;
        x_gemm = NULL;
        x_syrk = NULL;
        x_trsm = NULL;
        x_potrf = NULL;
    }
}

int mrd_blas_set(void)
{
    return x_gemm != NULL;
}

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

/* ---------------------------------------------------------------------------------------- */
/* the Schur complement's block Cholesky on BLAS, the cycle cut into two chains
 *
 * The blocks of H couple P_k only with P_{k±1} (mod M). With M >= 4 the blocks 0 and
 * h = M/2 are the separators: the chains 1..h-1 and h+1..M-1 are eliminated independently
 * (on two threads when c->threads > 1: the same operations, the same result), each filling
 * only the rows of its two separators, and the separators' 2np×2np system is factored last.
 * With M < 4 there is one chain, 0..M-2, and one separator, M-1. Row-major blocks are the
 * column-major transposes BLAS sees: the row-major lower factor L is LAPACK's upper U = L'
 * ('U' below), X = B L^{-T} is X' = L^{-1} B' (trsm 'L', 'U', 'T'), S -= A A' on row-major
 * lower triangles is syrk 'U', 'T' on the column-major views, and C = -A B' (row-major) is
 * gemm 'T', 'N' on B and A. */

#ifndef _WIN32
#include <pthread.h>
#define MRD_PTHREADS 1
#endif

typedef struct {
    Ctx *c;
    const double *OT;           /* H[k][k+1] (row-major), k = 0..M-1 */
    double *Ls;                 /* out: L[k+1][k]; a chain's last block: L[G][k] */
    int b0, len, F, G;          /* blocks b0..b0+len-1, fill separator F, end separator G */
    double *SF, *SG, *SGF;      /* out: -Σ L[F][k] L[F][k]', -L[G] L[G]', -L[G] L[F]' */
    double *E, *RHS;            /* scratch: np², 2np² */
    const double *r;            /* solves: the right-hand side */
    double *y, *x, *tF, *tG;    /* solves: y = L⁻¹r on the chain; tF, tG its separators' */
    int ok;
} Chain;

typedef void (*task_fn)(Chain *);

#ifdef MRD_PTHREADS
typedef struct {
    task_fn fn;
    Chain *ch;
} Task;

static void *task_main(void *p)
{
    Task *t = (Task *)p;
    t->fn(t->ch);
    return NULL;
}
#endif

/* fn on both chains: the second on its own thread when threads > 1 */
static void on_chains(int threads, task_fn fn, Chain *a, Chain *b)
{
#ifdef MRD_PTHREADS
    if (threads > 1) {
        pthread_t th;
        Task t = {fn, b};
        if (pthread_create(&th, NULL, task_main, &t) == 0) {
            fn(a);
            pthread_join(th, NULL);
            return;
        }
    }
#endif
    fn(a);
    fn(b);
}

static void zero_upper(int n, double *A)
{
    for (int i = 0; i < n; i++)
        for (int j = i + 1; j < n; j++)
            A[i * n + j] = 0.0;
}

static void chain_factor(Chain *ch)
{
    Ctx *c = ch->c;
    const int n = c->np, nn = n * n;
    const double one = 1.0, mone = -1.0, zero = 0.0;
    double *Hd = c->Ld, *E = ch->E, *RHS = ch->RHS;
    int info = 0;
    memcpy(E, BLK(ch->OT, ch->F, n), sizeof(double) * nn);     /* H[F][b0] */
    memset(ch->SF, 0, sizeof(double) * nn);
    memset(ch->SG, 0, sizeof(double) * nn);
    memset(ch->SGF, 0, sizeof(double) * nn);
    ch->ok = 0;
    for (int i = 0; i < ch->len; i++) {
        int k = ch->b0 + i, last = i == ch->len - 1, one_sep = ch->F == ch->G;
        double *Dk = BLK(Hd, k, n);
        x_potrf("U", &n, Dk, &n, &info);
        if (info)
            return;
        zero_upper(n, Dk);
        const double *O = BLK(ch->OT, k, n);
        if (last && one_sep)                      /* H[G][k] joins the fill: G = F */
            for (int p = 0; p < n; p++)
                for (int q = 0; q < n; q++)
                    E[p * n + q] += O[q * n + p];
        /* [L[F][k] | L[k+1][k]] = L_k^{-1} [E' | O_k'] in one trsm */
        const int two = last && one_sep ? n : 2 * n;
        memcpy(RHS, E, sizeof(double) * nn);
        if (two == 2 * n)
            for (int p = 0; p < n; p++)           /* O_k = H[k+1][k] (row-major) */
                for (int q = 0; q < n; q++)
                    RHS[nn + p * n + q] = O[q * n + p];
        x_trsm("L", "U", "T", "N", &n, &two, &one, Dk, &n, RHS, &n);
        double *Lf = BLK(c->Ll, k, n), *Lsk = BLK(ch->Ls, k, n);
        memcpy(Lf, RHS, sizeof(double) * nn);
        x_syrk("U", "T", &n, &n, &mone, Lf, &n, &one, ch->SF, &n);
        if (two == n)
            continue;
        memcpy(Lsk, RHS + nn, sizeof(double) * nn);
        if (!last) {
            x_syrk("U", "T", &n, &n, &mone, Lsk, &n, &one, BLK(Hd, k + 1, n), &n);
            x_gemm("T", "N", &n, &n, &n, &mone, Lsk, &n, Lf, &n, &zero, E, &n);
        } else {
            x_syrk("U", "T", &n, &n, &mone, Lsk, &n, &one, ch->SG, &n);
            x_gemm("T", "N", &n, &n, &n, &mone, Lf, &n, Lsk, &n, &one, ch->SGF, &n);
        }
    }
    ch->ok = 1;
}

/* the block factor of H: Ld (chains' blocks), Ls, Ll (L[F][k]) and the separators' c->S */
static int factor_chains(Ctx *c)
{
    const int M = c->M, n = c->np, nn = n * n;
    const int two = M >= 4, h = M / 2, ns = two ? 2 * n : n;
    double *mem = (double *)malloc(sizeof(double) * ((size_t)M * nn + 2 * 6 * (size_t)nn));
    if (!mem)
        return 0;
    Chain ch[2];
    memset(ch, 0, sizeof(ch));
    for (int i = 0; i < 2; i++) {
        double *q = mem + (size_t)M * nn + (size_t)i * 6 * nn;
        ch[i].c = c;
        ch[i].OT = c->Ls;
        ch[i].Ls = mem;
        ch[i].SF = q;
        ch[i].SG = q + nn;
        ch[i].SGF = q + 2 * nn;
        ch[i].E = q + 3 * nn;
        ch[i].RHS = q + 4 * nn;
    }
    if (two) {
        ch[0].b0 = 1, ch[0].len = h - 1, ch[0].F = 0, ch[0].G = h;
        ch[1].b0 = h + 1, ch[1].len = M - h - 1, ch[1].F = h, ch[1].G = 0;
        on_chains(c->threads, chain_factor, &ch[0], &ch[1]);
    } else {
        ch[0].b0 = 0, ch[0].len = M - 1, ch[0].F = M - 1, ch[0].G = M - 1;
        chain_factor(&ch[0]);
        ch[1].ok = 1;
    }
    int ok = ch[0].ok && ch[1].ok;
    if (ok) {
        /* the separators' system (row-major lower triangle): [0 h] or [M-1] */
        double *S = c->S;
        memset(S, 0, sizeof(double) * (size_t)ns * ns);
        const int sep[2] = {two ? 0 : M - 1, h};
        for (int a = 0; a < (two ? 2 : 1); a++) {
            const double *D = BLK(c->Ld, sep[a], n);
            /* the chain whose fill separator, and the one whose end separator, it is */
            const double *SF = ch[a].SF, *SG = two ? ch[1 - a].SG : NULL;
            for (int p = 0; p < n; p++)
                for (int q = 0; q <= p; q++)
                    S[(a * n + p) * ns + a * n + q] = D[p * n + q] + SF[p * n + q]
                                                      + (SG ? SG[p * n + q] : 0.0);
        }
        if (two)                                   /* H[h][0]: chain 0's SGF, chain 1's' */
            for (int p = 0; p < n; p++)
                for (int q = 0; q < n; q++)
                    S[(n + p) * ns + q] = ch[0].SGF[p * n + q] + ch[1].SGF[q * n + p];
        int info = 0;
        x_potrf("U", &ns, S, &ns, &info);
        if (info)
            ok = 0;
        else
            zero_upper(ns, S);
    }
    if (ok)
        memcpy(c->Ls, mem, sizeof(double) * (size_t)M * nn);
    free(mem);
    return ok;
}

static void chain_forward(Chain *ch)
{
    Ctx *c = ch->c;
    const int n = c->np, one_i = 1;
    const double one = 1.0, mone = -1.0;
    memset(ch->tF, 0, sizeof(double) * n);
    memset(ch->tG, 0, sizeof(double) * n);
    for (int i = 0; i < ch->len; i++) {
        int k = ch->b0 + i;
        double *yk = ch->y + (size_t)k * n;
        memcpy(yk, ch->r + (size_t)k * n, sizeof(double) * n);
        if (i > 0)                                      /* yk -= L[k][k-1] y_{k-1} */
            x_gemv("T", &n, &n, &mone, BLK(c->Ls, k - 1, n), &n, yk - n, &one_i, &one, yk,
                   &one_i);
        x_trsv("U", "T", "N", &n, BLK(c->Ld, k, n), &n, yk, &one_i);     /* L_k yk = t */
        x_gemv("T", &n, &n, &one, BLK(c->Ll, k, n), &n, yk, &one_i, &one, ch->tF, &one_i);
        if (i == ch->len - 1 && ch->F != ch->G)
            x_gemv("T", &n, &n, &one, BLK(c->Ls, k, n), &n, yk, &one_i, &one, ch->tG, &one_i);
    }
}

static void chain_back(Chain *ch)
{
    Ctx *c = ch->c;
    const int n = c->np, one_i = 1;
    const double one = 1.0, mone = -1.0;
    const double *xF = ch->x + (size_t)ch->F * n, *xG = ch->x + (size_t)ch->G * n;
    for (int i = ch->len - 1; i >= 0; i--) {
        int k = ch->b0 + i;
        double *xk = ch->x + (size_t)k * n;
        memcpy(xk, ch->y + (size_t)k * n, sizeof(double) * n);
        x_gemv("N", &n, &n, &mone, BLK(c->Ll, k, n), &n, xF, &one_i, &one, xk, &one_i);
        if (i < ch->len - 1)
            x_gemv("N", &n, &n, &mone, BLK(c->Ls, k, n), &n, xk + n, &one_i, &one, xk, &one_i);
        else if (ch->F != ch->G)
            x_gemv("N", &n, &n, &mone, BLK(c->Ls, k, n), &n, xG, &one_i, &one, xk, &one_i);
        x_trsv("U", "N", "N", &n, BLK(c->Ld, k, n), &n, xk, &one_i);
    }
}

/* x = (P part of H)⁻¹ r from factor_chains' factor */
static void solve_chains(Ctx *c, const double *r, double *x)
{
    const int M = c->M, n = c->np, one_i = 1;
    const int two = M >= 4, h = M / 2, ns = two ? 2 * n : n;
    double t[4 * (MAXS * (MAXS + 1) / 2)], xs[2 * (MAXS * (MAXS + 1) / 2)];
    Chain ch[2];
    memset(ch, 0, sizeof(ch));
    for (int i = 0; i < 2; i++) {
        ch[i].c = c;
        ch[i].r = r;
        ch[i].y = c->r3;
        ch[i].x = x;
        ch[i].tF = t + 2 * i * n;
        ch[i].tG = t + (2 * i + 1) * n;
    }
    if (two) {
        ch[0].b0 = 1, ch[0].len = h - 1, ch[0].F = 0, ch[0].G = h;
        ch[1].b0 = h + 1, ch[1].len = M - h - 1, ch[1].F = h, ch[1].G = 0;
        on_chains(c->threads, chain_forward, &ch[0], &ch[1]);
        for (int p = 0; p < n; p++) {
            xs[p] = r[p] - ch[0].tF[p] - ch[1].tG[p];
            xs[n + p] = r[(size_t)h * n + p] - ch[0].tG[p] - ch[1].tF[p];
        }
    } else {
        ch[0].b0 = 0, ch[0].len = M - 1, ch[0].F = M - 1, ch[0].G = M - 1;
        chain_forward(&ch[0]);
        for (int p = 0; p < n; p++)
            xs[p] = r[(size_t)(M - 1) * n + p] - ch[0].tF[p];
    }
    x_trsv("U", "T", "N", &ns, c->S, &ns, xs, &one_i);
    x_trsv("U", "N", "N", &ns, c->S, &ns, xs, &one_i);
    if (two) {
        memcpy(x, xs, sizeof(double) * n);
        memcpy(x + (size_t)h * n, xs + n, sizeof(double) * n);
        on_chains(c->threads, chain_back, &ch[0], &ch[1]);
    } else {
        memcpy(x + (size_t)(M - 1) * n, xs, sizeof(double) * n);
        chain_back(&ch[0]);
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
    if (x_gemm && np >= c->blas_from)
        return factor_chains(c);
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
    if (x_gemv && c->np >= c->blas_from) {
        solve_chains(c, r, x);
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
        if (!factor(c))
            continue;
        solve_T(c, c->h, c->v);
        c->sg = 1.0 + c->ridge - dotv((size_t)c->M * c->np, c->h, c->v);
        if (c->sg > 0)
            return 1;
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

/* the KKT solve f(bx, bz) -> (ux, W uz) of ipm.analysis (rti: the scaling) */
MRD_INTERNAL void schur_kkt_solve(Ctx *c, const double *rti, const double *bx, const double *bz,
                      double *ux, double *wuz)
{
    int M = c->M, s = c->s, nv = c->nv;
    double *rhs = c->r1, *tmp = c->r4, *du = c->r5;
    double *Z = c->wk1, *Y = c->wk2;
    uxu(c, bz, Y);
    schur_op(c, Y, rhs);
    for (int i = 0; i < nv; i++)
        rhs[i] = bx[i] - rhs[i];
    hsolve(c, rhs, ux);
    /* refinement against H applied exactly: H u = 𝒜(U 𝒜*(u) U) */
    for (int rep = 0; rep < c->refine; rep++) {
        schur_adj(c, ux, Z);
        uxu(c, Z, Y);
        schur_op(c, Y, tmp);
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
