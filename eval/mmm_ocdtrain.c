/* mmm_ocdtrain.c - MMM-OCD training (see mmm_ocdtrain.h). */
#include "mmm_ocdtrain.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "mmm_crc32.h"
#include "mmm_rng.h"

#define OCD_MAX_CFG_BYTES (1u << 20)
#define OCD_MAX_WEIGHTS_BYTES ((size_t)1 << 30)
#define OCD_NMS_IOU 0.45f      /* per-class NMS before the AP */
#define OCD_MIN_DET 0.005f     /* detections kept for the AP */
#define OCD_SMALL_IGNORE_IOU 0.3f /* a small class box: no objectness penalty above this */
#define OCD_CLASS_BIAS -3.0f   /* start of the class logits */
#define OCD_CLASS_W_SD 0.01f   /* sd of the class weights at the start */

static void oe(char *err, size_t n, const char *fmt, ...)
{
    if (!err || n == 0)
        return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err, n, fmt, ap);
    va_end(ap);
}

static double now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

static inline float sigm(float x) { return 1.0f / (1.0f + expf(-x)); }

/* ---- data ------------------------------------------------------------------------------- */

static size_t feat_floats_of(const mmm_cv_dnn_heads_t *s)
{
    size_t n = 0;
    for (uint32_t k = 0; k < s->nheads; k++)
        n += (size_t)s->in_ch[k] * s->gw[k] * s->gh[k];
    return n;
}

mmm_ocd_data_t *mmm_ocd_data_create(uint32_t nclasses, const mmm_cv_dnn_heads_t *shape)
{
    if (!shape || shape->nheads != 2 || nclasses == 0)
        return NULL;
    mmm_ocd_data_t *d = calloc(1, sizeof *d);
    if (!d)
        return NULL;
    d->shape = *shape;
    d->nclasses = nclasses;
    d->feat_floats = feat_floats_of(shape);
    d->box_begin = calloc(1, sizeof *d->box_begin);
    if (!d->box_begin) {
        free(d);
        return NULL;
    }
    return d;
}

mmm_status_t mmm_ocd_data_add(mmm_ocd_data_t *d, uint32_t image, const float *feat,
                              const mmm_ocd_box_t *boxes, uint32_t nboxes)
{
    if (!d || !feat || (nboxes && !boxes))
        return MMM_E_INVAL;
    for (uint32_t k = 0; k < nboxes; k++)
        if (boxes[k].cls >= (int32_t)d->nclasses || boxes[k].cls < -1)
            return MMM_E_INVAL;
    if (d->n == d->cap) {
        uint32_t nc = d->cap ? 2 * d->cap : 16;
        float *f = realloc(d->feat, (size_t)nc * d->feat_floats * sizeof(float));
        if (!f)
            return MMM_E_NOMEM;
        d->feat = f;
        uint32_t *im = realloc(d->image, (size_t)nc * sizeof *im);
        if (!im)
            return MMM_E_NOMEM;
        d->image = im;
        uint32_t *bb = realloc(d->box_begin, ((size_t)nc + 1) * sizeof *bb);
        if (!bb)
            return MMM_E_NOMEM;
        d->box_begin = bb;
        d->cap = nc;
    }
    if (d->nbox + nboxes > d->box_cap) {
        uint32_t nc = d->box_cap ? 2 * d->box_cap : 64;
        while (nc < d->nbox + nboxes)
            nc *= 2;
        mmm_ocd_box_t *b = realloc(d->box, (size_t)nc * sizeof *b);
        if (!b)
            return MMM_E_NOMEM;
        d->box = b;
        d->box_cap = nc;
    }
    memcpy(d->feat + (size_t)d->n * d->feat_floats, feat, d->feat_floats * sizeof(float));
    d->image[d->n] = image;
    if (nboxes)
        memcpy(d->box + d->nbox, boxes, (size_t)nboxes * sizeof *boxes);
    for (uint32_t k = 0; k < nboxes; k++)
        d->ntrain_boxes += boxes[k].cls >= 0;
    d->nbox += nboxes;
    d->n++;
    d->box_begin[d->n] = d->nbox;
    return MMM_OK;
}

void mmm_ocd_data_destroy(mmm_ocd_data_t *d)
{
    if (!d)
        return;
    free(d->feat);
    free(d->image);
    free(d->box_begin);
    free(d->box);
    free(d);
}

mmm_ocd_load_opts_t mmm_ocd_load_opts_default(void)
{
    mmm_ocd_load_opts_t o;
    memset(&o, 0, sizeof o);
    o.min_box_px = 100;
    o.negatives = 1;
    o.max_images = 400;
    o.frames = mmm_ct_opts_default();
    return o;
}

typedef struct load_ctx {
    const mmm_map_t *map;
    mmm_cv_dnn_t *dnn;
    const mmm_ocd_load_opts_t *o;
    uint8_t *want;         /* nimages: 1 = load this image */
    mmm_ocd_data_t *d;
    float *feat;
    size_t feat_cap;
    mmm_ocd_box_t *boxes;  /* scratch, max entries per image */
    uint32_t w, h;
    char *err;
    size_t errlen;
} load_ctx_t;

static mmm_status_t load_fn(void *user, uint32_t image, const mmm_img_u8_t *gray)
{
    load_ctx_t *u = user;
    if (!u->want[image])
        return MMM_OK;
    if (u->w == 0) {
        u->w = gray->width;
        u->h = gray->height;
    } else if (gray->width != u->w || gray->height != u->h) {
        oe(u->err, u->errlen, "map image %u: frame %ux%u, the first was %ux%u", image,
           gray->width, gray->height, u->w, u->h);
        return MMM_E_DECODE;
    }
    mmm_cv_dnn_heads_t shape;
    size_t n = 0;
    mmm_status_t st = mmm_cv_dnn_head_tensors(u->dnn, gray, MMM_CV_DNN_HEAD_INPUTS, u->feat,
                                              u->feat_cap, &shape, &n);
    if (st == MMM_E_FULL) {
        float *f = realloc(u->feat, n * sizeof(float));
        if (!f)
            return MMM_E_NOMEM;
        u->feat = f;
        u->feat_cap = n;
        st = mmm_cv_dnn_head_tensors(u->dnn, gray, MMM_CV_DNN_HEAD_INPUTS, u->feat, u->feat_cap,
                                     &shape, &n);
    }
    if (st != MMM_OK) {
        oe(u->err, u->errlen, "map image %u: head features failed: %s", image,
           mmm_status_str(st));
        return st;
    }
    if (!u->d) {
        u->d = mmm_ocd_data_create((uint32_t)u->map->m.nclasses, &shape);
        if (!u->d)
            return MMM_E_NOMEM;
        u->d->frame_w = u->w;
        u->d->frame_h = u->h;
    }
    const mmm_map_t *map = u->map;
    uint32_t nb = 0;
    for (uint32_t k = map->entry_begin[image]; k < map->entry_begin[image + 1]; k++) {
        const int16_t *b = map->m.entry_box_px[k];
        /* clip to the frame */
        double x0 = b[0] < 0 ? 0 : b[0], y0 = b[1] < 0 ? 0 : b[1];
        double x1 = (double)b[0] + b[2] > (double)u->w ? (double)u->w : (double)b[0] + b[2];
        double y1 = (double)b[1] + b[3] > (double)u->h ? (double)u->h : (double)b[1] + b[3];
        if (x1 <= x0 || y1 <= y0)
            continue;
        const int big = b[2] >= (int32_t)u->o->min_box_px && b[3] >= (int32_t)u->o->min_box_px;
        u->boxes[nb++] = (mmm_ocd_box_t){(float)((x0 + x1) / 2 / u->w),
                                         (float)((y0 + y1) / 2 / u->h), (float)((x1 - x0) / u->w),
                                         (float)((y1 - y0) / u->h),
                                         big ? (int32_t)map->entry_class[k] : -1};
    }
    return mmm_ocd_data_add(u->d, image, u->feat, u->boxes, nb);
}

mmm_status_t mmm_ocd_data_load(const mmm_map_t *map, const char *map_log, mmm_cv_dnn_t *dnn,
                               const mmm_ocd_load_opts_t *o, mmm_ocd_data_t **out, char *err,
                               size_t errlen)
{
    if (!map || !map_log || !dnn || !o || !out || map->m.nimages <= 0 || map->m.nclasses <= 0)
        return MMM_E_INVAL;
    *out = NULL;
    const uint32_t ni = (uint32_t)map->m.nimages;
    load_ctx_t u;
    memset(&u, 0, sizeof u);
    u.map = map;
    u.dnn = dnn;
    u.o = o;
    u.err = err;
    u.errlen = errlen;
    u.want = calloc(ni, 1);
    uint32_t maxe = 1;
    for (uint32_t i = 0; i < ni; i++)
        if (map->entry_begin[i + 1] - map->entry_begin[i] > maxe)
            maxe = map->entry_begin[i + 1] - map->entry_begin[i];
    u.boxes = malloc((size_t)maxe * sizeof *u.boxes);
    mmm_status_t st = MMM_E_NOMEM;
    if (!u.want || !u.boxes)
        goto fail;
    /* images with a training-size box; then negatives (no entry at all), evenly spaced */
    uint32_t npos = 0, nneg_all = 0;
    for (uint32_t i = 0; i < ni; i++) {
        int any = 0, big = 0;
        for (uint32_t k = map->entry_begin[i]; k < map->entry_begin[i + 1]; k++) {
            const int16_t *b = map->m.entry_box_px[k];
            any = 1;
            big |= b[2] >= (int32_t)o->min_box_px && b[3] >= (int32_t)o->min_box_px;
        }
        if (big) {
            u.want[i] = 1;
            npos++;
        } else if (!any) {
            nneg_all++;
        }
    }
    if (npos == 0) {
        oe(err, errlen, "%s: no class box of at least %u x %u px in the map's %u images",
           map_log, o->min_box_px, o->min_box_px, ni);
        st = MMM_E_DECODE;
        goto fail;
    }
    if (o->max_images > 0 && npos > o->max_images) {
        /* keep max_images of the npos, evenly spaced */
        uint32_t seen = 0, kept = 0;
        for (uint32_t i = 0; i < ni; i++) {
            if (!u.want[i])
                continue;
            const int keep = (uint64_t)(seen + 1) * o->max_images / npos >
                             (uint64_t)seen * o->max_images / npos;
            u.want[i] = (uint8_t)keep;
            kept += (uint32_t)keep;
            seen++;
        }
        mmm_logf(o->frames.log, o->frames.log_user, MMM_LOG_INFO,
                 "OCD: %u of the %u map images with a class box kept (max_images)", kept, npos);
        npos = kept;
    }
    if (o->negatives && nneg_all > 0) {
        uint32_t take = npos / 2 < nneg_all ? npos / 2 : nneg_all, seen = 0, taken = 0;
        for (uint32_t i = 0; i < ni && taken < take; i++) {
            if (map->entry_begin[i + 1] != map->entry_begin[i])
                continue;
            /* the seen-th negative is taken when it crosses a multiple of nneg_all / take */
            if (take > 0 &&
                (uint64_t)(seen + 1) * take / nneg_all > (uint64_t)seen * take / nneg_all) {
                u.want[i] = 1;
                taken++;
            }
            seen++;
        }
    }
    uint32_t found = 0;
    st = mmm_ct_for_map_frames(map, map_log, &o->frames, load_fn, &u, &found, err, errlen);
    if (st != MMM_OK)
        goto fail;
    if (!u.d || u.d->ntrain_boxes == 0) {
        oe(err, errlen, "%s: none of the %u map images with a class box of at least %u px is "
           "in the log", map_log, npos, o->min_box_px);
        st = MMM_E_DECODE;
        goto fail;
    }
    *out = u.d;
    u.d = NULL;
    st = MMM_OK;
fail:
    mmm_ocd_data_destroy(u.d);
    free(u.feat);
    free(u.boxes);
    free(u.want);
    return st;
}

/* ---- heads ------------------------------------------------------------------------------ */

void mmm_ocd_heads_destroy(mmm_ocd_heads_t *h)
{
    if (!h)
        return;
    for (int k = 0; k < 2; k++) {
        free(h->w[k]);
        free(h->b[k]);
    }
    free(h);
}

mmm_ocd_heads_t *mmm_ocd_heads_create(const mmm_ot_cfg_t *base, const uint8_t *base_w,
                                      size_t base_len, const mmm_cv_dnn_heads_t *shape,
                                      uint32_t nclasses, uint64_t seed)
{
    if (!base || !base_w || !shape || base->nheads != 2 || shape->nheads != 2 || nclasses == 0)
        return NULL;
    const size_t hb = mmm_ot_weights_header_bytes(base_w, base_len);
    if (hb == 0 || base_len != hb + 4 * base->total_floats)
        return NULL;
    mmm_ocd_heads_t *h = calloc(1, sizeof *h);
    if (!h)
        return NULL;
    h->nclasses = nclasses;
    h->nheads = 2;
    memcpy(h->anchors, base->anchors, sizeof h->anchors);
    mmm_rng_t r;
    mmm_rng_seed(&r, seed);
    const uint32_t per = 5 + nclasses;
    for (int k = 0; k < 2; k++) {
        const mmm_ot_layer_t *C = &base->layer[base->head_conv[k]];
        const mmm_ot_layer_t *Y = &base->layer[base->head_yolo[k]];
        memcpy(h->mask[k], Y->mask, sizeof h->mask[k]);
        if (C->in_ch != shape->in_ch[k] || C->filters != shape->out_ch[k])
            goto fail;
        const uint32_t K = C->in_ch, O = 3 * per, bper = 5 + Y->classes;
        h->in_ch[k] = K;
        h->out_ch[k] = O;
        h->w[k] = malloc((size_t)O * K * sizeof(float));
        h->b[k] = malloc((size_t)O * sizeof(float));
        if (!h->w[k] || !h->b[k])
            goto fail;
        const uint8_t *p = base_w + hb + 4 * C->woff; /* biases (no bn), then weights */
        for (uint32_t a = 0; a < 3; a++)
            for (uint32_t j = 0; j < per; j++) {
                const uint32_t o = a * per + j;
                if (j < 5) {
                    const uint32_t bo = a * bper + j;
                    memcpy(&h->b[k][o], p + 4 * (size_t)bo, 4);
                    memcpy(&h->w[k][(size_t)o * K], p + 4 * ((size_t)C->filters + (size_t)bo * K),
                           (size_t)K * 4);
                } else {
                    h->b[k][o] = OCD_CLASS_BIAS;
                    for (uint32_t i = 0; i < K; i++)
                        h->w[k][(size_t)o * K + i] =
                            OCD_CLASS_W_SD * (float)(2.0 * mmm_rng_unit(&r) - 1.0) * 1.7320508f;
                }
            }
    }
    return h;
fail:
    mmm_ocd_heads_destroy(h);
    return NULL;
}

/* Z (O x G) = W (O x K) F (K x G) + b */
static void conv1x1(const float *W, const float *b, const float *F, uint32_t O, uint32_t K,
                    uint32_t G, float *Z)
{
    for (uint32_t o = 0; o < O; o++) {
        float *z = Z + (size_t)o * G;
        for (uint32_t g = 0; g < G; g++)
            z[g] = b[o];
        const float *w = W + (size_t)o * K;
        for (uint32_t k = 0; k < K; k++) {
            const float wk = w[k];
            const float *f = F + (size_t)k * G;
            for (uint32_t g = 0; g < G; g++)
                z[g] += wk * f[g];
        }
    }
}

void mmm_ocd_heads_forward(const mmm_ocd_heads_t *h, const mmm_cv_dnn_heads_t *s,
                           const float *feat, float *out)
{
    size_t fo = 0, zo = 0;
    for (uint32_t k = 0; k < 2; k++) {
        const uint32_t G = s->gw[k] * s->gh[k];
        conv1x1(h->w[k], h->b[k], feat + fo, h->out_ch[k], h->in_ch[k], G, out + zo);
        fo += (size_t)h->in_ch[k] * G;
        zo += (size_t)h->out_ch[k] * G;
    }
}

/* The rows the loss needs everywhere: box and objectness (5 per anchor), dense; class rows
 * are computed only where they are read (logit_at): the responsible cells in training, the
 * cells with some objectness for the mAP. */
static void forward_box_rows(const mmm_ocd_heads_t *h, const mmm_cv_dnn_heads_t *s,
                             const float *feat, float *Z)
{
    const uint32_t per = 5 + h->nclasses;
    size_t fo = 0, zo = 0;
    for (uint32_t k = 0; k < 2; k++) {
        const uint32_t G = s->gw[k] * s->gh[k], K = h->in_ch[k];
        for (uint32_t a = 0; a < 3; a++) {
            const uint32_t o = a * per;
            conv1x1(h->w[k] + (size_t)o * K, h->b[k] + o, feat + fo, 5, K, G,
                    Z + zo + (size_t)o * G);
        }
        fo += (size_t)K * G;
        zo += (size_t)h->out_ch[k] * G;
    }
}

/* output channel o of head k at cell g (Fk: the head's input, K x G) */
static float logit_at(const mmm_ocd_heads_t *h, uint32_t k, uint32_t o, const float *Fk,
                      uint32_t G, uint32_t g)
{
    const uint32_t K = h->in_ch[k];
    const float *w = h->w[k] + (size_t)o * K;
    float acc = h->b[k][o];
    for (uint32_t i = 0; i < K; i++)
        acc += w[i] * Fk[(size_t)i * G + g];
    return acc;
}

/* ---- boxes, loss ------------------------------------------------------------------------ */

static float iou_cwh(float ax, float ay, float aw, float ah, float bx, float by, float bw,
                     float bh)
{
    float x0 = fmaxf(ax - aw / 2, bx - bw / 2), x1 = fminf(ax + aw / 2, bx + bw / 2);
    float y0 = fmaxf(ay - ah / 2, by - bh / 2), y1 = fminf(ay + ah / 2, by + bh / 2);
    if (x1 <= x0 || y1 <= y0)
        return 0.0f;
    float in = (x1 - x0) * (y1 - y0), u = aw * ah + bw * bh - in;
    return u > 0 ? in / u : 0.0f;
}

/* the anchor (0..5) whose shape fits a box of w x h (network px) best */
static uint32_t best_anchor(const mmm_ocd_heads_t *h, float w, float hh)
{
    uint32_t best = 0;
    float bi = -1;
    for (uint32_t n = 0; n < 6; n++) {
        float v = iou_cwh(0, 0, w, hh, 0, 0, h->anchors[2 * n], h->anchors[2 * n + 1]);
        if (v > bi) {
            bi = v;
            best = n;
        }
    }
    return best;
}

static double bce(float p, float t)
{
    const double e = 1e-7;
    double q = p < e ? e : p > 1 - e ? 1 - e : p;
    return -(t * log(q) + (1 - t) * log(1 - q));
}

/* the responsible slot (head, anchor, cell) of a training box, or 0 when none */
static int responsible(const mmm_ocd_heads_t *h, const mmm_cv_dnn_heads_t *s,
                       const mmm_ocd_box_t *b, uint32_t *hk, uint32_t *ha, uint32_t *hg)
{
    if (b->cls < 0)
        return 0;
    const uint32_t n = best_anchor(h, b->w * (float)s->net_w_px, b->h * (float)s->net_h_px);
    for (uint32_t k = 0; k < 2; k++)
        for (uint32_t t = 0; t < 3; t++)
            if (h->mask[k][t] == n) {
                const uint32_t gw = s->gw[k], gh = s->gh[k];
                uint32_t i = (uint32_t)(b->cx * gw), j = (uint32_t)(b->cy * gh);
                if (i >= gw)
                    i = gw - 1;
                if (j >= gh)
                    j = gh - 1;
                *hk = k;
                *ha = t;
                *hg = j * gw + i;
                return 1;
            }
    return 0;
}

/* class logits of the responsible slots of an image's boxes into Z */
static void fill_class_logits(const mmm_ocd_heads_t *h, const mmm_cv_dnn_heads_t *s,
                              const float *feat, const mmm_ocd_box_t *bx, uint32_t nb, float *Z)
{
    const uint32_t per = 5 + h->nclasses;
    const size_t f1 = (size_t)h->in_ch[0] * s->gw[0] * s->gh[0];
    const size_t z1 = (size_t)h->out_ch[0] * s->gw[0] * s->gh[0];
    for (uint32_t b = 0; b < nb; b++) {
        uint32_t k, a, g;
        if (!responsible(h, s, &bx[b], &k, &a, &g))
            continue;
        const uint32_t G = s->gw[k] * s->gh[k];
        const float *Fk = feat + (k ? f1 : 0);
        float *Zk = Z + (k ? z1 : 0);
        for (uint32_t c = 0; c < h->nclasses; c++)
            Zk[(size_t)(a * per + 5 + c) * G + g] = logit_at(h, k, a * per + 5 + c, Fk, G, g);
    }
}

/* loss of one image and its gradient wrt the raw outputs Z (dZ same layout; may be NULL);
 * Z needs the box/objectness rows and the responsible slots' class logits */
static double image_loss(const mmm_ocd_heads_t *h, const mmm_cv_dnn_heads_t *s,
                         const mmm_ocd_box_t *bx, uint32_t nb, const float *Z, float *dZ,
                         const mmm_ocd_train_opts_t *o)
{
    const uint32_t C = h->nclasses, per = 5 + C;
    const float nw = (float)s->net_w_px, nh = (float)s->net_h_px;
    double loss = 0;
    size_t zo = 0;
    for (uint32_t k = 0; k < 2; k++) {
        const uint32_t gw = s->gw[k], gh = s->gh[k], G = gw * gh;
        const float *Zk = Z + zo;
        float *dk = dZ ? dZ + zo : NULL;
        if (dk)
            memset(dk, 0, (size_t)h->out_ch[k] * G * sizeof(float));
        /* every prediction: objectness towards 0 unless it overlaps a box */
        for (uint32_t a = 0; a < 3; a++) {
            const uint32_t n = h->mask[k][a];
            const float aw = h->anchors[2 * n] / nw, ah = h->anchors[2 * n + 1] / nh;
            const float *zx = Zk + (size_t)(a * per + 0) * G, *zy = Zk + (size_t)(a * per + 1) * G;
            const float *zw = Zk + (size_t)(a * per + 2) * G, *zh = Zk + (size_t)(a * per + 3) * G;
            const float *zo_ = Zk + (size_t)(a * per + 4) * G;
            for (uint32_t g = 0; g < G; g++) {
                const uint32_t i = g % gw, j = g / gw;
                const float px = (i + sigm(zx[g])) / gw, py = (j + sigm(zy[g])) / gh;
                const float pw = expf(fminf(zw[g], 10.0f)) * aw, ph = expf(fminf(zh[g], 10.0f)) * ah;
                int ignore = 0;
                for (uint32_t b = 0; b < nb && !ignore; b++) {
                    float v = iou_cwh(px, py, pw, ph, bx[b].cx, bx[b].cy, bx[b].w, bx[b].h);
                    ignore = v > (bx[b].cls >= 0 ? o->ignore_iou : OCD_SMALL_IGNORE_IOU);
                }
                if (ignore)
                    continue;
                const float p = sigm(zo_[g]);
                loss += o->noobj_weight * bce(p, 0);
                if (dk)
                    dk[(size_t)(a * per + 4) * G + g] = o->noobj_weight * p;
            }
        }
        /* the responsible predictions */
        for (uint32_t b = 0; b < nb; b++) {
            if (bx[b].cls < 0)
                continue;
            const uint32_t n = best_anchor(h, bx[b].w * nw, bx[b].h * nh);
            uint32_t a = 3;
            for (uint32_t t = 0; t < 3; t++)
                if (h->mask[k][t] == n)
                    a = t;
            if (a == 3)
                continue;
            uint32_t i = (uint32_t)(bx[b].cx * gw), j = (uint32_t)(bx[b].cy * gh);
            if (i >= gw)
                i = gw - 1;
            if (j >= gh)
                j = gh - 1;
            const uint32_t g = j * gw + i;
            const float tx = bx[b].cx * gw - i, ty = bx[b].cy * gh - j;
            const float tw = logf(bx[b].w * nw / h->anchors[2 * n]);
            const float th = logf(bx[b].h * nh / h->anchors[2 * n + 1]);
            const float sc = 2.0f - bx[b].w * bx[b].h;
            const float *z = Zk;
#define ZV(f) z[(size_t)(a * per + (f)) * G + g]
#define DZ(f) dk[(size_t)(a * per + (f)) * G + g]
            const float sx = sigm(ZV(0)), sy = sigm(ZV(1)), so = sigm(ZV(4));
            loss += sc * (bce(sx, tx) + bce(sy, ty) - bce(tx, tx) - bce(ty, ty));
            loss += 0.5 * sc * ((ZV(2) - tw) * (ZV(2) - tw) + (ZV(3) - th) * (ZV(3) - th));
            loss += bce(so, 1);
            if (dk) {
                DZ(0) = sc * (sx - tx);
                DZ(1) = sc * (sy - ty);
                DZ(2) = sc * (ZV(2) - tw);
                DZ(3) = sc * (ZV(3) - th);
                DZ(4) = so - 1.0f; /* replaces any no-object term of this slot */
            }
            for (uint32_t c = 0; c < C; c++) {
                const float t = (int32_t)c == bx[b].cls ? 1.0f : 0.0f, p = sigm(ZV(5 + c));
                loss += bce(p, t);
                if (dk)
                    DZ(5 + c) = p - t;
            }
#undef ZV
#undef DZ
        }
        zo += (size_t)h->out_ch[k] * G;
    }
    return loss;
}

/* ---- mAP -------------------------------------------------------------------------------- */

typedef struct det {
    uint32_t img, cls;
    float x, y, w, h, s;
    int dead;
} det_t;

static int det_cmp(const void *a, const void *b)
{
    const det_t *x = a, *y = b;
    if (x->cls != y->cls)
        return x->cls < y->cls ? -1 : 1;
    if (x->s != y->s)
        return x->s > y->s ? -1 : 1;
    return x->img < y->img ? -1 : x->img > y->img ? 1 : 0;
}

double mmm_ocd_map50(const mmm_ocd_data_t *d, const mmm_ocd_heads_t *h, const uint32_t *idx,
                     uint32_t n, uint32_t *nboxes)
{
    if (nboxes)
        *nboxes = 0;
    if (!d || !h || (idx && n == 0))
        return 0.0;
    if (!idx)
        n = d->n;
    const mmm_cv_dnn_heads_t *s = &d->shape;
    const uint32_t C = h->nclasses, per = 5 + C;
    size_t zn = 0;
    for (uint32_t k = 0; k < 2; k++)
        zn += (size_t)h->out_ch[k] * s->gw[k] * s->gh[k];
    float *Z = malloc(zn * sizeof(float));
    size_t ndet = 0, dcap = 1024;
    det_t *D = malloc(dcap * sizeof *D);
    uint32_t *npos = calloc(C, sizeof *npos);
    double map = 0.0;
    uint8_t *used = NULL;
    if (!Z || !D || !npos)
        goto done;
    for (uint32_t t = 0; t < n; t++) {
        const uint32_t im = idx ? idx[t] : t;
        const float *F = d->feat + (size_t)im * d->feat_floats;
        forward_box_rows(h, s, F, Z);
        size_t first = ndet;
        size_t fo = 0;
        size_t zo = 0;
        for (uint32_t k = 0; k < 2; k++) {
            const uint32_t gw = s->gw[k], gh = s->gh[k], G = gw * gh;
            for (uint32_t a = 0; a < 3; a++) {
                const uint32_t an = h->mask[k][a];
                for (uint32_t g = 0; g < G; g++) {
                    const float *z0 = Z + zo + (size_t)(a * per) * G + g;
                    const float obj = sigm(z0[4 * (size_t)G]);
                    if (obj < OCD_MIN_DET)
                        continue;
                    const float x = ((g % gw) + sigm(z0[0])) / gw;
                    const float y = ((g / gw) + sigm(z0[G])) / gh;
                    const float w = expf(fminf(z0[2 * (size_t)G], 10.0f)) * h->anchors[2 * an] /
                                    (float)s->net_w_px;
                    const float hh = expf(fminf(z0[3 * (size_t)G], 10.0f)) *
                                     h->anchors[2 * an + 1] / (float)s->net_h_px;
                    for (uint32_t c = 0; c < C; c++) {
                        const float sc =
                            obj * sigm(logit_at(h, k, a * per + 5 + c, F + fo, G, g));
                        if (sc < OCD_MIN_DET)
                            continue;
                        if (ndet == dcap) {
                            det_t *nd = realloc(D, 2 * dcap * sizeof *D);
                            if (!nd)
                                goto done;
                            D = nd;
                            dcap *= 2;
                        }
                        D[ndet++] = (det_t){t, c, x, y, w, hh, sc, 0};
                    }
                }
            }
            zo += (size_t)h->out_ch[k] * G;
            fo += (size_t)h->in_ch[k] * G;
        }
        /* per-class NMS within the image */
        qsort(D + first, ndet - first, sizeof *D, det_cmp);
        for (size_t p = first; p < ndet; p++) {
            if (D[p].dead)
                continue;
            for (size_t q = p + 1; q < ndet && D[q].cls == D[p].cls; q++)
                if (!D[q].dead && iou_cwh(D[p].x, D[p].y, D[p].w, D[p].h, D[q].x, D[q].y,
                                          D[q].w, D[q].h) > OCD_NMS_IOU)
                    D[q].dead = 1;
        }
        size_t w = first;
        for (size_t p = first; p < ndet; p++)
            if (!D[p].dead)
                D[w++] = D[p];
        ndet = w;
        for (uint32_t b = d->box_begin[im]; b < d->box_begin[im + 1]; b++)
            if (d->box[b].cls >= 0) {
                npos[d->box[b].cls]++;
                if (nboxes)
                    (*nboxes)++;
            }
    }
    qsort(D, ndet, sizeof *D, det_cmp);
    used = calloc((size_t)d->nbox + 1, 1);
    if (!used)
        goto done;
    uint32_t ncls = 0;
    double sum = 0;
    size_t p = 0;
    for (uint32_t c = 0; c < C; c++) {
        size_t q = p;
        while (q < ndet && D[q].cls == c)
            q++;
        if (npos[c] == 0) {
            p = q;
            continue;
        }
        ncls++;
        /* precision / recall down the ranked list; VOC all-point interpolated AP */
        size_t nd = q - p;
        double *prec = malloc((nd + 1) * sizeof *prec), *rec = malloc((nd + 1) * sizeof *rec);
        if (!prec || !rec) {
            free(prec);
            free(rec);
            goto done;
        }
        uint32_t tp = 0;
        for (size_t r = 0; r < nd; r++) {
            const det_t *e = &D[p + r];
            const uint32_t im = idx ? idx[e->img] : e->img;
            float best = 0.5f;
            uint32_t hit = UINT32_MAX;
            for (uint32_t b = d->box_begin[im]; b < d->box_begin[im + 1]; b++) {
                const mmm_ocd_box_t *g = &d->box[b];
                if (g->cls != (int32_t)c || used[b])
                    continue;
                float v = iou_cwh(e->x, e->y, e->w, e->h, g->cx, g->cy, g->w, g->h);
                if (v >= best) {
                    best = v;
                    hit = b;
                }
            }
            if (hit != UINT32_MAX) {
                used[hit] = 1;
                tp++;
            }
            prec[r] = (double)tp / (double)(r + 1);
            rec[r] = (double)tp / (double)npos[c];
        }
        double ap = 0, prev_r = 0;
        for (size_t r = nd; r-- > 0;)
            if (r + 1 < nd && prec[r + 1] > prec[r])
                prec[r] = prec[r + 1];
        for (size_t r = 0; r < nd; r++) {
            ap += (rec[r] - prev_r) * prec[r];
            prev_r = rec[r];
        }
        sum += ap;
        free(prec);
        free(rec);
        p = q;
    }
    map = ncls ? sum / ncls : 0.0;
done:
    free(used);
    free(npos);
    free(D);
    free(Z);
    return map;
}

/* ---- training --------------------------------------------------------------------------- */

mmm_ocd_train_opts_t mmm_ocd_train_opts_default(void)
{
    mmm_ocd_train_opts_t o;
    memset(&o, 0, sizeof o);
    o.max_epochs = 60;
    o.patience = 8;
    o.batch = 4;
    o.lr = 1e-3f;
    o.weight_decay = 5e-4f;
    o.val_share = 0.2f;
    o.ignore_iou = 0.7f;
    o.noobj_weight = 1.0f;
    o.seed = 1;
    return o;
}

typedef struct adam {
    float *m, *v;
} adam_t;

mmm_status_t mmm_ocd_train(const mmm_ocd_data_t *d, mmm_ocd_heads_t *h,
                           const mmm_ocd_train_opts_t *o, mmm_ocd_train_result_t *res)
{
    if (!d || !h || !o || !res || d->n < 2 || h->nclasses != d->nclasses ||
        h->in_ch[0] != d->shape.in_ch[0] || h->in_ch[1] != d->shape.in_ch[1] ||
        o->batch == 0 || !(o->val_share > 0 && o->val_share < 1))
        return MMM_E_INVAL;
    memset(res, 0, sizeof *res);
    const double t0 = now_ms();
    const mmm_cv_dnn_heads_t *s = &d->shape;
    /* split: every k-th image held out (the middle of each run of k) */
    uint32_t k = (uint32_t)lrint(1.0 / o->val_share);
    if (k < 2)
        k = 2;
    uint32_t *tr = malloc((size_t)d->n * sizeof *tr), *va = malloc((size_t)d->n * sizeof *va);
    uint32_t ntr = 0, nva = 0;
    size_t zn = 0, np[2];
    for (uint32_t q = 0; q < 2; q++) {
        zn += (size_t)h->out_ch[q] * s->gw[q] * s->gh[q];
        np[q] = (size_t)h->out_ch[q] * h->in_ch[q];
    }
    float *Z = malloc(zn * sizeof(float)), *dZ = malloc(zn * sizeof(float));
    float *gw_[2] = {NULL, NULL}, *gb[2] = {NULL, NULL}, *bw[2] = {NULL, NULL},
          *bb[2] = {NULL, NULL};
    adam_t aw[2] = {{NULL, NULL}, {NULL, NULL}}, ab[2] = {{NULL, NULL}, {NULL, NULL}};
    mmm_status_t st = MMM_E_NOMEM;
    if (!tr || !va || !Z || !dZ)
        goto done;
    for (uint32_t q = 0; q < 2; q++) {
        gw_[q] = calloc(np[q], sizeof(float));
        gb[q] = calloc(h->out_ch[q], sizeof(float));
        bw[q] = malloc(np[q] * sizeof(float));
        bb[q] = malloc(h->out_ch[q] * sizeof(float));
        aw[q].m = calloc(np[q], sizeof(float));
        aw[q].v = calloc(np[q], sizeof(float));
        ab[q].m = calloc(h->out_ch[q], sizeof(float));
        ab[q].v = calloc(h->out_ch[q], sizeof(float));
        if (!gw_[q] || !gb[q] || !bw[q] || !bb[q] || !aw[q].m || !aw[q].v || !ab[q].m ||
            !ab[q].v)
            goto done;
        memcpy(bw[q], h->w[q], np[q] * sizeof(float));
        memcpy(bb[q], h->b[q], h->out_ch[q] * sizeof(float));
    }
    for (uint32_t i = 0; i < d->n; i++) {
        if (i % k == k / 2 && d->n > 2)
            va[nva++] = i;
        else
            tr[ntr++] = i;
    }
    if (nva == 0) {
        va[nva++] = tr[--ntr];
    }
    res->ntrain = ntr;
    res->nval = nva;
    double best = mmm_ocd_map50(d, h, va, nva, &res->nval_boxes);
    res->start_val_map = best;
    res->best_val_map = best;
    mmm_logf(o->log, o->log_user, MMM_LOG_INFO,
             "OCD training: %u train / %u validation images (%u validation boxes), %u classes, "
             "start val mAP@0.5 %.3f", ntr, nva, res->nval_boxes, h->nclasses, best);
    mmm_rng_t rng;
    mmm_rng_seed(&rng, o->seed);
    uint64_t step = 0;
    const float b1 = 0.9f, b2 = 0.999f, eps = 1e-8f;
    uint32_t since = 0;
    for (uint32_t ep = 1; ep <= o->max_epochs; ep++) {
        /* shuffle the training images */
        for (uint32_t i = ntr; i > 1; i--) {
            uint32_t j = (uint32_t)mmm_rng_below(&rng, i);
            uint32_t t = tr[i - 1];
            tr[i - 1] = tr[j];
            tr[j] = t;
        }
        double eloss = 0;
        for (uint32_t b0 = 0; b0 < ntr; b0 += o->batch) {
            const uint32_t b1n = b0 + o->batch < ntr ? b0 + o->batch : ntr;
            for (uint32_t q = 0; q < 2; q++) {
                memset(gw_[q], 0, np[q] * sizeof(float));
                memset(gb[q], 0, h->out_ch[q] * sizeof(float));
            }
            for (uint32_t t = b0; t < b1n; t++) {
                const uint32_t im = tr[t];
                const float *F = d->feat + (size_t)im * d->feat_floats;
                const mmm_ocd_box_t *bx = d->box + d->box_begin[im];
                const uint32_t nb = d->box_begin[im + 1] - d->box_begin[im];
                forward_box_rows(h, s, F, Z);
                fill_class_logits(h, s, F, bx, nb, Z);
                eloss += image_loss(h, s, bx, nb, Z, dZ, o);
                /* class rows: their gradient lives at the responsible slots only */
                for (uint32_t b = 0; b < nb; b++) {
                    uint32_t q, a, g;
                    if (!responsible(h, s, &bx[b], &q, &a, &g))
                        continue;
                    const uint32_t G = s->gw[q] * s->gh[q], K = h->in_ch[q];
                    const float *Fq = F + (q ? (size_t)h->in_ch[0] * s->gw[0] * s->gh[0] : 0);
                    const float *dq =
                        dZ + (q ? (size_t)h->out_ch[0] * s->gw[0] * s->gh[0] : 0);
                    for (uint32_t c = 0; c < h->nclasses; c++) {
                        const uint32_t oo = a * (5 + h->nclasses) + 5 + c;
                        float *slot = (float *)&dq[(size_t)oo * G + g];
                        const float dz = *slot;
                        if (dz == 0.0f)
                            continue;
                        *slot = 0.0f; /* taken: a second box on the slot adds nothing twice */
                        gb[q][oo] += dz;
                        float *gwr = gw_[q] + (size_t)oo * K;
                        for (uint32_t kk = 0; kk < K; kk++)
                            gwr[kk] += dz * Fq[(size_t)kk * G + g];
                    }
                }
                size_t fo = 0, zo = 0;
                for (uint32_t q = 0; q < 2; q++) {
                    const uint32_t G = s->gw[q] * s->gh[q], K = h->in_ch[q], O = h->out_ch[q];
                    for (uint32_t oo = 0; oo < O; oo++) {
                        if (oo % (5 + h->nclasses) >= 5)
                            continue; /* class rows: done above */
                        const float *dz = dZ + zo + (size_t)oo * G;
                        float sb = 0;
                        int any = 0;
                        for (uint32_t g = 0; g < G; g++) {
                            sb += dz[g];
                            any |= dz[g] != 0.0f;
                        }
                        if (!any)
                            continue;
                        gb[q][oo] += sb;
                        float *gwr = gw_[q] + (size_t)oo * K;
                        for (uint32_t kk = 0; kk < K; kk++) {
                            const float *f = F + fo + (size_t)kk * G;
                            float acc = 0;
                            for (uint32_t g = 0; g < G; g++)
                                acc += dz[g] * f[g];
                            gwr[kk] += acc;
                        }
                    }
                    fo += (size_t)K * G;
                    zo += (size_t)O * G;
                }
            }
            /* Adam step on the batch mean */
            step++;
            const float inv = 1.0f / (float)(b1n - b0);
            const float c1 = 1.0f - powf(b1, (float)step), c2 = 1.0f - powf(b2, (float)step);
            for (uint32_t q = 0; q < 2; q++) {
                for (size_t i = 0; i < np[q]; i++) {
                    float g = gw_[q][i] * inv + o->weight_decay * h->w[q][i];
                    aw[q].m[i] = b1 * aw[q].m[i] + (1 - b1) * g;
                    aw[q].v[i] = b2 * aw[q].v[i] + (1 - b2) * g * g;
                    h->w[q][i] -= o->lr * (aw[q].m[i] / c1) / (sqrtf(aw[q].v[i] / c2) + eps);
                }
                for (uint32_t i = 0; i < h->out_ch[q]; i++) {
                    float g = gb[q][i] * inv;
                    ab[q].m[i] = b1 * ab[q].m[i] + (1 - b1) * g;
                    ab[q].v[i] = b2 * ab[q].v[i] + (1 - b2) * g * g;
                    h->b[q][i] -= o->lr * (ab[q].m[i] / c1) / (sqrtf(ab[q].v[i] / c2) + eps);
                }
            }
        }
        eloss /= ntr;
        if (ep == 1)
            res->first_loss = eloss;
        res->last_loss = eloss;
        res->epochs = ep;
        const double vm = mmm_ocd_map50(d, h, va, nva, NULL);
        /* a tie keeps the later heads (lower loss: surer scores) without resetting the
         * patience */
        const int better = vm > best + 1e-9, tie = !better && vm >= best - 1e-9;
        mmm_logf(o->log, o->log_user, MMM_LOG_INFO,
                 "OCD epoch %u: loss %.3f, val mAP@0.5 %.3f%s (%.1f s)", ep, eloss, vm,
                 better ? " (best)" : "", (now_ms() - t0) / 1e3);
        if (better || tie) {
            best = vm > best ? vm : best;
            res->best_epoch = ep;
            res->best_val_map = best;
            since = better ? 0 : since + 1;
            for (uint32_t q = 0; q < 2; q++) {
                memcpy(bw[q], h->w[q], np[q] * sizeof(float));
                memcpy(bb[q], h->b[q], h->out_ch[q] * sizeof(float));
            }
        } else {
            since++;
        }
        if (since >= o->patience) {
            mmm_logf(o->log, o->log_user, MMM_LOG_INFO,
                     "OCD: early stop after %u epochs without a better val mAP", since);
            break;
        }
    }
    for (uint32_t q = 0; q < 2; q++) {
        memcpy(h->w[q], bw[q], np[q] * sizeof(float));
        memcpy(h->b[q], bb[q], h->out_ch[q] * sizeof(float));
    }
    res->ms = now_ms() - t0;
    st = MMM_OK;
done:
    for (uint32_t q = 0; q < 2; q++) {
        free(gw_[q]);
        free(gb[q]);
        free(bw[q]);
        free(bb[q]);
        free(aw[q].m);
        free(aw[q].v);
        free(ab[q].m);
        free(ab[q].v);
    }
    free(Z);
    free(dZ);
    free(tr);
    free(va);
    return st;
}

/* ---- files ------------------------------------------------------------------------------ */

static int write_atomic(const char *path, const void *a, size_t na, const void *b, size_t nb)
{
    char tmp[1200];
    snprintf(tmp, sizeof tmp, "%s.tmp.%ld", path, (long)getpid());
    FILE *f = fopen(tmp, "wb");
    if (!f)
        return 0;
    int ok = fwrite(a, 1, na, f) == na && (nb == 0 || fwrite(b, 1, nb, f) == nb);
    ok = (fclose(f) == 0) && ok;
    if (!ok || rename(tmp, path) != 0) {
        remove(tmp);
        return 0;
    }
    return 1;
}

/* the base cfg's text with the new classes, filters and input; the tie line first */
static char *rewrite_cfg(const char *text, size_t len, const mmm_ot_cfg_t *base,
                         const mmm_ocd_heads_t *h, uint32_t map_crc, uint32_t wcrc,
                         uint32_t input_px, size_t *out_len)
{
    size_t cap = len * 2 + 4096, n = 0;
    char *out = malloc(cap);
    if (!out)
        return NULL;
    n += (size_t)snprintf(out, cap, MMM_OT_TAG " map_crc=%08x weights_crc=%08x classes=%u input=%u\n"
                          "# MMM-OCD: tiny YOLOv3 fine-tuned on a map's segment classes "
                          "(mmm-ocdtrain); backbone unchanged\n",
                          map_crc, wcrc, h->nclasses, input_px);
    int sec = -2; /* -1 = net, else layer index */
    size_t p = 0;
    uint32_t lineno = 0;
    while (p < len) {
        size_t q = p;
        while (q < len && text[q] != '\n')
            q++;
        lineno++;
        char line[512];
        size_t ln = q - p < sizeof line - 1 ? q - p : sizeof line - 1;
        memcpy(line, text + p, ln);
        line[ln] = '\0';
        p = q + 1;
        if (lineno == 1 && strncmp(line, MMM_OT_TAG, strlen(MMM_OT_TAG)) == 0)
            continue; /* retraining a detector: its old tie line goes */
        const char *s = line;
        while (*s == ' ' || *s == '\t')
            s++;
        if (*s == '[') {
            if (sec == -2)
                sec = -1;
            else
                sec++;
        }
        char repl[128] = "";
        if (sec == -1 && (!strncmp(s, "width", 5) || !strncmp(s, "height", 6)) && strchr(s, '='))
            snprintf(repl, sizeof repl, "%s=%u", s[0] == 'w' ? "width" : "height", input_px);
        else if (sec >= 0 && (uint32_t)sec < base->nlayers) {
            const int kind = base->layer[sec].kind;
            const int is_head = (uint32_t)sec == base->head_conv[0] ||
                                (uint32_t)sec == base->head_conv[1];
            if (kind == MMM_OT_CONV && is_head && !strncmp(s, "filters", 7) && strchr(s, '='))
                snprintf(repl, sizeof repl, "filters=%u", 3 * (5 + h->nclasses));
            else if (kind == MMM_OT_YOLO && !strncmp(s, "classes", 7) && strchr(s, '='))
                snprintf(repl, sizeof repl, "classes=%u", h->nclasses);
        }
        const char *src = repl[0] ? repl : line;
        size_t sl = strlen(src);
        if (n + sl + 2 > cap) {
            free(out);
            return NULL;
        }
        memcpy(out + n, src, sl);
        n += sl;
        out[n++] = '\n';
    }
    *out_len = n;
    return out;
}

mmm_status_t mmm_ocd_write(const char *base_cfg, const char *base_weights, const char *prefix,
                           const mmm_ocd_heads_t *h, uint32_t map_crc, uint32_t input_px,
                           char *err, size_t errlen)
{
    if (!base_cfg || !base_weights || !prefix || !h)
        return MMM_E_INVAL;
    uint8_t *ct = NULL, *wb = NULL, *nw = NULL;
    char *ncfg = NULL, e2[600];
    size_t clen = 0, wlen = 0, nclen = 0;
    mmm_ot_cfg_t *base = malloc(sizeof *base), *chk = malloc(sizeof *chk);
    mmm_status_t st = MMM_E_NOMEM;
    if (!base || !chk)
        goto fail;
    st = mmm_file_read_all(base_cfg, OCD_MAX_CFG_BYTES, &ct, &clen, e2, sizeof e2);
    if (st == MMM_OK)
        st = mmm_file_read_all(base_weights, OCD_MAX_WEIGHTS_BYTES, &wb, &wlen, e2, sizeof e2);
    if (st != MMM_OK) {
        oe(err, errlen, "%s", e2);
        goto fail;
    }
    st = mmm_ot_cfg_parse((const char *)ct, clen, base, e2, sizeof e2);
    if (st != MMM_OK) {
        oe(err, errlen, "%s: %s", base_cfg, e2);
        goto fail;
    }
    const size_t hb = mmm_ot_weights_header_bytes(wb, wlen);
    if (hb == 0 || wlen != hb + 4 * base->total_floats) {
        oe(err, errlen, "%s: %zu bytes, %s asks for %zu", base_weights, wlen, base_cfg,
           hb + 4 * base->total_floats);
        st = MMM_E_DECODE;
        goto fail;
    }
    /* the new cfg (without the weights CRC yet) gives the new parameter layout */
    ncfg = rewrite_cfg((const char *)ct, clen, base, h, map_crc, 0, input_px, &nclen);
    st = MMM_E_NOMEM;
    if (!ncfg)
        goto fail;
    st = mmm_ot_cfg_parse(ncfg, nclen, chk, e2, sizeof e2);
    if (st != MMM_OK || chk->nlayers != base->nlayers) {
        oe(err, errlen, "rewritten cfg: %s", st != MMM_OK ? e2 : "layer count changed");
        st = MMM_E_DECODE;
        goto fail;
    }
    const size_t nwlen = hb + 4 * chk->total_floats;
    nw = malloc(nwlen);
    st = MMM_E_NOMEM;
    if (!nw)
        goto fail;
    memcpy(nw, wb, hb);
    for (uint32_t i = 0; i < base->nlayers; i++) {
        const mmm_ot_layer_t *B = &base->layer[i], *N = &chk->layer[i];
        if (B->kind != MMM_OT_CONV)
            continue;
        uint8_t *dst = nw + hb + 4 * N->woff;
        int head = -1;
        for (int q = 0; q < 2; q++)
            if (i == base->head_conv[q])
                head = q;
        if (head < 0) {
            if (B->wfloats != N->wfloats) {
                oe(err, errlen, "%s: layer at line %u changed shape", base_cfg, B->line);
                st = MMM_E_DECODE;
                goto fail;
            }
            memcpy(dst, wb + hb + 4 * B->woff, 4 * B->wfloats);
            continue;
        }
        if (N->filters != h->out_ch[head] || N->in_ch != h->in_ch[head] ||
            N->wfloats != (size_t)h->out_ch[head] * (1 + h->in_ch[head])) {
            oe(err, errlen, "head %d: the cfg's conv (%u x %u) does not fit the trained one",
               head, N->filters, N->in_ch);
            st = MMM_E_DECODE;
            goto fail;
        }
        memcpy(dst, h->b[head], 4 * (size_t)h->out_ch[head]);
        memcpy(dst + 4 * (size_t)h->out_ch[head], h->w[head],
               4 * (size_t)h->out_ch[head] * h->in_ch[head]);
    }
    const uint32_t wcrc = mmm_crc32(0, nw, nwlen);
    free(ncfg);
    ncfg = rewrite_cfg((const char *)ct, clen, base, h, map_crc, wcrc, input_px, &nclen);
    st = MMM_E_NOMEM;
    if (!ncfg)
        goto fail;
    char path[1100];
    snprintf(path, sizeof path, "%s.weights", prefix);
    st = MMM_E_IO;
    if (!write_atomic(path, nw, nwlen, NULL, 0)) {
        oe(err, errlen, "%s: cannot write", path);
        goto fail;
    }
    snprintf(path, sizeof path, "%s.cfg", prefix);
    if (!write_atomic(path, ncfg, nclen, NULL, 0)) {
        oe(err, errlen, "%s: cannot write", path);
        goto fail;
    }
    st = MMM_OK;
fail:
    free(ncfg);
    free(nw);
    free(wb);
    free(ct);
    free(chk);
    free(base);
    return st;
}
