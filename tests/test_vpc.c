/* test_vpc: the place-classifier interface (localizer/mmm_vpc.h) on a tiny hand-made map
 * with real ORB descriptors of synthetic textures, and the BOW vocabulary file. */
#include "mmm_test.h"

#include <math.h>
#include <string.h>

#include "mmm_loc_fixture.h"
#include "mmm_vocab.h"
#include "mmm_vpc.h"
#include "mmm_vpc_internal.h"

typedef struct st {
    lf_map_t f;
    mmm_map_t *map;
    mmm_vocab_t *voc;
    mmm_cv_orb_t *orb;
    char path[4200];
} st_t;

static _Alignas(64) uint8_t g_mem[4 << 20];

static int setup(void **state)
{
    static st_t s;
    memset(&s.map, 0, sizeof s - offsetof(st_t, map));
    snprintf(s.path, sizeof s.path, "%s/tiny.mmmmap", mmm_test_tmp_dir());
    assert_int_equal(lf_make_map(&s.f, s.path, 1.0), 0);
    char err[512];
    assert_int_equal(mmm_map_read(s.path, &s.map, err, sizeof err), MMM_OK);
    assert_int_equal(mmm_cv_orb_create(500, 20, &s.orb), MMM_OK);
    *state = &s;
    return 0;
}

static int teardown(void **state)
{
    st_t *s = *state;
    mmm_vocab_free(s->voc);
    mmm_cv_orb_destroy(s->orb);
    mmm_map_free(s->map);
    return 0;
}

/* ORB of a crop of map image i (x 30..290, y 25..215): a view into the image, no copy */
static uint32_t crop_desc(st_t *s, int i, uint8_t *desc, uint32_t cap)
{
    mmm_img_u8_t v = {260, 190, LF_W, 1, s->f.img[i] + 25 * LF_W + 30};
    uint32_t n = 0;
    assert_int_equal(mmm_cv_orb_compute(s->orb, &v, NULL, desc, NULL, cap, &n), MMM_OK);
    assert_true(n > 20);
    return n;
}

static int argmax(const float *v, int n)
{
    int b = 0;
    for (int i = 1; i < n; i++)
        if (v[i] > v[b])
            b = i;
    return b;
}

static void check_crops_rank_own_image(st_t *s, const char *name, const mmm_vpc_config_t *cfg)
{
    const mmm_vpc_ops_t *ops = mmm_vpc_find(name);
    assert_non_null(ops);
    mmm_vpc_t v;
    size_t need = mmm_vpc_mem_size(ops, s->map, cfg);
    assert_true(need > 0 && need <= sizeof g_mem);
    assert_int_equal(mmm_vpc_init(&v, ops, s->map, cfg, g_mem, need), MMM_OK);
    static uint8_t desc[500 * 32];
    float sc[LF_NIMG];
    for (int i = 0; i < LF_NCLS; i++) {
        uint32_t n = crop_desc(s, i, desc, 500);
        mmm_vpc_query_t q = {{LF_W, LF_H, LF_W, 1, s->f.img[i]}, desc, n, NULL};
        assert_int_equal(mmm_vpc_score(&v, &q, sc), MMM_OK);
        if (argmax(sc, LF_NIMG) != i)
            fail_msg("%s: crop of image %d ranks image %d first (%.3f vs %.3f)", name, i,
                     argmax(sc, LF_NIMG), sc[argmax(sc, LF_NIMG)], sc[i]);
        assert_true(sc[i] > 0);
        for (int k = 0; k < LF_NIMG; k++)
            assert_true(sc[k] >= 0);
        if (strcmp(name, "bow") != 0)
            MMM_ASSERT_NEAR(sc[4], 0.0, 0); /* image 4 holds no class */
        /* same input, same output */
        float sc2[LF_NIMG];
        assert_int_equal(mmm_vpc_score(&v, &q, sc2), MMM_OK);
        assert_memory_equal(sc, sc2, sizeof sc);
    }
    assert_true(mmm_vpc_model_bytes(&v) > 0);
    mmm_vpc_fini(&v);
}

/* One class held by every image, its descriptors computed in images 0..3 (tagged): the
 * route position of the matched descriptors locates a crop inside the class's span. */
static void test_vpc_mmmbow_descriptor_image_locates_within_class(void **state)
{
    st_t *s = *state;
    lf_map_t *f = &s->f;
    mmm_msg_map_t m = f->m; /* the fixture's images, poses and descriptors */
    static int32_t nent[LF_NIMG], inv[LF_NIMG], nimg[1], ntraj[1] = {10}, ndesc[1];
    static int16_t boxes[LF_NIMG][4];
    static int16_t *rows[LF_NIMG];
    static int32_t dimg[LF_NCLS * LF_MAXD];
    uint32_t codes[LF_NIMG] = {0};
    uint8_t packed[8] = {0};
    for (int i = 0; i < LF_NIMG; i++) {
        nent[i] = 1;
        inv[i] = i;
        memcpy(boxes[i], f->boxes[0], sizeof boxes[i]);
        rows[i] = boxes[i];
    }
    int32_t nd = 0;
    for (int c = 0; c < LF_NCLS; c++)
        for (int32_t k = 0; k < f->cls_ndesc[c]; k++)
            dimg[nd++] = c; /* class c's descriptors came from image c */
    nimg[0] = LF_NIMG;
    ndesc[0] = nd;
    m.image_nentries = nent;
    m.nclasses = 1;
    m.class_bits = (int32_t)mmm_map_class_bits(1);
    m.nentries = LF_NIMG;
    m.packed_bytes = (int32_t)mmm_map_packed_bytes(LF_NIMG, (uint32_t)m.class_bits);
    mmm_map_pack(codes, LF_NIMG, (uint32_t)m.class_bits, packed);
    m.packed_classes = packed;
    m.entry_box_px = rows;
    m.class_nimages = nimg;
    m.class_ntrajectories = ntraj;
    m.ninv = LF_NIMG;
    m.inv_images = inv;
    m.class_ndesc = ndesc;
    m.ndesc = nd;
    m.ndesc_image = nd;
    m.desc_image = dimg;
    char path[4300], err[512];
    snprintf(path, sizeof path, "%s.span", s->path);
    assert_int_equal(mmm_map_write(path, &m, err, sizeof err), MMM_OK);
    mmm_map_t *map = NULL;
    assert_int_equal(mmm_map_read(path, &map, err, sizeof err), MMM_OK);
    assert_int_equal(map->m.ndesc_image, nd);
    const mmm_vpc_ops_t *ops = mmm_vpc_find("mmm-bow");
    static uint8_t desc[500 * 32];
    float sc[LF_NIMG];
    for (int pass = 0; pass < 2; pass++) {
        mmm_vpc_config_t cfg = mmm_vpc_config_default();
        cfg.src_sigma_m = pass == 0 ? 0.0f : 1.0f; /* before: evenly; after: located */
        mmm_vpc_t v;
        size_t need = mmm_vpc_mem_size(ops, map, &cfg);
        assert_true(need > 0 && need <= sizeof g_mem);
        assert_int_equal(mmm_vpc_init(&v, ops, map, &cfg, g_mem, need), MMM_OK);
        for (int i = 0; i < LF_NCLS; i++) {
            uint32_t n = crop_desc(s, i, desc, 500);
            mmm_vpc_query_t q = {{LF_W, LF_H, LF_W, 1, s->f.img[i]}, desc, n, NULL};
            assert_int_equal(mmm_vpc_score(&v, &q, sc), MMM_OK);
            if (pass == 0) {
                for (int k = 1; k < LF_NIMG; k++)
                    MMM_ASSERT_NEAR(sc[k], sc[0], 1e-6); /* the class's images alike */
                assert_true(sc[0] > 0);
            } else {
                assert_int_equal(argmax(sc, LF_NIMG), i);
                assert_true(sc[i] > 2.0f * sc[(i + 2) % LF_NIMG]);
            }
        }
        mmm_vpc_fini(&v);
    }
    mmm_map_free(map);
    /* a descriptor image out of range, or a count that is neither 0 nor ndesc, is refused */
    dimg[3] = LF_NIMG;
    assert_int_equal(mmm_map_check(&m, err, sizeof err), MMM_E_DECODE);
    assert_non_null(strstr(err, "descriptor 3"));
    dimg[3] = 0;
    m.ndesc_image = nd - 1;
    assert_int_equal(mmm_map_check(&m, err, sizeof err), MMM_E_DECODE);
    m.ndesc_image = 0; /* unknown: accepted, mmm-bow then spreads evenly */
    assert_int_equal(mmm_map_check(&m, err, sizeof err), MMM_OK);
}

/* ORB of the crop of image i with the keypoints in the full image's pixels */
static uint32_t crop_desc_xy(st_t *s, int i, uint8_t *desc, float *xy, uint32_t cap)
{
    mmm_img_u8_t v = {260, 190, LF_W, 1, s->f.img[i] + 25 * LF_W + 30};
    uint32_t n = 0;
    assert_int_equal(mmm_cv_orb_compute(s->orb, &v, NULL, desc, xy, cap, &n), MMM_OK);
    assert_true(n > 20);
    for (uint32_t k = 0; k < n; k++) {
        xy[2 * k] += 30;
        xy[2 * k + 1] += 25;
    }
    return n;
}

static float score_sum(const float *sc)
{
    float t = 0;
    for (int k = 0; k < LF_NIMG; k++)
        t += sc[k];
    return t;
}

/* bg_frames: the same view again draws no more votes than its running mean, so it scores
 * all zero (a flat update); a view of another class still stands out. bg_frames = 0 (the
 * paper's votes) scores the repeated view as before. */
static void test_vpc_mmmbow_background_silences_a_repeated_view(void **state)
{
    st_t *s = *state;
    const mmm_vpc_ops_t *ops = mmm_vpc_find("mmm-bow");
    static uint8_t d0[500 * 32], d1[500 * 32];
    uint32_t n0 = crop_desc(s, 0, d0, 500), n1 = crop_desc(s, 1, d1, 500);
    mmm_vpc_query_t q0 = {{LF_W, LF_H, LF_W, 1, s->f.img[0]}, d0, n0, NULL};
    mmm_vpc_query_t q1 = {{LF_W, LF_H, LF_W, 1, s->f.img[1]}, d1, n1, NULL};
    float sc[LF_NIMG];
    for (int bg = 0; bg <= 1; bg++) {
        mmm_vpc_config_t c = mmm_vpc_config_default();
        c.bg_frames = bg ? 10 : 0;
        c.bg_k = 0;
        mmm_vpc_t v;
        size_t need = mmm_vpc_mem_size(ops, s->map, &c);
        assert_true(need > 0 && need <= sizeof g_mem);
        assert_int_equal(mmm_vpc_init(&v, ops, s->map, &c, g_mem, need), MMM_OK);
        assert_int_equal(mmm_vpc_score(&v, &q0, sc), MMM_OK); /* first frame: raw votes */
        assert_int_equal(argmax(sc, LF_NIMG), 0);
        assert_true(sc[0] > 0);
        assert_int_equal(mmm_vpc_score(&v, &q0, sc), MMM_OK); /* the same view again */
        if (bg)
            MMM_ASSERT_NEAR(score_sum(sc), 0.0, 0);
        else
            assert_true(sc[0] > 0 && argmax(sc, LF_NIMG) == 0);
        assert_int_equal(mmm_vpc_score(&v, &q1, sc), MMM_OK); /* another class's view */
        assert_int_equal(argmax(sc, LF_NIMG), 1);
        assert_true(sc[1] > 0);
        mmm_vpc_fini(&v);
    }
}

/* geo_box_scale: matches clustered inside the class box keep their votes; the same matches
 * scattered over the image plane (one per box-sized window) score nothing; without the check
 * the scattered ones still vote. */
static void test_vpc_mmmbow_geometric_check_keeps_clusters_drops_scatter(void **state)
{
    st_t *s = *state;
    const mmm_vpc_ops_t *ops = mmm_vpc_find("mmm-bow");
    static uint8_t d[500 * 32];
    static float xy[500 * 2], far_xy[500 * 2];
    float sc[LF_NIMG];
    for (int i = 0; i < LF_NCLS; i++) {
        uint32_t n = crop_desc_xy(s, i, d, xy, 500);
        for (uint32_t k = 0; k < n; k++) { /* 400 px apart: wider than the 280 px box */
            far_xy[2 * k] = 400.0f * (float)k;
            far_xy[2 * k + 1] = 0;
        }
        for (int geo = 0; geo <= 1; geo++) {
            mmm_vpc_config_t c = mmm_vpc_config_default();
            c.geo_box_scale = geo ? 1.0f : 0.0f;
            mmm_vpc_t v;
            size_t need = mmm_vpc_mem_size(ops, s->map, &c);
            assert_int_equal(mmm_vpc_init(&v, ops, s->map, &c, g_mem, need), MMM_OK);
            mmm_vpc_query_t q = {{LF_W, LF_H, LF_W, 1, s->f.img[i]}, d, n, xy};
            assert_int_equal(mmm_vpc_score(&v, &q, sc), MMM_OK);
            assert_int_equal(argmax(sc, LF_NIMG), i);
            assert_true(sc[i] > 0);
            q.orb_xy_px = far_xy;
            assert_int_equal(mmm_vpc_score(&v, &q, sc), MMM_OK);
            if (geo)
                MMM_ASSERT_NEAR(score_sum(sc), 0.0, 0);
            else
                assert_true(sc[i] > 0);
            mmm_vpc_fini(&v);
        }
    }
}

static void test_vpc_registry_and_invalid_config(void **state)
{
    st_t *s = *state;
    assert_non_null(mmm_vpc_find("mmm-bow"));
    assert_non_null(mmm_vpc_find("index"));
    assert_non_null(mmm_vpc_find("bow"));
    assert_null(mmm_vpc_find("no-such-classifier"));
    mmm_vpc_config_t c = mmm_vpc_config_default();
    mmm_vpc_t v;
    /* bow without a vocabulary cannot serve the map */
    assert_int_equal(mmm_vpc_mem_size(mmm_vpc_find("bow"), s->map, &c), 0);
    assert_int_equal(mmm_vpc_init(&v, mmm_vpc_find("bow"), s->map, &c, g_mem, sizeof g_mem),
                     MMM_E_INVAL);
    c.ratio = 0;
    assert_int_equal(mmm_vpc_init(&v, mmm_vpc_find("mmm-bow"), s->map, &c, g_mem, sizeof g_mem),
                     MMM_E_INVAL);
    c = mmm_vpc_config_default();
    assert_int_equal(mmm_vpc_init(&v, mmm_vpc_find("mmm-bow"), s->map, &c, g_mem, 64),
                     MMM_E_NOMEM);
    assert_int_equal(mmm_vpc_init(&v, mmm_vpc_find("mmm-bow"), s->map, &c, g_mem, sizeof g_mem),
                     MMM_OK);
    /* more descriptors than the configured cap are refused */
    static uint8_t d[2000 * 32];
    float sc[LF_NIMG];
    mmm_vpc_query_t q = {{LF_W, LF_H, LF_W, 1, s->f.img[0]}, d, 1001, NULL};
    assert_int_equal(mmm_vpc_score(&v, &q, sc), MMM_E_INVAL);
}

static void test_vpc_mmmbow_crop_ranks_its_class_first(void **state)
{
    mmm_vpc_config_t c = mmm_vpc_config_default();
    check_crops_rank_own_image(*state, "mmm-bow", &c);
}

static void test_vpc_index_crop_ranks_its_class_first(void **state)
{
    mmm_vpc_config_t c = mmm_vpc_config_default();
    check_crops_rank_own_image(*state, "index", &c);
    c.index_top_k = 1;
    check_crops_rank_own_image(*state, "index", &c);
}

/* match_index 1 on the fixture: every crop ranks its own image first, as with the exact
 * scan, for both classifiers that share the vote core; and the argmax image is the exact
 * one's. */
static void test_vpc_indexed_crops_rank_own_image_as_exact(void **state)
{
    st_t *s = *state;
    mmm_vpc_config_t c = mmm_vpc_config_default();
    c.match_index = 1;
    check_crops_rank_own_image(s, "mmm-bow", &c);
    check_crops_rank_own_image(s, "index", &c);
    c.index_top_k = 1;
    check_crops_rank_own_image(s, "index", &c);
    /* argmax image of exact vs indexed, crop by crop */
    static uint8_t desc[500 * 32];
    static _Alignas(64) uint8_t mem2[2 << 20];
    const mmm_vpc_ops_t *ops = mmm_vpc_find("mmm-bow");
    mmm_vpc_config_t ce = mmm_vpc_config_default();
    ce.match_index = 0; /* the exact scan, the reference */
    mmm_vpc_config_t ci = ce;
    ci.match_index = 1;
    mmm_vpc_t ve, vi;
    size_t ne = mmm_vpc_mem_size(ops, s->map, &ce), ni = mmm_vpc_mem_size(ops, s->map, &ci);
    assert_true(ne > 0 && ne <= sizeof g_mem && ni > ne && ni <= sizeof mem2);
    assert_int_equal(mmm_vpc_init(&ve, ops, s->map, &ce, g_mem, ne), MMM_OK);
    assert_int_equal(mmm_vpc_init(&vi, ops, s->map, &ci, mem2, ni), MMM_OK);
    for (int i = 0; i < LF_NCLS; i++) {
        uint32_t n = crop_desc(s, i, desc, 500);
        mmm_vpc_query_t q = {{LF_W, LF_H, LF_W, 1, s->f.img[i]}, desc, n, NULL};
        float se[LF_NIMG], si[LF_NIMG];
        assert_int_equal(mmm_vpc_score(&ve, &q, se), MMM_OK);
        assert_int_equal(mmm_vpc_score(&vi, &q, si), MMM_OK);
        assert_int_equal(argmax(si, LF_NIMG), argmax(se, LF_NIMG));
    }
    mmm_vpc_fini(&ve);
    mmm_vpc_fini(&vi);
    /* per query descriptor (real ORB): the same decision (rejected, or the same class
     * descriptor) as exact */
    mmm_arena_t a;
    assert_int_equal(mmm_arena_init(&a, g_mem, sizeof g_mem), MMM_OK);
    static mmm_vpc_votes_t te, ti;
    assert_int_equal(mmm_vpc_votes_init(&te, s->map, &ce, &a), MMM_OK);
    assert_int_equal(mmm_vpc_votes_init(&ti, s->map, &ci, &a), MMM_OK);
    uint32_t same = 0, total = 0, acc = 0, lost = 0, extra = 0;
    for (int i = 0; i < LF_NCLS; i++) {
        uint32_t n = crop_desc(s, i, desc, 500);
        mmm_vpc_query_t q = {{LF_W, LF_H, LF_W, 1, s->f.img[i]}, desc, n, NULL};
        mmm_vpc_votes_compute(&te, &q);
        mmm_vpc_votes_compute(&ti, &q);
        static uint32_t me[500], mi[500];
        memset(me, 0xff, sizeof me);
        memset(mi, 0xff, sizeof mi);
        for (uint32_t j = 0; j < te.nmatch; j++)
            me[te.mq[j]] = te.match[j];
        for (uint32_t j = 0; j < ti.nmatch; j++)
            mi[ti.mq[j]] = ti.match[j];
        for (uint32_t k = 0; k < n; k++) {
            same += me[k] == mi[k];
            acc += me[k] != UINT32_MAX;
            lost += me[k] != UINT32_MAX && mi[k] == UINT32_MAX;
            extra += me[k] == UINT32_MAX && mi[k] != UINT32_MAX;
        }
        total += n;
    }
    print_message("fixture crops: %u / %u query descriptors decided as exact (exact accepts "
                  "%u; indexed rejects %u of them, accepts %u others), %.1f candidates per "
                  "query of %d\n",
                  same, total, acc, lost, extra, (double)ti.mih_cand_total / (double)ti.mih_queries,
                  s->map->m.ndesc);
    assert_true(same >= total * 95 / 100); /* measured: 859 / 866 = 99.2 % */
}

/* A synthetic map held in memory: SM_NCLS classes of SM_PER random descriptors, class c held
 * by image c alone (the derived tables written here, as mmm_map_read would). */
#define SM_NCLS 40
#define SM_PER 125
#define SM_ND (SM_NCLS * SM_PER)
typedef struct sm_map {
    mmm_map_t map;
    uint8_t desc[SM_ND][32];
    uint8_t *rows[SM_ND];
    int64_t utime[SM_NCLS];
    double s[SM_NCLS], x[SM_NCLS], y[SM_NCLS];
    int32_t nent[SM_NCLS], cls_nimg[SM_NCLS], cls_ntraj[SM_NCLS], inv[SM_NCLS], cls_ndesc[SM_NCLS];
    int16_t boxes[SM_NCLS][4];
    int16_t *box_rows[SM_NCLS];
    uint32_t codes[SM_NCLS];
    uint8_t packed[SM_NCLS];
    uint32_t entry_begin[SM_NCLS + 1], entry_class[SM_NCLS], inv_begin[SM_NCLS + 1],
        desc_begin[SM_NCLS + 1];
} sm_map_t;

/* nclasses (<= SM_NCLS) classes of SM_PER descriptors */
static void sm_make(sm_map_t *f, uint32_t nclasses, uint64_t seed)
{
    memset(f, 0, sizeof *f);
    mmm_rng_t r;
    mmm_rng_seed(&r, seed);
    const uint32_t nd = nclasses * SM_PER;
    for (uint32_t d = 0; d < nd; d++) {
        for (int k = 0; k < 32; k++)
            f->desc[d][k] = (uint8_t)mmm_rng_below(&r, 256);
        f->rows[d] = f->desc[d];
    }
    for (uint32_t c = 0; c < nclasses; c++) {
        f->utime[c] = 1000000 + (int64_t)c * 100000;
        f->s[c] = f->x[c] = (double)c;
        f->nent[c] = f->cls_nimg[c] = 1;
        f->cls_ntraj[c] = 10;
        f->inv[c] = (int32_t)c;
        f->cls_ndesc[c] = SM_PER;
        int16_t b[4] = {10, 10, 100, 80};
        memcpy(f->boxes[c], b, sizeof b);
        f->box_rows[c] = f->boxes[c];
        f->codes[c] = c;
        f->entry_begin[c + 1] = c + 1;
        f->entry_class[c] = c;
        f->inv_begin[c + 1] = c + 1;
        f->desc_begin[c + 1] = (c + 1) * SM_PER;
    }
    mmm_msg_map_t *m = &f->map.m;
    uint32_t bits = mmm_map_class_bits(nclasses);
    mmm_map_pack(f->codes, nclasses, bits, f->packed);
    m->format_version = MMM_MAP_FORMAT_VERSION;
    m->image_width_px = 320;
    m->image_height_px = 240;
    m->spacing_m = 1;
    m->route_length_m = nclasses - 1;
    m->nimages = (int32_t)nclasses;
    m->image_utime = f->utime;
    m->image_s_m = f->s;
    m->image_x_m = f->x;
    m->image_y_m = f->y;
    m->image_nentries = f->nent;
    m->nclasses = (int32_t)nclasses;
    m->class_bits = (int32_t)bits;
    m->nentries = (int32_t)nclasses;
    m->packed_bytes = (int32_t)mmm_map_packed_bytes(nclasses, bits);
    m->packed_classes = f->packed;
    m->entry_box_px = f->box_rows;
    m->class_nimages = f->cls_nimg;
    m->class_ntrajectories = f->cls_ntraj;
    m->ninv = (int32_t)nclasses;
    m->inv_images = f->inv;
    m->class_ndesc = f->cls_ndesc;
    m->ndesc = (int32_t)nd;
    m->desc = f->rows;
    f->map.entry_begin = f->entry_begin;
    f->map.entry_class = f->entry_class;
    f->map.inv_begin = f->inv_begin;
    f->map.desc_begin = f->desc_begin;
    char err[256];
    assert_int_equal(mmm_map_check(m, err, sizeof err), MMM_OK);
}

/* out = src with k distinct random bits flipped */
static void flip_bits(mmm_rng_t *r, const uint8_t *src, uint32_t k, uint8_t *out)
{
    uint8_t pos[256];
    for (int b = 0; b < 256; b++)
        pos[b] = (uint8_t)b;
    memcpy(out, src, 32);
    for (uint32_t i = 0; i < k; i++) { /* partial Fisher-Yates: the first k of a shuffle */
        uint32_t j = i + mmm_rng_below(r, 256 - i);
        uint8_t t = pos[i];
        pos[i] = pos[j];
        pos[j] = t;
        out[pos[i] >> 3] ^= (uint8_t)(1u << (pos[i] & 7));
    }
}

/* The nearest descriptor (and with the default ratio test, the accept/reject decision) of
 * noisy copies: 1000 map descriptors with 0..40 random bits flipped, against a 5000-descriptor
 * map (40 classes). Exact vs match_index 1 agree for >= 95 % of the queries; measured: 100 %
 * (every copy within 31 bits is found by construction, 32..40 with p >= 0.999). Same input
 * twice: the same matches. */
static void test_vpc_indexed_finds_the_nearest_of_noisy_copies(void **state)
{
    (void)state;
    static sm_map_t f;
    sm_make(&f, SM_NCLS, 77);
    enum { NQ = 1000, MAXFLIP = 40 };
    static uint8_t qd[NQ][32];
    mmm_rng_t r;
    mmm_rng_seed(&r, 78);
    for (int i = 0; i < NQ; i++)
        flip_bits(&r, f.desc[mmm_rng_below(&r, SM_ND)], mmm_rng_below(&r, MAXFLIP + 1), qd[i]);
    mmm_vpc_query_t q = {{0, 0, 0, 1, NULL}, &qd[0][0], NQ, NULL};
    for (int pass = 0; pass < 2; pass++) {
        mmm_vpc_config_t ce = mmm_vpc_config_default();
        ce.match_index = 0; /* the exact scan, the reference */
        ce.max_query_desc = NQ;
        if (pass == 0) { /* the nearest descriptor itself: accept every match */
            ce.ratio = 1.0f;
            ce.max_hamming = 256;
        }
        mmm_vpc_config_t ci = ce;
        ci.match_index = 1;
        mmm_arena_t a;
        assert_int_equal(mmm_arena_init(&a, g_mem, sizeof g_mem), MMM_OK);
        assert_true(mmm_vpc_votes_mem_size(&f.map, &ce) + mmm_vpc_votes_mem_size(&f.map, &ci) <=
                    sizeof g_mem);
        static mmm_vpc_votes_t ve, vi;
        assert_int_equal(mmm_vpc_votes_init(&ve, &f.map, &ce, &a), MMM_OK);
        assert_int_equal(mmm_vpc_votes_init(&vi, &f.map, &ci, &a), MMM_OK);
        assert_null(ve.mih_begin);
        assert_non_null(vi.mih_begin);
        assert_int_equal(vi.mih_bits, 13); /* ceil(log2 5000) */
        mmm_vpc_votes_compute(&ve, &q);
        mmm_vpc_votes_compute(&vi, &q);
        /* per query: the matched descriptor, or UINT32_MAX when rejected */
        static uint32_t me[NQ], mi[NQ];
        memset(me, 0xff, sizeof me);
        memset(mi, 0xff, sizeof mi);
        for (uint32_t j = 0; j < ve.nmatch; j++)
            me[ve.mq[j]] = ve.match[j];
        for (uint32_t j = 0; j < vi.nmatch; j++)
            mi[vi.mq[j]] = vi.match[j];
        uint32_t same = 0, accepted = 0;
        for (int i = 0; i < NQ; i++) {
            same += me[i] == mi[i];
            accepted += me[i] != UINT32_MAX;
        }
        print_message("match_index 1, pass %d: %u / %d queries as exact (%u accepted by exact), "
                      "%.1f candidates per query of %d\n",
                      pass, same, NQ, accepted, (double)vi.mih_cand_total / (double)vi.mih_queries,
                      SM_ND);
        assert_true(same >= NQ * 95 / 100);
        if (pass == 0)
            assert_int_equal(accepted, NQ);
        assert_true((double)vi.mih_cand_total / (double)vi.mih_queries < SM_ND / 5.0);
        /* same input again (new epochs): same output */
        static uint32_t keep[NQ];
        uint32_t nkeep = vi.nmatch;
        memcpy(keep, vi.match, (size_t)nkeep * 4);
        mmm_vpc_votes_compute(&vi, &q);
        assert_int_equal(vi.nmatch, nkeep);
        assert_memory_equal(vi.match, keep, (size_t)nkeep * 4);
    }
}

/* Bounded buckets (index_bucket_cap, issue 16) on a map with one skewed bucket: 2000 of the
 * 5000 class descriptors (every other one of each class's first 100) share substring 0 =
 * 0x0000, so table 0's bucket of that key holds 2000+ entries and the others about 0.6 (t 13,
 * w 16). 200 queries, noisy copies (0..20 bits) of a skewed descriptor or of another one,
 * looked up one at a time (the candidates each, from mmm_vpc_index_counts).
 * Before: a skewed query measures >= 2000 candidates. After (cap 8, skipped or sampled): at
 * most 16 (w + 1) 8 each, and the nearest is still the exact one (at most 20 flips over the
 * 15 other substrings leave one within a bit, in a bucket of <= 8). Cap 0 (the default) is
 * the lookup without a cap: the exact nearest of every query, and a cap above every bucket
 * changes nothing. index_bucket_cap_k gives B = ceil(k t); bad values are refused. */
static void test_vpc_bucket_cap_bounds_the_candidates_of_a_skewed_bucket(void **state)
{
    (void)state;
    static sm_map_t f;
    sm_make(&f, SM_NCLS, 161);
    enum { NQ = 200, MAXFLIP = 20, NSKEW = 2000, CAP = 8 };
    for (uint32_t c = 0; c < SM_NCLS; c++)
        for (uint32_t i = 0; i < 2 * NSKEW / SM_NCLS; i += 2)
            f.desc[c * SM_PER + i][0] = f.desc[c * SM_PER + i][1] = 0;
    static uint8_t qd[NQ][32];
    static uint32_t src[NQ], want[NQ];
    mmm_rng_t r;
    mmm_rng_seed(&r, 162);
    for (int i = 0; i < NQ; i++) { /* even i: a skewed source; odd i: any other */
        uint32_t c = mmm_rng_below(&r, SM_NCLS), k = mmm_rng_below(&r, NSKEW / SM_NCLS);
        src[i] = c * SM_PER + (i % 2 ? 2 * k + 1 : 2 * k);
        flip_bits(&r, f.desc[src[i]], mmm_rng_below(&r, MAXFLIP + 1), qd[i]);
        uint32_t best = 0, hb = 1000; /* brute force: the nearest, lowest index on ties */
        for (uint32_t d = 0; d < SM_ND; d++) {
            uint32_t h = mmm_vpc_hamming(qd[i], f.desc[d]);
            if (h < hb) {
                hb = h;
                best = d;
            }
        }
        want[i] = best;
    }
    mmm_vpc_config_t c0 = mmm_vpc_config_default();
    assert_int_equal(c0.index_bucket_cap, 0); /* off by default */
    assert_true(c0.index_bucket_cap_k == 0 && c0.index_bucket_sample == 0);
    c0.max_query_desc = 1;
    c0.ratio = 1.0f; /* accept every nearest: the matched descriptor is the nearest */
    c0.max_hamming = 256;
    /* variants: cap 0, cap above every bucket, cap 8 skipped, cap 8 sampled */
    const uint32_t caps[4] = {0, SM_ND, CAP, CAP}, samp[4] = {0, 0, 0, 1};
    double mean_skew[4];
    uint64_t cand_all[4];
    static uint32_t got[4][NQ];
    for (int v = 0; v < 4; v++) {
        mmm_vpc_config_t c = c0;
        c.index_bucket_cap = caps[v];
        c.index_bucket_sample = samp[v];
        mmm_arena_t a;
        assert_int_equal(mmm_arena_init(&a, g_mem, sizeof g_mem), MMM_OK);
        assert_true(mmm_vpc_votes_mem_size(&f.map, &c) <= sizeof g_mem);
        static mmm_vpc_votes_t vt;
        assert_int_equal(mmm_vpc_votes_init(&vt, &f.map, &c, &a), MMM_OK);
        assert_int_equal(vt.mih_bits, 13);
        assert_int_equal(vt.mih_cap, caps[v]);
        const uint32_t bound = MMM_VPC_MIH_TABLES * (vt.mih_key_bits + 1) * CAP;
        uint64_t max_cand = 0, skew_sum = 0;
        for (int i = 0; i < NQ; i++) {
            mmm_vpc_query_t q = {{0, 0, 0, 1, NULL}, qd[i], 1, NULL};
            const uint64_t before = vt.mih_cand_total;
            mmm_vpc_votes_compute(&vt, &q);
            const uint64_t n = vt.mih_cand_total - before;
            max_cand = n > max_cand ? n : max_cand;
            skew_sum += i % 2 ? 0 : n;
            assert_int_equal(vt.nmatch, 1);
            got[v][i] = vt.match[0];
        }
        mean_skew[v] = (double)skew_sum / (NQ / 2);
        cand_all[v] = vt.mih_cand_total;
        print_message("bucket cap %u (%s): %.1f candidates a skewed query, %.1f a query, max %llu; "
                      "%.2f probes a query met a larger bucket\n", caps[v],
                      samp[v] ? "sampled" : "skipped", mean_skew[v],
                      (double)vt.mih_cand_total / NQ, (unsigned long long)max_cand,
                      (double)vt.mih_capped / NQ);
        if (caps[v] == CAP) {
            assert_true(max_cand <= bound);
            assert_true(vt.mih_capped >= NQ / 4); /* most skewed queries met the big bucket */
        } else {
            assert_int_equal(vt.mih_capped, 0);
        }
        for (int i = 0; i < NQ; i++) /* exact nearest, with or without the cap */
            assert_int_equal(got[v][i], want[i]);
    }
    assert_true(mean_skew[0] >= NSKEW / 2); /* uncapped: the whole skewed bucket (when the
                                               query's key 0 is within a bit of 0x0000) */
    assert_true(mean_skew[2] < mean_skew[0] / 5 && mean_skew[3] < mean_skew[0] / 5);
    assert_int_equal(cand_all[1], cand_all[0]); /* an inert cap is the uncapped lookup */
    assert_memory_equal(got[1], got[0], sizeof got[0]);
    /* B = ceil(k t): k 0.5, t 13 -> 7; an explicit cap wins */
    mmm_vpc_config_t ck = c0;
    ck.index_bucket_cap_k = 0.5f;
    mmm_arena_t a;
    assert_int_equal(mmm_arena_init(&a, g_mem, sizeof g_mem), MMM_OK);
    static mmm_vpc_votes_t vk;
    assert_int_equal(mmm_vpc_votes_init(&vk, &f.map, &ck, &a), MMM_OK);
    assert_int_equal(vk.mih_cap, 7);
    ck.index_bucket_cap = 30;
    assert_int_equal(mmm_arena_init(&a, g_mem, sizeof g_mem), MMM_OK);
    assert_int_equal(mmm_vpc_votes_init(&vk, &f.map, &ck, &a), MMM_OK);
    assert_int_equal(vk.mih_cap, 30);
    /* through the public API: the cap in force and the capped probes */
    const mmm_vpc_ops_t *ops = mmm_vpc_find("mmm-bow");
    size_t need = mmm_vpc_mem_size(ops, &f.map, &ck);
    assert_true(need > 0 && need <= sizeof g_mem);
    mmm_vpc_t b;
    assert_int_equal(mmm_vpc_init(&b, ops, &f.map, &ck, g_mem, need), MMM_OK);
    uint32_t bc = 0;
    uint64_t capped = 1;
    mmm_vpc_index_cap(&b, &bc, &capped);
    assert_int_equal(bc, 30);
    assert_int_equal(capped, 0);
    mmm_vpc_fini(&b);
    mmm_vpc_config_t bad = c0;
    bad.index_bucket_sample = 2;
    assert_int_equal(mmm_vpc_mem_size(ops, &f.map, &bad), 0);
    bad = c0;
    bad.index_bucket_cap_k = -1.0f;
    assert_int_equal(mmm_vpc_mem_size(ops, &f.map, &bad), 0);
    bad.index_bucket_cap_k = NAN;
    assert_int_equal(mmm_vpc_mem_size(ops, &f.map, &bad), 0);
}

/* vote_margin 1: each accepted match weighs 1 - d1 / (ratio d2) in mmm-bow's scores instead of
 * 1, d1 / d2 measured here by brute force over the map's descriptors; the vote counts (what
 * index reads) do not change. Exact copies of class 0's descriptors keep nearly a whole vote
 * each; noisy copies of class 1's (45 bits flipped) keep much less, so class 1's share of
 * mmm-bow's score falls. */
static void test_vpc_vote_margin_weighs_distinctive_matches(void **state)
{
    (void)state;
    static sm_map_t f;
    sm_make(&f, 10, 93);
    enum { NA = 10, NB = 30, NQ = NA + NB };
    static uint8_t qd[NQ][32];
    mmm_rng_t r;
    mmm_rng_seed(&r, 94);
    for (int i = 0; i < NA; i++)
        memcpy(qd[i], f.desc[i], 32);
    for (int i = 0; i < NB; i++)
        flip_bits(&r, f.desc[SM_PER + i], 45, qd[NA + i]);
    const mmm_vpc_config_t c0 = mmm_vpc_config_default();
    /* the expected margin of every query, by brute force */
    double want[10] = {0};
    uint32_t pass[10] = {0};
    const uint32_t nd = (uint32_t)f.map.m.ndesc;
    for (int i = 0; i < NQ; i++) {
        uint32_t d1 = 1000, d2 = 1000, c1 = 0;
        for (uint32_t d = 0; d < nd; d++) {
            uint32_t h = mmm_vpc_hamming(qd[i], f.desc[d]), c = d / SM_PER;
            if (h < d1) {
                if (c != c1)
                    d2 = d1;
                d1 = h;
                c1 = c;
            } else if (c != c1 && h < d2) {
                d2 = h;
            }
        }
        if (d1 > c0.max_hamming || (float)d1 >= c0.ratio * (float)d2)
            continue;
        pass[c1]++;
        want[c1] += 1.0 - (double)d1 / ((double)c0.ratio * (double)d2);
    }
    assert_int_equal(pass[0], NA);
    assert_true(pass[1] >= NB / 2); /* most noisy copies still pass the ratio test */
    mmm_vpc_query_t q = {{0, 0, 0, 1, NULL}, &qd[0][0], NQ, NULL};
    float share[2];
    for (uint32_t vm = 0; vm <= 1; vm++) {
        mmm_vpc_config_t c = c0;
        c.max_query_desc = NQ;
        c.match_index = 0;
        c.vote_margin = vm;
        /* the vote core: counts unchanged, one weight per accepted match */
        mmm_arena_t a;
        assert_int_equal(mmm_arena_init(&a, g_mem, sizeof g_mem), MMM_OK);
        static mmm_vpc_votes_t v;
        assert_int_equal(mmm_vpc_votes_init(&v, &f.map, &c, &a), MMM_OK);
        mmm_vpc_votes_compute(&v, &q);
        double wsum[10] = {0};
        for (uint32_t j = 0; j < v.nmatch; j++)
            wsum[v.desc_class[v.match[j]]] += v.mw[j];
        for (uint32_t k = 0; k < 10; k++) {
            assert_float_equal(v.votes[k], (float)pass[k], 0);
            assert_float_equal(wsum[k], vm ? want[k] : (double)pass[k], 1e-4);
        }
        /* mmm-bow's scores (one image a class here): class 1's share */
        const mmm_vpc_ops_t *ops = mmm_vpc_find("mmm-bow");
        size_t need = mmm_vpc_mem_size(ops, &f.map, &c);
        assert_true(need > 0 && need <= sizeof g_mem);
        mmm_vpc_t b;
        assert_int_equal(mmm_vpc_init(&b, ops, &f.map, &c, g_mem, need), MMM_OK);
        float sc[10];
        assert_int_equal(mmm_vpc_score(&b, &q, sc), MMM_OK);
        share[vm] = sc[1] / (sc[0] + sc[1]);
        mmm_vpc_fini(&b);
    }
    print_message("vote_margin: class 1's share of mmm-bow's score %.3f without, %.3f with\n",
                  (double)share[0], (double)share[1]);
    assert_float_equal(share[0], (double)pass[1] / (pass[0] + pass[1]), 1e-4);
    assert_float_equal(share[1], want[1] / (want[0] + want[1]), 1e-4);
    assert_true(share[1] < share[0] - 0.1f);
    mmm_vpc_config_t bad = c0;
    bad.vote_margin = 2;
    assert_int_equal(mmm_vpc_mem_size(mmm_vpc_find("mmm-bow"), &f.map, &bad), 0);
}

/* Background descriptors (map format 5) as "none of the classes": queries that are noisy
 * copies of class 2's descriptors vote for class 2, except those whose nearest is a
 * background descriptor (here: the query itself), which vote for no class; none_desc 0 ignores
 * the background; exact and indexed lookups agree. none_k then weighs the frame's evidence by
 * V / (V + k) and spreads the rest flat. */
static void test_vpc_background_descriptors_vote_for_no_class(void **state)
{
    (void)state;
    static sm_map_t f;
    sm_make(&f, 10, 91);
    enum { NQ = 100, NBG = 50 };
    static uint8_t qd[NQ][32];
    static uint8_t *bgrows[NBG];
    mmm_rng_t r;
    mmm_rng_seed(&r, 92);
    for (int i = 0; i < NQ; i++)
        flip_bits(&r, f.desc[2 * SM_PER + i], 10, qd[i]);
    for (int i = 0; i < NBG; i++)
        bgrows[i] = qd[2 * i]; /* every other query is background */
    f.map.m.nbg_desc = NBG;
    f.map.m.bg_desc = bgrows;
    char err[256];
    assert_int_equal(mmm_map_check(&f.map.m, err, sizeof err), MMM_OK);
    mmm_vpc_query_t q = {{0, 0, 0, 1, NULL}, &qd[0][0], NQ, NULL};
    for (uint32_t mi = 0; mi < 2; mi++)
        for (uint32_t use = 0; use < 2; use++) {
            mmm_vpc_config_t c = mmm_vpc_config_default();
            c.max_query_desc = NQ;
            c.match_index = mi;
            c.none_desc = use;
            mmm_arena_t a;
            assert_int_equal(mmm_arena_init(&a, g_mem, sizeof g_mem), MMM_OK);
            static mmm_vpc_votes_t v;
            assert_int_equal(mmm_vpc_votes_init(&v, &f.map, &c, &a), MMM_OK);
            assert_int_equal(v.ndesc, 10 * SM_PER + (use ? NBG : 0));
            mmm_vpc_votes_compute(&v, &q);
            float others = 0;
            for (uint32_t k = 0; k < 10; k++)
                others += k == 2 ? 0 : v.votes[k];
            print_message("match_index %u, none_desc %u: class 2 %.0f votes, others %.0f, "
                          "none %llu\n", mi, use, (double)v.votes[2], (double)others,
                          (unsigned long long)v.none_votes);
            assert_true(others == 0);
            assert_true(v.votes[2] == (use ? NQ - NBG : NQ));
            assert_int_equal(v.none_votes, use ? NBG : 0);
            if (!(mi == 0 && use == 1))
                continue;
            /* none_k: 50 votes, k 50 -> half the unit follows the scores, half is flat */
            float sc[10] = {0};
            sc[2] = 4.0f;
            v.cfg.none_k = 50.0f;
            mmm_vpc_votes_confidence(&v, sc, 10);
            assert_float_equal(sc[2], 0.5f + 0.05f, 1e-6);
            assert_float_equal(sc[7], 0.05f, 1e-6);
            float zero[10] = {0};
            mmm_vpc_votes_confidence(&v, zero, 10); /* all zero stays all zero (flat) */
            assert_true(zero[0] == 0 && zero[9] == 0);
        }
    f.map.m.nbg_desc = 0;
    f.map.m.bg_desc = NULL;
}

/* match_index other than 0/1 is refused by mem_size and init; match_index 1 needs its larger
 * block; a map too large for the tables is refused. */
static void test_vpc_match_index_invalid_rejected(void **state)
{
    st_t *s = *state;
    mmm_vpc_config_t c = mmm_vpc_config_default();
    assert_int_equal(c.match_index, 1); /* indexed by default */
    mmm_vpc_t v;
    c.match_index = 2;
    assert_int_equal(mmm_vpc_mem_size(mmm_vpc_find("mmm-bow"), s->map, &c), 0);
    assert_int_equal(mmm_vpc_init(&v, mmm_vpc_find("mmm-bow"), s->map, &c, g_mem, sizeof g_mem),
                     MMM_E_INVAL);
    assert_int_equal(mmm_vpc_init(&v, mmm_vpc_find("index"), s->map, &c, g_mem, sizeof g_mem),
                     MMM_E_INVAL);
    c.match_index = UINT32_MAX;
    assert_int_equal(mmm_vpc_mem_size(mmm_vpc_find("index"), s->map, &c), 0);
    /* the indexed block is larger: one byte short of it is MMM_E_NOMEM */
    c.match_index = 1;
    size_t need = mmm_vpc_mem_size(mmm_vpc_find("mmm-bow"), s->map, &c);
    assert_true(need > 0);
    assert_int_equal(mmm_vpc_init(&v, mmm_vpc_find("mmm-bow"), s->map, &c, g_mem, need - 1),
                     MMM_E_NOMEM);
    /* a map the tables' 32-bit offsets cannot address (only its count is read) */
    mmm_map_t big = *s->map;
    big.m.ndesc = (int32_t)MMM_VPC_MIH_MAX_DESC + 1;
    assert_int_equal(mmm_vpc_mem_size(mmm_vpc_find("mmm-bow"), &big, &c), 0);
    c.match_index = 0;
    assert_true(mmm_vpc_mem_size(mmm_vpc_find("mmm-bow"), &big, &c) > 0);
}

/* mem_size of match_index 1 = exact's + 16 ((2^t + 1) + ndesc) 4 + ndesc 4 + the scratch
 * (plus at most 6 arena pieces of padding and 8 bytes of slack), t as mmm_vpc.h says
 * (ceil(log2 ndesc) in [10, 20]);
 * so it grows with the map: fixture (~1000 descriptors, t = 10) < 10 classes (1250,
 * t = 11) < 40 classes (5000, t = 13). */
static void test_vpc_indexed_mem_size_grows_with_the_map(void **state)
{
    st_t *s = *state;
    static sm_map_t f10, f40;
    sm_make(&f10, 10, 5);
    sm_make(&f40, SM_NCLS, 6);
    const mmm_map_t *maps[3] = {s->map, &f10.map, &f40.map};
    const mmm_vpc_ops_t *ops = mmm_vpc_find("mmm-bow");
    size_t prev = 0;
    for (int k = 0; k < 3; k++) {
        mmm_vpc_config_t ce = mmm_vpc_config_default();
        ce.match_index = 0; /* the exact scan, the reference */
        mmm_vpc_config_t ci = ce;
        ci.match_index = 1;
        const uint32_t nd = (uint32_t)maps[k]->m.ndesc;
        uint32_t t = mmm_vpc_votes_index_bits(nd);
        assert_true(t >= MMM_VPC_MIH_MIN_BITS && t <= MMM_VPC_MIH_MAX_BITS);
        assert_true(t == MMM_VPC_MIH_MIN_BITS || (1u << (t - 1)) < nd);
        assert_true(t == MMM_VPC_MIH_MAX_BITS || (1u << t) >= nd);
        size_t ne = mmm_vpc_mem_size(ops, maps[k], &ce), ni = mmm_vpc_mem_size(ops, maps[k], &ci);
        size_t doc = (size_t)MMM_VPC_MIH_TABLES * (((size_t)1 << t) + 1 + nd) * 4 +
                     (size_t)nd * 4 + MMM_VPC_MIH_SCRATCH_BYTES;
        assert_true(ne > 0 && ni > ne);
        assert_true(ni - ne >= doc && ni - ne <= doc + 6 * MMM_ARENA_ALIGN + 8);
        assert_int_equal(ni - ne, mmm_vpc_votes_index_mem_size(nd));
        assert_true(ni > prev);
        prev = ni;
        /* init fits exactly the size it asked for */
        mmm_vpc_t v;
        assert_true(ni <= sizeof g_mem);
        assert_int_equal(mmm_vpc_init(&v, ops, maps[k], &ci, g_mem, ni), MMM_OK);
        mmm_vpc_fini(&v);
    }
    /* the bucket bits t beyond the small maps: ceil(log2 ndesc) up to 2^20 */
    assert_int_equal(mmm_vpc_votes_index_bits(1), MMM_VPC_MIH_MIN_BITS);
    assert_int_equal(mmm_vpc_votes_index_bits(40000), 16);
    assert_int_equal(mmm_vpc_votes_index_bits(65536), 16);
    assert_int_equal(mmm_vpc_votes_index_bits(65537), 17);
    assert_int_equal(mmm_vpc_votes_index_bits(131072), 17);
    assert_int_equal(mmm_vpc_votes_index_bits(131073), 18);
    assert_int_equal(mmm_vpc_votes_index_bits(300000), 19);
    assert_int_equal(mmm_vpc_votes_index_bits(1u << 20), 20);
    assert_int_equal(mmm_vpc_votes_index_bits(UINT32_MAX), MMM_VPC_MIH_MAX_BITS);
    /* the tables take at most 196 bytes per descriptor (2^t < 2 ndesc) */
    assert_true(mmm_vpc_votes_index_mem_size(300000) <=
                (size_t)300000 * 196 + 16 * 4 + MMM_VPC_MIH_SCRATCH_BYTES + 6 * 64 + 8);
}

static void build_vocab(st_t *s)
{
    if (s->voc)
        return;
    static uint8_t all[LF_NIMG * 500 * 32], per[LF_NIMG][500 * 32];
    uint32_t n[LF_NIMG], tot = 0;
    for (int i = 0; i < LF_NIMG; i++) {
        mmm_img_u8_t v = {LF_W, LF_H, LF_W, 1, s->f.img[i]};
        assert_int_equal(mmm_cv_orb_compute(s->orb, &v, NULL, per[i], NULL, 500, &n[i]), MMM_OK);
        memcpy(all + (size_t)tot * 32, per[i], (size_t)n[i] * 32);
        tot += n[i];
    }
    assert_int_equal(mmm_vocab_train(all, tot, 6, 3, 8, 7, LF_NIMG, &s->voc), MMM_OK);
    uint32_t *cnt = calloc(s->voc->nwords, 4);
    for (int i = 0; i < LF_NIMG; i++)
        mmm_vocab_count_image(s->voc, per[i], n[i], cnt);
    mmm_vocab_set_idf(s->voc, cnt);
    free(cnt);
    for (int i = 0; i < LF_NIMG; i++)
        assert_int_equal(mmm_vocab_add_image(s->voc, (uint32_t)i, per[i], n[i]), MMM_OK);
    assert_int_equal(mmm_vocab_finish(s->voc, &s->map->m), MMM_OK);
    assert_true(mmm_vocab_matches_map(s->voc, &s->map->m));
}

static void test_vpc_bow_crop_ranks_its_image_first(void **state)
{
    st_t *s = *state;
    build_vocab(s);
    mmm_vpc_config_t c = mmm_vpc_config_default();
    c.vocab = s->voc;
    check_crops_rank_own_image(s, "bow", &c);
}

static void test_vpc_vocab_file_round_trip_and_corruption(void **state)
{
    st_t *s = *state;
    build_vocab(s);
    char path[4200], err[512];
    snprintf(path, sizeof path, "%s/tiny.vocab", mmm_test_tmp_dir());
    assert_int_equal(mmm_vocab_write(path, s->voc, err, sizeof err), MMM_OK);
    mmm_vocab_t *v = NULL;
    assert_int_equal(mmm_vocab_read(path, &v, err, sizeof err), MMM_OK);
    assert_int_equal(v->nwords, s->voc->nwords);
    assert_int_equal(v->npost, s->voc->npost);
    assert_memory_equal(v->post_weight, s->voc->post_weight, (size_t)v->npost * 4);
    assert_true(mmm_vocab_matches_map(v, &s->map->m));
    mmm_vocab_free(v);
    /* a flipped byte fails the checksum; a truncated file fails the length */
    FILE *fp = fopen(path, "rb");
    static uint8_t buf[1 << 20];
    size_t n = fread(buf, 1, sizeof buf, fp);
    fclose(fp);
    char bad[4200];
    snprintf(bad, sizeof bad, "%s/bad.vocab", mmm_test_tmp_dir());
    buf[100] ^= 1;
    fp = fopen(bad, "wb");
    assert_int_equal(fwrite(buf, 1, n, fp), n);
    fclose(fp);
    assert_int_equal(mmm_vocab_read(bad, &v, err, sizeof err), MMM_E_DECODE);
    assert_non_null(strstr(err, "checksum"));
    assert_non_null(strstr(err, "bad.vocab"));
    buf[100] ^= 1;
    fp = fopen(bad, "wb");
    assert_int_equal(fwrite(buf, 1, n - 7, fp), n - 7);
    fclose(fp);
    assert_int_equal(mmm_vocab_read(bad, &v, err, sizeof err), MMM_E_DECODE);
    /* a map file is not a vocabulary */
    assert_int_equal(mmm_vocab_read(s->path, &v, err, sizeof err), MMM_E_DECODE);
    assert_non_null(strstr(err, "magic"));
    /* a vocabulary of another map is refused by the classifier */
    mmm_msg_map_t other = s->map->m;
    int64_t ut[LF_NIMG];
    memcpy(ut, other.image_utime, sizeof ut);
    ut[0] += 1;
    other.image_utime = ut;
    assert_false(mmm_vocab_matches_map(s->voc, &other));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_vpc_registry_and_invalid_config),
        cmocka_unit_test(test_vpc_mmmbow_crop_ranks_its_class_first),
        cmocka_unit_test(test_vpc_mmmbow_descriptor_image_locates_within_class),
        cmocka_unit_test(test_vpc_index_crop_ranks_its_class_first),
        cmocka_unit_test(test_vpc_indexed_crops_rank_own_image_as_exact),
        cmocka_unit_test(test_vpc_indexed_finds_the_nearest_of_noisy_copies),
        cmocka_unit_test(test_vpc_bucket_cap_bounds_the_candidates_of_a_skewed_bucket),
        cmocka_unit_test(test_vpc_background_descriptors_vote_for_no_class),
        cmocka_unit_test(test_vpc_vote_margin_weighs_distinctive_matches),
        cmocka_unit_test(test_vpc_match_index_invalid_rejected),
        cmocka_unit_test(test_vpc_indexed_mem_size_grows_with_the_map),
        cmocka_unit_test(test_vpc_mmmbow_background_silences_a_repeated_view),
        cmocka_unit_test(test_vpc_mmmbow_geometric_check_keeps_clusters_drops_scatter),
        cmocka_unit_test(test_vpc_bow_crop_ranks_its_image_first),
        cmocka_unit_test(test_vpc_vocab_file_round_trip_and_corruption),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
