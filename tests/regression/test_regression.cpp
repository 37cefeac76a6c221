// Sphere regression suite: replans the committed scenes of tests/regression
// and compares with the stored outcomes (expected.jsonl): status equal, cost
// within a relative 1e-6. A deliberate change in planner behaviour updates
// the outcomes with scripts/update-regression.sh (see docs/batch.md).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <map>

#include "cannula/evaluation/batch.h"
#include "cannula/io/results.h"
#include "test_util.h"

namespace cannula {
namespace {

// Results are deterministic for one build on one machine; another compiler,
// libm or optimisation level may move costs in the last digits, hence a
// tolerance rather than equality (and far tighter than any real change).
constexpr double kCostRelativeTolerance = 1e-6;

const std::string kSuite = CANNULA_REGRESSION_DIR;
const char* kHint =
    "\n(if the planner's behaviour changed on purpose: scripts/update-regression.sh)";

TEST(Regression, SphereScenesKeepTheirOutcomes) {
  const io::ResultsFile expected = io::readResults(kSuite + "/expected.jsonl", false);
  ASSERT_FALSE(expected.rows.empty());
  test::TempDir dir;
  evaluation::BatchOptions options;
  options.threads = 2;
  options.output = dir.file("actual.jsonl");
  const auto scenes = evaluation::loadManifestScenes(kSuite + "/manifest.txt");
  evaluation::runBatch(scenes, options);
  const io::ResultsFile actual = io::readResults(options.output, false);
  ASSERT_EQ(actual.rows.size(), expected.rows.size()) << kHint;

  std::size_t successes = 0;
  for (std::size_t i = 0; i < expected.rows.size(); ++i) {
    const io::ResultRow& e = expected.rows[i];
    const io::ResultRow& a = actual.rows[i];
    const std::string what = std::filesystem::path(e.scene).filename().string() + " target " +
                             std::to_string(e.target_index);
    ASSERT_EQ(a.job, e.job) << what;
    EXPECT_EQ(std::filesystem::path(a.scene).filename(), std::filesystem::path(e.scene).filename());
    EXPECT_EQ(a.target_index, e.target_index) << what;
    EXPECT_NEAR((a.target - e.target).norm(), 0.0, 1e-12) << what;
    EXPECT_EQ(a.success, e.success) << what << ": " << a.reason << kHint;
    EXPECT_EQ(std::isfinite(a.cost), std::isfinite(e.cost)) << what;
    if (std::isfinite(e.cost)) {
      EXPECT_NEAR(a.cost, e.cost, kCostRelativeTolerance * std::max(1.0, std::abs(e.cost)))
          << what << kHint;
    }
    successes += e.success ? 1 : 0;
  }
  // The suite is only worth something if it holds successes.
  EXPECT_GT(successes, 0u);
}

}  // namespace
}  // namespace cannula
