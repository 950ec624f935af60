/* mmm_bgraph.h - the bipartite trajectory-box graph of a mapping run (DESIGN §4.3).
 *
 * Vertices: every trajectory (ids 0..n_traj-1, in order of first appearance) then every box
 * (ids n_traj..n_vertices-1, one per box per frame, in stream order). An edge joins box b of
 * frame t and trajectory j when j's point at t lies inside b; weight w in (0, 1]. The graph
 * is bipartite. Costs are c_e = w_e - c_o with c_o the q-quantile of all weights (linear
 * interpolation between order statistics), so positive costs attract.
 *
 * Frames (the map images) are kept in stream order with their pose and box range. Messages
 * of several runs (a sender restart: seq goes back) are kept apart by the run number: the
 * same track id in two runs is two trajectories.
 *
 * Call sequence: mmm_bgraph_builder_create -> mmm_bgraph_builder_add ... ->
 *                mmm_bgraph_builder_finish -> [mmm_bgraph_set_bias ...] -> mmm_bgraph_destroy.
 * Thread-safety: a builder or graph is single-threaded; a finished graph is read-only apart
 * from mmm_bgraph_set_bias. Allocates: heap, growing while building (offline only). */
#ifndef MMM_BGRAPH_H
#define MMM_BGRAPH_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_log.h"
#include "mmm_msg_edges_t.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Default bias quantile (the paper's "20 % highest weight"). */
#define MMM_BGRAPH_QUANTILE_DEFAULT 0.8

/** One map image (one MMM_EDGES message). */
typedef struct mmm_bgraph_frame {
    int64_t utime;        /**< camera frame utime, us */
    int64_t seq;          /**< MMM_EDGES seq */
    int64_t frame_index;  /**< index in the camera stream */
    double s_m;           /**< route position, m */
    double x_m, y_m;      /**< position, m */
    double yaw_rad;       /**< heading, rad */
    int32_t width_px;     /**< image width, px */
    int32_t height_px;    /**< image height, px */
    int8_t pose_valid;    /**< 1 when the pose fields are meaningful */
    uint32_t run;         /**< run number (0, 1, ...: increments when seq goes back) */
    uint32_t box_begin;   /**< first box index (vertex n_traj + box_begin) */
    uint32_t nboxes;      /**< boxes of this frame */
} mmm_bgraph_frame_t;

/** One box vertex. */
typedef struct mmm_bgraph_box {
    int64_t box_id;       /**< id from the message */
    float x_px, y_px;     /**< top-left, px */
    float w_px, h_px;     /**< size, px */
    float score;          /**< detector score */
    uint32_t frame;       /**< frame index into frames[] */
} mmm_bgraph_box_t;

/** Counters of inputs that were refused while building. */
typedef struct mmm_bgraph_stats {
    uint64_t bad_edges;      /**< box index out of range, weight not in (0, 1], NaN point */
    uint64_t dup_edges;      /**< same trajectory and box twice in one message */
    uint64_t bad_boxes;      /**< NaN or negative-size boxes (kept as vertices, flagged) */
    uint64_t runs;           /**< runs seen */
} mmm_bgraph_stats_t;

/** A finished graph. Arrays are owned by the graph. */
typedef struct mmm_bgraph {
    uint32_t n_frames;          /**< map images */
    uint32_t n_traj;            /**< trajectory vertices */
    uint32_t n_boxes;           /**< box vertices */
    uint32_t n_vertices;        /**< n_traj + n_boxes */
    uint32_t n_edges;           /**< edges */
    mmm_bgraph_frame_t *frames; /**< [n_frames] */
    mmm_bgraph_box_t *boxes;    /**< [n_boxes] */
    int64_t *traj_id;           /**< [n_traj] track id from the mapper */
    uint32_t *traj_run;         /**< [n_traj] run of the trajectory */
    uint32_t *edge_u;           /**< [n_edges] trajectory vertex */
    uint32_t *edge_v;           /**< [n_edges] box vertex (>= n_traj) */
    float *weight;              /**< [n_edges] w in (0, 1] */
    float *pt_x_px, *pt_y_px;   /**< [n_edges] the trajectory's point in the box's frame */
    double *cost;               /**< [n_edges] w - bias */
    uint32_t *off;              /**< [n_vertices+1] CSR offsets */
    uint32_t *nbr;              /**< [2*n_edges] neighbour vertex */
    uint32_t *eid;              /**< [2*n_edges] edge id */
    double quantile;            /**< q used for bias */
    double bias;                /**< c_o */
    mmm_bgraph_stats_t stats;   /**< refused inputs */
} mmm_bgraph_t;

/** Opaque builder. */
typedef struct mmm_bgraph_builder mmm_bgraph_builder_t;

/** Create a builder. @param[in] log, log_user warning sink; may be NULL.
 *  @return the builder, or NULL when out of memory. Allocates: the builder. */
mmm_bgraph_builder_t *mmm_bgraph_builder_create(mmm_log_fn log, void *log_user);

/** Add one MMM_EDGES message (one frame): its boxes become vertices, its edges edges.
 *  Bad edges are skipped and counted (stats.bad_edges).
 *  @param[in] msg  decoded message; borrowed (copied)
 *  @param[in] run  run number (callers increment it when a sender restarts)
 *  @return MMM_OK, MMM_E_INVAL (NULL, negative counts), MMM_E_FULL (more than 2^32-2
 *          vertices or edges), MMM_E_NOMEM. Allocates: grows its arrays. */
MMM_NODISCARD mmm_status_t mmm_bgraph_builder_add(mmm_bgraph_builder_t *b,
                                                  const mmm_msg_edges_t *msg, uint32_t run);

/** Finish: renumber vertices (trajectories first), build CSR and costs with quantile q.
 *  The builder is consumed (destroyed) whatever the result.
 *  @param[in]  q    bias quantile in [0, 1]
 *  @param[out] out  new graph (mmm_bgraph_destroy)
 *  @return MMM_OK, MMM_E_INVAL (q out of range, NULL), MMM_E_NOMEM. Allocates: the graph. */
MMM_NODISCARD mmm_status_t mmm_bgraph_builder_finish(mmm_bgraph_builder_t *b, double q,
                                                     mmm_bgraph_t **out);

/** Free a builder that will not be finished (NULL is fine). */
void mmm_bgraph_builder_destroy(mmm_bgraph_builder_t *b);

/** The q-quantile of w[0..n) (sorted copy; linear interpolation between order statistics,
 *  i.e. position q*(n-1)). n == 0 gives 0.
 *  @return MMM_OK, MMM_E_INVAL (q outside [0, 1], NULL with n > 0), MMM_E_NOMEM.
 *  Allocates: a sorted copy, freed before return. */
MMM_NODISCARD mmm_status_t mmm_bgraph_quantile(const float *w, uint32_t n, double q,
                                               double *out);

/** Recompute bias and costs for another quantile q in [0, 1].
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_NOMEM. Allocates: temporary sorted copy. */
MMM_NODISCARD mmm_status_t mmm_bgraph_set_bias(mmm_bgraph_t *g, double q);

/** Frame of a box vertex v (v >= n_traj). */
uint32_t mmm_bgraph_vertex_frame(const mmm_bgraph_t *g, uint32_t v);

/** Free a graph (NULL is fine). */
void mmm_bgraph_destroy(mmm_bgraph_t *g);

#ifdef __cplusplus
}
#endif
#endif
