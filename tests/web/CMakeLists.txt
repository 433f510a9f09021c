# posecast-web's tests (docs/web.md, "Tests"):
#   web_test           posecast_web in-process: wire layout, per-browser queues, tokens, flags
#   WebBrowserTest     headless Debian chromium (puppeteer-core from npm, tests/web/package-lock.json,
#                      installed by scripts/setup.sh) against a real posecast-server fed by the
#                      simulated IS-900; exit 77 = skipped (no browser here; never in CI)
#   WebSkeletonModelProvenanceTest  server/data/cmu_skeleton_model.skm is what posecast-db learns
#                      from the CMU ASF files (skipped without ../shared/data)
if(NOT TARGET posecast-web)
  return()
endif()

posecast_add_test(web_test
  SOURCES web_unit_test.cc
  LIBS posecast_web posecast::client posecast::proto
  LABELS web)
target_include_directories(web_test PRIVATE ${PROJECT_SOURCE_DIR}/client_sdk/web/src
                                                 ${PROJECT_SOURCE_DIR}/client_sdk/src)

if(TARGET posecast-server AND TARGET posecast-agent AND TARGET posecast_synth)
  find_package(nlohmann_json 3 REQUIRED)
  add_executable(web_test_helper web_test_helper.cc)
  target_link_libraries(web_test_helper PRIVATE posecast::client posecast::synth
                        nlohmann_json::nlohmann_json)
  posecast_target_defaults(web_test_helper)

  find_program(POSECAST_NODE node)
  if(POSECAST_NODE)
    add_test(NAME WebBrowserTest
             COMMAND ${POSECAST_NODE} --test --test-concurrency=1
                     ${CMAKE_CURRENT_SOURCE_DIR}/browser_test.mjs)
    set_tests_properties(WebBrowserTest PROPERTIES
      LABELS "web;browser;e2e"
      SKIP_RETURN_CODE 77
      TIMEOUT 600
      RUN_SERIAL TRUE
      ENVIRONMENT
        "POSECAST_SERVER_BIN=$<TARGET_FILE:posecast-server>;POSECAST_AGENT_BIN=$<TARGET_FILE:posecast-agent>;POSECAST_WEB_BIN=$<TARGET_FILE:posecast-web>;POSECAST_WEB_HELPER_BIN=$<TARGET_FILE:web_test_helper>;POSECAST_WEB_TEST_OUT=${CMAKE_CURRENT_BINARY_DIR}/browser")
  endif()
endif()

if(TARGET posecast-db)
  add_test(NAME WebSkeletonModelProvenanceTest
           COMMAND ${CMAKE_COMMAND} -DPOSECAST_DB=$<TARGET_FILE:posecast-db>
                   -DCORPUS=${POSECAST_SHARED_DATA}/cmu/subjects
                   -DCOMMITTED=${PROJECT_SOURCE_DIR}/server/data/cmu_skeleton_model.skm
                   -DOUT=${CMAKE_CURRENT_BINARY_DIR}/cmu_skeleton_model.skm
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/skeleton_model_provenance.cmake)
  set_tests_properties(WebSkeletonModelProvenanceTest PROPERTIES LABELS "web;data;e2e"
                       SKIP_REGULAR_EXPRESSION "SKIPPED")
endif()
