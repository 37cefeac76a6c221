#include "cannula/visual/figure.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <optional>
#include <sstream>

#include "cannula/core/math.h"
#include "cannula/core/xml.h"
#include "cannula/geometry/sphere.h"
#include "cannula/visual/cloud_sample.h"
#include "figure_steps.h"

namespace cannula::visual {

namespace {

constexpr double kGap = 16.0;
constexpr double kHeader = 64.0;
constexpr double kLegend = 80.0;
constexpr double kPad = 34.0;  // panel edge to drawing, room for title, axes, scale bar

std::string f(double v, int decimals = 2) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

std::string g(double v, int digits = 4) {
  if (std::isnan(v)) return "n/a";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

std::string tubeColour(std::size_t i) {
  static const char* kPalette[] = {"#d62728", "#1f77b4", "#2ca02c", "#9467bd",
                                   "#ff7f0e", "#8c564b", "#e377c2", "#17becf"};
  if (i < 8) return kPalette[i];
  // Beyond the palette: golden-angle hues, always distinct.
  const double h = std::fmod(static_cast<double>(i) * 137.50776, 360.0) / 60.0;
  const double c = 0.75 * 0.8, x = c * (1 - std::fabs(std::fmod(h, 2.0) - 1)), m = 0.75 - c;
  double r = 0, gr = 0, b = 0;
  switch (static_cast<int>(h)) {
    case 0:
      r = c;
      gr = x;
      break;
    case 1:
      r = x;
      gr = c;
      break;
    case 2:
      gr = c;
      b = x;
      break;
    case 3:
      gr = x;
      b = c;
      break;
    case 4:
      r = x;
      b = c;
      break;
    default:
      r = c;
      b = x;
      break;
  }
  char buf[16];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", static_cast<int>((r + m) * 255),
                static_cast<int>((gr + m) * 255), static_cast<int>((b + m) * 255));
  return buf;
}

// A mesh's or point cloud's colour, by its index in the figure's obstacle list.
const char* obstacleColour(std::size_t index) {
  static const char* kColours[] = {"#b08d6e", "#8fa876", "#c08a8a", "#c2a65a", "#7fa3b0"};
  return kColours[index % 5];
}

// The smallest disc radius a point cloud is drawn with (pixels), so that balls
// far smaller than a pixel still show.
constexpr double kMinDiscRadius = 0.75;

geometry::TriangleMesh boxMesh(const geometry::Aabb& b) {
  geometry::TriangleMesh m;
  for (int i = 0; i < 8; ++i)
    m.vertices.emplace_back(i & 1 ? b.max.x() : b.min.x(), i & 2 ? b.max.y() : b.min.y(),
                            i & 4 ? b.max.z() : b.min.z());
  m.triangles = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                 {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  return m;
}

}  // namespace

namespace detail {

std::vector<ViewDef> figureViews() {
  std::vector<ViewDef> out;
  out.push_back({"top", "Top view (x-y plane, looking down z)", "x", "y", Eigen::Vector3d::UnitX(),
                 Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ(), false});
  out.push_back({"front", "Front view (x-z plane, looking along +y)", "x", "z",
                 Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitZ(), -Eigen::Vector3d::UnitY(),
                 false});
  out.push_back({"side", "Side view (y-z plane, looking along -x)", "y", "z",
                 Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitX(),
                 false});
  const Eigen::Vector3d w = Eigen::Vector3d(1.0, -1.4, 0.9).normalized();
  const Eigen::Vector3d v = (Eigen::Vector3d::UnitZ() - w.z() * w).normalized();
  out.push_back({"oblique", "Oblique view (from +x, -y, +z)", "", "", v.cross(w), v, w, true});
  return out;
}

std::vector<DrawnObstacle> drawnObstacles(const geometry::ObstacleSet& obstacles,
                                          std::size_t max_cloud_points) {
  std::vector<DrawnObstacle> out;
  for (const auto& o : obstacles.obstacles()) {
    DrawnObstacle d;
    d.name = o->name();
    if (const auto* sphere = dynamic_cast<const geometry::Sphere*>(o.get())) {
      d.sphere = sphere;
      d.kind = "sphere";
      d.centre = sphere->center();
    } else if (const auto* cloud = dynamic_cast<const geometry::PointCloudObstacle*>(o.get())) {
      const auto& all = cloud->points();
      d.cloud = cloud;
      d.kind = "points";
      d.radius = cloud->radius();
      d.total_points = all.size();
      for (const std::size_t i : cloudSample(all.size(), max_cloud_points))
        d.points.push_back(all[i]);
      const geometry::Aabb b = cloud->bounds();
      d.centre = 0.5 * (b.min + b.max);
    } else {
      const geometry::Aabb b = o->bounds();
      if (auto mesh = o->boundaryMesh(); mesh && !mesh->triangles.empty()) {
        d.mesh = std::move(*mesh);
        d.kind = "mesh";
      } else if (b.min.allFinite() && b.max.allFinite()) {
        d.mesh = boxMesh(b);
        d.kind = "box";
      } else {
        continue;
      }
      d.centre = 0.5 * (b.min + b.max);
    }
    d.index = out.size();
    out.push_back(std::move(d));
  }
  return out;
}

std::vector<Eigen::Vector3d> arcPoints(const kinematics::Arc& arc) {
  const int n =
      std::max(1, static_cast<int>(std::ceil(arc.curvature * arc.length / (2.0 * kPi / 180.0))));
  std::vector<Eigen::Vector3d> pts;
  for (int k = 0; k <= n; ++k) pts.push_back(arc.point(arc.length * k / n));
  return pts;
}

FigureContent figureContent(const PlanView& view, std::size_t max_cloud_points) {
  FigureContent c;
  c.start = view.model.base().p_WB;
  c.target = view.target;
  c.tolerance = view.scene.planner.tolerance;
  // Per tube, the points of the arcs it is the outer wall of, in order.
  c.tube_points.assign(view.model.tubeCount(), {});
  for (const auto& arc : view.backbone.arcs()) {
    std::vector<Eigen::Vector3d> pts = arcPoints(arc);
    auto& into = c.tube_points[arc.tube];
    into.insert(into.end(), pts.begin() + (into.empty() ? 0 : 1), pts.end());
  }
  c.obstacles = drawnObstacles(view.obstacles, max_cloud_points);
  return c;
}

void Extent::add(double u, double v, double r) {
  if (!std::isfinite(u) || !std::isfinite(v)) return;
  u0 = std::min(u0, u - r), u1 = std::max(u1, u + r), v0 = std::min(v0, v - r),
  v1 = std::max(v1, v + r);
}

Extent viewExtent(const ViewDef& view, const FigureContent& content) {
  Extent e;
  auto add = [&](const Eigen::Vector3d& p, double r = 0.0) {
    e.add(p.dot(view.u), p.dot(view.v), r);
  };
  add(content.start);
  add(content.target, content.tolerance);
  for (const auto& pts : content.tube_points)
    for (const auto& p : pts) add(p);
  for (const auto& o : content.obstacles) {
    if (o.sphere) {
      add(o.sphere->center(), o.sphere->radius());
    } else if (o.cloud) {
      for (const auto& p : o.cloud->points()) add(p, o.radius);
    } else {
      for (const auto& p : o.mesh.vertices) add(p);
    }
  }
  return e;
}

double commonScale(const std::vector<Extent>& extents, double panel_width, double panel_height) {
  double scale = 1e300;
  for (const Extent& e : extents) {
    const double du = std::max(e.u1 - e.u0, 1e-12), dv = std::max(e.v1 - e.v0, 1e-12);
    scale = std::min({scale, (panel_width - 2 * kPad) / du, (panel_height - 2 * kPad - 10) / dv});
  }
  if (!std::isfinite(scale) || !(scale > 0.0)) scale = 1.0;
  return scale;
}

Eigen::Vector2d Panel::project(const Eigen::Vector3d& p_W) const {
  return Eigen::Vector2d(mx + (p_W.dot(u) - cu) * scale, my - (p_W.dot(v) - cv) * scale);
}

Panel panelAt(std::size_t index, const ViewDef& view, const Extent& extent, double scale,
              double panel_width, double panel_height) {
  Panel p;
  p.x0 = kGap + (index % 2) * (panel_width + kGap);
  p.y0 = kHeader + (index / 2) * (panel_height + kGap);
  p.scale = scale;
  p.u = view.u;
  p.v = view.v;
  const double cu = 0.5 * (extent.u0 + extent.u1), cv = 0.5 * (extent.v0 + extent.v1);
  p.cu = std::isfinite(cu) ? cu : 0.0;
  p.cv = std::isfinite(cv) ? cv : 0.0;
  p.mx = p.x0 + 0.5 * panel_width;
  p.my = p.y0 + 0.5 * panel_height + 5;  // drawing centre, below the title
  return p;
}

std::string headerNumbers(const planner::PlanResult& plan, const std::string& units,
                          double tolerance) {
  std::string numbers;
  if (plan.hasAttempt()) {
    numbers = "tip error " +
              (std::isfinite(plan.tip_error) ? f(plan.tip_error, 4) : g(plan.tip_error)) + " " +
              units + " (tolerance " + g(tolerance) + " " + units + ")  \xC2\xB7  min clearance " +
              (std::isinf(plan.min_clearance) ? std::string("none (no obstacles)")
                                              : g(plan.min_clearance) + " " + units);
    if (!plan.closest_obstacle.empty()) numbers += " (" + plan.closest_obstacle + ")";
    numbers += "  \xC2\xB7  cost " + g(plan.cost, 5);
  } else {
    numbers = "no configuration";
  }
  numbers += "  \xC2\xB7  time " + g(plan.time_s, 3) + " s";
  if (plan.method)
    numbers += std::string("  \xC2\xB7  method ") + planner::methodName(*plan.method);
  return numbers;
}

double niceLength(double at_most) {
  if (!(at_most > 0.0) || !std::isfinite(at_most)) return 1.0;
  const double p = std::pow(10.0, std::floor(std::log10(at_most)));
  for (double m : {5.0, 2.0, 1.0})
    if (m * p <= at_most) return m * p;
  return p;
}

std::string silhouettePath(const geometry::TriangleMesh& mesh,
                           const std::function<Eigen::Vector2d(const Eigen::Vector3d&)>& project,
                           double x0, double y0, double w, double h, double cell) {
  const int nx = std::max(1, static_cast<int>(std::ceil(w / cell)));
  const int ny = std::max(1, static_cast<int>(std::ceil(h / cell)));
  std::vector<unsigned char> grid(static_cast<std::size_t>(nx) * ny, 0);
  std::vector<Eigen::Vector2d> s;
  s.reserve(mesh.vertices.size());
  for (const auto& p : mesh.vertices) s.push_back((project(p) - Eigen::Vector2d(x0, y0)) / cell);
  auto mark = [&](int i, int j) {
    if (i >= 0 && j >= 0 && i < nx && j < ny) grid[static_cast<std::size_t>(j) * nx + i] = 1;
  };
  for (const auto& p : s)
    mark(static_cast<int>(std::floor(p.x())), static_cast<int>(std::floor(p.y())));
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector2d &a = s[t[0]], &b = s[t[1]], &c = s[t[2]];
    const double area = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
    if (area == 0.0) continue;
    const int i0 = std::max(0, static_cast<int>(std::floor(std::min({a.x(), b.x(), c.x()}))));
    const int i1 = std::min(nx - 1, static_cast<int>(std::floor(std::max({a.x(), b.x(), c.x()}))));
    const int j0 = std::max(0, static_cast<int>(std::floor(std::min({a.y(), b.y(), c.y()}))));
    const int j1 = std::min(ny - 1, static_cast<int>(std::floor(std::max({a.y(), b.y(), c.y()}))));
    for (int j = j0; j <= j1; ++j) {
      for (int i = i0; i <= i1; ++i) {
        const Eigen::Vector2d p(i + 0.5, j + 0.5);
        auto edge = [&](const Eigen::Vector2d& e0, const Eigen::Vector2d& e1) {
          return ((e1 - e0).x() * (p - e0).y() - (e1 - e0).y() * (p - e0).x()) * area;
        };
        if (edge(a, b) >= 0 && edge(b, c) >= 0 && edge(c, a) >= 0) mark(i, j);
      }
    }
  }
  std::string d;
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx;) {
      if (!grid[static_cast<std::size_t>(j) * nx + i]) {
        ++i;
        continue;
      }
      int k = i;
      while (k < nx && grid[static_cast<std::size_t>(j) * nx + k]) ++k;
      d += "M" + f(x0 + i * cell, 1) + " " + f(y0 + j * cell, 1) + "h" + f((k - i) * cell, 1) +
           "v" + f(cell, 1) + "h" + f(-(k - i) * cell, 1) + "z";
      i = k;
    }
  }
  return d;
}

std::string discsPath(const std::vector<Eigen::Vector3d>& points,
                      const std::function<Eigen::Vector2d(const Eigen::Vector3d&)>& project,
                      double radius_px) {
  const std::string r = f(radius_px), d = f(2 * radius_px);
  // Each circle: move to its left end, then two half circles.
  const std::string arcs =
      "a" + r + " " + r + " 0 1 0 " + d + " 0a" + r + " " + r + " 0 1 0 -" + d + " 0";
  std::string out;
  out.reserve(points.size() * (arcs.size() + 16));
  for (const auto& p : points) {
    const Eigen::Vector2d s = project(p);
    if (!s.allFinite()) continue;
    out += "M" + f(s.x() - radius_px, 1) + " " + f(s.y(), 1) + arcs;
  }
  return out;
}

}  // namespace detail

namespace {

using detail::DrawnObstacle;
using detail::FigureContent;
using detail::Panel;
using detail::ViewDef;

// Page sizes: two columns and two rows of panels, the header and the legend.
double pageWidth(const FigureOptions& options) { return 2 * options.panel_width + 3 * kGap; }
double pageHeight(const FigureOptions& options) {
  return kHeader + 2 * options.panel_height + kGap + kGap + kLegend;
}

void writeHeader(std::ostream& o, const std::string& title, const PlanView& pv) {
  const planner::PlanResult& plan = pv.plan;
  o << "<g class=\"header\">\n<text x=\"" << f(kGap, 0)
    << "\" y=\"26\" font-size=\"18\" font-weight=\"bold\">" << xmlEscape(title)
    << " <tspan class=\"status\" fill=\"" << (plan.success() ? "#1a7f37" : "#c62828") << "\">"
    << (plan.success() ? "success" : "FAILED") << "</tspan></text>\n";
  o << "<text class=\"numbers\" x=\"" << f(kGap, 0) << "\" y=\"46\" font-size=\"13\" fill=\"#222\">"
    << xmlEscape(detail::headerNumbers(plan, pv.scene.units, pv.scene.planner.tolerance))
    << "</text>\n";
  // A plan drawn with another scene's model (a plan of the circular model
  // replayed on physical tubes): say where this model puts the tip, as the
  // numbers above are the plan's own.
  std::string note;
  if (plan.hasAttempt()) {
    const Eigen::Vector3d tip = pv.backbone.tip();
    if (!tip.allFinite()) {
      note = std::string("this scene's model (") + pv.model.name() +
             ") has no backbone for these tube values";
    } else if ((tip - plan.tip).norm() > 1e-6 * std::max(1.0, plan.tip.norm())) {
      note = std::string("this scene's model (") + pv.model.name() + ") puts the tip " +
             g((tip - plan.target).norm(), 4) + " " + pv.scene.units +
             " from the target; the numbers above are the plan's";
    }
  }
  // One line below the numbers (the header has room for one): the reason
  // of a failed plan, then the note.
  const bool reason = !plan.success() && !plan.reason.empty();
  if (reason || !note.empty()) {
    o << "<text class=\"" << (reason ? "reason" : "replay") << "\" x=\"" << f(kGap, 0)
      << "\" y=\"60\" font-size=\"11\" fill=\"" << (reason ? "#c62828" : "#b35900") << "\">"
      << (reason ? "reason: " + xmlEscape(plan.reason) : "");
    if (!note.empty())
      o << (reason ? "  \xC2\xB7  " : "") << "<tspan class=\"replay\" fill=\"#b35900\">"
        << xmlEscape(note) << "</tspan>";
    o << "</text>\n";
  }
  o << "</g>\n";
}

// The 12 edges of a bounding box (corners in bit order x, y, z), dashed.
std::string boxEdgesPath(const DrawnObstacle& ob, const Panel& panel) {
  std::string d;
  for (int i = 0; i < 8; ++i)
    for (int axis = 0; axis < 3; ++axis) {
      if (i & (1 << axis)) continue;
      const Eigen::Vector2d a = panel.project(ob.mesh.vertices[i]);
      const Eigen::Vector2d b = panel.project(ob.mesh.vertices[i | (1 << axis)]);
      d += "M" + f(a.x()) + " " + f(a.y()) + "L" + f(b.x()) + " " + f(b.y());
    }
  return d;
}

// Obstacles far ones first, then their labels on top.
void writeObstacles(std::ostream& o, const ViewDef& vd, const Panel& panel,
                    const std::vector<DrawnObstacle>& obstacles, const FigureOptions& options) {
  std::vector<const DrawnObstacle*> order;
  for (const auto& ob : obstacles) order.push_back(&ob);
  std::stable_sort(order.begin(), order.end(), [&](const DrawnObstacle* a, const DrawnObstacle* b) {
    return a->centre.dot(vd.w) < b->centre.dot(vd.w);
  });
  const auto project = [&panel](const Eigen::Vector3d& p) { return panel.project(p); };
  for (const DrawnObstacle* ob : order) {
    if (ob->sphere) {
      const Eigen::Vector2d c = panel.project(ob->sphere->center());
      o << "<circle class=\"obstacle sphere\" data-name=\"" << xmlEscape(ob->name) << "\" cx=\""
        << f(c.x()) << "\" cy=\"" << f(c.y()) << "\" r=\"" << f(ob->sphere->radius() * panel.scale)
        << "\" fill=\"#8c9bb5\" fill-opacity=\"0.40\" stroke=\"#4a5872\" stroke-width=\"1\"/>\n";
    } else if (ob->kind == "box") {
      // No surface to show (e.g. an octree): its bounding box, dashed.
      o << "<path class=\"obstacle box\" data-name=\"" << xmlEscape(ob->name) << "\" d=\""
        << boxEdgesPath(*ob, panel)
        << "\" fill=\"none\" stroke=\"#6d5a48\" stroke-width=\"1\" stroke-dasharray=\"4 3\"/>\n";
    } else if (ob->kind == "points") {
      // One disc of the ball radius per drawn point, all in one path: the
      // projection of a union of balls is the union of their discs.
      o << "<path class=\"obstacle points\" data-name=\"" << xmlEscape(ob->name)
        << "\" data-points=\"" << ob->total_points << "\" data-drawn=\"" << ob->points.size()
        << "\" d=\""
        << detail::discsPath(ob->points, project,
                             std::max(kMinDiscRadius, ob->radius * panel.scale))
        << "\" fill=\"" << obstacleColour(ob->index) << "\" fill-opacity=\"0.55\"/>\n";
    } else {
      o << "<path class=\"obstacle mesh\" data-name=\"" << xmlEscape(ob->name) << "\" d=\""
        << detail::silhouettePath(ob->mesh, project, panel.x0, panel.y0, options.panel_width,
                                  options.panel_height, options.mesh_cell)
        << "\" fill=\"" << obstacleColour(ob->index) << "\" fill-opacity=\"0.45\"/>\n";
    }
  }
  for (const DrawnObstacle* ob : order) {
    const Eigen::Vector2d c = panel.project(ob->centre);
    o << "<text class=\"obstacle-label\" x=\"" << f(c.x()) << "\" y=\"" << f(c.y() + 3)
      << "\" font-size=\"9\" fill=\"#39445a\" text-anchor=\"middle\">" << xmlEscape(ob->name)
      << "</text>\n";
  }
}

// Tubes, outermost first, each its exposed arc.
void writeTubes(std::ostream& o, const Panel& panel, const FigureContent& content,
                const PlanView& pv) {
  for (std::size_t i = 0; i < content.tube_points.size(); ++i) {
    if (content.tube_points[i].empty()) continue;  // not exposed (a physical model)
    std::string pts;
    for (const auto& p : content.tube_points[i]) {
      const Eigen::Vector2d s = panel.project(p);
      pts += (pts.empty() ? "" : " ") + f(s.x()) + "," + f(s.y());
    }
    if (content.tube_points[i].size() == 1) pts += " " + pts;
    o << "<polyline class=\"tube\" data-tube=\"" << xmlEscape(pv.model.tube(i).name)
      << "\" points=\"" << pts << "\" fill=\"none\" stroke=\"" << tubeColour(i)
      << "\" stroke-width=\"" << f(std::max(1.5, pv.diameters[i] * panel.scale))
      << "\" stroke-linecap=\"round\" stroke-linejoin=\"round\"/>\n";
  }
}

// Start, target with its tolerance, tip.
void writeMarkers(std::ostream& o, const Panel& panel, const FigureContent& content,
                  const PlanView& pv) {
  const Eigen::Vector2d ps = panel.project(content.start), pt = panel.project(pv.target);
  o << "<rect class=\"start\" x=\"" << f(ps.x() - 4.5) << "\" y=\"" << f(ps.y() - 4.5)
    << "\" width=\"9\" height=\"9\" fill=\"#ffffff\" stroke=\"#000000\" stroke-width=\"1.5\"/>\n";
  o << "<circle class=\"tolerance\" cx=\"" << f(pt.x()) << "\" cy=\"" << f(pt.y()) << "\" r=\""
    << f(content.tolerance * panel.scale)
    << "\" fill=\"none\" stroke=\"#000000\" stroke-width=\"0.8\" stroke-dasharray=\"3 2\"/>\n";
  o << "<path class=\"target\" d=\"M" << f(pt.x() - 6) << " " << f(pt.y() - 6) << "L"
    << f(pt.x() + 6) << " " << f(pt.y() + 6) << "M" << f(pt.x() - 6) << " " << f(pt.y() + 6) << "L"
    << f(pt.x() + 6) << " " << f(pt.y() - 6) << "\" stroke=\"#000000\" stroke-width=\"2\"/>\n";
  if (pv.plan.hasAttempt()) {
    const Eigen::Vector2d pp = panel.project(pv.backbone.tip());
    o << "<circle class=\"tip\" cx=\"" << f(pp.x()) << "\" cy=\"" << f(pp.y())
      << "\" r=\"3.5\" fill=\"#ffcc00\" stroke=\"#000000\" stroke-width=\"1\"/>\n";
  }
}

// Axes, bottom left.
void writeAxes(std::ostream& o, const ViewDef& vd, const Panel& panel, double panel_height,
               const std::string& units) {
  const double ax = panel.x0 + 14, ay = panel.y0 + panel_height - 14;
  o << "<g class=\"axes\" font-size=\"10\" fill=\"#333\" stroke=\"#333\">\n";
  auto axis = [&](const Eigen::Vector2d& dir, const std::string& label) {
    const double len = 26.0;
    if (dir.norm() < 0.15) return;  // (nearly) along the line of sight
    const Eigen::Vector2d end = Eigen::Vector2d(ax, ay) + len * dir;
    const bool right = dir.x() > 0.9;  // a long label reads on from the arrow's end
    const Eigen::Vector2d lab =
        Eigen::Vector2d(ax, ay) + (len + (right ? 4 : 7)) * dir.normalized();
    o << "<path d=\"M" << f(ax) << " " << f(ay) << "L" << f(end.x()) << " " << f(end.y())
      << "\" stroke-width=\"1.2\"/><text x=\"" << f(lab.x()) << "\" y=\"" << f(lab.y() + 3.5)
      << "\" stroke=\"none\" text-anchor=\"" << (right ? "start" : "middle") << "\">"
      << xmlEscape(label) << "</text>\n";
  };
  if (vd.oblique) {
    for (int a = 0; a < 3; ++a) {
      const Eigen::Vector3d ea = Eigen::Vector3d::Unit(a);
      axis(Eigen::Vector2d(ea.dot(vd.u), -ea.dot(vd.v)),
           std::string(1, static_cast<char>('x' + a)));
    }
  } else {
    axis({1, 0}, vd.u_label + " (" + units + ")");
    axis({0, -1}, vd.v_label);
  }
  o << "</g>\n";
}

// Scale bar, bottom right.
void writeScaleBar(std::ostream& o, const Panel& panel, const FigureOptions& options,
                   const std::string& units) {
  const double pw = options.panel_width, scale = panel.scale;
  const double len = detail::niceLength(0.25 * pw / scale);
  const double px = len * scale, bx1 = panel.x0 + pw - 14, bx0 = bx1 - px,
               by = panel.y0 + options.panel_height - 12;
  o << "<g class=\"scale-bar\"><path d=\"M" << f(bx0) << " " << f(by - 4) << "v4h" << f(px)
    << "v-4\" fill=\"none\" "
    << "stroke=\"#000000\" stroke-width=\"1.5\"/><text x=\"" << f(0.5 * (bx0 + bx1)) << "\" y=\""
    << f(by - 7) << "\" font-size=\"10\" text-anchor=\"middle\">" << g(len) << " "
    << xmlEscape(units) << "</text></g>\n";
}

void writeView(std::ostream& o, const ViewDef& vd, const Panel& panel, const FigureContent& content,
               const PlanView& pv, const FigureOptions& options) {
  const std::string& units = pv.scene.units;
  o << "<g class=\"view\" id=\"view-" << vd.id << "\">\n";
  o << "<rect class=\"panel\" x=\"" << f(panel.x0, 1) << "\" y=\"" << f(panel.y0, 1)
    << "\" width=\"" << f(options.panel_width, 1) << "\" height=\"" << f(options.panel_height, 1)
    << "\" fill=\"#fbfbfd\" stroke=\"#c8ccd4\"/>\n";
  o << "<text class=\"view-title\" x=\"" << f(panel.x0 + 8, 1) << "\" y=\"" << f(panel.y0 + 17, 1)
    << "\" font-size=\"12\" fill=\"#333\">" << xmlEscape(vd.title) << ", " << xmlEscape(units)
    << "</text>\n";
  writeObstacles(o, vd, panel, content.obstacles, options);
  writeTubes(o, panel, content, pv);
  writeMarkers(o, panel, content, pv);
  writeAxes(o, vd, panel, options.panel_height, units);
  writeScaleBar(o, panel, options, units);
  o << "</g>\n";
}

// One entry per tube, wrapping into rows; returns the height of the rows.
double writeTubeLegend(std::ostream& o, const PlanView& pv, double ly, double width) {
  const std::string& units = pv.scene.units;
  double lx = kGap, row = 0;
  for (std::size_t i = 0; i < pv.model.tubeCount(); ++i) {
    const std::string label = pv.model.tube(i).name + "  \xC3\x98 " + g(pv.diameters[i], 3) + " " +
                              units + (pv.default_diameter[i] ? " (drawn default)" : "");
    o << "<path d=\"M" << f(lx) << " " << f(ly + row + 8) << "h24\" stroke=\"" << tubeColour(i)
      << "\" stroke-width=\"4\" "
      << "stroke-linecap=\"round\"/><text x=\"" << f(lx + 30) << "\" y=\"" << f(ly + row + 12)
      << "\">" << xmlEscape(label) << "</text>\n";
    lx += 42 + 6.2 * static_cast<double>(label.size());
    if (lx > width - 260) {
      lx = kGap;
      row += 16;
    }
  }
  return row;
}

// The markers' legend line at height `my`, and the closing note.
void writeMarkerLegend(std::ostream& o, double my, double tolerance, const std::string& units,
                       const std::vector<DrawnObstacle>& obstacles) {
  o << "<rect x=\"" << f(kGap + 1) << "\" y=\"" << f(my - 4.5)
    << "\" width=\"9\" height=\"9\" fill=\"#fff\" "
    << "stroke=\"#000\" stroke-width=\"1.5\"/><text x=\"" << f(kGap + 16) << "\" y=\"" << f(my + 4)
    << "\">start</text>\n";
  o << "<path d=\"M" << f(kGap + 76) << " " << f(my - 5)
    << "l10 10m-10 0l10 -10\" stroke=\"#000\" stroke-width=\"2\"/>"
    << "<circle cx=\"" << f(kGap + 81) << "\" cy=\"" << f(my)
    << "\" r=\"8\" fill=\"none\" stroke=\"#000\" "
    << "stroke-width=\"0.8\" stroke-dasharray=\"3 2\"/><text x=\"" << f(kGap + 96) << "\" y=\""
    << f(my + 4) << "\">target, tolerance " << g(tolerance) << " " << xmlEscape(units)
    << " (dashed)</text>\n";
  o << "<circle cx=\"" << f(kGap + 330) << "\" cy=\"" << f(my)
    << "\" r=\"3.5\" fill=\"#ffcc00\" stroke=\"#000\"/>"
    << "<text x=\"" << f(kGap + 340) << "\" y=\"" << f(my + 4) << "\">tip</text>\n";
  o << "<circle cx=\"" << f(kGap + 390) << "\" cy=\"" << f(my)
    << "\" r=\"6\" fill=\"#8c9bb5\" fill-opacity=\"0.4\" "
    << "stroke=\"#4a5872\"/><text x=\"" << f(kGap + 400) << "\" y=\"" << f(my + 4)
    << "\">sphere obstacle</text>\n";
  o << "<rect x=\"" << f(kGap + 500) << "\" y=\"" << f(my - 5)
    << "\" width=\"12\" height=\"10\" fill=\"#b08d6e\" "
    << "fill-opacity=\"0.45\"/><text x=\"" << f(kGap + 518) << "\" y=\"" << f(my + 4)
    << "\">mesh obstacle (silhouette)</text>\n";
  const bool clouds = std::any_of(obstacles.begin(), obstacles.end(),
                                  [](const DrawnObstacle& ob) { return ob.kind == "points"; });
  if (clouds) {
    o << "<path d=\"M" << f(kGap + 700) << " " << f(my)
      << "a3 3 0 1 0 6 0a3 3 0 1 0 -6 0m4 -3a3 3 0 1 0 6 0a3 3 0 1 0 -6 0m0 5a3 3 0 1 0 6 0a3 3 0 "
         "1 0 -6 0\" fill=\"#b08d6e\" fill-opacity=\"0.55\"/><text x=\""
      << f(kGap + 716) << "\" y=\"" << f(my + 4) << "\">point cloud obstacle (its balls)</text>\n";
  }
  o << "<text x=\"" << f(kGap) << "\" y=\"" << f(my + 22) << "\" fill=\"#666\" font-size=\"10\">"
    << "Each tube is drawn along the part it extends beyond the tube outside it, its width to "
       "scale (at least 1.5 px).</text>\n";
  // Per point cloud: how many of its points are drawn, and their radius.
  std::string note;
  for (const DrawnObstacle& ob : obstacles) {
    if (ob.kind != "points") continue;
    note += std::string(note.empty() ? "" : "  \xC2\xB7  ") + "point cloud " + ob.name + ": " +
            (ob.points.size() == ob.total_points
                 ? "all " + std::to_string(ob.total_points) + " points drawn"
                 : std::to_string(ob.points.size()) + " of " + std::to_string(ob.total_points) +
                       " points drawn (an even subsample in file order)") +
            ", discs of the ball radius " + g(ob.radius) + " " + units;
  }
  if (!note.empty())
    o << "<text class=\"points-note\" x=\"" << f(kGap) << "\" y=\"" << f(my + 36)
      << "\" fill=\"#666\" font-size=\"10\">"
      << xmlEscape(note + " (at least " + g(kMinDiscRadius) + " px).") << "</text>\n";
}

void writeLegend(std::ostream& o, const PlanView& pv, const FigureContent& content,
                 const FigureOptions& options) {
  const double ly = kHeader + 2 * options.panel_height + kGap + kGap + 4;
  o << "<g class=\"legend\" font-size=\"11\" fill=\"#222\">\n";
  const double row = writeTubeLegend(o, pv, ly, pageWidth(options));
  writeMarkerLegend(o, ly + row + 32, pv.scene.planner.tolerance, pv.scene.units,
                    content.obstacles);
  o << "</g>\n";
}

}  // namespace

std::string renderFigure(const PlanView& pv, const FigureOptions& options) {
  const FigureContent content = detail::figureContent(pv, options.max_cloud_points);
  // A line more for the point clouds' note.
  const bool clouds = std::any_of(content.obstacles.begin(), content.obstacles.end(),
                                  [](const DrawnObstacle& ob) { return ob.kind == "points"; });
  const double width = pageWidth(options), height = pageHeight(options) + (clouds ? 14 : 0);
  // One scale for every view: the largest that fits each view's content.
  const std::vector<ViewDef> defs = detail::figureViews();
  std::vector<detail::Extent> extents;
  for (const ViewDef& vd : defs) extents.push_back(detail::viewExtent(vd, content));
  const double scale = detail::commonScale(extents, options.panel_width, options.panel_height);

  std::ostringstream o;
  o << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
    << "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"" << f(width, 0)
    << "\" height=\"" << f(height, 0) << "\" viewBox=\"0 0 " << f(width, 0) << " " << f(height, 0)
    << "\" font-family=\"sans-serif\">\n";
  const std::string title =
      options.title.empty() ? "cannula plan: " + pv.scene.name : options.title;
  o << "<title>" << xmlEscape(title) << "</title>\n";
  o << "<rect width=\"100%\" height=\"100%\" fill=\"#ffffff\"/>\n";
  writeHeader(o, title, pv);
  for (std::size_t k = 0; k < defs.size(); ++k)
    writeView(
        o, defs[k],
        detail::panelAt(k, defs[k], extents[k], scale, options.panel_width, options.panel_height),
        content, pv, options);
  writeLegend(o, pv, content, options);
  o << "</svg>\n";
  return o.str();
}

}  // namespace cannula::visual
