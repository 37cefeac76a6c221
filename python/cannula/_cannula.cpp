// The Python module's C++ half (docs/python.md): scenes, planning, batches,
// distances and kinematics over the library, in numpy arrays. The Python
// half (cannula/__init__.py) turns dicts into scene text and JSON plans into
// dicts. pybind11 stays here: no header of include/cannula sees it.

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <Eigen/Core>
#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <exception>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "cannula/core/disk_cache.h"
#include "cannula/core/error.h"
#include "cannula/core/files.h"
#include "cannula/evaluation/paper_protocol.h"
#include "cannula/evaluation/problem.h"
#include "cannula/io/plan_io.h"
#include "cannula/io/results.h"
#include "cannula/io/scene.h"
#include "cannula/kinematics/kinematic_model.h"
#include "cannula/planner/entry_space.h"
#include "cannula/planner/options.h"
#include "cannula/planner/planner.h"

namespace py = pybind11;

namespace cannula::python {

namespace {

using Points = py::array_t<double, py::array::c_style | py::array::forcecast>;

// What of the planner options goes into a Problem (its distance fields and
// their cache): scenes that agree on these share one Problem.
std::string problemKey(const planner::PlannerOptions& o) {
  std::ostringstream key;
  key.precision(17);
  key << (o.method == planner::Method::kPaper) << ' ' << o.distance_fields << ' ' << o.field_cell
      << ' ' << o.field_margin << ' ' << o.field_max_nodes << ' ' << o.use_field_cache << ' '
      << o.field_cache;
  return key.str();
}

// Ctrl-C while the GIL is released: PlannerOptions::cancel asks this before
// each restart. On the thread that made the call, when that is Python's main
// thread (the only one whose signal handlers run), it takes the GIL and runs
// them (PyErr_CheckSignals); elsewhere it is a flag that stays false. The
// exception a handler raises (KeyboardInterrupt) is kept and raised again
// once the planner has stopped.
class Interrupt {
 public:
  // With the GIL held.
  Interrupt() : caller_(std::this_thread::get_id()) {
    const py::module_ threading = py::module_::import("threading");
    main_ = threading.attr("current_thread")().is(threading.attr("main_thread")());
  }
  Interrupt(const Interrupt&) = delete;
  Interrupt& operator=(const Interrupt&) = delete;
  ~Interrupt() {
    if (type_ != nullptr) {
      py::gil_scoped_acquire gil;
      Py_XDECREF(type_);
      Py_XDECREF(value_);
      Py_XDECREF(traceback_);
    }
  }

  // Thread safe; the GIL must not be held.
  bool requested() {
    if (flag_.load()) return true;
    if (!main_ || std::this_thread::get_id() != caller_) return false;
    py::gil_scoped_acquire gil;
    if (PyErr_CheckSignals() != 0) {
      PyErr_Fetch(&type_, &value_, &traceback_);
      flag_.store(true);
    }
    return flag_.load();
  }

  std::function<bool()> hook() {
    return [this] { return requested(); };
  }

  // With the GIL held: raises the kept exception, if any.
  void raiseIfRequested() {
    if (type_ == nullptr) return;
    PyErr_Restore(type_, value_, traceback_);
    type_ = value_ = traceback_ = nullptr;
    throw py::error_already_set();
  }

 private:
  const std::thread::id caller_;
  bool main_ = false;  // the caller is Python's main thread
  std::atomic<bool> flag_{false};
  PyObject* type_ = nullptr;
  PyObject* value_ = nullptr;
  PyObject* traceback_ = nullptr;
};

Eigen::Vector3d toPoint(const py::handle& value, const char* what) {
  const Points a = Points::ensure(value);
  if (!a || a.ndim() != 1 || a.shape(0) != 3)
    throw py::value_error(std::string(what) + ": expected 3 numbers (x, y, z)");
  return {a.at(0), a.at(1), a.at(2)};
}

kinematics::Configuration toConfiguration(const py::handle& value, std::size_t dof) {
  const Points a = Points::ensure(value);
  if (!a || a.ndim() != 1 || static_cast<std::size_t>(a.shape(0)) != dof)
    throw py::value_error("q: expected an array of " + std::to_string(dof) +
                          " values (a length and a rotation per tube), got shape " +
                          (a ? std::to_string(a.size()) : std::string("none")));
  kinematics::Configuration q(static_cast<Eigen::Index>(dof));
  for (std::size_t i = 0; i < dof; ++i) q[static_cast<Eigen::Index>(i)] = a.at(i);
  return q;
}

py::array_t<double> pointArray(const std::vector<Eigen::Vector3d>& points) {
  py::array_t<double> out({static_cast<py::ssize_t>(points.size()), py::ssize_t{3}});
  auto w = out.mutable_unchecked<2>();
  for (std::size_t i = 0; i < points.size(); ++i)
    for (int k = 0; k < 3; ++k) w(static_cast<py::ssize_t>(i), k) = points[i][k];
  return out;
}

std::vector<Eigen::Vector3d> backbonePoints(const kinematics::KinematicModel& model,
                                            const kinematics::Configuration& q, double spacing) {
  std::vector<Eigen::Vector3d> points;
  for (const kinematics::BackbonePoint& p : model.backbone(q).sample(spacing))
    points.push_back(p.p_W);
  return points;
}

// A checked scene, its robot model (kinematics need no obstacles) and, made
// on first use, the Problems that plan it (one per problemKey).
class Scene {
 public:
  Scene(io::Scene scene, std::string text)
      : scene_(std::move(scene)), text_(std::move(text)), model_(io::robotModel(scene_)) {}

  static std::shared_ptr<Scene> fromFile(const std::string& path) {
    std::string text = readFile(path);
    io::Scene scene = io::parseScene(text, path);
    return std::make_shared<Scene>(std::move(scene), std::move(text));
  }
  static std::shared_ptr<Scene> fromText(const std::string& text, const std::string& path) {
    return std::make_shared<Scene>(io::parseScene(text, path), text);
  }

  const io::Scene& scene() const { return scene_; }
  const std::string& text() const { return text_; }
  const kinematics::KinematicModel& model() const { return *model_; }

  // The Problem of these planner options (the GIL must not be held: a
  // Problem may take long, building distance fields).
  std::shared_ptr<const evaluation::Problem> problem(const io::Scene& with) {
    const std::string key = problemKey(with.planner);
    const std::lock_guard<std::mutex> lock(mutex_);
    std::shared_ptr<const evaluation::Problem>& p = problems_[key];
    if (!p)
      p = std::make_shared<const evaluation::Problem>(with,
                                                      evaluation::environmentProblemOptions());
    return p;
  }
  std::shared_ptr<const evaluation::Problem> problem() { return problem(scene_); }

 private:
  io::Scene scene_;
  std::string text_;
  std::unique_ptr<const kinematics::KinematicModel> model_;
  std::mutex mutex_;
  std::map<std::string, std::shared_ptr<const evaluation::Problem>> problems_;
};

// A scene with a call's planner overrides: `overridden` is the scene's text
// with them merged into its `planner` block (cannula/__init__.py), parsed
// like any scene, or empty for none.
struct Planned {
  std::shared_ptr<const evaluation::Problem> problem;
  planner::PlannerOptions options;
};

Planned plannedFor(Scene& scene, const std::optional<std::string>& overridden) {
  Planned out;
  if (!overridden) {
    out.problem = scene.problem();
    out.options = out.problem->planner.options();
    return out;
  }
  const io::Scene with = io::parseScene(*overridden, scene.scene().file);
  out.problem = scene.problem(with);
  out.options = with.planner;
  // The problem's table of the robot, when it is the one these options
  // sample (the planner checks the key and otherwise builds its own).
  out.options.tip_table = out.problem->planner.options().tip_table;
  return out;
}

py::tuple plan(const std::shared_ptr<Scene>& scene, const py::handle& target_value,
               const std::optional<std::string>& overridden) {
  const Eigen::Vector3d target = toPoint(target_value, "target");
  Interrupt interrupt;
  std::string json;
  std::vector<Eigen::Vector3d> backbone;
  bool cancelled = false;
  {
    py::gil_scoped_release release;
    Planned planned = plannedFor(*scene, overridden);
    planned.options.cancel = interrupt.hook();
    const planner::Planner planner = planned.problem->plannerWith(planned.options);
    try {
      const planner::PlanResult result = planner.plan(target);
      json = io::planToJson(result, scene->scene().file);
      if (result.hasAttempt()) {
        // a free entry (CONTRACT section 7): the model at the entry the plan chose
        const std::unique_ptr<kinematics::KinematicModel> moved =
            planner::modelAtPlanEntry(planned.problem->model, planned.options.entry.get(), result);
        backbone = backbonePoints(moved ? *moved : planned.problem->model, result.q,
                                  planned.options.spacing);
      }
    } catch (const planner::Cancelled&) {
      cancelled = true;
    }
  }
  if (cancelled) {
    interrupt.raiseIfRequested();
    throw py::value_error("planning cancelled");
  }
  return py::make_tuple(json, pointArray(backbone));
}

// The rows of `cannula batch` (io::batchRowJson, jobs numbered scene by
// scene in target order) for these scenes, planned on `threads` threads;
// rows in job order whatever the thread count.
std::vector<std::string> batch(const std::vector<std::shared_ptr<Scene>>& scenes,
                               const std::vector<std::optional<std::string>>& overridden,
                               const std::vector<std::vector<Eigen::Vector3d>>& targets,
                               const std::vector<std::string>& names, unsigned threads,
                               const std::vector<std::string>& override_keys) {
  if (overridden.size() != scenes.size() || targets.size() != scenes.size() ||
      names.size() != scenes.size())
    throw py::value_error("batch: one override, target list and name per scene");
  struct Job {
    std::size_t scene, target_index, job;
  };
  std::vector<Job> jobs;
  for (std::size_t s = 0; s < scenes.size(); ++s)
    for (std::size_t t = 0; t < targets[s].size(); ++t) jobs.push_back({s, t, jobs.size()});
  std::vector<std::string> rows(jobs.size());
  Interrupt interrupt;
  bool cancelled = false;
  {
    py::gil_scoped_release release;
    std::vector<Planned> planned;
    std::vector<std::unique_ptr<planner::Planner>> planners;
    std::vector<std::string> flags;  // each scene's "planner" record, as `cannula batch` writes it
    for (std::size_t s = 0; s < scenes.size(); ++s) {
      planned.push_back(plannedFor(*scenes[s], overridden[s]));
      planned.back().options.cancel = interrupt.hook();
      planners.push_back(std::make_unique<planner::Planner>(
          planned.back().problem->plannerWith(planned.back().options)));
      const planner::PlannerOptions& o = planned.back().options;
      io::PlannerFlags f;
      f.method = planner::methodName(o.method);
      f.seed = o.seed;
      f.time_limit = o.time_limit;
      f.max_restarts = o.max_restarts;
      // the overrides the command line has too, in its order
      for (const char* key : {"seed", "time_limit", "max_restarts"})
        if (std::find(override_keys.begin(), override_keys.end(), key) != override_keys.end())
          f.overrides.push_back(key);
      flags.push_back(io::plannerFlagsJson(f));
    }
    if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
    threads = static_cast<unsigned>(
        std::min<std::size_t>(threads, std::max<std::size_t>(jobs.size(), 1)));
    std::atomic<std::size_t> next{0};
    std::atomic<bool> stop{false};
    std::mutex mutex;
    std::exception_ptr failure;
    auto work = [&] {
      while (!stop.load()) {
        const std::size_t i = next++;
        if (i >= jobs.size()) return;
        try {
          const Job& job = jobs[i];
          const planner::PlanResult result =
              planners[job.scene]->plan(targets[job.scene][job.target_index]);
          rows[i] = io::batchRowJson(result, names[job.scene], job.target_index, job.job,
                                     flags[job.scene]);
        } catch (...) {
          const std::lock_guard<std::mutex> lock(mutex);
          if (!failure) failure = std::current_exception();
          stop.store(true);
        }
      }
    };
    std::vector<std::thread> pool;
    for (unsigned t = 1; t < threads; ++t) pool.emplace_back(work);
    work();  // the calling thread too: it is the one that sees Ctrl-C
    for (std::thread& t : pool) t.join();
    if (failure) {
      try {
        std::rethrow_exception(failure);
      } catch (const planner::Cancelled&) {
        cancelled = true;
      }
    }
  }
  if (cancelled) {
    interrupt.raiseIfRequested();
    throw py::value_error("batch cancelled");
  }
  return rows;
}

py::array_t<double> signedDistances(const std::shared_ptr<Scene>& scene, const py::handle& value) {
  const Points a = Points::ensure(value);
  if (!a || a.ndim() != 2 || a.shape(1) != 3)
    throw py::value_error("points: expected an (n, 3) array");
  const auto n = a.shape(0);
  std::shared_ptr<const evaluation::Problem> problem;
  {
    py::gil_scoped_release release;
    problem = scene->problem();
  }
  const geometry::ObstacleSet& obstacles = problem->obstacles;
  const auto m = static_cast<py::ssize_t>(obstacles.size());
  py::array_t<double> out({n, m});
  auto r = a.unchecked<2>();
  double* d = out.mutable_data();
  {
    py::gil_scoped_release release;
    for (py::ssize_t i = 0; i < n; ++i)
      obstacles.signedDistances({r(i, 0), r(i, 1), r(i, 2)}, d + i * m);
  }
  return out;
}

}  // namespace

}  // namespace cannula::python

PYBIND11_MODULE(_cannula, m) {
  using namespace cannula;
  using namespace cannula::python;
  m.doc() = "cannula's C++ core (use the cannula package)";

  // cannula.InputError, a ValueError: bad input, its message naming the file and key.
  py::register_exception<InputError>(m, "InputError", PyExc_ValueError);

  m.def("planner_keys", &io::plannerKeys, "The keys a scene's planner block may hold.");

  py::class_<Scene, std::shared_ptr<Scene>>(m, "Scene")
      .def_static("from_file", &Scene::fromFile, py::arg("path"),
                  py::call_guard<py::gil_scoped_release>())
      .def_static("from_text", &Scene::fromText, py::arg("text"), py::arg("path"),
                  py::call_guard<py::gil_scoped_release>())
      .def_property_readonly("file", [](const Scene& s) { return s.scene().file; })
      .def_property_readonly("text", [](const Scene& s) { return s.text(); })
      .def_property_readonly("name", [](const Scene& s) { return s.scene().name; })
      .def_property_readonly("units", [](const Scene& s) { return s.scene().units; })
      .def_property_readonly("model", [](const Scene& s) { return s.scene().model; })
      .def_property_readonly("clearance", [](const Scene& s) { return s.scene().clearance; })
      .def_property_readonly("spacing", [](const Scene& s) { return s.scene().planner.spacing; })
      .def_property_readonly("tube_names",
                             [](const Scene& s) {
                               std::vector<std::string> names;
                               for (const kinematics::Tube& t : s.scene().tubes)
                                 names.push_back(t.name);
                               return names;
                             })
      .def_property_readonly("dof", [](const Scene& s) { return s.model().dof(); })
      .def_property_readonly("obstacle_names",
                             [](const Scene& s) {
                               std::vector<std::string> names;
                               for (const geometry::ObstacleSpec& o : s.scene().obstacles)
                                 names.push_back(o.name);
                               return names;
                             })
      .def_property_readonly("target",
                             [](const Scene& s) -> py::object {
                               if (!s.scene().target) return py::none();
                               return pointArray({*s.scene().target}).attr("reshape")(3);
                             })
      .def_property_readonly("targets",
                             [](const Scene& s) { return pointArray(io::batchTargets(s.scene())); })
      .def(
          "load",
          [](Scene& s) {
            py::gil_scoped_release release;
            s.problem();
          },
          "Loads the obstacles and builds what planning needs (done on first use otherwise).");

  m.def("plan", &plan, py::arg("scene"), py::arg("target"), py::arg("overridden"));
  m.def("batch", &batch, py::arg("scenes"), py::arg("overridden"), py::arg("targets"),
        py::arg("names"), py::arg("threads"), py::arg("override_keys"));
  m.def(
      "paper_scenes",
      [](std::uint64_t seed, int environments, int targets, const std::string& model) {
        evaluation::PaperProtocolOptions o;
        o.seed = seed;
        o.environments = environments;
        o.targets = targets;
        o.model = model;
        std::vector<std::pair<std::string, std::string>> out;
        for (const evaluation::PaperEnvironment& e : evaluation::paperEnvironments(o))
          out.emplace_back(e.name, evaluation::paperSceneJson(e, o));
        return out;
      },
      py::arg("seed"), py::arg("environments"), py::arg("targets"), py::arg("model"));
  m.def("signed_distances", &signedDistances, py::arg("scene"), py::arg("points"));

  m.def(
      "backbone",
      [](const std::shared_ptr<Scene>& s, const py::handle& q, std::optional<double> spacing) {
        const kinematics::Configuration c = toConfiguration(q, s->model().dof());
        return pointArray(
            backbonePoints(s->model(), c, spacing ? *spacing : s->scene().planner.spacing));
      },
      py::arg("scene"), py::arg("q"), py::arg("spacing") = py::none());
  m.def(
      "tip",
      [](const std::shared_ptr<Scene>& s, const py::handle& q) {
        const Eigen::Vector3d tip = s->model().tip(toConfiguration(q, s->model().dof()));
        return pointArray({tip}).attr("reshape")(3);
      },
      py::arg("scene"), py::arg("q"));
  m.def(
      "jacobian",
      [](const std::shared_ptr<Scene>& s, const py::handle& q) {
        const kinematics::Configuration c = toConfiguration(q, s->model().dof());
        const Eigen::MatrixXd J = s->model().tipJacobian(c, 1.0 / s->scene().unit_in_cm);
        return J;
      },
      py::arg("scene"), py::arg("q"));
}
