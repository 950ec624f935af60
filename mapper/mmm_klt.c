#include "mmm_klt.h"

#include <assert.h>
#include <math.h>
#include <string.h>

#include "mmm_arena.h"

void mmm_klt_config_default(mmm_klt_config_t *cfg, uint32_t max_width_px, uint32_t max_height_px)
{
    assert(cfg);
    memset(cfg, 0, sizeof *cfg);
    cfg->max_width_px = max_width_px;
    cfg->max_height_px = max_height_px;
    cfg->max_tracks = 1500;
    cfg->max_corners = 200;
    cfg->quality = 0.05f;
    cfg->min_distance_px = 5.0f;
    cfg->block_px = 3;
    cfg->refill_min_free = 20;
    cfg->win_px = 21;
    cfg->levels = 4;
    cfg->lk_max_iters = 20;
    cfg->lk_eps_px = 0.03f;
    cfg->lk_min_eig = 1e-4f;
    cfg->fb_max_px = 1.0f;
    cfg->adaptive_levels = 1;
    cfg->min_levels = 1;
    cfg->level_margin = 2.0f;
    cfg->retry_ratio = 1.25f;
    cfg->fb_levels = 1;
    cfg->predict = 0;
}

static int klt_config_ok(const mmm_klt_config_t *c)
{
    return c && c->max_width_px > 0 && c->max_height_px > 0 && c->max_width_px <= 16384 &&
           c->max_height_px <= 16384 && c->max_tracks > 0 && c->max_tracks <= (1u << 24) &&
           c->max_corners > 0 && c->max_corners <= c->max_tracks && c->quality > 0.0f &&
           c->quality < 1.0f && c->min_distance_px >= 0.0f && c->block_px >= 3 &&
           c->refill_min_free >= 1 && c->refill_min_free <= c->max_tracks && c->win_px >= 5 &&
           c->win_px % 2 == 1 && c->levels <= 8 && c->lk_max_iters > 0 && c->lk_eps_px > 0.0f &&
           c->lk_min_eig >= 0.0f && c->fb_max_px > 0.0f && isfinite(c->fb_max_px) &&
           c->adaptive_levels <= 1 && c->min_levels <= c->levels && c->level_margin > 0.0f &&
           isfinite(c->level_margin) && c->retry_ratio >= 0.0f && isfinite(c->retry_ratio) &&
           c->fb_levels >= -1 && c->fb_levels <= 8 && c->predict <= 1;
}

size_t mmm_klt_mem_size(const mmm_klt_config_t *cfg)
{
    if (!klt_config_ok(cfg))
        return 0;
    size_t n = cfg->max_tracks;
    return mmm_arena_need(n * sizeof(uint64_t)) + 2 * mmm_arena_need(n * sizeof(float)) +
           3 * mmm_arena_need(n * sizeof(uint32_t)) + 2 * mmm_arena_need(2 * n * sizeof(float)) +
           mmm_arena_need(n * sizeof(float)) + mmm_arena_need(n) +
           mmm_arena_need(2 * (size_t)cfg->max_corners * sizeof(float)) +
           /* adaptive depth: retry and motion scratch */
           mmm_arena_need(n * sizeof(uint32_t)) + 2 * mmm_arena_need(2 * n * sizeof(float)) +
           2 * mmm_arena_need(n * sizeof(float)) + mmm_arena_need(n) +
           /* prediction: velocities, guesses, median scratch */
           4 * mmm_arena_need(n * sizeof(float)) + mmm_arena_need(2 * n * sizeof(float));
}

static void klt_clear_slots(mmm_klt_t *k)
{
    uint32_t n = k->cfg.max_tracks;
    for (uint32_t i = 0; i < n; i++) {
        k->id[i] = 0;
        k->free_list[i] = n - 1 - i; /* pop order: slot 0 first */
    }
    k->nfree = n;
    k->nlive = 0;
}

mmm_status_t mmm_klt_init(mmm_klt_t *k, const mmm_klt_config_t *cfg, void *mem, size_t len)
{
    if (!k || !klt_config_ok(cfg) || !mem)
        return MMM_E_INVAL;
    if (len < mmm_klt_mem_size(cfg))
        return MMM_E_NOMEM;
    memset(k, 0, sizeof *k);
    k->cfg = *cfg;
    mmm_arena_t a;
    if (mmm_arena_init(&a, mem, len) != MMM_OK)
        return MMM_E_INVAL;
    size_t n = cfg->max_tracks;
    k->id = mmm_arena_alloc(&a, n * sizeof(uint64_t));
    k->x_px = mmm_arena_alloc(&a, n * sizeof(float));
    k->y_px = mmm_arena_alloc(&a, n * sizeof(float));
    k->age = mmm_arena_alloc(&a, n * sizeof(uint32_t));
    k->free_list = mmm_arena_alloc(&a, n * sizeof(uint32_t));
    k->gather = mmm_arena_alloc(&a, n * sizeof(uint32_t));
    k->pxy = mmm_arena_alloc(&a, 2 * n * sizeof(float));
    k->nxy = mmm_arena_alloc(&a, 2 * n * sizeof(float));
    k->fb = mmm_arena_alloc(&a, n * sizeof(float));
    k->ok = mmm_arena_alloc(&a, n);
    k->cxy = mmm_arena_alloc(&a, 2 * (size_t)cfg->max_corners * sizeof(float));
    k->ridx = mmm_arena_alloc(&a, n * sizeof(uint32_t));
    k->rpxy = mmm_arena_alloc(&a, 2 * n * sizeof(float));
    k->rnxy = mmm_arena_alloc(&a, 2 * n * sizeof(float));
    k->rfb = mmm_arena_alloc(&a, n * sizeof(float));
    k->mot = mmm_arena_alloc(&a, n * sizeof(float));
    k->rok = mmm_arena_alloc(&a, n);
    k->vx_px = mmm_arena_alloc(&a, n * sizeof(float));
    k->vy_px = mmm_arena_alloc(&a, n * sizeof(float));
    k->mvx = mmm_arena_alloc(&a, n * sizeof(float));
    k->mvy = mmm_arena_alloc(&a, n * sizeof(float));
    k->gxy = mmm_arena_alloc(&a, 2 * n * sizeof(float));
    if (!k->id || !k->x_px || !k->y_px || !k->age || !k->free_list || !k->gather || !k->pxy ||
        !k->nxy || !k->fb || !k->ok || !k->cxy || !k->ridx || !k->rpxy || !k->rnxy || !k->rfb ||
        !k->mot || !k->rok || !k->vx_px || !k->vy_px || !k->mvx || !k->mvy || !k->gxy)
        return MMM_E_NOMEM;
    k->motion_px = INFINITY;
    mmm_cv_klt_params_t p = {
        .max_width_px = cfg->max_width_px,
        .max_height_px = cfg->max_height_px,
        .win_px = cfg->win_px,
        .levels = cfg->levels,
        .max_iters = cfg->lk_max_iters,
        .eps = cfg->lk_eps_px,
        .min_eig = cfg->lk_min_eig,
        .max_points = cfg->max_tracks,
        .max_corners = cfg->max_corners,
        .quality = cfg->quality,
        .min_distance_px = cfg->min_distance_px,
        .block_px = cfg->block_px,
        .fb_levels = cfg->fb_levels,
    };
    mmm_status_t st = mmm_cv_klt_create(&p, &k->cv);
    if (st != MMM_OK) {
        k->cv = NULL;
        return st;
    }
    k->next_id = 1;
    klt_clear_slots(k);
    return MMM_OK;
}

static void klt_kill(mmm_klt_t *k, uint32_t slot)
{
    k->id[slot] = 0;
    k->free_list[k->nfree++] = slot;
    k->nlive--;
}

void mmm_klt_reset(mmm_klt_t *k)
{
    assert(k);
    k->stats.died_reset += k->nlive;
    klt_clear_slots(k);
    mmm_cv_klt_reset(k->cv);
    k->width_px = k->height_px = 0;
    k->motion_px = INFINITY;
    k->fail_share = 0.0f;
    k->vmed_x_px = k->vmed_y_px = 0.0f;
}

/* The k-th smallest of a[0..n-1] (0-based, k < n); reorders a. Hoare quickselect. */
static float klt_select(float *a, uint32_t n, uint32_t k)
{
    uint32_t lo = 0, hi = n - 1;
    while (lo < hi) {
        float pivot = a[lo + (hi - lo) / 2];
        uint32_t i = lo, j = hi;
        while (i <= j) {
            while (a[i] < pivot)
                i++;
            while (a[j] > pivot)
                j--;
            if (i <= j) {
                float t = a[i];
                a[i] = a[j];
                a[j] = t;
                i++;
                if (j == 0)
                    break;
                j--;
            }
        }
        if (k <= j)
            hi = j;
        else if (k >= i)
            lo = i;
        else
            return a[k];
    }
    return a[k];
}

/* Points of the last track call that failed (LK status or forward-backward error) tracked
 * again at full depth; their results replace the shallow ones. */
static mmm_status_t klt_retry_full(mmm_klt_t *k, uint32_t n)
{
    uint32_t m = 0;
    for (uint32_t i = 0; i < n; i++) {
        if (k->ok[i] && k->fb[i] <= k->cfg.fb_max_px)
            continue;
        k->ridx[m] = i;
        k->rpxy[2 * m] = k->pxy[2 * i];
        k->rpxy[2 * m + 1] = k->pxy[2 * i + 1];
        m++;
    }
    if (m == 0 || (float)m <= k->cfg.retry_ratio * k->fail_share * (float)n + 8.0f)
        return MMM_OK;
    mmm_status_t st =
        mmm_cv_klt_track(k->cv, k->cfg.levels, k->rpxy, NULL, m, k->rnxy, k->rfb, k->rok);
    if (st != MMM_OK)
        return st;
    k->stats.retried += m;
    for (uint32_t j = 0; j < m; j++) {
        uint32_t i = k->ridx[j];
        k->nxy[2 * i] = k->rnxy[2 * j];
        k->nxy[2 * i + 1] = k->rnxy[2 * j + 1];
        k->fb[i] = k->rfb[j];
        k->ok[i] = k->rok[j];
        if (k->rok[j] && k->rfb[j] <= k->cfg.fb_max_px)
            k->stats.rescued++;
    }
    return MMM_OK;
}

static mmm_status_t klt_track_live(mmm_klt_t *k)
{
    uint32_t n = 0;
    for (uint32_t s = 0; s < k->cfg.max_tracks; s++) {
        if (!k->id[s])
            continue;
        k->gather[n] = s;
        k->pxy[2 * n] = k->x_px[s];
        k->pxy[2 * n + 1] = k->y_px[s];
        n++;
    }
    assert(n == k->nlive);
    if (n == 0)
        return MMM_OK;
    const uint32_t full = k->cfg.levels;
    const uint32_t lv =
        k->cfg.adaptive_levels ? mmm_cv_klt_levels_for(k->cfg.win_px, full, k->cfg.min_levels,
                                                       k->cfg.level_margin, k->motion_px)
                               : full;
    /* Prediction: the track's last displacement (new tracks: the last frame's median).
     * Not on the first tracked frame of a sequence, whose motion is unknown. */
    const int pred = k->cfg.predict && isfinite(k->motion_px);
    if (pred) {
        for (uint32_t i = 0; i < n; i++) {
            uint32_t s = k->gather[i];
            int hv = k->age[s] >= 2;
            k->gxy[2 * i] = k->pxy[2 * i] + (hv ? k->vx_px[s] : k->vmed_x_px);
            k->gxy[2 * i + 1] = k->pxy[2 * i + 1] + (hv ? k->vy_px[s] : k->vmed_y_px);
        }
    }
    mmm_status_t st =
        mmm_cv_klt_track(k->cv, lv, k->pxy, pred ? k->gxy : NULL, n, k->nxy, k->fb, k->ok);
    if (st != MMM_OK)
        return st;
    k->stats.tracked_frames++;
    k->stats.levels_sum += lv;
    if (lv < full) {
        st = klt_retry_full(k, n);
        if (st != MMM_OK)
            return st;
    }
    const float maxx = (float)k->width_px - 1.0f, maxy = (float)k->height_px - 1.0f;
    uint32_t nmot = 0;
    for (uint32_t i = 0; i < n; i++) {
        uint32_t s = k->gather[i];
        float x = k->nxy[2 * i], y = k->nxy[2 * i + 1];
        if (!k->ok[i] || !isfinite(x) || !isfinite(y)) {
            k->stats.died_lk++;
            klt_kill(k, s);
        } else if (x < 0.0f || y < 0.0f || x > maxx || y > maxy) {
            k->stats.died_border++;
            klt_kill(k, s);
        } else if (!(k->fb[i] <= k->cfg.fb_max_px)) {
            k->stats.died_fb++;
            klt_kill(k, s);
        } else {
            float dx = x - k->x_px[s], dy = y - k->y_px[s];
            float ex = pred ? x - k->gxy[2 * i] : dx, ey = pred ? y - k->gxy[2 * i + 1] : dy;
            if (k->cfg.predict) { /* velocities for the next frame's prediction */
                k->mvx[nmot] = dx;
                k->mvy[nmot] = dy;
                k->vx_px[s] = dx;
                k->vy_px[s] = dy;
            }
            k->mot[nmot++] = sqrtf(ex * ex + ey * ey);
            k->x_px[s] = x;
            k->y_px[s] = y;
            k->age[s]++;
        }
    }
    k->fail_share = (float)(n - nmot) / (float)n;
    k->motion_px = nmot >= 8 ? klt_select(k->mot, nmot, (nmot * 9u) / 10u) : INFINITY;
    k->vmed_x_px = k->vmed_y_px = 0.0f;
    if (k->cfg.predict && nmot >= 8) {
        k->vmed_x_px = klt_select(k->mvx, nmot, nmot / 2u);
        k->vmed_y_px = klt_select(k->mvy, nmot, nmot / 2u);
    }
    return MMM_OK;
}

static mmm_status_t klt_refill(mmm_klt_t *k)
{
    if (k->nfree < k->cfg.refill_min_free)
        return MMM_OK;
    uint32_t want = k->cfg.max_corners < k->nfree ? k->cfg.max_corners : k->nfree;
    /* Live points to avoid: gathered into pxy (scratch). */
    uint32_t n = 0;
    for (uint32_t s = 0; s < k->cfg.max_tracks; s++) {
        if (!k->id[s])
            continue;
        k->pxy[2 * n] = k->x_px[s];
        k->pxy[2 * n + 1] = k->y_px[s];
        n++;
    }
    uint32_t got = 0;
    mmm_status_t st = mmm_cv_klt_detect(k->cv, k->pxy, n, want, k->cxy, &got);
    if (st != MMM_OK)
        return st;
    k->stats.refills++;
    for (uint32_t i = 0; i < got && k->nfree > 0; i++) {
        uint32_t s = k->free_list[--k->nfree];
        k->id[s] = k->next_id++;
        k->x_px[s] = k->cxy[2 * i];
        k->y_px[s] = k->cxy[2 * i + 1];
        k->age[s] = 1;
        k->nlive++;
        k->stats.born++;
    }
    return MMM_OK;
}

mmm_status_t mmm_klt_step(mmm_klt_t *k, const mmm_img_u8_t *gray)
{
    if (!k || !k->cv || !gray || !gray->data || gray->channels != 1 || !gray->width ||
        !gray->height)
        return MMM_E_INVAL;
    if (gray->width > k->cfg.max_width_px || gray->height > k->cfg.max_height_px)
        return MMM_E_FULL;
    if (k->width_px && (gray->width != k->width_px || gray->height != k->height_px))
        mmm_klt_reset(k);
    mmm_status_t st = mmm_cv_klt_push(k->cv, gray);
    if (st != MMM_OK)
        return st;
    k->width_px = gray->width;
    k->height_px = gray->height;
    if (mmm_cv_klt_can_track(k->cv)) {
        st = klt_track_live(k);
        if (st != MMM_OK)
            return st;
    }
    return klt_refill(k);
}

void mmm_klt_fini(mmm_klt_t *k)
{
    if (!k)
        return;
    mmm_cv_klt_destroy(k->cv);
    k->cv = NULL;
}

uint32_t mmm_klt_track_count(const mmm_klt_t *k)
{
    return k->nlive;
}

uint32_t mmm_klt_capacity(const mmm_klt_t *k)
{
    return k->cfg.max_tracks;
}

uint64_t mmm_klt_track_id(const mmm_klt_t *k, uint32_t slot)
{
    return slot < k->cfg.max_tracks ? k->id[slot] : 0;
}

const mmm_klt_stats_t *mmm_klt_stats(const mmm_klt_t *k)
{
    return &k->stats;
}
