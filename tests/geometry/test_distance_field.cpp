// Distance fields against analytic references (a box and a sphere), their
// gradients against finite differences, signs, the sampled build and the
// cache.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "cannula/geometry/distance_field.h"
#include "cannula/geometry/mesh_obstacle.h"
#include "cannula/geometry/sphere.h"
#include "cannula/geometry/sphere_mesh.h"
#include "finite_difference.h"
#include "geometry/mesh_test_util.h"
#include "test_util.h"

namespace cannula::geometry {
namespace {

const Eigen::Vector3d kLo(-1.0, -0.5, -0.75), kHi(1.5, 1.0, 0.25);

DistanceFieldOptions fieldOptions(double cell = 0.05, double margin = 0.5) {
  DistanceFieldOptions o;
  o.cell = cell;
  o.margin = margin;
  return o;
}

Eigen::Vector3d gridPoint(const DistanceField& f, int i, int j, int k) {
  return f.origin() + f.cell() * Eigen::Vector3d(i, j, k);
}

// Random points in the field's grid box, or `grow` beyond it.
std::vector<Eigen::Vector3d> randomPoints(const DistanceField& f, int count, double grow,
                                          std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const Eigen::Vector3d lo = f.origin() - Eigen::Vector3d::Constant(grow);
  const Eigen::Vector3d size =
      f.cell() * Eigen::Vector3d(f.nodes()[0] - 1, f.nodes()[1] - 1, f.nodes()[2] - 1) +
      Eigen::Vector3d::Constant(2 * grow);
  std::vector<Eigen::Vector3d> points;
  for (int n = 0; n < count; ++n)
    points.push_back(lo + Eigen::Vector3d(u(rng), u(rng), u(rng)).cwiseProduct(size));
  return points;
}

TEST(DistanceField, BoxMeshNodesAreExactNearTheSurfaceAndClosedForm) {
  const MeshObstacle box(test::boxMesh(kLo, kHi));
  ASSERT_TRUE(box.closed());
  DistanceFieldInfo info;
  const auto field = DistanceField::build(box, fieldOptions(), &info);
  EXPECT_EQ(info.method, FieldMethod::kTriangles);
  EXPECT_EQ(info.nodes, field->nodes());
  EXPECT_EQ(info.bytes, 4u * field->nodes()[0] * field->nodes()[1] * field->nodes()[2]);
  // A box's nearest triangle is found exactly by the propagation too (its
  // distance field is the distance to one of 12 planes' pieces), so every
  // node, in the band or not, inside or outside, holds the analytic value.
  double worst = 0.0;
  for (int k = 0; k < field->nodes()[2]; ++k)
    for (int j = 0; j < field->nodes()[1]; ++j)
      for (int i = 0; i < field->nodes()[0]; ++i) {
        const Eigen::Vector3d p = gridPoint(*field, i, j, k);
        worst =
            std::max(worst, std::abs(field->node(i, j, k) - test::boxSignedDistance(p, kLo, kHi)));
      }
  EXPECT_LT(worst, 1e-6);
}

TEST(DistanceField, InterpolatesTheBoxWithinACellAndExtendsBeyondTheGrid) {
  const MeshObstacle box(test::boxMesh(kLo, kHi));
  const auto field = DistanceField::build(box, fieldOptions());
  // Trilinear interpolation of exact, 1-Lipschitz node values is within the
  // distance to the farthest corner (cell * sqrt(3)); for a box far less.
  for (const Eigen::Vector3d& p : randomPoints(*field, 2000, 0.0, 1)) {
    const double exact = test::boxSignedDistance(p, kLo, kHi);
    EXPECT_NEAR(field->signedDistance(p), exact, 0.25 * field->cell()) << p.transpose();
  }
  // Beyond the grid: the value at the nearest grid point plus the way out,
  // never below the exact distance there (the box is convex).
  for (const Eigen::Vector3d& p : randomPoints(*field, 500, 3.0, 2)) {
    const double exact = test::boxSignedDistance(p, kLo, kHi);
    EXPECT_GE(field->signedDistance(p), exact - 0.25 * field->cell()) << p.transpose();
    EXPECT_LE(field->signedDistance(p), exact + 3.0 * std::sqrt(3.0)) << p.transpose();
  }
}

TEST(DistanceField, CurvedMeshMatchesTheMeshesExactDistanceAndSign) {
  // A sphere of 5120 triangles: propagated nodes hold the distance to some
  // triangle, never less than the exact distance, and in practice the exact one.
  const MeshObstacle sphere(test::icosphere(4, 1.0, Eigen::Vector3d(0.1, -0.2, 0.3)));
  ASSERT_TRUE(sphere.closed());
  const auto field = DistanceField::build(sphere, fieldOptions(0.05, 0.4));
  double worst = 0.0;
  for (int k = 0; k < field->nodes()[2]; k += 2)
    for (int j = 0; j < field->nodes()[1]; j += 2)
      for (int i = 0; i < field->nodes()[0]; ++i) {
        const Eigen::Vector3d p = gridPoint(*field, i, j, k);
        const double exact = sphere.signedDistance(p);
        const double value = field->node(i, j, k);
        ASSERT_EQ(value < 0, exact < 0) << p.transpose() << " " << value << " " << exact;
        EXPECT_GE(std::abs(value), std::abs(exact) - 1e-6) << p.transpose();
        worst = std::max(worst, std::abs(value - exact));
      }
  // Exact to float precision but for a few nodes near the centre, where
  // every triangle is almost as near and the search can stop early.
  EXPECT_LT(worst, 0.05 * field->cell());
  // Interpolated: close to the mesh's own exact distance (trilinear
  // interpolation of a cone near its apex, the centre, errs most).
  double worst_between = 0.0;
  for (const Eigen::Vector3d& p : randomPoints(*field, 2000, 0.0, 3)) {
    const double error = std::abs(field->signedDistance(p) - sphere.signedDistance(p));
    worst_between = std::max(worst_between, error);
    // Away from the centre: the interpolation error of a smooth distance,
    // about cell^2 / (8 rho) per axis at distance rho from the centre.
    if ((p - Eigen::Vector3d(0.1, -0.2, 0.3)).norm() > 0.5) {
      EXPECT_LT(error, 0.05 * field->cell());
    }
  }
  EXPECT_LT(worst_between, 0.5 * field->cell());
}

TEST(DistanceField, SurfaceMeshIsUnsignedLikeTheMesh) {
  TriangleMesh open = test::boxMesh(kLo, kHi);
  open.triangles.pop_back();
  open.triangles.pop_back();  // one face gone
  MeshObstacleOptions unsigned_sheet;
  unsigned_sheet.surface = true;
  const MeshObstacle surface(open, unsigned_sheet);
  ASSERT_FALSE(surface.closed());
  const auto field = DistanceField::build(surface, fieldOptions(0.1, 0.3));
  for (const Eigen::Vector3d& p : randomPoints(*field, 500, 0.0, 4)) {
    EXPECT_GE(field->signedDistance(p), 0.0);
    EXPECT_NEAR(field->signedDistance(p), surface.signedDistance(p), 0.25 * field->cell());
  }
}

TEST(DistanceField, GradientIsTheInterpolantsOwn) {
  const MeshObstacle sphere(test::icosphere(3, 1.0));
  const auto field = DistanceField::build(sphere, fieldOptions(0.1, 0.5));
  const double h = 1e-7;
  int checked = 0;
  for (const Eigen::Vector3d& p : randomPoints(*field, 400, 1.0, 5)) {
    // Skip points whose stencil straddles a cell face (the interpolant's
    // gradient jumps there) or the grid's boundary.
    const Eigen::Vector3d u = (p - field->origin()) / field->cell();
    bool near_face = false;
    for (int a = 0; a < 3; ++a) {
      const double fraction = u[a] - std::floor(u[a]);
      near_face = near_face || fraction < 1e-4 || fraction > 1 - 1e-4;
    }
    if (near_face) continue;
    const DistanceResult r = field->distance(p);
    EXPECT_DOUBLE_EQ(r.distance, field->signedDistance(p));
    const Eigen::VectorXd fd = test::centralGradient(
        [&](const Eigen::VectorXd& x) { return field->signedDistance(Eigen::Vector3d(x)); }, p, h);
    EXPECT_NEAR((r.gradient_W - fd).norm(), 0.0, 1e-5) << p.transpose();
    ++checked;
  }
  EXPECT_GT(checked, 300);
}

TEST(DistanceField, SampledBuildOfAnyObstacleMatchesIt) {
  // Spheres take the generic path: exact samples near the surface, blocks
  // interpolated from their corners elsewhere.
  const Sphere ball(Eigen::Vector3d(0.5, 0.0, -0.5), 1.2);
  DistanceFieldInfo info;
  const auto field = DistanceField::build(ball, fieldOptions(0.05, 0.6), &info);
  EXPECT_EQ(info.method, FieldMethod::kSampled);
  int exact_nodes = 0;
  double worst = 0.0;
  for (int k = 0; k < field->nodes()[2]; ++k)
    for (int j = 0; j < field->nodes()[1]; ++j)
      for (int i = 0; i < field->nodes()[0]; ++i) {
        const double exact = ball.signedDistance(gridPoint(*field, i, j, k));
        // A node not sampled lies in an interpolated box of at least 2
        // cells, whose corners are farther from the surface than its
        // diagonal (2 sqrt(3) cells) and at most sqrt(3) cells from the node:
        // so every node within sqrt(3) cells of the surface was sampled.
        if (std::abs(exact) < 1.7 * field->cell()) {
          EXPECT_NEAR(field->node(i, j, k), exact, 1e-6);
          ++exact_nodes;
        }
        // Elsewhere interpolated over a block only where the block's centre
        // was predicted to 0.05 cells.
        worst = std::max(worst, std::abs(field->node(i, j, k) - exact));
      }
  EXPECT_GT(exact_nodes, 1000);
  EXPECT_LT(worst, 0.1 * field->cell());
}

TEST(DistanceField, CoarsensToStayWithinMaxNodes) {
  const MeshObstacle box(test::boxMesh(kLo, kHi));
  DistanceFieldOptions o = fieldOptions(0.01, 0.5);
  o.max_nodes = 100000;
  const auto field = DistanceField::build(box, o);
  const std::size_t nodes = std::size_t(field->nodes()[0]) * field->nodes()[1] * field->nodes()[2];
  EXPECT_LE(nodes, o.max_nodes);
  EXPECT_GT(nodes, o.max_nodes / 2);
  EXPECT_GT(field->cell(), 0.01);
  EXPECT_THROW(DistanceField::build(box, fieldOptions(0.0)), std::invalid_argument);
  EXPECT_THROW(DistanceField::build(box, fieldOptions(0.1, -1.0)), std::invalid_argument);
}

TEST(DistanceField, SavedFieldLoadsIdenticallyOnlyWithItsKey) {
  test::TempDir dir;
  const MeshObstacle box(test::boxMesh(kLo, kHi));
  const auto field = DistanceField::build(box, fieldOptions(0.1, 0.3));
  const std::string path = dir.file("box.sdf");
  field->save(path, 42);
  const auto loaded = DistanceField::load(path, 42, box);
  ASSERT_NE(loaded, nullptr);
  EXPECT_EQ(loaded->nodes(), field->nodes());
  EXPECT_EQ(loaded->cell(), field->cell());
  for (const Eigen::Vector3d& p : randomPoints(*field, 100, 0.5, 6))
    EXPECT_EQ(loaded->signedDistance(p), field->signedDistance(p));
  EXPECT_EQ(DistanceField::load(path, 43, box), nullptr);                     // another key
  EXPECT_EQ(DistanceField::load(dir.file("missing.sdf"), 42, box), nullptr);  // no file
  const std::string bytes = test::readText(path);
  std::ofstream(dir.file("cut.sdf"), std::ios::binary) << bytes.substr(0, bytes.size() - 4);
  EXPECT_EQ(DistanceField::load(dir.file("cut.sdf"), 42, box), nullptr);  // truncated
  std::ofstream(dir.file("junk.sdf"), std::ios::binary) << "not a field";
  EXPECT_EQ(DistanceField::load(dir.file("junk.sdf"), 42, box), nullptr);
  // A FIFO or a folder in the cache is passed over (rebuilt), never waited on.
  ASSERT_EQ(::mkfifo(dir.file("fifo.sdf").c_str(), 0600), 0);
  EXPECT_EQ(DistanceField::load(dir.file("fifo.sdf"), 42, box), nullptr);
  std::filesystem::create_directory(dir.file("folder.sdf"));
  EXPECT_EQ(DistanceField::load(dir.file("folder.sdf"), 42, box), nullptr);
}

TEST(DistanceField, ObstacleSetSwapsFileBackedObstaclesAndCachesByContent) {
  test::TempDir dir;
  auto box = std::make_shared<MeshObstacle>(test::boxMesh(kLo, kHi));
  box->setName("box");
  auto ball = std::make_shared<Sphere>(Eigen::Vector3d(3, 0, 0), 0.5);
  const ObstacleSet exact({box, ball});
  std::vector<ObstacleSpec> specs(2);
  specs[0] = ObstacleSpec::fromFile(ObstacleKind::kMesh, "");
  specs[1] = ObstacleSpec::sphere(Eigen::Vector3d(3, 0, 0), 0.5);
  const std::string cache = dir.file("cache");
  std::vector<DistanceFieldInfo> first, second;
  const ObstacleSet a = withDistanceFields(exact, specs, fieldOptions(0.1, 0.3), cache, &first);
  ASSERT_EQ(a.size(), 2u);
  ASSERT_EQ(first.size(), 1u);
  EXPECT_NE(dynamic_cast<const DistanceField*>(&a[0]), nullptr);
  EXPECT_EQ(a.obstacles()[1], exact.obstacles()[1]);  // the sphere itself
  EXPECT_EQ(a[0].name(), "box");
  EXPECT_EQ(a[0].type(), "mesh");
  EXPECT_FALSE(first[0].from_cache);
  EXPECT_TRUE(std::filesystem::exists(first[0].cache_file));
  const ObstacleSet b = withDistanceFields(exact, specs, fieldOptions(0.1, 0.3), cache, &second);
  ASSERT_EQ(second.size(), 1u);
  EXPECT_TRUE(second[0].from_cache);
  EXPECT_EQ(second[0].cache_file, first[0].cache_file);
  for (const Eigen::Vector3d& p :
       randomPoints(dynamic_cast<const DistanceField&>(a[0]), 100, 0.5, 7))
    EXPECT_EQ(b[0].signedDistance(p), a[0].signedDistance(p));
  // Other geometry or other options: another key, so another file.
  const MeshObstacle moved(test::boxMesh(kLo, kHi + Eigen::Vector3d(0.1, 0, 0)));
  EXPECT_NE(distanceFieldKey(moved, specs[0], fieldOptions(0.1, 0.3)),
            distanceFieldKey(*box, specs[0], fieldOptions(0.1, 0.3)));
  EXPECT_NE(distanceFieldKey(*box, specs[0], fieldOptions(0.05, 0.3)),
            distanceFieldKey(*box, specs[0], fieldOptions(0.1, 0.3)));
}

TEST(DistanceField, LatitudeLongitudeSphereNodesAreExactAndSignedOnRandomNodes) {
  // sphereMesh: slivers at the poles, long thin triangles near them; the
  // grid's cell (0.05) about 3 triangles wide. Random nodes, in and out of
  // the band, against the mesh's own exact signed distance.
  const Eigen::Vector3d centre(0.2, -0.1, 0.05);
  const MeshObstacle sphere(sphereMesh(centre, 1.0, 60));
  ASSERT_TRUE(sphere.closed());
  DistanceFieldOptions o = fieldOptions(0.05, 0.4);
  const auto field = DistanceField::build(sphere, o);
  std::mt19937_64 rng(11);
  std::uniform_int_distribution<int> ui(0, field->nodes()[0] - 1), uj(0, field->nodes()[1] - 1),
      uk(0, field->nodes()[2] - 1);
  double worst = 0.0;
  int inside = 0;
  for (int n = 0; n < 3000; ++n) {
    const int i = ui(rng), j = uj(rng), k = uk(rng);
    const Eigen::Vector3d p = gridPoint(*field, i, j, k);
    const double exact = sphere.signedDistance(p);
    const double value = field->node(i, j, k);
    ASSERT_EQ(value < 0, exact < 0) << p.transpose();
    inside += exact < 0;
    EXPECT_GE(std::abs(value), std::abs(exact) - 1e-6) << p.transpose();  // an upper bound
    worst = std::max(worst, std::abs(value - exact));
  }
  EXPECT_GT(inside, 500);
  EXPECT_LT(worst, 0.05 * field->cell());
  // Several threads give the same values, bit for bit.
  o.threads = 1;
  const auto one = DistanceField::build(sphere, o);
  o.threads = 3;
  const auto three = DistanceField::build(sphere, o);
  ASSERT_EQ(one->nodes(), three->nodes());
  bool same = true;
  for (int k = 0; k < one->nodes()[2]; ++k)
    for (int j = 0; j < one->nodes()[1]; ++j)
      for (int i = 0; i < one->nodes()[0]; ++i)
        same = same && one->node(i, j, k) == three->node(i, j, k);
  EXPECT_TRUE(same);
}

TEST(DistanceField, SeveralObstaclesBuildAtOnceWithTheSameFieldsInSceneOrder) {
  std::vector<std::shared_ptr<const Obstacle>> obstacles;
  std::vector<ObstacleSpec> specs;
  for (int n = 0; n < 5; ++n) {
    auto mesh = std::make_shared<MeshObstacle>(
        sphereMesh(Eigen::Vector3d(3.0 * n, 0, 0), 0.5 + 0.1 * n, 12 + 2 * n));
    mesh->setName("mesh" + std::to_string(n));
    obstacles.push_back(mesh);
    specs.push_back(ObstacleSpec::fromFile(ObstacleKind::kMesh, ""));
    if (n == 2) {  // a sphere between them keeps its place
      obstacles.push_back(std::make_shared<Sphere>(Eigen::Vector3d(0, 5, 0), 0.5));
      specs.push_back(ObstacleSpec::sphere(Eigen::Vector3d(0, 5, 0), 0.5));
    }
  }
  const ObstacleSet exact(obstacles);
  DistanceFieldOptions o = fieldOptions(0.1, 0.3);
  o.threads = 1;
  std::vector<DistanceFieldInfo> serial_info, parallel_info;
  const ObstacleSet serial = withDistanceFields(exact, specs, o, "", &serial_info);
  o.threads = 3;
  const ObstacleSet parallel = withDistanceFields(exact, specs, o, "", &parallel_info);
  ASSERT_EQ(serial_info.size(), 5u);
  ASSERT_EQ(parallel_info.size(), 5u);
  ASSERT_EQ(parallel.size(), exact.size());
  EXPECT_EQ(parallel.obstacles()[3], exact.obstacles()[3]);  // the sphere itself
  for (std::size_t j = 0; j < exact.size(); ++j) {
    if (j == 3) continue;
    const std::size_t e = j < 3 ? j : j - 1;
    EXPECT_EQ(parallel_info[e].obstacle, exact[j].name());
    EXPECT_EQ(parallel[j].name(), exact[j].name());
    const auto& a = dynamic_cast<const DistanceField&>(serial[j]);
    const auto& b = dynamic_cast<const DistanceField&>(parallel[j]);
    ASSERT_EQ(a.nodes(), b.nodes());
    for (const Eigen::Vector3d& p : randomPoints(a, 200, 0.2, 20 + j))
      EXPECT_EQ(b.signedDistance(p), a.signedDistance(p));
    // and each is its own mesh's: within a cell's interpolation of its exact distance
    for (const Eigen::Vector3d& p : randomPoints(a, 200, 0.0, 40 + j))
      EXPECT_NEAR(b.signedDistance(p), exact[j].signedDistance(p), 0.5 * a.cell());
  }
}

TEST(MeshObstacle, DistanceToItsNearestTriangleIsTheSignedDistance) {
  const MeshObstacle sphere(test::icosphere(2, 1.0));
  const TriangleMesh m = *sphere.boundaryMesh();  // the triangles as indexed
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  for (int n = 0; n < 300; ++n) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    double best = std::numeric_limits<double>::infinity();
    std::size_t nearest = 0;
    for (std::size_t f = 0; f < m.triangles.size(); ++f) {
      const double d = std::abs(sphere.signedDistanceToTriangle(p, f));
      if (d < best) best = d, nearest = f;
    }
    EXPECT_NEAR(sphere.signedDistanceToTriangle(p, nearest), sphere.signedDistance(p), 1e-12);
  }
  EXPECT_THROW(sphere.signedDistanceToTriangle(Eigen::Vector3d::Zero(), m.triangles.size()),
               std::out_of_range);
}

}  // namespace
}  // namespace cannula::geometry
