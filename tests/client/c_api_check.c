/* Compiled as C (not C++) so that the test proves posecast_c.h is a usable C header; the
 * C++ test calls these and checks the results. */
#include <stddef.h>
#include <string.h>

#include "posecast/client/posecast_c.h"

int posecast_c_check_null_arguments(void) {
  posecast_client* client = (posecast_client*)1;
  posecast_client_options options;
  if (posecast_connect(NULL, &client) != POSECAST_ERROR_INVALID_ARGUMENT) return 1;
  if (client != NULL) return 2; /* out is cleared on failure */
  if (strstr(posecast_last_error(), "options is NULL") == NULL) return 3;
  posecast_client_options_init(&options);
  if (posecast_connect(&options, &client) != POSECAST_ERROR_INVALID_ARGUMENT) return 4;
  if (strstr(posecast_last_error(), "options.server is empty") == NULL) return 5;
  if (posecast_connect(&options, NULL) != POSECAST_ERROR_INVALID_ARGUMENT) return 6;
  posecast_client_destroy(NULL);
  posecast_subscription_destroy(NULL);
  posecast_skeleton_destroy(NULL);
  posecast_actor_list_destroy(NULL);
  return 0;
}

int posecast_c_check_unreachable(const char* server, int timeout_ms) {
  posecast_client* client = NULL;
  posecast_client_options options;
  posecast_status status;
  posecast_client_options_init(&options);
  options.server = server;
  options.connect_timeout_ms = timeout_ms;
  status = posecast_connect(&options, &client);
  if (client != NULL) return -1;
  return (int)status;
}
