/* fuzz_mapper: arbitrary bytes fed to the mapper's intake exactly as its LCM handlers pass
 * them (mmm_mapper_on_message with the CAMERA / POSE / BOXES channels), interleaved with
 * mmm_mapper_step, must never crash, read outside a message or lose count: every CAMERA
 * message is queued, rejected or counted bad, and the queue never exceeds its capacity.
 * Input: records [kind:1][len:2 LE][bytes:len]; kind % 4 = camera, pose, boxes, step. When a
 * kind byte has bit 7 set, the record's first 8 bytes are overwritten with the right LCM
 * fingerprint so the fuzzer explores past it. Detector: lcm (BOXES used); capacity 64x48. */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "mmm_fuzz_records.h"
#include "mmm_camview.h"
#include "mmm_mapper.h"
#include "mmm_msg_boxes_t.h"
#include "mmm_msg_pose_t.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void put_fp(uint8_t *b, size_t n, uint64_t fp)
{
    if (n < 8)
        return;
    for (int i = 7; i >= 0; i--, fp >>= 8)
        b[i] = (uint8_t)fp;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    mmm_mapper_config_t cfg;
    mmm_mapper_config_default(&cfg);
    if (mmm_mapper_config_set(&cfg, "detector", "lcm") != MMM_OK ||
        mmm_mapper_config_set(&cfg, "max_width_px", "64") != MMM_OK ||
        mmm_mapper_config_set(&cfg, "max_height_px", "48") != MMM_OK)
        abort();
    /* one block for the process (init/fini per input, as a restart of the node) */
    static void *mem;
    static size_t need;
    if (!mem) {
        need = mmm_mapper_mem_size(&cfg);
        mem = malloc(need);
        if (!mem)
            abort();
    }
    mmm_mapper_t *m = NULL;
    if (mmm_mapper_init(&m, &cfg, mem, need) != MMM_OK)
        abort();
    const uint64_t fps[3] = {MMM_CAMVIEW_FINGERPRINT, (uint64_t)__mmm_msg_pose_t_get_hash(),
                             (uint64_t)__mmm_msg_boxes_t_get_hash()};
    const char *chan[3] = {"CAMERA", "POSE", "BOXES"};
    size_t i = 0;
    uint64_t ncam = 0;
    uint8_t kind;
    const uint8_t *body;
    size_t len;
    while (mmm_fuzz_next_record(data, size, &i, &kind, &body, &len)) {
        int k = kind & 3;
        if (k == 3) {
            int done = 0;
            if (mmm_mapper_step(m, kind & 4, &done) != MMM_OK)
                abort();
            continue;
        }
        /* an exact-size heap copy, so ASan sees any over-read of the message */
        uint8_t *buf = malloc(len ? len : 1);
        if (!buf)
            break;
        memcpy(buf, body, len);
        if (kind & 0x80)
            put_fp(buf, len, fps[k]);
        if (mmm_mapper_on_message(m, chan[k], buf, len) != MMM_OK)
            abort();
        free(buf);
        ncam += k == 0;
        if (mmm_mapper_queued(m) > cfg.queue_len)
            abort();
    }
    if (mmm_mapper_finish(m, 1) != MMM_OK)
        abort();
    const mmm_mapper_stats_t *st = mmm_mapper_stats(m);
    /* every CAMERA message counted once; the queue drained by finish */
    if (st->counter[MMM_MC_FRAMES_IN] != ncam || mmm_mapper_queued(m) != 0 ||
        st->counter[MMM_MC_FRAMES_PROCESSED] > ncam)
        abort();
    mmm_mapper_fini(m);
    return 0;
}
