/* mmm-segment - offline segmentation (DESIGN §7).
 *
 * main() only dispatches: a command line holding `--graph` goes to mmm_segment_graph_main
 * (solve one plain multicut instance, mmm-segment-graph.c); every other command line goes to
 * mmm_segment_edges_main (MMM_EDGES logs -> map, mmm-segment-edges.c). */
#include "mmm-segment.h"

int main(int argc, char **argv)
{
    if (mmm_segment_has_graph_opt(argc, argv))
        return mmm_segment_graph_main(argc, argv);
    return mmm_segment_edges_main(argc, argv);
}
