// Distance field of a dense label volume whose voxels are not cubes along
// the scene's axes (anisotropic spacing, oblique direction): build time,
// the cell the field got (counter cell_mm; asked: cell_um), its nodes, the
// label map's boundary triangles and the method (the label). 2.14 mm is the
// cell the "sampled" build of earlier versions coarsened 1 mm to.
//
// The volume: 240 x 240 x 80 voxels of 0.8 x 0.8 x 2 mm, rotated 0.5 rad
// about (1, 2, 3); selected where a ball of radius 80 mm meets a folded
// pattern (sin x sin y sin z > -0.2, periods of some 25-38 mm): a dense
// selection with a large, folded boundary, as a segmentation of cortex has.
// Built without a file (LabelmapObstacle from the decoded volume), so no ITK.
//
//   cmake --build BUILD --target bench_geometry && BUILD/tests/bench_geometry
//   --benchmark_filter=Labelmap
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <memory>

#include "cannula/geometry/distance_field.h"
#include "cannula/geometry/labelmap_obstacle.h"

namespace {

using cannula::geometry::LabelmapObstacle;
using cannula::geometry::LabelVolume;
using Vec3 = Eigen::Vector3d;

const LabelmapObstacle& denseObliqueVolume() {
  static const std::unique_ptr<LabelmapObstacle> obstacle = [] {
    LabelVolume v;
    v.size = {240, 240, 80};
    v.spacing = Vec3(0.8, 0.8, 2.0);
    v.direction = Eigen::AngleAxisd(0.5, Vec3(1, 2, 3).normalized()).toRotationMatrix();
    v.origin = -v.direction * v.spacing.cwiseProduct(Vec3(119.5, 119.5, 39.5));
    v.labels.assign(v.voxelCount(), 0);
    std::size_t i = 0;
    for (int z = 0; z < v.size[2]; ++z)
      for (int y = 0; y < v.size[1]; ++y)
        for (int x = 0; x < v.size[0]; ++x, ++i) {
          const Vec3 p = v.spacing.cwiseProduct(Vec3(x - 119.5, y - 119.5, z - 39.5));
          const double fold = std::sin(p.x() / 4.0) * std::sin(p.y() / 5.0) * std::sin(p.z() / 6.0);
          if (p.norm() < 80.0 && fold > -0.2) v.labels[i] = 1;
        }
    cannula::geometry::ObstacleSpec spec = cannula::geometry::ObstacleSpec::fromFile(
        cannula::geometry::ObstacleKind::kLabelmap, "dense.nii.gz");
    spec.key = "obstacles[0]";
    spec.name = "dense";
    return std::make_unique<LabelmapObstacle>(v, spec);
  }();
  return *obstacle;
}

double processCpuSeconds() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
}

void BM_LabelmapFieldOblique(benchmark::State& state) {
  const LabelmapObstacle& labels = denseObliqueVolume();
  cannula::geometry::DistanceFieldOptions options;
  options.cell = static_cast<double>(state.range(1)) * 1e-3;  // asked, mm
  options.margin = 10.0;
  options.threads = static_cast<unsigned>(state.range(0));
  cannula::geometry::DistanceFieldInfo info;
  const double cpu_before = processCpuSeconds();
  std::shared_ptr<const cannula::geometry::DistanceField> field;
  for (auto _ : state) {
    field = cannula::geometry::DistanceField::build(labels, options, &info);
    benchmark::DoNotOptimize(field.get());
  }
  // Every thread's CPU time (the shared machine's wall time varies with its load).
  state.counters["cpu_s"] =
      (processCpuSeconds() - cpu_before) / static_cast<double>(state.iterations());
  // Against the exact distance at some 20000 nodes, evenly spread: the worst
  // excess in cells and the nodes of another sign.
  double worst = 0.0;
  std::size_t wrong_sign = 0;
  const auto nx = static_cast<std::size_t>(field->nodes()[0]),
             ny = static_cast<std::size_t>(field->nodes()[1]),
             nz = static_cast<std::size_t>(field->nodes()[2]);
  for (std::size_t idx = 0; idx < nx * ny * nz; idx += nx * ny * nz / 20000) {
    const int i = static_cast<int>(idx % nx), j = static_cast<int>(idx / nx % ny),
              k = static_cast<int>(idx / nx / ny);
    const double exact = labels.signedDistance(field->origin() + field->cell() * Vec3(i, j, k));
    const double value = field->node(i, j, k);
    worst = std::max(worst, (std::abs(value) - std::abs(exact)) / field->cell());
    wrong_sign += exact != 0.0 && (value < 0.0) != (exact < 0.0);
  }
  state.counters["worst_excess_cells"] = worst;
  state.counters["wrong_signs"] = static_cast<double>(wrong_sign);
  state.counters["voxels"] = static_cast<double>(labels.voxelCount());
  state.counters["triangles"] = static_cast<double>(labels.boundaryMesh()->triangles.size());
  state.counters["cell_mm"] = info.cell;
  state.counters["nodes"] = static_cast<double>(info.nodes[0]) * info.nodes[1] * info.nodes[2];
  state.counters["samples"] = static_cast<double>(info.samples);
  state.SetLabel(cannula::geometry::fieldMethodName(info.method));
}
BENCHMARK(BM_LabelmapFieldOblique)
    ->ArgNames({"threads", "cell_um"})
    ->Args({2, 1000})
    ->Args({2, 2140})
    ->Unit(benchmark::kSecond)
    ->Iterations(1);

}  // namespace
