#include "mmm_arena.h"

#include <string.h>

mmm_status_t mmm_arena_init(mmm_arena_t *a, void *mem, size_t len)
{
    if (!a || (!mem && len > 0))
        return MMM_E_INVAL;
    a->base = (uint8_t *)mem;
    a->cap = len;
    a->used = 0;
    a->peak = 0;
    return MMM_OK;
}

size_t mmm_arena_need(size_t size)
{
    return size + MMM_ARENA_ALIGN;
}

void *mmm_arena_alloc(mmm_arena_t *a, size_t size)
{
    uintptr_t start = (uintptr_t)(a->base + a->used);
    uintptr_t aligned = (start + (MMM_ARENA_ALIGN - 1)) & ~(uintptr_t)(MMM_ARENA_ALIGN - 1);
    size_t pad = (size_t)(aligned - start);
    if (pad > a->cap - a->used || size > a->cap - a->used - pad)
        return NULL;
    a->used += pad + size;
    if (a->used > a->peak)
        a->peak = a->used;
    void *p = (void *)aligned;
    if (size)
        memset(p, 0, size);
    return p;
}

size_t mmm_arena_mark(const mmm_arena_t *a)
{
    return a->used;
}

void mmm_arena_rewind(mmm_arena_t *a, size_t mark)
{
    if (mark <= a->used)
        a->used = mark;
}
