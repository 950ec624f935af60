/* mmm_import_video.c - video file -> LCM log (see mmm_import_video in mmm_import.h). The
 * video stream is read through the FFmpeg shim (common/shim/mmm_av.h); JPEG encoding goes
 * through the OpenCV shim into a buffer sized at start. */
#include "mmm_import.h"
#include "mmm_import_internal.h"

#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "mmm_av.h"
#include "mmm_cv_img.h"
#include "mmm_img.h"

/** Slack when no frame count is stated: the last frame may end this long before the
 *  container's duration (audio tracks often run a little longer), us. */
#define VID_DURATION_SLACK_US 1000000LL
/** JPEG buffer: raw size times this, plus VID_JPEG_PAD bytes (q = 100 on noise). */
#define VID_JPEG_FACTOR 2
#define VID_JPEG_PAD 65536
/** Largest output frame side, px. */
#define VID_MAX_SIDE_PX 16384u

mmm_import_video_config_t mmm_import_video_config_default(void)
{
    mmm_import_video_config_t c;
    memset(&c, 0, sizeof c);
    c.spacing_m = 1.0;
    c.start_utime = MMM_IMPORT_EPOCH_UTIME;
    c.every = 1;
    c.start_s = 0.0;
    c.end_s = -1.0;
    c.channel_camera = "CAMERA";
    c.channel_pose = "POSE";
    return c;
}

static int config_ok(const mmm_import_video_config_t *c)
{
    if (!c || !c->video_path || !c->out_path || !c->channel_camera || !c->channel_pose ||
        !*c->channel_camera || !*c->channel_pose)
        return 0;
    if (!c->poses_csv && (!(c->spacing_m > 0.0) || !isfinite(c->spacing_m)))
        return 0;
    if (c->every < 1 || !isfinite(c->start_s) || c->start_s < 0.0 || !isfinite(c->end_s))
        return 0;
    if (c->end_s >= 0.0 && !(c->end_s > c->start_s))
        return 0;
    if (c->jpeg_quality < 0 || c->jpeg_quality > 100 || c->max_width_px > VID_MAX_SIDE_PX)
        return 0;
    if (c->start_utime < 0)
        return 0;
    return 1;
}

static int64_t s_to_us(double s)
{
    return (int64_t)llround(s * 1e6);
}

/* Check the read against what the container states; log and fail on a short read. */
static mmm_status_t check_complete(const mmm_import_video_config_t *cfg,
                                   const mmm_av_info_t *info, const mmm_av_counts_t *c,
                                   int decoded_to_end, mmm_import_video_stats_t *vs)
{
    mmm_log_fn log = cfg->log;
    void *lu = cfg->log_user;
    const char *p = cfg->video_path;
    double last_s = c->last_t_us >= 0 ? (double)c->last_t_us / 1e6 : 0.0;
    if (decoded_to_end) {
        uint64_t expect = c->packets - c->packets_empty - c->packets_discard;
        if (c->frames < expect) {
            mmm_logf(log, lu, MMM_LOG_ERROR,
                     "%s: decoding stopped at frame %llu (t = %.3f s): the decoder returned "
                     "%llu frames for %llu video packets", p, (unsigned long long)c->frames,
                     last_s, (unsigned long long)c->frames, (unsigned long long)expect);
            return MMM_E_DECODE;
        }
    }
    if (info->frames_header > 0) {
        if (c->packets < (uint64_t)info->frames_header) {
            mmm_logf(log, lu, MMM_LOG_ERROR,
                     "%s: reading stopped at frame %llu (t = %.3f s): the container lists "
                     "%lld frames, only %llu video packets could be read (%llu decoded)", p,
                     (unsigned long long)c->packets, (double)c->last_pkt_t_us / 1e6,
                     (long long)info->frames_header, (unsigned long long)c->packets,
                     (unsigned long long)c->frames);
            return MMM_E_IO;
        }
        if (c->packets > (uint64_t)info->frames_header)
            mmm_logf(log, lu, MMM_LOG_WARN,
                     "%s: %llu video packets, more than the %lld frames the container lists",
                     p, (unsigned long long)c->packets, (long long)info->frames_header);
    } else if (decoded_to_end && info->duration_us > 0 && c->frames > 0) {
        double interval_us = info->avg_fps > 0 ? 1e6 / info->avg_fps : 0.0;
        double end_us = (double)c->last_t_us + interval_us;
        if (end_us + (double)VID_DURATION_SLACK_US < (double)info->duration_us) {
            mmm_logf(log, lu, MMM_LOG_ERROR,
                     "%s: decoding stopped at frame %llu (t = %.3f s), but the container's "
                     "duration is %.3f s (it states no frame count; about %lld frames expected)",
                     p, (unsigned long long)c->frames, last_s,
                     (double)info->duration_us / 1e6, (long long)vs->frames_estimate);
            return MMM_E_IO;
        }
    }
    return MMM_OK;
}

mmm_status_t mmm_import_video(const mmm_import_video_config_t *cfg,
                              mmm_import_video_stats_t *stats)
{
    mmm_import_video_stats_t local;
    if (!stats)
        stats = &local;
    memset(stats, 0, sizeof *stats);
    stats->frames_container = -1;
    stats->frames_estimate = -1;
    stats->duration_us = -1;
    stats->last_frame_us = -1;
    if (!config_ok(cfg))
        return MMM_E_INVAL;
    mmm_log_fn log = cfg->log;
    void *lu = cfg->log_user;
    const char *vp = cfg->video_path;
    mmm_av_reader_t *rd = NULL;
    mmm_import_log_t *out = NULL;
    mmm_import_track_t track;
    memset(&track, 0, sizeof track);
    int track_open = 0;
    uint8_t *pix = NULL, *jpg = NULL;
    mmm_av_info_t info;
    int64_t csv_first = 0;
    mmm_status_t st;

    st = mmm_av_open(vp, 1, log, lu, &rd, &info);
    if (st != MMM_OK)
        goto fail;
    stats->width_px = info.width_px;
    stats->height_px = info.height_px;
    stats->frames_container = info.frames_header > 0 ? info.frames_header : -1;
    stats->duration_us = info.duration_us;
    stats->streams = info.streams;
    stats->rotation_deg = info.rotation_deg;
    snprintf(stats->codec, sizeof stats->codec, "%s", info.codec);
    snprintf(stats->container, sizeof stats->container, "%s", info.container);
    if (info.frames_header <= 0 && info.duration_us > 0 && info.avg_fps > 0)
        stats->frames_estimate = llround((double)info.duration_us * info.avg_fps / 1e6);
    if (info.rotation_deg)
        mmm_logf(log, lu, MMM_LOG_WARN,
                 "%s: the file asks for a %d degree display rotation; frames are written as "
                 "stored (not rotated)", vp, info.rotation_deg);

    int64_t base = cfg->start_utime;
    if (cfg->start_from_creation) {
        if (info.creation_utime <= 0) {
            mmm_logf(log, lu, MMM_LOG_ERROR,
                     "%s: no creation_time in the file; give a start utime instead", vp);
            st = MMM_E_DECODE;
            goto fail;
        }
        base = info.creation_utime;
    }
    stats->start_utime = base;

    /* output size: scale down to max_width, keep the aspect ratio */
    uint32_t ow = info.width_px, oh = info.height_px;
    if (cfg->max_width_px && ow > cfg->max_width_px) {
        ow = cfg->max_width_px;
        oh = (uint32_t)llround((double)info.height_px * ow / info.width_px);
        if (oh < 1)
            oh = 1;
    }
    if (ow > VID_MAX_SIDE_PX || oh > VID_MAX_SIDE_PX) {
        mmm_logf(log, lu, MMM_LOG_ERROR, "%s: frames of %ux%u px are larger than %u px", vp,
                 ow, oh, VID_MAX_SIDE_PX);
        st = MMM_E_DECODE;
        goto fail;
    }
    stats->out_width_px = ow;
    stats->out_height_px = oh;
    uint32_t ch = cfg->gray ? 1 : 3;
    mmm_av_pix_t apix = cfg->gray ? MMM_AV_PIX_GRAY
                      : cfg->jpeg_quality ? MMM_AV_PIX_BGR : MMM_AV_PIX_RGB;
    st = mmm_av_set_output(rd, ow, oh, apix);
    if (st != MMM_OK)
        goto fail;
    size_t raw_bytes = (size_t)ow * oh * ch;
    size_t jcap = cfg->jpeg_quality ? raw_bytes * VID_JPEG_FACTOR + VID_JPEG_PAD : 0;
    pix = malloc(raw_bytes);
    if (jcap)
        jpg = malloc(jcap);
    if (!pix || (jcap && !jpg)) {
        st = MMM_E_NOMEM;
        goto fail;
    }
    if (cfg->poses_csv) {
        st = mmm_import_track_open(&track, cfg->poses_csv, 3, 0, 1, 2, log, lu);
        if (st != MMM_OK)
            goto fail;
        track_open = 1;
        csv_first = track.ta;
    }
    st = mmm_import_log_open(cfg->out_path, log, lu, &out);
    if (st != MMM_OK)
        goto fail;
    st = mmm_import_log_reserve(out, jcap ? jcap : raw_bytes);
    if (st != MMM_OK)
        goto fail;

    const int64_t t0_us = s_to_us(cfg->start_s);
    const int64_t t1_us = cfg->end_s >= 0.0 ? s_to_us(cfg->end_s) : INT64_MAX;
    const uint64_t total = stats->frames_container > 0 ? (uint64_t)stats->frames_container
                         : stats->frames_estimate > 0 ? (uint64_t)stats->frames_estimate : 0;
    int decoded_to_end = 1;
    double s0 = 0.0;
    mmm_import_stats_t *ls = &stats->log;
    mmm_img_u8_mut_t dst = {ow, oh, ow * ch, ch, pix};
    for (;;) {
        mmm_av_frame_t f;
        st = mmm_av_next(rd, &f);
        if (st == MMM_E_EOF)
            break;
        if (st != MMM_OK)
            goto fail;
        stats->frames_decoded++;
        stats->last_frame_us = f.t_us;
        if (f.t_us >= t1_us) {
            uint64_t rest = 0;
            decoded_to_end = 0;
            st = mmm_av_drain_packets(rd, &rest);
            if (st != MMM_OK)
                goto fail;
            break;
        }
        int keep = 0;
        if (f.t_us >= t0_us) {
            keep = stats->frames_in_window % cfg->every == 0;
            stats->frames_in_window++;
        }
        if (keep) {
            int64_t utime = base + f.t_us;
            double s, x, y, yaw;
            if (track_open) {
                int in = 0;
                st = mmm_import_track_at(&track, utime, &in, &s, &x, &y, &yaw);
                if (st != MMM_OK)
                    goto fail;
                if (!in) {
                    mmm_logf(log, lu, MMM_LOG_ERROR,
                             "%s: frame %llu (t = %.3f s, utime %lld) lies outside the time "
                             "span of %s (rows from utime %lld); align the clocks with the "
                             "start utime or cut the video with the start/end times", vp,
                             (unsigned long long)f.index, (double)f.t_us / 1e6,
                             (long long)utime, cfg->poses_csv, (long long)csv_first);
                    st = MMM_E_DECODE;
                    goto fail;
                }
                if (ls->frames == 0)
                    s0 = s; /* s counts from the first frame written */
                s -= s0;
            } else {
                s = (double)ls->frames * cfg->spacing_m;
                x = s;
                y = 0.0;
                yaw = 0.0;
            }
            st = mmm_av_convert(rd, &dst);
            if (st != MMM_OK)
                goto fail;
            st = mmm_import_log_pose(out, cfg->channel_pose, utime, s, x, y, yaw);
            if (st != MMM_OK)
                goto fail;
            ls->poses++;
            if (cfg->jpeg_quality) {
                size_t jlen = 0;
                mmm_img_u8_t v = {ow, oh, ow * ch, ch, pix};
                st = mmm_cv_encode_to(&v, ".jpg", cfg->jpeg_quality, jpg, jcap, &jlen);
                if (st != MMM_OK) {
                    mmm_logf(log, lu, MMM_LOG_ERROR, "%s: frame %llu: JPEG encoding failed (%s)",
                             vp, (unsigned long long)f.index, mmm_status_str(st));
                    goto fail;
                }
                st = mmm_import_log_camera(out, cfg->channel_camera, utime, ow, oh, 0,
                                           MMM_PIXFMT_MJPEG, jpg, jlen);
                ls->frames_passthrough++;
                ls->image_bytes += jlen;
            } else {
                st = mmm_import_log_camera(out, cfg->channel_camera, utime, ow, oh, ow * ch,
                                           cfg->gray ? MMM_PIXFMT_GRAY : MMM_PIXFMT_RGB, pix,
                                           raw_bytes);
                ls->frames_raw++;
                ls->image_bytes += raw_bytes;
            }
            if (st != MMM_OK)
                goto fail;
            if (ls->frames == 0)
                ls->first_utime = utime;
            ls->frames++;
            ls->last_utime = utime;
            ls->route_m = s;
        }
        if (cfg->progress &&
            cfg->progress(cfg->progress_user, f.index + 1, total > f.index ? total : f.index + 1)) {
            mmm_logf(log, lu, MMM_LOG_ERROR, "interrupted after %llu frames",
                     (unsigned long long)(f.index + 1));
            st = MMM_E_IO;
            goto fail;
        }
    }
    const mmm_av_counts_t *c = mmm_av_counts(rd);
    stats->packets = c->packets;
    st = check_complete(cfg, &info, c, decoded_to_end, stats);
    if (st != MMM_OK)
        goto fail;
    if (ls->frames == 0) {
        mmm_logf(log, lu, MMM_LOG_ERROR,
                 "%s: no frame in the window (%llu frames decoded, the last at %.3f s)", vp,
                 (unsigned long long)stats->frames_decoded, (double)stats->last_frame_us / 1e6);
        st = MMM_E_DECODE;
        goto fail;
    }
    st = mmm_import_log_finish(out, &ls->log_bytes);
fail:
    if (rd) {
        stats->packets = mmm_av_counts(rd)->packets;
        stats->frames_ts_guessed = mmm_av_counts(rd)->ts_guessed;
    }
    mmm_import_log_close(out);
    if (track_open)
        mmm_import_track_close(&track);
    free(jpg);
    free(pix);
    mmm_av_close(rd);
    return st;
}
