// mmm_cv_klt.cpp - pyramidal LK + Shi-Tomasi over OpenCV, and the bare benchmark reference
// (mmm_cv_klt.h). Every entry point catches everything.
#include "mmm_cv_klt.h"
#include "mmm_cv_internal.hpp"

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

extern "C" {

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

} // extern "C"
