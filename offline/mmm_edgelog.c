#include "mmm_edgelog.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>

#include <lcm/eventlog.h>

#define EDGELOG_CHANNEL_MAX 256
/* Bytes of an event header on disk: sync word, event number, timestamp, two lengths. */
#define EDGELOG_EVENT_HEADER_BYTES 28
/* The sync word that starts every event (0xEDA1DA01, big-endian). */
#define EDGELOG_MAGIC_BYTES 4

struct mmm_edgelog {
    lcm_eventlog_t *ev;
    lcm_eventlog_event_t *cur; /* the event the current message was decoded from */
    mmm_msg_edges_t msg;
    int have_msg;
    int done;
    char channel[EDGELOG_CHANNEL_MAX];
    char path[1024];
    mmm_log_fn log;
    void *log_user;
    int64_t prev_utime;
    int64_t scan_from; /* last offset a resync tried */
    mmm_edgelog_stats_t st;
};

mmm_status_t mmm_edgelog_open(const char *path, const char *channel, mmm_log_fn log,
                              void *log_user, mmm_edgelog_t **out)
{
    if (!path || !out)
        return MMM_E_INVAL;
    *out = NULL;
    if (!channel)
        channel = MMM_EDGELOG_CHANNEL_DEFAULT;
    if (strlen(channel) >= EDGELOG_CHANNEL_MAX || channel[0] == '\0')
        return MMM_E_INVAL;
    mmm_edgelog_t *r = calloc(1, sizeof *r);
    if (!r)
        return MMM_E_NOMEM;
    snprintf(r->channel, sizeof r->channel, "%s", channel);
    snprintf(r->path, sizeof r->path, "%s", path);
    r->log = log;
    r->log_user = log_user;
    r->st.first_error_offset = -1;
    r->st.first_seq = -1;
    r->st.last_seq = -1;
    struct stat sb;
    if (stat(path, &sb) != 0 || !S_ISREG(sb.st_mode)) {
        mmm_logf(log, log_user, MMM_LOG_ERROR, "%s: cannot open (offset 0)", path);
        free(r);
        return MMM_E_IO;
    }
    r->st.file_bytes = (int64_t)sb.st_size;
    r->ev = lcm_eventlog_create(path, "r");
    if (!r->ev) {
        mmm_logf(log, log_user, MMM_LOG_ERROR, "%s: cannot open as an LCM log (offset 0)", path);
        free(r);
        return MMM_E_IO;
    }
    *out = r;
    return MMM_OK;
}

/* Encoded sizes of edges_t's parts (lcmtypes/edges_t.lcm): fingerprint + fixed fields up to
 * nboxes, then 32 bytes per frame_box_t, nedges, 24 bytes per edge_t. */
#define EDGELOG_MSG_NBOXES_AT 77
#define EDGELOG_MSG_BOX_BYTES 32
#define EDGELOG_MSG_EDGE_BYTES 24

static int32_t be_i32(const uint8_t *b)
{
    return (int32_t)((uint32_t)b[0] << 24 | (uint32_t)b[1] << 16 | (uint32_t)b[2] << 8 | b[3]);
}

/* 1 when the counts an edges_t event claims fit in its datalen. The generated decoder
 * allocates count * element bytes before it checks the data (a corrupt count would ask for
 * gigabytes) and leaks what it allocated when a later field fails, so the counts are checked
 * here first; with them in range every later field is fixed-size and present. */
static int edges_counts_fit(const uint8_t *d, int64_t len)
{
    if (!d || len < EDGELOG_MSG_NBOXES_AT + 4)
        return 0;
    int32_t nb = be_i32(d + EDGELOG_MSG_NBOXES_AT);
    if (nb < 0)
        return 0;
    int64_t at = EDGELOG_MSG_NBOXES_AT + 4 + (int64_t)nb * EDGELOG_MSG_BOX_BYTES;
    if (at + 4 > len)
        return 0;
    int32_t ne = be_i32(d + at);
    return ne >= 0 && at + 4 + (int64_t)ne * EDGELOG_MSG_EDGE_BYTES <= len;
}

static void release_current(mmm_edgelog_t *r)
{
    if (r->have_msg) {
        mmm_msg_edges_t_decode_cleanup(&r->msg);
        r->have_msg = 0;
    }
    if (r->cur) {
        lcm_eventlog_free_event(r->cur);
        r->cur = NULL;
    }
}

static void finish(mmm_edgelog_t *r)
{
    r->done = 1;
    if (r->st.end_offset < r->st.file_bytes) {
        r->st.truncated = 1;
        mmm_logf(r->log, r->log_user, MMM_LOG_WARN,
                 "%s: log cut at offset %lld (after %llu complete events; %lld trailing bytes "
                 "ignored)",
                 r->path, (long long)r->st.end_offset, (unsigned long long)r->st.events,
                 (long long)(r->st.file_bytes - r->st.end_offset));
    }
}

/* After LCM refused the bytes at the current position (a corrupt event, or the cut tail),
 * look for the next sync word past the last one tried; 1 = found (file positioned there). */
static int resync(mmm_edgelog_t *r)
{
    int64_t from = (r->scan_from > r->st.end_offset ? r->scan_from : r->st.end_offset) + 1;
    if (from + EDGELOG_MAGIC_BYTES > r->st.file_bytes)
        return 0;
    if (fseeko(r->ev->f, (off_t)from, SEEK_SET) != 0)
        return 0;
    uint8_t buf[4096 + EDGELOG_MAGIC_BYTES];
    size_t keep = 0;
    int64_t base = from; /* file offset of buf[0] */
    for (;;) {
        size_t n = fread(buf + keep, 1, sizeof buf - keep, r->ev->f);
        size_t have = keep + n;
        for (size_t i = 0; i + EDGELOG_MAGIC_BYTES <= have; i++) {
            if (buf[i] == 0xED && buf[i + 1] == 0xA1 && buf[i + 2] == 0xDA && buf[i + 3] == 0x01) {
                int64_t at = base + (int64_t)i;
                if (fseeko(r->ev->f, (off_t)at, SEEK_SET) != 0)
                    return 0;
                r->scan_from = at;
                return 1;
            }
        }
        if (n == 0)
            return 0;
        keep = have < EDGELOG_MAGIC_BYTES - 1 ? have : EDGELOG_MAGIC_BYTES - 1;
        memmove(buf, buf + have - keep, keep);
        base += (int64_t)(have - keep);
    }
}

mmm_status_t mmm_edgelog_next(mmm_edgelog_t *r, const mmm_msg_edges_t **out_msg,
                              int64_t *out_offset)
{
    if (!r || !out_msg)
        return MMM_E_INVAL;
    *out_msg = NULL;
    release_current(r);
    while (!r->done) {
        lcm_eventlog_event_t *e = lcm_eventlog_read_next_event(r->ev);
        if (!e) {
            if (resync(r))
                continue;
            finish(r);
            break;
        }
        long pos = ftell(r->ev->f);
        int64_t end = pos >= 0 ? (int64_t)pos : r->st.end_offset;
        int64_t start = end - EDGELOG_EVENT_HEADER_BYTES - e->channellen - e->datalen;
        if (start > r->st.end_offset) {
            /* resynchronised past bytes that are not a valid event */
            r->st.skipped_bytes += (uint64_t)(start - r->st.end_offset);
            mmm_logf(r->log, r->log_user, MMM_LOG_WARN,
                     "%s: corrupt data at offset %lld: %lld bytes skipped to the next event",
                     r->path, (long long)r->st.end_offset, (long long)(start - r->st.end_offset));
        }
        if (start < r->st.end_offset)
            start = r->st.end_offset;
        r->st.end_offset = end;
        r->st.events++;
        if (!e->channel || strcmp(e->channel, r->channel) != 0) {
            r->st.other_events++;
            lcm_eventlog_free_event(e);
            continue;
        }
        memset(&r->msg, 0, sizeof r->msg);
        int n = edges_counts_fit(e->data, e->datalen)
                    ? mmm_msg_edges_t_decode(e->data, 0, e->datalen, &r->msg)
                    : -1;
        if (n < 0 || r->msg.nboxes < 0 || r->msg.nedges < 0) {
            if (n >= 0)
                mmm_msg_edges_t_decode_cleanup(&r->msg);
            r->st.decode_errors++;
            if (r->st.first_error_offset < 0)
                r->st.first_error_offset = start;
            if (r->st.decode_errors <= 5)
                mmm_logf(r->log, r->log_user, MMM_LOG_WARN,
                         "%s: event at offset %lld on %s does not decode as edges_t (skipped)",
                         r->path, (long long)start, r->channel);
            lcm_eventlog_free_event(e);
            continue;
        }
        int64_t seq = r->msg.seq;
        if (r->st.last_seq >= 0 && seq == r->st.last_seq && r->msg.utime == r->prev_utime) {
            r->st.duplicates++;
            mmm_msg_edges_t_decode_cleanup(&r->msg);
            lcm_eventlog_free_event(e);
            continue;
        }
        if (r->st.first_seq < 0) {
            r->st.first_seq = seq;
        } else if (seq > r->st.last_seq && (uint64_t)seq - (uint64_t)r->st.last_seq > 1u) {
            /* unsigned: a hostile seq far from the last one overflows int64 arithmetic */
            uint64_t missing = (uint64_t)seq - (uint64_t)r->st.last_seq - 1u;
            r->st.seq_gaps++;
            r->st.seq_missing += missing;
            if (r->st.seq_gaps <= 20)
                mmm_logf(r->log, r->log_user, MMM_LOG_WARN,
                         "%s: seq gap at offset %lld: %lld follows %lld (%llu messages missing)",
                         r->path, (long long)start, (long long)seq, (long long)r->st.last_seq,
                         (unsigned long long)missing);
        } else if (seq <= r->st.last_seq) {
            r->st.seq_backwards++;
            if (r->st.seq_backwards <= 20)
                mmm_logf(r->log, r->log_user, MMM_LOG_WARN,
                         "%s: seq goes back at offset %lld: %lld follows %lld", r->path,
                         (long long)start, (long long)seq, (long long)r->st.last_seq);
        }
        r->st.last_seq = seq;
        r->prev_utime = r->msg.utime;
        r->st.edge_events++;
        r->have_msg = 1;
        r->cur = e;
        *out_msg = &r->msg;
        if (out_offset)
            *out_offset = start;
        return MMM_OK;
    }
    return MMM_E_EOF;
}

const mmm_edgelog_stats_t *mmm_edgelog_stats(const mmm_edgelog_t *r)
{
    return &r->st;
}

int64_t mmm_edgelog_position(const mmm_edgelog_t *r)
{
    return r->st.end_offset;
}

void mmm_edgelog_destroy(mmm_edgelog_t *r)
{
    if (!r)
        return;
    release_current(r);
    if (r->ev)
        lcm_eventlog_destroy(r->ev);
    free(r);
}
