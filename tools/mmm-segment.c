/* mmm-segment - offline segmentation (DESIGN §7).
 *
 * main() only dispatches: a command line holding `--graph` goes to mmm_segment_graph_main
 * (solve one plain multicut instance, offline/mmm_graphcli.h); every other command line goes
 * to mmm_segment_edges_main (MMM_EDGES logs -> map; offline/mmm_segment_cli.h). Until the
 * --edges path is built (offline/mmm_segment_cli.c in target mmm_offline; tools/segment.cmake
 * then defines MMM_HAVE_SEGMENT_CLI), a weak stub below stands in for it. */
#include <stdio.h>
#include <string.h>

#include "mmm_graphcli.h"
#include "mmm_segment_cli.h"

#ifndef MMM_HAVE_SEGMENT_CLI
__attribute__((weak)) int mmm_segment_edges_main(int argc, char **argv)
{
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--help") == 0 || strcmp(argv[i], "-h") == 0) {
            printf("Usage: mmm-segment --graph FILE [--labels OUT] [--threads N] [--no-kl]\n"
                   "       mmm-segment --edges LOG ... (not built yet)\n"
                   "See mmm-segment --graph x --help for the --graph options.\n");
            return 0;
        }
        if (strcmp(argv[i], "--version") == 0)
            return mmm_segment_graph_main(argc, argv);
    }
    fprintf(stderr, "mmm-segment: error: --edges mode not built yet\n");
    return 1;
}
#endif

int main(int argc, char **argv)
{
    if (mmm_segment_has_graph_opt(argc, argv))
        return mmm_segment_graph_main(argc, argv);
    return mmm_segment_edges_main(argc, argv);
}
