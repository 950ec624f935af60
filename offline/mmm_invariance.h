/* mmm_invariance.h - cross-season invariance of two segment maps (DESIGN §4.5).
 *
 * Each class is the set of grid cells (cell_m x cell_m, default 10 m) holding the viewpoints
 * (image x, y) of its map images. For each class of map A (the query season) the Jaccard
 * similarity |a ∩ b| / |a ∪ b| with every class b of map B (the reference season) is taken,
 * and the best one kept. When either map has no planar spread (all x, y equal: a dataset
 * without metric poses) the cells are 1-D bins of the route position s instead.
 * Summary: mean, median and a 10-bin histogram of the best similarities.
 *
 * Call sequence: mmm_invariance_compare -> mmm_invariance_json -> mmm_invariance_destroy.
 * Thread-safety: reentrant. Allocates: the result and the cell sets. */
#ifndef MMM_INVARIANCE_H
#define MMM_INVARIANCE_H

#include <stdint.h>
#include <stdio.h>

#include "mmm_map.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Default grid cell, m. */
#define MMM_INV_CELL_M_DEFAULT 10.0
/** Histogram bins over [0, 1]. */
#define MMM_INV_HIST_BINS 10

/** Result of a comparison. */
typedef struct mmm_inv_result {
    uint32_t n_a, n_b;        /**< classes of A and B */
    double *best;             /**< [n_a] best Jaccard of each class of A */
    int32_t *match;           /**< [n_a] the class of B that gives it (-1 = none) */
    double mean, median;      /**< over the classes of A that have images */
    uint32_t counted;         /**< classes of A counted */
    uint32_t hist[MMM_INV_HIST_BINS]; /**< counts, bin k = [k/10, (k+1)/10), last closed */
    double cell_m;            /**< cell size, m */
    int by_route;             /**< 1 when route-position bins were used */
} mmm_inv_result_t;

/** Compare the classes of a (query) with those of b (reference).
 *  @param[in] cell_m  cell size (> 0), m
 *  @param[out] out    new result (mmm_invariance_destroy)
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_NOMEM. Allocates: the result. */
MMM_NODISCARD mmm_status_t mmm_invariance_compare(const mmm_map_t *a, const mmm_map_t *b,
                                                  double cell_m, mmm_inv_result_t **out);

/** Write the result as one JSON object (summary and per-class best matches).
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_IO. */
MMM_NODISCARD mmm_status_t mmm_invariance_json(const mmm_inv_result_t *r, FILE *f);

/** Free (NULL is fine). */
void mmm_invariance_destroy(mmm_inv_result_t *r);

#ifdef __cplusplus
}
#endif
#endif
