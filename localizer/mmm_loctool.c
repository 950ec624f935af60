/* mmm_loctool.c - see mmm_loctool.h. */
#include "mmm_loctool.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include <lcm/eventlog.h>

#include "mmm_cv_img.h"
#include "mmm_cv_orb.h"
#include "mmm_msg_pose_t.h"

static void lt_err(char *err, size_t errlen, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static void lt_err(char *err, size_t errlen, const char *fmt, ...)
{
    if (!err || !errlen)
        return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err, errlen, fmt, ap);
    va_end(ap);
}

static int lt_u32(const char *v, uint32_t *out)
{
    char *end;
    errno = 0;
    unsigned long x = strtoul(v, &end, 10);
    if (errno || end == v || *end || x > 0xffffffffUL || v[0] == '-')
        return 0;
    *out = (uint32_t)x;
    return 1;
}

static int lt_dbl(const char *v, double *out)
{
    char *end;
    errno = 0;
    double x = strtod(v, &end);
    if (errno || end == v || *end || !isfinite(x))
        return 0;
    *out = x;
    return 1;
}

mmm_status_t mmm_lt_config_file(const char *path, mmm_localizer_config_t *cfg, char *err,
                                size_t errlen)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        lt_err(err, errlen, "%s: cannot open: %s", path, strerror(errno));
        return MMM_E_IO;
    }
    char line[512];
    int ln = 0;
    mmm_status_t st = MMM_OK;
    while (fgets(line, sizeof line, f)) {
        ln++;
        char *h = strchr(line, '#');
        if (h)
            *h = 0;
        char *k = line;
        while (isspace((unsigned char)*k))
            k++;
        if (!*k)
            continue;
        char *eq = strchr(k, '=');
        if (!eq) {
            lt_err(err, errlen, "%s:%d: expected key = value", path, ln);
            st = MMM_E_DECODE;
            break;
        }
        *eq = 0;
        char *v = eq + 1, *e = eq;
        while (e > k && isspace((unsigned char)e[-1]))
            *--e = 0;
        while (isspace((unsigned char)*v))
            v++;
        e = v + strlen(v);
        while (e > v && isspace((unsigned char)e[-1]))
            *--e = 0;
        double d = 0;
        uint32_t u = 0;
        int ok = 1;
        if (!strcmp(k, "max_width_px")) ok = lt_u32(v, &cfg->max_width_px);
        else if (!strcmp(k, "max_height_px")) ok = lt_u32(v, &cfg->max_height_px);
        else if (!strcmp(k, "work_width_px")) ok = lt_u32(v, &cfg->work_width_px);
        else if (!strcmp(k, "orb_max_features")) {
            ok = lt_u32(v, &cfg->orb_max_features);
            if (ok && cfg->vpc_cfg.max_query_desc < cfg->orb_max_features)
                cfg->vpc_cfg.max_query_desc = cfg->orb_max_features;
        } else if (!strcmp(k, "orb_fast_threshold")) {
            ok = lt_u32(v, &u) && u > 0 && u < 256;
            cfg->orb_fast_threshold = (int)u;
        } else if (!strcmp(k, "top_k")) ok = lt_u32(v, &cfg->top_k);
        else if (!strcmp(k, "nms_m")) ok = lt_dbl(v, &cfg->nms_m) && cfg->nms_m >= 0;
        else if (!strcmp(k, "hyp_spacing_m")) ok = lt_dbl(v, &cfg->hyp_spacing_m) && cfg->hyp_spacing_m > 0;
        else if (!strcmp(k, "max_hamming")) ok = lt_u32(v, &cfg->vpc_cfg.max_hamming);
        else if (!strcmp(k, "ratio")) {
            ok = lt_dbl(v, &d) && d > 0 && d <= 1;
            cfg->vpc_cfg.ratio = (float)d;
        } else if (!strcmp(k, "match_index")) {
            ok = lt_u32(v, &cfg->vpc_cfg.match_index) && cfg->vpc_cfg.match_index <= 1;
        } else if (!strcmp(k, "index_bucket_cap")) {
            ok = lt_u32(v, &cfg->vpc_cfg.index_bucket_cap);
        } else if (!strcmp(k, "index_bucket_cap_k")) {
            ok = lt_dbl(v, &d) && d >= 0 && d <= 1e6;
            cfg->vpc_cfg.index_bucket_cap_k = (float)d;
        } else if (!strcmp(k, "index_bucket_sample")) {
            ok = lt_u32(v, &cfg->vpc_cfg.index_bucket_sample) &&
                 cfg->vpc_cfg.index_bucket_sample <= 1;
        } else if (!strcmp(k, "index_top_k")) ok = lt_u32(v, &cfg->vpc_cfg.index_top_k);
        else if (!strcmp(k, "index_min_votes")) ok = lt_u32(v, &cfg->vpc_cfg.index_min_votes);
        else if (!strcmp(k, "src_sigma_m")) {
            ok = lt_dbl(v, &d) && d >= 0 && d < 1e6;
            cfg->vpc_cfg.src_sigma_m = (float)d;
        } else if (!strcmp(k, "class_norm_pow")) {
            ok = lt_dbl(v, &d) && d >= 0 && d <= 2;
            cfg->vpc_cfg.class_norm_pow = (float)d;
        } else if (!strcmp(k, "bg_frames")) {
            ok = lt_u32(v, &cfg->vpc_cfg.bg_frames) && cfg->vpc_cfg.bg_frames <= 1000000;
        } else if (!strcmp(k, "geo_box_scale")) {
            ok = lt_dbl(v, &d) && d >= 0 && d <= 100;
            cfg->vpc_cfg.geo_box_scale = (float)d;
        } else if (!strcmp(k, "geo_min_votes")) {
            ok = lt_u32(v, &cfg->vpc_cfg.geo_min_votes);
        } else if (!strcmp(k, "none_k")) {
            ok = lt_dbl(v, &d) && d >= 0 && d <= 1e6;
            cfg->vpc_cfg.none_k = (float)d;
        } else if (!strcmp(k, "vote_margin")) {
            ok = lt_u32(v, &cfg->vpc_cfg.vote_margin) && cfg->vpc_cfg.vote_margin <= 1;
        } else if (!strcmp(k, "none_desc")) {
            ok = lt_u32(v, &cfg->vpc_cfg.none_desc) && cfg->vpc_cfg.none_desc <= 1;
        } else if (!strcmp(k, "bg_k")) {
            ok = lt_dbl(v, &d) && d >= 0 && d <= 100;
            cfg->vpc_cfg.bg_k = (float)d;
        } else if (!strcmp(k, "equalize")) {
            ok = lt_u32(v, &u) && u <= 1;
            cfg->equalize = (int)u;
        } else if (!strcmp(k, "orb_pre") || !strncmp(k, "orb_clahe_", 10) ||
                   !strcmp(k, "orb_gamma") || !strncmp(k, "orb_grid_", 9)) {
            lt_err(err, errlen, "%s:%d: '%s' is part of the ORB front end, which the map "
                   "records: set it when making the map (mmm-segment --config)", path, ln, k);
            st = MMM_E_DECODE;
            break;
        }
        else {
            lt_err(err, errlen, "%s:%d: unknown key '%s'", path, ln, k);
            st = MMM_E_DECODE;
            break;
        }
        if (!ok) {
            lt_err(err, errlen, "%s:%d: bad value '%s' for %s", path, ln, v, k);
            st = MMM_E_DECODE;
            break;
        }
    }
    fclose(f);
    return st;
}

static int lt_push(mmm_lt_poses_t *p, const mmm_lt_pose_t *x)
{
    if (p->n == p->cap) {
        size_t nc = p->cap ? p->cap * 2 : 256;
        mmm_lt_pose_t *np = realloc(p->p, nc * sizeof *np);
        if (!np)
            return 0;
        p->p = np;
        p->cap = nc;
    }
    p->p[p->n++] = *x;
    return 1;
}

static int lt_cmp_pose(const void *a, const void *b)
{
    int64_t x = ((const mmm_lt_pose_t *)a)->utime, y = ((const mmm_lt_pose_t *)b)->utime;
    return (x > y) - (x < y);
}

mmm_status_t mmm_lt_read_poses(const char *path, const char *cam_ch, const char *pose_ch,
                               const char *gt_ch, mmm_lt_poses_t *pose, mmm_lt_poses_t *gt,
                               size_t *ncamera, char *err, size_t errlen)
{
    lcm_eventlog_t *log = lcm_eventlog_create(path, "r");
    if (!log) {
        lt_err(err, errlen, "%s: cannot open LCM log", path);
        return MMM_E_IO;
    }
    *ncamera = 0;
    mmm_status_t st = MMM_OK;
    lcm_eventlog_event_t *ev;
    while ((ev = lcm_eventlog_read_next_event(log)) != NULL) {
        mmm_lt_poses_t *dst = NULL;
        if (cam_ch && !strcmp(ev->channel, cam_ch))
            (*ncamera)++;
        else if (pose_ch && !strcmp(ev->channel, pose_ch))
            dst = pose;
        else if (gt_ch && gt && !strcmp(ev->channel, gt_ch))
            dst = gt;
        if (dst) {
            mmm_msg_pose_t m;
            if (mmm_msg_pose_t_decode(ev->data, 0, (int)ev->datalen, &m) < 0 || !isfinite(m.s_m)) {
                dst->bad++;
            } else {
                mmm_lt_pose_t x = {m.utime, m.s_m, m.x_m, m.y_m};
                if (!lt_push(dst, &x)) {
                    st = MMM_E_NOMEM;
                    lcm_eventlog_free_event(ev);
                    break;
                }
            }
        }
        lcm_eventlog_free_event(ev);
    }
    lcm_eventlog_destroy(log);
    if (pose && pose->n)
        qsort(pose->p, pose->n, sizeof *pose->p, lt_cmp_pose);
    if (gt && gt->n)
        qsort(gt->p, gt->n, sizeof *gt->p, lt_cmp_pose);
    return st;
}

/* Bytes of an LCM log event header on disk: sync word, event number, timestamp, lengths. */
#define LT_EVENT_HEADER_BYTES 28

mmm_status_t mmm_lt_scan_log(const char *path, const char *cam_ch, const char *pose_ch,
                             mmm_log_fn log, void *log_user, mmm_lt_logscan_t *out, char *err,
                             size_t errlen)
{
    mmm_lt_logscan_t S;
    memset(&S, 0, sizeof S);
    S.first_camera_bad = -1;
    struct stat sb;
    if (!path || stat(path, &sb) != 0 || !S_ISREG(sb.st_mode)) {
        lt_err(err, errlen, "%s: cannot open: %s (offset 0)", path ? path : "(null)",
               path ? strerror(errno) : "no path");
        return MMM_E_IO;
    }
    S.file_bytes = (int64_t)sb.st_size;
    lcm_eventlog_t *ev = lcm_eventlog_create(path, "r");
    if (!ev) {
        lt_err(err, errlen, "%s: cannot open as an LCM log (offset 0)", path);
        return MMM_E_IO;
    }
    lcm_eventlog_event_t *e;
    while ((e = lcm_eventlog_read_next_event(ev)) != NULL) {
        off_t pos = ftello(ev->f);
        int64_t end = pos >= 0 ? (int64_t)pos : S.end_offset;
        int64_t start = end - LT_EVENT_HEADER_BYTES - e->channellen - e->datalen;
        if (start > S.end_offset) {
            /* LCM resynchronised over bytes that are not an event */
            if (S.skipped_bytes == 0)
                mmm_logf(log, log_user, MMM_LOG_WARN,
                         "%s: corrupt data at offset %lld: %lld bytes skipped to the next event",
                         path, (long long)S.end_offset, (long long)(start - S.end_offset));
            S.skipped_bytes += (uint64_t)(start - S.end_offset);
        }
        if (start < S.end_offset)
            start = S.end_offset;
        S.end_offset = end;
        S.events++;
        if (cam_ch && e->channel && !strcmp(e->channel, cam_ch)) {
            S.camera++;
            mmm_camview_t cv;
            if (mmm_camview_parse(e->data, e->datalen > 0 ? (size_t)e->datalen : 0, &cv) !=
                MMM_OK) {
                if (S.camera_bad++ == 0) {
                    S.first_camera_bad = start;
                    mmm_logf(log, log_user, MMM_LOG_WARN,
                             "%s: event at offset %lld on %s is not a camera image (foreign "
                             "type or malformed; skipped, counted)",
                             path, (long long)start, cam_ch);
                }
            }
        } else if (pose_ch && e->channel && !strcmp(e->channel, pose_ch)) {
            S.pose++;
            mmm_msg_pose_t m;
            if (mmm_msg_pose_t_decode(e->data, 0, (int)e->datalen, &m) < 0 &&
                S.pose_bad++ == 0)
                mmm_logf(log, log_user, MMM_LOG_WARN,
                         "%s: event at offset %lld on %s is not a pose_t (skipped, counted)",
                         path, (long long)start, pose_ch);
        }
        lcm_eventlog_free_event(e);
    }
    lcm_eventlog_destroy(ev);
    S.truncated = S.end_offset < S.file_bytes;
    if (out)
        *out = S;
    if (S.events == 0) {
        lt_err(err, errlen, "%s: not an LCM log: no complete event (offset %lld of %lld bytes)",
               path, (long long)S.end_offset, (long long)S.file_bytes);
        return MMM_E_DECODE;
    }
    if (S.truncated) {
        mmm_logf(log, log_user, MMM_LOG_WARN,
                 "%s: log cut at offset %lld (after %llu complete events; %lld trailing bytes "
                 "ignored)",
                 path, (long long)S.end_offset, (unsigned long long)S.events,
                 (long long)(S.file_bytes - S.end_offset));
    }
    if (S.camera > 0 && S.camera_bad == S.camera) {
        lt_err(err, errlen,
               "%s: none of the %llu events on %s is a camera image (foreign type or malformed; "
               "first at offset %lld)",
               path, (unsigned long long)S.camera, cam_ch, (long long)S.first_camera_bad);
        return MMM_E_DECODE;
    }
    return MMM_OK;
}

const mmm_lt_pose_t *mmm_lt_pose_at(const mmm_lt_poses_t *p, int64_t utime)
{
    if (!p || p->n == 0)
        return NULL;
    size_t lo = 0, hi = p->n; /* first with utime > target */
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (p->p[mid].utime <= utime)
            lo = mid + 1;
        else
            hi = mid;
    }
    return lo == 0 ? &p->p[0] : &p->p[lo - 1];
}

void mmm_lt_poses_free(mmm_lt_poses_t *p)
{
    if (p) {
        free(p->p);
        memset(p, 0, sizeof *p);
    }
}

mmm_status_t mmm_lt_gray(const mmm_camview_t *cam, uint8_t **buf, size_t *cap, mmm_img_u8_t *out)
{
    uint32_t w, h;
    int compressed = cam->pixelformat == MMM_PIXFMT_MJPEG || cam->pixelformat == MMM_PIXFMT_PNG;
    if (compressed) {
        if (mmm_cv_probe(cam->data, (size_t)cam->size, &w, &h) != MMM_OK)
            return MMM_E_DECODE;
    } else {
        if (mmm_pixfmt_channels(cam->pixelformat) == 0 || cam->pixelformat == MMM_PIXFMT_BE_GRAY16)
            return MMM_E_DECODE;
        w = (uint32_t)cam->width;
        h = (uint32_t)cam->height;
    }
    size_t need = (size_t)w * h;
    if (need > *cap) {
        uint8_t *nb = realloc(*buf, need);
        if (!nb)
            return MMM_E_NOMEM;
        *buf = nb;
        *cap = need;
    }
    mmm_img_u8_mut_t dst = {w, h, w, 1, *buf};
    mmm_status_t st;
    if (compressed) {
        st = mmm_cv_decode(cam->data, (size_t)cam->size, &dst, *cap);
    } else {
        uint32_t ch = mmm_pixfmt_channels(cam->pixelformat);
        mmm_img_u8_t src = {w, h, (uint32_t)cam->row_stride, ch, cam->data};
        if (ch == 1) {
            *out = src;
            return MMM_OK;
        }
        st = mmm_cv_convert(&src, cam->pixelformat, &dst);
    }
    if (st != MMM_OK)
        return st == MMM_E_BACKEND ? st : MMM_E_DECODE;
    *out = (mmm_img_u8_t){dst.width, dst.height, dst.stride, 1, *buf};
    return MMM_OK;
}

void mmm_lt_map_costs(const mmm_map_t *map, double *r_i, double *r_p)
{
    const mmm_msg_map_t *m = &map->m;
    uint32_t with = 0;
    double px = 0, area = (double)m->image_width_px * m->image_height_px;
    for (int32_t i = 0; i < m->nimages; i++) {
        if (m->image_nentries[i] > 0)
            with++;
        double a = 0;
        for (uint32_t k = map->entry_begin[i]; k < map->entry_begin[i + 1]; k++) {
            const int16_t *b = m->entry_box_px[k];
            double x0 = b[0] < 0 ? 0 : b[0], y0 = b[1] < 0 ? 0 : b[1];
            double x1 = b[0] + b[2], y1 = b[1] + b[3];
            if (x1 > m->image_width_px) x1 = m->image_width_px;
            if (y1 > m->image_height_px) y1 = m->image_height_px;
            if (x1 > x0 && y1 > y0)
                a += (x1 - x0) * (y1 - y0);
        }
        px += a < area ? a : area;
    }
    *r_i = m->nimages ? (double)with / m->nimages : 0;
    *r_p = (m->nimages && area > 0) ? px / (area * m->nimages) : 0;
}

size_t mmm_lt_file_bytes(const char *path)
{
    struct stat sb;
    return (path && stat(path, &sb) == 0) ? (size_t)sb.st_size : 0;
}

mmm_lt_vocab_opts_t mmm_lt_vocab_opts_default(void)
{
    mmm_lt_vocab_opts_t o;
    memset(&o, 0, sizeof o);
    o.k = 10;
    o.levels = 0;
    o.iters = 10;
    o.orb_max_features = 1000;
    o.orb_fast_threshold = 20;
    o.max_train_desc = 400000;
    o.seed = 1;
    o.cam_ch = "CAMERA";
    return o;
}

static int lt_find_image(const mmm_msg_map_t *m, int64_t utime)
{
    /* map images are in route order; utimes usually ascending: binary search, then scan */
    int32_t lo = 0, hi = m->nimages;
    while (lo < hi) {
        int32_t mid = lo + (hi - lo) / 2;
        if (m->image_utime[mid] < utime)
            lo = mid + 1;
        else
            hi = mid;
    }
    if (lo < m->nimages && m->image_utime[lo] == utime)
        return lo;
    for (int32_t i = 0; i < m->nimages; i++)
        if (m->image_utime[i] == utime)
            return i;
    return -1;
}

mmm_status_t mmm_lt_build_vocab(const mmm_map_t *map, const char *map_log,
                                const mmm_lt_vocab_opts_t *o, mmm_vocab_t **out,
                                uint32_t *images_found, char *err, size_t errlen)
{
    *out = NULL;
    *images_found = 0;
    uint32_t ni = (uint32_t)map->m.nimages;
    uint8_t **desc = calloc(ni, sizeof *desc);
    uint32_t *ndesc = calloc(ni, sizeof *ndesc);
    uint8_t *gray = NULL, *all = NULL;
    uint32_t *counts = NULL;
    size_t gcap = 0;
    mmm_cv_orbpre_t *orb = NULL;
    mmm_vocab_t *v = NULL;
    lcm_eventlog_t *log = NULL;
    mmm_status_t st = MMM_E_NOMEM;
    if (!desc || !ndesc)
        goto fail;
    mmm_cv_orbpre_params_t op =
        mmm_localizer_orbpre_params(map, o->orb_max_features, o->orb_fast_threshold);
    st = mmm_cv_orbpre_create(&op, &orb);
    if (st != MMM_OK)
        goto fail;
    log = lcm_eventlog_create(map_log, "r");
    if (!log) {
        lt_err(err, errlen, "%s: cannot open LCM log", map_log);
        st = MMM_E_IO;
        goto fail;
    }
    lcm_eventlog_event_t *ev;
    uint64_t total = 0, bad = 0;
    while ((ev = lcm_eventlog_read_next_event(log)) != NULL) {
        if (strcmp(ev->channel, o->cam_ch) != 0) {
            lcm_eventlog_free_event(ev);
            continue;
        }
        mmm_camview_t cam;
        mmm_img_u8_t img;
        int idx = -1;
        if (mmm_camview_parse(ev->data, ev->datalen, &cam) != MMM_OK ||
            (idx = lt_find_image(&map->m, cam.utime)) < 0 || desc[idx]) {
            if (idx < 0)
                bad += 0;
            lcm_eventlog_free_event(ev);
            continue;
        }
        st = mmm_lt_gray(&cam, &gray, &gcap, &img);
        if (st != MMM_OK) {
            bad++;
            mmm_logf(o->log, o->log_user, MMM_LOG_WARN, "%s: event %lld: undecodable frame (%s)",
                     map_log, (long long)ev->eventnum, mmm_status_str(st));
            lcm_eventlog_free_event(ev);
            continue;
        }
        desc[idx] = malloc((size_t)o->orb_max_features * 32);
        if (!desc[idx]) {
            lcm_eventlog_free_event(ev);
            st = MMM_E_NOMEM;
            goto fail;
        }
        if (o->equalize) {
            if (img.data != gray) { /* raw GRAY view into the event: copy through the LUT */
                if ((size_t)img.width * img.height > gcap) {
                    uint8_t *nb = realloc(gray, (size_t)img.width * img.height);
                    if (!nb) {
                        lcm_eventlog_free_event(ev);
                        st = MMM_E_NOMEM;
                        goto fail;
                    }
                    gray = nb;
                    gcap = (size_t)img.width * img.height;
                }
            }
            mmm_localizer_equalize(&img, gray, img.width);
            img = (mmm_img_u8_t){img.width, img.height, img.width, 1, gray};
        }
        st = mmm_cv_orbpre_compute(orb, &img, NULL, desc[idx], NULL, o->orb_max_features,
                                   &ndesc[idx]);
        lcm_eventlog_free_event(ev);
        if (st != MMM_OK)
            goto fail;
        total += ndesc[idx];
        (*images_found)++;
    }
    (void)bad;
    if (*images_found == 0) {
        lt_err(err, errlen, "%s: no CAMERA frame on '%s' matches a map image utime (%u map "
               "images)", map_log, o->cam_ch, ni);
        st = MMM_E_DECODE;
        goto fail;
    }
    if (total == 0) {
        lt_err(err, errlen, "%s: ORB found no feature in any of the %u map images on '%s' "
               "(%dx%d px; ORB keeps a 31 px border, so images of a few tens of px give none)",
               map_log, *images_found, o->cam_ch, map->m.image_width_px,
               map->m.image_height_px);
        st = MMM_E_DECODE;
        goto fail;
    }
    mmm_logf(o->log, o->log_user, MMM_LOG_INFO, "vocab: %u of %u map images, %llu descriptors",
             *images_found, ni, (unsigned long long)total);
    /* training set: every descriptor, or an even subsample */
    uint64_t step = (total + o->max_train_desc - 1) / o->max_train_desc;
    if (step == 0)
        step = 1;
    all = malloc((size_t)(total / step + 1) * 32);
    if (!all) {
        st = MMM_E_NOMEM;
        goto fail;
    }
    uint32_t nt = 0;
    uint64_t g = 0;
    for (uint32_t i = 0; i < ni; i++)
        for (uint32_t d = 0; d < ndesc[i]; d++, g++)
            if (g % step == 0)
                memcpy(all + (size_t)nt++ * 32, desc[i] + (size_t)d * 32, 32);
    uint32_t levels = o->levels;
    if (levels == 0) { /* auto: the deepest tree with >= 2 training descriptors per word */
        double words = o->k;
        levels = 1;
        while (levels < 6 && words * o->k * 2.0 <= (double)nt) {
            words *= o->k;
            levels++;
        }
    }
    st = mmm_vocab_train(all, nt, o->k, levels, o->iters, o->seed, ni, &v);
    if (st != MMM_OK)
        goto fail;
    counts = calloc(v->nwords, sizeof *counts);
    if (!counts) {
        st = MMM_E_NOMEM;
        goto fail;
    }
    for (uint32_t i = 0; i < ni; i++)
        mmm_vocab_count_image(v, desc[i], ndesc[i], counts);
    mmm_vocab_set_idf(v, counts);
    for (uint32_t i = 0; i < ni; i++) {
        st = mmm_vocab_add_image(v, i, desc[i], ndesc[i]);
        if (st != MMM_OK)
            goto fail;
    }
    st = mmm_vocab_finish(v, &map->m);
    if (st != MMM_OK)
        goto fail;
    mmm_logf(o->log, o->log_user, MMM_LOG_INFO,
             "vocab: k %u, %u levels: %u nodes, %u words, %u postings", o->k, levels, v->nnodes,
             v->nwords, v->npost);
    *out = v;
    v = NULL;
    st = MMM_OK;
fail:
    if (log)
        lcm_eventlog_destroy(log);
    mmm_vocab_free(v);
    free(counts);
    free(all);
    free(gray);
    mmm_cv_orbpre_destroy(orb);
    if (desc)
        for (uint32_t i = 0; i < ni; i++)
            free(desc[i]);
    free(desc);
    free(ndesc);
    return st;
}

static int lt_cmp_dbl(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

void mmm_lt_hyp_spacing(const mmm_map_t *map, double *spacing_m, char *desc, size_t desclen)
{
    if (*spacing_m > 0) {
        lt_err(desc, desclen, "set in the config (hyp_spacing_m)");
        return;
    }
    *spacing_m = MMM_MCL_DEFAULT_SPACING_M;
    int32_t n = map ? map->m.nimages : 0;
    double *d = n > 1 ? malloc((size_t)n * sizeof *d) : NULL;
    size_t k = 0;
    for (int32_t i = 1; d && i < n; i++) {
        double step = fabs(map->m.image_s_m[i] - map->m.image_s_m[i - 1]);
        if (step > 0 && isfinite(step))
            d[k++] = step;
    }
    if (k == 0) {
        free(d);
        lt_err(desc, desclen, "the paper's %g m (the map has no two images apart)",
               MMM_MCL_DEFAULT_SPACING_M);
        return;
    }
    qsort(d, k, sizeof *d, lt_cmp_dbl);
    double med = k % 2 ? d[k / 2] : 0.5 * (d[k / 2 - 1] + d[k / 2]);
    free(d);
    if (med <= MMM_MCL_DEFAULT_SPACING_M) {
        *spacing_m = med;
        lt_err(desc, desclen, "from the map: median image spacing %g m (hyp_spacing_m sets it)",
               med);
    } else {
        lt_err(desc, desclen, "from the map: median image spacing %g m, capped at the paper's "
               "%g m (hyp_spacing_m sets it)", med, MMM_MCL_DEFAULT_SPACING_M);
    }
}

uint32_t mmm_lt_scale_warnings(double spacing_m, double route_length_m, double correct_m,
                               double nms_m, uint32_t max_topx, mmm_log_fn log, void *log_user)
{
    uint32_t nw = 0;
    if (!(spacing_m > 0))
        return 0;
    if (correct_m >= 0 && spacing_m > correct_m) {
        mmm_logf(log, log_user, MMM_LOG_WARN,
                 "D_o %g m is wider than --correct-m %g m: a goal between two hypotheses can lie "
                 "farther than %g m from both, so some runs cannot be scored correct (set "
                 "hyp_spacing_m <= %g in --config)", spacing_m, correct_m, correct_m, correct_m);
        nw++;
    }
    if (nms_m > 0 && spacing_m > nms_m) {
        mmm_logf(log, log_user, MMM_LOG_WARN,
                 "D_o %g m is wider than the NMS radius %g m: NMS suppresses no neighbour",
                 spacing_m, nms_m);
        nw++;
    }
    mmm_mcl_config_t mc = {route_length_m, spacing_m};
    uint32_t n = mmm_mcl_count(&mc);
    if (max_topx > 0 && n > 0) {
        double r = nms_m > 0 ? floor(nms_m / spacing_m + 1e-9) : 0.0;
        double kmax = floor((double)(n - 1) / (r + 1.0)) + 1.0;
        if ((double)max_topx > kmax) {
            mmm_logf(log, log_user, MMM_LOG_WARN,
                     "the %g m route holds %u hypotheses (D_o %g m), of which NMS (radius %g m) "
                     "keeps at most %.0f: Top-%u cannot be reached (every X >= %.0f ranks all "
                     "that are kept; shorter --nms-m or smaller --topx)",
                     route_length_m, n, spacing_m, nms_m, kmax, max_topx, kmax);
            nw++;
        }
    }
    return nw;
}
