// mmm_cv.cpp - the only place that includes OpenCV. Every entry point catches everything.
#include "mmm_cv.h"

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp> // klt
#include <opencv2/dnn.hpp>            // dnn
#include <cmath>  // klt
#include <cstdio> // dnn

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <vector>

namespace {

int cv_type(uint32_t channels)
{
    return channels == 1 ? CV_8UC1 : channels == 3 ? CV_8UC3 : channels == 4 ? CV_8UC4 : -1;
}

cv::Mat wrap(const mmm_img_u8_t *v)
{
    return cv::Mat((int)v->height, (int)v->width, cv_type(v->channels),
                   const_cast<uint8_t *>(v->data), v->stride);
}

cv::Mat wrap(mmm_img_u8_mut_t *v)
{
    return cv::Mat((int)v->height, (int)v->width, cv_type(v->channels), v->data, v->stride);
}

bool view_ok(const mmm_img_u8_t *v)
{
    return v && v->data && v->width && v->height && cv_type(v->channels) >= 0 &&
           v->stride >= v->width * v->channels;
}

bool view_ok(const mmm_img_u8_mut_t *v)
{
    return v && v->data && v->width && v->height && cv_type(v->channels) >= 0 &&
           v->stride >= v->width * v->channels;
}

} // namespace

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

/* ---- orb ----------------------------------------------------------------------------- */

struct mmm_cv_orb {
    cv::Ptr<cv::ORB> orb;
    std::vector<cv::KeyPoint> kps;
    cv::Mat desc;
    cv::Mat gray;
    cv::Mat mask;
};

mmm_status_t mmm_cv_orb_create(uint32_t max_features, int fast_threshold, mmm_cv_orb_t **out)
{
    try {
        if (!out || max_features == 0 || fast_threshold <= 0)
            return MMM_E_INVAL;
        mmm_cv_orb_t *o = new mmm_cv_orb_t();
        o->orb = cv::ORB::create((int)max_features, 1.2f, 8, 31, 0, 2, cv::ORB::HARRIS_SCORE, 31,
                                 fast_threshold);
        o->kps.reserve(max_features * 2);
        *out = o;
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

void mmm_cv_orb_destroy(mmm_cv_orb_t *orb)
{
    try {
        delete orb;
    } catch (...) {
    }
}

mmm_status_t mmm_cv_orb_compute(mmm_cv_orb_t *o, const mmm_img_u8_t *img, const int32_t *roi,
                                uint8_t *desc, float *xy_px, uint32_t cap, uint32_t *out_n)
{
    try {
        if (!o || !view_ok(img) || !desc || !out_n || (img->channels != 1 && img->channels != 3))
            return MMM_E_INVAL;
        *out_n = 0;
        cv::Mat src = wrap(img);
        if (img->channels == 3) {
            cv::cvtColor(src, o->gray, cv::COLOR_BGR2GRAY);
            src = o->gray;
        }
        cv::Mat mask;
        if (roi) {
            cv::Rect r(roi[0], roi[1], roi[2], roi[3]);
            r &= cv::Rect(0, 0, src.cols, src.rows);
            if (r.width <= 0 || r.height <= 0)
                return MMM_OK;
            o->mask.create(src.rows, src.cols, CV_8UC1);
            o->mask.setTo(0);
            o->mask(r).setTo(255);
            mask = o->mask;
        }
        o->kps.clear();
        o->orb->detectAndCompute(src, mask, o->kps, o->desc);
        uint32_t n = (uint32_t)std::min<size_t>(o->kps.size(), (size_t)o->desc.rows);
        std::vector<int> order(n);
        for (uint32_t i = 0; i < n; i++)
            order[i] = (int)i;
        if (n > cap) // keep the strongest, deterministic tie-break by index
            std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
                return o->kps[(size_t)a].response > o->kps[(size_t)b].response;
            });
        uint32_t m = std::min(n, cap);
        for (uint32_t k = 0; k < m; k++) {
            int i = order[k];
            std::memcpy(desc + (size_t)k * 32, o->desc.ptr<uint8_t>(i), 32);
            if (xy_px) {
                xy_px[2 * k] = o->kps[(size_t)i].pt.x;
                xy_px[2 * k + 1] = o->kps[(size_t)i].pt.y;
            }
        }
        *out_n = m;
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

/* ---- end orb ------------------------------------------------------------------------- */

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

/* ---- end import --------------------------------------------------------------------- */

/* ---- synth --------------------------------------------------------------------------- */

struct mmm_cv_synth {
    uint32_t width, height;
    cv::Mat tex_roi, mask_roi, blur_tmp;
    std::vector<uint8_t> jpeg;
    std::vector<int> jpeg_params;
};

static bool synth_view_ok(const mmm_img_u8_t *v)
{
    return v && v->data && v->width && v->height && (v->channels == 1 || v->channels == 3) &&
           v->stride >= v->width * v->channels;
}

static bool synth_view_ok_mut(const mmm_img_u8_mut_t *v)
{
    return v && v->data && v->width && v->height && (v->channels == 1 || v->channels == 3) &&
           v->stride >= v->width * v->channels;
}

mmm_status_t mmm_cv_synth_create(uint32_t width, uint32_t height, mmm_cv_synth_t **out)
{
    try {
        if (!out || width == 0 || height == 0 || width > 8192 || height > 8192)
            return MMM_E_INVAL;
        *out = nullptr;
        mmm_cv_synth_t *s = new mmm_cv_synth_t();
        s->width = width;
        s->height = height;
        s->tex_roi.create((int)height, (int)width, CV_8UC3);
        s->mask_roi.create((int)height, (int)width, CV_8UC1);
        s->blur_tmp.create((int)height, (int)width, CV_8UC3);
        // Touch every scratch page now, so that memory use is fixed from the first frame on.
        s->tex_roi.setTo(cv::Scalar::all(0));
        s->mask_roi.setTo(cv::Scalar::all(0));
        s->blur_tmp.setTo(cv::Scalar::all(0));
        s->jpeg.resize((size_t)width * height * 3 / 2 + 4096);
        s->jpeg.clear(); // keeps the (touched) capacity
        *out = s;
        return MMM_OK;
    } catch (const std::bad_alloc &) {
        return MMM_E_NOMEM;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

void mmm_cv_synth_destroy(mmm_cv_synth_t *s)
{
    try {
        delete s;
    } catch (...) {
    }
}

mmm_status_t mmm_cv_synth_warp(mmm_cv_synth_t *s, const mmm_img_u8_t *tex, const mmm_img_u8_t *mask,
                               const double H[9], const int32_t roi[4], mmm_img_u8_mut_t *frame)
{
    try {
        if (!s || !synth_view_ok(tex) || tex->channels != 3 || !H || !roi ||
            !synth_view_ok_mut(frame) || frame->channels != 3)
            return MMM_E_INVAL;
        if (mask && (!synth_view_ok(mask) || mask->channels != 1 || mask->width != tex->width ||
                     mask->height != tex->height))
            return MMM_E_INVAL;
        if (roi[2] <= 0 || roi[3] <= 0 || roi[0] < 0 || roi[1] < 0 ||
            (int64_t)roi[0] + roi[2] > (int64_t)frame->width ||
            (int64_t)roi[1] + roi[3] > (int64_t)frame->height)
            return MMM_E_INVAL;
        cv::Mat f((int)frame->height, (int)frame->width, CV_8UC3, frame->data, frame->stride);
        cv::Mat dst = f(cv::Rect(roi[0], roi[1], roi[2], roi[3]));
        cv::Mat t((int)tex->height, (int)tex->width, CV_8UC3, const_cast<uint8_t *>(tex->data),
                  tex->stride);
        // Shift the homography so that it lands in roi coordinates.
        cv::Matx33d Hm(H[0], H[1], H[2], H[3], H[4], H[5], H[6], H[7], H[8]);
        cv::Matx33d T(1, 0, -roi[0], 0, 1, -roi[1], 0, 0, 1);
        cv::Matx33d Hr = T * Hm;
        if (!mask) {
            cv::warpPerspective(t, dst, cv::Mat(Hr), dst.size(), cv::INTER_LINEAR,
                                cv::BORDER_TRANSPARENT);
            return MMM_OK;
        }
        cv::Mat m((int)mask->height, (int)mask->width, CV_8UC1, const_cast<uint8_t *>(mask->data),
                  mask->stride);
        if (s->tex_roi.rows < roi[3] || s->tex_roi.cols < roi[2]) {
            s->tex_roi.create(std::max(roi[3], s->tex_roi.rows), std::max(roi[2], s->tex_roi.cols), CV_8UC3);
            s->mask_roi.create(s->tex_roi.rows, s->tex_roi.cols, CV_8UC1);
        }
        cv::Mat tr = s->tex_roi(cv::Rect(0, 0, roi[2], roi[3]));
        cv::Mat mr = s->mask_roi(cv::Rect(0, 0, roi[2], roi[3]));
        cv::warpPerspective(t, tr, cv::Mat(Hr), tr.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
        cv::warpPerspective(m, mr, cv::Mat(Hr), mr.size(), cv::INTER_NEAREST, cv::BORDER_CONSTANT,
                            cv::Scalar(0));
        tr.copyTo(dst, mr);
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_synth_fill_poly_u16(uint16_t *map, uint32_t width, uint32_t height,
                                        uint32_t stride_px, const float *xy_px, uint32_t n,
                                        uint16_t value)
{
    try {
        if (!map || !xy_px || width == 0 || height == 0 || stride_px < width || n < 3 || n > 16)
            return MMM_E_INVAL;
        cv::Mat m((int)height, (int)width, CV_16UC1, map, (size_t)stride_px * 2);
        cv::Point pts[16];
        const int shift = 4; // sub-pixel vertices, 1/16 px
        for (uint32_t i = 0; i < n; i++) {
            float x = xy_px[2 * i], y = xy_px[2 * i + 1];
            if (!(x > -1e6f && x < 1e6f && y > -1e6f && y < 1e6f))
                return MMM_E_INVAL;
            pts[i] = cv::Point((int)std::lround(x * 16.0f), (int)std::lround(y * 16.0f));
        }
        cv::fillConvexPoly(m, pts, (int)n, cv::Scalar(value), cv::LINE_8, shift);
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_synth_blur(mmm_cv_synth_t *s, mmm_img_u8_mut_t *img, double sigma_px)
{
    try {
        if (!s || !synth_view_ok_mut(img) || !(sigma_px > 0.0) || sigma_px > 50.0 ||
            img->width > s->width || img->height > s->height)
            return MMM_E_INVAL;
        int type = img->channels == 1 ? CV_8UC1 : CV_8UC3;
        cv::Mat m((int)img->height, (int)img->width, type, img->data, img->stride);
        if (s->blur_tmp.type() != type)
            s->blur_tmp.create((int)s->height, (int)s->width, type);
        cv::Mat tmp = s->blur_tmp(cv::Rect(0, 0, (int)img->width, (int)img->height));
        int k = 2 * (int)std::ceil(2.5 * sigma_px) + 1;
        cv::GaussianBlur(m, tmp, cv::Size(k, k), sigma_px, sigma_px, cv::BORDER_REFLECT_101);
        tmp.copyTo(m);
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_synth_text(mmm_img_u8_mut_t *img, const char *text, int32_t x, int32_t y,
                               double height_px, const uint8_t *colour, int32_t thickness)
{
    try {
        if (!synth_view_ok_mut(img) || !text || !colour || !(height_px > 0.0) || thickness < 1)
            return MMM_E_INVAL;
        int type = img->channels == 1 ? CV_8UC1 : CV_8UC3;
        cv::Mat m((int)img->height, (int)img->width, type, img->data, img->stride);
        cv::Scalar c = img->channels == 1 ? cv::Scalar(colour[0])
                                          : cv::Scalar(colour[0], colour[1], colour[2]);
        // FONT_HERSHEY_SIMPLEX has a cap height of about 22 px at scale 1.
        double scale = height_px / 22.0;
        cv::putText(m, text, cv::Point(x, y), cv::FONT_HERSHEY_SIMPLEX, scale, c, thickness,
                    cv::LINE_AA);
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_synth_encode_jpeg(mmm_cv_synth_t *s, const mmm_img_u8_t *img, int quality,
                                      uint8_t *buf, size_t cap, size_t *out_len)
{
    try {
        if (!s || !synth_view_ok(img) || quality < 1 || quality > 100 || !buf || !out_len)
            return MMM_E_INVAL;
        int type = img->channels == 1 ? CV_8UC1 : CV_8UC3;
        cv::Mat m((int)img->height, (int)img->width, type, const_cast<uint8_t *>(img->data),
                  img->stride);
        s->jpeg_params.assign({cv::IMWRITE_JPEG_QUALITY, quality});
        s->jpeg.clear();
        if (!cv::imencode(".jpg", m, s->jpeg, s->jpeg_params))
            return MMM_E_BACKEND;
        if (s->jpeg.size() > cap)
            return MMM_E_FULL;
        std::memcpy(buf, s->jpeg.data(), s->jpeg.size());
        *out_len = s->jpeg.size();
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_count_corners(const mmm_img_u8_t *img, uint32_t max_corners, double quality,
                                  double min_dist_px, uint32_t *out_n)
{
    try {
        if (!synth_view_ok(img) || max_corners == 0 || !(quality > 0.0) || quality >= 1.0 ||
            min_dist_px < 0.0 || !out_n)
            return MMM_E_INVAL;
        int type = img->channels == 1 ? CV_8UC1 : CV_8UC3;
        cv::Mat m((int)img->height, (int)img->width, type, const_cast<uint8_t *>(img->data),
                  img->stride);
        cv::Mat g;
        if (img->channels == 3)
            cv::cvtColor(m, g, cv::COLOR_BGR2GRAY);
        else
            g = m;
        std::vector<cv::Point2f> pts;
        cv::goodFeaturesToTrack(g, pts, (int)max_corners, quality, min_dist_px);
        *out_n = (uint32_t)pts.size();
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

/* ---- end synth ----------------------------------------------------------------------- */

/* ---- klt ----------------------------------------------------------------------------- */

enum { KLT_MAX_LEVELS = 9 };

struct mmm_cv_klt {
    mmm_cv_klt_params_t p;
    cv::Mat back[2][KLT_MAX_LEVELS]; // bordered level storage at max size, per pyramid
    cv::Mat dback[2][KLT_MAX_LEVELS];// bordered Scharr derivatives (CV_16SC2), per pyramid
    // OpenCV's pyramid-with-derivatives layout: image, derivatives, image, derivatives, ...
    // (ROIs of back and dback) for the current size. calcOpticalFlowPyrLK then reads the
    // derivatives instead of computing (and allocating) them on every call.
    std::vector<cv::Mat> pyr[2];
    int cur;                         // index of the current pyramid
    int have[2];                     // pyramid holds a frame
    int w[2], h[2];                  // frame size in each pyramid
    cv::Mat mask_back;               // detection mask storage at max size
    std::vector<cv::Point2f> pin, pout, pback, corners;
    std::vector<uchar> st, stb;
    std::vector<float> err, errb;
    cv::TermCriteria crit;
};

static int klt_nlevels(const mmm_cv_klt_params_t *p, int w, int h)
{
    // Same stopping rule as cv::buildOpticalFlowPyramid: a level exists while it is larger
    // than the window.
    int n = 1;
    int lw = w, lh = h;
    while (n <= (int)p->levels) {
        int nw = (lw + 1) / 2, nh = (lh + 1) / 2;
        if (nw <= (int)p->win_px || nh <= (int)p->win_px)
            break;
        lw = nw;
        lh = nh;
        n++;
    }
    return n;
}

// Build the pyramid of img (with Scharr derivatives, OpenCV's layout) into slot's
// preallocated storage: the level views are set to the frame's sizes first, so
// cv::buildOpticalFlowPyramid finds buffers of the right size and type and fills them in
// place. Returns false when OpenCV did not write into our storage (it would have
// allocated), which never happens for sizes within the capacity.
static bool klt_build(mmm_cv_klt_t *k, int slot, const cv::Mat &img)
{
    const int win = (int)k->p.win_px;
    const int n = klt_nlevels(&k->p, img.cols, img.rows);
    std::vector<cv::Mat> &pyr = k->pyr[slot];
    pyr.resize(2 * (size_t)n); // capacity reserved at create
    int lw = img.cols, lh = img.rows;
    for (int l = 0; l < n; l++) {
        // Compact views: the bordered level laid out with this frame's own row stride at the
        // start of the storage (sized for the largest frame), so a frame smaller than the
        // capacity keeps its rows close together (fewer pages per LK window).
        const cv::Rect inner(win, win, lw, lh);
        const int bw = lw + 2 * win, bh = lh + 2 * win;
        pyr[2 * (size_t)l] = cv::Mat(bh, bw, CV_8UC1, k->back[slot][l].data)(inner);
        pyr[2 * (size_t)l + 1] = cv::Mat(bh, bw, CV_16SC2, k->dback[slot][l].data)(inner);
        lw = (lw + 1) / 2;
        lh = (lh + 1) / 2;
    }
    const int got = cv::buildOpticalFlowPyramid(img, pyr, cv::Size(win, win), n - 1, true,
                                                cv::BORDER_REFLECT_101, cv::BORDER_CONSTANT,
                                                false);
    if (got != n - 1 || pyr.size() != 2 * (size_t)n)
        return false;
    for (int l = 0; l < n; l++)
        if (pyr[2 * (size_t)l].datastart != k->back[slot][l].datastart ||
            pyr[2 * (size_t)l + 1].datastart != k->dback[slot][l].datastart)
            return false;
    return true;
}

mmm_status_t mmm_cv_klt_create(const mmm_cv_klt_params_t *p, mmm_cv_klt_t **out)
{
    mmm_cv_klt_t *k = nullptr;
    try {
        if (!p || !out || p->max_width_px == 0 || p->max_height_px == 0 ||
            p->max_width_px > 16384 || p->max_height_px > 16384 || p->win_px < 5 ||
            p->win_px % 2 == 0 || p->levels >= KLT_MAX_LEVELS || p->max_iters == 0 ||
            !(p->eps > 0) || !(p->min_eig >= 0) || p->max_points == 0 || p->max_corners == 0 ||
            !(p->quality > 0 && p->quality < 1) || !(p->min_distance_px >= 0) || p->block_px < 3 ||
            p->fb_levels < -1 || p->fb_levels >= KLT_MAX_LEVELS)
            return MMM_E_INVAL;
        k = new mmm_cv_klt_t();
        k->p = *p;
        const int win = (int)p->win_px;
        for (int s = 0; s < 2; s++) {
            int lw = (int)p->max_width_px, lh = (int)p->max_height_px;
            for (int l = 0; l <= (int)p->levels; l++) {
                k->back[s][l].create(lh + 2 * win, lw + 2 * win, CV_8UC1);
                k->back[s][l].setTo(0);
                k->dback[s][l].create(lh + 2 * win, lw + 2 * win, CV_16SC2);
                k->dback[s][l].setTo(cv::Scalar::all(0));
                lw = (lw + 1) / 2;
                lh = (lh + 1) / 2;
            }
            k->pyr[s].reserve(2 * KLT_MAX_LEVELS);
            k->have[s] = 0;
            k->w[s] = k->h[s] = 0;
        }
        k->cur = 0;
        k->mask_back.create((int)p->max_height_px, (int)p->max_width_px, CV_8UC1);
        k->pin.reserve(p->max_points);
        k->pout.reserve(p->max_points);
        k->pback.reserve(p->max_points);
        k->st.reserve(p->max_points);
        k->stb.reserve(p->max_points);
        k->err.reserve(p->max_points);
        k->errb.reserve(p->max_points);
        k->corners.reserve((size_t)p->max_corners + 1);
        k->crit = cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS,
                                   (int)p->max_iters, (double)p->eps);
        *out = k;
        return MMM_OK;
    } catch (const std::bad_alloc &) {
        delete k;
        return MMM_E_NOMEM;
    } catch (...) {
        delete k;
        return MMM_E_BACKEND;
    }
}

void mmm_cv_klt_destroy(mmm_cv_klt_t *k)
{
    try {
        delete k;
    } catch (...) {
    }
}

void mmm_cv_klt_reset(mmm_cv_klt_t *k)
{
    if (!k)
        return;
    k->have[0] = k->have[1] = 0;
}

mmm_status_t mmm_cv_klt_push(mmm_cv_klt_t *k, const mmm_img_u8_t *gray)
{
    try {
        if (!k || !view_ok(gray) || gray->channels != 1)
            return MMM_E_INVAL;
        if (gray->width > k->p.max_width_px || gray->height > k->p.max_height_px)
            return MMM_E_FULL;
        int next = 1 - k->cur;
        if (!klt_build(k, next, wrap(gray))) {
            k->have[next] = 0;
            return MMM_E_BACKEND;
        }
        k->have[next] = 1;
        k->w[next] = (int)gray->width;
        k->h[next] = (int)gray->height;
        k->cur = next;
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

int mmm_cv_klt_can_track(const mmm_cv_klt_t *k)
{
    if (!k)
        return 0;
    int c = k->cur, p = 1 - k->cur;
    return k->have[c] && k->have[p] && k->w[c] == k->w[p] && k->h[c] == k->h[p];
}

uint32_t mmm_cv_klt_levels_for(uint32_t win_px, uint32_t max_levels, uint32_t min_levels,
                               float margin, float motion_px)
{
    if (min_levels > max_levels)
        min_levels = max_levels;
    if (!std::isfinite(motion_px) || !std::isfinite(margin))
        return max_levels;
    const double need = (double)margin * (double)motion_px;
    const double half = (double)(win_px / 2);
    for (uint32_t l = min_levels; l < max_levels; l++)
        if (half * (double)((2u << l) - 1u) >= need)
            return l;
    return max_levels;
}

mmm_status_t mmm_cv_klt_track(mmm_cv_klt_t *k, uint32_t levels, const float *prev_xy,
                              const float *guess_xy, uint32_t n, float *next_xy, float *fb_px,
                              uint8_t *ok)
{
    try {
        if (!k || (n && (!prev_xy || !next_xy || !fb_px || !ok)) || n > k->p.max_points ||
            !mmm_cv_klt_can_track(k))
            return MMM_E_INVAL;
        if (n == 0)
            return MMM_OK;
        const int c = k->cur, pv = 1 - k->cur;
        const cv::Size win((int)k->p.win_px, (int)k->p.win_px);
        const int maxlvl = std::min((int)k->pyr[c].size() / 2 - 1, (int)levels);
        k->pin.resize(n);
        for (uint32_t i = 0; i < n; i++)
            k->pin[i] = cv::Point2f(prev_xy[2 * i], prev_xy[2 * i + 1]);
        int fflags = 0;
        if (guess_xy) { // forward pass starts at the caller's prediction
            k->pout.resize(n);
            for (uint32_t i = 0; i < n; i++)
                k->pout[i] = cv::Point2f(guess_xy[2 * i], guess_xy[2 * i + 1]);
            fflags = cv::OPTFLOW_USE_INITIAL_FLOW;
        }
        cv::calcOpticalFlowPyrLK(k->pyr[pv], k->pyr[c], k->pin, k->pout, k->st, k->err, win,
                                 maxlvl, k->crit, fflags, (double)k->p.min_eig);
        int blvl = maxlvl, bflags = 0;
        if (k->p.fb_levels >= 0) { // backward pass starts at the original point
            k->pback.assign(k->pin.begin(), k->pin.end());
            blvl = std::min(maxlvl, (int)k->p.fb_levels);
            bflags = cv::OPTFLOW_USE_INITIAL_FLOW;
        }
        cv::calcOpticalFlowPyrLK(k->pyr[c], k->pyr[pv], k->pout, k->pback, k->stb, k->errb, win,
                                 blvl, k->crit, bflags, (double)k->p.min_eig);
        for (uint32_t i = 0; i < n; i++) {
            next_xy[2 * i] = k->pout[i].x;
            next_xy[2 * i + 1] = k->pout[i].y;
            const bool good = k->st[i] && k->stb[i];
            ok[i] = good ? 1 : 0;
            if (good) {
                float dx = k->pback[i].x - k->pin[i].x, dy = k->pback[i].y - k->pin[i].y;
                fb_px[i] = std::sqrt(dx * dx + dy * dy);
            } else {
                fb_px[i] = INFINITY;
            }
        }
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_klt_detect(mmm_cv_klt_t *k, const float *avoid_xy, uint32_t navoid,
                               uint32_t max_new, float *out_xy, uint32_t *out_n)
{
    try {
        if (!k || !out_n || (navoid && !avoid_xy) || max_new > k->p.max_corners ||
            !k->have[k->cur] || (max_new && !out_xy))
            return MMM_E_INVAL;
        *out_n = 0;
        if (max_new == 0)
            return MMM_OK;
        const int c = k->cur;
        const int w = k->w[c], h = k->h[c];
        cv::Mat mask = k->mask_back(cv::Rect(0, 0, w, h));
        mask.setTo(cv::Scalar(255));
        const int rad = (int)std::lround(k->p.min_distance_px);
        for (uint32_t i = 0; i < navoid; i++) {
            cv::Point pt((int)std::lround(avoid_xy[2 * i]), (int)std::lround(avoid_xy[2 * i + 1]));
            if (rad > 0)
                cv::circle(mask, pt, rad, cv::Scalar(0), cv::FILLED);
            else if (pt.x >= 0 && pt.y >= 0 && pt.x < w && pt.y < h)
                mask.at<uchar>(pt) = 0;
        }
        cv::goodFeaturesToTrack(k->pyr[c][0], k->corners, (int)max_new, (double)k->p.quality,
                                (double)k->p.min_distance_px, mask, (int)k->p.block_px, false,
                                0.04);
        uint32_t m = (uint32_t)std::min<size_t>(k->corners.size(), max_new);
        for (uint32_t i = 0; i < m; i++) {
            out_xy[2 * i] = k->corners[i].x;
            out_xy[2 * i + 1] = k->corners[i].y;
        }
        *out_n = m;
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

void mmm_cv_set_threads(int n)
{
    try {
        cv::setNumThreads(n);
    } catch (...) {
    }
}

mmm_status_t mmm_cv_klt_bench_bare(const mmm_img_u8_t *frames, uint32_t n,
                                   const mmm_cv_klt_params_t *p,
                                   const mmm_cv_klt_scheme_t *sc, double *out_ms,
                                   double *out_tracks_mean)
{
    try {
        if (!frames || !p || !sc || !out_ms || !out_tracks_mean || n == 0 || sc->max_tracks == 0)
            return MMM_E_INVAL;
        const cv::Size win((int)p->win_px, (int)p->win_px);
        const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS,
                                    (int)p->max_iters, (double)p->eps);
        std::vector<cv::Mat> prev, next;
        std::vector<cv::Point2f> pts, vel, fwd, bwd, corners, keep, keepv;
        std::vector<cv::Point2f> rpts, rfwd, rbwd;
        std::vector<uchar> st, stb, rst, rstb, hasv, keeph;
        std::vector<float> err, errb, rerr, rerrb, mot, vxs, vys;
        std::vector<size_t> ridx;
        cv::Mat mask;
        double live_sum = 0;
        float motion = INFINITY, fail_share = 0.0f;
        cv::Point2f vmed(0, 0);
        const int full = (int)p->levels;
        // one LK pass pair as the mapper's tracker does it (seeded or plain backward)
        auto lk = [&](const std::vector<cv::Point2f> &in, const std::vector<cv::Point2f> *guess,
                      std::vector<cv::Point2f> &f, std::vector<cv::Point2f> &b,
                      std::vector<uchar> &s1, std::vector<uchar> &s2, std::vector<float> &e1,
                      std::vector<float> &e2, int lv) {
            int ff = 0;
            if (guess) {
                f = *guess;
                ff = cv::OPTFLOW_USE_INITIAL_FLOW;
            }
            cv::calcOpticalFlowPyrLK(prev, next, in, f, s1, e1, win, lv, crit, ff,
                                     (double)p->min_eig);
            int bl = lv, bf = 0;
            if (p->fb_levels >= 0) {
                b = in;
                bl = std::min(lv, (int)p->fb_levels);
                bf = cv::OPTFLOW_USE_INITIAL_FLOW;
            }
            cv::calcOpticalFlowPyrLK(next, prev, f, b, s2, e2, win, bl, crit, bf,
                                     (double)p->min_eig);
        };
        std::vector<cv::Point2f> guess;
        const int64 t0 = cv::getTickCount();
        for (uint32_t f = 0; f < n; f++) {
            cv::Mat img = wrap(&frames[f]);
            cv::buildOpticalFlowPyramid(img, next, win, (int)p->levels, true);
            if (!prev.empty() && !pts.empty()) {
                const int lv = sc->adaptive ? (int)mmm_cv_klt_levels_for(p->win_px, p->levels,
                                                                         sc->min_levels,
                                                                         sc->level_margin,
                                                                         motion)
                                            : full;
                const bool pred = sc->predict && std::isfinite(motion);
                if (pred) {
                    guess.resize(pts.size());
                    for (size_t i = 0; i < pts.size(); i++)
                        guess[i] = pts[i] + (hasv[i] ? vel[i] : vmed);
                }
                lk(pts, pred ? &guess : nullptr, fwd, bwd, st, stb, err, errb, lv);
                if (lv < full) { // failed points again at full depth, unpredicted
                    ridx.clear();
                    rpts.clear();
                    for (size_t i = 0; i < pts.size(); i++)
                        if (!st[i] || !stb[i] || cv::norm(bwd[i] - pts[i]) > sc->fb_max_px) {
                            ridx.push_back(i);
                            rpts.push_back(pts[i]);
                        }
                    if (!rpts.empty() &&
                        (float)rpts.size() >
                            sc->retry_ratio * fail_share * (float)pts.size() + 8.0f) {
                        lk(rpts, nullptr, rfwd, rbwd, rst, rstb, rerr, rerrb, full);
                        for (size_t j = 0; j < ridx.size(); j++) {
                            fwd[ridx[j]] = rfwd[j];
                            bwd[ridx[j]] = rbwd[j];
                            st[ridx[j]] = rst[j];
                            stb[ridx[j]] = rstb[j];
                        }
                    }
                }
                keep.clear();
                keepv.clear();
                keeph.clear();
                mot.clear();
                vxs.clear();
                vys.clear();
                for (size_t i = 0; i < pts.size(); i++) {
                    const cv::Point2f &q = fwd[i];
                    if (!st[i] || !stb[i] || q.x < 0 || q.y < 0 || q.x > img.cols - 1 ||
                        q.y > img.rows - 1 || cv::norm(bwd[i] - pts[i]) > sc->fb_max_px)
                        continue;
                    const cv::Point2f d = q - pts[i];
                    keep.push_back(q);
                    mot.push_back((float)cv::norm(pred ? q - guess[i] : d));
                    if (sc->predict) { // velocities only for the next frame's prediction
                        keepv.push_back(d);
                        keeph.push_back(1);
                        vxs.push_back(d.x);
                        vys.push_back(d.y);
                    }
                }
                fail_share = (float)(pts.size() - keep.size()) / (float)pts.size();
                pts.swap(keep);
                vel.swap(keepv);
                hasv.swap(keeph);
                vmed = cv::Point2f(0, 0);
                if (mot.size() >= 8) {
                    size_t k90 = (mot.size() * 9) / 10, k50 = mot.size() / 2;
                    std::nth_element(mot.begin(), mot.begin() + (long)k90, mot.end());
                    motion = mot[k90];
                    if (sc->predict) {
                        std::nth_element(vxs.begin(), vxs.begin() + (long)k50, vxs.end());
                        std::nth_element(vys.begin(), vys.begin() + (long)k50, vys.end());
                        vmed = cv::Point2f(vxs[k50], vys[k50]);
                    }
                } else {
                    motion = INFINITY;
                }
            }
            size_t nfree = sc->max_tracks - pts.size();
            if (nfree >= sc->refill_min_free) {
                mask.create(img.size(), CV_8UC1);
                mask.setTo(cv::Scalar(255));
                for (const cv::Point2f &q : pts)
                    cv::circle(mask, cv::Point((int)std::lround(q.x), (int)std::lround(q.y)),
                               (int)std::lround(p->min_distance_px), cv::Scalar(0), cv::FILLED);
                int want = (int)std::min<size_t>(nfree, p->max_corners);
                cv::goodFeaturesToTrack(img, corners, want, (double)p->quality,
                                        (double)p->min_distance_px, mask, (int)p->block_px,
                                        false, 0.04);
                pts.insert(pts.end(), corners.begin(), corners.end());
                if (sc->predict) {
                    vel.resize(pts.size(), cv::Point2f(0, 0));
                    hasv.resize(pts.size(), 0);
                }
            }
            live_sum += (double)pts.size();
            std::swap(prev, next);
        }
        *out_ms = (double)(cv::getTickCount() - t0) * 1000.0 / cv::getTickFrequency();
        *out_tracks_mean = live_sum / n;
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

/* ---- end klt ------------------------------------------------------------------------- */

/* ---- dnn ----------------------------------------------------------------------------- */

struct mmm_cv_dnn {
    cv::dnn::Net net;
    std::vector<cv::String> out_names;
    std::vector<cv::Mat> outs;
    cv::Mat blob;
    int input_px;
    int keep_aspect; // see mmm_cv_dnn_keep_aspect
    size_t max_dets;
    std::vector<cv::Rect2d> cand;
    std::vector<float> cand_score;
    std::vector<int> cand_class;
    std::vector<int> keep;
};

// Darknet weights: int32 major, minor, revision, then "seen" (int64 from version 0.2 on,
// else int32), then the float parameters of every convolution and batch-norm layer. A
// truncated or foreign weights file makes OpenCV read short without an error, so the size
// is checked against the parameters the cfg asks for.
static bool dnn_weights_size_ok(const char *path, const cv::dnn::Net &net)
{
    FILE *f = std::fopen(path, "rb");
    if (!f)
        return false;
    int32_t ver[3] = {0, 0, 0};
    bool ok = std::fread(ver, sizeof ver, 1, f) == 1;
    long size = -1;
    if (ok && std::fseek(f, 0, SEEK_END) == 0)
        size = std::ftell(f);
    std::fclose(f);
    if (!ok || size < 0)
        return false;
    const size_t header = 12 + ((ver[0] * 10 + ver[1]) >= 2 ? 8 : 4);
    size_t floats = 0;
    for (const cv::String &name : net.getLayerNames()) {
        cv::Ptr<cv::dnn::Layer> layer = net.getLayer(net.getLayerId(name));
        if (layer->type != "Convolution" && layer->type != "BatchNorm")
            continue;
        for (const cv::Mat &b : layer->blobs)
            floats += b.total();
    }
    return floats > 0 && (size_t)size == header + 4 * floats;
}

static bool dnn_readable(const char *path)
{
    FILE *f = std::fopen(path, "rb");
    if (!f)
        return false;
    int c = std::fgetc(f);
    std::fclose(f);
    return c != EOF;
}

mmm_status_t mmm_cv_dnn_create(const char *cfg_path, const char *weights_path, uint32_t input_px,
                               uint32_t max_dets, mmm_cv_dnn_t **out)
{
    mmm_cv_dnn_t *d = nullptr;
    try {
        if (!cfg_path || !weights_path || !out || input_px < 32 || input_px > 4096 ||
            input_px % 32 != 0 || max_dets == 0)
            return MMM_E_INVAL;
        if (!dnn_readable(cfg_path) || !dnn_readable(weights_path))
            return MMM_E_IO;
        d = new mmm_cv_dnn_t();
        d->input_px = (int)input_px;
        d->max_dets = max_dets;
        try {
            d->net = cv::dnn::readNetFromDarknet(cfg_path, weights_path);
        } catch (const cv::Exception &) {
            delete d;
            return MMM_E_DECODE;
        }
        if (d->net.empty() || !dnn_weights_size_ok(weights_path, d->net)) {
            delete d;
            return MMM_E_DECODE;
        }
        d->net.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
        d->net.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
        d->out_names = d->net.getUnconnectedOutLayersNames();
        d->cand.reserve(max_dets);
        d->cand_score.reserve(max_dets);
        d->cand_class.reserve(max_dets);
        d->keep.reserve(max_dets);
        // Warm-up on a blank frame: allocates the blobs once and proves the model runs.
        cv::Mat blank((int)input_px, (int)input_px, CV_8UC3, cv::Scalar(0, 0, 0));
        cv::dnn::blobFromImage(blank, d->blob, 1.0 / 255.0, cv::Size(d->input_px, d->input_px),
                               cv::Scalar(), true, false, CV_32F);
        try {
            d->net.setInput(d->blob);
            d->net.forward(d->outs, d->out_names);
        } catch (const cv::Exception &) {
            delete d;
            return MMM_E_DECODE;
        }
        for (const cv::Mat &o : d->outs)
            if (o.dims != 2 || o.cols < 5 || o.type() != CV_32F) {
                delete d;
                return MMM_E_DECODE;
            }
        *out = d;
        return MMM_OK;
    } catch (const std::bad_alloc &) {
        delete d;
        return MMM_E_NOMEM;
    } catch (...) {
        delete d;
        return MMM_E_BACKEND;
    }
}

void mmm_cv_dnn_keep_aspect(mmm_cv_dnn_t *d, int keep)
{
    if (d)
        d->keep_aspect = keep ? 1 : 0;
}

void mmm_cv_dnn_input_size(uint32_t input_px, int keep_aspect, uint32_t w, uint32_t h,
                           uint32_t *out_w, uint32_t *out_h)
{
    uint32_t a = input_px, b = input_px;
    if (keep_aspect && w && h && w != h) {
        const uint32_t lo = w < h ? w : h, hi = w < h ? h : w;
        uint64_t sh = ((uint64_t)input_px * lo + hi - 1) / hi;
        sh = (sh + 31) / 32 * 32;
        if (sh < 32)
            sh = 32;
        if (sh > input_px)
            sh = input_px;
        if (w > h)
            b = (uint32_t)sh;
        else
            a = (uint32_t)sh;
    }
    if (out_w)
        *out_w = a;
    if (out_h)
        *out_h = b;
}

static cv::Size dnn_input_size(const mmm_cv_dnn_t *d, uint32_t w, uint32_t h)
{
    uint32_t a = 0, b = 0;
    mmm_cv_dnn_input_size((uint32_t)d->input_px, d->keep_aspect, w, h, &a, &b);
    return cv::Size((int)a, (int)b);
}

void mmm_cv_dnn_destroy(mmm_cv_dnn_t *d)
{
    try {
        delete d;
    } catch (...) {
    }
}

mmm_status_t mmm_cv_dnn_detect(mmm_cv_dnn_t *d, const mmm_img_u8_t *bgr, float obj_thresh,
                               float nms_iou, mmm_cv_det_t *out, uint32_t cap, uint32_t *out_n,
                               uint32_t *out_over)
{
    try {
        if (!d || !view_ok(bgr) || bgr->channels != 3 || !out_n || !out_over || (cap && !out) ||
            !(obj_thresh >= 0) || !(nms_iou > 0 && nms_iou <= 1))
            return MMM_E_INVAL;
        *out_n = 0;
        *out_over = 0;
        cv::dnn::blobFromImage(wrap(bgr), d->blob, 1.0 / 255.0,
                               dnn_input_size(d, bgr->width, bgr->height), cv::Scalar(), true,
                               false, CV_32F);
        d->net.setInput(d->blob);
        d->net.forward(d->outs, d->out_names);
        const double W = bgr->width, H = bgr->height;
        d->cand.clear();
        d->cand_score.clear();
        d->cand_class.clear();
        uint32_t over = 0;
        for (const cv::Mat &o : d->outs) {
            for (int r = 0; r < o.rows; r++) {
                const float *row = o.ptr<float>(r);
                const float obj = row[4];
                if (!(obj >= obj_thresh))
                    continue;
                if (d->cand.size() >= d->max_dets) {
                    over++;
                    continue;
                }
                int best = -1;
                float bestp = -1.0f;
                for (int c = 5; c < o.cols; c++)
                    if (row[c] > bestp) {
                        bestp = row[c];
                        best = c - 5;
                    }
                const double cw = row[2] * W, ch = row[3] * H;
                d->cand.emplace_back(row[0] * W - cw / 2, row[1] * H - ch / 2, cw, ch);
                d->cand_score.push_back(obj);
                d->cand_class.push_back(best);
            }
        }
        d->keep.clear();
        if (!d->cand.empty())
            cv::dnn::NMSBoxes(d->cand, d->cand_score, obj_thresh, nms_iou, d->keep);
        uint32_t n = 0;
        for (int idx : d->keep) {
            if (n >= cap) {
                over++;
                continue;
            }
            const cv::Rect2d &b = d->cand[(size_t)idx];
            out[n].x_px = (float)b.x;
            out[n].y_px = (float)b.y;
            out[n].w_px = (float)b.width;
            out[n].h_px = (float)b.height;
            out[n].score = d->cand_score[(size_t)idx];
            out[n].class_id = d->cand_class[(size_t)idx];
            n++;
        }
        *out_n = n;
        *out_over = over;
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

/* ---- end dnn ------------------------------------------------------------------------- */

/* ---- draw ---------------------------------------------------------------------------- */

static bool draw_ok(const mmm_img_u8_mut_t *v)
{
    return v && v->data && v->width > 0 && v->height > 0 && (v->channels == 1 || v->channels == 3) &&
           v->stride >= v->width * v->channels;
}

static cv::Mat draw_wrap(mmm_img_u8_mut_t *v)
{
    return cv::Mat((int)v->height, (int)v->width, v->channels == 1 ? CV_8UC1 : CV_8UC3, v->data,
                   v->stride);
}

static cv::Scalar draw_colour(const uint8_t *bgr)
{
    return cv::Scalar(bgr[0], bgr[1], bgr[2]);
}

mmm_status_t mmm_cv_draw_line(mmm_img_u8_mut_t *img, float x0, float y0, float x1, float y1,
                              const uint8_t *bgr, int thickness)
{
    try {
        if (!draw_ok(img) || !bgr || thickness < 1 || !std::isfinite(x0) || !std::isfinite(y0) ||
            !std::isfinite(x1) || !std::isfinite(y1))
            return MMM_E_INVAL;
        cv::Mat m = draw_wrap(img);
        const int sh = 4; // sub-pixel bits
        cv::line(m, cv::Point((int)lround(x0 * 16), (int)lround(y0 * 16)),
                 cv::Point((int)lround(x1 * 16), (int)lround(y1 * 16)), draw_colour(bgr), thickness,
                 cv::LINE_AA, sh);
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_draw_circle(mmm_img_u8_mut_t *img, float x, float y, float r,
                                const uint8_t *bgr, int thickness)
{
    try {
        if (!draw_ok(img) || !bgr || !(r >= 0) || !std::isfinite(x) || !std::isfinite(y))
            return MMM_E_INVAL;
        cv::Mat m = draw_wrap(img);
        cv::circle(m, cv::Point((int)lround(x * 16), (int)lround(y * 16)), (int)lround(r * 16),
                   draw_colour(bgr), thickness < 0 ? cv::FILLED : thickness, cv::LINE_AA, 4);
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_draw_rect(mmm_img_u8_mut_t *img, float x, float y, float w, float h,
                              const uint8_t *bgr, int thickness)
{
    try {
        if (!draw_ok(img) || !bgr || !std::isfinite(x) || !std::isfinite(y) || !(w >= 0) ||
            !(h >= 0))
            return MMM_E_INVAL;
        cv::Mat m = draw_wrap(img);
        cv::rectangle(m, cv::Point((int)lround(x), (int)lround(y)),
                      cv::Point((int)lround(x + w), (int)lround(y + h)), draw_colour(bgr),
                      thickness < 0 ? cv::FILLED : thickness, cv::LINE_8);
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_draw_text(mmm_img_u8_mut_t *img, float x, float y, const char *text,
                              double scale, const uint8_t *bgr, int thickness)
{
    try {
        if (!draw_ok(img) || !bgr || !text || !(scale > 0) || thickness < 1)
            return MMM_E_INVAL;
        cv::Mat m = draw_wrap(img);
        cv::putText(m, text, cv::Point((int)lround(x), (int)lround(y)), cv::FONT_HERSHEY_SIMPLEX,
                    scale, draw_colour(bgr), thickness, cv::LINE_AA);
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

/* ---- end draw ------------------------------------------------------------------------ */

/* ---- cnn ----------------------------------------------------------------------------- */

struct mmm_cv_cnn {
    cv::dnn::Net own;          // empty when shared
    cv::dnn::Net *net;         // &own or the detector's net
    mmm_cv_cnn_params_t p;
    std::vector<cv::String> layer_names;
    int C, H, W;               // layer output shape
    uint32_t dim;
    cv::Mat blob, out, bgr, crop;
};

mmm_cv_cnn_params_t mmm_cv_cnn_params_default(void)
{
    mmm_cv_cnn_params_t p;
    std::memset(&p, 0, sizeof p);
    std::snprintf(p.layer, sizeof p.layer, "%s", "leaky_11");
    p.input_px = 256;
    p.pool = MMM_CV_CNN_POOL_MAX;
    p.grid = 2;
    return p;
}

static bool cnn_params_ok(const mmm_cv_cnn_params_t *p)
{
    return p && p->input_px >= 32 && p->input_px <= 1024 && p->input_px % 32 == 0 &&
           (p->pool == MMM_CV_CNN_POOL_SUM || p->pool == MMM_CV_CNN_POOL_MAX) && p->grid >= 1 &&
           p->grid <= MMM_CV_CNN_MAX_GRID && p->layer[0] != '\0' &&
           std::memchr(p->layer, '\0', sizeof p->layer) != nullptr;
}

static bool cnn_file_readable(const char *path)
{
    FILE *f = std::fopen(path, "rb");
    if (!f)
        return false;
    int ch = std::fgetc(f);
    std::fclose(f);
    return ch != EOF;
}

// A short or foreign weights file reads short silently in OpenCV: same size check as the
// dnn block's.
static bool cnn_weights_fit(const char *path, const cv::dnn::Net &net)
{
    return dnn_weights_size_ok(path, net);
}

// run the chosen layer once on a blank image and size the descriptor
static mmm_status_t cnn_setup(mmm_cv_cnn_t *c)
{
    c->layer_names = c->net->getLayerNames();
    bool found = false;
    for (const cv::String &n : c->layer_names)
        if (n == c->p.layer)
            found = true;
    if (!found)
        return MMM_E_INVAL;
    const int S = (int)c->p.input_px;
    cv::Mat blank(S, S, CV_8UC3, cv::Scalar(0, 0, 0));
    cv::dnn::blobFromImage(blank, c->blob, 1.0 / 255.0, cv::Size(S, S), cv::Scalar(), true,
                           false, CV_32F);
    try {
        c->net->setInput(c->blob);
        c->out = c->net->forward(c->p.layer);
    } catch (const cv::Exception &) {
        return MMM_E_DECODE;
    }
    if (c->out.dims != 4 || c->out.size[0] != 1 || c->out.type() != CV_32F)
        return MMM_E_INVAL; // not a feature map (e.g. a YOLO region output)
    c->C = c->out.size[1];
    c->H = c->out.size[2];
    c->W = c->out.size[3];
    if (c->C <= 0 || c->H < (int)c->p.grid || c->W < (int)c->p.grid)
        return MMM_E_INVAL;
    c->dim = (uint32_t)c->C * c->p.grid * c->p.grid;
    return MMM_OK;
}

mmm_status_t mmm_cv_cnn_create(const char *cfg_path, const char *weights_path,
                               const mmm_cv_cnn_params_t *p, mmm_cv_cnn_t **out)
{
    mmm_cv_cnn_t *c = nullptr;
    try {
        if (!cfg_path || !weights_path || !out || !cnn_params_ok(p))
            return MMM_E_INVAL;
        *out = nullptr;
        if (!cnn_file_readable(cfg_path) || !cnn_file_readable(weights_path))
            return MMM_E_IO;
        c = new mmm_cv_cnn_t();
        c->p = *p;
        try {
            c->own = cv::dnn::readNetFromDarknet(cfg_path, weights_path);
        } catch (const cv::Exception &) {
            delete c;
            return MMM_E_DECODE;
        }
        if (c->own.empty() || !cnn_weights_fit(weights_path, c->own)) {
            delete c;
            return MMM_E_DECODE;
        }
        c->own.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
        c->own.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
        c->net = &c->own;
        mmm_status_t st = cnn_setup(c);
        if (st != MMM_OK) {
            delete c;
            return st;
        }
        *out = c;
        return MMM_OK;
    } catch (const std::bad_alloc &) {
        delete c;
        return MMM_E_NOMEM;
    } catch (...) {
        delete c;
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_cnn_create_shared(mmm_cv_dnn_t *dnn, const mmm_cv_cnn_params_t *p,
                                      mmm_cv_cnn_t **out)
{
    mmm_cv_cnn_t *c = nullptr;
    try {
        if (!dnn || !out || !cnn_params_ok(p) || dnn->net.empty())
            return MMM_E_INVAL;
        *out = nullptr;
        c = new mmm_cv_cnn_t();
        c->p = *p;
        c->net = &dnn->net;
        mmm_status_t st = cnn_setup(c);
        if (st != MMM_OK) {
            delete c;
            return st;
        }
        *out = c;
        return MMM_OK;
    } catch (const std::bad_alloc &) {
        delete c;
        return MMM_E_NOMEM;
    } catch (...) {
        delete c;
        return MMM_E_BACKEND;
    }
}

void mmm_cv_cnn_destroy(mmm_cv_cnn_t *c)
{
    try {
        delete c;
    } catch (...) {
    }
}

uint32_t mmm_cv_cnn_dim(const mmm_cv_cnn_t *c) { return c ? c->dim : 0; }

const mmm_cv_cnn_params_t *mmm_cv_cnn_get_params(const mmm_cv_cnn_t *c) { return c ? &c->p : nullptr; }

uint32_t mmm_cv_cnn_layer_name(const mmm_cv_cnn_t *c, uint32_t k, char *buf, size_t n)
{
    try {
        if (!c)
            return 0;
        if (buf && n > 0 && k < c->layer_names.size())
            std::snprintf(buf, n, "%s", c->layer_names[k].c_str());
        return (uint32_t)c->layer_names.size();
    } catch (...) {
        return 0;
    }
}

mmm_status_t mmm_cv_cnn_describe(mmm_cv_cnn_t *c, const mmm_img_u8_t *img,
                                 const int32_t *roi_xywh, float *out, uint32_t cap)
{
    try {
        if (!c || !view_ok(img) || (img->channels != 1 && img->channels != 3) || !out ||
            cap < c->dim)
            return MMM_E_INVAL;
        cv::Mat src = wrap(img);
        if (roi_xywh) {
            const int64_t W = img->width, H = img->height;
            int64_t x0 = std::max<int64_t>(0, roi_xywh[0]), y0 = std::max<int64_t>(0, roi_xywh[1]);
            int64_t x1 = std::min<int64_t>(W, (int64_t)roi_xywh[0] + roi_xywh[2]);
            int64_t y1 = std::min<int64_t>(H, (int64_t)roi_xywh[1] + roi_xywh[3]);
            if (roi_xywh[2] <= 0 || roi_xywh[3] <= 0 || x1 <= x0 || y1 <= y0)
                return MMM_E_INVAL;
            src = src(cv::Rect((int)x0, (int)y0, (int)(x1 - x0), (int)(y1 - y0)));
        }
        const int S = (int)c->p.input_px;
        cv::resize(src, c->crop, cv::Size(S, S), 0, 0, cv::INTER_AREA);
        if (c->crop.channels() == 1)
            cv::cvtColor(c->crop, c->bgr, cv::COLOR_GRAY2BGR);
        else
            c->crop.copyTo(c->bgr);
        cv::dnn::blobFromImage(c->bgr, c->blob, 1.0 / 255.0, cv::Size(S, S), cv::Scalar(), true,
                               false, CV_32F);
        c->net->setInput(c->blob);
        c->out = c->net->forward(c->p.layer);
        if (c->out.dims != 4 || c->out.size[1] != c->C || c->out.size[2] != c->H ||
            c->out.size[3] != c->W || c->out.type() != CV_32F)
            return MMM_E_BACKEND;
        const int g = (int)c->p.grid;
        const bool use_max = c->p.pool == MMM_CV_CNN_POOL_MAX;
        double norm2 = 0;
        for (int ch = 0; ch < c->C; ch++) {
            const float *plane = c->out.ptr<float>(0, ch);
            for (int gy = 0; gy < g; gy++)
                for (int gx = 0; gx < g; gx++) {
                    const int ya = gy * c->H / g, yb = (gy + 1) * c->H / g;
                    const int xa = gx * c->W / g, xb = (gx + 1) * c->W / g;
                    double acc = use_max ? -HUGE_VAL : 0.0;
                    for (int y = ya; y < yb; y++)
                        for (int x = xa; x < xb; x++) {
                            const double v = plane[y * c->W + x];
                            acc = use_max ? std::max(acc, v) : acc + v;
                        }
                    out[((size_t)(gy * g + gx)) * (size_t)c->C + (size_t)ch] = (float)acc;
                    norm2 += acc * acc;
                }
        }
        const double inv = norm2 > 0 ? 1.0 / std::sqrt(norm2) : 0.0;
        for (uint32_t k = 0; k < c->dim; k++)
            out[k] = (float)(out[k] * inv);
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

/* ---- end cnn ------------------------------------------------------------------------- */

/* ---- orbpre -------------------------------------------------------------------------- */

struct mmm_cv_orbpre {
    mmm_cv_orbpre_params_t p;
    mmm_cv_orb_t *orb;
    cv::Ptr<cv::CLAHE> clahe;
    cv::Mat lut;  // gamma table (CV_8U 1x256), empty when gamma == 1
    cv::Mat gray; // BGR -> gray
    cv::Mat tmp;  // after gamma
    cv::Mat small; // dense mode: resized to grid_width
    cv::Mat out;  // after the mode
    cv::Mat f32, mu, mu2; // patchnorm scratch
    cv::Ptr<cv::ORB> dense; // dense mode: descriptors at given keypoints
    std::vector<cv::KeyPoint> grid; // dense mode: the grid of the last image size
    std::vector<cv::KeyPoint> kps;  // dense mode: the grid points inside the roi
    cv::Mat desc;
    int grid_w = 0, grid_h = 0;
};

static const int ORBPRE_DENSE_EDGE = 16; // px clear of the border; ORB pads its own image

static void orbpre_patchnorm(mmm_cv_orbpre_t *o, const cv::Mat &src, cv::Mat &dst)
{
    int k = (src.cols / 8) | 1;
    src.convertTo(o->f32, CV_32F);
    cv::GaussianBlur(o->f32, o->mu, cv::Size(k, k), 0, 0, cv::BORDER_REFLECT_101);
    cv::multiply(o->f32, o->f32, o->mu2);
    cv::GaussianBlur(o->mu2, o->mu2, cv::Size(k, k), 0, 0, cv::BORDER_REFLECT_101);
    dst.create(src.rows, src.cols, CV_8UC1);
    for (int y = 0; y < src.rows; y++) {
        const float *v = o->f32.ptr<float>(y), *m = o->mu.ptr<float>(y),
                    *m2 = o->mu2.ptr<float>(y);
        uint8_t *d = dst.ptr<uint8_t>(y);
        for (int x = 0; x < src.cols; x++) {
            float var = m2[x] - m[x] * m[x];
            float sd = std::sqrt(var > 1.0f ? var : 1.0f);
            d[x] = cv::saturate_cast<uint8_t>(128.0f + 40.0f * (v[x] - m[x]) / sd);
        }
    }
}

mmm_cv_orbpre_params_t mmm_cv_orbpre_params_default(void)
{
    mmm_cv_orbpre_params_t p;
    p.max_features = 1000;
    p.fast_threshold = 20;
    p.mode = MMM_CV_ORBPRE_NONE;
    p.clahe_clip = 2.0;
    p.clahe_tiles = 8;
    p.gamma = 1.0;
    p.grid_width = 0;
    p.grid_step = 4;
    return p;
}

mmm_cv_orbpre_params_t mmm_cv_orbpre_params_make(uint32_t max_features, int fast_threshold,
                                                 int mode, double clahe_clip,
                                                 uint32_t clahe_tiles, double gamma,
                                                 uint32_t grid_width, uint32_t grid_step)
{
    mmm_cv_orbpre_params_t p = mmm_cv_orbpre_params_default();
    p.max_features = max_features;
    p.fast_threshold = fast_threshold;
    p.mode = mode;
    p.clahe_clip = clahe_clip;
    if (clahe_tiles)
        p.clahe_tiles = clahe_tiles;
    if (gamma != 0)
        p.gamma = gamma;
    p.grid_width = grid_width;
    if (grid_step)
        p.grid_step = grid_step;
    return p;
}

static const char *const orbpre_mode_names[] = {"none", "equalize", "clahe", "patchnorm"};
static const int orbpre_nmodes = MMM_CV_ORBPRE_PATCHNORM + 1;

int mmm_cv_orbpre_mode_parse(const char *name, int *mode)
{
    if (!name || !mode)
        return 0;
    for (int i = 0; i < orbpre_nmodes; i++)
        if (!std::strcmp(name, orbpre_mode_names[i])) {
            *mode = i;
            return 1;
        }
    return 0;
}

const char *mmm_cv_orbpre_mode_name(int mode)
{
    return mode >= 0 && mode < orbpre_nmodes ? orbpre_mode_names[mode] : "?";
}

int mmm_cv_orbpre_grid_ok(uint32_t grid_width, uint32_t grid_step)
{
    return (grid_width == 0 ||
            (grid_width >= MMM_CV_ORBPRE_GRID_MIN_PX && grid_width <= MMM_CV_ORBPRE_GRID_MAX_PX)) &&
           grid_step >= 1 && grid_step <= MMM_CV_ORBPRE_STEP_MAX_PX;
}

void mmm_cv_orbpre_destroy(mmm_cv_orbpre_t *o)
{
    try {
        if (o)
            mmm_cv_orb_destroy(o->orb);
        delete o;
    } catch (...) {
    }
}

mmm_status_t mmm_cv_orbpre_create(const mmm_cv_orbpre_params_t *p, mmm_cv_orbpre_t **out)
{
    mmm_cv_orbpre_t *o = nullptr;
    try {
        if (!out || !p || p->max_features == 0 || p->fast_threshold <= 0 ||
            p->fast_threshold > 255 || p->mode < MMM_CV_ORBPRE_NONE ||
            p->mode > MMM_CV_ORBPRE_PATCHNORM ||
            !(p->clahe_clip >= 0 && p->clahe_clip <= 1000) || p->clahe_tiles < 1 ||
            p->clahe_tiles > 64 || !(p->gamma >= 0.05 && p->gamma <= 20) ||
            !mmm_cv_orbpre_grid_ok(p->grid_width, p->grid_step))
            return MMM_E_INVAL;
        *out = nullptr;
        o = new mmm_cv_orbpre_t();
        o->p = *p;
        if (p->grid_width) { // one level, patch 31, no detection: descriptors at our keypoints
            o->dense = cv::ORB::create((int)p->max_features, 1.2f, 1, ORBPRE_DENSE_EDGE, 0, 2,
                                       cv::ORB::HARRIS_SCORE, 31, p->fast_threshold);
        } else { // FAST corners: the plain extractor
            mmm_status_t st = mmm_cv_orb_create(p->max_features, p->fast_threshold, &o->orb);
            if (st != MMM_OK) {
                delete o;
                return st;
            }
        }
        if (p->mode == MMM_CV_ORBPRE_CLAHE)
            o->clahe = cv::createCLAHE(p->clahe_clip,
                                       cv::Size((int)p->clahe_tiles, (int)p->clahe_tiles));
        if (p->gamma != 1.0) {
            o->lut.create(1, 256, CV_8U);
            for (int v = 0; v < 256; v++)
                o->lut.at<uint8_t>(v) =
                    cv::saturate_cast<uint8_t>(255.0 * std::pow(v / 255.0, p->gamma));
        }
        *out = o;
        return MMM_OK;
    } catch (...) {
        mmm_cv_orbpre_destroy(o);
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_orbpre_apply(mmm_cv_orbpre_t *o, const mmm_img_u8_t *img, mmm_img_u8_t *out)
{
    try {
        if (!o || !out || !view_ok(img) || (img->channels != 1 && img->channels != 3))
            return MMM_E_INVAL;
        cv::Mat src = wrap(img);
        if (img->channels == 3) {
            cv::cvtColor(src, o->gray, cv::COLOR_BGR2GRAY);
            src = o->gray;
        }
        if (!o->lut.empty()) {
            cv::LUT(src, o->lut, o->tmp);
            src = o->tmp;
        }
        if (o->p.grid_width && (uint32_t)src.cols != o->p.grid_width) {
            int h = (int)(((int64_t)src.rows * o->p.grid_width + src.cols / 2) / src.cols);
            cv::resize(src, o->small, cv::Size((int)o->p.grid_width, h > 0 ? h : 1), 0, 0,
                       cv::INTER_AREA);
            src = o->small;
        }
        if (o->p.mode == MMM_CV_ORBPRE_PATCHNORM) {
            orbpre_patchnorm(o, src, o->out);
            src = o->out;
        } else if (o->p.mode == MMM_CV_ORBPRE_EQUALIZE) {
            cv::equalizeHist(src, o->out);
            src = o->out;
        } else if (o->p.mode == MMM_CV_ORBPRE_CLAHE) {
            o->clahe->apply(src, o->out);
            src = o->out;
        }
        if (src.data == img->data) {
            *out = *img;
        } else {
            *out = mmm_img_u8_t{(uint32_t)src.cols, (uint32_t)src.rows, (uint32_t)src.step[0], 1,
                                src.data};
        }
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_cv_orbpre_compute(mmm_cv_orbpre_t *o, const mmm_img_u8_t *img,
                                   const int32_t *roi_xywh, uint8_t *desc, float *xy_px,
                                   uint32_t cap, uint32_t *out_n)
{
    try {
        if (!o || !desc || !out_n)
            return MMM_E_INVAL;
        mmm_img_u8_t pre;
        mmm_status_t st = mmm_cv_orbpre_apply(o, img, &pre);
        if (st != MMM_OK)
            return st;
        if (!o->p.grid_width)
            return mmm_cv_orb_compute(o->orb, &pre, roi_xywh, desc, xy_px, cap, out_n);
        *out_n = 0;
        const int gw = (int)pre.width, gh = (int)pre.height, e = ORBPRE_DENSE_EDGE;
        if (gw != o->grid_w || gh != o->grid_h) { // the grid of this image size, made once
            o->grid.clear();
            for (int y = e; y < gh - e; y += (int)o->p.grid_step)
                for (int x = e; x < gw - e; x += (int)o->p.grid_step)
                    o->grid.emplace_back((float)x, (float)y, 31.0f, 0.0f, 0.0f, 0, -1);
            o->grid_w = gw;
            o->grid_h = gh;
        }
        const double sx = (double)img->width / gw, sy = (double)img->height / gh;
        o->kps.clear();
        for (const cv::KeyPoint &k : o->grid) {
            double x = (k.pt.x + 0.5) * sx - 0.5, y = (k.pt.y + 0.5) * sy - 0.5;
            if (roi_xywh && (x < roi_xywh[0] || y < roi_xywh[1] ||
                             x >= (double)roi_xywh[0] + roi_xywh[2] ||
                             y >= (double)roi_xywh[1] + roi_xywh[3]))
                continue;
            o->kps.push_back(k);
        }
        if (o->kps.empty())
            return MMM_OK;
        o->dense->compute(wrap(&pre), o->kps, o->desc);
        size_t n = std::min(o->kps.size(), (size_t)o->desc.rows);
        uint32_t m = (uint32_t)std::min<size_t>(n, cap);
        for (uint32_t j = 0; j < m; j++) {
            size_t i = n > cap ? (size_t)((uint64_t)j * n / cap) : j; // even subsample
            std::memcpy(desc + (size_t)j * 32, o->desc.ptr<uint8_t>((int)i), 32);
            if (xy_px) {
                xy_px[2 * j] = (float)((o->kps[i].pt.x + 0.5) * sx - 0.5);
                xy_px[2 * j + 1] = (float)((o->kps[i].pt.y + 0.5) * sy - 0.5);
            }
        }
        *out_n = m;
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

/* ---- end orbpre ---------------------------------------------------------------------- */

} // extern "C"
