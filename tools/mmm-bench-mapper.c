/* mmm-bench-mapper - benchmark of the mapper library (prints figures; never pass/fail).
 *
 *   mmm-bench-mapper --log in.lcmlog [--width 640 --height 480] [--detector none|yolo]
 *   mmm-bench-mapper --synthetic 200 [--raw] [--rss-at 1000,10000]
 *
 * Frames (CAMERA of a log, resized to --width x --height and re-encoded as JPEG q90; or a
 * synthetic multi-scale texture moving 2 px a frame, JPEG or --raw gray) are prepared first,
 * then fed to the mapper (on_camera + step) in one thread: frames/s and per-stage ms. With
 * --bare, the same KLT work on the same gray frames by bare OpenCV calls
 * (mmm_cv_klt_bench_bare) gives the overhead ratio (--reps pairs, alternating order: best of each
 * and the median pair ratio). --rss-at prints the peak RSS after those
 * frame counts (synthetic frames are made on the fly, so the input costs no memory).
 * --threads N runs the mapper on N threads (1: KLT then the detector; 2: the two-stage
 * pipeline), OpenCV on as many unless --cv-threads says otherwise.
 * --compare 1,2 (modes T[:CV][dK][s][pL], e.g. 1:1,2:2,1:2,2:1d3s,2:1d3p0: threads, OpenCV
 * threads, K = pipe_depth (default 1), s = pipe_share (default off), L = pipe_split (default:
 * the config's, 2)) runs every mode --reps times on
 * the same frames, alternating the order (1 2, 2 1, ...), fed as a log replay (a frame is
 * processed once its read-ahead is queued behind it: the next frame, or the next K with the
 * pipeline, so the pipeline can take them ahead; queue_len is raised to fit): one JSON line
 * per run with wall frames/s, CPU ms per frame (all threads), the frames detected on the
 * calling thread, the ms a frame the threads spent runnable but waiting for a CPU (other
 * load; schedstat) and the 1-minute load average before and after, then a summary line (median
 * of each mode, and whether every mode published the same MMM_EDGES bytes).
 * stdout: one JSON line (--compare: one per run and a summary). */
#include <dirent.h>
#include <getopt.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include <lcm/eventlog.h>

enum { BENCH_MAX_REPS = 15 }; /* --reps: tracker-vs-bare pairs (default 3) */

#include "mmm_camview.h"
#include "mmm_cv_img.h"
#include "mmm_cv_klt.h"
#include "mmm_log.h"
#include "mmm_mapper.h"
#include "mmm_msg_image_t.h"

#define PROG "mmm-bench-mapper"

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static double cpu_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static long rss_kb(void)
{
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    return ru.ru_maxrss;
}

static int discard(void *u, const char *c, const void *b, size_t l)
{
    (void)u;
    (void)c;
    (void)b;
    (void)l;
    return 0;
}

/* --compare: FNV-1a over every MMM_EDGES message (bytes and lengths), in order. */
static int hash_edges(void *u, const char *c, const void *b, size_t l)
{
    uint64_t *h = u;
    if (strcmp(c, "MMM_EDGES"))
        return 0;
    const uint8_t *p = b;
    for (size_t i = 0; i < l; i++)
        *h = (*h ^ p[i]) * 1099511628211ull;
    *h = (*h ^ (uint64_t)l) * 1099511628211ull;
    return 0;
}

/* ms the process's threads have waited for a CPU, runnable (the second field of every
 * /proc/self/task/TID/schedstat, ns; threads that ended are not counted). */
static double cpu_wait_ms(void)
{
    double ns = 0.0;
    DIR *d = opendir("/proc/self/task");
    if (!d)
        return 0.0;
    struct dirent *e;
    while ((e = readdir(d))) {
        if (e->d_name[0] == '.')
            continue;
        char p[300];
        snprintf(p, sizeof p, "/proc/self/task/%s/schedstat", e->d_name);
        FILE *f = fopen(p, "r");
        unsigned long long run = 0, wait = 0;
        if (f) {
            if (fscanf(f, "%llu %llu", &run, &wait) == 2)
                ns += (double)wait;
            fclose(f);
        }
    }
    closedir(d);
    return ns * 1e-6;
}

static double load1(void)
{
    double l = -1.0;
    FILE *f = fopen("/proc/loadavg", "r");
    if (f) {
        if (fscanf(f, "%lf", &l) != 1)
            l = -1.0;
        fclose(f);
    }
    return l;
}

typedef struct run_result {
    double fps, cpu_ms, load_before, load_after;
    uint64_t hash, frames;
    double ms[MMM_MS_COUNT];
    uint64_t ahead, shared;
    double cpu_wait_ms; /* per frame: the threads' time runnable but waiting for a CPU */
    double main_cpu_ms, det_cpu_ms, bound_fps;
} run_result_t;

static double thread_cpu_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

/* A --compare mode: threads, OpenCV threads, pipeline depth and sharing. */
typedef struct mode {
    uint32_t threads, depth, share;
    int cv;
    uint32_t split;
} mode_t;

/* One run of prepared frames through a fresh mapper in mode `md`; fed as a log replay (the
 * mapper steps once its read-ahead is queued beyond the next frame). Returns 0, or 1 on
 * failure (message printed). */
static int run_once(const mmm_mapper_config_t *base, const mode_t *md, uint8_t *const *msg,
                    const size_t *len, uint32_t n, run_result_t *r)
{
    mmm_mapper_config_t cfg = *base;
    const uint32_t threads = md->threads;
    const int cv_threads = md->cv;
    cfg.threads = threads;
    cfg.pipe_depth = md->depth;
    cfg.pipe_share = md->share;
    cfg.pipe_split = md->split;
    if (cfg.queue_len <= md->depth) /* room for the frame in hand and those taken ahead */
        cfg.queue_len = md->depth < 4 ? 4 : md->depth < 8 ? 8 : 16;
    uint64_t h = 1469598103934665603ull;
    cfg.publish = hash_edges;
    cfg.publish_user = &h;
    mmm_cv_set_threads(cv_threads);
    size_t need = mmm_mapper_mem_size(&cfg);
    void *mem = need ? malloc(need) : NULL;
    mmm_mapper_t *m;
    if (!mem || mmm_mapper_init(&m, &cfg, mem, need) != MMM_OK) {
        fprintf(stderr, PROG ": error: mapper init failed (threads %u)\n", threads);
        free(mem);
        return 1;
    }
    r->load_before = load1();
    const uint32_t ahead = mmm_mapper_read_ahead(m);
    const double w0 = cpu_wait_ms();
    double t0 = now_s(), c0 = cpu_s(), tc0 = thread_cpu_s();
    for (uint32_t t = 0; t < n; t++) {
        int done = 1;
        if (mmm_mapper_on_camera(m, msg[t], len[t]) != MMM_OK)
            return 1;
        while (done && mmm_mapper_queued(m) > ahead)
            if (mmm_mapper_step(m, 0, &done) != MMM_OK)
                return 1;
    }
    if (mmm_mapper_finish(m, 1) != MMM_OK)
        return 1;
    double wall = now_s() - t0, cpu = cpu_s() - c0, tcpu = thread_cpu_s() - tc0;
    const double waited = cpu_wait_ms() - w0;
    r->load_after = load1();
    const mmm_mapper_stats_t *st = mmm_mapper_stats(m);
    r->frames = st->counter[MMM_MC_FRAMES_PROCESSED];
    double nf = r->frames ? (double)r->frames : 1.0;
    r->fps = nf / wall;
    r->cpu_ms = 1e3 * cpu / nf;
    r->hash = h;
    r->ahead = st->pipe_ahead;
    r->shared = st->pipe_shared;
    r->cpu_wait_ms = waited / nf;
    r->main_cpu_ms = 1e3 * tcpu / nf;
    r->det_cpu_ms = st->detect_thread_cpu_ms / nf;
    /* Frames/s that 2 idle cores would allow at most, from CPU times (less load-sensitive
     * than wall time): one thread, OpenCV sequential: all the CPU time on one core; two: the
     * longer of the two threads' own CPU time, and at least half the process's (OpenCV's
     * workers add to it). An upper bound: waits and hand-overs are not in it. */
    if (threads == 1 && cv_threads > 1) {
        r->bound_fps = -1.0; /* OpenCV's own parallel share is not known: no estimate */
    } else {
        double b = threads == 1 ? r->cpu_ms : r->main_cpu_ms;
        if (threads != 1 && r->det_cpu_ms > b)
            b = r->det_cpu_ms;
        if (threads != 1 && r->cpu_ms / 2.0 > b)
            b = r->cpu_ms / 2.0;
        r->bound_fps = b > 0 ? 1e3 / b : 0.0;
    }
    for (int i = 0; i < MMM_MS_COUNT; i++)
        r->ms[i] = st->stage_ms_total[i] / nf;
    mmm_mapper_fini(m);
    free(mem);
    return 0;
}

static double median(double *v, int n)
{
    for (int i = 1; i < n; i++)
        for (int j = i; j > 0 && v[j] < v[j - 1]; j--) {
            double t = v[j];
            v[j] = v[j - 1];
            v[j - 1] = t;
        }
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

enum { MAX_MODES = 6 };

/* --compare: every mode `reps` times, alternating the order. A mode is T[:CV][dK][s][pL]:
 * threads, OpenCV threads (default T), pipeline depth K (default 1), s = the mapper thread
 * detects too (pipe_share; default off), L = network layers the mapper thread runs of each
 * frame (pipe_split; default the config's). */
static int compare_modes(const mmm_mapper_config_t *cfg, const char *label, const char *modes,
                         int reps, uint8_t *const *msg, const size_t *len, uint32_t n)
{
    mode_t md[MAX_MODES];
    int nm = 0;
    const char *p = modes;
    while (*p && nm < MAX_MODES) {
        char *e;
        long t = strtol(p, &e, 10);
        long c = t, d = 1, sh = 0, sp = (long)cfg->pipe_split;
        if (e == p || t < 1 || t > 2)
            goto bad;
        if (*e == ':') {
            p = e + 1;
            c = strtol(p, &e, 10);
            if (e == p || c < 0 || c > 64)
                goto bad;
        }
        if (*e == 'd') {
            p = e + 1;
            d = strtol(p, &e, 10);
            if (e == p || d < 1 || d > (long)MMM_MAPPER_PIPE_DEPTH_MAX)
                goto bad;
        }
        if (*e == 's') {
            sh = 1;
            e++;
        }
        if (*e == 'p') {
            p = e + 1;
            sp = strtol(p, &e, 10);
            if (e == p || sp < 0 || sp > (long)MMM_MAPPER_PIPE_SPLIT_MAX)
                goto bad;
        }
        md[nm++] = (mode_t){(uint32_t)t, (uint32_t)d, (uint32_t)sh, (int)c, (uint32_t)sp};
        if (*e == ',')
            e++;
        else if (*e)
            goto bad;
        p = e;
    }
    if (nm < 1 || *p)
        goto bad;
    double fps[MAX_MODES][BENCH_MAX_REPS], cpu[MAX_MODES][BENCH_MAX_REPS],
        bound[MAX_MODES][BENCH_MAX_REPS], wait[MAX_MODES][BENCH_MAX_REPS];
    uint64_t hash0 = 0;
    int same = 1;
    for (int rep = 0; rep < reps; rep++)
        for (int k = 0; k < nm; k++) {
            int i = rep % 2 ? nm - 1 - k : k; /* alternate the order */
            run_result_t r;
            if (run_once(cfg, &md[i], msg, len, n, &r))
                return 1;
            if (rep == 0 && k == 0)
                hash0 = r.hash;
            else if (r.hash != hash0)
                same = 0;
            fps[i][rep] = r.fps;
            cpu[i][rep] = r.cpu_ms;
            bound[i][rep] = r.bound_fps;
            wait[i][rep] = r.cpu_wait_ms;
            printf("{\"label\":\"%s\",\"rep\":%d,\"threads\":%u,\"cv_threads\":%d,"
                   "\"depth\":%u,\"share\":%u,\"split\":%u,"
                   "\"frames\":%llu,\"fps\":%.2f,\"cpu_ms_per_frame\":%.2f,"
                   "\"main_thread_cpu_ms\":%.2f,\"detector_thread_cpu_ms\":%.2f,"
                   "\"fps_bound_2_idle_cores\":%.2f,"
                   "\"load_before\":%.2f,\"load_after\":%.2f,\"taken_ahead\":%llu,"
                   "\"detected_on_main\":%llu,\"cpu_wait_ms_per_frame\":%.2f,"
                   "\"edges_hash\":\"%016llx\",\"ms\":{",
                   label, rep, md[i].threads, md[i].cv, md[i].depth, md[i].share,
                   md[i].threads == 2 ? md[i].split : 0,
                   (unsigned long long)r.frames, r.fps, r.cpu_ms,
                   r.main_cpu_ms, r.det_cpu_ms, r.bound_fps,
                   r.load_before, r.load_after, (unsigned long long)r.ahead,
                   (unsigned long long)r.shared, r.cpu_wait_ms, (unsigned long long)r.hash);
            for (int s = 0; s < MMM_MS_COUNT; s++)
                printf("%s\"%s\":%.3f", s ? "," : "", mmm_mapper_stage_name((mmm_mapper_stage_t)s),
                       r.ms[s]);
            printf("}}\n");
            fflush(stdout);
        }
    printf("{\"label\":\"%s\",\"summary\":true,\"reps\":%d,\"same_edges\":%s,\"modes\":[",
           label, reps, same ? "true" : "false");
    for (int i = 0; i < nm; i++)
        printf("%s{\"threads\":%u,\"cv_threads\":%d,\"depth\":%u,\"share\":%u,"
               "\"split\":%u,"
               "\"fps_median\":%.2f,"
               "\"cpu_ms_per_frame_median\":%.2f,\"fps_bound_2_idle_cores_median\":%.2f,"
               "\"cpu_wait_ms_per_frame_median\":%.2f}",
               i ? "," : "", md[i].threads, md[i].cv, md[i].depth, md[i].share,
               md[i].threads == 2 ? md[i].split : 0,
               median(fps[i], reps), median(cpu[i], reps), median(bound[i], reps),
               median(wait[i], reps));
    printf("]}\n");
    return same ? 0 : 1;
bad:
    fprintf(stderr, PROG ": error: bad --compare '%s' (e.g. 1,2 or 1:1,2:2,2:1,2:1d3s,2:1d3p0)\n", modes);
    return 2;
}

/* Multi-scale blob texture (box means of random fields at 2, 6, 18, 54 px). */
static uint8_t *texture(uint32_t w, uint32_t h, uint32_t seed)
{
    size_t n = (size_t)w * h;
    double *acc = calloc(n, sizeof *acc), *ii = calloc((size_t)(w + 1) * (h + 1), sizeof *ii);
    uint8_t *out = malloc(n);
    if (!acc || !ii || !out)
        exit(1);
    uint32_t s = seed * 2654435761u + 1u;
    static const int rad[4] = {2, 6, 18, 54};
    static const double gain[4] = {5, 9, 16, 28};
    for (int o = 0; o < 4; o++) {
        for (uint32_t y = 0; y < h; y++)
            for (uint32_t x = 0; x < w; x++) {
                s ^= s << 13;
                s ^= s >> 17;
                s ^= s << 5;
                ii[(size_t)(y + 1) * (w + 1) + x + 1] = (double)(s >> 24) +
                    ii[(size_t)y * (w + 1) + x + 1] + ii[(size_t)(y + 1) * (w + 1) + x] -
                    ii[(size_t)y * (w + 1) + x];
            }
        int r = rad[o];
        for (int y = 0; y < (int)h; y++)
            for (int x = 0; x < (int)w; x++) {
                int x0 = x - r < 0 ? 0 : x - r, x1 = x + r + 1 > (int)w ? (int)w : x + r + 1;
                int y0 = y - r < 0 ? 0 : y - r, y1 = y + r + 1 > (int)h ? (int)h : y + r + 1;
                double v = ii[(size_t)y1 * (w + 1) + x1] - ii[(size_t)y0 * (w + 1) + x1] -
                           ii[(size_t)y1 * (w + 1) + x0] + ii[(size_t)y0 * (w + 1) + x0];
                acc[(size_t)y * w + x] += (v / ((double)(x1 - x0) * (y1 - y0)) - 127.5) * gain[o];
            }
    }
    for (size_t i = 0; i < n; i++) {
        double v = 128.0 + acc[i] * 0.12;
        out[i] = (uint8_t)(v < 0 ? 0 : v > 255 ? 255 : v);
    }
    free(acc);
    free(ii);
    return out;
}

typedef struct frames {
    uint32_t n, cap;
    uint8_t **msg;
    size_t *len;
    uint8_t **gray; /* for --bare */
} frames_t;

static void frames_add(frames_t *f, const uint8_t *msg, size_t len, const uint8_t *gray,
                       size_t gray_len)
{
    if (f->n == f->cap) {
        f->cap = f->cap ? 2 * f->cap : 256;
        f->msg = realloc(f->msg, f->cap * sizeof *f->msg);
        f->len = realloc(f->len, f->cap * sizeof *f->len);
        f->gray = realloc(f->gray, f->cap * sizeof *f->gray);
        if (!f->msg || !f->len || !f->gray)
            exit(1);
    }
    f->msg[f->n] = malloc(len);
    memcpy(f->msg[f->n], msg, len);
    f->len[f->n] = len;
    f->gray[f->n] = NULL;
    if (gray) {
        f->gray[f->n] = malloc(gray_len);
        memcpy(f->gray[f->n], gray, gray_len);
    }
    f->n++;
}

/* Encode a CAMERA message (heap) from pixels; JPEG when jpeg, else raw. */
static uint8_t *camera_msg(int64_t utime, uint32_t w, uint32_t h, uint32_t ch, const uint8_t *pix,
                           int jpeg, size_t *out_len)
{
    mmm_msg_image_t im;
    memset(&im, 0, sizeof im);
    uint8_t *enc = NULL;
    size_t elen = 0;
    im.utime = utime;
    im.width = (int32_t)w;
    im.height = (int32_t)h;
    if (jpeg) {
        mmm_img_u8_t v = {w, h, w * ch, ch, pix};
        if (mmm_cv_encode(&v, ".jpg", 90, &enc, &elen) != MMM_OK)
            exit(1);
        im.pixelformat = MMM_PIXFMT_MJPEG;
        im.size = (int32_t)elen;
        im.data = enc;
    } else {
        im.row_stride = (int32_t)(w * ch);
        im.pixelformat = ch == 1 ? MMM_PIXFMT_GRAY : MMM_PIXFMT_BGR;
        im.size = (int32_t)(w * h * ch);
        im.data = (uint8_t *)pix;
    }
    int n = mmm_msg_image_t_encoded_size(&im);
    uint8_t *buf = malloc((size_t)n);
    if (!buf || mmm_msg_image_t_encode(buf, 0, n, &im) < 0)
        exit(1);
    free(enc);
    *out_len = (size_t)n;
    return buf;
}

static void load_log(const char *path, uint32_t W, uint32_t H, uint32_t maxn, frames_t *fr)
{
    lcm_eventlog_t *log = lcm_eventlog_create(path, "r");
    if (!log) {
        fprintf(stderr, PROG ": error: cannot open %s\n", path);
        exit(1);
    }
    uint8_t *bgr = malloc((size_t)4096 * 4096 * 3), *small = malloc((size_t)W * H * 3),
            *gray = malloc((size_t)W * H);
    lcm_eventlog_event_t *ev;
    while (fr->n < maxn && (ev = lcm_eventlog_read_next_event(log))) {
        mmm_camview_t v;
        if (!strcmp(ev->channel, "CAMERA") &&
            mmm_camview_parse(ev->data, (size_t)ev->datalen, &v) == MMM_OK &&
            (v.pixelformat == MMM_PIXFMT_MJPEG || v.pixelformat == MMM_PIXFMT_PNG)) {
            mmm_img_u8_mut_t d = {0, 0, 0, 3, bgr};
            if (mmm_cv_decode(v.data, (size_t)v.size, &d, (size_t)4096 * 4096 * 3) == MMM_OK) {
                mmm_img_u8_t s = {d.width, d.height, d.stride, 3, bgr};
                mmm_img_u8_mut_t r = {W, H, W * 3, 3, small};
                mmm_img_u8_mut_t g = {W, H, W, 1, gray};
                mmm_img_u8_t rs = {W, H, W * 3, 3, small};
                if (mmm_cv_resize(&s, &r) != MMM_OK || mmm_cv_convert(&rs, MMM_PIXFMT_BGR, &g))
                    exit(1);
                size_t len;
                uint8_t *m = camera_msg(v.utime, W, H, 3, small, 1, &len);
                frames_add(fr, m, len, gray, (size_t)W * H);
                free(m);
            }
        }
        lcm_eventlog_free_event(ev);
    }
    lcm_eventlog_destroy(log);
    free(bgr);
    free(small);
    free(gray);
}

int main(int argc, char **argv)
{
    static const struct option opts[] = {
        {"log", required_argument, 0, 'l'},       {"synthetic", required_argument, 0, 's'},
        {"width", required_argument, 0, 'W'},     {"height", required_argument, 0, 'H'},
        {"detector", required_argument, 0, 'd'},  {"model", required_argument, 0, 'm'},
        {"frames", required_argument, 0, 'n'},    {"bare", no_argument, 0, 'b'},
        {"raw", no_argument, 0, 'r'},             {"rss-at", required_argument, 0, 'R'},
        {"set", required_argument, 0, 'S'},       {"threads", required_argument, 0, 't'},
        {"label", required_argument, 0, 'L'},     {"help", no_argument, 0, 'h'},
        {"reps", required_argument, 0, 'P'},      {"cv-threads", required_argument, 0, 'C'},
        {"compare", required_argument, 0, 'X'},
        {"version", no_argument, 0, 'V'},         {0, 0, 0, 0},
    };
    const char *logpath = NULL, *label = "run";
    uint32_t W = 640, H = 480, synth = 0, maxn = 100000;
    int bare = 0, raw = 0, threads = 1, cv_threads = -1, reps = 3;
    const char *compare = NULL;
    long rss_at[8];
    int nrss = 0;
    mmm_mapper_config_t cfg;
    mmm_mapper_config_default(&cfg);
    if (mmm_mapper_config_set(&cfg, "detector", "none") != MMM_OK)
        return 1;
    int c;
    while ((c = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
        switch (c) {
        case 'l': logpath = optarg; break;
        case 's': synth = (uint32_t)strtoul(optarg, NULL, 10); break;
        case 'W': W = (uint32_t)strtoul(optarg, NULL, 10); break;
        case 'H': H = (uint32_t)strtoul(optarg, NULL, 10); break;
        case 'n': maxn = (uint32_t)strtoul(optarg, NULL, 10); break;
        case 'b': bare = 1; break;
        case 'r': raw = 1; break;
        case 't':
            threads = atoi(optarg);
            if (threads < 1 || threads > 2) {
                fprintf(stderr, PROG ": error: --threads must be 1 or 2\n");
                return 2;
            }
            break;
        case 'C': cv_threads = atoi(optarg); break;
        case 'X': compare = optarg; break;
        case 'L': label = optarg; break;
        case 'P':
            reps = atoi(optarg);
            if (reps < 1 || reps > BENCH_MAX_REPS) {
                fprintf(stderr, "mmm-bench-mapper: error: --reps must be 1..%d\n", BENCH_MAX_REPS);
                return 2;
            }
            break;
        case 'R': {
            char *p = optarg;
            while (*p && nrss < 8) {
                rss_at[nrss++] = strtol(p, &p, 10);
                if (*p == ',')
                    p++;
            }
            break;
        }
        case 'd':
        case 'm':
        case 'S': {
            char key[128], val[1024];
            if (c == 'd') {
                snprintf(key, sizeof key, "detector");
                snprintf(val, sizeof val, "%s", optarg);
            } else if (c == 'm') {
                snprintf(key, sizeof key, "model_dir");
                snprintf(val, sizeof val, "%s", optarg);
            } else {
                const char *eq = strchr(optarg, '=');
                if (!eq) {
                    fprintf(stderr, PROG ": error: --set wants KEY=VALUE\n");
                    return 2;
                }
                snprintf(key, sizeof key, "%.*s", (int)(eq - optarg), optarg);
                snprintf(val, sizeof val, "%s", eq + 1);
            }
            if (mmm_mapper_config_set(&cfg, key, val) != MMM_OK) {
                fprintf(stderr, PROG ": error: bad %s = %s\n", key, val);
                return 2;
            }
            break;
        }
        case 'h':
            printf("usage: " PROG " (--log FILE | --synthetic N) [--width W --height H] "
                   "[--detector none|yolo] [--model DIR] [--frames N] [--bare] [--raw] "
                   "[--rss-at N,M] [--set KEY=VALUE] [--threads 1|2] [--cv-threads N] "
                   "[--compare MODES] [--label S] [--reps N]\n"
                   "  --threads 1|2     mapper threads (2: detector on a second thread)\n"
                   "  --cv-threads N    OpenCV threads (default: as --threads)\n"
                   "  --compare MODES   e.g. 1,2 or 1:1,2:2,2:1,2:1d3s,2:1d3p0 (threads[:cv_threads]"
                   "[dDEPTH][s][pSPLIT]; d: frames taken ahead, default 1; s: the mapper\n"
                   "                    thread detects too, default off; p: network layers the\n"
                   "                    mapper thread runs, default 2): each mode --reps times, "
                   "alternating\n");
            return 0;
        case 'V': printf(PROG " 0.1.0\n"); return 0;
        default: return 2;
        }
    }
    if (!logpath && !synth) {
        fprintf(stderr, PROG ": error: --log or --synthetic is required\n");
        return 2;
    }
    mmm_cv_set_threads(cv_threads >= 0 ? cv_threads : threads);
    cfg.threads = (uint32_t)threads;
    char tmp[32];
    snprintf(tmp, sizeof tmp, "%u", W);
    if (mmm_mapper_config_set(&cfg, "max_width_px", tmp) != MMM_OK)
        return 2;
    snprintf(tmp, sizeof tmp, "%u", H);
    if (mmm_mapper_config_set(&cfg, "max_height_px", tmp) != MMM_OK)
        return 2;
    cfg.publish = discard;
    cfg.log = mmm_log_stderr;
    cfg.log_user = (void *)PROG;

    frames_t fr = {0};
    uint8_t *tex = NULL;
    const uint32_t TW = W + 600, TH = H + 400;
    uint32_t nframes;
    if (logpath) {
        load_log(logpath, W, H, maxn, &fr);
        nframes = fr.n;
    } else {
        tex = texture(TW, TH, 3);
        nframes = synth;
        if (!nrss) { /* prepare frames up front (bare comparison needs them) */
            uint8_t *g = malloc((size_t)W * H);
            for (uint32_t t = 0; t < synth; t++) {
                uint32_t k = t % 400, x0 = k < 200 ? 2 * k : 2 * (400 - k), y0 = x0 / 2;
                for (uint32_t y = 0; y < H; y++)
                    memcpy(g + (size_t)y * W, tex + (size_t)(y0 + y) * TW + x0, W);
                size_t len;
                uint8_t *m = camera_msg(1700000000000000LL + (int64_t)t * 33333, W, H, 1, g,
                                        !raw, &len);
                frames_add(&fr, m, len, g, (size_t)W * H);
                free(m);
            }
            free(g);
        }
    }
    if (nframes == 0) {
        fprintf(stderr, PROG ": error: no frames\n");
        return 1;
    }
    if (compare) {
        if (!fr.n) {
            fprintf(stderr, PROG ": error: --compare needs prepared frames (not --rss-at)\n");
            return 2;
        }
        printf("# %s: %u frames %ux%u; load average before: %.2f; %ld online CPUs\n", label,
               fr.n, W, H, load1(), sysconf(_SC_NPROCESSORS_ONLN));
        int rc = compare_modes(&cfg, label, compare, reps, fr.msg, fr.len, fr.n);
        printf("# %s: load average after: %.2f\n", label, load1());
        return rc;
    }
    size_t need = mmm_mapper_mem_size(&cfg);
    void *mem = need ? malloc(need) : NULL;
    mmm_mapper_t *m;
    if (!mem || mmm_mapper_init(&m, &cfg, mem, need) != MMM_OK) {
        fprintf(stderr, PROG ": error: mapper init failed\n");
        return 1;
    }
    long rss_val[8] = {0};
    int ri = 0;
    uint8_t *g = nrss ? malloc((size_t)W * H) : NULL;
    double t0 = now_s(), c0 = cpu_s();
    for (uint32_t t = 0; t < nframes; t++) {
        const uint8_t *msg;
        size_t len;
        uint8_t *own = NULL;
        if (fr.n) {
            msg = fr.msg[t];
            len = fr.len[t];
        } else { /* on the fly */
            uint32_t k = t % 400, x0 = k < 200 ? 2 * k : 2 * (400 - k), y0 = x0 / 2;
            for (uint32_t y = 0; y < H; y++)
                memcpy(g + (size_t)y * W, tex + (size_t)(y0 + y) * TW + x0, W);
            own = camera_msg(1700000000000000LL + (int64_t)t * 33333, W, H, 1, g, !raw, &len);
            msg = own;
        }
        int done = 1;
        if (mmm_mapper_on_camera(m, msg, len) != MMM_OK)
            return 1;
        while (done)
            if (mmm_mapper_step(m, 1, &done) != MMM_OK)
                return 1;
        free(own);
        if (ri < nrss && t + 1 == (uint32_t)rss_at[ri])
            rss_val[ri++] = rss_kb();
    }
    double wall = now_s() - t0, cpu = cpu_s() - c0;
    if (mmm_mapper_finish(m, 1) != MMM_OK)
        return 1;
    const mmm_mapper_stats_t *st = mmm_mapper_stats(m);
    double nf = (double)st->counter[MMM_MC_FRAMES_PROCESSED];
    printf("{\"label\":\"%s\",\"frames\":%.0f,\"width\":%u,\"height\":%u,\"detector\":\"%s\","
           "\"fps\":%.2f,\"cpu_ms_per_frame\":%.2f,\"fps_cpu\":%.2f,\"tracks_mean\":%.1f,\"boxes_per_frame\":%.2f,\"edges_per_frame\":%.1f,"
           "\"ms\":{",
           label, nf, W, H,
           cfg.box.kind == MMM_BOX_YOLO ? "yolo" : cfg.box.kind == MMM_BOX_LCM ? "lcm" : "none",
           nf / wall, 1e3 * cpu / nf, nf / cpu, (double)st->tracks_live_sum / nf,
           (double)st->counter[MMM_MC_BOXES_OUT] / nf, (double)st->counter[MMM_MC_EDGES_OUT] / nf);
    double tot = 0;
    for (int i = 0; i < MMM_MS_COUNT; i++) {
        tot += st->stage_ms_total[i] / nf;
        printf("\"%s\":%.3f,", mmm_mapper_stage_name((mmm_mapper_stage_t)i),
               st->stage_ms_total[i] / nf);
    }
    printf("\"total\":%.3f}", tot);
    if (bare && fr.n && fr.gray[0]) {
        mmm_img_u8_t *views = malloc(fr.n * sizeof *views);
        for (uint32_t i = 0; i < fr.n; i++)
            views[i] = (mmm_img_u8_t){W, H, W, 1, fr.gray[i]};
        const mmm_klt_config_t *k = &mmm_mapper_klt(m)->cfg;
        mmm_cv_klt_params_t p = {W, H, k->win_px, k->levels, k->lk_max_iters, k->lk_eps_px,
                                 k->lk_min_eig, k->max_tracks, k->max_corners, k->quality,
                                 k->min_distance_px, k->block_px, k->fb_levels};
        const mmm_cv_klt_scheme_t sc = {k->max_tracks,   k->refill_min_free, k->fb_max_px,
                                        k->adaptive_levels, k->min_levels, k->level_margin,
                                        k->retry_ratio,  k->predict};
        /* CPU time (robust on a loaded machine), `reps` runs of each, alternating which goes
         * first: the mapper's tracker module (mmm_klt: shim + slots + ids) vs bare OpenCV.
         * Reported: best of each, and the median of the per-pair ratios. */
        mmm_klt_config_t kc = *k;
        size_t kn = mmm_klt_mem_size(&kc);
        void *kmem = malloc(kn);
        double best_ours = 1e30, best_bare = 1e30, tm = 0, tours = 0, ratio[BENCH_MAX_REPS];
        mmm_klt_stats_t kst;
        memset(&kst, 0, sizeof kst);
        for (int rep = 0; rep < reps; rep++) {
            double ours = 0, bare_cpu = 0;
            for (int half = 0; half < 2; half++) {
                if ((half == 0) == (rep % 2 == 0)) { /* ours */
                    mmm_klt_t kl;
                    if (!kmem || mmm_klt_init(&kl, &kc, kmem, kn) != MMM_OK)
                        return 1;
                    double live = 0, a = cpu_s();
                    for (uint32_t i = 0; i < fr.n; i++) {
                        if (mmm_klt_step(&kl, &views[i]) != MMM_OK)
                            return 1;
                        live += mmm_klt_track_count(&kl);
                    }
                    ours = (cpu_s() - a) * 1e3 / fr.n;
                    tours = live / fr.n;
                    kst = *mmm_klt_stats(&kl);
                    mmm_klt_fini(&kl);
                } else {
                    double ms = 0, a = cpu_s();
                    if (mmm_cv_klt_bench_bare(views, fr.n, &p, &sc, &ms, &tm) != MMM_OK)
                        return 1;
                    bare_cpu = (cpu_s() - a) * 1e3 / fr.n;
                }
            }
            ratio[rep] = ours / bare_cpu;
            if (ours < best_ours)
                best_ours = ours;
            if (bare_cpu < best_bare)
                best_bare = bare_cpu;
        }
        for (int i = 1; i < reps; i++) /* insertion sort: reps <= BENCH_MAX_REPS */
            for (int j = i; j > 0 && ratio[j] < ratio[j - 1]; j--) {
                double t = ratio[j];
                ratio[j] = ratio[j - 1];
                ratio[j - 1] = t;
            }
        double med = reps % 2 ? ratio[reps / 2] : 0.5 * (ratio[reps / 2 - 1] + ratio[reps / 2]);
        free(kmem);
        printf(",\"klt_vs_bare_opencv\":{\"mmm_klt_cpu_ms\":%.3f,\"mmm_klt_tracks_mean\":%.1f,"
               "\"bare_cpu_ms\":%.3f,\"bare_tracks_mean\":%.1f,\"overhead\":%.3f,"
               "\"overhead_median\":%.3f,\"reps\":%d,"
               "\"adaptive_levels\":%u,\"levels_mean\":%.2f,\"retried_per_frame\":%.1f,"
               "\"rescued_per_frame\":%.1f}",
               best_ours, tours, best_bare, tm, best_ours / best_bare - 1.0, med - 1.0, reps,
               (unsigned)k->adaptive_levels,
               kst.tracked_frames ? (double)kst.levels_sum / (double)kst.tracked_frames : 0.0,
               (double)kst.retried / fr.n, (double)kst.rescued / fr.n);
        free(views);
    }
    if (nrss) {
        printf(",\"peak_rss_kb\":{");
        for (int i = 0; i < ri; i++)
            printf("%s\"%ld\":%ld", i ? "," : "", rss_at[i], rss_val[i]);
        printf("}");
    }
    printf("}\n");
    mmm_mapper_fini(m);
    free(mem);
    return 0;
}
