#include "json_reader.h"

#include <cmath>
#include <iostream>
#include <new>

#include "cannula/core/error.h"

namespace cannula::io::detail {

namespace {

// The largest JSON document parsed (a scene, a plan, a result line). Its tree
// takes some ten to twenty times the text, so a bigger one (a scene listing
// ten million spheres is half a gigabyte) would exhaust memory before any key
// is checked.
constexpr std::size_t kMaxJsonBytes = std::size_t{64} << 20;

}  // namespace

Json JsonReader::parse(const std::string& text) const {
  if (text.size() > kMaxJsonBytes)
    fail("", "the file has " + std::to_string(text.size()) +
                 " bytes of JSON; a scene or plan may have at most 64 MiB (67108864 bytes)");
  try {
    return Json::parse(text);
  } catch (const std::bad_alloc&) {
    fail("", "not enough memory to parse its " + std::to_string(text.size()) + " bytes of JSON");
  } catch (const Json::parse_error& e) {
    // Line and column of the byte the parser stopped at (1-based).
    std::size_t line = 1, column = 1;
    const std::size_t end = std::min<std::size_t>(e.byte > 0 ? e.byte - 1 : 0, text.size());
    for (std::size_t i = 0; i < end; ++i) {
      if (text[i] == '\n') {
        ++line;
        column = 1;
      } else {
        ++column;
      }
    }
    std::string what = e.what();
    // nlohmann's text reads "[json.exception.parse_error.101] parse error at line 1, column 2: ..."
    const auto colon = what.find(": ");
    if (colon != std::string::npos) what = what.substr(colon + 2);
    throwInputError(file_ + ":" + std::to_string(line) + ":" + std::to_string(column), "",
                    "invalid JSON: " + what);
  } catch (const Json::exception& e) {
    // e.g. out_of_range 406, "number overflow parsing '1e999'" (no position given)
    std::string what = e.what();
    const auto bracket = what.find("] ");
    if (bracket != std::string::npos) what = what.substr(bracket + 2);
    throwInputError(file_, "", "invalid JSON: " + what);
  }
}

void JsonReader::fail(const std::string& where, const std::string& what) const {
  throwInputError(file_, where, what);
}

const Json* JsonReader::find(const Json& object, const std::string& key) const {
  const auto it = object.find(key);
  if (it == object.end() || it->is_null()) return nullptr;
  return &*it;
}

const Json& JsonReader::require(const Json& object, const std::string& key,
                                const std::string& parent) const {
  const Json* j = find(object, key);
  if (j == nullptr) fail(child(parent, key), "missing");
  return *j;
}

const Json& JsonReader::object(const Json& j, const std::string& where) const {
  if (!j.is_object()) fail(where, "expected an object, got " + describe(j));
  return j;
}

const Json& JsonReader::array(const Json& j, const std::string& where) const {
  if (!j.is_array()) fail(where, "expected an array, got " + describe(j));
  return j;
}

double JsonReader::number(const Json& j, const std::string& where) const {
  if (!j.is_number()) fail(where, "expected a number, got " + describe(j));
  const double v = j.get<double>();
  if (!std::isfinite(v)) fail(where, "expected a finite number, got " + describe(j));
  return v;
}

double JsonReader::positive(const Json& j, const std::string& where) const {
  const double v = number(j, where);
  if (!(v > 0.0)) fail(where, "expected a positive number, got " + describe(j));
  return v;
}

double JsonReader::nonNegative(const Json& j, const std::string& where) const {
  const double v = number(j, where);
  if (!(v >= 0.0)) fail(where, "expected a number >= 0, got " + describe(j));
  return v;
}

long long JsonReader::integer(const Json& j, const std::string& where, long long min,
                              long long max) const {
  if (!j.is_number_integer() && !j.is_number_unsigned())
    fail(where, "expected a whole number, got " + describe(j));
  if (j.is_number_unsigned() && j.get<unsigned long long>() > static_cast<unsigned long long>(max))
    fail(where, "expected a whole number <= " + std::to_string(max) + ", got " + describe(j));
  const long long v = j.get<long long>();
  if (v < min || v > max)
    fail(where, "expected a whole number in [" + std::to_string(min) + ", " + std::to_string(max) +
                    "], got " + describe(j));
  return v;
}

std::string JsonReader::string(const Json& j, const std::string& where) const {
  if (!j.is_string()) fail(where, "expected a string, got " + describe(j));
  return j.get<std::string>();
}

bool JsonReader::boolean(const Json& j, const std::string& where) const {
  if (!j.is_boolean()) fail(where, "expected true or false, got " + describe(j));
  return j.get<bool>();
}

Eigen::Vector3d JsonReader::vec3(const Json& j, const std::string& where) const {
  if (!j.is_array() || j.size() != 3) fail(where, "expected [x, y, z], got " + describe(j));
  Eigen::Vector3d v;
  for (std::size_t i = 0; i < 3; ++i)
    v[static_cast<Eigen::Index>(i)] = number(j[i], element(where, i));
  return v;
}

void JsonReader::warnUnknown(const Json& object, const std::string& where,
                             std::initializer_list<const char*> known) const {
  for (auto it = object.begin(); it != object.end(); ++it) {
    bool found = false;
    for (const char* k : known) found = found || it.key() == k;
    if (!found)
      std::cerr << "cannula: warning: " << file_ << ": " << child(where, it.key())
                << ": unknown key, ignored\n";
  }
}

std::string describe(const Json& j) {
  switch (j.type()) {
    case Json::value_t::null:
      return "null";
    case Json::value_t::object:
      return "an object";
    case Json::value_t::array:
      return "an array of " + std::to_string(j.size());
    case Json::value_t::string: {
      std::string s = j.get<std::string>();
      if (s.size() > 40) s = s.substr(0, 40) + "...";
      return "the string \"" + s + "\"";
    }
    case Json::value_t::boolean:
      return j.get<bool>() ? "true" : "false";
    default:
      return j.dump();
  }
}

}  // namespace cannula::io::detail
