/* mmm_import.h - importers that turn recorded data into an mmm LCM log (DESIGN §3, §7).
 *
 * Three sources:
 *   - an image folder (images sorted by name; poses from a CSV or equal spacing),
 *   - an NCLT session (Ladybug camera k, odometry and ground truth interpolated to each image),
 *   - a video file (mmm_import_video.c; its video stream through the FFmpeg shim mmm_av).
 * Each writes an LCM event log (lcm's eventlog format) with a CAMERA event (mmm_msg_image_t,
 * the bot_core.image_t wire layout) and a POSE event (mmm_msg_pose_t) per frame, plus POSE_GT
 * for NCLT. The event timestamp of every event is the message's utime.
 *
 * Call sequence: fill a config from mmm_import_*_config_default(), set the paths, call
 * mmm_import_folder() or mmm_import_nclt() once. The call streams one frame at a time: its
 * memory is bounded by the largest frame plus the list of file names, never by the number
 * of frames. The log is written to "<out_path>.tmp.<pid>" and renamed to out_path only after
 * the last frame was written and flushed; on any failure the temporary file is removed, so a
 * half-written log never appears under out_path.
 *
 * Errors are reported through the config's log hook (level MMM_LOG_ERROR), always naming the
 * offending file and, for CSV files, the line. The library never prints.
 * Thread-safety: one call per thread; no global state.
 * Allocates: heap (tools/ library): the file list, one frame buffer that grows to the largest
 * frame, the encode buffer; OpenCV allocates inside the shim for decoding. */
#ifndef MMM_IMPORT_H
#define MMM_IMPORT_H

#include <stddef.h>
#include <stdint.h>

#include "mmm_log.h"
#include "mmm_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** First utime of a log whose times are made up from a frame rate (us since epoch), so that
 *  the same input always gives byte-identical logs. 1.6e15 us = 2020-09-13T12:26:40Z. */
#define MMM_IMPORT_EPOCH_UTIME 1600000000000000LL

/** Progress hook, called after every frame.
 *  @param[in] user   the config's progress_user
 *  @param[in] done   frames handled so far (written or skipped)
 *  @param[in] total  frames to handle
 *  @return 0 to go on, non-zero to stop (the import then fails with MMM_E_IO, "interrupted"). */
typedef int (*mmm_import_progress_fn)(void *user, uint64_t done, uint64_t total);

/** What an import did. All counters are zeroed at the start of a call. */
typedef struct mmm_import_stats {
    uint64_t frames;          /**< CAMERA events written */
    uint64_t poses;           /**< POSE events written */
    uint64_t poses_gt;        /**< POSE_GT events written (NCLT) */
    uint64_t image_bytes;     /**< sum of CAMERA data[] sizes */
    uint64_t log_bytes;       /**< size of the finished log file */
    uint64_t files_ignored;   /**< folder entries that are not image files (by extension) */
    uint64_t frames_out_of_range; /**< NCLT images outside the odometry or GT time span */
    uint64_t rows_nonfinite;  /**< NCLT CSV rows with NaN/inf values, skipped */
    uint64_t frames_passthrough; /**< JPEG/PNG frames whose file bytes were sent unchanged */
    uint64_t frames_raw;      /**< frames decoded and sent as raw GRAY/RGB */
    double route_m;           /**< s of the last POSE, m */
    int64_t first_utime;      /**< utime of the first frame, us */
    int64_t last_utime;       /**< utime of the last frame, us */
} mmm_import_stats_t;

/** Folder importer settings. */
typedef struct mmm_import_folder_config {
    const char *images_dir;     /**< folder of images; borrowed */
    const char *poses_csv;      /**< NULL = equal spacing; else rows "utime,x,y,yaw" (us, m, m,
                                     rad), header line optional, one row per image in order */
    double spacing_m;           /**< route distance between frames without poses_csv, m (> 0) */
    double fps;                 /**< frame rate for made-up utimes (> 0), Hz */
    int64_t start_utime;        /**< utime of frame 0 without poses_csv, us */
    int verify;                 /**< non-zero: fully decode JPEG/PNG before passing them through
                                     (default: header and end-marker check only) */
    const char *channel_camera; /**< default "CAMERA" */
    const char *channel_pose;   /**< default "POSE" */
    const char *out_path;       /**< the log to write; borrowed */
    mmm_log_fn log;             /**< optional; NULL = silent */
    void *log_user;             /**< passed to log */
    mmm_import_progress_fn progress; /**< optional */
    void *progress_user;        /**< passed to progress */
} mmm_import_folder_config_t;

/** NCLT importer settings. */
typedef struct mmm_import_nclt_config {
    const char *session_dir;    /**< NCLT root holding images/, sensor_data/, groundtruth_*.csv */
    const char *date;           /**< session date folder, e.g. "2012-01-08"; NULL = the only one
                                     under images/ */
    int cam;                    /**< Ladybug camera 0..5 (default 5) */
    int encode_png;             /**< non-zero: send PNG bytes instead of raw RGB */
    const char *channel_camera; /**< default "CAMERA" */
    const char *channel_pose;   /**< default "POSE" (odometry) */
    const char *channel_pose_gt;/**< default "POSE_GT" (ground truth) */
    const char *out_path;       /**< the log to write; borrowed */
    mmm_log_fn log;             /**< optional; NULL = silent */
    void *log_user;             /**< passed to log */
    mmm_import_progress_fn progress; /**< optional */
    void *progress_user;        /**< passed to progress */
} mmm_import_nclt_config_t;

/** Defaults: spacing 1 m, 10 fps, start MMM_IMPORT_EPOCH_UTIME, channels CAMERA/POSE, no
 *  paths. @return the default config. Allocates: never. */
mmm_import_folder_config_t mmm_import_folder_config_default(void);

/** Defaults: camera 5, raw RGB, channels CAMERA/POSE/POSE_GT, no paths.
 *  @return the default config. Allocates: never. */
mmm_import_nclt_config_t mmm_import_nclt_config_default(void);

/** Import an image folder into an LCM log.
 *  Files are taken in strcmp order of their names; only names with an image extension count
 *  (jpg jpeg jpe png pgm ppm pbm pnm bmp dib tif tiff webp; hidden files are ignored). By
 *  content: JPEG and PNG bytes are passed through unchanged (PIXEL_FORMAT_MJPEG / _PNG,
 *  width/height from the header, row_stride 0); any other format is decoded and sent raw as
 *  GRAY (1-channel sources) or RGB, row_stride = width * channels. POSE per frame: from
 *  poses_csv (s = cumulative planar distance between rows, s = 0 at the first row) or along
 *  the x axis at spacing_m (x = s = i * spacing_m, y = yaw = 0, utime = start + i / fps).
 *  @param[in]  cfg    settings; borrowed
 *  @param[out] stats  what was written (also filled as far as it got on failure); may be NULL
 *  @return MMM_OK; MMM_E_INVAL (bad config); MMM_E_IO (folder, image or CSV unreadable,
 *          empty folder, log not writable, interrupted); MMM_E_DECODE (an image or CSV row
 *          that does not parse, CSV row count differs from the image count, utime going
 *          back); MMM_E_NOMEM; MMM_E_BACKEND.
 *  Allocates: see the file comment. */
MMM_NODISCARD mmm_status_t mmm_import_folder(const mmm_import_folder_config_t *cfg,
                                             mmm_import_stats_t *stats);

/** Import an NCLT session into an LCM log.
 *  Reads images/<date>/lb3/Cam<k>/<utime>.tiff (in utime order), groundtruth_<date>.csv
 *  (utime,x,y,z,roll,pitch,yaw; NED, us, rad) and sensor_data/<date>/odometry_mu_100hz.csv
 *  (utime,x,y,z,roll,pitch,heading). Each image is rotated 90 degrees clockwise (NCLT stores
 *  the Ladybug images rotated) and sent as raw RGB/GRAY (or PNG with encode_png). POSE
 *  (odometry) and POSE_GT (ground truth) are interpolated linearly to the image utime, yaw on
 *  the circle; x, y, yaw are the planar NED values (x north, y east, yaw from x towards y).
 *  s is the cumulative planar distance along each stream, 0 at the first frame written.
 *  Images outside the time span of either CSV are skipped and counted; CSV rows with
 *  NaN/inf are skipped and counted. Both CSVs must have increasing utime.
 *  @param[in]  cfg    settings; borrowed
 *  @param[out] stats  what was written; may be NULL
 *  @return MMM_OK; MMM_E_INVAL (bad config); MMM_E_IO (a missing folder or file, no frame in
 *          range, log not writable, interrupted); MMM_E_DECODE (an image or CSV row that does
 *          not parse, utime going back); MMM_E_NOMEM; MMM_E_BACKEND.
 *  Allocates: see the file comment. */
MMM_NODISCARD mmm_status_t mmm_import_nclt(const mmm_import_nclt_config_t *cfg,
                                           mmm_import_stats_t *stats);

/** Video importer settings (mmm_import_video). */
typedef struct mmm_import_video_config {
    const char *video_path;     /**< MP4/MOV/MKV/AVI/... file; borrowed */
    const char *poses_csv;      /**< NULL = along the x axis every spacing_m; else rows
                                     "utime,x,y,yaw" (us, m, m, rad; header optional) on the
                                     clock of the frame utimes, interpolated at each frame;
                                     a frame outside the rows' time span is an error */
    double spacing_m;           /**< route distance between written frames without poses_csv,
                                     m (> 0) */
    int64_t start_utime;        /**< utime of the first decoded frame, us (frame utime = this
                                     + its container time relative to the first frame) */
    int start_from_creation;    /**< non-zero: start_utime = the file's creation_time (an
                                     error when the file has none) */
    uint32_t every;             /**< keep every K-th frame of the window (>= 1) */
    double start_s;             /**< window start, s of video time from the first frame */
    double end_s;               /**< window end (exclusive), s; < 0 = to the end */
    uint32_t max_width_px;      /**< 0 = full size; else frames wider are scaled down to this
                                     width, the height keeping the aspect ratio */
    int jpeg_quality;           /**< 0 = raw pixels; 1..100 = MJPEG at this quality */
    int gray;                   /**< non-zero: GRAY (raw or 1-channel JPEG) instead of RGB */
    const char *channel_camera; /**< default "CAMERA" */
    const char *channel_pose;   /**< default "POSE" */
    const char *out_path;       /**< the log to write; borrowed */
    mmm_log_fn log;             /**< optional; NULL = silent */
    void *log_user;             /**< passed to log */
    mmm_import_progress_fn progress; /**< optional; total = the container's frame count
                                          (or the estimate from its duration, or 0) */
    void *progress_user;        /**< passed to progress */
} mmm_import_video_config_t;

/** What a video import read and wrote. */
typedef struct mmm_import_video_stats {
    mmm_import_stats_t log;     /**< frames/poses/bytes written (frames_raw or
                                     frames_passthrough = JPEG-encoded frames) */
    int64_t frames_container;   /**< the container's frame count; -1 = not stated */
    int64_t frames_estimate;    /**< duration x average rate when not stated; -1 = unknown */
    uint64_t frames_decoded;    /**< frames the decoder returned */
    uint64_t packets;           /**< video packets in the file (read to its end) */
    uint64_t frames_in_window;  /**< decoded frames within [start_s, end_s) */
    uint64_t frames_ts_guessed; /**< decoded frames without a timestamp (given the previous
                                     one plus one frame interval; warned once) */
    int64_t duration_us;        /**< container duration, us; -1 unknown */
    int64_t last_frame_us;      /**< video time of the last decoded frame, us; -1 none */
    uint32_t width_px, height_px;        /**< source size */
    uint32_t out_width_px, out_height_px;/**< CAMERA size */
    uint32_t streams;           /**< streams in the file (one read, the others discarded) */
    int rotation_deg;           /**< display rotation the file asks for (not applied) */
    int64_t start_utime;        /**< utime given to video time 0 */
    char codec[32];             /**< video decoder */
    char container[32];         /**< demuxer */
} mmm_import_video_stats_t;

/** Defaults: spacing 1 m, start MMM_IMPORT_EPOCH_UTIME, every 1, whole video, full size,
 *  raw RGB, channels CAMERA/POSE, no paths. @return the default config. Allocates: never. */
mmm_import_video_config_t mmm_import_video_config_default(void);

/** Import the video stream of a media file into an LCM log, one POSE then one CAMERA event
 *  per kept frame. The file's other streams (audio, data, subtitles) are discarded by the
 *  demuxer. Every frame is decoded from the start of the file (frames before start_s too, as
 *  inter-coded video needs them); after end_s the remaining packets are read, not decoded,
 *  so the packet count can still be checked.
 *  Completeness: a short read is an error, never a short log: MMM_E_IO/MMM_E_DECODE when the
 *  demuxer or decoder fails, when fewer packets than the container's frame count are read,
 *  when the decoder returns fewer frames than packets (edit-list and empty packets aside),
 *  or, without a stated count, when the last frame ends more than 1 s before the
 *  container's duration. The message names the frame and its time where reading stopped.
 *  @param[in]  cfg    settings; borrowed
 *  @param[out] stats  what was read and written (filled as far as it got); may be NULL
 *  @return MMM_OK; MMM_E_INVAL (bad config); MMM_E_IO (unreadable file, short read, log not
 *          writable, interrupted); MMM_E_DECODE (no video stream, a bad packet, no frame in
 *          the window, a frame outside the poses' span, CSV errors); MMM_E_NOMEM;
 *          MMM_E_BACKEND.
 *  Allocates: at start only: the reader (FFmpeg contexts), one pixel buffer, one JPEG
 *  buffer and the log's encode buffer, all sized from the output frame; FFmpeg and OpenCV
 *  allocate inside their shims. */
MMM_NODISCARD mmm_status_t mmm_import_video(const mmm_import_video_config_t *cfg,
                                            mmm_import_video_stats_t *stats);

#ifdef __cplusplus
}
#endif
#endif
