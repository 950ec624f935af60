/* fuzz_localizer: arbitrary bytes fed to the localizer exactly as mmm-localize's LCM handlers
 * pass them (localizer/mmm-localize.c): a CAMERA message goes through mmm_camview_parse, then
 * mmm_localizer_step, then (on success) mmm_localizer_ranked and the MMM_LOC encode into a
 * buffer sized at start for the worst case; a POSE message through mmm_msg_pose_t_decode, then
 * mmm_localizer_pose. Must never crash, read outside a message, or lose count: every parsed
 * frame is processed, counted bad or counted oversize; every decoded pose is counted; the MCL
 * never sees a NaN / negative score and its likelihoods and ranked positions stay finite.
 * Map: the localizer test's hand-made map (tests/mmm_loc_fixture.h: 5 images, 4 classes, real
 * ORB descriptors), written once to a temp file at the first input and read back with the map
 * codec (mmm_map_read), as mmm-localize loads it.
 * Input: byte 0 = mode (bit 0: classifier index instead of mmm-bow; bit 1: equalize; bit 2:
 * work width 32 px; bit 3: NMS 1.5 m; bit 4: the same map recording the dense ORB front end,
 * patchnorm on a 64 px wide grid every 4 px, map format 4), then records [kind:1][len:2 LE][bytes:len];
 * kind bit 0 = 0 CAMERA, 1 POSE. When a kind byte has bit 7 set, the record's first 8 bytes are
 * overwritten with the right LCM fingerprint so the fuzzer explores past it.
 * Capacity: frames up to 128 x 96 px (ORB needs more than its 31 px border; larger frames
 * are rejected as oversize); top_k 16. */
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mmm_fuzz_records.h"
#include "mmm_camview.h"
#include "mmm_loc_fixture.h"
#include "mmm_localizer.h"
#include "mmm_map.h"
#include "mmm_msg_loc_t.h"
#include "mmm_msg_pose_t.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define FL_MAX_W 128
#define FL_MAX_H 96
#define FL_TOP_K 16
#define FL_MODES 32

static void fl_put_fp(uint8_t *b, size_t n, uint64_t fp)
{
    if (n < 8)
        return;
    for (int i = 7; i >= 0; i--, fp >>= 8)
        b[i] = (uint8_t)fp;
}

static mmm_localizer_config_t fl_config(unsigned mode)
{
    mmm_localizer_config_t c = mmm_localizer_config_default();
    c.max_width_px = FL_MAX_W;
    c.max_height_px = FL_MAX_H;
    c.vpc = mmm_vpc_find((mode & 1) ? "index" : "mmm-bow");
    c.equalize = (mode & 2) != 0;
    c.work_width_px = (mode & 4) ? 32 : 0;
    c.nms_m = (mode & 8) ? 1.5 : 0;
    c.top_k = FL_TOP_K;
    c.orb_max_features = 200;
    return c;
}

/* The process-wide fixture: the map (dense = 1: its copy with the dense ORB front end) and
 * one block big enough for every mode. */
static const mmm_map_t *fl_map(int dense, size_t *block_len, void **block)
{
    static mmm_map_t *map, *map_dense;
    static void *mem;
    static size_t need;
    if (map) {
        *block_len = need;
        *block = mem;
        return dense ? map_dense : map;
    }
    static lf_map_t f;
    const char *tmp = getenv("TMPDIR");
    char path[512];
    snprintf(path, sizeof path, "%s/fuzz_localizer.%ld.map", tmp && *tmp ? tmp : "/tmp",
             (long)getpid());
    char err[512];
    if (lf_make_map(&f, path, 1.0) != 0 || mmm_map_read(path, &map, err, sizeof err) != MMM_OK) {
        fprintf(stderr, "fuzz_localizer: cannot build the map (%s)\n", path);
        abort();
    }
    mmm_msg_map_t d = map->m;
    d.orb_pre_mode = 3; /* MMM_CV_ORBPRE_PATCHNORM */
    d.orb_grid_width_px = 64;
    d.orb_grid_step_px = 4;
    if (mmm_map_write(path, &d, err, sizeof err) != MMM_OK ||
        mmm_map_read(path, &map_dense, err, sizeof err) != MMM_OK) {
        fprintf(stderr, "fuzz_localizer: cannot build the dense map (%s)\n", err);
        abort();
    }
    unlink(path);
    for (unsigned m = 0; m < FL_MODES; m++) {
        mmm_localizer_config_t c = fl_config(m);
        size_t n = mmm_localizer_mem_size(&c, (m & 16) ? map_dense : map);
        if (n == 0)
            abort();
        if (n > need)
            need = n;
    }
    mem = malloc(need);
    if (!mem)
        abort();
    *block_len = need;
    *block = mem;
    return dense ? map_dense : map;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    size_t need = 0;
    void *mem = NULL;
    if (size < 1) {
        (void)fl_map(0, &need, &mem);
        return 0;
    }
    unsigned mode = data[0] % FL_MODES;
    const mmm_map_t *map = fl_map((mode & 16) != 0, &need, &mem);
    mmm_localizer_config_t cfg = fl_config(mode);
    /* init/fini per input: a restart of the node, so every input runs from the same state */
    static mmm_localizer_t loc;
    if (mmm_localizer_init(&loc, &cfg, map, mem, need) != MMM_OK)
        abort();
    /* the MMM_LOC encode buffer, sized for the worst case as mmm-localize does */
    static mmm_msg_hypothesis_t hyps[FL_TOP_K];
    static uint8_t loc_buf[64 + FL_TOP_K * 16];
    {
        mmm_msg_loc_t worst = {0, 0, FL_TOP_K, hyps};
        if ((size_t)mmm_msg_loc_t_encoded_size(&worst) > sizeof loc_buf)
            abort();
    }
    const double route_m = map->m.route_length_m;
    uint64_t ncam = 0, npose = 0, bad_msgs = 0;
    int64_t seq = 0;
    size_t i = 1;
    uint8_t kind;
    const uint8_t *body;
    size_t len;
    while (mmm_fuzz_next_record(data, size, &i, &kind, &body, &len)) {
        int is_pose = kind & 1;
        /* an exact-size heap copy, so ASan sees any over-read of the message */
        uint8_t *buf = malloc(len ? len : 1);
        if (!buf)
            break;
        memcpy(buf, body, len);
        if (kind & 0x80)
            fl_put_fp(buf, len,
                      is_pose ? (uint64_t)__mmm_msg_pose_t_get_hash() : MMM_CAMVIEW_FINGERPRINT);
        if (is_pose) {
            mmm_msg_pose_t p;
            if (mmm_msg_pose_t_decode(buf, 0, (int)len, &p) < 0) {
                bad_msgs++;
            } else {
                npose++;
                mmm_status_t st = mmm_localizer_pose(&loc, &p);
                if (st != MMM_OK && st != MMM_E_INVAL)
                    abort();
            }
        } else {
            mmm_camview_t cam;
            if (mmm_camview_parse(buf, len, &cam) != MMM_OK) {
                bad_msgs++;
            } else {
                ncam++;
                if (mmm_localizer_step(&loc, &cam) == MMM_OK) {
                    uint32_t n = 0;
                    if (mmm_localizer_ranked(&loc, hyps, FL_TOP_K, &n) != MMM_OK || n > FL_TOP_K)
                        abort();
                    for (uint32_t k = 0; k < n; k++)
                        if (!(hyps[k].s_m >= 0 && hyps[k].s_m <= route_m + 1.0) ||
                            !(hyps[k].score >= 0 && hyps[k].score < 1e300))
                            abort();
                    mmm_msg_loc_t msg = {cam.utime, seq++, (int32_t)n, hyps};
                    if (mmm_msg_loc_t_encode(loc_buf, 0, (int)sizeof loc_buf, &msg) < 0)
                        abort();
                }
            }
        }
        free(buf);
    }
    const mmm_localizer_stats_t *st = mmm_localizer_stats(&loc);
    const mmm_mcl_t *mcl = mmm_localizer_mcl(&loc);
    /* every parsed frame and every decoded pose counted exactly once */
    if (st->frames_in != ncam ||
        st->frames_processed + st->frames_bad + st->frames_oversize != st->frames_in ||
        st->poses_in != npose || st->poses_bad > st->poses_in)
        abort();
    /* the classifier's scores never reach the MCL as NaN / negative / infinite */
    if (mmm_mcl_stats(mcl)->bad_scores != 0)
        abort();
    const double *L = mmm_mcl_likelihood(mcl);
    for (uint32_t p = 0; p < mmm_mcl_size(mcl); p++)
        if (!(L[p] >= 0 && L[p] < 1e300))
            abort();
    (void)bad_msgs;
    mmm_localizer_fini(&loc);
    return 0;
}
