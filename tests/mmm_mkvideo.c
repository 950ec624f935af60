/* mmm_mkvideo: test helper (not installed) that writes a video with the FFmpeg shim's writer,
 * from a folder of images (sorted by name, all one size) or from the test pattern, optionally
 * with an audio track and a data track, like a GoPro or phone recording.
 *   mmm_mkvideo [--images DIR] [--frames N] [--size WxH] --codec C [--container F]
 *               [--fps F] [--audio] [--data] [--faststart] -o FILE
 * Used to make the fuzz seeds and real-footage clips for mmm-import video. */
#include <dirent.h>
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mmm_av.h"
#include "mmm_cv_img.h"

static const char *const k_prog = "mmm_mkvideo";

static void usage(FILE *f)
{
    fprintf(f, "usage: %s [--images DIR] [--frames N] [--size WxH] --codec C [--container F]\n"
               "                   [--fps F] [--gop G] [--audio] [--data] [--faststart] -o FILE\n"
               "Writes a video (FFmpeg encoder C, e.g. libx264 mpeg4 mjpeg ffv1) from the images\n"
               "of DIR (sorted by name, all one size) or N frames of a test pattern (default 30,\n"
               "64x48); --audio adds a tone track, --data a data track (gpmd in MP4/MOV, a\n"
               "subtitle in MKV). Exit 0 ok, 1 failure, 2 usage.\n", k_prog);
}

static int cmp(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

int main(int argc, char **argv)
{
    static const struct option opts[] = {
        {"images", required_argument, NULL, 'i'}, {"frames", required_argument, NULL, 'n'},
        {"size", required_argument, NULL, 's'},   {"codec", required_argument, NULL, 'c'},
        {"container", required_argument, NULL, 'f'}, {"fps", required_argument, NULL, 'r'},
        {"gop", required_argument, NULL, 'g'},    {"audio", no_argument, NULL, 'a'},
        {"data", no_argument, NULL, 'd'},         {"faststart", no_argument, NULL, 'F'},
        {"output", required_argument, NULL, 'o'}, {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0}};
    mmm_av_writer_config_t wc = {0};
    wc.width_px = 64;
    wc.height_px = 48;
    wc.fps = 30;
    const char *dir = NULL;
    long frames = 30;
    int c;
    while ((c = getopt_long(argc, argv, "o:h", opts, NULL)) != -1) {
        switch (c) {
        case 'i': dir = optarg; break;
        case 'n': frames = strtol(optarg, NULL, 10); break;
        case 's':
            if (sscanf(optarg, "%ux%u", &wc.width_px, &wc.height_px) != 2) {
                usage(stderr);
                return 2;
            }
            break;
        case 'c': wc.codec = optarg; break;
        case 'f': wc.container = optarg; break;
        case 'r': wc.fps = (int32_t)strtol(optarg, NULL, 10); break;
        case 'g': wc.gop = (int32_t)strtol(optarg, NULL, 10); break;
        case 'a': wc.extra_audio = 1; break;
        case 'd': wc.extra_data = 1; break;
        case 'F': wc.faststart = 1; break;
        case 'o': wc.path = optarg; break;
        case 'h': usage(stdout); return 0;
        default: usage(stderr); return 2;
        }
    }
    if (!wc.codec || !wc.path || frames < 1 || wc.fps < 1) {
        usage(stderr);
        return 2;
    }
    char **names = NULL;
    size_t nn = 0;
    if (dir) {
        DIR *d = opendir(dir);
        if (!d) {
            fprintf(stderr, "%s: error: %s: cannot open folder\n", k_prog, dir);
            return 1;
        }
        struct dirent *e;
        while ((e = readdir(d)) != NULL) {
            if (e->d_name[0] == '.')
                continue;
            names = realloc(names, (nn + 1) * sizeof *names);
            size_t l = strlen(dir) + strlen(e->d_name) + 2;
            names[nn] = malloc(l);
            snprintf(names[nn++], l, "%s/%s", dir, e->d_name);
        }
        closedir(d);
        if (!nn) {
            fprintf(stderr, "%s: error: %s: no files\n", k_prog, dir);
            return 1;
        }
        qsort(names, nn, sizeof *names, cmp);
        frames = (long)nn;
        mmm_img_u8_mut_t im;
        if (mmm_cv_imread(names[0], 3, &im) != MMM_OK) {
            fprintf(stderr, "%s: error: %s: cannot read\n", k_prog, names[0]);
            return 1;
        }
        wc.width_px = im.width & ~1u;
        wc.height_px = im.height & ~1u;
        free(im.data);
    }
    wc.tb_num = 1;
    wc.tb_den = wc.fps;
    mmm_av_backend_verbosity(1);
    mmm_av_writer_t *w = NULL;
    if (mmm_av_writer_open(&wc, mmm_log_stderr, (void *)k_prog, &w) != MMM_OK)
        return 1;
    uint8_t *rgb = malloc((size_t)wc.width_px * wc.height_px * 3);
    int rc = 0;
    for (long i = 0; i < frames && rgb; i++) {
        if (dir) {
            mmm_img_u8_mut_t im;
            if (mmm_cv_imread(names[i], 3, &im) != MMM_OK || im.width < wc.width_px ||
                im.height < wc.height_px) {
                fprintf(stderr, "%s: error: %s: cannot read, or smaller than the first\n",
                        k_prog, names[i]);
                rc = 1;
                break;
            }
            for (uint32_t y = 0; y < wc.height_px; y++)
                for (uint32_t x = 0; x < wc.width_px; x++) {
                    const uint8_t *s = im.data + (size_t)y * im.stride + x * 3;
                    uint8_t *o = rgb + ((size_t)y * wc.width_px + x) * 3;
                    o[0] = s[2]; /* BGR -> RGB */
                    o[1] = s[1];
                    o[2] = s[0];
                }
            free(im.data);
        } else {
            for (uint32_t y = 0; y < wc.height_px; y++)
                for (uint32_t x = 0; x < wc.width_px; x++) {
                    uint8_t *o = rgb + ((size_t)y * wc.width_px + x) * 3;
                    o[0] = (uint8_t)(30 + 3 * x);
                    o[1] = (uint8_t)(30 + 4 * y);
                    o[2] = (uint8_t)(40 + (i * 37) % 180);
                }
        }
        mmm_img_u8_t v = {wc.width_px, wc.height_px, wc.width_px * 3, 3, rgb};
        if ((wc.extra_audio || wc.extra_data) &&
            mmm_av_writer_extra(w, i * 1000000 / wc.fps) != MMM_OK) {
            rc = 1;
            break;
        }
        if (mmm_av_writer_frame(w, &v, i) != MMM_OK) {
            rc = 1;
            break;
        }
    }
    if (mmm_av_writer_close(w, rc == 0) != MMM_OK)
        rc = 1;
    free(rgb);
    for (size_t i = 0; i < nn; i++)
        free(names[i]);
    free(names);
    if (rc == 0)
        fprintf(stderr, "%s: %s: %ld frames %ux%u %s at %d fps%s%s\n", k_prog, wc.path, frames,
                wc.width_px, wc.height_px, wc.codec, wc.fps, wc.extra_audio ? " +audio" : "",
                wc.extra_data ? " +data" : "");
    return rc;
}
