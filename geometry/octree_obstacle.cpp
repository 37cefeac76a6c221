#include "cannula/geometry/octree_obstacle.h"

#include <octomap/OcTree.h>

#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <sstream>
#include <utility>
#include <vector>

#include "cannula/core/error.h"
#include "file_check.h"

namespace cannula::geometry {
namespace {

constexpr const char* kBinaryHeader = "# Octomap OcTree binary file";
constexpr const char* kFullHeader = "# Octomap OcTree file";
// OctoMap's fixed tree depth: the root is depth 0, the finest leaves depth 16.
constexpr unsigned kTreeDepth = 16;
// Resolutions whose map cube (res * 2^16) and cells stay normal floats.
constexpr double kMinResolution = 1e-20;
constexpr double kMaxResolution = 1e20;
// Largest relative spread of the transform's singular values still taken for
// a uniform scale (rotation matrices typed with a few decimals).
constexpr double kUniformScaleTolerance = 1e-6;
// Scales (transform times unit conversion) an octomap obstacle accepts: the
// scene loader's bounds on every length, 1e-9 to 1e9 scene units.
constexpr double kMinScale = 1e-9;
constexpr double kMaxScale = 1e9;

// Only a regular file (stat() first: a FIFO or /dev/zero would never end).
std::string readWholeFile(const ObstacleSpec& spec) {
  std::uint64_t size = 0;
  std::string why = detail::unreadableReason(spec.path(), size);
  if (why == "no such file") why = std::strerror(ENOENT);
  if (!why.empty())
    throwInputError(spec.scene_file, spec.key + ".file",
                    "cannot read \"" + spec.path() + "\": " + why);
  return detail::readRegularFile(spec.path());
}

struct Header {
  bool binary = false;
  std::string id;
  double resolution = 0.0;
  unsigned long long size = 0;
  std::size_t data_begin = 0;
};

// Parses the text header both formats share (first line, then "id", "size",
// "res" and "data" lines; '#' lines are comments), strictly: OctoMap's own
// reader prints to stderr and accepts a header without res or id.
Header parseHeader(const std::string& bytes, const std::string& file) {
  Header h;
  std::size_t end = bytes.find('\n');
  const std::string first = bytes.substr(0, end);
  if (first.compare(0, std::strlen(kBinaryHeader), kBinaryHeader) == 0) {
    h.binary = true;
  } else if (first.compare(0, std::strlen(kFullHeader), kFullHeader) != 0) {
    throwInputError(file, "line 1",
                    std::string("not an OctoMap file (expected the first line \"") + kBinaryHeader +
                        "\" of a .bt or \"" + kFullHeader + "\" of a .ot)");
  }
  bool has_id = false, has_res = false, has_size = false;
  for (int line = 2;; ++line) {
    if (end == std::string::npos)
      throwInputError(file, "line " + std::to_string(line),
                      "the header ends before its \"data\" line");
    const std::size_t begin = end + 1;
    end = bytes.find('\n', begin);
    std::string text =
        bytes.substr(begin, end == std::string::npos ? std::string::npos : end - begin);
    if (!text.empty() && text.back() == '\r') text.pop_back();
    std::istringstream words(text);
    std::string keyword;
    words >> keyword;
    const std::string where = "line " + std::to_string(line);
    if (keyword.empty() || keyword[0] == '#') continue;
    if (keyword == "data") {
      h.data_begin = end == std::string::npos ? bytes.size() : end + 1;
      break;
    }
    std::string value, extra;
    words >> value >> extra;
    if (value.empty() || !extra.empty())
      throwInputError(file, where, "expected \"" + keyword + " VALUE\"");
    if (keyword == "id") {
      h.id = value;
      has_id = true;
    } else if (keyword == "res") {
      char* stop = nullptr;
      h.resolution = std::strtod(value.c_str(), &stop);
      if (*stop != '\0' || !std::isfinite(h.resolution) || h.resolution <= 0.0)
        throwInputError(file, where, "res must be a positive number, got \"" + value + "\"");
      // OctoMap keeps coordinates in float: the map's cube (res * 2^16) and
      // its finest cells must stay finite and non-zero there.
      if (!(h.resolution >= kMinResolution && h.resolution <= kMaxResolution))
        throwInputError(
            file, where,
            "res " + value + " is outside what OctoMap's float coordinates hold (1e-20 to 1e20)");
      has_res = true;
    } else if (keyword == "size") {
      char* stop = nullptr;
      errno = 0;
      h.size = std::strtoull(value.c_str(), &stop, 10);
      if (*stop != '\0' || value[0] == '-' || errno == ERANGE)
        throwInputError(file, where, "size must be a node count, got \"" + value + "\"");
      has_size = true;
    } else {
      throwInputError(file, where, "unknown header keyword \"" + keyword + "\"");
    }
  }
  if (!has_id) throwInputError(file, "header", "no \"id\" line");
  if (!has_res) throwInputError(file, "header", "no \"res\" line");
  if (!has_size) throwInputError(file, "header", "no \"size\" line");
  if (h.id != "OcTree")
    throwInputError(file, "header",
                    "the map is an octomap " + h.id + ", expected an OcTree (occupancy only)");
  return h;
}

// Walks the node data exactly as OctoMap will read it, so that a truncated or
// corrupt file is reported here instead of sending OctoMap's unchecked reader
// past the end of the data or below the finest level.
class DataChecker {
 public:
  DataChecker(const std::string& bytes, std::size_t begin, const std::string& file)
      : bytes_(bytes), pos_(begin), file_(file) {}

  // .bt: per inner node two bytes, two bits per child (01 occupied leaf,
  // 10 free leaf, 11 inner node, 00 unknown), then the inner children's data.
  void binaryNode(unsigned depth) {
    const std::size_t at = pos_;
    const unsigned bits = byte() | (byte() << 8);
    std::array<bool, 8> inner{};
    int children = 0;
    for (int i = 0; i < 8; ++i) {
      const unsigned code = (bits >> (2 * i)) & 3u;
      if (code == 0) continue;
      ++children;
      ++nodes_;
      if (code == 3) {
        if (depth + 1 >= kTreeDepth) fail(at, "an inner node below the finest level");
        inner[i] = true;
      }
    }
    if (depth > 0 && children == 0) fail(at, "an inner node without children");
    for (int i = 0; i < 8; ++i)
      if (inner[i]) binaryNode(depth + 1);
  }

  // .ot: per node a float log-odds value and a child bit mask, then the
  // children's data depth first.
  void fullNode(unsigned depth) {
    const std::size_t at = pos_;
    float log_odds;
    char raw[sizeof(float)];
    for (char& c : raw) c = static_cast<char>(byte());
    std::memcpy(&log_odds, raw, sizeof(float));
    if (!std::isfinite(log_odds)) fail(at, "a node value that is not a finite number");
    const unsigned mask = byte();
    ++nodes_;
    if (mask != 0 && depth >= kTreeDepth) fail(at, "a node below the finest level");
    for (int i = 0; i < 8; ++i)
      if (mask & (1u << i)) fullNode(depth + 1);
  }

  void finish(unsigned long long expected_nodes) {
    if (nodes_ != expected_nodes)
      throwInputError(file_, "header",
                      "size says " + std::to_string(expected_nodes) + " nodes, the data holds " +
                          std::to_string(nodes_));
    for (std::size_t i = pos_; i < bytes_.size(); ++i)
      if (!std::isspace(static_cast<unsigned char>(bytes_[i])))
        fail(pos_, std::to_string(bytes_.size() - pos_) + " bytes after the tree data");
  }

  void countRoot() { ++nodes_; }

 private:
  unsigned byte() {
    if (pos_ >= bytes_.size()) fail(pos_, "the tree data is truncated");
    return static_cast<unsigned char>(bytes_[pos_++]);
  }
  [[noreturn]] void fail(std::size_t at, const std::string& what) const {
    throwInputError(file_, "byte " + std::to_string(at), "corrupt octree data: " + what);
  }

  const std::string& bytes_;
  std::size_t pos_;
  const std::string& file_;
  unsigned long long nodes_ = 0;
};

std::shared_ptr<const octomap::OcTree> readTree(const ObstacleSpec& spec) {
  const std::string bytes = readWholeFile(spec);
  const Header header = parseHeader(bytes, spec.path());
  if (header.size > 0) {
    DataChecker check(bytes, header.data_begin, spec.path());
    if (header.binary) {
      check.countRoot();
      check.binaryNode(0);
    } else {
      check.fullNode(0);
    }
    check.finish(header.size);
  }
  // The node data goes to OctoMap's data readers directly: its file readers
  // (readBinary, AbstractOcTree::read) print progress lines to stderr, which
  // would break the command line's one-line errors. The header is parsed
  // and the id checked above, as those readers would.
  auto tree = std::make_shared<octomap::OcTree>(header.resolution);
  if (header.size > 0) {
    std::istringstream data(bytes.substr(header.data_begin), std::ios::binary);
    if (header.binary)
      tree->readBinaryData(data);
    else
      tree->readData(data);
  }
  if (tree->size() != header.size)
    throwInputError(spec.path(), "",
                    "OctoMap read " + std::to_string(tree->size()) + " nodes, the header says " +
                        std::to_string(header.size));
  // Inner nodes must hold their children's maximum: the search prunes on them.
  // Merging identical siblings (a map saved unpruned) shortens the searches
  // and changes no cell.
  tree->updateInnerOccupancy();
  tree->prune();
  return tree;
}

// Squared distance from p to the cube: the searches compare squares and take
// one square root at the end.
double boxDistanceSq(const Eigen::Vector3d& p, const Eigen::Vector3d& center, double half) {
  return ((p - center).cwiseAbs() - Eigen::Vector3d::Constant(half)).cwiseMax(0.0).squaredNorm();
}

Eigen::Vector3d boxClamp(const Eigen::Vector3d& p, const Eigen::Vector3d& center, double half) {
  return center + (p - center).cwiseMax(-half).cwiseMin(half);
}

// Insertion sort of the (at most 8) children by distance.
void sortByDistance(std::array<std::pair<double, unsigned>, 8>& order, int n) {
  for (int i = 1; i < n; ++i)
    for (int j = i; j > 0 && order[j].first < order[j - 1].first; --j)
      std::swap(order[j], order[j - 1]);
}

Eigen::Vector3d childCenter(const Eigen::Vector3d& center, double half, unsigned i) {
  const double q = half / 2;
  return center + Eigen::Vector3d((i & 1) ? q : -q, (i & 2) ? q : -q, (i & 4) ? q : -q);
}

}  // namespace

struct OctreeObstacle::Impl {
  std::shared_ptr<const octomap::OcTree> tree;
  float occupied_log_odds = 0.0f;
  // p_W = A_WM p_M + t_WM; distances scale by `scale` (A's smallest singular value).
  Eigen::Matrix3d A_WM;
  Eigen::Matrix3d A_MW;
  Eigen::Vector3d t_WM;
  double scale = 1.0;
  Aabb bounds_W;
  std::size_t occupied_leaves = 0;

  struct MapAnswer {
    double distance;          // signed, map units
    Eigen::Vector3d nearest;  // map frame
  };

  bool occupied(const octomap::OcTreeNode* node) const {
    // The same test as FCL's octree (>=; octomap's own isNodeOccupied uses >).
    return node->getLogOdds() >= occupied_log_odds;
  }

  bool insideOccupied(const Eigen::Vector3d& p_M) const {
    octomap::OcTreeKey key;
    if (!tree->coordToKeyChecked(p_M.x(), p_M.y(), p_M.z(), key)) return false;
    const octomap::OcTreeNode* node = tree->search(key);
    return node != nullptr && occupied(node);
  }

  // Depth-first branch and bound over the octree, children nearest first
  // (a cube's distance bounds everything in it from below). Measured against
  // FCL 0.7's octree distance (same answers, see test_octree.cpp) it is 16 to
  // 26 times faster, since FCL visits children in index order and builds a
  // box and transforms per leaf; a best-first queue was slower still.
  struct Best {
    Eigen::Vector3d p;
    double distance_sq;  // squared distance to `point`
    Eigen::Vector3d point;
    bool found = false;  // some cube offered below the initial distance_sq
    void offer(const Eigen::Vector3d& center, double half, double d_sq) {
      if (d_sq < distance_sq) {
        found = true;
        distance_sq = d_sq;
        point = boxClamp(p, center, half);
      }
    }
  };

  // Nearest occupied leaf cube below `node` (its cube: center, half).
  void dfsOccupied(const octomap::OcTreeNode* node, const Eigen::Vector3d& center, double half,
                   Best& best) const {
    std::array<std::pair<double, unsigned>, 8> order;
    int n = 0;
    for (unsigned i = 0; i < 8; ++i) {
      if (!tree->nodeChildExists(node, i) || !occupied(tree->getNodeChild(node, i))) continue;
      const double d = boxDistanceSq(best.p, childCenter(center, half, i), half / 2);
      if (d < best.distance_sq) order[n++] = {d, i};
    }
    sortByDistance(order, n);
    for (int k = 0; k < n; ++k) {
      const auto [d, i] = order[k];
      if (d >= best.distance_sq) break;
      const octomap::OcTreeNode* child = tree->getNodeChild(node, i);
      const Eigen::Vector3d c = childCenter(center, half, i);
      if (tree->nodeHasChildren(child))
        dfsOccupied(child, c, half / 2, best);
      else
        best.offer(c, half / 2, d);
    }
  }

  // Nearest free or unknown cube below `node`.
  void dfsFree(const octomap::OcTreeNode* node, const Eigen::Vector3d& center, double half,
               Best& best) const {
    std::array<std::pair<double, unsigned>, 8> order;
    int n = 0;
    for (unsigned i = 0; i < 8; ++i) {
      const double d = boxDistanceSq(best.p, childCenter(center, half, i), half / 2);
      if (d < best.distance_sq) order[n++] = {d, i};
    }
    sortByDistance(order, n);
    for (int k = 0; k < n; ++k) {
      const auto [d, i] = order[k];
      if (d >= best.distance_sq) break;
      const Eigen::Vector3d c = childCenter(center, half, i);
      if (!tree->nodeChildExists(node, i)) {
        best.offer(c, half / 2, d);  // unknown counts as free
        continue;
      }
      const octomap::OcTreeNode* child = tree->getNodeChild(node, i);
      if (tree->nodeHasChildren(child))
        dfsFree(child, c, half / 2, best);
      else if (!occupied(child))
        best.offer(c, half / 2, d);
    }
  }

  // Cubes at a squared distance >= max_sq are pruned: nothing found leaves
  // the answer at sqrt(max_sq) with `nearest` p itself.
  MapAnswer nearestOccupied(const Eigen::Vector3d& p,
                            double max_sq = std::numeric_limits<double>::infinity(),
                            bool* found = nullptr) const {
    const double root_half = tree->getNodeSize(0) / 2;
    Best best{p, max_sq, p};
    if (tree->nodeHasChildren(tree->getRoot()))
      dfsOccupied(tree->getRoot(), Eigen::Vector3d::Zero(), root_half, best);
    else  // the whole cube one occupied leaf (an empty map is rejected when loading)
      best.offer(Eigen::Vector3d::Zero(), root_half,
                 boxDistanceSq(p, Eigen::Vector3d::Zero(), root_half));
    if (found != nullptr) *found = best.found;
    return {std::sqrt(best.distance_sq), best.point};
  }

  MapAnswer nearestFree(const Eigen::Vector3d& p) const {
    const double root_half = tree->getNodeSize(0) / 2;
    int axis = 0;
    const double extent = p.cwiseAbs().maxCoeff(&axis);
    const double to_exit = std::max(root_half - extent, 0.0);
    Best best{p, to_exit * to_exit, p};
    best.point[axis] = std::copysign(root_half, p[axis]);
    if (tree->nodeHasChildren(tree->getRoot()))
      dfsFree(tree->getRoot(), Eigen::Vector3d::Zero(), root_half, best);
    return {-std::sqrt(best.distance_sq), best.point};
  }

  // bound_M: the request's upper bound in map units. Inside, the answer is
  // negative and always exact; outside, cubes beyond the bound are pruned
  // (a margin over the square's rounding keeps a cube at distance <= bound).
  MapAnswer query(const Eigen::Vector3d& p_M, bool* cut = nullptr,
                  double bound_M = std::numeric_limits<double>::infinity()) const {
    if (insideOccupied(p_M)) return nearestFree(p_M);
    if (!(bound_M >= 0.0 && bound_M < std::numeric_limits<double>::infinity()))
      return nearestOccupied(p_M);
    const double max_sq = bound_M * bound_M * (1.0 + 1e-9);
    bool found = false;
    const MapAnswer answer = nearestOccupied(p_M, max_sq, &found);
    if (cut != nullptr) *cut = !found;
    return answer;
  }
};

OctreeObstacle::OctreeObstacle(const ObstacleSpec& spec) {
  auto impl = std::make_unique<Impl>();
  const std::string transform_key = spec.key + ".transform";
  const FileSource& file = detail::fileOf(spec);
  const Eigen::Matrix3d A = file.transform.topLeftCorner<3, 3>() * file.scale;
  const Eigen::Vector3d t = file.transform.topRightCorner<3, 1>();
  if (!A.allFinite() || !t.allFinite())
    throwInputError(spec.scene_file, transform_key,
                    "the transform times the unit conversion is not a finite matrix");
  const Eigen::Vector3d singular = Eigen::JacobiSVD<Eigen::Matrix3d>(A).singularValues();
  if (!(singular.minCoeff() > 0.0) ||
      singular.maxCoeff() > singular.minCoeff() * (1.0 + kUniformScaleTolerance)) {
    std::ostringstream what;
    what << "an octomap obstacle takes only a rotation, translation and uniform scale (the linear "
            "part's singular values are "
         << singular.transpose() << "): non-uniform scale or shear would distort voxel distances";
    throwInputError(spec.scene_file, transform_key, what.str());
  }
  // Every query maps its point into the map's frame by the inverse and
  // scales distances back: beyond these scales the inverse (cofactors of
  // order scale^2 over a determinant of order scale^3) or the distances
  // overflow or underflow, and every answer would be NaN or infinite.
  if (!(singular.minCoeff() >= kMinScale && singular.maxCoeff() <= kMaxScale)) {
    std::ostringstream what;
    what << "the transform scales the map by " << singular.maxCoeff()
         << " (with the unit conversion); an octomap obstacle takes a scale between " << kMinScale
         << " and " << kMaxScale;
    throwInputError(spec.scene_file, transform_key, what.str());
  }
  impl->A_WM = A;
  impl->A_MW = A.inverse();
  impl->t_WM = t;
  if (!impl->A_MW.allFinite())
    throwInputError(spec.scene_file, transform_key,
                    "the transform cannot be inverted in floating point");
  // The smallest singular value keeps the distance 1-Lipschitz when the
  // matrix is a similarity only up to rounding.
  impl->scale = singular.minCoeff();

  impl->tree = readTree(spec);
  impl->occupied_log_odds = impl->tree->getOccupancyThresLog();

  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  const octomap::OcTree& tree = *impl->tree;
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    if (!impl->occupied(&*it)) continue;
    ++impl->occupied_leaves;
    const unsigned depth = it.getDepth();
    const octomap::OcTreeKey key = it.getKey();
    const Eigen::Vector3d c(tree.keyToCoord(key[0], depth), tree.keyToCoord(key[1], depth),
                            tree.keyToCoord(key[2], depth));
    const double half = tree.getNodeSize(depth) / 2;
    lo = lo.cwiseMin(c - Eigen::Vector3d::Constant(half));
    hi = hi.cwiseMax(c + Eigen::Vector3d::Constant(half));
  }
  if (impl->occupied_leaves == 0) throwInputError(spec.path(), "", "the map has no occupied cell");
  impl->bounds_W.min = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  impl->bounds_W.max = -impl->bounds_W.min;
  for (int corner = 0; corner < 8; ++corner) {
    const Eigen::Vector3d p_M((corner & 1) ? hi.x() : lo.x(), (corner & 2) ? hi.y() : lo.y(),
                              (corner & 4) ? hi.z() : lo.z());
    const Eigen::Vector3d p_W = impl->A_WM * p_M + impl->t_WM;
    impl->bounds_W.min = impl->bounds_W.min.cwiseMin(p_W);
    impl->bounds_W.max = impl->bounds_W.max.cwiseMax(p_W);
  }
  if (!impl->bounds_W.min.allFinite() || !impl->bounds_W.max.allFinite())
    throwInputError(spec.scene_file, transform_key,
                    "the transformed map reaches coordinates that are not finite numbers");

  impl_ = std::move(impl);
}

OctreeObstacle::~OctreeObstacle() = default;

double OctreeObstacle::signedDistance(const Eigen::Vector3d& p_W) const {
  const Eigen::Vector3d p_M = impl_->A_MW * (p_W - impl_->t_WM);
  return impl_->scale * impl_->query(p_M).distance;
}

DistanceResult OctreeObstacle::distance(const Eigen::Vector3d& p_W) const {
  return distance(p_W, DistanceRequest::full());
}

DistanceResult OctreeObstacle::distance(const Eigen::Vector3d& p_W,
                                        const DistanceRequest& request) const {
  const Eigen::Vector3d p_M = impl_->A_MW * (p_W - impl_->t_WM);
  bool cut = false;
  // Map distances are scene ones over `scale`; the bound is only ever
  // rounded up, so no answer below it is lost.
  const double bound_M = request.upper_bound / impl_->scale * (1.0 + 1e-12);
  const Impl::MapAnswer answer = impl_->query(p_M, &cut, bound_M);
  DistanceResult result;
  result.distance = impl_->scale * answer.distance;
  if (cut) {
    // Every occupied cube is beyond the bound, which is so a lower bound.
    result.distance = request.upper_bound;
    return result;
  }
  result.nearest_W = impl_->A_WM * answer.nearest + impl_->t_WM;
  result.has_nearest = true;
  result.has_gradient = true;
  const Eigen::Vector3d offset_M = p_M - answer.nearest;
  const double norm = offset_M.norm();
  if (norm > 0.0) {
    // d_W(p) = scale * d_M(A_MW (p - t)), so grad_W = scale * A_MW^T grad_M.
    const Eigen::Vector3d gradient_M = (answer.distance > 0 ? 1.0 : -1.0) * offset_M / norm;
    result.gradient_W = impl_->scale * impl_->A_MW.transpose() * gradient_M;
  }
  return result;
}

Aabb OctreeObstacle::bounds() const { return impl_->bounds_W; }

bool OctreeObstacle::alignedWithScene() const {
  const Eigen::Matrix3d& A = impl_->A_WM;
  const double s = A(0, 0);
  return s > 0.0 && A(1, 1) == s && A(2, 2) == s && A(0, 1) == 0.0 && A(0, 2) == 0.0 &&
         A(1, 0) == 0.0 && A(1, 2) == 0.0 && A(2, 0) == 0.0 && A(2, 1) == 0.0;
}

std::optional<OctreeObstacle::Lattice> OctreeObstacle::alignedLattice() const {
  if (!alignedWithScene()) return std::nullopt;
  const double s = impl_->A_WM(0, 0);
  const octomap::OcTree& tree = *impl_->tree;
  const double res = tree.getResolution();
  Lattice lattice;
  lattice.origin_W = impl_->t_WM;
  lattice.cell = s * res;
  lattice.boxes.reserve(impl_->occupied_leaves);
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    if (!impl_->occupied(&*it)) continue;
    const unsigned depth = it.getDepth();
    const octomap::OcTreeKey key = it.getKey();
    const double half = tree.getNodeSize(depth) / 2;
    // Leaf corners are multiples of the resolution (the map cube is centred
    // on 0): rounding recovers the integers exactly.
    const auto size = std::int64_t{1} << (kTreeDepth - depth);
    std::array<std::int64_t, 6> box{};
    for (int a = 0; a < 3; ++a) {
      const double lo = tree.keyToCoord(key[static_cast<unsigned>(a)], depth) - half;
      box[static_cast<std::size_t>(a)] = std::llround(lo / res);
      box[static_cast<std::size_t>(a) + 3] = box[static_cast<std::size_t>(a)] + size;
    }
    lattice.boxes.push_back(box);
  }
  return lattice;
}

double OctreeObstacle::resolution() const { return impl_->scale * impl_->tree->getResolution(); }

std::size_t OctreeObstacle::occupiedLeafCount() const { return impl_->occupied_leaves; }

}  // namespace cannula::geometry
