/* mmm_edges.h - trajectory-box edges of one frame (DESIGN 4.3).
 *
 * An edge joins box b and track j when j's point lies inside b (borders included). Weight
 * w in (0, 1]: default score x centrality, centrality = min over the two axes of
 * 1 - |2 (p - c) / size| (1 at the box centre, 0 at its border), both factors clamped to
 * [floor, 1]; `uniform` gives every edge 1 (the paper); `score` and `centrality` alone are
 * options. Edges are emitted box by box, tracks in slot order, so the output is
 * deterministic.
 *
 * Thread-safety: stateless. Allocates: never. */
#ifndef MMM_EDGES_H
#define MMM_EDGES_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_box.h"
#include "mmm_klt.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Edge weight scheme. */
typedef enum mmm_edges_scheme {
    MMM_EDGES_SCORE_CENTRALITY = 0, /**< box score x centrality (default) */
    MMM_EDGES_UNIFORM = 1,          /**< 1 for every edge (paper) */
    MMM_EDGES_SCORE = 2,            /**< box score alone */
    MMM_EDGES_CENTRALITY = 3        /**< centrality alone */
} mmm_edges_scheme_t;

/** One edge. */
typedef struct mmm_edge {
    uint64_t track_id;  /**< trajectory id */
    uint32_t box_index; /**< index into the frame's boxes */
    float weight;       /**< (0, 1] */
    float x_px;         /**< the track's point, px */
    float y_px;         /**< px */
} mmm_edge_t;

/** Weight of a point in a box under a scheme (0 when the point is outside).
 *  @param[in] floor  smallest weight of an inside point, (0, 1]
 *  Allocates: never. */
float mmm_edges_weight(const mmm_box_det_t *box, float x_px, float y_px,
                       mmm_edges_scheme_t scheme, float floor);

/** Build the edges of the frame between the tracker's live tracks and `boxes`.
 *  @param[in]  klt     tracker (its current points); borrowed
 *  @param[in]  boxes   nboxes boxes; borrowed
 *  @param[out] out     cap entries
 *  @param[out] out_n   edges written
 *  @param[out] out_dropped  edges beyond cap, dropped
 *  @return MMM_OK, MMM_E_INVAL (NULL, floor outside (0, 1]), MMM_E_FULL (some edges did
 *          not fit: the first cap are written, out_dropped says how many were dropped).
 *  Policy: REJECT beyond cap (counted by the caller). Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_edges_build(const mmm_klt_t *klt, const mmm_box_det_t *boxes,
                                           uint32_t nboxes, mmm_edges_scheme_t scheme,
                                           float floor, mmm_edge_t *out, uint32_t cap,
                                           uint32_t *out_n, uint32_t *out_dropped);

/** Parse a scheme name ("score_centrality", "uniform", "score", "centrality").
 *  @return MMM_OK, MMM_E_INVAL (unknown name). Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_edges_scheme_parse(const char *name, mmm_edges_scheme_t *out);

#ifdef __cplusplus
}
#endif
#endif
