/* Compiled as C: the take calls of posecast_c.h used from plain C. */
#include "tests/client/c_api_takes_check.h"

#include <stddef.h>
#include <string.h>

static void copy_text(char* dst, size_t size, const char* src) {
  if (src == NULL) src = "";
  strncpy(dst, src, size - 1);
  dst[size - 1] = '\0';
}

void c_takes_check(const char* server, const char* token, const char* actor, const char* bvh_path,
                   void (*publish)(void*), void* context, c_takes_summary* out) {
  posecast_client_options options;
  posecast_client* client = NULL;
  char* take = NULL;
  char* again = NULL;
  memset(out, 0, sizeof(*out));
  posecast_client_options_init(&options);
  options.server = server;
  options.token = token;
  options.rpc_timeout_ms = 30000;
  out->connect = posecast_connect(&options, &client);
  if (out->connect != POSECAST_OK) return;
  out->start_null = posecast_take_start(client, NULL, NULL, &take);
  out->start = posecast_take_start(client, actor, "c-take", &take);
  copy_text(out->take, sizeof(out->take), take);
  out->start_again = posecast_take_start(client, actor, NULL, &again);
  copy_text(out->start_again_error, sizeof(out->start_again_error), posecast_last_error());
  out->download_recording = posecast_take_download(client, "c-take", "motion.bvh", bvh_path, NULL);
  publish(context);
  out->stop = posecast_take_stop(client, "c-take", &out->frames, &out->dropped);
  out->download = posecast_take_download(client, "c-take", "motion.bvh", bvh_path, &out->bytes);
  out->delete_take = posecast_take_delete(client, "c-take");
  out->delete_again = posecast_take_delete(client, "c-take");
  copy_text(out->delete_again_error, sizeof(out->delete_again_error), posecast_last_error());
  posecast_free(take);
  posecast_free(again);
  posecast_client_destroy(client);
}
