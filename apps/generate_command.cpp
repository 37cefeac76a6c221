#include <iostream>

#include "cannula/evaluation/paper_protocol.h"
#include "commands.h"

namespace cannula::app {

namespace {

struct GenerateArgs {
  evaluation::PaperProtocolOptions options;
  std::string output;
  bool quiet = false;
};

int runGeneratePaper(const GenerateArgs& args) {
  const std::vector<std::string> files = evaluation::writePaperProtocol(args.options, args.output);
  if (!args.quiet)
    std::cerr << "cannula generate paper: " << files.size() - 1 << " scenes of "
              << args.options.targets << " targets (seed " << args.options.seed << ") and "
              << files.back() << "\n";
  return kExitOk;
}

}  // namespace

void addGenerateCommand(CLI::App& app, Run& run) {
  CLI::App* cmd = app.add_subcommand("generate", "Generate benchmark scenes");
  cmd->require_subcommand(1);
  auto args = std::make_shared<GenerateArgs>();
  CLI::App* paper = cmd->add_subcommand(
      "paper",
      "The seed paper's protocol: environments of 6 random spheres in a 20 cm cube, tubes "
      "r = 10, 5, 2 cm, random targets in a box outside the obstacles; scenes and a manifest.txt");
  paper->add_option("--seed", args->options.seed, "Seed of every random draw (and planner.seed)");
  paper->add_option("-o,--output", args->output, "Folder to write into (created if missing)")
      ->required();
  paper->add_option("--targets", args->options.targets, "Targets per environment (default 100)")
      ->check(CLI::Range(1, 1000000));
  paper
      ->add_option("--environments", args->options.environments,
                   "Number of environments (default 5, at most 26)")
      ->check(CLI::Range(1, 26));
  paper
      ->add_option("--model", args->options.model,
                   "robot.model of the scenes: circular (the paper's tubes, default) or bending "
                   "(the physical variant: the same spheres and targets, a nitinol three-tube set "
                   "whose exposed lengths have the paper's range; docs/models.md)")
      ->check(CLI::IsMember({"circular", "bending"}));
  paper->add_flag("-q,--quiet", args->quiet, "No summary on standard error");
  paper->callback([args, &run] { run = [args] { return runGeneratePaper(*args); }; });
}

}  // namespace cannula::app
