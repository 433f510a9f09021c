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
  POSECAST_ERROR_INTERNAL = 10,
  /* calibration: a pose was not held, poses are missing, or the server has no skeleton model;
   * actor deletion: its agent still publishes (posecast_last_error says which) */
  POSECAST_ERROR_FAILED_PRECONDITION = 11,
  POSECAST_ERROR_ALREADY_EXISTS = 12,    /* posecast_actor_create of an existing actor */
  POSECAST_ERROR_RESOURCE_EXHAUSTED = 13 /* e.g. the server's --max-actors reached */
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
  /* Instead of `token`: a file whose first line is the token, read again before every call and
   * stream, so a token rotated on disk is used without reconnecting (a subscription the server
   * ends for the old token resumes with the new one). NULL: none. */
  const char* token_file;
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

/* Creates an actor (the admin token; needed when the server runs with --no-auto-create).
 * POSECAST_ERROR_ALREADY_EXISTS when it exists, POSECAST_ERROR_INVALID_ARGUMENT for a bad name,
 * POSECAST_ERROR_RESOURCE_EXHAUSTED when the server holds its maximum of actors. */
posecast_status posecast_actor_create(posecast_client* client, const char* actor);
/* Deletes an actor (the admin token; docs/service.md "Actors"): its name is free again, its
 * subscriptions end (POSECAST_ERROR_FINISHED, "actor 'bob' was deleted"), its calibration
 * sessions are cancelled and its calibration leaves the server's state directory.
 * *was_calibrated (may be NULL) tells whether it was calibrated; *calibration_json (may be NULL)
 * gets NULL or its calibration file, to free with posecast_free (posecast_calibration_import
 * takes it back). POSECAST_ERROR_NOT_FOUND for an unknown actor,
 * POSECAST_ERROR_FAILED_PRECONDITION while its agent still publishes. */
posecast_status posecast_actor_delete(posecast_client* client, const char* actor,
                                      int* was_calibrated, char** calibration_json);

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

/* Calibration (docs/calibration.md, "Service"): start a session for an actor, capture each of the
 * eight poses while the actor holds it (its publisher keeps streaming), finish. The session
 * handle holds the session id and the poses' names and instructions; destroying it does not
 * cancel the session on the server (posecast_calibration_cancel does). Needs the admin token or
 * a publish token for the actor. */
typedef struct posecast_calibration posecast_calibration;
typedef struct posecast_calibration_result posecast_calibration_result;

typedef struct posecast_captured_pose {
  int pose_index;
  int frames_used;
  int poses_captured;
  int poses_remaining;
  double hold_s; /* length of the detected hold */
} posecast_captured_pose;

typedef struct posecast_bone_length {
  const char* bone; /* ASF bone name */
  double length_m;
  double sd_m;
  double model_mean_m;
  int observed; /* 0: from the skeleton model only (no sensor below the bone) */
  /* Unit ASF bone direction (global rest frame, Y up) and the skeleton model's mean one; the
   * angle between them and its sigma in degrees (0 when directions were not calibrated). */
  double direction[3];
  double model_direction[3];
  double direction_change_deg;
  double direction_sd_deg;
} posecast_bone_length;

typedef struct posecast_sensor_calibration {
  const char* site;          /* "head", "torso", "left_hand", ... (SensorSite order) */
  const char* joint;         /* the joint the sensor is attached to */
  posecast_transform offset; /* sensor frame in the joint frame */
  posecast_vec3 translation_sd_m;
  double rotation_sd_rad;
} posecast_sensor_calibration;

posecast_status posecast_calibration_start(posecast_client* client, const char* actor,
                                           posecast_calibration** out);
const char* posecast_calibration_session_id(const posecast_calibration* session);
int posecast_calibration_num_poses(const posecast_calibration* session);
/* NULL when index is out of range. */
const char* posecast_calibration_pose_name(const posecast_calibration* session, int index);
const char* posecast_calibration_pose_instructions(const posecast_calibration* session, int index);
/* The target pose on the actor's skeleton (posecast_get_skeleton(client, actor)), to show the
 * actor: *num_dofs values (radians, metres), valid while the session handle lives; NULL when index
 * is out of range. */
const double* posecast_calibration_pose_dof_values(const posecast_calibration* session, int index,
                                                   int* num_dofs);
/* Blocks until the actor held pose `pose_index` (timeout_ms 0: the server's 10 s; min_frames 0:
 * a 1 s hold). POSECAST_ERROR_FAILED_PRECONDITION when it was not held (the message says why).
 * `out` may be NULL. */
posecast_status posecast_calibration_capture_pose(posecast_client* client,
                                                  const posecast_calibration* session,
                                                  int pose_index, int timeout_ms, int min_frames,
                                                  posecast_captured_pose* out);
/* The same in round `round` (0 … 7; posecast_calibration_capture_pose is round 0): an actor
 * going through the eight poses several times gives each pose a hold per round, all solved
 * together for more precise sensor offsets; capturing a pose again in the same round replaces
 * that hold. poses_captured / poses_remaining count poses with / without any hold. */
posecast_status posecast_calibration_capture_pose_round(posecast_client* client,
                                                        const posecast_calibration* session,
                                                        int round, int pose_index, int timeout_ms,
                                                        int min_frames,
                                                        posecast_captured_pose* out);
/* Solves; apply nonzero makes the result the actor's body. Missing poses:
 * POSECAST_ERROR_FAILED_PRECONDITION naming them (the session stays open). */
posecast_status posecast_calibration_finish(posecast_client* client,
                                            const posecast_calibration* session, int apply,
                                            posecast_calibration_result** out);
posecast_status posecast_calibration_cancel(posecast_client* client,
                                            const posecast_calibration* session);
void posecast_calibration_destroy(posecast_calibration* session); /* NULL is ignored */
/* Forgets the actor's calibration (database skeleton and default sensor layout again, and off
 * the server's state directory); *was_calibrated (may be NULL) tells whether it had one.
 * POSECAST_ERROR_NOT_FOUND for an unknown actor. */
posecast_status posecast_calibration_reset(posecast_client* client, const char* actor,
                                           int* was_calibrated);
/* Makes a calibration file (JSON text, docs/calibration.md "Calibration files") the actor's
 * body. *was_calibrated (may be NULL) tells whether it replaced a calibration; *warnings (may be
 * NULL) gets NULL or the server's warnings, one per line, to free with posecast_free.
 * POSECAST_ERROR_INVALID_ARGUMENT for a file the server cannot read (the message names the
 * field), POSECAST_ERROR_FAILED_PRECONDITION for a skeleton of another topology. */
posecast_status posecast_calibration_import(posecast_client* client, const char* actor,
                                            const char* calibration_json, int* was_calibrated,
                                            char** warnings);
/* The actor's calibration as a calibration file: *calibration_json gets the text (free it with
 * posecast_free). POSECAST_ERROR_FAILED_PRECONDITION when the actor is not calibrated. */
posecast_status posecast_calibration_export(posecast_client* client, const char* actor,
                                            char** calibration_json);
/* Frees a string the library allocated (NULL is ignored). */
void posecast_free(void* p);

/* Takes, recorded on a server started with --takes-dir (docs/service.md "Takes"): every pose the
 * actor's synthesis makes from start to stop. posecast_take_start: `name` NULL or "" names the
 * take ACTOR_YYYYMMDDTHHMMSSZ; *take gets its id (free it with posecast_free).
 * POSECAST_ERROR_ALREADY_EXISTS when the actor is being recorded already,
 * POSECAST_ERROR_FAILED_PRECONDITION when the server records no takes. */
posecast_status posecast_take_start(posecast_client* client, const char* actor, const char* name,
                                    char** take);
/* Ends the take once every pose made so far is written; *frames and *dropped (either may be
 * NULL) get its counts. An ended take is reported again. */
posecast_status posecast_take_stop(posecast_client* client, const char* take, uint64_t* frames,
                                   uint64_t* dropped);
/* Writes one file of an ended take ("motion.bvh", "frames.csv", "take.json",
 * "calibration.json") to `path`; *bytes (may be NULL) gets its size.
 * POSECAST_ERROR_FAILED_PRECONDITION while the take records. */
posecast_status posecast_take_download(posecast_client* client, const char* take, const char* file,
                                       const char* path, uint64_t* bytes);
/* Removes an ended take from the server. */
posecast_status posecast_take_delete(posecast_client* client, const char* take);

int posecast_calibration_result_applied(const posecast_calibration_result* result);
int posecast_calibration_result_converged(const posecast_calibration_result* result);
int posecast_calibration_result_iterations(const posecast_calibration_result* result);
const char* posecast_calibration_result_message(const posecast_calibration_result* result);
double posecast_calibration_result_rms_position_error_m(const posecast_calibration_result* result);
double posecast_calibration_result_rms_orientation_error_rad(
    const posecast_calibration_result* result);
int posecast_calibration_result_num_bones(const posecast_calibration_result* result);
/* 1 when bone directions were calibrated, 0 when the skeleton model's were kept. */
int posecast_calibration_result_directions_calibrated(const posecast_calibration_result* result);
/* POSECAST_ERROR_OUT_OF_RANGE past the end; `out`'s strings live as long as the result. */
posecast_status posecast_calibration_result_bone(const posecast_calibration_result* result,
                                                 int index, posecast_bone_length* out);
int posecast_calibration_result_num_sensors(const posecast_calibration_result* result);
posecast_status posecast_calibration_result_sensor(const posecast_calibration_result* result,
                                                   int index, posecast_sensor_calibration* out);
int posecast_calibration_result_num_warnings(const posecast_calibration_result* result);
const char* posecast_calibration_result_warning(const posecast_calibration_result* result,
                                                int index); /* NULL past the end */
void posecast_calibration_result_destroy(posecast_calibration_result* result);

#ifdef __cplusplus
}
#endif

#endif /* POSECAST_CLIENT_POSECAST_C_H_ */
