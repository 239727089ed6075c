/* The analysis LMI's operators and its Schur complement in P-space (mrdesign/solvers/ipm.py's
 * AnalysisLMI and BlockCyclic), for the homogeneous self-dual method of _hsd.c: the KKT solve
 * of each Newton step. */

#ifndef MRDESIGN_SCHUR_H
#define MRDESIGN_SCHUR_H

#include <stddef.h>

#include "_dense.h"

#if defined(__GNUC__)
#define MRD_INTERNAL __attribute__((visibility("hidden")))
#else
#define MRD_INTERNAL
#endif

/* a block factor of the Schur complement in double or single precision (_chains.c): the
 * diagonal blocks, L[k+1][k], L[F][k], the separators' factor; y: solve scratch (nv) */
typedef struct {
    double *Ld, *Ls, *Ll, *S, *y;
} Fac_d;
typedef struct {
    float *Ld, *Ls, *Ll, *S, *y;
} Fac_f;

typedef struct {
    int M, N, s, np, nv, refine;
    double ridge0;      /* the first Tikhonov term tried (the larger ridges after it) */
    double ridges[3];   /* Tikhonov terms tried in turn after it when a factorisation fails */
    int blas_from;      /* Schur-complement blocks from this many unknowns on use the BLAS */
    int threads;        /* the BLAS factor's two chains on two threads when > 1 */
    int single_from;    /* blocks of this many unknowns on are factored in single precision
                         * first (0: never) */
    int single_steps;   /* ... each solve refined against H at most this many times */
    double single_rtol; /* ... to this relative residual, else H is factored in double */
    int single;         /* the current factor is f32 */
    int single_off;     /* a single-precision solve failed: double for the rest of the call */
    int failed;         /* a KKT solve had no factor to fall back on */
    Fac_f f32;          /* the single-precision factor (NULL arrays: not tried) */
    float *fr, *fx;     /* nv single-precision scratch */
    double *cg;         /* 4 nv: the conjugate gradients' vectors (with f32) */
    const double *W, *C;
    int pa[MAXS * (MAXS + 1) / 2], pb[MAXS * (MAXS + 1) / 2];
    double pw[MAXS * (MAXS + 1) / 2];
    /* the factor: diagonal blocks, L[k+1][k] (k <= M-3), L[M-1][k] (k <= M-2); scaling */
    double *Ld, *Ls, *Ll, *d, *h, *v;
    double dg, sg, ridge;
    double *U;                  /* the current U_k = rti rti' */
    double *B;                  /* np×np scratch */
    double *S;                  /* the BLAS factor's separators, (2np)² */
    double *wk1, *wk2, *wk3;    /* s×s scratch per block (M of them) */
    double *r1, *r2, *r3, *r4, *r5;     /* nv scratch */
} Ctx;

#define BLK(p, k, n) ((p) + (size_t)(k) * (n) * (n))

/* y -> Z = 𝒜*(y) (without C) */
MRD_INTERNAL void schur_adj(Ctx *c, const double *y, double *Z);
/* Z (symmetric blocks) -> 𝒜(Z) */
MRD_INTERNAL void schur_op(Ctx *c, const double *X, double *out);
/* H(U) for the current c->U factored, the ridges tried in turn; 0 when none factors it */
MRD_INTERNAL int schur_factor(Ctx *c);
/* the KKT solve f(bx, bz) -> (ux, W uz) of ipm.analysis (rti: the scaling); sets c->failed
 * when a single-precision solve failed and H could not be factored again in double */
MRD_INTERNAL void schur_kkt_solve(Ctx *c, const double *rti, const double *bx,
                                  const double *bz, double *ux, double *wuz);

/* _chains.c: the block Cholesky on the registered BLAS (double, single precision) */
MRD_INTERNAL int chains_ready(int single);
MRD_INTERNAL int factor_chains_d(Ctx *c, Fac_d *f);
MRD_INTERNAL int factor_chains_f(Ctx *c, Fac_f *f);
MRD_INTERNAL void solve_chains_d(Ctx *c, Fac_d *f, const double *r, double *x);
MRD_INTERNAL void solve_chains_f(Ctx *c, Fac_f *f, const float *r, float *x);

#endif
