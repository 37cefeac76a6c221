#include <filesystem>
#include <iostream>

#include "cannula/core/error.h"
#include "cannula/evaluation/report.h"
#include "cannula/io/plan_io.h"
#include "commands.h"

namespace cannula::app {

namespace {

struct ReportArgs {
  std::vector<std::string> results;
  std::string folder;
  std::string markdown;
  std::string csv;
  std::string svg;
  bool quiet = false;
};

int runReport(const ReportArgs& args) {
  std::vector<io::ResultRow> rows;
  for (const std::string& file : args.results) {
    io::ResultsFile f = io::readResults(file, /*drop_torn_tail=*/false);
    if (f.rows.empty()) throwInputError(file, "", "holds no result rows");
    for (io::ResultRow& r : f.rows) rows.push_back(std::move(r));
  }
  const evaluation::Report report =
      evaluation::buildReport(rows, args.results.size() == 1 ? args.results[0] : "");
  std::string markdown = args.markdown, csv = args.csv, svg = args.svg;
  if (!args.folder.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(args.folder, ec);
    if (ec) throwInputError(args.folder, "", "cannot create folder: " + ec.message());
    const std::filesystem::path dir(args.folder);
    if (markdown.empty()) markdown = (dir / "report.md").string();
    if (csv.empty()) csv = (dir / "report.csv").string();
    if (svg.empty()) svg = (dir / "report-times.svg").string();
  }
  if (!markdown.empty()) io::writeFileAtomically(markdown, evaluation::reportMarkdown(report));
  if (!csv.empty()) io::writeFileAtomically(csv, evaluation::reportCsv(report));
  if (!svg.empty()) io::writeFileAtomically(svg, evaluation::reportSvg(report));
  if (!args.quiet) {
    std::cout << evaluation::reportText(report) << std::flush;
    for (const std::string& f : {markdown, csv, svg})
      if (!f.empty()) std::cerr << "cannula report: wrote " << f << "\n";
  }
  return kExitOk;
}

}  // namespace

void addReportCommand(CLI::App& app, Run& run) {
  auto args = std::make_shared<ReportArgs>();
  CLI::App* cmd = app.add_subcommand(
      "report",
      "Per-scene statistics of batch results (the paper's Table I: median, mean, sd of time; "
      "success rate; plus cost and clearance) as a table, Markdown, CSV and an SVG figure");
  cmd->add_option("results", args->results, "Results files (JSON Lines from cannula batch)")
      ->required();
  cmd->add_option("-o,--output", args->folder,
                  "Folder for report.md, report.csv and report-times.svg (created if missing)");
  cmd->add_option("--markdown", args->markdown, "Write the Markdown table here");
  cmd->add_option("--csv", args->csv, "Write the CSV table here");
  cmd->add_option("--svg", args->svg, "Write the SVG figure of time distributions here");
  cmd->add_flag("-q,--quiet", args->quiet, "Print nothing (files only)");
  cmd->callback([args, &run] { run = [args] { return runReport(*args); }; });
}

}  // namespace cannula::app
