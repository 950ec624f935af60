#include "mmm_intake.h"

#include <math.h>
#include <string.h>

#include "mmm_arena.h"

#define MMM_INTAKE_PI 3.14159265358979323846

static int is_pow2(uint32_t v)
{
    return v && (v & (v - 1)) == 0;
}

size_t mmm_fqueue_mem_size(uint32_t cap, size_t slot_bytes)
{
    if (!is_pow2(cap) || slot_bytes == 0)
        return 0;
    return mmm_arena_need(cap * sizeof(mmm_fslot_t)) + cap * mmm_arena_need(slot_bytes);
}

mmm_status_t mmm_fqueue_init(mmm_fqueue_t *q, uint32_t cap, size_t slot_bytes, void *mem,
                             size_t len)
{
    if (!q || !mem || !is_pow2(cap) || slot_bytes == 0)
        return MMM_E_INVAL;
    if (len < mmm_fqueue_mem_size(cap, slot_bytes))
        return MMM_E_NOMEM;
    mmm_arena_t a;
    if (mmm_arena_init(&a, mem, len) != MMM_OK)
        return MMM_E_INVAL;
    memset(q, 0, sizeof *q);
    q->slot = mmm_arena_alloc(&a, cap * sizeof(mmm_fslot_t));
    if (!q->slot)
        return MMM_E_NOMEM;
    for (uint32_t i = 0; i < cap; i++) {
        q->slot[i].bytes = mmm_arena_alloc(&a, slot_bytes);
        if (!q->slot[i].bytes)
            return MMM_E_NOMEM;
    }
    q->cap = cap;
    q->slot_bytes = slot_bytes;
    return MMM_OK;
}

mmm_status_t mmm_fqueue_push(mmm_fqueue_t *q, const void *buf, size_t len, int64_t utime,
                             int64_t frame_index, int *out_evicted)
{
    if (!q || !buf || !out_evicted)
        return MMM_E_INVAL;
    *out_evicted = 0;
    if (len > q->slot_bytes)
        return MMM_E_FULL;
    if (q->head - q->tail == q->cap) {
        q->tail++;
        *out_evicted = 1;
    }
    mmm_fslot_t *s = &q->slot[q->head & (q->cap - 1)];
    memcpy(s->bytes, buf, len);
    s->len = len;
    s->utime = utime;
    s->frame_index = frame_index;
    q->head++;
    return MMM_OK;
}

uint32_t mmm_fqueue_count(const mmm_fqueue_t *q)
{
    return q->head - q->tail;
}

const mmm_fslot_t *mmm_fqueue_front(const mmm_fqueue_t *q)
{
    return q->head == q->tail ? NULL : &q->slot[q->tail & (q->cap - 1)];
}

const mmm_fslot_t *mmm_fqueue_back(const mmm_fqueue_t *q)
{
    return q->head == q->tail ? NULL : &q->slot[(q->head - 1) & (q->cap - 1)];
}

const mmm_fslot_t *mmm_fqueue_at(const mmm_fqueue_t *q, uint32_t i)
{
    return i >= q->head - q->tail ? NULL : &q->slot[(q->tail + i) & (q->cap - 1)];
}

void mmm_fqueue_pop(mmm_fqueue_t *q)
{
    if (q->head != q->tail)
        q->tail++;
}

void mmm_fqueue_clear(mmm_fqueue_t *q)
{
    q->tail = q->head;
}

size_t mmm_posering_mem_size(uint32_t cap)
{
    return is_pow2(cap) ? mmm_arena_need(cap * sizeof(mmm_pose_t)) : 0;
}

mmm_status_t mmm_posering_init(mmm_posering_t *r, uint32_t cap, void *mem, size_t len)
{
    if (!r || !mem || !is_pow2(cap))
        return MMM_E_INVAL;
    if (len < mmm_posering_mem_size(cap))
        return MMM_E_NOMEM;
    mmm_arena_t a;
    if (mmm_arena_init(&a, mem, len) != MMM_OK)
        return MMM_E_INVAL;
    memset(r, 0, sizeof *r);
    r->p = mmm_arena_alloc(&a, cap * sizeof(mmm_pose_t));
    if (!r->p)
        return MMM_E_NOMEM;
    r->cap = cap;
    return MMM_OK;
}

static const mmm_pose_t *pr_at(const mmm_posering_t *r, uint32_t i)
{
    return &r->p[i & (r->cap - 1)];
}

mmm_status_t mmm_posering_push(mmm_posering_t *r, const mmm_pose_t *pose)
{
    if (!r || !pose)
        return MMM_E_INVAL;
    if (!isfinite(pose->s_m) || !isfinite(pose->x_m) || !isfinite(pose->y_m) ||
        !isfinite(pose->yaw_rad))
        return MMM_E_INVAL;
    mmm_status_t st = MMM_OK;
    if (r->head != r->tail) {
        const mmm_pose_t *newest = pr_at(r, r->head - 1);
        if (pose->utime == newest->utime) {
            r->p[(r->head - 1) & (r->cap - 1)] = *pose;
            return MMM_OK;
        }
        if (pose->utime < newest->utime) {
            r->tail = r->head; /* a new time line */
            st = MMM_E_DECODE;
        }
    }
    if (r->head - r->tail == r->cap)
        r->tail++;
    r->p[r->head & (r->cap - 1)] = *pose;
    r->head++;
    return st;
}

static double wrap_pi(double a)
{
    /* remainder() is exact and O(1); stepping by 2 pi never ends on a huge finite yaw
     * (1e300 - 2 pi == 1e300), which a POSE message can carry */
    return remainder(a, 2.0 * MMM_INTAKE_PI);
}

int mmm_posering_lookup(const mmm_posering_t *r, int64_t utime, int64_t max_gap_us,
                        mmm_pose_t *out)
{
    if (!r || !out || r->head == r->tail)
        return 0;
    const mmm_pose_t *before = NULL, *after = NULL;
    for (uint32_t i = r->tail; i != r->head; i++) {
        const mmm_pose_t *p = pr_at(r, i);
        if (p->utime <= utime)
            before = p;
        if (p->utime >= utime && !after)
            after = p;
    }
    if (before && after) {
        if (after->utime == before->utime) {
            *out = *before;
        } else {
            /* in double: the int64 differences of hostile utimes can overflow */
            double a = ((double)utime - (double)before->utime) /
                       ((double)after->utime - (double)before->utime);
            out->utime = utime;
            out->s_m = before->s_m + a * (after->s_m - before->s_m);
            out->x_m = before->x_m + a * (after->x_m - before->x_m);
            out->y_m = before->y_m + a * (after->y_m - before->y_m);
            /* wrap both ends first: their difference cannot overflow */
            double ya = wrap_pi(before->yaw_rad), yb = wrap_pi(after->yaw_rad);
            out->yaw_rad = wrap_pi(ya + a * wrap_pi(yb - ya));
        }
        out->utime = utime;
        return 1;
    }
    const mmm_pose_t *near = before ? before : after;
    /* unsigned: the distance between two hostile int64 utimes can exceed INT64_MAX */
    uint64_t gap = near->utime > utime ? (uint64_t)near->utime - (uint64_t)utime
                                       : (uint64_t)utime - (uint64_t)near->utime;
    if (max_gap_us < 0 || gap > (uint64_t)max_gap_us)
        return 0;
    *out = *near;
    out->utime = utime;
    return 1;
}

int64_t mmm_posering_newest_utime(const mmm_posering_t *r)
{
    return r->head == r->tail ? INT64_MIN : pr_at(r, r->head - 1)->utime;
}

void mmm_posering_clear(mmm_posering_t *r)
{
    r->tail = r->head;
}
