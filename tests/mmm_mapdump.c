/* mmm_mapdump.c - test helper: a map file as the C reader (mmm_map_read) sees it, as JSON.
 *
 * Prints every field of the decoded mmm_msg_map_t under its own name, plus the tables the
 * reader derives (entry_class, entry_begin, inv_begin, desc_begin); descriptors as hex
 * strings, packed_classes as one hex string, doubles with 17 and floats with 9 significant
 * digits (exact round trip). python/tests compares the Python reader (python/mmm/mapfile.py)
 * against this output. A map the reader refuses: its message on stderr, exit 1. */
#include <stdio.h>
#include <string.h>

#include "mmm_map.h"

static void put_i32s(const char *name, const int32_t *v, int32_t n)
{
    printf(",\n\"%s\": [", name);
    for (int32_t i = 0; i < n; i++)
        printf("%s%d", i ? ", " : "", (int)v[i]);
    printf("]");
}

static void put_u32s(const char *name, const uint32_t *v, int32_t n)
{
    printf(",\n\"%s\": [", name);
    for (int32_t i = 0; i < n; i++)
        printf("%s%u", i ? ", " : "", (unsigned)v[i]);
    printf("]");
}

static void put_f64s(const char *name, const double *v, int32_t n)
{
    printf(",\n\"%s\": [", name);
    for (int32_t i = 0; i < n; i++)
        printf("%s%.17g", i ? ", " : "", v[i]);
    printf("]");
}

static void put_hex(const uint8_t *p, size_t n)
{
    putchar('"');
    for (size_t i = 0; i < n; i++)
        printf("%02x", p[i]);
    putchar('"');
}

int main(int argc, char **argv)
{
    if (argc != 2 || !strcmp(argv[1], "--help") || !strcmp(argv[1], "-h")) {
        fprintf(argc == 2 ? stdout : stderr,
                "usage: mmm-mapdump MAP\n"
                "Prints the map as mmm_map_read decodes it, as JSON (test helper).\n");
        return argc == 2 ? 0 : 2;
    }
    mmm_map_t *map = NULL;
    char err[600];
    if (mmm_map_read(argv[1], &map, err, sizeof err) != MMM_OK) {
        fprintf(stderr, "mmm-mapdump: error: %s\n", err);
        return 1;
    }
    const mmm_msg_map_t *m = &map->m;
    printf("{\"utime_created\": %lld", (long long)m->utime_created);
    printf(",\n\"format_version\": %d, \"image_width_px\": %d, \"image_height_px\": %d",
           m->format_version, m->image_width_px, m->image_height_px);
    printf(",\n\"route_length_m\": %.17g, \"spacing_m\": %.17g", m->route_length_m, m->spacing_m);
    printf(",\n\"nimages\": %d", m->nimages);
    printf(",\n\"image_utime\": [");
    for (int32_t i = 0; i < m->nimages; i++)
        printf("%s%lld", i ? ", " : "", (long long)m->image_utime[i]);
    printf("]");
    put_f64s("image_s_m", m->image_s_m, m->nimages);
    put_f64s("image_x_m", m->image_x_m, m->nimages);
    put_f64s("image_y_m", m->image_y_m, m->nimages);
    put_i32s("image_nentries", m->image_nentries, m->nimages);
    printf(",\n\"nclasses\": %d, \"class_bits\": %d, \"nentries\": %d", m->nclasses,
           m->class_bits, m->nentries);
    printf(",\n\"packed_classes\": ");
    put_hex(m->packed_classes, (size_t)m->packed_bytes);
    printf(",\n\"entry_box_px\": [");
    for (int32_t k = 0; k < m->nentries; k++)
        printf("%s[%d, %d, %d, %d]", k ? ", " : "", m->entry_box_px[k][0], m->entry_box_px[k][1],
               m->entry_box_px[k][2], m->entry_box_px[k][3]);
    printf("]");
    put_i32s("class_nimages", m->class_nimages, m->nclasses);
    put_i32s("class_ntrajectories", m->class_ntrajectories, m->nclasses);
    put_i32s("inv_images", m->inv_images, m->ninv);
    put_i32s("class_ndesc", m->class_ndesc, m->nclasses);
    printf(",\n\"desc\": [");
    for (int32_t k = 0; k < m->ndesc; k++) {
        printf("%s", k ? ", " : "");
        put_hex(m->desc[k], MMM_MAP_DESC_BYTES);
    }
    printf("]");
    put_i32s("desc_image", m->desc_image, m->ndesc_image);
    printf(",\n\"proto_dim\": %d", m->proto_dim);
    put_i32s("proto_class", m->proto_class, m->nproto);
    printf(",\n\"proto\": [");
    for (int32_t k = 0; k < m->nproto; k++) {
        printf("%s[", k ? ", " : "");
        for (int32_t j = 0; j < m->proto_dim; j++)
            printf("%s%.9g", j ? ", " : "", (double)m->proto[k][j]);
        printf("]");
    }
    printf("]");
    put_i32s("proto_image", m->proto_image, m->nproto_image);
    printf(",\n\"orb_pre_mode\": %d, \"orb_clahe_clip\": %.17g, \"orb_clahe_tiles\": %d",
           m->orb_pre_mode, m->orb_clahe_clip, m->orb_clahe_tiles);
    printf(",\n\"orb_gamma\": %.17g, \"orb_grid_width_px\": %d, \"orb_grid_step_px\": %d",
           m->orb_gamma, m->orb_grid_width_px, m->orb_grid_step_px);
    printf(",\n\"cnn_layer\": \"");
    for (const char *c = m->cnn_layer ? m->cnn_layer : ""; *c; c++)
        if (*c == '"' || *c == '\\')
            printf("\\%c", *c);
        else if ((unsigned char)*c < 0x20)
            printf("\\u%04x", (unsigned char)*c);
        else
            putchar(*c);
    printf("\", \"cnn_input_px\": %d, \"cnn_pool\": %d, \"cnn_grid\": %d", m->cnn_input_px,
           m->cnn_pool, m->cnn_grid);
    printf(",\n\"bg_desc\": [");
    for (int32_t k = 0; k < m->nbg_desc; k++) {
        printf("%s", k ? ", " : "");
        put_hex(m->bg_desc[k], MMM_MAP_DESC_BYTES);
    }
    printf("]");
    printf(",\n\"bg_proto\": [");
    for (int32_t k = 0; k < m->nbg_proto; k++) {
        printf("%s[", k ? ", " : "");
        for (int32_t j = 0; j < m->proto_dim; j++)
            printf("%s%.9g", j ? ", " : "", (double)m->bg_proto[k][j]);
        printf("]");
    }
    printf("]");
    /* format 7: the int8 prototypes' dimension and scales (their rows are proto / bg_proto,
     * expanded by the reader) */
    printf(",\n\"proto_qdim\": %d", m->proto_qdim);
    printf(",\n\"proto_qscale\": [");
    for (int32_t k = 0; k < m->nproto_qscale; k++)
        printf("%s%.9g", k ? ", " : "", (double)m->proto_qscale[k]);
    printf("]");
    put_u32s("entry_class", map->entry_class, m->nentries);
    put_u32s("entry_begin", map->entry_begin, m->nimages + 1);
    put_u32s("inv_begin", map->inv_begin, m->nclasses + 1);
    put_u32s("desc_begin", map->desc_begin, m->nclasses + 1);
    printf("}\n");
    mmm_map_free(map);
    return 0;
}
