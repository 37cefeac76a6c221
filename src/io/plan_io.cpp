#include "cannula/io/plan_io.h"

#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include "cannula/core/error.h"
#include "json_reader.h"

namespace cannula::io {

namespace {

using detail::Json;
using detail::JsonReader;
using Ordered = nlohmann::ordered_json;

Ordered finiteOrNull(double v) { return std::isfinite(v) ? Ordered(v) : Ordered(nullptr); }

Ordered vec(const Eigen::Vector3d& v) { return Ordered::array({v.x(), v.y(), v.z()}); }

}  // namespace

std::string planToJson(const planner::PlanResult& plan, const std::string& scene) {
  Ordered j;
  j["scene"] = scene;
  j["target"] = vec(plan.target);
  j["status"] = plan.success() ? "success" : "failed";
  if (plan.hasAttempt()) {
    Ordered tubes = Ordered::array();
    for (Eigen::Index i = 0; i + 1 < plan.q.size(); i += 2) {
      Ordered tube = {{"length", plan.q[i]}, {"rotation", plan.q[i + 1]}};
      const auto k = static_cast<std::size_t>(i / 2);
      if (k < plan.translations.size()) tube["translation"] = plan.translations[k];
      tubes.push_back(tube);
    }
    j["tubes"] = tubes;
    j["tip"] = vec(plan.tip);
    j["tip_error"] = finiteOrNull(plan.tip_error);
    j["cost"] = finiteOrNull(plan.cost);
    j["min_clearance"] = finiteOrNull(plan.min_clearance);
    if (plan.stable) j["stable"] = *plan.stable;
    // A free entry's pose (CONTRACT section 7); fixed entries add nothing.
    if (plan.start_position && plan.start_direction)
      j["start"] = {{"position", vec(*plan.start_position)},
                    {"direction", vec(*plan.start_direction)}};
  }
  j["time_s"] = plan.time_s;
  if (!plan.success()) j["reason"] = plan.reason;
  if (!plan.closest_obstacle.empty()) j["closest_obstacle"] = plan.closest_obstacle;
  if (plan.method) j["method"] = planner::methodName(*plan.method);
  if (!plan.model.empty()) j["model"] = plan.model;
  j["restarts"] = plan.restarts;
  j["checked_restarts"] = plan.checked_restarts;
  j["valid_restarts"] = plan.valid_restarts;
  j["evaluations"] = plan.evaluations;
  return j.dump();
}

planner::PlanResult loadPlan(const std::string& path) {
  const JsonReader r(path);
  const Json root = r.parse(readFile(path));
  r.object(root, "");
  planner::PlanResult plan;
  const std::string status = r.string(r.require(root, "status", ""), "status");
  if (status == "success") {
    plan.status = planner::PlanStatus::kSuccess;
  } else if (status == "failed") {
    plan.status = planner::PlanStatus::kFailed;
  } else {
    r.fail("status", "expected \"success\" or \"failed\", got \"" + status + "\"");
  }
  if (const Json* v = r.find(root, "target")) plan.target = r.vec3(*v, "target");
  if (const Json* v = r.find(root, "tubes")) {
    r.array(*v, "tubes");
    plan.q.resize(static_cast<Eigen::Index>(2 * v->size()));
    for (std::size_t i = 0; i < v->size(); ++i) {
      const std::string where = JsonReader::element("tubes", i);
      const Json& tube = r.object((*v)[i], where);
      plan.q[static_cast<Eigen::Index>(2 * i)] =
          r.number(r.require(tube, "length", where), JsonReader::child(where, "length"));
      plan.q[static_cast<Eigen::Index>(2 * i + 1)] =
          r.number(r.require(tube, "rotation", where), JsonReader::child(where, "rotation"));
      if (const Json* t = r.find(tube, "translation"))
        plan.translations.push_back(r.number(*t, JsonReader::child(where, "translation")));
    }
    if (!plan.translations.empty() && plan.translations.size() != v->size())
      r.fail("tubes", "some tubes carry a translation and others do not");
  }
  if (const Json* v = r.find(root, "tip")) plan.tip = r.vec3(*v, "tip");
  if (const Json* v = r.find(root, "tip_error")) plan.tip_error = r.number(*v, "tip_error");
  if (const Json* v = r.find(root, "cost")) plan.cost = r.number(*v, "cost");
  if (const Json* v = r.find(root, "min_clearance"))
    plan.min_clearance = r.number(*v, "min_clearance");
  if (const Json* v = r.find(root, "time_s")) plan.time_s = r.number(*v, "time_s");
  if (const Json* v = r.find(root, "stable")) plan.stable = r.boolean(*v, "stable");
  if (const Json* v = r.find(root, "reason")) plan.reason = r.string(*v, "reason");
  if (const Json* v = r.find(root, "method")) {
    const std::string name = r.string(*v, "method");
    plan.method = planner::parseMethod(name);
    if (!plan.method) r.fail("method", planner::unknownMethodMessage(name));
  }
  if (const Json* v = r.find(root, "model")) plan.model = r.string(*v, "model");
  if (const Json* v = r.find(root, "start")) {
    const Json& start = r.object(*v, "start");
    plan.start_position = r.vec3(r.require(start, "position", "start"), "start.position");
    plan.start_direction = r.vec3(r.require(start, "direction", "start"), "start.direction");
  }
  return plan;
}

}  // namespace cannula::io
