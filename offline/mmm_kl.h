/* mmm_kl.h - Kernighan-Lin with joins (KLj) for the minimum-cost multicut.
 *
 * Improves a labelling (Keuper et al., ICCV 2015). One outer iteration:
 *  1. for every pair of clusters (A, B) joined by at least one attractive edge, unless neither
 *     changed since the pair was last examined (or, when B is a single vertex, nothing changed
 *     at that vertex or its neighbours): a two-set Kernighan-Lin pass - repeatedly move
 *     the unmoved boundary vertex of largest gain (ties: lower vertex id) to the other set,
 *     each vertex at most once, and keep the best prefix of that move sequence - compared with
 *     joining A and B; the better of the two is applied when it lowers the objective by more
 *     than epsilon. (With only repulsive edges between A and B, any exchange gains less than
 *     splitting the moved sets off on their own, which step 2 covers, and a join loses.)
 *  2. for every cluster changed since its last such pass: the same pass between it and a new,
 *     empty cluster (a split);
 *  3. clusters are split into their connected components (objective unchanged).
 * The iteration is kept only when it lowers the objective by more than epsilon (the sum of
 * the gains it applied); otherwise the labelling from before it is restored and the run ends.
 * The objective is computed exactly once, at the end; should rounding have made it worse than
 * the input's, the input (split into connected classes) is returned. So the result is never
 * worse than the input.
 *
 * Parallel passes (settings.threads > 1): a pass reads and changes only the two clusters it
 * is given (neighbouring vertices are only tested for membership in them), so the passes of
 * step 1 form a dependency graph - a pass waits for the earlier passes (in pair order) that
 * share a cluster with it - and the passes of step 2 are all independent. Passes whose
 * clusters are disjoint run on different threads; the outcome is exactly the one of running
 * them one after the other in pair order, so the result is the same for every thread count.
 *
 * Call sequence: mmm_kl_ws_create -> mmm_kl_run ... -> mmm_kl_ws_destroy.
 * Thread-safety: a workspace is used by one mmm_kl_run at a time (which may start its own
 * threads, see above). Allocates: only
 * mmm_kl_ws_create (heap). */
#ifndef MMM_KL_H
#define MMM_KL_H

#include <stdatomic.h>
#include <stddef.h>
#include <stdint.h>

#include "mmm_mc.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** KLj limits. */
typedef struct mmm_kl_settings {
    uint32_t outer_max;  /**< outer iterations (0 = MMM_MC_KL_OUTER_DEFAULT) */
    uint32_t inner_max;  /**< moves per two-set pass (0 = unlimited) */
    uint32_t patience;   /**< a pass ends after this many moves without a new best
                              (0 = full depth: until every vertex has moved once) */
    double epsilon;      /**< minimum improvement that counts (>= 0) */
    const atomic_int *stop; /**< optional; when *stop != 0 the run ends after the current
                                 outer iteration (result still valid); borrowed */
    uint32_t threads;    /**< threads for the passes of one run (0 or 1 = the calling thread
                              only; at most the workspace's thread count). The result does not
                              depend on it (see below). */
    uint32_t singleton_patience; /**< patience of the passes of step 1 in which one of the two
                              clusters is a single vertex, when lower than `patience` (0 = same
                              as `patience`). Those passes are most of the work on large
                              components (each moves the whole other cluster) and find their
                              best prefix within a few moves in almost every case. */
    const uint8_t *focus; /**< optional [g->n]; borrowed. The input is taken as a converged KL
                              result except at the clusters holding a vertex with focus[v] != 0:
                              the first outer iteration examines only the pairs with such a
                              cluster and only those clusters' passes into a new cluster
                              (NULL = everything, as for any input). With a focus, every
                              label class of the input must be connected (it is not split
                              first), and stats.objective_before is the output's objective plus
                              the gains applied (not summed separately). mmm_kl_perturb uses
                              it. */
} mmm_kl_settings_t;

/** Figures of one run. */
typedef struct mmm_kl_stats {
    double objective_before; /**< objective of the input labelling */
    double objective_after;  /**< objective of the output labelling */
    uint32_t outer_iterations; /**< outer iterations run (the last may have been undone) */
    uint32_t moves_applied;  /**< accepted two-set passes (moves) */
    uint32_t joins_applied;  /**< accepted joins */
    uint64_t pairs_tried;    /**< two-set passes run (including those with a new cluster) */
    uint64_t moves_tried;    /**< tentative vertex moves over all passes */
} mmm_kl_stats_t;

/** Opaque KL workspace: per-vertex gain, moved flag, border heap, move log, cluster lists,
 *  explicit stack for relabelling components, neighbour-pair list. */
typedef struct mmm_kl_ws mmm_kl_ws_t;

/** Create a workspace for graphs of at most max_vertices vertices and max_half_edges
 *  half-edges, for one thread. @return the workspace (mmm_kl_ws_destroy), or NULL when out of
 *  memory. Allocates: heap, about 200 bytes per vertex + 60 per half-edge (pair lists, the
 *  partitioned adjacency copy, the joined-neighbour pool, the pass's cross-edge scratch). */
mmm_kl_ws_t *mmm_kl_ws_create(uint32_t max_vertices, size_t max_half_edges);

/** Same, for runs with up to `threads` threads (1..64): adds pass scratch of 52 bytes per
 *  vertex and 16 per half-edge for each thread beyond the first.
 *  @return the workspace, or NULL when out of memory or threads is 0 or > 64. */
mmm_kl_ws_t *mmm_kl_ws_create_threads(uint32_t max_vertices, size_t max_half_edges,
                                      uint32_t threads);

/** Free a workspace. @param[in] ws owned; NULL is fine. Allocates: never. */
void mmm_kl_ws_destroy(mmm_kl_ws_t *ws);

/** Improve a labelling by KLj.
 *  @param[in]     g       graph (mmm_mc.h CSR); borrowed
 *  @param[in]     s       limits; borrowed
 *  @param[in,out] ws      workspace sized for g
 *  @param[in,out] labels  [g->n] in: any labels < g->n; out: labels 0..k-1 numbered by
 *                         smallest vertex, each label class connected
 *  @param[out]    out_k   number of clusters
 *  @param[out]    stats   figures; may be NULL
 *  @return MMM_OK, MMM_E_INVAL (NULL args, label >= n, negative epsilon, more threads than
 *          the workspace has), MMM_E_NOMEM (g bigger than the workspace), MMM_E_BACKEND
 *          (a thread could not be started). Allocates: never (starts threads-1 threads,
 *          joined before return). */
MMM_NODISCARD mmm_status_t mmm_kl_run(const mmm_mc_csr_t *g, const mmm_kl_settings_t *s,
                                      mmm_kl_ws_t *ws, uint32_t *labels, uint32_t *out_k,
                                      mmm_kl_stats_t *stats);

/** Figures of mmm_kl_perturb. */
typedef struct mmm_kl_perturb_stats {
    double objective_before; /**< objective of the input labelling */
    double objective_after;  /**< objective of the output labelling */
    uint32_t rounds;         /**< rounds run */
    uint32_t accepted;       /**< rounds whose result was kept (strictly better) */
    uint64_t moves_tried;    /**< tentative vertex moves of all rounds' KL runs */
} mmm_kl_perturb_stats_t;

/** Perturb and repair (iterated local search) around a KL result: each round forces one join
 *  of two neighbouring clusters - the cluster of a vertex drawn at random and the cluster of
 *  one of its attractive neighbours in another cluster, drawn at random - and runs KL
 *  (settings s, focus on the joined cluster: mmm_kl_settings_t.focus) on that; the round's
 *  labelling is kept when its objective is lower by more than s->epsilon, else dropped. So
 *  the result is never worse than the input. KL alone never leaves a labelling in which every
 *  single join loses; a forced join lets its passes re-split the union differently, and
 *  re-cut the union's border with its neighbours. Deterministic for a given seed.
 *  @param[in]     g, s, ws  as mmm_kl_run (s->focus is ignored)
 *  @param[in]     rounds    rounds to run (0 = return the input, relabelled)
 *  @param[in]     max_join  largest union (vertices) a round forms (0 = no limit); both
 *                           clusters have >= 2 vertices (a single vertex joined to a cluster
 *                           is what a pass tries anyway)
 *  @param[in]     seed      random seed
 *  @param[in,out] labels    [g->n] in: a labelling (a KL result, for the focus to be right);
 *                           out: the best found, numbered as by mmm_kl_run
 *  @param[out]    out_k     number of clusters
 *  @param[out]    stats     figures; may be NULL
 *  @return as mmm_kl_run. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_kl_perturb(const mmm_mc_csr_t *g, const mmm_kl_settings_t *s,
                                          mmm_kl_ws_t *ws, uint32_t rounds, uint32_t max_join,
                                          uint64_t seed,
                                          uint32_t *labels, uint32_t *out_k,
                                          mmm_kl_perturb_stats_t *stats);

#ifdef __cplusplus
}
#endif
#endif
