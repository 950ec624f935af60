/* mmm_av.c - the FFmpeg shim (see mmm_av.h). C over libavformat, libavcodec, libswscale and
 * libavutil (Debian 12: FFmpeg 5.1). */
#include "mmm_av.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/avutil.h>
#include <libavutil/display.h>
#include <libavutil/imgutils.h>
#include <libavutil/opt.h>
#include <libavutil/parseutils.h>
#include <libswscale/swscale.h>

/** Microseconds per second, and FFmpeg's microsecond time base. */
#define AV_US 1000000LL
static const AVRational k_us = {1, 1000000};

struct mmm_av_reader {
    AVFormatContext *fmt;
    AVCodecContext *dec;
    AVPacket *pkt;
    AVFrame *frm;
    struct SwsContext *sws;
    char *path;            /* copied, for messages */
    mmm_log_fn log;
    void *log_user;
    int vidx;              /* video stream index */
    AVRational tb;         /* its time base */
    int64_t ref_ts;        /* stream start (or first packet) ts, for times before frame 0 */
    int64_t first_ts;      /* ts of frame 0 */
    int64_t last_ts;       /* ts of the last frame */
    int have_first;
    int have_frame;        /* frm holds the frame mmm_av_next returned last */
    int pkt_pending;       /* pkt holds a packet the decoder did not take yet */
    int demux_eof;         /* av_read_frame reported the end; flush sent */
    int dec_eof;           /* decoder fully drained */
    uint32_t w0, h0;       /* size of frame 0 */
    uint32_t out_w, out_h; /* output size, 0 = not set */
    mmm_av_pix_t pix;
    mmm_av_counts_t c;
};

static void errstr(int err, char *buf, size_t n)
{
    if (av_strerror(err, buf, n) < 0)
        snprintf(buf, n, "error %d", err);
}

void mmm_av_backend_verbosity(int level)
{
    av_log_set_level(level <= 0 ? AV_LOG_QUIET : level == 1 ? AV_LOG_ERROR : AV_LOG_WARNING);
}

/* ts (stream units) -> us relative to frame 0 (or to the stream start before frame 0). */
static int64_t rel_us(const mmm_av_reader_t *r, int64_t ts)
{
    if (ts == AV_NOPTS_VALUE)
        return -1;
    int64_t ref = r->have_first ? r->first_ts : r->ref_ts;
    if (ref == AV_NOPTS_VALUE)
        ref = 0;
    int64_t d;
    if (__builtin_sub_overflow(ts, ref, &d) || d <= INT64_MIN / 2 || d >= INT64_MAX / 2)
        return -1; /* implausible: treated as unknown */
    return av_rescale_q(d, r->tb, k_us);
}

static const char *time_str(int64_t us, char *buf, size_t n)
{
    if (us == -1)
        snprintf(buf, n, "t unknown");
    else
        snprintf(buf, n, "t = %.3f s", (double)us / 1e6);
    return buf;
}

/* Count the frames the container states: the stream's count, else an MKV statistics tag. */
static int64_t header_frames(const AVStream *st)
{
    if (st->nb_frames > 0)
        return st->nb_frames;
    const AVDictionaryEntry *e = av_dict_get(st->metadata, "NUMBER_OF_FRAMES", NULL,
                                             AV_DICT_IGNORE_SUFFIX);
    if (e && e->value) {
        char *end = NULL;
        long long v = strtoll(e->value, &end, 10);
        if (end && !*end && v > 0)
            return v;
    }
    return 0;
}

static void fill_info(const mmm_av_reader_t *r, mmm_av_info_t *info)
{
    memset(info, 0, sizeof *info);
    const AVStream *st = r->fmt->streams[r->vidx];
    info->width_px = (uint32_t)(st->codecpar->width > 0 ? st->codecpar->width : 0);
    info->height_px = (uint32_t)(st->codecpar->height > 0 ? st->codecpar->height : 0);
    info->frames_header = header_frames(st);
    info->duration_us = -1;
    /* a duration guessed from the bit rate (raw elementary streams) is no evidence */
    int guessed = r->fmt->duration_estimation_method == AVFMT_DURATION_FROM_BITRATE;
    if (guessed)
        ;
    else if (st->duration != AV_NOPTS_VALUE && st->duration > 0)
        info->duration_us = av_rescale_q(st->duration, st->time_base, k_us);
    else if (r->fmt->duration != AV_NOPTS_VALUE && r->fmt->duration > 0)
        info->duration_us = av_rescale_q(r->fmt->duration, AV_TIME_BASE_Q, k_us);
    if (st->avg_frame_rate.num > 0 && st->avg_frame_rate.den > 0)
        info->avg_fps = av_q2d(st->avg_frame_rate);
    size_t sd_size = 0;
    const uint8_t *sd = av_stream_get_side_data(st, AV_PKT_DATA_DISPLAYMATRIX, &sd_size);
    if (sd && sd_size >= 9 * sizeof(int32_t)) {
        double deg = av_display_rotation_get((const int32_t *)(const void *)sd);
        if (deg == deg) { /* not NaN */
            long q = lround(deg / 90.0);
            info->rotation_deg = (int)(((q % 4) + 4) % 4) * 90;
        }
    }
    const AVDictionaryEntry *ct = av_dict_get(r->fmt->metadata, "creation_time", NULL, 0);
    if (!ct)
        ct = av_dict_get(st->metadata, "creation_time", NULL, 0);
    int64_t us = 0;
    if (ct && ct->value && av_parse_time(&us, ct->value, 0) == 0 && us > 0)
        info->creation_utime = us;
    info->streams = r->fmt->nb_streams;
    info->stream_index = (uint32_t)r->vidx;
    for (unsigned i = 0; i < r->fmt->nb_streams; i++) {
        if ((int)i == r->vidx)
            continue;
        switch (r->fmt->streams[i]->codecpar->codec_type) {
        case AVMEDIA_TYPE_AUDIO: info->other_audio++; break;
        case AVMEDIA_TYPE_SUBTITLE: info->other_subtitle++; break;
        case AVMEDIA_TYPE_VIDEO: info->other_video++; break;
        default: info->other_data++; break;
        }
    }
    snprintf(info->container, sizeof info->container, "%s", r->fmt->iformat->name);
    snprintf(info->codec, sizeof info->codec, "%s", avcodec_get_name(st->codecpar->codec_id));
}

mmm_status_t mmm_av_open(const char *path, int strict, mmm_log_fn log, void *log_user,
                         mmm_av_reader_t **out, mmm_av_info_t *info)
{
    if (!path || !out || !info)
        return MMM_E_INVAL;
    *out = NULL;
    char eb[128];
    mmm_av_reader_t *r = calloc(1, sizeof *r);
    if (!r)
        return MMM_E_NOMEM;
    r->log = log;
    r->log_user = log_user;
    r->vidx = -1;
    r->first_ts = AV_NOPTS_VALUE;
    r->last_ts = AV_NOPTS_VALUE;
    r->c.last_t_us = -1;
    r->c.last_pkt_t_us = -1;
    mmm_status_t st = MMM_E_NOMEM;
    size_t pl = strlen(path) + 1;
    r->path = malloc(pl);
    if (!r->path)
        goto fail;
    memcpy(r->path, path, pl);
    int ret = avformat_open_input(&r->fmt, path, NULL, NULL);
    if (ret < 0) {
        errstr(ret, eb, sizeof eb);
        mmm_logf(log, log_user, MMM_LOG_ERROR, "%s: cannot open as a media file (%s)", path, eb);
        st = MMM_E_IO;
        goto fail;
    }
    ret = avformat_find_stream_info(r->fmt, NULL);
    if (ret < 0) {
        errstr(ret, eb, sizeof eb);
        mmm_logf(log, log_user, MMM_LOG_ERROR, "%s: cannot read the stream information (%s)",
                 path, eb);
        st = MMM_E_DECODE;
        goto fail;
    }
    const AVCodec *codec = NULL;
    ret = av_find_best_stream(r->fmt, AVMEDIA_TYPE_VIDEO, -1, -1, &codec, 0);
    if (ret < 0 || !codec) {
        mmm_logf(log, log_user, MMM_LOG_ERROR, "%s: %s", path,
                 ret == AVERROR_DECODER_NOT_FOUND ? "no decoder for its video stream"
                                                  : "no video stream");
        st = MMM_E_DECODE;
        goto fail;
    }
    r->vidx = ret;
    AVStream *vs = r->fmt->streams[r->vidx];
    if (vs->disposition & AV_DISPOSITION_ATTACHED_PIC) {
        mmm_logf(log, log_user, MMM_LOG_ERROR, "%s: the only video stream is a cover picture",
                 path);
        st = MMM_E_DECODE;
        goto fail;
    }
    /* The demuxer drops every other stream's packets: audio, data (GoPro telemetry,
     * timecode), subtitles never reach us. */
    for (unsigned i = 0; i < r->fmt->nb_streams; i++)
        if ((int)i != r->vidx)
            r->fmt->streams[i]->discard = AVDISCARD_ALL;
    r->tb = vs->time_base;
    if (r->tb.num <= 0 || r->tb.den <= 0) {
        mmm_logf(log, log_user, MMM_LOG_ERROR, "%s: video stream without a time base", path);
        st = MMM_E_DECODE;
        goto fail;
    }
    r->ref_ts = vs->start_time;
    r->dec = avcodec_alloc_context3(codec);
    r->pkt = av_packet_alloc();
    r->frm = av_frame_alloc();
    if (!r->dec || !r->pkt || !r->frm)
        goto fail;
    ret = avcodec_parameters_to_context(r->dec, vs->codecpar);
    if (ret >= 0) {
        r->dec->pkt_timebase = r->tb;
        r->dec->thread_count = 1; /* errors are reported at the packet that caused them */
        if (strict)
            r->dec->err_recognition |= AV_EF_EXPLODE | AV_EF_CRCCHECK;
        ret = avcodec_open2(r->dec, codec, NULL);
    }
    if (ret < 0) {
        errstr(ret, eb, sizeof eb);
        mmm_logf(log, log_user, MMM_LOG_ERROR, "%s: cannot open the %s decoder (%s)", path,
                 codec->name, eb);
        st = MMM_E_DECODE;
        goto fail;
    }
    fill_info(r, info);
    if (info->width_px == 0 || info->height_px == 0) {
        mmm_logf(log, log_user, MMM_LOG_ERROR, "%s: video stream without a frame size", path);
        st = MMM_E_DECODE;
        goto fail;
    }
    *out = r;
    return MMM_OK;
fail:
    mmm_av_close(r);
    return st;
}

mmm_status_t mmm_av_set_output(mmm_av_reader_t *r, uint32_t width_px, uint32_t height_px,
                               mmm_av_pix_t pix)
{
    if (!r || width_px == 0 || height_px == 0 || width_px > 16384 || height_px > 16384 ||
        (pix != MMM_AV_PIX_GRAY && pix != MMM_AV_PIX_RGB && pix != MMM_AV_PIX_BGR))
        return MMM_E_INVAL;
    r->out_w = width_px;
    r->out_h = height_px;
    r->pix = pix;
    return MMM_OK;
}

/* Next packet of the video stream into r->pkt. 0 = got one, 1 = end of file, <0 = error. */
static int read_video_packet(mmm_av_reader_t *r)
{
    for (;;) {
        int ret = av_read_frame(r->fmt, r->pkt);
        if (ret == AVERROR_EOF)
            return (r->fmt->pb && r->fmt->pb->error < 0) ? r->fmt->pb->error : 1;
        if (ret < 0)
            return ret;
        if (r->pkt->stream_index != r->vidx) {
            av_packet_unref(r->pkt);
            continue;
        }
        r->c.packets++;
        if (r->pkt->size == 0)
            r->c.packets_empty++;
        if (r->pkt->flags & AV_PKT_FLAG_DISCARD)
            r->c.packets_discard++;
        int64_t ts = r->pkt->pts != AV_NOPTS_VALUE ? r->pkt->pts : r->pkt->dts;
        if (r->ref_ts == AV_NOPTS_VALUE && ts != AV_NOPTS_VALUE)
            r->ref_ts = ts;
        if (ts != AV_NOPTS_VALUE)
            r->c.last_pkt_t_us = rel_us(r, ts);
        return 0;
    }
}

static int av_pix(mmm_av_pix_t p)
{
    return p == MMM_AV_PIX_GRAY ? AV_PIX_FMT_GRAY8
         : p == MMM_AV_PIX_RGB ? AV_PIX_FMT_RGB24 : AV_PIX_FMT_BGR24;
}

static mmm_status_t convert(mmm_av_reader_t *r, const AVFrame *f, mmm_img_u8_mut_t *dst)
{
    uint32_t ch = r->pix == MMM_AV_PIX_GRAY ? 1 : 3;
    if (!r->out_w || dst->width != r->out_w || dst->height != r->out_h || dst->channels != ch ||
        dst->stride < dst->width * ch || !dst->data)
        return MMM_E_INVAL;
    int flags = (r->out_w < (uint32_t)f->width) ? SWS_AREA : SWS_BILINEAR;
    flags |= SWS_ACCURATE_RND | SWS_FULL_CHR_H_INT;
    struct SwsContext *s = sws_getCachedContext(r->sws, f->width, f->height, f->format,
                                                (int)r->out_w, (int)r->out_h, av_pix(r->pix),
                                                flags, NULL, NULL, NULL);
    if (!s) {
        mmm_logf(r->log, r->log_user, MMM_LOG_ERROR,
                 "%s: no conversion from pixel format %s", r->path,
                 av_get_pix_fmt_name(f->format) ? av_get_pix_fmt_name(f->format) : "?");
        return MMM_E_DECODE;
    }
    r->sws = s;
    /* YUV -> RGB with the stream's matrix (BT.709 for HD, 601 otherwise) and range. */
    int cs = f->colorspace == AVCOL_SPC_BT709 ? SWS_CS_ITU709
           : f->colorspace == AVCOL_SPC_BT2020_NCL ? SWS_CS_BT2020 : SWS_CS_DEFAULT;
    int src_full = f->color_range == AVCOL_RANGE_JPEG || f->format == AV_PIX_FMT_YUVJ420P ||
                   f->format == AV_PIX_FMT_YUVJ422P || f->format == AV_PIX_FMT_YUVJ444P;
    (void)sws_setColorspaceDetails(s, sws_getCoefficients(cs), src_full,
                                   sws_getCoefficients(SWS_CS_DEFAULT), 1, 0, 1 << 16, 1 << 16);
    uint8_t *dd[4] = {dst->data, NULL, NULL, NULL};
    int dl[4] = {(int)dst->stride, 0, 0, 0};
    int h = sws_scale(s, (const uint8_t *const *)f->data, f->linesize, 0, f->height, dd, dl);
    if (h != (int)r->out_h) {
        mmm_logf(r->log, r->log_user, MMM_LOG_ERROR, "%s: pixel conversion failed", r->path);
        return MMM_E_DECODE;
    }
    return MMM_OK;
}

/* A frame came out of the decoder: check its time and size, fill f; keep it. */
static mmm_status_t take_frame(mmm_av_reader_t *r, mmm_av_frame_t *f)
{
    AVFrame *fr = r->frm;
    char tb[48];
    int64_t ts = fr->best_effort_timestamp;
    if (ts == AV_NOPTS_VALUE)
        ts = fr->pts;
    uint64_t n = r->c.frames;
    if (ts == AV_NOPTS_VALUE) {
        /* no timestamp (the last frame of a raw stream): one frame after the previous */
        int64_t d = fr->pkt_duration;
        AVRational fr_rate = r->fmt->streams[r->vidx]->avg_frame_rate;
        if (d <= 0 && fr_rate.num > 0 && fr_rate.den > 0)
            d = av_rescale_q(1, av_inv_q(fr_rate), r->tb);
        if (d <= 0 || !r->have_first) {
            if (r->have_first || d <= 0) {
                mmm_logf(r->log, r->log_user, MMM_LOG_ERROR,
                         "%s: frame %llu (after %s) has no timestamp and the stream no frame "
                         "rate", r->path, (unsigned long long)n,
                         time_str(r->c.last_t_us, tb, sizeof tb));
                return MMM_E_DECODE;
            }
        }
        if (!r->have_first)
            ts = 0;
        else if (__builtin_add_overflow(r->last_ts, d, &ts)) {
            mmm_logf(r->log, r->log_user, MMM_LOG_ERROR, "%s: frame %llu: timestamp overflow",
                     r->path, (unsigned long long)n);
            return MMM_E_DECODE;
        }
        if (r->c.ts_guessed++ == 0)
            mmm_logf(r->log, r->log_user, MMM_LOG_WARN,
                     "%s: frame %llu has no timestamp; taken one frame interval after the "
                     "previous (further ones counted)", r->path, (unsigned long long)n);
    }
    if (!r->have_first) {
        r->first_ts = ts;
        r->have_first = 1;
        r->w0 = (uint32_t)fr->width;
        r->h0 = (uint32_t)fr->height;
    } else if (ts <= r->last_ts || rel_us(r, ts) <= r->c.last_t_us) {
        /* (also when two ticks of a sub-microsecond time base round to the same us) */
        mmm_logf(r->log, r->log_user, MMM_LOG_ERROR,
                 "%s: frame %llu: timestamp %s is not after the previous frame's (%.6f s)",
                 r->path, (unsigned long long)n, time_str(rel_us(r, ts), tb, sizeof tb),
                 (double)r->c.last_t_us / 1e6);
        return MMM_E_DECODE;
    }
    if ((uint32_t)fr->width != r->w0 || (uint32_t)fr->height != r->h0) {
        mmm_logf(r->log, r->log_user, MMM_LOG_ERROR,
                 "%s: frame %llu (%s) changes size from %ux%u to %dx%d", r->path,
                 (unsigned long long)n, time_str(rel_us(r, ts), tb, sizeof tb), r->w0, r->h0,
                 fr->width, fr->height);
        return MMM_E_DECODE;
    }
    if (rel_us(r, ts) < 0) {
        mmm_logf(r->log, r->log_user, MMM_LOG_ERROR,
                 "%s: frame %llu: implausible timestamp %lld (time base %d/%d)", r->path,
                 (unsigned long long)n, (long long)ts, r->tb.num, r->tb.den);
        return MMM_E_DECODE;
    }
    r->last_ts = ts;
    f->index = n;
    f->t_us = rel_us(r, ts);
    f->pkt_pos = fr->pkt_pos;
    f->pkt_size = fr->pkt_size;
    f->keyframe = fr->key_frame ? 1 : 0;
    r->c.frames++;
    r->c.last_t_us = f->t_us;
    r->have_frame = 1;
    return MMM_OK;
}

mmm_status_t mmm_av_convert(mmm_av_reader_t *r, mmm_img_u8_mut_t *dst)
{
    if (!r || !dst || !r->have_frame)
        return MMM_E_INVAL;
    return convert(r, r->frm, dst);
}

mmm_status_t mmm_av_next(mmm_av_reader_t *r, mmm_av_frame_t *f)
{
    if (!r || !f)
        return MMM_E_INVAL;
    if (r->have_frame) {
        av_frame_unref(r->frm);
        r->have_frame = 0;
    }
    char eb[128], tb[48];
    for (;;) {
        if (r->dec_eof)
            return MMM_E_EOF;
        int ret = avcodec_receive_frame(r->dec, r->frm);
        if (ret == 0)
            return take_frame(r, f);
        if (ret == AVERROR_EOF) {
            r->dec_eof = 1;
            return MMM_E_EOF;
        }
        if (ret != AVERROR(EAGAIN)) {
            errstr(ret, eb, sizeof eb);
            mmm_logf(r->log, r->log_user, MMM_LOG_ERROR,
                     "%s: decoding stopped at frame %llu (after %s): %s", r->path,
                     (unsigned long long)r->c.frames, time_str(r->c.last_t_us, tb, sizeof tb),
                     eb);
            return MMM_E_DECODE;
        }
        if (!r->pkt_pending) {
            if (r->demux_eof)
                return MMM_E_DECODE; /* decoder wants input after the flush: cannot happen */
            ret = read_video_packet(r);
            if (ret < 0) {
                errstr(ret, eb, sizeof eb);
                mmm_logf(r->log, r->log_user, MMM_LOG_ERROR,
                         "%s: reading stopped after frame %llu (%s; %llu video packets read): "
                         "%s", r->path, (unsigned long long)r->c.frames,
                         time_str(r->c.last_pkt_t_us, tb, sizeof tb),
                         (unsigned long long)r->c.packets, eb);
                return MMM_E_IO;
            }
            if (ret == 1) {
                r->demux_eof = 1;
                ret = avcodec_send_packet(r->dec, NULL);
                if (ret < 0 && ret != AVERROR_EOF) {
                    errstr(ret, eb, sizeof eb);
                    mmm_logf(r->log, r->log_user, MMM_LOG_ERROR, "%s: decoder flush: %s",
                             r->path, eb);
                    return MMM_E_DECODE;
                }
                continue;
            }
            r->pkt_pending = 1;
        }
        int64_t pts = r->pkt->pts != AV_NOPTS_VALUE ? r->pkt->pts : r->pkt->dts;
        ret = avcodec_send_packet(r->dec, r->pkt);
        if (ret == AVERROR(EAGAIN))
            continue; /* frames first; the packet stays pending */
        r->pkt_pending = 0;
        int64_t pos = r->pkt->pos;
        av_packet_unref(r->pkt);
        if (ret < 0) {
            errstr(ret, eb, sizeof eb);
            mmm_logf(r->log, r->log_user, MMM_LOG_ERROR,
                     "%s: decoding stopped at frame %llu (%s, packet %llu at byte %lld): the "
                     "decoder rejects the packet (%s)", r->path,
                     (unsigned long long)r->c.frames, time_str(rel_us(r, pts), tb, sizeof tb),
                     (unsigned long long)r->c.packets - 1, (long long)pos, eb);
            return MMM_E_DECODE;
        }
    }
}

mmm_status_t mmm_av_drain_packets(mmm_av_reader_t *r, uint64_t *packets)
{
    if (!r || !packets)
        return MMM_E_INVAL;
    *packets = 0;
    if (r->have_frame) {
        av_frame_unref(r->frm);
        r->have_frame = 0;
    }
    if (r->pkt_pending) {
        av_packet_unref(r->pkt);
        r->pkt_pending = 0;
    }
    if (r->demux_eof)
        return MMM_OK;
    for (;;) {
        int ret = read_video_packet(r);
        if (ret == 1) {
            r->demux_eof = 1;
            r->dec_eof = 1;
            return MMM_OK;
        }
        if (ret < 0) {
            char eb[128], tb[48];
            errstr(ret, eb, sizeof eb);
            mmm_logf(r->log, r->log_user, MMM_LOG_ERROR,
                     "%s: reading stopped at video packet %llu (%s): %s", r->path,
                     (unsigned long long)r->c.packets,
                     time_str(r->c.last_pkt_t_us, tb, sizeof tb), eb);
            return MMM_E_IO;
        }
        av_packet_unref(r->pkt);
        (*packets)++;
    }
}

const mmm_av_counts_t *mmm_av_counts(const mmm_av_reader_t *r)
{
    return r ? &r->c : NULL;
}

void mmm_av_close(mmm_av_reader_t *r)
{
    if (!r)
        return;
    sws_freeContext(r->sws);
    av_frame_free(&r->frm);
    av_packet_free(&r->pkt);
    avcodec_free_context(&r->dec);
    avformat_close_input(&r->fmt);
    free(r->path);
    free(r);
}

/* ---- writer ------------------------------------------------------------------------- */

struct mmm_av_writer {
    AVFormatContext *fmt;
    AVCodecContext *enc, *aenc;
    AVStream *vst, *ast, *dst;
    AVFrame *frm, *afrm;
    AVPacket *pkt;
    struct SwsContext *sws;
    mmm_log_fn log;
    void *log_user;
    int64_t apts;         /* audio samples written */
    int64_t data_n;       /* data packets written */
    int64_t data_last_us; /* time of the last data packet */
    int header;           /* header written */
    int io_open;
    int is_mov;
    char path[512];
};

static mmm_status_t wr_fail(mmm_av_writer_t *w, const char *what, int err)
{
    char eb[128];
    errstr(err, eb, sizeof eb);
    mmm_logf(w->log, w->log_user, MMM_LOG_ERROR, "%s: %s (%s)", w->path, what, eb);
    return MMM_E_DECODE;
}

/* Drain encoder c of stream s into the muxer. */
static mmm_status_t wr_drain(mmm_av_writer_t *w, AVCodecContext *c, AVStream *s)
{
    for (;;) {
        int ret = avcodec_receive_packet(c, w->pkt);
        if (ret == AVERROR(EAGAIN) || ret == AVERROR_EOF)
            return MMM_OK;
        if (ret < 0)
            return wr_fail(w, "encoder failed", ret);
        av_packet_rescale_ts(w->pkt, c->time_base, s->time_base);
        w->pkt->stream_index = s->index;
        ret = av_interleaved_write_frame(w->fmt, w->pkt);
        if (ret < 0) {
            wr_fail(w, "write failed", ret);
            return MMM_E_IO;
        }
    }
}

static int pick_pix(const AVCodec *c, int rgb)
{
    if (!strcmp(c->name, "mjpeg"))
        return AV_PIX_FMT_YUVJ420P; /* full range, which the scaler then writes */
    static const int rgbs[] = {AV_PIX_FMT_GBRP, AV_PIX_FMT_BGR0, AV_PIX_FMT_0RGB32,
                               AV_PIX_FMT_RGB24, AV_PIX_FMT_NONE};
    static const int yuvs[] = {AV_PIX_FMT_YUV420P, AV_PIX_FMT_YUVJ420P, AV_PIX_FMT_NONE};
    if (!c->pix_fmts)
        return AV_PIX_FMT_YUV420P;
    const int *pref = rgb ? rgbs : yuvs;
    for (int k = 0; pref[k] != AV_PIX_FMT_NONE; k++)
        for (int i = 0; c->pix_fmts[i] != AV_PIX_FMT_NONE; i++)
            if ((int)c->pix_fmts[i] == pref[k])
                return pref[k];
    return c->pix_fmts[0];
}

static mmm_status_t wr_open_audio(mmm_av_writer_t *w)
{
    const AVCodec *ac = avcodec_find_encoder_by_name(w->is_mov ? "aac" : "mp2");
    if (!ac)
        return wr_fail(w, "no audio encoder", AVERROR_ENCODER_NOT_FOUND);
    w->aenc = avcodec_alloc_context3(ac);
    w->afrm = av_frame_alloc();
    if (!w->aenc || !w->afrm)
        return MMM_E_NOMEM;
    w->aenc->sample_rate = 48000;
    w->aenc->sample_fmt = ac->sample_fmts ? ac->sample_fmts[0] : AV_SAMPLE_FMT_S16;
    w->aenc->bit_rate = 64000;
    av_channel_layout_default(&w->aenc->ch_layout, 1);
    w->aenc->time_base = (AVRational){1, 48000};
    if (w->fmt->oformat->flags & AVFMT_GLOBALHEADER)
        w->aenc->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
    int ret = avcodec_open2(w->aenc, ac, NULL);
    if (ret < 0)
        return wr_fail(w, "cannot open the audio encoder", ret);
    w->ast = avformat_new_stream(w->fmt, NULL);
    if (!w->ast)
        return MMM_E_NOMEM;
    w->ast->time_base = w->aenc->time_base;
    ret = avcodec_parameters_from_context(w->ast->codecpar, w->aenc);
    if (ret < 0)
        return wr_fail(w, "audio parameters", ret);
    w->afrm->format = w->aenc->sample_fmt;
    w->afrm->nb_samples = w->aenc->frame_size > 0 ? w->aenc->frame_size : 1024;
    w->afrm->sample_rate = 48000;
    ret = av_channel_layout_copy(&w->afrm->ch_layout, &w->aenc->ch_layout);
    if (ret >= 0)
        ret = av_frame_get_buffer(w->afrm, 0);
    if (ret < 0)
        return wr_fail(w, "audio frame", ret);
    return MMM_OK;
}

mmm_status_t mmm_av_writer_open(const mmm_av_writer_config_t *cfg, mmm_log_fn log,
                                void *log_user, mmm_av_writer_t **out)
{
    if (!cfg || !cfg->path || !cfg->codec || !out || cfg->width_px == 0 ||
        cfg->height_px == 0 || cfg->tb_num <= 0 || cfg->tb_den <= 0 || cfg->fps <= 0)
        return MMM_E_INVAL;
    *out = NULL;
    mmm_av_writer_t *w = calloc(1, sizeof *w);
    if (!w)
        return MMM_E_NOMEM;
    w->log = log;
    w->log_user = log_user;
    snprintf(w->path, sizeof w->path, "%s", cfg->path);
    mmm_status_t st = MMM_E_NOMEM;
    int ret = avformat_alloc_output_context2(&w->fmt, NULL, cfg->container, cfg->path);
    if (ret < 0 || !w->fmt) {
        st = wr_fail(w, "no muxer for this container", ret < 0 ? ret : AVERROR_MUXER_NOT_FOUND);
        goto fail;
    }
    const char *mn = w->fmt->oformat->name;
    w->is_mov = !strcmp(mn, "mp4") || !strcmp(mn, "mov");
    const AVCodec *vc = avcodec_find_encoder_by_name(cfg->codec);
    if (!vc) {
        st = wr_fail(w, "no such video encoder", AVERROR_ENCODER_NOT_FOUND);
        goto fail;
    }
    w->enc = avcodec_alloc_context3(vc);
    w->frm = av_frame_alloc();
    w->pkt = av_packet_alloc();
    if (!w->enc || !w->frm || !w->pkt)
        goto fail;
    w->enc->width = (int)cfg->width_px;
    w->enc->height = (int)cfg->height_px;
    w->enc->time_base = (AVRational){cfg->tb_num, cfg->tb_den};
    w->enc->framerate = (AVRational){cfg->fps, 1};
    w->enc->pix_fmt = pick_pix(vc, cfg->rgb);
    if (w->enc->pix_fmt == AV_PIX_FMT_YUVJ420P || !strcmp(vc->name, "mjpeg"))
        w->enc->color_range = AVCOL_RANGE_JPEG;
    if (cfg->gop > 0)
        w->enc->gop_size = cfg->gop;
    if (cfg->bit_rate > 0)
        w->enc->bit_rate = cfg->bit_rate;
    else if (!strcmp(vc->name, "mpeg4") || !strcmp(vc->name, "mjpeg")) {
        w->enc->flags |= AV_CODEC_FLAG_QSCALE; /* constant quality */
        w->enc->global_quality = FF_QP2LAMBDA * 3;
    }
    if (!strcmp(vc->name, "libx264")) {
        (void)av_opt_set(w->enc->priv_data, "preset", "veryfast", 0);
        (void)av_opt_set(w->enc->priv_data, "crf", "20", 0);
    }
    if (!strcmp(vc->name, "ffv1")) {
        (void)av_opt_set(w->enc->priv_data, "slicecrc", "1", 0);
        w->enc->level = 3;
    }
    if (w->fmt->oformat->flags & AVFMT_GLOBALHEADER)
        w->enc->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
    w->enc->thread_count = 1;
    ret = avcodec_open2(w->enc, vc, NULL);
    if (ret < 0) {
        st = wr_fail(w, "cannot open the video encoder", ret);
        goto fail;
    }
    w->vst = avformat_new_stream(w->fmt, NULL);
    if (!w->vst)
        goto fail;
    w->vst->time_base = w->enc->time_base;
    w->vst->avg_frame_rate = w->enc->framerate;
    ret = avcodec_parameters_from_context(w->vst->codecpar, w->enc);
    if (ret < 0) {
        st = wr_fail(w, "video parameters", ret);
        goto fail;
    }
    w->frm->format = w->enc->pix_fmt;
    w->frm->width = w->enc->width;
    w->frm->height = w->enc->height;
    ret = av_frame_get_buffer(w->frm, 0);
    if (ret < 0) {
        st = wr_fail(w, "video frame", ret);
        goto fail;
    }
    w->sws = sws_getContext(w->enc->width, w->enc->height, AV_PIX_FMT_RGB24, w->enc->width,
                            w->enc->height, w->enc->pix_fmt,
                            SWS_BILINEAR | SWS_ACCURATE_RND | SWS_FULL_CHR_H_INT, NULL, NULL,
                            NULL);
    if (!w->sws)
        goto fail;
    if (cfg->extra_audio) {
        st = wr_open_audio(w);
        if (st != MMM_OK)
            goto fail;
    }
    if (cfg->extra_data) {
        if (!strcmp(mn, "avi")) {
            mmm_logf(log, log_user, MMM_LOG_ERROR, "%s: AVI cannot hold a data stream",
                     cfg->path);
            st = MMM_E_INVAL;
            goto fail;
        }
        w->dst = avformat_new_stream(w->fmt, NULL);
        if (!w->dst)
            goto fail;
        w->dst->time_base = (AVRational){1, 1000};
        if (w->is_mov) {
            w->dst->codecpar->codec_type = AVMEDIA_TYPE_DATA;
            w->dst->codecpar->codec_id = AV_CODEC_ID_BIN_DATA;
            w->dst->codecpar->codec_tag = MKTAG('g', 'p', 'm', 'd');
        } else {
            w->dst->codecpar->codec_type = AVMEDIA_TYPE_SUBTITLE;
            w->dst->codecpar->codec_id = AV_CODEC_ID_SUBRIP;
        }
    }
    if (!(w->fmt->oformat->flags & AVFMT_NOFILE)) {
        ret = avio_open(&w->fmt->pb, cfg->path, AVIO_FLAG_WRITE);
        if (ret < 0) {
            wr_fail(w, "cannot create the file", ret);
            st = MMM_E_IO;
            goto fail;
        }
        w->io_open = 1;
    }
    if (cfg->creation_time)
        av_dict_set(&w->fmt->metadata, "creation_time", cfg->creation_time, 0);
    AVDictionary *opts = NULL;
    if (cfg->faststart && w->is_mov)
        av_dict_set(&opts, "movflags", "+faststart", 0);
    ret = avformat_write_header(w->fmt, &opts);
    av_dict_free(&opts);
    if (ret < 0) {
        st = wr_fail(w, "cannot write the header", ret);
        goto fail;
    }
    w->header = 1;
    *out = w;
    return MMM_OK;
fail:;
    mmm_status_t ignored = mmm_av_writer_close(w, 0); /* releases only */
    (void)ignored;
    return st;
}

mmm_status_t mmm_av_writer_frame(mmm_av_writer_t *w, const mmm_img_u8_t *rgb, int64_t pts)
{
    if (!w || !rgb || !rgb->data || rgb->channels != 3 || rgb->width != (uint32_t)w->enc->width ||
        rgb->height != (uint32_t)w->enc->height || rgb->stride < rgb->width * 3)
        return MMM_E_INVAL;
    int ret = av_frame_make_writable(w->frm);
    if (ret < 0)
        return wr_fail(w, "video frame", ret);
    const uint8_t *sd[4] = {rgb->data, NULL, NULL, NULL};
    int sl[4] = {(int)rgb->stride, 0, 0, 0};
    sws_scale(w->sws, sd, sl, 0, (int)rgb->height, w->frm->data, w->frm->linesize);
    w->frm->pts = pts;
    ret = avcodec_send_frame(w->enc, w->frm);
    if (ret < 0)
        return wr_fail(w, "encoder refuses the frame", ret);
    return wr_drain(w, w->enc, w->vst);
}

mmm_status_t mmm_av_writer_extra(mmm_av_writer_t *w, int64_t t_us)
{
    if (!w || (!w->aenc && !w->dst))
        return MMM_E_INVAL;
    if (w->aenc) {
        int64_t want = av_rescale(t_us, 48000, AV_US);
        while (w->apts <= want) {
            int ret = av_frame_make_writable(w->afrm);
            if (ret < 0)
                return wr_fail(w, "audio frame", ret);
            /* a quiet 440 Hz square wave: any samples do */
            int n = w->afrm->nb_samples;
            for (int i = 0; i < n; i++) {
                int hi = ((w->apts + i) / 55) % 2;
                if (w->afrm->format == AV_SAMPLE_FMT_FLTP || w->afrm->format == AV_SAMPLE_FMT_FLT)
                    ((float *)(void *)w->afrm->data[0])[i] = hi ? 0.05f : -0.05f;
                else
                    ((int16_t *)(void *)w->afrm->data[0])[i] = (int16_t)(hi ? 1600 : -1600);
            }
            w->afrm->pts = w->apts;
            w->apts += n;
            ret = avcodec_send_frame(w->aenc, w->afrm);
            if (ret < 0)
                return wr_fail(w, "audio encoder refuses the frame", ret);
            mmm_status_t st = wr_drain(w, w->aenc, w->ast);
            if (st != MMM_OK)
                return st;
        }
    }
    if (w->dst) {
        char text[64];
        int n = snprintf(text, sizeof text, "mmm data %lld", (long long)w->data_n);
        int ret = av_new_packet(w->pkt, n);
        if (ret < 0)
            return wr_fail(w, "data packet", ret);
        memcpy(w->pkt->data, text, (size_t)n);
        int64_t t_ms = t_us / 1000;
        w->pkt->pts = w->pkt->dts = t_ms;
        w->pkt->duration = 1;
        w->pkt->stream_index = w->dst->index;
        av_packet_rescale_ts(w->pkt, (AVRational){1, 1000}, w->dst->time_base);
        ret = av_interleaved_write_frame(w->fmt, w->pkt);
        if (ret < 0) {
            wr_fail(w, "write failed", ret);
            return MMM_E_IO;
        }
        w->data_n++;
        w->data_last_us = t_us;
    }
    return MMM_OK;
}

mmm_status_t mmm_av_writer_close(mmm_av_writer_t *w, int finish)
{
    if (!w)
        return MMM_OK;
    mmm_status_t st = MMM_OK;
    if (finish && w->header) {
        if (avcodec_send_frame(w->enc, NULL) >= 0)
            st = wr_drain(w, w->enc, w->vst);
        if (st == MMM_OK && w->aenc && avcodec_send_frame(w->aenc, NULL) >= 0)
            st = wr_drain(w, w->aenc, w->ast);
        int ret = av_write_trailer(w->fmt);
        if (st == MMM_OK && ret < 0) {
            wr_fail(w, "cannot write the trailer", ret);
            st = MMM_E_IO;
        }
    }
    if (w->io_open && avio_closep(&w->fmt->pb) < 0 && st == MMM_OK)
        st = MMM_E_IO;
    sws_freeContext(w->sws);
    av_frame_free(&w->frm);
    av_frame_free(&w->afrm);
    av_packet_free(&w->pkt);
    avcodec_free_context(&w->enc);
    avcodec_free_context(&w->aenc);
    avformat_free_context(w->fmt);
    free(w);
    return st;
}
