/* mmm_vpc_cnn_internal.h - pieces shared by the two CNN classifiers (not installed). */
#ifndef MMM_VPC_CNN_INTERNAL_H
#define MMM_VPC_CNN_INTERNAL_H

#include "mmm_vpc_cnn.h"

/** 1 when the extra can drive a CNN classifier (network, dim, temperature, crop grid). */
int mmm_vpc_cnn_extra_ok(const mmm_vpc_cnn_extra_t *e);

/** Dot product of two n-float vectors (cosine of L2-normalised descriptors). */
float mmm_vpc_cnn_dot(const float *a, const float *b, uint32_t n);

#endif
