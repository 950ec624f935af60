/* mmm_graphcli.h - the `--graph` path of mmm-segment (DESIGN §7): solve one plain multicut
 * instance (../shared/multicut/README.md format, .gz read through gzip) and print
 *   objective=%.6f components=%u time_ms=%.1f [more key=value figures]
 * on stdout; `--labels OUT` writes one label per vertex and line (atomically).
 *
 * Usage: mmm-segment --graph FILE [--labels OUT] [--threads N] [--no-kl] [--kl-outer N]
 *                    [-q] [-v] [-h|--help] [--version]
 * Thread-safety: one call at a time per process (prints to stdout/stderr).
 * Allocates: heap, freed before return. */
#ifndef MMM_GRAPHCLI_H
#define MMM_GRAPHCLI_H

#ifdef __cplusplus
extern "C" {
#endif

/** Run the --graph path.
 *  @param[in] argc, argv  the full command line (argv[0] = program name); borrowed
 *  @return exit code: 0 success, 1 runtime failure (file/line named on stderr), 2 usage error. */
int mmm_segment_graph_main(int argc, char **argv);

/** 1 when argv holds a `--graph` option (`--graph FILE` or `--graph=FILE`), else 0. */
int mmm_segment_has_graph_opt(int argc, char **argv);

#ifdef __cplusplus
}
#endif
#endif
