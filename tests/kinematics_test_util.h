// Test fixtures of kinematic models shared by the kinematics and planner
// tests: curved tubes, random configurations, a model without capabilities.
#pragma once

#include <cstddef>
#include <random>

#include "cannula/core/math.h"
#include "cannula/kinematics/kinematic_model.h"

namespace cannula::test {

/// A tube of radius of curvature r (no length limits).
inline kinematics::Tube curved(double r) {
  kinematics::Tube t;
  t.curvature = 1.0 / r;
  return t;
}

/// A tube of a physical model: total and precurved length, radius of
/// curvature (0: straight), diameters, Young's modulus and the contract's
/// default shear modulus.
inline kinematics::PhysicalTube physicalTube(double length, double curved_length, double radius,
                                             double od, double id, double E = 60e9) {
  kinematics::PhysicalTube t;
  t.length = length;
  t.curved_length = curved_length;
  t.curvature = radius > 0.0 ? 1.0 / radius : 0.0;
  t.outer_diameter = od;
  t.inner_diameter = id;
  t.youngs_modulus = E;
  t.shear_modulus = kinematics::defaultShearModulus(E);
  return t;
}

/// Lengths uniform in [min_length, max_length] (default [0.05, 12]),
/// rotations in [0, 2 pi), tube by tube.
inline kinematics::Configuration randomConfiguration(std::size_t tubes, std::mt19937_64& rng,
                                                     double min_length = 0.05,
                                                     double max_length = 12.0) {
  std::uniform_real_distribution<double> length(min_length, max_length), angle(0.0, kTwoPi);
  kinematics::Configuration q(static_cast<Eigen::Index>(2 * tubes));
  for (std::size_t i = 0; i < tubes; ++i) {
    kinematics::length(q, i) = length(rng);
    kinematics::rotation(q, i) = angle(rng);
  }
  return q;
}

inline kinematics::Configuration randomConfiguration(const kinematics::KinematicModel& model,
                                                     std::mt19937_64& rng) {
  return randomConfiguration(model.tubeCount(), rng);
}

/// Forwards the required members to a CircularArcModel and nothing else: a
/// model without any optional capability (no closed forms, no workspace).
class OpaqueModel final : public kinematics::KinematicModel {
 public:
  explicit OpaqueModel(const kinematics::KinematicModel& inner) : inner_(inner) {}
  std::size_t tubeCount() const override { return inner_.tubeCount(); }
  const kinematics::Tube& tube(std::size_t i) const override { return inner_.tube(i); }
  const kinematics::BasePose& base() const override { return inner_.base(); }
  kinematics::Backbone backbone(const kinematics::Configuration& q) const override {
    return inner_.backbone(q);
  }

 private:
  const kinematics::KinematicModel& inner_;
};

}  // namespace cannula::test
