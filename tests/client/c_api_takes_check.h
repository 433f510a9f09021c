/* The take calls of the C API driven from C (c_api_takes_check.c), so that the test proves the
 * declarations are usable from C; takes_test.cc checks the results. */
#ifndef POSECAST_TESTS_CLIENT_C_API_TAKES_CHECK_H_
#define POSECAST_TESTS_CLIENT_C_API_TAKES_CHECK_H_

#include <stdint.h>

#include "posecast/client/posecast_c.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct c_takes_summary {
  posecast_status connect;
  posecast_status start_null; /* actor NULL */
  posecast_status start;      /* `actor`, named "c-take" */
  char take[64];
  posecast_status start_again; /* the actor is being recorded */
  char start_again_error[512];
  posecast_status download_recording; /* while it records */
  posecast_status stop;
  uint64_t frames;
  uint64_t dropped;
  posecast_status download;
  uint64_t bytes;
  posecast_status delete_take;
  posecast_status delete_again;
  char delete_again_error[512];
} c_takes_summary;

/* Connects to `server` with `token`; starts a take of `actor`, calls `publish(context)` (which
 * makes the actor synthesise poses), stops, downloads motion.bvh to `bvh_path`, deletes. */
void c_takes_check(const char* server, const char* token, const char* actor, const char* bvh_path,
                   void (*publish)(void*), void* context, c_takes_summary* out);

#ifdef __cplusplus
}
#endif

#endif /* POSECAST_TESTS_CLIENT_C_API_TAKES_CHECK_H_ */
