/* mmm_localizer.c - the on-robot localizer (see mmm_localizer.h). */
#include "mmm_localizer.h"

#include <assert.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "mmm_cv_img.h"
#include "mmm_cv_orb.h"

mmm_localizer_config_t mmm_localizer_config_default(void)
{
    mmm_localizer_config_t c;
    memset(&c, 0, sizeof c);
    c.max_width_px = 1920;
    c.max_height_px = 1080;
    c.work_width_px = 0;
    c.orb_max_features = 1000;
    c.orb_fast_threshold = 20;
    c.vpc = mmm_vpc_find("mmm-bow");
    c.vpc_cfg = mmm_vpc_config_default();
    c.hyp_spacing_m = MMM_MCL_DEFAULT_SPACING_M;
    c.top_k = 200;
    c.nms_m = 0;
    return c;
}

static double loc_now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

static mmm_mcl_config_t loc_mcl_cfg(const mmm_localizer_config_t *cfg, const mmm_map_t *map)
{
    mmm_mcl_config_t m;
    m.route_length_m = map->m.route_length_m;
    m.spacing_m = cfg->hyp_spacing_m;
    /* the route must reach the last map image */
    for (int32_t i = 0; i < map->m.nimages; i++)
        if (isfinite(map->m.image_s_m[i]) && map->m.image_s_m[i] > m.route_length_m)
            m.route_length_m = map->m.image_s_m[i];
    return m;
}

mmm_cv_orbpre_params_t mmm_localizer_orbpre_params(const mmm_map_t *map, uint32_t max_features,
                                                   int fast_threshold)
{
    const mmm_msg_map_t *m = &map->m;
    return mmm_cv_orbpre_params_make(max_features, fast_threshold, m->orb_pre_mode,
                                     m->orb_clahe_clip, (uint32_t)m->orb_clahe_tiles,
                                     m->orb_gamma, (uint32_t)m->orb_grid_width_px,
                                     (uint32_t)m->orb_grid_step_px);
}

const char *mmm_localizer_orbpre_describe(const mmm_map_t *map, char *buf, size_t len)
{
    mmm_cv_orbpre_params_t p = mmm_localizer_orbpre_params(map, 1, 20);
    char grid[32] = "off (FAST)";
    if (p.grid_width)
        snprintf(grid, sizeof grid, "%u/%u", p.grid_width, p.grid_step);
    snprintf(buf, len, "pre %s clip %g tiles %u gamma %g grid %s",
             mmm_cv_orbpre_mode_name(p.mode), p.clahe_clip, p.clahe_tiles, p.gamma, grid);
    return buf;
}

static int loc_cfg_ok(const mmm_localizer_config_t *c, const mmm_map_t *map)
{
    if (!c || !map || !c->vpc || c->max_width_px == 0 || c->max_height_px == 0 ||
        c->max_width_px > 16384 || c->max_height_px > 16384 || c->orb_max_features == 0 ||
        c->orb_fast_threshold <= 0 || c->orb_fast_threshold > 255 ||
        c->top_k == 0 || !(c->nms_m >= 0) ||
        c->work_width_px > 2 * c->max_width_px || map->m.nimages <= 0 ||
        c->vpc_cfg.max_query_desc < c->orb_max_features)
        return 0;
    return 1;
}

static size_t loc_work_cap(const mmm_localizer_config_t *c)
{
    if (c->work_width_px == 0)
        return 0;
    /* resized frames up to 2 * max_height_px rows fit; taller ones are rejected (oversize) */
    return (size_t)c->work_width_px * (size_t)(2 * c->max_height_px);
}

size_t mmm_localizer_mem_size(const mmm_localizer_config_t *cfg, const mmm_map_t *map)
{
    if (!loc_cfg_ok(cfg, map))
        return 0;
    mmm_mcl_config_t mc = loc_mcl_cfg(cfg, map);
    size_t mcl = mmm_mcl_mem_size(&mc);
    size_t vpc = mmm_vpc_mem_size(cfg->vpc, map, &cfg->vpc_cfg);
    if (mcl == 0 || vpc == 0)
        return 0;
    size_t ni = (size_t)map->m.nimages, nh = mmm_mcl_count(&mc);
    return MMM_ARENA_ALIGN + mmm_arena_need(mcl) + mmm_arena_need(vpc) +
           mmm_arena_need((size_t)cfg->max_width_px * cfg->max_height_px) +
           mmm_arena_need(loc_work_cap(cfg)) +
           mmm_arena_need((size_t)cfg->orb_max_features * MMM_VPC_DESC_BYTES) +
           mmm_arena_need((size_t)cfg->orb_max_features * 2 * sizeof(float)) +
           mmm_arena_need(ni * sizeof(float)) + mmm_arena_need(nh * sizeof(float)) +
           mmm_arena_need(ni * sizeof(uint32_t)) + mmm_arena_need((size_t)cfg->top_k * 4);
}

mmm_status_t mmm_localizer_init(mmm_localizer_t *loc, const mmm_localizer_config_t *cfg,
                                const mmm_map_t *map, void *mem, size_t len)
{
    if (!loc || !cfg || !map || !mem)
        return MMM_E_INVAL;
    memset(loc, 0, sizeof *loc);
    size_t need = mmm_localizer_mem_size(cfg, map);
    if (need == 0) {
        mmm_logf(cfg->log, cfg->log_user, MMM_LOG_ERROR,
                 "localizer: invalid config, or classifier '%s' cannot serve this map "
                 "(%d images, %d classes, %d descriptors%s)",
                 cfg->vpc ? cfg->vpc->name : "(none)", map->m.nimages, map->m.nclasses,
                 map->m.ndesc,
                 (cfg->vpc && strcmp(cfg->vpc->name, "bow") == 0)
                     ? "; bow needs a vocabulary built for this map" : "");
        return MMM_E_INVAL;
    }
    if (len < need)
        return MMM_E_NOMEM;
    mmm_arena_t a;
    if (mmm_arena_init(&a, mem, len) != MMM_OK)
        return MMM_E_INVAL;
    loc->cfg = *cfg;
    loc->map = map;
    mmm_mcl_config_t mc = loc_mcl_cfg(cfg, map);
    size_t mcl_n = mmm_mcl_mem_size(&mc), vpc_n = mmm_vpc_mem_size(cfg->vpc, map, &cfg->vpc_cfg);
    void *mcl_mem = mmm_arena_alloc(&a, mcl_n), *vpc_mem = mmm_arena_alloc(&a, vpc_n);
    loc->gray = mmm_arena_alloc(&a, (size_t)cfg->max_width_px * cfg->max_height_px);
    loc->work_cap = loc_work_cap(cfg);
    loc->work = loc->work_cap ? mmm_arena_alloc(&a, loc->work_cap) : NULL;
    loc->desc = mmm_arena_alloc(&a, (size_t)cfg->orb_max_features * MMM_VPC_DESC_BYTES);
    loc->xy = mmm_arena_alloc(&a, (size_t)cfg->orb_max_features * 2 * sizeof(float));
    size_t ni = (size_t)map->m.nimages, nh = mmm_mcl_count(&mc);
    loc->image_scores = mmm_arena_alloc(&a, ni * sizeof(float));
    loc->hyp_scores = mmm_arena_alloc(&a, nh * sizeof(float));
    loc->image_hyp = mmm_arena_alloc(&a, ni * sizeof(uint32_t));
    loc->rank_idx = mmm_arena_alloc(&a, (size_t)cfg->top_k * 4);
    if (!mcl_mem || !vpc_mem || !loc->gray || (loc->work_cap && !loc->work) || !loc->desc ||
        !loc->image_scores || !loc->hyp_scores || !loc->image_hyp || !loc->rank_idx)
        return MMM_E_NOMEM;
    mmm_status_t st = mmm_mcl_init(&loc->mcl, &mc, mcl_mem, mcl_n);
    if (st != MMM_OK)
        return st;
    st = mmm_vpc_init(&loc->vpc, cfg->vpc, map, &cfg->vpc_cfg, vpc_mem, vpc_n);
    if (st != MMM_OK)
        return st;
    for (size_t i = 0; i < ni; i++)
        loc->image_hyp[i] = mmm_mcl_index_of(&loc->mcl, map->m.image_s_m[i]);
    mmm_cv_orbpre_t *orb = NULL;
    mmm_cv_orbpre_params_t op =
        mmm_localizer_orbpre_params(map, cfg->orb_max_features, cfg->orb_fast_threshold);
    st = mmm_cv_orbpre_create(&op, &orb);
    if (st != MMM_OK) {
        mmm_logf(cfg->log, cfg->log_user, MMM_LOG_ERROR, "localizer: ORB extractor: %s",
                 mmm_status_str(st));
        return st;
    }
    loc->orb = orb;
    return MMM_OK;
}

void mmm_localizer_fini(mmm_localizer_t *loc)
{
    if (!loc)
        return;
    mmm_cv_orbpre_destroy((mmm_cv_orbpre_t *)loc->orb);
    mmm_vpc_fini(&loc->vpc);
    mmm_mcl_fini(&loc->mcl);
    memset(loc, 0, sizeof *loc);
}

void mmm_localizer_reset(mmm_localizer_t *loc)
{
    assert(loc && loc->orb);
    mmm_mcl_reset(&loc->mcl);
    loc->have_pose = 0;
}

mmm_status_t mmm_localizer_pose(mmm_localizer_t *loc, const mmm_msg_pose_t *pose)
{
    assert(loc && loc->orb);
    if (!pose)
        return MMM_E_INVAL;
    loc->stats.poses_in++;
    /* only s_m moves the MCL, but a pose with any NaN/inf field is corrupt: ignored whole,
     * counted (as the mapper's intake does) */
    if (!isfinite(pose->s_m) || !isfinite(pose->x_m) || !isfinite(pose->y_m) ||
        !isfinite(pose->yaw_rad)) {
        loc->stats.poses_bad++;
        return MMM_E_INVAL;
    }
    if (loc->have_pose) {
        mmm_status_t st = mmm_mcl_move(&loc->mcl, pose->s_m - loc->last_s_m);
        if (st != MMM_OK) {
            loc->stats.poses_bad++;
            return st;
        }
    }
    loc->have_pose = 1;
    loc->last_s_m = pose->s_m;
    return MMM_OK;
}

/* decode the frame into a gray view (zero copy for GRAY) */
static mmm_status_t loc_gray(mmm_localizer_t *loc, const mmm_camview_t *cam, mmm_img_u8_t *out)
{
    const mmm_localizer_config_t *c = &loc->cfg;
    size_t cap = (size_t)c->max_width_px * c->max_height_px;
    if (cam->pixelformat == MMM_PIXFMT_MJPEG || cam->pixelformat == MMM_PIXFMT_PNG) {
        uint32_t w = 0, h = 0;
        if (mmm_cv_probe(cam->data, (size_t)cam->size, &w, &h) != MMM_OK)
            return MMM_E_DECODE;
        if (w > c->max_width_px || h > c->max_height_px)
            return MMM_E_FULL;
        mmm_img_u8_mut_t dst = {0, 0, 0, 1, loc->gray};
        mmm_status_t st = mmm_cv_decode(cam->data, (size_t)cam->size, &dst, cap);
        if (st != MMM_OK)
            return st == MMM_E_FULL ? MMM_E_FULL : (st == MMM_E_BACKEND ? st : MMM_E_DECODE);
        *out = (mmm_img_u8_t){dst.width, dst.height, dst.stride, 1, loc->gray};
        return MMM_OK;
    }
    uint32_t ch = mmm_pixfmt_channels(cam->pixelformat);
    if (ch == 0 || cam->pixelformat == MMM_PIXFMT_BE_GRAY16)
        return MMM_E_DECODE;
    if (cam->width <= 0 || cam->height <= 0)
        return MMM_E_DECODE;
    if ((uint32_t)cam->width > c->max_width_px || (uint32_t)cam->height > c->max_height_px)
        return MMM_E_FULL;
    mmm_img_u8_t src = {(uint32_t)cam->width, (uint32_t)cam->height, (uint32_t)cam->row_stride,
                        ch, cam->data};
    if (ch == 1) {
        *out = src;
        return MMM_OK;
    }
    mmm_img_u8_mut_t dst = {src.width, src.height, src.width, 1, loc->gray};
    mmm_status_t st = mmm_cv_convert(&src, cam->pixelformat, &dst);
    if (st != MMM_OK)
        return st == MMM_E_BACKEND ? st : MMM_E_DECODE;
    *out = (mmm_img_u8_t){dst.width, dst.height, dst.stride, 1, loc->gray};
    return MMM_OK;
}

mmm_status_t mmm_localizer_score(mmm_localizer_t *loc, const mmm_camview_t *cam,
                                 const float **out_scores)
{
    assert(loc && loc->orb);
    if (!cam)
        return MMM_E_INVAL;
    loc->stats.frames_in++;
    double t0 = loc_now_ms();
    mmm_img_u8_t img;
    mmm_status_t st = loc_gray(loc, cam, &img);
    if (st != MMM_OK) {
        if (st == MMM_E_FULL)
            loc->stats.frames_oversize++;
        else
            loc->stats.frames_bad++;
        return st;
    }
    if (loc->work) {
        uint32_t ww = loc->cfg.work_width_px;
        uint64_t wh = ((uint64_t)img.height * ww + img.width / 2) / img.width;
        if (wh == 0)
            wh = 1;
        if ((uint64_t)ww * wh > loc->work_cap) {
            loc->stats.frames_oversize++;
            return MMM_E_FULL;
        }
        if (ww != img.width) {
            mmm_img_u8_mut_t dst = {ww, (uint32_t)wh, ww, 1, loc->work};
            st = mmm_cv_resize(&img, &dst);
            if (st != MMM_OK) {
                loc->stats.frames_bad++;
                return st;
            }
            img = (mmm_img_u8_t){dst.width, dst.height, dst.stride, 1, loc->work};
        }
    }
    if (loc->cfg.equalize) {
        /* into our own buffer: the gray buffer unless the image already is the work buffer */
        uint8_t *dst = (img.data == loc->work) ? loc->work : loc->gray;
        mmm_localizer_equalize(&img, dst, img.width);
        img = (mmm_img_u8_t){img.width, img.height, img.width, 1, dst};
    }
    double t1 = loc_now_ms();
    uint32_t n = 0;
    if (loc->cfg.vpc->needs_orb) {
        /* keypoints only where a classifier reads them (the geometric check) */
        const int want_xy = loc->cfg.vpc_cfg.geo_box_scale > 0;
        st = mmm_cv_orbpre_compute((mmm_cv_orbpre_t *)loc->orb, &img, NULL, loc->desc,
                                   want_xy ? loc->xy : NULL, loc->cfg.orb_max_features, &n);
        if (st != MMM_OK) {
            loc->stats.frames_bad++;
            return st;
        }
        /* keypoints into the map images' pixel frame (class boxes are measured there) */
        float sx = img.width ? (float)loc->map->m.image_width_px / (float)img.width : 1.0f;
        float sy = img.height ? (float)loc->map->m.image_height_px / (float)img.height : 1.0f;
        for (uint32_t k = 0; want_xy && k < n; k++) {
            loc->xy[2 * k] *= sx;
            loc->xy[2 * k + 1] *= sy;
        }
    }
    double t2 = loc_now_ms();
    mmm_vpc_query_t q = {img, loc->desc, n, loc->cfg.vpc_cfg.geo_box_scale > 0 ? loc->xy : NULL};
    st = mmm_vpc_score(&loc->vpc, &q, loc->image_scores);
    if (st != MMM_OK) {
        loc->stats.frames_bad++;
        return st;
    }
    uint32_t nh = mmm_mcl_size(&loc->mcl);
    memset(loc->hyp_scores, 0, (size_t)nh * sizeof(float));
    for (int32_t i = 0; i < loc->map->m.nimages; i++) {
        float v = loc->image_scores[i];
        uint32_t p = loc->image_hyp[i];
        if (isfinite(v) && v > loc->hyp_scores[p])
            loc->hyp_scores[p] = v;
    }
    double t3 = loc_now_ms();
    loc->stats.frames_processed++;
    loc->stats.orb_last = n;
    loc->stats.ms_decode = t1 - t0;
    loc->stats.ms_orb = t2 - t1;
    loc->stats.ms_vpc = t3 - t2;
    if (out_scores)
        *out_scores = loc->hyp_scores;
    return MMM_OK;
}

mmm_status_t mmm_localizer_step(mmm_localizer_t *loc, const mmm_camview_t *cam)
{
    mmm_status_t st = mmm_localizer_score(loc, cam, NULL);
    if (st != MMM_OK)
        return st;
    double t0 = loc_now_ms();
    st = mmm_mcl_perceive(&loc->mcl, loc->hyp_scores, NULL);
    loc->stats.ms_mcl = loc_now_ms() - t0;
    return st;
}

mmm_status_t mmm_localizer_ranked(mmm_localizer_t *loc, mmm_msg_hypothesis_t *out, uint32_t cap,
                                  uint32_t *out_n)
{
    assert(loc && loc->orb);
    if (!out_n || (cap > 0 && !out))
        return MMM_E_INVAL;
    if (cap > loc->cfg.top_k)
        cap = loc->cfg.top_k;
    mmm_status_t st =
        mmm_mcl_ranked(&loc->mcl, loc->cfg.nms_m, loc->rank_idx, NULL, NULL, cap, out_n);
    if (st != MMM_OK)
        return st;
    const double *L = mmm_mcl_likelihood(&loc->mcl);
    for (uint32_t k = 0; k < *out_n; k++) {
        out[k].s_m = mmm_mcl_position_m(&loc->mcl, loc->rank_idx[k]);
        out[k].score = L[loc->rank_idx[k]];
    }
    return MMM_OK;
}

void mmm_localizer_equalize(const mmm_img_u8_t *src, uint8_t *dst, uint32_t dst_stride)
{
    uint32_t hist[256] = {0};
    for (uint32_t y = 0; y < src->height; y++) {
        const uint8_t *r = src->data + (size_t)y * src->stride;
        for (uint32_t x = 0; x < src->width; x++)
            hist[r[x]]++;
    }
    uint64_t total = (uint64_t)src->width * src->height, cdf = 0, cmin = 0;
    for (int v = 0; v < 256; v++)
        if (hist[v]) {
            cmin = hist[v];
            break;
        }
    uint8_t lut[256];
    for (int v = 0; v < 256; v++) {
        cdf += hist[v];
        double d = (total > cmin) ? (double)(cdf - (cdf >= cmin ? cmin : cdf)) * 255.0 /
                                        (double)(total - cmin)
                                  : (double)v;
        lut[v] = (uint8_t)(d < 0 ? 0 : d > 255 ? 255 : d + 0.5);
    }
    /* row by row; safe in place when dst == src->data with equal strides */
    for (uint32_t y = 0; y < src->height; y++) {
        const uint8_t *r = src->data + (size_t)y * src->stride;
        uint8_t *o = dst + (size_t)y * dst_stride;
        for (uint32_t x = 0; x < src->width; x++)
            o[x] = lut[r[x]];
    }
}

const mmm_localizer_stats_t *mmm_localizer_stats(const mmm_localizer_t *loc) { return &loc->stats; }

const mmm_mcl_t *mmm_localizer_mcl(const mmm_localizer_t *loc) { return &loc->mcl; }

const float *mmm_localizer_image_scores(const mmm_localizer_t *loc)
{
    return loc->image_scores;
}

const mmm_vpc_t *mmm_localizer_vpc(const mmm_localizer_t *loc) { return &loc->vpc; }
