/* mmm_synth.c - synthetic multi-season route world (see mmm_synth.h). */
#include "mmm_synth_internal.h"

#include <lcm/eventlog.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mmm_arena.h"
#include "mmm_cv_render.h"
#include "mmm_msg_boxes_t.h"
#include "mmm_msg_image_t.h"
#include "mmm_msg_pose_t.h"
#include "mmm_rng.h"

/* ---- fixed sizes ----------------------------------------------------------------------- */
#define SYN_SEG_LEN_M 20.0          /* world segment length along the route */
#define SYN_SEG_RING 8u             /* live segments (ring slots) */
#define SYN_MAX_OBJ 48u             /* objects per segment */
#define SYN_SEG_TEX_BYTES (3u << 20) /* texture arena per segment (measured peak ~1.9 MB) */
#define SYN_ROUTE_RING 32u          /* live route pieces */
#define SYN_NEAR_M 0.3              /* near clipping depth */
#define SYN_GROUND_LOG2 9           /* ground tile 512 x 512 */
#define SYN_GROUND_TILE_M 6.0       /* ground tile size, m */
#define SYN_GROUND_FAR_M 200.0      /* ground beyond this is haze */
#define SYN_NOISE_PAD 65536u        /* extra noise table bytes (random frame offset) */
#define SYN_MAX_DRAW (SYN_SEG_RING * SYN_MAX_OBJ)
#define SYN_TEX_MAX_W 512u
#define SYN_TEX_MAX_H 512u
#define SYN_ROUTE_BACK_M 60.0       /* route kept behind the camera */
#define SYN_PI 3.14159265358979323846

enum { SYN_TAG_ROUTE = 0x52, SYN_TAG_SEG = 0x53, SYN_TAG_TEX = 0x54, SYN_TAG_SEASON = 0x55,
       SYN_TAG_GROUND = 0x47, SYN_TAG_NOISE = 0x4e, SYN_TAG_FRAME = 0x46, SYN_TAG_ODOM = 0x4f };

enum { SYN_EMIS_NONE = 0, SYN_EMIS_WINDOW = 1, SYN_EMIS_LAMP = 2, SYN_EMIS_NEON = 3 };

typedef struct syn_piece {
    double s0, len;          /* route distance at start, length, m */
    double x0, y0, yaw0;     /* start pose */
    double curv;             /* 0 = straight, else signed 1/R */
} syn_piece_t;

typedef struct syn_obj {
    uint32_t id;
    uint8_t kind, billboard, present, pad;
    double x, y;             /* ground point under the plane's centre, m */
    double dir;              /* texture +u direction (fixed planes), rad */
    double road_yaw;         /* route heading at the object, rad */
    double w, h, z0;         /* plane size and bottom height, m */
    uint32_t tw, th;         /* texture size, px */
    uint32_t cu0, cv0, cu1, cv1; /* content rectangle, texture px [cu0,cu1) x [cv0,cv1) */
    uint8_t *tex;            /* BGR, stride tw * 3 */
    uint8_t *mask;           /* NULL or tw x th */
} syn_obj_t;

typedef struct syn_seg {
    int64_t k;               /* segment index, -1 = empty */
    uint32_t nobj;
    syn_obj_t obj[SYN_MAX_OBJ];
    mmm_arena_t arena;
    uint8_t *mem;
} syn_seg_t;

typedef struct syn_draw {
    syn_obj_t *o;
    double dist;             /* horizontal distance camera -> centre */
    double X0, Z0, X1, Z1;   /* camera-frame ends of the clipped content segment */
    double u0, u1;           /* image column interval */
    float quad[8];           /* content quad in the image */
    float bbox[4];           /* x0 y0 x1 y1 clipped to the image */
    double area;             /* quad area inside the image, px^2 */
    int32_t roi[4];
    double H[9];
    uint32_t c0, c1;         /* texture columns used */
    uint32_t visible;        /* pixels of the id map won */
    uint32_t order;          /* draw position */
    uint8_t done;
} syn_draw_t;

typedef struct syn_season {
    uint8_t lut[3][256];     /* texture grading, per channel B G R */
    uint8_t sky_top[3], sky_horizon[3];
    double noise_sd;         /* sensor noise, grey levels */
    double blur_sd;          /* px, 0 = none */
    int night;
} syn_season_t;

struct mmm_synth {
    mmm_synth_config_t cfg;
    uint32_t W, H;
    uint32_t frame_index;
    /* route */
    syn_piece_t piece[SYN_ROUTE_RING];
    uint64_t piece_lo, piece_hi;
    /* world */
    syn_seg_t seg[SYN_SEG_RING];
    int64_t seg_lo, seg_hi;
    uint64_t dropped_objects;
    /* appearance */
    syn_season_t season;
    uint8_t *ground[SYN_GROUND_LOG2 + 1]; /* mip chain, level l is (512 >> l)^2 BGR */
    uint8_t *sky_rows;       /* H x 3 */
    float *col_xn;           /* W: (u - cx) / fx */
    uint16_t *col_lat;       /* W: night lateral headlight factor, 0..256 */
    int8_t *noise;           /* W*H*3 + pad */
    uint8_t *emis;           /* texture emissive scratch */
    /* frame */
    uint8_t *frame;          /* W*H*3 */
    uint16_t *idmap;         /* W*H */
    syn_draw_t draw[SYN_MAX_DRAW];
    uint32_t ndraw;
    uint32_t order_idx[SYN_MAX_DRAW];
    uint8_t *before;         /* SYN_MAX_DRAW^2 "must draw before" flags */
    mmm_cv_synth_t *cv;
    /* odometry */
    mmm_synth_pose_t odom, prev_gt;
    mmm_rng_t odom_rng;
    mmm_synth_pose_t cam;
};

/* ---- small helpers ------------------------------------------------------------------- */

static uint64_t syn_mix(uint64_t z)
{
    z += 0x9e3779b97f4a7c15ull;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

static void syn_rng(mmm_rng_t *r, uint64_t seed, uint64_t tag, uint64_t idx)
{
    mmm_rng_seed(r, syn_mix(seed ^ syn_mix(tag * 0x100000001b3ull ^ syn_mix(idx))));
}

static double syn_uni(mmm_rng_t *r, double a, double b)
{
    return a + (b - a) * mmm_rng_unit(r);
}

static int syn_int(mmm_rng_t *r, int a, int b) /* [a, b] */
{
    return a + (int)mmm_rng_below(r, (uint32_t)(b - a + 1));
}

static uint8_t syn_clamp8(double v)
{
    return v <= 0.0 ? 0 : v >= 255.0 ? 255 : (uint8_t)(v + 0.5);
}

static double syn_wrap_pi(double a)
{
    while (a > SYN_PI)
        a -= 2.0 * SYN_PI;
    while (a < -SYN_PI)
        a += 2.0 * SYN_PI;
    return a;
}

const char *mmm_synth_season_name(uint32_t season)
{
    static const char *const names[MMM_SYNTH_SEASONS] = {"reference", "overcast", "autumn",
                                                         "night"};
    return season < MMM_SYNTH_SEASONS ? names[season] : "unknown";
}

/* ---- config ---------------------------------------------------------------------------- */

void mmm_synth_config_default(mmm_synth_config_t *c)
{
    memset(c, 0, sizeof *c);
    c->frames = 100;
    c->season = 0;
    c->seed = 1;
    c->width_px = 640;
    c->height_px = 480;
    c->fx_px = 500.0;
    c->fy_px = 500.0;
    c->cx_px = (640 - 1) / 2.0;
    c->cy_px = (480 - 1) / 2.0;
    c->fps = 10.0;
    c->speed_mps = 1.0;
    c->cam_height_m = 1.5;
    c->view_dist_m = 100.0;
    c->odom_noise = 0.0;
    c->jpeg_quality = 0;
    c->start_utime = MMM_SYNTH_DEFAULT_START_UTIME;
}

void mmm_synth_channels_default(mmm_synth_channels_t *ch)
{
    ch->camera = "CAMERA";
    ch->pose = "POSE";
    ch->gt = "POSE_GT";
    ch->boxes = "BOXES_GT";
}

#define SYN_BAD(cfg, ...)                                                                    \
    do {                                                                                     \
        mmm_logf((cfg)->log, (cfg)->log_user, MMM_LOG_ERROR, __VA_ARGS__);                   \
        return MMM_E_INVAL;                                                                  \
    } while (0)

mmm_status_t mmm_synth_config_check(const mmm_synth_config_t *c)
{
    if (!c)
        return MMM_E_INVAL;
    if (c->frames < 1)
        SYN_BAD(c, "frames must be >= 1");
    if (c->season >= MMM_SYNTH_SEASONS)
        SYN_BAD(c, "season must be 0..%u", MMM_SYNTH_SEASONS - 1);
    if (c->width_px < 16 || c->width_px > 4096 || c->height_px < 16 || c->height_px > 4096)
        SYN_BAD(c, "image size must be 16..4096 px");
    if (!(c->fx_px > 1.0 && c->fx_px < 1e5) || !(c->fy_px > 1.0 && c->fy_px < 1e5))
        SYN_BAD(c, "focal lengths must be in (1, 1e5) px");
    if (!(c->cx_px >= 0.0 && c->cx_px <= c->width_px - 1.0) ||
        !(c->cy_px >= 0.0 && c->cy_px <= c->height_px - 1.0))
        SYN_BAD(c, "principal point must lie inside the image");
    if (!(c->fps > 0.0 && c->fps <= 1000.0))
        SYN_BAD(c, "fps must be in (0, 1000]");
    if (!(c->speed_mps > 0.0 && c->speed_mps <= 50.0))
        SYN_BAD(c, "speed must be in (0, 50] m/s");
    if (!(c->cam_height_m > 0.2 && c->cam_height_m <= 5.0))
        SYN_BAD(c, "camera height must be in (0.2, 5] m");
    if (!(c->view_dist_m >= 10.0 && c->view_dist_m <= (SYN_SEG_RING - 2) * SYN_SEG_LEN_M))
        SYN_BAD(c, "view distance must be in [10, %.0f] m", (SYN_SEG_RING - 2) * SYN_SEG_LEN_M);
    if (!(c->odom_noise >= 0.0 && c->odom_noise <= 1.0))
        SYN_BAD(c, "odometry noise must be in [0, 1]");
    if (c->jpeg_quality < 0 || c->jpeg_quality > 100)
        SYN_BAD(c, "jpeg quality must be 0 (raw) or 1..100");
    if (c->start_utime < 0)
        SYN_BAD(c, "start utime must be >= 0");
    return MMM_OK;
}

/* ---- route ---------------------------------------------------------------------------- */

static void syn_piece_pose(const syn_piece_t *p, double s, mmm_synth_pose_t *o)
{
    double d = s - p->s0;
    if (p->curv == 0.0) {
        o->x_m = p->x0 + d * cos(p->yaw0);
        o->y_m = p->y0 + d * sin(p->yaw0);
        o->yaw_rad = p->yaw0;
    } else {
        double yaw = p->yaw0 + p->curv * d;
        o->x_m = p->x0 + (sin(yaw) - sin(p->yaw0)) / p->curv;
        o->y_m = p->y0 - (cos(yaw) - cos(p->yaw0)) / p->curv;
        o->yaw_rad = syn_wrap_pi(yaw);
    }
    o->s_m = s;
}

static const syn_piece_t *syn_last_piece(const mmm_synth_t *s)
{
    return &s->piece[(s->piece_hi - 1) % SYN_ROUTE_RING];
}

/* Straights (30-70 m) alternate with arcs (20-70 deg, radius 12-25 m); the heading stays in
 * +-75 deg of +x, so the route never comes back on itself. */
static void syn_route_extend(mmm_synth_t *s, double s_need, double s_cam)
{
    while (s->piece_hi - s->piece_lo > 1 &&
           s->piece[s->piece_lo % SYN_ROUTE_RING].s0 + s->piece[s->piece_lo % SYN_ROUTE_RING].len <
               s_cam - SYN_ROUTE_BACK_M)
        s->piece_lo++;
    while (s->piece_hi == 0 || syn_last_piece(s)->s0 + syn_last_piece(s)->len < s_need) {
        uint64_t j = s->piece_hi;
        syn_piece_t p;
        if (j == 0) {
            p.s0 = 0.0;
            p.x0 = p.y0 = p.yaw0 = 0.0;
        } else {
            const syn_piece_t *q = syn_last_piece(s);
            mmm_synth_pose_t e;
            syn_piece_pose(q, q->s0 + q->len, &e);
            p.s0 = q->s0 + q->len;
            p.x0 = e.x_m;
            p.y0 = e.y_m;
            p.yaw0 = q->curv == 0.0 ? q->yaw0 : q->yaw0 + q->curv * q->len;
        }
        mmm_rng_t r;
        syn_rng(&r, s->cfg.seed, SYN_TAG_ROUTE, j);
        if (j % 2 == 0) {
            p.curv = 0.0;
            p.len = j == 0 ? 60.0 : syn_uni(&r, 30.0, 70.0);
        } else {
            double ang = syn_uni(&r, 20.0, 70.0) * SYN_PI / 180.0;
            double rad = syn_uni(&r, 12.0, 25.0);
            double sign = mmm_rng_unit(&r) < 0.5 ? -1.0 : 1.0;
            if (fabs(p.yaw0 + sign * ang) > 75.0 * SYN_PI / 180.0)
                sign = -sign;
            p.curv = sign / rad;
            p.len = ang * rad;
        }
        /* the ring never overflows: pieces are >= 4 m and at most ~200 m are needed */
        if (s->piece_hi - s->piece_lo >= SYN_ROUTE_RING)
            s->piece_lo++;
        s->piece[j % SYN_ROUTE_RING] = p;
        s->piece_hi++;
    }
}

static const syn_piece_t *syn_find_piece(const mmm_synth_t *s, double sm)
{
    for (uint64_t j = s->piece_lo; j < s->piece_hi; j++) {
        const syn_piece_t *p = &s->piece[j % SYN_ROUTE_RING];
        if (sm < p->s0 + p->len || j + 1 == s->piece_hi) {
            if (sm < p->s0 && !(j == 0 && p->curv == 0.0))
                return NULL;
            if (sm > p->s0 + p->len + 1e-9)
                return NULL;
            return p;
        }
    }
    return NULL;
}

mmm_status_t mmm_synth_route_pose(mmm_synth_t *s, double sm, mmm_synth_pose_t *out)
{
    const syn_piece_t *p = syn_find_piece(s, sm);
    if (!p)
        return MMM_E_INVAL;
    syn_piece_pose(p, sm, out);
    return MMM_OK;
}

/* 1 when [a, b] lies on one straight piece. */
static int syn_straight(const mmm_synth_t *s, double a, double b)
{
    const syn_piece_t *p = syn_find_piece(s, a);
    /* the first straight extends backwards (s < 0) */
    return p && p->curv == 0.0 && (a >= p->s0 || p->s0 == 0.0) && b <= p->s0 + p->len;
}

/* Signed curvature of largest magnitude at a, the middle and b (0 on straights). */
static double syn_curv_max(const mmm_synth_t *s, double a, double b)
{
    double best = 0.0, at[3] = {a, 0.5 * (a + b), b};
    for (int i = 0; i < 3; i++) {
        const syn_piece_t *p = syn_find_piece(s, at[i]);
        if (p && fabs(p->curv) > fabs(best))
            best = p->curv;
    }
    return best;
}

/* ---- season appearance ----------------------------------------------------------------- */

static void syn_season_init(syn_season_t *S, uint32_t season)
{
    double gain[3] = {1, 1, 1}, contrast = 1.0, offset = 0.0, gamma = 1.0;
    static const uint8_t top[MMM_SYNTH_SEASONS][3] = {
        {225, 150, 90}, {178, 172, 168}, {205, 170, 140}, {40, 14, 8}};
    static const uint8_t hor[MMM_SYNTH_SEASONS][3] = {
        {250, 225, 200}, {200, 198, 196}, {200, 215, 230}, {70, 40, 30}};
    memcpy(S->sky_top, top[season], 3);
    memcpy(S->sky_horizon, hor[season], 3);
    S->noise_sd = 0.0;
    S->blur_sd = 0.0;
    S->night = 0;
    switch (season) {
    case 1: /* overcast: flat, low contrast, blue-grey */
        contrast = 0.70;
        gain[0] = 1.06; gain[1] = 0.99; gain[2] = 0.90;
        offset = -4.0;
        S->noise_sd = 5.0;
        break;
    case 2: /* autumn: warm, slightly soft */
        contrast = 0.95;
        gain[0] = 0.80; gain[1] = 0.95; gain[2] = 1.12;
        offset = 6.0;
        gamma = 0.95;
        S->noise_sd = 3.0;
        S->blur_sd = 1.1;
        break;
    case 3: /* night */
        contrast = 1.0;
        gain[0] = 0.22; gain[1] = 0.17; gain[2] = 0.15;
        offset = -3.0;
        gamma = 1.1;
        S->noise_sd = 7.0;
        S->blur_sd = 0.6;
        S->night = 1;
        break;
    default:
        break;
    }
    for (int c = 0; c < 3; c++)
        for (int i = 0; i < 256; i++) {
            double v = ((i - 128.0) * contrast + 128.0) / 255.0;
            v = v <= 0.0 ? 0.0 : pow(v, gamma);
            S->lut[c][i] = syn_clamp8(gain[c] * v * 255.0 + offset);
        }
}

/* ---- texture painting ------------------------------------------------------------------ */

typedef struct syn_tex {
    uint8_t *px, *mask, *emis;
    int w, h;
} syn_tex_t;

static void t_rect(syn_tex_t *t, int x0, int y0, int x1, int y1, const uint8_t c[3])
{
    if (x0 < 0) x0 = 0;
    if (y0 < 0) y0 = 0;
    if (x1 > t->w) x1 = t->w;
    if (y1 > t->h) y1 = t->h;
    for (int y = y0; y < y1; y++)
        for (int x = x0; x < x1; x++) {
            uint8_t *p = t->px + ((size_t)y * t->w + x) * 3;
            p[0] = c[0];
            p[1] = c[1];
            p[2] = c[2];
        }
}

static void t_rect_noisy(syn_tex_t *t, int x0, int y0, int x1, int y1, const uint8_t c[3],
                         int amp, mmm_rng_t *r)
{
    if (x0 < 0) x0 = 0;
    if (y0 < 0) y0 = 0;
    if (x1 > t->w) x1 = t->w;
    if (y1 > t->h) y1 = t->h;
    for (int y = y0; y < y1; y++)
        for (int x = x0; x < x1; x++) {
            uint8_t *p = t->px + ((size_t)y * t->w + x) * 3;
            int n = (int)mmm_rng_below(r, (uint32_t)(2 * amp + 1)) - amp;
            p[0] = syn_clamp8(c[0] + n);
            p[1] = syn_clamp8(c[1] + n);
            p[2] = syn_clamp8(c[2] + n);
        }
}

static void t_gradient(syn_tex_t *t, int x0, int y0, int x1, int y1, const uint8_t a[3],
                       const uint8_t b[3])
{
    int hh = y1 - y0 > 1 ? y1 - y0 - 1 : 1;
    for (int y = y0; y < y1; y++) {
        double f = (double)(y - y0) / hh;
        uint8_t c[3] = {syn_clamp8(a[0] + f * (b[0] - a[0])), syn_clamp8(a[1] + f * (b[1] - a[1])),
                        syn_clamp8(a[2] + f * (b[2] - a[2]))};
        t_rect(t, x0, y, x1, y + 1, c);
    }
}

static void t_frame(syn_tex_t *t, int x0, int y0, int x1, int y1, int th, const uint8_t c[3])
{
    t_rect(t, x0, y0, x1, y0 + th, c);
    t_rect(t, x0, y1 - th, x1, y1, c);
    t_rect(t, x0, y0, x0 + th, y1, c);
    t_rect(t, x1 - th, y0, x1, y1, c);
}

static void t_noise(syn_tex_t *t, int amp, mmm_rng_t *r)
{
    size_t n = (size_t)t->w * t->h * 3;
    for (size_t i = 0; i < n; i += 3) {
        int d = (int)mmm_rng_below(r, (uint32_t)(2 * amp + 1)) - amp;
        t->px[i] = syn_clamp8(t->px[i] + d);
        t->px[i + 1] = syn_clamp8(t->px[i + 1] + d);
        t->px[i + 2] = syn_clamp8(t->px[i + 2] + d);
    }
}

static void t_emis(syn_tex_t *t, int x0, int y0, int x1, int y1, uint8_t kind)
{
    if (!t->emis)
        return;
    if (x0 < 0) x0 = 0;
    if (y0 < 0) y0 = 0;
    if (x1 > t->w) x1 = t->w;
    if (y1 > t->h) y1 = t->h;
    for (int y = y0; y < y1; y++)
        memset(t->emis + (size_t)y * t->w + x0, kind, (size_t)(x1 > x0 ? x1 - x0 : 0));
}

/* Filled ellipse: colour (may be NULL) and mask value (< 0: mask untouched). */
static void t_ellipse(syn_tex_t *t, double cx, double cy, double rx, double ry,
                      const uint8_t *c, int mval)
{
    int y0 = (int)floor(cy - ry), y1 = (int)ceil(cy + ry);
    int x0 = (int)floor(cx - rx), x1 = (int)ceil(cx + rx);
    for (int y = y0 < 0 ? 0 : y0; y <= y1 && y < t->h; y++)
        for (int x = x0 < 0 ? 0 : x0; x <= x1 && x < t->w; x++) {
            double dx = (x - cx) / rx, dy = (y - cy) / ry;
            if (dx * dx + dy * dy > 1.0)
                continue;
            size_t i = (size_t)y * t->w + x;
            if (c) {
                t->px[i * 3] = c[0];
                t->px[i * 3 + 1] = c[1];
                t->px[i * 3 + 2] = c[2];
            }
            if (mval >= 0 && t->mask)
                t->mask[i] = (uint8_t)mval;
        }
}

static void t_mask_rect(syn_tex_t *t, int x0, int y0, int x1, int y1, uint8_t v)
{
    if (x0 < 0) x0 = 0;
    if (y0 < 0) y0 = 0;
    if (x1 > t->w) x1 = t->w;
    if (y1 > t->h) y1 = t->h;
    for (int y = y0; y < y1; y++)
        memset(t->mask + (size_t)y * t->w + x0, v, (size_t)(x1 > x0 ? x1 - x0 : 0));
}

static void syn_word(mmm_rng_t *r, char *buf, int minlen, int maxlen)
{
    static const char alpha[] = "ABCDEFGHJKLMNOPRSTUVWXYZ0123456789";
    int n = syn_int(r, minlen, maxlen);
    for (int i = 0; i < n; i++)
        buf[i] = alpha[mmm_rng_below(r, (uint32_t)(sizeof alpha - 1))];
    buf[n] = 0;
}

static void t_text(syn_tex_t *t, mmm_rng_t *r, int x, int y, double hpx, const uint8_t c[3],
                   int minlen, int maxlen)
{
    char word[16];
    syn_word(r, word, minlen, maxlen);
    mmm_img_u8_mut_t v = {(uint32_t)t->w, (uint32_t)t->h, (uint32_t)t->w * 3, 3, t->px};
    int thick = hpx > 14.0 ? 2 : 1;
    if (hpx < 3.0)
        hpx = 3.0;
    /* a drawing failure only loses marks on one texture: ignore */
    if (mmm_cv_synth_text(&v, word, x, y, hpx, c, thick) != MMM_OK)
        return;
}

static const uint8_t *syn_pick(mmm_rng_t *r, const uint8_t (*tab)[3], uint32_t n)
{
    return tab[mmm_rng_below(r, n)];
}

static const uint8_t k_white[3] = {235, 235, 235}, k_black[3] = {20, 20, 20},
                     k_dark[3] = {45, 45, 50}, k_grey[3] = {130, 130, 130};
static const uint8_t k_vivid[][3] = {{40, 40, 200},  {170, 90, 20},  {40, 150, 40},
                                     {30, 190, 230}, {150, 40, 150}, {200, 160, 40},
                                     {30, 110, 230}, {90, 30, 120}};

/* ---- object textures ------------------------------------------------------------------- */

static void syn_tex_facade(syn_tex_t *t, mmm_rng_t *r, double ppm, double w_m, double h_m)
{
    static const uint8_t bricks[][3] = {{50, 62, 150}, {45, 75, 170}, {60, 85, 140}, {70, 90, 120}};
    static const uint8_t plaster[][3] = {{170, 190, 210}, {150, 170, 185}, {200, 205, 210},
                                         {120, 150, 170}, {140, 140, 140}, {90, 160, 200},
                                         {160, 140, 120}, {110, 120, 150}};
    static const uint8_t frames[][3] = {{235, 235, 235}, {40, 50, 70}, {25, 25, 25}, {90, 110, 60}};
    int brick = mmm_rng_unit(r) < 0.45;
    const uint8_t *wall = brick ? syn_pick(r, bricks, 4) : syn_pick(r, plaster, 8);
    int W = t->w, Hh = t->h;
    if (brick) {
        uint8_t mortar[3] = {175, 180, 182};
        t_rect(t, 0, 0, W, Hh, mortar);
        int bh = (int)fmax(3.0, 0.16 * ppm), bw = (int)fmax(7.0, 0.42 * ppm);
        for (int y = 0, row = 0; y < Hh; y += bh, row++)
            for (int x = -(row % 2) * bw / 2; x < W; x += bw) {
                int j = (int)mmm_rng_below(r, 41) - 20;
                uint8_t c[3] = {syn_clamp8(wall[0] + j), syn_clamp8(wall[1] + j),
                                syn_clamp8(wall[2] + j * 1.2)};
                t_rect_noisy(t, x + 1, y + 1, x + bw, y + bh, c, 6, r);
            }
    } else {
        t_rect_noisy(t, 0, 0, W, Hh, wall, 9, r);
        if (mmm_rng_unit(r) < 0.5) { /* panel seams */
            int step = (int)(syn_uni(r, 1.2, 2.5) * ppm);
            uint8_t seam[3] = {syn_clamp8(wall[0] * 0.75), syn_clamp8(wall[1] * 0.75),
                               syn_clamp8(wall[2] * 0.75)};
            for (int x = step; x < W; x += step)
                t_rect(t, x, 0, x + 1, Hh, seam);
        }
    }
    double gf = syn_uni(r, 3.6, 4.4), fh = syn_uni(r, 2.8, 3.3);
    int nfl = (int)floor((h_m - gf - 0.6) / fh);
    double ww = syn_uni(r, 0.9, 1.6), wh = syn_uni(r, 1.2, 1.8), sp = syn_uni(r, 2.4, 3.6);
    if (sp < ww + 0.6)
        sp = ww + 0.6;
    int ncol = (int)floor((w_m - 0.6) / sp);
    double margin = (w_m - ncol * sp) / 2.0;
    const uint8_t *fr = syn_pick(r, frames, 4);
    int fth = (int)fmax(1.0, 0.07 * ppm);
    uint8_t dark_wall[3] = {syn_clamp8(wall[0] * 0.6), syn_clamp8(wall[1] * 0.6),
                            syn_clamp8(wall[2] * 0.6)};
    /* plinth and cornice */
    t_rect_noisy(t, 0, Hh - (int)(0.45 * ppm), W, Hh, dark_wall, 8, r);
    t_rect(t, 0, 0, W, (int)(0.35 * ppm), dark_wall);
    t_rect(t, 0, (int)(0.35 * ppm), W, (int)(0.35 * ppm) + fth, k_white);
    for (int f = 0; f < nfl; f++) {
        double zb = gf + f * fh + syn_uni(r, 0.8, 1.0);
        int y1 = Hh - (int)(zb * ppm), y0 = y1 - (int)(wh * ppm);
        if (y0 < (int)(0.5 * ppm))
            break;
        /* floor band */
        t_rect(t, 0, Hh - (int)((gf + f * fh) * ppm), W, Hh - (int)((gf + f * fh) * ppm) + fth,
               dark_wall);
        for (int c = 0; c < ncol; c++) {
            int x0 = (int)((margin + c * sp + (sp - ww) / 2.0) * ppm);
            int x1 = x0 + (int)(ww * ppm);
            uint8_t g0[3] = {(uint8_t)syn_int(r, 60, 90), (uint8_t)syn_int(r, 50, 70),
                             (uint8_t)syn_int(r, 40, 55)};
            uint8_t g1[3] = {syn_clamp8(g0[0] * 1.9), syn_clamp8(g0[1] * 1.9),
                             syn_clamp8(g0[2] * 1.9)};
            if (mmm_rng_unit(r) < 0.5)
                t_gradient(t, x0, y0, x1, y1, g0, g1);
            else
                t_gradient(t, x0, y0, x1, y1, g1, g0);
            if (mmm_rng_unit(r) < 0.3) { /* curtain */
                uint8_t cu[3] = {(uint8_t)syn_int(r, 150, 230), (uint8_t)syn_int(r, 150, 230),
                                 (uint8_t)syn_int(r, 150, 230)};
                t_rect_noisy(t, x0, y0, x0 + (x1 - x0) * syn_int(r, 1, 3) / 4, y1, cu, 10, r);
            }
            if (mmm_rng_unit(r) < 0.35)
                t_emis(t, x0, y0, x1, y1, SYN_EMIS_WINDOW);
            t_frame(t, x0, y0, x1, y1, fth, fr);
            t_rect(t, (x0 + x1) / 2, y0, (x0 + x1) / 2 + fth, y1, fr);
            t_rect(t, x0, y0 + (y1 - y0) / 3, x1, y0 + (y1 - y0) / 3 + fth, fr);
            t_rect(t, x0 - fth, y1, x1 + fth, y1 + 2 * fth, k_white); /* sill */
        }
    }
    /* ground floor: shop or doors */
    if (mmm_rng_unit(r) < 0.65) {
        int yb = Hh - (int)(syn_uni(r, 3.0, 3.4) * ppm), yt = yb - (int)(0.55 * ppm);
        int xa = (int)(syn_uni(r, 0.3, 1.5) * ppm), xb = W - (int)(syn_uni(r, 0.3, 1.5) * ppm);
        const uint8_t *band = syn_pick(r, k_vivid, 8);
        t_rect(t, xa, yt, xb, yb, band);
        t_frame(t, xa, yt, xb, yb, fth, k_white);
        int neon = mmm_rng_unit(r) < 0.6;
        for (int x = xa + (int)(0.3 * ppm); x < xb - (int)(1.5 * ppm);) {
            t_text(t, r, x, yb - (int)(0.12 * ppm), 0.32 * ppm,
                   band[1] > 120 ? k_black : k_white, 3, 7);
            if (neon)
                t_emis(t, x, yt, x + (int)(1.6 * ppm), yb, SYN_EMIS_NEON);
            x += (int)(syn_uni(r, 2.5, 5.0) * ppm);
        }
        int gy0 = yb + (int)(0.25 * ppm), gy1 = Hh - (int)(0.5 * ppm);
        int door = (int)(syn_uni(r, 0.2, 0.8) * (xb - xa)) + xa;
        for (int x = xa; x < xb;) {
            int seg = (int)(syn_uni(r, 1.2, 2.4) * ppm);
            int x1 = x + seg > xb ? xb : x + seg;
            if (door >= x && door < x1 && x1 - x > (int)(1.1 * ppm)) {
                uint8_t dc[3] = {30, 45, 70};
                t_rect_noisy(t, x, gy0, x + (int)(1.0 * ppm), Hh, dc, 6, r);
                t_frame(t, x, gy0, x + (int)(1.0 * ppm), Hh, fth, fr);
                t_rect(t, x + (int)(0.8 * ppm), (gy0 + Hh) / 2, x + (int)(0.85 * ppm),
                       (gy0 + Hh) / 2 + fth * 3, k_white);
                x += (int)(1.0 * ppm);
                continue;
            }
            uint8_t g0[3] = {95, 80, 65}, g1[3] = {160, 150, 135};
            t_gradient(t, x, gy0, x1, gy1, g1, g0);
            /* goods on shelves */
            for (int k = 0; k < 6; k++) {
                int gx = x + syn_int(r, 0, x1 - x > 4 ? x1 - x - 4 : 1);
                int gy = gy0 + syn_int(r, 0, gy1 - gy0 > 6 ? gy1 - gy0 - 6 : 1);
                t_rect(t, gx, gy, gx + syn_int(r, 2, 8), gy + syn_int(r, 3, 10),
                       syn_pick(r, k_vivid, 8));
            }
            if (mmm_rng_unit(r) < 0.5)
                t_emis(t, x, gy0, x1, gy1, SYN_EMIS_WINDOW);
            t_frame(t, x, gy0, x1, gy1, fth, fr);
            x = x1 + fth * 2;
        }
    } else {
        int nd = syn_int(r, 1, 3);
        for (int d = 0; d < nd; d++) {
            int x0 = (int)(syn_uni(r, 0.1, 0.85) * W), x1 = x0 + (int)(1.1 * ppm);
            int y0 = Hh - (int)(2.3 * ppm);
            uint8_t dc[3] = {(uint8_t)syn_int(r, 20, 90), (uint8_t)syn_int(r, 30, 90),
                             (uint8_t)syn_int(r, 40, 120)};
            t_rect_noisy(t, x0, y0, x1, Hh, dc, 8, r);
            t_frame(t, x0 - fth, y0 - fth, x1 + fth, Hh, fth, k_white);
            t_rect(t, x0, y0 - (int)(0.4 * ppm), x1, y0 - fth, k_dark);
            t_text(t, r, x0 + 2, y0 - (int)(0.1 * ppm), 0.2 * ppm, k_white, 1, 3);
        }
        /* posters and graffiti */
        int np = syn_int(r, 1, 4);
        for (int p = 0; p < np; p++) {
            int pw = (int)(syn_uni(r, 0.5, 1.2) * ppm), ph = (int)(syn_uni(r, 0.7, 1.4) * ppm);
            int x0 = syn_int(r, 0, W - pw > 1 ? W - pw : 1), y0 = Hh - (int)(0.7 * ppm) - ph;
            const uint8_t *pc = syn_pick(r, k_vivid, 8);
            t_rect(t, x0, y0, x0 + pw, y0 + ph, pc);
            t_text(t, r, x0 + 2, y0 + ph / 2, ph * 0.25, k_white, 2, 4);
            t_text(t, r, x0 + 2, y0 + ph - 3, ph * 0.15, k_black, 3, 6);
        }
    }
    /* drain pipe */
    int px = syn_int(r, 2, W - 4 > 2 ? W - 4 : 3);
    t_rect(t, px, (int)(0.4 * ppm), px + (int)fmax(2.0, 0.1 * ppm), Hh, k_grey);
    t_noise(t, 5, r);
}

static void syn_tex_sign(syn_tex_t *t, mmm_rng_t *r, double ppm, double panel_m)
{
    int W = t->w, Hh = t->h;
    memset(t->mask, 0, (size_t)W * Hh);
    int pw = (int)fmax(3.0, 0.08 * ppm), cx = W / 2;
    uint8_t pole[3] = {150, 150, 155};
    t_rect_noisy(t, cx - pw / 2, 0, cx - pw / 2 + pw, Hh, pole, 12, r);
    t_mask_rect(t, cx - pw / 2, 0, cx - pw / 2 + pw, Hh, 255);
    int ph = (int)(panel_m * ppm);
    static const uint8_t bg[][3] = {{160, 80, 20}, {60, 120, 20}, {40, 40, 190}, {235, 235, 235},
                                    {40, 200, 230}};
    uint32_t ci = mmm_rng_below(r, 5);
    const uint8_t *b = bg[ci];
    const uint8_t *fg = (ci >= 3) ? k_black : k_white;
    if (mmm_rng_unit(r) < 0.3) {
        double rr = fmin(W, ph) / 2.0 - 1.0;
        t_ellipse(t, cx, rr + 1, rr, rr, k_white, 255);
        t_ellipse(t, cx, rr + 1, rr - 3, rr - 3, b, 255);
        t_text(t, r, (int)(cx - rr * 0.6), (int)(rr * 1.3), rr * 0.7, fg, 1, 2);
    } else {
        t_rect(t, 0, 0, W, ph, k_white);
        t_mask_rect(t, 0, 0, W, ph, 255);
        t_rect(t, 3, 3, W - 3, ph - 3, b);
        int nl = syn_int(r, 1, 3);
        for (int l = 0; l < nl; l++)
            t_text(t, r, 5, 4 + (ph - 6) * (l + 1) / nl - 3, (ph - 10) / (nl + 0.8), fg, 2, 5);
        if (mmm_rng_unit(r) < 0.5) { /* arrow */
            int ay = ph - 8, ax = W - 14;
            for (int k = 0; k < 6; k++)
                t_rect(t, ax + k, ay - 6 + k, ax + k + 1, ay + 6 - k, fg);
            t_rect(t, ax - 10, ay - 2, ax, ay + 2, fg);
        }
    }
    /* sticker band on the pole */
    t_rect(t, cx - pw / 2, Hh - (int)(1.2 * ppm), cx - pw / 2 + pw, Hh - (int)(1.0 * ppm),
           syn_pick(r, k_vivid, 8));
}

static void syn_tex_pole(syn_tex_t *t, mmm_rng_t *r, double ppm, int night)
{
    int W = t->w, Hh = t->h, cx = W / 2;
    memset(t->mask, 0, (size_t)W * Hh);
    memset(t->px, 0, (size_t)W * Hh * 3);
    int pw = (int)fmax(3.0, 0.14 * ppm);
    for (int x = cx - pw / 2; x < cx - pw / 2 + pw; x++) {
        double f = 1.0 - fabs((x - cx + 0.5) / (pw / 2.0)) * 0.5;
        uint8_t c[3] = {syn_clamp8(120 * f + 30), syn_clamp8(125 * f + 30), syn_clamp8(120 * f + 30)};
        t_rect(t, x, (int)(0.35 * ppm), x + 1, Hh, c);
    }
    t_mask_rect(t, cx - pw / 2, (int)(0.35 * ppm), cx - pw / 2 + pw, Hh, 255);
    /* lamp head */
    double hx = W * 0.42, hy = 0.2 * ppm;
    if (night)
        t_ellipse(t, cx, hy + 0.1 * ppm, W * 0.49, 0.3 * ppm, NULL, 255);
    if (night) { /* glow halo */
        for (int y = 0; y < (int)(0.6 * ppm) && y < Hh; y++)
            for (int x = 0; x < W; x++) {
                double dx = (x - cx) / (W * 0.49), dy = (y - hy - 0.1 * ppm) / (0.3 * ppm);
                double d2 = dx * dx + dy * dy;
                if (d2 <= 1.0) {
                    uint8_t *p = t->px + ((size_t)y * W + x) * 3;
                    double g = (1.0 - d2);
                    p[0] = syn_clamp8(60 + 170 * g);
                    p[1] = syn_clamp8(110 + 140 * g);
                    p[2] = syn_clamp8(140 + 115 * g);
                    t->emis[(size_t)y * W + x] = SYN_EMIS_LAMP;
                }
            }
    }
    uint8_t head[3] = {70, 75, 80}, lens[3] = {200, 235, 245};
    t_ellipse(t, cx, hy, hx, 0.11 * ppm, head, 255);
    t_rect(t, (int)(cx - hx * 0.7), (int)(hy + 0.04 * ppm), (int)(cx + hx * 0.7),
           (int)(hy + 0.12 * ppm), lens);
    t_mask_rect(t, (int)(cx - hx * 0.7), (int)(hy + 0.04 * ppm), (int)(cx + hx * 0.7),
                (int)(hy + 0.12 * ppm), 255);
    t_emis(t, (int)(cx - hx * 0.7), (int)(hy + 0.04 * ppm), (int)(cx + hx * 0.7),
           (int)(hy + 0.12 * ppm), SYN_EMIS_LAMP);
    t_rect(t, cx - pw / 2, (int)(hy), cx - pw / 2 + pw, (int)(0.4 * ppm), head);
    t_mask_rect(t, cx - pw / 2, (int)(hy), cx - pw / 2 + pw, (int)(0.4 * ppm), 255);
    /* reflective bands, a sticker and the base box */
    for (int k = 0; k < 3; k++) {
        int y = Hh - (int)((1.0 + 0.25 * k) * ppm);
        t_rect(t, cx - pw / 2, y, cx - pw / 2 + pw, y + (int)(0.08 * ppm),
               k % 2 ? k_white : syn_pick(r, k_vivid, 8));
    }
    int bw = (int)(0.26 * ppm), by = Hh - (int)(1.0 * ppm);
    uint8_t box[3] = {60, 90, 60};
    t_rect_noisy(t, cx - bw / 2, by, cx + bw / 2, Hh, box, 8, r);
    t_mask_rect(t, cx - bw / 2, by, cx + bw / 2, Hh, 255);
    t_rect(t, cx - bw / 2 + 2, by + 4, cx + bw / 2 - 2, by + (int)(0.2 * ppm), k_white);
}

static void syn_tex_box(syn_tex_t *t, mmm_rng_t *r, double ppm, int variant)
{
    int W = t->w, Hh = t->h;
    const uint8_t *body = syn_pick(r, k_vivid, 8);
    switch (variant) {
    case 0: { /* poster board */
        t_rect(t, 0, 0, W, Hh, k_dark);
        t_rect_noisy(t, 3, 3, W - 3, Hh - 3, body, 6, r);
        int n = syn_int(r, 3, 8);
        for (int k = 0; k < n; k++) {
            int x0 = syn_int(r, 4, W - 10 > 4 ? W - 10 : 5), y0 = syn_int(r, 4, Hh - 10 > 4 ? Hh - 10 : 5);
            t_rect(t, x0, y0, x0 + syn_int(r, 6, W / 3 + 7), y0 + syn_int(r, 6, Hh / 3 + 7),
                   syn_pick(r, k_vivid, 8));
        }
        t_ellipse(t, W * syn_uni(r, 0.3, 0.7), Hh * syn_uni(r, 0.3, 0.6), W * 0.12, W * 0.12,
                  k_white, -1);
        t_text(t, r, 6, Hh / 3, Hh * 0.18, k_white, 3, 6);
        t_text(t, r, 6, Hh - 8, Hh * 0.1, k_black, 5, 9);
        break;
    }
    case 1: { /* kiosk */
        t_rect_noisy(t, 0, 0, W, Hh, body, 8, r);
        int bt = (int)(0.35 * ppm);
        t_rect(t, 0, 0, W, bt, k_white);
        t_text(t, r, 4, bt - 4, bt * 0.6, body, 4, 7);
        for (int x = 0; x < W; x += (int)(0.3 * ppm)) /* awning stripes */
            t_rect(t, x, bt, x + (int)(0.15 * ppm), bt + (int)(0.25 * ppm), k_white);
        int wy0 = bt + (int)(0.4 * ppm), wy1 = Hh - (int)(0.9 * ppm);
        uint8_t gl[3] = {120, 105, 90};
        t_rect(t, (int)(0.2 * ppm), wy0, W - (int)(0.2 * ppm), wy1, gl);
        for (int y = wy0 + 6; y < wy1; y += (int)(0.3 * ppm))
            for (int x = (int)(0.25 * ppm); x < W - (int)(0.25 * ppm); x += syn_int(r, 4, 9))
                t_rect(t, x, y - syn_int(r, 3, 8), x + 3, y, syn_pick(r, k_vivid, 8));
        t_emis(t, (int)(0.2 * ppm), wy0, W - (int)(0.2 * ppm), wy1, SYN_EMIS_WINDOW);
        t_frame(t, (int)(0.2 * ppm), wy0, W - (int)(0.2 * ppm), wy1, 2, k_dark);
        break;
    }
    case 2: { /* bin / cabinet */
        t_rect_noisy(t, 0, 0, W, Hh, mmm_rng_unit(r) < 0.5 ? k_dark : body, 6, r);
        for (int x = 3; x < W; x += (int)(0.1 * ppm))
            t_rect(t, x, 4, x + 1, Hh - 4, k_black);
        t_rect(t, W / 4, Hh / 4, 3 * W / 4, Hh / 4 + (int)(0.15 * ppm), k_white);
        t_text(t, r, W / 4 + 1, Hh / 4 + (int)(0.13 * ppm), 0.1 * ppm, k_black, 2, 4);
        break;
    }
    default: { /* crate stack */
        uint8_t wood[3] = {(uint8_t)syn_int(r, 60, 90), (uint8_t)syn_int(r, 110, 140),
                           (uint8_t)syn_int(r, 150, 190)};
        int cs = (int)(syn_uni(r, 0.4, 0.6) * ppm);
        for (int y = 0; y < Hh; y += cs)
            for (int x = 0; x < W; x += cs) {
                int j = syn_int(r, -25, 25);
                uint8_t c[3] = {syn_clamp8(wood[0] + j), syn_clamp8(wood[1] + j),
                                syn_clamp8(wood[2] + j)};
                t_rect_noisy(t, x, y, x + cs, y + cs, c, 10, r);
                for (int k = 1; k < 4; k++)
                    t_rect(t, x, y + k * cs / 4, x + cs, y + k * cs / 4 + 1, k_dark);
                t_frame(t, x, y, x + cs, y + cs, 2, k_dark);
                if (mmm_rng_unit(r) < 0.3)
                    t_text(t, r, x + 3, y + cs / 2, cs * 0.25, k_black, 2, 3);
            }
        break;
    }
    }
    t_noise(t, 4, r);
}

static void syn_tex_tree(syn_tex_t *t, mmm_rng_t *r, double ppm, uint32_t season)
{
    int W = t->w, Hh = t->h, cx = W / 2;
    memset(t->mask, 0, (size_t)W * Hh);
    memset(t->px, 0, (size_t)W * Hh * 3);
    /* trunk */
    int tw = (int)fmax(3.0, 0.3 * ppm);
    uint8_t bark[3] = {40, 60, 85};
    t_rect_noisy(t, cx - tw / 2, Hh / 3, cx - tw / 2 + tw, Hh, bark, 14, r);
    for (int k = 0; k < tw * 3; k++) {
        int x = cx - tw / 2 + syn_int(r, 0, tw - 1), y = syn_int(r, Hh / 3, Hh - 4);
        t_rect(t, x, y, x + 1, y + syn_int(r, 3, 10), k_black);
    }
    t_mask_rect(t, cx - tw / 2, Hh / 3, cx - tw / 2 + tw, Hh, 255);
    /* canopy: blobs; the geometry draws come first so that every season keeps the shape */
    double crx = W * 0.46, cry = Hh * 0.36, ccy = Hh * 0.38;
    int nb = syn_int(r, 9, 14);
    double grow = season == 1 ? 1.15 : 1.0;
    for (int b = 0; b < nb; b++) {
        double a = syn_uni(r, 0, 2 * SYN_PI), d = sqrt(mmm_rng_unit(r)) * 0.6;
        double bx = cx + cos(a) * d * crx, by = ccy + sin(a) * d * cry;
        double br = syn_uni(r, 0.25, 0.42) * fmin(crx, cry) * 1.3 * grow;
        double rx = fmin(br, fmin(bx, W - 1 - bx)), ry = fmin(br, fmin(by, Hh - 1 - by));
        if (rx > 2 && ry > 2)
            t_ellipse(t, bx, by, rx, ry, NULL, 255);
    }
    static const uint8_t summer[][3] = {{40, 110, 50}, {30, 90, 40}, {50, 140, 70}, {25, 70, 35}};
    static const uint8_t lush[][3] = {{30, 95, 35}, {25, 80, 30}, {40, 120, 55}, {20, 60, 25}};
    static const uint8_t autumn[][3] = {{30, 110, 210}, {20, 70, 180}, {40, 160, 220}, {30, 60, 130}};
    const uint8_t(*pal)[3] = season == 2 ? autumn : season == 1 ? lush : summer;
    /* leaf colour everywhere in the canopy box, then leaf clumps */
    int y0 = (int)(ccy - cry * 1.4), y1 = (int)(ccy + cry * 1.4);
    if (y0 < 0) y0 = 0;
    if (y1 > Hh) y1 = Hh;
    for (int y = y0; y < y1; y++)
        for (int x = 0; x < W; x++) {
            size_t i = (size_t)y * W + x;
            if (!t->mask[i] || (x >= cx - tw / 2 && x < cx - tw / 2 + tw && y > ccy + cry))
                continue;
            const uint8_t *c = pal[mmm_rng_below(r, 4)];
            int j = syn_int(r, -12, 12);
            t->px[i * 3] = syn_clamp8(c[0] + j);
            t->px[i * 3 + 1] = syn_clamp8(c[1] + j);
            t->px[i * 3 + 2] = syn_clamp8(c[2] + j);
        }
    int nclump = W * Hh / 40;
    for (int k = 0; k < nclump; k++) {
        double lx = syn_uni(r, 0, W), ly = syn_uni(r, y0, y1);
        size_t i = (size_t)(int)ly * W + (int)lx;
        if ((int)ly >= Hh || (int)lx >= W || !t->mask[i])
            continue;
        const uint8_t *c = pal[mmm_rng_below(r, 4)];
        double f = syn_uni(r, 0.6, 1.4);
        uint8_t cc[3] = {syn_clamp8(c[0] * f), syn_clamp8(c[1] * f), syn_clamp8(c[2] * f)};
        double lr = syn_uni(r, 1.0, 2.6);
        /* autumn thins the canopy: some clumps become holes */
        int hole = season == 2 && mmm_rng_unit(r) < 0.22;
        t_ellipse(t, lx, ly, lr * 1.3, lr, hole ? NULL : cc, hole ? 0 : -1);
    }
}

/* ---- world segments -------------------------------------------------------------------- */

/* Apply the season's grading LUT to a texture, lighting its emissive pixels at night. */
static void syn_grade(const mmm_synth_t *s, syn_tex_t *t)
{
    const syn_season_t *S = &s->season;
    size_t n = (size_t)t->w * t->h;
    for (size_t i = 0; i < n; i++) {
        uint8_t *p = t->px + i * 3;
        uint8_t e = t->emis ? t->emis[i] : 0;
        if (S->night && e) {
            double l = (p[0] + p[1] + p[2]) / (3.0 * 255.0);
            if (e == SYN_EMIS_WINDOW) {
                p[0] = syn_clamp8(60 + 90 * l);
                p[1] = syn_clamp8(150 + 90 * l);
                p[2] = syn_clamp8(200 + 55 * l);
            } else if (e == SYN_EMIS_NEON) {
                p[0] = syn_clamp8(p[0] * 0.8 + 40);
                p[1] = syn_clamp8(p[1] * 0.8 + 40);
                p[2] = syn_clamp8(p[2] * 0.8 + 40);
            }
            /* lamps keep their painted glow */
            continue;
        }
        p[0] = S->lut[0][p[0]];
        p[1] = S->lut[1][p[1]];
        p[2] = S->lut[2][p[2]];
    }
}

static void syn_content_from_mask(syn_obj_t *o)
{
    uint32_t v0 = o->th, v1 = 0;
    for (uint32_t y = 0; y < o->th; y++) {
        const uint8_t *m = o->mask + (size_t)y * o->tw;
        for (uint32_t x = 0; x < o->tw; x++)
            if (m[x]) {
                if (y < v0) v0 = y;
                v1 = y + 1;
                break;
            }
    }
    o->cu0 = 0;
    o->cu1 = o->tw; /* full width: billboards stay centred on their axis */
    o->cv0 = v0 < v1 ? v0 : 0;
    o->cv1 = v0 < v1 ? v1 : o->th;
}

static int syn_obj_alloc(mmm_synth_t *s, syn_seg_t *g, syn_obj_t *o, double ppm, int with_mask)
{
    o->tw = (uint32_t)fmax(4.0, fmin((double)SYN_TEX_MAX_W, round(o->w * ppm)));
    o->th = (uint32_t)fmax(4.0, fmin((double)SYN_TEX_MAX_H, round(o->h * ppm)));
    size_t n = (size_t)o->tw * o->th;
    o->tex = mmm_arena_alloc(&g->arena, n * 3);
    o->mask = with_mask ? mmm_arena_alloc(&g->arena, n) : NULL;
    if (!o->tex || (with_mask && !o->mask)) {
        s->dropped_objects++;
        return 0;
    }
    o->cu0 = o->cv0 = 0;
    o->cu1 = o->tw;
    o->cv1 = o->th;
    return 1;
}

static void syn_place(mmm_synth_t *s, syn_obj_t *o, double sm, double lateral)
{
    mmm_synth_pose_t p;
    if (mmm_synth_route_pose(s, sm, &p) != MMM_OK) /* cannot happen: route extended first */
        p.x_m = p.y_m = p.yaw_rad = 0.0;
    o->x = p.x_m - sin(p.yaw_rad) * lateral;
    o->y = p.y_m + cos(p.yaw_rad) * lateral;
    o->road_yaw = p.yaw_rad;
}

static syn_obj_t *syn_new_obj(syn_seg_t *g, uint32_t kind)
{
    if (g->nobj >= SYN_MAX_OBJ)
        return NULL;
    syn_obj_t *o = &g->obj[g->nobj];
    memset(o, 0, sizeof *o);
    o->id = (uint32_t)(g->k * SYN_MAX_OBJ + g->nobj + 1);
    o->kind = (uint8_t)kind;
    o->present = 1;
    return o;
}

/* Make the textures of o (rng: seed, object id) and grade them for the season. */
static int syn_obj_textures(mmm_synth_t *s, syn_seg_t *g, syn_obj_t *o, int variant,
                            double panel_m)
{
    mmm_rng_t r;
    syn_rng(&r, s->cfg.seed, SYN_TAG_TEX, o->id);
    uint32_t season = s->cfg.season;
    double ppm;
    int ok;
    switch (o->kind) {
    case MMM_SYNTH_FACADE:
        ppm = fmin(26.0, fmin(SYN_TEX_MAX_W / o->w, SYN_TEX_MAX_H / o->h));
        ok = syn_obj_alloc(s, g, o, ppm, 0);
        break;
    case MMM_SYNTH_SIGN: ppm = 64.0; ok = syn_obj_alloc(s, g, o, ppm, 1); break;
    case MMM_SYNTH_POLE: ppm = 48.0; ok = syn_obj_alloc(s, g, o, ppm, 1); break;
    case MMM_SYNTH_TREE: ppm = 40.0; ok = syn_obj_alloc(s, g, o, ppm, 1); break;
    default: ppm = fmin(64.0, fmin(SYN_TEX_MAX_W / o->w, SYN_TEX_MAX_H / o->h));
        ok = syn_obj_alloc(s, g, o, ppm, 0);
        break;
    }
    if (!ok)
        return 0;
    ppm = o->tw / o->w; /* actual density */
    syn_tex_t t = {o->tex, o->mask, s->emis, (int)o->tw, (int)o->th};
    memset(s->emis, 0, (size_t)o->tw * o->th);
    switch (o->kind) {
    case MMM_SYNTH_FACADE: syn_tex_facade(&t, &r, ppm, o->w, o->h); break;
    case MMM_SYNTH_SIGN: syn_tex_sign(&t, &r, ppm, panel_m); break;
    case MMM_SYNTH_POLE: syn_tex_pole(&t, &r, ppm, s->season.night); break;
    case MMM_SYNTH_TREE: syn_tex_tree(&t, &r, ppm, season); break;
    default: syn_tex_box(&t, &r, ppm, variant); break;
    }
    syn_grade(s, &t);
    if (o->mask)
        syn_content_from_mask(o);
    return 1;
}

static void syn_gen_segment(mmm_synth_t *s, int64_t k)
{
    syn_seg_t *g = &s->seg[(uint64_t)k % SYN_SEG_RING];
    g->k = k;
    g->nobj = 0;
    mmm_arena_rewind(&g->arena, 0);
    mmm_rng_t r;
    syn_rng(&r, s->cfg.seed, SYN_TAG_SEG, (uint64_t)k);
    double s0 = k * SYN_SEG_LEN_M, s1 = s0 + SYN_SEG_LEN_M;
    for (int side = 0; side < 2; side++) {
        double sg = side == 0 ? 1.0 : -1.0; /* +1 left of the road, -1 right */
        double fac_off = 99.0;
        double u = mmm_rng_unit(&r);
        if (u < 0.9) {
            /* one or two long facades on a straight; on and near arcs short chords (5-9 m)
             * tangent to the route; the inner side of tight turns stays open */
            double a = s0 + syn_uni(&r, 0.0, 1.5);
            int nf = mmm_rng_unit(&r) < 0.5 ? 1 : 2;
            fac_off = syn_uni(&r, 8.0, 11.0);
            double hgt = syn_uni(&r, 5.5, 14.0);
            while (a < s1 - 2.0) {
                double b = nf == 1 ? s1 - syn_uni(&r, 0.0, 1.5)
                                   : a + (s1 - a) * syn_uni(&r, 0.4, 0.6);
                int straight = syn_straight(s, a - 2.0, b + 2.0);
                if (straight)
                    nf = 1;
                else
                    b = fmin(a + syn_uni(&r, 5.0, 9.0), s1 - 0.2);
                double off = fac_off + (straight ? syn_uni(&r, -0.8, 0.8) : syn_uni(&r, -0.2, 0.2));
                if (mmm_rng_unit(&r) < 0.45)
                    hgt = syn_uni(&r, 5.5, 14.0);
                double gap = straight ? syn_uni(&r, 0.3, 2.0) : syn_uni(&r, 0.05, 0.4);
                int ok = b - a > 1.0;
                double kc = straight ? 0.0 : syn_curv_max(s, a, b);
                if (ok && kc != 0.0 && (kc > 0.0) == (sg > 0.0)) { /* inner side of a turn */
                    double R = 1.0 / fabs(kc), rr = R - off, half = 0.5 * (b - a);
                    ok = rr > 2.0 && sqrt(rr * rr + half * half) < R - 4.0;
                }
                syn_obj_t *o = ok ? syn_new_obj(g, MMM_SYNTH_FACADE) : NULL;
                if (o) {
                    o->w = b - a;
                    o->h = hgt;
                    o->z0 = 0.0;
                    syn_place(s, o, 0.5 * (a + b), sg * off);
                    o->dir = sg > 0 ? o->road_yaw : o->road_yaw + SYN_PI;
                    if (syn_obj_textures(s, g, o, 0, 0.0))
                        g->nobj++;
                }
                a = b + gap;
            }
        }
        /* sidewalk objects */
        for (double t = s0 + syn_uni(&r, 0.5, 4.0); t < s1; t += syn_uni(&r, 3.0, 7.5)) {
            double pk = mmm_rng_unit(&r);
            uint32_t kind = pk < 0.30 ? MMM_SYNTH_TREE
                          : pk < 0.62 ? MMM_SYNTH_BOX
                          : pk < 0.80 ? MMM_SYNTH_SIGN : MMM_SYNTH_POLE;
            syn_obj_t *o = syn_new_obj(g, kind);
            if (!o)
                break;
            int variant = 0;
            double panel = 0.0, lat;
            switch (kind) {
            case MMM_SYNTH_TREE:
                o->w = syn_uni(&r, 2.8, 5.0);
                o->h = syn_uni(&r, 5.0, 8.5);
                o->billboard = 1;
                lat = syn_uni(&r, 4.0, 6.5);
                break;
            case MMM_SYNTH_SIGN:
                o->w = syn_uni(&r, 0.7, 1.3);
                o->h = syn_uni(&r, 2.6, 3.3);
                panel = syn_uni(&r, 0.5, 0.9);
                lat = syn_uni(&r, 3.2, 4.2);
                break;
            case MMM_SYNTH_POLE:
                o->w = 1.0;
                o->h = syn_uni(&r, 5.5, 7.5);
                o->billboard = 1;
                lat = syn_uni(&r, 3.3, 3.8);
                break;
            default:
                variant = (int)mmm_rng_below(&r, 4);
                o->w = variant == 0 ? syn_uni(&r, 1.5, 3.5)
                     : variant == 1 ? syn_uni(&r, 2.0, 3.5)
                     : variant == 2 ? syn_uni(&r, 0.6, 1.0) : syn_uni(&r, 1.0, 2.2);
                o->h = variant == 0 ? syn_uni(&r, 1.4, 2.6)
                     : variant == 1 ? syn_uni(&r, 2.3, 2.9)
                     : variant == 2 ? syn_uni(&r, 0.9, 1.4) : syn_uni(&r, 0.8, 1.7);
                lat = syn_uni(&r, 3.5, 5.5);
                break;
            }
            /* facing angle of fixed planes: about perpendicular to the road, towards it */
            double ang = syn_uni(&r, -0.9, 0.9);
            if (!o->billboard && kind == MMM_SYNTH_BOX)
                lat += 0.5 * o->w * fabs(cos(ang)) + 0.3;
            if (lat > fac_off - 1.5)
                lat = fac_off - 1.5;
            o->z0 = 0.0;
            syn_place(s, o, t, sg * lat);
            /* +u = the road's right vector (seen from an oncoming camera), turned by ang */
            o->dir = o->road_yaw - SYN_PI / 2.0 + (kind == MMM_SYNTH_SIGN ? 0.3 * ang : ang);
            if (syn_obj_textures(s, g, o, variant, panel))
                g->nobj++;
        }
    }
    /* season edits of the geometry (never the route): autumn removes or moves small objects */
    for (uint32_t i = 0; i < g->nobj; i++) {
        syn_obj_t *o = &g->obj[i];
        if (s->cfg.season != 2 || o->kind == MMM_SYNTH_FACADE || o->kind == MMM_SYNTH_TREE)
            continue;
        mmm_rng_t q;
        syn_rng(&q, s->cfg.seed, SYN_TAG_SEASON, o->id);
        double u = mmm_rng_unit(&q);
        if (u < 0.18) {
            o->present = 0;
        } else if (u < 0.33) {
            double d = syn_uni(&q, 0.6, 1.6) * (mmm_rng_unit(&q) < 0.5 ? -1.0 : 1.0);
            o->x += cos(o->road_yaw) * d;
            o->y += sin(o->road_yaw) * d;
        }
    }
}

static void syn_world_update(mmm_synth_t *s, double s_cam)
{
    int64_t k_lo = (int64_t)floor((s_cam - SYN_SEG_LEN_M) / SYN_SEG_LEN_M);
    int64_t k_hi = (int64_t)floor((s_cam + s->cfg.view_dist_m) / SYN_SEG_LEN_M) + 1;
    if (k_lo < 0)
        k_lo = 0;
    if (k_lo > s->seg_lo)
        s->seg_lo = k_lo;
    if (s->seg_hi < s->seg_lo)
        s->seg_hi = s->seg_lo;
    syn_route_extend(s, (double)k_hi * SYN_SEG_LEN_M + 20.0, s_cam);
    while (s->seg_hi < k_hi) {
        /* the ring holds (view / seg) + 2 <= SYN_SEG_RING segments (config check) */
        if (s->seg_hi - s->seg_lo >= (int64_t)SYN_SEG_RING)
            s->seg_lo++;
        syn_gen_segment(s, s->seg_hi);
        s->seg_hi++;
    }
}

/* ---- camera ------------------------------------------------------------------------------ */

typedef struct syn_cam {
    double cx, cy, cz;     /* centre */
    double fx_, fy_;       /* forward (horizontal) */
    double rx, ry;         /* right */
} syn_cam_t;

static void syn_cam_make(const mmm_synth_t *s, const mmm_synth_pose_t *p, syn_cam_t *c)
{
    c->cx = p->x_m;
    c->cy = p->y_m;
    c->cz = s->cfg.cam_height_m;
    c->fx_ = cos(p->yaw_rad);
    c->fy_ = sin(p->yaw_rad);
    c->rx = c->fy_;
    c->ry = -c->fx_;
}

/* camera frame: X right, Y down, Z forward */
static void syn_cam_point(const syn_cam_t *c, double x, double y, double z, double *X, double *Y,
                          double *Z)
{
    double dx = x - c->cx, dy = y - c->cy;
    *X = dx * c->rx + dy * c->ry;
    *Y = c->cz - z;
    *Z = dx * c->fx_ + dy * c->fy_;
}

void mmm_synth_project(const mmm_synth_t *s, const mmm_synth_pose_t *pose, const double p[3],
                       double *u, double *v, double *depth)
{
    syn_cam_t c;
    syn_cam_make(s, pose, &c);
    double X, Y, Z;
    syn_cam_point(&c, p[0], p[1], p[2], &X, &Y, &Z);
    *depth = Z;
    double iz = fabs(Z) > 1e-12 ? 1.0 / Z : 1e12;
    *u = s->cfg.fx_px * X * iz + s->cfg.cx_px;
    *v = s->cfg.fy_px * Y * iz + s->cfg.cy_px;
}

/* ---- ground and sky ---------------------------------------------------------------------- */

static void syn_ground_init(mmm_synth_t *s)
{
    const int N = 1 << SYN_GROUND_LOG2;
    syn_tex_t t = {s->ground[0], NULL, NULL, N, N};
    mmm_rng_t r;
    syn_rng(&r, s->cfg.seed, SYN_TAG_GROUND, 0);
    uint8_t asphalt[3] = {92, 94, 98};
    if (s->cfg.season == 1) {
        asphalt[0] = 80; asphalt[1] = 80; asphalt[2] = 80;
    }
    t_rect_noisy(&t, 0, 0, N, N, asphalt, 16, &r);
    double ppm = N / SYN_GROUND_TILE_M;
    for (int k = 0; k < 14; k++) { /* patches */
        int x0 = syn_int(&r, 0, N - 1), y0 = syn_int(&r, 0, N - 1);
        int j = syn_int(&r, -18, 18);
        uint8_t c[3] = {syn_clamp8(asphalt[0] + j), syn_clamp8(asphalt[1] + j),
                        syn_clamp8(asphalt[2] + j)};
        int w = (int)(syn_uni(&r, 0.3, 1.5) * ppm), h = (int)(syn_uni(&r, 0.3, 1.5) * ppm);
        if (x0 + w < N && y0 + h < N)
            t_rect_noisy(&t, x0, y0, x0 + w, y0 + h, c, 14, &r);
    }
    for (int k = 0; k < N * N / 90; k++) { /* aggregate */
        int x = syn_int(&r, 0, N - 2), y = syn_int(&r, 0, N - 2);
        uint8_t c = (uint8_t)syn_int(&r, 40, 170);
        uint8_t cc[3] = {c, c, c};
        t_rect(&t, x, y, x + syn_int(&r, 1, 2), y + syn_int(&r, 1, 2), cc);
    }
    for (int k = 0; k < 10; k++) { /* cracks */
        double x = syn_uni(&r, 0, N), y = syn_uni(&r, 0, N), a = syn_uni(&r, 0, 2 * SYN_PI);
        int len = syn_int(&r, 40, 200);
        for (int i = 0; i < len; i++) {
            a += syn_uni(&r, -0.4, 0.4);
            x += cos(a);
            y += sin(a);
            if (x < 0 || y < 0 || x >= N - 1 || y >= N - 1)
                break;
            t_rect(&t, (int)x, (int)y, (int)x + 2, (int)y + 2, k_dark);
        }
    }
    for (int k = 0; k < 3; k++) { /* paint marks */
        int x0 = syn_int(&r, 0, N - 80), y0 = syn_int(&r, 0, N - 30);
        uint8_t pc[3] = {200, 205, 210};
        t_rect_noisy(&t, x0, y0, x0 + syn_int(&r, 20, 70), y0 + syn_int(&r, 6, 24), pc, 12, &r);
    }
    if (s->cfg.season == 2) { /* fallen leaves */
        static const uint8_t leaf[][3] = {{30, 110, 210}, {20, 70, 180}, {40, 160, 220},
                                          {30, 60, 120}};
        for (int k = 0; k < N * N / 260; k++)
            t_ellipse(&t, syn_uni(&r, 3, N - 4), syn_uni(&r, 3, N - 4), syn_uni(&r, 1.5, 3.5),
                      syn_uni(&r, 1.0, 2.5), leaf[mmm_rng_below(&r, 4)], -1);
    }
    if (!s->season.night)
        syn_grade(s, &t);
    /* mip chain by 2x2 means */
    for (int l = 1; l <= SYN_GROUND_LOG2; l++) {
        int n = N >> l, pn = n * 2;
        const uint8_t *src = s->ground[l - 1];
        uint8_t *dst = s->ground[l];
        for (int y = 0; y < n; y++)
            for (int x = 0; x < n; x++)
                for (int c = 0; c < 3; c++) {
                    int a = src[((2 * y) * pn + 2 * x) * 3 + c] + src[((2 * y) * pn + 2 * x + 1) * 3 + c] +
                            src[((2 * y + 1) * pn + 2 * x) * 3 + c] +
                            src[((2 * y + 1) * pn + 2 * x + 1) * 3 + c];
                    dst[(y * n + x) * 3 + c] = (uint8_t)((a + 2) / 4);
                }
    }
}

static void syn_sky_init(mmm_synth_t *s)
{
    const syn_season_t *S = &s->season;
    double cy = s->cfg.cy_px;
    for (uint32_t v = 0; v < s->H; v++) {
        double f = cy > 0 ? fmin(1.0, fmax(0.0, v / cy)) : 1.0;
        f = f * f;
        for (int c = 0; c < 3; c++)
            s->sky_rows[v * 3 + c] = syn_clamp8(S->sky_top[c] + f * (S->sky_horizon[c] - S->sky_top[c]));
    }
    for (uint32_t u = 0; u < s->W; u++) {
        double xn = (u - s->cfg.cx_px) / s->cfg.fx_px;
        s->col_xn[u] = (float)xn;
        s->col_lat[u] = (uint16_t)(256.0 / (1.0 + 3.0 * xn * xn));
    }
}

static void syn_render_background(mmm_synth_t *s, const syn_cam_t *c)
{
    const uint32_t W = s->W, H = s->H;
    const double fx = s->cfg.fx_px, fy = s->cfg.fy_px, cy = s->cfg.cy_px;
    const double hcam = s->cfg.cam_height_m, ppm0 = (1 << SYN_GROUND_LOG2) / SYN_GROUND_TILE_M;
    const int night = s->season.night;
    for (uint32_t v = 0; v < H; v++) {
        uint8_t *row = s->frame + (size_t)v * W * 3;
        double yn = (v - cy) / fy;
        double t = yn > 1e-9 ? hcam / yn : 1e30;
        if (yn <= 1e-9) { /* sky */
            const uint8_t *sc = s->sky_rows + (size_t)v * 3;
            for (uint32_t u = 0; u < W; u++)
                memcpy(row + u * 3, sc, 3);
            continue;
        }
        if (t > SYN_GROUND_FAR_M) { /* haze band just below the horizon */
            if (night) {
                memset(row, 6, (size_t)W * 3);
            } else {
                for (uint32_t u = 0; u < W; u++)
                    memcpy(row + u * 3, s->season.sky_horizon, 3);
            }
            continue;
        }
        /* mip level from the footprint (geometric mean of the two axes) */
        double fh = t / fx, fv = t * t / (hcam * fy);
        double foot = sqrt(fh * fv) * ppm0;
        int lvl = foot > 1.0 ? (int)floor(log2(foot)) : 0;
        if (lvl > SYN_GROUND_LOG2)
            lvl = SYN_GROUND_LOG2;
        const uint8_t *tex = s->ground[lvl];
        const int n = (1 << SYN_GROUND_LOG2) >> lvl;
        const double scale = ppm0 / (1 << lvl);
        /* world point of column u: C + t * (f + xn * r), linear in u */
        double ax = (c->cx + t * c->fx_) * scale, ay = (c->cy + t * c->fy_) * scale;
        double bx = t * c->rx * scale, by = t * c->ry * scale;
        const int mask = n - 1;
        int gain = 256;
        if (night) {
            double g = 0.04 + 0.95 / (1.0 + (t / 6.0) * (t / 6.0));
            gain = (int)(g * 256.0);
        }
        for (uint32_t u = 0; u < W; u++) {
            double xn = s->col_xn[u];
            double gx = ax + bx * xn, gy = ay + by * xn;
            int ix = (int)floor(gx) & mask, iy = (int)floor(gy) & mask;
            const uint8_t *p = tex + ((size_t)iy * n + ix) * 3;
            uint8_t *d = row + u * 3;
            if (!night) {
                d[0] = p[0];
                d[1] = p[1];
                d[2] = p[2];
            } else {
                int gg = (gain * s->col_lat[u]) >> 8;
                int b = (p[0] * gg) >> 8, gr = (p[1] * gg) >> 8, rr = (p[2] * gg) >> 8;
                d[0] = (uint8_t)(b > 255 ? 255 : b);
                d[1] = (uint8_t)(gr > 255 ? 255 : gr);
                d[2] = (uint8_t)(rr > 255 ? 255 : rr);
            }
        }
    }
}

/* ---- objects ------------------------------------------------------------------------------ */

/* Area of the polygon quad clipped to [0, W-1] x [0, H-1] (Sutherland-Hodgman). */
static double syn_clipped_area(const float *q, double W, double H)
{
    double a[16][2], b[16][2];
    int n = 4;
    for (int i = 0; i < 4; i++) {
        a[i][0] = q[2 * i];
        a[i][1] = q[2 * i + 1];
    }
    for (int e = 0; e < 4; e++) {
        int m = 0;
        for (int i = 0; i < n; i++) {
            const double *p = a[i], *r = a[(i + 1) % n];
            double dp, dr;
            switch (e) {
            case 0: dp = p[0]; dr = r[0]; break;
            case 1: dp = W - 1 - p[0]; dr = W - 1 - r[0]; break;
            case 2: dp = p[1]; dr = r[1]; break;
            default: dp = H - 1 - p[1]; dr = H - 1 - r[1]; break;
            }
            if (dp >= 0 && m < 16) {
                b[m][0] = p[0];
                b[m][1] = p[1];
                m++;
            }
            if ((dp >= 0) != (dr >= 0) && m < 16) {
                double f = dp / (dp - dr);
                b[m][0] = p[0] + f * (r[0] - p[0]);
                b[m][1] = p[1] + f * (r[1] - p[1]);
                m++;
            }
        }
        n = m;
        memcpy(a, b, sizeof(double) * 2 * (size_t)m);
        if (n < 3)
            return 0.0;
    }
    double area = 0.0;
    for (int i = 0; i < n; i++)
        area += a[i][0] * a[(i + 1) % n][1] - a[(i + 1) % n][0] * a[i][1];
    return fabs(area) * 0.5;
}

static double syn_obj_dir(const syn_obj_t *o, const syn_cam_t *c)
{
    if (!o->billboard)
        return o->dir;
    double dx = o->x - c->cx, dy = o->y - c->cy;
    return atan2(dy, dx) - SYN_PI / 2.0;
}

/* Clip, project and set up the draw of one object; 0 when it is not in view. */
static int syn_prepare(const mmm_synth_t *s, const syn_cam_t *c, syn_obj_t *o, syn_draw_t *d)
{
    const double fx = s->cfg.fx_px, fy = s->cfg.fy_px, cx = s->cfg.cx_px, cy = s->cfg.cy_px;
    double dx = o->x - c->cx, dy = o->y - c->cy;
    double dist = sqrt(dx * dx + dy * dy);
    if (dist > s->cfg.view_dist_m)
        return 0;
    double dir = syn_obj_dir(o, c);
    double ex = cos(dir), ey = sin(dir);
    double sx = o->w / o->tw, sy = o->h / o->th;
    double Lx = o->x - ex * o->w * 0.5, Ly = o->y - ey * o->w * 0.5;
    double ZL = (Lx - c->cx) * c->fx_ + (Ly - c->cy) * c->fy_;
    double dZ = sx * (ex * c->fx_ + ey * c->fy_); /* depth change per texture column */
    /* columns with depth >= near: ZL + col * dZ >= near */
    double a = o->cu0, b = o->cu1;
    if (fabs(dZ) < 1e-12) {
        if (ZL < SYN_NEAR_M)
            return 0;
    } else {
        double cut = (SYN_NEAR_M - ZL) / dZ;
        if (dZ > 0) {
            if (cut > a) a = cut;
        } else {
            if (cut < b) b = cut;
        }
    }
    double ca = ceil(a), cb = floor(b);
    if (cb - ca < 1.0)
        return 0;
    uint32_t c0 = (uint32_t)ca, c1 = (uint32_t)cb;
    /* content quad corners (texture edge coordinates) -> camera -> image */
    double ztop = o->z0 + o->h - o->cv0 * sy, zbot = o->z0 + o->h - o->cv1 * sy;
    double cols[2] = {(double)c0, (double)c1};
    double X[2], Z[2];
    for (int i = 0; i < 2; i++) {
        double px = Lx + ex * cols[i] * sx, py = Ly + ey * cols[i] * sx, Y;
        syn_cam_point(c, px, py, 0.0, &X[i], &Y, &Z[i]);
        if (Z[i] < SYN_NEAR_M * 0.5)
            return 0;
    }
    double Yt = c->cz - ztop, Yb = c->cz - zbot;
    float *q = d->quad;
    q[0] = (float)(fx * X[0] / Z[0] + cx); q[1] = (float)(fy * Yt / Z[0] + cy);
    q[2] = (float)(fx * X[1] / Z[1] + cx); q[3] = (float)(fy * Yt / Z[1] + cy);
    q[4] = (float)(fx * X[1] / Z[1] + cx); q[5] = (float)(fy * Yb / Z[1] + cy);
    q[6] = (float)(fx * X[0] / Z[0] + cx); q[7] = (float)(fy * Yb / Z[0] + cy);
    double x0 = q[0], x1 = q[0], y0 = q[1], y1 = q[1];
    for (int i = 1; i < 4; i++) {
        x0 = fmin(x0, q[2 * i]); x1 = fmax(x1, q[2 * i]);
        y0 = fmin(y0, q[2 * i + 1]); y1 = fmax(y1, q[2 * i + 1]);
    }
    double Wm = s->W - 1.0, Hm = s->H - 1.0;
    if (x1 < 0 || y1 < 0 || x0 > Wm || y0 > Hm)
        return 0;
    if (x1 - x0 < 0.5 || y1 - y0 < 0.5)
        return 0;
    d->bbox[0] = (float)fmax(0.0, x0);
    d->bbox[1] = (float)fmax(0.0, y0);
    d->bbox[2] = (float)fmin(Wm, x1);
    d->bbox[3] = (float)fmin(Hm, y1);
    int rx0 = (int)floor(d->bbox[0]), ry0 = (int)floor(d->bbox[1]);
    int rx1 = (int)ceil(d->bbox[2]) + 1, ry1 = (int)ceil(d->bbox[3]) + 1;
    if (rx1 > (int)s->W) rx1 = (int)s->W;
    if (ry1 > (int)s->H) ry1 = (int)s->H;
    d->roi[0] = rx0;
    d->roi[1] = ry0;
    d->roi[2] = rx1 - rx0;
    d->roi[3] = ry1 - ry0;
    if (d->roi[2] <= 0 || d->roi[3] <= 0)
        return 0;
    /* homography of the column-cropped texture: pixel (i, j) centre at column c0 + i + 0.5,
     * row j + 0.5; camera coords = A * i + B * j + Cc */
    double Ax = sx * (ex * c->rx + ey * c->ry), Az = dZ;
    double By = sy;
    double TLx, TLy, TLz;
    syn_cam_point(c, Lx, Ly, o->z0 + o->h, &TLx, &TLy, &TLz);
    double Cx = TLx + (c0 + 0.5) * Ax, Cy = TLy + 0.5 * By, Cz = TLz + (c0 + 0.5) * Az;
    d->H[0] = fx * Ax + cx * Az; d->H[1] = 0.0; d->H[2] = fx * Cx + cx * Cz;
    d->H[3] = cy * Az;           d->H[4] = fy * By; d->H[5] = fy * Cy + cy * Cz;
    d->H[6] = Az;                d->H[7] = 0.0; d->H[8] = Cz;
    d->o = o;
    d->dist = dist;
    d->X0 = X[0]; d->Z0 = Z[0]; d->X1 = X[1]; d->Z1 = Z[1];
    d->u0 = fmin(q[0], q[2]);
    d->u1 = fmax(q[0], q[2]);
    d->c0 = c0;
    d->c1 = c1;
    d->area = syn_clipped_area(q, s->W, s->H);
    d->visible = 0;
    d->done = 0;
    return 1;
}

/* Depth along the image column u of the top-view segment of d. */
static double syn_depth_at(const mmm_synth_t *s, const syn_draw_t *d, double u)
{
    double xn = (u - s->cfg.cx_px) / s->cfg.fx_px;
    /* ray (xn, 1) * lambda meets P0 + t (P1 - P0) */
    double ex = d->X1 - d->X0, ez = d->Z1 - d->Z0;
    double den = xn * ez - ex;
    if (fabs(den) < 1e-12)
        return 0.5 * (d->Z0 + d->Z1);
    double lam = (d->X0 * ez - d->Z0 * ex) / den;
    return lam;
}

/* Painter's order: a must be drawn before b when both cover a common image column and a is
 * farther there. Kahn's algorithm, taking the farthest ready object first; a cycle (crossing
 * planes) is broken by taking the farthest remaining one. */
static void syn_order(mmm_synth_t *s)
{
    uint32_t n = s->ndraw;
    uint8_t *bef = s->before;
    memset(bef, 0, (size_t)n * n);
    uint32_t indeg[SYN_MAX_DRAW];
    memset(indeg, 0, sizeof indeg);
    for (uint32_t i = 0; i < n; i++)
        for (uint32_t j = i + 1; j < n; j++) {
            const syn_draw_t *a = &s->draw[i], *b = &s->draw[j];
            if (a->bbox[0] > b->bbox[2] || b->bbox[0] > a->bbox[2] || a->bbox[1] > b->bbox[3] ||
                b->bbox[1] > a->bbox[3])
                continue;
            double lo = fmax(a->u0, b->u0), hi = fmin(a->u1, b->u1);
            if (hi < lo)
                continue;
            double um = 0.5 * (lo + hi);
            double za = syn_depth_at(s, a, um), zb = syn_depth_at(s, b, um);
            if (za > zb) { /* a farther: a before b */
                bef[i * n + j] = 1;
                indeg[j]++;
            } else {
                bef[j * n + i] = 1;
                indeg[i]++;
            }
        }
    for (uint32_t k = 0; k < n; k++) {
        int best = -1, best_ready = 0;
        for (uint32_t i = 0; i < n; i++) {
            const syn_draw_t *d = &s->draw[i];
            if (d->done)
                continue;
            int ready = indeg[i] == 0;
            if (best < 0 || (ready && !best_ready) ||
                (ready == best_ready &&
                 (d->dist > s->draw[best].dist ||
                  (d->dist == s->draw[best].dist && d->o->id < s->draw[best].o->id)))) {
                best = (int)i;
                best_ready = ready;
            }
        }
        s->draw[best].done = 1;
        s->draw[best].order = k;
        s->order_idx[k] = (uint32_t)best;
        for (uint32_t j = 0; j < n; j++)
            if (bef[(uint32_t)best * n + j] && indeg[j] > 0)
                indeg[j]--;
    }
}

static int syn_cmp_near(const void *pa, const void *pb)
{
    const syn_draw_t *a = *(const syn_draw_t *const *)pa, *b = *(const syn_draw_t *const *)pb;
    if (a->dist < b->dist) return -1;
    if (a->dist > b->dist) return 1;
    return a->o->id < b->o->id ? -1 : a->o->id > b->o->id;
}

static mmm_status_t syn_render_objects(mmm_synth_t *s, const syn_cam_t *c)
{
    s->ndraw = 0;
    for (int64_t k = s->seg_lo; k < s->seg_hi; k++) {
        syn_seg_t *g = &s->seg[(uint64_t)k % SYN_SEG_RING];
        for (uint32_t i = 0; i < g->nobj; i++) {
            syn_obj_t *o = &g->obj[i];
            if (!o->present || s->ndraw >= SYN_MAX_DRAW)
                continue;
            if (syn_prepare(s, c, o, &s->draw[s->ndraw]))
                s->ndraw++;
        }
    }
    syn_order(s);
    memset(s->idmap, 0, (size_t)s->W * s->H * sizeof(uint16_t));
    mmm_img_u8_mut_t fr = {s->W, s->H, s->W * 3, 3, s->frame};
    for (uint32_t k = 0; k < s->ndraw; k++) {
        syn_draw_t *d = &s->draw[s->order_idx[k]];
        const syn_obj_t *o = d->o;
        mmm_img_u8_t tex = {d->c1 - d->c0, o->th, o->tw * 3, 3, o->tex + (size_t)d->c0 * 3};
        mmm_img_u8_t mask = {d->c1 - d->c0, o->th, o->tw, 1, o->mask ? o->mask + d->c0 : NULL};
        mmm_status_t st = mmm_cv_synth_warp(s->cv, &tex, o->mask ? &mask : NULL, d->H, d->roi, &fr);
        if (st != MMM_OK)
            return st;
        st = mmm_cv_synth_fill_poly_u16(s->idmap, s->W, s->H, s->W, d->quad, 4,
                                        (uint16_t)(s->order_idx[k] + 1));
        if (st != MMM_OK)
            return st;
    }
    size_t npx = (size_t)s->W * s->H;
    for (size_t i = 0; i < npx; i++)
        if (s->idmap[i])
            s->draw[s->idmap[i] - 1].visible++;
    return MMM_OK;
}

static void syn_postprocess(mmm_synth_t *s, uint32_t frame)
{
    if (s->season.noise_sd > 0.0) {
        mmm_rng_t r;
        syn_rng(&r, s->cfg.seed, SYN_TAG_FRAME, frame);
        const int8_t *nz = s->noise + mmm_rng_below(&r, SYN_NOISE_PAD);
        size_t n = (size_t)s->W * s->H * 3;
        uint8_t *p = s->frame;
        for (size_t i = 0; i < n; i++) {
            int v = p[i] + nz[i];
            p[i] = (uint8_t)(v < 0 ? 0 : v > 255 ? 255 : v);
        }
    }
}

/* ---- lifecycle ------------------------------------------------------------------------------ */

/* Write every page of a block (volatile, so that the compiler cannot turn malloc + memset
 * into calloc): the memory is resident from the start and use does not grow later. */
static void syn_touch(void *p, size_t n)
{
    volatile uint8_t *v = p;
    for (size_t i = 0; i < n; i += 4096)
        v[i] = 0;
    if (n)
        v[n - 1] = 0;
}

mmm_status_t mmm_synth_create(const mmm_synth_config_t *cfg, mmm_synth_t **out)
{
    if (!out)
        return MMM_E_INVAL;
    *out = NULL;
    mmm_status_t st = mmm_synth_config_check(cfg);
    if (st != MMM_OK)
        return st;
    mmm_synth_t *s = malloc(sizeof *s);
    if (!s)
        return MMM_E_NOMEM;
    memset(s, 0, sizeof *s);
    syn_touch(s, sizeof *s);
    s->cfg = *cfg;
    s->W = cfg->width_px;
    s->H = cfg->height_px;
    size_t npx = (size_t)s->W * s->H;
    st = MMM_E_NOMEM;
    for (uint32_t i = 0; i < SYN_SEG_RING; i++) {
        s->seg[i].k = -1;
        s->seg[i].mem = malloc(SYN_SEG_TEX_BYTES);
        if (!s->seg[i].mem)
            goto fail;
        /* touch the whole block now: memory use is fixed from the first frame on */
        syn_touch(s->seg[i].mem, SYN_SEG_TEX_BYTES);
        if (mmm_arena_init(&s->seg[i].arena, s->seg[i].mem, SYN_SEG_TEX_BYTES) != MMM_OK)
            goto fail;
    }
    for (int l = 0; l <= SYN_GROUND_LOG2; l++) {
        size_t n = (size_t)(1u << (SYN_GROUND_LOG2 - l));
        s->ground[l] = malloc(n * n * 3);
        if (!s->ground[l])
            goto fail;
    }
    s->sky_rows = malloc((size_t)s->H * 3);
    s->col_xn = malloc(sizeof(float) * s->W);
    s->col_lat = malloc(sizeof(uint16_t) * s->W);
    s->noise = malloc(npx * 3 + SYN_NOISE_PAD);
    s->emis = malloc((size_t)SYN_TEX_MAX_W * SYN_TEX_MAX_H);
    s->frame = calloc(npx * 3, 1);
    s->idmap = calloc(npx, sizeof(uint16_t));
    s->before = calloc((size_t)SYN_MAX_DRAW * SYN_MAX_DRAW, 1);
    if (!s->sky_rows || !s->col_xn || !s->col_lat || !s->noise || !s->emis || !s->frame ||
        !s->idmap || !s->before)
        goto fail;
    memset(s->before, 0, (size_t)SYN_MAX_DRAW * SYN_MAX_DRAW);
    syn_touch(s->emis, (size_t)SYN_TEX_MAX_W * SYN_TEX_MAX_H);
    syn_touch(s->frame, npx * 3);
    syn_touch(s->idmap, npx * sizeof(uint16_t));
    syn_touch(s->before, (size_t)SYN_MAX_DRAW * SYN_MAX_DRAW);
    st = mmm_cv_synth_create(s->W, s->H, &s->cv);
    if (st != MMM_OK)
        goto fail;
    syn_season_init(&s->season, cfg->season);
    {
        mmm_rng_t r;
        syn_rng(&r, cfg->seed, SYN_TAG_NOISE, cfg->season);
        double sd = s->season.noise_sd;
        for (size_t i = 0; i < npx * 3 + SYN_NOISE_PAD; i++) {
            double v = sd * mmm_rng_normal(&r);
            s->noise[i] = (int8_t)(v < -127 ? -127 : v > 127 ? 127 : lround(v));
        }
    }
    syn_ground_init(s);
    syn_sky_init(s);
    syn_rng(&s->odom_rng, cfg->seed, SYN_TAG_ODOM, cfg->season);
    s->seg_lo = s->seg_hi = 0;
    s->piece_lo = s->piece_hi = 0;
    s->frame_index = 0;
    *out = s;
    return MMM_OK;
fail:
    mmm_synth_destroy(s);
    return st;
}

void mmm_synth_destroy(mmm_synth_t *s)
{
    if (!s)
        return;
    mmm_cv_synth_destroy(s->cv);
    free(s->before);
    free(s->idmap);
    free(s->frame);
    free(s->emis);
    free(s->noise);
    free(s->col_lat);
    free(s->col_xn);
    free(s->sky_rows);
    for (int l = SYN_GROUND_LOG2; l >= 0; l--)
        free(s->ground[l]);
    for (uint32_t i = SYN_SEG_RING; i-- > 0;)
        free(s->seg[i].mem);
    free(s);
}

mmm_status_t mmm_synth_step(mmm_synth_t *s, mmm_synth_frame_t *out)
{
    if (!s || !out)
        return MMM_E_INVAL;
    uint32_t i = s->frame_index;
    double sm = i * s->cfg.speed_mps / s->cfg.fps;
    syn_world_update(s, sm);
    mmm_synth_pose_t gt;
    mmm_status_t st = mmm_synth_route_pose(s, sm, &gt);
    if (st != MMM_OK)
        return MMM_E_BACKEND; /* internal: the route is extended ahead of the camera */
    s->cam = gt;
    /* odometry: integrated noisy increments */
    if (i == 0) {
        s->odom = gt;
    } else {
        double ds = sm - s->prev_gt.s_m;
        double dyaw = syn_wrap_pi(gt.yaw_rad - s->prev_gt.yaw_rad);
        if (s->cfg.odom_noise > 0.0) {
            ds *= 1.0 + s->cfg.odom_noise * mmm_rng_normal(&s->odom_rng);
            dyaw += 0.1 * s->cfg.odom_noise * mmm_rng_normal(&s->odom_rng);
            double ym = s->odom.yaw_rad + 0.5 * dyaw;
            s->odom.x_m += ds * cos(ym);
            s->odom.y_m += ds * sin(ym);
            s->odom.yaw_rad = syn_wrap_pi(s->odom.yaw_rad + dyaw);
            s->odom.s_m += ds;
        } else {
            s->odom = gt;
        }
    }
    s->prev_gt = gt;
    syn_cam_t c;
    syn_cam_make(s, &gt, &c);
    syn_render_background(s, &c);
    st = syn_render_objects(s, &c);
    if (st != MMM_OK)
        return st;
    if (s->season.blur_sd > 0.0) {
        mmm_img_u8_mut_t fr = {s->W, s->H, s->W * 3, 3, s->frame};
        st = mmm_cv_synth_blur(s->cv, &fr, s->season.blur_sd);
        if (st != MMM_OK)
            return st;
    }
    syn_postprocess(s, i);
    /* boxes: visible objects, nearest first */
    const syn_draw_t *vis[SYN_MAX_DRAW];
    uint32_t nv = 0;
    for (uint32_t k = 0; k < s->ndraw; k++) {
        const syn_draw_t *d = &s->draw[k];
        if (d->visible >= 20 && d->visible >= 0.15 * d->area)
            vis[nv++] = d;
    }
    qsort(vis, nv, sizeof vis[0], syn_cmp_near);
    out->nboxes = nv < MMM_SYNTH_MAX_BOXES ? nv : MMM_SYNTH_MAX_BOXES;
    for (uint32_t k = 0; k < out->nboxes; k++) {
        const syn_draw_t *d = vis[k];
        mmm_synth_box_t *b = &out->boxes[k];
        b->x_px = d->bbox[0];
        b->y_px = d->bbox[1];
        b->w_px = d->bbox[2] - d->bbox[0];
        b->h_px = d->bbox[3] - d->bbox[1];
        b->object_id = d->o->id;
        b->dist_m = (float)d->dist;
    }
    out->index = i;
    out->utime = s->cfg.start_utime + llround(i * 1e6 / s->cfg.fps);
    out->image.width = s->W;
    out->image.height = s->H;
    out->image.stride = s->W * 3;
    out->image.channels = 3;
    out->image.data = s->frame;
    out->gt = gt;
    out->odom = s->odom;
    s->frame_index++;
    return MMM_OK;
}

/* ---- world queries (internal header) ------------------------------------------------------- */

mmm_status_t mmm_synth_find_object(const mmm_synth_t *s, uint32_t id, mmm_synth_object_info_t *out)
{
    if (!s || !out)
        return MMM_E_INVAL;
    for (int64_t k = s->seg_lo; k < s->seg_hi; k++) {
        const syn_seg_t *g = &s->seg[(uint64_t)k % SYN_SEG_RING];
        for (uint32_t i = 0; i < g->nobj; i++) {
            const syn_obj_t *o = &g->obj[i];
            if (o->id != id)
                continue;
            double sy = o->h / o->th, sx = o->w / o->tw;
            double uc = 0.5 * (o->cu0 + o->cu1) * sx - 0.5 * o->w; /* 0 for billboards */
            double dir = o->billboard ? 0.0 : o->dir;
            out->id = o->id;
            out->kind = o->kind;
            out->centre_m[0] = o->x + cos(dir) * uc;
            out->centre_m[1] = o->y + sin(dir) * uc;
            out->centre_m[2] = o->z0 + o->h - 0.5 * (o->cv0 + o->cv1) * sy;
            out->width_m = o->w;
            out->height_m = o->h;
            out->present = o->present;
            return MMM_OK;
        }
    }
    return MMM_E_INVAL;
}

uint32_t mmm_synth_live_objects(const mmm_synth_t *s)
{
    uint32_t n = 0;
    for (int64_t k = s->seg_lo; k < s->seg_hi; k++)
        n += s->seg[(uint64_t)k % SYN_SEG_RING].nobj;
    return n;
}

uint32_t mmm_synth_drawn_objects(const mmm_synth_t *s)
{
    return s->ndraw;
}

size_t mmm_synth_arena_peak(const mmm_synth_t *s, size_t *cap, uint64_t *dropped)
{
    size_t peak = 0;
    for (uint32_t i = 0; i < SYN_SEG_RING; i++)
        if (s->seg[i].arena.peak > peak)
            peak = s->seg[i].arena.peak;
    if (cap)
        *cap = SYN_SEG_TEX_BYTES;
    if (dropped)
        *dropped = s->dropped_objects;
    return peak;
}

/* ---- log writer ------------------------------------------------------------------------------ */

static mmm_status_t syn_write_event(lcm_eventlog_t *log, const char *ch, int64_t utime,
                                    void *buf, int len)
{
    lcm_eventlog_event_t ev;
    memset(&ev, 0, sizeof ev);
    ev.timestamp = utime;
    ev.channellen = (int32_t)strlen(ch);
    ev.datalen = len;
    ev.channel = (char *)ch;
    ev.data = buf;
    return lcm_eventlog_write_event(log, &ev) == 0 ? MMM_OK : MMM_E_IO;
}

mmm_status_t mmm_synth_write_log(const mmm_synth_config_t *cfg, const mmm_synth_channels_t *chn,
                                 const char *path, mmm_synth_progress_fn progress, void *user)
{
    if (!cfg || !path)
        return MMM_E_INVAL;
    mmm_synth_channels_t ch;
    if (chn)
        ch = *chn;
    else
        mmm_synth_channels_default(&ch);
    const char *names[4] = {ch.camera, ch.pose, ch.gt, ch.boxes};
    for (int i = 0; i < 4; i++)
        if (!names[i] || !names[i][0] || strlen(names[i]) > 63) {
            mmm_logf(cfg->log, cfg->log_user, MMM_LOG_ERROR, "channel names must be 1..63 bytes");
            return MMM_E_INVAL;
        }
    mmm_synth_t *s = NULL;
    mmm_status_t st = mmm_synth_create(cfg, &s);
    if (st != MMM_OK)
        return st;
    char tmp[4096];
    int created = 0;
    lcm_eventlog_t *log = NULL;
    uint8_t *buf = NULL, *jpg = NULL;
    mmm_synth_frame_t *fr = NULL;
    if (snprintf(tmp, sizeof tmp, "%s.tmp", path) >= (int)sizeof tmp) {
        st = MMM_E_INVAL;
        goto fail;
    }
    size_t raw = (size_t)cfg->width_px * cfg->height_px * 3;
    size_t cap = raw + 1024;
    buf = malloc(cap);
    jpg = cfg->jpeg_quality > 0 ? malloc(raw + 1024) : NULL;
    fr = malloc(sizeof *fr);
    if (!buf || (cfg->jpeg_quality > 0 && !jpg) || !fr) {
        st = MMM_E_NOMEM;
        goto fail;
    }
    log = lcm_eventlog_create(tmp, "w");
    if (!log) {
        mmm_logf(cfg->log, cfg->log_user, MMM_LOG_ERROR, "cannot create %s", tmp);
        st = MMM_E_IO;
        goto fail;
    }
    created = 1;
    for (uint32_t i = 0; i < cfg->frames; i++) {
        st = mmm_synth_step(s, fr);
        if (st != MMM_OK)
            goto fail;
        mmm_msg_image_t img;
        memset(&img, 0, sizeof img);
        img.utime = fr->utime;
        img.width = (int32_t)fr->image.width;
        img.height = (int32_t)fr->image.height;
        if (cfg->jpeg_quality > 0) {
            size_t n = 0;
            st = mmm_cv_synth_encode_jpeg(s->cv, &fr->image, cfg->jpeg_quality, jpg, raw + 1024, &n);
            if (st != MMM_OK)
                goto fail;
            img.row_stride = 0;
            img.pixelformat = MMM_PIXFMT_MJPEG;
            img.size = (int32_t)n;
            img.data = jpg;
        } else {
            img.row_stride = (int32_t)fr->image.stride;
            img.pixelformat = MMM_PIXFMT_BGR;
            img.size = (int32_t)raw;
            img.data = (uint8_t *)fr->image.data;
        }
        img.nmetadata = 0;
        img.metadata = NULL;
        int len = mmm_msg_image_t_encode(buf, 0, (int)cap, &img);
        if (len < 0) {
            st = MMM_E_BACKEND;
            goto fail;
        }
        st = syn_write_event(log, ch.camera, fr->utime, buf, len);
        if (st != MMM_OK)
            goto io_fail;
        const mmm_synth_pose_t *ps[2] = {&fr->odom, &fr->gt};
        const char *pch[2] = {ch.pose, ch.gt};
        for (int k = 0; k < 2; k++) {
            mmm_msg_pose_t p = {fr->utime, (int64_t)i, ps[k]->s_m, ps[k]->x_m, ps[k]->y_m,
                                ps[k]->yaw_rad};
            len = mmm_msg_pose_t_encode(buf, 0, (int)cap, &p);
            if (len < 0) {
                st = MMM_E_BACKEND;
                goto fail;
            }
            st = syn_write_event(log, pch[k], fr->utime, buf, len);
            if (st != MMM_OK)
                goto io_fail;
        }
        mmm_msg_boxes_t bx;
        memset(&bx, 0, sizeof bx);
        bx.utime = fr->utime;
        bx.seq = i;
        bx.nboxes = (int32_t)fr->nboxes;
        for (uint32_t k = 0; k < fr->nboxes; k++) {
            bx.boxes[k].x_px = fr->boxes[k].x_px;
            bx.boxes[k].y_px = fr->boxes[k].y_px;
            bx.boxes[k].w_px = fr->boxes[k].w_px;
            bx.boxes[k].h_px = fr->boxes[k].h_px;
            bx.boxes[k].score = 1.0f;
            bx.boxes[k].class_id = (int32_t)fr->boxes[k].object_id;
        }
        len = mmm_msg_boxes_t_encode(buf, 0, (int)cap, &bx);
        if (len < 0) {
            st = MMM_E_BACKEND;
            goto fail;
        }
        st = syn_write_event(log, ch.boxes, fr->utime, buf, len);
        if (st != MMM_OK)
            goto io_fail;
        if (progress)
            progress(user, i + 1, cfg->frames);
    }
    if (fflush(log->f) != 0 || ferror(log->f)) {
        st = MMM_E_IO;
        goto io_fail;
    }
    lcm_eventlog_destroy(log);
    log = NULL;
    if (rename(tmp, path) != 0) {
        mmm_logf(cfg->log, cfg->log_user, MMM_LOG_ERROR, "cannot rename %s to %s", tmp, path);
        st = MMM_E_IO;
        goto fail;
    }
    created = 0;
    free(fr);
    free(jpg);
    free(buf);
    mmm_synth_destroy(s);
    return MMM_OK;
io_fail:
    mmm_logf(cfg->log, cfg->log_user, MMM_LOG_ERROR, "cannot write %s", tmp);
fail:
    if (log)
        lcm_eventlog_destroy(log);
    if (created)
        remove(tmp);
    free(fr);
    free(jpg);
    free(buf);
    mmm_synth_destroy(s);
    return st;
}
