# is900_test: posecast::is900, the IS-900 protocol library (decoder, status record, clock, links,
# device, emulator, raw-recording decoding, a real pty end to end in one process).
posecast_add_test(is900_test
  SOURCES clock_test.cc decoder_test.cc device_test.cc frame_transform_test.cc protocol_test.cc
          pty_e2e_test.cc status_record_test.cc
          ${PROJECT_SOURCE_DIR}/tests/core/alloc_counter_test.cc
  LIBS posecast::is900
  LABELS is900)
target_include_directories(is900_test PRIVATE ${PROJECT_SOURCE_DIR}/tests)
