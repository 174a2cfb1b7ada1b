#include "nav/core/yaml.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <string>

namespace {

using nearfar::yaml::Error;
using nearfar::yaml::Node;
using nearfar::yaml::parse;

Node p(std::string_view text) {
  return parse(text, "t.yaml");
}

// The full what() of the error parsing `text` throws, so tests pin line and path exactly.
std::string parse_error(std::string_view text) {
  try {
    p(text);
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

template <typename F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(YamlError, FormatsFileLinePathMessage) {
  EXPECT_STREQ(Error("w.yaml", 3, "a.b[2]", "bad").what(), "w.yaml:3: a.b[2]: bad");
  EXPECT_STREQ(Error("w.yaml", 7, "", "bad").what(), "w.yaml:7: bad");
  Error e("f", 2, "k", "m");
  EXPECT_EQ(e.file(), "f");
  EXPECT_EQ(e.line(), 2);
  EXPECT_EQ(e.path(), "k");
}

TEST(YamlBlock, MappingOfScalarsWithLinesAndPaths) {
  Node n = p("# header\n\nname: big old tree\nheight: 4.5  # metres\nid: a#b\ninner:\n  x: 1\n");
  ASSERT_TRUE(n.is_mapping());
  EXPECT_EQ(n.path(), "");
  EXPECT_EQ(n.file(), "t.yaml");
  EXPECT_EQ(n.at("name").as_string(), "big old tree");
  EXPECT_EQ(n.at("name").line(), 3);
  EXPECT_DOUBLE_EQ(n.at("height").as_double(), 4.5);
  EXPECT_EQ(n.at("id").scalar(), "a#b");
  EXPECT_EQ(n.at("inner").line(), 6);
  EXPECT_EQ(n.at("inner").at("x").path(), "inner.x");
  EXPECT_EQ(n.at("inner").at("x").line(), 7);
  ASSERT_EQ(n.entries().size(), 4u);
  EXPECT_EQ(n.entries()[3].first, "inner");
}

TEST(YamlBlock, NullsAndEmptyValues) {
  Node n = p("a: ~\nb: null\nc:\nd: NULL\ne: 'null'\nf: \"~\"\n");
  EXPECT_TRUE(n.at("a").is_null());
  EXPECT_TRUE(n.at("b").is_null());
  EXPECT_TRUE(n.at("c").is_null());
  EXPECT_EQ(n.at("c").line(), 3);
  EXPECT_TRUE(n.at("d").is_null());
  EXPECT_EQ(n.at("e").scalar(), "null");
  EXPECT_EQ(n.at("f").scalar(), "~");
  EXPECT_TRUE(p("").is_null());
  EXPECT_TRUE(p("# only a comment\n\n").is_null());
  EXPECT_TRUE(p("---\n").is_null());
}

TEST(YamlBlock, QuotedScalarsAndKeys) {
  Node n =
      p("'it''s': 'a ''b'' # not a comment'\n\"k\\\"q\": \"x\\\\y\\n\\tz\\/\"\n"
        "plain: don't \"mind\"\n\"\": empty key\n");
  EXPECT_EQ(n.at("it's").scalar(), "a 'b' # not a comment");
  EXPECT_EQ(n.at("k\"q").scalar(), "x\\y\n\tz/");
  EXPECT_EQ(n.at("plain").scalar(), "don't \"mind\"");
  EXPECT_EQ(n.at("").scalar(), "empty key");
  EXPECT_EQ(p("\"a\" : 1").at("a").as_int(), 1);
}

TEST(YamlBlock, SequenceOfMappingsCompactForm) {
  Node n =
      p("obstacles:\n"
        "  - name: rock\n"
        "    size: 1\n"
        "  -   name: tree\n"
        "      size: 2\n"
        "      pose:\n"
        "        x: 3\n"
        "  -\n"
        "    name: post\n"
        "  -\n");
  const Node& obs = n.at("obstacles");
  ASSERT_EQ(obs.size(), 4u);
  EXPECT_EQ(obs[0].at("size").as_int(), 1);
  EXPECT_EQ(obs[1].at("name").as_string(), "tree");
  EXPECT_EQ(obs[1].at("pose").at("x").path(), "obstacles[1].pose.x");
  EXPECT_EQ(obs[1].at("pose").at("x").line(), 7);
  EXPECT_EQ(obs[1].line(), 4);
  EXPECT_EQ(obs[1].at("size").path(), "obstacles[1].size");
  EXPECT_EQ(obs[2].at("name").as_string(), "post");
  EXPECT_EQ(obs[2].line(), 8);
  EXPECT_TRUE(obs[3].is_null());
  EXPECT_EQ(obs[3].path(), "obstacles[3]");
}

TEST(YamlBlock, SequencesOfSequences) {
  Node n = p("- - 1\n  - 2\n- - - 3\n-\n  - 4\n");
  ASSERT_EQ(n.size(), 3u);
  EXPECT_EQ(n[0][1].as_int(), 2);
  EXPECT_EQ(n[0][1].path(), "[0][1]");
  EXPECT_EQ(n[0][1].line(), 2);
  EXPECT_EQ(n[1][0][0].as_int(), 3);
  EXPECT_EQ(n[2][0].as_int(), 4);
}

TEST(YamlBlock, SequenceAtSameIndentAsKey) {
  Node n = p("a:\n- 1\n- 2\nb: x\nc:\n  - d:\n    - 5\n    e: 6\n");
  EXPECT_EQ(n.at("a").as_doubles(), (std::vector<double>{1, 2}));
  EXPECT_EQ(n.at("b").scalar(), "x");
  EXPECT_EQ(n.at("c")[0].at("d")[0].as_int(), 5);
  EXPECT_EQ(n.at("c")[0].at("e").as_int(), 6);
}

TEST(YamlBlock, ValueOnNextLineAndIndentedRoot) {
  Node n = p("key:\n    scalar on its own line\nother:\n\n  # comment between\n  deep: 1\n");
  EXPECT_EQ(n.at("key").scalar(), "scalar on its own line");
  EXPECT_EQ(n.at("other").at("deep").as_int(), 1);
  EXPECT_EQ(p("  a: 1\n  b: 2\n").at("b").as_int(), 2);
  EXPECT_EQ(p("just a scalar").scalar(), "just a scalar");
  EXPECT_EQ(p("a: 1\r\nb: 2\r\n").at("b").as_int(), 2);
  EXPECT_EQ(p("\xEF\xBB\xBF"
              "a: 1")
                .at("a")
                .as_int(),
            1);
  EXPECT_EQ(p("url: http://x.org/a:b\n").at("url").scalar(), "http://x.org/a:b");
}

TEST(YamlFlow, SequencesAndMappingsNestedAndMultiline) {
  Node n =
      p("s: [1, 2.5, [3, 4], 'a, b', \"c]\"]  # trailing\n"
        "m: {a: 1, b: [1,2], 'c d': {e: x y}, f: }\n"
        "ml: [ 1., 0., 320.,  # row 0\n"
        "      0., 1., 240.,\n"
        "      ]\n"
        "e: [ ]\n"
        "em: {}\n"
        "json: {\"k\":1}\n"
        "mm: {\n"
        "  x: [\n"
        "    {y: 2}\n"
        "  ]\n"
        "}\n");
  const Node& s = n.at("s");
  ASSERT_EQ(s.size(), 5u);
  EXPECT_DOUBLE_EQ(s[1].as_double(), 2.5);
  EXPECT_EQ(s[2][1].as_int(), 4);
  EXPECT_EQ(s[2][1].path(), "s[2][1]");
  EXPECT_EQ(s[3].scalar(), "a, b");
  EXPECT_EQ(s[4].scalar(), "c]");
  const Node& m = n.at("m");
  EXPECT_EQ(m.at("b")[1].as_int(), 2);
  EXPECT_EQ(m.at("c d").at("e").scalar(), "x y");
  EXPECT_EQ(m.at("c d").at("e").path(), "m.c d.e");
  EXPECT_TRUE(m.at("f").is_null());
  EXPECT_EQ(n.at("ml").as_doubles(6)[5], 240.0);
  EXPECT_EQ(n.at("ml")[3].line(), 4);
  EXPECT_EQ(n.at("e").size(), 0u);
  EXPECT_TRUE(n.at("e").is_sequence());
  EXPECT_TRUE(n.at("em").is_mapping());
  EXPECT_EQ(n.at("json").at("k").as_int(), 1);
  EXPECT_EQ(n.at("mm").at("x")[0].at("y").line(), 11);
  EXPECT_EQ(n.at("mm").at("x")[0].at("y").path(), "mm.x[0].y");
  EXPECT_EQ(p("[a, {b: c}]")[1].at("b").scalar(), "c");
  EXPECT_EQ(p("- [1, 2]\n- {a: b}\n")[1].at("a").scalar(), "b");
}

TEST(YamlDocument, DirectivesAndMarkers) {
  EXPECT_EQ(p("%YAML 1.2\n---\na: 1\n").at("a").as_int(), 1);
  EXPECT_EQ(p("%YAML:1.0\n---\na: 1\n...\n# trailing comment\n").at("a").as_int(), 1);
  EXPECT_EQ(p("# c\n--- # c\na: 1\n").at("a").line(), 3);
  EXPECT_EQ(p("--- [1, 2]\n")[1].as_int(), 2);
  EXPECT_EQ(p("a: 1\n...").at("a").as_int(), 1);
  EXPECT_EQ(p("a: ---\n").at("a").scalar(), "---");
}

TEST(YamlDocument, TagsOnEachKindOfNode) {
  Node n =
      p("m: !!opencv-matrix\n  rows: 1\ns: !custom 5\nq: !!seq\n- 1\nf: [!!int 3, !t ]\n"
        "g: !!map {a: 1}\nh: !empty\n");
  EXPECT_EQ(n.at("m").tag(), "!!opencv-matrix");
  EXPECT_EQ(n.at("m").at("rows").as_int(), 1);
  EXPECT_EQ(n.at("s").tag(), "!custom");
  EXPECT_EQ(n.at("s").as_int(), 5);
  EXPECT_EQ(n.at("q").tag(), "!!seq");
  EXPECT_EQ(n.at("q")[0].as_int(), 1);
  EXPECT_EQ(n.at("f")[0].tag(), "!!int");
  EXPECT_TRUE(n.at("f")[1].is_null());
  EXPECT_EQ(n.at("f")[1].tag(), "!t");
  EXPECT_EQ(n.at("g").tag(), "!!map");
  EXPECT_TRUE(n.at("h").is_null());
  EXPECT_EQ(n.at("h").tag(), "!empty");
  EXPECT_EQ(p("- !!map\n  a: 1\n")[0].tag(), "!!map");
  EXPECT_EQ(p("!!root\na: 1\n").tag(), "!!root");
  EXPECT_EQ(n.at("q").tag(), "!!seq");
  EXPECT_EQ(p("a: 1").tag(), "");
}

TEST(YamlSyntaxErrors, TabsInIndentation) {
  EXPECT_EQ(parse_error("a:\n\tb: 1\n"), "t.yaml:2: tab character in indentation");
  EXPECT_EQ(parse_error("a:\n  \tb: 1\n"), "t.yaml:2: tab character in indentation");
  EXPECT_EQ(parse_error("s:\n  -\tx\n"), "t.yaml:2: s[0]: tab character in indentation");
  // Tabs elsewhere are ordinary separators.
  EXPECT_EQ(p("a:\t1\t# c\n\t\n").at("a").as_int(), 1);
}

TEST(YamlSyntaxErrors, UnsupportedFeatures) {
  EXPECT_EQ(parse_error("a: &x 1\n"), "t.yaml:1: a: anchors (&) are not supported");
  EXPECT_EQ(parse_error("a: 1\nb: *x\n"), "t.yaml:2: b: aliases (*) are not supported");
  EXPECT_EQ(parse_error("x:\n  - [1, *y]\n"), "t.yaml:2: x[0][1]: aliases (*) are not supported");
  EXPECT_EQ(parse_error("a: |\n  text\n"),
            "t.yaml:1: a: block scalars (| and >) are not supported");
  EXPECT_EQ(parse_error("a: >-\n  text\n"),
            "t.yaml:1: a: block scalars (| and >) are not supported");
  EXPECT_EQ(parse_error("? a\n: b\n"), "t.yaml:1: complex keys (?) are not supported");
  EXPECT_EQ(parse_error("%TAG ! x\n---\n"), "t.yaml:1: unsupported directive '%TAG ! x'");
  EXPECT_EQ(parse_error("%YAML 1.2\na: 1\n"), "t.yaml:2: expected '---' after the %YAML directive");
  EXPECT_EQ(parse_error("a: \"x\\qy\"\n"), "t.yaml:1: a: unknown escape '\\q' in a string");
}

TEST(YamlSyntaxErrors, DuplicateKeys) {
  EXPECT_EQ(parse_error("a: 1\nb:\n  c: 1\n  c: 2\n"),
            "t.yaml:4: b.c: duplicate key 'c' (first on line 3)");
  EXPECT_EQ(parse_error("m: {x: 1,\n    x: 2}\n"),
            "t.yaml:2: m.x: duplicate key 'x' (first on line 1)");
  EXPECT_EQ(parse_error("a: 1\n'a': 2\n"), "t.yaml:2: a: duplicate key 'a' (first on line 1)");
}

TEST(YamlSyntaxErrors, BadIndentation) {
  EXPECT_EQ(parse_error("a:\n  b: 1\n   c: 2\n"), "t.yaml:3: a: bad indentation");
  EXPECT_EQ(parse_error("a:\n  b: 1\n c: 2\n"), "t.yaml:3: bad indentation");
  EXPECT_EQ(parse_error("  a: 1\nb: 2\n"),
            "t.yaml:2: unexpected content after the document's top-level node");
  EXPECT_EQ(parse_error("s:\n  - 1\n    - 2\n"), "t.yaml:3: s: bad indentation");
  EXPECT_EQ(parse_error("a: 1\n- 2\n"), "t.yaml:2: expected a key, got a sequence item");
  EXPECT_EQ(parse_error("- 1\nb: 2\n"),
            "t.yaml:2: unexpected content after the document's top-level node");
  EXPECT_EQ(parse_error("a: word\n  continued\n"), "t.yaml:2: bad indentation");
  EXPECT_EQ(parse_error("a:\n  - 1\n  b: 2\n"), "t.yaml:3: bad indentation");
}

TEST(YamlSyntaxErrors, Unterminated) {
  EXPECT_EQ(parse_error("a: 1\nb: \"abc\nc: 2\n"),
            "t.yaml:2: b: unterminated double-quoted string");
  EXPECT_EQ(parse_error("b: 'it''s\n"), "t.yaml:1: b: unterminated single-quoted string");
  EXPECT_EQ(parse_error("\n\ns: [1, 2,\n  3\n"), "t.yaml:3: s: unterminated flow sequence '['");
  EXPECT_EQ(parse_error("m: {a: 1, b: [1]"), "t.yaml:1: m: unterminated flow mapping '{'");
  EXPECT_EQ(parse_error("m: {a"), "t.yaml:1: m: unterminated flow mapping '{'");
}

TEST(YamlSyntaxErrors, SecondDocument) {
  EXPECT_EQ(parse_error("a: 1\n---\nb: 2\n"), "t.yaml:2: a second document is not supported");
  EXPECT_EQ(parse_error("a: 1\n...\nb: 2\n"), "t.yaml:3: a second document is not supported");
  EXPECT_EQ(parse_error("a: 1\n...\n---\n"), "t.yaml:3: a second document is not supported");
}

TEST(YamlSyntaxErrors, Unparseable) {
  EXPECT_EQ(
      parse_error("a: b: c\n"),
      "t.yaml:1: a: unexpected ': ' in a value (a nested mapping must start on its own line)");
  EXPECT_EQ(parse_error("a: - b\n"),
            "t.yaml:1: a: a block sequence cannot start on the same line as its key");
  EXPECT_EQ(parse_error("a: [1] x\n"), "t.yaml:1: a: unexpected text 'x' after the value");
  EXPECT_EQ(parse_error("a: \"q\" x\n"), "t.yaml:1: a: unexpected text 'x' after the value");
  EXPECT_EQ(parse_error("s: [[1] 2]\n"),
            "t.yaml:1: s: expected ',' or ']' in a flow sequence, got '2]'");
  EXPECT_EQ(parse_error("s: [a\n b]\n"),
            "t.yaml:2: s: expected ',' or ']' in a flow sequence, got 'b]'");
  EXPECT_EQ(parse_error("s: [a: 1]\n"),
            "t.yaml:1: s: unexpected ':' in a flow sequence (write a mapping as {key: value})");
  EXPECT_EQ(parse_error("m: {a}\n"), "t.yaml:1: m.a: expected ':' after key 'a'");
  EXPECT_EQ(parse_error("m: {a: 1 b: 2}\n"),
            "t.yaml:1: m: expected ',' or '}' in a flow mapping, got ': 2}'");
  EXPECT_EQ(parse_error("s: [1,,2]\n"), "t.yaml:1: s[1]: unexpected ','");
  EXPECT_EQ(parse_error("s: ]\n"), "t.yaml:1: s: unexpected ']'");
  EXPECT_EQ(parse_error("m: {[a]: 1}\n"), "t.yaml:1: m: keys must be plain or quoted scalars");
  EXPECT_EQ(parse_error("a: 1\nb\n"), "t.yaml:2: expected 'key: value', got 'b'");
  EXPECT_EQ(parse_error("a: @x\n"), "t.yaml:1: a: unexpected '@'");
  EXPECT_EQ(parse_error("a: !t1\n  !t2\n  b: 1\n"), "t.yaml:2: a: a node can have only one tag");
  EXPECT_EQ(parse_error("a: 1\nb: \x01\n"), "t.yaml:2: control character in input");
  EXPECT_EQ(parse_error(std::string_view("a: \0", 4)), "t.yaml:1: control character in input");
}

TEST(YamlSyntaxErrors, NestingDepthIsBounded) {
  // The root is depth 0, so 65 nested brackets reach the limit and 66 pass it.
  EXPECT_EQ(p(std::string(65, '[') + std::string(65, ']')).size(), 1u);
  EXPECT_NE(parse_error(std::string(66, '[') + std::string(66, ']')), "(no error)");
  EXPECT_EQ(
      parse_error(std::string(100000, '[')), "t.yaml:1: " + [] {
        std::string path;
        for (int i = 0; i < 65; ++i) path += "[0]";
        return path;
      }() + ": nesting deeper than 64 levels");
  std::string block;
  for (int i = 0; i < 200; ++i) block += std::string(static_cast<std::size_t>(i), ' ') + "k:\n";
  EXPECT_NE(parse_error(block).find("nesting deeper than 64 levels"), std::string::npos);
  std::string dashes;
  for (int i = 0; i < 5000; ++i) dashes += "- ";
  EXPECT_NE(parse_error(dashes).find("nesting deeper than 64 levels"), std::string::npos);
  std::string tags(5000, ' ');
  for (std::size_t i = 0; i < tags.size(); i += 3) tags[i] = '!';
  EXPECT_EQ(parse_error("a: " + tags), "t.yaml:1: a: a node can have only one tag");
  EXPECT_EQ(parse_error("[" + tags + "]"), "t.yaml:1: [0]: a node can have only one tag");
}

TEST(YamlScalars, AsDouble) {
  Node n = p("[1, -2, +3.5, 1e3, -1.5E-2, .5, 1., .inf, -.inf, +.Inf, .nan, .NaN, '2.5']");
  const double inf = std::numeric_limits<double>::infinity();
  const std::vector<double> want = {1, -2, 3.5, 1e3, -1.5e-2, 0.5, 1.0, inf, -inf, inf};
  for (std::size_t i = 0; i < want.size(); ++i) EXPECT_EQ(n[i].as_double(), want[i]) << i;
  EXPECT_TRUE(std::isnan(n[10].as_double()));
  EXPECT_TRUE(std::isnan(n[11].as_double()));
  EXPECT_EQ(n[12].as_double(), 2.5);

  Node bad = p("[1.5m, abc, inf, nan, 0x10, 1e, --1, -.nan, 1e999, '', . , 1 2, {a: 1}, ~]");
  EXPECT_EQ(error_of([&] { bad[0].as_double(); }), "t.yaml:1: [0]: expected a number, got '1.5m'");
  EXPECT_EQ(error_of([&] { bad[1].as_double(); }), "t.yaml:1: [1]: expected a number, got 'abc'");
  for (std::size_t i = 2; i < 8; ++i) {
    EXPECT_NE(error_of([&] { bad[i].as_double(); }).find("expected a number"), std::string::npos)
        << i;
  }
  EXPECT_EQ(error_of([&] { bad[8].as_double(); }), "t.yaml:1: [8]: number out of range: '1e999'");
  EXPECT_EQ(error_of([&] { bad[9].as_double(); }), "t.yaml:1: [9]: expected a number, got ''");
  EXPECT_EQ(error_of([&] { bad[10].as_double(); }), "t.yaml:1: [10]: expected a number, got '.'");
  EXPECT_EQ(error_of([&] { bad[11].as_double(); }), "t.yaml:1: [11]: expected a number, got '1 2'");
  EXPECT_EQ(error_of([&] { bad[12].as_double(); }),
            "t.yaml:1: [12]: expected a number, got a mapping");
  EXPECT_EQ(error_of([&] { bad[13].as_double(); }), "t.yaml:1: [13]: expected a number, got null");
}

TEST(YamlScalars, AsIntAndAsBool) {
  Node n =
      p("i: [0, -7, +42, 9223372036854775807, -9223372036854775808]\n"
        "bad: [1.0, 9223372036854775808, 12abc, +-1, '', 1e3]\n"
        "b: [true, false, True, FALSE, yes, 1, on]\n");
  EXPECT_EQ(n.at("i")[1].as_int(), -7);
  EXPECT_EQ(n.at("i")[2].as_int(), 42);
  EXPECT_EQ(n.at("i")[3].as_int(), INT64_MAX);
  EXPECT_EQ(n.at("i")[4].as_int(), INT64_MIN);
  const Node& bad = n.at("bad");
  EXPECT_EQ(error_of([&] { bad[0].as_int(); }), "t.yaml:2: bad[0]: expected an integer, got '1.0'");
  EXPECT_EQ(error_of([&] { bad[1].as_int(); }),
            "t.yaml:2: bad[1]: integer out of range: '9223372036854775808'");
  for (std::size_t i = 2; i < 6; ++i) {
    EXPECT_NE(error_of([&] { bad[i].as_int(); }).find("expected an integer"), std::string::npos);
  }
  const Node& b = n.at("b");
  EXPECT_TRUE(b[0].as_bool());
  EXPECT_FALSE(b[1].as_bool());
  EXPECT_TRUE(b[2].as_bool());
  EXPECT_FALSE(b[3].as_bool());
  EXPECT_EQ(error_of([&] { b[4].as_bool(); }), "t.yaml:3: b[4]: expected true or false, got 'yes'");
  EXPECT_EQ(error_of([&] { b[5].as_bool(); }), "t.yaml:3: b[5]: expected true or false, got '1'");
  EXPECT_EQ(error_of([&] { n.at("i").scalar(); }),
            "t.yaml:1: i: expected a scalar, got a sequence");
}

TEST(YamlAccess, GetWithFallback) {
  Node n = p("d: 2.5\ni: 7\nb: true\ns: hello\nnul: ~\nbig: 3000000000\nwrong: [1]\n");
  EXPECT_EQ(n.get("d", 1.0), 2.5);
  EXPECT_EQ(n.get("missing", 1.0), 1.0);
  EXPECT_EQ(n.get("nul", 1.0), 1.0);
  EXPECT_EQ(n.get("i", 0), 7);
  EXPECT_EQ(n.get("big", std::int64_t{0}), 3000000000);
  EXPECT_EQ(n.get("i", 1.0), 7.0);
  EXPECT_TRUE(n.get("b", false));
  EXPECT_TRUE(n.get("missing", true));
  EXPECT_EQ(n.get("s", "x"), "hello");
  EXPECT_EQ(n.get("missing", "x"), "x");
  EXPECT_EQ(error_of([&] { n.get("s", 1.0); }), "t.yaml:4: s: expected a number, got 'hello'");
  EXPECT_EQ(error_of([&] { n.get("d", 0); }), "t.yaml:1: d: expected an integer, got '2.5'");
  EXPECT_EQ(error_of([&] { n.get("big", 0); }),
            "t.yaml:6: big: integer out of range: '3000000000'");
  EXPECT_EQ(error_of([&] { n.get("wrong", "x"); }),
            "t.yaml:7: wrong: expected a scalar, got a sequence");
  EXPECT_EQ(error_of([&] { n.at("s").get("k", 1.0); }),
            "t.yaml:4: s: expected a mapping with key 'k', got 'hello'");
  EXPECT_EQ(n.at("nul").get("k", 3.0), 3.0);
  EXPECT_EQ(Node().get("k", 3.0), 3.0);
}

TEST(YamlAccess, AsDoubles) {
  Node n = p("v: [1, 2, 3]\ne: []\ns: 5\nm: [1, x, 3]\n");
  EXPECT_EQ(n.at("v").as_doubles(3), (std::vector<double>{1, 2, 3}));
  EXPECT_EQ(n.at("v").as_doubles().size(), 3u);
  EXPECT_EQ(error_of([&] { n.at("v").as_doubles(2); }),
            "t.yaml:1: v: expected a sequence of 2 numbers, got 3 items");
  EXPECT_EQ(error_of([&] { n.at("v").as_doubles(1); }),
            "t.yaml:1: v: expected a sequence of 1 number, got 3 items");
  EXPECT_EQ(error_of([&] { n.at("e").as_doubles(); }),
            "t.yaml:2: e: expected a sequence of numbers, got 0 items");
  EXPECT_EQ(error_of([&] { n.at("s").as_doubles(3); }),
            "t.yaml:3: s: expected a sequence of 3 numbers, got '5'");
  EXPECT_EQ(error_of([&] { n.at("m").as_doubles(3); }),
            "t.yaml:4: m[1]: expected a number, got 'x'");
}

TEST(YamlAccess, LookupErrors) {
  Node n = p("a:\n  b: 1\ns: [1, 2]\nx: 3\n");
  EXPECT_TRUE(n.has("a"));
  EXPECT_FALSE(n.has("z"));
  EXPECT_EQ(n.find("z"), nullptr);
  EXPECT_EQ(n.at("s").find("a"), nullptr);
  EXPECT_EQ(error_of([&] { n.at("a").at("c"); }), "t.yaml:1: a: missing key 'c'");
  EXPECT_EQ(error_of([&] { n.at("zz"); }), "t.yaml:1: missing key 'zz'");
  EXPECT_EQ(error_of([&] { n.at("s")[2]; }),
            "t.yaml:3: s: index 2 out of range (sequence has 2 items)");
  EXPECT_EQ(error_of([&] { n.at("x")[0]; }), "t.yaml:4: x: expected a sequence, got '3'");
  EXPECT_EQ(error_of([&] { n.at("a").items(); }),
            "t.yaml:1: a: expected a sequence, got a mapping");
  EXPECT_EQ(error_of([&] { n.at("s").entries(); }),
            "t.yaml:3: s: expected a mapping, got a sequence");
  EXPECT_EQ(error_of([&] { n.at("x").at("k"); }),
            "t.yaml:4: x: expected a mapping with key 'k', got '3'");
  EXPECT_EQ(n.at("x").size(), 0u);
  EXPECT_EQ(n.size(), 3u);
  EXPECT_EQ(error_of([&] { n.at("s").fail("custom"); }), "t.yaml:3: s: custom");
  Node none;
  EXPECT_TRUE(none.is_null());
  EXPECT_EQ(none.line(), 0);
  EXPECT_EQ(none.file(), "");
}

TEST(YamlAccess, ExpectKeys) {
  Node n = p("obstacles:\n  - name: a\n    sise: 2\n  - name: b\n    colour: red\n");
  const Node& o = n.at("obstacles");
  EXPECT_NO_THROW(o[0].expect_keys({"name", "sise"}));
  EXPECT_EQ(error_of([&] {
              o[0].expect_keys({"name", "size", "pose"});
            }),
            "t.yaml:3: obstacles[0].sise: unknown key 'sise', did you mean 'size'? "
            "(allowed: name, size, pose)");
  EXPECT_EQ(error_of([&] {
              o[1].expect_keys({"name", "size"});
            }),
            "t.yaml:5: obstacles[1].colour: unknown key 'colour' (allowed: name, size)");
  EXPECT_EQ(error_of([&] { o[1].expect_keys({}); }),
            "t.yaml:4: obstacles[1].name: unknown key 'name' (allowed: none)");
  EXPECT_EQ(error_of([&] { o.expect_keys({"a"}); }),
            "t.yaml:1: obstacles: expected a mapping, got a sequence");
  EXPECT_NO_THROW(p("a:").at("a").expect_keys({"x"}));
}

TEST(YamlFile, LoadFile) {
  const std::string missing = testing::TempDir() + "/nearfar_no_such_file.yaml";
  EXPECT_EQ(error_of([&] { nearfar::yaml::load_file(missing); }),
            missing + ":0: cannot read file: No such file or directory");
  const std::string path = testing::TempDir() + "/nearfar_test_yaml.yaml";
  {
    std::ofstream out(path);
    out << "a: 1\nb: [2, x]\n";
  }
  Node n = nearfar::yaml::load_file(path);
  EXPECT_EQ(n.at("a").as_int(), 1);
  EXPECT_EQ(error_of([&] { n.at("b").as_doubles(2); }),
            path + ":2: b[1]: expected a number, got 'x'");
  std::remove(path.c_str());
}

// Emits `n` as block YAML with every scalar double-quoted, so that parsing the output must
// give back the same tree: a round trip through text other than the original.
void emit(const Node& n, int indent, std::string& out) {
  const std::string pad(static_cast<std::size_t>(indent), ' ');
  auto scalar = [](const std::string& s) { return nearfar::yaml::quoted(s); };
  auto inline_value = [&](const Node& v) {
    std::string t = v.tag().empty() ? "" : v.tag() + " ";
    if (v.is_null()) return t + "~";
    if (v.is_scalar()) return t + scalar(v.scalar());
    if (v.size() == 0) return t + (v.is_sequence() ? "[]" : "{}");
    return std::string();
  };
  auto child = [&](const Node& v) {
    std::string s = inline_value(v);
    if (!s.empty()) return out += " " + s + "\n", void();
    out += v.tag().empty() ? "\n" : " " + v.tag() + "\n";
    emit(v, indent + 2, out);
  };
  if (n.is_sequence()) {
    for (const Node& item : n.items()) out += pad + "-", child(item);
  } else if (n.is_mapping()) {
    for (const auto& [k, v] : n.entries()) out += pad + scalar(k) + ":", child(v);
  }
}

void expect_same(const Node& a, const Node& b) {
  ASSERT_EQ(a.kind(), b.kind()) << a.path();
  EXPECT_EQ(a.tag(), b.tag()) << a.path();
  EXPECT_EQ(a.path(), b.path());
  if (a.is_scalar()) {
    EXPECT_EQ(a.scalar(), b.scalar()) << a.path();
  }
  ASSERT_EQ(a.size(), b.size()) << a.path();
  if (a.is_sequence()) {
    for (std::size_t i = 0; i < a.size(); ++i) expect_same(a[i], b[i]);
  } else if (a.is_mapping()) {
    for (std::size_t i = 0; i < a.size(); ++i) {
      EXPECT_EQ(a.entries()[i].first, b.entries()[i].first);
      expect_same(a.entries()[i].second, b.entries()[i].second);
    }
  }
}

constexpr const char* kWorld = R"(%YAML 1.2
---
# nearfar world file: a 40 m x 30 m field
name: north field
frame: map
size: [40.0, 30.0]   # metres
origin: {lat: 52.1, lon: -1.25e0}
robot:
  start: [2.0, 3.0, 0.0]
  heading_deg: 90
obstacles:
  - type: box
    pose: [10, 5, 0]
    size: [1.0, 2.0, 1.5]
  - type: tree
    name: big old tree
    pose: [20.5, 12.25, 0]
    radius: 0.4
  - type: wall
    points:
      - [0, 0]
      - [0, 30]
    height: 2
terrain:
- slope: 0.05
  area: [[0, 0], [10, 0],
         [10, 10]]
- rough: true
notes: 'it''s "fine" # really'
lights: !!seq []
empty:
...
)";

TEST(YamlDocuments, WorldFileRoundTrip) {
  Node w = parse(kWorld, "world.yaml");
  w.expect_keys({"name", "frame", "size", "origin", "robot", "obstacles", "terrain", "notes",
                 "lights", "empty"});
  EXPECT_EQ(w.at("name").as_string(), "north field");
  EXPECT_EQ(w.at("size").as_doubles(2), (std::vector<double>{40, 30}));
  EXPECT_DOUBLE_EQ(w.at("origin").get("lon", 0.0), -1.25);
  EXPECT_EQ(w.at("robot").get("heading_deg", 0), 90);
  const Node& obs = w.at("obstacles");
  ASSERT_EQ(obs.size(), 3u);
  EXPECT_EQ(obs[1].at("name").as_string(), "big old tree");
  EXPECT_EQ(obs[1].at("name").line(), 16);
  EXPECT_EQ(obs[2].at("points")[1].as_doubles(2)[1], 30.0);
  EXPECT_EQ(obs[2].at("points")[1].path(), "obstacles[2].points[1]");
  EXPECT_EQ(obs[2].at("points")[1].line(), 22);
  EXPECT_EQ(w.at("terrain")[0].at("area")[2].line(), 27);
  EXPECT_TRUE(w.at("terrain")[1].get("rough", false));
  EXPECT_EQ(w.at("notes").scalar(), "it's \"fine\" # really");
  EXPECT_EQ(w.at("lights").tag(), "!!seq");
  EXPECT_TRUE(w.at("empty").is_null());
  EXPECT_EQ(error_of([&] { obs[0].at("size").as_doubles(2); }),
            "world.yaml:14: obstacles[0].size: expected a sequence of 2 numbers, got 3 items");

  std::string text;
  emit(w, 0, text);
  SCOPED_TRACE(text);
  expect_same(w, parse(text, "emitted.yaml"));
}

TEST(YamlDocuments, RosCameraInfo) {
  Node c = p(R"(image_width: 640
image_height: 480
camera_name: narrow_stereo/left
camera_matrix:
  rows: 3
  cols: 3
  data: [476.7030836014194, 0, 400.5, 0, 476.7030836014194, 300.5, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.1, 0.01, 0, 0, 0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0,
         0, 1, 0,
         0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [476.7, 0, 400.5, 0, 0, 476.7, 300.5, 0, 0, 0, 1, 0]
)");
  EXPECT_EQ(c.get("image_width", 0), 640);
  EXPECT_EQ(c.at("camera_name").as_string(), "narrow_stereo/left");
  const Node& k = c.at("camera_matrix");
  EXPECT_EQ(k.at("rows").as_int() * k.at("cols").as_int(), 9);
  EXPECT_DOUBLE_EQ(k.at("data").as_doubles(9)[2], 400.5);
  EXPECT_EQ(c.at("distortion_model").as_string(), "plumb_bob");
  EXPECT_EQ(c.at("distortion_coefficients").at("data").as_doubles(5)[0], -0.1);
  EXPECT_EQ(c.at("rectification_matrix").at("data").as_doubles(9)[8], 1.0);
  EXPECT_EQ(c.at("projection_matrix").at("data").as_doubles(12)[6], 300.5);
}

TEST(YamlDocuments, OpenCvFileStorage) {
  Node f = p(R"(%YAML:1.0
---
K: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 7.0e+02, 0., 3.2e+02, 0., 7.0e+02, 2.4e+02, 0., 0., 1. ]
D: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -1.0000000000000001e-01, 1.0e-02, 0., 0., 0. ]
image_size: [ 640, 480 ]
)");
  const Node& k = f.at("K");
  EXPECT_EQ(k.tag(), "!!opencv-matrix");
  EXPECT_EQ(k.line(), 3);
  EXPECT_EQ(k.at("dt").as_string(), "d");
  const std::vector<double> data = k.at("data").as_doubles(9);
  EXPECT_EQ(data[0], 700.0);
  EXPECT_EQ(data[5], 240.0);
  EXPECT_EQ(data[8], 1.0);
  EXPECT_EQ(f.at("D").at("data").as_doubles(5)[0], -0.1);
  EXPECT_EQ(f.at("image_size").as_doubles(2)[1], 480.0);
}

// Touches every accessor so that a malformed tree would show up under ASan, not just in parse.
void walk(const Node& n) {
  (void)n.line();
  (void)n.path().size();
  (void)n.tag().size();
  try {
    (void)n.as_double();
  } catch (const Error&) {
  }
  for (std::size_t i = 0; i < n.size(); ++i) {
    walk(n.is_sequence() ? n[i] : n.entries()[i].second);
  }
}

void parse_or_error(const std::string& text) {
  try {
    walk(p(text));
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).rfind("t.yaml:", 0), 0u) << e.what();
  }
}

TEST(YamlFuzz, GarbageNeverCrashes) {
  std::mt19937 rng(12345);
  const std::string alphabet = " \n\n  -:,[]{}#'\"\\!&*|>%?~.e0123456789abk\t\r";
  for (int i = 0; i < 3000; ++i) {
    std::string s(rng() % 80, ' ');
    for (char& c : s) {
      c = rng() % 8 == 0 ? static_cast<char>(rng() % 256) : alphabet[rng() % alphabet.size()];
    }
    parse_or_error(s);
  }
  // Mutations of a real document reach deeper states than pure noise does.
  const std::string world = kWorld;
  for (int i = 0; i < 3000; ++i) {
    std::string s = world;
    for (int m = 0, count = 1 + static_cast<int>(rng() % 4); m < count; ++m) {
      const std::size_t at = rng() % s.size();
      const char c = alphabet[rng() % alphabet.size()];
      switch (rng() % 3) {
        case 0:
          s[at] = c;
          break;
        case 1:
          s.insert(at, 1, c);
          break;
        default:
          s.erase(at, 1 + rng() % 8);
          break;
      }
      if (s.empty()) s = "x";
    }
    parse_or_error(s);
  }
}

TEST(Yaml, QuotedReadsBackAsTheSameTextWhateverItHolds) {
  // Qualified: a std::string argument would find std::quoted by ADL.
  namespace yaml = nearfar::yaml;
  const std::string cases[] = {
      "",           "plain",       "a: b # c",          "true",       "1e3",
      "say \"hi\"", "back\\slash", "two\nlines\tand\r", "- [x, {y}]", std::string("nul\0byte", 8)};
  for (const std::string& v : cases) {
    const std::string doc = "k: " + yaml::quoted(v) + "\n";
    const Node n = nearfar::yaml::parse(doc, "t.yaml");
    ASSERT_NE(n.find("k"), nullptr) << doc;
    EXPECT_EQ(n.find("k")->as_string(), v) << doc;
  }
  EXPECT_EQ(yaml::quoted("a\"b"), "\"a\\\"b\"");
}

}  // namespace
