/* mmm_plot.c - see mmm_plot.h. */
#include "mmm_plot.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mmm_cv_img.h"

#define PW 720
#define PH 480

/* 5x7 glyphs, one byte per row, bit 4 = leftmost column */
typedef struct glyph {
    char c;
    uint8_t row[7];
} glyph_t;

static const glyph_t k_font[] = {
    {'0', {14, 17, 19, 21, 25, 17, 14}}, {'1', {4, 12, 4, 4, 4, 4, 14}},
    {'2', {14, 17, 1, 2, 4, 8, 31}},     {'3', {30, 1, 1, 14, 1, 1, 30}},
    {'4', {2, 6, 10, 18, 31, 2, 2}},     {'5', {31, 16, 30, 1, 1, 17, 14}},
    {'6', {6, 8, 16, 30, 17, 17, 14}},   {'7', {31, 1, 2, 4, 8, 8, 8}},
    {'8', {14, 17, 17, 14, 17, 17, 14}}, {'9', {14, 17, 17, 15, 1, 2, 12}},
    {'%', {24, 25, 2, 4, 8, 19, 3}},     {'-', {0, 0, 0, 31, 0, 0, 0}},
    {'.', {0, 0, 0, 0, 0, 12, 12}},      {'>', {8, 4, 2, 1, 2, 4, 8}},
    {'A', {14, 17, 17, 31, 17, 17, 17}}, {'B', {30, 17, 17, 30, 17, 17, 30}},
    {'C', {14, 17, 16, 16, 16, 17, 14}}, {'D', {28, 18, 17, 17, 17, 18, 28}},
    {'E', {31, 16, 16, 30, 16, 16, 31}}, {'F', {31, 16, 16, 30, 16, 16, 16}},
    {'G', {14, 17, 16, 23, 17, 17, 15}}, {'H', {17, 17, 17, 31, 17, 17, 17}},
    {'I', {14, 4, 4, 4, 4, 4, 14}},      {'K', {17, 18, 20, 24, 20, 18, 17}},
    {'L', {16, 16, 16, 16, 16, 16, 31}}, {'M', {17, 27, 21, 21, 17, 17, 17}},
    {'N', {17, 17, 25, 21, 19, 17, 17}}, {'O', {14, 17, 17, 17, 17, 17, 14}},
    {'P', {30, 17, 17, 30, 16, 16, 16}}, {'R', {30, 17, 17, 30, 20, 18, 17}},
    {'S', {15, 16, 16, 14, 1, 1, 30}},   {'T', {31, 4, 4, 4, 4, 4, 4}},
    {'U', {17, 17, 17, 17, 17, 17, 14}}, {'V', {17, 17, 17, 17, 17, 10, 4}},
    {'W', {17, 17, 17, 21, 21, 21, 10}}, {'X', {17, 17, 10, 4, 10, 17, 17}},
    {'Y', {17, 17, 10, 4, 4, 4, 4}},     {'Q', {14, 17, 17, 17, 21, 18, 13}},
    {'J', {7, 2, 2, 2, 2, 18, 12}},      {'Z', {31, 1, 2, 4, 8, 16, 31}},
};

static void put(uint8_t *img, int x, int y, const uint8_t *c)
{
    if (x < 0 || y < 0 || x >= PW || y >= PH)
        return;
    uint8_t *p = img + ((size_t)y * PW + (size_t)x) * 3;
    p[0] = c[0];
    p[1] = c[1];
    p[2] = c[2];
}

static void line(uint8_t *img, int x0, int y0, int x1, int y1, const uint8_t *c, int thick,
                 int dashed)
{
    int dx = abs(x1 - x0), dy = abs(y1 - y0), n = dx > dy ? dx : dy;
    for (int i = 0; i <= n; i++) {
        if (dashed && (i / 6) % 2)
            continue;
        double t = n ? (double)i / n : 0;
        int x = (int)lround(x0 + t * (x1 - x0)), y = (int)lround(y0 + t * (y1 - y0));
        for (int a = -thick / 2; a <= thick / 2; a++)
            for (int b = -thick / 2; b <= thick / 2; b++)
                put(img, x + a, y + b, c);
    }
}

static void text(uint8_t *img, int x, int y, const char *s, const uint8_t *c, int scale)
{
    for (; *s; s++, x += 6 * scale) {
        char ch = *s;
        if (ch >= 'a' && ch <= 'z')
            ch = (char)(ch - 'a' + 'A');
        const glyph_t *g = NULL;
        for (size_t k = 0; k < sizeof k_font / sizeof k_font[0]; k++)
            if (k_font[k].c == ch)
                g = &k_font[k];
        if (!g)
            continue;
        for (int r = 0; r < 7; r++)
            for (int q = 0; q < 5; q++)
                if (g->row[r] & (1 << (4 - q)))
                    for (int a = 0; a < scale; a++)
                        for (int b = 0; b < scale; b++)
                            put(img, x + q * scale + a, y + r * scale + b, c);
    }
}

mmm_status_t mmm_plot_topx_png(const char *path, const uint32_t *xs, uint32_t nx,
                               const mmm_plot_series_t *s, uint32_t ns, const char *title)
{
    if (!path || !xs || nx == 0 || (ns && !s) || ns > MMM_PLOT_MAX_SERIES)
        return MMM_E_INVAL;
    uint8_t *img = malloc((size_t)PW * PH * 3);
    if (!img)
        return MMM_E_NOMEM;
    memset(img, 255, (size_t)PW * PH * 3);
    const uint8_t black[3] = {0, 0, 0}, grid[3] = {215, 215, 215};
    int L = 70, R = PW - 170, T = 50, B = PH - 60;
    for (int k = 0; k <= 5; k++) { /* y grid every 20 % */
        int y = B - (B - T) * k / 5;
        line(img, L, y, R, y, grid, 1, 0);
        char lab[8];
        snprintf(lab, sizeof lab, "%d%%", 20 * k);
        text(img, L - 8 - 6 * 2 * (int)strlen(lab), y - 7, lab, black, 2);
    }
    for (uint32_t i = 0; i < nx; i++) {
        int x = nx > 1 ? L + (R - L) * (int)i / (int)(nx - 1) : (L + R) / 2;
        line(img, x, T, x, B, grid, 1, 0);
        char lab[16];
        snprintf(lab, sizeof lab, "%u", xs[i]);
        text(img, x - 6 * (int)strlen(lab), B + 10, lab, black, 2);
    }
    line(img, L, B, R, B, black, 2, 0);
    line(img, L, T, L, B, black, 2, 0);
    text(img, (L + R) / 2 - 30, PH - 25, "TOP-X", black, 2);
    if (title)
        text(img, L, 15, title, black, 2);
    for (uint32_t k = 0; k < ns; k++) {
        int px = 0, py = 0;
        for (uint32_t i = 0; i < nx; i++) {
            int x = nx > 1 ? L + (R - L) * (int)i / (int)(nx - 1) : (L + R) / 2;
            double v = s[k].y[i];
            if (!(v >= 0))
                v = 0;
            if (v > 1)
                v = 1;
            int y = B - (int)lround((B - T) * v);
            if (i > 0)
                line(img, px, py, x, y, s[k].bgr, 3, s[k].dashed);
            for (int a = -4; a <= 4; a++)
                for (int b = -4; b <= 4; b++)
                    put(img, x + a, y + b, s[k].bgr);
            px = x;
            py = y;
        }
        int ly = T + 10 + 30 * (int)k;
        line(img, R + 15, ly + 6, R + 45, ly + 6, s[k].bgr, 3, s[k].dashed);
        text(img, R + 52, ly, s[k].label ? s[k].label : "", black, 2);
    }
    mmm_img_u8_t v = {PW, PH, PW * 3, 3, img};
    mmm_status_t st = mmm_cv_imwrite(path, &v);
    free(img);
    return st;
}

mmm_status_t mmm_plot_route_png(const char *path, const double *s_true_m, const double *s_said_m,
                                const uint8_t *truth_has_class, uint32_t n, double route_m,
                                double correct_m, const char *title)
{
    if (!path || !s_true_m || !s_said_m || n == 0 || !(route_m > 0) || !(correct_m >= 0))
        return MMM_E_INVAL;
    uint8_t *img = malloc((size_t)PW * PH * 3);
    if (!img)
        return MMM_E_NOMEM;
    memset(img, 255, (size_t)PW * PH * 3);
    const uint8_t black[3] = {0, 0, 0}, grid[3] = {215, 215, 215}, band[3] = {250, 225, 200},
                  good[3] = {40, 160, 40}, bad[3] = {40, 40, 220}, none[3] = {150, 150, 150};
    int L = 80, R = PW - 30, T = 50, B = PH - 60;
    if (truth_has_class)
        for (uint32_t i = 0; i < n; i++) {
            if (!truth_has_class[i] || !isfinite(s_true_m[i]))
                continue;
            int x = L + (int)lround((R - L) * s_true_m[i] / route_m);
            line(img, x, T, x, B, band, 1, 0);
        }
    for (int k = 0; k <= 4; k++) { /* grid at quarters of the route */
        int y = B - (B - T) * k / 4, x = L + (R - L) * k / 4;
        line(img, L, y, R, y, grid, 1, 0);
        line(img, x, T, x, B, grid, 1, 0);
        char lab[16];
        snprintf(lab, sizeof lab, "%.0f", route_m * k / 4);
        text(img, L - 8 - 6 * 2 * (int)strlen(lab), y - 7, lab, black, 2);
        text(img, x - 6 * (int)strlen(lab), B + 10, lab, black, 2);
    }
    line(img, L, B, R, T, black, 1, 0);
    line(img, L, B, R, B, black, 2, 0);
    line(img, L, T, L, B, black, 2, 0);
    text(img, (L + R) / 2 - 150, PH - 25, "TRUE ROUTE POSITION M", black, 2);
    if (title)
        text(img, L, 15, title, black, 2);
    for (uint32_t i = 0; i < n; i++) {
        if (!isfinite(s_true_m[i]))
            continue;
        int x = L + (int)lround((R - L) * s_true_m[i] / route_m);
        int y;
        const uint8_t *c;
        if (!isfinite(s_said_m[i])) {
            y = B - 3;
            c = none;
        } else {
            double v = s_said_m[i] < 0 ? 0 : s_said_m[i] > route_m ? route_m : s_said_m[i];
            y = B - (int)lround((B - T) * v / route_m);
            c = fabs(s_said_m[i] - s_true_m[i]) <= correct_m ? good : bad;
        }
        for (int a = -2; a <= 2; a++)
            for (int b = -2; b <= 2; b++)
                put(img, x + a, y + b, c);
    }
    mmm_img_u8_t v = {PW, PH, PW * 3, 3, img};
    mmm_status_t st = mmm_cv_imwrite(path, &v);
    free(img);
    return st;
}
