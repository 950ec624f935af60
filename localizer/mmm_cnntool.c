/* mmm_cnntool.c - preparation of the CNN place classifiers (see mmm_cnntool.h). */
#include "mmm_cnntool.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include <lcm/eventlog.h>

#include "mmm_camview.h"
#include "mmm_crc32.h"
#include "mmm_localizer.h"
#include "mmm_loctool.h"

#define CT_MAGIC "MMMCNN\0\1"
#define CT_VERSION 1u
#define CT_HEADER_WORDS 8u

static void ct_err(char *err, size_t n, const char *fmt, ...)
{
    if (!err || n == 0)
        return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err, n, fmt, ap);
    va_end(ap);
}

static double ct_now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

mmm_ct_opts_t mmm_ct_opts_default(void)
{
    mmm_ct_opts_t o;
    memset(&o, 0, sizeof o);
    const char *env = getenv("MMM_MODEL_DIR");
    snprintf(o.model_dir, sizeof o.model_dir, "%s", env && *env ? env : "models");
    o.net = mmm_cv_cnn_params_default();
    o.temperature = 0.02f;
    o.crop_grid = 0;
    o.one_pass = 0;
    o.protos_per_class = 1;
    o.max_protos = 0;
    o.class_sim = MMM_VPC_CNN_CLASS_MAX;
    o.min_box_px = 100;
    o.grow = 1.0f;
    o.bg_protos = 0;
    o.bg_away = 2;
    o.none = MMM_VPC_CNN_NONE_HARD;
    o.equalize = 0;
    o.use_cache = 1;
    o.map_protos = 1;
    snprintf(o.cam_ch, sizeof o.cam_ch, "%s", "CAMERA");
    return o;
}

static int ct_u32(const char *v, uint32_t lo, uint32_t hi, uint32_t *out)
{
    char *e;
    unsigned long x = strtoul(v, &e, 10);
    if (e == v || *e || x < lo || x > hi)
        return 0;
    *out = (uint32_t)x;
    return 1;
}

mmm_status_t mmm_ct_opts_parse(const char *s, mmm_ct_opts_t *o, char *err, size_t errlen)
{
    if (!s || !o)
        return MMM_E_INVAL;
    char buf[1024];
    if (strlen(s) >= sizeof buf) {
        ct_err(err, errlen, "CNN options too long");
        return MMM_E_INVAL;
    }
    snprintf(buf, sizeof buf, "%s", s);
    char *save = NULL;
    for (char *t = strtok_r(buf, ",", &save); t; t = strtok_r(NULL, ",", &save)) {
        char *eq = strchr(t, '=');
        if (!eq) {
            ct_err(err, errlen, "CNN option '%s': expected key=value", t);
            return MMM_E_INVAL;
        }
        *eq = '\0';
        const char *k = t, *v = eq + 1;
        uint32_t u = 0;
        int ok = 1;
        if (!strcmp(k, "model"))
            ok = strlen(v) < sizeof o->model_dir &&
                 snprintf(o->model_dir, sizeof o->model_dir, "%s", v) > 0;
        else if (!strcmp(k, "layer"))
            ok = *v && strlen(v) < sizeof o->net.layer &&
                 snprintf(o->net.layer, sizeof o->net.layer, "%s", v) > 0;
        else if (!strcmp(k, "input"))
            ok = ct_u32(v, 32, 1024, &o->net.input_px) && o->net.input_px % 32 == 0;
        else if (!strcmp(k, "pool")) {
            ok = !strcmp(v, "max") || !strcmp(v, "sum");
            o->net.pool = !strcmp(v, "sum") ? MMM_CV_CNN_POOL_SUM : MMM_CV_CNN_POOL_MAX;
        } else if (!strcmp(k, "grid"))
            ok = ct_u32(v, 1, MMM_CV_CNN_MAX_GRID, &o->net.grid);
        else if (!strcmp(k, "temp")) {
            char *e;
            double d = strtod(v, &e);
            ok = e != v && !*e && d > 0 && d < 100;
            o->temperature = (float)d;
        } else if (!strcmp(k, "crops"))
            ok = ct_u32(v, 0, MMM_VPC_CNN_CROPS_MULTI, &o->crop_grid);
        else if (!strcmp(k, "onepass"))
            ok = ct_u32(v, 0, 1, &o->one_pass);
        else if (!strcmp(k, "context"))
            ok = ct_u32(v, 0, 1, &o->net.roi_context);
        else if (!strcmp(k, "protos"))
            ok = ct_u32(v, 0, 1000, &o->protos_per_class);
        else if (!strcmp(k, "classsim")) {
            ok = !strcmp(v, "max") || !strcmp(v, "mean");
            o->class_sim = !strcmp(v, "mean") ? MMM_VPC_CNN_CLASS_MEAN : MMM_VPC_CNN_CLASS_MAX;
        } else if (!strcmp(k, "maxprotos"))
            ok = ct_u32(v, 0, 1000000, &o->max_protos);
        else if (!strcmp(k, "minbox"))
            ok = ct_u32(v, 1, 100000, &o->min_box_px);
        else if (!strcmp(k, "grow")) {
            char *e;
            double d = strtod(v, &e);
            ok = e != v && !*e && d >= 1 && d <= 100;
            o->grow = (float)d;
        } else if (!strcmp(k, "bgprotos"))
            ok = ct_u32(v, 0, 1000000, &o->bg_protos);
        else if (!strcmp(k, "bgaway"))
            ok = ct_u32(v, 0, 1000000, &o->bg_away);
        else if (!strcmp(k, "none"))
            ok = ct_u32(v, MMM_VPC_CNN_NONE_OFF, MMM_VPC_CNN_NONE_SOFT, &o->none);
        else if (!strcmp(k, "center"))
            ok = ct_u32(v, 0, 1000000, &o->center);
        else if (!strcmp(k, "cache"))
            ok = ct_u32(v, 0, 1, &u), o->use_cache = (int)u;
        else if (!strcmp(k, "mapprotos"))
            ok = ct_u32(v, 0, 1, &u), o->map_protos = (int)u;
        else if (!strcmp(k, "q8"))
            ok = ct_u32(v, 0, 1, &u), o->quant8 = (int)u;
        else if (!strcmp(k, "spread")) {
            ok = !strcmp(v, "total") || !strcmp(v, "peak");
            o->spread = !strcmp(v, "peak") ? MMM_VPC_CNN_SPREAD_PEAK : MMM_VPC_CNN_SPREAD_TOTAL;
        } else if (!strcmp(k, "align"))
            ok = ct_u32(v, 0, MMM_VPC_CNN_CROPS_MULTI, &o->align_grid);
        else {
            ct_err(err, errlen, "unknown CNN option '%s' (model layer input pool grid temp "
                   "crops onepass context protos maxprotos classsim minbox grow bgprotos "
                   "bgaway none center cache mapprotos q8 align spread)", k);
            return MMM_E_INVAL;
        }
        if (!ok) {
            ct_err(err, errlen, "bad value '%s' for CNN option '%s'", v, k);
            return MMM_E_INVAL;
        }
    }
    return MMM_OK;
}

uint32_t mmm_ct_align_region(uint32_t w, uint32_t h, uint32_t g, const int32_t *roi_xywh,
                             int32_t *out_xywh)
{
    int32_t crops[4 * MMM_VPC_CNN_MAX_CROPS];
    const uint32_t n = mmm_vpc_cnn_crops(w, h, g, crops);
    const double rx0 = roi_xywh[0], ry0 = roi_xywh[1], rx1 = rx0 + roi_xywh[2],
                 ry1 = ry0 + roi_xywh[3];
    const double ra = (double)roi_xywh[2] * roi_xywh[3];
    uint32_t best = 0;
    double best_iou = -1.0;
    for (uint32_t k = 0; k < n; k++) {
        const int32_t *c = crops + 4 * k;
        const double ix = fmin(rx1, (double)c[0] + c[2]) - fmax(rx0, (double)c[0]);
        const double iy = fmin(ry1, (double)c[1] + c[3]) - fmax(ry0, (double)c[1]);
        const double in = ix > 0 && iy > 0 ? ix * iy : 0.0;
        const double un = ra + (double)c[2] * c[3] - in;
        const double iou = un > 0 ? in / un : 0.0;
        if (iou > best_iou) {
            best_iou = iou;
            best = k;
        }
    }
    memcpy(out_xywh, crops + 4 * best, 4 * sizeof *out_xywh);
    return best;
}

int mmm_ct_is_cnn(const char *vpc_name)
{
    return vpc_name && (!strcmp(vpc_name, "cnn") || !strcmp(vpc_name, "mmm-cnn"));
}

/* ---- map frames in the log ---------------------------------------------------------- */

typedef struct ct_key {
    int64_t utime;
    uint32_t idx;
} ct_key_t;

static int ct_key_cmp(const void *a, const void *b)
{
    const ct_key_t *x = a, *y = b;
    return x->utime < y->utime ? -1 : x->utime > y->utime ? 1 : (x->idx < y->idx ? -1 : 1);
}

/* call fn once per map image found in the log (first frame with that utime) */
mmm_status_t mmm_ct_for_map_frames(const mmm_map_t *map, const char *map_log,
                                   const mmm_ct_opts_t *o, mmm_ct_frame_fn fn, void *user,
                                   uint32_t *found, char *err, size_t errlen)
{
    uint32_t ni = (uint32_t)map->m.nimages;
    ct_key_t *keys = malloc((size_t)ni * sizeof *keys);
    uint8_t *seen = calloc(ni ? ni : 1, 1);
    uint8_t *gbuf = NULL, *ebuf = NULL;
    size_t gcap = 0, ecap = 0;
    lcm_eventlog_t *log = NULL;
    mmm_status_t st = MMM_E_NOMEM;
    *found = 0;
    if (!keys || !seen)
        goto fail;
    for (uint32_t i = 0; i < ni; i++)
        keys[i] = (ct_key_t){map->m.image_utime[i], i};
    qsort(keys, ni, sizeof *keys, ct_key_cmp);
    log = lcm_eventlog_create(map_log, "r");
    if (!log) {
        ct_err(err, errlen, "%s: cannot open LCM log", map_log);
        st = MMM_E_IO;
        goto fail;
    }
    double t_prog = ct_now_ms();
    lcm_eventlog_event_t *ev;
    while ((ev = lcm_eventlog_read_next_event(log)) != NULL) {
        mmm_camview_t cam;
        if (strcmp(ev->channel, o->cam_ch) != 0 ||
            mmm_camview_parse(ev->data, ev->datalen, &cam) != MMM_OK) {
            lcm_eventlog_free_event(ev);
            continue;
        }
        size_t lo = 0, hi = ni;
        while (lo < hi) {
            size_t mid = (lo + hi) / 2;
            if (keys[mid].utime < cam.utime)
                lo = mid + 1;
            else
                hi = mid;
        }
        for (size_t k = lo; k < ni && keys[k].utime == cam.utime; k++) {
            uint32_t i = keys[k].idx;
            if (seen[i])
                continue;
            mmm_img_u8_t img;
            st = mmm_lt_gray(&cam, &gbuf, &gcap, &img);
            if (st != MMM_OK) {
                mmm_logf(o->log, o->log_user, MMM_LOG_WARN, "%s: event %lld: undecodable frame",
                         map_log, (long long)ev->eventnum);
                break;
            }
            if (o->equalize) {
                size_t need = (size_t)img.width * img.height;
                if (need > ecap) {
                    uint8_t *nb = realloc(ebuf, need);
                    if (!nb) {
                        lcm_eventlog_free_event(ev);
                        st = MMM_E_NOMEM;
                        goto fail;
                    }
                    ebuf = nb;
                    ecap = need;
                }
                mmm_localizer_equalize(&img, ebuf, img.width);
                img = (mmm_img_u8_t){img.width, img.height, img.width, 1, ebuf};
            }
            st = fn(user, i, &img);
            if (st != MMM_OK) {
                ct_err(err, errlen, "%s: event %lld: CNN descriptor failed: %s", map_log,
                       (long long)ev->eventnum, mmm_status_str(st));
                lcm_eventlog_free_event(ev);
                goto fail;
            }
            seen[i] = 1;
            (*found)++;
        }
        lcm_eventlog_free_event(ev);
        if (ct_now_ms() - t_prog > 1000) {
            mmm_logf(o->log, o->log_user, MMM_LOG_INFO, "%u / %u map images read from the log",
                     *found, ni);
            t_prog = ct_now_ms();
        }
    }
    st = MMM_OK;
    if (*found == 0) {
        ct_err(err, errlen, "%s: none of the %u map images is in the log (channel %s)", map_log,
               ni, o->cam_ch);
        st = MMM_E_DECODE;
    }
fail:
    if (log)
        lcm_eventlog_destroy(log);
    free(ebuf);
    free(gbuf);
    free(seen);
    free(keys);
    return st;
}

/* ---- whole-image descriptors ---------------------------------------------------------- */

typedef struct ct_imgdesc {
    mmm_cv_cnn_t *net;
    float *desc;
    uint32_t dim;
} ct_imgdesc_t;

static mmm_status_t ct_imgdesc_fn(void *user, uint32_t image, const mmm_img_u8_t *gray)
{
    ct_imgdesc_t *u = user;
    return mmm_cv_cnn_describe(u->net, gray, NULL, u->desc + (size_t)image * u->dim, u->dim);
}

mmm_status_t mmm_ct_image_desc(const mmm_map_t *map, const char *map_log, mmm_cv_cnn_t *net,
                               const mmm_ct_opts_t *o, float **desc, uint32_t *found, char *err,
                               size_t errlen)
{
    if (!map || !map_log || !net || !o || !desc || !found || map->m.nimages <= 0)
        return MMM_E_INVAL;
    uint32_t dim = mmm_cv_cnn_dim(net);
    ct_imgdesc_t u = {net, calloc((size_t)map->m.nimages * dim, sizeof(float)), dim};
    if (!u.desc)
        return MMM_E_NOMEM;
    mmm_status_t st = mmm_ct_for_map_frames(map, map_log, o, ct_imgdesc_fn, &u, found, err,
                                            errlen);
    if (st != MMM_OK) {
        free(u.desc);
        return st;
    }
    *desc = u.desc;
    return MMM_OK;
}

/* ---- class prototypes ----------------------------------------------------------------- */

typedef struct ct_protos {
    const mmm_map_t *map;
    mmm_cv_cnn_t *net;
    uint32_t dim, min_box;
    float grow;           /* region = box scaled about its centre */
    uint32_t align_grid;  /* 0, or region = the best-covering live crop of this grid */
    float *crop_desc;     /* ncrop_cap * dim */
    int32_t *crop_class;  /* ncrop_cap */
    int32_t *crop_image;  /* ncrop_cap: map image of the crop */
    uint32_t ncrop, ncrop_cap;
} ct_protos_t;

static mmm_status_t ct_protos_fn(void *user, uint32_t image, const mmm_img_u8_t *gray)
{
    ct_protos_t *u = user;
    const mmm_map_t *map = u->map;
    for (uint32_t k = map->entry_begin[image]; k < map->entry_begin[image + 1]; k++) {
        const int16_t *b = map->m.entry_box_px[k];
        if (b[2] < (int32_t)u->min_box || b[3] < (int32_t)u->min_box)
            continue;
        if (u->ncrop == u->ncrop_cap)
            return MMM_E_FULL; /* cannot happen: capacity = entries */
        int32_t roi[4] = {b[0], b[1], b[2], b[3]};
        if (u->grow > 1.0f) {
            /* the box scaled about its centre, clipped to the frame */
            double cx = b[0] + 0.5 * b[2], cy = b[1] + 0.5 * b[3];
            double hw = 0.5 * b[2] * u->grow, hh = 0.5 * b[3] * u->grow;
            double x0 = fmax(0.0, cx - hw), y0 = fmax(0.0, cy - hh);
            double x1 = fmin((double)gray->width, cx + hw);
            double y1 = fmin((double)gray->height, cy + hh);
            roi[0] = (int32_t)x0;
            roi[1] = (int32_t)y0;
            roi[2] = (int32_t)(x1 - x0);
            roi[3] = (int32_t)(y1 - y0);
        }
        if (u->align_grid > 0 && roi[2] > 0 && roi[3] > 0) {
            int32_t al[4];
            (void)mmm_ct_align_region(gray->width, gray->height, u->align_grid, roi, al);
            memcpy(roi, al, sizeof roi);
        }
        mmm_status_t st = mmm_cv_cnn_describe(u->net, gray, roi,
                                              u->crop_desc + (size_t)u->ncrop * u->dim, u->dim);
        if (st == MMM_E_INVAL)
            continue; /* box outside this frame */
        if (st != MMM_OK)
            return st;
        u->crop_image[u->ncrop] = (int32_t)image;
        u->crop_class[u->ncrop++] = (int32_t)map->entry_class[k];
    }
    return MMM_OK;
}

void mmm_ct_normalise(float *v, uint32_t n)
{
    double s = 0;
    for (uint32_t k = 0; k < n; k++)
        s += (double)v[k] * v[k];
    if (s > 0) {
        float inv = (float)(1.0 / sqrt(s));
        for (uint32_t k = 0; k < n; k++)
            v[k] *= inv;
    }
}

/* the per-class prototype counts for the tagged rule: protos_per_class (0 = every crop),
 * then, over a budget, one common cap q (the largest that fits; at least 1) */
static uint32_t ct_proto_caps(const uint32_t *ncls, uint32_t nc, const mmm_ct_opts_t *o,
                              uint32_t *cap, uint32_t *q_used)
{
    uint32_t total = 0, qmax = 0;
    for (uint32_t c = 0; c < nc; c++) {
        cap[c] = o->protos_per_class == 0 || ncls[c] < o->protos_per_class ? ncls[c]
                                                                           : o->protos_per_class;
        total += cap[c];
        if (cap[c] > qmax)
            qmax = cap[c];
    }
    *q_used = 0;
    if (o->max_protos == 0 || total <= o->max_protos)
        return total;
    uint32_t q = 1;
    for (uint32_t t = qmax; t >= 1; t--) {
        uint32_t sum = 0;
        for (uint32_t c = 0; c < nc; c++)
            sum += cap[c] < t ? cap[c] : t;
        if (sum <= o->max_protos) {
            q = t;
            break;
        }
    }
    total = 0;
    for (uint32_t c = 0; c < nc; c++) {
        if (cap[c] > q)
            cap[c] = q;
        total += cap[c];
    }
    *q_used = q;
    return total;
}

mmm_status_t mmm_ct_protos(const mmm_map_t *map, const char *map_log, mmm_cv_cnn_t *net,
                           const mmm_ct_opts_t *o, float **proto, int32_t **proto_class,
                           int32_t **proto_image, uint32_t *nproto,
                           uint32_t *classes_with_proto, char *err, size_t errlen)
{
    if (!map || !map_log || !net || !o || !proto || !proto_class || !proto_image || !nproto ||
        !classes_with_proto) {
        ct_err(err, errlen, "CNN prototypes: missing argument");
        return MMM_E_INVAL;
    }
    if (map->m.nclasses <= 0) {
        ct_err(err, errlen, "the map has no class (C = %d): no class crop to make a prototype "
               "of (mmm-segment says why the map is empty)", map->m.nclasses);
        return MMM_E_INVAL;
    }
    const uint32_t dim = mmm_cv_cnn_dim(net), nc = (uint32_t)map->m.nclasses;
    uint32_t ne = (uint32_t)map->m.nentries;
    const int tagged = o->protos_per_class != 1;
    ct_protos_t u = {map, net, dim, o->min_box_px, o->grow, o->align_grid, NULL, NULL, NULL, 0,
                     ne};
    u.crop_desc = malloc(((size_t)ne + 1) * dim * sizeof(float));
    u.crop_class = malloc(((size_t)ne + 1) * sizeof(int32_t));
    u.crop_image = malloc(((size_t)ne + 1) * sizeof(int32_t));
    uint32_t *ncls = calloc((size_t)nc + 1, sizeof *ncls);
    uint32_t *cap = calloc((size_t)nc + 1, sizeof *cap);
    uint32_t *order = malloc(((size_t)ne + 1) * sizeof *order);
    uint32_t *first = calloc((size_t)nc + 2, sizeof *first);
    float *P = NULL;
    int32_t *PC = NULL, *PI = NULL;
    mmm_status_t st = MMM_E_NOMEM;
    if (!u.crop_desc || !u.crop_class || !u.crop_image || !ncls || !cap || !order || !first)
        goto fail;
    uint32_t found = 0;
    st = mmm_ct_for_map_frames(map, map_log, o, ct_protos_fn, &u, &found, err, errlen);
    if (st != MMM_OK)
        goto fail;
    if (u.ncrop == 0) {
        ct_err(err, errlen, "%s: no class box of at least %u x %u px in the %u map frames found",
               map_log, o->min_box_px, o->min_box_px, found);
        st = MMM_E_DECODE;
        goto fail;
    }
    /* the crops class after class, each class's in route order (map image index) */
    for (uint32_t k = 0; k < u.ncrop; k++)
        ncls[u.crop_class[k]]++;
    for (uint32_t c = 0; c < nc; c++)
        first[c + 1] = first[c] + ncls[c];
    memcpy(cap, first, (size_t)nc * sizeof *cap); /* fill positions */
    for (uint32_t k = 0; k < u.ncrop; k++) {
        uint32_t c = (uint32_t)u.crop_class[k], at = cap[c]++;
        while (at > first[c] && u.crop_image[order[at - 1]] > u.crop_image[k]) {
            order[at] = order[at - 1];
            at--;
        }
        order[at] = k;
    }
    uint32_t np = 0, cw = 0, q = 0;
    for (uint32_t c = 0; c < nc; c++)
        cw += ncls[c] > 0;
    if (tagged) {
        np = ct_proto_caps(ncls, nc, o, cap, &q);
        if (q > 0 && np > o->max_protos)
            mmm_logf(o->log, o->log_user, MMM_LOG_WARN,
                     "CNN prototypes: %u classes need at least one prototype each, over the "
                     "budget maxprotos=%u", cw, o->max_protos);
    } else {
        np = cw;
    }
    P = calloc((size_t)np * dim + 1, sizeof(float));
    PC = malloc(((size_t)np + 1) * sizeof(int32_t));
    PI = tagged ? malloc(((size_t)np + 1) * sizeof(int32_t)) : NULL;
    st = MMM_E_NOMEM;
    if (!P || !PC || (tagged && !PI))
        goto fail;
    uint32_t w = 0;
    for (uint32_t c = 0; c < nc; c++) {
        const uint32_t n = ncls[c];
        if (n == 0)
            continue;
        if (!tagged) {
            /* the normalised mean of the class's crops */
            float *d = P + (size_t)w * dim;
            for (uint32_t j = first[c]; j < first[c + 1]; j++)
                for (uint32_t i = 0; i < dim; i++)
                    d[i] += u.crop_desc[(size_t)order[j] * dim + i];
            mmm_ct_normalise(d, dim);
            PC[w++] = (int32_t)c;
            continue;
        }
        /* cap[c] crops, at the centres of cap[c] equal parts of the class's route order */
        for (uint32_t t = 0; t < cap[c]; t++) {
            uint32_t k = order[first[c] + (uint32_t)(((2ull * t + 1) * n) / (2ull * cap[c]))];
            memcpy(P + (size_t)w * dim, u.crop_desc + (size_t)k * dim,
                   (size_t)dim * sizeof(float));
            PC[w] = (int32_t)c;
            PI[w++] = u.crop_image[k];
        }
    }
    if (q > 0)
        mmm_logf(o->log, o->log_user, MMM_LOG_INFO,
                 "CNN prototypes: budget maxprotos=%u caps every class at %u", o->max_protos, q);
    mmm_logf(o->log, o->log_user, MMM_LOG_INFO,
             "CNN prototypes: %u crops >= %u px from %u map frames, %u prototypes (%s), %u of "
             "%u classes covered", u.ncrop, o->min_box_px, found, w,
             tagged ? "one crop each, tagged with its map image" : "class means", cw, nc);
    *proto = P;
    *proto_class = PC;
    *proto_image = PI;
    *nproto = w;
    *classes_with_proto = cw;
    P = NULL;
    PC = NULL;
    PI = NULL;
    st = MMM_OK;
fail:
    free(P);
    free(PC);
    free(PI);
    free(first);
    free(order);
    free(cap);
    free(ncls);
    free(u.crop_image);
    free(u.crop_class);
    free(u.crop_desc);
    return st;
}

/* ---- background prototypes ------------------------------------------------------------ */

/* 1 when map image i holds no class and no image within index distance < away does */
static int ct_bg_ok(const mmm_msg_map_t *m, int32_t i, uint32_t away)
{
    const int64_t lo = (int64_t)i - (int64_t)away + 1, hi = (int64_t)i + (int64_t)away - 1;
    if (m->image_nentries[i] > 0)
        return 0;
    for (int64_t j = lo > 0 ? lo : 0; j <= hi && j < m->nimages; j++)
        if (m->image_nentries[j] > 0)
            return 0;
    return 1;
}

uint32_t mmm_ct_bg_images(const mmm_msg_map_t *m, uint32_t n, uint32_t away, int32_t *out,
                          uint32_t *eligible)
{
    if (away > (uint32_t)m->nimages) /* farther than the route is long: none qualifies */
        away = (uint32_t)m->nimages + 1;
    uint32_t ne = 0;
    for (int32_t i = 0; i < m->nimages; i++)
        ne += (uint32_t)ct_bg_ok(m, i, away);
    if (eligible)
        *eligible = ne;
    /* eligible image k (route order) is taken when it is the centre of part w of n equal
     * parts, k = floor((2w + 1) ne / 2n): strictly increasing in w when ne >= n */
    uint32_t w = 0, k = 0;
    for (int32_t i = 0; i < m->nimages && w < n; i++) {
        if (!ct_bg_ok(m, i, away))
            continue;
        if (ne <= n || k == (uint32_t)(((2ull * w + 1) * ne) / (2ull * n)))
            out[w++] = i;
        k++;
    }
    return w;
}

typedef struct ct_bg {
    mmm_cv_cnn_t *net;
    uint32_t dim;
    const int32_t *images; /* n ascending map images */
    uint32_t n;
    float *desc;           /* n * dim */
    uint8_t *done;         /* n */
} ct_bg_t;

static mmm_status_t ct_bg_fn(void *user, uint32_t image, const mmm_img_u8_t *gray)
{
    ct_bg_t *u = user;
    uint32_t lo = 0, hi = u->n; /* images are ascending */
    while (lo < hi) {
        uint32_t mid = (lo + hi) / 2;
        if (u->images[mid] < (int32_t)image)
            lo = mid + 1;
        else
            hi = mid;
    }
    if (lo == u->n || u->images[lo] != (int32_t)image)
        return MMM_OK;
    /* the whole image: with roi_context the same as the one-pass whole-image region */
    mmm_status_t st = mmm_cv_cnn_describe(u->net, gray, NULL, u->desc + (size_t)lo * u->dim,
                                          u->dim);
    if (st == MMM_OK)
        u->done[lo] = 1;
    return st;
}

mmm_status_t mmm_ct_bg_protos(const mmm_map_t *map, const char *map_log, mmm_cv_cnn_t *net,
                              const mmm_ct_opts_t *o, float **bg, int32_t **bg_image,
                              uint32_t *nbg, char *err, size_t errlen)
{
    if (!map || !map_log || !net || !o || !bg || !bg_image || !nbg) {
        ct_err(err, errlen, "CNN background prototypes: missing argument");
        return MMM_E_INVAL;
    }
    *bg = NULL;
    *bg_image = NULL;
    *nbg = 0;
    if (o->bg_protos == 0)
        return MMM_OK;
    const uint32_t dim = mmm_cv_cnn_dim(net);
    ct_bg_t u = {net, dim, NULL, 0, NULL, NULL};
    int32_t *img = malloc((size_t)o->bg_protos * sizeof *img);
    mmm_status_t st = MMM_E_NOMEM;
    if (!img)
        goto fail;
    uint32_t eligible = 0;
    u.n = mmm_ct_bg_images(&map->m, o->bg_protos, o->bg_away, img, &eligible);
    u.images = img;
    if (u.n == 0) {
        mmm_logf(o->log, o->log_user, MMM_LOG_WARN,
                 "CNN background prototypes: no map image holds no class at least %u images "
                 "from every class image (of %d): none made", o->bg_away, map->m.nimages);
        free(img);
        return MMM_OK;
    }
    u.desc = malloc((size_t)u.n * dim * sizeof(float));
    u.done = calloc(u.n, 1);
    if (!u.desc || !u.done)
        goto fail;
    uint32_t found = 0;
    st = mmm_ct_for_map_frames(map, map_log, o, ct_bg_fn, &u, &found, err, errlen);
    if (st != MMM_OK)
        goto fail;
    uint32_t w = 0; /* compact: the images found in the log, in route order */
    for (uint32_t k = 0; k < u.n; k++) {
        if (!u.done[k])
            continue;
        if (w != k)
            memmove(u.desc + (size_t)w * dim, u.desc + (size_t)k * dim, (size_t)dim * 4);
        img[w++] = img[k];
    }
    if (w < u.n)
        mmm_logf(o->log, o->log_user, MMM_LOG_WARN,
                 "CNN background prototypes: %u of the %u chosen map images are not in %s",
                 u.n - w, u.n, map_log);
    mmm_logf(o->log, o->log_user, MMM_LOG_INFO,
             "CNN background prototypes: %u whole map images (of %u that hold no class, at "
             "least %u images from every class image), evenly along the route", w, eligible,
             o->bg_away);
    free(u.done);
    if (w == 0) {
        free(u.desc);
        free(img);
        return MMM_OK;
    }
    *bg = u.desc;
    *bg_image = img;
    *nbg = w;
    return MMM_OK;
fail:
    free(u.desc);
    free(u.done);
    free(img);
    return st;
}

/* ---- cache ---------------------------------------------------------------------------- */

static int ct_map_crc(const char *map_path, uint32_t *crc)
{
    FILE *f = fopen(map_path, "rb");
    if (!f)
        return 0;
    uint8_t h[MMM_MAP_HEADER_BYTES];
    int ok = fread(h, sizeof h, 1, f) == 1;
    fclose(f);
    if (!ok)
        return 0;
    *crc = ((uint32_t)h[16] << 24) | ((uint32_t)h[17] << 16) | ((uint32_t)h[18] << 8) | h[19];
    return 1;
}

static void ct_put32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    p[2] = (uint8_t)(v >> 16);
    p[3] = (uint8_t)(v >> 24);
}

static uint32_t ct_get32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) |
           ((uint32_t)p[3] << 24);
}

static size_t ct_cache_bytes(uint32_t nimages, uint32_t dim)
{
    return 8 + 4 * CT_HEADER_WORDS + MMM_CV_CNN_LAYER_CHARS + (size_t)nimages * dim * 4 + 4;
}

static void ct_cache_header(uint8_t *b, uint32_t nimages, uint32_t dim,
                            const mmm_cv_cnn_params_t *p, int equalize, uint32_t map_crc)
{
    memcpy(b, CT_MAGIC, 8);
    const uint32_t w[CT_HEADER_WORDS] = {CT_VERSION, dim, nimages, p->input_px, p->pool,
                                         p->grid, (uint32_t)(equalize != 0), map_crc};
    for (uint32_t k = 0; k < CT_HEADER_WORDS; k++)
        ct_put32(b + 8 + 4 * k, w[k]);
    memset(b + 8 + 4 * CT_HEADER_WORDS, 0, MMM_CV_CNN_LAYER_CHARS);
    snprintf((char *)b + 8 + 4 * CT_HEADER_WORDS, MMM_CV_CNN_LAYER_CHARS, "%s", p->layer);
}

/* 1 when path holds a valid cache for exactly these settings; desc filled */
static int ct_cache_read(const char *path, uint32_t nimages, uint32_t dim,
                         const mmm_cv_cnn_params_t *p, int equalize, uint32_t map_crc,
                         float *desc)
{
    size_t n = ct_cache_bytes(nimages, dim);
    uint8_t *b = malloc(n + 1);
    FILE *f = fopen(path, "rb");
    int ok = 0;
    if (b && f && fread(b, 1, n + 1, f) == n) {
        const size_t hb = 8 + 4 * CT_HEADER_WORDS + MMM_CV_CNN_LAYER_CHARS;
        uint8_t want[8 + 4 * CT_HEADER_WORDS + MMM_CV_CNN_LAYER_CHARS];
        ct_cache_header(want, nimages, dim, p, equalize, map_crc);
        if (memcmp(b, want, hb) == 0 && mmm_crc32(0, b, n - 4) == ct_get32(b + n - 4)) {
            for (size_t k = 0; k < (size_t)nimages * dim; k++) {
                uint32_t u = ct_get32(b + hb + 4 * k);
                memcpy(&desc[k], &u, 4);
            }
            ok = 1;
        }
    }
    if (f)
        fclose(f);
    free(b);
    return ok;
}

static mmm_status_t ct_cache_write(const char *path, uint32_t nimages, uint32_t dim,
                                   const mmm_cv_cnn_params_t *p, int equalize, uint32_t map_crc,
                                   const float *desc)
{
    size_t n = ct_cache_bytes(nimages, dim);
    const size_t hb = 8 + 4 * CT_HEADER_WORDS + MMM_CV_CNN_LAYER_CHARS;
    uint8_t *b = malloc(n);
    if (!b)
        return MMM_E_NOMEM;
    ct_cache_header(b, nimages, dim, p, equalize, map_crc);
    for (size_t k = 0; k < (size_t)nimages * dim; k++) {
        uint32_t u;
        memcpy(&u, &desc[k], 4);
        ct_put32(b + hb + 4 * k, u);
    }
    ct_put32(b + n - 4, mmm_crc32(0, b, n - 4));
    char tmp[4200];
    if (strlen(path) + 32 > sizeof tmp) {
        free(b);
        return MMM_E_IO;
    }
    snprintf(tmp, sizeof tmp, "%.4000s.tmp.%ld", path, (long)getpid());
    FILE *f = fopen(tmp, "wb");
    int ok = f && fwrite(b, 1, n, f) == n;
    if (f)
        ok = (fclose(f) == 0) && ok;
    free(b);
    if (!ok || rename(tmp, path) != 0) {
        remove(tmp);
        return MMM_E_IO;
    }
    return MMM_OK;
}

/* ---- create ----------------------------------------------------------------------------- */

mmm_status_t mmm_ct_create(const char *vpc_name, const mmm_map_t *map, const char *map_path,
                           const char *map_log, const mmm_ct_opts_t *o, mmm_ct_t **out,
                           char *err, size_t errlen)
{
    if (!mmm_ct_is_cnn(vpc_name) || !map || !o || !out) {
        ct_err(err, errlen, "not a CNN classifier: %s", vpc_name ? vpc_name : "(null)");
        return MMM_E_INVAL;
    }
    double t0 = ct_now_ms();
    *out = NULL;
    if (err && errlen)
        err[0] = '\0';
    mmm_ct_t *ct = calloc(1, sizeof *ct);
    if (!ct) {
        ct_err(err, errlen, "out of memory");
        return MMM_E_NOMEM;
    }
    char cfgp[600], wp[600];
    snprintf(cfgp, sizeof cfgp, "%s/yolov3-tiny.cfg", o->model_dir);
    snprintf(wp, sizeof wp, "%s/yolov3-tiny.weights", o->model_dir);
    /* mmm-cnn on the map's prototypes: live crops must be described as the prototypes were
     * (the map records their descriptor); another input size, say, gives vectors of the same
     * length that do not compare */
    mmm_cv_cnn_params_t net = o->net;
    const mmm_msg_map_t *mm = &map->m;
    if (!strcmp(vpc_name, "mmm-cnn") && o->map_protos && mm->nproto > 0 && mm->cnn_layer &&
        mm->cnn_layer[0]) {
        snprintf(net.layer, sizeof net.layer, "%s", mm->cnn_layer);
        net.input_px = (uint32_t)mm->cnn_input_px;
        net.pool = (uint32_t)(mm->cnn_pool & ~MMM_MAP_CNN_POOL_CONTEXT);
        net.roi_context = (mm->cnn_pool & MMM_MAP_CNN_POOL_CONTEXT) ? 1u : 0u;
        net.grid = (uint32_t)mm->cnn_grid;
        if (strcmp(net.layer, o->net.layer) || net.input_px != o->net.input_px ||
            net.pool != o->net.pool || net.grid != o->net.grid ||
            net.roi_context != o->net.roi_context)
            mmm_logf(o->log, o->log_user, MMM_LOG_INFO,
                     "CNN: describing live crops as the map's prototypes were (layer %s, input "
                     "%u, pool %s, grid %u, context %u), not as asked (%s, %u, %s, %u, %u)",
                     net.layer, net.input_px, net.pool == MMM_CV_CNN_POOL_SUM ? "sum" : "max",
                     net.grid, net.roi_context, o->net.layer, o->net.input_px,
                     o->net.pool == MMM_CV_CNN_POOL_SUM ? "sum" : "max", o->net.grid,
                     o->net.roi_context);
    }
    mmm_status_t st = mmm_cv_cnn_create(cfgp, wp, &net, &ct->net);
    if (st != MMM_OK) {
        if (st == MMM_E_IO)
            ct_err(err, errlen, "%s, %s: model file missing or unreadable (run tools/setup.sh "
                   "or set model=DIR)", cfgp, wp);
        else if (st == MMM_E_DECODE)
            ct_err(err, errlen, "%s, %s: OpenCV refused the model (corrupt cfg or weights)",
                   cfgp, wp);
        else if (st == MMM_E_INVAL)
            ct_err(err, errlen, "CNN layer '%s' (input %u, grid %u): unknown layer or not a "
                   "feature map of at least the grid size", net.layer, net.input_px,
                   net.grid);
        else
            ct_err(err, errlen, "CNN network: %s", mmm_status_str(st));
        goto fail;
    }
    const uint32_t dim = mmm_cv_cnn_dim(ct->net), ni = (uint32_t)map->m.nimages;
    ct->extra = mmm_vpc_cnn_extra_default();
    ct->extra.net = ct->net;
    ct->extra.dim = dim;
    ct->extra.temperature = o->temperature;
    ct->extra.crop_grid = o->crop_grid;
    ct->extra.one_pass = o->one_pass || net.roi_context;
    ct->extra.class_sim = o->class_sim;
    ct->extra.none = o->none;
    ct->extra.center = o->center;
    ct->extra.spread = o->spread;
    if (!strcmp(vpc_name, "cnn")) {
        char cpath[4200];
        uint32_t crc = 0;
        int have_crc = map_path && ct_map_crc(map_path, &crc);
        snprintf(cpath, sizeof cpath, "%.4100s.cnn", map_path ? map_path : "");
        ct->image_desc = calloc((size_t)ni * dim, sizeof(float));
        st = MMM_E_NOMEM;
        if (!ct->image_desc)
            goto fail;
        if (o->use_cache && have_crc &&
            ct_cache_read(cpath, ni, dim, &o->net, o->equalize, crc, ct->image_desc)) {
            ct->from_cache = 1;
            ct->images_found = ni;
            mmm_logf(o->log, o->log_user, MMM_LOG_INFO, "CNN: map image descriptors from %s",
                     cpath);
        } else {
            if (!map_log) {
                ct_err(err, errlen, "classifier cnn needs the map run's log (--map-log) or a "
                       "valid %s", cpath);
                st = MMM_E_INVAL;
                goto fail;
            }
            free(ct->image_desc);
            ct->image_desc = NULL;
            st = mmm_ct_image_desc(map, map_log, ct->net, o, &ct->image_desc, &ct->images_found,
                                   err, errlen);
            if (st != MMM_OK)
                goto fail;
            if (ct->images_found < ni)
                mmm_logf(o->log, o->log_user, MMM_LOG_WARN,
                         "CNN: only %u of %u map images found in %s (the rest score 0)",
                         ct->images_found, ni, map_log);
            if (o->use_cache && have_crc) {
                if (ct_cache_write(cpath, ni, dim, &o->net, o->equalize, crc, ct->image_desc) ==
                    MMM_OK)
                    mmm_logf(o->log, o->log_user, MMM_LOG_INFO, "CNN: cached %s", cpath);
                else
                    mmm_logf(o->log, o->log_user, MMM_LOG_WARN, "CNN: cannot write cache %s",
                             cpath);
            }
        }
        ct->extra.image_desc = ct->image_desc;
        ct->extra.nimages = ni;
    } else {
        int fits = o->map_protos && map->m.nproto > 0 && map->m.proto_dim == (int32_t)dim;
        if (fits) {
            uint8_t *has = calloc((size_t)map->m.nclasses + 1, 1);
            if (has) {
                for (int32_t p = 0; p < map->m.nproto; p++)
                    if (map->m.proto_class[p] >= 0 && map->m.proto_class[p] < map->m.nclasses &&
                        !has[map->m.proto_class[p]]) {
                        has[map->m.proto_class[p]] = 1;
                        ct->classes_with_proto++;
                    }
                free(has);
            }
            ct->nproto = (uint32_t)map->m.nproto;
            mmm_logf(o->log, o->log_user, MMM_LOG_INFO,
                     "CNN: %d prototypes (dim %d) from the map file, %s", map->m.nproto,
                     map->m.proto_dim, map->m.nproto_image == map->m.nproto
                                           ? "each tagged with its map image"
                                           : "without map images (spread evenly)");
        } else {
            if (map->m.nproto > 0)
                mmm_logf(o->log, o->log_user, MMM_LOG_WARN,
                         "CNN: the map's %d prototypes have dim %d, the descriptor %u: "
                         "recomputing them", map->m.nproto, map->m.proto_dim, dim);
            if (!map_log) {
                ct_err(err, errlen, "classifier mmm-cnn needs prototypes in the map "
                       "(mmm-cnnproto) or the map run's log (--map-log)");
                st = MMM_E_INVAL;
                goto fail;
            }
            st = mmm_ct_protos(map, map_log, ct->net, o, &ct->proto, &ct->proto_class,
                               &ct->proto_image, &ct->nproto, &ct->classes_with_proto, err,
                               errlen);
            if (st != MMM_OK)
                goto fail;
            ct->extra.proto = ct->proto;
            ct->extra.proto_class = ct->proto_class;
            ct->extra.proto_image = ct->proto_image;
            ct->extra.nproto = ct->nproto;
            if (o->bg_protos > 0) {
                int32_t *bg_image = NULL;
                st = mmm_ct_bg_protos(map, map_log, ct->net, o, &ct->bg_proto, &bg_image,
                                      &ct->nbg_proto, err, errlen);
                free(bg_image);
                if (st != MMM_OK)
                    goto fail;
                ct->extra.bg_proto = ct->bg_proto;
                ct->extra.nbg_proto = ct->nbg_proto;
            }
        }
    }
    ct->ms_prepare = ct_now_ms() - t0;
    *out = ct;
    return MMM_OK;
fail:
    mmm_ct_destroy(ct);
    if (err && errlen && !err[0]) /* no reason given on the way: at least the status */
        ct_err(err, errlen, "classifier %s: %s", vpc_name, mmm_status_str(st));
    return st;
}

const mmm_vpc_cnn_extra_t *mmm_ct_extra(const mmm_ct_t *ct) { return ct ? &ct->extra : NULL; }

void mmm_ct_destroy(mmm_ct_t *ct)
{
    if (!ct)
        return;
    mmm_cv_cnn_destroy(ct->net);
    free(ct->image_desc);
    free(ct->proto);
    free(ct->proto_class);
    free(ct->proto_image);
    free(ct->bg_proto);
    free(ct);
}
