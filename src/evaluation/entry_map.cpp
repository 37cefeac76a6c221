#include "cannula/evaluation/entry_map.h"

#include <fcntl.h>
#include <unistd.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "batch_steps.h"
#include "cannula/core/error.h"
#include "cannula/core/files.h"
#include "cannula/core/xml.h"

namespace cannula::evaluation {

namespace {

namespace fs = std::filesystem;
using planner::EntryPose;
using planner::EntryRegion;
using planner::EntrySpace;
constexpr double kPi = 3.14159265358979323846;

bool endsWith(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

std::string num(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::string fixed(double v, int digits) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

std::string vec(const Eigen::Vector3d& v) {
  return "[" + num(v.x()) + "," + num(v.y()) + "," + num(v.z()) + "]";
}

double numberOr(const nlohmann::json& j, const char* key, double otherwise) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_number()) return otherwise;
  return it->get<double>();
}

Eigen::Vector3d vecOf(const nlohmann::json& j, const char* key) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_array() || it->size() != 3)
    throw std::runtime_error(std::string("no ") + key);
  return {(*it)[0].get<double>(), (*it)[1].get<double>(), (*it)[2].get<double>()};
}

void escapeInto(std::string& out, const std::string& s) { out += nlohmann::json(s).dump(); }

// A row read back from a file of an earlier run (`where` names it in errors).
EntryMapRow parseRow(const nlohmann::json& j, const EntryMapRun& run, const std::string& where) {
  EntryMapRow row;
  try {
    const std::string scene = j.at("scene").get<std::string>();
    const Eigen::Vector3d target = vecOf(j, "target");
    const auto candidates = j.at("candidates").get<std::size_t>();
    const auto seed = j.at("seed").get<std::uint64_t>();
    if (scene != run.scene || !detail::sameTarget(target, run.target) ||
        candidates != run.candidates || seed != run.seed) {
      std::ostringstream what;
      what << "row of another run (scene " << scene << ", target " << target.x() << ","
           << target.y() << "," << target.z() << ", " << candidates << " candidates, seed " << seed
           << "); resume with the same scene, --target, --candidates and --seed";
      throwInputError(where, "", what.str());
    }
    row.candidate = j.at("candidate").get<std::size_t>();
    row.position = vecOf(j, "position");
    row.direction = vecOf(j, "direction");
    row.success = j.at("status").get<std::string>() == "success";
    const double nan = std::numeric_limits<double>::quiet_NaN();
    row.cost = numberOr(j, "cost", nan);
    row.min_clearance = numberOr(j, "min_clearance", nan);
    row.tip_error = numberOr(j, "tip_error", nan);
    row.time_s = numberOr(j, "time_s", 0.0);
    if (j.contains("reason")) row.reason = j.at("reason").get<std::string>();
    if (j.contains("q")) row.q = j.at("q").get<std::vector<double>>();
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throwInputError(where, "", std::string("not a row of cannula entries: ") + e.what());
  }
  if (row.candidate >= run.candidates)
    throwInputError(where, "candidate",
                    std::to_string(row.candidate) + " is not a candidate of this run (" +
                        std::to_string(run.candidates) + ")");
  return row;
}

struct Resumed {
  std::map<std::size_t, EntryMapRow> rows;
  bool torn = false;
};

Resumed readResumed(const std::vector<std::string>& files, const EntryMapRun& run) {
  Resumed out;
  for (const std::string& file : files) {
    std::error_code ec;
    if (!fs::exists(file, ec)) continue;
    const std::string text = readFile(file);
    std::size_t at = 0, number = 0;
    while (at < text.size()) {
      const std::size_t end = text.find('\n', at);
      const bool last_unterminated = end == std::string::npos;
      const std::string line = text.substr(at, last_unterminated ? std::string::npos : end - at);
      at = last_unterminated ? text.size() : end + 1;
      ++number;
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      nlohmann::json j;
      try {
        j = nlohmann::json::parse(line);
      } catch (const std::exception&) {
        if (last_unterminated) {  // a torn last line of an interrupted run
          out.torn = true;
          continue;
        }
        throwInputError(file, "row " + std::to_string(number), "not JSON");
      }
      EntryMapRow row = parseRow(j, run, file + ": row " + std::to_string(number));
      out.rows.emplace(row.candidate, std::move(row));
    }
  }
  return out;
}

// Colour scale: low cost (good) green, through yellow, to high cost red.
struct Rgb {
  int r, g, b;
};
Rgb scale(double t) {
  t = std::clamp(std::isfinite(t) ? t : 0.0, 0.0, 1.0);
  static const Rgb stops[] = {
      {26, 152, 80}, {145, 207, 96}, {254, 224, 139}, {252, 141, 89}, {215, 48, 39}};
  const double x = t * 4.0;
  const int i = std::min(3, static_cast<int>(x));
  const double f = x - i;
  auto mix = [f](int a, int b) { return static_cast<int>(std::lround(a + f * (b - a))); };
  return {mix(stops[i].r, stops[i + 1].r), mix(stops[i].g, stops[i + 1].g),
          mix(stops[i].b, stops[i + 1].b)};
}
std::string css(Rgb c) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", c.r, c.g, c.b);
  return buf;
}
constexpr Rgb kFailureGrey{150, 150, 150};

struct CostRange {
  double lo = 0.0, hi = 1.0;
  bool any = false, clipped = false;
  double t(double c) const { return hi > lo ? (c - lo) / (hi - lo) : 0.0; }
};
// The colour scale runs from the lowest success cost to the 95th percentile
// (a few outliers would otherwise paint every other candidate the same);
// costs above it take the top colour (`clipped`).
CostRange costRange(const std::vector<EntryMapRow>& rows) {
  CostRange r;
  std::vector<double> costs;
  for (const EntryMapRow& row : rows)
    if (row.success && std::isfinite(row.cost)) costs.push_back(row.cost);
  if (costs.empty()) return r;
  std::sort(costs.begin(), costs.end());
  r.any = true;
  r.lo = costs.front();
  r.hi = costs[static_cast<std::size_t>(std::floor(0.95 * static_cast<double>(costs.size() - 1)))];
  r.clipped = r.hi < costs.back();
  return r;
}

std::optional<std::size_t> bestRow(const std::vector<EntryMapRow>& rows) {
  std::optional<std::size_t> best;
  for (std::size_t i = 0; i < rows.size(); ++i)
    if (rows[i].success && std::isfinite(rows[i].cost) &&
        (!best || rows[i].cost < rows[*best].cost))
      best = i;
  return best;
}

void completeFrame(const Eigen::Vector3d& z, Eigen::Vector3d& x, Eigen::Vector3d& y) {
  const Eigen::Vector3d a =
      std::abs(z.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  x = (a - a.dot(z) * z).normalized();
  y = z.cross(x);
}

// The region's 2D chart: origin and two in-plane unit axes.
struct Chart {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero(), u = Eigen::Vector3d::UnitX(),
                  v = Eigen::Vector3d::UnitY();
  std::string description;
  Eigen::Vector2d at(const Eigen::Vector3d& p) const {
    return {(p - origin).dot(u), (p - origin).dot(v)};
  }
};

Chart chartOf(const EntrySpace& space, const std::vector<EntryMapRow>& rows) {
  Chart c;
  const EntryRegion& g = *space.region();
  if (g.kind == EntryRegion::Kind::kDisc) {
    c.origin = g.center;
    completeFrame(g.normal, c.u, c.v);
    c.description = "the disc's plane";
    return c;
  }
  // The plane through the candidates' centroid normal to their smallest
  // principal axis.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const EntryMapRow& r : rows) mean += r.position;
  if (!rows.empty()) mean /= static_cast<double>(rows.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const EntryMapRow& r : rows) cov += (r.position - mean) * (r.position - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> pca(cov);
  c.origin = mean;
  c.u = pca.eigenvectors().col(2).normalized();  // largest spread first
  c.v = pca.eigenvectors().col(1).normalized();
  if (!(c.u.allFinite() && c.v.allFinite()) || c.u.norm() < 0.5)
    completeFrame(space.nominal().direction, c.u, c.v);
  c.description = "principal plane of the candidates";
  return c;
}

double niceStep(double span) {
  if (!(span > 0)) return 1.0;
  const double raw = span / 6.0;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * p >= raw) return m * p;
  return 10.0 * p;
}

// Vertex colour of surface point p: grey when its nearest candidate failed,
// else the inverse-distance weighted cost of the successes among the k nearest.
Rgb surfaceColour(const Eigen::Vector3d& p, const std::vector<EntryMapRow>& rows,
                  const CostRange& range) {
  constexpr std::size_t kNearest = 4;
  std::vector<std::pair<double, std::size_t>> near;
  near.reserve(rows.size());
  for (std::size_t i = 0; i < rows.size(); ++i)
    near.emplace_back((rows[i].position - p).squaredNorm(), i);
  const std::size_t k = std::min(kNearest, near.size());
  if (k == 0) return kFailureGrey;
  std::partial_sort(near.begin(), near.begin() + static_cast<long>(k), near.end());
  if (!rows[near[0].second].success) return kFailureGrey;
  double wsum = 0.0, csum = 0.0;
  for (std::size_t i = 0; i < k; ++i) {
    const EntryMapRow& r = rows[near[i].second];
    if (!r.success || !std::isfinite(r.cost)) continue;
    const double w = 1.0 / (std::sqrt(near[i].first) + 1e-9);
    wsum += w;
    csum += w * r.cost;
  }
  return wsum > 0 ? scale(range.t(csum / wsum)) : kFailureGrey;
}

struct Surface {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::array<int, 3>> faces;
};

Surface surfaceOf(const EntrySpace& space, const std::vector<EntryMapRow>& rows) {
  Surface s;
  const EntryRegion& g = *space.region();
  switch (g.kind) {
    case EntryRegion::Kind::kDisc: {
      constexpr int kRings = 24, kSectors = 72;
      Eigen::Vector3d x, y;
      completeFrame(g.normal, x, y);
      s.vertices.push_back(g.center);
      for (int r = 1; r <= kRings; ++r)
        for (int k = 0; k < kSectors; ++k) {
          const double a = 2.0 * kPi * k / kSectors, rad = g.radius * r / kRings;
          s.vertices.push_back(g.center + rad * (std::cos(a) * x + std::sin(a) * y));
        }
      auto id = [](int r, int k) { return r == 0 ? 0 : 1 + (r - 1) * kSectors + (k % kSectors); };
      for (int k = 0; k < kSectors; ++k) s.faces.push_back({0, id(1, k), id(1, k + 1)});
      for (int r = 1; r < kRings; ++r)
        for (int k = 0; k < kSectors; ++k) {
          s.faces.push_back({id(r, k), id(r + 1, k), id(r + 1, k + 1)});
          s.faces.push_back({id(r, k), id(r + 1, k + 1), id(r, k + 1)});
        }
      break;
    }
    case EntryRegion::Kind::kSphere: {
      constexpr int kStacks = 36, kSlices = 72;
      for (int i = 0; i <= kStacks; ++i)
        for (int k = 0; k < kSlices; ++k) {
          const double th = kPi * i / kStacks, ph = 2.0 * kPi * k / kSlices;
          s.vertices.push_back(g.center + g.radius * Eigen::Vector3d(std::sin(th) * std::cos(ph),
                                                                     std::sin(th) * std::sin(ph),
                                                                     std::cos(th)));
        }
      auto id = [](int i, int k) { return i * kSlices + (k % kSlices); };
      for (int i = 0; i < kStacks; ++i)
        for (int k = 0; k < kSlices; ++k) {
          s.faces.push_back({id(i, k), id(i + 1, k), id(i + 1, k + 1)});
          s.faces.push_back({id(i, k), id(i + 1, k + 1), id(i, k + 1)});
        }
      break;
    }
    case EntryRegion::Kind::kMesh:
      s.vertices = g.points;
      s.faces = g.triangles;
      break;
    case EntryRegion::Kind::kPoints: {
      // A small octahedron per listed point.
      double spacing = std::numeric_limits<double>::infinity();
      for (std::size_t i = 0; i < g.points.size(); ++i)
        for (std::size_t j = i + 1; j < g.points.size(); ++j)
          spacing = std::min(spacing, (g.points[i] - g.points[j]).norm());
      double size = std::isfinite(spacing) && spacing > 0 ? 0.3 * spacing : 1.0;
      (void)rows;
      for (const Eigen::Vector3d& p : g.points) {
        const int base = static_cast<int>(s.vertices.size());
        for (int a = 0; a < 3; ++a)
          for (double sign : {1.0, -1.0})
            s.vertices.push_back(p + sign * size * Eigen::Vector3d::Unit(a));
        // +x 0, -x 1, +y 2, -y 3, +z 4, -z 5
        const int f[8][3] = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4},
                             {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
        for (const auto& t : f) s.faces.push_back({base + t[0], base + t[1], base + t[2]});
      }
      break;
    }
  }
  return s;
}

}  // namespace

EntryMapFiles EntryMapFiles::of(const std::string& output, const std::string& option) {
  if (output.empty() || output.back() == '/' || fs::path(output).filename() == "." ||
      fs::path(output).filename() == "..")
    throwInputError("", option, "expected a file stem or MAP.jsonl, got \"" + output + "\"");
  for (const char* bad : {".svg", ".ply", ".json", ".partial"})
    if (endsWith(output, bad))
      throwInputError(
          "", option,
          "\"" + output + "\" ends in " + bad +
              ": give a stem or MAP.jsonl (MAP.jsonl, MAP.svg and MAP.ply are written)");
  std::string stem = endsWith(output, ".jsonl") ? output.substr(0, output.size() - 6) : output;
  if (stem.empty() || stem.back() == '/')
    throwInputError("", option, "expected a file stem or MAP.jsonl, got \"" + output + "\"");
  return {stem + ".jsonl", stem + ".svg", stem + ".ply"};
}

std::vector<Eigen::Vector3d> entryCandidates(const EntrySpace& space, std::uint64_t seed,
                                             std::size_t n) {
  std::vector<Eigen::Vector3d> out;
  out.reserve(n);
  for (std::size_t i = 0; i < n; ++i) out.push_back(space.pose(seed, static_cast<int>(i)).position);
  return out;
}

EntrySpace candidateSpace(const EntrySpace& space, const Eigen::Vector3d& position) {
  EntryRegion one;
  one.kind = EntryRegion::Kind::kPoints;
  one.points = {position};
  return EntrySpace(EntryPose{position, space.nominal().direction}, space.reference(),
                    std::move(one), space.cone());
}

std::string entryMapRowJson(const EntryMapRow& row, const EntryMapRun& run) {
  std::string s = "{\"candidate\":" + std::to_string(row.candidate) +
                  ",\"position\":" + vec(row.position) + ",\"direction\":" + vec(row.direction) +
                  ",\"status\":\"" + (row.success ? "success" : "failed") + "\"";
  s += ",\"cost\":" + num(row.cost) + ",\"min_clearance\":" + num(row.min_clearance) +
       ",\"tip_error\":" + num(row.tip_error) + ",\"time_s\":" + num(row.time_s);
  if (!row.success) {
    s += ",\"reason\":";
    escapeInto(s, row.reason);
  }
  s += ",\"q\":[";
  for (std::size_t i = 0; i < row.q.size(); ++i) s += (i ? "," : "") + num(row.q[i]);
  s += "],\"scene\":";
  escapeInto(s, run.scene);
  s += ",\"target\":" + vec(run.target) + ",\"candidates\":" + std::to_string(run.candidates) +
       ",\"seed\":" + std::to_string(run.seed) + "}";
  return s;
}

std::string EntryMapSummary::briefReport() const {
  std::ostringstream out;
  out << planned << " candidates planned (" << succeeded << " success, " << failed << " failed)";
  if (resumed > 0) out << ", " << resumed << " kept from an earlier run";
  out << " in " << fixed(wall_s, 1) << " s on " << threads
      << (threads == 1 ? " thread" : " threads");
  if (best)
    out << "; best: candidate " << rows[*best].candidate << " at ("
        << fixed(rows[*best].position.x(), 3) << ", " << fixed(rows[*best].position.y(), 3) << ", "
        << fixed(rows[*best].position.z(), 3) << "), cost " << fixed(rows[*best].cost, 4);
  else
    out << "; no candidate succeeded";
  return out.str();
}

std::string entryMapSvg(const EntrySpace& space, const EntryMapRun& run,
                        const std::vector<EntryMapRow>& rows, const std::string& units) {
  const Chart chart = chartOf(space, rows);
  const CostRange range = costRange(rows);
  const std::optional<std::size_t> best = bestRow(rows);
  std::vector<Eigen::Vector2d> pts;
  Eigen::Vector2d lo(0, 0), hi(0, 0);
  bool first = true;
  for (const EntryMapRow& r : rows) {
    pts.push_back(chart.at(r.position));
    lo = first ? pts.back() : lo.cwiseMin(pts.back());
    hi = first ? pts.back() : hi.cwiseMax(pts.back());
    first = false;
  }
  const EntryRegion& g = *space.region();
  if (g.kind == EntryRegion::Kind::kDisc) {
    lo = lo.cwiseMin(Eigen::Vector2d(-g.radius, -g.radius));
    hi = hi.cwiseMax(Eigen::Vector2d(g.radius, g.radius));
  }
  Eigen::Vector2d span = hi - lo;
  const double extent = std::max({span.x(), span.y(), 1e-9});
  const Eigen::Vector2d mid = 0.5 * (lo + hi);
  lo = mid - Eigen::Vector2d::Constant(0.55 * extent);
  hi = mid + Eigen::Vector2d::Constant(0.55 * extent);

  // Layout: plot square at (80, 70) of side 520; legend to its right.
  constexpr double kW = 860, kH = 680, kX0 = 80, kY0 = 70, kSide = 540;
  auto sx = [&](double x) { return kX0 + (x - lo.x()) / (hi.x() - lo.x()) * kSide; };
  auto sy = [&](double y) { return kY0 + kSide - (y - lo.y()) / (hi.y() - lo.y()) * kSide; };
  std::ostringstream o;
  std::size_t ok = 0;
  for (const EntryMapRow& r : rows) ok += r.success ? 1 : 0;
  o << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
    << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << kW << "\" height=\"" << kH
    << "\" viewBox=\"0 0 " << kW << " " << kH << "\" font-family=\"sans-serif\">\n"
    << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  o << "<text x=\"" << kW / 2 << "\" y=\"26\" text-anchor=\"middle\" font-size=\"17\">Entry map: "
    << xmlEscape(fs::path(run.scene).filename().string()) << ", target ("
    << fixed(run.target.x(), 2) << ", " << fixed(run.target.y(), 2) << ", "
    << fixed(run.target.z(), 2) << ")</text>\n";
  o << "<text x=\"" << kW / 2
    << "\" y=\"48\" text-anchor=\"middle\" font-size=\"13\" fill=\"#444\">" << rows.size()
    << " candidates: " << ok << " succeeded, " << rows.size() - ok << " failed; seed " << run.seed
    << "; chart: " << chart.description << "</text>\n";
  // Frame, grid and ticks in scene units.
  o << "<g id=\"axes\" font-size=\"11\" fill=\"#333\">\n";
  o << "<rect x=\"" << kX0 << "\" y=\"" << kY0 << "\" width=\"" << kSide << "\" height=\"" << kSide
    << "\" fill=\"#fafafa\" stroke=\"#888\"/>\n";
  const double step = niceStep(hi.x() - lo.x());
  for (double t = std::ceil(lo.x() / step) * step; t <= hi.x() + 1e-12; t += step) {
    o << "<line x1=\"" << fixed(sx(t), 2) << "\" y1=\"" << kY0 << "\" x2=\"" << fixed(sx(t), 2)
      << "\" y2=\"" << kY0 + kSide << "\" stroke=\"#e4e4e4\"/>\n";
    o << "<text x=\"" << fixed(sx(t), 2) << "\" y=\"" << kY0 + kSide + 16
      << "\" text-anchor=\"middle\">" << num(std::abs(t) < 1e-12 ? 0.0 : t) << "</text>\n";
  }
  for (double t = std::ceil(lo.y() / step) * step; t <= hi.y() + 1e-12; t += step) {
    o << "<line x1=\"" << kX0 << "\" y1=\"" << fixed(sy(t), 2) << "\" x2=\"" << kX0 + kSide
      << "\" y2=\"" << fixed(sy(t), 2) << "\" stroke=\"#e4e4e4\"/>\n";
    o << "<text x=\"" << kX0 - 6 << "\" y=\"" << fixed(sy(t) + 4, 2) << "\" text-anchor=\"end\">"
      << num(std::abs(t) < 1e-12 ? 0.0 : t) << "</text>\n";
  }
  auto axisName = [&](const Eigen::Vector3d& a) {
    std::ostringstream n;
    n << "(" << fixed(a.x(), 2) << ", " << fixed(a.y(), 2) << ", " << fixed(a.z(), 2) << ")";
    return n.str();
  };
  o << "<text x=\"" << kX0 + kSide / 2 << "\" y=\"" << kY0 + kSide + 36
    << "\" text-anchor=\"middle\" font-size=\"12\">u along " << axisName(chart.u) << " ["
    << xmlEscape(units) << "]</text>\n";
  o << "<text transform=\"translate(" << kX0 - 48 << "," << kY0 + kSide / 2
    << ") rotate(-90)\" text-anchor=\"middle\" font-size=\"12\">v along " << axisName(chart.v)
    << " [" << xmlEscape(units) << "]</text>\n</g>\n";
  if (g.kind == EntryRegion::Kind::kDisc) {
    const Eigen::Vector2d c = chart.at(g.center);
    o << "<circle id=\"region\" cx=\"" << fixed(sx(c.x()), 2) << "\" cy=\"" << fixed(sy(c.y()), 2)
      << "\" r=\"" << fixed(g.radius / (hi.x() - lo.x()) * kSide, 2)
      << "\" fill=\"none\" stroke=\"#555\" stroke-dasharray=\"6 4\"/>\n";
  }
  const double dot = std::clamp(120.0 / std::sqrt(std::max<double>(rows.size(), 1.0)), 2.5, 9.0);
  o << "<g id=\"failures\" stroke=\"#999\" stroke-width=\"1.4\">\n";
  for (std::size_t i = 0; i < rows.size(); ++i) {
    if (rows[i].success) continue;
    const double x = sx(pts[i].x()), y = sy(pts[i].y()), d = 0.75 * dot;
    o << "<path d=\"M" << fixed(x - d, 2) << " " << fixed(y - d, 2) << "L" << fixed(x + d, 2) << " "
      << fixed(y + d, 2) << "M" << fixed(x - d, 2) << " " << fixed(y + d, 2) << "L"
      << fixed(x + d, 2) << " " << fixed(y - d, 2) << "\"><title>candidate " << rows[i].candidate
      << ": failed</title></path>\n";
  }
  o << "</g>\n<g id=\"successes\" stroke=\"#333\" stroke-width=\"0.4\">\n";
  for (std::size_t i = 0; i < rows.size(); ++i) {
    if (!rows[i].success) continue;
    o << "<circle cx=\"" << fixed(sx(pts[i].x()), 2) << "\" cy=\"" << fixed(sy(pts[i].y()), 2)
      << "\" r=\"" << fixed(dot, 2) << "\" fill=\"" << css(scale(range.t(rows[i].cost)))
      << "\"><title>candidate " << rows[i].candidate << ": cost " << fixed(rows[i].cost, 4)
      << ", clearance " << fixed(rows[i].min_clearance, 3) << "</title></circle>\n";
  }
  o << "</g>\n";
  if (best) {
    const double x = sx(pts[*best].x()), y = sy(pts[*best].y());
    o << "<g id=\"best\">\n<circle cx=\"" << fixed(x, 2) << "\" cy=\"" << fixed(y, 2) << "\" r=\""
      << fixed(dot + 6, 2) << "\" fill=\"none\" stroke=\"#1f3fbf\" stroke-width=\"2.5\"/>\n";
    const bool left = x > kX0 + 0.7 * kSide;
    o << "<text x=\"" << fixed(left ? x - dot - 10 : x + dot + 10, 2) << "\" y=\""
      << fixed(y - dot - 6, 2)
      << "\" font-size=\"13\" font-weight=\"bold\" fill=\"#1f3fbf\" text-anchor=\""
      << (left ? "end" : "start")
      << "\" stroke=\"white\" stroke-width=\"3\" paint-order=\"stroke\">best: #"
      << rows[*best].candidate << ", cost " << fixed(rows[*best].cost, 3) << "</text>\n</g>\n";
  }
  // Legend: the colour scale, failures, best.
  const double lx = kX0 + kSide + 40, ly = kY0 + 10, lh = 300;
  o << "<g id=\"legend\" font-size=\"12\">\n<defs><linearGradient id=\"costscale\" x1=\"0\" "
       "y1=\"1\" "
       "x2=\"0\" y2=\"0\">\n";
  for (int k = 0; k <= 8; ++k)
    o << "<stop offset=\"" << fixed(k / 8.0, 3) << "\" stop-color=\"" << css(scale(k / 8.0))
      << "\"/>\n";
  o << "</linearGradient></defs>\n";
  o << "<text x=\"" << lx << "\" y=\"" << ly << "\">cost (low = good)</text>\n";
  o << "<rect x=\"" << lx << "\" y=\"" << ly + 20 << "\" width=\"22\" height=\"" << lh
    << "\" fill=\"url(#costscale)\" stroke=\"#888\"/>\n";
  for (int k = 0; k <= 4; ++k) {
    const double c = range.any ? range.lo + (range.hi - range.lo) * k / 4.0 : NAN;
    o << "<text x=\"" << lx + 28 << "\" y=\"" << fixed(ly + 20 + lh - lh * k / 4.0 + 4, 2) << "\">"
      << (range.any ? (k == 4 && range.clipped ? "&#8805; " : "") + fixed(c, 3) : std::string("--"))
      << "</text>\n";
  }
  const double fy = ly + lh + 50;
  o << "<path d=\"M" << lx + 5 << " " << fy - 5 << "L" << lx + 15 << " " << fy + 5 << "M" << lx + 5
    << " " << fy + 5 << "L" << lx + 15 << " " << fy - 5
    << "\" stroke=\"#999\" stroke-width=\"1.4\"/>\n<text x=\"" << lx + 28 << "\" y=\"" << fy + 4
    << "\">failed</text>\n";
  o << "<circle cx=\"" << lx + 10 << "\" cy=\"" << fy + 30
    << "\" r=\"8\" fill=\"none\" "
       "stroke=\"#1f3fbf\" stroke-width=\"2.5\"/>\n<text x=\""
    << lx + 28 << "\" y=\"" << fy + 34 << "\">best valid</text>\n</g>\n</svg>\n";
  return o.str();
}

std::string entryMapPly(const EntrySpace& space, const std::vector<EntryMapRow>& rows) {
  const Surface s = surfaceOf(space, rows);
  const CostRange range = costRange(rows);
  std::ostringstream o;
  o << "ply\nformat ascii 1.0\ncomment cannula entries: candidates' cost, grey where they fail\n"
    << "element vertex " << s.vertices.size()
    << "\nproperty float x\nproperty float y\nproperty float z\n"
    << "property uchar red\nproperty uchar green\nproperty uchar blue\n"
    << "element face " << s.faces.size()
    << "\nproperty list uchar int vertex_indices\nend_header\n";
  for (const Eigen::Vector3d& p : s.vertices) {
    const Rgb c = surfaceColour(p, rows, range);
    o << static_cast<float>(p.x()) << " " << static_cast<float>(p.y()) << " "
      << static_cast<float>(p.z()) << " " << c.r << " " << c.g << " " << c.b << "\n";
  }
  for (const auto& f : s.faces) o << "3 " << f[0] << " " << f[1] << " " << f[2] << "\n";
  return o.str();
}

EntryMapSummary runEntryMap(const Problem& problem, const EntryMapOptions& options,
                            const BatchProgressFn& progress) {
  const auto started = std::chrono::steady_clock::now();
  const io::Scene& scene = problem.scene;
  const std::shared_ptr<const EntrySpace>& space = scene.planner.entry;
  if (space == nullptr || !space->region())
    throwInputError(scene.file, "start.region",
                    "missing: an entry map needs a region of candidate entries");
  if (options.candidates == 0) throwInputError("", "--candidates", "expected at least 1 candidate");
  if (!options.target.allFinite()) throwInputError("", "--target", "expected three finite numbers");
  if (options.time_limit && !(std::isfinite(*options.time_limit) && *options.time_limit >= 0.0))
    throwInputError("", "--time-limit", "expected a finite number of seconds >= 0");

  EntryMapSummary summary;
  summary.files = EntryMapFiles::of(options.output);
  PlannerOptions base = problem.planner.options();
  if (options.time_limit) base.time_limit = *options.time_limit;
  if (options.seed) base.seed = *options.seed;
  if (options.restarts) base.restarts = *options.restarts;
  base.patience = options.patience ? *options.patience : EntryMapOptions::kPatience;
  // No escalation by default: every candidate gets the same budget (a
  // failing one would otherwise run up to 100 restarts).
  base.max_restarts = options.max_restarts ? *options.max_restarts : base.restarts;
  const EntryMapRun run{scene.file, options.target, options.candidates, base.seed};
  const std::vector<Eigen::Vector3d> candidates =
      entryCandidates(*space, base.seed, options.candidates);

  const std::string partial = summary.files.jsonl + ".partial";
  Resumed resumed;
  if (options.resume) resumed = readResumed({summary.files.jsonl, partial}, run);
  summary.resumed = resumed.rows.size();
  summary.dropped_torn_line = resumed.torn;
  std::vector<std::size_t> todo;
  for (std::size_t i = 0; i < candidates.size(); ++i)
    if (resumed.rows.count(i) == 0) todo.push_back(i);

  // The partial file starts afresh with the kept rows (dropping a torn line).
  {
    std::string kept;
    for (const auto& [i, row] : resumed.rows) kept += entryMapRowJson(row, run) + "\n";
    writeFileAtomically(partial, kept);
  }
  const int fd = ::open(partial.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC);
  if (fd < 0)
    throwInputError(partial, "", std::string("cannot write file: ") + std::strerror(errno));

  const unsigned wanted =
      options.threads > 0 ? options.threads : std::thread::hardware_concurrency();
  summary.threads = std::max(
      1u, std::min<unsigned>(wanted, static_cast<unsigned>(std::max<std::size_t>(todo.size(), 1))));
  std::atomic<std::size_t> next{0};
  std::atomic<bool> stop{false};
  std::mutex mutex;
  std::map<std::size_t, EntryMapRow> pending;  // todo index -> row
  std::size_t next_to_write = 0;
  std::map<std::size_t, EntryMapRow> written = std::move(resumed.rows);
  std::exception_ptr error;
  BatchProgress state;
  state.total = todo.size();

  auto work = [&] {
    while (!stop) {
      const std::size_t k = next++;
      if (k >= todo.size()) return;
      try {
        const std::size_t i = todo[k];
        PlannerOptions o = base;
        o.entry = std::make_shared<const EntrySpace>(candidateSpace(*space, candidates[i]));
        const Planner planner(problem.model, problem.obstacles, problem.cost_obstacles,
                              scene.clearance, std::move(o));
        const planner::PlanResult plan = planner.plan(options.target);
        EntryMapRow row;
        row.candidate = i;
        row.position = plan.start_position.value_or(candidates[i]);
        row.direction = plan.start_direction.value_or(space->nominal().direction);
        row.success = plan.success();
        row.cost = plan.cost;
        row.min_clearance = plan.min_clearance;
        row.tip_error = plan.tip_error;
        row.time_s = plan.time_s;
        row.reason = plan.reason;
        row.q.assign(plan.q.data(), plan.q.data() + plan.q.size());
        const std::lock_guard<std::mutex> lock(mutex);
        pending.emplace(k, std::move(row));
        while (!pending.empty() && pending.begin()->first == next_to_write) {
          auto node = pending.extract(pending.begin());
          detail::writeLine(fd, entryMapRowJson(node.mapped(), run) + "\n", partial);
          ++state.done;
          node.mapped().success ? ++state.succeeded : ++state.failed;
          written.emplace(node.mapped().candidate, std::move(node.mapped()));
          ++next_to_write;
          state.elapsed_s =
              std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
          if (progress) progress(state);
        }
      } catch (...) {
        const std::lock_guard<std::mutex> lock(mutex);
        if (!error) error = std::current_exception();
        stop = true;
      }
    }
  };
  std::vector<std::thread> pool;
  for (unsigned t = 0; t < summary.threads; ++t) pool.emplace_back(work);
  for (std::thread& t : pool) t.join();
  ::close(fd);
  if (error) std::rethrow_exception(error);

  summary.planned = state.done;
  summary.succeeded = state.succeeded;
  summary.failed = state.failed;
  std::string all;
  for (auto& [i, row] : written) {
    all += entryMapRowJson(row, run) + "\n";
    summary.rows.push_back(std::move(row));
  }
  summary.best = bestRow(summary.rows);
  writeFileAtomically(summary.files.svg, entryMapSvg(*space, run, summary.rows, scene.units));
  writeFileAtomically(summary.files.ply, entryMapPly(*space, summary.rows));
  writeFileAtomically(summary.files.jsonl, all);
  std::remove(partial.c_str());
  summary.wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  return summary;
}

}  // namespace cannula::evaluation
