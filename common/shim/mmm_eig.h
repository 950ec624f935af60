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

#ifdef __cplusplus
}
#endif
#endif
