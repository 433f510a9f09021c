#include "stick_figure.h"

#include <cairo.h>

#include <algorithm>
#include <limits>

#include "posecast/core/str_cat.h"

namespace posecast::client {

std::vector<Eigen::Vector2d> ProjectStickFigure(const Skeleton& skeleton, const GlobalPose& pose,
                                                const StickFigureOptions& options) {
  std::vector<Eigen::Vector3d> points;
  for (const RigidTransform& joint : pose.joints) points.push_back(joint.translation_m);
  for (const Eigen::Vector3d& site : pose.end_sites_m) points.push_back(site);
  std::vector<Eigen::Vector2d> out;
  if (points.empty()) return out;
  Eigen::Vector2d lo(std::numeric_limits<double>::infinity(),
                     std::numeric_limits<double>::infinity());
  Eigen::Vector2d hi = -lo;
  for (const Eigen::Vector3d& p : points) {
    lo = lo.cwiseMin(p.head<2>());
    hi = hi.cwiseMax(p.head<2>());
  }
  const double usable_w = options.width * (1.0 - 2.0 * options.margin);
  const double usable_h = options.height * (1.0 - 2.0 * options.margin);
  const Eigen::Vector2d extent = (hi - lo).cwiseMax(1e-6);
  const double scale = std::min(usable_w / extent.x(), usable_h / extent.y());
  const Eigen::Vector2d centre = 0.5 * (lo + hi);
  for (const Eigen::Vector3d& p : points) {
    out.emplace_back(options.width / 2.0 + (p.x() - centre.x()) * scale,
                     options.height / 2.0 - (p.y() - centre.y()) * scale);
  }
  return out;
}

absl::Status RenderStickFigurePng(const Skeleton& skeleton, const GlobalPose& pose,
                                  const std::string& path, const StickFigureOptions& options) {
  if (options.width < 16 || options.height < 16 || options.width > 8192 || options.height > 8192 ||
      !(options.margin >= 0.0 && options.margin < 0.5)) {
    return absl::InvalidArgumentError(
        StrCat(path, ": image size must be 16..8192 px and margin in [0, 0.5)"));
  }
  if (static_cast<int>(pose.joints.size()) != skeleton.num_joints() ||
      static_cast<int>(pose.end_sites_m.size()) != skeleton.num_end_sites()) {
    return absl::InvalidArgumentError(StrCat(path, ": pose was not computed for this skeleton"));
  }
  const std::vector<Eigen::Vector2d> px = ProjectStickFigure(skeleton, pose, options);
  cairo_surface_t* surface =
      cairo_image_surface_create(CAIRO_FORMAT_ARGB32, options.width, options.height);
  cairo_t* cr = cairo_create(surface);
  cairo_set_source_rgb(cr, 1.0, 1.0, 1.0);
  cairo_paint(cr);
  cairo_set_line_cap(cr, CAIRO_LINE_CAP_ROUND);
  cairo_set_line_width(cr, std::max(2.0, options.width / 160.0));
  cairo_set_source_rgb(cr, 0.15, 0.25, 0.55);
  for (int j = 1; j < skeleton.num_joints(); ++j) {
    const int parent = skeleton.parent(j);
    cairo_move_to(cr, px[parent].x(), px[parent].y());
    cairo_line_to(cr, px[j].x(), px[j].y());
  }
  for (int e = 0; e < skeleton.num_end_sites(); ++e) {
    const int parent = skeleton.end_site(e).parent;
    const Eigen::Vector2d& tip = px[skeleton.num_joints() + e];
    cairo_move_to(cr, px[parent].x(), px[parent].y());
    cairo_line_to(cr, tip.x(), tip.y());
  }
  cairo_stroke(cr);
  cairo_set_source_rgb(cr, 0.8, 0.2, 0.1);
  const double radius = std::max(2.0, options.width / 120.0);
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    cairo_new_sub_path(cr);
    cairo_arc(cr, px[j].x(), px[j].y(), radius, 0.0, 6.283185307179586);
  }
  cairo_fill(cr);
  if (!options.caption.empty()) {
    cairo_set_source_rgb(cr, 0.0, 0.0, 0.0);
    cairo_set_font_size(cr, 14.0);
    cairo_move_to(cr, 8.0, 20.0);
    cairo_show_text(cr, options.caption.c_str());
  }
  cairo_destroy(cr);
  const cairo_status_t status = cairo_surface_write_to_png(surface, path.c_str());
  cairo_surface_destroy(surface);
  if (status != CAIRO_STATUS_SUCCESS) {
    return absl::UnavailableError(
        StrCat(path, ": cannot write PNG: ", cairo_status_to_string(status)));
  }
  return absl::OkStatus();
}

}  // namespace posecast::client
