/* mmm_vpc_cnn_internal.h - pieces shared by the two CNN classifiers (not installed). */
#ifndef MMM_VPC_CNN_INTERNAL_H
#define MMM_VPC_CNN_INTERNAL_H

#include "mmm_vpc_cnn.h"

/** 1 when the extra can drive a CNN classifier (network, dim, temperature, crop grid). */
int mmm_vpc_cnn_extra_ok(const mmm_vpc_cnn_extra_t *e);

/** Dot product of two n-float vectors (cosine of L2-normalised descriptors). */
float mmm_vpc_cnn_dot(const float *a, const float *b, uint32_t n);

/** mmm-cnn's scoring after the live crops are described (score() = describe + this).
 *  @param[in,out] self   the classifier's state (mmm_vpc_t.self of an "mmm-cnn" instance)
 *  @param[in]  qdesc     nq * dim L2-normalised crop descriptors; borrowed
 *  @param[in]  nq        crops, 1 .. MMM_VPC_CNN_MAX_CROPS
 *  @param[out] image_scores  map->m.nimages scores >= 0
 *  @return MMM_OK, MMM_E_INVAL (NULL, nq out of range). Allocates: never. */
MMM_NODISCARD mmm_status_t mmm_vpc_mmmcnn_score_desc(void *self, const float *qdesc, uint32_t nq,
                                                     float *image_scores);

/** Frames mmm-cnn scored as "none of the classes" (hard: all zero; soft: b >= best) since
 *  init (self of an "mmm-cnn" instance). */
uint64_t mmm_vpc_mmmcnn_none_frames(const void *self);

#endif
