// The one XML escaper (core/xml.h): entities, characters XML 1.0 forbids,
// malformed UTF-8; whatever goes in, the result parses inside a document.
#include <gtest/gtest.h>

#include <string>

#include "cannula/core/xml.h"
#include "xml_check.h"

namespace cannula {
namespace {

std::string document(const std::string& text) {
  const std::string e = xmlEscape(text);
  return "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<a title=\"" + e + "\" other='" + e + "'>" +
         e + "</a>";
}

TEST(XmlEscape, EntitiesForTheFiveSpecialCharacters) {
  EXPECT_EQ(xmlEscape("a&b<c>d\"e'f"), "a&amp;b&lt;c&gt;d&quot;e&apos;f");
  EXPECT_EQ(xmlEscape(""), "");
  EXPECT_EQ(xmlEscape("plain text, 1.5 cm"), "plain text, 1.5 cm");
}

TEST(XmlEscape, DropsControlCharactersButTabLineFeedAndCarriageReturn) {
  EXPECT_EQ(xmlEscape("a\x01"
                      "b\x1b[31mc\x0c"
                      "d\x7f"),
            "ab[31mcd\x7f");
  EXPECT_EQ(xmlEscape(std::string("\0x", 2)), "x");
  EXPECT_EQ(xmlEscape("t\tl\nr\r"), "t\tl\nr\r");
  for (int c = 1; c < 0x20; ++c) {
    const std::string one(1, static_cast<char>(c));
    EXPECT_EQ(xmlEscape(one), c == '\t' || c == '\n' || c == '\r' ? one : "") << c;
  }
}

TEST(XmlEscape, KeepsValidUtf8AndReplacesMalformedBytes) {
  const std::string valid = "\xC3\x98 \xC2\xB7 \xE2\x82\xAC \xF0\x9F\x98\x80";  // Ø · € 😀
  EXPECT_EQ(xmlEscape(valid), valid);
  const std::string fffd = "\xEF\xBF\xBD";
  EXPECT_EQ(xmlEscape("a\x80"
                      "b"),
            "a" + fffd + "b");                                          // stray continuation
  EXPECT_EQ(xmlEscape("a\xC3"), "a" + fffd);                            // truncated
  EXPECT_EQ(xmlEscape("\xC0\xAF"), fffd + fffd);                        // overlong '/'
  EXPECT_EQ(xmlEscape("\xED\xA0\x80"), fffd + fffd + fffd);             // surrogate U+D800
  EXPECT_EQ(xmlEscape("\xF4\x90\x80\x80"), fffd + fffd + fffd + fffd);  // above U+10FFFF
  EXPECT_EQ(xmlEscape("\xFF<"), fffd + "&lt;");
  EXPECT_EQ(xmlEscape("x\xEF\xBF\xBEy\xEF\xBF\xBF"), "xy");  // non-characters U+FFFE, U+FFFF
}

TEST(XmlEscape, AnyBytesGiveAWellFormedDocument) {
  std::string every;
  for (int c = 0; c < 256; ++c) every += static_cast<char>(c);
  std::string error;
  for (const std::string& text :
       {every, std::string("scene \x01\x1b[31m\x0c & <b> \"q\" 'a'"), std::string("\xE2\x82")}) {
    EXPECT_TRUE(test::expatParses(document(text), &error)) << error;
    EXPECT_TRUE(test::wellFormedXml(document(text), &error)) << error;
  }
  // Without escaping, expat refuses it: the check has teeth.
  EXPECT_FALSE(test::expatParses("<a>\x01</a>", &error));
}

}  // namespace
}  // namespace cannula
