#include "eval_outputs.h"

#include <cairo.h>

#include <algorithm>
#include <array>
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

nlohmann::ordered_json QualityJson(const synth::MotionQuality& q) {
  return {{"skating_cm_s", q.skating_cm_s},
          {"contact_share", q.contact_share},
          {"penetration_mean_cm", q.penetration_mean_cm},
          {"penetration_p99_cm", q.penetration_p99_cm},
          {"jerk_m_s3", q.jerk_m_s3},
          {"spike_share", q.spike_share},
          {"lag_frames", q.lag_frames}};
}

nlohmann::ordered_json MetricsJson(const synth::Metrics& m) {
  return {{"frames", m.frames},
          {"mean_deg", m.mean_deg},
          {"mpjpe_cm", m.mpjpe_cm},
          {"mpjre_deg", m.mpjre_deg},
          {"quality", QualityJson(m.quality)},
          {"truth_quality", QualityJson(m.truth_quality)}};
}

// The quality figures the table, JSON and plots report, in that order.
struct QualityColumn {
  const char* name;   // JSON key and table heading
  const char* title;  // plot title
  double (*value)(const synth::MotionQuality&);
};
constexpr QualityColumn kQualityColumns[] = {
    {"skating_cm_s", "Foot skating: horizontal speed in contact (cm/s)",
     [](const synth::MotionQuality& q) { return q.skating_cm_s; }},
    {"penetration_mean_cm", "Ground penetration, mean (cm)",
     [](const synth::MotionQuality& q) { return q.penetration_mean_cm; }},
    {"penetration_p99_cm", "Ground penetration, 99th percentile (cm)",
     [](const synth::MotionQuality& q) { return q.penetration_p99_cm; }},
    {"jerk_m_s3", "Jitter: mean jerk of joint positions (m/s^3)",
     [](const synth::MotionQuality& q) { return q.jerk_m_s3; }},
    {"spike_share_pct", "Acceleration above the truth's p99 (% of joint-frames)",
     [](const synth::MotionQuality& q) { return 100.0 * q.spike_share; }},
    {"lag_frames", "Lag behind the truth (frames, velocity cross-correlation)",
     [](const synth::MotionQuality& q) { return q.lag_frames; }},
};

absl::Status MakeDir(const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return absl::PermissionDeniedError(StrCat(dir, ": cannot create folder: ", ec.message()));
  return absl::OkStatus();
}

// A colour per method, stable across charts.
std::array<double, 3> MethodColour(synth::LocalModelKind kind) {
  switch (kind) {
    case synth::LocalModelKind::kOurs:
      return {0.80, 0.15, 0.15};
    case synth::LocalModelKind::kPaper:
      return {0.95, 0.60, 0.10};
    case synth::LocalModelKind::kLpcr:
      return {0.15, 0.45, 0.80};
    case synth::LocalModelKind::kLpca:
      return {0.20, 0.65, 0.30};
    case synth::LocalModelKind::kIk:
      return {0.55, 0.55, 0.55};
  }
  return {0, 0, 0};
}
void SetMethodColour(cairo_t* cr, synth::LocalModelKind kind) {
  const std::array<double, 3> rgb = MethodColour(kind);
  cairo_set_source_rgb(cr, rgb[0], rgb[1], rgb[2]);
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
  // About five grid lines, at 1, 2 or 5 × a power of ten.
  const double rough = y_max / 5;
  const double decade = std::pow(10.0, std::floor(std::log10(rough)));
  const double step = decade * (rough > 5 * decade ? 10 : rough > 2 * decade ? 5 : 2);
  for (double v = 0; v <= y_max + 1e-9; v += step) {
    const double y = top + height - v / y_max * height;
    cairo_set_source_rgb(cr, 0.88, 0.88, 0.88);
    cairo_move_to(cr, left, y);
    cairo_line_to(cr, left + width, y);
    cairo_stroke(cr);
    cairo_set_source_rgb(cr, 0, 0, 0);
    Text(cr, left - 36, y + 4, absl::StrFormat(step >= 1 ? "%.0f" : "%.2f", v), 11);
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

// One bar series of a grouped chart: a name, a colour and a value per group (NaN: no bar).
struct Series {
  std::string name;
  std::array<double, 3> rgb;
  std::vector<double> values;
};

constexpr std::array<double, 3> kTruthColour = {0.10, 0.10, 0.10};

// Grouped bars (one group per label, then "overall"), values printed above the bars.
absl::Status GroupedBarChart(const std::vector<std::string>& groups,
                             const std::vector<Series>& series, const std::string& title,
                             const std::string& y_label, const std::string& path) {
  if (series.empty() || groups.empty()) return absl::OkStatus();
  double y_max = 0.0;
  for (const Series& s : series) {
    for (double v : s.values) {
      if (std::isfinite(v)) y_max = std::max(y_max, v);
    }
  }
  y_max = y_max > 0 ? y_max * 1.15 : 1.0;
  const int width = 160 + 110 * static_cast<int>(groups.size());
  const int height = 420;
  cairo_surface_t* surface = cairo_image_surface_create(CAIRO_FORMAT_RGB24, width, height);
  cairo_t* cr = cairo_create(surface);
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_paint(cr);
  const double left = 70, top = 50, plot_w = width - 100, plot_h = height - 120;
  const double scale = Axes(cr, left, top, plot_w, plot_h, y_max, y_label);
  cairo_set_source_rgb(cr, 0, 0, 0);
  Text(cr, width / 2.0, 28, title, 15, true);
  const double group_w = plot_w / groups.size();
  const double bar_w = group_w * 0.8 / series.size();
  for (size_t g = 0; g < groups.size(); ++g) {
    for (size_t r = 0; r < series.size(); ++r) {
      const double value = g < series[r].values.size() ? series[r].values[g] : NAN;
      if (!std::isfinite(value)) continue;
      const double x = left + g * group_w + group_w * 0.1 + r * bar_w;
      cairo_set_source_rgb(cr, series[r].rgb[0], series[r].rgb[1], series[r].rgb[2]);
      cairo_rectangle(cr, x, top + plot_h - value * scale, bar_w - 2, value * scale);
      cairo_fill(cr);
      cairo_set_source_rgb(cr, 0, 0, 0);
      Text(cr, x + bar_w / 2, top + plot_h - value * scale - 4,
           absl::StrFormat(value >= 100 ? "%.0f" : "%.2f", value), 9, true);
    }
    cairo_set_source_rgb(cr, 0, 0, 0);
    Text(cr, left + (g + 0.5) * group_w, top + plot_h + 18, groups[g], 12, true);
  }
  for (size_t r = 0; r < series.size(); ++r) {
    const double x = left + r * 110;
    cairo_set_source_rgb(cr, series[r].rgb[0], series[r].rgb[1], series[r].rgb[2]);
    cairo_rectangle(cr, x, height - 36, 14, 14);
    cairo_fill(cr);
    cairo_set_source_rgb(cr, 0, 0, 0);
    Text(cr, x + 20, height - 24, series[r].name, 12);
  }
  cairo_destroy(cr);
  absl::Status status = WritePng(surface, path);
  cairo_surface_destroy(surface);
  return status;
}

std::vector<const synth::MethodResult*> ResultsOf(const synth::EvalReport& report,
                                                  synth::ControlMode controls) {
  std::vector<const synth::MethodResult*> results;
  for (const synth::MethodResult& r : report.results) {
    if (r.controls == controls) results.push_back(&r);
  }
  return results;
}

// The labels of the results, then "overall".
std::vector<std::string> Groups(const std::vector<const synth::MethodResult*>& results) {
  std::set<std::string> labels;
  for (const auto* r : results) {
    for (const auto& [label, metrics] : r->by_label) labels.insert(label);
  }
  std::vector<std::string> groups(labels.begin(), labels.end());
  groups.push_back("overall");
  return groups;
}

// A result's metrics for a group of Groups(); nullptr when it has no such label.
const synth::Metrics* GroupMetrics(const synth::MethodResult& r, const std::string& group) {
  if (group == "overall") return &r.overall;
  const auto it = r.by_label.find(group);
  return it == r.by_label.end() ? nullptr : &it->second;
}

absl::Status BarChart(const synth::EvalReport& report, synth::ControlMode controls,
                      const std::string& path) {
  const std::vector<const synth::MethodResult*> results = ResultsOf(report, controls);
  if (results.empty()) return absl::OkStatus();
  const std::vector<std::string> groups = Groups(results);
  std::vector<Series> series;
  for (const auto* r : results) {
    Series s{std::string(synth::LocalModelName(r->method)), MethodColour(r->method), {}};
    for (const std::string& g : groups) {
      const synth::Metrics* m = GroupMetrics(*r, g);
      s.values.push_back(m ? m->mean_deg : NAN);
    }
    series.push_back(std::move(s));
  }
  return GroupedBarChart(
      groups, series, StrCat("Mean error per behaviour (", synth::ControlModeName(controls), ")"),
      "mean joint-angle error (deg)", path);
}

// One chart per quality figure: every method and the ground truth, per behaviour.
absl::Status QualityCharts(const synth::EvalReport& report, synth::ControlMode controls,
                           const std::string& dir, const std::string& mode_name) {
  const std::vector<const synth::MethodResult*> results = ResultsOf(report, controls);
  if (results.empty()) return absl::OkStatus();
  const std::vector<std::string> groups = Groups(results);
  for (const QualityColumn& column : kQualityColumns) {
    std::vector<Series> series;
    for (const auto* r : results) {
      Series s{std::string(synth::LocalModelName(r->method)), MethodColour(r->method), {}};
      for (const std::string& g : groups) {
        const synth::Metrics* m = GroupMetrics(*r, g);
        s.values.push_back(m ? column.value(m->quality) : NAN);
      }
      series.push_back(std::move(s));
    }
    Series truth{"truth", kTruthColour, {}};
    for (const std::string& g : groups) {
      const synth::Metrics* m = GroupMetrics(*results.front(), g);
      truth.values.push_back(m ? column.value(m->truth_quality) : NAN);
    }
    series.push_back(std::move(truth));
    const std::string path = StrCat(dir, "/quality_", column.name, "_", mode_name, ".png");
    if (absl::Status s = GroupedBarChart(
            groups, series, StrCat(column.title, " (", synth::ControlModeName(controls), ")"),
            column.name, path);
        !s.ok()) {
      return s;
    }
  }
  return absl::OkStatus();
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

// Per quality figure: a row per result and one for the ground truth, a column per label, the
// pooled overall figure and the plain mean over labels.
void PrintQualityTables(const synth::EvalReport& report, const std::set<std::string>& labels,
                        std::ostream& out) {
  if (report.results.empty()) return;
  const auto row = [&](const std::string& name, const synth::MethodResult& r, bool truth,
                       const QualityColumn& column) {
    const auto value = [&](const synth::Metrics& m) {
      return column.value(truth ? m.truth_quality : m.quality);
    };
    out << absl::StrFormat("%-14s", name);
    double sum = 0.0;
    int count = 0;
    for (const std::string& label : labels) {
      const auto it = r.by_label.find(label);
      if (it == r.by_label.end()) {
        out << absl::StrFormat(" %10s", "-");
        continue;
      }
      out << absl::StrFormat(" %10.3f", value(it->second));
      sum += value(it->second);
      ++count;
    }
    out << absl::StrFormat(" %10.3f %10.3f\n", value(r.overall), count > 0 ? sum / count : 0.0);
  };
  out << "motion quality (docs/evaluation.md): truth contact = toe base or ankle within "
      << absl::StrFormat("%.0f cm of its floor level and slower than %.0f cm/s\n",
                         100 * report.contact.height_m, 100 * report.contact.speed_m_s);
  for (const QualityColumn& column : kQualityColumns) {
    out << absl::StrFormat("%-14s", column.name);
    for (const std::string& label : labels) out << absl::StrFormat(" %10s", label);
    out << absl::StrFormat(" %10s %10s\n", "overall", "mean/label");
    for (const auto& r : report.results) row(ResultName(r), r, false, column);
    row("truth", report.results.front(), true, column);
  }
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
  PrintQualityTables(report, label_set, out);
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
    entry["quality"] = QualityJson(r.overall.quality);
    entry["truth_quality"] = QualityJson(r.overall.truth_quality);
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
  // The ground truth's own quality figures, the reference of every method's.
  if (!report.results.empty()) {
    const synth::MethodResult& first = report.results.front();
    nlohmann::ordered_json truth;
    truth["contact"] = {{"height_m", report.contact.height_m},
                        {"speed_m_s", report.contact.speed_m_s},
                        {"floor_percentile", report.contact.floor_percentile}};
    truth["quality"] = QualityJson(first.overall.truth_quality);
    nlohmann::ordered_json by_label = nlohmann::ordered_json::object();
    for (const auto& [label, m] : first.by_label) by_label[label] = QualityJson(m.truth_quality);
    truth["by_label"] = by_label;
    j["truth"] = truth;
  }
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
    if (absl::Status s = QualityCharts(report, mode, dir, mode_name); !s.ok()) return s;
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
