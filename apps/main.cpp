// The `cannula` command line: parses arguments, calls the library, prints.
#include <iostream>

#include "cannula/core/error.h"
#include "commands.h"

int main(int argc, char** argv) {
  CLI::App app{"cannula: motion planning for concentric tube robots (active cannulas)"};
  app.set_version_flag("--version", std::string("cannula ") + CANNULA_VERSION);
  app.require_subcommand(1);
  cannula::app::Run run;
  cannula::app::addPlanCommand(app, run);
  cannula::app::addExportCommand(app, run);
  cannula::app::addRenderCommand(app, run);
  cannula::app::addViewCommand(app, run);
  cannula::app::addBatchCommand(app, run);
  cannula::app::addEntriesCommand(app, run);
  cannula::app::addGenerateCommand(app, run);
  cannula::app::addReportCommand(app, run);
  cannula::app::addBenchCommand(app, run);
  if (argc > 1 && argv[1][0] != '-') {
    std::string names;
    bool known = false;
    for (const CLI::App* sub : app.get_subcommands({})) {
      known = known || sub->get_name() == argv[1];
      names += (names.empty() ? "" : ", ") + sub->get_name();
    }
    if (!known) {
      std::cerr << "cannula: unknown command '" << argv[1] << "' (expected one of: " << names
                << "; see --help)\n";
      return cannula::app::kExitBadInput;
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "cannula: " << e.what() << " (see --help)\n";
    return cannula::app::kExitBadInput;
  }
  try {
    return run();
  } catch (const cannula::InputError& e) {
    std::cerr << "cannula: " << e.what() << "\n";
    return cannula::app::kExitBadInput;
  } catch (const std::exception& e) {
    std::cerr << "cannula: internal error: " << e.what() << "\n";
    return 1;
  }
}
