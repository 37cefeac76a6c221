#include "cannula/evaluation/batch.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>

#include "batch_steps.h"
#include "cannula/core/error.h"
#include "cannula/io/plan_io.h"
#include "cannula/io/results.h"

namespace cannula::evaluation {

namespace {

namespace fs = std::filesystem;

struct ManifestEntry {
  std::string path;
  std::size_t line = 0;
};

std::vector<ManifestEntry> manifestEntries(const std::string& manifest) {
  const std::string text = io::readFile(manifest);
  const fs::path folder = fs::path(manifest).parent_path();
  std::vector<ManifestEntry> entries;
  std::istringstream in(text);
  std::string line;
  std::size_t number = 0;
  while (std::getline(in, line)) {
    ++number;
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    const auto last = line.find_last_not_of(" \t\r");
    const fs::path p(line.substr(first, last - first + 1));
    entries.push_back({(p.is_absolute() ? p : (folder / p)).lexically_normal().string(), number});
  }
  if (entries.empty()) throwInputError(manifest, "", "lists no scenes");
  return entries;
}

BatchScene loadOne(const std::string& path, const ProblemOptions& problem) {
  BatchScene s;
  s.path = path;
  s.problem = loadProblem(path, problem);
  s.targets = io::batchTargets(s.problem->scene);
  if (s.targets.empty())
    throwInputError(path, "targets", "missing (a batch needs `targets` or `target`)");
  return s;
}

}  // namespace

namespace detail {

void writeLine(int fd, const std::string& line, const std::string& name) {
  const char* data = line.data();
  std::size_t left = line.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, data, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      throwInputError(name, "", std::string("cannot write: ") + std::strerror(errno));
    }
    data += n;
    left -= static_cast<std::size_t>(n);
  }
}

bool sameTarget(const Eigen::Vector3d& a, const Eigen::Vector3d& expected) {
  return (a - expected).norm() <= 1e-9 * (1.0 + expected.norm());
}

Resumed readResumed(const std::vector<std::string>& files, const std::vector<BatchScene>& scenes,
                    const std::vector<BatchJob>& all_jobs, const Shard& shard,
                    const std::vector<std::string>& flags) {
  Resumed out;
  for (const std::string& file : files) {
    std::error_code ec;
    if (!fs::exists(file, ec)) continue;
    const io::ResultsFile results = io::readResults(file, /*drop_torn_tail=*/true);
    out.torn = out.torn || results.torn_tail;
    for (std::size_t i = 0; i < results.rows.size(); ++i) {
      const io::ResultRow& row = results.rows[i];
      const std::string where = file + ": row " + std::to_string(i + 1);
      if (row.job < 0 || row.target_index < 0)
        throwInputError(where, "job", "missing (not a row written by cannula batch)");
      const auto job = static_cast<std::size_t>(row.job);
      if (job >= all_jobs.size())
        throwInputError(where, "job",
                        "job " + std::to_string(job) + " is not a job of this run (" +
                            std::to_string(all_jobs.size()) + " jobs)");
      const BatchJob& expected = all_jobs[job];
      if (row.scene != scenes[expected.scene].path ||
          static_cast<std::size_t>(row.target_index) != expected.target_index ||
          !detail::sameTarget(row.target, expected.target))
        throwInputError(where, "job",
                        "row of another run: job " + std::to_string(job) + " is target " +
                            std::to_string(expected.target_index) + " of " +
                            scenes[expected.scene].path +
                            " here (resume with the same scenes in the same order)");
      if (!shard.contains(job))
        throwInputError(where, "job",
                        "job " + std::to_string(job) + " is not in shard " +
                            std::to_string(shard.index) + "/" + std::to_string(shard.count));
      if (!flags.empty() && row.planner_flags != flags[expected.scene])
        throwInputError(where, "planner",
                        row.planner_flags.empty()
                            ? std::string("missing: the row does not say which planner flags "
                                          "planned it (an older cannula wrote it); start a new "
                                          "output instead of --resume")
                            : "planned with other planner settings: " + row.planner_flags +
                                  " there, " + flags[expected.scene] +
                                  " here (resume with the same --seed, --time-limit and "
                                  "--max-restarts as the run it continues)");
      if (!out.rows.emplace(job, row.line).second) ++out.duplicates;
    }
  }
  return out;
}

std::vector<BatchJob> jobsToDo(const std::vector<BatchJob>& shard_jobs, const Resumed& resumed) {
  std::vector<BatchJob> todo;
  for (const BatchJob& j : shard_jobs)
    if (resumed.rows.count(j.job) == 0) todo.push_back(j);
  return todo;
}

unsigned workerCount(unsigned requested, std::size_t jobs) {
  const unsigned threads = requested > 0 ? requested : std::thread::hardware_concurrency();
  return std::max(
      1u, std::min<unsigned>(threads, static_cast<unsigned>(std::max<std::size_t>(jobs, 1))));
}

std::string rowsInJobOrder(std::map<std::size_t, std::string> rows,
                           std::map<std::size_t, std::string> kept) {
  rows.merge(kept);
  std::string all;
  for (const auto& [job, line] : rows) all += line + "\n";
  return all;
}

}  // namespace detail

namespace {

void checkBatchOptions(const BatchOptions& options) {
  if (options.resume && options.output.empty())
    throwInputError("", "--resume", "needs an output file (-o RESULTS.jsonl)");
  if (options.time_limit && !(std::isfinite(*options.time_limit) && *options.time_limit >= 0.0))
    throwInputError("", "--time-limit", "expected a finite number of seconds >= 0");
}

// A scene's planner options with the run's overrides.
PlannerOptions batchPlannerOptions(const BatchScene& scene, const BatchOptions& options) {
  PlannerOptions o = scene.problem->planner.options();
  if (options.time_limit) o.time_limit = *options.time_limit;
  if (options.seed) o.seed = *options.seed;
  if (options.max_restarts) o.max_restarts = *options.max_restarts;
  return o;
}

// Planners with the run's overrides; they refer into the scenes' problems.
std::vector<std::unique_ptr<Planner>> batchPlanners(const std::vector<BatchScene>& scenes,
                                                    const BatchOptions& options) {
  std::vector<std::unique_ptr<Planner>> planners;
  for (const BatchScene& s : scenes)
    planners.push_back(
        std::make_unique<Planner>(s.problem->plannerWith(batchPlannerOptions(s, options))));
  return planners;
}

// What each scene's rows record under "planner" (io::PlannerFlags): the
// full text, or (`with_overrides` false) the settings --resume compares.
std::vector<std::string> batchFlags(const std::vector<BatchScene>& scenes,
                                    const BatchOptions& options, bool with_overrides) {
  std::vector<std::string> flags;
  for (const BatchScene& s : scenes) {
    const PlannerOptions o = batchPlannerOptions(s, options);
    io::PlannerFlags f;
    f.method = planner::methodName(o.method);
    f.seed = o.seed;
    f.time_limit = o.time_limit;
    f.max_restarts = o.max_restarts;
    if (options.seed) f.overrides.push_back("seed");
    if (options.time_limit) f.overrides.push_back("time_limit");
    if (options.max_restarts) f.overrides.push_back("max_restarts");
    flags.push_back(io::plannerFlagsJson(f, with_overrides));
  }
  return flags;
}

// Where rows go as they finish: standard output, or the partial file, which
// the kept rows start afresh (which also drops a torn line).
struct RowSink {
  int fd = STDOUT_FILENO;
  std::string name = "standard output";
};

RowSink openRowSink(const std::string& partial, const detail::Resumed& resumed) {
  RowSink sink;
  if (partial.empty()) return sink;
  std::string kept;
  for (const auto& [job, line] : resumed.rows) kept += line + "\n";
  io::writeFileAtomically(partial, kept);
  sink.fd = ::open(partial.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC);
  if (sink.fd < 0)
    throwInputError(partial, "", std::string("cannot write file: ") + std::strerror(errno));
  sink.name = partial;
  return sink;
}

// Plans `todo` on `threads` workers. Workers take jobs in order; finished rows
// wait in `pending` until every earlier job is written, so the order never
// depends on the thread count. Returns the rows written (job -> line) when
// `keep_rows`; the first exception of any worker is rethrown once all stop.
class JobRunner {
 public:
  JobRunner(const std::vector<BatchScene>& scenes,
            const std::vector<std::unique_ptr<Planner>>& planners,
            const std::vector<std::string>& flags, const std::vector<BatchJob>& todo,
            const RowSink& sink, bool keep_rows, const BatchProgressFn& progress,
            std::chrono::steady_clock::time_point started)
      : scenes_(scenes),
        planners_(planners),
        flags_(flags),
        todo_(todo),
        sink_(sink),
        keep_rows_(keep_rows),
        progress_(progress),
        started_(started) {
    state_.total = todo.size();
  }

  void run(unsigned threads) {
    std::vector<std::thread> pool;
    for (unsigned t = 0; t < threads; ++t) pool.emplace_back([this] { work(); });
    for (std::thread& t : pool) t.join();
  }

  const BatchProgress& state() const { return state_; }
  std::map<std::size_t, std::string>& written() { return written_; }
  std::exception_ptr error() const { return error_; }

 private:
  void work() {
    while (!stop_) {
      const std::size_t i = next_++;
      if (i >= todo_.size()) return;
      try {
        const BatchJob& job = todo_[i];
        const planner::PlanResult plan = planners_[job.scene]->plan(job.target);
        std::string line = io::batchRowJson(plan, scenes_[job.scene].path, job.target_index,
                                            job.job, flags_[job.scene]);
        const std::lock_guard<std::mutex> lock(mutex_);
        pending_.emplace(i, std::make_pair(std::move(line), plan.success()));
        flushInOrder();
      } catch (...) {
        const std::lock_guard<std::mutex> lock(mutex_);
        if (!error_) error_ = std::current_exception();
        stop_ = true;
      }
    }
  }

  // Writes every pending row whose predecessors are written (mutex held).
  void flushInOrder() {
    while (!pending_.empty() && pending_.begin()->first == next_to_write_) {
      auto node = pending_.extract(pending_.begin());
      const BatchJob& done = todo_[next_to_write_];
      detail::writeLine(sink_.fd, node.mapped().first + "\n", sink_.name);
      if (keep_rows_) written_.emplace(done.job, std::move(node.mapped().first));
      ++state_.done;
      node.mapped().second ? ++state_.succeeded : ++state_.failed;
      ++next_to_write_;
      state_.elapsed_s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count();
      if (progress_) progress_(state_);
    }
  }

  const std::vector<BatchScene>& scenes_;
  const std::vector<std::unique_ptr<Planner>>& planners_;
  const std::vector<std::string>& flags_;
  const std::vector<BatchJob>& todo_;
  const RowSink& sink_;
  const bool keep_rows_;
  const BatchProgressFn& progress_;
  const std::chrono::steady_clock::time_point started_;
  std::atomic<std::size_t> next_{0};
  std::atomic<bool> stop_{false};
  std::mutex mutex_;
  std::map<std::size_t, std::pair<std::string, bool>> pending_;  // todo index -> (line, success)
  std::size_t next_to_write_ = 0;
  std::map<std::size_t, std::string> written_;  // job -> line (for the final file)
  std::exception_ptr error_;
  BatchProgress state_;
};

}  // namespace

Shard Shard::parse(const std::string& text, const std::string& option) {
  const auto slash = text.find('/');
  auto digits = [](const std::string& s) {
    return !s.empty() && s.size() < 10 && s.find_first_not_of("0123456789") == std::string::npos;
  };
  const std::string i = slash == std::string::npos ? "" : text.substr(0, slash);
  const std::string n = slash == std::string::npos ? "" : text.substr(slash + 1);
  if (!digits(i) || !digits(n) || std::stoul(n) == 0 || std::stoul(i) >= std::stoul(n))
    throwInputError(
        "", option,
        "expected I/N with 0 <= I < N (shards are numbered from 0), got \"" + text + "\"");
  return Shard{std::stoul(i), std::stoul(n)};
}

std::vector<std::string> readManifest(const std::string& manifest) {
  std::vector<std::string> paths;
  for (const ManifestEntry& e : manifestEntries(manifest)) paths.push_back(e.path);
  return paths;
}

std::vector<BatchScene> loadBatchScenes(const std::vector<std::string>& paths,
                                        const ProblemOptions& problem) {
  if (paths.empty()) throwInputError("", "", "no scenes given");
  std::vector<BatchScene> scenes;
  for (const std::string& p : paths) scenes.push_back(loadOne(p, problem));
  return scenes;
}

std::vector<BatchScene> loadManifestScenes(const std::string& manifest,
                                           const ProblemOptions& problem) {
  std::vector<BatchScene> scenes;
  for (const ManifestEntry& e : manifestEntries(manifest)) {
    try {
      scenes.push_back(loadOne(e.path, problem));
    } catch (const InputError& error) {
      throwInputError(manifest, "line " + std::to_string(e.line), error.what());
    }
  }
  return scenes;
}

std::vector<BatchJob> batchJobs(const std::vector<BatchScene>& scenes, const Shard& shard) {
  std::vector<BatchJob> jobs;
  std::size_t job = 0;
  for (std::size_t s = 0; s < scenes.size(); ++s)
    for (std::size_t t = 0; t < scenes[s].targets.size(); ++t, ++job)
      if (shard.contains(job)) jobs.push_back({job, s, t, scenes[s].targets[t]});
  return jobs;
}

std::string BatchSummary::briefReport() const {
  std::ostringstream out;
  out << planned << " targets planned (" << succeeded << " success, " << failed << " failed)";
  if (resumed > 0) out << ", " << resumed << " kept from an earlier run";
  char wall[32];
  std::snprintf(wall, sizeof wall, "%.1f", wall_s);
  out << " in " << wall << " s on " << threads << (threads == 1 ? " thread" : " threads");
  return out.str();
}

BatchSummary runBatch(const std::vector<BatchScene>& scenes, const BatchOptions& options,
                      const BatchProgressFn& progress) {
  const auto started = std::chrono::steady_clock::now();
  checkBatchOptions(options);
  const std::vector<BatchJob> all_jobs = batchJobs(scenes);
  const std::vector<BatchJob> shard_jobs = batchJobs(scenes, options.shard);
  BatchSummary summary;
  summary.jobs = all_jobs.size();
  summary.in_shard = shard_jobs.size();

  const std::string partial = options.output.empty() ? "" : options.output + ".partial";
  const std::vector<std::string> flags = batchFlags(scenes, options, true);
  detail::Resumed resumed;
  if (options.resume)
    resumed = detail::readResumed({options.output, partial}, scenes, all_jobs, options.shard,
                                  batchFlags(scenes, options, false));
  summary.resumed = resumed.rows.size();
  summary.dropped_torn_line = resumed.torn;
  summary.duplicates = resumed.duplicates;

  const std::vector<BatchJob> todo = detail::jobsToDo(shard_jobs, resumed);
  const std::vector<std::unique_ptr<Planner>> planners = batchPlanners(scenes, options);
  const RowSink sink = openRowSink(partial, resumed);
  summary.threads = detail::workerCount(options.threads, todo.size());
  JobRunner runner(scenes, planners, flags, todo, sink, !partial.empty(), progress, started);
  runner.run(summary.threads);
  if (sink.fd != STDOUT_FILENO) ::close(sink.fd);
  if (runner.error()) std::rethrow_exception(runner.error());

  summary.planned = runner.state().done;
  summary.succeeded = runner.state().succeeded;
  summary.failed = runner.state().failed;
  if (!partial.empty()) {
    // Every job of the shard has its row: publish the run in job order.
    io::writeFileAtomically(options.output,
                            detail::rowsInJobOrder(std::move(runner.written()), resumed.rows));
    std::remove(partial.c_str());
  }
  summary.wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  return summary;
}

}  // namespace cannula::evaluation
