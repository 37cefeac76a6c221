// Checked access to a parsed JSON document: every failure is one line naming
// the file and the key path ("robot.tubes[1].radius_of_curvature").
#pragma once

#include <Eigen/Core>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <string>

namespace cannula::io::detail {

using Json = nlohmann::json;

class JsonReader {
 public:
  explicit JsonReader(std::string file) : file_(std::move(file)) {}

  /// Parses text; a syntax error names the line and column.
  Json parse(const std::string& text) const;

  [[noreturn]] void fail(const std::string& where, const std::string& what) const;

  static std::string child(const std::string& parent, const std::string& key) {
    return parent.empty() ? key : parent + "." + key;
  }
  static std::string element(const std::string& parent, std::size_t i) {
    return parent + "[" + std::to_string(i) + "]";
  }

  /// nullptr when absent (a JSON null counts as absent).
  const Json* find(const Json& object, const std::string& key) const;
  const Json& require(const Json& object, const std::string& key, const std::string& parent) const;

  const Json& object(const Json& j, const std::string& where) const;
  const Json& array(const Json& j, const std::string& where) const;
  double number(const Json& j, const std::string& where) const;  ///< finite
  double positive(const Json& j, const std::string& where) const;
  double nonNegative(const Json& j, const std::string& where) const;
  long long integer(const Json& j, const std::string& where, long long min, long long max) const;
  std::string string(const Json& j, const std::string& where) const;
  bool boolean(const Json& j, const std::string& where) const;
  Eigen::Vector3d vec3(const Json& j, const std::string& where) const;

  /// Reports keys of `object` not in `known` on stderr (once per key path).
  void warnUnknown(const Json& object, const std::string& where,
                   std::initializer_list<const char*> known) const;

  const std::string& file() const { return file_; }

 private:
  std::string file_;
};

/// A short description of a JSON value for messages: its type and, for
/// scalars, its text.
std::string describe(const Json& j);

}  // namespace cannula::io::detail
