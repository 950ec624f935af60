/* fuzz_edgelog: the MMM_EDGES log reader of mmm-segment (mmm_edgelog_open + _next over an
 * LCM log) on arbitrary bytes must never crash, always end with MMM_E_EOF, and keep its
 * figures consistent (end offset within the file, every event counted once).
 * Byte 0 bit 0 = 0: the rest is the log file as is. Bit 0 = 1: the rest is an edges_t
 * payload, given the right fingerprint and wrapped in one valid event on MMM_EDGES (so the
 * fuzzer reaches the message decoder), followed by a copy cut short (a recorder that died). */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "mmm_edgelog.h"
#include "mmm_msg_edges_t.h"
#include "mmm_fuzz_file.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static size_t put_be(uint8_t *b, uint64_t v, int n)
{
    for (int i = n - 1; i >= 0; i--, v >>= 8)
        b[i] = (uint8_t)v;
    return (size_t)n;
}

static size_t put_event(uint8_t *b, int64_t num, const uint8_t *pl, size_t len)
{
    static const char ch[] = "MMM_EDGES";
    size_t o = 0;
    o += put_be(b + o, 0xEDA1DA01u, 4);
    o += put_be(b + o, (uint64_t)num, 8);
    o += put_be(b + o, 1000000u + (uint64_t)num, 8);
    o += put_be(b + o, sizeof ch - 1, 4);
    o += put_be(b + o, len, 4);
    memcpy(b + o, ch, sizeof ch - 1);
    o += sizeof ch - 1;
    memcpy(b + o, pl, len);
    return o + len;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 1)
        return 0;
    const uint8_t *body = data + 1;
    size_t blen = size - 1;
    uint8_t *file = NULL;
    size_t flen = blen;
    if (data[0] & 1) {
        uint8_t *pl = malloc(blen + 8);
        file = malloc(2 * (blen + 8 + 64));
        if (!pl || !file) {
            free(pl);
            free(file);
            return 0;
        }
        put_be(pl, (uint64_t)__mmm_msg_edges_t_get_hash(), 8);
        memcpy(pl + 8, body, blen);
        size_t a = put_event(file, 0, pl, blen + 8);
        size_t b = put_event(file + a, 1, pl, blen + 8);
        flen = a + b - (data[0] >> 1) % (b + 1); /* cut the second event's tail */
        body = file;
        free(pl);
    }
    char path[64];
    int fd = mmm_fuzz_memfile(body, flen, path, sizeof path);
    free(file);
    if (fd < 0)
        return 0;
    mmm_edgelog_t *r = NULL;
    if (mmm_edgelog_open(path, NULL, NULL, NULL, &r) == MMM_OK) {
        const mmm_msg_edges_t *msg;
        int64_t off;
        mmm_status_t st;
        uint64_t got = 0;
        while ((st = mmm_edgelog_next(r, &msg, &off)) == MMM_OK) {
            if (!msg || off < 0 || off >= (int64_t)flen || msg->nedges < 0 || msg->nboxes < 0)
                abort();
            got++;
        }
        if (st != MMM_E_EOF)
            abort();
        const mmm_edgelog_stats_t *s = mmm_edgelog_stats(r);
        if (s->end_offset > (int64_t)flen || s->edge_events < got ||
            s->edge_events + s->other_events + s->decode_errors > s->events)
            abort();
        mmm_edgelog_destroy(r);
    }
    close(fd);
    return 0;
}
