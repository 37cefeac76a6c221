// The data a `cannula view` page carries (its <script id="cannula-data">
// element, "</" escaped as "<\/"), parsed; null when the page has none.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace cannula::test {

inline nlohmann::json pageData(const std::string& page) {
  const std::string open = "<script id=\"cannula-data\" type=\"application/json\">";
  const std::size_t at = page.find(open);
  if (at == std::string::npos) return {};
  const std::size_t from = at + open.size();
  std::string text = page.substr(from, page.find("</script>", from) - from);
  for (std::size_t p = text.find("<\\/"); p != std::string::npos; p = text.find("<\\/", p))
    text.replace(p, 3, "</");
  return nlohmann::json::parse(text);
}

}  // namespace cannula::test
