#include "eval_outputs.h"

#include <cairo.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>

#include "absl/strings/str_format.h"
#include "posecast/core/amc.h"
#include "posecast/core/asf.h"
#include "posecast/core/bvh.h"
#include "posecast/core/file_io.h"
#include "posecast/core/str_cat.h"

namespace posecast::dbtools {
namespace {

namespace fs = std::filesystem;

std::string ResultName(const synth::MethodResult& r) {
  return StrCat(synth::LocalModelName(r.method), " ", synth::ControlModeName(r.controls));
}

std::string FileSafe(std::string_view s) {
  std::string out(s);
  for (char& c : out) {
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_' && c != '.') c = '_';
  }
  return out;
}

nlohmann::ordered_json MetricsJson(const synth::Metrics& m) {
  return {{"frames", m.frames},       {"mean_deg", m.mean_deg}, {"mpjpe_cm", m.mpjpe_cm},
          {"mpjre_deg", m.mpjre_deg}, {"jitter", m.jitter},     {"gt_jitter", m.gt_jitter}};
}

absl::Status MakeDir(const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return absl::PermissionDeniedError(StrCat(dir, ": cannot create folder: ", ec.message()));
  return absl::OkStatus();
}

// A colour per method, stable across charts.
void SetMethodColour(cairo_t* cr, synth::LocalModelKind kind) {
  switch (kind) {
    case synth::LocalModelKind::kOurs:
      cairo_set_source_rgb(cr, 0.80, 0.15, 0.15);
      break;
    case synth::LocalModelKind::kPaper:
      cairo_set_source_rgb(cr, 0.95, 0.60, 0.10);
      break;
    case synth::LocalModelKind::kLpcr:
      cairo_set_source_rgb(cr, 0.15, 0.45, 0.80);
      break;
    case synth::LocalModelKind::kLpca:
      cairo_set_source_rgb(cr, 0.20, 0.65, 0.30);
      break;
    case synth::LocalModelKind::kIk:
      cairo_set_source_rgb(cr, 0.55, 0.55, 0.55);
      break;
  }
}

void Text(cairo_t* cr, double x, double y, const std::string& text, double size,
          bool centred = false) {
  cairo_set_font_size(cr, size);
  cairo_text_extents_t extents;
  cairo_text_extents(cr, text.c_str(), &extents);
  cairo_move_to(cr, centred ? x - extents.width / 2 : x, y);
  cairo_show_text(cr, text.c_str());
}

// Axis frame with horizontal grid lines from 0 to y_max; returns the plot's pixel scale.
double Axes(cairo_t* cr, double left, double top, double width, double height, double y_max,
            const std::string& y_label) {
  cairo_set_source_rgb(cr, 0, 0, 0);
  cairo_set_line_width(cr, 1);
  const double step = y_max > 8 ? 2 : (y_max > 4 ? 1 : (y_max > 2 ? 0.5 : 0.25));
  for (double v = 0; v <= y_max + 1e-9; v += step) {
    const double y = top + height - v / y_max * height;
    cairo_set_source_rgb(cr, 0.88, 0.88, 0.88);
    cairo_move_to(cr, left, y);
    cairo_line_to(cr, left + width, y);
    cairo_stroke(cr);
    cairo_set_source_rgb(cr, 0, 0, 0);
    Text(cr, left - 36, y + 4, absl::StrFormat("%.2f", v), 11);
  }
  cairo_rectangle(cr, left, top, width, height);
  cairo_stroke(cr);
  cairo_save(cr);
  cairo_move_to(cr, 16, top + height / 2 + 40);
  cairo_rotate(cr, -M_PI / 2);
  cairo_set_font_size(cr, 12);
  cairo_show_text(cr, y_label.c_str());
  cairo_restore(cr);
  return height / y_max;
}

absl::Status WritePng(cairo_surface_t* surface, const std::string& path) {
  const cairo_status_t status = cairo_surface_write_to_png(surface, path.c_str());
  if (status != CAIRO_STATUS_SUCCESS) {
    return absl::DataLossError(
        StrCat(path, ": cannot write PNG: ", cairo_status_to_string(status)));
  }
  return absl::OkStatus();
}

// Draws the method legend at legend_y, writes the PNG and frees the surface.
absl::Status FinishChart(cairo_surface_t* surface, cairo_t* cr,
                         const std::vector<const synth::MethodResult*>& results, double left,
                         double legend_y, const std::string& path) {
  for (size_t r = 0; r < results.size(); ++r) {
    const double x = left + r * 110;
    SetMethodColour(cr, results[r]->method);
    cairo_rectangle(cr, x, legend_y, 14, 14);
    cairo_fill(cr);
    cairo_set_source_rgb(cr, 0, 0, 0);
    Text(cr, x + 20, legend_y + 12, std::string(synth::LocalModelName(results[r]->method)), 12);
  }
  cairo_destroy(cr);
  absl::Status status = WritePng(surface, path);
  cairo_surface_destroy(surface);
  return status;
}

absl::Status BarChart(const synth::EvalReport& report, synth::ControlMode controls,
                      const std::string& path) {
  std::vector<const synth::MethodResult*> results;
  std::set<std::string> label_set;
  for (const synth::MethodResult& r : report.results) {
    if (r.controls != controls) continue;
    results.push_back(&r);
    for (const auto& [label, metrics] : r.by_label) label_set.insert(label);
  }
  if (results.empty()) return absl::OkStatus();
  std::vector<std::string> groups(label_set.begin(), label_set.end());
  groups.push_back("overall");
  double y_max = 0.5;
  for (const auto* r : results) {
    y_max = std::max(y_max, r->overall.mean_deg);
    for (const auto& [label, m] : r->by_label) y_max = std::max(y_max, m.mean_deg);
  }
  y_max *= 1.15;
  const int width = 160 + 110 * static_cast<int>(groups.size());
  const int height = 420;
  cairo_surface_t* surface = cairo_image_surface_create(CAIRO_FORMAT_RGB24, width, height);
  cairo_t* cr = cairo_create(surface);
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_paint(cr);
  const double left = 70, top = 50, plot_w = width - 100, plot_h = height - 120;
  const double scale = Axes(cr, left, top, plot_w, plot_h, y_max, "mean joint-angle error (deg)");
  cairo_set_source_rgb(cr, 0, 0, 0);
  Text(cr, width / 2.0, 28,
       StrCat("Mean error per behaviour (", synth::ControlModeName(controls), ")"), 15, true);
  const double group_w = plot_w / groups.size();
  const double bar_w = group_w * 0.8 / results.size();
  for (size_t g = 0; g < groups.size(); ++g) {
    for (size_t r = 0; r < results.size(); ++r) {
      double value = results[r]->overall.mean_deg;
      if (groups[g] != "overall") {
        const auto it = results[r]->by_label.find(groups[g]);
        if (it == results[r]->by_label.end()) continue;
        value = it->second.mean_deg;
      }
      const double x = left + g * group_w + group_w * 0.1 + r * bar_w;
      SetMethodColour(cr, results[r]->method);
      cairo_rectangle(cr, x, top + plot_h - value * scale, bar_w - 2, value * scale);
      cairo_fill(cr);
      cairo_set_source_rgb(cr, 0, 0, 0);
      Text(cr, x + bar_w / 2, top + plot_h - value * scale - 4, absl::StrFormat("%.2f", value), 9,
           true);
    }
    cairo_set_source_rgb(cr, 0, 0, 0);
    Text(cr, left + (g + 0.5) * group_w, top + plot_h + 18, groups[g], 12, true);
  }
  return FinishChart(surface, cr, results, left, height - 36, path);
}

absl::Status FrameCurves(const synth::EvalReport& report, synth::ControlMode controls,
                         size_t sequence, const std::string& path) {
  std::vector<const synth::MethodResult*> results;
  size_t frames = 0;
  double y_max = 0.5;
  for (const synth::MethodResult& r : report.results) {
    if (r.controls != controls || sequence >= r.sequences.size()) continue;
    results.push_back(&r);
    const auto& curve = r.sequences[sequence].per_frame_deg;
    frames = std::max(frames, curve.size());
    for (double v : curve) y_max = std::max(y_max, v);
  }
  if (results.empty() || frames < 2) return absl::OkStatus();
  y_max = std::min(y_max * 1.1, 30.0);
  const int width = 900, height = 380;
  cairo_surface_t* surface = cairo_image_surface_create(CAIRO_FORMAT_RGB24, width, height);
  cairo_t* cr = cairo_create(surface);
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_paint(cr);
  const double left = 70, top = 50, plot_w = width - 100, plot_h = height - 110;
  const double scale = Axes(cr, left, top, plot_w, plot_h, y_max, "joint-angle error (deg)");
  cairo_set_source_rgb(cr, 0, 0, 0);
  const synth::SequenceResult& first = results.front()->sequences[sequence];
  Text(cr, width / 2.0, 28,
       StrCat("Per-frame error, ", first.name, " [", first.label, "] (",
              synth::ControlModeName(controls), ")"),
       15, true);
  Text(cr, left + plot_w / 2, top + plot_h + 20, "frame", 12, true);
  cairo_set_line_width(cr, 1.2);
  for (const auto* r : results) {
    const auto& curve = r->sequences[sequence].per_frame_deg;
    SetMethodColour(cr, r->method);
    for (size_t f = 0; f < curve.size(); ++f) {
      const double x = left + plot_w * f / (frames - 1);
      const double y = top + plot_h - std::min(curve[f], y_max) * scale;
      if (f == 0) {
        cairo_move_to(cr, x, y);
      } else {
        cairo_line_to(cr, x, y);
      }
    }
    cairo_stroke(cr);
  }
  return FinishChart(surface, cr, results, left, height - 30, path);
}

// AMC plus its ASF (named after the AMC, so posecast-db finds it) when the skeleton came from an
// ASF; BVH otherwise.
absl::Status WriteMotion(const Motion& motion, const std::string& stem) {
  absl::StatusOr<std::string> asf = WriteAsf(motion.skeleton);
  if (!asf.ok()) return WriteFileBytes(stem + ".bvh", WriteBvh(motion));
  absl::StatusOr<std::string> amc = WriteAmc(motion);
  if (!amc.ok()) return amc.status();
  if (absl::Status s = WriteFileBytes(stem + ".asf", *asf); !s.ok()) return s;
  return WriteFileBytes(stem + ".amc", *amc);
}

}  // namespace

void PrintEvalTable(const synth::EvalReport& report, std::ostream& out) {
  std::set<std::string> label_set;
  for (const auto& r : report.results) {
    for (const auto& [label, m] : r.by_label) label_set.insert(label);
  }
  out << absl::StrFormat("database poses: %d   test frames: %d\n", report.db_poses,
                         report.test_frames);
  out << absl::StrFormat("%-14s", "method");
  for (const std::string& label : label_set) out << absl::StrFormat(" %10s", label);
  out << absl::StrFormat(" %10s %10s %9s %9s %9s\n", "overall", "mean/label", "mpjpe_cm",
                         "mpjre_deg", "fps");
  for (const auto& r : report.results) {
    out << absl::StrFormat("%-14s", ResultName(r));
    for (const std::string& label : label_set) {
      const auto it = r.by_label.find(label);
      if (it == r.by_label.end()) {
        out << absl::StrFormat(" %10s", "-");
      } else {
        out << absl::StrFormat(" %10.3f", it->second.mean_deg);
      }
    }
    out << absl::StrFormat(" %10.3f %10.3f %9.3f %9.3f %9.0f\n", r.overall.mean_deg,
                           r.mean_over_labels, r.overall.mpjpe_cm, r.overall.mpjre_deg, r.fps);
  }
  out << "(mean absolute joint-angle error in degrees per DOF per frame, root translation "
         "excluded)\n";
}

void PrintWorstDofs(const synth::EvalReport& report, int count, std::ostream& out) {
  for (const auto& r : report.results) {
    const std::vector<double>& dof = r.overall.dof_deg;
    std::vector<int> order;
    double total = 0.0;
    for (size_t d = 0; d < dof.size() && d < report.dof_is_rotation.size(); ++d) {
      if (!report.dof_is_rotation[d]) continue;
      order.push_back(static_cast<int>(d));
      total += dof[d];
    }
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return dof[a] > dof[b]; });
    out << absl::StrFormat("worst DOFs, %s (degrees, share of the total error):\n", ResultName(r));
    for (int i = 0; i < count && i < static_cast<int>(order.size()); ++i) {
      const int d = order[i];
      out << absl::StrFormat("  %-16s %7.3f %5.1f %%\n", report.dof_names[d], dof[d],
                             total > 0.0 ? 100.0 * dof[d] / total : 0.0);
    }
  }
}

nlohmann::ordered_json EvalReportJson(const synth::EvalReport& report) {
  nlohmann::ordered_json j;
  j["db_poses"] = report.db_poses;
  j["test_frames"] = report.test_frames;
  nlohmann::ordered_json results = nlohmann::ordered_json::array();
  for (const auto& r : report.results) {
    nlohmann::ordered_json entry;
    entry["method"] = std::string(synth::LocalModelName(r.method));
    entry["controls"] = std::string(synth::ControlModeName(r.controls));
    entry["frames"] = r.overall.frames;
    entry["mean_deg"] = r.overall.mean_deg;
    entry["mpjpe_cm"] = r.overall.mpjpe_cm;
    entry["mpjre_deg"] = r.overall.mpjre_deg;
    entry["jitter"] = r.overall.jitter;
    entry["gt_jitter"] = r.overall.gt_jitter;
    entry["fps"] = r.fps;
    nlohmann::ordered_json by_label = nlohmann::ordered_json::object();
    for (const auto& [label, m] : r.by_label) by_label[label] = MetricsJson(m);
    entry["by_label"] = by_label;
    entry["mean_over_labels"] = r.mean_over_labels;
    nlohmann::ordered_json dof_deg = nlohmann::ordered_json::object();
    for (size_t d = 0; d < r.overall.dof_deg.size() && d < report.dof_names.size(); ++d) {
      if (report.dof_is_rotation[d]) dof_deg[report.dof_names[d]] = r.overall.dof_deg[d];
    }
    entry["dof_deg"] = dof_deg;
    nlohmann::ordered_json sequences = nlohmann::ordered_json::array();
    for (const auto& s : r.sequences) {
      nlohmann::ordered_json seq = MetricsJson(s.metrics);
      seq["name"] = s.name;
      seq["label"] = s.label;
      seq["cold_starts"] = s.cold_starts;
      seq["restarts"] = s.restarts;
      sequences.push_back(seq);
    }
    entry["sequences"] = sequences;
    results.push_back(entry);
  }
  j["results"] = results;
  return j;
}

absl::Status WriteEvalPlots(const synth::EvalReport& report, const std::string& dir) {
  if (absl::Status s = MakeDir(dir); !s.ok()) return s;
  std::set<synth::ControlMode> modes;
  for (const auto& r : report.results) modes.insert(r.controls);
  for (synth::ControlMode mode : modes) {
    const std::string mode_name = FileSafe(synth::ControlModeName(mode));
    if (absl::Status s = BarChart(report, mode, dir + "/error_by_label_" + mode_name + ".png");
        !s.ok()) {
      return s;
    }
    if (report.results.empty()) continue;
    std::set<std::string> labels_done;
    const auto& sequences = report.results.front().sequences;
    for (size_t i = 0; i < sequences.size(); ++i) {
      if (!labels_done.insert(sequences[i].label).second) continue;
      if (absl::Status s = FrameCurves(
              report, mode, i,
              dir + "/frames_" + FileSafe(sequences[i].name) + "_" + mode_name + ".png");
          !s.ok()) {
        return s;
      }
    }
  }
  return absl::OkStatus();
}

absl::Status SaveEvalOutputs(const synth::EvalReport& report,
                             const std::vector<synth::EvalSequence>& tests,
                             const std::string& dir) {
  if (absl::Status s = MakeDir(dir + "/truth"); !s.ok()) return s;
  if (absl::Status s = MakeDir(dir + "/signals"); !s.ok()) return s;
  for (size_t i = 0; i < tests.size(); ++i) {
    const std::string name = FileSafe(tests[i].name);
    if (absl::Status s = WriteMotion(tests[i].truth, dir + "/truth/" + name); !s.ok()) return s;
    std::string csv = "frame,site,px,py,pz,qw,qx,qy,qz,position_valid,orientation_valid\n";
    for (size_t f = 0; f < report.signals[i].size(); ++f) {
      for (int s = 0; s < kNumSensorSites; ++s) {
        const SiteReading& site = report.signals[i][f].sites[s];
        absl::StrAppendFormat(&csv, "%d,%s,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%d,%d\n", f,
                              std::string(SensorSiteName(kAllSensorSites[s])), site.position_m.x(),
                              site.position_m.y(), site.position_m.z(), site.orientation.w(),
                              site.orientation.x(), site.orientation.y(), site.orientation.z(),
                              site.position_valid ? 1 : 0, site.orientation_valid ? 1 : 0);
      }
    }
    if (absl::Status s = WriteFileBytes(dir + "/signals/" + name + ".csv", csv); !s.ok()) {
      return s;
    }
  }
  for (const auto& r : report.results) {
    const std::string sub =
        dir + "/" +
        FileSafe(StrCat(synth::LocalModelName(r.method), "_", synth::ControlModeName(r.controls)));
    if (absl::Status s = MakeDir(sub); !s.ok()) return s;
    for (size_t i = 0; i < r.sequences.size() && i < tests.size(); ++i) {
      if (r.sequences[i].poses.empty()) {
        return absl::FailedPreconditionError("eval results were computed without keep_poses");
      }
      Motion motion;
      motion.name = tests[i].name;
      motion.skeleton = tests[i].truth.skeleton;
      motion.fps = tests[i].truth.fps;
      motion.poses = r.sequences[i].poses;
      if (absl::Status s = WriteMotion(motion, sub + "/" + FileSafe(tests[i].name)); !s.ok()) {
        return s;
      }
    }
  }
  return absl::OkStatus();
}

}  // namespace posecast::dbtools
