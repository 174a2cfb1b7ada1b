// Splitting shell lines into words, and the strict argument parsers.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "firmware/shell/command_line.hpp"

using namespace nearfar::firmware::shell;
using namespace std::literals;
using Words = std::vector<std::string>;

namespace {

// The words, or the error if there is one (so a failure shows which).
Words words_of(std::string_view line) {
  const CommandLine c = split_command_line(line);
  EXPECT_TRUE(c.ok()) << "'" << line << "': " << c.error;
  return c.words;
}

std::string error_of(std::string_view line) {
  const CommandLine c = split_command_line(line);
  EXPECT_FALSE(c.ok()) << "'" << line << "' was accepted";
  EXPECT_TRUE(c.words.empty());
  return c.error;
}

std::string n_words(std::size_t n) {
  std::string s;
  for (std::size_t i = 0; i < n; ++i) s += "w" + std::to_string(i) + " ";
  return s;
}

}  // namespace

TEST(CommandLine, SplitsOnSpacesAndTabs) {
  EXPECT_EQ(words_of("  set  speed\t0.5  "), (Words{"set", "speed", "0.5"}));
  EXPECT_EQ(words_of("one"), (Words{"one"}));
}

TEST(CommandLine, EmptyBlankAndCommentLinesHaveNoWords) {
  EXPECT_TRUE(words_of("").empty());
  EXPECT_TRUE(words_of(" \t  ").empty());
  EXPECT_TRUE(words_of("# a comment").empty());
  EXPECT_TRUE(words_of("   #").empty());
}

TEST(CommandLine, DoubleQuotesKeepSpaces) {
  EXPECT_EQ(words_of(R"(say "hello  world" x)"), (Words{"say", "hello  world", "x"}));
  EXPECT_EQ(words_of(R"(a"b c"d)"), (Words{"ab cd"}));
  EXPECT_EQ(words_of(R"(x "" y)"), (Words{"x", "", "y"}));
  EXPECT_EQ(words_of(R"("tab	inside")"), (Words{"tab\tinside"}));
}

TEST(CommandLine, EscapesInsideQuotes) {
  EXPECT_EQ(words_of(R"("a\"b\\c")"), (Words{R"(a"b\c)"}));
  EXPECT_EQ(words_of(R"("a\nb")"), (Words{R"(a\nb)"}));  // other escapes stay as typed
  EXPECT_EQ(words_of(R"("end\\")"), (Words{R"(end\)"}));
  EXPECT_EQ(words_of(R"(C:\dir)"), (Words{R"(C:\dir)"}));  // outside quotes: plain
}

TEST(CommandLine, HashStartsACommentOutsideQuotes) {
  EXPECT_EQ(words_of("set x 1 # why"), (Words{"set", "x", "1"}));
  EXPECT_EQ(words_of(R"("#not" #yes)"), (Words{"#not"}));
  EXPECT_EQ(words_of("a#b c"), (Words{"a"}));
  EXPECT_EQ(words_of(R"(x # "unterminated is fine here)"), (Words{"x"}));
}

TEST(CommandLine, UnterminatedQuoteNamesWhereItOpened) {
  const std::string e = error_of(R"(say "abc)");
  EXPECT_NE(e.find("unterminated quote"), std::string::npos) << e;
  EXPECT_NE(e.find("column 5"), std::string::npos) << e;
  error_of(R"("a\")");  // the escaped quote does not close it
}

TEST(CommandLine, AtMostSixteenWords) {
  EXPECT_EQ(words_of(n_words(kMaxWords)).size(), kMaxWords);
  const std::string line = n_words(kMaxWords + 1);
  const std::string e = error_of(line);
  EXPECT_NE(e.find("more than 16 words"), std::string::npos) << e;
  const std::size_t start = line.find("w16") + 1;
  EXPECT_NE(e.find("column " + std::to_string(start)), std::string::npos) << e;
  EXPECT_EQ(words_of(n_words(kMaxWords) + " # a comment after them").size(), kMaxWords);
}

TEST(CommandLine, WordsAtMost128Bytes) {
  const std::string ok(kMaxWordBytes, 'a');
  EXPECT_EQ(words_of("x " + ok), (Words{"x", ok}));
  EXPECT_EQ(words_of("\"" + std::string(kMaxWordBytes - 2, 'b') + "\\\"\\\"\"").at(0).size(),
            kMaxWordBytes);  // escapes count as the byte they stand for
  const std::string e = error_of("x " + ok + "a");
  EXPECT_NE(e.find("word 2"), std::string::npos) << e;
  EXPECT_NE(e.find("longer than 128 bytes"), std::string::npos) << e;
  EXPECT_NE(e.find("column 3"), std::string::npos) << e;
  error_of("\"" + ok + " \"");
}

TEST(CommandLine, ControlAndNonAsciiBytesAreRefused) {
  EXPECT_EQ(error_of("ab\x01"
                     "c"),
            "control byte 0x01 at column 3");
  EXPECT_EQ(error_of("a\x7f"), "control byte 0x7F at column 2");
  EXPECT_EQ(error_of("\"a\nb\""), "control byte 0x0A at column 3");
  EXPECT_EQ(error_of("x # \x1b[2J"), "control byte 0x1B at column 5");
  EXPECT_EQ(error_of("\0"sv), "control byte 0x00 at column 1");
  EXPECT_EQ(error_of("caf\xc3\xa9"), "non-ASCII byte 0xC3 at column 4");
}

TEST(ParseDouble, AcceptsPlainAndExponentNotation) {
  double v = 0;
  ASSERT_TRUE(parse_double("1e3", v));
  EXPECT_EQ(v, 1000.0);
  ASSERT_TRUE(parse_double("-0.5", v));
  EXPECT_EQ(v, -0.5);
  ASSERT_TRUE(parse_double(".25", v));
  EXPECT_EQ(v, 0.25);
  ASSERT_TRUE(parse_double("-0", v));
  EXPECT_TRUE(v == 0.0 && std::signbit(v));
  ASSERT_TRUE(parse_double("1.7976931348623157e308", v));
  EXPECT_EQ(v, std::numeric_limits<double>::max());
}

TEST(ParseDouble, RefusesNonFiniteJunkAndEmpty) {
  for (const char* w : {"nan", "NaN", "-nan", "inf", "-inf", "infinity", "12x", "", " 1", "1 ",
                        "+1", "1,5", "0x10", "1e999", "e3", "-", "."}) {
    double v = 42.0;
    EXPECT_FALSE(parse_double(w, v)) << "'" << w << "'";
    EXPECT_EQ(v, 42.0) << "'" << w << "' changed the output";
  }
  double v = 42.0;
  EXPECT_FALSE(parse_double("1\0"sv, v));  // the whole word, not up to a NUL
}

TEST(ParseInt, AcceptsBase10WithinRange) {
  long long v = 0;
  ASSERT_TRUE(parse_int("42", v));
  EXPECT_EQ(v, 42);
  ASSERT_TRUE(parse_int("-7", v));
  EXPECT_EQ(v, -7);
  ASSERT_TRUE(parse_int("9223372036854775807", v));
  EXPECT_EQ(v, std::numeric_limits<long long>::max());
  ASSERT_TRUE(parse_int("-9223372036854775808", v));
  EXPECT_EQ(v, std::numeric_limits<long long>::min());
}

TEST(ParseInt, RefusesOverflowJunkAndEmpty) {
  for (const char* w : {"9223372036854775808", "-9223372036854775809", "12x", "", "1.0", "1e3",
                        "+1", " 1", "0x10", "-", "nan"}) {
    long long v = 42;
    EXPECT_FALSE(parse_int(w, v)) << "'" << w << "'";
    EXPECT_EQ(v, 42) << "'" << w << "' changed the output";
  }
}
