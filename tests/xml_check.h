// XML well-formedness checks for the tests: a small structural one (elements
// nest and close, attributes are quoted and unique, '&' starts a known entity,
// one root) and expat's full parse (which also refuses characters XML 1.0
// forbids and malformed UTF-8). Tests including this link EXPAT::EXPAT.
#pragma once

#include <expat.h>

#include <cctype>
#include <set>
#include <string>
#include <vector>

namespace cannula::test {

inline bool wellFormedXml(const std::string& s, std::string* error) {
  std::vector<std::string> open;
  int roots = 0;
  auto fail = [&](const std::string& what, std::size_t at) {
    *error = what + " at byte " + std::to_string(at);
    return false;
  };
  auto name_char = [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == ':' ||
           c == '.';
  };
  auto entity_ok = [&](std::size_t i) {
    for (const char* e : {"&amp;", "&lt;", "&gt;", "&quot;", "&apos;"})
      if (s.compare(i, std::string(e).size(), e) == 0) return true;
    return s.compare(i, 2, "&#") == 0 && s.find(';', i) != std::string::npos;
  };
  std::size_t i = 0;
  while (i < s.size()) {
    if (s[i] == '&') {
      if (!entity_ok(i)) return fail("bad entity", i);
      ++i;
    } else if (s[i] != '<') {
      if (open.empty() && !std::isspace(static_cast<unsigned char>(s[i])))
        return fail("text outside the root", i);
      ++i;
    } else if (s.compare(i, 4, "<!--") == 0) {
      const auto e = s.find("-->", i);
      if (e == std::string::npos) return fail("unclosed comment", i);
      i = e + 3;
    } else if (s.compare(i, 2, "<?") == 0) {
      const auto e = s.find("?>", i);
      if (e == std::string::npos) return fail("unclosed declaration", i);
      i = e + 2;
    } else if (s.compare(i, 2, "</") == 0) {
      std::size_t j = i + 2;
      while (j < s.size() && name_char(s[j])) ++j;
      const std::string name = s.substr(i + 2, j - i - 2);
      while (j < s.size() && std::isspace(static_cast<unsigned char>(s[j]))) ++j;
      if (j >= s.size() || s[j] != '>') return fail("bad end tag", i);
      if (open.empty() || open.back() != name) return fail("mismatched </" + name + ">", i);
      open.pop_back();
      i = j + 1;
    } else {
      std::size_t j = i + 1;
      while (j < s.size() && name_char(s[j])) ++j;
      const std::string name = s.substr(i + 1, j - i - 1);
      if (name.empty()) return fail("bad tag", i);
      std::set<std::string> attributes;
      bool closed = false, self = false;
      while (j < s.size()) {
        while (j < s.size() && std::isspace(static_cast<unsigned char>(s[j]))) ++j;
        if (j < s.size() && s[j] == '>') {
          closed = true;
          ++j;
          break;
        }
        if (s.compare(j, 2, "/>") == 0) {
          closed = self = true;
          j += 2;
          break;
        }
        const std::size_t a = j;
        while (j < s.size() && name_char(s[j])) ++j;
        if (j == a || j >= s.size() || s[j] != '=') return fail("bad attribute", j);
        if (!attributes.insert(s.substr(a, j - a)).second) return fail("duplicate attribute", a);
        ++j;
        if (j >= s.size() || (s[j] != '"' && s[j] != '\'')) return fail("unquoted attribute", j);
        const char q = s[j];
        const auto e = s.find(q, j + 1);
        if (e == std::string::npos) return fail("unclosed attribute", j);
        for (std::size_t k = j + 1; k < e; ++k) {
          if (s[k] == '<') return fail("'<' in attribute", k);
          if (s[k] == '&' && !entity_ok(k)) return fail("bad entity", k);
        }
        j = e + 1;
      }
      if (!closed) return fail("unclosed tag", i);
      if (open.empty()) ++roots;
      if (roots > 1) return fail("more than one root", i);
      if (!self) open.push_back(name);
      i = j;
    }
  }
  if (!open.empty()) return fail("unclosed <" + open.back() + ">", s.size());
  if (roots != 1) return fail("no root element", 0);
  return true;
}

/// Whether expat parses `s` as a well-formed UTF-8 document; else its message
/// and line in `error`.
inline bool expatParses(const std::string& s, std::string* error) {
  XML_Parser parser = XML_ParserCreate("UTF-8");
  const bool ok = XML_Parse(parser, s.data(), static_cast<int>(s.size()), 1) == XML_STATUS_OK;
  if (!ok)
    *error = std::string(XML_ErrorString(XML_GetErrorCode(parser))) + " at line " +
             std::to_string(XML_GetCurrentLineNumber(parser));
  XML_ParserFree(parser);
  return ok;
}

}  // namespace cannula::test
