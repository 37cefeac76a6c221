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

// One complete line per write(2) call, so an interrupted run leaves whole
// lines; a short write (disk full, a signal) is continued.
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

bool sameTarget(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return (a - b).norm() <= 1e-9 * (1.0 + b.norm());
}

struct Resumed {
  std::map<std::size_t, std::string> rows;  // job -> line
  bool torn = false;
  std::size_t duplicates = 0;
};

// Rows of earlier attempts at this run, checked against its jobs.
Resumed readResumed(const std::vector<std::string>& files, const std::vector<BatchScene>& scenes,
                    const std::vector<BatchJob>& all_jobs, const Shard& shard) {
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
          !sameTarget(row.target, expected.target))
        throwInputError(where, "job",
                        "row of another run: job " + std::to_string(job) + " is target " +
                            std::to_string(expected.target_index) + " of " +
                            scenes[expected.scene].path +
                            " here (resume with the same scenes in the same order)");
      if (!shard.contains(job))
        throwInputError(where, "job",
                        "job " + std::to_string(job) + " is not in shard " +
                            std::to_string(shard.index) + "/" + std::to_string(shard.count));
      if (!out.rows.emplace(job, row.line).second) ++out.duplicates;
    }
  }
  return out;
}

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
  if (options.resume && options.output.empty())
    throwInputError("", "--resume", "needs an output file (-o RESULTS.jsonl)");
  if (options.time_limit && !(std::isfinite(*options.time_limit) && *options.time_limit >= 0.0))
    throwInputError("", "--time-limit", "expected a finite number of seconds >= 0");

  const std::vector<BatchJob> all_jobs = batchJobs(scenes);
  const std::vector<BatchJob> shard_jobs = batchJobs(scenes, options.shard);
  BatchSummary summary;
  summary.jobs = all_jobs.size();
  summary.in_shard = shard_jobs.size();

  const std::string partial = options.output.empty() ? "" : options.output + ".partial";
  Resumed resumed;
  if (options.resume)
    resumed = readResumed({options.output, partial}, scenes, all_jobs, options.shard);
  summary.resumed = resumed.rows.size();
  summary.dropped_torn_line = resumed.torn;
  summary.duplicates = resumed.duplicates;

  std::vector<BatchJob> todo;
  for (const BatchJob& j : shard_jobs)
    if (resumed.rows.count(j.job) == 0) todo.push_back(j);

  // Planners with the run's overrides; they refer into the scenes' problems.
  std::vector<std::unique_ptr<Planner>> planners;
  for (const BatchScene& s : scenes) {
    PlannerOptions o = s.problem->planner.options();
    if (options.time_limit) o.time_limit = *options.time_limit;
    if (options.seed) o.seed = *options.seed;
    if (options.max_restarts) o.max_restarts = *options.max_restarts;
    planners.push_back(std::make_unique<Planner>(s.problem->plannerWith(o)));
  }

  int fd = STDOUT_FILENO;
  std::string fd_name = "standard output";
  if (!partial.empty()) {
    // The kept rows start the partial file afresh, which also drops a torn line.
    std::string kept;
    for (const auto& [job, line] : resumed.rows) kept += line + "\n";
    io::writeFileAtomically(partial, kept);
    fd = ::open(partial.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC);
    if (fd < 0)
      throwInputError(partial, "", std::string("cannot write file: ") + std::strerror(errno));
    fd_name = partial;
  }

  unsigned threads = options.threads > 0 ? options.threads : std::thread::hardware_concurrency();
  threads = std::max(
      1u,
      std::min<unsigned>(threads, static_cast<unsigned>(std::max<std::size_t>(todo.size(), 1))));
  summary.threads = threads;

  // Workers take jobs in order; finished rows wait in `pending` until every
  // earlier job is written, so the order never depends on the thread count.
  std::atomic<std::size_t> next{0};
  std::atomic<bool> stop{false};
  std::mutex mutex;
  std::map<std::size_t, std::pair<std::string, bool>> pending;  // todo index -> (line, success)
  std::size_t next_to_write = 0;
  std::map<std::size_t, std::string> written;  // job -> line (for the final file)
  std::exception_ptr error;
  BatchProgress state;
  state.total = todo.size();

  auto worker = [&] {
    while (!stop) {
      const std::size_t i = next++;
      if (i >= todo.size()) return;
      try {
        const BatchJob& job = todo[i];
        const planner::PlanResult plan = planners[job.scene]->plan(job.target);
        std::string line =
            io::batchRowJson(plan, scenes[job.scene].path, job.target_index, job.job);
        const std::lock_guard<std::mutex> lock(mutex);
        pending.emplace(i, std::make_pair(std::move(line), plan.success()));
        while (!pending.empty() && pending.begin()->first == next_to_write) {
          auto node = pending.extract(pending.begin());
          const BatchJob& done = todo[next_to_write];
          writeLine(fd, node.mapped().first + "\n", fd_name);
          if (!partial.empty()) written.emplace(done.job, std::move(node.mapped().first));
          ++state.done;
          node.mapped().second ? ++state.succeeded : ++state.failed;
          ++next_to_write;
          state.elapsed_s =
              std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
          if (progress) progress(state);
        }
      } catch (...) {
        const std::lock_guard<std::mutex> lock(mutex);
        if (!error) error = std::current_exception();
        stop = true;
      }
    }
  };
  std::vector<std::thread> pool;
  for (unsigned t = 0; t < threads; ++t) pool.emplace_back(worker);
  for (std::thread& t : pool) t.join();
  if (fd != STDOUT_FILENO) ::close(fd);
  if (error) std::rethrow_exception(error);

  summary.planned = state.done;
  summary.succeeded = state.succeeded;
  summary.failed = state.failed;
  if (!partial.empty()) {
    // Every job of the shard has its row: publish the run in job order.
    written.merge(resumed.rows);
    std::string all;
    for (const auto& [job, line] : written) all += line + "\n";
    io::writeFileAtomically(options.output, all);
    std::remove(partial.c_str());
  }
  summary.wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  return summary;
}

}  // namespace cannula::evaluation
