// Point-distance queries per second of mesh and tetmesh obstacles at about
// 20k and 200k triangles (geodesic spheres of radius 20 mm: an icosahedron
// with each face split into n^2 triangles), queried in a shell from 0.5 R
// inside to 1.5 R outside; and the load + build time of a 300k-triangle
// binary STL (assimp read, weld, orientation, pseudonormals, BVH); and the
// distance field of a 300k-triangle mesh (build time, memory, query speed);
// the load and query speed of a million-point cloud.
//
//   cmake --build BUILD --target bench_geometry && BUILD/tests/bench_geometry
//   --benchmark_filter=Mesh
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <memory>
#include <random>
#include <vector>

#include "cannula/geometry/distance_field.h"
#include "cannula/geometry/loader.h"
#include "cannula/geometry/mesh_obstacle.h"
#include "cannula/geometry/point_cloud.h"
#include "cannula/geometry/tetmesh_file.h"
#include "geometry/mesh_test_util.h"
#include "test_util.h"

namespace {

using cannula::geometry::MeshObstacle;
using cannula::geometry::TriangleMesh;
using Vec3 = Eigen::Vector3d;

constexpr double kRadius = 20.0;  // mm

/// A sphere of about `triangles` triangles: an icosahedron whose faces are
/// split into n^2 triangles each (20 n^2), projected on the sphere.
TriangleMesh geodesicSphere(int triangles) {
  int n = 1;
  while (20 * (n + 1) * (n + 1) <= triangles) ++n;
  const TriangleMesh ico = cannula::test::icosphere(0, 1.0);
  TriangleMesh m;
  std::map<std::array<long long, 3>, int> index;
  auto vertex = [&](const Vec3& p) {
    const Vec3 q = p.normalized() * kRadius;
    const std::array<long long, 3> key = {std::llround(q.x() * 1e9), std::llround(q.y() * 1e9),
                                          std::llround(q.z() * 1e9)};
    const auto it = index.find(key);
    if (it != index.end()) return it->second;
    m.vertices.push_back(q);
    return index[key] = static_cast<int>(m.vertices.size()) - 1;
  };
  for (const auto& f : ico.triangles) {
    const Vec3 &a = ico.vertices[f[0]], &b = ico.vertices[f[1]], &c = ico.vertices[f[2]];
    auto at = [&](int i, int j) {  // i steps toward b, j toward c
      return vertex(a + (b - a) * (double(i) / n) + (c - a) * (double(j) / n));
    };
    for (int i = 0; i < n; ++i)
      for (int j = 0; i + j < n; ++j) {
        m.triangles.push_back({at(i, j), at(i + 1, j), at(i, j + 1)});
        if (i + j + 1 < n) m.triangles.push_back({at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)});
      }
  }
  return m;
}

/// Query points as a planner asks them: in a shell from 0.5 R inside to 1.5 R
/// outside (uniform in radius), random directions.
std::vector<Vec3> queryPoints(double r0 = 0.5, double r1 = 1.5) {
  std::mt19937_64 rng(42);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u(r0, r1);
  std::vector<Vec3> points;
  for (int i = 0; i < 4096; ++i)
    points.push_back(Vec3(g(rng), g(rng), g(rng)).normalized() * kRadius * u(rng));
  return points;
}

std::shared_ptr<const cannula::geometry::Obstacle> makeObstacle(bool tetmesh, int triangles) {
  static std::map<std::pair<bool, int>, std::shared_ptr<const cannula::geometry::Obstacle>> cache;
  auto& o = cache[{tetmesh, triangles}];
  if (o) return o;
  const TriangleMesh m = geodesicSphere(triangles);
  if (tetmesh) {
    // Through a real file, to include the parser's boundary extraction.
    cannula::test::TempDir dir;
    cannula::test::writeMsh(dir.file("s.msh"), cannula::test::coneTetrahedra(m, Vec3::Zero()),
                            "4.1");
    cannula::geometry::ObstacleSpec spec;
    spec.kind = cannula::geometry::ObstacleKind::kTetMesh;
    spec.source = cannula::geometry::FileSource{};
    spec.file()->path = dir.file("s.msh");
    o = cannula::geometry::loadObstacle(spec);
  } else {
    o = std::make_shared<MeshObstacle>(m);
  }
  return o;
}

void BM_PointDistance(benchmark::State& state) {
  const bool tetmesh = state.range(0) != 0;
  const auto obstacle = makeObstacle(tetmesh, static_cast<int>(state.range(1)));
  const auto points = queryPoints();
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(obstacle->signedDistance(points[i++ & 4095]));
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
  state.counters["triangles"] =
      static_cast<double>(dynamic_cast<const MeshObstacle&>(*obstacle).triangleCount());
  state.SetLabel(tetmesh ? "tetmesh" : "mesh");
}
BENCHMARK(BM_PointDistance)
    ->ArgNames({"tet", "tris"})
    ->Args({0, 20000})
    ->Args({0, 200000})
    ->Args({1, 20000})
    ->Args({1, 200000});

// The same queries with DistanceRequest::upper_bound = bound_pct % of R
// (100000: no bound, the unbounded search through the request): a point
// farther from the surface than the bound stops early. outside = 1: points
// from 1.02 R to 1.5 R only, as validation's samples of a valid plan are
// (inside points are always answered exactly, after the cheap bounded
// search and the winding number have found them inside).
void BM_BoundedPointDistance(benchmark::State& state) {
  const bool tetmesh = state.range(0) != 0;
  const auto obstacle = makeObstacle(tetmesh, static_cast<int>(state.range(1)));
  const auto points = state.range(3) != 0 ? queryPoints(1.02, 1.5) : queryPoints();
  const double bound = state.range(2) >= 100000 ? INFINITY : 0.01 * state.range(2) * kRadius;
  const auto request = cannula::geometry::DistanceRequest::bounded(bound);
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(obstacle->distance(points[i++ & 4095], request).distance);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
  state.SetLabel(tetmesh ? "tetmesh" : "mesh");
}
BENCHMARK(BM_BoundedPointDistance)
    ->ArgNames({"tet", "tris", "bound_pct", "outside"})
    ->Args({0, 200000, 100000, 0})
    ->Args({0, 200000, 20, 0})
    ->Args({0, 200000, 5, 0})
    ->Args({0, 200000, 1, 0})
    ->Args({1, 200000, 5, 0})
    ->Args({0, 200000, 100000, 1})
    ->Args({0, 200000, 20, 1})
    ->Args({0, 200000, 5, 1})
    ->Args({0, 200000, 1, 1});

// A ~100k-triangle sphere with a hole at its north pole (triangles whose
// centroid is above 0.9 R removed): not closed, so every query is signed by
// the hierarchical winding number over the triangles and the hole's cap,
// after the nearest-triangle search. Also the winding number alone, and the
// build (orientation, caps, tree).
TriangleMesh holedSphere(int triangles) {
  TriangleMesh m = geodesicSphere(triangles);
  std::vector<std::array<int, 3>> kept;
  for (const auto& t : m.triangles)
    if ((m.vertices[t[0]] + m.vertices[t[1]] + m.vertices[t[2]]).z() / 3.0 <= 0.9 * kRadius)
      kept.push_back(t);
  m.triangles = kept;
  return m;
}

const MeshObstacle& holedObstacle(int triangles) {
  static std::map<int, std::unique_ptr<MeshObstacle>> cache;
  auto& o = cache[triangles];
  if (!o) o = std::make_unique<MeshObstacle>(holedSphere(triangles));
  return *o;
}

void BM_HoledPointDistance(benchmark::State& state) {
  const MeshObstacle& mesh = holedObstacle(static_cast<int>(state.range(0)));
  const auto points = queryPoints();
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(mesh.signedDistance(points[i++ & 4095]));
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
  state.counters["triangles"] = static_cast<double>(mesh.triangleCount());
  state.counters["caps"] = static_cast<double>(mesh.topology().cap_triangles);
}
BENCHMARK(BM_HoledPointDistance)->ArgName("tris")->Arg(100000);

void BM_HoledBoundedPointDistance(benchmark::State& state) {
  const MeshObstacle& mesh = holedObstacle(static_cast<int>(state.range(0)));
  const auto points = queryPoints();
  const auto request = cannula::geometry::DistanceRequest::bounded(0.01 * state.range(1) * kRadius);
  std::size_t i = 0;
  for (auto _ : state)
    benchmark::DoNotOptimize(mesh.distance(points[i++ & 4095], request).distance);
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_HoledBoundedPointDistance)->ArgNames({"tris", "bound_pct"})->Args({100000, 5});

void BM_HoledWindingNumber(benchmark::State& state) {
  const MeshObstacle& mesh = holedObstacle(static_cast<int>(state.range(0)));
  const auto points = queryPoints();
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(mesh.windingNumber(points[i++ & 4095]));
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_HoledWindingNumber)->ArgName("tris")->Arg(100000);

void BM_HoledBuild(benchmark::State& state) {
  const TriangleMesh m = holedSphere(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    const MeshObstacle mesh(m);
    benchmark::DoNotOptimize(&mesh);
  }
}
BENCHMARK(BM_HoledBuild)->ArgName("tris")->Arg(100000)->Unit(benchmark::kMillisecond);

void BM_ClosedBuild(benchmark::State& state) {
  const TriangleMesh m = geodesicSphere(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    const MeshObstacle mesh(m);
    benchmark::DoNotOptimize(&mesh);
  }
}
BENCHMARK(BM_ClosedBuild)->ArgName("tris")->Arg(100000)->Unit(benchmark::kMillisecond);

// Load and build of a 300k-triangle binary STL (read, weld, BVH, normals).
void BM_LoadBinaryStl(benchmark::State& state) {
  cannula::test::TempDir dir;
  const TriangleMesh m = geodesicSphere(300000);
  const std::string path = dir.file("big.stl");
  cannula::test::writeStl(path, m, true);
  cannula::geometry::ObstacleSpec spec;
  spec.kind = cannula::geometry::ObstacleKind::kMesh;
  spec.source = cannula::geometry::FileSource{};
  spec.file()->path = path;
  spec.file()->scale = 0.1;
  for (auto _ : state) {
    const auto o = cannula::geometry::loadObstacle(spec);
    benchmark::DoNotOptimize(o.get());
  }
  state.counters["triangles"] = static_cast<double>(m.triangles.size());
}
BENCHMARK(BM_LoadBinaryStl)->Unit(benchmark::kMillisecond)->Iterations(3);

}  // namespace

namespace {

// Distance field of a 300k-triangle sphere of radius 8 cm, scene in cm, the
// planner's default grid (0.1 cm cells, 1 cm margin: 181^3 nodes): build
// time and memory: peak_rss_MB is the whole process's peak resident memory
// (mesh, BVH and field included: an upper bound for the build),
// peak_growth_MB how much the build raised it.
long peakRssKb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss;
}

void BM_DistanceFieldBuild(benchmark::State& state) {
  TriangleMesh m = geodesicSphere(static_cast<int>(state.range(0)));
  for (Vec3& v : m.vertices) v *= 8.0 / kRadius;  // radius 8 (cm)
  const MeshObstacle mesh(m);
  cannula::geometry::DistanceFieldOptions options;
  options.cell = 0.1;
  options.margin = 1.0;
  const long before = peakRssKb();
  cannula::geometry::DistanceFieldInfo info;
  for (auto _ : state) {
    const auto field = cannula::geometry::DistanceField::build(mesh, options, &info);
    benchmark::DoNotOptimize(field.get());
  }
  state.counters["triangles"] = static_cast<double>(mesh.triangleCount());
  state.counters["nodes"] = static_cast<double>(info.nodes[0]) * info.nodes[1] * info.nodes[2];
  state.counters["field_MB"] = static_cast<double>(info.bytes) / 1e6;
  state.counters["peak_growth_MB"] = static_cast<double>(peakRssKb() - before) / 1e3;
  state.counters["peak_rss_MB"] = static_cast<double>(peakRssKb()) / 1e3;
}
BENCHMARK(BM_DistanceFieldBuild)
    ->ArgName("tris")
    ->Arg(300000)
    ->Unit(benchmark::kSecond)
    ->Iterations(1);

// A field's point query, against BM_PointDistance's exact mesh query.
void BM_DistanceFieldPointDistance(benchmark::State& state) {
  const MeshObstacle mesh(geodesicSphere(static_cast<int>(state.range(0))));
  cannula::geometry::DistanceFieldOptions options;
  options.cell = 0.5;  // mm: the sphere is 20 mm
  options.margin = 20.0;
  const auto field = cannula::geometry::DistanceField::build(mesh, options);
  const auto points = queryPoints();
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(field->distance(points[i++ & 4095]));
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_DistanceFieldPointDistance)->ArgName("tris")->Arg(200000);

}  // namespace

namespace {

// A million points (a point cloud of the size) uniformly in a
// 100 mm cube, written as binary PLY and as XYZ text; load = read, place
// and build the k-d tree (loadObstacle), the radius 0.5 mm.
std::vector<Eigen::Vector3d> millionPoints() {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0.0, 100.0);
  std::vector<Eigen::Vector3d> points(1000000);
  for (auto& p : points) p = Eigen::Vector3d(u(rng), u(rng), u(rng));
  return points;
}

void writeCloud(const std::string& path, const std::vector<Eigen::Vector3d>& points, bool ply) {
  std::ofstream out(path, std::ios::binary);
  if (ply) {
    out << "ply\nformat binary_little_endian 1.0\nelement vertex " << points.size()
        << "\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
    for (const auto& p : points) {
      const float v[3] = {float(p.x()), float(p.y()), float(p.z())};
      out.write(reinterpret_cast<const char*>(v), sizeof v);
    }
  } else {
    char line[96];
    for (const auto& p : points) {
      const int n = std::snprintf(line, sizeof line, "%.6f %.6f %.6f\n", p.x(), p.y(), p.z());
      out.write(line, n);
    }
  }
}

void loadCloud(benchmark::State& state, bool ply) {
  cannula::test::TempDir dir;
  const std::string path = dir.file(ply ? "cloud.ply" : "cloud.xyz");
  writeCloud(path, millionPoints(), ply);
  cannula::geometry::ObstacleSpec spec =
      cannula::geometry::ObstacleSpec::fromFile(cannula::geometry::ObstacleKind::kPoints, path);
  spec.file()->radius = 0.5;
  for (auto _ : state) {
    const auto o = cannula::geometry::loadObstacle(spec);
    benchmark::DoNotOptimize(o.get());
  }
  state.counters["points"] = 1e6;
}
void BM_PointCloudLoadPly(benchmark::State& state) { loadCloud(state, true); }
void BM_PointCloudLoadXyz(benchmark::State& state) { loadCloud(state, false); }
BENCHMARK(BM_PointCloudLoadPly)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_PointCloudLoadXyz)->Unit(benchmark::kMillisecond)->Iterations(3);

// Signed distance queries of the million-point cloud at random points of
// its cube.
void BM_PointCloudDistance(benchmark::State& state) {
  const cannula::geometry::PointCloudObstacle cloud(millionPoints(), 0.5);
  std::mt19937 rng(6);
  std::uniform_real_distribution<double> u(0.0, 100.0);
  std::vector<Eigen::Vector3d> queries(4096);
  for (auto& q : queries) q = Eigen::Vector3d(u(rng), u(rng), u(rng));
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(cloud.signedDistance(queries[i++ & 4095]));
}
BENCHMARK(BM_PointCloudDistance);

// Queries inside the million-point cloud (within 0.9 r of a point): the
// exact depth's search. The argument is the radius in tenths: 0.5 (a few
// overlaps) and 1 (heavy overlap: some 33 neighbours within 2r). At 2 the
// cloud is a solid block, tens of radii deep, and a query takes seconds.
void BM_PointCloudInsideQuery(benchmark::State& state) {
  const double radius = static_cast<double>(state.range(0)) / 10.0;
  const std::vector<Eigen::Vector3d> points = millionPoints();
  const cannula::geometry::PointCloudObstacle cloud(points, radius);
  std::mt19937 rng(7);
  std::uniform_int_distribution<std::size_t> pick(0, points.size() - 1);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<Eigen::Vector3d> queries(4096);
  for (auto& q : queries) {
    const Eigen::Vector3d dir = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
    q = points[pick(rng)] + 0.9 * radius * std::cbrt(u(rng)) * dir;
  }
  std::size_t i = 0;
  double depth = 0.0;
  for (auto _ : state) {
    const double d = cloud.signedDistance(queries[i++ & 4095]);
    benchmark::DoNotOptimize(d);
    depth -= d;
  }
  state.counters["mean_depth"] = depth / static_cast<double>(state.iterations());
}
BENCHMARK(BM_PointCloudInsideQuery)->Arg(5)->Arg(10)->Unit(benchmark::kMicrosecond);

}  // namespace
