/* mmm_synth_internal.h - world queries for tests of mmm_synth (never installed).
 * Allocates: never. */
#ifndef MMM_SYNTH_INTERNAL_H
#define MMM_SYNTH_INTERNAL_H

#include "mmm_synth.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Kinds of world objects. */
enum {
    MMM_SYNTH_FACADE = 0,
    MMM_SYNTH_SIGN = 1,
    MMM_SYNTH_POLE = 2,
    MMM_SYNTH_BOX = 3,
    MMM_SYNTH_TREE = 4,
    MMM_SYNTH_KINDS = 5
};

/** A live world object as the current season places it. */
typedef struct mmm_synth_object_info {
    uint32_t id;          /**< world object id */
    uint32_t kind;        /**< MMM_SYNTH_FACADE ... */
    double centre_m[3];   /**< centre of the object's visible content (x, y, z), world m */
    double width_m;       /**< plane width, m */
    double height_m;      /**< plane height, m */
    int present;          /**< 0 when this season removed it */
} mmm_synth_object_info_t;

/** Look up a live object (one of the segments currently held around the camera).
 *  @return MMM_OK, MMM_E_INVAL (no live object with that id). */
MMM_NODISCARD mmm_status_t mmm_synth_find_object(const mmm_synth_t *s, uint32_t id,
                                                 mmm_synth_object_info_t *out);

/** Project a world point with the camera at pose (x, y, yaw at cam_height_m).
 *  @param[out] u_px, v_px  image coordinates; @param[out] depth_m  depth along the optical axis
 *  Allocates: never. */
void mmm_synth_project(const mmm_synth_t *s, const mmm_synth_pose_t *pose, const double p_m[3],
                       double *u_px, double *v_px, double *depth_m);

/** Exact route pose at route distance s_m (must lie within the route pieces held now:
 *  a few tens of metres behind the camera to view_dist_m ahead).
 *  @return MMM_OK, MMM_E_INVAL (outside the held pieces). */
MMM_NODISCARD mmm_status_t mmm_synth_route_pose(mmm_synth_t *s, double s_m,
                                                mmm_synth_pose_t *out);

/** Number of live world objects now, and of objects drawn in the last frame. */
uint32_t mmm_synth_live_objects(const mmm_synth_t *s);
uint32_t mmm_synth_drawn_objects(const mmm_synth_t *s);

/** Largest texture-arena use of any segment so far, bytes; *cap = the per-segment budget;
 *  *dropped = objects left out because a segment's budget was exhausted (either may be NULL). */
size_t mmm_synth_arena_peak(const mmm_synth_t *s, size_t *cap, uint64_t *dropped);

#ifdef __cplusplus
}
#endif
#endif
