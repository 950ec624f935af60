/* mmm_baselines.h - baseline partitions of the trajectory-box graph (DESIGN §4.5).
 *
 * equal:    the route is cut into k equal-length subsequences (by route position s when every
 *           map image has a valid pose and the route has length, else by image index); a box
 *           gets the subsequence of its image, a trajectory that of its first point.
 * spectral: spectral clustering (Ng-Jordan-Weiss on a regularised normalised affinity with
 *           the edge weights w; Spectra's Lanczos solver through the Eigen shim), then k-means
 *           with k-means++ seeding (deterministic for a seed) on the row-normalised embedding.
 * Both write one label per vertex (0..k-1); mmm_segments_build turns labels into classes.
 *
 * Thread-safety: reentrant. Allocates: heap scratch, freed before return. */
#ifndef MMM_BASELINES_H
#define MMM_BASELINES_H

#include <stdint.h>

#include "mmm_bgraph.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Largest k the spectral baseline accepts (memory: n*(2k+20) doubles). */
#define MMM_BASELINE_SPECTRAL_K_MAX 512u

/** Figures of a spectral run. */
typedef struct mmm_spectral_info {
    uint32_t k;            /**< clusters asked */
    uint32_t nconv;        /**< converged eigenvectors */
    uint32_t kmeans_iter;  /**< Lloyd iterations run */
    double lambda_min;     /**< smallest eigenvalue kept */
    double time_ms;        /**< wall time, ms */
    double eig_ms;         /**< of which the eigensolver, ms */
} mmm_spectral_info_t;

/** Equal-length subsequences of the route.
 *  @param[in]  g       graph; borrowed
 *  @param[in]  k       subsequences (>= 1; more than the map images gives one per image)
 *  @param[out] labels  [g->n_vertices] subsequence per vertex
 *  @return MMM_OK, MMM_E_INVAL. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_baseline_equal(const mmm_bgraph_t *g, uint32_t k,
                                              uint32_t *labels);

/** Spectral clustering into k clusters.
 *  @param[in]  g       graph; borrowed
 *  @param[in]  k       clusters, 2 <= k <= MMM_BASELINE_SPECTRAL_K_MAX and k < n_vertices
 *  @param[in]  seed    k-means seed
 *  @param[out] labels  [g->n_vertices] cluster per vertex
 *  @param[out] info    figures; may be NULL
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_NOMEM, MMM_E_BACKEND (eigensolver failed or converged
 *          on fewer than k/2 vectors). Allocates: about n*(3k+20) doubles. */
MMM_NODISCARD mmm_status_t mmm_baseline_spectral(const mmm_bgraph_t *g, uint32_t k, uint64_t seed,
                                                 uint32_t *labels, mmm_spectral_info_t *info);

#ifdef __cplusplus
}
#endif
#endif
