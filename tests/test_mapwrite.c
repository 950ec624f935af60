/* test_mapwrite: the segment map built from classes, written, read back
 * (offline/mmm_mapwrite.h, common/mmm_map.h), and mmm-segment end to end. */
#include "mmm_test.h"

#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "mmm_camview.h"
#include "mmm_cv_img.h"
#include "mmm_map.h"
#include "mmm_mapwrite.h"
#include "mmm_msg_image_t.h"
#include "seg_fixture.h"

#include "mmm_edgelog.h"

static void tmp_path(char *out, size_t n, const char *name)
{
    snprintf(out, n, "%s/%s", mmm_test_tmp_dir(), name);
}

/* Graph of the fixture, and its classes taken from the fixture's objects (labels by the
 * track id / box position, so the test does not depend on the solver). */
static mmm_bgraph_t *fixture_graph(const seg_fix_t *f)
{
    mmm_bgraph_builder_t *b = mmm_bgraph_builder_create(NULL, NULL);
    mmm_msg_frame_box_t boxes[16];
    mmm_msg_edge_t edges[256];
    for (uint32_t i = 0; i < f->nframes; i++) {
        mmm_msg_edges_t m;
        seg_fix_frame(f, i, &m, boxes, edges);
        assert_int_equal(mmm_bgraph_builder_add(b, &m, 0), MMM_OK);
    }
    mmm_bgraph_t *g = NULL;
    assert_int_equal(mmm_bgraph_builder_finish(b, 0.8, &g), MMM_OK);
    return g;
}

static void object_labels(const mmm_bgraph_t *g, uint32_t *lab)
{
    for (uint32_t t = 0; t < g->n_traj; t++)
        lab[t] = g->traj_id[t] < 900000 ? (uint32_t)((g->traj_id[t] - 1000) / 100) : 1000 + t;
    for (uint32_t v = g->n_traj; v < g->n_vertices; v++)
        lab[v] = 5000 + v;
    for (uint32_t e = 0; e < g->n_edges; e++)
        if (g->traj_id[g->edge_u[e]] < 900000)
            lab[g->edge_v[e]] = lab[g->edge_u[e]];
}

static void test_mapwrite_map_round_trips_through_the_file(void **state)
{
    (void)state;
    seg_fix_t f;
    seg_fix_default(&f); /* 6 objects over 5 images each, 8 tracks, 160 x 120 px */
    mmm_bgraph_t *g = fixture_graph(&f);
    uint32_t *lab = calloc(g->n_vertices, sizeof *lab);
    object_labels(g, lab);
    mmm_seg_config_t sc;
    mmm_seg_config_default(&sc);
    sc.train_only = 0; /* every image its points are in, no R_i budget: the tiny graph */
    sc.max_ri = 0.0;
    sc.train_min_box_px = 50;
    mmm_segments_t *s = NULL;
    assert_int_equal(mmm_segments_build(g, lab, &sc, &s), MMM_OK);
    assert_int_equal(s->n_classes, 6);
    mmm_mapwrite_config_t c;
    mmm_mapwrite_config_default(&c);
    mmm_mapwrite_t *w = NULL;
    assert_int_equal(mmm_mapwrite_create(g, s, &c, &w), MMM_OK);
    const mmm_msg_map_t *m = NULL;
    assert_int_equal(mmm_mapwrite_finish(w, &m), MMM_OK);
    assert_int_equal(m->nimages, 40);
    assert_int_equal(m->nclasses, 6);
    assert_int_equal(m->class_bits, 3);
    assert_int_equal(m->nentries, 30);
    char p[512];
    tmp_path(p, sizeof p, "rt.mmmmap");
    char err[256];
    assert_int_equal(mmm_mapwrite_write(w, p, err, sizeof err), MMM_OK);
    mmm_map_t *r = NULL;
    assert_int_equal(mmm_map_read(p, &r, err, sizeof err), MMM_OK);
    assert_int_equal(r->m.nimages, 40);
    assert_int_equal(r->m.nclasses, 6);
    MMM_ASSERT_NEAR(r->m.image_s_m[7], 14.0, 0);
    MMM_ASSERT_NEAR(r->m.route_length_m, 78.0, 0);
    for (uint32_t i = 0; i < 40; i++) {
        assert_int_equal(r->m.image_utime[i], f.utime0 + (int64_t)i * f.dt_us);
        /* object o is in images [6o, 6o+5): one entry there, none in the gaps */
        uint32_t want = (i % 6) < 5 && i / 6 < 6 ? 1u : 0u;
        assert_int_equal(r->entry_begin[i + 1] - r->entry_begin[i], want);
        if (want)
            assert_int_equal(r->entry_class[r->entry_begin[i]], i / 6);
    }
    for (uint32_t c2 = 0; c2 < 6; c2++) {
        assert_int_equal(r->inv_begin[c2 + 1] - r->inv_begin[c2], 5);
        assert_int_equal(r->m.inv_images[r->inv_begin[c2]], 6 * c2);
        assert_int_equal(r->m.class_ntrajectories[c2], 8);
    }
    /* boxes: bbox of the points, rounded outwards */
    const mmm_seg_entry_t *e0 = &s->entries[0];
    assert_int_equal(r->m.entry_box_px[0][0], (int)floorf(e0->x_px));
    assert_true(r->m.entry_box_px[0][2] >= (int)e0->w_px);
    struct stat sb;
    assert_int_equal(stat(p, &sb), 0);
    assert_int_equal(mmm_mapwrite_stats(w)->file_bytes, (size_t)sb.st_size);
    mmm_map_free(r);
    mmm_mapwrite_destroy(w);
    mmm_segments_destroy(s);
    free(lab);
    mmm_bgraph_destroy(g);
}

static void test_mapwrite_corrupt_and_truncated_maps_are_rejected(void **state)
{
    (void)state;
    seg_fix_t f;
    seg_fix_default(&f);
    mmm_bgraph_t *g = fixture_graph(&f);
    uint32_t *lab = calloc(g->n_vertices, sizeof *lab);
    object_labels(g, lab);
    mmm_seg_config_t sc;
    mmm_seg_config_default(&sc);
    sc.train_only = 0; /* every image its points are in, no R_i budget: the tiny graph */
    sc.max_ri = 0.0;
    mmm_segments_t *s = NULL;
    assert_int_equal(mmm_segments_build(g, lab, &sc, &s), MMM_OK);
    mmm_mapwrite_config_t c;
    mmm_mapwrite_config_default(&c);
    mmm_mapwrite_t *w = NULL;
    assert_int_equal(mmm_mapwrite_create(g, s, &c, &w), MMM_OK);
    const mmm_msg_map_t *m = NULL;
    assert_int_equal(mmm_mapwrite_finish(w, &m), MMM_OK);
    char p[512], err[256];
    tmp_path(p, sizeof p, "bad.mmmmap");
    assert_int_equal(mmm_mapwrite_write(w, p, err, sizeof err), MMM_OK);
    size_t n = mmm_map_file_bytes(m);
    FILE *fp = fopen(p, "rb");
    uint8_t *buf = malloc(n);
    assert_int_equal(fread(buf, 1, n, fp), n);
    fclose(fp);
    /* flip one payload byte: checksum */
    buf[n / 2] ^= 0x40;
    fp = fopen(p, "wb");
    fwrite(buf, 1, n, fp);
    fclose(fp);
    mmm_map_t *r = NULL;
    assert_int_equal(mmm_map_read(p, &r, err, sizeof err), MMM_E_DECODE);
    assert_null(r);
    assert_non_null(strstr(err, p));
    /* truncated */
    buf[n / 2] ^= 0x40;
    fp = fopen(p, "wb");
    fwrite(buf, 1, n - 7, fp);
    fclose(fp);
    assert_int_equal(mmm_map_read(p, &r, err, sizeof err), MMM_E_DECODE);
    /* an edges log is not a map */
    char lp[512];
    tmp_path(lp, sizeof lp, "notmap.lcmlog");
    assert_int_equal(seg_fix_write(&f, lp), 0);
    assert_int_equal(mmm_map_read(lp, &r, err, sizeof err), MMM_E_DECODE);
    free(buf);
    mmm_mapwrite_destroy(w);
    mmm_segments_destroy(s);
    free(lab);
    mmm_bgraph_destroy(g);
}

/* A textured BGR image (checkerboard with noise) of the fixture's size. */
static uint8_t *texture(uint32_t w, uint32_t h, uint32_t seed)
{
    uint8_t *px = malloc((size_t)w * h * 3);
    uint32_t x = seed * 2654435761u + 1;
    for (uint32_t y = 0; y < h; y++)
        for (uint32_t i = 0; i < w; i++) {
            x = x * 1664525u + 1013904223u;
            uint8_t v = (uint8_t)((((i / 12) + (y / 12)) % 2 ? 200 : 40) + (x >> 28));
            for (int c = 0; c < 3; c++)
                px[((size_t)y * w + i) * 3 + c] = (uint8_t)(v + 10 * c);
        }
    return px;
}

static void test_mapwrite_orb_descriptors_are_capped_per_class(void **state)
{
    (void)state;
    seg_fix_t f;
    seg_fix_default(&f);
    mmm_bgraph_t *g = fixture_graph(&f);
    uint32_t *lab = calloc(g->n_vertices, sizeof *lab);
    object_labels(g, lab);
    mmm_seg_config_t sc;
    mmm_seg_config_default(&sc);
    sc.train_only = 0; /* every image its points are in, no R_i budget: the tiny graph */
    sc.max_ri = 0.0;
    sc.train_min_box_px = 50; /* the fixture's point boxes are about 125 x 95 px */
    mmm_segments_t *s = NULL;
    assert_int_equal(mmm_segments_build(g, lab, &sc, &s), MMM_OK);
    assert_true(s->stats.n_train > 0);
    mmm_mapwrite_config_t c;
    mmm_mapwrite_config_default(&c);
    c.orb_per_class = 40;
    c.orb_per_box = 25;
    mmm_mapwrite_t *w = NULL;
    assert_int_equal(mmm_mapwrite_create(g, s, &c, &w), MMM_OK);
    uint8_t *px = texture(640, 480, 3);
    mmm_img_u8_t img = {640, 480, 640 * 3, 3, px};
    for (uint32_t i = 0; i < g->n_frames; i++)
        if (mmm_mapwrite_wants(w, i))
            assert_int_equal(mmm_mapwrite_add_image(w, i, &img), MMM_OK);
    const mmm_msg_map_t *m = NULL;
    assert_int_equal(mmm_mapwrite_finish(w, &m), MMM_OK);
    assert_true(m->ndesc > 0);
    for (int32_t k = 0; k < m->nclasses; k++) {
        assert_true(m->class_ndesc[k] <= 40);
        assert_true(m->class_ndesc[k] > 0);
    }
    assert_int_equal(mmm_mapwrite_stats(w)->classes_without_desc, 0);
    /* once full, a class no longer wants images */
    for (uint32_t i = 0; i < g->n_frames; i++)
        if (m->class_ndesc[0] == 40 && i < 5)
            assert_int_equal(mmm_mapwrite_wants(w, i), 0);
    free(px);
    mmm_mapwrite_destroy(w);
    mmm_segments_destroy(s);
    free(lab);
    mmm_bgraph_destroy(g);
}

/* Total class descriptors of the fixture map for one orb_box_scale (uncapped budgets). */
/* The fixture's graph, object labels and classes (every image its points are in, no R_i
 * budget, 50 px training boxes); the caller frees all three. */
static mmm_segments_t *fixture_classes(mmm_bgraph_t **g_out, uint32_t **lab_out)
{
    seg_fix_t f;
    seg_fix_default(&f);
    mmm_bgraph_t *g = fixture_graph(&f);
    uint32_t *lab = calloc(g->n_vertices, sizeof *lab);
    object_labels(g, lab);
    mmm_seg_config_t sc;
    mmm_seg_config_default(&sc);
    sc.train_only = 0;
    sc.max_ri = 0.0;
    sc.train_min_box_px = 50;
    mmm_segments_t *s = NULL;
    assert_int_equal(mmm_segments_build(g, lab, &sc, &s), MMM_OK);
    *g_out = g;
    *lab_out = lab;
    return s;
}

static int32_t fixture_ndesc(double box_scale)
{
    mmm_bgraph_t *g = NULL;
    uint32_t *lab = NULL;
    mmm_segments_t *s = fixture_classes(&g, &lab);
    mmm_mapwrite_config_t c;
    mmm_mapwrite_config_default(&c);
    c.orb_per_class = 100000;
    c.orb_per_box = 5000;
    c.orb_features = 5000;
    c.orb_box_scale = box_scale;
    mmm_mapwrite_t *w = NULL;
    assert_int_equal(mmm_mapwrite_create(g, s, &c, &w), MMM_OK);
    uint8_t *px = texture(640, 480, 3);
    mmm_img_u8_t img = {640, 480, 640 * 3, 3, px};
    for (uint32_t i = 0; i < g->n_frames; i++)
        if (mmm_mapwrite_wants(w, i))
            assert_int_equal(mmm_mapwrite_add_image(w, i, &img), MMM_OK);
    const mmm_msg_map_t *m = NULL;
    assert_int_equal(mmm_mapwrite_finish(w, &m), MMM_OK);
    int32_t n = m->ndesc;
    free(px);
    mmm_mapwrite_destroy(w);
    mmm_segments_destroy(s);
    free(lab);
    mmm_bgraph_destroy(g);
    return n;
}

/* orb_box_scale 2 describes each training box with its surroundings (a region four times
 * the area): more descriptors than the box alone; below 1 is refused */
static void test_mapwrite_box_scale_describes_the_surroundings(void **state)
{
    (void)state;
    int32_t n1 = fixture_ndesc(1.0), n2 = fixture_ndesc(2.0);
    print_message("class descriptors: box %d, box x 2 %d\n", n1, n2);
    assert_true(n1 > 0);
    assert_true(n2 > n1 + n1 / 2);
}

/* Background descriptors (bg_desc): the fixture's map with a budget of 300; mode 0 textures
 * every map image, mode 1 only its class boxes (flat grey elsewhere, so every keypoint lies
 * in or at a class box). Returns the background kept; checks the budget, the distance to the
 * class descriptors and the order of the file's fields. */
static int32_t fixture_nbg(int only_boxes, uint8_t *first_out)
{
    mmm_bgraph_t *g = NULL;
    uint32_t *lab = NULL;
    mmm_segments_t *s = fixture_classes(&g, &lab);
    mmm_mapwrite_config_t c;
    mmm_mapwrite_config_default(&c);
    c.bg_desc = 300;
    mmm_mapwrite_t *w = NULL;
    assert_int_equal(mmm_mapwrite_create(g, s, &c, &w), MMM_OK);
    uint8_t *px = texture(640, 480, 3), *buf = malloc(640 * 480 * 3);
    uint32_t wanted = 0;
    for (uint32_t i = 0; i < g->n_frames; i++) {
        if (!mmm_mapwrite_wants(w, i))
            continue;
        wanted++;
        if (only_boxes) {
            memset(buf, 128, 640 * 480 * 3);
            for (uint32_t k = 0; k < s->n_entries; k++) {
                const mmm_seg_entry_t *e = &s->entries[k];
                if (e->frame != i)
                    continue;
                for (int y = (int)e->y_px; y < (int)(e->y_px + e->h_px) && y < 480; y++)
                    for (int x = (int)e->x_px; x < (int)(e->x_px + e->w_px) && x < 640; x++)
                        if (x >= 0 && y >= 0)
                            memcpy(buf + ((size_t)y * 640 + (size_t)x) * 3,
                                   px + ((size_t)y * 640 + (size_t)x) * 3, 3);
            }
        }
        mmm_img_u8_t img = {640, 480, 640 * 3, 3, only_boxes ? buf : px};
        assert_int_equal(mmm_mapwrite_add_image(w, i, &img), MMM_OK);
    }
    assert_true(wanted > 0);
    const mmm_msg_map_t *m = NULL;
    assert_int_equal(mmm_mapwrite_finish(w, &m), MMM_OK);
    const mmm_mapwrite_stats_t *st = mmm_mapwrite_stats(w);
    int32_t n = m->nbg_desc;
    assert_true(n >= 0 && n <= 300);
    assert_int_equal((uint32_t)n, st->nbg_desc);
    assert_int_equal(st->bg_sampled, st->nbg_desc + st->bg_dropped);
    for (int32_t b = 0; b < n; b++)
        for (int32_t d = 0; d < m->ndesc; d++) {
            uint32_t h = 0;
            for (int j = 0; j < 32; j++)
                h += (uint32_t)__builtin_popcount((unsigned)(m->bg_desc[b][j] ^ m->desc[d][j]));
            assert_true(h >= c.bg_min_hamming);
        }
    if (first_out && n > 0)
        memcpy(first_out, m->bg_desc[0], 32);
    char path[512];
    tmp_path(path, sizeof path, "bg.mmmmap");
    char err[256];
    assert_int_equal(mmm_mapwrite_write(w, path, err, sizeof err), MMM_OK);
    mmm_map_t *back = NULL;
    assert_int_equal(mmm_map_read(path, &back, err, sizeof err), MMM_OK);
    assert_int_equal(back->m.nbg_desc, n);
    if (n > 0)
        assert_memory_equal(back->m.bg_desc[n - 1], m->bg_desc[n - 1], 32);
    mmm_map_free(back);
    free(buf);
    free(px);
    mmm_mapwrite_destroy(w);
    mmm_segments_destroy(s);
    free(lab);
    mmm_bgraph_destroy(g);
    return n;
}

/* background is taken outside the class boxes, within its budget, the same on every run */
static void test_mapwrite_background_outside_the_class_boxes(void **state)
{
    (void)state;
    uint8_t a[32] = {0}, b[32] = {0};
    int32_t all = fixture_nbg(0, a), again = fixture_nbg(0, b), inside = fixture_nbg(1, NULL);
    print_message("background descriptors: textured images %d, texture only in boxes %d\n",
                  all, inside);
    assert_true(all >= 100);
    assert_int_equal(all, again);
    assert_memory_equal(a, b, 32);
    assert_int_equal(inside, 0);
}

/* A CAMERA log with PNG frames at the fixture's utimes (every other frame, plus strays). */
static void write_camera_log(const seg_fix_t *f, const char *path)
{
    lcm_eventlog_t *log = lcm_eventlog_create(path, "w");
    assert_non_null(log);
    uint8_t *px = texture(640, 480, 5);
    mmm_img_u8_t img = {640, 480, 640 * 3, 3, px};
    uint8_t *png = NULL;
    size_t len = 0;
    assert_int_equal(mmm_cv_encode(&img, ".png", 0, &png, &len), MMM_OK);
    for (uint32_t i = 0; i < f->nframes; i++) {
        mmm_msg_image_t im;
        memset(&im, 0, sizeof im);
        im.utime = f->utime0 + (int64_t)i * f->dt_us + (i % 2 ? f->dt_us / 2 : 0); /* odd: no match */
        im.width = 640;
        im.height = 480;
        im.row_stride = 0;
        im.pixelformat = MMM_PIXFMT_PNG;
        im.size = (int32_t)len;
        im.data = png;
        int n = mmm_msg_image_t_encoded_size(&im);
        void *buf = malloc((size_t)n);
        assert_int_equal(mmm_msg_image_t_encode(buf, 0, n, &im), n);
        lcm_eventlog_event_t ev;
        memset(&ev, 0, sizeof ev);
        ev.timestamp = im.utime;
        ev.channel = (char *)"CAMERA";
        ev.channellen = 6;
        ev.data = buf;
        ev.datalen = n;
        assert_int_equal(lcm_eventlog_write_event(log, &ev), 0);
        free(buf);
    }
    free(png);
    free(px);
    lcm_eventlog_destroy(log);
}

typedef struct seen {
    uint32_t n;
    uint32_t frames[64];
} seen_t;

static int count_frame(void *user, uint32_t frame, const mmm_img_u8_t *img)
{
    seen_t *s = user;
    assert_int_equal(img->width, 640);
    assert_int_equal(img->channels, 3);
    if (s->n < 64)
        s->frames[s->n] = frame;
    s->n++;
    return 0;
}

static void test_mapwrite_camera_pass_matches_frames_by_utime(void **state)
{
    (void)state;
    seg_fix_t f;
    seg_fix_default(&f);
    f.nframes = 10;
    mmm_bgraph_t *g = fixture_graph(&f);
    char p[512];
    tmp_path(p, sizeof p, "cam.lcmlog");
    write_camera_log(&f, p);
    seen_t seen;
    memset(&seen, 0, sizeof seen);
    mmm_campass_stats_t st;
    assert_int_equal(mmm_mapwrite_camera_pass(p, NULL, g, 1000, NULL, count_frame, &seen, NULL,
                                              NULL, &st),
                     MMM_OK);
    assert_int_equal(st.camera_events, 10);
    assert_int_equal(st.matched, 5);
    assert_int_equal(st.unmatched, 5);
    assert_int_equal(seen.n, 5);
    for (uint32_t k = 0; k < 5; k++)
        assert_int_equal(seen.frames[k], 2 * k);
    assert_int_equal(st.truncated, 0);
    assert_int_equal(mmm_mapwrite_camera_pass("/nonexistent.lcmlog", NULL, g, 0, NULL, count_frame,
                                              &seen, NULL, NULL, &st),
                     MMM_E_IO);
    mmm_bgraph_destroy(g);
}

static void test_mapwrite_segment_tool_end_to_end(void **state)
{
    (void)state;
    const char *bin = mmm_test_bin_dir();
    char tool[600];
    snprintf(tool, sizeof tool, "%s/mmm-segment", bin);
    if (access(tool, X_OK) != 0)
        skip();
    const char *d = mmm_test_tmp_dir();
    seg_fix_t f;
    seg_fix_default(&f);
    char log[512], cam[512];
    tmp_path(log, sizeof log, "e2e.lcmlog");
    tmp_path(cam, sizeof cam, "e2e_cam.lcmlog");
    assert_int_equal(seg_fix_write(&f, log), 0);
    write_camera_log(&f, cam);
    assert_int_equal(mmm_test_sh("%s --edges %s --camera %s -o %s/e2e.mmmmap --presence all --max-ri 0 --report %s/rep "
                                 "--bias-quantile 0.3 --sweep 0.2,0.5 -q > %s/e2e.json",
                                 tool, log, cam, d, d, d),
                     0);
    char p[600], err[256];
    snprintf(p, sizeof p, "%s/e2e.mmmmap", d);
    mmm_map_t *r = NULL;
    assert_int_equal(mmm_map_read(p, &r, err, sizeof err), MMM_OK);
    assert_int_equal(r->m.nimages, 40);
    assert_int_equal(r->m.nclasses, 6); /* the six objects; clutter is unimportant */
    mmm_map_free(r);
    const char *files[] = {"report.json", "report.md", "fig1_trajectories.png",
                           "segment_sizes.png", "class_montage.png"};
    for (int k = 0; k < 5; k++) {
        snprintf(p, sizeof p, "%s/rep/%s", d, files[k]);
        struct stat sb;
        assert_int_equal(stat(p, &sb), 0);
        assert_true(sb.st_size > 100);
    }
    assert_int_equal(mmm_test_sh("grep -q '\"C\":6' %s/e2e.json", d), 0);
    /* a truncated log: still works, says where it stopped */
    assert_int_equal(mmm_test_sh("head -c 9000 %s > %s/cut.lcmlog", log, d), 0);
    assert_int_equal(mmm_test_sh("%s --edges %s/cut.lcmlog -o %s/cut.mmmmap --presence all --max-ri 0 --bias-quantile 0.3 "
                                 "2> %s/cut.err > %s/cut.json",
                                 tool, d, d, d, d),
                     0);
    assert_int_equal(mmm_test_sh("grep -q 'cut at offset' %s/cut.err", d), 0);
    assert_int_equal(mmm_test_sh("grep -q '\"truncated\":true' %s/cut.json", d), 0);
    /* a seq gap: reported in report.json, the run goes on */
    seg_fix_t fg = f;
    fg.seq_gap_at = 10;
    char gap[512];
    tmp_path(gap, sizeof gap, "gap.lcmlog");
    assert_int_equal(seg_fix_write(&fg, gap), 0);
    assert_int_equal(mmm_test_sh("%s --edges %s -o %s/gap.mmmmap --presence all --max-ri 0 --report %s/gaprep --no-baselines "
                                 "--bias-quantile 0.3 2> %s/gap.err > /dev/null",
                                 tool, gap, d, d, d),
                     0);
    assert_int_equal(mmm_test_sh("grep -q '\"seq_gaps\":1,\"seq_missing\":3' %s/gaprep/report.json", d),
                     0);
    assert_int_equal(mmm_test_sh("grep -q 'seq gap at offset' %s/gap.err", d), 0);
    /* cross-season comparison of a map with itself: every class matches fully */
    assert_int_equal(mmm_test_sh("%s --compare %s/e2e.mmmmap %s/e2e.mmmmap > %s/cmp.json", tool,
                                 d, d, d),
                     0);
    assert_int_equal(mmm_test_sh("grep -q '\"jaccard_mean\":1.0000' %s/cmp.json", d), 0);
    /* runtime error: exit 1 naming the file; usage errors: exit 2 */
    assert_int_equal(mmm_test_sh("%s --edges /nonexistent.lcmlog -o %s/x.mmmmap 2>/dev/null",
                                 tool, d),
                     1);
    assert_int_equal(mmm_test_sh("%s --edges %s 2>/dev/null", tool, log), 2);
    assert_int_equal(mmm_test_sh("%s --edges %s -o %s/x.mmmmap --method nope 2>/dev/null", tool,
                                 log, d),
                     2);
    assert_int_equal(mmm_test_sh("%s --edges %s -o %s/x.mmmmap --bias-quantile 1.5 2>/dev/null",
                                 tool, log, d),
                     2);
    assert_int_equal(mmm_test_sh("%s --help > /dev/null", tool), 0);
    /* a corrupt map in --compare: exit 1 */
    assert_int_equal(mmm_test_sh("cp %s/e2e.mmmmap %s/c.mmmmap && printf 'XX' | dd of=%s/c.mmmmap "
                                 "bs=1 seek=100 conv=notrunc 2>/dev/null",
                                 d, d, d),
                     0);
    assert_int_equal(mmm_test_sh("%s --compare %s/c.mmmmap %s/e2e.mmmmap 2>/dev/null", tool, d, d),
                     1);
}

static void test_mapwrite_invalid_config_is_rejected(void **state)
{
    (void)state;
    seg_fix_t f;
    seg_fix_default(&f);
    f.nframes = 6;
    mmm_bgraph_t *g = fixture_graph(&f);
    uint32_t *lab = calloc(g->n_vertices, sizeof *lab);
    object_labels(g, lab);
    mmm_seg_config_t sc;
    mmm_seg_config_default(&sc);
    sc.train_only = 0; /* every image its points are in, no R_i budget: the tiny graph */
    sc.max_ri = 0.0;
    mmm_segments_t *s = NULL;
    assert_int_equal(mmm_segments_build(g, lab, &sc, &s), MMM_OK);
    mmm_mapwrite_config_t c;
    mmm_mapwrite_t *w = NULL;
    mmm_mapwrite_config_default(&c);
    c.orb_per_class = 0;
    assert_int_equal(mmm_mapwrite_create(g, s, &c, &w), MMM_E_INVAL);
    mmm_mapwrite_config_default(&c);
    c.spacing_m = 0;
    assert_int_equal(mmm_mapwrite_create(g, s, &c, &w), MMM_E_INVAL);
    mmm_mapwrite_config_default(&c);
    c.camera_tol_us = -1;
    assert_int_equal(mmm_mapwrite_create(g, s, &c, &w), MMM_E_INVAL);
    mmm_mapwrite_config_default(&c);
    c.orb_box_scale = 0.5;
    assert_int_equal(mmm_mapwrite_create(g, s, &c, &w), MMM_E_INVAL);
    assert_null(w);
    /* writing before finish is refused */
    mmm_mapwrite_config_default(&c);
    assert_int_equal(mmm_mapwrite_create(g, s, &c, &w), MMM_OK);
    char p[512], err[128];
    tmp_path(p, sizeof p, "unfinished.mmmmap");
    assert_int_equal(mmm_mapwrite_write(w, p, err, sizeof err), MMM_E_INVAL);
    mmm_mapwrite_destroy(w);
    mmm_segments_destroy(s);
    free(lab);
    mmm_bgraph_destroy(g);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_mapwrite_map_round_trips_through_the_file),
        cmocka_unit_test(test_mapwrite_corrupt_and_truncated_maps_are_rejected),
        cmocka_unit_test(test_mapwrite_orb_descriptors_are_capped_per_class),
        cmocka_unit_test(test_mapwrite_box_scale_describes_the_surroundings),
        cmocka_unit_test(test_mapwrite_background_outside_the_class_boxes),
        cmocka_unit_test(test_mapwrite_camera_pass_matches_frames_by_utime),
        cmocka_unit_test(test_mapwrite_invalid_config_is_rejected),
        cmocka_unit_test(test_mapwrite_segment_tool_end_to_end),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
