# Tests of the synthetic route world (tools/mmm_synth, mmm-synth, mmm-contact).
mmm_add_test(test_synth SOURCES test_synth.c LIBS mmm_synth mmm_shim_cv LABELS unit TIMEOUT 900)
add_dependencies(test_synth mmm-synth mmm-contact)
