/* mmm_edgelog.h - stream MMM_EDGES messages out of LCM log files (lcm/eventlog.h).
 *
 * Each event on the edges channel is decoded with mmm_msg_edges_t_decode; events on other
 * channels are skipped and counted. A log whose tail is cut mid-event is used up to its last
 * complete event: the reader notices (the byte offset after the last complete event is below
 * the file size), sets stats.truncated and logs a warning naming the file and the offset.
 * Bytes that are not a valid event (LCM refuses them) are skipped up to the next sync word,
 * counted and reported with their offset; the rest of the log is still used.
 * An event that does not decode is counted and skipped (warning with its offset). Gaps in the
 * messages' seq numbers are counted and logged; an exact repeat of the previous message
 * (same seq and utime) is dropped and counted.
 *
 * Call sequence: mmm_edgelog_open -> mmm_edgelog_next ... (MMM_E_EOF) -> mmm_edgelog_destroy.
 * Thread-safety: one reader per thread. Allocates: the reader, LCM's event buffers and the
 * decoded message (released on the next call / destroy). */
#ifndef MMM_EDGELOG_H
#define MMM_EDGELOG_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_log.h"
#include "mmm_msg_edges_t.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Default channel of the edge stream. */
#define MMM_EDGELOG_CHANNEL_DEFAULT "MMM_EDGES"

/** Figures of one log read so far. */
typedef struct mmm_edgelog_stats {
    uint64_t events;            /**< events read (all channels) */
    uint64_t edge_events;       /**< events on the edges channel that decoded */
    uint64_t other_events;      /**< events on other channels (skipped) */
    uint64_t decode_errors;     /**< edges-channel events that did not decode (skipped) */
    int64_t first_error_offset; /**< byte offset of the first undecodable event; -1 = none */
    uint64_t seq_gaps;          /**< times seq jumped forward by more than 1 */
    uint64_t seq_missing;       /**< messages missing inside those gaps */
    uint64_t seq_backwards;     /**< times seq went back (restart of the sender) */
    uint64_t duplicates;        /**< exact repeats of the previous message, dropped */
    int64_t first_seq;          /**< seq of the first message; -1 = none yet */
    int64_t last_seq;           /**< seq of the last message; -1 = none yet */
    uint64_t skipped_bytes;     /**< bytes between events that LCM skipped to resync */
    int truncated;              /**< 1: the file ends inside an event (tail ignored) */
    int64_t end_offset;         /**< byte offset just after the last complete event */
    int64_t file_bytes;         /**< size of the file at open */
} mmm_edgelog_stats_t;

/** Opaque reader. */
typedef struct mmm_edgelog mmm_edgelog_t;

/** Open a log for reading.
 *  @param[in] path      LCM log file; borrowed
 *  @param[in] channel   channel to decode (NULL = "MMM_EDGES"); copied
 *  @param[in] log, log_user  warning sink (messages name the file and offset); may be NULL
 *  @param[out] out      new reader (mmm_edgelog_destroy)
 *  @return MMM_OK, MMM_E_INVAL (NULL path/out, channel too long), MMM_E_IO (cannot open or
 *          stat), MMM_E_NOMEM. Allocates: the reader. */
MMM_NODISCARD mmm_status_t mmm_edgelog_open(const char *path, const char *channel, mmm_log_fn log,
                                            void *log_user, mmm_edgelog_t **out);

/** Read the next edges message.
 *  @param[out] out_msg     decoded message, view valid until the next call or destroy
 *  @param[out] out_offset  byte offset of the event in the file; may be NULL
 *  @return MMM_OK, MMM_E_EOF (clean end or cut tail: see stats.truncated), MMM_E_INVAL.
 *  Allocates: LCM's event buffer and the decoded arrays. */
MMM_NODISCARD mmm_status_t mmm_edgelog_next(mmm_edgelog_t *r, const mmm_msg_edges_t **out_msg,
                                            int64_t *out_offset);

/** Figures so far (view valid while the reader lives). */
const mmm_edgelog_stats_t *mmm_edgelog_stats(const mmm_edgelog_t *r);

/** Byte offset reached so far (for progress). */
int64_t mmm_edgelog_position(const mmm_edgelog_t *r);

/** Close and free (NULL is fine). */
void mmm_edgelog_destroy(mmm_edgelog_t *r);

#ifdef __cplusplus
}
#endif
#endif
