/* The posecast client SDK's C API, for game engines and languages that bind C (plain C99
 * declarations; link the C++ library posecast_client).
 *
 * Handles are opaque and owned by the caller: every posecast_*_create/connect/subscribe/get has a
 * matching *_destroy. Every function that can fail returns a posecast_status; on failure
 * posecast_last_error() gives a message for the calling thread (valid until that thread's next
 * posecast call). Units follow the wire protocol: metres, radians, world Y up, quaternions
 * (w, x, y, z), timestamps in ns since the Unix epoch.
 *
 * Threading: a client may be used from any thread. Pose callbacks run on SDK threads, one at a
 * time per subscription; the pose and everything it points to are valid only during the call,
 * and a callback must not destroy its own subscription. */
#ifndef POSECAST_CLIENT_POSECAST_C_H_
#define POSECAST_CLIENT_POSECAST_C_H_

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef enum posecast_status {
  POSECAST_OK = 0,
  POSECAST_ERROR_INVALID_ARGUMENT = 1, /* a null pointer, empty string or bad option */
  POSECAST_ERROR_NOT_FOUND = 2,        /* unknown actor */
  POSECAST_ERROR_UNAVAILABLE = 3,      /* server unreachable */
  POSECAST_ERROR_UNAUTHENTICATED = 4,  /* missing or wrong token */
  POSECAST_ERROR_PERMISSION_DENIED = 5,
  POSECAST_ERROR_TIMEOUT = 6,      /* deadline exceeded, or nothing arrived in time */
  POSECAST_ERROR_OUT_OF_RANGE = 7, /* an index past the end */
  POSECAST_ERROR_FINISHED = 8,     /* the subscription ended (see posecast_last_error) */
  POSECAST_ERROR_WRONG_MODE = 9,   /* pop on a callback subscription */
  POSECAST_ERROR_INTERNAL = 10
} posecast_status;

typedef struct posecast_client posecast_client;
typedef struct posecast_subscription posecast_subscription;
typedef struct posecast_skeleton posecast_skeleton;
typedef struct posecast_actor_list posecast_actor_list;

typedef struct posecast_vec3 {
  double x, y, z;
} posecast_vec3;

typedef struct posecast_quat {
  double w, x, y, z;
} posecast_quat;

/* p_world = rotation * p_local + translation_m */
typedef struct posecast_transform {
  posecast_quat rotation;
  posecast_vec3 translation_m;
} posecast_transform;

typedef struct posecast_client_options {
  const char* server;          /* "host:port", required */
  const char* token;           /* bearer token or NULL */
  int use_tls;                 /* nonzero: TLS */
  const char* root_ca_pem;     /* NULL: system roots */
  const char* client_cert_pem; /* NULL, or with client_key_pem: mutual TLS */
  const char* client_key_pem;
  const char* server_name_override; /* NULL: the host in `server` */
  int rpc_timeout_ms;               /* unary call deadline */
  int connect_timeout_ms;           /* posecast_connect waits this long for the server */
} posecast_client_options;

typedef struct posecast_subscribe_options {
  const char* actor;            /* required */
  int global_transforms;        /* nonzero: fill posecast_pose.global_joints */
  int server_global_transforms; /* nonzero: the server sends them (else client-side FK) */
  int wait_for_actor;           /* nonzero: subscribe before the actor's first frame */
  int pull_queue_capacity;      /* pull mode: poses kept (oldest dropped), > 0 */
} posecast_subscribe_options;

typedef struct posecast_pose {
  const char* actor;
  uint64_t sequence;
  const double* dof_values; /* num_dofs values, skeleton DOF order */
  int num_dofs;
  posecast_transform root;
  const posecast_transform* global_joints; /* num_global_joints (0 unless requested) */
  int num_global_joints;
  int sites_valid;
  int prior_only;
  uint64_t missed;  /* poses lost by this subscriber since its previous pose */
  double latency_s; /* client receive time - capture time */
  int64_t capture_ns;
  int64_t received_ns;
  int64_t solved_ns;
  int64_t sent_ns;
  int64_t client_received_ns;
} posecast_pose;

typedef struct posecast_subscription_stats {
  uint64_t poses;
  uint64_t server_missed;
  uint64_t pull_dropped;
  int reconnects;
  int connected;
  int finished;
} posecast_subscription_stats;

typedef void (*posecast_pose_callback)(const posecast_pose* pose, void* user_data);

/* Defaults: no token, no TLS, 5000 ms timeouts. */
void posecast_client_options_init(posecast_client_options* options);
/* Defaults: global transforms off, wait_for_actor on, pull queue 64. */
void posecast_subscribe_options_init(posecast_subscribe_options* options);

/* The calling thread's message for the last failure ("" if none). */
const char* posecast_last_error(void);
/* "OK", "INVALID_ARGUMENT", ...; "UNKNOWN" for other values. */
const char* posecast_status_name(posecast_status status);

posecast_status posecast_connect(const posecast_client_options* options, posecast_client** out);
void posecast_client_destroy(posecast_client* client); /* NULL is ignored */

posecast_status posecast_list_actors(posecast_client* client, posecast_actor_list** out);
int posecast_actor_list_size(const posecast_actor_list* list);
/* NULL when index is out of range. */
const char* posecast_actor_list_name(const posecast_actor_list* list, int index);
void posecast_actor_list_destroy(posecast_actor_list* list);

/* actor NULL or "": the database's reference skeleton. */
posecast_status posecast_get_skeleton(posecast_client* client, const char* actor,
                                      posecast_skeleton** out);
int posecast_skeleton_num_joints(const posecast_skeleton* skeleton);
int posecast_skeleton_num_dofs(const posecast_skeleton* skeleton);
const char* posecast_skeleton_joint_name(const posecast_skeleton* skeleton, int joint);
int posecast_skeleton_joint_parent(const posecast_skeleton* skeleton, int joint); /* -1: root */
const char* posecast_skeleton_dof_name(const posecast_skeleton* skeleton, int dof);
/* Global joint frames for `dof_values` (num_dofs values) by forward kinematics; `out` holds
 * num_joints transforms. */
posecast_status posecast_skeleton_forward_kinematics(const posecast_skeleton* skeleton,
                                                     const double* dof_values, int num_dofs,
                                                     posecast_transform* out, int out_capacity);
void posecast_skeleton_destroy(posecast_skeleton* skeleton);

posecast_status posecast_subscribe(posecast_client* client,
                                   const posecast_subscribe_options* options,
                                   posecast_pose_callback callback, void* user_data,
                                   posecast_subscription** out);
posecast_status posecast_subscribe_pull(posecast_client* client,
                                        const posecast_subscribe_options* options,
                                        posecast_subscription** out);
/* Pull mode: the oldest queued pose, waiting up to timeout_ms. POSECAST_ERROR_TIMEOUT when none
 * arrived, POSECAST_ERROR_FINISHED after the subscription ended. `out`'s pointers stay valid
 * until the next pop on this subscription or its destruction. */
posecast_status posecast_subscription_pop(posecast_subscription* subscription, int timeout_ms,
                                          posecast_pose* out);
/* Waits until the stream is open; POSECAST_ERROR_TIMEOUT otherwise. */
posecast_status posecast_subscription_wait_connected(posecast_subscription* subscription,
                                                     int timeout_ms);
posecast_status posecast_subscription_stats_get(const posecast_subscription* subscription,
                                                posecast_subscription_stats* out);
/* Stops the stream (no callback runs after it returns) and frees the handle. */
void posecast_subscription_destroy(posecast_subscription* subscription);

#ifdef __cplusplus
}
#endif

#endif /* POSECAST_CLIENT_POSECAST_C_H_ */
