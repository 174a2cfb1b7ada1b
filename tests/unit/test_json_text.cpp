// firmware/json_text.hpp: the one JSON string writer of summary.json and nearfar-tool.
#include "firmware/json_text.hpp"

#include <gtest/gtest.h>

#include <string>

using nearfar::firmware::json_quoted;

TEST(JsonText, QuotesBackslashesAndControlBytesAreEscaped) {
  EXPECT_EQ(json_quoted(""), "\"\"");
  EXPECT_EQ(json_quoted("a\"b\\c"), "\"a\\\"b\\\\c\"");
  EXPECT_EQ(json_quoted("l1\nl2\t"), "\"l1\\u000al2\\u0009\"");
  EXPECT_EQ(json_quoted(std::string("n\0b", 3)), "\"n\\u0000b\"");
}

TEST(JsonText, Utf8PassesThroughUnlessTheBytesAreADevicesLatin1) {
  const std::string grad = "90\xC2\xB0";  // "90°" in UTF-8
  EXPECT_EQ(json_quoted(grad), "\"" + grad + "\"");
  EXPECT_EQ(json_quoted(grad, true), "\"90\\u00c2\\u00b0\"");
  EXPECT_EQ(json_quoted("\x7F", true), "\"\\u007f\"");
  EXPECT_EQ(json_quoted("~", true), "\"~\"");
}
