// Shared by the free-entry tests (test_free_entry.cpp,
// test_free_entry_obstacles.cpp): the wall scene, loading a scene for one
// method without the field cache, and the check of a plan at its own pose.
#pragma once

#include <gtest/gtest.h>

#include <memory>
#include <string>

#include "cannula/evaluation/problem.h"
#include "cannula/io/scene.h"
#include "cannula/planner/entry_space.h"
#include "cannula/planner/validation.h"

namespace cannula::test {

/// Nominal entry (0,0,0) straight up under a wall (z in [18, 22], x up to
/// 11 mm), target (15, 0, 40): only an entry moved in the 20 mm disc around
/// the nominal one (direction within 10 degrees) reaches it.
inline const std::string kFreeEntryWall = std::string(CANNULA_ASSETS_DIR) + "/free_entry/wall.json";

/// The scene at `path` planned with `method`, without the field cache. The
/// paper's method is slow (numeric gradients): fewer restarts.
inline std::unique_ptr<evaluation::Problem> loadForMethod(const std::string& path,
                                                          planner::Method method) {
  auto scene = io::loadScene(path);
  scene.planner.method = method;
  if (method == planner::Method::kPaper) scene.planner.restarts = 4;
  evaluation::ProblemOptions options;
  options.field_cache = false;
  return std::make_unique<evaluation::Problem>(std::move(scene), options);
}

/// Checks a plan as validation sees it, independently of the planner: at
/// the pose it reports, in region and cone, CONTRACT section 2, against
/// `obstacles` (default: the problem's exact obstacles).
inline void expectValidAtItsPose(const evaluation::Problem& problem,
                                 const planner::PlanResult& plan,
                                 const geometry::ObstacleSet* obstacles = nullptr) {
  const planner::EntrySpace* entry = problem.scene.planner.entry.get();
  ASSERT_NE(entry, nullptr);
  ASSERT_TRUE(plan.start_position && plan.start_direction);
  std::string why;
  EXPECT_TRUE(entry->contains({*plan.start_position, *plan.start_direction}, &why)) << why;
  const auto moved = planner::modelAtPlanEntry(problem.model, entry, plan);
  ASSERT_NE(moved, nullptr);
  planner::ValidationOptions v;
  v.tolerance = problem.scene.planner.tolerance;
  v.clearance = problem.scene.clearance;
  v.entry = entry;
  const geometry::ObstacleSet& against = obstacles != nullptr ? *obstacles : problem.obstacles;
  const planner::ValidationReport report =
      planner::validate(*moved, against, plan.q, plan.target, v);
  EXPECT_TRUE(report.valid) << report.reason;
  EXPECT_NEAR(report.tip_error, plan.tip_error, 1e-9);
  EXPECT_GT(report.min_clearance, 0.0);
  // The backbone starts at the entry: its clearance counts.
  EXPECT_GT(against.size(), 0u);
}

}  // namespace cannula::test
