/* mmm_segment_cli.h - the `--edges` path of mmm-segment (DESIGN §7, issue 5).
 *
 * tools/mmm-segment.c's main() handles `--graph` itself and hands every other command line
 * to mmm_segment_edges_main: read MMM_EDGES logs, build the trajectory-box graph, segment it
 * (multicut, equal or spectral), select the place classes, write the map file and the report.
 * A weak stub of this function lives with the solver; the strong definition is in
 * mmm_segment_cli.c (library mmm_offline).
 *
 * Thread-safety: one call at a time per process (it prints to stdout/stderr).
 * Allocates: heap, freed before return. */
#ifndef MMM_SEGMENT_CLI_H
#define MMM_SEGMENT_CLI_H

#ifdef __cplusplus
extern "C" {
#endif

/** Run mmm-segment on MMM_EDGES logs.
 *  @param[in] argc, argv  the full command line (argv[0] = program name); borrowed
 *  @return process exit code: 0 success, 1 runtime failure (message names file and offset),
 *          2 usage error. */
int mmm_segment_edges_main(int argc, char **argv);

#ifdef __cplusplus
}
#endif
#endif
