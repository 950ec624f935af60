// mmm_cv_img.cpp - image codec and conversion over OpenCV (mmm_cv_img.h).
// Every entry point catches everything.
#include "mmm_cv_img.h"
#include "mmm_cv_internal.hpp"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdlib>
#include <cstring>
#include <vector>

extern "C" {

/* ---- core ---------------------------------------------------------------------------- */

mmm_status_t mmm_cv_probe(const uint8_t *buf, size_t len, uint32_t *w, uint32_t *h)
{
    try {
        if (!buf || !w || !h || len < 8)
            return MMM_E_INVAL;
        // JPEG: scan markers for SOFn; PNG: IHDR at fixed offset.
        static const uint8_t png_sig[8] = {0x89, 'P', 'N', 'G', 0x0d, 0x0a, 0x1a, 0x0a};
        if (len >= 24 && std::memcmp(buf, png_sig, 8) == 0) {
            *w = ((uint32_t)buf[16] << 24) | ((uint32_t)buf[17] << 16) | ((uint32_t)buf[18] << 8) | buf[19];
            *h = ((uint32_t)buf[20] << 24) | ((uint32_t)buf[21] << 16) | ((uint32_t)buf[22] << 8) | buf[23];
            return (*w && *h) ? MMM_OK : MMM_E_DECODE;
        }
        if (buf[0] == 0xff && buf[1] == 0xd8) {
            size_t i = 2;
            while (i + 9 < len) {
                if (buf[i] != 0xff) { i++; continue; }
                uint8_t m = buf[i + 1];
                if (m == 0xff) { i++; continue; }
                if (m == 0xd8 || m == 0x01 || (m >= 0xd0 && m <= 0xd7)) { i += 2; continue; }
                size_t seg = ((size_t)buf[i + 2] << 8) | buf[i + 3];
                bool sof = (m >= 0xc0 && m <= 0xcf && m != 0xc4 && m != 0xc8 && m != 0xcc);
                if (sof) {
                    *h = ((uint32_t)buf[i + 5] << 8) | buf[i + 6];
                    *w = ((uint32_t)buf[i + 7] << 8) | buf[i + 8];
                    return (*w && *h) ? MMM_OK : MMM_E_DECODE;
                }
                if (seg < 2) return MMM_E_DECODE;
                i += 2 + seg;
            }
        }
        return MMM_E_DECODE;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_decode(const uint8_t *buf, size_t len, mmm_img_u8_mut_t *dst, size_t cap_bytes)
{
    try {
        if (!buf || !dst || !dst->data || (dst->channels != 1 && dst->channels != 3))
            return MMM_E_INVAL;
        uint32_t w = 0, h = 0;
        if (mmm_cv_probe(buf, len, &w, &h) != MMM_OK)
            return MMM_E_DECODE;
        size_t stride = (size_t)w * dst->channels;
        if ((uint64_t)stride * h > cap_bytes)
            return MMM_E_FULL;
        cv::Mat raw(1, (int)len, CV_8UC1, const_cast<uint8_t *>(buf));
        cv::Mat out((int)h, (int)w, cv_type(dst->channels), dst->data, stride);
        int flags = dst->channels == 1 ? cv::IMREAD_GRAYSCALE : cv::IMREAD_COLOR;
        uint8_t *before = out.data;
        cv::imdecode(raw, flags, &out);
        if (out.empty() || out.cols != (int)w || out.rows != (int)h)
            return MMM_E_DECODE;
        if (out.data != before) { // decoder reallocated: copy back into the caller buffer
            cv::Mat target((int)h, (int)w, cv_type(dst->channels), dst->data, stride);
            out.copyTo(target);
        }
        dst->width = w;
        dst->height = h;
        dst->stride = (uint32_t)stride;
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_imread(const char *path, uint32_t channels, mmm_img_u8_mut_t *out)
{
    try {
        if (!path || !out || (channels != 1 && channels != 3))
            return MMM_E_INVAL;
        cv::Mat m = cv::imread(path, channels == 1 ? cv::IMREAD_GRAYSCALE : cv::IMREAD_COLOR);
        if (m.empty())
            return MMM_E_IO;
        size_t stride = (size_t)m.cols * channels;
        uint8_t *p = (uint8_t *)std::malloc(stride * (size_t)m.rows);
        if (!p)
            return MMM_E_NOMEM;
        cv::Mat dst(m.rows, m.cols, cv_type(channels), p, stride);
        m.copyTo(dst);
        out->width = (uint32_t)m.cols;
        out->height = (uint32_t)m.rows;
        out->stride = (uint32_t)stride;
        out->channels = channels;
        out->data = p;
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_encode(const mmm_img_u8_t *img, const char *ext, int quality, uint8_t **out,
                           size_t *out_len)
{
    try {
        if (!view_ok(img) || !ext || !out || !out_len)
            return MMM_E_INVAL;
        std::vector<uint8_t> bytes;
        std::vector<int> params;
        if (std::strcmp(ext, ".jpg") == 0 || std::strcmp(ext, ".jpeg") == 0)
            params = {cv::IMWRITE_JPEG_QUALITY, quality};
        if (!cv::imencode(ext, wrap(img), bytes, params))
            return MMM_E_BACKEND;
        uint8_t *p = (uint8_t *)std::malloc(bytes.size() ? bytes.size() : 1);
        if (!p)
            return MMM_E_NOMEM;
        std::memcpy(p, bytes.data(), bytes.size());
        *out = p;
        *out_len = bytes.size();
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_imwrite(const char *path, const mmm_img_u8_t *img)
{
    try {
        if (!path || !view_ok(img))
            return MMM_E_INVAL;
        return cv::imwrite(path, wrap(img)) ? MMM_OK : MMM_E_IO;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_resize(const mmm_img_u8_t *src, mmm_img_u8_mut_t *dst)
{
    try {
        if (!view_ok(src) || !view_ok(dst) || src->channels != dst->channels)
            return MMM_E_INVAL;
        cv::Mat d = wrap(dst);
        cv::resize(wrap(src), d, d.size(), 0, 0, cv::INTER_LINEAR);
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_convert(const mmm_img_u8_t *src, int32_t src_pixfmt, mmm_img_u8_mut_t *dst)
{
    try {
        if (!view_ok(src) || !view_ok(dst) || src->width != dst->width || src->height != dst->height)
            return MMM_E_INVAL;
        if (mmm_pixfmt_channels(src_pixfmt) != src->channels)
            return MMM_E_INVAL;
        cv::Mat s = wrap(src), d = wrap(dst);
        int code = -1;
        if (dst->channels == 1) {
            code = src_pixfmt == MMM_PIXFMT_RGB ? cv::COLOR_RGB2GRAY
                 : src_pixfmt == MMM_PIXFMT_BGR ? cv::COLOR_BGR2GRAY
                 : src_pixfmt == MMM_PIXFMT_BGRA ? cv::COLOR_BGRA2GRAY : -1;
        } else if (dst->channels == 3) {
            code = src_pixfmt == MMM_PIXFMT_RGB ? cv::COLOR_RGB2BGR
                 : src_pixfmt == MMM_PIXFMT_GRAY ? cv::COLOR_GRAY2BGR
                 : src_pixfmt == MMM_PIXFMT_BGRA ? cv::COLOR_BGRA2BGR : -1;
        }
        if (code < 0) {
            if (src->channels == dst->channels) { // same layout: copy
                s.copyTo(d);
                return MMM_OK;
            }
            return MMM_E_INVAL;
        }
        cv::cvtColor(s, d, code);
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_rotate90(const mmm_img_u8_t *src, int k, mmm_img_u8_mut_t *dst)
{
    try {
        if (!view_ok(src) || !view_ok(dst) || src->channels != dst->channels || k < 1 || k > 3)
            return MMM_E_INVAL;
        bool swap = (k != 2);
        if ((swap ? src->height : src->width) != dst->width ||
            (swap ? src->width : src->height) != dst->height)
            return MMM_E_INVAL;
        cv::Mat d = wrap(dst);
        int code = k == 1 ? cv::ROTATE_90_CLOCKWISE : k == 2 ? cv::ROTATE_180 : cv::ROTATE_90_COUNTERCLOCKWISE;
        cv::rotate(wrap(src), d, code);
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

/* ---- end core ------------------------------------------------------------------------ */

/* ---- import ------------------------------------------------------------------------- */

mmm_status_t mmm_cv_imread_native(const char *path, mmm_img_u8_mut_t *out)
{
    try {
        if (!path || !out)
            return MMM_E_INVAL;
        cv::Mat m = cv::imread(path, cv::IMREAD_ANYCOLOR);
        if (m.empty())
            return MMM_E_IO;
        if (m.depth() != CV_8U) { // IMREAD_ANYCOLOR without ANYDEPTH gives 8 bit; be safe
            cv::Mat m8;
            double scale = m.depth() == CV_16U ? 1.0 / 256.0
                         : (m.depth() == CV_32F || m.depth() == CV_64F) ? 255.0 : 1.0;
            m.convertTo(m8, CV_8U, scale);
            m = m8;
        }
        cv::Mat c;
        uint32_t channels;
        if (m.channels() == 1) {
            c = m;
            channels = 1;
        } else if (m.channels() == 3) {
            c = m;
            channels = 3;
        } else if (m.channels() == 4) {
            cv::cvtColor(m, c, cv::COLOR_BGRA2BGR);
            channels = 3;
        } else {
            return MMM_E_IO;
        }
        size_t stride = (size_t)c.cols * channels;
        uint8_t *p = (uint8_t *)std::malloc(stride * (size_t)c.rows);
        if (!p)
            return MMM_E_NOMEM;
        cv::Mat dst(c.rows, c.cols, cv_type(channels), p, stride);
        c.copyTo(dst);
        out->width = (uint32_t)c.cols;
        out->height = (uint32_t)c.rows;
        out->stride = (uint32_t)stride;
        out->channels = channels;
        out->data = p;
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_encode_to(const mmm_img_u8_t *img, const char *ext, int quality,
                              uint8_t *buf, size_t cap, size_t *out_len)
{
    try {
        if (!view_ok(img) || !ext || !buf || !out_len)
            return MMM_E_INVAL;
        std::vector<uint8_t> bytes;
        std::vector<int> params;
        if (std::strcmp(ext, ".jpg") == 0 || std::strcmp(ext, ".jpeg") == 0)
            params = {cv::IMWRITE_JPEG_QUALITY, quality};
        if (!cv::imencode(ext, wrap(img), bytes, params))
            return MMM_E_BACKEND;
        if (bytes.size() > cap)
            return MMM_E_FULL;
        std::memcpy(buf, bytes.data(), bytes.size());
        *out_len = bytes.size();
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

/* ---- end import --------------------------------------------------------------------- */

} // extern "C"
