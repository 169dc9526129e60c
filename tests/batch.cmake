# Batch asset pipelines (tools/batch.mk, tools/batch-slurm.sh): shell tests over the
# built tools. The Slurm one starts a single-node cluster on localhost (root and Debian's
# slurmctld, slurmd, munge, installed by tools/dev setup) and skips (77) without it.
foreach(what make slurm)
  add_test(NAME test_batch_${what} COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/test_batch_${what}.sh)
  set_tests_properties(test_batch_${what} PROPERTIES TIMEOUT 400 SKIP_RETURN_CODE 77 LABELS batch
    ENVIRONMENT "SVO_SOURCE_DIR=${PROJECT_SOURCE_DIR};SVO_BINARY_DIR=${PROJECT_BINARY_DIR}")
endforeach()
