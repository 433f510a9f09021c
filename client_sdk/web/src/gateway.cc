#include "posecast/client/web/gateway.h"

#include <httplib.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <utility>

#include "access.h"
#include "assets.h"
#include "feeds.h"
#include "posecast/core/file_io.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/str_cat.h"

namespace posecast::client::web {
namespace {

using Json = nlohmann::json;

constexpr char kCookie[] = "posecast_token";
constexpr char kActorPattern[] = "([A-Za-z0-9_.\\-]{1,64})";

std::string ActorPath(std::string_view suffix) { return StrCat("/actor/", kActorPattern, suffix); }
std::string ApiActorPath(std::string_view suffix) {
  return StrCat("/api/actor/", kActorPattern, suffix);
}

Json TransformJson(const RigidTransform& t) {
  return Json::array({t.translation_m.x(), t.translation_m.y(), t.translation_m.z(), t.rotation.w(),
                      t.rotation.x(), t.rotation.y(), t.rotation.z()});
}

Json ActorJson(const ActorInfo& a, int64_t now_ns) {
  return Json{{"name", a.name},
              {"publishers", a.publishers},
              {"subscribers", a.subscribers},
              {"frames_received", a.frames_received},
              {"frames_rejected", a.frames_rejected},
              {"frames_dropped", a.frames_dropped},
              {"frames_synthesized", a.frames_synthesized},
              {"last_sequence", a.last_sequence},
              {"last_frame_age_s", a.last_frame_ns != 0
                                       ? Json(1e-9 * static_cast<double>(now_ns - a.last_frame_ns))
                                       : Json(nullptr)},
              {"calibrated", a.calibrated},
              {"skeleton", a.skeleton_name},
              {"recording_take", a.recording_take}};
}

// The skeleton as the pages draw it: joints (parent), end sites and the sensor sites.
Json SkeletonJson(const ActorSkeleton& s) {
  Json joints = Json::array();
  for (int j = 0; j < s.skeleton.num_joints(); ++j) {
    const RawJoint& joint = s.skeleton.joint(j);
    joints.push_back({{"name", joint.name},
                      {"parent", joint.parent},
                      {"length_m", joint.asf ? joint.asf->length_m : joint.offset_m.norm()}});
  }
  Json end_sites = Json::array();
  for (int e = 0; e < s.skeleton.num_end_sites(); ++e) {
    const RawEndSite& site = s.skeleton.end_site(e);
    end_sites.push_back({{"name", site.name},
                         {"parent", site.parent},
                         {"offset_m", {site.offset_m.x(), site.offset_m.y(), site.offset_m.z()}}});
  }
  Json sensors = Json::array();
  for (size_t i = 0; i < s.sensor_sites.size() && i < kAllSensorSites.size(); ++i) {
    const SiteAttachment& a = s.sensor_sites[i];
    std::optional<int> joint = s.skeleton.FindJoint(a.joint_name);
    sensors.push_back({{"site", std::string(SensorSiteName(kAllSensorSites[i]))},
                       {"joint", a.joint_name},
                       {"joint_index", joint ? *joint : -1},
                       {"offset", TransformJson(a.offset)}});
  }
  return Json{{"actor", s.actor}, {"name", s.skeleton.name()}, {"calibrated", s.calibrated},
              {"joints", joints}, {"end_sites", end_sites},    {"sensor_sites", sensors}};
}

// A pose (DOF values on `skeleton`) as the joints' world frames, for the pages to draw.
Json PoseFramesJson(const Skeleton& skeleton, const std::vector<double>& dofs) {
  GlobalPose global(skeleton);
  if (static_cast<int>(dofs.size()) != skeleton.num_dofs() ||
      !ForwardKinematics(skeleton, dofs, &global)) {
    return nullptr;
  }
  Json frames = Json::array();
  for (const RigidTransform& t : global.joints) frames.push_back(TransformJson(t));
  return frames;
}

std::string StatusCodeName(absl::StatusCode code) {
  return std::string(absl::StatusCodeToString(code));
}

int HttpStatusOf(const absl::Status& s) {
  switch (s.code()) {
    case absl::StatusCode::kNotFound:
      return 404;
    case absl::StatusCode::kInvalidArgument:
    case absl::StatusCode::kOutOfRange:
      return 400;
    case absl::StatusCode::kUnauthenticated:
      return 401;
    case absl::StatusCode::kPermissionDenied:
      return 403;
    case absl::StatusCode::kFailedPrecondition:
    case absl::StatusCode::kAlreadyExists:
    case absl::StatusCode::kAborted:
      return 409;
    case absl::StatusCode::kUnavailable:
    case absl::StatusCode::kDeadlineExceeded:
      return 503;
    default:
      return 500;
  }
}

void SendJson(httplib::Response& res, const Json& body, int status = 200) {
  res.status = status;
  res.set_header("Cache-Control", "no-store");
  res.set_content(body.dump(), "application/json");
}

void SendError(httplib::Response& res, const absl::Status& s) {
  SendJson(res, {{"error", std::string(s.message())}, {"code", StatusCodeName(s.code())}},
           HttpStatusOf(s));
}

std::string UrlEncode(std::string_view s) {
  std::string out;
  for (unsigned char c : s) {
    if (std::isalnum(c) || c == '-' || c == '_' || c == '.' || c == '~' || c == '/') {
      out += static_cast<char>(c);
    } else {
      out += StrCat("%", absl::Hex(c, absl::kZeroPad2));
    }
  }
  return out;
}

std::string HtmlEscape(std::string_view s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '&':
        out += "&amp;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

// The value of cookie `name` in a Cookie header.
std::string CookieValue(const std::string& header, std::string_view name) {
  size_t pos = 0;
  while (pos < header.size()) {
    size_t end = header.find(';', pos);
    if (end == std::string::npos) end = header.size();
    std::string_view part(header.data() + pos, end - pos);
    while (!part.empty() && part.front() == ' ') part.remove_prefix(1);
    if (part.size() > name.size() && part.starts_with(name) && part[name.size()] == '=') {
      return std::string(part.substr(name.size() + 1));
    }
    pos = end + 1;
  }
  return "";
}

}  // namespace

struct Gateway::Impl {
  GatewayOptions options;
  std::unique_ptr<AccessList> access;
  ClientOptions client_options;
  std::unique_ptr<Client> client;
  std::unique_ptr<Feeds> feeds;
  std::unique_ptr<httplib::Server> http;
  std::atomic<int> port{0};
  std::atomic<bool> stopping{false};

  std::mutex actors_mu;
  std::vector<ActorInfo> actors;
  absl::Status actors_status = absl::UnavailableError("not fetched yet");
  std::chrono::steady_clock::time_point actors_fetched{};

  // Calibration goes to the server with the browser's own token (the server decides too): one
  // client per token, and the actor of every session started here.
  std::mutex calib_mu;
  std::map<std::string, std::unique_ptr<Client>> calib_clients;
  std::map<std::string, std::string> session_actor;

  // ---- access --------------------------------------------------------------------------------
  struct Caller {
    std::string token;
    std::optional<Grant> grant;
  };
  Caller Identify(const httplib::Request& req) {
    Caller c;
    if (req.has_param("token")) {
      c.token = req.get_param_value("token");
    } else if (const std::string auth = req.get_header_value("Authorization");
               auth.size() > 7 && (auth.starts_with("Bearer ") || auth.starts_with("bearer "))) {
      c.token = auth.substr(7);
    } else {
      c.token = CookieValue(req.get_header_value("Cookie"), kCookie);
    }
    c.grant = access->Find(c.token);
    return c;
  }

  void SendLogin(httplib::Response& res, const std::string& next, const std::string& message,
                 int status) {
    std::string page = PageText("login.html");
    auto replace = [&](std::string_view key, const std::string& value) {
      for (size_t p = page.find(key); p != std::string::npos; p = page.find(key, p)) {
        page.replace(p, key.size(), value);
        p += value.size();
      }
    };
    replace("{{next}}", HtmlEscape(next));
    replace("{{message}}", HtmlEscape(message));
    res.status = status;
    res.set_header("Cache-Control", "no-store");
    res.set_content(page, "text/html; charset=utf-8");
  }

  std::string CookieHeader(const std::string& token) const {
    return StrCat(kCookie, "=", token, "; Path=/; HttpOnly; SameSite=Strict",
                  options.tls_cert.empty() ? "" : "; Secure");
  }

  // A page: a viewer (or admin) token, else the login page. A valid ?token= becomes a cookie and
  // the page is reloaded without it (the token stays out of the address bar and history).
  // `actor` empty: a page of every actor (a publish token sees its own there).
  bool PageAccess(const httplib::Request& req, httplib::Response& res, const std::string& actor) {
    Caller c = Identify(req);
    if (!access->enforced()) return true;
    if (!c.grant || (!actor.empty() && !c.grant->MayView(actor))) {
      SendLogin(res, req.path,
                c.token.empty() ? ""
                : c.grant       ? StrCat("this token may not view actor '", actor,
                                         "' (a publish token sees only its own actors)")
                                : "unknown token",
                401);
      return false;
    }
    if (req.has_param("token")) {
      std::string rest;
      for (const auto& [k, v] : req.params) {
        if (k == "token") continue;
        rest += StrCat(rest.empty() ? "?" : "&", UrlEncode(k), "=", UrlEncode(v));
      }
      res.set_header("Set-Cookie", CookieHeader(c.token));
      res.set_redirect(req.path + rest, 303);
      return false;
    }
    return true;
  }

  // `actor` empty: any valid token (lists are filtered by ActorsJson).
  bool ApiAccess(const httplib::Request& req, httplib::Response& res, const std::string& actor,
                 Caller* caller = nullptr) {
    Caller c = Identify(req);
    if (access->enforced() && (!c.grant || (!actor.empty() && !c.grant->MayView(actor)))) {
      SendError(res, c.grant ? absl::PermissionDeniedError(
                                   StrCat("this token may not view actor '", actor, "'"))
                             : absl::UnauthenticatedError("log in with a viewer or admin token"));
      return false;
    }
    if (caller != nullptr) *caller = std::move(c);
    return true;
  }

  // ---- pages and assets ----------------------------------------------------------------------
  std::string PageText(const std::string& name) const {
    if (!options.assets_dir.empty()) {
      absl::StatusOr<std::string> text = ReadFileBytes(options.assets_dir + "/" + name);
      if (text.ok()) return *text;
    }
    std::optional<std::string_view> embedded = EmbeddedAsset(name);
    return embedded ? std::string(*embedded) : std::string();
  }

  void ServeAsset(const std::string& name, httplib::Response& res) {
    std::string text = PageText(name);
    if (text.empty()) {
      res.status = 404;
      res.set_content(StrCat("no asset '", name, "'\n"), "text/plain");
      return;
    }
    std::string type = "application/octet-stream";
    if (name.ends_with(".html")) type = "text/html; charset=utf-8";
    if (name.ends_with(".js")) type = "text/javascript; charset=utf-8";
    if (name.ends_with(".css")) type = "text/css; charset=utf-8";
    if (name.ends_with(".png")) type = "image/png";
    res.set_content(std::move(text), type);
  }

  void ServeThree(const std::string& file, httplib::Response& res) {
    static const std::map<std::string, std::string> kFiles = {
        {"three.min.js", "build/three.min.js"},
        {"OrbitControls.js", "examples/js/controls/OrbitControls.js"}};
    auto it = kFiles.find(file);
    absl::StatusOr<std::string> text = it == kFiles.end()
                                           ? absl::NotFoundError("")
                                           : ReadFileBytes(options.three_dir + "/" + it->second);
    if (!text.ok()) {
      res.status = 404;
      res.set_content(StrCat("three.js file '", file, "' is not in ", options.three_dir,
                             " (install Debian's libjs-three, or pass --three-dir)\n"),
                      "text/plain");
      return;
    }
    res.set_header("Cache-Control", "max-age=3600");
    res.set_content(*std::move(text), "text/javascript; charset=utf-8");
  }

  // ---- actors --------------------------------------------------------------------------------
  absl::StatusOr<std::vector<ActorInfo>> Actors() {
    std::lock_guard lock(actors_mu);
    const auto now = std::chrono::steady_clock::now();
    if (now - actors_fetched >= std::chrono::duration<double>(options.actors_refresh_s)) {
      absl::StatusOr<std::vector<ActorInfo>> list = client->ListActors();
      actors_fetched = now;
      actors_status = list.status();
      if (list.ok()) actors = *std::move(list);
    }
    if (!actors_status.ok()) return actors_status;
    return actors;
  }

  Json ActorsJson(const Caller& caller) {
    absl::StatusOr<std::vector<ActorInfo>> list = Actors();
    const int64_t now = NowUnixNs();
    Json out = {{"gateway_ns", now}, {"server", options.server}};
    if (!list.ok()) {
      out["error"] = std::string(list.status().message());
      out["actors"] = Json::array();
      return out;
    }
    std::map<std::string, FeedStats> feeds_by_actor;
    for (FeedStats& s : feeds->Stats()) feeds_by_actor[s.actor] = s;
    Json actors_json = Json::array();
    for (const ActorInfo& a : *list) {
      if (access->enforced() && !(caller.grant && caller.grant->MayView(a.name))) continue;
      Json j = ActorJson(a, now);
      auto it = feeds_by_actor.find(a.name);
      j["browsers"] = it == feeds_by_actor.end() ? 0 : it->second.streams;
      actors_json.push_back(std::move(j));
    }
    out["actors"] = std::move(actors_json);
    return out;
  }

  Json StatsJson() {
    Json feeds_json = Json::array();
    for (const FeedStats& s : feeds->Stats()) {
      feeds_json.push_back({{"actor", s.actor},
                            {"streams", s.streams},
                            {"poses", s.poses},
                            {"server_missed", s.server_missed},
                            {"delivered", s.delivered},
                            {"dropped", s.dropped},
                            {"connected", s.connected},
                            {"last_error", s.last_error}});
    }
    return {{"gateway_ns", NowUnixNs()},
            {"streams", feeds->total_streams()},
            {"queue_frames", options.queue_frames},
            {"feeds", feeds_json}};
  }

  // ---- the event stream ----------------------------------------------------------------------
  void ServeStream(const std::string& actor, httplib::Response& res) {
    if (feeds->total_streams() >= options.max_streams) {
      SendError(res, absl::UnavailableError(
                         StrCat("the gateway serves ", options.max_streams,
                                " streams already (--max-streams); close a tab or raise it")));
      return;
    }
    // The subscription waits for an actor without frames yet; one that does not exist is an
    // error here rather than an actor the server would create for the subscriber.
    if (absl::StatusOr<ActorInfo> info = client->GetActor(actor); !info.ok()) {
      SendError(res, info.status());
      return;
    }
    absl::StatusOr<Feeds::Stream> joined = feeds->Join(actor);
    if (!joined.ok()) {
      SendError(res, joined.status());
      return;
    }
    struct State {
      Feeds::Stream stream;
      bool hello = false;
      uint64_t dropped_total = 0;
      std::string event;
    };
    auto state = std::make_shared<State>();
    state->stream = *std::move(joined);
    res.set_header("Cache-Control", "no-store");
    res.set_header("X-Accel-Buffering", "no");
    res.set_chunked_content_provider(
        "text/event-stream",
        [this, state, actor](size_t, httplib::DataSink& sink) {
          if (stopping) {
            sink.done();
            return true;
          }
          std::string& ev = state->event;
          if (!state->hello) {
            state->hello = true;
            ev = StrCat("retry: 1000\nevent: hello\ndata: ",
                        Json{{"actor", actor},
                             {"gateway_ns", NowUnixNs()},
                             {"layout_version", 1},
                             {"queue_frames", options.queue_frames}}
                            .dump(),
                        "\n\n");
            return sink.write(ev.data(), ev.size());
          }
          std::optional<StreamQueue::Item> item =
              state->stream.queue->Pop(std::chrono::milliseconds(500));
          if (!item) {
            ev = ": idle\n\n";  // keeps proxies open and finds closed tabs
            return sink.write(ev.data(), ev.size());
          }
          state->dropped_total += item->dropped_before;
          ev.clear();
          StrAppend(&ev, "event: pose\ndata: ", *item->frame, "\ndata: ", item->dropped_before, " ",
                    state->dropped_total, " ", NowUnixNs(), "\n\n");
          return sink.write(ev.data(), ev.size());
        },
        [state](bool) { state->stream.membership.reset(); });
  }

  // ---- calibration ---------------------------------------------------------------------------
  absl::StatusOr<Client*> CalibrationClient(const Caller& caller, const std::string& actor) {
    if (access->enforced() && !(caller.grant && caller.grant->MayCalibrate(actor))) {
      return absl::PermissionDeniedError(
          StrCat("calibrating '", actor, "' needs the admin token or a publish token for it"));
    }
    // Without --tokens, calibration goes with the gateway's own token.
    const std::string key = access->enforced() ? caller.token : "";
    std::lock_guard lock(calib_mu);
    std::unique_ptr<Client>& c = calib_clients[key];
    if (!c) {
      ClientOptions o = client_options;
      if (access->enforced()) {
        o.token_file.clear();
        o.token = caller.token;
      }
      // A solve takes seconds (more on a busy machine); captures carry their own deadline.
      o.rpc_timeout = std::chrono::milliseconds(120000);
      absl::StatusOr<std::unique_ptr<Client>> made = Client::Connect(o);
      if (!made.ok()) {
        calib_clients.erase(key);
        return made.status();
      }
      c = *std::move(made);
    }
    return c.get();
  }

  absl::StatusOr<std::pair<Client*, std::string>> SessionClient(const httplib::Request& req,
                                                                const Caller& caller) {
    const std::string session = req.get_param_value("session");
    std::string actor;
    {
      std::lock_guard lock(calib_mu);
      auto it = session_actor.find(session);
      if (it == session_actor.end()) {
        return absl::NotFoundError(
            StrCat("no calibration session '", session, "' was started here"));
      }
      actor = it->second;
    }
    absl::StatusOr<Client*> c = CalibrationClient(caller, actor);
    if (!c.ok()) return c.status();
    return std::make_pair(*c, session);
  }

  void StartCalibration(const std::string& actor, const Caller& caller, httplib::Response& res) {
    absl::StatusOr<Client*> c = CalibrationClient(caller, actor);
    if (!c.ok()) return SendError(res, c.status());
    absl::StatusOr<ActorSkeleton> skeleton = (*c)->GetSkeleton(actor);
    if (!skeleton.ok()) return SendError(res, skeleton.status());
    absl::StatusOr<CalibrationSessionInfo> session = (*c)->StartCalibration(actor);
    if (!session.ok()) return SendError(res, session.status());
    {
      std::lock_guard lock(calib_mu);
      session_actor[session->session_id] = actor;
    }
    Json poses = Json::array();
    for (const CalibrationPoseInfo& p : session->poses) {
      poses.push_back({{"index", p.index},
                       {"name", p.name},
                       {"instructions", p.instructions},
                       {"joints", PoseFramesJson(skeleton->skeleton, p.dof_values)}});
    }
    SendJson(res, {{"session", session->session_id},
                   {"actor", actor},
                   {"skeleton", SkeletonJson(*skeleton)},
                   {"poses", poses}});
  }

  void Capture(const httplib::Request& req, const Caller& caller, httplib::Response& res) {
    absl::StatusOr<std::pair<Client*, std::string>> c = SessionClient(req, caller);
    if (!c.ok()) return SendError(res, c.status());
    const int pose = req.has_param("pose") ? std::atoi(req.get_param_value("pose").c_str()) : -1;
    const int round = req.has_param("round") ? std::atoi(req.get_param_value("round").c_str()) : 0;
    double timeout_s =
        req.has_param("timeout_s") ? std::atof(req.get_param_value("timeout_s").c_str()) : 15.0;
    if (!(timeout_s > 0 && timeout_s <= 120)) timeout_s = 15.0;
    absl::StatusOr<CapturedPose> got = c->first->CapturePose(
        c->second, pose, std::chrono::milliseconds(static_cast<int64_t>(1e3 * timeout_s)), 0,
        round);
    if (!got.ok()) return SendError(res, got.status());
    SendJson(res, {{"pose", got->pose_index},
                   {"round", got->round},
                   {"frames_used", got->frames_used},
                   {"hold_s", got->hold_s},
                   {"poses_captured", got->poses_captured},
                   {"poses_remaining", got->poses_remaining},
                   {"holds_captured", got->holds_captured}});
  }

  void Finish(const httplib::Request& req, const Caller& caller, httplib::Response& res) {
    absl::StatusOr<std::pair<Client*, std::string>> c = SessionClient(req, caller);
    if (!c.ok()) return SendError(res, c.status());
    const bool apply = req.get_param_value("apply") == "1";
    absl::StatusOr<CalibrationOutcome> r = c->first->FinishCalibration(c->second, apply);
    if (!r.ok()) return SendError(res, r.status());
    Json bones = Json::array();
    for (const BoneLengthEstimate& b : r->bone_lengths) {
      bones.push_back({{"bone", b.bone},
                       {"length_m", b.length_m},
                       {"sd_m", b.sd_m},
                       {"model_mean_m", b.model_mean_m},
                       {"observed", b.observed},
                       {"direction_change_deg", b.direction_change_deg}});
    }
    Json sensors = Json::array();
    for (size_t s = 0; s < r->sensor_sites.size() && s < kAllSensorSites.size(); ++s) {
      const SiteAttachment& a = r->sensor_sites[s];
      Json o = {{"site", std::string(SensorSiteName(kAllSensorSites[s]))},
                {"joint", a.joint_name},
                {"offset", TransformJson(a.offset)}};
      if (s < r->translation_sd_m.size()) {
        const Eigen::Vector3d& sd = r->translation_sd_m[s];
        o["translation_sd_m"] = {sd.x(), sd.y(), sd.z()};
      }
      if (s < r->rotation_sd_rad.size()) o["rotation_sd_deg"] = r->rotation_sd_rad[s] * 180 / M_PI;
      sensors.push_back(std::move(o));
    }
    if (apply) {
      std::lock_guard lock(calib_mu);
      session_actor.erase(c->second);
    }
    SendJson(res, {{"applied", r->applied},
                   {"converged", r->converged},
                   {"iterations", r->iterations},
                   {"message", r->message},
                   {"rms_position_mm", 1e3 * r->rms_position_error_m},
                   {"rms_orientation_deg", r->rms_orientation_error_rad * 180 / M_PI},
                   {"bones", bones},
                   {"sensors", sensors},
                   {"warnings", r->warnings}});
  }

  void Cancel(const httplib::Request& req, const Caller& caller, httplib::Response& res) {
    absl::StatusOr<std::pair<Client*, std::string>> c = SessionClient(req, caller);
    if (!c.ok()) return SendError(res, c.status());
    absl::Status s = c->first->CancelCalibration(c->second);
    {
      std::lock_guard lock(calib_mu);
      session_actor.erase(c->second);
    }
    if (!s.ok()) return SendError(res, s);
    SendJson(res, {{"cancelled", c->second}});
  }

  // ---- routes --------------------------------------------------------------------------------
  void Routes() {
    httplib::Server& s = *http;
    s.Get("/login", [this](const httplib::Request& req, httplib::Response& res) {
      SendLogin(res, req.has_param("next") ? req.get_param_value("next") : "/", "", 200);
    });
    s.Post("/login", [this](const httplib::Request& req, httplib::Response& res) {
      const std::string token = req.get_param_value("token");
      std::string next = req.has_param("next") ? req.get_param_value("next") : "/";
      if (next.empty() || next.front() != '/' || next.starts_with("//")) next = "/";
      if (!access->Find(token)) return SendLogin(res, next, "unknown token", 401);
      res.set_header("Set-Cookie", CookieHeader(token));
      res.set_redirect(next, 303);
    });
    s.Get("/logout", [this](const httplib::Request&, httplib::Response& res) {
      res.set_header("Set-Cookie", StrCat(kCookie, "=; Path=/; Max-Age=0"));
      res.set_redirect("/login", 303);
    });
    auto page = [this](const std::string& name, bool of_actor) {
      return [this, name, of_actor](const httplib::Request& req, httplib::Response& res) {
        if (PageAccess(req, res, of_actor ? std::string(req.matches[1]) : "")) {
          ServeAsset(name, res);
        }
      };
    };
    s.Get("/", page("index.html", false));
    s.Get("/scene", page("viewer.html", false));
    s.Get(ActorPath(""), page("viewer.html", true));
    s.Get(ActorPath("/calibrate"), page("calibrate.html", true));
    s.Get(R"(/assets/([A-Za-z0-9_.\-]+))",
          [this](const httplib::Request& req, httplib::Response& res) {
            ServeAsset(req.matches[1], res);
          });
    s.Get(R"(/three/([A-Za-z0-9_.\-]+))",
          [this](const httplib::Request& req, httplib::Response& res) {
            ServeThree(req.matches[1], res);
          });
    s.Get("/favicon.ico",
          [](const httplib::Request&, httplib::Response& res) { res.status = 204; });
    s.Get("/api/clock", [](const httplib::Request&, httplib::Response& res) {
      SendJson(res, {{"gateway_ns", NowUnixNs()}});
    });
    s.Get("/api/actors", [this](const httplib::Request& req, httplib::Response& res) {
      Caller c;
      if (ApiAccess(req, res, "", &c)) SendJson(res, ActorsJson(c));
    });
    s.Get("/api/stats", [this](const httplib::Request& req, httplib::Response& res) {
      Caller c;
      if (!ApiAccess(req, res, "", &c)) return;
      if (access->enforced() && !c.grant->MayViewAll()) {
        return SendError(res, absl::PermissionDeniedError("a viewer or admin token is needed"));
      }
      SendJson(res, StatsJson());
    });
    s.Get(ApiActorPath(""), [this](const httplib::Request& req, httplib::Response& res) {
      if (!ApiAccess(req, res, req.matches[1])) return;
      absl::StatusOr<ActorInfo> a = client->GetActor(req.matches[1]);
      if (!a.ok()) return SendError(res, a.status());
      SendJson(res, ActorJson(*a, NowUnixNs()));
    });
    s.Get(ApiActorPath("/skeleton"), [this](const httplib::Request& req, httplib::Response& res) {
      if (!ApiAccess(req, res, req.matches[1])) return;
      absl::StatusOr<ActorSkeleton> sk = client->GetSkeleton(req.matches[1]);
      if (!sk.ok()) return SendError(res, sk.status());
      SendJson(res, SkeletonJson(*sk));
    });
    s.Get(ApiActorPath("/stream"), [this](const httplib::Request& req, httplib::Response& res) {
      if (ApiAccess(req, res, req.matches[1])) ServeStream(req.matches[1], res);
    });
    s.Post(ApiActorPath("/calibration/start"),
           [this](const httplib::Request& req, httplib::Response& res) {
             Caller c;
             if (ApiAccess(req, res, req.matches[1], &c)) StartCalibration(req.matches[1], c, res);
           });
    s.Post("/api/calibration/capture", [this](const httplib::Request& req, httplib::Response& res) {
      Caller c;
      if (ApiAccess(req, res, "", &c)) Capture(req, c, res);
    });
    s.Post("/api/calibration/finish", [this](const httplib::Request& req, httplib::Response& res) {
      Caller c;
      if (ApiAccess(req, res, "", &c)) Finish(req, c, res);
    });
    s.Post("/api/calibration/cancel", [this](const httplib::Request& req, httplib::Response& res) {
      Caller c;
      if (ApiAccess(req, res, "", &c)) Cancel(req, c, res);
    });
  }
};

Gateway::Gateway(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Gateway::~Gateway() {
  Stop();
  impl_->feeds.reset();  // stops the subscriptions before the client goes
}

absl::StatusOr<std::unique_ptr<Gateway>> Gateway::Create(const GatewayOptions& options) {
  if (absl::Status valid = ValidateGatewayOptions(options); !valid.ok()) return valid;
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  absl::StatusOr<std::unique_ptr<AccessList>> access = AccessList::Open(options.tokens_file);
  if (!access.ok()) return access.status();
  impl->access = *std::move(access);
  ClientOptions& co = impl->client_options;
  co.server = options.server;
  co.token_file = options.server_token_file;
  if (!options.server_tls_ca.empty()) {
    absl::StatusOr<std::string> ca = ReadFileBytes(options.server_tls_ca);
    if (!ca.ok()) return ca.status();
    co.tls.enabled = true;
    co.tls.root_ca_pem = *std::move(ca);
    co.tls.server_name_override = options.server_tls_name;
  }
  // The server may still be starting (it loads its database before it answers).
  co.connect_timeout = std::chrono::milliseconds(30000);
  absl::StatusOr<std::unique_ptr<Client>> client = Client::Connect(co);
  if (!client.ok()) return client.status();
  impl->client = *std::move(client);
  impl->feeds = std::make_unique<Feeds>(impl->client.get(), options.queue_frames);
  if (!options.tls_cert.empty()) {
    for (const std::string& f : {options.tls_cert, options.tls_key}) {
      if (!std::ifstream(f)) return absl::NotFoundError(StrCat("cannot read ", f));
    }
    auto ssl =
        std::make_unique<httplib::SSLServer>(options.tls_cert.c_str(), options.tls_key.c_str());
    if (!ssl->is_valid()) {
      return absl::InvalidArgumentError(StrCat("--tls-cert ", options.tls_cert, " / --tls-key ",
                                               options.tls_key,
                                               ": not a usable certificate and key"));
    }
    impl->http = std::move(ssl);
  } else {
    impl->http = std::make_unique<httplib::Server>();
  }
  // One thread per connection: an event stream holds its thread for as long as the tab is open.
  const int threads = options.max_streams + 16;
  impl->http->new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
  impl->http->set_keep_alive_timeout(2);
  impl->http->set_payload_max_length(64 * 1024);
  impl->Routes();
  return std::unique_ptr<Gateway>(new Gateway(std::move(impl)));
}

absl::Status Gateway::Run() {
  std::string host;
  int port = 0;
  SplitHostPort(impl_->options.listen, &host, &port);
  int bound = port;
  if (port == 0) {
    bound = impl_->http->bind_to_any_port(host);
  } else if (!impl_->http->bind_to_port(host, port)) {
    bound = -1;
  }
  if (bound <= 0) {
    return absl::UnavailableError(StrCat("cannot listen on ", impl_->options.listen,
                                         " (in use, or not an address "
                                         "of this machine)"));
  }
  impl_->port = bound;
  if (!impl_->options.port_file.empty()) {
    if (absl::Status s =
            WriteFileBytes(impl_->options.port_file, StrCat("http_port=", bound, "\n"));
        !s.ok()) {
      return s;
    }
  }
  std::fprintf(stderr, "posecast-web: open %s://%s:%d/ (server %s)\n",
               impl_->options.tls_cert.empty() ? "http" : "https",
               host.find(':') != std::string::npos ? ("[" + host + "]").c_str() : host.c_str(),
               bound, impl_->options.server.c_str());
  if (impl_->stopping) return absl::OkStatus();
  if (!impl_->http->listen_after_bind()) {
    if (impl_->stopping) return absl::OkStatus();
    return absl::InternalError(StrCat("serving ", impl_->options.listen, " failed"));
  }
  return absl::OkStatus();
}

void Gateway::Stop() {
  impl_->stopping = true;
  if (impl_->http) impl_->http->stop();
}

int Gateway::port() const { return impl_->port; }

}  // namespace posecast::client::web
