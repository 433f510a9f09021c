// The C API: thin wrappers that translate handles and absl::Status into the C types.
#include "posecast/client/posecast_c.h"

#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "posecast/client/client.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/sensor_model.h"

using posecast::client::Client;
using posecast::client::Pose;
using posecast::client::Subscription;

struct posecast_client {
  std::unique_ptr<Client> client;
};

struct posecast_actor_list {
  std::vector<std::string> names;
};

struct posecast_skeleton {
  posecast::client::ActorSkeleton skeleton;
};

struct posecast_subscription {
  std::unique_ptr<Subscription> subscription;
  // Pull mode: the popped pose that the caller's posecast_pose points into.
  Pose last;
  std::vector<posecast_transform> last_globals;
  // Callback mode.
  posecast_pose_callback callback = nullptr;
  void* user_data = nullptr;
};

struct posecast_calibration {
  posecast::client::CalibrationSessionInfo info;
};

struct posecast_calibration_result {
  posecast::client::CalibrationOutcome outcome;
  std::vector<std::string> site_names;
};

namespace {

thread_local std::string last_error;

posecast_status Fail(posecast_status status, std::string message) {
  last_error = std::move(message);
  return status;
}

posecast_status FromStatus(const absl::Status& status) {
  if (status.ok()) return POSECAST_OK;
  posecast_status code = POSECAST_ERROR_INTERNAL;
  switch (status.code()) {
    case absl::StatusCode::kInvalidArgument:
    case absl::StatusCode::kFailedPrecondition:
      code = POSECAST_ERROR_INVALID_ARGUMENT;
      break;
    case absl::StatusCode::kNotFound:
      code = POSECAST_ERROR_NOT_FOUND;
      break;
    case absl::StatusCode::kUnavailable:
    case absl::StatusCode::kCancelled:
      code = POSECAST_ERROR_UNAVAILABLE;
      break;
    case absl::StatusCode::kUnauthenticated:
      code = POSECAST_ERROR_UNAUTHENTICATED;
      break;
    case absl::StatusCode::kPermissionDenied:
      code = POSECAST_ERROR_PERMISSION_DENIED;
      break;
    case absl::StatusCode::kDeadlineExceeded:
      code = POSECAST_ERROR_TIMEOUT;
      break;
    case absl::StatusCode::kOutOfRange:
      code = POSECAST_ERROR_OUT_OF_RANGE;
      break;
    case absl::StatusCode::kAlreadyExists:
      code = POSECAST_ERROR_ALREADY_EXISTS;
      break;
    case absl::StatusCode::kResourceExhausted:
      code = POSECAST_ERROR_RESOURCE_EXHAUSTED;
      break;
    default:
      break;
  }
  return Fail(code, std::string(status.message()));
}

// Calibration calls and actor deletion: FAILED_PRECONDITION (pose not held, poses missing, an
// agent still publishing) is its own code there.
posecast_status FromCalibrationStatus(const absl::Status& status) {
  if (status.code() == absl::StatusCode::kFailedPrecondition) {
    return Fail(POSECAST_ERROR_FAILED_PRECONDITION, std::string(status.message()));
  }
  return FromStatus(status);
}

std::string Str(const char* s) { return s == nullptr ? std::string() : std::string(s); }

posecast_transform ToC(const posecast::RigidTransform& t) {
  posecast_transform out;
  out.rotation = {t.rotation.w(), t.rotation.x(), t.rotation.y(), t.rotation.z()};
  out.translation_m = {t.translation_m.x(), t.translation_m.y(), t.translation_m.z()};
  return out;
}

// `globals` backs out->global_joints and must outlive the use of *out.
void FillPose(const Pose& pose, std::vector<posecast_transform>* globals, posecast_pose* out) {
  globals->resize(pose.global_joints.size());
  for (size_t j = 0; j < pose.global_joints.size(); ++j) (*globals)[j] = ToC(pose.global_joints[j]);
  out->actor = pose.actor.c_str();
  out->sequence = pose.sequence;
  out->dof_values = pose.dof_values.data();
  out->num_dofs = static_cast<int>(pose.dof_values.size());
  out->root = ToC(pose.root);
  out->global_joints = globals->empty() ? nullptr : globals->data();
  out->num_global_joints = static_cast<int>(globals->size());
  out->sites_valid = pose.status.sites_valid;
  out->prior_only = pose.status.prior_only ? 1 : 0;
  out->missed = pose.missed;
  out->latency_s = pose.latency_s;
  out->capture_ns = pose.times.capture_ns;
  out->received_ns = pose.times.received_ns;
  out->solved_ns = pose.times.solved_ns;
  out->sent_ns = pose.times.sent_ns;
  out->client_received_ns = pose.times.client_received_ns;
}

posecast_status ToSubscribeOptions(const posecast_subscribe_options* in,
                                   posecast::client::SubscribeOptions* out) {
  if (in == nullptr) return Fail(POSECAST_ERROR_INVALID_ARGUMENT, "subscribe: options is NULL");
  if (in->actor == nullptr || in->actor[0] == '\0') {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT, "subscribe: options.actor is empty");
  }
  if (in->pull_queue_capacity <= 0) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT,
                "subscribe: options.pull_queue_capacity must be > 0, got " +
                    std::to_string(in->pull_queue_capacity));
  }
  out->actor = in->actor;
  out->global_transforms = in->global_transforms != 0;
  out->server_global_transforms = in->server_global_transforms != 0;
  out->wait_for_actor = in->wait_for_actor != 0;
  out->pull_queue_capacity = static_cast<size_t>(in->pull_queue_capacity);
  return POSECAST_OK;
}

}  // namespace

extern "C" {

void posecast_client_options_init(posecast_client_options* options) {
  if (options == nullptr) return;
  *options = posecast_client_options{};
  options->rpc_timeout_ms = 5000;
  options->connect_timeout_ms = 5000;
}

void posecast_subscribe_options_init(posecast_subscribe_options* options) {
  if (options == nullptr) return;
  *options = posecast_subscribe_options{};
  options->wait_for_actor = 1;
  options->pull_queue_capacity = 64;
}

const char* posecast_last_error(void) { return last_error.c_str(); }

const char* posecast_status_name(posecast_status status) {
  switch (status) {
    case POSECAST_OK:
      return "OK";
    case POSECAST_ERROR_INVALID_ARGUMENT:
      return "INVALID_ARGUMENT";
    case POSECAST_ERROR_NOT_FOUND:
      return "NOT_FOUND";
    case POSECAST_ERROR_UNAVAILABLE:
      return "UNAVAILABLE";
    case POSECAST_ERROR_UNAUTHENTICATED:
      return "UNAUTHENTICATED";
    case POSECAST_ERROR_PERMISSION_DENIED:
      return "PERMISSION_DENIED";
    case POSECAST_ERROR_TIMEOUT:
      return "TIMEOUT";
    case POSECAST_ERROR_OUT_OF_RANGE:
      return "OUT_OF_RANGE";
    case POSECAST_ERROR_FINISHED:
      return "FINISHED";
    case POSECAST_ERROR_WRONG_MODE:
      return "WRONG_MODE";
    case POSECAST_ERROR_INTERNAL:
      return "INTERNAL";
    case POSECAST_ERROR_FAILED_PRECONDITION:
      return "FAILED_PRECONDITION";
    case POSECAST_ERROR_ALREADY_EXISTS:
      return "ALREADY_EXISTS";
    case POSECAST_ERROR_RESOURCE_EXHAUSTED:
      return "RESOURCE_EXHAUSTED";
  }
  return "UNKNOWN";
}

posecast_status posecast_connect(const posecast_client_options* options, posecast_client** out) {
  if (out == nullptr) return Fail(POSECAST_ERROR_INVALID_ARGUMENT, "connect: out is NULL");
  *out = nullptr;
  if (options == nullptr) return Fail(POSECAST_ERROR_INVALID_ARGUMENT, "connect: options is NULL");
  if (options->server == nullptr || options->server[0] == '\0') {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT, "connect: options.server is empty");
  }
  posecast::client::ClientOptions o;
  o.server = options->server;
  o.token = Str(options->token);
  o.token_file = Str(options->token_file);
  o.tls.enabled = options->use_tls != 0;
  o.tls.root_ca_pem = Str(options->root_ca_pem);
  o.tls.client_cert_pem = Str(options->client_cert_pem);
  o.tls.client_key_pem = Str(options->client_key_pem);
  o.tls.server_name_override = Str(options->server_name_override);
  o.rpc_timeout = std::chrono::milliseconds(options->rpc_timeout_ms);
  o.connect_timeout = std::chrono::milliseconds(options->connect_timeout_ms);
  absl::StatusOr<std::unique_ptr<Client>> client = Client::Connect(o);
  if (!client.ok()) return FromStatus(client.status());
  *out = new posecast_client{*std::move(client)};
  return POSECAST_OK;
}

void posecast_client_destroy(posecast_client* client) { delete client; }

posecast_status posecast_list_actors(posecast_client* client, posecast_actor_list** out) {
  if (client == nullptr || out == nullptr) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT, "list_actors: client or out is NULL");
  }
  *out = nullptr;
  auto actors = client->client->ListActors();
  if (!actors.ok()) return FromStatus(actors.status());
  auto* list = new posecast_actor_list;
  for (const auto& a : *actors) list->names.push_back(a.name);
  *out = list;
  return POSECAST_OK;
}

int posecast_actor_list_size(const posecast_actor_list* list) {
  return list == nullptr ? 0 : static_cast<int>(list->names.size());
}

const char* posecast_actor_list_name(const posecast_actor_list* list, int index) {
  if (list == nullptr || index < 0 || index >= static_cast<int>(list->names.size())) {
    return nullptr;
  }
  return list->names[index].c_str();
}

void posecast_actor_list_destroy(posecast_actor_list* list) { delete list; }

posecast_status posecast_get_skeleton(posecast_client* client, const char* actor,
                                      posecast_skeleton** out) {
  if (client == nullptr || out == nullptr) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT, "get_skeleton: client or out is NULL");
  }
  *out = nullptr;
  auto skeleton = client->client->GetSkeleton(Str(actor));
  if (!skeleton.ok()) return FromStatus(skeleton.status());
  *out = new posecast_skeleton{*std::move(skeleton)};
  return POSECAST_OK;
}

int posecast_skeleton_num_joints(const posecast_skeleton* s) {
  return s == nullptr ? 0 : s->skeleton.skeleton.num_joints();
}

int posecast_skeleton_num_dofs(const posecast_skeleton* s) {
  return s == nullptr ? 0 : s->skeleton.skeleton.num_dofs();
}

const char* posecast_skeleton_joint_name(const posecast_skeleton* s, int joint) {
  if (s == nullptr || joint < 0 || joint >= s->skeleton.skeleton.num_joints()) return nullptr;
  return s->skeleton.skeleton.joint_name(joint).c_str();
}

int posecast_skeleton_joint_parent(const posecast_skeleton* s, int joint) {
  if (s == nullptr || joint < 0 || joint >= s->skeleton.skeleton.num_joints()) return -1;
  return s->skeleton.skeleton.parent(joint);
}

const char* posecast_skeleton_dof_name(const posecast_skeleton* s, int dof) {
  if (s == nullptr || dof < 0 || dof >= s->skeleton.skeleton.num_dofs()) return nullptr;
  return s->skeleton.skeleton.dof_names()[dof].c_str();
}

posecast_status posecast_skeleton_forward_kinematics(const posecast_skeleton* s,
                                                     const double* dof_values, int num_dofs,
                                                     posecast_transform* out, int out_capacity) {
  if (s == nullptr || dof_values == nullptr || out == nullptr) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT,
                "forward_kinematics: skeleton, dof_values or out is NULL");
  }
  const posecast::Skeleton& skeleton = s->skeleton.skeleton;
  if (num_dofs != skeleton.num_dofs()) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT,
                "forward_kinematics: expected " + std::to_string(skeleton.num_dofs()) +
                    " DOF values, got " + std::to_string(num_dofs));
  }
  if (out_capacity < skeleton.num_joints()) {
    return Fail(POSECAST_ERROR_OUT_OF_RANGE, "forward_kinematics: out holds " +
                                                 std::to_string(out_capacity) +
                                                 " transforms, the skeleton has " +
                                                 std::to_string(skeleton.num_joints()) + " joints");
  }
  posecast::GlobalPose global(skeleton);
  if (!posecast::ForwardKinematics(
          skeleton, std::span<const double>(dof_values, static_cast<size_t>(num_dofs)), &global)) {
    return Fail(POSECAST_ERROR_INTERNAL, "forward_kinematics failed");
  }
  for (int j = 0; j < skeleton.num_joints(); ++j) out[j] = ToC(global.joints[j]);
  return POSECAST_OK;
}

void posecast_skeleton_destroy(posecast_skeleton* skeleton) { delete skeleton; }

posecast_status posecast_subscribe(posecast_client* client,
                                   const posecast_subscribe_options* options,
                                   posecast_pose_callback callback, void* user_data,
                                   posecast_subscription** out) {
  if (client == nullptr || out == nullptr) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT, "subscribe: client or out is NULL");
  }
  *out = nullptr;
  if (callback == nullptr)
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT, "subscribe: callback is NULL");
  posecast::client::SubscribeOptions o;
  if (posecast_status s = ToSubscribeOptions(options, &o); s != POSECAST_OK) return s;
  auto handle = std::make_unique<posecast_subscription>();
  handle->callback = callback;
  handle->user_data = user_data;
  posecast_subscription* raw = handle.get();
  // Per-callback scratch lives in the lambda: callbacks of one subscription never overlap.
  auto globals = std::make_shared<std::vector<posecast_transform>>();
  auto subscription = client->client->Subscribe(o, [raw, globals](const Pose& pose) {
    posecast_pose c;
    FillPose(pose, globals.get(), &c);
    raw->callback(&c, raw->user_data);
  });
  if (!subscription.ok()) return FromStatus(subscription.status());
  handle->subscription = *std::move(subscription);
  *out = handle.release();
  return POSECAST_OK;
}

posecast_status posecast_subscribe_pull(posecast_client* client,
                                        const posecast_subscribe_options* options,
                                        posecast_subscription** out) {
  if (client == nullptr || out == nullptr) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT, "subscribe_pull: client or out is NULL");
  }
  *out = nullptr;
  posecast::client::SubscribeOptions o;
  if (posecast_status s = ToSubscribeOptions(options, &o); s != POSECAST_OK) return s;
  auto subscription = client->client->SubscribePull(o);
  if (!subscription.ok()) return FromStatus(subscription.status());
  auto* handle = new posecast_subscription;
  handle->subscription = *std::move(subscription);
  *out = handle;
  return POSECAST_OK;
}

posecast_status posecast_subscription_pop(posecast_subscription* subscription, int timeout_ms,
                                          posecast_pose* out) {
  if (subscription == nullptr || out == nullptr) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT, "subscription_pop: subscription or out is NULL");
  }
  if (subscription->callback != nullptr) {
    return Fail(POSECAST_ERROR_WRONG_MODE,
                "subscription_pop: this subscription delivers to a callback");
  }
  std::optional<Pose> pose =
      subscription->subscription->Pop(std::chrono::milliseconds(timeout_ms < 0 ? 0 : timeout_ms));
  if (!pose.has_value()) {
    const auto stats = subscription->subscription->stats();
    if (stats.finished) {
      return Fail(POSECAST_ERROR_FINISHED,
                  "subscription_pop: subscription finished: " + stats.last_error.ToString());
    }
    return Fail(POSECAST_ERROR_TIMEOUT,
                "subscription_pop: no pose within " + std::to_string(timeout_ms) + " ms");
  }
  subscription->last = *std::move(pose);
  FillPose(subscription->last, &subscription->last_globals, out);
  return POSECAST_OK;
}

posecast_status posecast_subscription_wait_connected(posecast_subscription* subscription,
                                                     int timeout_ms) {
  if (subscription == nullptr) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT, "wait_connected: subscription is NULL");
  }
  if (!subscription->subscription->WaitConnected(
          std::chrono::milliseconds(timeout_ms < 0 ? 0 : timeout_ms))) {
    return Fail(POSECAST_ERROR_TIMEOUT,
                "wait_connected: not connected within " + std::to_string(timeout_ms) + " ms");
  }
  return POSECAST_OK;
}

posecast_status posecast_subscription_stats_get(const posecast_subscription* subscription,
                                                posecast_subscription_stats* out) {
  if (subscription == nullptr || out == nullptr) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT, "subscription_stats: subscription or out is NULL");
  }
  const auto s = subscription->subscription->stats();
  out->poses = s.poses;
  out->server_missed = s.server_missed;
  out->pull_dropped = s.pull_dropped;
  out->reconnects = s.reconnects;
  out->connected = s.connected ? 1 : 0;
  out->finished = s.finished ? 1 : 0;
  return POSECAST_OK;
}

void posecast_subscription_destroy(posecast_subscription* subscription) {
  if (subscription == nullptr) return;
  subscription->subscription.reset();  // stops the stream before the callback data goes
  delete subscription;
}

posecast_status posecast_calibration_start(posecast_client* client, const char* actor,
                                           posecast_calibration** out) {
  if (client == nullptr || out == nullptr) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT, "calibration_start: client or out is NULL");
  }
  *out = nullptr;
  if (actor == nullptr || actor[0] == '\0') {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT, "calibration_start: actor is empty");
  }
  auto info = client->client->StartCalibration(actor);
  if (!info.ok()) return FromCalibrationStatus(info.status());
  *out = new posecast_calibration{*std::move(info)};
  return POSECAST_OK;
}

const char* posecast_calibration_session_id(const posecast_calibration* session) {
  return session == nullptr ? nullptr : session->info.session_id.c_str();
}

int posecast_calibration_num_poses(const posecast_calibration* session) {
  return session == nullptr ? 0 : static_cast<int>(session->info.poses.size());
}

const char* posecast_calibration_pose_name(const posecast_calibration* session, int index) {
  if (session == nullptr || index < 0 || index >= static_cast<int>(session->info.poses.size())) {
    return nullptr;
  }
  return session->info.poses[index].name.c_str();
}

const double* posecast_calibration_pose_dof_values(const posecast_calibration* session, int index,
                                                   int* num_dofs) {
  if (num_dofs != nullptr) *num_dofs = 0;
  if (session == nullptr || index < 0 || index >= static_cast<int>(session->info.poses.size())) {
    return nullptr;
  }
  const std::vector<double>& values = session->info.poses[index].dof_values;
  if (num_dofs != nullptr) *num_dofs = static_cast<int>(values.size());
  return values.data();
}

const char* posecast_calibration_pose_instructions(const posecast_calibration* session, int index) {
  if (session == nullptr || index < 0 || index >= static_cast<int>(session->info.poses.size())) {
    return nullptr;
  }
  return session->info.poses[index].instructions.c_str();
}

posecast_status posecast_calibration_capture_pose(posecast_client* client,
                                                  const posecast_calibration* session,
                                                  int pose_index, int timeout_ms, int min_frames,
                                                  posecast_captured_pose* out) {
  return posecast_calibration_capture_pose_round(client, session, 0, pose_index, timeout_ms,
                                                 min_frames, out);
}

posecast_status posecast_calibration_capture_pose_round(posecast_client* client,
                                                        const posecast_calibration* session,
                                                        int round, int pose_index, int timeout_ms,
                                                        int min_frames,
                                                        posecast_captured_pose* out) {
  if (client == nullptr || session == nullptr) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT,
                "calibration_capture_pose: client or session is NULL");
  }
  if (timeout_ms < 0 || min_frames < 0 || round < 0) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT,
                "calibration_capture_pose: timeout_ms, min_frames and round must be >= 0, got " +
                    std::to_string(timeout_ms) + ", " + std::to_string(min_frames) + " and " +
                    std::to_string(round));
  }
  auto captured =
      client->client->CapturePose(session->info.session_id, pose_index,
                                  std::chrono::milliseconds(timeout_ms), min_frames, round);
  if (!captured.ok()) return FromCalibrationStatus(captured.status());
  if (out != nullptr) {
    out->pose_index = captured->pose_index;
    out->frames_used = captured->frames_used;
    out->poses_captured = captured->poses_captured;
    out->poses_remaining = captured->poses_remaining;
    out->hold_s = captured->hold_s;
  }
  return POSECAST_OK;
}

posecast_status posecast_calibration_finish(posecast_client* client,
                                            const posecast_calibration* session, int apply,
                                            posecast_calibration_result** out) {
  if (client == nullptr || session == nullptr || out == nullptr) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT,
                "calibration_finish: client, session or out is NULL");
  }
  *out = nullptr;
  auto outcome = client->client->FinishCalibration(session->info.session_id, apply != 0);
  if (!outcome.ok()) return FromCalibrationStatus(outcome.status());
  auto* result = new posecast_calibration_result{*std::move(outcome), {}};
  for (size_t s = 0; s < result->outcome.sensor_sites.size(); ++s) {
    result->site_names.emplace_back(s < posecast::kAllSensorSites.size()
                                        ? posecast::SensorSiteName(posecast::kAllSensorSites[s])
                                        : std::string_view("unknown"));
  }
  *out = result;
  return POSECAST_OK;
}

posecast_status posecast_calibration_cancel(posecast_client* client,
                                            const posecast_calibration* session) {
  if (client == nullptr || session == nullptr) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT, "calibration_cancel: client or session is NULL");
  }
  return FromCalibrationStatus(client->client->CancelCalibration(session->info.session_id));
}

posecast_status posecast_calibration_reset(posecast_client* client, const char* actor,
                                           int* was_calibrated) {
  if (client == nullptr || actor == nullptr) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT, "calibration_reset: client or actor is NULL");
  }
  absl::StatusOr<bool> was = client->client->ResetCalibration(actor);
  if (!was.ok()) return FromCalibrationStatus(was.status());
  if (was_calibrated != nullptr) *was_calibrated = *was ? 1 : 0;
  return POSECAST_OK;
}

namespace {

char* CopyToMalloc(const std::string& s) {
  char* out = static_cast<char*>(std::malloc(s.size() + 1));
  if (out != nullptr) std::memcpy(out, s.c_str(), s.size() + 1);
  return out;
}

}  // namespace

posecast_status posecast_calibration_import(posecast_client* client, const char* actor,
                                            const char* calibration_json, int* was_calibrated,
                                            char** warnings) {
  if (warnings != nullptr) *warnings = nullptr;
  if (client == nullptr || actor == nullptr || calibration_json == nullptr) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT,
                "calibration_import: client, actor or calibration_json is NULL");
  }
  auto imported = client->client->ImportCalibration(actor, calibration_json);
  if (!imported.ok()) return FromCalibrationStatus(imported.status());
  if (was_calibrated != nullptr) *was_calibrated = imported->was_calibrated ? 1 : 0;
  if (warnings != nullptr && !imported->warnings.empty()) {
    std::string joined;
    for (const std::string& w : imported->warnings) joined += w + "\n";
    *warnings = CopyToMalloc(joined);
  }
  return POSECAST_OK;
}

posecast_status posecast_calibration_export(posecast_client* client, const char* actor,
                                            char** calibration_json) {
  if (client == nullptr || actor == nullptr || calibration_json == nullptr) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT,
                "calibration_export: client, actor or calibration_json is NULL");
  }
  *calibration_json = nullptr;
  auto exported = client->client->ExportCalibration(actor);
  if (!exported.ok()) return FromCalibrationStatus(exported.status());
  *calibration_json = CopyToMalloc(exported->calibration_json);
  if (*calibration_json == nullptr) return Fail(POSECAST_ERROR_INTERNAL, "out of memory");
  return POSECAST_OK;
}

posecast_status posecast_actor_create(posecast_client* client, const char* actor) {
  if (client == nullptr || actor == nullptr) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT, "actor_create: client or actor is NULL");
  }
  return FromStatus(client->client->CreateActor(actor).status());
}

posecast_status posecast_actor_delete(posecast_client* client, const char* actor,
                                      int* was_calibrated, char** calibration_json) {
  if (client == nullptr || actor == nullptr) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT, "actor_delete: client or actor is NULL");
  }
  if (calibration_json != nullptr) *calibration_json = nullptr;
  auto deleted = client->client->DeleteActor(actor);
  if (!deleted.ok()) return FromCalibrationStatus(deleted.status());
  if (was_calibrated != nullptr) *was_calibrated = deleted->was_calibrated ? 1 : 0;
  if (calibration_json != nullptr && !deleted->calibration_json.empty()) {
    *calibration_json = CopyToMalloc(deleted->calibration_json);
    if (*calibration_json == nullptr) return Fail(POSECAST_ERROR_INTERNAL, "out of memory");
  }
  return POSECAST_OK;
}

void posecast_free(void* p) { std::free(p); }

posecast_status posecast_take_start(posecast_client* client, const char* actor, const char* name,
                                    char** take) {
  if (client == nullptr || actor == nullptr || take == nullptr) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT, "take_start: client, actor or take is NULL");
  }
  *take = nullptr;
  auto started = client->client->StartTake(actor, Str(name));
  if (!started.ok()) return FromCalibrationStatus(started.status());
  *take = CopyToMalloc(started->take);
  if (*take == nullptr) return Fail(POSECAST_ERROR_INTERNAL, "out of memory");
  return POSECAST_OK;
}

posecast_status posecast_take_stop(posecast_client* client, const char* take, uint64_t* frames,
                                   uint64_t* dropped) {
  if (client == nullptr || take == nullptr) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT, "take_stop: client or take is NULL");
  }
  auto stopped = client->client->StopTake(take);
  if (!stopped.ok()) return FromCalibrationStatus(stopped.status());
  if (frames != nullptr) *frames = stopped->frames;
  if (dropped != nullptr) *dropped = stopped->dropped;
  return POSECAST_OK;
}

posecast_status posecast_take_download(posecast_client* client, const char* take, const char* file,
                                       const char* path, uint64_t* bytes) {
  if (client == nullptr || take == nullptr || file == nullptr || path == nullptr) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT,
                "take_download: client, take, file or path is NULL");
  }
  auto written = client->client->DownloadTake(take, file, path);
  if (!written.ok()) return FromCalibrationStatus(written.status());
  if (bytes != nullptr) *bytes = *written;
  return POSECAST_OK;
}

posecast_status posecast_take_delete(posecast_client* client, const char* take) {
  if (client == nullptr || take == nullptr) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT, "take_delete: client or take is NULL");
  }
  auto deleted = client->client->DeleteTake(take);
  return deleted.ok() ? POSECAST_OK : FromCalibrationStatus(deleted.status());
}

void posecast_calibration_destroy(posecast_calibration* session) { delete session; }

int posecast_calibration_result_applied(const posecast_calibration_result* r) {
  return r != nullptr && r->outcome.applied ? 1 : 0;
}

int posecast_calibration_result_converged(const posecast_calibration_result* r) {
  return r != nullptr && r->outcome.converged ? 1 : 0;
}

int posecast_calibration_result_iterations(const posecast_calibration_result* r) {
  return r == nullptr ? 0 : r->outcome.iterations;
}

const char* posecast_calibration_result_message(const posecast_calibration_result* r) {
  return r == nullptr ? nullptr : r->outcome.message.c_str();
}

double posecast_calibration_result_rms_position_error_m(const posecast_calibration_result* r) {
  return r == nullptr ? 0.0 : r->outcome.rms_position_error_m;
}

double posecast_calibration_result_rms_orientation_error_rad(const posecast_calibration_result* r) {
  return r == nullptr ? 0.0 : r->outcome.rms_orientation_error_rad;
}

int posecast_calibration_result_directions_calibrated(const posecast_calibration_result* r) {
  return r != nullptr && r->outcome.directions_calibrated ? 1 : 0;
}

int posecast_calibration_result_num_bones(const posecast_calibration_result* r) {
  return r == nullptr ? 0 : static_cast<int>(r->outcome.bone_lengths.size());
}

posecast_status posecast_calibration_result_bone(const posecast_calibration_result* r, int index,
                                                 posecast_bone_length* out) {
  if (r == nullptr || out == nullptr) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT, "calibration_result_bone: result or out is NULL");
  }
  const int n = static_cast<int>(r->outcome.bone_lengths.size());
  if (index < 0 || index >= n) {
    return Fail(POSECAST_ERROR_OUT_OF_RANGE, "calibration_result_bone: index " +
                                                 std::to_string(index) + " outside [0, " +
                                                 std::to_string(n) + ")");
  }
  const posecast::client::BoneLengthEstimate& b = r->outcome.bone_lengths[index];
  out->bone = b.bone.c_str();
  out->length_m = b.length_m;
  out->sd_m = b.sd_m;
  out->model_mean_m = b.model_mean_m;
  out->observed = b.observed ? 1 : 0;
  for (int k = 0; k < 3; ++k) {
    out->direction[k] = b.direction[k];
    out->model_direction[k] = b.model_direction[k];
  }
  out->direction_change_deg = b.direction_change_deg;
  out->direction_sd_deg = b.direction_sd_deg;
  return POSECAST_OK;
}

int posecast_calibration_result_num_sensors(const posecast_calibration_result* r) {
  return r == nullptr ? 0 : static_cast<int>(r->outcome.sensor_sites.size());
}

posecast_status posecast_calibration_result_sensor(const posecast_calibration_result* r, int index,
                                                   posecast_sensor_calibration* out) {
  if (r == nullptr || out == nullptr) {
    return Fail(POSECAST_ERROR_INVALID_ARGUMENT,
                "calibration_result_sensor: result or out is NULL");
  }
  const int n = static_cast<int>(r->outcome.sensor_sites.size());
  if (index < 0 || index >= n) {
    return Fail(POSECAST_ERROR_OUT_OF_RANGE, "calibration_result_sensor: index " +
                                                 std::to_string(index) + " outside [0, " +
                                                 std::to_string(n) + ")");
  }
  const posecast::SiteAttachment& a = r->outcome.sensor_sites[index];
  out->site = r->site_names[index].c_str();
  out->joint = a.joint_name.c_str();
  out->offset = ToC(a.offset);
  const Eigen::Vector3d sd = static_cast<size_t>(index) < r->outcome.translation_sd_m.size()
                                 ? r->outcome.translation_sd_m[index]
                                 : Eigen::Vector3d::Zero();
  out->translation_sd_m = {sd.x(), sd.y(), sd.z()};
  out->rotation_sd_rad = static_cast<size_t>(index) < r->outcome.rotation_sd_rad.size()
                             ? r->outcome.rotation_sd_rad[index]
                             : 0.0;
  return POSECAST_OK;
}

int posecast_calibration_result_num_warnings(const posecast_calibration_result* r) {
  return r == nullptr ? 0 : static_cast<int>(r->outcome.warnings.size());
}

const char* posecast_calibration_result_warning(const posecast_calibration_result* r, int index) {
  if (r == nullptr || index < 0 || index >= static_cast<int>(r->outcome.warnings.size())) {
    return nullptr;
  }
  return r->outcome.warnings[index].c_str();
}

void posecast_calibration_result_destroy(posecast_calibration_result* result) { delete result; }

}  // extern "C"
