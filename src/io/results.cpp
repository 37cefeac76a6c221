#include "cannula/io/results.h"

#include "cannula/core/error.h"
#include "cannula/io/plan_io.h"
#include "json_reader.h"

namespace cannula::io {

namespace {

using detail::Json;
using detail::JsonReader;

double numberOrNaN(const JsonReader& r, const Json& row, const char* key) {
  const Json* v = r.find(row, key);
  return v == nullptr ? std::numeric_limits<double>::quiet_NaN() : r.number(*v, key);
}

}  // namespace

std::string plannerFlagsJson(const PlannerFlags& flags, bool with_overrides) {
  Json j = Json::object();
  j["method"] = flags.method;
  j["seed"] = flags.seed;
  j["time_limit"] = flags.time_limit;
  j["max_restarts"] = flags.max_restarts;
  if (with_overrides) j["overrides"] = flags.overrides;
  // nlohmann's objects keep their keys sorted and its numbers round-trip, so
  // a parsed and re-dumped copy of this text is this text.
  return j.dump();
}

std::string batchRowJson(const planner::PlanResult& plan, const std::string& scene,
                         std::size_t target_index, std::size_t job, const std::string& flags_json) {
  std::string line = planToJson(plan, scene);
  // planToJson ends the object with '}': splice the identifying keys in
  // rather than re-serialising, so the contract's key order is kept.
  line.pop_back();
  line += ",\"target_index\":" + std::to_string(target_index) + ",\"job\":" + std::to_string(job);
  if (!flags_json.empty()) line += ",\"planner\":" + flags_json;
  line += "}";
  return line;
}

ResultRow parseResultRow(const std::string& line, const std::string& where) {
  const JsonReader r(where);
  const Json j = r.parse(line);
  r.object(j, "");
  ResultRow row;
  row.line = line;
  row.scene = r.string(r.require(j, "scene", ""), "scene");
  row.target = r.vec3(r.require(j, "target", ""), "target");
  const std::string status = r.string(r.require(j, "status", ""), "status");
  if (status != "success" && status != "failed")
    r.fail("status", "expected \"success\" or \"failed\", got \"" + status + "\"");
  row.success = status == "success";
  if (const Json* v = r.find(j, "reason")) row.reason = r.string(*v, "reason");
  if (const Json* v = r.find(j, "model")) row.model = r.string(*v, "model");
  if (const Json* v = r.find(j, "job")) row.job = r.integer(*v, "job", 0, 1LL << 50);
  if (const Json* v = r.find(j, "target_index"))
    row.target_index = r.integer(*v, "target_index", 0, 1LL << 50);
  row.time_s = numberOrNaN(r, j, "time_s");
  row.cost = numberOrNaN(r, j, "cost");
  row.min_clearance = numberOrNaN(r, j, "min_clearance");
  row.tip_error = numberOrNaN(r, j, "tip_error");
  if (const Json* v = r.find(j, "planner")) {
    Json settings = r.object(*v, "planner");
    settings.erase("overrides");
    row.planner_flags = settings.dump();
  }
  return row;
}

ResultsFile readResults(const std::string& path, bool drop_torn_tail) {
  const std::string text = readFile(path);
  ResultsFile out;
  std::size_t start = 0, number = 0;
  while (start < text.size()) {
    const std::size_t end = text.find('\n', start);
    ++number;
    const bool complete = end != std::string::npos;
    std::string line = text.substr(start, complete ? end - start : std::string::npos);
    start = complete ? end + 1 : text.size();
    if (!complete && drop_torn_tail) {
      out.torn_tail = true;
      break;
    }
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos) continue;
    out.rows.push_back(parseResultRow(line, path + ":" + std::to_string(number)));
  }
  return out;
}

}  // namespace cannula::io
