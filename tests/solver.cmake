# Tests of the multicut solver (offline/mmm_mc, mmm_gaec, mmm_kl).
mmm_add_test(test_mc SOURCES test_mc.c LIBS mmm_solver LABELS unit TIMEOUT 300)
mmm_add_test(test_gaec SOURCES test_gaec.c LIBS mmm_solver LABELS unit)
mmm_add_test(test_kl SOURCES test_kl.c LIBS mmm_solver LABELS unit)
mmm_add_test(test_graphcli SOURCES test_graphcli.c LIBS mmm_graphcli LABELS unit)
