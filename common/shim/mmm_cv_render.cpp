// mmm_cv_render.cpp - rendering for the synthetic world over OpenCV (mmm_cv_render.h).
// Every entry point catches everything.
#include "mmm_cv_render.h"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

extern "C" {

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

} // extern "C"
