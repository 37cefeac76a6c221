#include "progress.h"

#include <cmath>
#include <cstdio>
#include <iostream>

namespace cannula::app {

std::string duration(double s) {
  if (!std::isfinite(s) || s < 0) return "--";
  const long t = std::lround(s);
  char buf[32];
  if (t >= 3600)
    std::snprintf(buf, sizeof buf, "%ldh%02ldm", t / 3600, (t / 60) % 60);
  else if (t >= 60)
    std::snprintf(buf, sizeof buf, "%ldm%02lds", t / 60, t % 60);
  else
    std::snprintf(buf, sizeof buf, "%lds", t);
  return buf;
}

void ProgressPrinter::operator()(const evaluation::BatchProgress& p) {
  const bool last = p.done == p.total;
  if (!last && p.elapsed_s - shown_ < (terminal_ ? 0.2 : kLineInterval)) return;
  shown_ = p.elapsed_s;
  const double rate = p.elapsed_s > 0 ? p.done / p.elapsed_s : 0.0;
  const double eta = rate > 0 ? (p.total - p.done) / rate : NAN;
  const double fraction = p.total > 0 ? double(p.done) / p.total : 1.0;
  char text[200];
  std::snprintf(text, sizeof text, "%zu/%zu %s (%.0f%%), %zu failed, %.2f %s/s, ETA %s", p.done,
                p.total, noun_.c_str(), 100.0 * fraction, p.failed, rate, noun_.c_str(),
                duration(eta).c_str());
  if (terminal_) {
    constexpr int kWidth = 30;
    const int filled = static_cast<int>(fraction * kWidth);
    std::cerr << "\r[" << std::string(filled, '#') << std::string(kWidth - filled, '.') << "] "
              << text << "\033[K" << (last ? "\n" : "") << std::flush;
  } else {
    std::cerr << command_ << ": " << text << "\n" << std::flush;
  }
}

}  // namespace cannula::app
