/* mmm_vpc_ocd.h - the MMM-OCD place classifier (issue 19) behind the mmm_vpc.h interface.
 *
 *   "ocd"  the paper's object-class detector path: a tiny YOLOv3 fine-tuned so that its
 *          classes are the map's segment classes (mmm-ocdtrain) runs on the live image;
 *          the classes whose best detection (objectness x class probability) reaches
 *          thresh form the bag of classes, looked up in the map's inverted file; image
 *          score = sum over the bag's classes it holds of idf(c) = log(1 + nimages /
 *          class_nimages[c]) (as "index"). An empty bag scores all zero (a flat update).
 *
 * Data from mmm_vpc_config_t.extra, an mmm_vpc_ocd_extra_t (the tools fill it:
 * localizer/mmm_ocdtool.h). The detector is a shim object owned by the caller; the
 * classifier keeps a pointer and runs it from score().
 * Allocates: never (state from the classifier block; OpenCV allocates inside the shim, the
 * documented exception of mmm_cv_dnn.h). */
#ifndef MMM_VPC_OCD_H
#define MMM_VPC_OCD_H

#include <stdint.h>

#include "mmm_cv_dnn.h"
#include "mmm_vpc.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Data and settings of the ocd classifier (mmm_vpc_config_t.extra). */
typedef struct mmm_vpc_ocd_extra {
    mmm_cv_dnn_t *net;   /**< fine-tuned detector, classes = the map's; kept */
    float thresh;        /**< bag threshold on the detection score, (0, 1] */
    size_t model_bytes;  /**< bytes of the map's own part of the detector, the trained head
                              convolutions (the backbone is the mapper's tiny YOLO, shared;
                              as mmm-cnn counts prototypes, not the network) */
} mmm_vpc_ocd_extra_t;

/** The last query's per-class best detection scores (nclasses floats; view valid until
 *  the next score call), or NULL for another classifier. For tests and diagnostics. */
const float *mmm_vpc_ocd_class_scores(const mmm_vpc_t *v);

extern const mmm_vpc_ops_t mmm_vpc_ops_ocd;

#ifdef __cplusplus
}
#endif
#endif
