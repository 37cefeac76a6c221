#include "cannula/geometry/point_cloud.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <nanoflann.hpp>
#include <stdexcept>

#include "cannula/core/error.h"
#include "file_check.h"

namespace cannula::geometry {

namespace {

// A number at [first, last): from_chars, with a leading '+' allowed.
bool parseNumber(const char* first, const char* last, double& out) {
  if (first < last && *first == '+') ++first;
  const auto [end, ec] = std::from_chars(first, last, out);
  return ec == std::errc() && end == last;
}

std::string excerpt(const char* first, const char* last) {
  std::string s(first, static_cast<std::size_t>(std::min<std::ptrdiff_t>(last - first, 40)));
  return "\"" + s + (last - first > 40 ? "...\"" : "\"");
}

void checkFinite(const std::string& path, const std::string& where, const Eigen::Vector3d& p) {
  if (!p.allFinite()) throwInputError(path, where, "coordinate is not a finite number");
}

// ---- XYZ text ------------------------------------------------------------

bool isSeparator(char c) { return c == ' ' || c == '\t' || c == ',' || c == ';' || c == '\r'; }

std::vector<Eigen::Vector3d> readXyz(const std::string& path) {
  const std::string text = detail::readRegularFile(path);
  std::vector<Eigen::Vector3d> points;
  // A guess (a point of 3 coordinates with a few digits each), never more
  // than the file's own size in memory; the vector grows past it if need be.
  points.reserve(text.size() / 24 + 1);
  const char* data = text.data();
  const std::size_t size = text.size();
  std::size_t line = 0;
  for (std::size_t begin = 0; begin < size;) {
    const void* nl = std::memchr(data + begin, '\n', size - begin);
    const std::size_t end =
        nl ? static_cast<std::size_t>(static_cast<const char*>(nl) - data) : size;
    ++line;
    std::size_t stop = end;
    if (const void* hash = std::memchr(data + begin, '#', end - begin))
      stop = static_cast<std::size_t>(static_cast<const char*>(hash) - data);
    double v[3];
    int found = 0;
    std::size_t i = begin;
    while (found < 3) {
      while (i < stop && isSeparator(data[i])) ++i;
      if (i >= stop) break;
      const std::size_t first = i;
      while (i < stop && !isSeparator(data[i])) ++i;
      if (!parseNumber(data + first, data + i, v[found]))
        throwInputError(path, "line " + std::to_string(line),
                        "expected a number, got " + excerpt(data + first, data + i));
      ++found;
    }
    if (found > 0 && found < 3)
      throwInputError(path, "line " + std::to_string(line),
                      "expected three coordinates x y z, got " + std::to_string(found));
    if (found == 3) {
      const Eigen::Vector3d p(v[0], v[1], v[2]);
      checkFinite(path, "line " + std::to_string(line), p);
      points.push_back(p);
    }
    begin = end + 1;
  }
  return points;
}

// ---- PLY -----------------------------------------------------------------

enum class PlyFormat { kAscii, kLittle, kBig };

struct PlyProperty {
  std::string name;
  int type_bytes = 0;  // of the value (a list's items)
  char type = 'd';     // 'i' signed, 'u' unsigned, 'f' float
  bool list = false;
  int count_bytes = 0;  // a list's count
  char count_type = 'u';
};

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProperty> properties;
};

// A PLY type name's size and kind, or false.
bool plyType(const std::string& name, int& bytes, char& kind) {
  static const struct {
    const char* name;
    int bytes;
    char kind;
  } kTypes[] = {{"char", 1, 'i'},  {"int8", 1, 'i'},    {"uchar", 1, 'u'},  {"uint8", 1, 'u'},
                {"short", 2, 'i'}, {"int16", 2, 'i'},   {"ushort", 2, 'u'}, {"uint16", 2, 'u'},
                {"int", 4, 'i'},   {"int32", 4, 'i'},   {"uint", 4, 'u'},   {"uint32", 4, 'u'},
                {"float", 4, 'f'}, {"float32", 4, 'f'}, {"double", 8, 'f'}, {"float64", 8, 'f'}};
  for (const auto& t : kTypes)
    if (name == t.name) {
      bytes = t.bytes;
      kind = t.kind;
      return true;
    }
  return false;
}

// One binary value of `bytes` bytes of `kind` at `in`, in the file's order.
double binaryValue(const unsigned char* in, int bytes, char kind, bool big) {
  unsigned char b[8];
  for (int k = 0; k < bytes; ++k) b[k] = big ? in[bytes - 1 - k] : in[k];
  switch (bytes) {
    case 1:
      return kind == 'i' ? static_cast<double>(static_cast<std::int8_t>(b[0])) : b[0];
    case 2: {
      std::uint16_t u;
      std::memcpy(&u, b, 2);
      return kind == 'i' ? static_cast<double>(static_cast<std::int16_t>(u)) : u;
    }
    case 4: {
      std::uint32_t u;
      std::memcpy(&u, b, 4);
      if (kind == 'f') {
        float f;
        std::memcpy(&f, &u, 4);
        return f;
      }
      return kind == 'i' ? static_cast<double>(static_cast<std::int32_t>(u)) : u;
    }
    default: {
      double d;
      std::memcpy(&d, b, 8);
      return d;
    }
  }
}

// Whitespace-separated tokens of the ASCII body.
class Tokens {
 public:
  Tokens(const std::string& text, std::size_t from, std::size_t line)
      : data_(text.data()), size_(text.size()), i_(from), line_(line) {}
  bool next(const char*& first, const char*& last) {
    while (i_ < size_ && std::isspace(static_cast<unsigned char>(data_[i_]))) {
      if (data_[i_] == '\n') ++line_;
      ++i_;
    }
    if (i_ >= size_) return false;
    first = data_ + i_;
    while (i_ < size_ && !std::isspace(static_cast<unsigned char>(data_[i_]))) ++i_;
    last = data_ + i_;
    return true;
  }
  std::size_t line() const { return line_; }

 private:
  const char* data_;
  std::size_t size_, i_, line_;
};

std::vector<Eigen::Vector3d> readPly(const std::string& path) {
  const std::string text = detail::readRegularFile(path);
  // The header: lines up to "end_header".
  std::size_t pos = 0, line = 0;
  auto nextLine = [&](std::string& out) {
    if (pos >= text.size()) return false;
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    out.assign(text, pos, end - pos);
    if (!out.empty() && out.back() == '\r') out.pop_back();
    pos = end + 1;
    ++line;
    return true;
  };
  auto words = [](const std::string& s) {
    std::vector<std::string> w;
    std::size_t i = 0;
    while (i < s.size()) {
      while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
      const std::size_t first = i;
      while (i < s.size() && !std::isspace(static_cast<unsigned char>(s[i]))) ++i;
      if (i > first) w.emplace_back(s, first, i - first);
    }
    return w;
  };
  std::string l;
  if (!nextLine(l) || l != "ply") throwInputError(path, "line 1", "not a PLY file (no \"ply\")");
  auto at = [&] { return "line " + std::to_string(line); };
  PlyFormat format = PlyFormat::kAscii;
  bool have_format = false, ended = false;
  std::vector<PlyElement> elements;
  while (nextLine(l)) {
    const std::vector<std::string> w = words(l);
    if (w.empty()) continue;
    if (w[0] == "comment" || w[0] == "obj_info") continue;
    if (w[0] == "end_header") {
      ended = true;
      break;
    }
    if (w[0] == "format") {
      if (w.size() < 2) throwInputError(path, at(), "format line without a format");
      if (w[1] == "ascii")
        format = PlyFormat::kAscii;
      else if (w[1] == "binary_little_endian")
        format = PlyFormat::kLittle;
      else if (w[1] == "binary_big_endian")
        format = PlyFormat::kBig;
      else
        throwInputError(path, at(), "unknown PLY format \"" + w[1] + "\"");
      have_format = true;
    } else if (w[0] == "element") {
      if (w.size() != 3) throwInputError(path, at(), "expected \"element NAME COUNT\"");
      PlyElement e;
      e.name = w[1];
      const auto [end, ec] = std::from_chars(w[2].data(), w[2].data() + w[2].size(), e.count);
      if (ec != std::errc() || end != w[2].data() + w[2].size())
        throwInputError(path, at(), "element count \"" + w[2] + "\" is not a count");
      elements.push_back(std::move(e));
    } else if (w[0] == "property") {
      if (elements.empty()) throwInputError(path, at(), "a property before any element");
      PlyProperty p;
      bool ok;
      if (w.size() == 5 && w[1] == "list") {
        p.list = true;
        ok = plyType(w[2], p.count_bytes, p.count_type) && p.count_type != 'f' &&
             plyType(w[3], p.type_bytes, p.type);
        p.name = w[4];
      } else if (w.size() == 3) {
        ok = plyType(w[1], p.type_bytes, p.type);
        p.name = w[2];
      } else {
        ok = false;
      }
      if (!ok) throwInputError(path, at(), "cannot read the property \"" + l + "\"");
      elements.back().properties.push_back(p);
    } else {
      throwInputError(path, at(), "unexpected header line \"" + l.substr(0, 40) + "\"");
    }
  }
  if (!ended) throwInputError(path, at(), "the header has no end_header");
  if (!have_format) throwInputError(path, "header", "no format line");
  int vertex = -1;
  int axis[3] = {-1, -1, -1};
  for (std::size_t e = 0; e < elements.size(); ++e) {
    if (elements[e].name != "vertex") continue;
    vertex = static_cast<int>(e);
    for (std::size_t k = 0; k < elements[e].properties.size(); ++k) {
      const PlyProperty& p = elements[e].properties[k];
      for (int a = 0; a < 3; ++a)
        if (!p.list && p.name == std::string(1, static_cast<char>('x' + a))) axis[a] = int(k);
    }
  }
  if (vertex < 0) throwInputError(path, "header", "no vertex element");
  if (axis[0] < 0 || axis[1] < 0 || axis[2] < 0)
    throwInputError(path, "element vertex", "needs scalar properties x, y and z");
  std::vector<Eigen::Vector3d> points;
  const std::uint64_t remaining = text.size() - std::min(pos, text.size());
  // Only the elements up to the vertices are read.
  for (int e = 0; e <= vertex; ++e) {
    const PlyElement& el = elements[static_cast<std::size_t>(e)];
    std::uint64_t row_bytes = 0;  // fixed part of a binary row; an ASCII row: 2 a value
    for (const PlyProperty& p : el.properties)
      row_bytes += format == PlyFormat::kAscii ? 2 : (p.list ? p.count_bytes : p.type_bytes);
    detail::checkCountFits(path, "element " + el.name, el.count,
                           std::max<std::uint64_t>(1, row_bytes), remaining,
                           el.name == "vertex" ? "vertices" : el.name + "s", 1);
    if (e == vertex) points.reserve(static_cast<std::size_t>(el.count));
  }
  // The body, element by element up to the vertices: each value the next
  // ASCII token or the next binary value in the file's byte order.
  const bool ascii = format == PlyFormat::kAscii;
  const bool big = format == PlyFormat::kBig;
  const auto* data = reinterpret_cast<const unsigned char*>(text.data());
  std::size_t at_byte = pos;
  Tokens tokens(text, pos, line + 1);
  auto where = [&](const std::string& element, std::uint64_t row) {
    return ascii ? "line " + std::to_string(tokens.line())
                 : "element " + element + " " + std::to_string(row);
  };
  auto value = [&](int bytes, char kind, const std::string& element, std::uint64_t row) {
    if (ascii) {
      const char *first = nullptr, *last = nullptr;
      if (!tokens.next(first, last))
        throwInputError(path, where(element, row), "unexpected end of file");
      double v;
      if (!parseNumber(first, last, v))
        throwInputError(path, where(element, row),
                        "expected a number, got " + excerpt(first, last));
      return v;
    }
    if (at_byte + static_cast<std::size_t>(bytes) > text.size())
      throwInputError(path, where(element, row), "the file ends inside the element (truncated?)");
    const double v = binaryValue(data + at_byte, bytes, kind, big);
    at_byte += static_cast<std::size_t>(bytes);
    return v;
  };
  for (int e = 0; e <= vertex; ++e) {
    const PlyElement& el = elements[static_cast<std::size_t>(e)];
    for (std::uint64_t row = 0; row < el.count; ++row) {
      Eigen::Vector3d p = Eigen::Vector3d::Zero();
      for (std::size_t k = 0; k < el.properties.size(); ++k) {
        const PlyProperty& prop = el.properties[k];
        if (!prop.list) {
          const double v = value(prop.type_bytes, prop.type, el.name, row);
          for (int a = 0; a < 3; ++a)
            if (static_cast<int>(k) == axis[a]) p[a] = v;
          continue;
        }
        const double n = value(prop.count_bytes, 'u', el.name, row);
        if (!(n >= 0 && n == std::floor(n) && (!ascii || n < 1e9)))  // binary: bytes checked below
          throwInputError(path, where(el.name, row), "a list count that is not a count");
        if (ascii) {
          for (double i = 0; i < n; ++i) value(0, 'f', el.name, row);
        } else {
          if (n * prop.type_bytes > static_cast<double>(text.size() - at_byte))
            throwInputError(path, where(el.name, row), "a list longer than the rest of the file");
          at_byte += static_cast<std::size_t>(n) * static_cast<std::size_t>(prop.type_bytes);
        }
      }
      if (e == vertex) {
        checkFinite(path, "vertex " + std::to_string(row), p);
        points.push_back(p);
      }
    }
  }
  return points;
}

}  // namespace

std::vector<Eigen::Vector3d> readPointCloudFile(const std::string& path) {
  const std::string ext = detail::lowerExtension(path);
  std::vector<Eigen::Vector3d> points;
  if (ext == "ply") {
    points = readPly(path);
  } else if (ext == "xyz" || ext == "txt" || ext == "csv") {
    points = readXyz(path);
  } else {
    detail::checkReadable(path);
    throwInputError(
        path, "",
        "unknown point cloud format \"." + ext + "\" (expected .ply, .xyz, .txt or .csv)");
  }
  if (points.empty()) throwInputError(path, "", "the point cloud has no points");
  return points;
}

namespace {

// ---- Depth inside the union of balls -----------------------------------------
//
// See the header for the argument. Coordinates here are relative to the
// query point p (p is the origin), so that far-from-origin clouds keep their
// digits.

// A candidate is covered by ball k when |q - c_k|^2 < (1 - kCoverTolerance) r^2,
// i.e. strictly inside it by more than about 5e-11 r: the candidates lie on
// their spheres up to rounding (some 1e-15 r relative), so a point on three
// or more spheres at once (exact grids) is not taken as covered by them.
constexpr double kCoverTolerance = 1e-10;
// The work one inside query may do (balls gathered and cover tests count 1,
// pairs and triples tried kPairWork) and the balls it gathers; past either, its answer is a
// lower bound on the depth (see the header).
constexpr std::size_t kMaxWork = std::size_t{1} << 23;
// A pair or triple tried costs about as much as this many cover tests.
constexpr std::size_t kPairWork = 16;
constexpr std::size_t kMaxGathered = 4096;

struct Ball {
  Eigen::Vector3d c;  // centre minus p
  double n;           // |c|
  double s;           // |r - n|: the sphere's points are at least that far from p
  std::uint32_t id;
};

// A covered circle of spheres order[oi], order[oj] and its nearest point's
// distance e.
struct Circle {
  double e;
  std::uint32_t oi, oj;
};

struct DepthScratch {
  std::vector<Circle> circles;
  std::vector<std::pair<std::uint32_t, double>> found;
  std::vector<Ball> balls;           // by increasing n (for the cover check)
  std::vector<std::uint32_t> order;  // indices into balls, by increasing s
};

struct Best {
  double d = std::numeric_limits<double>::infinity();
  Eigen::Vector3d q = Eigen::Vector3d::Zero();
  std::uint32_t id = 0;
};

// Any unit vector normal to the unit vector u.
Eigen::Vector3d anyNormal(const Eigen::Vector3d& u) {
  const Eigen::Vector3d a =
      std::abs(u.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  return u.cross(a).normalized();
}

}  // namespace

struct PointCloudObstacle::Impl {
  struct Adaptor {
    const std::vector<Eigen::Vector3d>* points = nullptr;
    std::size_t kdtree_get_point_count() const { return points->size(); }
    double kdtree_get_pt(std::size_t i, std::size_t d) const {
      return (*points)[i][static_cast<Eigen::Index>(d)];
    }
    template <class Box>
    bool kdtree_get_bbox(Box&) const {
      return false;
    }
  };
  using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, Adaptor>,
                                                   Adaptor, 3, std::uint32_t>;

  std::vector<Eigen::Vector3d> points;
  double radius = 0.0;
  Aabb box;
  Adaptor adaptor;
  std::unique_ptr<Tree> tree;

  // The exact depth of p, strictly inside the union: the distance from p to
  // the nearest point q of the complement, q - p (offset) and the index of a
  // ball q lies on.
  double depth(const Eigen::Vector3d& p, Eigen::Vector3d* offset, std::uint32_t* id) const;
};

double PointCloudObstacle::Impl::depth(const Eigen::Vector3d& p, Eigen::Vector3d* offset,
                                       std::uint32_t* id) const {
  thread_local DepthScratch scratch;
  std::vector<std::pair<std::uint32_t, double>>& found = scratch.found;
  std::vector<Ball>& balls = scratch.balls;
  std::vector<std::uint32_t>& order = scratch.order;
  std::vector<Circle>& circles = scratch.circles;
  const double r = radius;
  const double r2 = r * r;
  const double cover2 = (1.0 - kCoverTolerance) * r2;
  const double two_r2 = 4.0 * r2;  // (2 r)^2: spheres closer than 2 r intersect
  nanoflann::SearchParams params;
  params.sorted = true;
  // The point of ball b's sphere nearest p (any, when p is b's centre).
  const auto radial = [r](const Ball& b) {
    return b.n > 0.0 ? Eigen::Vector3d(b.c * (1.0 - r / b.n)) : Eigen::Vector3d(r, 0.0, 0.0);
  };
  // Never empty below: p lies in a ball, whose centre is within r.
  double R = 3.0 * r;
  std::size_t work = 0;    // balls gathered, cover tests, pairs and triples tried
  bool truncated = false;  // a search kept only the nearest kMaxGathered balls
  for (;;) {
    // Every ball whose centre is within R of p, by increasing distance.
    tree->radiusSearch(p.data(), R * R, found, params);
    // Too many balls: keep the nearest kMaxGathered; every ball nearer than
    // the first one dropped is kept, so that distance is the reach.
    double reach_of_search = R;
    if (found.size() > kMaxGathered) {
      reach_of_search = std::sqrt(found[kMaxGathered].second);
      found.resize(kMaxGathered);
      truncated = true;
    }
    work += found.size();
    balls.clear();
    for (const auto& [i, d2] : found) {
      Ball b;
      b.c = points[i] - p;
      b.n = b.c.norm();
      b.s = std::abs(r - b.n);
      b.id = i;
      balls.push_back(b);
    }
    order.resize(balls.size());
    for (std::uint32_t k = 0; k < order.size(); ++k) order[k] = k;
    std::sort(order.begin(), order.end(),
              [&](std::uint32_t a, std::uint32_t b) { return balls[a].s < balls[b].s; });

    // Whether q (relative to p, |q| = d) is strictly inside a gathered ball:
    // only centres within d + r of p can hold it.
    // The ball that covered the last candidate is tried first: neighbouring
    // candidates are mostly covered by the same ball.
    std::size_t last_cover = 0;
    const auto covered = [&](const Eigen::Vector3d& q, double d) {
      if ((q - balls[last_cover].c).squaredNorm() < cover2) return true;
      const double reach = d + r * (1.0 + 1e-9);
      for (std::size_t k = 0; k < balls.size() && balls[k].n <= reach; ++k, ++work)
        if ((q - balls[k].c).squaredNorm() < cover2) {
          last_cover = k;
          return true;
        }
      return false;
    };
    Best best;
    const auto offer = [&](const Eigen::Vector3d& q, std::uint32_t ball) {
      const double d = q.norm();
      if (d < best.d && !covered(q, d)) {
        best.d = d;
        best.q = q;
        best.id = ball;
      }
    };

    // (a) The radial projections, by increasing distance s_j (every feature
    // of the spheres later in the order is at least s_j away).
    // Past the work budget, each phase stops where its lower bound says no
    // feature not yet offered lies nearer than `unseen`.
    double unseen = std::numeric_limits<double>::infinity();
    for (std::uint32_t j : order) {
      const Ball& bj = balls[j];
      if (bj.s >= best.d) break;
      if (work > kMaxWork) {
        unseen = bj.s;
        break;
      }
      offer(radial(bj), bj.id);
    }
    // (b) The point of each circle (i, j) nearest p (i before j in the
    // order: at least s_j away); the covered ones kept with that distance,
    // which bounds the triple points on them.
    circles.clear();
    // Circles wait for (a) to finish: its features are on no circle.
    const std::size_t circle_end = std::isfinite(unseen) ? 0 : order.size();
    if (std::isfinite(unseen) && !order.empty()) unseen = balls[order.front()].s;
    for (std::size_t oj = 1; oj < circle_end; ++oj) {
      const Ball& bj = balls[order[oj]];
      if (bj.s >= best.d) break;
      if (work > kMaxWork) {
        unseen = bj.s;
        break;
      }
      work += kPairWork * oj;
      for (std::size_t oi = 0; oi < oj; ++oi) {
        const Ball& bi = balls[order[oi]];
        const Eigen::Vector3d a = bj.c - bi.c;
        const double L2 = a.squaredNorm();
        if (!(L2 > 0.0) || L2 > two_r2) continue;  // the same sphere, or disjoint
        const double L = std::sqrt(L2);
        const Eigen::Vector3d u = a / L;
        const Eigen::Vector3d m = 0.5 * (bi.c + bj.c);
        const double h = std::sqrt(std::max(0.0, r2 - 0.25 * L2));
        // p's offset from the axis, in the circle's plane (again made normal
        // to u: near the axis the first difference is rounding, any
        // direction). On the axis (to 1e-12 of the scale), any normal: every
        // point of the circle is as near.
        Eigen::Vector3d w = -m + m.dot(u) * u;
        w -= w.dot(u) * u;
        const double wn = w.norm();
        w = wn > 1e-12 * (m.norm() + r) ? Eigen::Vector3d(w / wn) : anyNormal(u);
        const Eigen::Vector3d qc = m + h * w;
        const double e = qc.norm();
        if (e >= best.d) continue;
        if (!covered(qc, e)) {
          best.d = e;
          best.q = qc;
          best.id = bj.id;
        } else {
          circles.push_back({e, static_cast<std::uint32_t>(oi), static_cast<std::uint32_t>(oj)});
        }
      }
    }
    // (c) The triple points of spheres i, k, j on the covered circles (i, j),
    // k between i and j in the order (each triple once), circles by
    // increasing distance.
    std::sort(circles.begin(), circles.end(),
              [](const Circle& x, const Circle& y) { return x.e < y.e; });
    for (const Circle& circle : circles) {
      if (circle.e >= best.d || circle.e >= unseen) break;
      if (work > kMaxWork) {
        unseen = circle.e;
        break;
      }
      work += kPairWork * (circle.oj - circle.oi);
      const Ball& bi = balls[order[circle.oi]];
      const Ball& bj = balls[order[circle.oj]];
      const Eigen::Vector3d a = bj.c - bi.c;
      const double L2 = a.squaredNorm();
      for (std::size_t ok = circle.oi + 1; ok < circle.oj; ++ok) {
        const Ball& bk = balls[order[ok]];
        const Eigen::Vector3d b = bk.c - bi.c;
        if (b.squaredNorm() > two_r2 || (bk.c - bj.c).squaredNorm() > two_r2) continue;
        const Eigen::Vector3d axb = a.cross(b);
        const double axb2 = axb.squaredNorm();
        // Collinear (or coincident) centres: no common point of three
        // distinct spheres; a repeated one is served by its pair.
        if (!(axb2 > 1e-24 * L2 * L2)) continue;
        const Eigen::Vector3d o = (L2 * b - b.squaredNorm() * a).cross(axb) / (2.0 * axb2);
        const double t2 = r2 - o.squaredNorm();
        if (t2 < 0.0) continue;
        const Eigen::Vector3d centre = bi.c + o;
        const Eigen::Vector3d nrm = axb * (std::sqrt(t2) / std::sqrt(axb2));
        offer(centre + nrm, bj.id);
        offer(centre - nrm, bj.id);
      }
    }
    // Valid among the gathered balls and final when no ungathered ball
    // (centre R or more away) reaches within best.d of p.
    // (Never unset: the gathered balls' complement has a nearest point, a
    // candidate; the guard is for a cover test lost to rounding, which would
    // otherwise grow R for ever: the deepest single ball's depth then.)
    const Ball& nearest = balls.front();  // balls are by increasing n
    if (!std::isfinite(best.d) && found.size() == points.size()) {
      if (offset != nullptr) *offset = radial(nearest);
      if (id != nullptr) *id = nearest.id;
      return r - nearest.n;
    }
    if (!std::isfinite(unseen) && !truncated && best.d + r < R) {
      if (offset != nullptr) *offset = best.q;
      if (id != nullptr) *id = best.id;
      return best.d;
    }
    if (std::isfinite(unseen) || truncated || work > kMaxWork) {
      // Out of budget: a lower bound. No feature nearer than `unseen` was
      // left out, none nearer than reach - r comes from a ball not
      // gathered, and the deepest single ball lies whole in the union.
      const double bound = std::max(r - nearest.n, std::min({best.d, unseen, reach_of_search - r}));
      if (offset != nullptr) {
        // Towards the best candidate (else the deepest ball's radial point),
        // at the bound's distance.
        const Eigen::Vector3d q = std::isfinite(best.d) ? best.q : radial(nearest);
        *offset = q.normalized() * bound;
      }
      if (id != nullptr) *id = std::isfinite(best.d) ? best.id : nearest.id;
      return bound;
    }
    R = std::max(best.d + 1.5 * r, 1.5 * R);
  }
}

PointCloudObstacle::PointCloudObstacle(std::vector<Eigen::Vector3d> points, double radius) {
  if (points.empty()) throw std::invalid_argument("PointCloudObstacle: no points");
  if (points.size() > std::size_t{0xffffffffu})
    throw std::invalid_argument("PointCloudObstacle: more than 2^32 - 1 points");
  if (!(radius > 0.0) || !std::isfinite(radius))
    throw std::invalid_argument("PointCloudObstacle: the radius must be a positive finite number");
  auto impl = std::make_unique<Impl>();
  impl->points = std::move(points);
  impl->radius = radius;
  Eigen::Vector3d lo = impl->points.front(), hi = lo;
  for (const Eigen::Vector3d& p : impl->points) {
    if (!p.allFinite()) throw std::invalid_argument("PointCloudObstacle: a point is not finite");
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  impl->box.min = lo - Eigen::Vector3d::Constant(radius);
  impl->box.max = hi + Eigen::Vector3d::Constant(radius);
  impl->adaptor.points = &impl->points;
  impl->tree =
      std::make_unique<Impl::Tree>(3, impl->adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(16));
  impl->tree->buildIndex();
  impl_ = std::move(impl);
}

PointCloudObstacle::~PointCloudObstacle() = default;

std::size_t PointCloudObstacle::nearest(const Eigen::Vector3d& p_W,
                                        double* squared_distance) const {
  std::uint32_t index = 0;
  double d2 = 0.0;
  nanoflann::KNNResultSet<double, std::uint32_t> result(1);
  result.init(&index, &d2);
  impl_->tree->findNeighbors(result, p_W.data(), nanoflann::SearchParams());
  if (squared_distance != nullptr) *squared_distance = d2;
  return index;
}

double PointCloudObstacle::signedDistance(const Eigen::Vector3d& p_W) const {
  // The norm of the difference, not the root of the tree's squared
  // distance: the same digits as a brute-force reference.
  const std::size_t i = nearest(p_W, nullptr);
  const double d = (p_W - impl_->points[i]).norm() - impl_->radius;
  if (d >= 0.0 || !p_W.allFinite()) return d;
  return -impl_->depth(p_W, nullptr, nullptr);
}

DistanceResult PointCloudObstacle::distance(const Eigen::Vector3d& p_W) const {
  DistanceResult r;
  const std::size_t i = nearest(p_W, nullptr);
  const Eigen::Vector3d v = p_W - impl_->points[i];
  const double n = v.norm();
  r.distance = n - impl_->radius;
  if (r.distance < 0.0) {
    // Inside: d = -|p - q| for the nearest point q of the complement, so
    // the gradient is (q - p) / |q - p|, away from the deepest point.
    std::uint32_t id = 0;
    Eigen::Vector3d offset;
    const double depth = impl_->depth(p_W, &offset, &id);
    r.distance = -depth;
    r.nearest_W = p_W + offset;
    r.gradient_W = offset.normalized();
    r.has_nearest = r.has_gradient = true;
    r.primitive_id = static_cast<int>(std::min<std::uint32_t>(id, 0x7fffffff));
    return r;
  }
  r.gradient_W = n > 0.0 ? Eigen::Vector3d(v / n) : Eigen::Vector3d::Zero();
  r.nearest_W =
      impl_->points[i] + impl_->radius * (n > 0.0 ? r.gradient_W : Eigen::Vector3d::UnitX());
  r.has_nearest = r.has_gradient = true;
  r.primitive_id = static_cast<int>(std::min<std::size_t>(i, 0x7fffffff));
  return r;
}

DistanceResult PointCloudObstacle::distance(const Eigen::Vector3d& p_W,
                                            const DistanceRequest& request) const {
  if (request.nearest_point || request.gradient) return distance(p_W);
  DistanceResult r;
  r.distance = signedDistance(p_W);
  r.primitive_id = -1;
  return r;
}

Aabb PointCloudObstacle::bounds() const { return impl_->box; }
double PointCloudObstacle::radius() const { return impl_->radius; }
const std::vector<Eigen::Vector3d>& PointCloudObstacle::points() const { return impl_->points; }

std::shared_ptr<PointCloudObstacle> loadPointCloudObstacle(const ObstacleSpec& spec) {
  detail::checkSpecFile(spec);
  const FileSource& file = detail::fileOf(spec);
  std::vector<Eigen::Vector3d> points = readPointCloudFile(file.path);
  const Eigen::Matrix3d R = file.transform.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = file.transform.topRightCorner<3, 1>();
  for (Eigen::Vector3d& p : points) p = R * (file.scale * p) + t;
  try {
    return std::make_shared<PointCloudObstacle>(std::move(points), file.radius);
  } catch (const std::invalid_argument& e) {
    throwInputError(file.path, "", e.what());
  }
}

}  // namespace cannula::geometry
