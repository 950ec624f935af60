/* test_map: the segment map file codec (common/mmm_map.h). */
#include "mmm_test.h"

#include <math.h>
#include <string.h>

#include "mmm_crc32.h"
#include "mmm_map.h"

/* A tiny hand-made map: 3 images, 3 classes.
 * image 0: classes {0, 2}; image 1: {}; image 2: {1, 2}. */
typedef struct fixture {
    mmm_msg_map_t m;
    int64_t utime[3];
    double s[3], x[3], y[3];
    int32_t nent[3];
    uint32_t codes[4];
    uint8_t packed[4];
    int16_t boxes[4][4];
    int32_t cls_nimg[3], cls_ntraj[3], inv[4], cls_ndesc[3];
    uint8_t desc[3][32];
    int32_t proto_class[1];
    float proto_row[4];
    float *proto[1];
    int32_t proto_image[1];
} fixture_t;

static void make(fixture_t *f)
{
    memset(f, 0, sizeof *f);
    for (int i = 0; i < 3; i++) {
        f->utime[i] = 1000 + i;
        f->s[i] = 2.0 * i;
        f->x[i] = i;
    }
    f->nent[0] = 2;
    f->nent[2] = 2;
    f->codes[0] = 0; f->codes[1] = 2; f->codes[2] = 1; f->codes[3] = 2;
    mmm_map_pack(f->codes, 4, 2, f->packed);
    for (int k = 0; k < 4; k++) {
        f->boxes[k][0] = (int16_t)(10 * k);
        f->boxes[k][2] = 120;
        f->boxes[k][3] = 110;
    }
    f->cls_nimg[0] = 1; f->cls_nimg[1] = 1; f->cls_nimg[2] = 2;
    f->inv[0] = 0; f->inv[1] = 2; f->inv[2] = 0; f->inv[3] = 2;
    f->cls_ndesc[0] = 1; f->cls_ndesc[2] = 2;
    memset(f->desc, 0xab, sizeof f->desc);
    f->proto_class[0] = 2;
    f->proto_row[1] = 0.5f;
    f->proto[0] = f->proto_row;
    mmm_msg_map_t *m = &f->m;
    m->utime_created = 5;
    m->format_version = MMM_MAP_FORMAT_VERSION;
    m->image_width_px = 640;
    m->image_height_px = 480;
    m->route_length_m = 4;
    m->spacing_m = 2;
    m->nimages = 3;
    m->image_utime = f->utime;
    m->image_s_m = f->s;
    m->image_x_m = f->x;
    m->image_y_m = f->y;
    m->image_nentries = f->nent;
    m->nclasses = 3;
    m->class_bits = 2;
    m->nentries = 4;
    m->packed_bytes = 1;
    m->packed_classes = f->packed;
    static int16_t *rows[4];
    for (int k = 0; k < 4; k++)
        rows[k] = f->boxes[k];
    m->entry_box_px = rows;
    m->class_nimages = f->cls_nimg;
    m->class_ntrajectories = f->cls_ntraj;
    m->ninv = 4;
    m->inv_images = f->inv;
    m->class_ndesc = f->cls_ndesc;
    m->ndesc = 3;
    static uint8_t *drows[3];
    for (int k = 0; k < 3; k++)
        drows[k] = f->desc[k];
    m->desc = drows;
    m->proto_dim = 4;
    m->nproto = 1;
    m->proto_class = f->proto_class;
    m->proto = f->proto;
}

static void path_in_tmp(char *out, size_t n, const char *name)
{
    snprintf(out, n, "%s/%s", mmm_test_tmp_dir(), name);
}

/* Write m to path with mmm_map_write, then read the file's bytes into buf (fails the test on
 * any error or a file that does not fit). @return the file's length. */
static size_t write_and_read_back(const mmm_msg_map_t *m, const char *path, uint8_t *buf,
                                  size_t cap)
{
    char err[512];
    assert_int_equal(mmm_map_write(path, m, err, sizeof err), MMM_OK);
    FILE *fp = fopen(path, "rb");
    assert_non_null(fp);
    size_t n = fread(buf, 1, cap, fp);
    fclose(fp);
    assert_true(n > 0 && n < cap);
    return n;
}

static void test_map_class_bits_and_packing(void **state)
{
    (void)state;
    assert_int_equal(mmm_map_class_bits(1), 1);
    assert_int_equal(mmm_map_class_bits(2), 1);
    assert_int_equal(mmm_map_class_bits(3), 2);
    assert_int_equal(mmm_map_class_bits(94), 7);
    assert_int_equal(mmm_map_class_bits(128), 7);
    assert_int_equal(mmm_map_class_bits(129), 8);
    uint32_t codes[50], back;
    uint8_t packed[64];
    for (int k = 0; k < 50; k++)
        codes[k] = (uint32_t)(k * 37 % 94);
    mmm_map_pack(codes, 50, 7, packed);
    assert_int_equal(mmm_map_packed_bytes(50, 7), 44);
    for (int k = 0; k < 50; k++) {
        back = mmm_map_unpack(packed, (uint32_t)k, 7);
        assert_int_equal(back, codes[k]);
    }
}

static void test_map_write_read_round_trip(void **state)
{
    (void)state;
    fixture_t f;
    make(&f);
    char path[4200], err[512];
    path_in_tmp(path, sizeof path, "a.mmmmap");
    assert_int_equal(mmm_map_write(path, &f.m, err, sizeof err), MMM_OK);
    mmm_map_t *map = NULL;
    assert_int_equal(mmm_map_read(path, &map, err, sizeof err), MMM_OK);
    assert_int_equal(map->m.nimages, 3);
    assert_int_equal(map->entry_begin[2], 2);
    assert_int_equal(map->entry_begin[3], 4);
    assert_int_equal(map->entry_class[1], 2);
    assert_int_equal(map->entry_class[2], 1);
    assert_int_equal(map->inv_begin[2], 2);
    assert_int_equal(map->m.inv_images[map->inv_begin[2] + 1], 2);
    assert_int_equal(map->desc_begin[3], 3);
    assert_int_equal(map->m.entry_box_px[3][0], 30);
    MMM_ASSERT_NEAR(map->m.proto[0][1], 0.5, 0);
    mmm_map_free(map);
}

static void test_map_rejects_corrupt_truncated_foreign(void **state)
{
    (void)state;
    fixture_t f;
    make(&f);
    char path[4200], bad[4200], err[512];
    path_in_tmp(path, sizeof path, "b.mmmmap");
    path_in_tmp(bad, sizeof bad, "bad.mmmmap");
    uint8_t buf[8192];
    size_t n = write_and_read_back(&f.m, path, buf, sizeof buf);
    FILE *fp = NULL;
    mmm_map_t *map = (mmm_map_t *)1;
    /* every truncation is refused */
    for (size_t cut = 0; cut < n; cut += (cut < 40 ? 1 : 17)) {
        fp = fopen(bad, "wb");
        assert_int_equal(fwrite(buf, 1, cut, fp), cut);
        fclose(fp);
        assert_int_equal(mmm_map_read(bad, &map, err, sizeof err), MMM_E_DECODE);
        assert_null(map);
        assert_non_null(strstr(err, "bad.mmmmap"));
    }
    /* a flipped payload byte fails the checksum */
    buf[40] ^= 0x10;
    fp = fopen(bad, "wb");
    assert_int_equal(fwrite(buf, 1, n, fp), n);
    fclose(fp);
    assert_int_equal(mmm_map_read(bad, &map, err, sizeof err), MMM_E_DECODE);
    assert_non_null(strstr(err, "checksum"));
    buf[40] ^= 0x10;
    /* garbage */
    memset(buf, 0x77, 100);
    fp = fopen(bad, "wb");
    assert_int_equal(fwrite(buf, 1, 100, fp), 100);
    fclose(fp);
    assert_int_equal(mmm_map_read(bad, &map, err, sizeof err), MMM_E_DECODE);
    assert_non_null(strstr(err, "magic"));
    assert_int_equal(mmm_map_read("/nonexistent/x.map", &map, err, sizeof err), MMM_E_IO);
}

static void test_map_check_refuses_inconsistent(void **state)
{
    (void)state;
    fixture_t f;
    make(&f);
    char err[256], path[4200];
    assert_int_equal(mmm_map_check(&f.m, err, sizeof err), MMM_OK);
    f.inv[3] = 3; /* image index out of range */
    assert_int_equal(mmm_map_check(&f.m, err, sizeof err), MMM_E_DECODE);
    path_in_tmp(path, sizeof path, "c.mmmmap");
    assert_int_equal(mmm_map_write(path, &f.m, err, sizeof err), MMM_E_DECODE);
    assert_int_equal(mmm_test_sh("test ! -e '%s'", path), 0); /* nothing written */
    make(&f);
    f.codes[1] = 3; /* code >= C */
    mmm_map_pack(f.codes, 4, 2, f.packed);
    assert_int_equal(mmm_map_check(&f.m, err, sizeof err), MMM_E_DECODE);
    make(&f);
    f.nent[1] = 1; /* counts disagree */
    assert_int_equal(mmm_map_check(&f.m, err, sizeof err), MMM_E_DECODE);
    make(&f);
    f.m.class_bits = 3;
    assert_int_equal(mmm_map_check(&f.m, err, sizeof err), MMM_E_DECODE);
}

/* rewrite the header of a file image of n bytes: payload length and CRC */
static void fix_header(uint8_t *buf, size_t n)
{
    uint64_t len = n - MMM_MAP_HEADER_BYTES;
    for (int i = 15; i >= 8; i--, len >>= 8)
        buf[i] = (uint8_t)len;
    uint32_t crc = mmm_crc32(0, buf + MMM_MAP_HEADER_BYTES, n - MMM_MAP_HEADER_BYTES);
    for (int i = 19; i >= 16; i--, crc >>= 8)
        buf[i] = (uint8_t)crc;
}

/* format 3: each prototype may name the map image its crop came from; 0 entries = unknown */
static void test_map_proto_image_round_trip_and_range(void **state)
{
    (void)state;
    fixture_t f;
    make(&f);
    char path[4200], err[512];
    path_in_tmp(path, sizeof path, "p.mmmmap");
    assert_int_equal(f.m.format_version, MMM_MAP_FORMAT_VERSION);
    /* unknown (0): accepted, as a v2-style map */
    assert_int_equal(mmm_map_check(&f.m, err, sizeof err), MMM_OK);
    f.proto_image[0] = 2; /* the prototype of class 2 from image 2 (which holds class 2) */
    f.m.nproto_image = 1;
    f.m.proto_image = f.proto_image;
    assert_int_equal(mmm_map_write(path, &f.m, err, sizeof err), MMM_OK);
    mmm_map_t *map = NULL;
    assert_int_equal(mmm_map_read(path, &map, err, sizeof err), MMM_OK);
    assert_int_equal(map->m.nproto_image, 1);
    assert_int_equal(map->m.proto_image[0], 2);
    assert_int_equal(map->m.proto_class[0], 2);
    mmm_map_free(map);
    /* an image index out of range, either way */
    f.proto_image[0] = 3;
    assert_int_equal(mmm_map_check(&f.m, err, sizeof err), MMM_E_DECODE);
    assert_non_null(strstr(err, "prototype 0: image 3 out of range"));
    f.proto_image[0] = -1;
    assert_int_equal(mmm_map_check(&f.m, err, sizeof err), MMM_E_DECODE);
    /* a count that is neither 0 nor nproto */
    f.proto_image[0] = 0;
    f.m.nproto_image = 2;
    static int32_t two[2] = {0, 0};
    f.m.proto_image = two;
    assert_int_equal(mmm_map_check(&f.m, err, sizeof err), MMM_E_DECODE);
    assert_non_null(strstr(err, "2 prototype images for 1 prototypes"));
    /* the parser refuses a bad index in a file too (checked after the decode) */
    f.m.nproto_image = 1;
    f.m.proto_image = f.proto_image;
    f.proto_image[0] = 2;
    uint8_t buf[8192];
    size_t n = write_and_read_back(&f.m, path, buf, sizeof buf);
    assert_true(n > 40 && n < sizeof buf);
    /* proto_image[0] is the 4 bytes (big-endian) before the format-4..7 tail (32 bytes of ORB
     * front end, 5 of empty cnn_layer, 12 of CNN numbers, 4 of nbg_desc = 0, 4 of
     * nbg_proto = 0, 4 + 4 of proto_qdim = nproto_qscale = 0): make it 7, fix the CRC */
    enum { TAIL = 32 + 5 + 12 + 4 + 4 + 8 };
    buf[n - 1 - TAIL] = 7;
    fix_header(buf, n);
    assert_int_equal(mmm_map_parse(buf, n, &map, err, sizeof err), MMM_E_DECODE);
    assert_null(map);
    assert_non_null(strstr(err, "prototype 0: image 7 out of range"));
    /* a payload cut inside proto_image (valid header) is refused by the prescan */
    fix_header(buf, n - TAIL - 2);
    assert_int_equal(mmm_map_parse(buf, n - TAIL - 2, &map, err, sizeof err), MMM_E_DECODE);
    assert_null(map);
    assert_non_null(strstr(err, "count exceeds"));
    remove(path);
}

/* format 4: the ORB front end round-trips; zeros are the defaults; out of range is refused */
/* format 5: background descriptors round-trip; a count that promises more bytes than follow
 * is refused by the prescan, a negative one by the check */
static void test_map_background_round_trip_and_range(void **state)
{
    (void)state;
    fixture_t f;
    make(&f);
    char path[4200], err[512];
    path_in_tmp(path, sizeof path, "bg.mmmmap");
    uint8_t bg[3][32], *rows[3];
    for (int k = 0; k < 3; k++) {
        for (int j = 0; j < 32; j++)
            bg[k][j] = (uint8_t)(7 * k + j);
        rows[k] = bg[k];
    }
    f.m.nbg_desc = 3;
    f.m.bg_desc = rows;
    assert_int_equal(mmm_map_write(path, &f.m, err, sizeof err), MMM_OK);
    mmm_map_t *map = NULL;
    assert_int_equal(mmm_map_read(path, &map, err, sizeof err), MMM_OK);
    assert_int_equal(map->m.nbg_desc, 3);
    for (int k = 0; k < 3; k++)
        assert_memory_equal(map->m.bg_desc[k], bg[k], 32);
    mmm_map_free(map);
    uint8_t buf[8192];
    size_t n = write_and_read_back(&f.m, path, buf, sizeof buf);
    /* nbg_desc is the 4 bytes before the 3 x 32 descriptor bytes, which the 4 bytes of
     * nbg_proto = 0 and the 8 of proto_qdim = nproto_qscale = 0 end: promise 4 */
    assert_int_equal(buf[n - 8 - 4 - 96 - 1], 3);
    buf[n - 8 - 4 - 96 - 1] = 4;
    fix_header(buf, n);
    assert_int_equal(mmm_map_parse(buf, n, &map, err, sizeof err), MMM_E_DECODE);
    assert_null(map);
    assert_non_null(strstr(err, "count exceeds"));
    f.m.nbg_desc = -1;
    assert_int_equal(mmm_map_check(&f.m, err, sizeof err), MMM_E_DECODE);
    assert_non_null(strstr(err, "negative count"));
}

/* format 6: background CNN prototypes round-trip; a count that promises more than follows is
 * refused by the prescan, a negative one and one without a dimension by the check (the file's
 * message names the count's offset) */
static void test_map_bg_proto_round_trip_and_range(void **state)
{
    (void)state;
    fixture_t f;
    make(&f); /* proto_dim 4, one class prototype */
    char path[4200], err[512];
    path_in_tmp(path, sizeof path, "bgp.mmmmap");
    float bgp[2][4] = {{0.5f, -0.25f, 0.125f, 1.0f}, {-1.0f, 0.0f, 3.0e-8f, 2.5f}};
    float *rows[2] = {bgp[0], bgp[1]};
    f.m.nbg_proto = 2;
    f.m.bg_proto = rows;
    assert_int_equal(mmm_map_write(path, &f.m, err, sizeof err), MMM_OK);
    mmm_map_t *map = NULL;
    assert_int_equal(mmm_map_read(path, &map, err, sizeof err), MMM_OK);
    assert_int_equal(map->m.format_version, MMM_MAP_FORMAT_VERSION);
    assert_int_equal(map->m.nbg_proto, 2);
    assert_int_equal(map->m.proto_dim, 4);
    for (int k = 0; k < 2; k++)
        assert_memory_equal(map->m.bg_proto[k], bgp[k], sizeof bgp[k]);
    MMM_ASSERT_NEAR(map->m.proto[0][1], 0.5, 0); /* the class prototype is untouched */
    mmm_map_free(map);
    /* nbg_proto is the 4 bytes before the 2 x 4 floats (then 8 bytes of proto_qdim =
     * nproto_qscale = 0): promise 3 */
    uint8_t buf[8192];
    size_t n = write_and_read_back(&f.m, path, buf, sizeof buf);
    assert_int_equal(buf[n - 8 - 32 - 1], 2);
    buf[n - 8 - 32 - 1] = 3;
    fix_header(buf, n);
    map = NULL;
    assert_int_equal(mmm_map_parse(buf, n, &map, err, sizeof err), MMM_E_DECODE);
    assert_null(map);
    assert_non_null(strstr(err, "count exceeds"));
    f.m.nbg_proto = -1;
    assert_int_equal(mmm_map_check(&f.m, err, sizeof err), MMM_E_DECODE);
    assert_non_null(strstr(err, "negative count"));
    /* background prototypes without a dimension: refused by the writer, and in a file (made
     * from a map without them by setting its last count) by the reader, naming the offset */
    f.m.nproto = 0;
    f.m.proto_dim = 0;
    f.m.nbg_proto = 2;
    assert_int_equal(mmm_map_write(path, &f.m, err, sizeof err), MMM_E_DECODE);
    assert_non_null(strstr(err, "2 background prototypes of dimension 0"));
    f.m.nbg_proto = 0;
    n = write_and_read_back(&f.m, path, buf, sizeof buf);
    assert_int_equal(buf[n - 8 - 1], 0);
    buf[n - 8 - 1] = 2;
    fix_header(buf, n);
    assert_int_equal(mmm_map_parse(buf, n, &map, err, sizeof err), MMM_E_DECODE);
    assert_null(map);
    assert_non_null(strstr(err, "2 background prototypes of dimension 0"));
    /* a huge count of them (rows of no float, so no byte bounds it): refused by the prescan
     * before the decoder allocates a pointer a row (a fuzzer's find: 2^30 rows, 8.6 GB) */
    {
        uint8_t big[8192];
        memcpy(big, buf, n);
        big[n - 8 - 4] = 0x40;
        big[n - 8 - 1] = 0;
        fix_header(big, n);
        map = NULL;
        char e2[512];
        assert_int_equal(mmm_map_parse(big, n, &map, e2, sizeof e2), MMM_E_DECODE);
        assert_null(map);
        assert_non_null(strstr(e2, "count exceeds"));
    }
    char at[64];
    snprintf(at, sizeof at, "nbg_proto %zu,", n - 8 - 4);
    assert_non_null(strstr(err, at));
    remove(path);
}

/* A format-7 file in buf (n bytes) as an older format's: its last `strip` payload bytes (the
 * counts that format lacks, all zero) dropped, fingerprint fp and version field v; the header
 * fixed. @return the new length. */
static size_t as_older_format(uint8_t *buf, size_t n, size_t strip, uint64_t fp, uint8_t v)
{
    static const uint8_t zeros[16];
    const size_t h = MMM_MAP_HEADER_BYTES;
    assert_true(strip <= sizeof zeros && n > h + 20 + strip);
    assert_memory_equal(buf + n - strip, zeros, strip);
    n -= strip;
    for (int i = 0; i < 8; i++)
        buf[h + (size_t)i] = (uint8_t)(fp >> (56 - 8 * i));
    buf[h + 19] = v;
    fix_header(buf, n);
    return n;
}

/* format 5 (format 7's encoding without its last three counts, its own fingerprint) still reads, as
 * nbg_proto = 0; its fingerprint with another version field is refused */
static void test_map_reads_format5(void **state)
{
    (void)state;
    fixture_t f;
    make(&f);
    uint8_t bg[32], *bgrow[1] = {bg};
    memset(bg, 0x3c, sizeof bg);
    f.m.nbg_desc = 1;
    f.m.bg_desc = bgrow;
    char path[4200], err[512];
    path_in_tmp(path, sizeof path, "v5.mmmmap");
    uint8_t buf[8192];
    size_t n = write_and_read_back(&f.m, path, buf, sizeof buf);
    const size_t h = MMM_MAP_HEADER_BYTES;
    /* format 7 -> 5: the format-5 fingerprint, version 5, no trailing nbg_proto, proto_qdim,
     * nproto_qscale */
    n = as_older_format(buf, n, 12, MMM_MAP_FORMAT5_FINGERPRINT, 5);
    mmm_map_t *map = NULL;
    assert_int_equal(mmm_map_parse(buf, n, &map, err, sizeof err), MMM_OK);
    assert_int_equal(map->m.format_version, 5);
    assert_int_equal(map->m.nbg_proto, 0);
    assert_int_equal(map->m.nbg_desc, 1);
    assert_memory_equal(map->m.bg_desc[0], bg, 32);
    assert_int_equal(map->m.nclasses, 3);
    assert_int_equal(map->entry_class[2], 1);
    MMM_ASSERT_NEAR(map->m.proto[0][1], 0.5, 0);
    mmm_map_free(map);
    /* a format-5 payload cut short: the prescan's offset lies in the file */
    fix_header(buf, n - 3);
    map = NULL;
    assert_int_equal(mmm_map_parse(buf, n - 3, &map, err, sizeof err), MMM_E_DECODE);
    assert_non_null(strstr(err, "count exceeds"));
    fix_header(buf, n);
    /* the format-5 fingerprint with version 6 */
    buf[h + 19] = 6;
    fix_header(buf, n);
    assert_int_equal(mmm_map_parse(buf, n, &map, err, sizeof err), MMM_E_DECODE);
    assert_null(map);
    assert_non_null(strstr(err, "format version 6 in a format-5 encoding"));
    /* format 4 (another fingerprint): refused, named */
    buf[h + 0] ^= 0x5a;
    buf[h + 19] = 4;
    fix_header(buf, n);
    assert_int_equal(mmm_map_parse(buf, n, &map, err, sizeof err), MMM_E_DECODE);
    assert_non_null(strstr(err, "older format"));
    assert_non_null(strstr(err, "reads formats 5 to 7"));
    remove(path);
}

/* format 6 (format 7's encoding without proto_qdim and nproto_qscale, its own fingerprint)
 * still reads, with float prototypes and no int8 ones; its fingerprint with version 7 is
 * refused */
static void test_map_reads_format6(void **state)
{
    (void)state;
    fixture_t f;
    make(&f);
    float bgp[4] = {0.25f, -0.5f, 0.0f, 1.0f}, *bgrow[1] = {bgp};
    f.m.nbg_proto = 1;
    f.m.bg_proto = bgrow;
    char path[4200], err[512];
    path_in_tmp(path, sizeof path, "v6.mmmmap");
    uint8_t buf[8192];
    size_t n = write_and_read_back(&f.m, path, buf, sizeof buf);
    const size_t h = MMM_MAP_HEADER_BYTES;
    n = as_older_format(buf, n, 8, MMM_MAP_FORMAT6_FINGERPRINT, 6);
    mmm_map_t *map = NULL;
    assert_int_equal(mmm_map_parse(buf, n, &map, err, sizeof err), MMM_OK);
    assert_int_equal(map->m.format_version, 6);
    assert_int_equal(map->m.proto_qdim, 0);
    assert_int_equal(map->m.nproto_qscale, 0);
    assert_int_equal(map->m.nbg_proto, 1);
    assert_memory_equal(map->m.bg_proto[0], bgp, sizeof bgp);
    MMM_ASSERT_NEAR(map->m.proto[0][1], 0.5, 0);
    mmm_map_free(map);
    buf[h + 19] = 7;
    fix_header(buf, n);
    map = NULL;
    assert_int_equal(mmm_map_parse(buf, n, &map, err, sizeof err), MMM_E_DECODE);
    assert_null(map);
    assert_non_null(strstr(err, "format version 7 in a format-6 encoding"));
    remove(path);
}

/* format 7: with proto_qdim set the writer stores every prototype (class and background) as
 * int8 with a scale; the reader expands them to within half a step (scale / 2) of the floats;
 * the file is smaller by 3 bytes a dimension less the scale's 4; a loaded map written again
 * gives the same bytes; a zero row stays zero; inconsistent int8 fields are refused */
static void test_map_int8_prototypes_round_trip(void **state)
{
    (void)state;
    enum { D = 64, NP = 3, NB = 2 };
    static float cls[NP][D], bgp[NB][D];
    float *crow[NP], *brow[NB];
    int32_t pclass[NP] = {0, 2, 2};
    for (int k = 0; k < NP; k++) {
        for (int i = 0; i < D; i++)
            cls[k][i] = k == 1 ? 0.0f : sinf(0.37f * (float)(i + 11 * k)) / (1.0f + (float)k);
        crow[k] = cls[k];
    }
    for (int k = 0; k < NB; k++) {
        for (int i = 0; i < D; i++)
            bgp[k][i] = cosf(0.21f * (float)(i * (k + 2))) * 0.03f;
        brow[k] = bgp[k];
    }
    fixture_t f;
    make(&f);
    f.m.proto_dim = D;
    f.m.nproto = NP;
    f.m.proto_class = pclass;
    f.m.proto = crow;
    f.m.nbg_proto = NB;
    f.m.bg_proto = brow;
    char path[4200], path2[4200], err[512];
    path_in_tmp(path, sizeof path, "q8f.mmmmap");
    static uint8_t fbuf[65536], qbuf[65536], qbuf2[65536];
    const size_t nf = write_and_read_back(&f.m, path, fbuf, sizeof fbuf);
    assert_int_equal(nf, mmm_map_file_bytes(&f.m));
    f.m.proto_qdim = D;
    path_in_tmp(path, sizeof path, "q8.mmmmap");
    const size_t nq = write_and_read_back(&f.m, path, qbuf, sizeof qbuf);
    assert_int_equal(nq, mmm_map_file_bytes(&f.m));
    assert_int_equal(nf - nq, (size_t)(NP + NB) * (3 * D - 4));
    mmm_map_t *map = NULL;
    assert_int_equal(mmm_map_read(path, &map, err, sizeof err), MMM_OK);
    assert_int_equal(map->m.format_version, MMM_MAP_FORMAT_VERSION);
    assert_int_equal(map->m.proto_dim, D);
    assert_int_equal(map->m.proto_qdim, D);
    assert_int_equal(map->m.nproto_qscale, NP + NB);
    assert_int_equal(map->m.nproto, NP);
    assert_int_equal(map->m.nbg_proto, NB);
    for (int k = 0; k < NP + NB; k++) {
        const float *v = k < NP ? cls[k] : bgp[k - NP];
        const float *w = k < NP ? map->m.proto[k] : map->m.bg_proto[k - NP];
        float amax = 0;
        for (int i = 0; i < D; i++)
            amax = fmaxf(amax, fabsf(v[i]));
        MMM_ASSERT_NEAR(map->m.proto_qscale[k], amax / 127.0f, 1e-9);
        int at_max = 0;
        for (int i = 0; i < D; i++) {
            assert_true(fabsf(w[i] - v[i]) <= 0.5f * amax / 127.0f + 1e-9f);
            at_max += fabsf(w[i]) == amax && amax > 0;
        }
        if (k == 1) /* the zero row: scale 0, zeros */
            for (int i = 0; i < D; i++)
                assert_true(w[i] == 0.0f);
        else
            assert_true(at_max >= 1); /* the largest magnitude is a whole step count */
    }
    assert_int_equal(map->m.proto_class[2], 2);
    /* the loaded (expanded) map written again: the same bytes (the utime is the map's) */
    path_in_tmp(path2, sizeof path2, "q8b.mmmmap");
    const size_t nq2 = write_and_read_back(&map->m, path2, qbuf2, sizeof qbuf2);
    assert_int_equal(nq2, nq);
    assert_memory_equal(qbuf2, qbuf, nq);
    mmm_map_free(map);
    /* the check: int8 rows beside floats of another dimension; a scale count that does not
     * match the prototypes, a negative scale (as encoded: proto_dim 0); scales without rows */
    f.m.proto_qdim = D / 2;
    assert_int_equal(mmm_map_check(&f.m, err, sizeof err), MMM_E_DECODE);
    assert_non_null(strstr(err, "int8 prototypes of dimension 32 beside float ones of 64"));
    static int8_t q[NP + NB][D];
    int8_t *qrow[NP + NB];
    float sc[NP + NB];
    for (int k = 0; k < NP + NB; k++) {
        qrow[k] = q[k];
        sc[k] = 0.01f;
    }
    f.m.proto_qdim = D;
    f.m.proto_dim = 0;
    f.m.proto_q = qrow;
    f.m.bg_proto_q = qrow + NP;
    f.m.proto_qscale = sc;
    f.m.nproto_qscale = NP + NB;
    assert_int_equal(mmm_map_check(&f.m, err, sizeof err), MMM_OK);
    f.m.nproto_qscale = NP;
    assert_int_equal(mmm_map_check(&f.m, err, sizeof err), MMM_E_DECODE);
    assert_non_null(strstr(err, "3 prototype scales for 3 + 2 int8 prototypes"));
    f.m.nproto_qscale = NP + NB;
    sc[4] = -1.0f;
    assert_int_equal(mmm_map_check(&f.m, err, sizeof err), MMM_E_DECODE);
    assert_non_null(strstr(err, "prototype 4: scale -1 out of range"));
    sc[4] = 0.01f;
    f.m.proto_qdim = 0;
    f.m.proto_dim = D;
    assert_int_equal(mmm_map_check(&f.m, err, sizeof err), MMM_E_DECODE);
    assert_non_null(strstr(err, "5 prototype scales without int8 prototypes"));
    /* a file whose scale count promises more than follows: refused by the prescan */
    assert_true(nq > 4);
    memcpy(qbuf2, qbuf, nq);
    assert_int_equal(qbuf2[nq - (NP + NB) * 4 - 1], NP + NB);
    qbuf2[nq - (NP + NB) * 4 - 1] = NP + NB + 1;
    fix_header(qbuf2, nq);
    map = NULL;
    assert_int_equal(mmm_map_parse(qbuf2, nq, &map, err, sizeof err), MMM_E_DECODE);
    assert_null(map);
    assert_non_null(strstr(err, "count exceeds"));
    /* an encoded scale that is NaN: refused by the check, naming the prototype */
    memcpy(qbuf2, qbuf, nq);
    memset(qbuf2 + nq - 4, 0xff, 4);
    fix_header(qbuf2, nq);
    assert_int_equal(mmm_map_parse(qbuf2, nq, &map, err, sizeof err), MMM_E_DECODE);
    assert_null(map);
    assert_non_null(strstr(err, "prototype 4: scale"));
    remove(path);
    remove(path2);
}

static void test_map_orb_front_end_round_trip_and_range(void **state)
{
    (void)state;
    fixture_t f;
    make(&f);
    char path[4200], err[512];
    path_in_tmp(path, sizeof path, "fe.mmmmap");
    assert_int_equal(mmm_map_check(&f.m, err, sizeof err), MMM_OK); /* zeros: FAST, none */
    f.m.orb_pre_mode = 3;
    f.m.orb_clahe_clip = 2.5;
    f.m.orb_clahe_tiles = 6;
    f.m.orb_gamma = 0.7;
    f.m.orb_grid_width_px = 200;
    f.m.orb_grid_step_px = 4;
    assert_int_equal(mmm_map_write(path, &f.m, err, sizeof err), MMM_OK);
    mmm_map_t *map = NULL;
    assert_int_equal(mmm_map_read(path, &map, err, sizeof err), MMM_OK);
    assert_int_equal(map->m.orb_pre_mode, 3);
    MMM_ASSERT_NEAR(map->m.orb_clahe_clip, 2.5, 0);
    assert_int_equal(map->m.orb_clahe_tiles, 6);
    MMM_ASSERT_NEAR(map->m.orb_gamma, 0.7, 0);
    assert_int_equal(map->m.orb_grid_width_px, 200);
    assert_int_equal(map->m.orb_grid_step_px, 4);
    assert_string_equal(map->m.cnn_layer, ""); /* unset (NULL) is written as "" */
    assert_int_equal(map->m.cnn_input_px, 0);
    mmm_map_free(map);
    /* the prototypes' CNN descriptor round-trips too */
    char layer[] = "leaky_11";
    f.m.cnn_layer = layer;
    f.m.cnn_input_px = 160;
    f.m.cnn_pool = 1;
    f.m.cnn_grid = 2;
    assert_int_equal(mmm_map_write(path, &f.m, err, sizeof err), MMM_OK);
    assert_int_equal(mmm_map_read(path, &map, err, sizeof err), MMM_OK);
    assert_string_equal(map->m.cnn_layer, "leaky_11");
    assert_int_equal(map->m.cnn_input_px, 160);
    assert_int_equal(map->m.cnn_pool, 1);
    assert_int_equal(map->m.cnn_grid, 2);
    mmm_map_free(map);
    f.m.cnn_input_px = 150; /* not a multiple of 32 */
    assert_int_equal(mmm_map_check(&f.m, err, sizeof err), MMM_E_DECODE);
    assert_non_null(strstr(err, "CNN descriptor out of range"));
    f.m.cnn_input_px = 160;
    f.m.cnn_grid = 0;
    assert_int_equal(mmm_map_check(&f.m, err, sizeof err), MMM_E_DECODE);
    f.m.cnn_grid = 2;
    f.m.cnn_layer = NULL; /* unknown layer with numbers set */
    assert_int_equal(mmm_map_check(&f.m, err, sizeof err), MMM_E_DECODE);
    f.m.cnn_layer = layer;
    /* in a file: a layer string without its NUL, or longer than the limit, is refused before
     * LCM decodes it */
    uint8_t buf[8192];
    size_t n = write_and_read_back(&f.m, path, buf, sizeof buf);
    size_t nul = n - 8 - 4 - 4 - 12 - 1; /* the layer's NUL, before the three CNN numbers,
                                            the empty backgrounds (nbg_desc, nbg_proto 0)
                                            and no int8 prototypes (proto_qdim, nproto_qscale
                                            0) */
    assert_int_equal(buf[nul], 0);
    assert_int_equal(buf[nul - 1], '1');
    buf[nul] = 'x';
    fix_header(buf, n);
    assert_int_equal(mmm_map_parse(buf, n, &map, err, sizeof err), MMM_E_DECODE);
    assert_null(map);
    assert_non_null(strstr(err, "not a well-formed"));
    buf[nul] = 0;
    buf[nul - 2] = 0; /* a NUL inside the name: the length field disagrees with the string */
    fix_header(buf, n);
    assert_int_equal(mmm_map_parse(buf, n, &map, err, sizeof err), MMM_E_DECODE);
    assert_null(map);
    struct { int32_t *i; double *d; double bad; } cases[] = {
        {&f.m.orb_pre_mode, NULL, 4},        {&f.m.orb_pre_mode, NULL, -1},
        {NULL, &f.m.orb_clahe_clip, -0.5},   {&f.m.orb_clahe_tiles, NULL, 65},
        {NULL, &f.m.orb_gamma, 0.01},        {NULL, &f.m.orb_gamma, INFINITY},
        {&f.m.orb_grid_width_px, NULL, 47},  {&f.m.orb_grid_width_px, NULL, 5000},
        {&f.m.orb_grid_step_px, NULL, 65},   {&f.m.orb_grid_step_px, NULL, -4},
    };
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        fixture_t g;
        make(&g);
        g.m.orb_grid_width_px = 200;
        /* the same field in g's copy of the message */
        if (cases[k].i)
            *(int32_t *)((char *)&g.m + ((char *)cases[k].i - (char *)&f.m)) = (int32_t)cases[k].bad;
        else
            *(double *)((char *)&g.m + ((char *)cases[k].d - (char *)&f.m)) = cases[k].bad;
        err[0] = 0;
        assert_int_equal(mmm_map_check(&g.m, err, sizeof err), MMM_E_DECODE);
        assert_non_null(strstr(err, "ORB front end out of range"));
    }
    remove(path);
}

/* a map of an older format (another fingerprint, version field 2) is named as such */
static void test_map_older_format_named(void **state)
{
    (void)state;
    fixture_t f;
    make(&f);
    char path[4200], err[512];
    path_in_tmp(path, sizeof path, "old.mmmmap");
    uint8_t buf[8192];
    size_t n = write_and_read_back(&f.m, path, buf, sizeof buf);
    const size_t h = MMM_MAP_HEADER_BYTES;
    buf[h + 0] ^= 0x5a;    /* another fingerprint */
    buf[h + 19] = 2;        /* format_version (payload offset 16, big-endian) = 2 */
    fix_header(buf, n);
    mmm_map_t *map = NULL;
    assert_int_equal(mmm_map_parse(buf, n, &map, err, sizeof err), MMM_E_DECODE);
    assert_non_null(strstr(err, "older format"));
    assert_non_null(strstr(err, "reads 2"));
    buf[h + 19] = 77; /* not a version of ours: a foreign type */
    fix_header(buf, n);
    assert_int_equal(mmm_map_parse(buf, n, &map, err, sizeof err), MMM_E_DECODE);
    assert_non_null(strstr(err, "foreign LCM type"));
    remove(path);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_map_class_bits_and_packing),
        cmocka_unit_test(test_map_write_read_round_trip),
        cmocka_unit_test(test_map_rejects_corrupt_truncated_foreign),
        cmocka_unit_test(test_map_check_refuses_inconsistent),
        cmocka_unit_test(test_map_proto_image_round_trip_and_range),
        cmocka_unit_test(test_map_older_format_named),
        cmocka_unit_test(test_map_orb_front_end_round_trip_and_range),
        cmocka_unit_test(test_map_background_round_trip_and_range),
        cmocka_unit_test(test_map_bg_proto_round_trip_and_range),
        cmocka_unit_test(test_map_reads_format5),
        cmocka_unit_test(test_map_reads_format6),
        cmocka_unit_test(test_map_int8_prototypes_round_trip),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
