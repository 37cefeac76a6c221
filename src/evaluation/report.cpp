#include "cannula/evaluation/report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>

#include "cannula/core/error.h"
#include "cannula/core/xml.h"

namespace cannula::evaluation {

namespace {

std::string format(const char* fmt, double v) {
  if (!std::isfinite(v)) return "";
  char buf[64];
  std::snprintf(buf, sizeof buf, fmt, v);
  return buf;
}

std::string orDash(const std::string& s) { return s.empty() ? "-" : s; }

std::string percent(const SceneReport& s) {
  return s.targets == 0 ? "" : format("%.1f%%", 100.0 * s.successRate());
}

struct Column {
  const char* header;
  std::string (*cell)(const SceneReport&);
};

const std::vector<Column>& columns() {
  static const std::vector<Column> c = {
      {"scene", [](const SceneReport& s) { return s.label; }},
      {"model", [](const SceneReport& s) { return s.model; }},
      {"targets", [](const SceneReport& s) { return std::to_string(s.targets); }},
      {"success", [](const SceneReport& s) { return percent(s); }},
      {"time median (s)", [](const SceneReport& s) { return format("%.3f", s.time.median); }},
      {"time mean (s)", [](const SceneReport& s) { return format("%.3f", s.time.mean); }},
      {"time sd (s)", [](const SceneReport& s) { return format("%.3f", s.time.sd); }},
      {"time max (s)", [](const SceneReport& s) { return format("%.3f", s.time.max); }},
      {"cost median", [](const SceneReport& s) { return format("%.4g", s.cost.median); }},
      {"cost mean", [](const SceneReport& s) { return format("%.4g", s.cost.mean); }},
      {"clearance median", [](const SceneReport& s) { return format("%.3f", s.clearance.median); }},
      {"clearance min", [](const SceneReport& s) { return format("%.3f", s.clearance.min); }},
  };
  return c;
}

std::vector<const SceneReport*> tableRows(const Report& r) {
  std::vector<const SceneReport*> rows;
  for (const SceneReport& s : r.scenes) rows.push_back(&s);
  for (const SceneReport& s : r.models) rows.push_back(&s);
  if (r.scenes.size() > 1) rows.push_back(&r.all);
  return rows;
}

void finish(SceneReport& s, const std::vector<double>& costs,
            const std::vector<double>& clearances) {
  s.time = sampleStats(s.times);
  s.cost = sampleStats(costs);
  s.clearance = sampleStats(clearances);
}

std::string csvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

}  // namespace

Report buildReport(const std::vector<io::ResultRow>& rows, const std::string& where) {
  Report report;
  std::map<std::string, std::size_t> index, model_index;
  std::vector<std::vector<double>> costs, clearances, model_costs, model_clearances;
  std::vector<double> all_costs, all_clearances;
  std::set<std::pair<std::string, std::string>> seen;
  for (const io::ResultRow& row : rows) {
    std::ostringstream id;
    if (row.target_index >= 0) {
      id << "target " << row.target_index;
    } else {
      id.precision(17);
      id << "target at " << row.target.x() << "," << row.target.y() << "," << row.target.z();
    }
    if (!seen.emplace(row.scene, id.str()).second)
      throwInputError(
          where, "",
          "two rows for " + id.str() + " of " + row.scene + " (was a results file given twice?)");
    auto [it, added] = index.emplace(row.scene, report.scenes.size());
    if (added) {
      report.scenes.emplace_back();
      report.scenes.back().scene = row.scene;
      report.scenes.back().model = row.model;
      costs.emplace_back();
      clearances.emplace_back();
    }
    SceneReport& scene = report.scenes[it->second];
    if (scene.model != row.model) scene.model = "mixed";
    auto [m, model_added] = model_index.emplace(row.model, report.models.size());
    if (model_added) {
      report.models.emplace_back();
      report.models.back().scene = report.models.back().label = "all " + row.model;
      report.models.back().model = row.model;
      model_costs.emplace_back();
      model_clearances.emplace_back();
    }
    if (row.success) {
      model_costs[m->second].push_back(row.cost);
      model_clearances[m->second].push_back(row.min_clearance);
    }
    for (SceneReport* s : {&scene, &report.models[m->second], &report.all}) {
      ++s->targets;
      s->succeeded += row.success ? 1 : 0;
      s->times.push_back(row.time_s);
      s->success.push_back(row.success);
    }
    if (row.success) {
      costs[it->second].push_back(row.cost);
      clearances[it->second].push_back(row.min_clearance);
      all_costs.push_back(row.cost);
      all_clearances.push_back(row.min_clearance);
    }
  }
  std::map<std::string, int> stems;
  for (const SceneReport& s : report.scenes)
    ++stems[std::filesystem::path(s.scene).stem().string()];
  for (std::size_t i = 0; i < report.scenes.size(); ++i) {
    SceneReport& s = report.scenes[i];
    const std::string stem = std::filesystem::path(s.scene).stem().string();
    s.label = stems[stem] == 1 && !stem.empty() ? stem : s.scene;
    finish(s, costs[i], clearances[i]);
  }
  report.all.scene = report.all.label = "all";
  finish(report.all, all_costs, all_clearances);
  for (std::size_t i = 0; i < report.models.size(); ++i)
    finish(report.models[i], model_costs[i], model_clearances[i]);
  if (report.models.size() > 1) {
    report.all.model.clear();
  } else {
    report.all.model = report.models.empty() ? "" : report.models.front().model;
    report.models.clear();  // one model: the "all" row says it
  }
  return report;
}

std::string reportText(const Report& report) {
  const auto& cols = columns();
  const auto rows = tableRows(report);
  std::vector<std::size_t> width;
  for (const Column& c : cols) {
    std::size_t w = std::string(c.header).size();
    for (const SceneReport* r : rows) w = std::max(w, orDash(c.cell(*r)).size());
    width.push_back(w);
  }
  std::ostringstream out;
  auto line = [&](auto cell) {
    for (std::size_t i = 0; i < cols.size(); ++i) {
      const std::string text = cell(i);
      const std::string pad(width[i] - text.size(), ' ');
      out << (i ? "  " : "") << (i == 0 ? text + pad : pad + text);
    }
    out << "\n";
  };
  line([&](std::size_t i) { return std::string(cols[i].header); });
  line([&](std::size_t i) { return std::string(width[i], '-'); });
  for (const SceneReport* r : rows) line([&](std::size_t i) { return orDash(cols[i].cell(*r)); });
  return out.str();
}

std::string reportMarkdown(const Report& report) {
  const auto& cols = columns();
  std::ostringstream out;
  out << "|";
  for (const Column& c : cols) out << " " << c.header << " |";
  out << "\n|";
  for (std::size_t i = 0; i < cols.size(); ++i) out << (i == 0 ? " --- |" : " ---: |");
  out << "\n";
  for (const SceneReport* r : tableRows(report)) {
    out << "|";
    for (const Column& c : cols) {
      std::string cell = orDash(c.cell(*r));
      const bool total =
          r == &report.all || std::any_of(report.models.begin(), report.models.end(),
                                          [&](const SceneReport& m) { return &m == r; });
      if (total) cell = "**" + cell + "**";
      std::string escaped;
      for (char ch : cell) escaped += ch == '|' ? std::string("\\|") : std::string(1, ch);
      out << " " << escaped << " |";
    }
    out << "\n";
  }
  out << "\nTimes are wall-clock seconds per target (all targets); cost and clearance "
         "(scene units) are over successful targets; sd is the sample standard deviation.\n";
  return out.str();
}

std::string reportCsv(const Report& report) {
  std::ostringstream out;
  out << "scene,targets,succeeded,success_rate,time_median_s,time_mean_s,time_sd_s,time_min_s,"
         "time_max_s,cost_median,cost_mean,cost_sd,clearance_median,clearance_min,model\n";
  auto g = [](double v) { return format("%.9g", v); };
  for (const SceneReport* r : tableRows(report)) {
    out << csvField(r->scene) << "," << r->targets << "," << r->succeeded << ","
        << g(r->successRate()) << "," << g(r->time.median) << "," << g(r->time.mean) << ","
        << g(r->time.sd) << "," << g(r->time.min) << "," << g(r->time.max) << ","
        << g(r->cost.median) << "," << g(r->cost.mean) << "," << g(r->cost.sd) << ","
        << g(r->clearance.median) << "," << g(r->clearance.min) << "," << csvField(r->model)
        << "\n";
  }
  return out.str();
}

std::string reportSvg(const Report& report) {
  const std::size_t k = std::max<std::size_t>(report.scenes.size(), 1);
  const double left = 78, right = 24, top = 48, bottom = 76, column = 120, height = 440;
  const double width = std::max(480.0, left + right + column * static_cast<double>(k));
  const double plot_w = width - left - right, plot_h = height - top - bottom;

  double lo = INFINITY, hi = 0;
  for (double t : report.all.times)
    if (t > 0 && std::isfinite(t)) lo = std::min(lo, t), hi = std::max(hi, t);
  if (!(hi > 0)) lo = 0.1, hi = 1.0;
  double dlo = std::floor(std::log10(lo)), dhi = std::ceil(std::log10(hi));
  if (dhi <= dlo) dhi = dlo + 1;
  auto y = [&](double t) {
    const double v = std::log10(std::max(t, std::pow(10.0, dlo)));
    return top + plot_h * (1.0 - (v - dlo) / (dhi - dlo));
  };
  auto num = [](double v) { return format("%.2f", v); };

  std::ostringstream out;
  out << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << num(width) << "\" height=\""
      << num(height) << "\" viewBox=\"0 0 " << num(width) << " " << num(height)
      << "\" font-family=\"Helvetica, Arial, sans-serif\" font-size=\"12\">\n"
      << "<title>Planning time per target, by scene</title>\n"
      << "<rect x=\"0\" y=\"0\" width=\"" << num(width) << "\" height=\"" << num(height)
      << "\" fill=\"white\"/>\n"
      << "<text x=\"" << num(width / 2) << "\" y=\"24\" text-anchor=\"middle\" font-size=\"15\">"
      << "Planning time per target</text>\n";
  // Decade grid with 2 and 5 minor lines.
  for (double d = dlo; d <= dhi + 1e-9; d += 1.0) {
    const double t = std::pow(10.0, d);
    out << "<line x1=\"" << num(left) << "\" x2=\"" << num(width - right) << "\" y1=\"" << num(y(t))
        << "\" y2=\"" << num(y(t)) << "\" stroke=\"#bbbbbb\" stroke-width=\"1\"/>\n"
        << "<text x=\"" << num(left - 6) << "\" y=\"" << num(y(t) + 4) << "\" text-anchor=\"end\">"
        << format("%g", t) << "</text>\n";
    for (double m : {2.0, 5.0})
      if (d + std::log10(m) < dhi)
        out << "<line x1=\"" << num(left) << "\" x2=\"" << num(width - right) << "\" y1=\""
            << num(y(m * t)) << "\" y2=\"" << num(y(m * t))
            << "\" stroke=\"#eeeeee\" stroke-width=\"1\"/>\n";
  }
  out << "<text transform=\"translate(18 " << num(top + plot_h / 2)
      << ") rotate(-90)\" text-anchor=\"middle\">time per target (s, log scale)</text>\n"
      << "<rect x=\"" << num(left) << "\" y=\"" << num(top) << "\" width=\"" << num(plot_w)
      << "\" height=\"" << num(plot_h) << "\" fill=\"none\" stroke=\"#444444\"/>\n";

  const double step = plot_w / static_cast<double>(k);
  for (std::size_t i = 0; i < report.scenes.size(); ++i) {
    const SceneReport& s = report.scenes[i];
    const double cx = left + step * (static_cast<double>(i) + 0.5);
    const double half = std::min(24.0, step * 0.25);
    out << "<g>\n<title>" << xmlEscape(s.label) << ": median " << format("%.3f", s.time.median)
        << " s, mean " << format("%.3f", s.time.mean) << " s, " << s.succeeded << "/" << s.targets
        << " success</title>\n";
    if (s.time.n > 0) {
      out << "<line x1=\"" << num(cx) << "\" x2=\"" << num(cx) << "\" y1=\"" << num(y(s.time.min))
          << "\" y2=\"" << num(y(s.time.max)) << "\" stroke=\"#555555\"/>\n"
          << "<rect x=\"" << num(cx - half) << "\" y=\"" << num(y(s.time.q3)) << "\" width=\""
          << num(2 * half) << "\" height=\"" << num(std::max(0.5, y(s.time.q1) - y(s.time.q3)))
          << "\" fill=\"#cfe2f3\" stroke=\"#3d6d99\"/>\n";
      for (double t : {s.time.min, s.time.max})
        out << "<line x1=\"" << num(cx - half / 2) << "\" x2=\"" << num(cx + half / 2) << "\" y1=\""
            << num(y(t)) << "\" y2=\"" << num(y(t)) << "\" stroke=\"#555555\"/>\n";
    }
    for (std::size_t p = 0; p < s.times.size(); ++p) {
      if (!std::isfinite(s.times[p])) continue;
      // Deterministic jitter (golden-ratio sequence): the same file every time.
      const double frac = std::fmod(static_cast<double>(p) * 0.6180339887498949, 1.0);
      const double px = cx + (frac - 0.5) * 1.6 * half, py = y(s.times[p]);
      if (s.success[p]) {
        out << "<circle cx=\"" << num(px) << "\" cy=\"" << num(py)
            << "\" r=\"2.4\" fill=\"#1f77b4\" fill-opacity=\"0.45\"/>\n";
      } else {
        out << "<path d=\"M" << num(px - 3) << " " << num(py - 3) << " L" << num(px + 3) << " "
            << num(py + 3) << " M" << num(px - 3) << " " << num(py + 3) << " L" << num(px + 3)
            << " " << num(py - 3) << "\" stroke=\"#d62728\" stroke-width=\"1.5\"/>\n";
      }
    }
    if (s.time.n > 0)
      out << "<line x1=\"" << num(cx - half) << "\" x2=\"" << num(cx + half) << "\" y1=\""
          << num(y(s.time.median)) << "\" y2=\"" << num(y(s.time.median))
          << "\" stroke=\"#08306b\" stroke-width=\"2.5\"/>\n";
    out << "<text x=\"" << num(cx) << "\" y=\"" << num(top + plot_h + 20)
        << "\" text-anchor=\"middle\">" << xmlEscape(s.label) << "</text>\n"
        << "<text x=\"" << num(cx) << "\" y=\"" << num(top + plot_h + 36)
        << "\" text-anchor=\"middle\" fill=\"#555555\" font-size=\"11\">n = " << s.targets << ", "
        << xmlEscape(percent(s)) << " ok</text>\n</g>\n";
  }
  out << "<text x=\"" << num(left) << "\" y=\"" << num(height - 12)
      << "\" fill=\"#555555\" font-size=\"11\">box: quartiles and median; whiskers: min to max; "
         "dots: targets (red crosses: failed)</text>\n</svg>\n";
  return out.str();
}

}  // namespace cannula::evaluation
