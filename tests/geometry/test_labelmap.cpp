// Labelmap obstacles: label volumes written at test time by ITK itself
// (NRRD, MetaImage, NIfTI) and by nibabel (NIfTI with a RAS affine), read
// back through the obstacle, and every distance checked against brute force
// over the voxel boxes.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <type_traits>

#include "cannula/core/error.h"
#include "cannula/evaluation/problem.h"
#include "cannula/geometry/distance_field.h"
#include "cannula/geometry/labelmap_obstacle.h"
#include "cannula/geometry/loader.h"
#include "cannula/geometry/sphere.h"
#include "cannula/io/scene.h"
#include "cannula/planner/validation.h"
#include "labelmap_itk_writer.h"
#include "labelmap_reads.h"
#include "test_util.h"

namespace cannula::geometry {
namespace {

using Vec3 = Eigen::Vector3d;

// --- writing volumes ---------------------------------------------------------

template <typename Pixel>
void writeVolume(const LabelVolume& v, const std::string& path, double offset = 0.0) {
  test::ItkVolume out;
  for (int a = 0; a < 3; ++a) {
    out.size[a] = v.size[a];
    out.spacing[a] = v.spacing[a];
    out.origin[a] = v.origin[a];
    for (int b = 0; b < 3; ++b) out.direction[3 * a + b] = v.direction(a, b);
  }
  out.labels = v.labels;
  const test::ItkPixel pixel = std::is_same_v<Pixel, std::uint8_t>    ? test::ItkPixel::kUInt8
                               : std::is_same_v<Pixel, std::uint16_t> ? test::ItkPixel::kUInt16
                               : std::is_same_v<Pixel, std::int16_t>  ? test::ItkPixel::kInt16
                                                                      : test::ItkPixel::kFloat;
  test::writeItkVolume(out, path, pixel, offset);
}

// An oblique direction: a rotation by 0.5 rad about (1, 2, 3).
Eigen::Matrix3d obliqueDirection() {
  return Eigen::AngleAxisd(0.5, Vec3(1, 2, 3).normalized()).toRotationMatrix();
}

// Three blobs of labels 1, 2, 3 and scattered voxels of label 4 (some
// touching only at an edge or a corner), on an anisotropic, oblique grid.
LabelVolume sampleVolume(const std::array<int, 3>& size = {9, 8, 7}) {
  LabelVolume v;
  v.size = size;
  v.spacing = Vec3(0.7, 1.3, 2.1);
  v.origin = Vec3(-5.0, 3.0, 10.0);
  v.direction = obliqueDirection();
  v.labels.assign(v.voxelCount(), 0);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const Vec3 centre[3] = {Vec3(2, 2, 2), Vec3(6, 5, 3), Vec3(3, 6, 5)};
  std::size_t i = 0;
  for (int z = 0; z < size[2]; ++z)
    for (int y = 0; y < size[1]; ++y)
      for (int x = 0; x < size[0]; ++x, ++i) {
        const Vec3 p(x, y, z);
        for (int b = 0; b < 3; ++b)
          if ((p - centre[b]).norm() < 1.8) v.labels[i] = b + 1;
        if (v.labels[i] == 0 && u(rng) < 0.06) v.labels[i] = 4;
      }
  // A voxel on the volume's edge, so the outside of the volume matters.
  v.labels[0] = 2;
  return v;
}

// --- brute force ---------------------------------------------------------------

// Exact signed distance of the selected voxel boxes, from the index-to-world
// map alone, for maps whose linear part has orthogonal columns (oriented
// boxes): the offset of p's index coordinates from a box, mapped to world,
// is the distance. Outside the volume counts as unselected.
struct BruteForce {
  Eigen::Matrix4d M;
  Eigen::Matrix4d Minv;
  std::array<int, 3> size;
  std::vector<char> selected;
  double defect = 0.0;

  BruteForce(const LabelmapObstacle& o, const std::array<int, 3>& n)
      : M(o.indexToWorld()), Minv(M.inverse()), size(n) {
    const Eigen::Matrix3d A = M.topLeftCorner<3, 3>();
    // NIfTI keeps its geometry in float: columns orthogonal to about 1e-8
    // there, and the brute force's oriented boxes that far off.
    const Eigen::Matrix3d G = A.transpose() * A;
    defect = (G - Eigen::Matrix3d(G.diagonal().asDiagonal())).norm() / G.norm();
    EXPECT_LT(defect, 1e-6);
    for (int z = 0; z < n[2]; ++z)
      for (int y = 0; y < n[1]; ++y)
        for (int x = 0; x < n[0]; ++x) selected.push_back(o.selected({x, y, z}));
  }
  double boxDistance(const Vec3& x, int i, int j, int k) const {
    const Vec3 c(i, j, k);
    const Vec3 q = x.cwiseMax(c - Vec3::Constant(0.5)).cwiseMin(c + Vec3::Constant(0.5));
    return (M.topLeftCorner<3, 3>() * (x - q)).norm();
  }
  double operator()(const Vec3& p) const {
    const Vec3 x = (Minv * p.homogeneous()).head<3>();
    bool inside = false;
    std::array<int, 3> at{};
    for (int a = 0; a < 3; ++a) at[a] = static_cast<int>(std::floor(x[a] + 0.5));
    if (at[0] >= 0 && at[1] >= 0 && at[2] >= 0 && at[0] < size[0] && at[1] < size[1] &&
        at[2] < size[2])
      inside = selected[(static_cast<std::size_t>(at[2]) * size[1] + at[1]) * size[0] + at[0]];
    double best = INFINITY;
    std::size_t n = 0;
    for (int k = 0; k < size[2]; ++k)
      for (int j = 0; j < size[1]; ++j)
        for (int i = 0; i < size[0]; ++i, ++n)
          if (selected[n] != inside) best = std::min(best, boxDistance(x, i, j, k));
    if (inside) {
      // The outside of the volume: the nearest face of its box.
      const Eigen::Matrix3d A = M.topLeftCorner<3, 3>();
      for (int a = 0; a < 3; ++a) {
        const double len = A.col(a).norm();
        best = std::min(best, (x[a] + 0.5) * len);
        best = std::min(best, (size[a] - 0.5 - x[a]) * len);
      }
      return -best;
    }
    return best;
  }
};

// Random points around the volume, and points near its voxels' corners,
// edges and faces (where the nearest feature changes).
std::vector<Vec3> probePoints(const LabelmapObstacle& o, const std::array<int, 3>& n,
                              std::size_t random_count) {
  std::mt19937 rng(5);
  std::vector<Vec3> out;
  const Eigen::Matrix4d& M = o.indexToWorld();
  std::uniform_real_distribution<double> u(-0.5, 1.0);
  for (std::size_t t = 0; t < random_count; ++t) {
    const Vec3 x(u(rng) * n[0] * 1.5 - 1.0, u(rng) * n[1] * 1.5 - 1.0, u(rng) * n[2] * 1.5 - 1.0);
    out.push_back((M * x.homogeneous()).head<3>());
  }
  std::uniform_real_distribution<double> jitter(-0.03, 0.03);
  std::uniform_int_distribution<int> half(0, 2);
  for (std::size_t t = 0; t < random_count; ++t) {
    Vec3 x;
    for (int a = 0; a < 3; ++a) {
      // Corner, edge or face coordinate per axis: a half-integer, or not.
      const int c = std::uniform_int_distribution<int>(0, n[a])(rng);
      x[a] = half(rng) == 0 ? c - 0.2 : c - 0.5 + jitter(rng);
    }
    out.push_back((M * x.homogeneous()).head<3>());
  }
  return out;
}

void expectMatchesBruteForce(const LabelmapObstacle& o, const std::array<int, 3>& n,
                             std::size_t count = 1500) {
  const BruteForce brute(o, n);
  const double tol = std::max(1e-9, 10.0 * brute.defect);
  for (const Vec3& p : probePoints(o, n, count)) {
    const double expected = brute(p);
    const DistanceResult r = o.distance(p);
    ASSERT_NEAR(r.distance, expected, tol * (1.0 + std::abs(expected))) << p.transpose();
    ASSERT_NEAR(o.signedDistance(p), r.distance, 0.0);
    ASSERT_TRUE(r.has_nearest);
    EXPECT_NEAR((p - r.nearest_W).norm(), std::abs(r.distance), 1e-9 * (1.0 + std::abs(expected)));
    // A bounded query: exact below the bound, else a lower bound >= it.
    const double bound = 0.5;
    const DistanceResult b = o.distance(p, DistanceRequest::bounded(bound));
    if (r.distance <= bound) {
      EXPECT_NEAR(b.distance, r.distance, 0.0);
    } else {
      EXPECT_TRUE(b.distance >= bound && b.distance <= r.distance) << b.distance;
    }
  }
}

ObstacleSpec labelmapSpec(const std::string& path, std::vector<std::int32_t> labels = {},
                          bool ras = false) {
  ObstacleSpec spec = ObstacleSpec::fromFile(ObstacleKind::kLabelmap, path);
  spec.file()->labels = std::move(labels);
  spec.file()->ras = ras;
  spec.scene_file = "scene.json";
  spec.key = "obstacles[0]";
  spec.name = "labels";
  return spec;
}

std::shared_ptr<const LabelmapObstacle> load(const ObstacleSpec& spec) {
  auto o = std::dynamic_pointer_cast<const LabelmapObstacle>(loadObstacle(spec));
  EXPECT_NE(o, nullptr);
  return o;
}

std::string loadError(const ObstacleSpec& spec) {
  try {
    loadObstacle(spec);
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

Eigen::Matrix4d expectedIndexToLps(const LabelVolume& v) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = v.direction * v.spacing.asDiagonal();
  m.topRightCorner<3, 1>() = v.origin;
  return m;
}

// --- tests ---------------------------------------------------------------------

TEST(Labelmap, EveryItkFormatReadsBackAndMatchesBruteForce) {
  test::TempDir dir;
  const LabelVolume v = sampleVolume();
  for (const std::string name : {"v.nrrd", "v.seg.nrrd", "v.mha", "v.nii.gz", "v.nii"}) {
    SCOPED_TRACE(name);
    const std::string path = dir.file(name);
    writeVolume<std::uint16_t>(v, path);
    const LabelVolume read = readLabelVolume(labelmapSpec(path));
    EXPECT_EQ(read.size, v.size);
    EXPECT_EQ(read.labels, v.labels);
    // NIfTI keeps its geometry in float.
    EXPECT_LT((expectedIndexToLps(read) - expectedIndexToLps(v)).norm(), 1e-5);
    const auto o = load(labelmapSpec(path, {2, 3}));
    ASSERT_NE(o, nullptr);
    std::size_t count = 0;
    for (int z = 0, i = 0; z < v.size[2]; ++z)
      for (int y = 0; y < v.size[1]; ++y)
        for (int x = 0; x < v.size[0]; ++x, ++i) {
          const bool want = v.labels[i] == 2 || v.labels[i] == 3;
          count += want;
          EXPECT_EQ(o->selected({x, y, z}), want);
        }
    EXPECT_EQ(o->voxelCount(), count);
    EXPECT_EQ(o->kind(), ObstacleKind::kLabelmap);
    EXPECT_EQ(o->type(), "labelmap");
    expectMatchesBruteForce(*o, v.size, name == "v.nrrd" ? 1500 : 300);
  }
}

TEST(Labelmap, DefaultSelectionIsEveryNonZeroLabelIncludingEdgeAndCornerContacts) {
  test::TempDir dir;
  const LabelVolume v = sampleVolume();
  const std::string path = dir.file("v.mha");
  writeVolume<std::uint8_t>(v, path);
  const auto o = load(labelmapSpec(path));
  std::size_t nonzero = 0;
  for (std::int32_t l : v.labels) nonzero += l != 0;
  EXPECT_EQ(o->voxelCount(), nonzero);
  expectMatchesBruteForce(*o, v.size);
  // The boundary mesh is the faces, merged: fewer than two triangles per face.
  const TriangleMesh mesh = *o->boundaryMesh();
  EXPECT_GT(mesh.triangles.size(), 0u);
  EXPECT_LT(mesh.triangles.size(), 12 * nonzero);
  // Its box is the obstacle's bounds, and contains every selected voxel centre.
  const Aabb box = o->bounds();
  for (int z = 0; z < v.size[2]; ++z)
    for (int y = 0; y < v.size[1]; ++y)
      for (int x = 0; x < v.size[0]; ++x)
        if (o->selected({x, y, z})) {
          const Vec3 c = (o->indexToWorld() * Vec3(x, y, z).homogeneous()).head<3>();
          EXPECT_TRUE((c.array() >= box.min.array()).all() && (c.array() <= box.max.array()).all());
        }
}

TEST(Labelmap, FloatLabelsThatAreIntegersAreLabels) {
  test::TempDir dir;
  const LabelVolume v = sampleVolume({5, 4, 3});
  const std::string path = dir.file("float.nrrd");
  writeVolume<float>(v, path);
  EXPECT_EQ(readLabelVolume(labelmapSpec(path)).labels, v.labels);
  const std::string fraction = dir.file("fraction.mha");
  writeVolume<float>(v, fraction, 0.25);
  const std::string e = loadError(labelmapSpec(fraction));
  EXPECT_NE(e.find("scene.json: obstacles[0].file: " + fraction + ": voxel 0 has the label 2.25"),
            std::string::npos)
      << e;
}

// A scene transform and unit scale apply after the file's placement (and
// the RAS flip): rigid with a uniform scale, so the brute force's boxes stay
// oriented boxes.
TEST(Labelmap, ScaleTransformAndRasFlipPlaceTheVoxels) {
  test::TempDir dir;
  const LabelVolume v = sampleVolume({6, 5, 4});
  const std::string path = dir.file("v.nrrd");
  writeVolume<std::int16_t>(v, path);
  ObstacleSpec spec = labelmapSpec(path, {}, true);
  spec.file()->scale = 0.1;
  Eigen::Matrix4d X = Eigen::Matrix4d::Identity();
  X.topLeftCorner<3, 3>() =
      Eigen::AngleAxisd(-1.1, Vec3(0.3, -1, 0.2).normalized()).toRotationMatrix();
  X.topRightCorner<3, 1>() = Vec3(4, -2, 7);
  spec.file()->transform = X;
  const auto o = load(spec);
  const Eigen::Matrix4d F = Eigen::Vector4d(-0.1, -0.1, 0.1, 1).asDiagonal();
  EXPECT_LT((o->indexToWorld() - X * F * expectedIndexToLps(v)).norm(), 1e-9);
  expectMatchesBruteForce(*o, v.size, 500);
}

// nibabel writes an affine from voxel to RAS; read with "space": "RAS", every
// voxel centre comes out where the affine puts it.
TEST(Labelmap, NibabelNiftiInRasIsPlacedByItsAffine) {
  test::TempDir dir;
  const LabelVolume v = sampleVolume({7, 6, 5});
  Eigen::Matrix4d affine = Eigen::Matrix4d::Identity();
  affine.topLeftCorner<3, 3>() =
      Eigen::AngleAxisd(0.7, Vec3(-1, 0.5, 2).normalized()).toRotationMatrix() *
      Vec3(0.75, 1.25, 2.5).asDiagonal();
  affine.topRightCorner<3, 1>() = Vec3(-20.5, 12.25, 3.0);
  nlohmann::json spec;
  spec["shape"] = v.size;
  spec["labels"] = v.labels;
  spec["dtype"] = "int16";
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) spec["affine"][r][c] = affine(r, c);
  std::ofstream(dir.file("spec.json")) << spec.dump();
  const std::string path = dir.file("nib.nii.gz");
  const std::string command = std::string(CANNULA_SYSTEM_PYTHON) + " " +
                              CANNULA_TEST_SOURCE_DIR "/geometry/write_nifti_labels.py " +
                              dir.file("spec.json") + " " + path;
  ASSERT_EQ(std::system(command.c_str()), 0) << command;
  const auto o = load(labelmapSpec(path, {}, true));
  EXPECT_LT((o->indexToWorld() - affine).norm(), 1e-5) << o->indexToWorld() << "\n" << affine;
  // Without the flip the same voxels lie in LPS.
  const auto lps = load(labelmapSpec(path));
  const Eigen::Matrix4d F = Eigen::Vector4d(-1, -1, 1, 1).asDiagonal();
  EXPECT_LT((lps->indexToWorld() - F * affine).norm(), 1e-5);
  std::size_t nonzero = 0;
  for (std::int32_t l : v.labels) nonzero += l != 0;
  EXPECT_EQ(o->voxelCount(), nonzero);
  // A selected voxel's centre is inside by half its smallest spacing at least.
  for (int z = 0, i = 0; z < v.size[2]; ++z)
    for (int y = 0; y < v.size[1]; ++y)
      for (int x = 0; x < v.size[0]; ++x, ++i) {
        EXPECT_EQ(o->selected({x, y, z}), v.labels[i] != 0);
        const Vec3 c = (affine * Vec3(x, y, z).homogeneous()).head<3>();
        if (v.labels[i] != 0) {
          EXPECT_LE(o->signedDistance(c), -0.375 + 1e-5);
        }
      }
  expectMatchesBruteForce(*o, v.size, 500);
}

TEST(Labelmap, ManyLabelsOfOneFileReadItOnce) {
  test::TempDir dir;
  const LabelVolume v = sampleVolume();
  const std::string path = dir.file("v.nii.gz");
  writeVolume<std::uint8_t>(v, path);
  std::vector<ObstacleSpec> specs;
  for (std::int32_t label : {1, 2, 3, 4}) {
    specs.push_back(labelmapSpec(path, {label}));
    specs.back().key = "obstacles[" + std::to_string(label - 1) + "]";
  }
  std::size_t before = detail::labelVolumeReads();
  const ObstacleSet set = loadObstacles(specs);
  EXPECT_EQ(detail::labelVolumeReads() - before, 1u);
  ASSERT_EQ(set.size(), 4u);
  // Each obstacle is its own label's voxels: together the non-zero ones.
  const auto all = load(labelmapSpec(path));
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-5.0, 25.0);
  for (int t = 0; t < 300; ++t) {
    const Vec3 p(u(rng), u(rng), u(rng));
    double nearest = INFINITY;
    for (const auto& o : set.obstacles()) nearest = std::min(nearest, o->signedDistance(p));
    // Outside every label the union's distance is the smallest one.
    if (nearest > 0) {
      EXPECT_NEAR(all->signedDistance(p), nearest, 1e-9);
    } else {
      EXPECT_LE(all->signedDistance(p), 1e-12);
    }
  }
  // Interleaved with another file: each file still read once.
  const std::string other = dir.file("other.nrrd");
  writeVolume<std::uint8_t>(v, other);
  before = detail::labelVolumeReads();
  loadObstacles({specs[0], labelmapSpec(other), specs[1], labelmapSpec(other), specs[2]});
  EXPECT_EQ(detail::labelVolumeReads() - before, 2u);
  // loadObstacle alone reads each time.
  before = detail::labelVolumeReads();
  loadObstacle(specs[0]);
  EXPECT_EQ(detail::labelVolumeReads() - before, 1u);
}

// A volume of cubic voxels whose direction flips axes, read in RAS under a
// transform that permutes axes and scales uniformly, is aligned with the
// scene: its field is built from the voxels by distance transforms, and
// every node holds the exact signed distance. An oblique one is sampled,
// exact at the nodes near the surface.
TEST(Labelmap, AlignedVolumesGetExactVoxelFields) {
  test::TempDir dir;
  LabelVolume v = sampleVolume({9, 8, 7});
  v.spacing = Vec3::Constant(0.5);
  v.direction = Eigen::Vector3d(-1, 1, -1).asDiagonal();
  const std::string path = dir.file("aligned.nrrd");
  writeVolume<std::uint8_t>(v, path);
  ObstacleSpec spec = labelmapSpec(path, {}, true);
  spec.file()->scale = 2.0;
  Eigen::Matrix4d X = Eigen::Matrix4d::Zero();
  X(0, 1) = 1.0;
  X(1, 2) = -1.0;
  X(2, 0) = 1.0;
  X(3, 3) = 1.0;
  X.topRightCorner<3, 1>() = Vec3(3.0, -4.0, 0.5);
  spec.file()->transform = X;
  const auto o = load(spec);
  ASSERT_TRUE(o->alignedWithScene());
  ASSERT_TRUE(o->alignedLattice().has_value());
  DistanceFieldOptions options;
  options.cell = 0.5;
  options.margin = 2.0;
  DistanceFieldInfo info;
  const auto field = DistanceField::build(*o, options, &info);
  EXPECT_EQ(info.method, FieldMethod::kVoxels);
  std::size_t checked = 0;
  for (int k = 0; k < field->nodes()[2]; ++k)
    for (int j = 0; j < field->nodes()[1]; ++j)
      for (int i = 0; i < field->nodes()[0]; ++i, ++checked) {
        const Vec3 p = field->origin() + field->cell() * Vec3(i, j, k);
        const double exact = o->signedDistance(p);
        ASSERT_NEAR(field->node(i, j, k), exact, 1e-5 * (1.0 + std::abs(exact))) << p.transpose();
      }
  EXPECT_GT(checked, 1000u);

  // Oblique: from the boundary's triangles.
  const std::string oblique = dir.file("oblique.nrrd");
  writeVolume<std::uint8_t>(sampleVolume(), oblique);
  const auto tilted = load(labelmapSpec(oblique));
  EXPECT_FALSE(tilted->alignedWithScene());
  DistanceField::build(*tilted, options, &info);
  EXPECT_EQ(info.method, FieldMethod::kTriangles);
}

// What the "triangles" field of a label volume promises, at every node
// against the obstacle's exact signed distance: the sign everywhere; the
// value within sqrt(3) cells of the surface (float precision); beyond, no
// less in magnitude (the distance to some boundary triangle); and
// 1-Lipschitz between neighbours. `worst`: the largest excess beyond the
// band (scene units); `inside_nodes`: the nodes inside.
void expectTriangleFieldOfLabels(const LabelmapObstacle& o, double cell, double margin,
                                 double* worst_excess, std::size_t* inside_nodes) {
  DistanceFieldOptions options;
  options.cell = cell;
  options.margin = margin;
  options.threads = 2;
  DistanceFieldInfo info;
  const auto field = DistanceField::build(o, options, &info);
  EXPECT_EQ(info.method, FieldMethod::kTriangles);
  EXPECT_EQ(field->cell(), cell);  // as asked: not coarsened
  EXPECT_EQ(info.samples, 0u);
  const auto& n = field->nodes();
  const double band = std::sqrt(3.0) * cell;
  double worst = 0.0;
  std::size_t in_band = 0, inside = 0, far = 0;
  for (int k = 0; k < n[2]; ++k)
    for (int j = 0; j < n[1]; ++j)
      for (int i = 0; i < n[0]; ++i) {
        const Vec3 p = field->origin() + cell * Vec3(i, j, k);
        const double exact = o.signedDistance(p);
        const double value = field->node(i, j, k);
        const double tol = 1e-5 * (1.0 + std::abs(exact));
        // The sign is the voxel's, at every node (0 on a face either way).
        if (exact != 0.0) {
          ASSERT_EQ(value < 0.0, exact < 0.0) << p.transpose() << ": " << value << " " << exact;
          ASSERT_EQ(value < 0.0, o.contains(p)) << p.transpose();
        }
        inside += exact < 0.0;
        if (std::abs(exact) <= band * (1.0 - 1e-9)) {
          ++in_band;
          ASSERT_NEAR(value, exact, tol) << p.transpose();
        } else {
          ++far;
          ASSERT_GE(std::abs(value), std::abs(exact) - tol) << p.transpose();
          worst = std::max(worst, std::abs(value) - std::abs(exact));
        }
        // 1-Lipschitz: neighbours along each axis differ by at most a cell.
        if (i > 0) {
          ASSERT_LE(std::abs(value - field->node(i - 1, j, k)), cell + tol);
        }
        if (j > 0) {
          ASSERT_LE(std::abs(value - field->node(i, j - 1, k)), cell + tol);
        }
        if (k > 0) {
          ASSERT_LE(std::abs(value - field->node(i, j, k - 1)), cell + tol);
        }
      }
  EXPECT_GT(in_band, 100u);
  EXPECT_GT(far, 100u);
  *worst_excess = worst;
  *inside_nodes = inside;
}

// An oblique, anisotropic volume (written by ITK, read back): its field
// comes from the boundary's triangles at the cell asked for, exact near
// the surface, signed by the voxels.
TEST(Labelmap, ObliqueAnisotropicFieldsAreExactNearTheSurfaceAndSignedByTheVoxels) {
  test::TempDir dir;
  const std::string path = dir.file("oblique.nrrd");
  writeVolume<std::uint8_t>(sampleVolume(), path);
  const auto o = load(labelmapSpec(path));
  ASSERT_FALSE(o->alignedWithScene());
  std::size_t inside = 0;
  double worst = 0.0;
  expectTriangleFieldOfLabels(*o, 0.4, 3.0, &worst, &inside);
  EXPECT_GT(inside, 100u);
  // Far from the surface the distance to some triangle, and close.
  EXPECT_LE(worst, 0.25 * 0.4);
  // A scene transform with shear (any affine map): the same promises.
  ObstacleSpec spec = labelmapSpec(path, {1, 4}, true);
  Eigen::Matrix4d X = Eigen::Matrix4d::Identity();
  X(0, 1) = 0.4;
  X(2, 0) = -0.3;
  X.topRightCorner<3, 1>() = Vec3(1, 2, 3);
  spec.file()->transform = X;
  const auto sheared = load(spec);
  expectTriangleFieldOfLabels(*sheared, 0.5, 2.0, &worst, &inside);
  EXPECT_LE(worst, 0.25 * 0.5);
}

// Voxels that touch only along an edge, or only at a corner: the boundary
// is not a manifold there (four faces meet at the edge), so no triangle's
// normal can say which side a node near it is on. The voxels do, at every
// node, and the band is exact.
TEST(Labelmap, FieldSignsAreRightWhereVoxelsTouchAtAnEdgeOrACorner) {
  for (const bool corner : {false, true}) {
    SCOPED_TRACE(corner ? "corner" : "edge");
    LabelVolume v;
    v.size = {3, 3, 3};
    v.spacing = Vec3(0.9, 1.2, 1.6);
    v.origin = Vec3(1.0, -2.0, 0.5);
    v.direction = obliqueDirection();
    v.labels.assign(v.voxelCount(), 0);
    v.labels[0] = 1;                           // voxel (0, 0, 0)
    v.labels[corner ? 1 + 3 + 9 : 1 + 3] = 1;  // (1, 1, 1) or (1, 1, 0)
    const LabelmapObstacle o(v, labelmapSpec("touching.nrrd"));
    ASSERT_EQ(o.voxelCount(), 2u);
    std::size_t inside = 0;
    double worst = 0.0;
    expectTriangleFieldOfLabels(o, 0.1, 0.5, &worst, &inside);
    EXPECT_GT(inside, 100u);
    // Nodes beside the shared edge or corner, in the two empty voxels that
    // also touch it: outside, though surrounded by faces.
    const Eigen::Matrix4d M = o.indexToWorld();
    const double z = corner ? 0.45 : 0.0;
    for (const Vec3& x : {Vec3(0.45, 0.55, z), Vec3(0.55, 0.45, z)}) {
      const Vec3 p = (M * x.homogeneous()).head<3>();
      EXPECT_FALSE(o.contains(p));
      EXPECT_GT(o.signedDistance(p), 0.0);
    }
  }
}

// --- bad input -------------------------------------------------------------------

void expectOneLine(const std::string& e, const std::string& part) {
  EXPECT_NE(e.find(part), std::string::npos) << "expected \"" << part << "\" in: " << e;
  EXPECT_EQ(e.find('\n'), std::string::npos) << e;
}

TEST(LabelmapErrors, BadFilesAndSelectionsAreOneLineInputErrors) {
  test::TempDir dir;
  const LabelVolume v = sampleVolume({5, 4, 3});
  const std::string good = dir.file("good.nrrd");
  writeVolume<std::uint8_t>(v, good);
  const std::string fkey = "scene.json: obstacles[0].file: ";
  const std::string lkey = "scene.json: obstacles[0].labels: ";

  expectOneLine(loadError(labelmapSpec(dir.file("missing.nii.gz"))), fkey);
  expectOneLine(loadError(labelmapSpec(dir.write("text.nii", "not an image\n"))),
                "not a NIfTI (.nii, .nii.gz), NRRD (.nrrd, .seg.nrrd) or MetaImage");
  expectOneLine(loadError(labelmapSpec(good, {7})), lkey + good + ": no voxel has label 7");
  expectOneLine(loadError(labelmapSpec(good, {1, 9})), "no voxel has label 9");

  LabelVolume empty = v;
  std::fill(empty.labels.begin(), empty.labels.end(), 0);
  const std::string zeros = dir.file("zeros.mha");
  writeVolume<std::uint8_t>(empty, zeros);
  expectOneLine(loadError(labelmapSpec(zeros)), lkey + zeros + ": no voxel has a non-zero label");

  // Truncated files of every format, compressed or not.
  for (const std::string name : {"cut.nii.gz", "cut.nii", "cut.nrrd", "cut.mha", "cut-z.mha"}) {
    const std::string whole = dir.file("whole-" + name);
    writeVolume<std::uint16_t>(sampleVolume(), whole);
    const std::string bytes = test::readText(whole);
    const std::string cut = dir.write(name, bytes.substr(0, bytes.size() * 2 / 3));
    expectOneLine(loadError(labelmapSpec(cut)), fkey + cut + ": ");
  }

  // A 2-dimensional image and one of two components per voxel.
  const std::string flat = dir.file("flat.nrrd");
  test::writeItk2d(flat);
  expectOneLine(loadError(labelmapSpec(flat)),
                "a 3-dimensional label volume is expected, the file has 2 dimensions");
  const std::string vector = dir.file("vector.mha");
  test::writeItkTwoComponents(vector);
  expectOneLine(loadError(labelmapSpec(vector)), "one label per voxel is expected");
  // A valid file still loads after all that.
  EXPECT_EQ(load(labelmapSpec(good))->kind(), ObstacleKind::kLabelmap);
}

// --- scenes --------------------------------------------------------------------

nlohmann::json exampleScene() {
  return nlohmann::json::parse(
      test::readText(std::string(CANNULA_ASSETS_DIR) + "/example/example.json"));
}

TEST(LabelmapScene, ReadsLabelsAndSpace) {
  auto scene = exampleScene();
  scene["obstacles"] = nlohmann::json::array({{{"type", "labelmap"},
                                               {"file", "seg/brain.nii.gz"},
                                               {"labels", {3, 4, -7}},
                                               {"space", "RAS"},
                                               {"units", "mm"}},
                                              {{"type", "labelmap"}, {"file", "/abs/v.nrrd"}}});
  const io::Scene s = io::parseScene(scene.dump(), "/data/scenes/s.json");
  ASSERT_EQ(s.obstacles.size(), 2u);
  EXPECT_EQ(s.obstacles[0].kind, ObstacleKind::kLabelmap);
  EXPECT_EQ(s.obstacles[0].name, "labelmap #1");
  const FileSource& f = *s.obstacles[0].file();
  EXPECT_EQ(f.path, "/data/scenes/seg/brain.nii.gz");
  EXPECT_EQ(f.labels, (std::vector<std::int32_t>{3, 4, -7}));
  EXPECT_TRUE(f.ras);
  EXPECT_DOUBLE_EQ(f.scale, 0.1);
  EXPECT_TRUE(s.obstacles[1].file()->labels.empty());
  EXPECT_FALSE(s.obstacles[1].file()->ras);
}

TEST(LabelmapScene, BadKeysNameTheKey) {
  auto error = [](const nlohmann::json& obstacle) {
    auto scene = exampleScene();
    scene["obstacles"] = nlohmann::json::array({obstacle});
    try {
      io::parseScene(scene.dump(), "/data/s.json");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  const nlohmann::json base = {{"type", "labelmap"}, {"file", "v.nrrd"}};
  auto with = [&](const char* key, const nlohmann::json& value) {
    nlohmann::json o = base;
    o[key] = value;
    return o;
  };
  EXPECT_NE(error(with("labels", nlohmann::json::array()))
                .find("obstacles[0].labels: expected at least one label"),
            std::string::npos);
  EXPECT_NE(error(with("labels", {1, 2.5})).find("obstacles[0].labels[1]"), std::string::npos);
  EXPECT_NE(error(with("labels", {4294967296LL})).find("obstacles[0].labels[0]"),
            std::string::npos);
  EXPECT_NE(error(with("labels", 3)).find("obstacles[0].labels"), std::string::npos);
  EXPECT_NE(error(with("space", "MNI")).find("obstacles[0].space: unknown space \"MNI\""),
            std::string::npos);
  EXPECT_NE(error({{"type", "labelmapx"}, {"file", "v.nrrd"}}).find("octomap, points or labelmap"),
            std::string::npos);
}

// The example scene with its six spheres voxelised into one label volume
// (file in mm, scene in cm, oblique and anisotropic voxels: every voxel a
// ball touches carries that ball's label), one labelmap obstacle per label:
// every target plans, and every plan is valid by an independent check of
// its backbone against the voxel boxes (brute force over the voxels near
// each point, and consecutive points' clearances covering the segment
// between them) and against the spheres themselves.
TEST(LabelmapScene, VoxelisedExamplePlansValidAgainstTheVoxelBoxesAndTheSpheres) {
  test::TempDir dir;
  auto scene = exampleScene();
  scene["planner"]["method"] = "sqp";
  std::vector<std::pair<Vec3, double>> balls_mm;
  std::vector<std::shared_ptr<const Obstacle>> spheres;
  for (const auto& o : scene["obstacles"]) {
    const Vec3 c(o["center"][0].get<double>(), o["center"][1].get<double>(),
                 o["center"][2].get<double>());
    balls_mm.push_back({10.0 * c, 10.0 * o["radius"].get<double>()});
    spheres.push_back(std::make_shared<Sphere>(c, o["radius"].get<double>()));
  }
  LabelVolume v;
  v.spacing = Vec3(0.9, 0.8, 1.0);
  v.direction = Eigen::AngleAxisd(0.3, Vec3(1, 1, 0).normalized()).toRotationMatrix();
  const Eigen::Matrix3d A = v.direction * v.spacing.asDiagonal();
  const Eigen::Matrix3d Ainv = A.inverse();
  // The index box of the balls' box, in the rotated frame, plus a voxel.
  Vec3 lo = Vec3::Constant(INFINITY), hi = Vec3::Constant(-INFINITY);
  for (const auto& [c, r] : balls_mm)
    for (int k = 0; k < 8; ++k) {
      const Vec3 corner = c + r * Vec3(k & 1 ? 1 : -1, k & 2 ? 1 : -1, k & 4 ? 1 : -1);
      const Vec3 x = Ainv * corner;
      lo = lo.cwiseMin(x);
      hi = hi.cwiseMax(x);
    }
  lo.array() -= 2.0;
  hi.array() += 2.0;
  v.origin = A * lo.array().floor().matrix();
  for (int a = 0; a < 3; ++a) v.size[a] = static_cast<int>(std::ceil(hi[a] - std::floor(lo[a])));
  v.labels.assign(v.voxelCount(), 0);
  std::size_t i = 0;
  for (int z = 0; z < v.size[2]; ++z)
    for (int y = 0; y < v.size[1]; ++y)
      for (int x = 0; x < v.size[0]; ++x, ++i)
        for (std::size_t b = 0; b < balls_mm.size() && v.labels[i] == 0; ++b) {
          // The ball's centre in index coordinates, clamped into the voxel.
          const Vec3 cx = Ainv * (balls_mm[b].first - v.origin);
          const Vec3 q = cx.cwiseMax(Vec3(x - 0.5, y - 0.5, z - 0.5))
                             .cwiseMin(Vec3(x + 0.5, y + 0.5, z + 0.5));
          if ((A * (cx - q)).norm() <= balls_mm[b].second) v.labels[i] = static_cast<int>(b) + 1;
        }
  writeVolume<std::uint8_t>(v, dir.file("anatomy.nii.gz"));
  nlohmann::json obstacles = nlohmann::json::array();
  for (std::size_t b = 0; b < balls_mm.size(); ++b)
    obstacles.push_back({{"type", "labelmap"},
                         {"file", "anatomy.nii.gz"},
                         {"units", "mm"},
                         {"labels", {b + 1}},
                         {"name", scene["obstacles"][b]["name"]}});
  scene["obstacles"] = obstacles;
  std::ofstream(dir.file("labelmap.json")) << scene.dump();

  const std::size_t reads = detail::labelVolumeReads();
  const auto problem = evaluation::loadProblem(dir.file("labelmap.json"));
  EXPECT_EQ(detail::labelVolumeReads() - reads, 1u);
  ASSERT_EQ(problem->obstacles.size(), 6u);
  const ObstacleSet original(spheres);

  // The independent check: file mm, index through A, labels looked up.
  auto voxelClearance = [&](const Vec3& p_cm) {
    const Vec3 x = Ainv * (10.0 * p_cm - v.origin);
    constexpr int kWindow = 3;
    const double cap = (kWindow - 0.5) * v.spacing.minCoeff();
    double best = cap;
    const Eigen::Vector3i c = (x.array() + 0.5).floor().cast<int>();
    for (int dz = -kWindow; dz <= kWindow; ++dz)
      for (int dy = -kWindow; dy <= kWindow; ++dy)
        for (int dx = -kWindow; dx <= kWindow; ++dx) {
          const Eigen::Vector3i j = c + Eigen::Vector3i(dx, dy, dz);
          if ((j.array() < 0).any() || j[0] >= v.size[0] || j[1] >= v.size[1] || j[2] >= v.size[2])
            continue;
          if (v.labels[(static_cast<std::size_t>(j[2]) * v.size[1] + j[1]) * v.size[0] + j[0]] == 0)
            continue;
          const Vec3 jd = j.cast<double>();
          const Vec3 q = x.cwiseMax(jd - Vec3::Constant(0.5)).cwiseMin(jd + Vec3::Constant(0.5));
          best = std::min(best, (A * (x - q)).norm());
        }
    return best / 10.0;  // cm
  };
  ASSERT_EQ(problem->scene.targets.size(), 4u);
  for (const Vec3& target : problem->scene.targets) {
    const planner::PlanResult plan = problem->planner.plan(target);
    EXPECT_TRUE(plan.success()) << target.transpose() << ": " << plan.reason;
    if (!plan.success()) continue;
    const auto points = problem->model.backbone(plan.q).sample(0.02);
    ASSERT_GT(points.size(), 10u);
    std::vector<double> d;
    for (const auto& bp : points) d.push_back(voxelClearance(bp.p_W));
    for (std::size_t k = 0; k < d.size(); ++k) {
      EXPECT_GT(d[k], 0.0) << "point " << k << " of the plan for " << target.transpose();
      if (k + 1 < d.size()) {
        EXPECT_GT(d[k] + d[k + 1], (points[k + 1].p_W - points[k].p_W).norm())
            << "segment " << k << " of the plan for " << target.transpose();
      }
    }
    planner::ValidationOptions o;
    o.tolerance = problem->scene.planner.tolerance;
    o.clearance = problem->scene.clearance;
    const planner::ValidationReport against_spheres =
        planner::validate(problem->model, original, plan.q, target, o);
    EXPECT_TRUE(against_spheres.valid) << target.transpose() << ": " << against_spheres.reason;
  }
}

// The command line: a scene naming a missing label or a corrupt volume
// exits 2 with one line naming the scene and key; a good one plans and
// exports the voxels' boundary with the plan.
TEST(LabelmapScene, CommandLinePlansExportsAndRefusesBadVolumes) {
  test::TempDir dir;
  LabelVolume v = sampleVolume({9, 8, 7});
  v.origin = Vec3(60.0, 40.0, 40.0);  // mm: beside the example's entry and targets
  writeVolume<std::uint8_t>(v, dir.file("v.nii.gz"));
  auto scene = exampleScene();
  scene["obstacles"] = nlohmann::json::array(
      {{{"type", "labelmap"}, {"file", "v.nii.gz"}, {"units", "mm"}, {"labels", {1, 9}}}});
  std::ofstream(dir.file("bad-label.json")) << scene.dump();
  test::CliOutcome r = test::runCannula("plan " + dir.file("bad-label.json") + " --quiet");
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(r.out.empty());
  EXPECT_EQ(test::splitLines(r.err).size(), 1u) << r.err;
  EXPECT_NE(r.err.find("bad-label.json: obstacles[0].labels: "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("no voxel has label 9"), std::string::npos) << r.err;

  dir.write("cut.nii.gz", test::readText(dir.file("v.nii.gz")).substr(0, 100));
  scene["obstacles"][0]["file"] = "cut.nii.gz";
  std::ofstream(dir.file("cut.json")) << scene.dump();
  r = test::runCannula("plan " + dir.file("cut.json") + " --quiet");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(test::splitLines(r.err).size(), 1u) << r.err;
  EXPECT_NE(r.err.find("cut.json: obstacles[0].file: "), std::string::npos) << r.err;

  scene["obstacles"][0]["file"] = "v.nii.gz";
  scene["obstacles"][0].erase("labels");
  scene["planner"]["method"] = "sqp";
  std::ofstream(dir.file("good.json")) << scene.dump();
  r = test::runCannula("plan " + dir.file("good.json") + " --quiet -o " + dir.file("plan.json"));
  EXPECT_EQ(r.code, 0) << r.err;
  r = test::runCannula("export " + dir.file("plan.json") + " --scene " + dir.file("good.json") +
                       " -o " + dir.file("plan.stl"));
  EXPECT_EQ(r.code, 0) << r.err;
  // With the obstacles: the boundary's triangles too (binary STL, 50 bytes each).
  r = test::runCannula("export " + dir.file("plan.json") + " --scene " + dir.file("good.json") +
                       " --obstacles -o " + dir.file("all.stl"));
  EXPECT_EQ(r.code, 0) << r.err;
  const auto o = load(labelmapSpec(dir.file("v.nii.gz")));
  EXPECT_EQ(std::filesystem::file_size(dir.file("all.stl")) -
                std::filesystem::file_size(dir.file("plan.stl")),
            50 * o->boundaryMesh()->triangles.size());
}

}  // namespace
}  // namespace cannula::geometry
