/* mmm_mc.h - minimum-cost multicut: problem, loader, objective, validity, and the solver.
 *
 * Problem: an undirected graph with a cost per edge. A multicut cuts some edges; the
 * segments are the connected components of the uncut edges. The objective is the sum of the
 * costs of the cut edges (lower is better): a positive cost attracts (paid when cut), a
 * negative cost repels. DESIGN.md §4.4, STYLE.md §11.
 *
 * Solver (mmm_mc_solve): split into the connected components of the positive-cost edge graph
 * (independent sub-problems: some optimal multicut cuts every edge between two of them),
 * then per sub-problem GAEC (mmm_gaec.h) and Kernighan-Lin with joins (mmm_kl.h); a
 * sub-problem of >= MMM_MC_STARTS_MIN_V vertices and >= half the largest's gets
 * settings.starts such runs from differently stopped GAECs, one job each on the workers, and
 * keeps the best; on a sub-problem of >= settings.kl_perturb_min_v vertices, the job that
 * finishes its last start then perturbs and repairs the best start's labels
 * (mmm_kl_perturb: forced joins of neighbouring clusters, each followed by KL around the
 * union, kept when better; a fixed seed and round count). A giant
 * sub-problem (>= 1000 vertices and >= a quarter of all sub-problem edges) is solved first,
 * alone, with its KL passes on all `threads` threads when settings.kl_team is set (mmm_kl.h:
 * same result as on one); the other jobs run on `threads` workers, one job each, and each
 * writes its labels into its own fixed slots. So the labels depend neither on thread timing
 * nor on the thread count. Every solve is validated (labels == connected components of the
 * uncut edges) and is never worse than GAEC's.
 *
 * Call sequence: [mmm_mc_load_plain -> ] mmm_mc_solve -> [mmm_mc_objective, mmm_mc_check]
 *                [-> mmm_mc_problem_destroy].
 * Thread-safety: all functions are reentrant (no global state); mmm_mc_solve starts and joins
 * its own worker threads; the progress and log hooks are called from the calling thread only.
 * Allocates: mmm_mc_load_plain, mmm_mc_check and mmm_mc_solve use the heap
 * (documented per function); nothing else does. */
#ifndef MMM_MC_H
#define MMM_MC_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_log.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Default number of KL outer iterations (passes over the component adjacency). */
#define MMM_MC_KL_OUTER_DEFAULT 100u
/** Default minimum improvement of the objective that counts as progress. */
#define MMM_MC_EPSILON_DEFAULT 1e-9
/** Default number of worker threads. */
#define MMM_MC_THREADS_DEFAULT 2u
/** Largest accepted thread count. */
#define MMM_MC_THREADS_MAX 64u
/** Default patience of KL passes between a cluster and a single vertex (mmm_kl.h). */
#define MMM_MC_KL_SINGLETON_PATIENCE_DEFAULT 64u
/** Default vertices per move of start 0's singleton patience (settings.kl_singleton_scale). */
#define MMM_MC_KL_SINGLETON_SCALE_DEFAULT 64u
/** Default KL singleton patience of the starts after the first (settings.starts). */
#define MMM_MC_START_SINGLETON_PATIENCE_DEFAULT 8u
/** Default number of starts tried on a large sub-problem (see settings.starts). */
#define MMM_MC_STARTS_DEFAULT 3u
/** Most starts per sub-problem. */
#define MMM_MC_STARTS_MAX 8u
/** Default perturb-and-repair rounds per 1000 vertices (settings.kl_perturb). */
#define MMM_MC_PERTURB_DEFAULT 6u
/** Default smallest sub-problem (vertices) that is perturbed (settings.kl_perturb_min_v). */
#define MMM_MC_PERTURB_MIN_V_DEFAULT 10000u
/** KL patience of a perturb round's passes (mmm_kl_perturb). */
#define MMM_MC_PERTURB_PATIENCE 32u
/** KL singleton patience of a perturb round's passes. */
#define MMM_MC_PERTURB_SINGLETON_PATIENCE 8u
/** Largest union (vertices) a perturb round joins. */
#define MMM_MC_PERTURB_MAX_JOIN 300u
/** Smallest sub-problem (vertices) on which more than one start is tried. */
#define MMM_MC_STARTS_MIN_V 3000u

/** Solver settings. Fill with mmm_mc_settings_default, then override. */
typedef struct mmm_mc_settings {
    uint32_t threads;      /**< worker threads (0 = 2; <= 64); the result does not depend on it */
    uint32_t kl_outer_max; /**< KL outer iterations per sub-problem (0 = default 100) */
    uint32_t kl_inner_max; /**< KL moves tried per two-cluster pass (0 = unlimited) */
    uint32_t kl_patience;  /**< KL: moves without a new best before a pass ends
                                (0 = full depth, the default; see mmm_kl.h) */
    uint32_t kl_singleton_patience; /**< KL: patience of passes between a cluster and a single
                                vertex (0 = kl_patience; default 64; see mmm_kl.h) */
    uint32_t kl_singleton_scale; /**< start 0 on a sub-problem of n vertices uses singleton
                                patience max(kl_singleton_patience, n / kl_singleton_scale)
                                (0 = off; default 64: more than 64 from 4096 vertices on, where
                                the clusters and the moves that pay off get longer) */
    uint32_t starts;       /**< starts per sub-problem of >= MMM_MC_STARTS_MIN_V vertices and
                                >= half the vertices of the largest sub-problem
                                (1..MMM_MC_STARTS_MAX; 0 = 1): start i > 0 is GAEC stopped once
                                the best merge gains <= tau_i x the sub-problem's mean positive
                                cost, then KL; the lowest objective is kept (ties: lower i).
                                One GAEC run gives every start's stop (mmm_gaec_run_stops),
                                in start 0's job; the others wait for it.
                                Starts are separate jobs on the workers, so they also use
                                the threads on one giant component; the labels do not depend
                                on the thread count. Default 3. */
    uint32_t start_singleton_patience; /**< kl_singleton_patience of the starts i > 0 (cheaper
                                passes; 0 = kl_singleton_patience; default 8) */
    uint32_t kl_perturb;   /**< perturb-and-repair rounds (mmm_kl_perturb) per 1000 vertices,
                                run on the best start's labels of a sub-problem of
                                >= kl_perturb_min_v vertices, by the job that finishes its last
                                start (0 = none; default 6) */
    uint32_t kl_perturb_min_v; /**< see kl_perturb (default 10000) */
    uint64_t seed;         /**< seed of the perturb rounds' draws (default 0); the result
                                depends on it, not on the thread count */
    int run_kl;            /**< 0 = GAEC only, else GAEC then KLj */
    int kl_team;           /**< 1 = a giant sub-problem's KL passes on all threads (see above;
                                same labels; measured slower than one thread on this loaded
                                2-core machine, so 0 = off is the default) */
    double epsilon;        /**< minimum improvement that counts (>= 0, finite) */
    /** Optional; called from the calling thread, between sub-problems and about every 20 ms
     *  while waiting for the workers, with the fraction of sub-problem edges solved (0..1).
     *  A nonzero return stops early with a valid labelling: sub-problems not yet reached stay
     *  all-singleton, those in progress finish GAEC and end KL after the current outer
     *  iteration (result.stopped_early = 1). */
    int (*progress)(void *user, double fraction_done);
    void *progress_user; /**< passed to progress; borrowed */
    mmm_log_fn log;      /**< optional; NULL = silent */
    void *log_user;      /**< passed to log; borrowed */
} mmm_mc_settings_t;

/** Figures of one solve. */
typedef struct mmm_mc_result {
    double objective;      /**< sum of costs of cut edges of the returned labelling */
    double objective_gaec; /**< same after GAEC only (before KL) */
    uint32_t components;   /**< segments in the returned labelling */
    uint32_t subproblems;  /**< connected components of the positive-edge graph */
    uint32_t largest_subproblem; /**< vertices of the largest sub-problem */
    double time_ms;        /**< wall time of the solve, ms */
    double time_decompose_ms; /**< part of time_ms spent splitting into sub-problems, ms */
    int stopped_early;     /**< 1 if the progress callback stopped the run */
    uint64_t kl_pairs;     /**< KL two-set passes run, over all sub-problems */
    uint64_t kl_moves;     /**< KL tentative vertex moves, over all sub-problems */
    uint32_t kl_outer_most; /**< most KL outer iterations any sub-problem needed */
} mmm_mc_result_t;

/** A problem held as an edge list (heap, from mmm_mc_load_plain). */
typedef struct mmm_mc_problem {
    uint32_t n_vertices; /**< vertex ids are 0..n_vertices-1 */
    uint32_t n_edges;    /**< number of edges */
    uint32_t *edge_u;    /**< [n_edges] first endpoint */
    uint32_t *edge_v;    /**< [n_edges] second endpoint */
    double *cost;        /**< [n_edges] cost, paid when the edge is cut */
} mmm_mc_problem_t;

/** A weighted graph in CSR form (the solvers' input): vertex i's incident half-edges are
 *  j = off[i] .. off[i+1]-1, with neighbour nbr[j] and cost w[j]; every undirected edge appears
 *  twice (once per endpoint) with the same cost; no self-loops; parallel edges allowed (their
 *  costs add). off[0] need not be 0: a sub-problem is a window of a larger CSR. */
typedef struct mmm_mc_csr {
    uint32_t n;          /**< vertices 0..n-1 */
    const size_t *off;   /**< [n+1] half-edge offsets into nbr/w; borrowed */
    const uint32_t *nbr; /**< neighbour vertex per half-edge (0..n-1); borrowed */
    const double *w;     /**< cost per half-edge; borrowed */
} mmm_mc_csr_t;

/** Fill settings with the defaults: 2 threads, KL on, 100 outer iterations, epsilon 1e-9,
 *  no hooks. @param[out] s settings. Allocates: never. */
void mmm_mc_settings_default(mmm_mc_settings_t *s);

/** Check settings. @param[in] s borrowed.
 *  @return MMM_OK, MMM_E_INVAL (NULL, threads > 64, epsilon negative or not finite).
 *  Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_mc_settings_check(const mmm_mc_settings_t *s);

/** Solve a multicut problem given as an edge list.
 *  Self-loops (u == v) are allowed and never cut; parallel edges are allowed (costs add).
 *  @param[in]  n_vertices  vertex count (ids 0..n_vertices-1); may be 0
 *  @param[in]  n_edges     edge count
 *  @param[in]  edge_u      [n_edges] endpoints; borrowed
 *  @param[in]  edge_v      [n_edges] endpoints; borrowed
 *  @param[in]  cost        [n_edges] costs, finite; borrowed
 *  @param[in]  s           settings (NULL = defaults); borrowed
 *  @param[out] labels      [n_vertices] segment per vertex, 0..components-1, numbered in order
 *                          of each segment's smallest vertex id (deterministic)
 *  @param[out] res         figures of the solve; may be NULL
 *  @return MMM_OK, MMM_E_INVAL (NULL array with n > 0, vertex id out of range, cost not finite,
 *          n_edges >= 2^31, bad settings), MMM_E_NOMEM (heap exhausted), MMM_E_BACKEND
 *          (thread start failed, or the internal validity check failed: a bug, logged).
 *  Allocates: heap, freed before return: 24 bytes per edge inside a sub-problem, about 40 per
 *  vertex, and per thread a GAEC + KL workspace sized for the largest sub-problem (mmm_gaec.h,
 *  mmm_kl.h; the first one's KL workspace has per-thread scratch when there is a giant
 *  sub-problem), and the labels of the extra starts (4 bytes per vertex of a large sub-problem
 *  and start); on tracks_1e7 (10^7 edges) 455 MiB peak for the whole mmm-segment --graph
 *  process including the loaded problem. Starts threads-1 worker threads, and
 *  for each giant sub-problem threads-1 KL threads (all joined before return). */
MMM_NODISCARD mmm_status_t mmm_mc_solve(uint32_t n_vertices, uint32_t n_edges,
                                        const uint32_t *edge_u, const uint32_t *edge_v,
                                        const double *cost, const mmm_mc_settings_t *s,
                                        uint32_t *labels, mmm_mc_result_t *res);

/** Objective of a labelling: the sum of the costs of edges whose endpoints differ.
 *  @param[in]  n_vertices, n_edges, edge_u, edge_v, cost  the problem; borrowed
 *  @param[in]  labels  [n_vertices] any labels; borrowed
 *  @param[out] out_objective  the sum (Kahan-compensated)
 *  @return MMM_OK, MMM_E_INVAL (NULL pointer with n > 0, vertex id out of range).
 *  Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_mc_objective(uint32_t n_vertices, uint32_t n_edges,
                                            const uint32_t *edge_u, const uint32_t *edge_v,
                                            const double *cost, const uint32_t *labels,
                                            double *out_objective);

/** Check that a labelling is a valid multicut: every label class is connected through edges
 *  whose endpoints carry that label (so no uncut edge joins two segments and no segment is
 *  split; i.e. labels are exactly the connected components of the uncut edges).
 *  @param[in]  n_vertices, n_edges, edge_u, edge_v  the graph; borrowed
 *  @param[in]  labels  [n_vertices] labels, each < n_vertices; borrowed
 *  @param[out] out_valid       1 valid, 0 not
 *  @param[out] out_components  number of distinct labels; may be NULL
 *  @return MMM_OK, MMM_E_INVAL (NULL pointer, id or label out of range), MMM_E_NOMEM.
 *  Allocates: heap, 8 bytes per vertex, freed before return. */
MMM_NODISCARD mmm_status_t mmm_mc_check(uint32_t n_vertices, uint32_t n_edges,
                                        const uint32_t *edge_u, const uint32_t *edge_v,
                                        const uint32_t *labels, int *out_valid,
                                        uint32_t *out_components);

/** Load a plain instance: line 1 "n m", then m lines "u v cost" (0-based ids, whitespace
 *  separated; blank lines and lines starting with '#' are skipped). A path ending in ".gz" is
 *  read through a `gzip -dc` pipe.
 *  @param[in]  path  file name; borrowed
 *  @param[in]  log, log_user  error sink (the message names the file and line); may be NULL
 *  @param[out] out   new problem, owned by the caller (mmm_mc_problem_destroy); NULL on error
 *  @return MMM_OK, MMM_E_INVAL (NULL args), MMM_E_IO (cannot open or read, gzip failed),
 *          MMM_E_DECODE (bad header, bad line, id out of range, cost not finite, fewer or more
 *          edge lines than m; the log message carries the line number), MMM_E_NOMEM.
 *  Allocates: heap, 16 bytes per edge (kept in *out) plus a read buffer. */
MMM_NODISCARD mmm_status_t mmm_mc_load_plain(const char *path, mmm_log_fn log, void *log_user,
                                             mmm_mc_problem_t **out);

/** Free a problem from mmm_mc_load_plain. @param[in] p owned; NULL is fine. */
void mmm_mc_problem_destroy(mmm_mc_problem_t *p);

/** Objective of a labelling of a CSR graph: the sum of the costs of cut edges (each undirected
 *  edge counted once; Kahan-compensated, in vertex order, so deterministic).
 *  @param[in] g       graph; borrowed
 *  @param[in] labels  [g->n] labels; borrowed
 *  @return the objective. Allocates: never. */
double mmm_mc_csr_objective(const mmm_mc_csr_t *g, const uint32_t *labels);

#ifdef __cplusplus
}
#endif
#endif
