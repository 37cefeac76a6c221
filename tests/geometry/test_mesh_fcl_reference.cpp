// MeshObstacle's distances against FCL's (an independent implementation):
// the mesh obstacle answers from its own triangle tree (shared with the
// winding number), and FCL's BVH distance to a zero-radius sphere is the
// reference for its magnitude, on a closed mesh and on a lumpy, non-convex
// one, inside, near the surface and far from it.
#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/geometry/shape/sphere.h>
#include <fcl/narrowphase/distance.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "cannula/geometry/mesh_obstacle.h"
#include "geometry/mesh_test_util.h"

namespace cannula::geometry {
namespace {

using Vec3 = Eigen::Vector3d;

class FclReference {
 public:
  explicit FclReference(const TriangleMesh& m)
      : model_(std::make_shared<fcl::BVHModel<fcl::OBBRSSd>>()) {
    std::vector<fcl::Triangle> tris;
    for (const auto& t : m.triangles) tris.emplace_back(t[0], t[1], t[2]);
    model_->beginModel(static_cast<int>(tris.size()), static_cast<int>(m.vertices.size()));
    model_->addSubModel(m.vertices, tris);
    model_->endModel();
  }
  double distance(const Vec3& p) const {
    fcl::DistanceRequestd request;
    request.rel_err = 0.0;
    request.abs_err = 0.0;
    fcl::DistanceResultd result;  // fresh per query: FCL only ever lowers it
    fcl::Transform3d X_WP = fcl::Transform3d::Identity();
    X_WP.translation() = p;
    fcl::distance(model_.get(), fcl::Transform3d::Identity(), &point_, X_WP, request, result);
    return result.min_distance;
  }

 private:
  std::shared_ptr<fcl::BVHModel<fcl::OBBRSSd>> model_;
  fcl::Sphered point_{0.0};
};

// An icosphere pushed in and out (a non-convex closed surface).
TriangleMesh lumpy(int levels) {
  TriangleMesh m = test::icosphere(levels, 10.0);
  for (Vec3& v : m.vertices) v *= 1.0 + 0.25 * std::sin(3 * v.x() / 10) * std::cos(2 * v.y() / 10);
  return m;
}

void expectAgreement(const TriangleMesh& m, double spread) {
  const MeshObstacle mesh(m);
  ASSERT_TRUE(mesh.closed());
  const FclReference fcl(m);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-spread, spread);
  int inside = 0;
  for (int k = 0; k < 2000; ++k) {
    // Half the points within a tenth of the spread of a vertex: near the surface.
    Vec3 p(u(rng), u(rng), u(rng));
    if (k % 2) p = m.vertices[static_cast<std::size_t>(k) % m.vertices.size()] + 0.1 * p;
    const double ours = mesh.signedDistance(p), theirs = fcl.distance(p);
    // FCL sees a triangle soup, not a solid: its distance is unsigned.
    inside += ours < 0;
    EXPECT_NEAR(std::abs(ours), theirs, 1e-9 * (1.0 + theirs)) << p.transpose();
  }
  EXPECT_GT(inside, 0);
}

TEST(MeshFclReference, ClosedSphereDistancesMatchFcl) {
  expectAgreement(test::icosphere(3, 10.0), 20.0);
}

TEST(MeshFclReference, NonConvexDistancesMatchFcl) { expectAgreement(lumpy(4), 25.0); }

}  // namespace
}  // namespace cannula::geometry
