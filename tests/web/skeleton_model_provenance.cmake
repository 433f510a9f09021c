# The committed skeleton model (server/data/README.md) is exactly what
# `posecast-db skeleton-model` learns from the CMU subjects' ASF files. Skipped without them (the
# test's SKIP_REGULAR_EXPRESSION matches "SKIPPED").
if(NOT EXISTS ${CORPUS})
  message("WebSkeletonModelProvenanceTest: SKIPPED: no corpus at ${CORPUS}")
  return()
endif()
execute_process(COMMAND ${POSECAST_DB} skeleton-model --out ${OUT} ${CORPUS}
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "posecast-db skeleton-model failed (${rc}): ${err}")
endif()
file(READ ${OUT} learnt)
file(READ ${COMMITTED} committed)
if(NOT learnt STREQUAL committed)
  message(FATAL_ERROR "${COMMITTED} is not what 'posecast-db skeleton-model --out MODEL ${CORPUS}' "
                      "writes now (${OUT}): learn it again and update server/data/README.md")
endif()
string(REGEX MATCH "\"subjects\": ([0-9]+)" _ "${learnt}")
message("WebSkeletonModelProvenanceTest: the committed model is the one learnt from ${CMAKE_MATCH_1} subjects")
