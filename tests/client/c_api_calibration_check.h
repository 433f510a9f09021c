/* The calibration part of the C API driven from C (c_api_calibration_check.c), so that the test
 * proves the declarations are usable from C; c_api_calibration_test.cc checks the summaries. */
#ifndef POSECAST_TESTS_CLIENT_C_API_CALIBRATION_CHECK_H_
#define POSECAST_TESTS_CLIENT_C_API_CALIBRATION_CHECK_H_

#include "posecast/client/posecast_c.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct c_calibration_errors {
  posecast_status unknown_actor;     /* start on an actor that does not exist */
  posecast_status empty_actor;       /* start with "" */
  posecast_status capture_no_frames; /* capture with nobody streaming (short timeout) */
  char capture_no_frames_error[512];
  posecast_status capture_round_too_far; /* round 8 (the server allows 0 … 7) */
  char capture_round_too_far_error[512];
  posecast_status capture_round_negative; /* round -1 (refused before the call) */
  char capture_round_negative_error[512];
  posecast_status capture_round_no_frames; /* round 1 with nobody streaming */
  char capture_round_no_frames_error[512];
  posecast_status finish_missing; /* finish before any pose */
  char finish_missing_error[512];
  posecast_status cancel;
  posecast_status capture_after_cancel;
  posecast_status reset_unknown;      /* reset an actor that does not exist */
  posecast_status reset_uncalibrated; /* reset the (never calibrated) actor */
  int reset_uncalibrated_was_calibrated;
  posecast_status export_uncalibrated; /* export the (never calibrated) actor */
  int export_uncalibrated_left_null;
  char export_uncalibrated_error[512];
  posecast_status import_not_a_file; /* import "{}" */
  char import_not_a_file_error[512];
  int import_not_a_file_left_null;
  posecast_status import_null_text;
  int num_poses;
  char first_pose[64];
  int instructions_present; /* every pose has non-empty instructions */
  int out_of_range_pose_name_is_null;
  int pose_num_dofs[16];      /* posecast_calibration_pose_dof_values' count per pose */
  double squat_dofs[128];     /* the squat's target pose (pose 5) */
  int out_of_range_dofs_null; /* NULL and a count of 0 past the end */
} c_calibration_errors;

typedef struct c_calibration_summary {
  posecast_status captures[16];
  int poses_captured_after[16];
  double hold_s[16];
  posecast_status finish;
  char error[512];
  int applied;
  int converged;
  int num_bones;
  int num_sensors;
  double lfemur_length_m;
  double lfemur_sd_m;
  int lfemur_observed;
  int directions_calibrated;
  double lfemur_direction[3];
  double lfemur_model_direction[3];
  double lfemur_direction_change_deg;
  char head_site[32];
  char head_joint[32];
  posecast_transform head_offset;
  double head_translation_sd_norm_m;
  double rms_position_error_m;
  posecast_status bone_out_of_range;
  posecast_status sensor_out_of_range;
} c_calibration_summary;

/* Connects to `server` and runs the error cases for `actor` (which must exist, unstreamed). */
int c_calibration_check_errors(const char* server, const char* actor, c_calibration_errors* out);
/* Exports `actor`'s calibration and imports the text again (as `actor`). */
typedef struct c_calibration_round_trip {
  posecast_status exported;
  int names_actor; /* the text contains "actor": "<actor>" */
  posecast_status imported;
  int was_calibrated;
  int no_warnings;
} c_calibration_round_trip;
void c_calibration_export_and_import(posecast_client* client, const char* actor,
                                     c_calibration_round_trip* out);

/* Creates "c-new" (twice, and a bad name), gives it `actor`'s calibration (export, import), and
 * deletes it (twice, and NULL). */
typedef struct c_actor_lifecycle {
  posecast_status create_new;
  posecast_status create_again;
  char create_again_error[512];
  posecast_status create_bad_name;
  posecast_status imported;
  posecast_status delete_new;
  int delete_new_was_calibrated;
  int delete_new_json_names_it; /* the returned file contains "actor": "c-new" */
  posecast_status delete_again;
  char delete_again_error[512];
  int delete_again_left_null;
  posecast_status delete_null;
} c_actor_lifecycle;
void c_actor_create_and_delete(posecast_client* client, const char* actor, c_actor_lifecycle* out);

/* Connects and starts a session for `actor`; *client and *session to be freed by the caller. */
posecast_status c_calibration_open(const char* server, const char* actor, posecast_client** client,
                                   posecast_calibration** session);
/* Captures the poses 0..num_poses-1 in order, then finishes with apply and reads the result. */
void c_calibration_capture_and_finish(posecast_client* client, const posecast_calibration* session,
                                      int num_poses, c_calibration_summary* out);

#ifdef __cplusplus
}
#endif

#endif /* POSECAST_TESTS_CLIENT_C_API_CALIBRATION_CHECK_H_ */
