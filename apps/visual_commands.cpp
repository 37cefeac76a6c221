// `cannula export` (plan as surface meshes) and `cannula render` (SVG figure).
#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <memory>

#include "cannula/core/error.h"
#include "cannula/evaluation/problem.h"
#include "cannula/io/plan_io.h"
#include "cannula/planner/entry_space.h"
#include "cannula/visual/figure.h"
#include "cannula/visual/mesh_export.h"
#include "cannula/visual/plan_page.h"
#include "commands.h"

namespace cannula::app {

namespace {

// Export and render never plan: no distance fields are built for them.
const evaluation::ProblemOptions kNoFields = [] {
  evaluation::ProblemOptions o;
  o.distance_fields = false;
  o.global_stage = false;
  o.field_cache = false;
  return o;
}();

struct ExportArgs {
  std::string plan, scene, output;
  bool backbone = false, obstacles = false, split = false, quiet = false;
  std::size_t cloud_points = visual::ExportOptions{}.max_cloud_points;
};

struct RenderArgs {
  std::string plan, scene, output;
};

struct ViewArgs {
  std::string plan, scene, output;
  std::size_t max_triangles = visual::PageOptions{}.max_obstacle_triangles;
  bool quiet = false;
};

const char* formatName(visual::MeshFormat format) {
  switch (format) {
    case visual::MeshFormat::kPly:
      return "PLY";
    case visual::MeshFormat::kStl:
      return "STL";
    case visual::MeshFormat::kObj:
      return "OBJ";
    case visual::MeshFormat::kVtk:
      return "VTK";
  }
  return "";
}

int runExport(const ExportArgs& args) {
  const auto format = visual::formatFromPath(args.output);
  if (!format)
    throwInputError(
        "", "-o",
        "unknown extension of \"" + args.output + "\" (expected .ply, .stl, .obj or .vtk)");
  if (args.backbone && !visual::formatHasLines(*format))
    throwInputError("", "--backbone",
                    std::string(formatName(*format)) +
                        " holds triangles only, not lines: write the backbone to a "
                        ".vtk or .obj file");
  const planner::PlanResult plan = io::loadPlan(args.plan);
  const std::unique_ptr<evaluation::Problem> problem =
      evaluation::loadProblem(args.scene, kNoFields);
  // A free entry's plan is drawn at the pose it used.
  const std::unique_ptr<kinematics::KinematicModel> moved =
      planner::modelAtPlanEntry(problem->model, problem->scene.planner.entry.get(), plan);
  const visual::PlanView view = visual::makePlanView(
      problem->scene, moved ? *moved : problem->model, problem->obstacles, plan, args.plan);
  visual::ExportOptions options;
  options.backbone = args.backbone;
  options.obstacles = args.obstacles;
  options.max_cloud_points = args.cloud_points;
  std::vector<std::string> skipped, warnings;
  const auto objects = visual::exportObjects(view, options, args.plan, &skipped, &warnings);
  const auto files =
      visual::exportFiles(args.output, objects, *format, problem->scene.units, args.split);
  for (const auto& [path, content] : files) io::writeFileAtomically(path, content);
  // Said even with --quiet: the file does not hold everything asked for.
  for (const std::string& line : warnings) std::cerr << "cannula: warning: " << line << "\n";
  for (const std::string& name : skipped)
    std::cerr << "cannula: note: obstacle " << name << " has no surface to export (skipped)\n";
  if (!args.quiet) {
    std::cerr << "cannula: wrote "
              << (files.size() == 1 ? files[0].first : std::to_string(files.size()) + " files")
              << " (" << formatName(*format) << ", " << problem->scene.units << "):";
    for (std::size_t i = 0; i < objects.size(); ++i) {
      std::cerr << (i ? "," : "") << " " << objects[i].name << " ("
                << (objects[i].mesh.triangles.empty()
                        ? std::to_string(objects[i].polyline.size()) + " points"
                        : std::to_string(objects[i].mesh.triangles.size()) + " triangles")
                << ")";
    }
    std::cerr << "\n";
    if (files.size() > 1)
      for (const auto& file : files) std::cerr << "  " << file.first << "\n";
  }
  return kExitOk;
}

int runRender(const RenderArgs& args) {
  checkSvgOutput(args.output, "-o");
  const planner::PlanResult plan = io::loadPlan(args.plan);
  const std::unique_ptr<evaluation::Problem> problem =
      evaluation::loadProblem(args.scene, kNoFields);
  // A free entry's plan is drawn at the pose it used.
  const std::unique_ptr<kinematics::KinematicModel> moved =
      planner::modelAtPlanEntry(problem->model, problem->scene.planner.entry.get(), plan);
  const visual::PlanView view = visual::makePlanView(
      problem->scene, moved ? *moved : problem->model, problem->obstacles, plan, args.plan);
  io::writeFileAtomically(args.output, visual::renderFigure(view));
  return kExitOk;
}

int runView(const ViewArgs& args) {
  checkHtmlOutput(args.output, "-o");
  const visual::ThreeJs js = viewLibrary();
  const planner::PlanResult plan = io::loadPlan(args.plan);
  const std::unique_ptr<evaluation::Problem> problem =
      evaluation::loadProblem(args.scene, kNoFields);
  const visual::PlanView view =
      visual::makePlanView(problem->scene, problem->model, problem->obstacles, plan, args.plan);
  visual::PageOptions options;
  options.max_obstacle_triangles = args.max_triangles;
  visual::PageSummary summary;
  io::writeFileAtomically(args.output,
                          visual::renderPlanPage(view, args.plan, js, options, &summary));
  for (const std::string& note : summary.notes) std::cerr << "cannula: note: " << note << "\n";
  if (!args.quiet)
    std::cerr << "cannula: wrote " << args.output << " (" << summary.triangles
              << " triangles; open it in a browser, it needs no network)\n";
  return kExitOk;
}

}  // namespace

void checkHtmlOutput(const std::string& path, const std::string& option) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext != ".html" && ext != ".htm")
    throwInputError("", option, "expected a .html file name, got \"" + path + "\"");
}

visual::ThreeJs viewLibrary() {
  const char* folder = std::getenv("CANNULA_THREE_JS");
  return visual::loadThreeJs(folder != nullptr && *folder != '\0' ? std::string(folder)
                                                                  : visual::defaultThreeJsFolder());
}

void checkSvgOutput(const std::string& path, const std::string& option) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext != ".svg") throwInputError("", option, "expected a .svg file name, got \"" + path + "\"");
}

void addExportCommand(CLI::App& app, Run& run) {
  auto args = std::make_shared<ExportArgs>();
  CLI::App* cmd = app.add_subcommand(
      "export",
      "Write a plan's tubes (closed surfaces, each its outer diameter or a visible default) as a "
      "mesh in the scene's units, for 3D Slicer or ParaView; the format follows -o's extension "
      "(.ply binary, .stl binary, .obj, .vtk legacy polydata). Exit 0 written, 2 bad input.");
  cmd->add_option("plan", args->plan, "Plan file (JSON, as written by `cannula plan`)")->required();
  cmd->add_option("--scene", args->scene, "The scene the plan was made for")->required();
  cmd->add_option("-o,--output", args->output, "Mesh file: .ply, .stl, .obj or .vtk")->required();
  cmd->add_flag("--backbone", args->backbone,
                "Add the backbone as a polyline (.vtk and .obj only)");
  cmd->add_flag("--obstacles", args->obstacles,
                "Add the obstacles (spheres tessellated, file meshes as loaded, after units and "
                "transform; a point cloud as one object of a 24-triangle sphere of its radius per "
                "point, at most --cloud-points of them); an obstacle without a surface (octree) "
                "is skipped with a note");
  cmd->add_option("--cloud-points", args->cloud_points,
                  "Most points of one point cloud exported with --obstacles; a larger cloud is "
                  "exported as an even subsample, with a warning naming it")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{1}, std::size_t{10000000}));
  cmd->add_flag("--split", args->split, "One file per object: STEM.NAME.EXT beside -o");
  cmd->add_flag("-q,--quiet", args->quiet, "No summary on standard error");
  cmd->callback([args, &run] { run = [args] { return runExport(*args); }; });
}

void addRenderCommand(CLI::App& app, Run& run) {
  auto args = std::make_shared<RenderArgs>();
  CLI::App* cmd = app.add_subcommand(
      "render",
      "Draw a plan as a self-contained SVG figure: top, front, side and oblique views of the "
      "obstacles, tubes, start, target and tip, with scale bars and the plan's numbers. "
      "Exit 0 written, 2 bad input.");
  cmd->add_option("plan", args->plan, "Plan file (JSON, as written by `cannula plan`)")->required();
  cmd->add_option("--scene", args->scene, "The scene the plan was made for")->required();
  cmd->add_option("-o,--output", args->output, "Figure file (.svg)")->required();
  cmd->callback([args, &run] { run = [args] { return runRender(*args); }; });
}

void addViewCommand(CLI::App& app, Run& run) {
  auto args = std::make_shared<ViewArgs>();
  CLI::App* cmd = app.add_subcommand(
      "view",
      "Write a plan as one self-contained HTML page with an interactive 3D view (three.js, "
      "inlined: it works offline): the obstacles with a visibility toggle each, the tubes at "
      "their diameters, the backbone, target and tolerance sphere, entry and tip, and the "
      "plan's numbers; orbit, zoom and pan with the mouse. Exit 0 written, 2 bad input.");
  cmd->add_option("plan", args->plan, "Plan file (JSON, as written by `cannula plan`)")->required();
  cmd->add_option("--scene", args->scene, "The scene the plan was made for")->required();
  cmd->add_option("-o,--output", args->output, "Page file (.html)")->required();
  cmd->add_option("--max-triangles", args->max_triangles,
                  "Most triangles drawn for all obstacles together; larger surfaces are "
                  "decimated (vertex clustering) to their share, and the page says so")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{1000}, std::size_t{50000000}));
  cmd->add_flag("-q,--quiet", args->quiet, "No summary on standard error");
  cmd->callback([args, &run] { run = [args] { return runView(*args); }; });
}

}  // namespace cannula::app
