#include "mmm_report.h"

#include <errno.h>
#include <stdarg.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "mmm_cv_draw.h"
#include "mmm_cv_img.h"
#include "mmm_cv_orb.h"

#define RP_PATH_MAX 4096
#define RP_HIST_BINS 24
#define RP_MONTAGE_MAX 240u
#define RP_MONTAGE_COLS 12u
#define RP_MIN_CROP_PX 32.0f
#define RP_LOG_FLOOR 0.25

static const uint8_t k_black[3] = {0, 0, 0};
static const uint8_t k_grey[3] = {205, 205, 205};
static const uint8_t k_dark[3] = {90, 90, 90};
static const uint8_t k_method_colour[MMM_REPORT_NMETHODS][3] = {
    {40, 40, 220}, {40, 160, 40}, {200, 120, 30}};

/* ---- small helpers -------------------------------------------------------------------- */

mmm_status_t mmm_report_write_atomic(const char *path, const void *buf, size_t len)
{
    if (!path || (len && !buf))
        return MMM_E_INVAL;
    char tmp[RP_PATH_MAX];
    if (snprintf(tmp, sizeof tmp, "%s.tmp.%ld", path, (long)getpid()) >= (int)sizeof tmp)
        return MMM_E_INVAL;
    FILE *f = fopen(tmp, "wb");
    if (!f)
        return MMM_E_IO;
    int ok = fwrite(buf, 1, len, f) == len;
    ok = fflush(f) == 0 && ok;
    ok = fsync(fileno(f)) == 0 && ok;
    ok = fclose(f) == 0 && ok;
    if (!ok || rename(tmp, path) != 0) {
        unlink(tmp);
        return MMM_E_IO;
    }
    return MMM_OK;
}

/* Colour of class c: hues spread by the golden ratio, full saturation, bright. */
static void class_colour(uint32_t c, uint8_t bgr[3])
{
    double h = fmod(0.11 + (double)c * 0.618033988749895, 1.0) * 6.0;
    double s = (c % 3 == 2) ? 0.65 : 0.95, v = (c % 2) ? 0.80 : 0.95;
    int i = (int)floor(h);
    double f = h - i, p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
    double r, g, b;
    switch (i % 6) {
    case 0: r = v; g = t; b = p; break;
    case 1: r = q; g = v; b = p; break;
    case 2: r = p; g = v; b = t; break;
    case 3: r = p; g = q; b = v; break;
    case 4: r = t; g = p; b = v; break;
    default: r = v; g = p; b = q; break;
    }
    bgr[0] = (uint8_t)lround(b * 255);
    bgr[1] = (uint8_t)lround(g * 255);
    bgr[2] = (uint8_t)lround(r * 255);
}

typedef struct canvas {
    mmm_img_u8_mut_t m;
} canvas_t;

static mmm_status_t canvas_new(canvas_t *c, uint32_t w, uint32_t h)
{
    c->m.width = w;
    c->m.height = h;
    c->m.channels = 3;
    c->m.stride = w * 3;
    c->m.data = malloc((size_t)w * h * 3);
    if (!c->m.data)
        return MMM_E_NOMEM;
    memset(c->m.data, 255, (size_t)w * h * 3);
    return MMM_OK;
}

static mmm_status_t canvas_save(canvas_t *c, const char *path)
{
    mmm_img_u8_t v = {c->m.width, c->m.height, c->m.stride, 3, c->m.data};
    uint8_t *png = NULL;
    size_t len = 0;
    mmm_status_t st = mmm_cv_encode(&v, ".png", 0, &png, &len);
    if (st != MMM_OK)
        return st;
    st = mmm_report_write_atomic(path, png, len);
    free(png);
    return st;
}

/* Drawing errors on a canvas are only ever invalid coordinates: ignore them. */
static void line(canvas_t *c, float x0, float y0, float x1, float y1, const uint8_t *col, int t)
{
    (void)!mmm_cv_draw_line(&c->m, x0, y0, x1, y1, col, t);
}
static void dot(canvas_t *c, float x, float y, float r, const uint8_t *col)
{
    (void)!mmm_cv_draw_circle(&c->m, x, y, r, col, -1);
}
static void rect(canvas_t *c, float x, float y, float w, float h, const uint8_t *col, int t)
{
    (void)!mmm_cv_draw_rect(&c->m, x, y, w, h, col, t);
}
static void text(canvas_t *c, float x, float y, double s, const uint8_t *col, const char *fmt, ...)
    __attribute__((format(printf, 6, 7)));
static void text(canvas_t *c, float x, float y, double s, const uint8_t *col, const char *fmt, ...)
{
    char buf[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    (void)!mmm_cv_draw_text(&c->m, x, y, buf, s, col, 1);
}

/* ---- Fig. 1 --------------------------------------------------------------------------- */

typedef struct rp_pt {
    uint32_t traj, frame;
    float x, y;
} rp_pt_t;

static int cmp_pt(const void *a, const void *b)
{
    const rp_pt_t *p = a, *q = b;
    if (p->traj != q->traj)
        return p->traj < q->traj ? -1 : 1;
    return p->frame < q->frame ? -1 : p->frame > q->frame;
}

static mmm_status_t draw_fig1(const mmm_report_t *r, const char *path)
{
    const mmm_bgraph_t *g = r->g;
    const mmm_segments_t *s = r->methods[r->primary].seg;
    int32_t W = 0, H = 0;
    for (uint32_t f = 0; f < g->n_frames; f++) {
        if (g->frames[f].width_px > W) W = g->frames[f].width_px;
        if (g->frames[f].height_px > H) H = g->frames[f].height_px;
    }
    if (W <= 0 || H <= 0) {
        W = 640;
        H = 480;
    }
    const float M = 50.0f, PW = 640.0f, TW = 960.0f;
    float sc = PW / (float)W, PH = (float)H * sc;
    uint32_t cw = (uint32_t)(M + PW + M + TW + M / 2), ch = (uint32_t)(M + PH + M);
    canvas_t c;
    mmm_status_t st = canvas_new(&c, cw, ch);
    if (st != MMM_OK)
        return st;
    rp_pt_t *p = malloc(((size_t)g->n_edges + 1) * sizeof *p);
    if (!p) {
        free(c.m.data);
        return MMM_E_NOMEM;
    }
    for (uint32_t e = 0; e < g->n_edges; e++) {
        p[e].traj = g->edge_u[e];
        p[e].frame = mmm_bgraph_vertex_frame(g, g->edge_v[e]);
        p[e].x = g->pt_x_px[e];
        p[e].y = g->pt_y_px[e];
    }
    qsort(p, g->n_edges, sizeof *p, cmp_pt);
    float x0 = M, y0 = M, x1 = M + PW + M; /* panel origins */
    float tsc = g->n_frames > 1 ? TW / (float)(g->n_frames - 1) : TW;
    /* two passes: the unimportant portion first (grey), then the classes on top */
    for (int pass = 0; pass < 2; pass++) {
        for (uint32_t i = 0; i < g->n_edges;) {
            uint32_t j = i;
            while (j < g->n_edges && p[j].traj == p[i].traj)
                j++;
            int32_t cls = s ? s->vertex_class[p[i].traj] : -1;
            if ((pass == 0) != (cls < 0)) {
                i = j;
                continue;
            }
            uint8_t col[3];
            if (cls >= 0)
                class_colour((uint32_t)cls, col);
            else
                memcpy(col, k_grey, 3);
            for (uint32_t k = i; k < j; k++) {
                float ax = x0 + p[k].x * sc, ay = y0 + p[k].y * sc;
                float tx = x1 + (float)p[k].frame * tsc;
                if (k > i && p[k].frame != p[k - 1].frame) {
                    line(&c, x0 + p[k - 1].x * sc, y0 + p[k - 1].y * sc, ax, ay, col, 1);
                    line(&c, x1 + (float)p[k - 1].frame * tsc, y0 + p[k - 1].y * sc, tx, ay, col, 1);
                }
                float rad = cls >= 0 ? 1.6f : 1.0f;
                dot(&c, ax, ay, rad, col);
                dot(&c, tx, ay, rad, col);
            }
            i = j;
        }
    }
    free(p);
    rect(&c, x0, y0, PW, PH, k_black, 1);
    rect(&c, x1, y0, TW, PH, k_black, 1);
    text(&c, x0, y0 - 28, 0.55, k_black, "x-y image plane (%d x %d px)", W, H);
    text(&c, x1, y0 - 28, 0.55, k_black, "y-t plane (t = map image 0..%u)", g->n_frames ? g->n_frames - 1 : 0);
    text(&c, x0, y0 - 8, 0.45, k_dark, "%s: C = %u classes coloured, unimportant portion grey",
         r->methods[r->primary].name, s ? s->n_classes : 0);
    text(&c, x0, y0 + PH + 20, 0.45, k_black, "x (px)");
    text(&c, x1, y0 + PH + 20, 0.45, k_black, "t (map image)");
    text(&c, 4, y0 + 14, 0.4, k_black, "y=0");
    text(&c, 4, y0 + PH, 0.4, k_black, "y=%d", H);
    for (uint32_t k = 0; k <= 10 && g->n_frames > 1; k++) {
        float tx = x1 + TW * (float)k / 10.0f;
        line(&c, tx, y0 + PH, tx, y0 + PH + 5, k_black, 1);
        text(&c, tx - 10, y0 + PH + 34, 0.4, k_black, "%u", (uint32_t)lround((g->n_frames - 1) * k / 10.0));
    }
    st = canvas_save(&c, path);
    free(c.m.data);
    return st;
}

/* ---- segment-size histogram ----------------------------------------------------------- */

static mmm_status_t draw_hist(const mmm_report_t *r, const char *path)
{
    uint64_t cnt[MMM_REPORT_NMETHODS][RP_HIST_BINS];
    memset(cnt, 0, sizeof cnt);
    uint32_t top = 1;
    uint64_t cmax = 1;
    for (int m = 0; m < MMM_REPORT_NMETHODS; m++) {
        const mmm_report_method_t *mt = &r->methods[m];
        if (!mt->ran || !mt->seg)
            continue;
        for (uint32_t l = 0; l < mt->seg->n_labels; l++) {
            uint32_t sz = mt->seg->label_size[l], b = 0;
            while (b + 1 < RP_HIST_BINS && (2u << b) <= sz)
                b++;
            cnt[m][b]++;
            if (b + 1 > top)
                top = b + 1;
            if (cnt[m][b] > cmax)
                cmax = cnt[m][b];
        }
    }
    const float M = 70.0f, PW = 900.0f, PH = 420.0f;
    canvas_t c;
    mmm_status_t st = canvas_new(&c, (uint32_t)(M + PW + 30), (uint32_t)(M + PH + 70));
    if (st != MMM_OK)
        return st;
    /* y = log10(count) + RP_LOG_FLOOR, so a single segment still shows */
    double lmax = log10((double)cmax) + RP_LOG_FLOOR;
    float bw = PW / (float)top;
    for (uint32_t b = 0; b < top; b++) {
        for (int m = 0; m < MMM_REPORT_NMETHODS; m++) {
            if (!cnt[m][b])
                continue;
            float h = (float)((log10((double)cnt[m][b]) + RP_LOG_FLOOR) / lmax) * PH;
            float x = M + bw * (float)b + bw * (0.1f + 0.27f * (float)m);
            rect(&c, x, M + PH - h, bw * 0.25f, h, k_method_colour[m], -1);
        }
        line(&c, M + bw * (float)b, M + PH, M + bw * (float)b, M + PH + 6, k_black, 1);
        text(&c, M + bw * (float)b + 2, M + PH + 18, 0.38, k_black, "%u", 1u << b);
    }
    for (int d = 0; d <= (int)ceil(lmax); d++) {
        float y = M + PH - (float)((d + RP_LOG_FLOOR) / lmax) * PH;
        if (y < M - 1)
            break;
        line(&c, M - 5, y, M, y, k_black, 1);
        text(&c, 8, y + 5, 0.4, k_black, "%.0f", pow(10.0, d));
    }
    rect(&c, M, M, PW, PH, k_black, 1);
    text(&c, M, 24, 0.55, k_black, "segment sizes (vertices = trajectories + boxes), log2 bins");
    text(&c, M, 46, 0.45, k_dark, "y: number of segments (log scale); all segments before class selection");
    text(&c, M + PW / 2 - 160, M + PH + 44, 0.45, k_black, "segment size (vertices), bin [2^b, 2^(b+1))");
    float lx = M + PW - 260;
    for (int m = 0; m < MMM_REPORT_NMETHODS; m++) {
        const mmm_report_method_t *mt = &r->methods[m];
        rect(&c, lx, M + 10 + 22 * m, 14, 14, k_method_colour[m], -1);
        text(&c, lx + 20, M + 22 + 22 * m, 0.45, k_black, "%s%s", mt->name ? mt->name : "?",
             mt->ran ? "" : " (not run)");
        if (mt->ran && mt->seg)
            text(&c, lx + 130, M + 22 + 22 * m, 0.4, k_dark, "%u segs, C=%u", mt->seg->n_labels,
                 mt->seg->n_classes);
    }
    st = canvas_save(&c, path);
    free(c.m.data);
    return st;
}

/* ---- montage of class crops ----------------------------------------------------------- */

struct mmm_report_crops {
    uint32_t n;          /* classes */
    uint32_t tile;       /* px */
    uint32_t *entry;     /* [n] chosen entry per class (UINT32_MAX = none) */
    float *roi;          /* [n*4] crop rectangle */
    uint8_t *have;       /* [n] */
    uint8_t *tiles;      /* n * tile * tile * 3 */
    const mmm_segments_t *s;
};

mmm_report_crops_t *mmm_report_crops_create(const mmm_bgraph_t *g, const mmm_segments_t *s,
                                            uint32_t tile_px)
{
    if (!g || !s || tile_px < 16)
        return NULL;
    mmm_report_crops_t *c = calloc(1, sizeof *c);
    if (!c)
        return NULL;
    c->n = s->n_classes < RP_MONTAGE_MAX ? s->n_classes : RP_MONTAGE_MAX;
    c->tile = tile_px;
    c->s = s;
    c->entry = malloc(((size_t)c->n + 1) * sizeof *c->entry);
    c->roi = calloc(((size_t)c->n + 1) * 4, sizeof *c->roi);
    c->have = calloc((size_t)c->n + 1, 1);
    c->tiles = malloc(((size_t)c->n + 1) * tile_px * tile_px * 3);
    if (!c->entry || !c->roi || !c->have || !c->tiles) {
        mmm_report_crops_destroy(c);
        return NULL;
    }
    memset(c->tiles, 60, ((size_t)c->n + 1) * tile_px * tile_px * 3);
    double *best = calloc((size_t)c->n + 1, sizeof *best);
    if (!best) {
        mmm_report_crops_destroy(c);
        return NULL;
    }
    for (uint32_t k = 0; k < c->n; k++) {
        c->entry[k] = UINT32_MAX;
        best[k] = -1;
    }
    for (uint32_t k = 0; k < s->n_entries; k++) {
        const mmm_seg_entry_t *e = &s->entries[k];
        if (e->cls >= c->n)
            continue;
        double a = (double)(e->w_px + 1) * (e->h_px + 1) + (e->train ? 1e12 : 0);
        if (a > best[e->cls]) {
            best[e->cls] = a;
            c->entry[e->cls] = k;
        }
    }
    free(best);
    for (uint32_t k = 0; k < c->n; k++) {
        if (c->entry[k] == UINT32_MAX)
            continue;
        const mmm_seg_entry_t *e = &s->entries[c->entry[k]];
        float w = e->w_px, h = e->h_px, cx = e->x_px + w / 2, cy = e->y_px + h / 2;
        if (w < RP_MIN_CROP_PX) w = RP_MIN_CROP_PX;
        if (h < RP_MIN_CROP_PX) h = RP_MIN_CROP_PX;
        c->roi[4 * k] = cx - w / 2;
        c->roi[4 * k + 1] = cy - h / 2;
        c->roi[4 * k + 2] = w;
        c->roi[4 * k + 3] = h;
    }
    return c;
}

void mmm_report_crops_destroy(mmm_report_crops_t *c)
{
    if (!c)
        return;
    free(c->entry);
    free(c->roi);
    free(c->have);
    free(c->tiles);
    free(c);
}

int mmm_report_crops_wants(const mmm_report_crops_t *c, uint32_t frame)
{
    if (!c)
        return 0;
    for (uint32_t k = 0; k < c->n; k++)
        if (c->entry[k] != UINT32_MAX && !c->have[k] && c->s->entries[c->entry[k]].frame == frame)
            return 1;
    return 0;
}

mmm_status_t mmm_report_crops_add(mmm_report_crops_t *c, uint32_t frame, const mmm_img_u8_t *img)
{
    if (!c || !img || img->channels != 3)
        return MMM_E_INVAL;
    for (uint32_t k = 0; k < c->n; k++) {
        if (c->entry[k] == UINT32_MAX || c->have[k] || c->s->entries[c->entry[k]].frame != frame)
            continue;
        int32_t x0 = (int32_t)floorf(c->roi[4 * k]), y0 = (int32_t)floorf(c->roi[4 * k + 1]);
        int32_t x1 = (int32_t)ceilf(c->roi[4 * k] + c->roi[4 * k + 2]);
        int32_t y1 = (int32_t)ceilf(c->roi[4 * k + 1] + c->roi[4 * k + 3]);
        if (x0 < 0) x0 = 0;
        if (y0 < 0) y0 = 0;
        if (x1 > (int32_t)img->width) x1 = (int32_t)img->width;
        if (y1 > (int32_t)img->height) y1 = (int32_t)img->height;
        if (x1 - x0 < 2 || y1 - y0 < 2)
            continue;
        uint32_t cw = (uint32_t)(x1 - x0), chh = (uint32_t)(y1 - y0), T = c->tile;
        double sc = fmin((double)T / cw, (double)T / chh);
        uint32_t dw = (uint32_t)fmax(1, floor(cw * sc)), dh = (uint32_t)fmax(1, floor(chh * sc));
        uint8_t *tile = c->tiles + (size_t)k * T * T * 3;
        mmm_img_u8_t src = {cw, chh, img->stride, 3,
                            img->data + (size_t)y0 * img->stride + (size_t)x0 * 3};
        mmm_img_u8_mut_t dst = {dw, dh, T * 3, 3,
                                tile + (size_t)((T - dh) / 2) * T * 3 + (size_t)((T - dw) / 2) * 3};
        mmm_status_t st = mmm_cv_resize(&src, &dst);
        if (st != MMM_OK)
            return st;
        c->have[k] = 1;
    }
    return MMM_OK;
}

static mmm_status_t draw_montage(const mmm_report_t *r, const mmm_report_crops_t *cr,
                                 const char *path)
{
    const mmm_segments_t *s = r->methods[r->primary].seg;
    uint32_t n = cr->n, T = cr->tile, cols = n < RP_MONTAGE_COLS ? (n ? n : 1) : RP_MONTAGE_COLS;
    uint32_t rows = (n + cols - 1) / cols, pad = 4, head = 40;
    if (rows == 0)
        rows = 1;
    canvas_t c;
    mmm_status_t st = canvas_new(&c, cols * (T + pad) + pad, head + rows * (T + pad + 14) + pad);
    if (st != MMM_OK)
        return st;
    uint32_t got = 0;
    for (uint32_t k = 0; k < n; k++) {
        uint32_t x = pad + (k % cols) * (T + pad), y = head + (k / cols) * (T + pad + 14);
        const uint8_t *tile = cr->tiles + (size_t)k * T * T * 3;
        for (uint32_t row = 0; row < T; row++)
            memcpy(c.m.data + (size_t)(y + row) * c.m.stride + (size_t)x * 3,
                   tile + (size_t)row * T * 3, (size_t)T * 3);
        uint8_t col[3];
        class_colour(k, col);
        rect(&c, (float)x, (float)y, (float)T - 1, (float)T - 1, col, 2);
        const mmm_seg_entry_t *e = cr->entry[k] != UINT32_MAX ? &s->entries[cr->entry[k]] : NULL;
        text(&c, (float)x, (float)(y + T + 12), 0.35, k_black, "c%u %ut i%u%s", k,
             s->classes[k].n_traj, e ? e->frame : 0, e && !e->train ? "*" : "");
        got += cr->have[k];
    }
    text(&c, pad, 16, 0.5, k_black, "class crops: largest box of each class (%u of %u classes shown, %u with pixels)",
         n, s->n_classes, got);
    text(&c, pad, 33, 0.4, k_dark, "label: c<class> <trajectories>t i<map image>; * = box too small to train (crop enlarged to 32 px)");
    st = canvas_save(&c, path);
    free(c.m.data);
    return st;
}

/* ---- JSON and Markdown ---------------------------------------------------------------- */

static void json_stats(FILE *f, const mmm_seg_stats_t *s)
{
    fprintf(f,
            "\"C\":%u,\"segments\":%u,\"traj_per_class_mean\":%.3f,\"traj_per_class_sd\":%.3f,"
            "\"boxes_per_class_mean\":%.3f,\"images_per_class_mean\":%.3f,"
            "\"R_i\":%.5f,\"R_p\":%.5f,\"class_px_per_image_mean\":%.1f,"
            "\"class_px_per_image_sd\":%.1f,\"R_i_train\":%.5f,\"R_p_train\":%.5f,"
            "\"entries\":%u,\"train_boxes\":%u,\"coverage\":{\"images_trainsize\":%.5f,"
            "\"candidates\":%u,\"images_candidates\":%.5f,\"images_classes\":%.5f}",
            s->n_classes, s->n_labels, s->traj_mean, s->traj_sd, s->boxes_mean, s->frames_mean,
            s->r_i, s->r_p, s->px_mean, s->px_sd, s->r_i_train, s->r_p_train, s->n_entries,
            s->n_train, s->r_i_trainsize, s->n_candidates, s->r_i_candidates, s->r_i);
}

static void json_str(FILE *f, const char *s)
{
    fputc('"', f);
    for (; s && *s; s++) {
        unsigned char ch = (unsigned char)*s;
        if (ch == '"' || ch == '\\')
            fprintf(f, "\\%c", ch);
        else if (ch < 0x20)
            fprintf(f, "\\u%04x", ch);
        else
            fputc(ch, f);
    }
    fputc('"', f);
}

mmm_status_t mmm_report_json(const mmm_report_t *r, int full, FILE *f)
{
    if (!r || !f || !r->g || r->primary < 0 || r->primary >= MMM_REPORT_NMETHODS)
        return MMM_E_INVAL;
    const mmm_report_method_t *pm = &r->methods[r->primary];
    const mmm_bgraph_t *g = r->g;
    fprintf(f, "{\"method\":\"%s\",", pm->name);
    if (pm->ran && pm->seg)
        json_stats(f, &pm->seg->stats);
    else
        fprintf(f, "\"C\":0");
    fprintf(f, ",\"objective\":%.6f,\"solve_ms\":%.1f,\"bias\":%.6f,\"bias_quantile\":%.3f",
            pm->objective, pm->solve_ms, g->bias, g->quantile);
    if (r->segcfg)
        fprintf(f, ",\"presence\":\"%s\",\"max_ri\":%.3f,\"spread_frames\":%u,\"max_span_frames\":%u",
                r->segcfg->train_only ? "train" : "all", r->segcfg->max_ri, r->segcfg->spread_frames,
                r->segcfg->max_span_frames);
    if (r->segcfg) {
        fprintf(f, ",\"train_min_box_px\":%u,\"train_min_box_px_from\":", r->segcfg->train_min_box_px);
        json_str(f, r->train_px_from ? r->train_px_from : "default");
        fprintf(f, ",\"frame_px\":[%d,%d]", r->frame_width_px, r->frame_height_px);
    }
    if (r->no_class_reason) {
        fprintf(f, ",\"no_class_reason\":");
        json_str(f, r->no_class_reason);
    }
    if (r->map)
        fprintf(f,
                ",\"map_bytes\":%zu,\"bytes_per_image\":%.2f,\"bytes_per_class\":%.2f,"
                "\"class_bits\":%.0f,\"descriptors\":%u,\"orb_pre\":\"%s\",\"orb_grid\":[%u,%u]",
                r->map->file_bytes, r->map->bytes_per_image, r->map->bytes_per_class,
                r->map->index_bits_per_entry, r->map->ndesc,
                mmm_cv_orbpre_mode_name(r->map->orb_pre), r->map->orb_grid_width,
                r->map->orb_grid_step);
    fprintf(f, ",\"images\":%u,\"trajectories\":%u,\"boxes\":%u,\"edges\":%u", g->n_frames,
            g->n_traj, g->n_boxes, g->n_edges);
    int trunc = 0;
    for (uint32_t i = 0; i < r->n_inputs; i++)
        trunc |= r->inputs[i].st.truncated;
    fprintf(f, ",\"truncated\":%s", trunc ? "true" : "false");
    if (!full) {
        fprintf(f, "}\n");
        return ferror(f) ? MMM_E_IO : MMM_OK;
    }
    fprintf(f, ",\"version\":");
    json_str(f, r->version);
    fprintf(f, ",\"total_ms\":%.1f", r->total_ms);
    fprintf(f, ",\"config\":{\"min_traj\":%u,\"min_boxes\":%u,\"min_frames\":%u,"
               "\"train_min_box_px\":%u,\"min_train\":%u}",
            r->segcfg ? r->segcfg->min_traj : 0, r->segcfg ? r->segcfg->min_boxes : 0,
            r->segcfg ? r->segcfg->min_frames : 0, r->segcfg ? r->segcfg->train_min_box_px : 0,
            r->segcfg ? r->segcfg->min_train : 0);
    fprintf(f, ",\"graph\":{\"images\":%u,\"trajectories\":%u,\"boxes\":%u,\"edges\":%u,"
               "\"bad_edges\":%llu,\"dup_edges\":%llu,\"bad_boxes\":%llu,\"runs\":%llu}",
            g->n_frames, g->n_traj, g->n_boxes, g->n_edges,
            (unsigned long long)g->stats.bad_edges, (unsigned long long)g->stats.dup_edges,
            (unsigned long long)g->stats.bad_boxes, (unsigned long long)g->stats.runs);
    fprintf(f, ",\"inputs\":[");
    for (uint32_t i = 0; i < r->n_inputs; i++) {
        const mmm_edgelog_stats_t *s = &r->inputs[i].st;
        fprintf(f, "%s{\"path\":", i ? "," : "");
        json_str(f, r->inputs[i].path);
        fprintf(f,
                ",\"events\":%llu,\"edge_messages\":%llu,\"other_events\":%llu,"
                "\"decode_errors\":%llu,\"first_error_offset\":%lld,\"skipped_bytes\":%llu,\"seq_gaps\":%llu,"
                "\"seq_missing\":%llu,\"seq_backwards\":%llu,\"duplicates\":%llu,"
                "\"first_seq\":%lld,\"last_seq\":%lld,\"truncated\":%s,\"stopped_at_offset\":%lld,"
                "\"file_bytes\":%lld}",
                (unsigned long long)s->events, (unsigned long long)s->edge_events,
                (unsigned long long)s->other_events, (unsigned long long)s->decode_errors,
                (long long)s->first_error_offset, (unsigned long long)s->skipped_bytes,
                (unsigned long long)s->seq_gaps,
                (unsigned long long)s->seq_missing, (unsigned long long)s->seq_backwards,
                (unsigned long long)s->duplicates, (long long)s->first_seq,
                (long long)s->last_seq, s->truncated ? "true" : "false",
                (long long)s->end_offset, (long long)s->file_bytes);
    }
    fprintf(f, "]");
    if (r->camera_path) {
        fprintf(f, ",\"camera\":{\"path\":");
        json_str(f, r->camera_path);
        fprintf(f, ",\"events\":%llu,\"camera_events\":%llu,\"matched\":%llu,\"unmatched\":%llu,"
                   "\"bad\":%llu,\"truncated\":%s}",
                (unsigned long long)r->camera.events, (unsigned long long)r->camera.camera_events,
                (unsigned long long)r->camera.matched, (unsigned long long)r->camera.unmatched,
                (unsigned long long)r->camera.bad, r->camera.truncated ? "true" : "false");
    }
    fprintf(f, ",\"methods\":{");
    int first = 1;
    for (int m = 0; m < MMM_REPORT_NMETHODS; m++) {
        const mmm_report_method_t *mt = &r->methods[m];
        if (!mt->name)
            continue;
        fprintf(f, "%s\"%s\":{\"ran\":%s,", first ? "" : ",", mt->name, mt->ran ? "true" : "false");
        first = 0;
        if (mt->ran && mt->seg) {
            json_stats(f, &mt->seg->stats);
            fprintf(f, ",\"objective\":%.6f,\"solve_ms\":%.1f,\"k\":%u,", mt->objective,
                    mt->solve_ms, mt->k);
            if (m == MMM_REPORT_MULTICUT)
                fprintf(f, "\"objective_gaec\":%.6f,", mt->objective_gaec);
        }
        fprintf(f, "\"note\":");
        json_str(f, mt->note);
        fprintf(f, "}");
    }
    fprintf(f, "}");
    if (r->map) {
        fprintf(f, ",\"map\":{\"path\":");
        json_str(f, r->map_path);
        fprintf(f,
                ",\"file_bytes\":%zu,\"bytes_per_image\":%.2f,\"bytes_per_class\":%.2f,"
                "\"class_bits\":%.0f,\"descriptors\":%u,\"train_boxes\":%u,"
                "\"boxes_described\":%u,\"classes_without_descriptors\":%u,"
                "\"images_decoded\":%u,\"background_descriptors\":%u,"
                "\"background_dropped\":%u}",
                r->map->file_bytes, r->map->bytes_per_image, r->map->bytes_per_class,
                r->map->index_bits_per_entry, r->map->ndesc, r->map->train_boxes,
                r->map->boxes_described, r->map->classes_without_desc, r->map->images_decoded,
                r->map->nbg_desc, r->map->bg_dropped);
    }
    if (r->n_sweep) {
        fprintf(f, ",\"bias_sweep\":[");
        for (uint32_t i = 0; i < r->n_sweep; i++) {
            const mmm_report_sweep_t *w = &r->sweep[i];
            fprintf(f, "%s{\"q\":%.3f,\"bias\":%.6f,", i ? "," : "", w->q, w->bias);
            json_stats(f, &w->st);
            fprintf(f, ",\"objective\":%.6f,\"solve_ms\":%.1f}", w->objective, w->solve_ms);
        }
        fprintf(f, "]");
    }
    const mmm_segments_t *s = pm->seg;
    if (s) {
        fprintf(f, ",\"classes\":[");
        for (uint32_t c = 0; c < s->n_classes; c++) {
            const mmm_seg_class_t *k = &s->classes[c];
            fprintf(f,
                    "%s{\"code\":%u,\"trajectories\":%u,\"boxes\":%u,\"images\":%u,"
                    "\"train_boxes\":%u,\"first_image\":%u,\"last_image\":%u}",
                    c ? "," : "", c, k->n_traj, k->n_boxes, k->n_frames, k->n_train,
                    k->first_frame, k->last_frame);
        }
        fprintf(f, "]");
    }
    fprintf(f, "}\n");
    return ferror(f) ? MMM_E_IO : MMM_OK;
}

static void md_row(FILE *f, const char *name, const mmm_seg_stats_t *s, double obj, double ms)
{
    fprintf(f, "| %s | %u | %u | %.1f ± %.1f | %.1f %% | %.2f %% | %.0f ± %.0f | %.1f %% | %.2f %% | %.3f | %.1f |\n",
            name, s->n_labels, s->n_classes, s->traj_mean, s->traj_sd, 100 * s->r_i, 100 * s->r_p,
            s->px_mean, s->px_sd, 100 * s->r_i_train, 100 * s->r_p_train, obj, ms);
}

static void write_md(const mmm_report_t *r, FILE *f, int have_montage)
{
    const mmm_bgraph_t *g = r->g;
    fprintf(f, "# mmm-segment report\n\n");
    fprintf(f, "Primary method: **%s** (writes the map). Bias c_o = %.4f (quantile q = %.2f of %u "
               "edge weights).\n\n",
            r->methods[r->primary].name, g->bias, g->quantile, g->n_edges);
    fprintf(f, "## Input\n\n| log | edge messages | seq gaps (missing) | decode errors | end |\n"
               "|---|---|---|---|---|\n");
    for (uint32_t i = 0; i < r->n_inputs; i++) {
        const mmm_edgelog_stats_t *s = &r->inputs[i].st;
        fprintf(f, "| `%s` | %llu | %llu (%llu) | %llu | ", r->inputs[i].path,
                (unsigned long long)s->edge_events, (unsigned long long)s->seq_gaps,
                (unsigned long long)s->seq_missing, (unsigned long long)s->decode_errors);
        if (s->truncated)
            fprintf(f, "**truncated**: used up to byte %lld of %lld |\n", (long long)s->end_offset,
                    (long long)s->file_bytes);
        else
            fprintf(f, "clean (%lld bytes) |\n", (long long)s->file_bytes);
    }
    fprintf(f, "\nGraph: %u map images, %u trajectories, %u boxes, %u edges (refused: %llu bad, "
               "%llu duplicate edges).\n\n",
            g->n_frames, g->n_traj, g->n_boxes, g->n_edges,
            (unsigned long long)g->stats.bad_edges, (unsigned long long)g->stats.dup_edges);
    if (r->segcfg)
        fprintf(f, "Class thresholds: >= %u trajectories, >= %u boxes, >= %u map images, >= %u "
                   "training boxes; boxes under %u px do not train (%s; map images %d x %d "
                   "px).\n\n",
                r->segcfg->min_traj, r->segcfg->min_boxes, r->segcfg->min_frames,
                r->segcfg->min_train, r->segcfg->train_min_box_px,
                r->train_px_from ? r->train_px_from : "default", r->frame_width_px,
                r->frame_height_px);
    if (r->no_class_reason)
        fprintf(f, "**The map has no class**: %s\n\n", r->no_class_reason);
    fprintf(f, "## Map-maintenance cost\n\n"
               "| method | segments | C | trajectories/class | R_i | R_p | class px/image | "
               "R_i (train) | R_p (train) | objective | ms |\n"
               "|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (int m = 0; m < MMM_REPORT_NMETHODS; m++) {
        const mmm_report_method_t *mt = &r->methods[m];
        if (!mt->name)
            continue;
        if (mt->ran && mt->seg)
            md_row(f, mt->name, &mt->seg->stats, mt->objective, mt->solve_ms);
        else
            fprintf(f, "| %s | – | – | – | – | – | – | – | – | – | – |\n", mt->name);
    }
    fprintf(f, "| paper (NCLT) | | 94–131 | | 21–29 %% | 3.7–7.0 %% | | | | | |\n\n");
    for (int m = 0; m < MMM_REPORT_NMETHODS; m++)
        if (r->methods[m].name && r->methods[m].note[0])
            fprintf(f, "- %s: %s\n", r->methods[m].name, r->methods[m].note);
    fprintf(f, "\nR_i = share of map images holding a class; R_p = share of map pixels inside "
               "class boxes (union per image); class px/image over images that hold a class. "
               "(train) = only boxes >= the training size.\n\n");
    if (r->map) {
        fprintf(f, "## Map file\n\n`%s`: %zu bytes; %.1f bytes per map image, %.1f bytes per "
                   "class; %.0f-bit class codes; %u ORB descriptors from %u of %u training "
                   "boxes; %u classes without descriptors.\n\n",
                r->map_path ? r->map_path : "-", r->map->file_bytes, r->map->bytes_per_image,
                r->map->bytes_per_class, r->map->index_bits_per_entry, r->map->ndesc,
                r->map->boxes_described, r->map->train_boxes, r->map->classes_without_desc);
    }
    if (r->n_sweep) {
        fprintf(f, "## Bias sweep (multicut)\n\n| q | c_o | segments | C | trajectories/class | "
                   "R_i | R_p | class px/image | R_i (train) | R_p (train) | objective | ms |\n"
                   "|---|---|---|---|---|---|---|---|---|---|---|---|\n");
        for (uint32_t i = 0; i < r->n_sweep; i++) {
            const mmm_report_sweep_t *w = &r->sweep[i];
            char name[64];
            snprintf(name, sizeof name, "%.2f | %.4f", w->q, w->bias);
            md_row(f, name, &w->st, w->objective, w->solve_ms);
        }
        fprintf(f, "\n");
    }
    fprintf(f, "## Figures\n\n![trajectories](fig1_trajectories.png)\n\n"
               "![segment sizes](segment_sizes.png)\n\n");
    if (have_montage)
        fprintf(f, "![class crops](class_montage.png)\n\n");
    else
        fprintf(f, "(no class montage: run with --camera LOG)\n\n");
}

mmm_status_t mmm_report_write_dir(const mmm_report_t *r, const char *dir,
                                  const mmm_report_crops_t *crops, mmm_log_fn log,
                                  void *log_user)
{
    if (!r || !dir || !r->g)
        return MMM_E_INVAL;
    if (mkdir(dir, 0777) != 0 && errno != EEXIST) {
        mmm_logf(log, log_user, MMM_LOG_ERROR, "%s: cannot create report folder", dir);
        return MMM_E_IO;
    }
    char path[RP_PATH_MAX];
    char *buf = NULL;
    size_t len = 0;
    mmm_status_t st;
    /* report.json */
    FILE *mf = open_memstream(&buf, &len);
    if (!mf)
        return MMM_E_NOMEM;
    st = mmm_report_json(r, 1, mf);
    fclose(mf);
    snprintf(path, sizeof path, "%s/report.json", dir);
    if (st == MMM_OK)
        st = mmm_report_write_atomic(path, buf, len);
    free(buf);
    if (st != MMM_OK)
        goto fail;
    /* report.md */
    buf = NULL;
    len = 0;
    mf = open_memstream(&buf, &len);
    if (!mf)
        return MMM_E_NOMEM;
    write_md(r, mf, crops != NULL);
    fclose(mf);
    snprintf(path, sizeof path, "%s/report.md", dir);
    st = mmm_report_write_atomic(path, buf, len);
    free(buf);
    if (st != MMM_OK)
        goto fail;
    snprintf(path, sizeof path, "%s/fig1_trajectories.png", dir);
    if ((st = draw_fig1(r, path)) != MMM_OK)
        goto fail;
    snprintf(path, sizeof path, "%s/segment_sizes.png", dir);
    if ((st = draw_hist(r, path)) != MMM_OK)
        goto fail;
    if (crops && r->methods[r->primary].seg) {
        snprintf(path, sizeof path, "%s/class_montage.png", dir);
        if ((st = draw_montage(r, crops, path)) != MMM_OK)
            goto fail;
    }
    return MMM_OK;
fail:
    mmm_logf(log, log_user, MMM_LOG_ERROR, "%s: cannot write (%s)", path, mmm_status_str(st));
    return st;
}
