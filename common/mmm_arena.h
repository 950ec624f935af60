/* mmm_arena.h - bump allocator over one caller-owned block.
 *
 * Call sequence: mmm_arena_init -> mmm_arena_alloc ... -> mmm_arena_mark/mmm_arena_rewind.
 * Used at init to carve fixed-capacity buffers out of one block, and as a per-step scratch
 * arena that is rewound at the start of each step. Single-threaded. Allocates: never
 * (hands out pieces of the block it was given). */
#ifndef MMM_ARENA_H
#define MMM_ARENA_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Default alignment of every piece handed out (bytes). */
#define MMM_ARENA_ALIGN 64u

/** A bump allocator. Fields are private to mmm_arena.c; exposed for static storage only. */
typedef struct mmm_arena {
    uint8_t *base; /**< start of the block (borrowed from the caller) */
    size_t cap;    /**< block size, bytes */
    size_t used;   /**< bytes handed out so far, including padding */
    size_t peak;   /**< largest `used` seen, bytes */
} mmm_arena_t;

/** Start an arena over a caller block.
 *  @param[out] a    arena to set up
 *  @param[in]  mem  block; kept (must outlive the arena); may be NULL only when len == 0
 *  @param[in]  len  block size, bytes
 *  @return MMM_OK, MMM_E_INVAL (a NULL, or mem NULL with len > 0). Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_arena_init(mmm_arena_t *a, void *mem, size_t len);

/** Take `size` bytes aligned to MMM_ARENA_ALIGN, zero-filled.
 *  @return the piece, or NULL when the block is exhausted (policy: REJECT, arena unchanged).
 *  Allocates: never. */
void *mmm_arena_alloc(mmm_arena_t *a, size_t size);

/** Bytes `mmm_arena_alloc` would consume for a request of `size` bytes (worst-case padding);
 *  sum these to size a block in `_mem_size` functions. Allocates: never. */
size_t mmm_arena_need(size_t size);

/** Current fill level, to rewind to later. Allocates: never. */
size_t mmm_arena_mark(const mmm_arena_t *a);

/** Drop every piece handed out after `mark`. Allocates: never. */
void mmm_arena_rewind(mmm_arena_t *a, size_t mark);

#ifdef __cplusplus
}
#endif
#endif
