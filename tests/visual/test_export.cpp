// Tube surfaces and the PLY/STL/OBJ/VTK writers of cannula export (the sphere
// mesh and the STL writer themselves: tests/geometry/test_sphere_mesh.cpp).
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <assimp/Importer.hpp>
#include <cmath>
#include <cstring>
#include <sstream>

#include "cannula/core/error.h"
#include "cannula/core/math.h"
#include "cannula/geometry/loader.h"
#include "cannula/geometry/mesh_file.h"
#include "cannula/geometry/point_cloud.h"
#include "cannula/geometry/sphere.h"
#include "cannula/geometry/sphere_mesh.h"
#include "cannula/visual/mesh_export.h"
#include "cannula/visual/tube_surface.h"
#include "test_util.h"
#include "visual/visual_test_util.h"

namespace cannula::visual {
namespace {

using test::closedAndConsistent;

kinematics::Arc makeArc(double curvature, double length, double angle_about_z = 0.3) {
  kinematics::Arc arc;
  arc.R_WS = Eigen::AngleAxisd(angle_about_z, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
             Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitX()).toRotationMatrix();
  arc.p_WS = Eigen::Vector3d(1.0, -2.0, 0.5);
  arc.curvature = curvature;
  arc.length = length;
  return arc;
}

// Area of the regular polygon of n sides inscribed in a circle of radius r.
double polygonArea(int n, double r) { return 0.5 * n * r * r * std::sin(2 * kPi / n); }

TEST(TubeSurface, StraightTubeIsClosedOutwardWithThePrismVolume) {
  TubeSurfaceOptions options;
  options.sides = 24;
  const auto mesh = tubeSurface(makeArc(0.0, 7.0), 0.4, options);
  EXPECT_TRUE(closedAndConsistent(mesh));
  // Two rings and two cap centres; 2 * sides side triangles and sides per cap.
  EXPECT_EQ(mesh.vertices.size(), 2u * 24 + 2);
  EXPECT_EQ(mesh.triangles.size(), 4u * 24);
  // A prism with a regular 24-gon section: the volume is exact.
  EXPECT_NEAR(enclosedVolume(mesh), polygonArea(24, 0.4) * 7.0, 1e-12);
}

TEST(TubeSurface, BentTubeVolumeIsPiR2LWithinFacetingError) {
  for (const double k : {0.1, 0.5, 1.0}) {
    const double r = 0.3, L = 4.0;
    TubeSurfaceOptions options;
    const auto mesh = tubeSurface(makeArc(k, L), r, options);
    ASSERT_TRUE(closedAndConsistent(mesh)) << k;
    const double v = enclosedVolume(mesh);
    // Positive: consistently oriented and outward. Pappus: pi r^2 L for the
    // smooth tube; the inscribed polygon section loses at most
    // 1 - area(n)/(pi r^2) (0.64 % for 32 sides), the chords of the bend a
    // little more (1 - cos(3 deg / 2) = 0.03 %).
    const double exact = kPi * r * r * L;
    EXPECT_GT(v, 0.0);
    EXPECT_LT(v, exact);
    EXPECT_NEAR(v / exact, 1.0, 1.0 - polygonArea(32, r) / (kPi * r * r) + 1e-3) << k;
  }
}

TEST(TubeSurface, RingsFollowTheArcAtTheTubeRadius) {
  const kinematics::Arc arc = makeArc(0.5, 3.0);
  TubeSurfaceOptions options;
  options.sides = 16;
  const auto mesh = tubeSurface(arc, 0.25, options);
  // Every ring vertex is 0.25 from the arc point of its ring, in the plane
  // normal to the tangent there.
  const int sides = 16;
  const int rings = static_cast<int>(mesh.vertices.size() - 2) / sides;
  ASSERT_GE(rings, 2);
  for (int j = 0; j < rings; ++j) {
    const double t = arc.length * j / (rings - 1);
    for (int m = 0; m < sides; ++m) {
      const Eigen::Vector3d d = mesh.vertices[j * sides + m] - arc.point(t);
      EXPECT_NEAR(d.norm(), 0.25, 1e-12);
      EXPECT_NEAR(d.dot(arc.frame(t).col(2)), 0.0, 1e-12);
    }
  }
}

TEST(TubeSurface, ZeroLengthOrRadiusGivesNothing) {
  EXPECT_TRUE(tubeSurface(makeArc(0.5, 0.0), 0.3).triangles.empty());
  EXPECT_TRUE(tubeSurface(makeArc(0.5, 2.0), 0.0).triangles.empty());
}

TEST(DrawnDiameters, OwnDiameterElseOnePercentOfTheSceneShrinkingInwards) {
  std::vector<kinematics::Tube> tubes(3);
  tubes[1].outer_diameter = 0.7;
  const auto d = drawnTubeDiameters(tubes, 50.0, 0.1);
  ASSERT_EQ(d.size(), 3u);
  EXPECT_NEAR(d[0], 0.5, 1e-15);
  EXPECT_NEAR(d[1], 0.7, 1e-15);
  EXPECT_NEAR(d[2], 0.5 * 0.8 * 0.8, 1e-15);
  EXPECT_NEAR(drawnTubeDiameters(tubes, 0.0, 0.1)[0], 0.1, 1e-15);
}

// --- a plan in the example scene ----------------------------------------------

struct Fixture {
  std::unique_ptr<evaluation::Problem> problem =
      evaluation::loadProblem(std::string(CANNULA_ASSETS_DIR) + "/example/example.json");
  planner::PlanResult plan;
  Fixture() {
    plan.q.resize(6);
    plan.q << 7.089, 4.61, 6.374, 1.758, 3.995, 0.415;
    plan.target = Eigen::Vector3d(11, 9, 14);
  }
  PlanView view(const geometry::ObstacleSet* obstacles = nullptr) const {
    return makePlanView(problem->scene, problem->model, obstacles ? *obstacles : problem->obstacles,
                        plan, "plan.json");
  }
};

TEST(ExportObjects, OneClosedTubePerTubeThenBackboneThenObstacles) {
  const Fixture fx;
  const PlanView view = fx.view();
  ExportOptions options;
  options.backbone = true;
  options.obstacles = true;
  const auto objects = exportObjects(view, options, "plan.json");
  ASSERT_EQ(objects.size(), 3u + 1u + 6u);
  EXPECT_EQ(objects[0].name, "tube_outer");
  EXPECT_EQ(objects[2].name, "tube_inner");
  EXPECT_EQ(objects[3].name, "backbone");
  EXPECT_EQ(objects[4].name, "obstacle_vessel");
  const auto& arcs = view.backbone.arcs();
  for (int i = 0; i < 3; ++i) {
    EXPECT_TRUE(closedAndConsistent(objects[i].mesh)) << i;
    const double r = 0.5 * view.diameters[i];
    EXPECT_NEAR(enclosedVolume(objects[i].mesh) / (kPi * r * r * arcs[i].length), 1.0, 0.01) << i;
  }
  // The backbone runs from the start to the tip.
  EXPECT_NEAR((objects[3].polyline.front() - fx.problem->model.base().p_WB).norm(), 0.0, 1e-12);
  EXPECT_NEAR((objects[3].polyline.back() - view.backbone.tip()).norm(), 0.0, 1e-12);
  // Spheres as sphere meshes of their centre and radius.
  const auto& vessel = dynamic_cast<const geometry::Sphere&>(fx.problem->obstacles[0]);
  for (const auto& p : objects[4].mesh.vertices)
    EXPECT_NEAR((p - vessel.center()).norm(), vessel.radius(), 1e-12);
  EXPECT_TRUE(closedAndConsistent(objects[4].mesh));
}

TEST(ExportObjects, DefaultDiameterIsOnePercentOfTheSceneBox) {
  const Fixture fx;
  const PlanView view = fx.view();
  // The example's tubes have no outer_diameter.
  EXPECT_NEAR(view.diameters[0], 0.01 * (view.box.max - view.box.min).norm(), 1e-12);
  EXPECT_NEAR(view.diameters[1], 0.8 * view.diameters[0], 1e-12);
  EXPECT_TRUE(view.default_diameter[0]);
  // The box holds every sphere.
  for (const auto& o : fx.problem->obstacles.obstacles()) {
    EXPECT_TRUE((o->bounds().min.array() >= view.box.min.array() - 1e-12).all());
    EXPECT_TRUE((o->bounds().max.array() <= view.box.max.array() + 1e-12).all());
  }
}

TEST(ExportObjects, MeshObstaclesAsLoadedAfterUnitsAndTransform) {
  // A tetrahedron in mm, in a cm scene, moved by a transform (scene units).
  cannula::test::TempDir dir;
  const std::string file = dir.write("tet.obj",
                                     "v 0 0 0\nv 10 0 0\nv 0 10 0\nv 0 0 10\n"
                                     "f 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n");
  geometry::ObstacleSpec spec;
  spec.kind = geometry::ObstacleKind::kMesh;
  spec.source = geometry::FileSource{};
  spec.name = "tet";
  spec.file()->path = file;
  spec.scene_file = dir.file("scene.json");
  spec.key = "obstacles[0]";
  spec.file()->scale = 0.1;
  spec.file()->transform << 0, -1, 0, 5,  //
      1, 0, 0, 6,                         //
      0, 0, 1, 7,                         //
      0, 0, 0, 1;
  std::shared_ptr<const geometry::Obstacle> tet;
  try {
    tet = geometry::loadObstacle(spec);
  } catch (const InputError& e) {
    GTEST_SKIP() << "mesh obstacles not loadable in this build: " << e.what();
  }
  const geometry::ObstacleSet set({tet});
  const Fixture fx;
  ExportOptions options;
  options.obstacles = true;
  const auto objects = exportObjects(fx.view(&set), options, "plan.json");
  ASSERT_EQ(objects.size(), 4u);
  const auto& mesh = objects[3].mesh;
  EXPECT_EQ(objects[3].name, "obstacle_tet");
  EXPECT_EQ(mesh.triangles.size(), 4u);
  ASSERT_EQ(mesh.vertices.size(), 4u);
  for (const Eigen::Vector3d& p_file : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(10, 0, 0),
                                        Eigen::Vector3d(0, 10, 0), Eigen::Vector3d(0, 0, 10)}) {
    const Eigen::Vector3d expected =
        (spec.file()->transform * (0.1 * p_file).homogeneous()).head<3>();
    double nearest = 1e300;
    for (const auto& p : mesh.vertices) nearest = std::min(nearest, (p - expected).norm());
    EXPECT_NEAR(nearest, 0.0, 1e-12) << expected.transpose();
  }
  EXPECT_NEAR(enclosedVolume(mesh), 1.0 / 6.0, 1e-12);  // 1 cm^3 / 6, outward
}

TEST(ExportObjects, PointCloudIsOneObjectOfASmallSpherePerPoint) {
  std::vector<Eigen::Vector3d> points;
  for (int k = 0; k < 12; ++k) points.emplace_back(6 + 0.5 * k, 12, 6);
  auto cloud = std::make_shared<geometry::PointCloudObstacle>(points, 0.3);
  cloud->setName("scan");
  const geometry::ObstacleSet set({cloud});
  const Fixture fx;
  ExportOptions options;
  options.obstacles = true;
  std::vector<std::string> skipped, warnings;
  const auto objects = exportObjects(fx.view(&set), options, "plan.json", &skipped, &warnings);
  EXPECT_TRUE(skipped.empty());
  EXPECT_TRUE(warnings.empty());
  ASSERT_EQ(objects.size(), 4u);
  EXPECT_EQ(objects[3].name, "obstacle_scan");
  const auto& mesh = objects[3].mesh;
  // cloud_sphere_rings 3: 24 triangles and 14 vertices a point.
  EXPECT_EQ(options.cloud_sphere_rings, 3);
  EXPECT_EQ(mesh.triangles.size(), 12u * 24u);
  ASSERT_EQ(mesh.vertices.size(), 12u * 14u);
  EXPECT_TRUE(closedAndConsistent(mesh));
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i)
    EXPECT_NEAR((mesh.vertices[i] - points[i / 14]).norm(), 0.3, 1e-12) << i;
  EXPECT_GT(enclosedVolume(mesh), 0.0);  // outward
  // The points themselves too, where the format holds points.
  ASSERT_EQ(objects[3].points.size(), 12u);
  EXPECT_EQ(objects[3].points[5], points[5]);
  std::size_t triangles = 0, vertices = 0;
  for (const auto& o : objects) {
    triangles += o.mesh.triangles.size();
    vertices += o.mesh.vertices.size();
  }
  const std::string vtk = encodeMeshes(objects, MeshFormat::kVtk, "cm");
  const std::size_t at = vtk.find("\nVERTICES 1 13\n12 " + std::to_string(vertices) + " ");
  ASSERT_NE(at, std::string::npos);
  EXPECT_LT(at, vtk.find("\nPOLYGONS "));
  EXPECT_NE(vtk.find("POINTS " + std::to_string(vertices + 12) + " double"), std::string::npos);
  EXPECT_NE(vtk.find("CELL_DATA " + std::to_string(triangles + 1) + "\n"), std::string::npos);
  const std::string obj = encodeMeshes(objects, MeshFormat::kObj, "cm");
  EXPECT_NE(obj.find("\np " + std::to_string(vertices + 1) + " "), std::string::npos);
  // PLY holds the spheres only.
  EXPECT_NE(encodeMeshes(objects, MeshFormat::kPly, "cm")
                .find("element vertex " + std::to_string(vertices) + "\n"),
            std::string::npos);

  // Over the budget: an even subsample, and a warning naming the obstacle.
  options.max_cloud_points = 5;
  const auto few = exportObjects(fx.view(&set), options, "plan.json", &skipped, &warnings);
  ASSERT_EQ(few.size(), 4u);
  EXPECT_EQ(few[3].mesh.triangles.size(), 5u * 24u);
  EXPECT_NEAR((few[3].mesh.vertices[14] - points[2]).norm(), 0.3, 1e-12);  // points 0, 2, 4, 7, 9
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_NE(warnings[0].find("obstacle scan: 5 of 12 points"), std::string::npos) << warnings[0];
  EXPECT_TRUE(skipped.empty());
}

TEST(ExportObjects, PlanWithoutConfigurationOrWrongTubeCountIsBadInput) {
  Fixture fx;
  fx.plan.q.resize(0);
  EXPECT_THROW(exportObjects(fx.view(), {}, "plan.json"), InputError);
  fx.plan.q = Eigen::VectorXd::Ones(4);
  try {
    fx.view();
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("plan.json: tubes: expected 3 tubes"), std::string::npos)
        << e.what();
  }
}

// --- writers, read back ----------------------------------------------------------

std::vector<ExportObject> sampleObjects() {
  std::vector<ExportObject> objects(3);
  objects[0].name = "tube_a";
  objects[0].mesh = tubeSurface(makeArc(0.4, 3.0), 0.2);
  objects[1].name = "backbone";
  objects[1].polyline = {{0, 0, 0}, {0.5, 0.25, 1}, {1.25, 0.5, 2}};
  objects[2].name = "obstacle_s";
  objects[2].mesh = geometry::sphereMesh({3, 1, 2}, 0.75, 5);  // 80 triangles
  return objects;
}

// All triangles of the objects as vertex triples, in order.
std::vector<std::array<Eigen::Vector3d, 3>> triangles(const std::vector<ExportObject>& objects) {
  std::vector<std::array<Eigen::Vector3d, 3>> out;
  for (const auto& o : objects)
    for (const auto& t : o.mesh.triangles)
      out.push_back({o.mesh.vertices[t[0]], o.mesh.vertices[t[1]], o.mesh.vertices[t[2]]});
  return out;
}

double maxTriangleError(const std::vector<std::array<Eigen::Vector3d, 3>>& a,
                        const std::vector<std::array<Eigen::Vector3d, 3>>& b) {
  if (a.size() != b.size()) return 1e300;
  double e = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    for (int k = 0; k < 3; ++k) e = std::max(e, (a[i][k] - b[i][k]).norm());
  return e;
}

std::uint32_t u32(const std::string& s, std::size_t at) {
  std::uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(s[at + i]);
  return v;
}
float f32(const std::string& s, std::size_t at) {
  const std::uint32_t bits = u32(s, at);
  float f;
  std::memcpy(&f, &bits, 4);
  return f;
}

TEST(Writers, BinaryPlyReadsBack) {
  const auto objects = sampleObjects();
  const std::string s = encodeMeshes(objects, MeshFormat::kPly, "cm");
  const std::size_t end = s.find("end_header\n");
  ASSERT_NE(end, std::string::npos);
  std::istringstream header(s.substr(0, end));
  std::string line;
  std::size_t nv = 0, nf = 0;
  bool le = false, units = false;
  while (std::getline(header, line)) {
    le = le || line == "format binary_little_endian 1.0";
    units = units || line == "comment cannula export, units cm";
    std::sscanf(line.c_str(), "element vertex %zu", &nv);
    std::sscanf(line.c_str(), "element face %zu", &nf);
  }
  EXPECT_TRUE(le);
  EXPECT_TRUE(units);
  std::size_t at = end + 11;
  std::vector<Eigen::Vector3d> v;
  for (std::size_t i = 0; i < nv; ++i, at += 12)
    v.emplace_back(f32(s, at), f32(s, at + 4), f32(s, at + 8));
  std::vector<std::array<Eigen::Vector3d, 3>> read;
  for (std::size_t i = 0; i < nf; ++i) {
    ASSERT_EQ(s[at], 3);
    read.push_back({v.at(u32(s, at + 1)), v.at(u32(s, at + 5)), v.at(u32(s, at + 9))});
    at += 13;
  }
  EXPECT_EQ(at, s.size());
  EXPECT_LT(maxTriangleError(read, triangles(objects)), 1e-6);  // float precision
}

TEST(Writers, BinaryStlReadsBackWithOutwardNormals) {
  const auto objects = sampleObjects();
  const std::string s = encodeMeshes(objects, MeshFormat::kStl, "mm");
  ASSERT_GE(s.size(), 84u);
  EXPECT_NE(s.substr(0, 5), "solid");
  const std::size_t n = u32(s, 80);
  ASSERT_EQ(s.size(), 84 + 50 * n);
  std::vector<std::array<Eigen::Vector3d, 3>> read;
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t at = 84 + 50 * i;
    const Eigen::Vector3d normal(f32(s, at), f32(s, at + 4), f32(s, at + 8));
    std::array<Eigen::Vector3d, 3> t;
    for (int k = 0; k < 3; ++k)
      t[k] = Eigen::Vector3d(f32(s, at + 12 + 12 * k), f32(s, at + 16 + 12 * k),
                             f32(s, at + 20 + 12 * k));
    EXPECT_NEAR(normal.norm(), 1.0, 1e-6);
    EXPECT_GT(normal.dot((t[1] - t[0]).cross(t[2] - t[0])), 0.0);
    read.push_back(t);
  }
  EXPECT_LT(maxTriangleError(read, triangles(objects)), 1e-6);
}

TEST(Writers, ObjHasAGroupPerObjectAndTheBackboneAsALine) {
  const auto objects = sampleObjects();
  std::istringstream in(encodeMeshes(objects, MeshFormat::kObj, "cm"));
  std::string line;
  std::vector<Eigen::Vector3d> v;
  std::vector<std::string> groups;
  std::vector<std::array<int, 3>> faces;
  std::vector<std::vector<int>> lines;
  while (std::getline(in, line)) {
    std::istringstream l(line);
    std::string tag;
    l >> tag;
    if (tag == "v") {
      Eigen::Vector3d p;
      l >> p.x() >> p.y() >> p.z();
      v.push_back(p);
    } else if (tag == "o") {
      std::string name;
      l >> name;
      groups.push_back(name);
    } else if (tag == "f") {
      std::array<int, 3> f{};
      l >> f[0] >> f[1] >> f[2];
      faces.push_back(f);
    } else if (tag == "l") {
      lines.emplace_back();
      for (int i; l >> i;) lines.back().push_back(i);
    }
  }
  EXPECT_EQ(groups, (std::vector<std::string>{"tube_a", "backbone", "obstacle_s"}));
  std::vector<std::array<Eigen::Vector3d, 3>> read;
  for (const auto& f : faces) read.push_back({v.at(f[0] - 1), v.at(f[1] - 1), v.at(f[2] - 1)});
  EXPECT_LT(maxTriangleError(read, triangles(objects)), 1e-8);
  ASSERT_EQ(lines.size(), 1u);
  ASSERT_EQ(lines[0].size(), 3u);
  for (int k = 0; k < 3; ++k)
    EXPECT_NEAR((v.at(lines[0][k] - 1) - objects[1].polyline[k]).norm(), 0.0, 1e-8);
}

TEST(Writers, VtkPolydataWithLinesPolygonsAndObjectIds) {
  const auto objects = sampleObjects();
  std::istringstream in(encodeMeshes(objects, MeshFormat::kVtk, "cm"));
  std::string line, word;
  std::getline(in, line);
  EXPECT_EQ(line, "# vtk DataFile Version 3.0");
  std::getline(in, line);
  EXPECT_NE(line.find("units cm"), std::string::npos);
  EXPECT_NE(line.find("0=tube_a 1=backbone 2=obstacle_s"), std::string::npos) << line;
  std::getline(in, line);
  EXPECT_EQ(line, "ASCII");
  std::getline(in, line);
  EXPECT_EQ(line, "DATASET POLYDATA");
  std::size_t np = 0, nl = 0, nl_size = 0, nf = 0, nf_size = 0, ncell = 0;
  in >> word >> np >> word;
  EXPECT_EQ(word, "double");
  std::vector<Eigen::Vector3d> v(np);
  for (auto& p : v) in >> p.x() >> p.y() >> p.z();
  in >> word >> nl >> nl_size;
  EXPECT_EQ(word, "LINES");
  std::vector<std::vector<std::size_t>> lines(nl);
  for (auto& l : lines) {
    std::size_t n;
    in >> n;
    l.resize(n);
    for (auto& i : l) in >> i;
  }
  in >> word >> nf >> nf_size;
  EXPECT_EQ(word, "POLYGONS");
  EXPECT_EQ(nf_size, 4 * nf);
  std::vector<std::array<Eigen::Vector3d, 3>> read;
  for (std::size_t i = 0; i < nf; ++i) {
    std::size_t n, a, b, c;
    in >> n >> a >> b >> c;
    ASSERT_EQ(n, 3u);
    read.push_back({v.at(a), v.at(b), v.at(c)});
  }
  EXPECT_LT(maxTriangleError(read, triangles(objects)), 1e-8);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(nl_size, 1 + lines[0].size());
  for (int k = 0; k < 3; ++k)
    EXPECT_NEAR((v.at(lines[0][k]) - objects[1].polyline[k]).norm(), 0.0, 1e-8);
  in >> word >> ncell;
  EXPECT_EQ(word, "CELL_DATA");
  EXPECT_EQ(ncell, nl + nf);
  std::getline(in, line);
  std::getline(in, line);
  EXPECT_EQ(line, "SCALARS object_id int 1");
  std::getline(in, line);
  EXPECT_EQ(line, "LOOKUP_TABLE default");
  // VTK's cell order: the line first, then the polygons object by object.
  std::vector<int> ids(ncell);
  for (auto& id : ids) in >> id;
  EXPECT_EQ(ids[0], 1);
  const std::size_t n0 = objects[0].mesh.triangles.size();
  for (std::size_t i = 0; i < nf; ++i) EXPECT_EQ(ids[1 + i], i < n0 ? 0 : 2) << i;
}

// The mesh obstacle's VTK reader (geometry/vtk_file.h) reads what export
// writes: the polygons, the backbone's line and the object ids skipped.
TEST(Writers, OurVtkReaderReadsOurVtkExport) {
  const auto objects = sampleObjects();
  cannula::test::TempDir dir;
  const std::string path = dir.write("export.vtk", encodeMeshes(objects, MeshFormat::kVtk, "cm"));
  const geometry::TriangleMesh mesh = geometry::readMeshFile(path);
  std::vector<std::array<Eigen::Vector3d, 3>> read;
  for (const auto& t : mesh.triangles)
    read.push_back({mesh.vertices.at(t[0]), mesh.vertices.at(t[1]), mesh.vertices.at(t[2])});
  EXPECT_LT(maxTriangleError(read, triangles(objects)), 1e-8);
}

TEST(Writers, AssimpReadsOurPlyStlAndObj) {
  const auto objects = sampleObjects();
  std::size_t triangles_total = 0;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
  for (const auto& o : objects) {
    triangles_total += o.mesh.triangles.size();
    for (const auto& p : o.mesh.vertices) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  }
  // OBJ also carries the backbone's vertices (assimp reads its `l` as a line mesh).
  Eigen::Vector3d lo_obj = lo, hi_obj = hi;
  for (const auto& p : objects[1].polyline)
    lo_obj = lo_obj.cwiseMin(p), hi_obj = hi_obj.cwiseMax(p);
  for (const auto& [format, ext] :
       {std::pair{MeshFormat::kPly, "ply"}, std::pair{MeshFormat::kStl, "stl"},
        std::pair{MeshFormat::kObj, "obj"}}) {
    const std::string s = encodeMeshes(objects, format, "cm");
    Assimp::Importer importer;
    const aiScene* scene = importer.ReadFileFromMemory(s.data(), s.size(), 0, ext);
    ASSERT_NE(scene, nullptr) << ext << ": " << importer.GetErrorString();
    std::size_t faces = 0;
    Eigen::Vector3d a = Eigen::Vector3d::Constant(1e300), b = -a;
    for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
      const aiMesh* mesh = scene->mMeshes[m];
      for (unsigned f = 0; f < mesh->mNumFaces; ++f) faces += mesh->mFaces[f].mNumIndices == 3;
      for (unsigned i = 0; i < mesh->mNumVertices; ++i) {
        const Eigen::Vector3d p(mesh->mVertices[i].x, mesh->mVertices[i].y, mesh->mVertices[i].z);
        a = a.cwiseMin(p), b = b.cwiseMax(p);
      }
    }
    EXPECT_EQ(faces, triangles_total) << ext;
    const bool obj = format == MeshFormat::kObj;
    EXPECT_LT((a - (obj ? lo_obj : lo)).norm() + (b - (obj ? hi_obj : hi)).norm(), 1e-5) << ext;
  }
}

TEST(Writers, SplitWritesOneFilePerObjectBesideTheOutput) {
  const auto objects = sampleObjects();
  const auto files = exportFiles("out/dir/plan.obj", objects, MeshFormat::kObj, "cm", true);
  ASSERT_EQ(files.size(), 3u);
  EXPECT_EQ(files[0].first, "out/dir/plan.tube_a.obj");
  EXPECT_EQ(files[2].first, "out/dir/plan.obstacle_s.obj");
  EXPECT_EQ(files[1].second, encodeMeshes({objects[1]}, MeshFormat::kObj, "cm"));
  EXPECT_EQ(exportFiles("p.vtk", objects, MeshFormat::kVtk, "cm", false).size(), 1u);
}

TEST(Writers, FormatFollowsTheExtension) {
  EXPECT_EQ(formatFromPath("a/b.PLY"), MeshFormat::kPly);
  EXPECT_EQ(formatFromPath("b.stl"), MeshFormat::kStl);
  EXPECT_EQ(formatFromPath("b.Obj"), MeshFormat::kObj);
  EXPECT_EQ(formatFromPath("b.vtk"), MeshFormat::kVtk);
  EXPECT_FALSE(formatFromPath("b.vtp"));
  EXPECT_FALSE(formatFromPath("ply"));
  EXPECT_FALSE(formatHasLines(MeshFormat::kStl));
  EXPECT_TRUE(formatHasLines(MeshFormat::kVtk));
}

}  // namespace
}  // namespace cannula::visual
