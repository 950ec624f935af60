// mmm_cv_orb.cpp - FAST ORB, dense ORB and the photometric preprocessing over OpenCV
// (mmm_cv_orb.h). Every entry point catches everything.
#include "mmm_cv_orb.h"
#include "mmm_cv_internal.hpp"

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

extern "C" {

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
