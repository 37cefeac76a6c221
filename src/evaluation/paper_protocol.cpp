#include "cannula/evaluation/paper_protocol.h"

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <random>
#include <stdexcept>

#include "cannula/core/error.h"
#include "cannula/io/plan_io.h"

namespace cannula::evaluation {

namespace {

using Ordered = nlohmann::ordered_json;

const Eigen::Vector3d kStart(10.0, 10.0, 0.0);

// Uniform in [0, 1) from the top 53 bits: the same on every standard library.
double uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }
double uniform(std::mt19937_64& rng, double lo, double hi) {
  return lo + (hi - lo) * uniform01(rng);
}
double round4(double v) { return std::round(v * 1e4) / 1e4; }
Eigen::Vector3d round4(const Eigen::Vector3d& v) {
  return {round4(v.x()), round4(v.y()), round4(v.z())};
}
Ordered vec(const Eigen::Vector3d& v) { return Ordered::array({v.x(), v.y(), v.z()}); }

}  // namespace

std::vector<PaperEnvironment> paperEnvironments(const PaperProtocolOptions& options) {
  if (options.environments < 1 || options.environments > 26)
    throwInputError("", "--environments", "expected 1 to 26");
  if (options.targets < 1) throwInputError("", "--targets", "expected at least 1");
  if (options.spheres < 1) throwInputError("", "spheres", "expected at least 1");
  const double scale = options.spheres == kPaperSpheres
                           ? 1.0
                           : std::cbrt(static_cast<double>(kPaperSpheres) / options.spheres);
  std::vector<PaperEnvironment> out;
  for (int e = 0; e < options.environments; ++e) {
    std::seed_seq seq{static_cast<std::uint32_t>(options.seed & 0xffffffffu),
                      static_cast<std::uint32_t>(options.seed >> 32),
                      static_cast<std::uint32_t>(e)};
    std::mt19937_64 rng(seq);
    PaperEnvironment env;
    env.name = std::string("paper-") + static_cast<char>('a' + e);
    // Spheres: centres in the central column above the start, where paths
    // run; none may swallow or crowd the insertion point.
    while (static_cast<int>(env.centers.size()) < options.spheres) {
      const Eigen::Vector3d c = round4(Eigen::Vector3d(
          uniform(rng, 4.0, 16.0), uniform(rng, 4.0, 16.0), uniform(rng, 3.0, 17.5)));
      const double r = round4(scale * uniform(rng, kPaperRadiusMin, kPaperRadiusMax));
      if ((c - kStart).norm() - r < kPaperStartKeepOut) continue;
      env.centers.push_back(c);
      env.radii.push_back(r);
    }
    // Target box: a 5 cm cube in the upper middle of the workspace.
    env.box_min = round4(
        Eigen::Vector3d(uniform(rng, 5.0, 10.0), uniform(rng, 5.0, 10.0), uniform(rng, 8.0, 13.0)));
    env.box_max = env.box_min + Eigen::Vector3d::Constant(kPaperBoxSide);
    const long max_draws = 1000L * options.targets;
    for (long draw = 0; static_cast<int>(env.targets.size()) < options.targets; ++draw) {
      if (draw == max_draws)
        throw std::runtime_error(env.name + ": target box is filled by obstacles");
      Eigen::Vector3d p;
      for (int k = 0; k < 3; ++k) p[k] = uniform(rng, env.box_min[k], env.box_max[k]);
      p = round4(p);
      bool inside = false;
      for (std::size_t s = 0; s < env.centers.size(); ++s)
        inside = inside || (p - env.centers[s]).norm() <= env.radii[s];
      if (inside) {
        ++env.rejected;
      } else {
        env.targets.push_back(p);
      }
    }
    out.push_back(std::move(env));
  }
  return out;
}

std::string paperSceneJson(const PaperEnvironment& env, const PaperProtocolOptions& options) {
  Ordered j;
  j["name"] = env.name;
  j["units"] = "cm";
  Ordered tubes = Ordered::array();
  const char* names[] = {"outer", "middle", "inner"};
  const double radii[] = {10.0, 5.0, 2.0};
  const bool physical = options.model != "circular";
  for (int i = 0; i < 3; ++i) {
    if (!physical) {
      tubes.push_back(
          {{"name", names[i]}, {"radius_of_curvature", radii[i]}, {"max_length", kPaperMaxLength}});
      continue;
    }
    // The nitinol set (docs/models.md): lengths 20, 40, 60 cm give every
    // exposed length the paper's range [0, 20]; the outer tube is curved
    // along its whole length, the others along their last 20 cm.
    const NitinolTube& t = kPaperNitinolSet[i];
    tubes.push_back({{"name", names[i]},
                     {"length", t.length},
                     {"curved_length", t.curved_length},
                     {"radius_of_curvature", radii[i]},
                     {"outer_diameter", t.outer_diameter},
                     {"inner_diameter", t.inner_diameter},
                     {"youngs_modulus", kNitinolYoungsModulus}});
  }
  j["robot"] =
      physical ? Ordered{{"model", options.model}, {"tubes", tubes}} : Ordered{{"tubes", tubes}};
  j["start"] = {
      {"position", vec(kStart)}, {"direction", {0.0, 0.0, 1.0}}, {"reference", {1.0, 0.0, 0.0}}};
  j["clearance"] = 0.0;
  Ordered obstacles = Ordered::array();
  for (std::size_t s = 0; s < env.centers.size(); ++s)
    obstacles.push_back({{"type", "sphere"},
                         {"name", "sphere-" + std::to_string(s + 1)},
                         {"center", vec(env.centers[s])},
                         {"radius", env.radii[s]}});
  j["obstacles"] = obstacles;
  Ordered targets = Ordered::array();
  for (const Eigen::Vector3d& t : env.targets) targets.push_back(vec(t));
  j["targets"] = targets;
  j["planner"] = {{"method", "paper"},
                  {"tolerance", 0.3},
                  {"spacing", 0.5},
                  {"restarts", 10},
                  {"seed", options.seed}};
  // One key per line, one target per line: readable and diff-friendly.
  std::string text = "{\n";
  bool first = true;
  for (const auto& [key, value] : j.items()) {
    text += first ? "" : ",\n";
    first = false;
    if (key == "targets" || key == "obstacles" || key == "robot") {
      const Ordered& list = key == "robot" ? value["tubes"] : value;
      const std::string model = key == "robot" && value.contains("model")
                                    ? "\"model\": " + value["model"].dump() + ", "
                                    : "";
      text += "  \"" + key + "\": " + (key == "robot" ? "{" + model + "\"tubes\": [\n" : "[\n");
      for (std::size_t i = 0; i < list.size(); ++i)
        text += "    " + list[i].dump() + (i + 1 < list.size() ? ",\n" : "\n");
      text += key == "robot" ? "  ]}" : "  ]";
    } else {
      text += "  \"" + key + "\": " + value.dump();
    }
  }
  return text + "\n}\n";
}

std::vector<std::string> writePaperProtocol(const PaperProtocolOptions& options,
                                            const std::string& dir) {
  const std::vector<PaperEnvironment> envs = paperEnvironments(options);
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throwInputError(dir, "", "cannot create folder: " + ec.message());
  std::vector<std::string> written;
  std::string manifest = "# cannula generate paper --seed " + std::to_string(options.seed) + " (" +
                         std::to_string(options.targets) + " targets per environment)\n";
  for (const PaperEnvironment& env : envs) {
    const std::string path = (std::filesystem::path(dir) / (env.name + ".json")).string();
    writeFileAtomically(path, paperSceneJson(env, options));
    written.push_back(path);
    manifest += env.name + ".json\n";
  }
  const std::string path = (std::filesystem::path(dir) / "manifest.txt").string();
  writeFileAtomically(path, manifest);
  written.push_back(path);
  return written;
}

}  // namespace cannula::evaluation
