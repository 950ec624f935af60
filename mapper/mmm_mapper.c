#include "mmm_mapper.h"

#include <assert.h>
#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mmm_arena.h"
#include "mmm_camview.h"
#include "mmm_cv_img.h"
#include "mmm_img.h"
#include "mmm_intake.h"
#include "mmm_msg_boxes_t.h"
#include "mmm_msg_pose_t.h"
#include "mmm_pub.h"

static const char *const k_counter_names[MMM_MC_COUNT] = {
    "frames_in",       "frames_processed", "dropped_queue",  "rejected_oversize",
    "bad_decode",      "bad_pixfmt",       "size_change",    "bad_message",
    "utime_backwards", "bad_pose",         "boxes_unmatched", "boxes_dropped",
    "boxes_invalid",   "edges_dropped",    "poses_in",       "boxes_in",
    "pose_missing",    "publish_fail",     "backend_error",  "tracks_live",
    "tracks_born",     "tracks_died",      "boxes_out",      "edges_out",
    "queue_used",      "queue_cap",        "tracks_cap",
};

static const char *const k_stage_names[MMM_MS_COUNT] = {"decode", "klt", "detect", "edges",
                                                        "publish"};

static const char k_node[] = "mmm-mapper";

/* Two-stage pipeline (threads = 2, detector yolo): frame slots, each with its gray and BGR
 * buffers and its boxes (pipe_depth + 1 of them: the frame in hand and the frames taken
 * ahead). A frame is decoded into a slot; its BGR image goes to the detector as a job while
 * the mapper thread tracks it; edges are built when both are done. Jobs are claimed in
 * submission order by the detector thread and, with pipe_share, by the mapper thread while
 * it waits for a frame's boxes (on its own copy of the network). */
#define PIPE_SLOTS_MAX (MMM_MAPPER_PIPE_DEPTH_MAX + 1u)

/* A detector job: filled by the mapper thread before it is submitted, the results by the
 * thread that claimed it before it is marked done (flags under the mutex). */
typedef struct pipe_job {
    mmm_img_u8_t bgr;       /* the frame, in its slot (or in the queued message) */
    uint32_t slot;          /* frame slot */
    mmm_box_det_t *boxes;   /* boxes[slot]: [max_boxes] results */
    int cancel;             /* dropped before it ran: the claimer skips the detector */
    int done;               /* results written */
    int on_caller;          /* run by the mapper thread (pipe_share) */
    mmm_status_t front_st;  /* pipe_split: the front's result (run by the mapper thread) */
    double front_ms;        /* pipe_split: the front's time, ms (mapper thread, wall) */
    mmm_status_t st;        /* result of the detector */
    uint32_t n;             /* boxes written */
    double ms;              /* detector time, ms (wall, on the thread that ran it) */
    double cpu_ms;          /* that thread's CPU time on it, ms */
    mmm_box_stats_t counts; /* the detector's counters of this job, added when taken */
} pipe_job_t;

/* A frame taken ahead: decoded, its job submitted, waiting at queue position i + 1 while
 * the frame in hand finishes (position i once that one is popped). */
typedef struct pipe_ahead {
    int64_t fi;             /* frame index */
    int64_t utime;          /* frame utime */
    uint64_t seq;           /* its job */
    mmm_img_u8_t gray;      /* its gray view (slot or queued message) */
    double ms;              /* time spent decoding it, ms (added to its decode stage) */
} pipe_ahead_t;

/* A queued frame's pose, looked up when the frame became ready to process (the moment the
 * one-thread run that steps after every message processes it), so a frame processed later
 * (read ahead for the pipeline, or stepped late) sees the poses it would have seen then. */
typedef struct bound_pose {
    int bound;              /* looked up */
    int ok;                 /* a usable pose was found */
    mmm_pose_t pose;
} bound_pose_t;

struct mmm_mapper {
    mmm_mapper_config_t cfg;
    mmm_fqueue_t q;
    bound_pose_t *bpose;    /* [queue_len], by queue slot */
    mmm_posering_t poses;
    mmm_klt_t klt;
    mmm_box_t box;
    mmm_box_t box2;         /* pipe_share: the mapper thread's network (have_box2) */
    int have_box2;
    mmm_pub_t pub;
    uint32_t nslots;        /* frame slots: 1, or pipe_depth + 1 with the pipeline */
    uint8_t *gray[PIPE_SLOTS_MAX];        /* max_w * max_h */
    uint8_t *bgr[PIPE_SLOTS_MAX];         /* max_w * max_h * 3 (detector yolo only) */
    mmm_box_det_t *boxes[PIPE_SLOTS_MAX]; /* [max_boxes] */
    uint32_t dec_count;     /* frames decoded (the next decode goes to slot dec_count % nslots) */
    /* pipeline (threaded = 1): the detector thread and its jobs */
    int threaded;
    uint32_t depth;         /* frames taken ahead at most */
    int share;              /* the mapper thread detects while it waits */
    uint32_t split;         /* the mapper thread runs the network's first `split` layers */
    pthread_t worker;
    pthread_mutex_t mu;
    pthread_cond_t cv_job, cv_done;
    pipe_job_t job[PIPE_SLOTS_MAX]; /* job seq lives in job[seq % nslots] */
    uint64_t sub_seq;       /* jobs submitted */
    uint64_t claim_seq;     /* jobs claimed (in order, by either thread) */
    int quit;
    /* lookahead: the next queued frames, decoded and submitted while this one finishes */
    pipe_ahead_t la[MMM_MAPPER_PIPE_DEPTH_MAX];
    uint32_t la_n;          /* frames taken ahead, la[0] the oldest */
    mmm_edge_t *edges;      /* [max_edges] */
    uint32_t max_edges;
    int have_frame;         /* a frame was processed since the (re)start */
    int64_t last_utime;     /* of the last processed frame */
    int64_t last_seen_utime;/* latest utime of any message (log rate limiting) */
    uint32_t cur_w, cur_h;  /* size of the last processed frame */
    int64_t next_box_id;
    int have_status;
    int64_t last_status_utime;
    double period_ms[MMM_MS_COUNT];
    uint64_t period_frames;
    uint64_t klt_died_base; /* tracker deaths already accounted */
    mmm_ratelimit_t rl[MMM_MC_COUNT];
    mmm_mapper_stats_t st;
    char cfg_path[2 * MMM_MAPPER_PATH_MAX + 2];
    char weights_path[2 * MMM_MAPPER_PATH_MAX + 2];
};

/* ---- config ------------------------------------------------------------------------ */

static void copy_str(char *dst, size_t cap, const char *src)
{
    size_t n = strlen(src);
    if (n >= cap)
        n = cap - 1;
    memcpy(dst, src, n);
    dst[n] = '\0';
}

void mmm_mapper_config_default(mmm_mapper_config_t *cfg)
{
    assert(cfg);
    memset(cfg, 0, sizeof *cfg);
    cfg->max_width_px = 1280;
    cfg->max_height_px = 720;
    cfg->max_msg_bytes = 0;
    cfg->queue_len = 4;
    cfg->threads = 1;
    cfg->pipe_depth = 3;
    cfg->pipe_share = 1;
    cfg->pipe_split = 2;
    cfg->pose_ring_len = 64;
    cfg->pose_max_gap_us = 500000;
    mmm_klt_config_default(&cfg->klt, cfg->max_width_px, cfg->max_height_px);
    mmm_box_config_default(&cfg->box);
    copy_str(cfg->model_dir, sizeof cfg->model_dir, "models");
    copy_str(cfg->yolo_cfg, sizeof cfg->yolo_cfg, "yolov3-tiny.cfg");
    copy_str(cfg->yolo_weights, sizeof cfg->yolo_weights, "yolov3-tiny.weights");
    cfg->scheme = MMM_EDGES_SCORE_CENTRALITY;
    cfg->weight_floor = 0.01f;
    cfg->max_edges = 0;
    cfg->status_period_us = 1000000;
    cfg->log_period_us = 1000000;
    copy_str(cfg->camera_channel, sizeof cfg->camera_channel, "CAMERA");
    copy_str(cfg->pose_channel, sizeof cfg->pose_channel, "POSE");
    copy_str(cfg->boxes_channel, sizeof cfg->boxes_channel, "BOXES");
    copy_str(cfg->edges_channel, sizeof cfg->edges_channel, "MMM_EDGES");
    copy_str(cfg->status_channel, sizeof cfg->status_channel, "MMM_STATUS");
}

static int parse_u32(const char *s, uint32_t *out)
{
    char *end = NULL;
    errno = 0;
    if (!*s || *s == '-')
        return 0;
    unsigned long long v = strtoull(s, &end, 10);
    if (errno || *end || v > 0xffffffffull)
        return 0;
    *out = (uint32_t)v;
    return 1;
}

static int parse_i64(const char *s, int64_t *out)
{
    char *end = NULL;
    errno = 0;
    if (!*s)
        return 0;
    long long v = strtoll(s, &end, 10);
    if (errno || *end)
        return 0;
    *out = (int64_t)v;
    return 1;
}

static int parse_f(const char *s, float *out)
{
    char *end = NULL;
    errno = 0;
    if (!*s)
        return 0;
    double v = strtod(s, &end);
    if (errno || *end || !isfinite(v))
        return 0;
    *out = (float)v;
    return 1;
}

static int set_name(char *dst, size_t cap, const char *v)
{
    size_t n = strlen(v);
    if (n == 0 || n >= cap)
        return 0;
    memcpy(dst, v, n + 1);
    return 1;
}

mmm_status_t mmm_mapper_config_set(mmm_mapper_config_t *c, const char *key, const char *v)
{
    if (!c || !key || !v)
        return MMM_E_INVAL;
    int ok = 0;
#define U32(name, field)                                                                     \
    else if (!strcmp(key, name)) ok = parse_u32(v, &(field))
#define I64(name, field)                                                                     \
    else if (!strcmp(key, name)) ok = parse_i64(v, &(field))
#define FLT(name, field)                                                                     \
    else if (!strcmp(key, name)) ok = parse_f(v, &(field))
#define STR(name, field)                                                                     \
    else if (!strcmp(key, name)) ok = set_name((field), sizeof(field), v)
    if (0) {
    }
    U32("max_width_px", c->max_width_px);
    U32("max_height_px", c->max_height_px);
    U32("max_msg_bytes", c->max_msg_bytes);
    U32("queue_len", c->queue_len);
    U32("threads", c->threads);
    U32("pipe_depth", c->pipe_depth);
    U32("pipe_share", c->pipe_share);
    U32("pipe_split", c->pipe_split);
    U32("pose_ring_len", c->pose_ring_len);
    I64("pose_max_gap_us", c->pose_max_gap_us);
    U32("max_tracks", c->klt.max_tracks);
    U32("klt_max_corners", c->klt.max_corners);
    FLT("klt_quality", c->klt.quality);
    FLT("klt_min_distance_px", c->klt.min_distance_px);
    U32("klt_block_px", c->klt.block_px);
    U32("klt_refill_min_free", c->klt.refill_min_free);
    U32("klt_win_px", c->klt.win_px);
    U32("klt_levels", c->klt.levels);
    U32("klt_max_iters", c->klt.lk_max_iters);
    FLT("klt_eps_px", c->klt.lk_eps_px);
    FLT("klt_min_eig", c->klt.lk_min_eig);
    FLT("klt_fb_max_px", c->klt.fb_max_px);
    U32("klt_adaptive_levels", c->klt.adaptive_levels);
    U32("klt_min_levels", c->klt.min_levels);
    FLT("klt_level_margin", c->klt.level_margin);
    FLT("klt_retry_ratio", c->klt.retry_ratio);
    else if (!strcmp(key, "klt_fb_levels")) {
        int64_t l = 0;
        ok = parse_i64(v, &l) && l >= -1 && l <= 8;
        if (ok)
            c->klt.fb_levels = (int32_t)l;
    }
    U32("klt_predict", c->klt.predict);
    U32("yolo_input_px", c->box.input_px);
    U32("yolo_keep_aspect", c->box.keep_aspect);
    FLT("yolo_obj_thresh", c->box.obj_thresh);
    FLT("yolo_nms_iou", c->box.nms_iou);
    U32("yolo_every_k", c->box.every_k);
    U32("yolo_max_candidates", c->box.max_candidates);
    U32("max_boxes", c->box.max_boxes);
    U32("boxes_ring_len", c->box.ring_len);
    I64("box_match_tol_us", c->box.match_tol_us);
    STR("model_dir", c->model_dir);
    STR("yolo_cfg", c->yolo_cfg);
    STR("yolo_weights", c->yolo_weights);
    FLT("weight_floor", c->weight_floor);
    U32("max_edges", c->max_edges);
    I64("status_period_us", c->status_period_us);
    I64("log_period_us", c->log_period_us);
    STR("camera_channel", c->camera_channel);
    STR("pose_channel", c->pose_channel);
    STR("boxes_channel", c->boxes_channel);
    STR("edges_channel", c->edges_channel);
    STR("status_channel", c->status_channel);
    else if (!strcmp(key, "weight_scheme")) ok = mmm_edges_scheme_parse(v, &c->scheme) == MMM_OK;
    else if (!strcmp(key, "detector")) {
        ok = 1;
        if (!strcmp(v, "yolo"))
            c->box.kind = MMM_BOX_YOLO;
        else if (!strcmp(v, "lcm"))
            c->box.kind = MMM_BOX_LCM;
        else if (!strcmp(v, "none"))
            c->box.kind = MMM_BOX_NONE;
        else
            ok = 0;
    }
#undef U32
#undef I64
#undef FLT
#undef STR
    return ok ? MMM_OK : MMM_E_INVAL;
}

/* Everything derived from the config that sizes memory. */
typedef struct derived {
    mmm_klt_config_t klt;
    mmm_box_config_t box;
    mmm_pub_config_t pub;
    size_t slot_bytes;
    size_t gray_bytes, bgr_bytes;
    uint32_t max_edges;
    uint32_t nslots;
    uint32_t depth; /* frames taken ahead at most: pipe_depth, below the queue length */
    int share; /* a second network for the mapper thread */
} derived_t;

static int derive(const mmm_mapper_config_t *c, derived_t *d)
{
    if (!c || c->max_width_px == 0 || c->max_height_px == 0 || c->max_width_px > 16384 ||
        c->max_height_px > 16384 || c->pose_max_gap_us < 0 || c->status_period_us <= 0 ||
        c->log_period_us < 0 || !(c->weight_floor > 0.0f && c->weight_floor <= 1.0f) ||
        c->threads < 1 || c->threads > 2 || c->pipe_depth < 1 ||
        c->pipe_depth > MMM_MAPPER_PIPE_DEPTH_MAX || c->pipe_share > 1 ||
        c->pipe_split > MMM_MAPPER_PIPE_SPLIT_MAX)
        return 0;
    const int pipeline = c->threads == 2 && c->box.kind == MMM_BOX_YOLO;
    d->depth = c->pipe_depth < c->queue_len  ? c->pipe_depth
               : c->queue_len > 1            ? c->queue_len - 1
                                             : 1;
    d->nslots = pipeline ? d->depth + 1 : 1;
    d->share = pipeline && c->pipe_share;
    d->klt = c->klt;
    d->klt.max_width_px = c->max_width_px;
    d->klt.max_height_px = c->max_height_px;
    d->box = c->box;
    d->box.cfg_path = "cfg"; /* placeholders for validation; real paths set at init */
    d->box.weights_path = "weights";
    d->box.split_layers = pipeline ? c->pipe_split : 0; /* layers the mapper thread runs */
    d->box.split_bufs = d->box.split_layers ? d->nslots : 0;
    uint64_t px = (uint64_t)c->max_width_px * c->max_height_px;
    d->slot_bytes = c->max_msg_bytes ? c->max_msg_bytes : (size_t)(px * 4 + 65536);
    d->gray_bytes = (size_t)px;
    d->bgr_bytes = c->box.kind == MMM_BOX_YOLO ? (size_t)px * 3 : 0;
    uint64_t me = c->max_edges ? c->max_edges : (uint64_t)c->klt.max_tracks * c->box.max_boxes;
    if (me == 0 || me > (1u << 26))
        return 0;
    d->max_edges = (uint32_t)me;
    d->pub.max_boxes = c->box.max_boxes;
    d->pub.max_edges = d->max_edges;
    d->pub.node = k_node;
    d->pub.counter_names = k_counter_names;
    d->pub.ncounters = MMM_MC_COUNT;
    d->pub.stage_names = k_stage_names;
    d->pub.nstages = MMM_MS_COUNT;
    if (!c->camera_channel[0] || !c->pose_channel[0] || !c->boxes_channel[0] ||
        !c->edges_channel[0] || !c->status_channel[0])
        return 0;
    if (!mmm_klt_mem_size(&d->klt) || !mmm_box_mem_size(&d->box) || !mmm_pub_mem_size(&d->pub) ||
        !mmm_fqueue_mem_size(c->queue_len, d->slot_bytes) ||
        !mmm_posering_mem_size(c->pose_ring_len))
        return 0;
    return 1;
}

size_t mmm_mapper_mem_size(const mmm_mapper_config_t *cfg)
{
    derived_t d;
    if (!derive(cfg, &d))
        return 0;
    size_t n = mmm_arena_need(sizeof(struct mmm_mapper));
    n += mmm_fqueue_mem_size(cfg->queue_len, d.slot_bytes) + MMM_ARENA_ALIGN;
    n += mmm_posering_mem_size(cfg->pose_ring_len) + MMM_ARENA_ALIGN;
    n += mmm_arena_need((size_t)cfg->queue_len * sizeof(bound_pose_t));
    n += mmm_klt_mem_size(&d.klt) + MMM_ARENA_ALIGN;
    n += mmm_box_mem_size(&d.box) + MMM_ARENA_ALIGN;
    if (d.share)
        n += mmm_box_mem_size(&d.box) + MMM_ARENA_ALIGN;
    n += mmm_pub_mem_size(&d.pub) + MMM_ARENA_ALIGN;
    for (uint32_t i = 0; i < d.nslots; i++) {
        n += mmm_arena_need(d.gray_bytes);
        if (d.bgr_bytes)
            n += mmm_arena_need(d.bgr_bytes);
        n += mmm_arena_need(cfg->box.max_boxes * sizeof(mmm_box_det_t));
    }
    n += mmm_arena_need((size_t)d.max_edges * sizeof(mmm_edge_t));
    return n;
}

/* ---- logging and counting ------------------------------------------------------------ */

static void count_log(mmm_mapper_t *m, mmm_mapper_counter_t c, int level, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

static void count_log(mmm_mapper_t *m, mmm_mapper_counter_t c, int level, const char *fmt, ...)
{
    m->st.counter[c]++;
    if (!m->cfg.log)
        return;
    uint64_t supp = 0;
    if (!mmm_ratelimit_ok(&m->rl[c], m->last_seen_utime, m->cfg.log_period_us, &supp))
        return;
    char msg[400];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    mmm_logf(m->cfg.log, m->cfg.log_user, level, "%s (%s = %llu; %llu similar lines suppressed)",
             msg, k_counter_names[c], (unsigned long long)m->st.counter[c],
             (unsigned long long)supp);
}

/* ---- pipeline: the detector thread ------------------------------------------------------ */

static double now_ms(void);

static double thread_cpu_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

/* Run job j (claimed by this thread) on network b, unless it was dropped before it ran; with
 * pipe_split, b's back on the front output the mapper thread left in the slot's buffer. */
static void pipe_run(const mmm_mapper_t *m, mmm_box_t *b, pipe_job_t *j, int cancel)
{
    const double t0 = now_ms(), c0 = thread_cpu_ms();
    memset(&j->counts, 0, sizeof j->counts);
    j->n = 0;
    j->st = MMM_OK;
    if (!cancel && m->split)
        j->st = j->front_st != MMM_OK ? j->front_st
                                      : mmm_box_detect_mid_counted(b, &m->box, j->slot, j->boxes,
                                                                   &j->n, &j->counts);
    else if (!cancel)
        j->st = mmm_box_detect_counted(b, &j->bgr, j->boxes, &j->n, &j->counts);
    j->ms = now_ms() - t0;
    j->cpu_ms = thread_cpu_ms() - c0;
}

/* Claim the oldest unclaimed job (the mutex held); returns it and whether it was dropped. */
static pipe_job_t *pipe_claim(mmm_mapper_t *m, int *cancel)
{
    pipe_job_t *j = &m->job[m->claim_seq % m->nslots];
    m->claim_seq++;
    *cancel = j->cancel;
    return j;
}

static void *pipe_worker(void *arg)
{
    mmm_mapper_t *m = arg;
    pthread_mutex_lock(&m->mu);
    for (;;) {
        while (!m->quit && m->claim_seq == m->sub_seq)
            pthread_cond_wait(&m->cv_job, &m->mu);
        if (m->claim_seq == m->sub_seq) /* quit, nothing left */
            break;
        int cancel;
        pipe_job_t *j = pipe_claim(m, &cancel);
        pthread_mutex_unlock(&m->mu);
        /* Only this thread touches this network and its candidate scratch; the counts go to
         * the job, the mapper thread adds them when it takes the boxes. */
        pipe_run(m, &m->box, j, cancel);
        pthread_mutex_lock(&m->mu);
        j->done = 1;
        pthread_cond_broadcast(&m->cv_done);
    }
    pthread_mutex_unlock(&m->mu);
    return NULL;
}

static mmm_status_t pipe_start(mmm_mapper_t *m)
{
    if (pthread_mutex_init(&m->mu, NULL))
        return MMM_E_BACKEND;
    if (pthread_cond_init(&m->cv_job, NULL)) {
        pthread_mutex_destroy(&m->mu);
        return MMM_E_BACKEND;
    }
    if (pthread_cond_init(&m->cv_done, NULL)) {
        pthread_cond_destroy(&m->cv_job);
        pthread_mutex_destroy(&m->mu);
        return MMM_E_BACKEND;
    }
    m->sub_seq = m->claim_seq = 0;
    m->quit = 0;
    m->la_n = 0;
    if (pthread_create(&m->worker, NULL, pipe_worker, m)) {
        pthread_cond_destroy(&m->cv_done);
        pthread_cond_destroy(&m->cv_job);
        pthread_mutex_destroy(&m->mu);
        return MMM_E_BACKEND;
    }
    m->threaded = 1;
    return MMM_OK;
}

/* Hand the frame in `slot` to the detector; returns the job's sequence number. At most
 * nslots jobs are ever outstanding (this frame's and those of the frames taken ahead), so
 * the job this one reuses is done and its results taken, and the slot's front buffer is
 * free. With pipe_split this thread first runs the network's front on the frame (the
 * detector thread's share of a frame is then the back only). */
static uint64_t pipe_submit(mmm_mapper_t *m, const mmm_img_u8_t *bgr, uint32_t slot)
{
    mmm_status_t front_st = MMM_OK;
    double front_ms = 0.0;
    if (m->split) {
        const double t0 = now_ms();
        front_st = mmm_box_front(&m->box, bgr, slot);
        front_ms = now_ms() - t0;
    }
    pthread_mutex_lock(&m->mu);
    const uint64_t seq = m->sub_seq;
    pipe_job_t *j = &m->job[seq % m->nslots];
    assert(seq < m->nslots || j->done);
    m->st.pipe_jobs++;
    j->bgr = *bgr;
    j->slot = slot;
    j->boxes = m->boxes[slot];
    j->cancel = j->done = j->on_caller = 0;
    j->front_st = front_st;
    j->front_ms = front_ms;
    m->sub_seq = seq + 1;
    pthread_cond_signal(&m->cv_job);
    pthread_mutex_unlock(&m->mu);
    return seq;
}

/* Wait until job `seq` is done; its results are then safe to read. With pipe_share, the
 * mapper thread meanwhile runs the oldest unclaimed job on its own network: its own job when
 * that has not started, else a later one only while another is left for the detector thread
 * (taking the last one would leave that thread idle once it finishes `seq`), so both cores
 * detect while the tracker has nothing to do. */
static const pipe_job_t *pipe_wait(mmm_mapper_t *m, uint64_t seq)
{
    pipe_job_t *j = &m->job[seq % m->nslots];
    pthread_mutex_lock(&m->mu);
    while (!j->done) {
        if (m->share && m->claim_seq < m->sub_seq &&
            (m->claim_seq == seq || m->sub_seq - m->claim_seq >= 2)) {
            int cancel;
            pipe_job_t *k = pipe_claim(m, &cancel);
            pthread_mutex_unlock(&m->mu);
            pipe_run(m, &m->box2, k, cancel);
            k->on_caller = 1;
            if (!cancel)
                m->st.pipe_shared++;
            pthread_mutex_lock(&m->mu);
            k->done = 1;
            continue;
        }
        pthread_cond_wait(&m->cv_done, &m->mu);
    }
    pthread_mutex_unlock(&m->mu);
    return j;
}

/* Forget the k oldest frames taken ahead (evicted from the queue, or not the next ones after
 * all): their jobs are dropped (skipped when not yet started, else awaited) with their
 * results and counters, so the counters stay those of the one-thread run. */
static void pipe_drop_ahead(mmm_mapper_t *m, uint32_t k)
{
    assert(k <= m->la_n);
    if (!k)
        return;
    pthread_mutex_lock(&m->mu);
    for (uint32_t i = 0; i < k; i++)
        m->job[m->la[i].seq % m->nslots].cancel = 1;
    pthread_mutex_unlock(&m->mu);
    for (uint32_t i = 0; i < k; i++) {
        (void)pipe_wait(m, m->la[i].seq);
        m->st.pipe_discarded++;
    }
    memmove(&m->la[0], &m->la[k], (m->la_n - k) * sizeof m->la[0]);
    m->la_n -= k;
}

static void pipe_stop(mmm_mapper_t *m)
{
    if (!m->threaded)
        return;
    pipe_drop_ahead(m, m->la_n);
    pthread_mutex_lock(&m->mu);
    m->quit = 1;
    pthread_cond_signal(&m->cv_job);
    pthread_mutex_unlock(&m->mu);
    pthread_join(m->worker, NULL);
    pthread_cond_destroy(&m->cv_done);
    pthread_cond_destroy(&m->cv_job);
    pthread_mutex_destroy(&m->mu);
    m->threaded = 0;
}

/* ---- init ---------------------------------------------------------------------------- */

static void *carve(mmm_arena_t *a, size_t n, size_t *len_out)
{
    *len_out = n;
    return n ? mmm_arena_alloc(a, n) : NULL;
}

mmm_status_t mmm_mapper_init(mmm_mapper_t **out, const mmm_mapper_config_t *cfg, void *mem,
                             size_t len)
{
    if (!out || !cfg || !mem)
        return MMM_E_INVAL;
    derived_t d;
    if (!derive(cfg, &d))
        return MMM_E_INVAL;
    if (len < mmm_mapper_mem_size(cfg))
        return MMM_E_NOMEM;
    mmm_arena_t a;
    if (mmm_arena_init(&a, mem, len) != MMM_OK)
        return MMM_E_INVAL;
    mmm_mapper_t *m = mmm_arena_alloc(&a, sizeof *m);
    if (!m)
        return MMM_E_NOMEM;
    m->cfg = *cfg;
    m->cfg.klt = d.klt;
    size_t n;
    void *p;
    mmm_status_t st;

    p = carve(&a, mmm_fqueue_mem_size(cfg->queue_len, d.slot_bytes), &n);
    if (!p || (st = mmm_fqueue_init(&m->q, cfg->queue_len, d.slot_bytes, p, n)) != MMM_OK)
        return MMM_E_NOMEM;
    m->bpose = mmm_arena_alloc(&a, (size_t)cfg->queue_len * sizeof(bound_pose_t));
    if (!m->bpose)
        return MMM_E_NOMEM;
    memset(m->bpose, 0, (size_t)cfg->queue_len * sizeof(bound_pose_t));
    p = carve(&a, mmm_posering_mem_size(cfg->pose_ring_len), &n);
    if (!p || (st = mmm_posering_init(&m->poses, cfg->pose_ring_len, p, n)) != MMM_OK)
        return MMM_E_NOMEM;
    p = carve(&a, mmm_pub_mem_size(&d.pub), &n);
    if (!p || (st = mmm_pub_init(&m->pub, &d.pub, p, n)) != MMM_OK)
        return MMM_E_NOMEM;
    m->nslots = d.nslots;
    for (uint32_t i = 0; i < d.nslots; i++) {
        m->gray[i] = mmm_arena_alloc(&a, d.gray_bytes);
        m->bgr[i] = d.bgr_bytes ? mmm_arena_alloc(&a, d.bgr_bytes) : NULL;
        m->boxes[i] = mmm_arena_alloc(&a, cfg->box.max_boxes * sizeof(mmm_box_det_t));
        if (!m->gray[i] || (d.bgr_bytes && !m->bgr[i]) || !m->boxes[i])
            return MMM_E_NOMEM;
    }
    m->edges = mmm_arena_alloc(&a, (size_t)d.max_edges * sizeof(mmm_edge_t));
    if (!m->edges)
        return MMM_E_NOMEM;
    m->max_edges = d.max_edges;

    p = carve(&a, mmm_klt_mem_size(&d.klt), &n);
    if (!p)
        return MMM_E_NOMEM;
    st = mmm_klt_init(&m->klt, &d.klt, p, n);
    if (st != MMM_OK) {
        mmm_logf(cfg->log, cfg->log_user, MMM_LOG_ERROR, "KLT init failed: %s",
                 mmm_status_str(st));
        return st;
    }
    snprintf(m->cfg_path, sizeof m->cfg_path, "%s/%s", cfg->model_dir, cfg->yolo_cfg);
    snprintf(m->weights_path, sizeof m->weights_path, "%s/%s", cfg->model_dir,
             cfg->yolo_weights);
    mmm_box_config_t bc = d.box;
    bc.cfg_path = m->cfg_path;
    bc.weights_path = m->weights_path;
    p = carve(&a, mmm_box_mem_size(&bc), &n);
    if (!p) {
        mmm_klt_fini(&m->klt);
        return MMM_E_NOMEM;
    }
    st = mmm_box_init(&m->box, &bc, p, n);
    if (st != MMM_OK) {
        if (st == MMM_E_IO)
            mmm_logf(cfg->log, cfg->log_user, MMM_LOG_ERROR,
                     "cannot read the YOLO model: %s or %s is missing or empty", m->cfg_path,
                     m->weights_path);
        else if (st == MMM_E_DECODE)
            mmm_logf(cfg->log, cfg->log_user, MMM_LOG_ERROR,
                     "OpenCV rejected the YOLO model %s + %s (corrupt or wrong format)",
                     m->cfg_path, m->weights_path);
        else if (st == MMM_E_INVAL && bc.split_layers)
            mmm_logf(cfg->log, cfg->log_user, MMM_LOG_ERROR,
                     "cannot split the YOLO model %s after %u layers (pipe_split): the front "
                     "may hold only convolutions of stride 1 and 2 x 2 max-pools, and no later "
                     "layer may refer into it; pipe_split=0 runs it whole",
                     m->cfg_path, bc.split_layers);
        else
            mmm_logf(cfg->log, cfg->log_user, MMM_LOG_ERROR, "detector init failed: %s",
                     mmm_status_str(st));
        mmm_klt_fini(&m->klt);
        return st;
    }
    if (d.share) { /* the mapper thread's own network (the same model, loaded again) */
        bc.split_bufs = 0; /* it runs backs only, on the fronts of m->box's buffers */
        p = carve(&a, mmm_box_mem_size(&bc), &n);
        if (!p || (st = mmm_box_init(&m->box2, &bc, p, n)) != MMM_OK) {
            mmm_logf(cfg->log, cfg->log_user, MMM_LOG_ERROR,
                     "cannot load the second YOLO network (pipe_share)");
            mmm_box_fini(&m->box);
            mmm_klt_fini(&m->klt);
            return p ? st : MMM_E_NOMEM;
        }
        m->have_box2 = 1;
    }
    m->depth = d.depth;
    m->share = d.share;
    m->split = d.box.split_layers;
    if (d.nslots > 1 && (st = pipe_start(m)) != MMM_OK) {
        mmm_logf(cfg->log, cfg->log_user, MMM_LOG_ERROR, "cannot start the detector thread");
        if (m->have_box2)
            mmm_box_fini(&m->box2);
        mmm_box_fini(&m->box);
        mmm_klt_fini(&m->klt);
        return st;
    }
    m->st.counter[MMM_MC_QUEUE_CAP] = cfg->queue_len;
    m->st.counter[MMM_MC_TRACKS_CAP] = d.klt.max_tracks;
    *out = m;
    return MMM_OK;
}

void mmm_mapper_fini(mmm_mapper_t *m)
{
    if (!m)
        return;
    pipe_stop(m);
    if (m->have_box2)
        mmm_box_fini(&m->box2);
    mmm_box_fini(&m->box);
    mmm_klt_fini(&m->klt);
}

/* ---- intake -------------------------------------------------------------------------- */

static bound_pose_t *slot_pose(const mmm_mapper_t *m, const mmm_fslot_t *s)
{
    return &m->bpose[s - m->q.slot];
}

static int frame_ready_at(const mmm_mapper_t *m, uint32_t i);

/* Look up the pose of every queued frame that is ready now, in order (each one is ready
 * only once those before it are: the one-thread run processes them in order). */
static void bind_poses(mmm_mapper_t *m)
{
    const uint32_t n = mmm_fqueue_count(&m->q);
    for (uint32_t i = 0; i < n; i++) {
        const mmm_fslot_t *s = mmm_fqueue_at(&m->q, i);
        bound_pose_t *b = slot_pose(m, s);
        if (b->bound)
            continue;
        if (!frame_ready_at(m, i))
            return;
        b->ok = mmm_posering_lookup(&m->poses, s->utime, m->cfg.pose_max_gap_us, &b->pose);
        b->bound = 1;
    }
}

static mmm_status_t on_camera(mmm_mapper_t *m, const void *buf, size_t len);
static mmm_status_t on_pose(mmm_mapper_t *m, const void *buf, size_t len);
static mmm_status_t on_boxes(mmm_mapper_t *m, const void *buf, size_t len);

mmm_status_t mmm_mapper_on_camera(mmm_mapper_t *m, const void *buf, size_t len)
{
    mmm_status_t st = on_camera(m, buf, len);
    if (m)
        bind_poses(m);
    return st;
}

mmm_status_t mmm_mapper_on_pose(mmm_mapper_t *m, const void *buf, size_t len)
{
    mmm_status_t st = on_pose(m, buf, len);
    if (m)
        bind_poses(m);
    return st;
}

mmm_status_t mmm_mapper_on_boxes(mmm_mapper_t *m, const void *buf, size_t len)
{
    mmm_status_t st = on_boxes(m, buf, len);
    if (m)
        bind_poses(m);
    return st;
}

static mmm_status_t on_camera(mmm_mapper_t *m, const void *buf, size_t len)
{
    if (!m || (!buf && len))
        return MMM_E_INVAL;
    int64_t frame_index = (int64_t)m->st.counter[MMM_MC_FRAMES_IN]++;
    mmm_camview_t v;
    if (!buf || mmm_camview_parse(buf, len, &v) != MMM_OK) {
        count_log(m, MMM_MC_BAD_MESSAGE, MMM_LOG_WARN,
                  "CAMERA message %lld (%zu bytes) does not decode", (long long)frame_index, len);
        return MMM_OK;
    }
    m->last_seen_utime = v.utime;
    if (mmm_pixfmt_channels(v.pixelformat) &&
        ((uint32_t)v.width > m->cfg.max_width_px || (uint32_t)v.height > m->cfg.max_height_px)) {
        count_log(m, MMM_MC_REJECTED_OVERSIZE, MMM_LOG_WARN,
                  "frame %lld is %dx%d px, capacity %ux%u: rejected", (long long)frame_index,
                  v.width, v.height, m->cfg.max_width_px, m->cfg.max_height_px);
        return MMM_OK;
    }
    if (m->la_n && mmm_fqueue_count(&m->q) == m->q.cap && len <= m->q.slot_bytes)
        pipe_drop_ahead(m, 1); /* the push evicts the oldest frame taken ahead (the front) */
    int evicted = 0;
    mmm_status_t st = mmm_fqueue_push(&m->q, buf, len, v.utime, frame_index, &evicted);
    if (st == MMM_E_FULL) {
        count_log(m, MMM_MC_REJECTED_OVERSIZE, MMM_LOG_WARN,
                  "frame %lld message is %zu bytes, slot capacity %zu: rejected",
                  (long long)frame_index, len, m->q.slot_bytes);
        return MMM_OK;
    }
    slot_pose(m, mmm_fqueue_back(&m->q))->bound = 0;
    if (evicted)
        count_log(m, MMM_MC_DROPPED_QUEUE, MMM_LOG_WARN,
                  "frame queue full (%u): oldest frame dropped", m->q.cap);
    return MMM_OK;
}

static mmm_status_t on_pose(mmm_mapper_t *m, const void *buf, size_t len)
{
    if (!m || (!buf && len))
        return MMM_E_INVAL;
    m->st.counter[MMM_MC_POSES_IN]++;
    mmm_msg_pose_t pm;
    if (!buf || len > 0x7fffffff || mmm_msg_pose_t_decode(buf, 0, (int)len, &pm) < 0) {
        count_log(m, MMM_MC_BAD_MESSAGE, MMM_LOG_WARN, "POSE message (%zu bytes) does not decode",
                  len);
        return MMM_OK;
    }
    m->last_seen_utime = pm.utime;
    mmm_pose_t p = {pm.utime, pm.s_m, pm.x_m, pm.y_m, pm.yaw_rad};
    mmm_status_t st = mmm_posering_push(&m->poses, &p);
    if (st == MMM_E_INVAL)
        count_log(m, MMM_MC_BAD_POSE, MMM_LOG_WARN, "POSE at utime %lld has a NaN/inf field: ignored",
                  (long long)pm.utime);
    else if (st == MMM_E_DECODE)
        count_log(m, MMM_MC_UTIME_BACKWARDS, MMM_LOG_WARN,
                  "POSE utime %lld went backwards: pose ring restarted", (long long)pm.utime);
    return MMM_OK;
}

static mmm_status_t on_boxes(mmm_mapper_t *m, const void *buf, size_t len)
{
    if (!m || (!buf && len))
        return MMM_E_INVAL;
    if (m->cfg.box.kind != MMM_BOX_LCM)
        return MMM_OK;
    m->st.counter[MMM_MC_BOXES_IN]++;
    mmm_msg_boxes_t bm;
    if (!buf || len > 0x7fffffff || mmm_msg_boxes_t_decode(buf, 0, (int)len, &bm) < 0) {
        count_log(m, MMM_MC_BAD_MESSAGE, MMM_LOG_WARN,
                  "BOXES message (%zu bytes) does not decode", len);
        return MMM_OK;
    }
    m->last_seen_utime = bm.utime;
    uint64_t unmatched0 = m->box.stats.boxes_unmatched;
    mmm_status_t st = mmm_box_offer(&m->box, &bm);
    if (st == MMM_E_DECODE)
        count_log(m, MMM_MC_BAD_MESSAGE, MMM_LOG_WARN, "BOXES at utime %lld has nboxes = %d",
                  (long long)bm.utime, bm.nboxes);
    if (m->box.stats.boxes_unmatched > unmatched0) {
        m->st.counter[MMM_MC_BOXES_UNMATCHED] += m->box.stats.boxes_unmatched - unmatched0 - 1;
        count_log(m, MMM_MC_BOXES_UNMATCHED, MMM_LOG_WARN,
                  "BOXES at utime %lld belong to no frame seen", (long long)bm.utime);
    }
    return MMM_OK;
}

mmm_status_t mmm_mapper_on_message(mmm_mapper_t *m, const char *channel, const void *buf,
                                   size_t len)
{
    if (!m || !channel)
        return MMM_E_INVAL;
    if (!strcmp(channel, m->cfg.camera_channel))
        return mmm_mapper_on_camera(m, buf, len);
    if (!strcmp(channel, m->cfg.pose_channel))
        return mmm_mapper_on_pose(m, buf, len);
    if (!strcmp(channel, m->cfg.boxes_channel))
        return mmm_mapper_on_boxes(m, buf, len);
    return MMM_OK;
}

/* ---- processing ------------------------------------------------------------------------ */

static double now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

static void sync_box_counters(mmm_mapper_t *m)
{
    const mmm_box_stats_t *bs = mmm_box_stats(&m->box);
    m->st.counter[MMM_MC_BOXES_DROPPED] = bs->boxes_dropped;
    m->st.counter[MMM_MC_BOXES_INVALID] = bs->boxes_invalid;
}

static void maybe_status(mmm_mapper_t *m, int64_t utime, int force)
{
    if (!m->have_status || utime < m->last_status_utime) {
        m->have_status = 1;
        m->last_status_utime = utime;
        if (!force)
            return;
    }
    /* utime >= last_status_utime here; their distance taken unsigned (no overflow) */
    if (!force &&
        (uint64_t)utime - (uint64_t)m->last_status_utime < (uint64_t)m->cfg.status_period_us)
        return;
    m->last_status_utime = utime;
    m->st.counter[MMM_MC_TRACKS_LIVE] = mmm_klt_track_count(&m->klt);
    m->st.counter[MMM_MC_QUEUE_USED] = mmm_fqueue_count(&m->q);
    sync_box_counters(m);
    float ms[MMM_MS_COUNT];
    for (int i = 0; i < MMM_MS_COUNT; i++) {
        ms[i] = m->period_frames ? (float)(m->period_ms[i] / (double)m->period_frames) : 0.0f;
        m->period_ms[i] = 0.0;
    }
    m->period_frames = 0;
    const void *buf;
    size_t len;
    if (mmm_pub_status(&m->pub, utime, m->st.counter, ms, &buf, &len) != MMM_OK)
        return;
    m->st.status_sent++;
    if (m->cfg.publish && m->cfg.publish(m->cfg.publish_user, m->cfg.status_channel, buf, len))
        count_log(m, MMM_MC_PUBLISH_FAIL, MMM_LOG_WARN, "publishing %s failed",
                  m->cfg.status_channel);
}

static void restart_stream(mmm_mapper_t *m)
{
    mmm_klt_reset(&m->klt);
    mmm_box_reset(&m->box);
    m->have_frame = 0;
    m->cur_w = m->cur_h = 0;
}

/* Decode/convert the frame into frame slot `slot`; sets *gray (and *bgr when want_bgr).
 * Returns 0 when the frame was counted bad; with `quiet` (the lookahead) nothing is counted
 * or logged: the frame is decoded again when its turn comes, and counted then. */
#define FP_BAD(...)                                                                          \
    do {                                                                                     \
        if (!quiet)                                                                          \
            count_log(__VA_ARGS__);                                                          \
        return 0;                                                                            \
    } while (0)

static int frame_pixels(mmm_mapper_t *m, const mmm_camview_t *v, int64_t fi, int want_bgr,
                        uint32_t slot, int quiet, mmm_img_u8_t *gray, mmm_img_u8_t *bgr)
{
    const uint32_t W = m->cfg.max_width_px, H = m->cfg.max_height_px;
    uint32_t ch = mmm_pixfmt_channels(v->pixelformat);
    uint32_t w, h;
    int compressed = v->pixelformat == MMM_PIXFMT_MJPEG || v->pixelformat == MMM_PIXFMT_PNG;
    if (ch) {
        w = (uint32_t)v->width;
        h = (uint32_t)v->height;
    } else if (compressed) {
        if (mmm_cv_probe(v->data, (size_t)v->size, &w, &h) != MMM_OK) {
            FP_BAD(m, MMM_MC_BAD_DECODE, MMM_LOG_WARN, "frame %lld: corrupt %s data (%d bytes)",
                   (long long)fi, mmm_pixfmt_name(v->pixelformat), v->size);
        }
    } else {
        FP_BAD(m, MMM_MC_BAD_PIXFMT, MMM_LOG_WARN, "frame %lld: unsupported pixel format %d (%s)",
               (long long)fi, v->pixelformat, mmm_pixfmt_name(v->pixelformat));
    }
    if (w == 0 || h == 0 || w > W || h > H) {
        FP_BAD(m, MMM_MC_REJECTED_OVERSIZE, MMM_LOG_WARN,
               "frame %lld is %ux%u px, capacity %ux%u: rejected", (long long)fi, w, h, W, H);
    }
    mmm_img_u8_mut_t g = {w, h, w, 1, m->gray[slot]};
    mmm_img_u8_mut_t c = {w, h, w * 3, 3, m->bgr[slot]};
    mmm_status_t st = MMM_OK;
    if (ch) {
        mmm_img_u8_t src = {w, h, (uint32_t)v->row_stride, ch, v->data};
        if (ch == 1) {
            *gray = src;
        } else {
            st = mmm_cv_convert(&src, v->pixelformat, &g);
            *gray = (mmm_img_u8_t){g.width, g.height, g.stride, 1, g.data};
        }
        if (st == MMM_OK && want_bgr) {
            if (v->pixelformat == MMM_PIXFMT_BGR) {
                *bgr = src;
            } else {
                st = mmm_cv_convert(&src, v->pixelformat, &c);
                *bgr = (mmm_img_u8_t){c.width, c.height, c.stride, 3, c.data};
            }
        }
    } else if (want_bgr) {
        /* A damaged JPEG can decode in part and leave rows untouched: start from black, so
         * the frame never shows what the slot held before (the same in either mode). */
        memset(c.data, 0, (size_t)w * h * 3);
        st = mmm_cv_decode(v->data, (size_t)v->size, &c, (size_t)W * H * 3);
        if (st == MMM_OK) {
            *bgr = (mmm_img_u8_t){c.width, c.height, c.stride, 3, c.data};
            g.width = c.width;
            g.height = c.height;
            g.stride = c.width;
            st = mmm_cv_convert(bgr, MMM_PIXFMT_BGR, &g);
            *gray = (mmm_img_u8_t){g.width, g.height, g.stride, 1, g.data};
        }
    } else {
        memset(g.data, 0, (size_t)w * h);
        st = mmm_cv_decode(v->data, (size_t)v->size, &g, (size_t)W * H);
        *gray = (mmm_img_u8_t){g.width, g.height, g.stride, 1, g.data};
    }
    if (st == MMM_E_FULL) {
        FP_BAD(m, MMM_MC_REJECTED_OVERSIZE, MMM_LOG_WARN, "frame %lld larger than capacity",
               (long long)fi);
    }
    if (st != MMM_OK) {
        FP_BAD(m, MMM_MC_BAD_DECODE, MMM_LOG_WARN, "frame %lld: %s data does not decode (%s)",
               (long long)fi, mmm_pixfmt_name(v->pixelformat), mmm_status_str(st));
    }
    return 1;
}
#undef FP_BAD

/* Pipeline: decode the next queued frames (queue positions 1 .. pipe_depth, after those
 * already taken) into free slots and submit them to the detector while this frame finishes,
 * so the detector goes from one frame to the next without waiting for this thread's edges,
 * publishing and decoding. Only the common case is taken ahead (newer utime than the frame
 * before it, same size, detector due, decodes cleanly), and the first other frame ends the
 * run; any other frame is left to its turn, so every count and log line comes exactly as in
 * the one-thread run. */
static void pipe_lookahead(mmm_mapper_t *m, int64_t cur_utime)
{
    while (m->la_n < m->depth) {
        const mmm_fslot_t *n = mmm_fqueue_at(&m->q, m->la_n + 1);
        if (!n)
            return;
        const double a = now_ms();
        const int64_t prev = m->la_n ? m->la[m->la_n - 1].utime : cur_utime;
        mmm_camview_t v;
        if (mmm_camview_parse(n->bytes, n->len, &v) != MMM_OK || v.utime <= prev ||
            !mmm_box_due(&m->box, n->frame_index))
            return;
        const uint32_t slot = m->dec_count % m->nslots;
        mmm_img_u8_t gray, bgr;
        memset(&bgr, 0, sizeof bgr);
        if (!frame_pixels(m, &v, n->frame_index, 1, slot, 1, &gray, &bgr) ||
            gray.width != m->cur_w || gray.height != m->cur_h)
            return;
        m->dec_count++;
        pipe_ahead_t *e = &m->la[m->la_n++];
        e->seq = pipe_submit(m, &bgr, slot);
        m->st.pipe_ahead++;
        e->fi = n->frame_index;
        e->utime = v.utime;
        e->gray = gray;
        e->ms = now_ms() - a;
        if (m->la_n > m->st.pipe_ahead_peak)
            m->st.pipe_ahead_peak = m->la_n;
    }
}

static void process_frame(mmm_mapper_t *m, const mmm_fslot_t *s)
{
    double t0 = now_ms();
    mmm_camview_t v;
    if (mmm_camview_parse(s->bytes, s->len, &v) != MMM_OK) { /* checked at intake */
        count_log(m, MMM_MC_BAD_MESSAGE, MMM_LOG_WARN, "queued frame does not decode");
        return;
    }
    const int64_t fi = s->frame_index;
    if (m->la_n && m->la[0].fi != fi)
        pipe_drop_ahead(m, m->la_n);
    if (m->have_frame && v.utime == m->last_utime) {
        count_log(m, MMM_MC_UTIME_BACKWARDS, MMM_LOG_WARN,
                  "frame %lld repeats utime %lld: dropped", (long long)fi, (long long)v.utime);
        return;
    }
    if (m->have_frame && v.utime < m->last_utime) {
        count_log(m, MMM_MC_UTIME_BACKWARDS, MMM_LOG_WARN,
                  "frame %lld utime %lld is older than the previous frame (%lld): stream "
                  "restarted", (long long)fi, (long long)v.utime, (long long)m->last_utime);
        restart_stream(m);
    }
    const int want_bgr = m->cfg.box.kind == MMM_BOX_YOLO && mmm_box_due(&m->box, fi);
    mmm_img_u8_t gray, bgr;
    memset(&bgr, 0, sizeof bgr);
    int have_job = 0;      /* the detector thread works on this frame */
    uint64_t job = 0;
    double decode_ahead_ms = 0.0;
    if (m->la_n) { /* decoded and submitted while an earlier frame finished */
        gray = m->la[0].gray;
        job = m->la[0].seq;
        have_job = 1;
        decode_ahead_ms = m->la[0].ms;
        m->la_n--;
        memmove(&m->la[0], &m->la[1], m->la_n * sizeof m->la[0]);
    } else {
        const uint32_t slot = m->dec_count++ % m->nslots;
        if (!frame_pixels(m, &v, fi, want_bgr, slot, 0, &gray, &bgr))
            return;
        if (m->threaded && want_bgr) {
            job = pipe_submit(m, &bgr, slot);
            have_job = 1;
        }
    }
    if (m->cur_w && (gray.width != m->cur_w || gray.height != m->cur_h))
        count_log(m, MMM_MC_SIZE_CHANGE, MMM_LOG_WARN,
                  "frame %lld size changed from %ux%u to %ux%u px: tracker restarted",
                  (long long)fi, m->cur_w, m->cur_h, gray.width, gray.height);
    double t1 = now_ms();

    mmm_status_t st = mmm_klt_step(&m->klt, &gray);
    if (st != MMM_OK) {
        count_log(m, MMM_MC_BACKEND_ERROR, MMM_LOG_ERROR, "frame %lld: KLT failed (%s)",
                  (long long)fi, mmm_status_str(st));
        if (have_job) /* the one-thread run never detects here: drop the results */
            (void)pipe_wait(m, job);
        return;
    }
    m->cur_w = gray.width;
    m->cur_h = gray.height;
    m->have_frame = 1;
    m->last_utime = v.utime;
    double t2 = now_ms();
    if (m->threaded)
        pipe_lookahead(m, v.utime);
    const double t2b = now_ms();

    uint32_t nboxes = 0;
    const mmm_box_det_t *boxes = m->boxes[0];
    double detect_ms = -1.0;
    if (have_job) {
        const pipe_job_t *j = pipe_wait(m, job);
        mmm_box_add_stats(&m->box, &j->counts);
        boxes = j->boxes;
        detect_ms = j->ms + j->front_ms;
        if (!j->on_caller)
            m->st.detect_thread_cpu_ms += j->cpu_ms;
        nboxes = j->st == MMM_OK ? j->n : 0;
        if (j->st != MMM_OK)
            count_log(m, MMM_MC_BACKEND_ERROR, MMM_LOG_ERROR, "frame %lld: detector failed (%s)",
                      (long long)fi, mmm_status_str(j->st));
    } else if (want_bgr) {
        st = mmm_box_detect(&m->box, &bgr, m->boxes[0], &nboxes);
        if (st != MMM_OK) {
            nboxes = 0;
            count_log(m, MMM_MC_BACKEND_ERROR, MMM_LOG_ERROR, "frame %lld: detector failed (%s)",
                      (long long)fi, mmm_status_str(st));
        }
    } else if (m->cfg.box.kind == MMM_BOX_LCM) {
        uint64_t un0 = m->box.stats.boxes_unmatched;
        if (mmm_box_take(&m->box, v.utime, m->boxes[0], &nboxes) != MMM_OK)
            nboxes = 0;
        if (m->box.stats.boxes_unmatched > un0) {
            m->st.counter[MMM_MC_BOXES_UNMATCHED] += m->box.stats.boxes_unmatched - un0 - 1;
            count_log(m, MMM_MC_BOXES_UNMATCHED, MMM_LOG_WARN,
                      "BOXES older than frame %lld matched no frame", (long long)fi);
        }
    }
    double t3 = now_ms();

    uint32_t nedges = 0, dropped = 0;
    st = mmm_edges_build(&m->klt, boxes, nboxes, m->cfg.scheme, m->cfg.weight_floor,
                         m->edges, m->max_edges, &nedges, &dropped);
    if (st == MMM_E_FULL) {
        m->st.counter[MMM_MC_EDGES_DROPPED] += dropped - 1;
        count_log(m, MMM_MC_EDGES_DROPPED, MMM_LOG_WARN, "frame %lld: %u edges over capacity %u",
                  (long long)fi, dropped, m->max_edges);
    }
    double t4 = now_ms();

    /* the pose bound when the frame became ready (bind_poses), else looked up now */
    const bound_pose_t *bp = slot_pose(m, s);
    mmm_pose_t pose = bp->pose;
    int pose_ok = bp->bound ? bp->ok
                            : mmm_posering_lookup(&m->poses, v.utime, m->cfg.pose_max_gap_us,
                                                  &pose);
    if (!pose_ok)
        m->st.counter[MMM_MC_POSE_MISSING]++;
    mmm_pub_frame_t f = {
        .utime = v.utime,
        .frame_index = fi,
        .width_px = (int32_t)gray.width,
        .height_px = (int32_t)gray.height,
        .pose_valid = pose_ok,
        .s_m = pose_ok ? pose.s_m : 0.0,
        .x_m = pose_ok ? pose.x_m : 0.0,
        .y_m = pose_ok ? pose.y_m : 0.0,
        .yaw_rad = pose_ok ? pose.yaw_rad : 0.0,
        .ntracks_live = (int32_t)mmm_klt_track_count(&m->klt),
        .first_box_id = m->next_box_id,
    };
    const void *buf;
    size_t len;
    st = mmm_pub_edges(&m->pub, &f, boxes, nboxes, m->edges, nedges, &buf, &len);
    if (st == MMM_OK && m->cfg.publish &&
        m->cfg.publish(m->cfg.publish_user, m->cfg.edges_channel, buf, len))
        count_log(m, MMM_MC_PUBLISH_FAIL, MMM_LOG_WARN, "publishing %s failed",
                  m->cfg.edges_channel);
    m->next_box_id += nboxes;
    double t5 = now_ms();

    const mmm_klt_stats_t *ks = mmm_klt_stats(&m->klt);
    m->st.counter[MMM_MC_FRAMES_PROCESSED]++;
    m->st.counter[MMM_MC_TRACKS_BORN] = ks->born;
    m->st.counter[MMM_MC_TRACKS_DIED] = ks->died_lk + ks->died_fb + ks->died_border +
                                        ks->died_reset;
    m->st.counter[MMM_MC_TRACKS_LIVE] = mmm_klt_track_count(&m->klt);
    m->st.counter[MMM_MC_BOXES_OUT] += nboxes;
    m->st.counter[MMM_MC_EDGES_OUT] += nedges;
    m->st.tracks_live_sum += mmm_klt_track_count(&m->klt);
    /* With the pipeline, decode includes this frame's share decoded ahead, and detect is the
     * detector thread's own time on it (the stages overlap: they do not add up to the wall
     * time per frame); the next frame's lookahead is counted with that frame. */
    const double d[MMM_MS_COUNT] = {t1 - t0 + decode_ahead_ms, t2 - t1,
                                    detect_ms >= 0.0 ? detect_ms : t3 - t2b, t4 - t3, t5 - t4};
    for (int i = 0; i < MMM_MS_COUNT; i++) {
        m->st.stage_ms_total[i] += d[i];
        m->period_ms[i] += d[i];
    }
    m->period_frames++;
    maybe_status(m, v.utime, 0);
}

/* Queue position i is ready when the frame's own data is complete: a pose at or after it (so
 * the bracket for interpolation is final) and, for the lcm detector, its BOXES or newer ones.
 * Until a first pose arrives, and whenever the data is late, a newer queued frame releases it
 * (a stream without POSE then runs one frame behind). */
static int frame_ready_at(const mmm_mapper_t *m, uint32_t i)
{
    const mmm_fslot_t *s = mmm_fqueue_at(&m->q, i);
    if (mmm_fqueue_count(&m->q) - i >= 2)
        return 1;
    if (m->st.counter[MMM_MC_POSES_IN] == 0 ||
        mmm_posering_newest_utime(&m->poses) < s->utime)
        return 0;
    return mmm_box_ready(&m->box, s->utime);
}

static int frame_ready(const mmm_mapper_t *m, const mmm_fslot_t *s)
{
    return slot_pose(m, s)->bound || frame_ready_at(m, 0);
}

mmm_status_t mmm_mapper_step(mmm_mapper_t *m, int flush, int *out_processed)
{
    if (!m || !out_processed)
        return MMM_E_INVAL;
    *out_processed = 0;
    const mmm_fslot_t *s = mmm_fqueue_front(&m->q);
    if (!s || (!flush && !frame_ready(m, s)))
        return MMM_OK;
    process_frame(m, s);
    mmm_fqueue_pop(&m->q);
    *out_processed = 1;
    return MMM_OK;
}

uint32_t mmm_mapper_queued(const mmm_mapper_t *m)
{
    return mmm_fqueue_count(&m->q);
}

uint32_t mmm_mapper_read_ahead(const mmm_mapper_t *m)
{
    return m->threaded ? m->depth : 0;
}

mmm_status_t mmm_mapper_finish(mmm_mapper_t *m, int flush)
{
    if (!m)
        return MMM_E_INVAL;
    int done = flush;
    while (done) {
        mmm_status_t st = mmm_mapper_step(m, 1, &done);
        if (st != MMM_OK)
            return st;
    }
    sync_box_counters(m);
    maybe_status(m, m->have_frame ? m->last_utime : m->last_seen_utime, 1);
    return MMM_OK;
}

const mmm_mapper_stats_t *mmm_mapper_stats(const mmm_mapper_t *m)
{
    return &m->st;
}

const char *mmm_mapper_counter_name(mmm_mapper_counter_t c)
{
    return (c >= 0 && c < MMM_MC_COUNT) ? k_counter_names[c] : "unknown";
}

const char *mmm_mapper_stage_name(mmm_mapper_stage_t s)
{
    return (s >= 0 && s < MMM_MS_COUNT) ? k_stage_names[s] : "unknown";
}

const mmm_klt_t *mmm_mapper_klt(const mmm_mapper_t *m)
{
    return &m->klt;
}

mmm_status_t mmm_mapper_summary_json(const mmm_mapper_t *m, double wall_s, char *buf, size_t cap)
{
    if (!m || !buf || cap == 0)
        return MMM_E_INVAL;
    const uint64_t *c = m->st.counter;
    double nf = (double)c[MMM_MC_FRAMES_PROCESSED];
    double div = nf > 0 ? nf : 1.0;
    size_t off = 0;
    int n = snprintf(buf, cap,
                     "{\"frames\":%llu,\"edges\":%llu,\"boxes\":%llu,\"tracks_mean\":%.2f,"
                     "\"edges_per_frame\":%.2f,\"boxes_per_frame\":%.3f,\"tracks_born\":%llu,"
                     "\"fps\":%.2f,\"wall_s\":%.3f,\"ms\":{",
                     (unsigned long long)c[MMM_MC_FRAMES_PROCESSED],
                     (unsigned long long)c[MMM_MC_EDGES_OUT], (unsigned long long)c[MMM_MC_BOXES_OUT],
                     (double)m->st.tracks_live_sum / div, (double)c[MMM_MC_EDGES_OUT] / div,
                     (double)c[MMM_MC_BOXES_OUT] / div, (unsigned long long)c[MMM_MC_TRACKS_BORN],
                     wall_s > 0 ? nf / wall_s : 0.0, wall_s);
    if (n < 0 || (size_t)n >= cap)
        return MMM_E_FULL;
    off = (size_t)n;
    double total = 0.0;
    for (int i = 0; i < MMM_MS_COUNT; i++) {
        total += m->st.stage_ms_total[i] / div;
        n = snprintf(buf + off, cap - off, "\"%s\":%.3f,", k_stage_names[i],
                     m->st.stage_ms_total[i] / div);
        if (n < 0 || (size_t)n >= cap - off)
            return MMM_E_FULL;
        off += (size_t)n;
    }
    n = snprintf(buf + off, cap - off, "\"total\":%.3f},\"counters\":{", total);
    if (n < 0 || (size_t)n >= cap - off)
        return MMM_E_FULL;
    off += (size_t)n;
    for (int i = 0; i < MMM_MC_COUNT; i++) {
        n = snprintf(buf + off, cap - off, "%s\"%s\":%llu", i ? "," : "", k_counter_names[i],
                     (unsigned long long)c[i]);
        if (n < 0 || (size_t)n >= cap - off)
            return MMM_E_FULL;
        off += (size_t)n;
    }
    n = snprintf(buf + off, cap - off, "}}");
    if (n < 0 || (size_t)n >= cap - off)
        return MMM_E_FULL;
    return MMM_OK;
}
