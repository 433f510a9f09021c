/* The same through the C API, for engines that bind C: count the poses of an actor for a few
 * seconds with a callback, then print what arrived.
 *
 *   posecast-example-c-client 127.0.0.1:50051 alice
 */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "posecast/client/posecast_c.h"

struct counter {
  long poses;
  double latency_sum_s;
};

static void on_pose(const posecast_pose* pose, void* user_data) {
  struct counter* c = (struct counter*)user_data;
  c->poses += 1;
  c->latency_sum_s += pose->latency_s;
}

int main(int argc, char** argv) {
  posecast_client_options options;
  posecast_subscribe_options subscribe;
  posecast_client* client = NULL;
  posecast_subscription* subscription = NULL;
  posecast_skeleton* skeleton = NULL;
  struct counter counter = {0, 0.0};
  struct timespec pause = {3, 0};
  posecast_status status;

  if (argc < 3) {
    fprintf(stderr, "usage: %s HOST:PORT ACTOR\n", argv[0]);
    return 2;
  }
  posecast_client_options_init(&options);
  options.server = argv[1];
  options.token = getenv("POSECAST_TOKEN");
  status = posecast_connect(&options, &client);
  if (status != POSECAST_OK) {
    fprintf(stderr, "connect: %s: %s\n", posecast_status_name(status), posecast_last_error());
    return 1;
  }
  if (posecast_get_skeleton(client, "", &skeleton) == POSECAST_OK) {
    printf("reference skeleton: %d joints, %d DOFs\n", posecast_skeleton_num_joints(skeleton),
           posecast_skeleton_num_dofs(skeleton));
    posecast_skeleton_destroy(skeleton);
  }
  posecast_subscribe_options_init(&subscribe);
  subscribe.actor = argv[2];
  status = posecast_subscribe(client, &subscribe, on_pose, &counter, &subscription);
  if (status != POSECAST_OK) {
    fprintf(stderr, "subscribe: %s: %s\n", posecast_status_name(status), posecast_last_error());
    posecast_client_destroy(client);
    return 1;
  }
  nanosleep(&pause, NULL);
  posecast_subscription_destroy(subscription); /* no callback runs after this returns */
  printf("%ld poses, mean latency %.3f ms\n", counter.poses,
         counter.poses > 0 ? counter.latency_sum_s * 1e3 / counter.poses : 0.0);
  posecast_client_destroy(client);
  return 0;
}
