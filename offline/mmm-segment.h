/* mmm-segment.h - the program mmm-segment's own parts (never installed, not a library):
 *   mmm-segment.c        main(): dispatch on `--graph`
 *   mmm-segment-graph.c  the `--graph` path: solve one plain multicut instance
 *                        (../shared/multicut/README.md format, .gz read through gzip), print
 *                        objective=%.6f components=%u time_ms=%.1f [more key=value figures];
 *                        `--labels OUT` writes one label per vertex and line (atomically)
 *   mmm-segment-edges.c  the `--edges` path: read MMM_EDGES logs, build the trajectory-box
 *                        graph, segment it (multicut, equal or spectral), select the place
 *                        classes, write the map file and the report (DESIGN §7)
 * The logic both paths run lives in the libraries mmm_solver and mmm_offline; these files
 * parse arguments, print and map statuses to exit codes. test_graphcli runs the --graph path
 * in process through the object library mmm_segment_prog.
 *
 * Thread-safety: one call at a time per process (they print to stdout/stderr).
 * Allocates: heap, freed before return. */
#ifndef MMM_SEGMENT_PROG_H
#define MMM_SEGMENT_PROG_H

#ifdef __cplusplus
extern "C" {
#endif

/** Run the --graph path.
 *  Usage: mmm-segment --graph FILE [--labels OUT] [--threads N] [--no-kl] [--kl-outer N]
 *                     [-q] [-v] [-h|--help] [--version]
 *  @param[in] argc, argv  the full command line (argv[0] = program name); borrowed
 *  @return exit code: 0 success, 1 runtime failure (file/line named on stderr), 2 usage error. */
int mmm_segment_graph_main(int argc, char **argv);

/** 1 when argv holds a `--graph` option (`--graph FILE` or `--graph=FILE`), else 0. */
int mmm_segment_has_graph_opt(int argc, char **argv);

/** Run mmm-segment on MMM_EDGES logs (every command line without `--graph`).
 *  @param[in] argc, argv  the full command line (argv[0] = program name); borrowed
 *  @return process exit code: 0 success, 1 runtime failure (message names file and offset),
 *          2 usage error. */
int mmm_segment_edges_main(int argc, char **argv);

#ifdef __cplusplus
}
#endif
#endif
