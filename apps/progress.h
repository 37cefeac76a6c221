// The progress line of long-running commands (batch, entries), on stderr: a
// redrawn bar on a terminal, a plain line every 10 s otherwise (logs, Slurm
// output files).
#pragma once

#include <string>

#include "cannula/evaluation/batch.h"

namespace cannula::app {

/// "1h02m", "3m05s", "42s"; "--" for a negative or non-finite time.
std::string duration(double s);

class ProgressPrinter {
 public:
  /// `command`: the plain lines' prefix ("cannula batch"); `noun`: what is
  /// counted ("targets").
  ProgressPrinter(bool terminal, std::string command = "cannula batch",
                  std::string noun = "targets")
      : terminal_(terminal), command_(std::move(command)), noun_(std::move(noun)) {}

  void operator()(const evaluation::BatchProgress& p);

 private:
  static constexpr double kLineInterval = 10.0;
  bool terminal_;
  std::string command_, noun_;
  double shown_ = -1e9;
};

}  // namespace cannula::app
