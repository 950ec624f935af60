/* mmm_gaec.h - greedy additive edge contraction (GAEC) for the minimum-cost multicut.
 *
 * Repeatedly contracts the edge of largest positive summed cost between two clusters (cost
 * ties broken by the lower internal edge id, so deterministic), until no positive edge is left.
 * Clusters keep their incident edges in lists; on a contraction the cluster with fewer live
 * edges is merged into the other; parallel edges are merged through a hash of cluster pairs;
 * a max-heap indexed by edge id holds the positive edges.
 *
 * Call sequence: mmm_gaec_ws_create -> mmm_gaec_run ... -> mmm_gaec_ws_destroy.
 * Thread-safety: a workspace is used by one thread at a time; distinct workspaces are
 * independent. Allocates: only mmm_gaec_ws_create (heap). */
#ifndef MMM_GAEC_H
#define MMM_GAEC_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_mc.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Opaque GAEC workspace, sized for graphs up to a vertex and half-edge count. */
typedef struct mmm_gaec_ws mmm_gaec_ws_t;

/** Create a workspace for graphs with at most max_vertices vertices and max_half_edges
 *  half-edges (2 per undirected edge).
 *  @return the workspace (mmm_gaec_ws_destroy), or NULL when out of memory or
 *          max_half_edges >= 2^32.
 *  Allocates: heap, about 70 bytes per undirected edge + 24 per vertex. */
mmm_gaec_ws_t *mmm_gaec_ws_create(uint32_t max_vertices, size_t max_half_edges);

/** Free a workspace. @param[in] ws owned; NULL is fine. Allocates: never. */
void mmm_gaec_ws_destroy(mmm_gaec_ws_t *ws);

/** Run GAEC on a graph.
 *  @param[in]  g        graph (mmm_mc.h CSR); borrowed
 *  @param[in,out] ws    workspace sized for g
 *  @param[out] labels   [g->n] cluster per vertex, 0..k-1, numbered by smallest vertex
 *  @param[out] out_k    number of clusters k
 *  @return MMM_OK, MMM_E_INVAL (NULL args), MMM_E_NOMEM (g bigger than the workspace).
 *  Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_gaec_run(const mmm_mc_csr_t *g, mmm_gaec_ws_t *ws,
                                        uint32_t *labels, uint32_t *out_k);

/** GAEC stopped early: contracts only while the largest summed cost between two clusters is
 *  above min_cost (0 = mmm_gaec_run). A start for KL that leaves the weakly attracted merges to
 *  it; a different start ends in a different local optimum (mmm_mc.h, settings.starts).
 *  @param[in] min_cost  >= 0, finite; other arguments as mmm_gaec_run
 *  @return as mmm_gaec_run; MMM_E_INVAL also for a bad min_cost. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_gaec_run_until(const mmm_mc_csr_t *g, double min_cost,
                                              mmm_gaec_ws_t *ws, uint32_t *labels,
                                              uint32_t *out_k);

/** One GAEC run giving the clusters at several stops: stop i's labels are those of
 *  mmm_gaec_run_until(g, min_cost[i], ...) (the stopped runs are prefixes of the same
 *  contraction sequence), at the cost of one run plus one relabelling per stop.
 *  @param[in]  nstops    >= 1
 *  @param[in]  min_cost  [nstops] thresholds, each >= 0 and finite, non-increasing
 *  @param[out] labels    [nstops] pointers to [g->n] label arrays (distinct)
 *  @param[out] out_k     [nstops] clusters per stop
 *  @return as mmm_gaec_run_until; MMM_E_INVAL also for nstops 0 or increasing thresholds.
 *  Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_gaec_run_stops(const mmm_mc_csr_t *g, uint32_t nstops,
                                              const double *min_cost, mmm_gaec_ws_t *ws,
                                              uint32_t *const *labels, uint32_t *out_k);

#ifdef __cplusplus
}
#endif
#endif
