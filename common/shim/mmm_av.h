/* mmm_av.h - the FFmpeg shim (mmm_av.c): read the video stream of a media file (MP4, MOV,
 * MKV, AVI, MPEG, ...) frame by frame with libavformat/libavcodec/libswscale, and write small
 * test videos with the same libraries.
 *
 * Plain C over FFmpeg: no FFmpeg type or header leaks out. The reader picks the best video
 * stream and tells the demuxer to discard every other stream (audio, data, subtitles), so
 * their packets never reach the decoder or the caller.
 * Call sequence (reader): mmm_av_open -> mmm_av_set_output -> (mmm_av_next [->
 * mmm_av_convert])... [-> mmm_av_drain_packets] -> mmm_av_close.
 * Writer: mmm_av_writer_open -> (mmm_av_writer_extra | mmm_av_writer_frame)... ->
 * mmm_av_writer_close.
 * Errors go to the log hook given at open (level MMM_LOG_ERROR), naming the file, the frame
 * number and its time. The shim never prints; FFmpeg's own messages are process-wide and
 * set with mmm_av_backend_verbosity (programs call it once from main).
 * Allocates: at open (FFmpeg contexts, packet, frame, scaler); FFmpeg allocates inside its
 * decoder per packet (its buffer pools), like OpenCV inside mmm_cv. Pixels the caller
 * receives are written into caller-owned buffers.
 * Thread-safety: an object is single-threaded; different objects may be used in parallel. */
#ifndef MMM_AV_H
#define MMM_AV_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_img.h"
#include "mmm_log.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Opaque reader: demuxer, decoder, scaler, packet and frame. */
typedef struct mmm_av_reader mmm_av_reader_t;

/** Pixel layouts the reader converts to. */
typedef enum mmm_av_pix {
    MMM_AV_PIX_GRAY = 1, /**< 1 byte per pixel */
    MMM_AV_PIX_RGB = 2,  /**< R, G, B bytes */
    MMM_AV_PIX_BGR = 3   /**< B, G, R bytes (OpenCV's order) */
} mmm_av_pix_t;

/** What the container says about the chosen video stream. */
typedef struct mmm_av_info {
    uint32_t width_px;        /**< coded picture width, px */
    uint32_t height_px;       /**< px */
    int64_t frames_header;    /**< frame count the container states (MP4/MOV sample table,
                                   AVI header, MKV tag); 0 = not stated */
    int64_t duration_us;      /**< duration of the video stream (or the file), us; -1 unknown
                                   (also when FFmpeg only guessed it from the bit rate) */
    double avg_fps;           /**< average frame rate, Hz; 0 unknown */
    int rotation_deg;         /**< display rotation the file asks for (0, 90, 180, 270),
                                   counter-clockwise; not applied by the reader */
    int64_t creation_utime;   /**< the container's creation_time, us since epoch; 0 = none */
    uint32_t streams;         /**< streams in the file */
    uint32_t stream_index;    /**< the video stream read */
    uint32_t other_audio;     /**< streams discarded, by kind */
    uint32_t other_data;
    uint32_t other_subtitle;
    uint32_t other_video;     /**< further video streams (and attached pictures) */
    char container[32];       /**< demuxer name, e.g. "mov,mp4,m4a,3gp,3g2,mj2" (truncated) */
    char codec[32];           /**< decoder name, e.g. "h264" */
} mmm_av_info_t;

/** One decoded frame. */
typedef struct mmm_av_frame {
    uint64_t index;           /**< 0-based number among the frames the decoder returned */
    int64_t t_us;             /**< presentation time relative to the first frame, us */
    int64_t pkt_pos;          /**< byte offset of the frame's packet in the file; -1 unknown */
    int32_t pkt_size;         /**< bytes of that packet; -1 unknown */
    int keyframe;             /**< 1 for an intra frame */
} mmm_av_frame_t;

/** Counters of a reader. */
typedef struct mmm_av_counts {
    uint64_t packets;         /**< video packets read (including drained ones) */
    uint64_t packets_empty;   /**< of those, with no data (AVI "drop" entries) */
    uint64_t packets_discard; /**< of those, marked to be decoded but not shown (MP4 edit
                                   lists) */
    uint64_t frames;          /**< frames the decoder returned */
    uint64_t ts_guessed;      /**< of those, without a timestamp: given the previous one plus
                                   one frame interval (1 / average rate) */
    int64_t last_t_us;        /**< t_us of the last frame returned; -1 before the first */
    int64_t last_pkt_t_us;    /**< time of the last packet read (from its pts or dts, relative
                                   to the first frame when known); -1 unknown */
} mmm_av_counts_t;

/** Set FFmpeg's process-wide message level: 0 = quiet, 1 = errors, 2 = warnings too.
 *  Global state of the backend: call once from a program's main, never from a library. */
void mmm_av_backend_verbosity(int level);

/** Open a media file and its best video stream, and set up its decoder.
 *  @param[in]  path      file; borrowed
 *  @param[in]  strict    1: a packet the decoder flags as damaged is an error (FFmpeg's
 *                        "explode" error recognition); 0: the decoder conceals it
 *  @param[in]  log, log_user  error sink; kept (NULL = silent)
 *  @param[out] out       new reader; release with mmm_av_close
 *  @param[out] info      what the container states
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_IO (cannot open or not a media file), MMM_E_DECODE (no
 *          video stream, or no decoder for it), MMM_E_NOMEM.
 *  Allocates: the reader and FFmpeg's contexts. */
MMM_NODISCARD mmm_status_t mmm_av_open(const char *path, int strict, mmm_log_fn log,
                                       void *log_user, mmm_av_reader_t **out,
                                       mmm_av_info_t *info);

/** Choose the size and layout of the pixels mmm_av_convert writes (area/bilinear scaling).
 *  @param[in] width_px, height_px  output size (> 0; any, the scaler resamples)
 *  @param[in] pix                  MMM_AV_PIX_*
 *  @return MMM_OK, MMM_E_INVAL. Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_av_set_output(mmm_av_reader_t *r, uint32_t width_px,
                                             uint32_t height_px, mmm_av_pix_t pix);

/** Decode the next frame (it stays in the reader until the next call, for mmm_av_convert).
 *  @param[out] f    frame number, time and packet position
 *  @return MMM_OK; MMM_E_EOF (end of the stream: every packet read and the decoder flushed);
 *          MMM_E_IO (the file cannot be read further: the error names the frame and time);
 *          MMM_E_DECODE (the decoder rejected a packet, a frame changed size or has no or a
 *          non-increasing timestamp; named likewise); MMM_E_INVAL.
 *  Allocates: FFmpeg's decoder pools only. */
MMM_NODISCARD mmm_status_t mmm_av_next(mmm_av_reader_t *r, mmm_av_frame_t *f);

/** Convert the frame mmm_av_next returned last into the caller's pixels.
 *  @param[in,out] dst  view of the size and channels set with mmm_av_set_output (stride >=
 *                      width * channels); written
 *  @return MMM_OK, MMM_E_INVAL (no output set, wrong view, no current frame), MMM_E_DECODE
 *          (no conversion from the decoder's pixel format).
 *  Allocates: the scaler at the first call (and if the source format changes). */
MMM_NODISCARD mmm_status_t mmm_av_convert(mmm_av_reader_t *r, mmm_img_u8_mut_t *dst);

/** Read the remaining video packets without decoding them (to count them after the caller
 *  stopped early). Frames pending in the decoder are dropped.
 *  @param[out] packets  packets read by this call
 *  @return MMM_OK, MMM_E_IO (read error; named), MMM_E_INVAL. */
MMM_NODISCARD mmm_status_t mmm_av_drain_packets(mmm_av_reader_t *r, uint64_t *packets);

/** Counters so far. @return a view valid until the next call on r. */
const mmm_av_counts_t *mmm_av_counts(const mmm_av_reader_t *r);

/** Release everything (NULL is fine). */
void mmm_av_close(mmm_av_reader_t *r);

/* ---- writer: small videos for tests and demos --------------------------------------- */

/** Opaque writer: muxer, encoder, extra streams. */
typedef struct mmm_av_writer mmm_av_writer_t;

/** Writer settings. */
typedef struct mmm_av_writer_config {
    const char *path;         /**< file to write; borrowed */
    const char *container;    /**< muxer name ("mp4", "mov", "matroska", "avi"); NULL = from
                                   the file name */
    const char *codec;        /**< encoder name ("mpeg4", "mjpeg", "ffv1", "libx264", ...) */
    uint32_t width_px, height_px; /**< frame size (even for 4:2:0 codecs) */
    int32_t tb_num, tb_den;   /**< time base of the pts given to _frame, s = pts * num / den */
    int32_t fps;              /**< nominal frame rate stored in the header, Hz (> 0) */
    int32_t gop;              /**< keyframe interval (0 = encoder default) */
    int64_t bit_rate;         /**< bits/s (0 = encoder default / quality mode) */
    int rgb;                  /**< 1: encode RGB-family pixels if the codec takes them (ffv1,
                                   lossless); 0: YUV 4:2:0 (or the codec's first format) */
    int extra_audio;          /**< 1: add an audio stream (AAC in MP4/MOV, else MP2/FLAC) */
    int extra_data;           /**< 1: add a data stream ("gpmd" in MOV/MP4, a subtitle in
                                   MKV) */
    int faststart;            /**< 1: MP4/MOV index at the front (a cut file stays readable) */
    const char *creation_time;/**< NULL, or ISO 8601 ("2021-06-01T12:00:00Z") stored as the
                                   file's creation_time */
} mmm_av_writer_config_t;

/** Open the writer. @return MMM_OK, MMM_E_INVAL, MMM_E_IO, MMM_E_DECODE (no such encoder or
 *  muxer, or they refuse the settings), MMM_E_NOMEM. Allocates: FFmpeg's contexts. */
MMM_NODISCARD mmm_status_t mmm_av_writer_open(const mmm_av_writer_config_t *cfg,
                                              mmm_log_fn log, void *log_user,
                                              mmm_av_writer_t **out);

/** Encode one RGB frame at pts (time-base units, increasing).
 *  @param[in] rgb  3-channel RGB view of the configured size; borrowed
 *  @return MMM_OK, MMM_E_INVAL, MMM_E_IO, MMM_E_DECODE. */
MMM_NODISCARD mmm_status_t mmm_av_writer_frame(mmm_av_writer_t *w, const mmm_img_u8_t *rgb,
                                               int64_t pts);

/** Write one packet of each extra stream covering time t_us (audio: silence/tone; data: a few
 *  bytes), interleaved with the video by the muxer.
 *  @return MMM_OK, MMM_E_INVAL (no extra stream configured), MMM_E_IO, MMM_E_DECODE. */
MMM_NODISCARD mmm_status_t mmm_av_writer_extra(mmm_av_writer_t *w, int64_t t_us);

/** Flush the encoder, write the trailer and close (finish = 0: just release).
 *  @return MMM_OK, MMM_E_IO. Safe on NULL. */
MMM_NODISCARD mmm_status_t mmm_av_writer_close(mmm_av_writer_t *w, int finish);

#ifdef __cplusplus
}
#endif
#endif
