#include "vtk_file.h"

#include <expat.h>
#include <zlib.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <climits>
#include <cmath>
#include <cstring>
#include <map>
#include <memory>

#include "cannula/core/error.h"
#include "file_check.h"

namespace cannula::geometry::detail {

namespace {

std::string upper(std::string s) {
  for (char& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

// ---------------------------------------------------------------------------
// Scalars as stored in a file: a type and a byte order.

enum class Scalar { kInt8, kUInt8, kInt16, kUInt16, kInt32, kUInt32, kInt64, kUInt64, kF32, kF64 };

int sizeOf(Scalar s) {
  switch (s) {
    case Scalar::kInt8:
    case Scalar::kUInt8:
      return 1;
    case Scalar::kInt16:
    case Scalar::kUInt16:
      return 2;
    case Scalar::kInt32:
    case Scalar::kUInt32:
    case Scalar::kF32:
      return 4;
    default:
      return 8;
  }
}

bool isFloat(Scalar s) { return s == Scalar::kF32 || s == Scalar::kF64; }

// The legacy format's type names (vtkDataWriter); "long" is 8 bytes as on
// the LP64 machines that write it.
bool legacyScalar(const std::string& name, Scalar& s) {
  static const std::map<std::string, Scalar> kTypes = {{"char", Scalar::kInt8},
                                                       {"signed_char", Scalar::kInt8},
                                                       {"unsigned_char", Scalar::kUInt8},
                                                       {"short", Scalar::kInt16},
                                                       {"unsigned_short", Scalar::kUInt16},
                                                       {"int", Scalar::kInt32},
                                                       {"unsigned_int", Scalar::kUInt32},
                                                       {"long", Scalar::kInt64},
                                                       {"unsigned_long", Scalar::kUInt64},
                                                       {"vtktypeint64", Scalar::kInt64},
                                                       {"vtktypeuint64", Scalar::kUInt64},
                                                       {"vtkidtype", Scalar::kInt64},
                                                       {"float", Scalar::kF32},
                                                       {"double", Scalar::kF64}};
  std::string lower = name;
  for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  const auto it = kTypes.find(lower);
  if (it == kTypes.end()) return false;
  s = it->second;
  return true;
}

bool xmlScalar(const std::string& name, Scalar& s) {
  static const std::map<std::string, Scalar> kTypes = {
      {"Int8", Scalar::kInt8},     {"UInt8", Scalar::kUInt8},   {"Int16", Scalar::kInt16},
      {"UInt16", Scalar::kUInt16}, {"Int32", Scalar::kInt32},   {"UInt32", Scalar::kUInt32},
      {"Int64", Scalar::kInt64},   {"UInt64", Scalar::kUInt64}, {"Float32", Scalar::kF32},
      {"Float64", Scalar::kF64},   {"Char", Scalar::kInt8},     {"UChar", Scalar::kUInt8}};
  const auto it = kTypes.find(name);
  if (it == kTypes.end()) return false;
  s = it->second;
  return true;
}

std::uint64_t loadUnsigned(const char* p, int size, bool big_endian) {
  std::uint64_t v = 0;
  for (int i = 0; i < size; ++i) {
    const auto byte = static_cast<std::uint64_t>(static_cast<unsigned char>(p[i]));
    v |= byte << (8 * (big_endian ? size - 1 - i : i));
  }
  return v;
}

// One value as a double (any type) or as an integer (integer types only;
// false for an unsigned 64-bit value past INT64_MAX).
double loadDouble(const char* p, Scalar s, bool big) {
  const std::uint64_t u = loadUnsigned(p, sizeOf(s), big);
  switch (s) {
    case Scalar::kF32: {
      const auto bits = static_cast<std::uint32_t>(u);
      float f;
      std::memcpy(&f, &bits, 4);
      return f;
    }
    case Scalar::kF64: {
      double d;
      std::memcpy(&d, &u, 8);
      return d;
    }
    case Scalar::kInt8:
      return static_cast<std::int8_t>(u);
    case Scalar::kInt16:
      return static_cast<std::int16_t>(u);
    case Scalar::kInt32:
      return static_cast<std::int32_t>(u);
    case Scalar::kInt64:
      return static_cast<double>(static_cast<std::int64_t>(u));
    default:
      return static_cast<double>(u);
  }
}

bool loadInteger(const char* p, Scalar s, bool big, std::int64_t& out) {
  const std::uint64_t u = loadUnsigned(p, sizeOf(s), big);
  switch (s) {
    case Scalar::kInt8:
      out = static_cast<std::int8_t>(u);
      return true;
    case Scalar::kInt16:
      out = static_cast<std::int16_t>(u);
      return true;
    case Scalar::kInt32:
      out = static_cast<std::int32_t>(u);
      return true;
    case Scalar::kInt64:
      out = static_cast<std::int64_t>(u);
      return true;
    case Scalar::kUInt64:
      if (u > static_cast<std::uint64_t>(INT64_MAX)) return false;
      out = static_cast<std::int64_t>(u);
      return true;
    case Scalar::kUInt8:
    case Scalar::kUInt16:
    case Scalar::kUInt32:
      out = static_cast<std::int64_t>(u);
      return true;
    default:
      return false;
  }
}

// Numbers of ASCII text (from_chars: no locale, no allocation).
bool parseDouble(const char* b, const char* e, double& v) {
  if (b < e && *b == '+') ++b;
  const auto r = std::from_chars(b, e, v);
  return r.ec == std::errc() && r.ptr == e;
}

bool parseInteger(const char* b, const char* e, std::int64_t& v) {
  if (b < e && *b == '+') ++b;
  const auto r = std::from_chars(b, e, v);
  return r.ec == std::errc() && r.ptr == e;
}

bool isSpace(char c) {
  return c == ' ' || c == '\n' || c == '\r' || c == '\t' || c == '\f' || c == '\v';
}

// Cells given as offsets and connectivity: offsets start at 0, never
// decrease and end at the connectivity's size.
void checkCells(const VtkCells& cells, const std::string& path, const std::string& where) {
  if (cells.offsets.empty()) {
    if (!cells.connectivity.empty()) throwInputError(path, where, "connectivity without offsets");
    return;
  }
  if (cells.offsets.front() != 0)
    throwInputError(
        path, where,
        "the first cell offset is " + std::to_string(cells.offsets.front()) + ", not 0");
  for (std::size_t i = 1; i < cells.offsets.size(); ++i)
    if (cells.offsets[i] < cells.offsets[i - 1])
      throwInputError(path, where, "cell offsets decrease at cell " + std::to_string(i - 1));
  if (static_cast<std::uint64_t>(cells.offsets.back()) != cells.connectivity.size())
    throwInputError(path, where,
                    "the cell offsets end at " + std::to_string(cells.offsets.back()) +
                        " but the connectivity has " + std::to_string(cells.connectivity.size()) +
                        " entries");
}

// ---------------------------------------------------------------------------
// Legacy .vtk: keywords and ASCII numbers are whitespace-separated words;
// BINARY arrays start after the line that announces them, big-endian.

class Legacy {
 public:
  explicit Legacy(const std::string& path) : path_(path), text_(readRegularFile(path)) {}

  VtkDataSet read() {
    readHeader();
    VtkDataSet data;
    bool have_points = false;
    skipSpace();
    const std::size_t dataset_at = pos_;
    if (upper(word("DATASET")) != "DATASET") fail(dataset_at, "expected DATASET");
    data.type = upper(word("the dataset type"));
    const bool poly = data.type == "POLYDATA", grid = data.type == "UNSTRUCTURED_GRID";
    if (!poly && !grid)
      fail(dataset_at, "dataset " + data.type +
                           " is neither POLYDATA nor UNSTRUCTURED_GRID (a surface or a "
                           "tetrahedral mesh)");
    bool have_cells = false, have_types = false;
    while (true) {
      skipSpace();
      if (pos_ >= text_.size()) break;
      const std::size_t at = pos_;
      const std::string key = upper(word("a section"));
      if (key == "POINT_DATA" || key == "CELL_DATA") break;  // attributes follow geometry
      if (key == "FIELD") {
        skipField(at);
      } else if (key == "METADATA") {
        skipMetadata();
      } else if (key == "POINTS") {
        const std::uint64_t n = count(word("the point count"), at);
        const Scalar type = scalar(word("the point data type"), at);
        std::vector<double> xyz;
        readDoubles(n, 3, type, at, "points", xyz);
        data.points.resize(n);
        for (std::uint64_t i = 0; i < n; ++i) {
          data.points[i] = Eigen::Vector3d(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
          if (!data.points[i].allFinite())
            fail(at,
                 "point " + std::to_string(i) + " has a coordinate that is not a finite number");
        }
        have_points = true;
      } else if (poly && (key == "VERTICES" || key == "LINES" || key == "POLYGONS" ||
                          key == "TRIANGLE_STRIPS")) {
        VtkCells cells = readCells(at, key);
        if (key == "POLYGONS") data.polys = std::move(cells);
        if (key == "TRIANGLE_STRIPS") data.strips = std::move(cells);
      } else if (grid && key == "CELLS") {
        data.cells = readCells(at, key);
        data.cells_where = where(at);
        have_cells = true;
      } else if (grid && key == "CELL_TYPES") {
        const std::uint64_t n = count(word("the cell type count"), at);
        readIntegers(n, Scalar::kInt32, at, "cell types", data.cell_types);
        have_types = true;
      } else {
        fail(at, "unexpected \"" + key + "\" in a " + data.type + " data set");
      }
    }
    if (!have_points) throwInputError(path_, "", "no POINTS");
    if (grid) {
      if (!have_cells || !have_types) throwInputError(path_, "", "no CELLS and CELL_TYPES");
      if (data.cell_types.size() != data.cells.size())
        throwInputError(path_, "CELL_TYPES",
                        std::to_string(data.cell_types.size()) + " types for " +
                            std::to_string(data.cells.size()) + " cells");
    }
    return data;
  }

 private:
  [[noreturn]] void fail(std::size_t at, const std::string& what) const {
    throwInputError(path_, where(at), what);
  }
  std::string where(std::size_t at) const {
    at = std::min(at, text_.size());
    return "line " + std::to_string(1 + std::count(text_.begin(), text_.begin() + at, '\n'));
  }

  void skipSpace() {
    while (pos_ < text_.size() && isSpace(text_[pos_])) ++pos_;
  }
  // The next word; `what` names it when the file ends first.
  std::string word(const std::string& what) {
    skipSpace();
    if (pos_ >= text_.size()) fail(pos_, "unexpected end of file (expected " + what + ")");
    const std::size_t first = pos_;
    while (pos_ < text_.size() && !isSpace(text_[pos_])) ++pos_;
    return text_.substr(first, pos_ - first);
  }
  // The rest of the current line, and moves past it.
  std::string restOfLine() {
    const std::size_t end = text_.find('\n', pos_);
    const std::size_t stop = end == std::string::npos ? text_.size() : end;
    std::string line = text_.substr(pos_, stop - pos_);
    pos_ = end == std::string::npos ? text_.size() : end + 1;
    while (!line.empty() && isSpace(line.back())) line.pop_back();
    return line;
  }

  void readHeader() {
    const std::string version = restOfLine();
    if (version.rfind("# vtk DataFile Version", 0) != 0)
      fail(0, "not a VTK legacy file (expected \"# vtk DataFile Version x.x\")");
    if (pos_ >= text_.size()) fail(pos_, "unexpected end of file (expected the title)");
    restOfLine();  // title
    const std::size_t at = pos_;
    const std::string encoding = upper(word("ASCII or BINARY"));
    if (encoding == "ASCII") {
      binary_ = false;
    } else if (encoding == "BINARY") {
      binary_ = true;
    } else {
      fail(at, "unknown encoding \"" + encoding + "\" (expected ASCII or BINARY)");
    }
  }

  std::uint64_t count(const std::string& s, std::size_t at) const {
    std::int64_t v = 0;
    if (!parseInteger(s.data(), s.data() + s.size(), v) || v < 0)
      fail(at, "\"" + s + "\" is not a count");
    return static_cast<std::uint64_t>(v);
  }
  Scalar scalar(const std::string& s, std::size_t at) const {
    Scalar t;
    if (!legacyScalar(s, t)) fail(at, "unsupported data type \"" + s + "\"");
    return t;
  }

  // Binary data starts on the line after its header; checks it is there.
  // `n` items of `per` values each.
  const char* binaryData(std::uint64_t n, std::uint64_t per, Scalar type, std::size_t at,
                         const std::string& items) {
    restOfLine();
    checkCountFits(path_, where(at), n, per * static_cast<std::uint64_t>(sizeOf(type)),
                   text_.size() - pos_, items);
    const char* p = text_.data() + pos_;
    pos_ += n * per * static_cast<std::uint64_t>(sizeOf(type));
    return p;
  }
  // An ASCII value takes at least 2 bytes (a digit and a separator; the
  // last may lack its separator).
  void checkAsciiCount(std::uint64_t n, std::uint64_t per, std::size_t at,
                       const std::string& items) const {
    checkCountFits(path_, where(at), n, 2 * per, text_.size() - pos_, items, 1);
  }

  void readDoubles(std::uint64_t items_n, std::uint64_t per, Scalar type, std::size_t at,
                   const std::string& items, std::vector<double>& out) {
    if (binary_) {
      const char* p = binaryData(items_n, per, type, at, items);
      out.resize(items_n * per);
      for (std::uint64_t i = 0; i < out.size(); ++i)
        out[i] = loadDouble(p + i * sizeOf(type), type, true);
      return;
    }
    checkAsciiCount(items_n, per, at, items);
    const std::uint64_t n = items_n * per;
    out.resize(n);
    for (std::uint64_t i = 0; i < n; ++i) {
      const std::size_t w = (skipSpace(), pos_);
      const std::string s = word("a number");
      if (!parseDouble(s.data(), s.data() + s.size(), out[i]))
        fail(w, "\"" + s + "\" is not a number");
    }
  }
  void readIntegers(std::uint64_t n, Scalar type, std::size_t at, const std::string& items,
                    std::vector<std::int64_t>& out) {
    if (isFloat(type)) fail(at, "cell data must be integers");
    if (binary_) {
      const char* p = binaryData(n, 1, type, at, items);
      out.resize(n);
      for (std::uint64_t i = 0; i < n; ++i)
        if (!loadInteger(p + i * sizeOf(type), type, true, out[i]))
          fail(at, "value " + std::to_string(i) + " is out of the integer range");
      return;
    }
    checkAsciiCount(n, 1, at, items);
    out.resize(n);
    for (std::uint64_t i = 0; i < n; ++i) {
      const std::size_t w = (skipSpace(), pos_);
      const std::string s = word("an integer");
      if (!parseInteger(s.data(), s.data() + s.size(), out[i]))
        fail(w, "\"" + s + "\" is not an integer");
    }
  }

  // "KEY n size" then either the 5.x OFFSETS/CONNECTIVITY arrays or the old
  // list of (count, ids...) in int.
  VtkCells readCells(std::size_t at, const std::string& key) {
    const std::uint64_t a = count(word("the cell count"), at);
    const std::uint64_t size = count(word("the cell list size"), at);
    VtkCells cells;
    // Is OFFSETS next? (peeked without consuming binary data)
    restOfLine();
    std::size_t peek = pos_;
    while (peek < text_.size() &&
           (text_[peek] == ' ' || text_[peek] == '\t' || (!binary_ && isSpace(text_[peek]))))
      ++peek;
    const bool offsets_layout = text_.compare(peek, 7, "OFFSETS") == 0;
    if (offsets_layout) {
      pos_ = peek;
      const std::size_t off_at = pos_;
      word("OFFSETS");
      const Scalar ot = scalar(word("the offsets' data type"), off_at);
      readIntegers(a, ot, off_at, "cell offsets", cells.offsets);
      skipMetadataIfAny();
      const std::size_t conn_at = (skipSpace(), pos_);
      if (upper(word("CONNECTIVITY")) != "CONNECTIVITY") fail(conn_at, "expected CONNECTIVITY");
      const Scalar ct = scalar(word("the connectivity's data type"), conn_at);
      readIntegers(size, ct, conn_at, "connectivity entries", cells.connectivity);
      skipMetadataIfAny();
      checkCells(cells, path_, where(at));
      return cells;
    }
    // Old layout. binaryData() and the ASCII reader both start from the
    // current line: step back before the newline we consumed.
    if (pos_ > 0) --pos_;
    if (a > size)
      fail(at,
           key + " says " + std::to_string(a) + " cells in " + std::to_string(size) + " values");
    std::vector<std::int64_t> list;
    readIntegers(size, Scalar::kInt32, at, "values in the cell list", list);
    cells.offsets.reserve(a + 1);
    cells.offsets.push_back(0);
    cells.connectivity.reserve(size - a);
    std::uint64_t i = 0;
    for (std::uint64_t c = 0; c < a; ++c) {
      if (i >= size)
        fail(at, key + " size " + std::to_string(size) + " ends before its " + std::to_string(a) +
                     " cells");
      const std::int64_t n = list[i];
      if (n < 0 || static_cast<std::uint64_t>(n) >= size - i)
        fail(at, "cell " + std::to_string(c) + " of " + std::to_string(n) +
                     " points overruns the " + key + " size " + std::to_string(size));
      cells.connectivity.insert(cells.connectivity.end(), list.begin() + i + 1,
                                list.begin() + i + 1 + n);
      i += static_cast<std::uint64_t>(n) + 1;
      cells.offsets.push_back(static_cast<std::int64_t>(cells.connectivity.size()));
    }
    if (i != size)
      fail(at, key + " size " + std::to_string(size) + " does not match its " + std::to_string(a) +
                   " cells");
    if (a == 0) cells.offsets.clear();
    return cells;
  }

  // "METADATA" blocks (array information) end with an empty line.
  void skipMetadata() {
    restOfLine();
    while (pos_ < text_.size()) {
      if (restOfLine().find_first_not_of(" \t\r") == std::string::npos) return;
    }
  }
  void skipMetadataIfAny() {
    const std::size_t save = pos_;
    skipSpace();
    if (text_.compare(pos_, 8, "METADATA") == 0) {
      skipMetadata();
    } else {
      pos_ = save;
    }
  }

  // "FIELD name n", then n arrays "name components tuples type" and data.
  void skipField(std::size_t at) {
    word("the field's name");
    const std::uint64_t arrays = count(word("the field's array count"), at);
    for (std::uint64_t k = 0; k < arrays; ++k) {
      const std::size_t a_at = (skipSpace(), pos_);
      const std::string name = word("a field array");
      if (name == "NULL_ARRAY") continue;
      const std::uint64_t comps = count(word("the array's component count"), a_at);
      const std::uint64_t tuples = count(word("the array's tuple count"), a_at);
      const std::string type_name = word("the array's data type");
      Scalar type;
      if (!legacyScalar(type_name, type))
        fail(a_at, "field array \"" + name + "\" of type \"" + type_name + "\" is not supported");
      std::uint64_t n = 0;
      if (__builtin_mul_overflow(comps, tuples, &n))
        fail(a_at, "field array \"" + name + "\" is too large");
      if (binary_) {
        binaryData(n, 1, type, a_at, "field values");
      } else {
        checkAsciiCount(n, 1, a_at, "field values");
        for (std::uint64_t i = 0; i < n; ++i) word("a field value");
      }
      skipMetadataIfAny();
    }
  }

  std::string path_;
  std::string text_;
  std::size_t pos_ = 0;
  bool binary_ = false;
};

// ---------------------------------------------------------------------------
// XML: expat reads the document; appended data (raw bytes are not XML) is
// cut off before the parse and addressed by the arrays' offsets.

struct XmlArray {
  std::map<std::string, std::string> attrs;
  std::string text;
  int line = 0;
  std::string attr(const std::string& key) const {
    const auto it = attrs.find(key);
    return it == attrs.end() ? "" : it->second;
  }
};

struct XmlPiece {
  std::map<std::string, std::string> attrs;
  std::map<std::string, std::vector<XmlArray>> sections;  // "Points", "Polys", ...
  int line = 0;
};

struct XmlDocument {
  std::map<std::string, std::string> file_attrs;  // <VTKFile>
  std::string dataset_element;                    // "PolyData", ...
  std::vector<XmlPiece> pieces;
  std::map<std::string, std::string> appended_attrs;
  bool has_appended = false;
};

class XmlReader {
 public:
  XmlReader(const std::string& path, XmlDocument& doc) : path_(path), doc_(doc) {}

  void parse(const char* data, std::size_t size) {
    std::unique_ptr<XML_ParserStruct, void (*)(XML_Parser)> parser(XML_ParserCreate(nullptr),
                                                                   XML_ParserFree);
    if (!parser) throwInputError(path_, "", "out of memory for the XML parser");
    XML_SetUserData(parser.get(), this);
    XML_SetElementHandler(parser.get(), &XmlReader::start, &XmlReader::end);
    XML_SetCharacterDataHandler(parser.get(), &XmlReader::chars);
    parser_ = parser.get();
    // expat takes an int length: feed large documents in pieces.
    constexpr std::size_t kChunk = 1 << 30;
    for (std::size_t done = 0;;) {
      const std::size_t n = std::min(kChunk, size - done);
      const bool last = done + n == size;
      if (XML_Parse(parser.get(), data + done, static_cast<int>(n), last) == XML_STATUS_ERROR) {
        if (!error_.empty()) throwInputError(path_, error_where_, error_);
        throwInputError(
            path_, "line " + std::to_string(XML_GetCurrentLineNumber(parser.get())),
            std::string("not well-formed XML: ") + XML_ErrorString(XML_GetErrorCode(parser.get())));
      }
      done += n;
      if (last) break;
    }
  }

 private:
  static std::map<std::string, std::string> attributes(const XML_Char** atts) {
    std::map<std::string, std::string> out;
    for (int i = 0; atts[i] && atts[i + 1]; i += 2) out[atts[i]] = atts[i + 1];
    return out;
  }
  static void start(void* self_ptr, const XML_Char* name, const XML_Char** atts) {
    auto* self = static_cast<XmlReader*>(self_ptr);
    const std::string element = name;
    const std::size_t depth = self->stack_.size();
    const int line = static_cast<int>(XML_GetCurrentLineNumber(self->parser_));
    if (depth == 0) {
      if (element != "VTKFile") {
        // No exception through expat's C frames: stop it and throw after.
        self->error_where_ = "line " + std::to_string(line);
        self->error_ = "not a VTK XML file (the root element is <" + element + ">)";
        XML_StopParser(self->parser_, XML_FALSE);
        return;
      }
      self->doc_.file_attrs = attributes(atts);
    } else if (depth == 1 && element == "AppendedData") {
      self->doc_.has_appended = true;
      self->doc_.appended_attrs = attributes(atts);
    } else if (depth == 1) {
      if (self->doc_.dataset_element.empty()) self->doc_.dataset_element = element;
    } else if (depth == 2 && element == "Piece" && self->stack_[1] == self->doc_.dataset_element) {
      self->doc_.pieces.push_back({attributes(atts), {}, line});
    } else if (depth == 4 && element == "DataArray" && self->stack_[2] == "Piece" &&
               !self->doc_.pieces.empty()) {
      const std::string& section = self->stack_[3];
      if (section == "Points" || section == "Polys" || section == "Strips" || section == "Cells" ||
          section == "Verts" || section == "Lines") {
        auto& arrays = self->doc_.pieces.back().sections[section];
        arrays.push_back({attributes(atts), {}, line});
        self->capture_ = &arrays.back();
      }
    }
    self->stack_.push_back(element);
  }
  static void end(void* self_ptr, const XML_Char*) {
    auto* self = static_cast<XmlReader*>(self_ptr);
    // expat still ends an empty element (<a/>) whose start stopped it.
    if (self->stack_.empty()) return;
    if (self->stack_.size() == 5) self->capture_ = nullptr;
    self->stack_.pop_back();
  }
  static void chars(void* self_ptr, const XML_Char* s, int len) {
    auto* self = static_cast<XmlReader*>(self_ptr);
    // Only the DataArray's own text, not that of its InformationKey children.
    if (self->capture_ != nullptr && self->stack_.size() == 5)
      self->capture_->text.append(s, static_cast<std::size_t>(len));
  }

  std::string path_;
  XmlDocument& doc_;
  XML_Parser parser_ = nullptr;
  std::string error_, error_where_;
  std::vector<std::string> stack_;
  XmlArray* capture_ = nullptr;
};

// Bytes read in order from raw memory or from base64 text (whose padding may
// end one encoded segment and start another, as VTK's headers do).
class ByteSource {
 public:
  virtual ~ByteSource() = default;
  /// At least as many bytes as read() can still give.
  virtual std::uint64_t available() const = 0;
  /// Exactly n bytes into `out`, false when the data ends first or is not
  /// base64.
  virtual bool read(std::uint64_t n, char* out) = 0;
};

class RawSource : public ByteSource {
 public:
  RawSource(const char* p, const char* end) : p_(p), end_(end) {}
  std::uint64_t available() const override { return static_cast<std::uint64_t>(end_ - p_); }
  bool read(std::uint64_t n, char* out) override {
    if (n > available()) return false;
    std::memcpy(out, p_, n);
    p_ += n;
    return true;
  }

 private:
  const char* p_;
  const char* end_;
};

class Base64Source : public ByteSource {
 public:
  Base64Source(const char* p, const char* end) : p_(p), end_(end) {}
  std::uint64_t available() const override {
    return static_cast<std::uint64_t>(end_ - p_) / 4 * 3 + 3 + (have_ - used_);
  }
  bool read(std::uint64_t n, char* out) override {
    for (std::uint64_t i = 0; i < n; ++i) {
      if (used_ == have_ && !quantum()) return false;
      out[i] = static_cast<char>(buf_[used_++]);
    }
    return true;
  }

 private:
  static int value(char c) {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+') return 62;
    if (c == '/') return 63;
    if (c == '=') return 64;
    return -1;
  }
  // Decodes the next four characters (whitespace skipped).
  bool quantum() {
    int v[4];
    for (int& k : v) {
      while (p_ < end_ && isSpace(*p_)) ++p_;
      if (p_ >= end_) return false;
      k = value(*p_++);
      if (k < 0) return false;
    }
    if (v[0] == 64 || v[1] == 64 || (v[2] == 64 && v[3] != 64)) return false;
    const std::uint32_t bits =
        (static_cast<std::uint32_t>(v[0]) << 18) | (static_cast<std::uint32_t>(v[1]) << 12) |
        (static_cast<std::uint32_t>(v[2] & 63) << 6) | static_cast<std::uint32_t>(v[3] & 63);
    buf_[0] = static_cast<unsigned char>(bits >> 16);
    buf_[1] = static_cast<unsigned char>(bits >> 8);
    buf_[2] = static_cast<unsigned char>(bits);
    have_ = v[2] == 64 ? 1 : v[3] == 64 ? 2 : 3;
    used_ = 0;
    return true;
  }
  const char* p_;
  const char* end_;
  unsigned char buf_[3] = {0, 0, 0};
  int have_ = 0, used_ = 0;
};

class Xml {
 public:
  explicit Xml(const std::string& path) : path_(path), text_(readRegularFile(path)) {}

  VtkDataSet read() {
    // Appended data is cut off: the document parsed ends with the
    // <AppendedData ...> start tag, closed by hand.
    const std::size_t appended = text_.find("<AppendedData");
    if (appended == std::string::npos) {
      XmlReader(path_, doc_).parse(text_.data(), text_.size());
    } else {
      const std::size_t tag_end = text_.find('>', appended);
      if (tag_end == std::string::npos)
        throwInputError(path_, where(appended), "unterminated <AppendedData> tag");
      std::string head = text_.substr(0, tag_end + 1);
      if (text_[tag_end - 1] != '/') head += "</AppendedData>";
      head += "</VTKFile>";
      XmlReader(path_, doc_).parse(head.data(), head.size());
      const std::size_t underscore = text_.find('_', tag_end);
      if (underscore == std::string::npos)
        throwInputError(path_, where(tag_end), "<AppendedData> without its \"_\" marker");
      appended_begin_ = underscore + 1;
      appended_ = true;
    }
    const auto& fa = doc_.file_attrs;
    const auto attr = [&](const std::string& k) {
      const auto it = fa.find(k);
      return it == fa.end() ? std::string() : it->second;
    };
    const std::string type = attr("type");
    VtkDataSet data;
    if (type == "PolyData") {
      data.type = "POLYDATA";
    } else if (type == "UnstructuredGrid") {
      data.type = "UNSTRUCTURED_GRID";
    } else {
      throwInputError(path_, "VTKFile",
                      "type \"" + type + "\" is neither PolyData nor UnstructuredGrid");
    }
    if (doc_.dataset_element != type)
      throwInputError(path_, "VTKFile", "no <" + type + "> element");
    const std::string order = attr("byte_order");
    if (order == "BigEndian") {
      big_ = true;
    } else if (order.empty() || order == "LittleEndian") {
      big_ = false;
    } else {
      throwInputError(path_, "VTKFile", "unknown byte_order \"" + order + "\"");
    }
    const std::string header = attr("header_type");
    if (header.empty() || header == "UInt32") {
      header_size_ = 4;
    } else if (header == "UInt64") {
      header_size_ = 8;
    } else {
      throwInputError(path_, "VTKFile", "unknown header_type \"" + header + "\"");
    }
    const std::string compressor = attr("compressor");
    if (compressor == "vtkZLibDataCompressor") {
      zlib_ = true;
    } else if (!compressor.empty()) {
      throwInputError(path_, "VTKFile",
                      "compressor \"" + compressor + "\" is not supported (vtkZLibDataCompressor)");
    }
    if (appended_) {
      const auto it = doc_.appended_attrs.find("encoding");
      const std::string enc = it == doc_.appended_attrs.end() ? "" : it->second;
      if (enc == "base64") {
        appended_base64_ = true;
      } else if (enc != "raw") {
        throwInputError(path_, "AppendedData",
                        "unknown encoding \"" + enc + "\" (expected raw or base64)");
      }
    }
    if (doc_.pieces.empty()) throwInputError(path_, type, "no <Piece>");
    for (const XmlPiece& piece : doc_.pieces) readPiece(piece, data);
    return data;
  }

 private:
  std::string where(std::size_t at) const {
    at = std::min(at, text_.size());
    return "line " + std::to_string(1 + std::count(text_.begin(), text_.begin() + at, '\n'));
  }
  static std::string arrayWhere(const XmlArray& a) { return "line " + std::to_string(a.line); }
  std::string arrayName(const XmlArray& a, const std::string& section) const {
    return "<" + section + "> DataArray \"" + a.attr("Name") + "\"";
  }

  std::uint64_t pieceCount(const XmlPiece& piece, const std::string& key) const {
    const auto it = piece.attrs.find(key);
    if (it == piece.attrs.end()) return 0;
    std::int64_t v = 0;
    if (!parseInteger(it->second.data(), it->second.data() + it->second.size(), v) || v < 0)
      throwInputError(path_, "line " + std::to_string(piece.line),
                      "<Piece " + key + "=\"" + it->second + "\"> is not a count");
    return static_cast<std::uint64_t>(v);
  }

  const XmlArray* find(const XmlPiece& piece, const std::string& section,
                       const std::string& name) const {
    const auto it = piece.sections.find(section);
    if (it == piece.sections.end()) return nullptr;
    for (const XmlArray& a : it->second)
      if (name.empty() || a.attr("Name") == name) return &a;
    return nullptr;
  }

  // The bytes of a binary or appended array, `expected` of them.
  std::string arrayBytes(const XmlArray& a, const std::string& label, std::uint64_t expected) {
    const std::string format = a.attr("format");
    std::unique_ptr<ByteSource> source;
    if (format == "binary") {
      source = std::make_unique<Base64Source>(a.text.data(), a.text.data() + a.text.size());
    } else if (format == "appended") {
      if (!appended_)
        throwInputError(path_, arrayWhere(a),
                        label + " is appended but there is no <AppendedData>");
      std::int64_t offset = 0;
      const std::string o = a.attr("offset");
      if (!parseInteger(o.data(), o.data() + o.size(), offset) || offset < 0 ||
          static_cast<std::uint64_t>(offset) > text_.size() - appended_begin_)
        throwInputError(path_, arrayWhere(a),
                        label + ": offset \"" + o + "\" is not within the appended data");
      const char* begin = text_.data() + appended_begin_ + offset;
      const char* end = text_.data() + text_.size();
      if (appended_base64_) {
        source = std::make_unique<Base64Source>(begin, end);
      } else {
        source = std::make_unique<RawSource>(begin, end);
      }
    } else {
      throwInputError(
          path_, arrayWhere(a),
          label + ": unknown format \"" + format + "\" (expected ascii, binary or appended)");
    }
    const std::string what = appended_base64_ || format == "binary" ? "base64 data" : "data";
    const auto header = [&](const std::string& item) {
      char b[8];
      if (!source->read(header_size_, b))
        throwInputError(path_, arrayWhere(a),
                        label + ": truncated or bad " + what + " (" + item + ")");
      return loadUnsigned(b, header_size_, big_);
    };
    std::string bytes;
    if (!zlib_) {
      const std::uint64_t n = header("the byte count");
      if (n != expected)
        throwInputError(path_, arrayWhere(a),
                        label + ": the header says " + std::to_string(n) + " bytes, expected " +
                            std::to_string(expected));
      checkCountFits(path_, arrayWhere(a), n, 1, source->available(), "bytes of " + label);
      bytes.resize(n);
      if (!source->read(n, bytes.data()))
        throwInputError(path_, arrayWhere(a), label + ": truncated or bad " + what);
      return bytes;
    }
    // zlib blocks: count, block size, last block's size, compressed sizes.
    const std::uint64_t blocks = header("the block count");
    const std::uint64_t block_size = header("the block size");
    const std::uint64_t last_size = header("the last block's size");
    checkCountFits(path_, arrayWhere(a), blocks, header_size_, source->available(),
                   "compressed blocks of " + label);
    std::vector<std::uint64_t> compressed(blocks);
    for (auto& c : compressed) c = header("a compressed block size");
    std::uint64_t total = 0;
    if (blocks > 0) {
      const std::uint64_t last = last_size == 0 ? block_size : last_size;
      if (last > block_size || __builtin_mul_overflow(blocks - 1, block_size, &total) ||
          __builtin_add_overflow(total, last, &total))
        throwInputError(path_, arrayWhere(a), label + ": inconsistent compression header");
    }
    if (total != expected)
      throwInputError(path_, arrayWhere(a),
                      label + ": the compression header says " + std::to_string(total) +
                          " bytes, expected " + std::to_string(expected));
    std::uint64_t compressed_total = 0;
    for (const auto c : compressed)
      if (__builtin_add_overflow(compressed_total, c, &compressed_total))
        throwInputError(path_, arrayWhere(a), label + ": inconsistent compression header");
    checkCountFits(path_, arrayWhere(a), compressed_total, 1, source->available(),
                   "compressed bytes of " + label);
    std::string in;
    for (std::uint64_t k = 0; k < blocks; ++k) {
      const std::uint64_t size = k + 1 == blocks && last_size != 0 ? last_size : block_size;
      // deflate expands at most 1032 times: a block claiming more is corrupt
      // and is refused before its memory is taken.
      if (size / 1032 > compressed[k] + 64)
        throwInputError(path_, arrayWhere(a),
                        label + ": block " + std::to_string(k) + " claims " + std::to_string(size) +
                            " bytes from " + std::to_string(compressed[k]) + " compressed");
      in.resize(compressed[k]);
      if (!source->read(compressed[k], in.data()))
        throwInputError(path_, arrayWhere(a), label + ": truncated or bad " + what);
      const std::size_t at = bytes.size();
      bytes.resize(at + size);
      uLongf out_len = static_cast<uLongf>(size);
      const int rc =
          ::uncompress(reinterpret_cast<Bytef*>(bytes.data() + at), &out_len,
                       reinterpret_cast<const Bytef*>(in.data()), static_cast<uLong>(in.size()));
      if (rc != Z_OK || out_len != size)
        throwInputError(
            path_, arrayWhere(a),
            label + ": bad zlib stream in block " + std::to_string(k) +
                (rc == Z_OK ? " (it inflates to " + std::to_string(out_len) + " bytes, not " +
                                  std::to_string(size) + ")"
                            : std::string(" (") + (zError(rc) ? zError(rc) : "?") + ")"));
    }
    return bytes;
  }

  Scalar arrayType(const XmlArray& a, const std::string& label) const {
    Scalar s;
    if (!xmlScalar(a.attr("type"), s))
      throwInputError(path_, arrayWhere(a),
                      label + ": unsupported type \"" + a.attr("type") + "\"");
    return s;
  }

  // ASCII values (every value at least 2 bytes long is guaranteed by the
  // text; the count is compared after).
  template <typename T, typename Parse>
  std::vector<T> asciiValues(const XmlArray& a, const std::string& label, std::uint64_t expected,
                             Parse parse) {
    checkCountFits(path_, arrayWhere(a), expected, 2, a.text.size(), "values of " + label, 1);
    std::vector<T> out;
    out.reserve(expected);
    const char* p = a.text.data();
    const char* end = p + a.text.size();
    while (true) {
      while (p < end && isSpace(*p)) ++p;
      if (p >= end) break;
      const char* b = p;
      while (p < end && !isSpace(*p)) ++p;
      T v{};
      if (!parse(b, p, v))
        throwInputError(path_, arrayWhere(a),
                        label + ": \"" + std::string(b, p) + "\" is not a valid value");
      if (out.size() == expected)
        throwInputError(path_, arrayWhere(a),
                        label + ": more than the " + std::to_string(expected) + " values expected");
      out.push_back(v);
    }
    if (out.size() != expected)
      throwInputError(path_, arrayWhere(a),
                      label + ": " + std::to_string(out.size()) + " values, expected " +
                          std::to_string(expected));
    return out;
  }

  std::vector<double> doubles(const XmlArray& a, const std::string& label, std::uint64_t count) {
    const Scalar s = arrayType(a, label);
    if (a.attr("format") == "ascii") return asciiValues<double>(a, label, count, parseDouble);
    std::uint64_t expected = 0;
    if (__builtin_mul_overflow(count, static_cast<std::uint64_t>(sizeOf(s)), &expected))
      throwInputError(path_, arrayWhere(a), label + ": too many values");
    const std::string bytes = arrayBytes(a, label, expected);
    std::vector<double> out(count);
    for (std::uint64_t i = 0; i < count; ++i)
      out[i] = loadDouble(bytes.data() + i * sizeOf(s), s, big_);
    return out;
  }

  std::vector<std::int64_t> integers(const XmlArray& a, const std::string& label,
                                     std::uint64_t count) {
    const Scalar s = arrayType(a, label);
    if (isFloat(s))
      throwInputError(path_, arrayWhere(a),
                      label + ": must be of an integer type, not " + a.attr("type"));
    if (a.attr("format") == "ascii")
      return asciiValues<std::int64_t>(a, label, count, parseInteger);
    std::uint64_t expected = 0;
    if (__builtin_mul_overflow(count, static_cast<std::uint64_t>(sizeOf(s)), &expected))
      throwInputError(path_, arrayWhere(a), label + ": too many values");
    const std::string bytes = arrayBytes(a, label, expected);
    std::vector<std::int64_t> out(count);
    for (std::uint64_t i = 0; i < count; ++i)
      if (!loadInteger(bytes.data() + i * sizeOf(s), s, big_, out[i]))
        throwInputError(path_, arrayWhere(a),
                        label + ": value " + std::to_string(i) + " is out of range");
    return out;
  }

  // Offsets (the end of each cell) then connectivity (as many as the last
  // offset says), shifted by `base` points.
  VtkCells cells(const XmlPiece& piece, const std::string& section, std::uint64_t n,
                 std::int64_t base) {
    VtkCells out;
    if (n == 0) return out;
    const XmlArray* off = find(piece, section, "offsets");
    const XmlArray* conn = find(piece, section, "connectivity");
    if (off == nullptr || conn == nullptr)
      throwInputError(path_, "line " + std::to_string(piece.line),
                      "<" + section + "> needs DataArrays \"connectivity\" and \"offsets\"");
    std::vector<std::int64_t> ends = integers(*off, arrayName(*off, section), n);
    std::int64_t previous = 0;
    for (std::size_t i = 0; i < ends.size(); ++i) {
      if (ends[i] < previous)
        throwInputError(
            path_, arrayWhere(*off),
            arrayName(*off, section) + ": offsets decrease at cell " + std::to_string(i));
      previous = ends[i];
    }
    out.connectivity =
        integers(*conn, arrayName(*conn, section), static_cast<std::uint64_t>(previous));
    out.offsets.reserve(n + 1);
    out.offsets.push_back(0);
    out.offsets.insert(out.offsets.end(), ends.begin(), ends.end());
    for (auto& k : out.connectivity) {
      if (k < 0 || __builtin_add_overflow(k, base, &k))
        throwInputError(
            path_, arrayWhere(*conn),
            arrayName(*conn, section) + ": point index " + std::to_string(k) + " out of range");
    }
    return out;
  }

  static void append(VtkCells& to, VtkCells&& from) {
    if (from.offsets.empty()) return;
    if (to.offsets.empty()) {
      to = std::move(from);
      return;
    }
    const std::int64_t shift = to.offsets.back();
    for (std::size_t i = 1; i < from.offsets.size(); ++i)
      to.offsets.push_back(from.offsets[i] + shift);
    to.connectivity.insert(to.connectivity.end(), from.connectivity.begin(),
                           from.connectivity.end());
  }

  void readPiece(const XmlPiece& piece, VtkDataSet& data) {
    const std::uint64_t n_points = pieceCount(piece, "NumberOfPoints");
    const auto base = static_cast<std::int64_t>(data.points.size());
    if (n_points > 0) {
      const XmlArray* pts = find(piece, "Points", "");
      if (pts == nullptr)
        throwInputError(path_, "line " + std::to_string(piece.line), "<Piece> without <Points>");
      const std::string label = arrayName(*pts, "Points");
      const std::string comps = pts->attr("NumberOfComponents");
      if (comps != "3")
        throwInputError(path_, arrayWhere(*pts), label + ": NumberOfComponents must be 3");
      if (n_points > UINT64_MAX / 3)
        throwInputError(path_, arrayWhere(*pts), label + ": too many points");
      const std::vector<double> xyz = doubles(*pts, label, 3 * n_points);
      for (std::uint64_t i = 0; i < n_points; ++i) {
        const Eigen::Vector3d p(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
        if (!p.allFinite())
          throwInputError(path_, arrayWhere(*pts),
                          label + ": point " + std::to_string(i) + " is not finite");
        data.points.push_back(p);
      }
    }
    if (data.type == "POLYDATA") {
      append(data.polys, cells(piece, "Polys", pieceCount(piece, "NumberOfPolys"), base));
      append(data.strips, cells(piece, "Strips", pieceCount(piece, "NumberOfStrips"), base));
    } else {
      const std::uint64_t n = pieceCount(piece, "NumberOfCells");
      if (data.cells_where.empty()) data.cells_where = "line " + std::to_string(piece.line);
      append(data.cells, cells(piece, "Cells", n, base));
      if (n > 0) {
        const XmlArray* types = find(piece, "Cells", "types");
        if (types == nullptr)
          throwInputError(path_, "line " + std::to_string(piece.line),
                          "<Cells> needs a DataArray \"types\"");
        const auto t = integers(*types, arrayName(*types, "Cells"), n);
        data.cell_types.insert(data.cell_types.end(), t.begin(), t.end());
      }
    }
  }

  std::string path_;
  std::string text_;
  XmlDocument doc_;
  bool appended_ = false, appended_base64_ = false;
  std::size_t appended_begin_ = 0;
  bool big_ = false, zlib_ = false;
  int header_size_ = 4;
};

// A point index of cell `cell`, checked; `kind` and `prefix` name the cell.
int pointIndex(std::int64_t k, std::size_t n_points, const std::string& path, const char* kind,
               std::size_t cell, const std::string& prefix = "") {
  if (k < 0 || static_cast<std::uint64_t>(k) >= n_points)
    throwInputError(path, prefix + kind + " " + std::to_string(cell),
                    "point index " + std::to_string(k) + " out of range (" +
                        std::to_string(n_points) + " points)");
  return static_cast<int>(k);
}

}  // namespace

VtkDataSet readVtkLegacyFile(const std::string& path) { return Legacy(path).read(); }

VtkDataSet readVtkXmlFile(const std::string& path) { return Xml(path).read(); }

bool isVtkExtension(const std::string& ext) { return ext == "vtk" || ext == "vtp" || ext == "vtu"; }

VtkDataSet readVtkFile(const std::string& path) {
  const std::string ext = detail::lowerExtension(path);
  if (ext == "vtk") return readVtkLegacyFile(path);
  if (ext == "vtp" || ext == "vtu") return readVtkXmlFile(path);
  checkReadable(path);
  throwInputError(path, "", "not a VTK file (expected .vtk, .vtp or .vtu)");
}

TriangleMesh vtkSurface(const VtkDataSet& data, const std::string& path) {
  if (data.type == "UNSTRUCTURED_GRID")
    throwInputError(path, "",
                    "an UNSTRUCTURED_GRID is a volume, not a surface: give it as a \"tetmesh\" "
                    "obstacle (or save the surface as POLYDATA)");
  if (data.type != "POLYDATA")
    throwInputError(path, "", "dataset " + data.type + " is not POLYDATA");
  const std::size_t n = data.points.size();
  if (n > static_cast<std::size_t>(INT_MAX))
    throwInputError(path, "POINTS", "more than " + std::to_string(INT_MAX) + " points");
  TriangleMesh mesh;
  mesh.vertices = data.points;
  std::size_t triangles = 0;
  for (std::size_t c = 0; c < data.polys.size(); ++c) {
    const auto k = data.polys.offsets[c + 1] - data.polys.offsets[c];
    if (k >= 3) triangles += static_cast<std::size_t>(k - 2);
  }
  for (std::size_t c = 0; c < data.strips.size(); ++c) {
    const auto k = data.strips.offsets[c + 1] - data.strips.offsets[c];
    if (k >= 3) triangles += static_cast<std::size_t>(k - 2);
  }
  mesh.triangles.reserve(triangles);
  for (std::size_t c = 0; c < data.polys.size(); ++c) {
    const std::int64_t* p = data.polys.connectivity.data() + data.polys.offsets[c];
    const std::int64_t k = data.polys.offsets[c + 1] - data.polys.offsets[c];
    if (k < 3) continue;  // degenerate: a point or a line among the polygons
    const int first = pointIndex(p[0], n, path, "polygon", c);
    for (std::int64_t i = 1; i + 1 < k; ++i)
      mesh.triangles.push_back({first, pointIndex(p[i], n, path, "polygon", c),
                                pointIndex(p[i + 1], n, path, "polygon", c)});
  }
  for (std::size_t c = 0; c < data.strips.size(); ++c) {
    const std::int64_t* p = data.strips.connectivity.data() + data.strips.offsets[c];
    const std::int64_t k = data.strips.offsets[c + 1] - data.strips.offsets[c];
    // vtkTriangleStrip::DecomposeStrip: every odd triangle's first two
    // points swapped, so all keep the strip's orientation.
    for (std::int64_t i = 0; i + 2 < k; ++i) {
      const int a = pointIndex(p[i], n, path, "triangle strip", c),
                b = pointIndex(p[i + 1], n, path, "triangle strip", c),
                d = pointIndex(p[i + 2], n, path, "triangle strip", c);
      if (i % 2 == 0) {
        mesh.triangles.push_back({a, b, d});
      } else {
        mesh.triangles.push_back({b, a, d});
      }
    }
  }
  if (mesh.triangles.empty())
    throwInputError(path, "", "no triangles (no POLYGONS or TRIANGLE_STRIPS of 3 or more points)");
  return mesh;
}

std::vector<std::array<int, 4>> vtkTetrahedra(const VtkDataSet& data, const std::string& path) {
  if (data.type != "UNSTRUCTURED_GRID")
    throwInputError(path, "", "dataset " + data.type + " is not an UNSTRUCTURED_GRID");
  const std::size_t n = data.points.size();
  if (n > static_cast<std::size_t>(INT_MAX))
    throwInputError(path, "POINTS", "more than " + std::to_string(INT_MAX) + " points");
  std::vector<std::array<int, 4>> tets;
  const std::string prefix = data.cells_where + ": ";
  for (std::size_t c = 0; c < data.cells.size(); ++c) {
    const std::int64_t type = data.cell_types[c];
    if (type != 10 && type != 24) continue;  // tetra, quadratic tetra
    const std::int64_t want = type == 10 ? 4 : 10;
    const std::int64_t* p = data.cells.connectivity.data() + data.cells.offsets[c];
    if (data.cells.offsets[c + 1] - data.cells.offsets[c] != want)
      throwInputError(path, prefix + "cell " + std::to_string(c),
                      "a tetrahedral cell needs " + std::to_string(want) + " points");
    std::array<int, 4> tet{};
    for (int k = 0; k < 4; ++k) tet[k] = pointIndex(p[k], n, path, "cell", c, prefix);
    tets.push_back(tet);
  }
  if (tets.empty()) throwInputError(path, "", "no tetrahedral cells (VTK type 10 or 24)");
  return tets;
}

}  // namespace cannula::geometry::detail
