/* seg_fixture.h - generated MMM_EDGES logs for the offline segmentation tests.
 *
 * A synthetic route: nframes frames of 640 x 480 px; nobj objects, object o visible in
 * frames [o*stride, o*stride + span) with one box per frame and tracks_per_obj tracks whose
 * points lie inside it; plus one short-lived clutter box per frame with 2 one-frame tracks.
 * Header-only (static functions) so each test stays one file. */
#ifndef SEG_FIXTURE_H
#define SEG_FIXTURE_H

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <lcm/eventlog.h>

#include "mmm_msg_edges_t.h"

typedef struct seg_fix {
    uint32_t nframes, nobj, stride, span, tracks_per_obj;
    int64_t seq_gap_at;   /* frame at which seq jumps by 3 (-1 = none) */
    int64_t utime0;       /* utime of frame 0, us */
    int64_t dt_us;        /* frame period, us */
    float obj_w, obj_h;   /* object box size, px */
} seg_fix_t;

static inline void seg_fix_default(seg_fix_t *f)
{
    f->nframes = 40;
    f->nobj = 6;
    f->stride = 6;
    f->span = 5;
    f->tracks_per_obj = 8;
    f->seq_gap_at = -1;
    f->utime0 = 1700000000000000LL;
    f->dt_us = 100000;
    f->obj_w = 160;
    f->obj_h = 120;
}

static inline int seg_write_msg(lcm_eventlog_t *log, const char *channel, int64_t ts,
                                const mmm_msg_edges_t *m)
{
    int n = mmm_msg_edges_t_encoded_size(m);
    void *buf = malloc((size_t)n);
    if (!buf || mmm_msg_edges_t_encode(buf, 0, n, m) != n) {
        free(buf);
        return -1;
    }
    lcm_eventlog_event_t ev;
    memset(&ev, 0, sizeof ev);
    ev.timestamp = ts;
    ev.channellen = (int32_t)strlen(channel);
    ev.channel = (char *)channel;
    ev.datalen = n;
    ev.data = buf;
    int rc = lcm_eventlog_write_event(log, &ev);
    free(buf);
    return rc;
}

/* Frame i of the fixture into m (arrays in the caller's storage, 16 boxes / 256 edges). */
static inline void seg_fix_frame(const seg_fix_t *f, uint32_t i, mmm_msg_edges_t *m,
                                 mmm_msg_frame_box_t *boxes, mmm_msg_edge_t *edges)
{
    memset(m, 0, sizeof *m);
    m->utime = f->utime0 + (int64_t)i * f->dt_us;
    m->seq = (int64_t)i + ((f->seq_gap_at >= 0 && (int64_t)i >= f->seq_gap_at) ? 3 : 0);
    m->frame_index = i;
    m->width_px = 640;
    m->height_px = 480;
    m->s_m = 2.0 * i;
    m->x_m = 2.0 * i;
    m->y_m = 0.0;
    m->pose_valid = 1;
    m->ntracks_live = 50;
    int32_t nb = 0, ne = 0;
    for (uint32_t o = 0; o < f->nobj; o++) {
        uint32_t a = o * f->stride;
        if (i < a || i >= a + f->span)
            continue;
        mmm_msg_frame_box_t *b = &boxes[nb];
        b->box_id = (int64_t)i * 100 + nb;
        b->x_px = 20.0f + 60.0f * (float)(o % 5) + 4.0f * (float)(i - a);
        b->y_px = 30.0f + 40.0f * (float)(o % 3);
        b->w_px = f->obj_w;
        b->h_px = f->obj_h;
        b->score = 0.9f;
        for (uint32_t t = 0; t < f->tracks_per_obj; t++) {
            mmm_msg_edge_t *e = &edges[ne++];
            e->track_id = 1000 + (int64_t)o * 100 + t;
            e->box_index = nb;
            e->weight = 0.6f + 0.04f * (float)(t % 10);
            e->x_px = b->x_px + 10.0f + (f->obj_w - 20.0f) * (float)t / (float)(f->tracks_per_obj);
            e->y_px = b->y_px + 10.0f + (f->obj_h - 20.0f) * (float)((t * 3) % f->tracks_per_obj) /
                                            (float)(f->tracks_per_obj);
        }
        nb++;
    }
    /* clutter: one box, two tracks seen in this frame only, weak */
    mmm_msg_frame_box_t *b = &boxes[nb];
    b->box_id = (int64_t)i * 100 + nb;
    b->x_px = 500;
    b->y_px = 400;
    b->w_px = 40;
    b->h_px = 30;
    b->score = 0.2f;
    for (int t = 0; t < 2; t++) {
        mmm_msg_edge_t *e = &edges[ne++];
        e->track_id = 900000 + (int64_t)i * 10 + t;
        e->box_index = nb;
        e->weight = 0.05f;
        e->x_px = 505.0f + 10.0f * (float)t;
        e->y_px = 410.0f;
    }
    nb++;
    m->nboxes = nb;
    m->boxes = boxes;
    m->nedges = ne;
    m->edges = edges;
}

/* Write the fixture to path; returns 0 or -1. */
static inline int seg_fix_write(const seg_fix_t *f, const char *path)
{
    lcm_eventlog_t *log = lcm_eventlog_create(path, "w");
    if (!log)
        return -1;
    mmm_msg_frame_box_t boxes[16];
    mmm_msg_edge_t edges[256];
    int rc = 0;
    for (uint32_t i = 0; i < f->nframes && rc == 0; i++) {
        mmm_msg_edges_t m;
        seg_fix_frame(f, i, &m, boxes, edges);
        rc = seg_write_msg(log, "MMM_EDGES", m.utime, &m);
    }
    lcm_eventlog_destroy(log);
    return rc;
}

#endif
