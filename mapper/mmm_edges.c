#include "mmm_edges.h"

#include <math.h>
#include <string.h>

static float clampf(float v, float lo, float hi)
{
    return v < lo ? lo : v > hi ? hi : v;
}

float mmm_edges_weight(const mmm_box_det_t *box, float x_px, float y_px,
                       mmm_edges_scheme_t scheme, float floor)
{
    if (!(x_px >= box->x_px && x_px <= box->x_px + box->w_px && y_px >= box->y_px &&
          y_px <= box->y_px + box->h_px))
        return 0.0f;
    float score = clampf(box->score, floor, 1.0f);
    float cx = box->x_px + 0.5f * box->w_px, cy = box->y_px + 0.5f * box->h_px;
    float ax = 1.0f - fabsf(2.0f * (x_px - cx) / box->w_px);
    float ay = 1.0f - fabsf(2.0f * (y_px - cy) / box->h_px);
    float cen = clampf(ax < ay ? ax : ay, floor, 1.0f);
    float w;
    switch (scheme) {
    case MMM_EDGES_UNIFORM:
        w = 1.0f;
        break;
    case MMM_EDGES_SCORE:
        w = score;
        break;
    case MMM_EDGES_CENTRALITY:
        w = cen;
        break;
    default:
        w = score * cen;
        break;
    }
    return clampf(w, floor, 1.0f);
}

mmm_status_t mmm_edges_build(const mmm_klt_t *klt, const mmm_box_det_t *boxes, uint32_t nboxes,
                             mmm_edges_scheme_t scheme, float floor, mmm_edge_t *out,
                             uint32_t cap, uint32_t *out_n, uint32_t *out_dropped)
{
    if (!klt || (nboxes && !boxes) || (cap && !out) || !out_n || !out_dropped ||
        !(floor > 0.0f && floor <= 1.0f))
        return MMM_E_INVAL;
    uint32_t n = 0, dropped = 0;
    const uint32_t nslots = mmm_klt_capacity(klt);
    for (uint32_t b = 0; b < nboxes; b++) {
        for (uint32_t s = 0; s < nslots; s++) {
            uint64_t id = klt->id[s];
            if (!id)
                continue;
            float w = mmm_edges_weight(&boxes[b], klt->x_px[s], klt->y_px[s], scheme, floor);
            if (w <= 0.0f)
                continue;
            if (n == cap) {
                dropped++;
                continue;
            }
            out[n].track_id = id;
            out[n].box_index = b;
            out[n].weight = w;
            out[n].x_px = klt->x_px[s];
            out[n].y_px = klt->y_px[s];
            n++;
        }
    }
    *out_n = n;
    *out_dropped = dropped;
    return dropped ? MMM_E_FULL : MMM_OK;
}

mmm_status_t mmm_edges_scheme_parse(const char *name, mmm_edges_scheme_t *out)
{
    if (!name || !out)
        return MMM_E_INVAL;
    if (!strcmp(name, "score_centrality") || !strcmp(name, "default"))
        *out = MMM_EDGES_SCORE_CENTRALITY;
    else if (!strcmp(name, "uniform"))
        *out = MMM_EDGES_UNIFORM;
    else if (!strcmp(name, "score"))
        *out = MMM_EDGES_SCORE;
    else if (!strcmp(name, "centrality"))
        *out = MMM_EDGES_CENTRALITY;
    else
        return MMM_E_INVAL;
    return MMM_OK;
}
