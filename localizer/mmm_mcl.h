/* mmm_mcl.h - topometric Monte Carlo localization on the map route (DESIGN §4.7).
 *
 * Hypotheses are route positions s_p = p * D_o, p = 0..N-1, with N = floor(D / D_o) + 1
 * (D = route length, D_o = hypothesis spacing, default 1 m; both ends of the route are
 * hypotheses). Each hypothesis carries an accumulated likelihood L(p):
 *   - start / _reset:  L(p) = 1 / N (uniform);
 *   - motion (_move):  drift-free, s += ds for every hypothesis. L is shifted by whole bins;
 *                      the fractional part of ds is carried to the next call, so the sum of
 *                      shifts equals the sum of ds exactly (to one bin). Mass shifted past
 *                      either end of the route leaves it (counted in stats.mass_dropped);
 *                      bins shifted in start at 0.
 *   - perception (_perceive): a classifier's non-negative scores v(p) become
 *                      dL(p) = v(p) / sum v (so sum dL = 1; all-zero scores give the uniform
 *                      dL = 1/N) and L(p) += dL(p).
 *   - output (_ranked): hypotheses sorted by L, best first, optionally thinned by NMS: a
 *                      hypothesis is dropped when a higher kept one lies within nms_m
 *                      (greedy NMS; ties broken by the lower index).
 *
 * Call sequence: mmm_mcl_mem_size -> mmm_mcl_init -> (_move | _perceive | _ranked)... ->
 *                _reset ... -> mmm_mcl_fini.
 * Thread-safety: an object is single-threaded; two objects never interact.
 * Allocates: never (every array comes from the caller's block at init). */
#ifndef MMM_MCL_H
#define MMM_MCL_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_arena.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Default hypothesis spacing D_o, m (paper). */
#define MMM_MCL_DEFAULT_SPACING_M 1.0
/** Cap on hypotheses (guards a corrupt route length). */
#define MMM_MCL_MAX_HYPS 50000000u

/** Configuration, checked by _init. */
typedef struct mmm_mcl_config {
    double route_length_m; /**< D, m; > 0 (a one-image map has D = 0: N = 1) or == 0 */
    double spacing_m;      /**< D_o, m; > 0 */
} mmm_mcl_config_t;

/** Counters. */
typedef struct mmm_mcl_stats {
    uint64_t moves;          /**< _move calls */
    uint64_t perceptions;    /**< _perceive calls */
    uint64_t flat_perceptions; /**< perceptions whose scores were all zero (uniform dL used) */
    uint64_t bad_scores;     /**< perceptions refused for a NaN / negative / infinite score */
    double mass_dropped;     /**< L mass shifted off the route ends */
} mmm_mcl_stats_t;

/** The MCL state. Fields are private; exposed for static storage only. */
typedef struct mmm_mcl {
    mmm_mcl_config_t cfg;
    uint32_t n;          /**< hypotheses N */
    double *L;           /**< N accumulated likelihoods */
    double *tmp;         /**< N scratch */
    uint32_t *order;     /**< N ranking scratch */
    uint8_t *suppressed; /**< N NMS scratch */
    double carry_m;      /**< fractional motion not yet applied, m */
    mmm_mcl_stats_t stats;
} mmm_mcl_t;

/** Number of hypotheses N for a config (0 when the config is invalid). Allocates: never. */
uint32_t mmm_mcl_count(const mmm_mcl_config_t *cfg);

/** Bytes of the block _init needs (0 when the config is invalid). Allocates: never. */
size_t mmm_mcl_mem_size(const mmm_mcl_config_t *cfg);

/** Build the state in a caller block and set L uniform.
 *  @param[out] m    state
 *  @param[in]  cfg  copied
 *  @param[in]  mem, len  block of at least mmm_mcl_mem_size(cfg) bytes; kept
 *  @return MMM_OK, MMM_E_INVAL (bad config or NULL), MMM_E_NOMEM (block too small).
 *  Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_mcl_init(mmm_mcl_t *m, const mmm_mcl_config_t *cfg, void *mem,
                                        size_t len);

/** Back to the start state: L uniform, carry 0, counters kept. Allocates: never. */
void mmm_mcl_reset(mmm_mcl_t *m);

/** Release (nothing to free; the block belongs to the caller). */
void mmm_mcl_fini(mmm_mcl_t *m);

/** Hypotheses N. */
uint32_t mmm_mcl_size(const mmm_mcl_t *m);

/** Route position of hypothesis p, m. */
double mmm_mcl_position_m(const mmm_mcl_t *m, uint32_t p);

/** Hypothesis nearest to route position s_m (clamped to the route). */
uint32_t mmm_mcl_index_of(const mmm_mcl_t *m, double s_m);

/** View of L (N values), valid until _fini. */
const double *mmm_mcl_likelihood(const mmm_mcl_t *m);

/** Counters. */
const mmm_mcl_stats_t *mmm_mcl_stats(const mmm_mcl_t *m);

/** Motion update: s += ds_m for every hypothesis (drift-free).
 *  @param[in] ds_m  travelled route distance, m (negative = backwards); finite
 *  @return MMM_OK, MMM_E_INVAL (NaN or infinite ds; state unchanged). Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_mcl_move(mmm_mcl_t *m, double ds_m);

/** Perception update: dL = v / sum v, L += dL.
 *  @param[in]  v       N non-negative finite scores; borrowed
 *  @param[out] out_dL  N values of dL (sum 1), or NULL
 *  @return MMM_OK, MMM_E_INVAL (NaN, negative or infinite score; state unchanged,
 *          stats.bad_scores++). Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_mcl_perceive(mmm_mcl_t *m, const float *v, double *out_dL);

/** Ranked hypotheses, best first, thinned by greedy NMS.
 *  @param[in]  nms_m     suppression radius, m (0 = no NMS; a hypothesis is dropped when a
 *                        higher kept one lies within <= nms_m)
 *  @param[out] out_idx   cap hypothesis indices (or NULL)
 *  @param[out] out_s_m   cap positions, m (or NULL)
 *  @param[out] out_L     cap likelihoods (or NULL)
 *  @param[in]  cap       capacity of the out arrays
 *  @param[out] out_n     number written (min(cap, survivors))
 *  @return MMM_OK, MMM_E_INVAL (negative/NaN nms_m). Allocates: never (uses the scratch
 *          arrays of the state; O(N log N)). */
MMM_NODISCARD mmm_status_t mmm_mcl_ranked(mmm_mcl_t *m, double nms_m, uint32_t *out_idx,
                                          double *out_s_m, double *out_L, uint32_t cap,
                                          uint32_t *out_n);

/** Rank any array of N values the way _ranked does (used by the evaluation for chance levels).
 *  @param[in]  v          N values; borrowed
 *  @param[in]  spacing_m  D_o, m (bin p is at p * spacing_m)
 *  @param[in]  nms_m      NMS radius, m (0 = none)
 *  @param[out] order      N scratch indices; @param[out] supp N scratch bytes
 *  @param[out] out_idx    cap indices, best first
 *  @return MMM_OK, MMM_E_INVAL. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_mcl_rank_array(const double *v, uint32_t n, double spacing_m,
                                              double nms_m, uint32_t *order, uint8_t *supp,
                                              uint32_t *out_idx, uint32_t cap, uint32_t *out_n);

#ifdef __cplusplus
}
#endif
#endif
