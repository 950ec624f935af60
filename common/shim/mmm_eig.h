/* mmm_eig.h - the Eigen shim: plain C over one C++ file (mmm_eig.cpp).
 * Dense and sparse linear algebra for offline/ (spectral clustering baseline, small solves).
 * Every entry point catches every C++ exception and returns MMM_E_BACKEND.
 * Allocates: Eigen allocates internally; results go to caller buffers.
 * Thread-safety: reentrant. */
#ifndef MMM_EIG_H
#define MMM_EIG_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Eigen-decompose a dense symmetric n x n matrix (row-major, only symmetry assumed).
 *  @param[in]  a        n*n doubles; borrowed
 *  @param[in]  n        order
 *  @param[out] evals    n eigenvalues, ascending
 *  @param[out] evecs    n*n doubles, column k (evecs[i*n+k]) is the k-th eigenvector; may be NULL
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND. */
MMM_NODISCARD mmm_status_t mmm_eig_sym_dense(const double *a, uint32_t n, double *evals,
                                             double *evecs);

/** Solve the dense least-squares problem min |A x - b| (A m x n row-major, m >= n).
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND. */
MMM_NODISCARD mmm_status_t mmm_eig_lstsq(const double *a, uint32_t m, uint32_t n, const double *b,
                                         double *x);

/* ---- spectral: sparse eigensolver for the spectral clustering baseline (offline) ---- */

/** Spectral embedding of a weighted undirected graph (regularised normalised affinity).
 *  With W the affinity (CSR, both directions stored) and d_i = sum_j W_ij + tau, the
 *  operator is M = D^-1/2 (W + (tau/n) 1 1^T) D^-1/2 (the regularisation of Amini et al.
 *  2013, applied implicitly, keeps a graph of many small components well posed). The k
 *  eigenvectors of M with the largest eigenvalues are computed with Spectra's Lanczos
 *  solver (SymEigsSolver, deterministic start vector).
 *  @param[in]  n        vertices (>= 2)
 *  @param[in]  off      [n+1] CSR offsets; borrowed
 *  @param[in]  nbr      [off[n]] neighbours; borrowed
 *  @param[in]  w        [off[n]] affinities >= 0, symmetric; borrowed
 *  @param[in]  k        eigenvectors wanted, 1 <= k < n
 *  @param[in]  tau      regularisation (>= 0; 0 = none)
 *  @param[in]  max_iter Lanczos restarts (0 = 1000)
 *  @param[in]  tol      relative tolerance (<= 0: 1e-8)
 *  @param[out] vecs     [n*k] row-major: vecs[i*k + j] = component i of eigenvector j
 *  @param[out] evals    [k] eigenvalues, descending; may be NULL
 *  @param[out] out_nconv converged eigenpairs (< k: vecs of the rest are zero)
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_BACKEND (Spectra failure or exception).
 *  Allocates: Eigen/Spectra workspace of about n*(2k+1) doubles. */
MMM_NODISCARD mmm_status_t mmm_eig_spectral_embed(uint32_t n, const uint32_t *off,
                                                  const uint32_t *nbr, const double *w,
                                                  uint32_t k, double tau, uint32_t max_iter,
                                                  double tol, double *vecs, double *evals,
                                                  uint32_t *out_nconv);

/* ---- end spectral --------------------------------------------------------------------- */

#ifdef __cplusplus
}
#endif
#endif
