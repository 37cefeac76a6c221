/// @file
/// Text for XML 1.0 documents (the SVG figures and reports).
#pragma once

#include <string>

namespace cannula {

/// `text` made safe as XML 1.0 character data or a quoted attribute value:
/// & < > " ' become entities; characters XML 1.0 forbids are dropped (C0
/// control characters other than tab, line feed and carriage return, and the
/// non-characters U+FFFE and U+FFFF); bytes that are not well-formed UTF-8
/// (a stray continuation byte, a truncated or overlong sequence, a surrogate,
/// anything above U+10FFFF) become U+FFFD, one per byte. Valid text without
/// those characters comes back unchanged but for the five entities.
std::string xmlEscape(const std::string& text);

}  // namespace cannula
