// mmm_cv_draw.cpp - report figures over OpenCV drawing (mmm_cv_draw.h).
// Every entry point catches everything.
#include "mmm_cv_draw.h"

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>

extern "C" {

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

} // extern "C"
