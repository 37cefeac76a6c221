#include "cannula/geometry/tetmesh_file.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

#include "cannula/core/error.h"
#include "cannula/geometry/mesh_file.h"
#include "file_check.h"
#include "vtk_file.h"

namespace cannula::geometry {

namespace {

using Vec3 = Eigen::Vector3d;

/// The file as lines of whitespace-separated tokens, with line numbers for
/// messages. `comment` starts a comment running to the end of the line.
class Lines {
 public:
  Lines(const std::string& path, char comment) : path_(path) {
    const std::string text = detail::readRegularFile(path);
    int number = 0;
    for (std::size_t begin = 0; begin < text.size();) {
      std::size_t end = text.find('\n', begin);
      if (end == std::string::npos) end = text.size();
      ++number;
      std::size_t stop = end;
      if (comment) {
        const void* c = std::memchr(text.data() + begin, comment, end - begin);
        if (c) stop = static_cast<std::size_t>(static_cast<const char*>(c) - text.data());
      }
      std::vector<std::string> tokens;
      for (std::size_t i = begin; i < stop;) {
        while (i < stop && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
        const std::size_t first = i;
        while (i < stop && !std::isspace(static_cast<unsigned char>(text[i]))) ++i;
        if (i > first) tokens.emplace_back(text, first, i - first);
      }
      begin = end + 1;
      if (tokens.empty()) continue;
      const std::size_t before = total_tokens_;
      total_tokens_ += tokens.size();
      lines_.push_back({number, std::move(tokens), before});
    }
  }

  bool done() const { return next_ >= lines_.size(); }
  /// The next non-empty line; `what` says what was expected at the end of file.
  const std::vector<std::string>& next(const std::string& what) {
    if (done())
      throwInputError(path_, "line " + std::to_string(lastLine() + 1),
                      "unexpected end of file (expected " + what + ")");
    current_ = next_++;
    return lines_[current_].tokens;
  }
  int line() const { return lines_.empty() ? 0 : lines_[current_].number; }
  int lastLine() const { return lines_.empty() ? 0 : lines_.back().number; }
  [[noreturn]] void fail(const std::string& what) const {
    throwInputError(path_, "line " + std::to_string(line()), what);
  }
  /// At least n tokens on the current line.
  void need(const std::vector<std::string>& t, std::size_t n, const std::string& what) const {
    if (t.size() < n)
      fail("expected " + what + " (" + std::to_string(n) + " values), got " +
           std::to_string(t.size()));
  }
  double number(const std::string& s) const {
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(s.c_str(), &end);
    if (end == s.c_str() || *end != '\0') fail("\"" + s + "\" is not a number");
    if (!std::isfinite(v)) fail("\"" + s + "\" is not a finite number");
    return v;
  }
  long long integer(const std::string& s) const {
    char* end = nullptr;
    errno = 0;
    const long long v = std::strtoll(s.c_str(), &end, 10);
    if (end == s.c_str() || *end != '\0') fail("\"" + s + "\" is not an integer");
    if (errno == ERANGE) fail("\"" + s + "\" is out of the integer range");
    return v;
  }
  long long count(const std::string& s) const {
    const long long v = integer(s);
    if (v < 0) fail("\"" + s + "\" is not a count");
    return v;
  }
  /// A header's count of items, each taking `lines_each` more lines, checked
  /// against the lines the file has left before anything is allocated.
  void checkLinesLeft(long long n, long long lines_each, const std::string& items) const {
    const auto left = static_cast<unsigned long long>(lines_.size() - next_);
    unsigned long long need = 0;
    if (__builtin_mul_overflow(static_cast<unsigned long long>(n),
                               static_cast<unsigned long long>(lines_each), &need) ||
        need > left)
      fail("unexpected end of file: the header says " + std::to_string(n) + " " + items +
           ", only " + std::to_string(left) + (left == 1 ? " line follows" : " lines follow"));
  }
  /// Same for items of `tokens_each` values in a token stream.
  void checkTokensLeft(long long n, long long tokens_each, const std::string& items) const {
    std::size_t used = total_tokens_;
    if (tok_line_ < lines_.size()) used = lines_[tok_line_].tokens_before + tok_index_;
    const auto left = static_cast<unsigned long long>(total_tokens_ - used);
    unsigned long long need = 0;
    if (__builtin_mul_overflow(static_cast<unsigned long long>(n),
                               static_cast<unsigned long long>(tokens_each), &need) ||
        need > left)
      fail("unexpected end of file: the header says " + std::to_string(n) + " " + items +
           ", only " + std::to_string(left) + (left == 1 ? " value follows" : " values follow"));
  }

  /// Token stream view (for formats that do not care about lines).
  bool nextToken(std::string& tok) {
    while (tok_line_ < lines_.size()) {
      if (tok_index_ < lines_[tok_line_].tokens.size()) {
        current_ = tok_line_;
        tok = lines_[tok_line_].tokens[tok_index_++];
        return true;
      }
      ++tok_line_;
      tok_index_ = 0;
    }
    return false;
  }
  std::string token(const std::string& what) {
    std::string t;
    if (!nextToken(t))
      throwInputError(path_, "line " + std::to_string(lastLine() + 1),
                      "unexpected end of file (expected " + what + ")");
    return t;
  }
  void startTokensAt(std::size_t line_index) {
    tok_line_ = line_index;
    tok_index_ = 0;
  }
  std::size_t nextIndex() const { return next_; }

 private:
  struct Line {
    int number;
    std::vector<std::string> tokens;
    std::size_t tokens_before;  // in earlier lines
  };
  std::string path_;
  std::vector<Line> lines_;
  std::size_t total_tokens_ = 0;
  std::size_t next_ = 0;
  std::size_t current_ = 0;
  std::size_t tok_line_ = 0;
  std::size_t tok_index_ = 0;
};

struct Builder {
  TetMesh mesh;
  std::vector<int> tet_lines;
};

// Nodes per Gmsh element type (the types Gmsh writes; others are refused).
int gmshNodesPerElement(long long type) {
  static const std::unordered_map<long long, int> kNodes = {
      {1, 2},   {2, 3},   {3, 4},   {4, 4},   {5, 8},   {6, 6},   {7, 5},   {8, 3},   {9, 6},
      {10, 9},  {11, 10}, {12, 27}, {13, 18}, {14, 14}, {15, 1},  {16, 8},  {17, 20}, {18, 15},
      {19, 13}, {20, 9},  {21, 10}, {22, 12}, {23, 15}, {24, 15}, {25, 21}, {26, 4},  {27, 5},
      {28, 6},  {29, 20}, {30, 35}, {31, 56}, {92, 64}, {93, 125}};
  const auto it = kNodes.find(type);
  return it == kNodes.end() ? -1 : it->second;
}

void skipSection(Lines& in, const std::string& name) {
  const std::string end = "$End" + name.substr(1);
  while (true) {
    const auto& t = in.next(end);
    if (t[0] == end) return;
  }
}

TetMesh readGmsh(const std::string& path) {
  Lines in(path, 0);
  std::unordered_map<long long, int> node_index;
  Builder b;
  int version_major = 0;
  bool have_nodes = false, have_elements = false;
  auto nodeOf = [&](const std::string& s) {
    const auto it = node_index.find(in.integer(s));
    if (it == node_index.end())
      in.fail("element refers to node " + s + ", which $Nodes does not list");
    return it->second;
  };
  auto addTet = [&](const std::vector<std::string>& t, std::size_t first) {
    b.mesh.tets.push_back(
        {nodeOf(t[first]), nodeOf(t[first + 1]), nodeOf(t[first + 2]), nodeOf(t[first + 3])});
    b.tet_lines.push_back(in.line());
  };
  while (!in.done()) {
    const auto& head = in.next("a section");
    const std::string section = head[0];
    if (section == "$MeshFormat") {
      const auto& t = in.next("the format line");
      in.need(t, 3, "version file-type data-size");
      const double version = in.number(t[0]);
      if (in.integer(t[1]) != 0) in.fail("binary .msh is not supported; save the mesh as ASCII");
      if (version >= 2.0 && version < 3.0) {
        version_major = 2;
      } else if (std::abs(version - 4.1) < 1e-9) {
        version_major = 4;
      } else {
        in.fail("MSH format " + t[0] + " is not supported (2.2 or 4.1 ASCII)");
      }
      skipSection(in, section);
    } else if (section == "$Nodes") {
      if (version_major == 0) in.fail("$Nodes before $MeshFormat");
      if (version_major == 2) {
        const long long n = in.count(in.next("the node count")[0]);
        in.checkLinesLeft(n, 1, "nodes");
        for (long long i = 0; i < n; ++i) {
          const auto& t = in.next("a node");
          in.need(t, 4, "node-number x y z");
          node_index[in.integer(t[0])] = static_cast<int>(b.mesh.nodes.size());
          b.mesh.nodes.emplace_back(in.number(t[1]), in.number(t[2]), in.number(t[3]));
        }
      } else {
        const auto& h = in.next("the $Nodes header");
        in.need(h, 4, "numEntityBlocks numNodes minNodeTag maxNodeTag");
        const long long blocks = in.count(h[0]);
        in.checkLinesLeft(blocks, 1, "node blocks");
        for (long long k = 0; k < blocks; ++k) {
          const auto& bh = in.next("an entity block header");
          in.need(bh, 4, "entityDim entityTag parametric numNodesInBlock");
          const bool parametric = in.integer(bh[2]) != 0;
          const long long n = in.count(bh[3]);
          in.checkLinesLeft(n, 2, "nodes (a tag line and a coordinate line each)");
          std::vector<long long> tags;
          tags.reserve(static_cast<std::size_t>(n));
          for (long long i = 0; i < n; ++i) tags.push_back(in.integer(in.next("a node tag")[0]));
          for (long long i = 0; i < n; ++i) {
            const auto& t = in.next("node coordinates");
            in.need(t, parametric ? 4 : 3, "x y z");
            node_index[tags[static_cast<std::size_t>(i)]] = static_cast<int>(b.mesh.nodes.size());
            b.mesh.nodes.emplace_back(in.number(t[0]), in.number(t[1]), in.number(t[2]));
          }
        }
      }
      have_nodes = true;
      if (in.next("$EndNodes")[0] != "$EndNodes") in.fail("expected $EndNodes");
    } else if (section == "$Elements") {
      if (!have_nodes) in.fail("$Elements before $Nodes");
      if (version_major == 2) {
        const long long n = in.count(in.next("the element count")[0]);
        in.checkLinesLeft(n, 1, "elements");
        for (long long i = 0; i < n; ++i) {
          const auto& t = in.next("an element");
          in.need(t, 3, "elm-number elm-type number-of-tags");
          const long long type = in.integer(t[1]);
          const long long ntags = in.count(t[2]);
          const int nn = gmshNodesPerElement(type);
          if (nn < 0) in.fail("unknown element type " + t[1]);
          // ntags may be anything up to 2^63: compare before adding.
          if (ntags > static_cast<long long>(t.size()))
            in.fail("the element says " + t[2] + " tags, the line has " + std::to_string(t.size()) +
                    " values");
          const std::size_t first_node = 3 + static_cast<std::size_t>(ntags);
          in.need(t, first_node + static_cast<std::size_t>(nn), "the element's tags and nodes");
          if (type == 4 || type == 11) addTet(t, first_node);
        }
      } else {
        const auto& h = in.next("the $Elements header");
        in.need(h, 4, "numEntityBlocks numElements minElementTag maxElementTag");
        const long long blocks = in.count(h[0]);
        in.checkLinesLeft(blocks, 1, "element blocks");
        for (long long k = 0; k < blocks; ++k) {
          const auto& bh = in.next("an entity block header");
          in.need(bh, 4, "entityDim entityTag elementType numElementsInBlock");
          const long long type = in.integer(bh[2]);
          const long long n = in.count(bh[3]);
          in.checkLinesLeft(n, 1, "elements");
          const int nn = gmshNodesPerElement(type);
          if (nn < 0) in.fail("unknown element type " + bh[2]);
          for (long long i = 0; i < n; ++i) {
            const auto& t = in.next("an element");
            in.need(t, static_cast<std::size_t>(1 + nn), "elementTag and the element's nodes");
            if (type == 4 || type == 11) addTet(t, 1);
          }
        }
      }
      have_elements = true;
      if (in.next("$EndElements")[0] != "$EndElements") in.fail("expected $EndElements");
    } else if (!section.empty() && section[0] == '$' && section.rfind("$End", 0) != 0) {
      skipSection(in, section);  // $PhysicalNames, $Entities, ...
    } else {
      in.fail("unexpected \"" + section + "\" outside a section");
    }
  }
  if (version_major == 0) throwInputError(path, "", "no $MeshFormat section: not a Gmsh .msh file");
  if (!have_elements || b.mesh.tets.empty())
    throwInputError(path, "", "no tetrahedra (element type 4 or 11) in the mesh");
  return b.mesh;
}

TetMesh readTetGen(const std::string& path, const std::string& ext) {
  const std::string stem = path.substr(0, path.size() - ext.size() - 1);
  const std::string node_path = stem + ".node", ele_path = stem + ".ele";
  TetMesh mesh;
  long long first_index = 0;
  {
    Lines in(node_path, '#');
    const auto& h = in.next("the .node header");
    in.need(h, 1, "number-of-points");
    const long long n = in.count(h[0]);
    if (h.size() > 1 && in.integer(h[1]) != 3) in.fail("dimension must be 3");
    in.checkLinesLeft(n, 1, "points");
    mesh.nodes.reserve(static_cast<std::size_t>(n));
    for (long long i = 0; i < n; ++i) {
      const auto& t = in.next("a point");
      in.need(t, 4, "point-number x y z");
      const long long index = in.integer(t[0]);
      if (i == 0) first_index = index;
      long long expected = 0;
      if (__builtin_add_overflow(first_index, i, &expected))
        in.fail("point number " + t[0] + " overflows: points are numbered from " +
                std::to_string(first_index));
      if (index != expected)
        in.fail("point number " + t[0] + ", expected " + std::to_string(expected));
      mesh.nodes.emplace_back(in.number(t[1]), in.number(t[2]), in.number(t[3]));
    }
    if (n == 0) in.fail("no points");
  }
  Lines in(ele_path, '#');
  const auto& h = in.next("the .ele header");
  in.need(h, 2, "number-of-tetrahedra nodes-per-tetrahedron");
  const long long n = in.count(h[0]);
  const long long per = in.integer(h[1]);
  if (per != 4 && per != 10) in.fail("nodes per tetrahedron must be 4 or 10, got " + h[1]);
  in.checkLinesLeft(n, 1, "tetrahedra");
  mesh.tets.reserve(static_cast<std::size_t>(n));
  for (long long i = 0; i < n; ++i) {
    const auto& t = in.next("a tetrahedron");
    in.need(t, static_cast<std::size_t>(1 + per), "tetrahedron-number and its nodes");
    std::array<int, 4> tet{};
    for (int k = 0; k < 4; ++k) {
      long long node = 0;
      if (__builtin_sub_overflow(in.integer(t[1 + k]), first_index, &node) || node < 0 ||
          node >= static_cast<long long>(mesh.nodes.size()))
        in.fail("node " + t[1 + k] + " is not in " + node_path);
      tet[k] = static_cast<int>(node);
    }
    mesh.tets.push_back(tet);
  }
  if (mesh.tets.empty()) throwInputError(ele_path, "", "no tetrahedra in the mesh");
  return mesh;
}

// BINARY legacy files and XML .vtu go to the VTK readers (vtk_file.h); the
// ASCII legacy reader below predates them and keeps its line-exact messages.
TetMesh readVtkBinaryOrXml(const std::string& path) {
  const detail::VtkDataSet data = detail::readVtkFile(path);
  TetMesh mesh;
  mesh.tets = detail::vtkTetrahedra(data, path);
  mesh.nodes = data.points;
  return mesh;
}

// The third line of a legacy file says ASCII or BINARY.
bool isBinaryLegacy(const std::string& path) {
  const std::string text = detail::readRegularFile(path);
  std::size_t line = 0, begin = 0;
  while (line < 2 && begin < text.size()) {
    const std::size_t end = text.find('\n', begin);
    if (end == std::string::npos) return false;
    begin = end + 1;
    ++line;
  }
  while (begin < text.size() && std::isspace(static_cast<unsigned char>(text[begin]))) ++begin;
  std::string word;
  for (std::size_t i = begin; i < text.size() && i < begin + 6; ++i)
    word += static_cast<char>(std::toupper(static_cast<unsigned char>(text[i])));
  return word == "BINARY";
}

TetMesh readVtk(const std::string& path) {
  if (isBinaryLegacy(path)) return readVtkBinaryOrXml(path);
  Lines in(path, 0);
  // Header, title and encoding are whole lines.
  const auto& h = in.next("the VTK header");
  if (h.size() < 2 || h[0] != "#" || h[1] != "vtk")
    in.fail("not a VTK legacy file (expected \"# vtk DataFile Version x.x\")");
  in.next("the title");
  const auto& enc = in.next("ASCII or BINARY");
  if (enc[0] != "ASCII") in.fail("only ASCII VTK files are supported, got " + enc[0]);
  in.startTokensAt(in.nextIndex());
  TetMesh mesh;
  std::vector<std::vector<long long>> cells;
  std::vector<long long> types;
  std::vector<int> cell_lines;
  bool have_points = false, have_cells = false, have_types = false;
  std::string tok;
  while (in.nextToken(tok) && !(have_points && have_cells && have_types)) {
    if (tok == "DATASET") {
      const std::string kind = in.token("the dataset type");
      if (kind != "UNSTRUCTURED_GRID") in.fail("dataset " + kind + " is not an UNSTRUCTURED_GRID");
    } else if (tok == "POINTS") {
      const long long n = in.count(in.token("the point count"));
      in.token("the point data type");
      in.checkTokensLeft(n, 3, "points (3 values each)");
      mesh.nodes.reserve(static_cast<std::size_t>(n));
      for (long long i = 0; i < n; ++i) {
        const double x = in.number(in.token("a coordinate"));
        const double y = in.number(in.token("a coordinate"));
        const double z = in.number(in.token("a coordinate"));
        mesh.nodes.emplace_back(x, y, z);
      }
      have_points = true;
    } else if (tok == "CELLS") {
      const long long a = in.count(in.token("the cell count"));
      const long long size = in.count(in.token("the cell list size"));
      in.checkTokensLeft(size, 1, "values in the cell list");
      std::string t = in.token("cell data");
      if (t == "OFFSETS") {  // format 5.x: offsets then connectivity
        in.token("the offsets' data type");
        in.checkTokensLeft(a, 1, "cell offsets");
        std::vector<long long> offsets;
        for (long long i = 0; i < a; ++i) offsets.push_back(in.count(in.token("an offset")));
        if (in.token("CONNECTIVITY") != "CONNECTIVITY") in.fail("expected CONNECTIVITY");
        in.token("the connectivity's data type");
        in.checkTokensLeft(size, 1, "connectivity entries");
        std::vector<long long> conn;
        std::vector<int> conn_lines;
        for (long long i = 0; i < size; ++i) {
          conn.push_back(in.count(in.token("a point index")));
          conn_lines.push_back(in.line());
        }
        for (long long i = 0; i + 1 < a; ++i) {
          const long long lo = offsets[i], hi = offsets[i + 1];
          if (lo > hi || hi > size) in.fail("cell offsets are not increasing within the list");
          cells.emplace_back(conn.begin() + lo, conn.begin() + hi);
          cell_lines.push_back(lo < hi ? conn_lines[lo] : in.line());
        }
      } else {
        if (a > size)
          in.fail("CELLS says " + std::to_string(a) + " cells in " + std::to_string(size) +
                  " values");
        long long read = 0;
        for (long long i = 0; i < a; ++i) {
          const long long n = in.count(i == 0 ? t : in.token("a cell's point count"));
          cell_lines.push_back(in.line());
          if (n >= size - read)
            in.fail("a cell of " + std::to_string(n) + " points overruns the CELLS size " +
                    std::to_string(size));
          std::vector<long long> cell;
          for (long long k = 0; k < n; ++k) cell.push_back(in.count(in.token("a point index")));
          cells.push_back(std::move(cell));
          read += n + 1;
        }
        if (read != size)
          in.fail("CELLS size " + std::to_string(size) + " does not match the list");
      }
      have_cells = true;
    } else if (tok == "CELL_TYPES") {
      const long long n = in.count(in.token("the cell type count"));
      in.checkTokensLeft(n, 1, "cell types");
      for (long long i = 0; i < n; ++i) types.push_back(in.integer(in.token("a cell type")));
      have_types = true;
    } else if (tok == "POINT_DATA" || tok == "CELL_DATA") {
      break;
    }
  }
  if (!have_points) throwInputError(path, "", "no POINTS");
  if (!have_cells || !have_types) throwInputError(path, "", "no CELLS and CELL_TYPES");
  if (types.size() != cells.size())
    throwInputError(
        path, "CELL_TYPES",
        std::to_string(types.size()) + " types for " + std::to_string(cells.size()) + " cells");
  for (std::size_t i = 0; i < cells.size(); ++i) {
    if (types[i] != 10 && types[i] != 24) continue;  // tetra, quadratic tetra
    const std::size_t want = types[i] == 10 ? 4 : 10;
    const std::string where = "line " + std::to_string(cell_lines[i]);
    if (cells[i].size() != want)
      throwInputError(path, where, "a tetrahedral cell needs " + std::to_string(want) + " points");
    std::array<int, 4> tet{};
    for (int k = 0; k < 4; ++k) {
      if (cells[i][k] >= static_cast<long long>(mesh.nodes.size()))
        throwInputError(path, where,
                        "point index " + std::to_string(cells[i][k]) + " out of range");
      tet[k] = static_cast<int>(cells[i][k]);
    }
    mesh.tets.push_back(tet);
  }
  if (mesh.tets.empty()) throwInputError(path, "", "no tetrahedral cells (VTK type 10 or 24)");
  return mesh;
}

}  // namespace

TetMesh readTetMeshFile(const std::string& path) {
  const std::string ext = detail::lowerExtension(path);
  if (ext == "msh") return readGmsh(path);
  if (ext == "node" || ext == "ele") return readTetGen(path, ext);
  if (ext == "vtk") return readVtk(path);
  if (ext == "vtu") return readVtkBinaryOrXml(path);
  detail::checkReadable(path);
  throwInputError(
      path, "",
      "unknown tetrahedral mesh format \"." + ext + "\" (expected .msh, .node/.ele, .vtk or .vtu)");
}

TriangleMesh tetMeshBoundary(const TetMesh& mesh) {
  struct Face {
    std::array<int, 3> key;  // sorted
    std::array<int, 3> tri;  // outward
  };
  std::vector<Face> faces;
  faces.reserve(4 * mesh.tets.size());
  const int n = static_cast<int>(mesh.nodes.size());
  for (std::size_t i = 0; i < mesh.tets.size(); ++i) {
    std::array<int, 4> t = mesh.tets[i];
    for (int k : t)
      if (k < 0 || k >= n)
        throw std::invalid_argument("tetrahedron " + std::to_string(i) +
                                    " refers to a missing node");
    const Vec3 &a = mesh.nodes[t[0]], &b = mesh.nodes[t[1]], &c = mesh.nodes[t[2]],
               &d = mesh.nodes[t[3]];
    const double vol6 = (b - a).dot((c - a).cross(d - a));
    const double scale = std::max({(b - a).norm(), (c - a).norm(), (d - a).norm()});
    if (!(std::abs(vol6) > 1e-12 * scale * scale * scale))
      throw std::invalid_argument("tetrahedron " + std::to_string(i) + " has zero volume");
    if (vol6 < 0) std::swap(t[2], t[3]);
    // Positive tetrahedron (a, b, c, d): faces opposite each corner, outward.
    const std::array<std::array<int, 3>, 4> out = {
        {{t[1], t[2], t[3]}, {t[0], t[3], t[2]}, {t[0], t[1], t[3]}, {t[0], t[2], t[1]}}};
    for (const auto& f : out) {
      std::array<int, 3> key = f;
      std::sort(key.begin(), key.end());
      faces.push_back({key, f});
    }
  }
  std::sort(faces.begin(), faces.end(), [](const Face& x, const Face& y) { return x.key < y.key; });
  TriangleMesh boundary;
  boundary.vertices = mesh.nodes;
  for (std::size_t i = 0; i < faces.size();) {
    std::size_t j = i;
    while (j < faces.size() && faces[j].key == faces[i].key) ++j;
    if (j - i == 1) boundary.triangles.push_back(faces[i].tri);
    if (j - i > 2)
      throw std::invalid_argument("a face is shared by " + std::to_string(j - i) + " tetrahedra");
    i = j;
  }
  return boundary;
}

std::shared_ptr<MeshObstacle> loadTetMeshObstacle(const ObstacleSpec& spec) {
  detail::checkSpecFile(spec);
  const FileSource& file = detail::fileOf(spec);
  TetMesh tets = readTetMeshFile(file.path);
  const Eigen::Matrix3d R = file.transform.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = file.transform.topRightCorner<3, 1>();
  for (Vec3& v : tets.nodes) v = R * (file.scale * v) + t;
  std::shared_ptr<MeshObstacle> obstacle;
  try {
    obstacle = std::make_shared<MeshObstacle>(tetMeshBoundary(tets),
                                              MeshObstacleOptions{ObstacleKind::kTetMesh, false});
  } catch (const std::invalid_argument& e) {
    throwInputError(file.path, "", std::string("degenerate tetrahedral mesh: ") + e.what());
  }
  if (!obstacle->closed())
    std::cerr << "cannula: warning: " << file.path << ": the tetrahedral mesh's boundary is "
              << obstacle->describe() << "\n";
  return obstacle;
}

}  // namespace cannula::geometry
