/* Compiled as C: the calibration calls of posecast_c.h used from plain C. */
#include "tests/client/c_api_calibration_check.h"

#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

static void copy_text(char* dst, size_t size, const char* src) {
  if (src == NULL) src = "";
  strncpy(dst, src, size - 1);
  dst[size - 1] = '\0';
}

static posecast_status connect_to(const char* server, posecast_client** client) {
  posecast_client_options options;
  posecast_client_options_init(&options);
  options.server = server;
  options.rpc_timeout_ms = 60000;
  return posecast_connect(&options, client);
}

/* A short capture (300 ms, nobody streaming) of `pose` in `round`; its error text in `error`. */
static posecast_status capture_round(posecast_client* client, const posecast_calibration* session,
                                     int round, int pose, char* error, size_t size) {
  const posecast_status status =
      posecast_calibration_capture_pose_round(client, session, round, pose, 300, 0, NULL);
  copy_text(error, size, posecast_last_error());
  return status;
}

int c_calibration_check_errors(const char* server, const char* actor, c_calibration_errors* out) {
  posecast_client* client = NULL;
  posecast_calibration* session = NULL;
  posecast_calibration* ghost = NULL;
  int i;
  memset(out, 0, sizeof(*out));
  if (connect_to(server, &client) != POSECAST_OK) return 1;
  out->unknown_actor = posecast_calibration_start(client, "no_such_actor", &ghost);
  if (ghost != NULL) return 2;
  out->empty_actor = posecast_calibration_start(client, "", &ghost);
  if (posecast_calibration_start(client, actor, &session) != POSECAST_OK) return 3;
  out->num_poses = posecast_calibration_num_poses(session);
  copy_text(out->first_pose, sizeof(out->first_pose), posecast_calibration_pose_name(session, 0));
  out->instructions_present = out->num_poses > 0;
  for (i = 0; i < out->num_poses; ++i) {
    const char* text = posecast_calibration_pose_instructions(session, i);
    if (text == NULL || text[0] == '\0') out->instructions_present = 0;
  }
  out->out_of_range_pose_name_is_null =
      posecast_calibration_pose_name(session, out->num_poses) == NULL &&
      posecast_calibration_pose_name(session, -1) == NULL;
  for (i = 0; i < out->num_poses && i < 16; ++i) {
    const double* values = posecast_calibration_pose_dof_values(session, i, &out->pose_num_dofs[i]);
    if (i == 4 && values != NULL && out->pose_num_dofs[i] <= 128) {
      memcpy(out->squat_dofs, values, sizeof(double) * (size_t)out->pose_num_dofs[i]);
    }
  }
  {
    int n = -1;
    out->out_of_range_dofs_null =
        posecast_calibration_pose_dof_values(session, out->num_poses, &n) == NULL && n == 0;
  }
  out->capture_no_frames = posecast_calibration_capture_pose(client, session, 0, 300, 0, NULL);
  copy_text(out->capture_no_frames_error, sizeof(out->capture_no_frames_error),
            posecast_last_error());
  out->capture_round_too_far =
      capture_round(client, session, 8, 0, out->capture_round_too_far_error,
                    sizeof(out->capture_round_too_far_error));
  out->capture_round_negative =
      capture_round(client, session, -1, 0, out->capture_round_negative_error,
                    sizeof(out->capture_round_negative_error));
  out->capture_round_no_frames =
      capture_round(client, session, 1, 2, out->capture_round_no_frames_error,
                    sizeof(out->capture_round_no_frames_error));
  {
    posecast_calibration_result* result = NULL;
    out->finish_missing = posecast_calibration_finish(client, session, 1, &result);
    copy_text(out->finish_missing_error, sizeof(out->finish_missing_error), posecast_last_error());
    if (result != NULL) return 4;
  }
  out->cancel = posecast_calibration_cancel(client, session);
  out->capture_after_cancel = posecast_calibration_capture_pose(client, session, 0, 300, 0, NULL);
  out->reset_unknown = posecast_calibration_reset(client, "no_such_actor", NULL);
  out->reset_uncalibrated_was_calibrated = -1;
  out->reset_uncalibrated =
      posecast_calibration_reset(client, actor, &out->reset_uncalibrated_was_calibrated);
  {
    char* text = (char*)"untouched";
    char* warnings = (char*)"untouched";
    out->export_uncalibrated = posecast_calibration_export(client, actor, &text);
    copy_text(out->export_uncalibrated_error, sizeof(out->export_uncalibrated_error),
              posecast_last_error());
    out->export_uncalibrated_left_null = text == NULL;
    out->import_not_a_file = posecast_calibration_import(client, actor, "{}", NULL, &warnings);
    copy_text(out->import_not_a_file_error, sizeof(out->import_not_a_file_error),
              posecast_last_error());
    out->import_not_a_file_left_null = warnings == NULL;
    out->import_null_text = posecast_calibration_import(client, actor, NULL, NULL, NULL);
    posecast_free(NULL);
  }
  posecast_calibration_destroy(session);
  posecast_calibration_destroy(NULL);
  posecast_calibration_result_destroy(NULL);
  posecast_client_destroy(client);
  return 0;
}

void c_calibration_export_and_import(posecast_client* client, const char* actor,
                                     c_calibration_round_trip* out) {
  char* text = NULL;
  char* warnings = NULL;
  char needle[128];
  memset(out, 0, sizeof(*out));
  out->was_calibrated = -1;
  out->exported = posecast_calibration_export(client, actor, &text);
  if (out->exported != POSECAST_OK) return;
  snprintf(needle, sizeof(needle), "\"actor\": \"%s\"", actor);
  out->names_actor = strstr(text, needle) != NULL;
  out->imported = posecast_calibration_import(client, actor, text, &out->was_calibrated, &warnings);
  out->no_warnings = warnings == NULL;
  posecast_free(warnings);
  posecast_free(text);
}

void c_actor_create_and_delete(posecast_client* client, const char* actor, c_actor_lifecycle* out) {
  char* text = NULL;
  char* json = (char*)"untouched";
  memset(out, 0, sizeof(*out));
  out->delete_new_was_calibrated = -1;
  out->create_new = posecast_actor_create(client, "c-new");
  out->create_again = posecast_actor_create(client, "c-new");
  copy_text(out->create_again_error, sizeof(out->create_again_error), posecast_last_error());
  out->create_bad_name = posecast_actor_create(client, "bad name!");
  out->imported = posecast_calibration_export(client, actor, &text);
  if (out->imported == POSECAST_OK) {
    out->imported = posecast_calibration_import(client, "c-new", text, NULL, NULL);
  }
  posecast_free(text);
  out->delete_new = posecast_actor_delete(client, "c-new", &out->delete_new_was_calibrated, &json);
  if (out->delete_new == POSECAST_OK) {
    out->delete_new_json_names_it = json != NULL && strstr(json, "\"actor\": \"c-new\"") != NULL;
    posecast_free(json);
  }
  json = (char*)"untouched";
  out->delete_again = posecast_actor_delete(client, "c-new", NULL, &json);
  copy_text(out->delete_again_error, sizeof(out->delete_again_error), posecast_last_error());
  out->delete_again_left_null = json == NULL;
  out->delete_null = posecast_actor_delete(client, NULL, NULL, NULL);
}

posecast_status c_calibration_open(const char* server, const char* actor, posecast_client** client,
                                   posecast_calibration** session) {
  posecast_status status = connect_to(server, client);
  if (status != POSECAST_OK) return status;
  return posecast_calibration_start(*client, actor, session);
}

void c_calibration_capture_and_finish(posecast_client* client, const posecast_calibration* session,
                                      int num_poses, c_calibration_summary* out) {
  posecast_calibration_result* result = NULL;
  int i;
  memset(out, 0, sizeof(*out));
  for (i = 0; i < num_poses && i < 16; ++i) {
    posecast_captured_pose captured;
    out->captures[i] = posecast_calibration_capture_pose(client, session, i, 0, 0, &captured);
    if (out->captures[i] != POSECAST_OK) {
      copy_text(out->error, sizeof(out->error), posecast_last_error());
      return;
    }
    out->poses_captured_after[i] = captured.poses_captured;
    out->hold_s[i] = captured.hold_s;
  }
  out->finish = posecast_calibration_finish(client, session, 1, &result);
  if (out->finish != POSECAST_OK) {
    copy_text(out->error, sizeof(out->error), posecast_last_error());
    return;
  }
  out->applied = posecast_calibration_result_applied(result);
  out->converged = posecast_calibration_result_converged(result);
  out->num_bones = posecast_calibration_result_num_bones(result);
  out->directions_calibrated = posecast_calibration_result_directions_calibrated(result);
  out->num_sensors = posecast_calibration_result_num_sensors(result);
  out->rms_position_error_m = posecast_calibration_result_rms_position_error_m(result);
  for (i = 0; i < out->num_bones; ++i) {
    posecast_bone_length bone;
    if (posecast_calibration_result_bone(result, i, &bone) != POSECAST_OK) continue;
    if (strcmp(bone.bone, "lfemur") == 0) {
      out->lfemur_length_m = bone.length_m;
      out->lfemur_sd_m = bone.sd_m;
      out->lfemur_observed = bone.observed;
      memcpy(out->lfemur_direction, bone.direction, sizeof(bone.direction));
      memcpy(out->lfemur_model_direction, bone.model_direction, sizeof(bone.model_direction));
      out->lfemur_direction_change_deg = bone.direction_change_deg;
    }
  }
  for (i = 0; i < out->num_sensors; ++i) {
    posecast_sensor_calibration sensor;
    if (posecast_calibration_result_sensor(result, i, &sensor) != POSECAST_OK) continue;
    if (strcmp(sensor.site, "head") == 0) {
      copy_text(out->head_site, sizeof(out->head_site), sensor.site);
      copy_text(out->head_joint, sizeof(out->head_joint), sensor.joint);
      out->head_offset = sensor.offset;
      out->head_translation_sd_norm_m = sqrt(sensor.translation_sd_m.x * sensor.translation_sd_m.x +
                                             sensor.translation_sd_m.y * sensor.translation_sd_m.y +
                                             sensor.translation_sd_m.z * sensor.translation_sd_m.z);
    }
  }
  {
    posecast_bone_length bone;
    posecast_sensor_calibration sensor;
    out->bone_out_of_range = posecast_calibration_result_bone(result, out->num_bones, &bone);
    out->sensor_out_of_range = posecast_calibration_result_sensor(result, -1, &sensor);
  }
  posecast_calibration_result_destroy(result);
}
