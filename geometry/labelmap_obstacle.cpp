#include "cannula/geometry/labelmap_obstacle.h"

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <utility>

#include "cannula/core/error.h"
#include "triangle_bvh.h"

namespace cannula::geometry {

using Vec3 = Eigen::Vector3d;

struct LabelmapObstacle::Impl {
  // The selected voxels' occupancy on their index box grown by one voxel on
  // every side (so every neighbour of a selected voxel is in the grid):
  // local index L is the volume's index L + lo - 1, x fastest.
  std::array<int, 3> lo{};
  std::array<int, 3> n{};
  std::vector<std::uint8_t> occupied;
  std::size_t voxels = 0;
  Eigen::Matrix4d index_to_world = Eigen::Matrix4d::Identity();
  Eigen::Matrix4d world_to_index = Eigen::Matrix4d::Identity();
  std::vector<Vec3> vertices;
  std::vector<std::array<int, 3>> triangles;
  detail::TriangleBvh bvh;
  Aabb box;

  std::size_t at(int x, int y, int z) const {
    return (static_cast<std::size_t>(z) * n[1] + y) * n[0] + x;
  }

  // Whether p_W lies in a selected voxel: the voxel of its continuous index
  // (rounded to the nearest centre). On a face either voxel may be taken;
  // the distance there is 0 both ways.
  bool inside(const Vec3& p_W) const {
    const Vec3 x = (world_to_index * p_W.homogeneous()).head<3>();
    std::array<int, 3> local{};
    for (int a = 0; a < 3; ++a) {
      const double l = std::floor(x[a] + 0.5) - (lo[a] - 1);
      if (!(l >= 0.0 && l < n[a])) return false;  // NaN too
      local[a] = static_cast<int>(l);
    }
    return occupied[at(local[0], local[1], local[2])] != 0;
  }

  void addFaces();
};

// The faces between a selected and an unselected voxel, per axis a and
// plane between local layers c - 1 and c, merged greedily into rectangles
// of equal orientation (the union of the faces is unchanged, so every
// distance to it is too). Corners in continuous index, mapped to the scene.
void LabelmapObstacle::Impl::addFaces() {
  const bool flip = index_to_world.topLeftCorner<3, 3>().determinant() < 0.0;
  for (int a = 0; a < 3; ++a) {
    const int u = (a + 1) % 3, v = (a + 2) % 3;
    const int nu = n[u], nv = n[v];
    std::vector<std::int8_t> mask(static_cast<std::size_t>(nu) * nv);
    for (int c = 1; c < n[a]; ++c) {
      bool any = false;
      for (int iv = 0; iv < nv; ++iv)
        for (int iu = 0; iu < nu; ++iu) {
          std::array<int, 3> L{};
          L[a] = c - 1;
          L[u] = iu;
          L[v] = iv;
          const bool before = occupied[at(L[0], L[1], L[2])] != 0;
          L[a] = c;
          const bool after = occupied[at(L[0], L[1], L[2])] != 0;
          const std::int8_t m = before == after ? 0 : before ? 1 : -1;
          mask[static_cast<std::size_t>(iv) * nu + iu] = m;
          any = any || m != 0;
        }
      if (!any) continue;
      for (int iv = 0; iv < nv; ++iv)
        for (int iu = 0; iu < nu;) {
          const std::int8_t m = mask[static_cast<std::size_t>(iv) * nu + iu];
          if (m == 0) {
            ++iu;
            continue;
          }
          int w = 1;
          while (iu + w < nu && mask[static_cast<std::size_t>(iv) * nu + iu + w] == m) ++w;
          int h = 1;
          for (; iv + h < nv; ++h) {
            const std::int8_t* row = &mask[static_cast<std::size_t>(iv + h) * nu + iu];
            if (!std::all_of(row, row + w, [m](std::int8_t x) { return x == m; })) break;
          }
          for (int dv = 0; dv < h; ++dv)
            std::fill_n(&mask[static_cast<std::size_t>(iv + dv) * nu + iu], w, std::int8_t{0});
          // Corners counter-clockwise about +a (e_u x e_v = e_a) for a face
          // whose selected voxel is before the plane (outward +a).
          const double cu[4] = {iu - 0.5, iu + w - 0.5, iu + w - 0.5, iu - 0.5};
          const double cv[4] = {iv - 0.5, iv - 0.5, iv + h - 0.5, iv + h - 0.5};
          const int first = static_cast<int>(vertices.size());
          for (int k = 0; k < 4; ++k) {
            Vec3 x;
            x[a] = c - 0.5 + lo[a] - 1;
            x[u] = cu[k] + lo[u] - 1;
            x[v] = cv[k] + lo[v] - 1;
            vertices.push_back((index_to_world * x.homogeneous()).head<3>());
          }
          if ((m < 0) != flip) {
            triangles.push_back({first, first + 2, first + 1});
            triangles.push_back({first, first + 3, first + 2});
          } else {
            triangles.push_back({first, first + 1, first + 2});
            triangles.push_back({first, first + 2, first + 3});
          }
          iu += w;
        }
    }
  }
}

LabelmapObstacle::LabelmapObstacle(const LabelVolume& volume, const ObstacleSpec& spec) {
  const FileSource* file = spec.file();
  const std::string labels_key = spec.key + ".labels";
  auto fail = [&](const std::string& key, const std::string& what) {
    if (spec.scene_file.empty()) throwInputError(spec.path(), key, what);
    throwInputError(spec.scene_file, key, spec.path() + ": " + what);
  };
  if (file == nullptr) fail(spec.key, "a labelmap obstacle needs a file");
  if (volume.labels.size() != volume.voxelCount())
    fail(spec.key + ".file", "the label volume's size does not match its labels");
  auto impl = std::make_unique<Impl>();

  // The selection, and which listed labels occur.
  std::vector<std::int32_t> listed = file->labels;
  std::sort(listed.begin(), listed.end());
  listed.erase(std::unique(listed.begin(), listed.end()), listed.end());
  std::vector<char> seen(listed.size(), 0);
  auto isSelected = [&](std::int32_t label) -> bool {
    if (listed.empty()) return label != 0;
    const auto it = std::lower_bound(listed.begin(), listed.end(), label);
    if (it == listed.end() || *it != label) return false;
    seen[static_cast<std::size_t>(it - listed.begin())] = 1;
    return true;
  };
  const std::array<int, 3>& size = volume.size;
  std::array<int, 3> lo{size[0], size[1], size[2]}, hi{-1, -1, -1};
  std::vector<std::uint8_t> chosen(volume.voxelCount());
  std::size_t i = 0;
  for (int z = 0; z < size[2]; ++z)
    for (int y = 0; y < size[1]; ++y)
      for (int x = 0; x < size[0]; ++x, ++i) {
        if (!isSelected(volume.labels[i])) continue;
        chosen[i] = 1;
        ++impl->voxels;
        lo = {std::min(lo[0], x), std::min(lo[1], y), std::min(lo[2], z)};
        hi = {std::max(hi[0], x), std::max(hi[1], y), std::max(hi[2], z)};
      }
  for (std::size_t k = 0; k < listed.size(); ++k)
    if (!seen[k]) fail(labels_key, "no voxel has label " + std::to_string(listed[k]));
  if (impl->voxels == 0) fail(labels_key, "no voxel has a non-zero label");

  impl->lo = lo;
  for (int a = 0; a < 3; ++a) impl->n[a] = hi[a] - lo[a] + 3;
  impl->occupied.assign(static_cast<std::size_t>(impl->n[0]) * impl->n[1] * impl->n[2], 0);
  for (int z = lo[2]; z <= hi[2]; ++z)
    for (int y = lo[1]; y <= hi[1]; ++y)
      for (int x = lo[0]; x <= hi[0]; ++x)
        impl->occupied[impl->at(x - lo[0] + 1, y - lo[1] + 1, z - lo[2] + 1)] =
            chosen[(static_cast<std::size_t>(z) * size[1] + y) * size[0] + x];
  chosen = {};

  // Continuous index -> LPS -> (RAS) -> scene.
  Eigen::Matrix4d index_to_lps = Eigen::Matrix4d::Identity();
  index_to_lps.topLeftCorner<3, 3>() = volume.direction * volume.spacing.asDiagonal();
  index_to_lps.topRightCorner<3, 1>() = volume.origin;
  Eigen::Matrix4d space = Eigen::Matrix4d::Identity();
  const double f = file->ras ? -1.0 : 1.0;
  space.diagonal() << f * file->scale, f * file->scale, file->scale, 1.0;
  impl->index_to_world = file->transform * space * index_to_lps;
  const double det = impl->index_to_world.topLeftCorner<3, 3>().determinant();
  if (!(std::isfinite(det) && det != 0.0 && impl->index_to_world.allFinite()))
    fail(spec.key + ".transform", "the voxels' placement in the scene is singular or not finite");
  impl->world_to_index = impl->index_to_world.inverse();

  impl->addFaces();
  impl->bvh = detail::TriangleBvh(impl->vertices, impl->triangles);
  impl->box.min = Vec3::Constant(INFINITY);
  impl->box.max = Vec3::Constant(-INFINITY);
  for (const Vec3& p : impl->vertices) {
    impl->box.min = impl->box.min.cwiseMin(p);
    impl->box.max = impl->box.max.cwiseMax(p);
  }
  impl_ = std::move(impl);
}

LabelmapObstacle::~LabelmapObstacle() = default;

double LabelmapObstacle::signedDistance(const Eigen::Vector3d& p_W) const {
  return distance(p_W, DistanceRequest{}).distance;
}

DistanceResult LabelmapObstacle::distance(const Eigen::Vector3d& p_W) const {
  return distance(p_W, DistanceRequest::full());
}

DistanceResult LabelmapObstacle::distance(const Eigen::Vector3d& p_W,
                                          const DistanceRequest& request) const {
  DistanceResult result;
  if (!p_W.allFinite()) {
    result.distance = std::numeric_limits<double>::quiet_NaN();
    return result;
  }
  const Impl& m = *impl_;
  const bool inside = m.inside(p_W);
  const double sign = inside ? -1.0 : 1.0;
  detail::TriangleBvh::Nearest hit;
  if (!inside && request.upper_bound > 0.0 && request.upper_bound < INFINITY) {
    // Some margin over the square's rounding: a face within the bound is
    // always found.
    hit = m.bvh.nearest(p_W, request.upper_bound * request.upper_bound * (1.0 + 1e-9));
    if (hit.triangle < 0) {
      result.distance = request.upper_bound;
      return result;
    }
  } else {
    hit = m.bvh.nearest(p_W);
  }
  if (hit.triangle < 0) {
    // Squares overflow (p far away, outside the box): the box's distance is
    // a lower bound within its diagonal.
    const Vec3 q = p_W.cwiseMax(m.box.min).cwiseMin(m.box.max);
    result.distance = (p_W - q).stableNorm();
    return result;
  }
  const double d = std::sqrt(hit.distance2);
  result.distance = sign * d;
  result.primitive_id = hit.triangle;
  if (!(request.nearest_point || request.gradient)) return result;
  result.nearest_W = hit.point.point;
  result.has_nearest = true;
  result.has_gradient = true;
  if (d > 0.0) result.gradient_W = sign * (p_W - hit.point.point) / d;
  return result;
}

Aabb LabelmapObstacle::bounds() const { return impl_->box; }

std::optional<TriangleMesh> LabelmapObstacle::boundaryMesh() const {
  TriangleMesh mesh;
  mesh.vertices = impl_->vertices;
  mesh.triangles = impl_->triangles;
  return mesh;
}

bool LabelmapObstacle::contains(const Eigen::Vector3d& p_W) const { return impl_->inside(p_W); }

std::size_t LabelmapObstacle::voxelCount() const { return impl_->voxels; }

bool LabelmapObstacle::selected(const std::array<int, 3>& index) const {
  const Impl& m = *impl_;
  std::array<int, 3> local{};
  for (int a = 0; a < 3; ++a) {
    local[a] = index[a] - m.lo[a] + 1;
    if (local[a] < 0 || local[a] >= m.n[a]) return false;
  }
  return m.occupied[m.at(local[0], local[1], local[2])] != 0;
}

const Eigen::Matrix4d& LabelmapObstacle::indexToWorld() const { return impl_->index_to_world; }

namespace {

// The cell c and signed permutation P with linear part == c * P exactly
// (P(row, col) in {-1, 0, 1}), or c = 0.
double cubicCell(const Eigen::Matrix3d& L, Eigen::Matrix3i& P) {
  double c = 0.0;
  P.setZero();
  for (int col = 0; col < 3; ++col) {
    int nonzero = 0;
    for (int row = 0; row < 3; ++row) {
      const double x = L(row, col);
      if (x == 0.0) continue;
      ++nonzero;
      if (c == 0.0) c = std::abs(x);
      if (std::abs(x) != c) return 0.0;
      P(row, col) = x > 0 ? 1 : -1;
    }
    if (nonzero != 1) return 0.0;
  }
  for (int row = 0; row < 3; ++row)
    if (P.row(row).cwiseAbs().sum() != 1) return 0.0;
  return c;
}

}  // namespace

bool LabelmapObstacle::alignedWithScene() const {
  Eigen::Matrix3i P;
  return cubicCell(impl_->index_to_world.topLeftCorner<3, 3>(), P) > 0.0;
}

std::optional<OctreeObstacle::Lattice> LabelmapObstacle::alignedLattice() const {
  const Impl& m = *impl_;
  Eigen::Matrix3i P;
  const double c = cubicCell(m.index_to_world.topLeftCorner<3, 3>(), P);
  if (!(c > 0.0)) return std::nullopt;
  // Index corner k (half-integers) lies at origin_W + c * P * (k + 1/2),
  // origin_W the corner of index (-1/2, -1/2, -1/2): lattice point P (k + 1/2).
  OctreeObstacle::Lattice lattice;
  lattice.cell = c;
  lattice.origin_W = (m.index_to_world * Eigen::Vector4d(-0.5, -0.5, -0.5, 1.0)).head<3>();
  for (int z = 1; z + 1 < m.n[2]; ++z)
    for (int y = 1; y + 1 < m.n[1]; ++y)
      for (int x = 1; x + 1 < m.n[0];) {
        if (!m.occupied[m.at(x, y, z)]) {
          ++x;
          continue;
        }
        int end = x;
        while (end + 1 < m.n[0] && m.occupied[m.at(end, y, z)]) ++end;
        // Volume indices of the run [x, end) and its corners (+ 1/2).
        const Eigen::Vector3i lo(x + m.lo[0] - 1, y + m.lo[1] - 1, z + m.lo[2] - 1);
        const Eigen::Vector3i hi(end + m.lo[0] - 1, y + m.lo[1], z + m.lo[2]);
        const Eigen::Vector3i a = P * lo, b = P * hi;
        std::array<std::int64_t, 6> box{};
        for (int k = 0; k < 3; ++k) {
          box[static_cast<std::size_t>(k)] = std::min(a[k], b[k]);
          box[static_cast<std::size_t>(k) + 3] = std::max(a[k], b[k]);
        }
        lattice.boxes.push_back(box);
        x = end;
      }
  return lattice;
}

}  // namespace cannula::geometry
