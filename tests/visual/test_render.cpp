// The SVG figure: parsed as XML (expat), then its drawn elements checked.
#include <expat.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <map>
#include <set>
#include <sstream>

#include "cannula/geometry/point_cloud.h"
#include "cannula/geometry/sphere.h"
#include "cannula/geometry/sphere_mesh.h"
#include "cannula/visual/figure.h"
#include "cannula/visual/tube_surface.h"
#include "visual/visual_test_util.h"

namespace cannula::visual {
namespace {

struct Element {
  std::string tag;
  std::map<std::string, std::string> attributes;
  std::string text;
  std::string view;  // id of the enclosing g.view, if any
  bool hasClass(const std::string& c) const {
    const auto it = attributes.find("class");
    if (it == attributes.end()) return false;
    std::istringstream in(it->second);
    for (std::string w; in >> w;)
      if (w == c) return true;
    return false;
  }
  double number(const std::string& a) const { return std::stod(attributes.at(a)); }
};

struct Document {
  bool well_formed = false;
  std::string error;
  std::vector<Element> elements;  // document order
  std::vector<std::size_t> open;  // stack of indices
  std::vector<std::string> views;

  std::vector<const Element*> find(const std::string& tag, const std::string& cls,
                                   const std::string& view = "") const {
    std::vector<const Element*> out;
    for (const auto& e : elements)
      if (e.tag == tag && (cls.empty() || e.hasClass(cls)) && (view.empty() || e.view == view))
        out.push_back(&e);
    return out;
  }
};

Document parseXml(const std::string& text) {
  Document doc;
  XML_Parser parser = XML_ParserCreate("UTF-8");
  XML_SetUserData(parser, &doc);
  XML_SetElementHandler(
      parser,
      [](void* data, const XML_Char* name, const XML_Char** atts) {
        auto& d = *static_cast<Document*>(data);
        Element e;
        e.tag = name;
        for (int i = 0; atts[i]; i += 2) e.attributes[atts[i]] = atts[i + 1];
        e.view = d.views.empty() ? "" : d.views.back();
        if (e.tag == "g" && e.hasClass("view")) e.view = e.attributes["id"];
        d.views.push_back(e.view);
        d.open.push_back(d.elements.size());
        d.elements.push_back(std::move(e));
      },
      [](void* data, const XML_Char*) {
        auto& d = *static_cast<Document*>(data);
        d.open.pop_back();
        d.views.pop_back();
      });
  XML_SetCharacterDataHandler(parser, [](void* data, const XML_Char* s, int len) {
    auto& d = *static_cast<Document*>(data);
    for (std::size_t i : d.open) d.elements[i].text.append(s, static_cast<std::size_t>(len));
  });
  doc.well_formed =
      XML_Parse(parser, text.data(), static_cast<int>(text.size()), 1) == XML_STATUS_OK;
  if (!doc.well_formed) doc.error = XML_ErrorString(XML_GetErrorCode(parser));
  XML_ParserFree(parser);
  return doc;
}

struct Fixture {
  std::unique_ptr<evaluation::Problem> problem =
      evaluation::loadProblem(std::string(CANNULA_ASSETS_DIR) + "/example/example.json");
  planner::PlanResult plan;
  Fixture() {
    plan.status = planner::PlanStatus::kSuccess;
    plan.q.resize(6);
    plan.q << 7.089, 4.61, 6.374, 1.758, 3.995, 0.415;
    plan.target = Eigen::Vector3d(11, 9, 14);
    plan.tip_error = 0.0123;
    plan.min_clearance = 0.4918;
    plan.cost = 1.15057;
    plan.time_s = 0.312;
    plan.method = planner::Method::kPaper;
  }
  std::string render(const geometry::ObstacleSet* obstacles = nullptr) const {
    return renderFigure(makePlanView(problem->scene, problem->model,
                                     obstacles ? *obstacles : problem->obstacles, plan,
                                     "plan.json"));
  }
};

const std::vector<std::string> kViews = {"view-top", "view-front", "view-side", "view-oblique"};

TEST(Figure, IsWellFormedSelfContainedSvg) {
  const Fixture fx;
  const std::string svg = fx.render();
  const Document doc = parseXml(svg);
  ASSERT_TRUE(doc.well_formed) << doc.error;
  ASSERT_FALSE(doc.elements.empty());
  EXPECT_EQ(doc.elements[0].tag, "svg");
  EXPECT_EQ(doc.elements[0].attributes.at("xmlns"), "http://www.w3.org/2000/svg");
  for (const auto& e : doc.elements) {
    EXPECT_NE(e.tag, "script");
    EXPECT_NE(e.tag, "image");
    EXPECT_NE(e.tag, "style");  // no @import or @font-face possible
    for (const auto& [name, value] : e.attributes) {
      EXPECT_EQ(name.find("href"), std::string::npos) << e.tag;
      EXPECT_EQ(value.find("url("), std::string::npos) << e.tag;
    }
  }
}

TEST(Figure, FourViewsEachWithTubesObstaclesMarkersAndScaleBar) {
  const Fixture fx;
  const Document doc = parseXml(fx.render());
  ASSERT_TRUE(doc.well_formed) << doc.error;
  ASSERT_EQ(doc.find("g", "view").size(), 4u);
  for (const std::string& v : kViews) {
    ASSERT_EQ(doc.find("g", "view", v).size(), 1u) << v;
    const auto tubes = doc.find("polyline", "tube", v);
    ASSERT_EQ(tubes.size(), 3u) << v;
    std::set<std::string> colours, names;
    for (const Element* t : tubes) {
      colours.insert(t->attributes.at("stroke"));
      names.insert(t->attributes.at("data-tube"));
      EXPECT_GE(t->number("stroke-width"), 1.5);
    }
    EXPECT_EQ(colours.size(), 3u) << v;
    EXPECT_EQ(names, (std::set<std::string>{"outer", "middle", "inner"}));
    EXPECT_EQ(doc.find("circle", "sphere", v).size(), 6u) << v;
    EXPECT_EQ(doc.find("rect", "start", v).size(), 1u) << v;
    EXPECT_EQ(doc.find("path", "target", v).size(), 1u) << v;
    EXPECT_EQ(doc.find("circle", "tolerance", v).size(), 1u) << v;
    EXPECT_EQ(doc.find("circle", "tip", v).size(), 1u) << v;
    const auto bars = doc.find("g", "scale-bar", v);
    ASSERT_EQ(bars.size(), 1u) << v;
    EXPECT_NE(bars[0]->text.find(" cm"), std::string::npos);
  }
  EXPECT_EQ(doc.find("g", "legend").size(), 1u);
}

TEST(Figure, ShowsTheKeyNumbers) {
  const Fixture fx;
  const Document doc = parseXml(fx.render());
  const auto numbers = doc.find("text", "numbers");
  ASSERT_EQ(numbers.size(), 1u);
  const std::string& t = numbers[0]->text;
  for (const char* s : {"tip error 0.0123 cm", "tolerance 0.3 cm", "min clearance 0.4918 cm",
                        "cost 1.1506", "time 0.312 s", "method paper"})
    EXPECT_NE(t.find(s), std::string::npos) << s << " in: " << t;
  const auto status = doc.find("tspan", "status");
  ASSERT_EQ(status.size(), 1u);
  EXPECT_EQ(status[0]->text, "success");
}

// Spheres are projected exactly: in every orthographic view a circle's
// radius is radius * scale and centres are apart by their projected offset.
TEST(Figure, SpheresAndTipProjectedExactlyWithOneScale) {
  const Fixture fx;
  const Document doc = parseXml(fx.render());
  const auto& obstacles = fx.problem->obstacles;
  const std::map<std::string, std::pair<int, int>> axes = {
      {"view-top", {0, 1}}, {"view-front", {0, 2}}, {"view-side", {1, 2}}};
  const auto& s0 = dynamic_cast<const geometry::Sphere&>(obstacles[0]);
  double scale = -1;
  for (const auto& [view, uv] : axes) {
    const auto circles = doc.find("circle", "sphere", view);
    ASSERT_EQ(circles.size(), obstacles.size());
    std::map<std::string, const Element*> by_name;
    for (const Element* c : circles) by_name[c->attributes.at("data-name")] = c;
    const Element* c0 = by_name.at(s0.name());
    const double s = c0->number("r") / s0.radius();
    if (scale < 0) scale = s;
    EXPECT_NEAR(s, scale, 0.01) << view;  // r is written with 2 decimals
    for (std::size_t j = 1; j < obstacles.size(); ++j) {
      const auto& sj = dynamic_cast<const geometry::Sphere&>(obstacles[j]);
      const Element* cj = by_name.at(sj.name());
      EXPECT_NEAR(cj->number("r"), sj.radius() * s, 0.02) << view;
      EXPECT_NEAR(cj->number("cx") - c0->number("cx"), (sj.center() - s0.center())[uv.first] * s,
                  0.05);
      EXPECT_NEAR(cj->number("cy") - c0->number("cy"), -(sj.center() - s0.center())[uv.second] * s,
                  0.05);
    }
    const Element* tip = doc.find("circle", "tip", view).at(0);
    const Eigen::Vector3d tip_W = fx.problem->model.backbone(fx.plan.q).tip();
    EXPECT_NEAR(tip->number("cx") - c0->number("cx"), (tip_W - s0.center())[uv.first] * s, 0.05);
    EXPECT_NEAR(tip->number("cy") - c0->number("cy"), -(tip_W - s0.center())[uv.second] * s, 0.05);
    const Element* tol = doc.find("circle", "tolerance", view).at(0);
    EXPECT_NEAR(tol->number("r"), 0.3 * s, 0.011);
  }
}

// Area covered by a silhouette path of runs "Mx yhWvHh-Wz".
double runArea(const std::string& d) {
  double area = 0;
  std::size_t at = 0;
  while ((at = d.find('h', at)) != std::string::npos) {
    const double w = std::stod(d.substr(at + 1));
    const std::size_t v = d.find('v', at);
    const double h = std::stod(d.substr(v + 1));
    area += w * h;
    at = d.find('z', v);
  }
  return area;
}

TEST(Figure, LargeMeshIsASmallSilhouetteOfTheRightArea) {
  // An 81k-triangle sphere mesh served as a mesh, beside one analytic sphere
  // of the same size for comparison.
  const Eigen::Vector3d c(12, 12, 8);
  const double r = 2.5;
  geometry::ObstacleSet set(
      {std::make_shared<test::SurfaceObstacle>(geometry::sphereMesh(c, r, 143), "blob"),
       std::make_shared<geometry::Sphere>(Eigen::Vector3d(8, 8, 8), r)});
  const Fixture fx;
  const std::string svg = fx.render(&set);
  const Document doc = parseXml(svg);
  ASSERT_TRUE(doc.well_formed) << doc.error;
  EXPECT_LT(svg.size(), 200u * 1024u) << "an 81k-triangle mesh must not bloat the figure";
  for (const std::string& v : kViews) {
    const auto meshes = doc.find("path", "mesh", v);
    ASSERT_EQ(meshes.size(), 1u) << v;
    const auto spheres = doc.find("circle", "sphere", v);
    ASSERT_EQ(spheres.size(), 1u);
    const double R = spheres[0]->number("r");  // r * scale
    // The silhouette is the projected disc, to within one cell (2 px) around its rim.
    const double area = runArea(meshes[0]->attributes.at("d"));
    EXPECT_NEAR(area, M_PI * R * R, 2.0 * M_PI * R * 2.0) << v;
  }
}

// An obstacle without a surface (like an octree): drawn as its bounding box.
class BoxOnly final : public geometry::Obstacle {
 public:
  double signedDistance(const Eigen::Vector3d& p) const override { return p.norm(); }
  geometry::Aabb bounds() const override {
    return {Eigen::Vector3d(8, 8, 2), Eigen::Vector3d(12, 10, 5)};
  }
  geometry::ObstacleKind kind() const override { return geometry::ObstacleKind::kOctomap; }
};

TEST(Figure, ObstacleWithoutSurfaceIsItsBoxOutline) {
  const geometry::ObstacleSet set({std::make_shared<BoxOnly>()});
  const Fixture fx;
  const Document doc = parseXml(fx.render(&set));
  ASSERT_TRUE(doc.well_formed) << doc.error;
  for (const std::string& v : kViews) {
    const auto boxes = doc.find("path", "box", v);
    ASSERT_EQ(boxes.size(), 1u) << v;
    const std::string& d = boxes[0]->attributes.at("d");
    EXPECT_EQ(std::count(d.begin(), d.end(), 'M'), 12) << v;  // the 12 edges
    EXPECT_EQ(boxes[0]->attributes.at("fill"), "none");
  }
}

// The circles of a discs path: "Mx y" then "aR R 0 1 0 2R 0aR R 0 1 0 -2R 0".
struct Disc {
  double x, y, r;
};
std::vector<Disc> discs(const std::string& d) {
  std::vector<Disc> out;
  std::size_t at = 0;
  while ((at = d.find('M', at)) != std::string::npos) {
    Disc c{};
    const char* p = d.c_str() + at + 1;
    char* end = nullptr;
    c.x = std::strtod(p, &end);
    c.y = std::strtod(end, &end);
    EXPECT_EQ(*end, 'a');
    c.r = std::strtod(end + 1, &end);
    c.x += c.r;  // the path starts at the disc's left end
    out.push_back(c);
    ++at;
  }
  return out;
}

std::shared_ptr<geometry::PointCloudObstacle> cloud(std::vector<Eigen::Vector3d> points, double r,
                                                    const std::string& name) {
  auto c = std::make_shared<geometry::PointCloudObstacle>(std::move(points), r);
  c->setName(name);
  return c;
}

TEST(Figure, PointCloudIsDiscsOfTheBallRadiusNotABox) {
  // Five balls of radius 0.5 on a line, beside a sphere of the same radius.
  std::vector<Eigen::Vector3d> points;
  for (int k = 0; k < 5; ++k) points.emplace_back(6 + 1.5 * k, 12, 6);
  const geometry::ObstacleSet set({cloud(points, 0.5, "scan"), std::make_shared<geometry::Sphere>(
                                                                   Eigen::Vector3d(8, 8, 8), 0.5)});
  const Fixture fx;
  const std::string svg = fx.render(&set);
  const Document doc = parseXml(svg);
  ASSERT_TRUE(doc.well_formed) << doc.error;
  EXPECT_TRUE(doc.find("path", "box").empty());
  EXPECT_TRUE(doc.find("path", "mesh").empty());
  for (const std::string& v : kViews) {
    const auto paths = doc.find("path", "points", v);
    ASSERT_EQ(paths.size(), 1u) << v;
    EXPECT_EQ(paths[0]->attributes.at("data-name"), "scan");
    EXPECT_EQ(paths[0]->attributes.at("data-points"), "5");
    EXPECT_EQ(paths[0]->attributes.at("data-drawn"), "5");
    EXPECT_NE(paths[0]->attributes.at("fill"), "none");
    const auto sphere = doc.find("circle", "sphere", v);
    ASSERT_EQ(sphere.size(), 1u);
    const double R = sphere[0]->number("r");  // 0.5 * scale
    const std::vector<Disc> d = discs(paths[0]->attributes.at("d"));
    ASSERT_EQ(d.size(), 5u) << v;
    for (const Disc& c : d) EXPECT_NEAR(c.r, R, 0.01) << v;  // the ball radius, to scale
  }
  // The top view looks down z: consecutive centres 1.5 = 3 radii apart along x.
  const std::vector<Disc> top =
      discs(doc.find("path", "points", "view-top")[0]->attributes.at("d"));
  EXPECT_NEAR(top[1].x - top[0].x, 3.0 * doc.find("circle", "sphere", "view-top")[0]->number("r"),
              0.15);
  EXPECT_NEAR(top[1].y, top[0].y, 0.1);
  const auto note = doc.find("text", "points-note");
  ASSERT_EQ(note.size(), 1u);
  EXPECT_NE(note[0]->text.find("point cloud scan: all 5 points drawn"), std::string::npos)
      << note[0]->text;
}

TEST(Figure, MillionPointCloudDrawsTheBudgetAndSaysSo) {
  // 1M points on a 100 x 100 x 100 grid filling a cube of side 4.
  std::vector<Eigen::Vector3d> points;
  points.reserve(1000000);
  for (int i = 0; i < 100; ++i)
    for (int j = 0; j < 100; ++j)
      for (int k = 0; k < 100; ++k) points.emplace_back(6 + 0.04 * i, 6 + 0.04 * j, 4 + 0.04 * k);
  const geometry::ObstacleSet set({cloud(std::move(points), 0.05, "dense")});
  const Fixture fx;
  const std::string svg = fx.render(&set);
  const Document doc = parseXml(svg);
  ASSERT_TRUE(doc.well_formed) << doc.error;
  const std::size_t budget = FigureOptions{}.max_cloud_points;
  EXPECT_LT(svg.size(), 80u * 1024u + 4 * 60 * budget) << "the budget bounds the file";
  for (const std::string& v : kViews) {
    const auto paths = doc.find("path", "points", v);
    ASSERT_EQ(paths.size(), 1u) << v;
    EXPECT_EQ(paths[0]->attributes.at("data-points"), "1000000");
    EXPECT_EQ(paths[0]->attributes.at("data-drawn"), std::to_string(budget));
    EXPECT_EQ(discs(paths[0]->attributes.at("d")).size(), budget) << v;
  }
  const auto note = doc.find("text", "points-note");
  ASSERT_EQ(note.size(), 1u);
  EXPECT_NE(note[0]->text.find("point cloud dense: " + std::to_string(budget) +
                               " of 1000000 points drawn"),
            std::string::npos)
      << note[0]->text;
  // A smaller budget draws fewer.
  FigureOptions options;
  options.max_cloud_points = 10;
  const Document small = parseXml(renderFigure(
      makePlanView(fx.problem->scene, fx.problem->model, set, fx.plan, "plan.json"), options));
  EXPECT_EQ(small.find("path", "points", "view-top")[0]->attributes.at("data-drawn"), "10");
}

TEST(Figure, FailedPlanWithoutConfigurationStillDrawsTheScene) {
  Fixture fx;
  fx.plan.status = planner::PlanStatus::kFailed;
  fx.plan.reason = "target <unreachable> & out of range";
  fx.plan.q.resize(0);
  const Document doc = parseXml(fx.render());
  ASSERT_TRUE(doc.well_formed) << doc.error;
  EXPECT_EQ(doc.find("g", "view").size(), 4u);
  EXPECT_TRUE(doc.find("polyline", "tube").empty());
  EXPECT_TRUE(doc.find("circle", "tip").empty());
  EXPECT_EQ(doc.find("circle", "sphere").size(), 24u);
  EXPECT_EQ(doc.find("path", "target").size(), 4u);
  EXPECT_EQ(doc.find("tspan", "status").at(0)->text, "FAILED");
  EXPECT_NE(doc.find("text", "reason").at(0)->text.find("target <unreachable> & out of range"),
            std::string::npos);
}

}  // namespace
}  // namespace cannula::visual
