/* mmm_eval.h - the evaluation protocol of DESIGN §4.8 over a table of cached classifier scores.
 *
 * Input: for every query frame its odometry route position (POSE s_m), its ground-truth
 * position on the map route (POSE_GT s_m, or POSE s_m for frame-aligned traversals), and a
 * classifier's per-hypothesis scores v(p) (what mmm_localizer_score returns; each frame is
 * scored once and reused by every run). The map gives its image positions and which images
 * hold a segment class.
 *
 * Protocol: test run k starts at the first query frame whose ground-truth s reaches
 * s_first + k * start_every_m, and ends at the goal: the first frame whose ground-truth s is
 * at least run_length_m beyond the start (runs whose goal lies beyond the traversal are not
 * runs). Over the run the MCL (mmm_mcl.h) starts uniform, takes a perception update at every
 * frame and a motion update (odometry difference) between frames. At the goal its ranked list,
 * thinned by greedy NMS at nms_m, is scored: the run is a Top-X hit when one of the first X
 * hypotheses lies within correct_m of the goal's ground truth.
 * Left out (and counted): runs whose frames see a map viewpoint (a map image within
 * overlap_m) less than min_seen_share of the time, or see a minimal-segment viewpoint (a map
 * image holding a class within overlap_m) less than min_segment_share of the time.
 * Chance level: the same runs scored with iid uniform random hypothesis values, averaged over
 * chance_trials draws (seeded); a point value (no interval).
 * Uncertainty: each Top-X accuracy hits/runs_used gets a 95 % Wilson score interval
 * (mmm_eval_wilson). It treats the runs as independent; runs that overlap (start_every_m <
 * run_length_m) share frames and are correlated, so for them the interval is too narrow.
 *
 * Memory: the runs are formed from the ground truth alone, so the scores can be streamed: a
 * classifier's frames are fed once, in order (mmm_eval_stream_*), and each run's MCL lives
 * only from its start frame to its goal. The state is O(frames + runs) plus one MCL
 * (O(N)) per run active at once (with the paper's flags one or two; with overlapping runs
 * about run_length_m / start_every_m + 1). mmm_eval_run is the same over a full score table.
 *
 * Call sequence: mmm_eval_params_default -> mmm_eval_run (per classifier) ->
 * mmm_eval_result_free; or mmm_eval_stream_create -> mmm_eval_stream_frame (every frame, in
 * order) -> mmm_eval_stream_finish -> mmm_eval_stream_destroy -> mmm_eval_result_free;
 * mmm_eval_wilson stands alone.
 * Library: mmm_evallib (tools; allocates its work arrays per call or at stream create).
 * Thread-safety: reentrant; a stream is single-threaded. */
#ifndef MMM_EVAL_H
#define MMM_EVAL_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

#define MMM_EVAL_MAX_TOPX 16
/** Normal quantile of a two-sided 95 % interval (the z of mmm_eval_run's ci_lo / ci_hi). */
#define MMM_EVAL_WILSON_Z95 1.959963984540054

/** Protocol settings (distances in m, or in the frame-spacing unit of frame-aligned data). */
typedef struct mmm_eval_params {
    double start_every_m;     /**< spacing of test-run starts (paper 100) */
    double run_length_m;      /**< start-to-goal distance (paper 10) */
    double nms_m;             /**< NMS radius (paper 10) */
    double correct_m;         /**< correctness radius (paper 10) */
    double overlap_m;         /**< viewpoint tolerance of the overlap filters */
    double min_seen_share;    /**< 0.8 */
    double min_segment_share; /**< 0.1 */
    uint32_t ntopx;           /**< entries of topx */
    uint32_t topx[MMM_EVAL_MAX_TOPX]; /**< X values, ascending (paper 10 20 50 100 200) */
    uint32_t chance_trials;   /**< random rankings per run for the chance level */
    uint64_t seed;            /**< chance RNG seed */
} mmm_eval_params_t;

/** The query traversal. */
typedef struct mmm_eval_query {
    uint32_t nframes;     /**< frames */
    const double *s_odo_m;/**< nframes odometry positions (motion updates); borrowed */
    const double *s_gt_m; /**< nframes ground-truth positions on the map route; borrowed */
    const uint8_t *scored;/**< nframes flags: 1 = the frame has scores (0 = failed to decode:
                               no perception update at that frame); NULL = all scored */
} mmm_eval_query_t;

/** The map as the protocol needs it. */
typedef struct mmm_eval_map {
    uint32_t nimages;            /**< map images */
    const double *image_s_m;     /**< nimages route positions; borrowed */
    const uint8_t *image_has_class; /**< nimages flags; borrowed */
    double route_length_m;       /**< D, m */
    double hyp_spacing_m;        /**< D_o, m */
} mmm_eval_map_t;

/** One run's outcome. */
typedef struct mmm_eval_run_info {
    uint32_t start_frame, goal_frame;
    double start_s_m, goal_s_m;  /**< ground truth */
    double seen_share, segment_share;
    int used;                    /**< 0 = left out */
    int32_t rank;                /**< 1-based rank of the first correct hypothesis after NMS,
                                      -1 = none among the reported ones */
    double best_s_m;             /**< top-ranked hypothesis */
} mmm_eval_run_info_t;

/** Results of one classifier. */
typedef struct mmm_eval_result {
    uint32_t runs_total;          /**< runs whose goal lies on the traversal */
    uint32_t runs_used;           /**< runs scored */
    uint32_t left_out_seen;       /**< left out: map viewpoint overlap < min_seen_share */
    uint32_t left_out_segment;    /**< left out: segment overlap < min_segment_share */
    uint32_t hits[MMM_EVAL_MAX_TOPX];   /**< Top-X hits */
    double acc[MMM_EVAL_MAX_TOPX];      /**< Top-X accuracy hits / runs_used, 0..1; 0 when
                                             runs_used == 0 (no value: check runs_used) */
    double ci_lo[MMM_EVAL_MAX_TOPX];    /**< 95 % Wilson interval of acc, lower end, 0..1;
                                             NaN when runs_used == 0 */
    double ci_hi[MMM_EVAL_MAX_TOPX];    /**< upper end, 0..1; NaN when runs_used == 0 */
    double chance[MMM_EVAL_MAX_TOPX];   /**< Top-X chance level, 0..1 (mean over runs_used x
                                             chance_trials random rankings; point value);
                                             0 when runs_used == 0 */
    uint32_t nhyps;               /**< MCL hypotheses */
    mmm_eval_run_info_t *runs;    /**< runs_total entries (malloc'ed; mmm_eval_result_free) */
} mmm_eval_result_t;

/** Paper defaults: 100, 10, 10, 10; overlap = correct_m; 0.8 / 0.1; X = 10 20 50 100 200;
 *  200 chance trials; seed 1. */
mmm_eval_params_t mmm_eval_params_default(void);

/** Run the protocol.
 *  @param[in] prm     settings
 *  @param[in] q       query traversal
 *  @param[in] map     map positions
 *  @param[in] scores  q->nframes rows of nhyps per-hypothesis scores (row-major); borrowed;
 *                     nhyps must equal the MCL's N for (route_length_m, hyp_spacing_m)
 *  @param[in] nhyps   N
 *  @param[out] out    results (release with mmm_eval_result_free); ci_lo / ci_hi are
 *                     mmm_eval_wilson(hits[x], runs_used, MMM_EVAL_WILSON_Z95)
 *  @return MMM_OK, MMM_E_INVAL (inconsistent sizes or parameters), MMM_E_NOMEM.
 *  Allocates: work arrays (freed) and out->runs. */
MMM_NODISCARD mmm_status_t mmm_eval_run(const mmm_eval_params_t *prm, const mmm_eval_query_t *q,
                                        const mmm_eval_map_t *map, const float *scores,
                                        uint32_t nhyps, mmm_eval_result_t *out);

/** A streamed evaluation of one classifier (opaque). */
typedef struct mmm_eval_stream mmm_eval_stream_t;

/** Form the test runs and their overlap filters and size the MCL states for a streamed
 *  evaluation (the runs, left-out counts and frames are those of mmm_eval_run).
 *  @param[in]  prm    settings; copied
 *  @param[in]  q      query: nframes and s_gt_m are read here (borrowed, not kept);
 *                     s_odo_m and scored are not read (the frames bring them)
 *  @param[in]  map    map positions; borrowed, not kept
 *  @param[in]  nhyps  N; must equal the MCL's N for (route_length_m, hyp_spacing_m)
 *  @param[out] out    the stream (mmm_eval_stream_destroy)
 *  @return MMM_OK, MMM_E_INVAL (inconsistent sizes or parameters), MMM_E_NOMEM.
 *  Allocates: the run list, one MCL block per run active at once, N-sized chance scratch. */
MMM_NODISCARD mmm_status_t mmm_eval_stream_create(const mmm_eval_params_t *prm,
                                                  const mmm_eval_query_t *q,
                                                  const mmm_eval_map_t *map, uint32_t nhyps,
                                                  mmm_eval_stream_t **out);

/** Feed the next query frame (frames 0 .. nframes-1, in order): the runs starting here get an
 *  MCL (uniform), every active run moves by the odometry difference to the previous frame
 *  (not at its start frame) and takes the perception update, and the runs whose goal this is
 *  are ranked, thinned and scored, and their MCL released.
 *  @param[in] s_odo_m  the frame's odometry route position, m
 *  @param[in] scores   N per-hypothesis scores; borrowed (read during the call only);
 *                      NULL = the frame has no scores (no perception update)
 *  @return MMM_OK, MMM_E_INVAL (more frames than nframes, odometry not finite inside a used
 *          run, a bad score, or an earlier failure: the stream refuses every later call).
 *  Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_eval_stream_frame(mmm_eval_stream_t *es, double s_odo_m,
                                                 const float *scores);

/** Runs that need an MCL at once (the MCL states the stream holds). Allocates: never. */
uint32_t mmm_eval_stream_mcl_slots(const mmm_eval_stream_t *es);

/** The results, once every frame was fed: as mmm_eval_run's (the chance level is drawn here,
 *  run by run in start order).
 *  @param[out] out  results (release with mmm_eval_result_free)
 *  @return MMM_OK, MMM_E_INVAL (frames missing, or the stream failed), MMM_E_NOMEM.
 *  Allocates: out->runs. */
MMM_NODISCARD mmm_status_t mmm_eval_stream_finish(mmm_eval_stream_t *es, mmm_eval_result_t *out);

/** Release a stream (NULL is fine). */
void mmm_eval_stream_destroy(mmm_eval_stream_t *es);

/** Flag the query frames that a test run spans (its start frame to its goal, both included),
 *  from q->s_gt_m alone, exactly as mmm_eval_run forms its runs (q->scored is not read); the
 *  protocol reads no score of an unflagged frame, so a caller may leave those unscored.
 *  @param[out] need  q->nframes flags (1 = inside a run)
 *  @return the number of flagged frames. Allocates: never. */
uint32_t mmm_eval_frames_needed(const mmm_eval_params_t *prm, const mmm_eval_query_t *q,
                                uint8_t *need);

/** Parse a --topx list ("10,20,50": ascending integers >= 1, at most MMM_EVAL_MAX_TOPX) into
 *  prm->topx / prm->ntopx.
 *  @return 1 on success, 0 on a bad list (prm unchanged). Allocates: never. */
int mmm_eval_parse_topx(const char *list, mmm_eval_params_t *prm);

/** Release out->runs. */
void mmm_eval_result_free(mmm_eval_result_t *r);

/** Wilson score interval of a binomial proportion hits / n:
 *  (p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n), p = hits / n, clamped to [0, 1]
 *  (lo is exactly 0 when hits == 0, hi exactly 1 when hits == n).
 *  E.g. z = MMM_EVAL_WILSON_Z95: 5 / 10 -> [0.2366, 0.7634]; 0 / 10 -> [0, 0.2775].
 *  @param[in]  hits  successes, <= n
 *  @param[in]  n     trials; 0 = no value: *lo = *hi = NaN (print as n/a)
 *  @param[in]  z     normal quantile, >= 0 (MMM_EVAL_WILSON_Z95 for 95 %)
 *  @param[out] lo    lower end, 0..1; NaN when n == 0, hits > n or z is not a finite value >= 0
 *  @param[out] hi    upper end, 0..1; NaN in the same cases
 *  Allocates: never. */
void mmm_eval_wilson(uint32_t hits, uint32_t n, double z, double *lo, double *hi);

#ifdef __cplusplus
}
#endif
#endif
