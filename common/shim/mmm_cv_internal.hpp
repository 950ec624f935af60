// mmm_cv_internal.hpp - helpers shared by the OpenCV shim .cpp files (img, orb, klt, dnn):
// wrap an mmm_img_u8 view as a cv::Mat without copying, and check a view. Private: C++ only,
// never installed, never included from a .h.
#ifndef MMM_CV_INTERNAL_HPP
#define MMM_CV_INTERNAL_HPP

#include "mmm_img.h"

#include <opencv2/core.hpp>

#include <cstdint>

namespace {

inline int cv_type(uint32_t channels)
{
    return channels == 1 ? CV_8UC1 : channels == 3 ? CV_8UC3 : channels == 4 ? CV_8UC4 : -1;
}

inline cv::Mat wrap(const mmm_img_u8_t *v)
{
    return cv::Mat((int)v->height, (int)v->width, cv_type(v->channels),
                   const_cast<uint8_t *>(v->data), v->stride);
}

inline cv::Mat wrap(mmm_img_u8_mut_t *v)
{
    return cv::Mat((int)v->height, (int)v->width, cv_type(v->channels), v->data, v->stride);
}

inline bool view_ok(const mmm_img_u8_t *v)
{
    return v && v->data && v->width && v->height && cv_type(v->channels) >= 0 &&
           v->stride >= v->width * v->channels;
}

inline bool view_ok(const mmm_img_u8_mut_t *v)
{
    return v && v->data && v->width && v->height && cv_type(v->channels) >= 0 &&
           v->stride >= v->width * v->channels;
}

} // namespace

#endif
