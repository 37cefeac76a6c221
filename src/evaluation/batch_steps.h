// The steps of runBatch (batch.cpp) that decide what a resumed run keeps and
// plans, private to the evaluation library and declared here so
// tests/evaluation can check each one on its own.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <map>
#include <string>
#include <vector>

#include "cannula/evaluation/batch.h"

namespace cannula::evaluation::detail {

/// Writes `line` to `fd` with as few write(2) calls as it takes (one, unless
/// interrupted), so an interrupted run leaves whole lines; InputError naming
/// `name` when it cannot. Shared with the entry maps (entry_map.cpp).
void writeLine(int fd, const std::string& line, const std::string& name);

/// Whether a row's target is `expected` (to 1e-9 relative).
bool sameTarget(const Eigen::Vector3d& a, const Eigen::Vector3d& expected);

/// Rows of earlier attempts at a run.
struct Resumed {
  std::map<std::size_t, std::string> rows;  ///< job -> line (the first of duplicates)
  bool torn = false;                        ///< a torn last line was dropped
  std::size_t duplicates = 0;               ///< rows of a job already kept
};

/// The rows of `files` (missing files are skipped, a torn last line
/// dropped), each checked to be a job of this run (`all_jobs`: same scene,
/// target index and target) in `shard`, planned with this run's planner
/// flags (`flags[scene]`, io::plannerFlagsJson's text; no check when
/// `flags` is empty); throws InputError naming the file and row otherwise.
Resumed readResumed(const std::vector<std::string>& files, const std::vector<BatchScene>& scenes,
                    const std::vector<BatchJob>& all_jobs, const Shard& shard,
                    const std::vector<std::string>& flags = {});

/// The jobs of the shard without a kept row, in job order.
std::vector<BatchJob> jobsToDo(const std::vector<BatchJob>& shard_jobs, const Resumed& resumed);

/// Worker threads for `jobs` jobs: `requested` (0: the hardware's), at most
/// one per job and at least one.
unsigned workerCount(unsigned requested, std::size_t jobs);

/// The merged run as file content, one line per job in job order: `rows`
/// (planned now) and the `kept` rows of jobs not planned now.
std::string rowsInJobOrder(std::map<std::size_t, std::string> rows,
                           std::map<std::size_t, std::string> kept);

}  // namespace cannula::evaluation::detail
