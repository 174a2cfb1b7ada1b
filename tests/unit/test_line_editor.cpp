// The shell's line editor: lines, editing keys, history, completion, and that nothing a wire can
// deliver makes it crash, grow, or draw with anything but the few sequences every terminal has.
// What the user sees is checked on a tiny terminal model that knows only those sequences.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstddef>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "firmware/shell/line_editor.hpp"

using namespace nearfar::firmware::shell;
using namespace std::literals;

namespace {

// A terminal that understands exactly what the editor may send: printable text, CR, LF, BEL,
// ESC [ K, ESC [ n D, ESC [ n C. Anything else is recorded as a violation.
struct Terminal {
  std::vector<std::string> rows{""};
  std::size_t col = 0;
  int bells = 0;
  std::vector<std::string> violations;

  void write(const std::string& s) {
    for (std::size_t i = 0; i < s.size(); ++i) {
      const unsigned char c = static_cast<unsigned char>(s[i]);
      std::string& row = rows.back();
      if (c == '\r') {
        col = 0;
      } else if (c == '\n') {
        rows.emplace_back();
        col = 0;
      } else if (c == 0x07) {
        ++bells;
      } else if (c == 0x1b) {
        std::size_t j = i + 1;
        if (j >= s.size() || s[j] != '[') {
          violations.push_back("ESC not followed by [");
          continue;
        }
        std::size_t n = 0;
        bool digits = false;
        for (++j; j < s.size() && s[j] >= '0' && s[j] <= '9'; ++j) {
          n = n * 10 + static_cast<std::size_t>(s[j] - '0');
          digits = true;
        }
        if (j >= s.size()) {
          violations.push_back("cut-off escape");
          return;
        }
        if (s[j] == 'K' && !digits) {
          row.resize(std::min(row.size(), col));
        } else if (s[j] == 'D' && digits && n > 0) {
          col = n > col ? 0 : col - n;
        } else if (s[j] == 'C' && digits && n > 0) {
          col += n;
        } else {
          violations.push_back("sequence ESC [" + s.substr(i + 2, j - i - 1));
        }
        i = j;
      } else if (c >= 0x20 && c <= 0x7e) {
        if (row.size() < col) row.resize(col, ' ');
        if (col < row.size()) {
          row[col] = static_cast<char>(c);
        } else {
          row += static_cast<char>(c);
        }
        ++col;
      } else {
        violations.push_back("byte " + std::to_string(c));
      }
    }
  }
  const std::string& line() const { return rows.back(); }
};

struct Session {
  LineEditor ed;
  Terminal term;
  std::vector<LineResult> results;
  std::string last_out;

  explicit Session(const LineEditorParams& p = {}) : ed(p) {
    ed.set_prompt("> ");
    term.write(ed.prompt_text());
  }
  void type(std::string_view bytes) {
    last_out.clear();
    ed.feed(bytes, last_out, results);
    term.write(last_out);
  }
  std::vector<std::string> lines() const {
    std::vector<std::string> v;
    for (const LineResult& r : results)
      if (r.event == LineEvent::line) v.push_back(r.text);
    return v;
  }
};

using Lines = std::vector<std::string>;

}  // namespace

TEST(LineEditor, TypingAndCrGivesTheLine) {
  Session s;
  s.type("hello");
  EXPECT_TRUE(s.results.empty());
  EXPECT_EQ(s.term.line(), "> hello");
  s.type("\r");
  ASSERT_EQ(s.results.size(), 1u);
  EXPECT_EQ(s.results[0].event, LineEvent::line);
  EXPECT_EQ(s.results[0].text, "hello");
  ASSERT_EQ(s.term.rows.size(), 2u);
  EXPECT_EQ(s.term.rows[0], "> hello");
  EXPECT_EQ(s.term.line(), "> ");
  EXPECT_TRUE(s.term.violations.empty());
}

TEST(LineEditor, CrLfLfCrAreOneLineEndAndLfAloneIsOne) {
  Session s;
  s.type("a\r\nb\r\nc\n\nd\n\re\r\r");
  EXPECT_EQ(s.lines(), (Lines{"a", "b", "c", "", "d", "e", ""}));
  // The pair still counts as one when the two bytes come in separate reads.
  Session t;
  t.type("x\r");
  t.type("\ny\n");
  t.type("\r");
  t.type("z\r");
  EXPECT_EQ(t.lines(), (Lines{"x", "y", "z"}));
}

TEST(LineEditor, BackspaceAndDeleteRemoveLeftOfCursor) {
  Session s;
  s.type("helo\x08\x7f");
  EXPECT_EQ(s.term.line(), "> he");
  s.type("llo");
  s.type("\x01\x7f\x08");  // at the start: nothing to delete
  s.type("\r");
  EXPECT_EQ(s.lines(), (Lines{"hello"}));
  // In the middle: the tail moves left on the screen.
  Session m;
  m.type("abXcd\x02\x02\x7f");
  EXPECT_EQ(m.term.line(), "> abcd");
  EXPECT_EQ(m.term.col, 4u);  // on the 'c'
  m.type("\r");
  EXPECT_EQ(m.lines(), (Lines{"abcd"}));
}

TEST(LineEditor, KillKeys) {
  Session s;
  s.type("foo bar  baz\x17");  // ^W
  EXPECT_EQ(s.term.line(), "> foo bar  ");
  s.type("\x17x\r");
  EXPECT_EQ(s.term.rows[0], "> foo x");
  s.type("abcdef\x02\x02\x02\x15\r");  // ^U: delete before the cursor
  s.type("abcdef\x01\x06\x06\x0b\r");  // ^K: delete from the cursor
  EXPECT_EQ(s.lines(), (Lines{"foo x", "def", "ab"}));
  EXPECT_EQ(s.term.rows[1], "> def");
  EXPECT_EQ(s.term.rows[2], "> ab");
}

TEST(LineEditor, CursorLeftThenInsertInTheMiddle) {
  Session s;
  s.type("helo\x1b[D");
  s.type("l");
  EXPECT_EQ(s.term.line(), "> hello");
  EXPECT_EQ(s.term.col, 6u);          // still before the 'o'
  s.type("\x1bOD\x02!\x1b[C\x06\r");  // application mode left, ^B, insert, right, ^F
  EXPECT_EQ(s.lines(), (Lines{"he!llo"}));
  EXPECT_EQ(s.term.rows[0], "> he!llo");
}

TEST(LineEditor, HomeEndAndDeleteKeys) {
  Session s;
  s.type("bc\x1b[Ha\x1b[Fd\r");
  s.type("bc\x1b[1~a\x1b[4~d\r");
  s.type("bc\x1bOHa\x1bOFd\r");
  s.type(
      "bc\x01"
      "a\x05"
      "d\r");
  s.type("abc\x1b[H\x1b[3~\x1b[3~\r");
  EXPECT_EQ(s.lines(), (Lines{"abcd", "abcd", "abcd", "abcd", "c"}));
  EXPECT_EQ(s.term.rows[4], "> c");
}

TEST(LineEditor, HistoryRecallRestoresTheUnfinishedLine) {
  Session s;
  s.type("one\rtwo\r");
  s.type("thr");
  s.type("\x1b[A");
  EXPECT_EQ(s.term.line(), "> two");
  s.type("\x1b[A\x1b[A");  // past the oldest: stays
  EXPECT_EQ(s.term.line(), "> one");
  s.type("\x1bOB");
  EXPECT_EQ(s.term.line(), "> two");
  s.type("\x1b[B");
  EXPECT_EQ(s.term.line(), "> thr");
  EXPECT_EQ(s.term.col, 5u);
  s.type("ee\r\x1b[A\x1b[A!\r");  // a recalled line is edited and sent
  EXPECT_EQ(s.lines(), (Lines{"one", "two", "three", "two!"}));
  EXPECT_TRUE(s.term.violations.empty());
}

TEST(LineEditor, HistoryIsBoundedAndCollapsesConsecutiveDuplicates) {
  LineEditorParams p;
  p.history = 3;
  Session s(p);
  s.type("a\ra\rb\r\r   \rb\ra\r");
  EXPECT_EQ(std::vector<std::string>(s.ed.history().begin(), s.ed.history().end()),
            (Lines{"a", "b", "a"}));  // blank lines are not kept
  s.type("c\rc\rd\r");
  EXPECT_EQ(std::vector<std::string>(s.ed.history().begin(), s.ed.history().end()),
            (Lines{"a", "c", "d"}));
  LineEditorParams none;
  none.history = 0;
  Session z(none);
  z.type("x\r\x1b[A\r");
  EXPECT_TRUE(z.ed.history().empty());
  EXPECT_EQ(z.lines(), (Lines{"x", ""}));
}

TEST(LineEditor, SecretLineEchoesStarsAndStaysOutOfHistory) {
  Session s;
  s.type("ls\r");
  s.ed.set_secret(true);
  s.type("pw\x1b[A");  // no recall into a password
  s.type("1\r");
  EXPECT_EQ(s.term.rows[1], "> ***");
  EXPECT_EQ(s.lines(), (Lines{"ls", "pw1"}));
  EXPECT_EQ(s.ed.history().size(), 1u);
  EXPECT_FALSE(s.ed.secret());
  s.type("vis\r");  // the next line is not secret any more
  EXPECT_EQ(s.term.rows[2], "> vis");
  // A cancelled password prompt ends secret mode too.
  s.ed.set_secret(true);
  s.type(
      "abc\x03"
      "def");
  EXPECT_EQ(s.term.line(), "> def");
}

TEST(LineEditor, TabCompletesAUniqueCommand) {
  Session s;
  s.ed.set_completions({"status", "stop", "set", "help"});
  s.type("he\t");
  EXPECT_EQ(s.term.line(), "> help ");
  s.type("\rsta\tx\r");
  s.type("xy\x01\t\r");  // cursor not at the end of a command word: nothing
  EXPECT_EQ(s.lines(), (Lines{"help ", "status x", "xy"}));
  s.type("stop now\x02\x02\x02\t\r");  // second word: not completed
  EXPECT_EQ(s.lines().back(), "stop now");
}

TEST(LineEditor, TabListsAmbiguousCandidatesThenRedraws) {
  Session s;
  s.ed.set_completions({"stop", "status", "set", "help", "stop"});
  s.type("s\t");
  const std::size_t n = s.term.rows.size();
  ASSERT_GE(n, 2u);
  EXPECT_EQ(s.term.rows[n - 2], "set  status  stop");
  EXPECT_EQ(s.term.line(), "> s");
  s.type("t\t");
  EXPECT_EQ(s.term.rows[s.term.rows.size() - 2], "status  stop");
  s.type("a\t\r");
  EXPECT_EQ(s.lines(), (Lines{"status "}));
  // Candidates are completed as far as they agree.
  s.ed.set_completions({"log_start", "log_stop"});
  s.type("l\t");
  EXPECT_EQ(s.term.line(), "> log_st");
  EXPECT_THROW(s.ed.set_completions({"two words"}), std::invalid_argument);
  EXPECT_THROW(s.ed.set_completions({""}), std::invalid_argument);
}

TEST(LineEditor, CtrlCDiscardsTheLine) {
  Session s;
  s.type("abc\x03");
  ASSERT_EQ(s.results.size(), 1u);
  EXPECT_EQ(s.results[0].event, LineEvent::interrupt);
  EXPECT_EQ(s.term.rows[0], "> abc^C");
  EXPECT_EQ(s.term.line(), "> ");
  s.type("x\r");
  EXPECT_EQ(s.lines(), (Lines{"x"}));
  EXPECT_TRUE(s.ed.history().size() == 1u && s.ed.history().back() == "x");
}

TEST(LineEditor, CtrlDEndsInputOnlyOnAnEmptyLine) {
  Session s;
  s.type("ab\x01\x04");
  EXPECT_TRUE(s.results.empty());
  EXPECT_EQ(s.term.line(), "> b");
  s.type("\r\x04");
  ASSERT_EQ(s.results.size(), 2u);
  EXPECT_EQ(s.results[0].text, "b");
  EXPECT_EQ(s.results[1].event, LineEvent::end_of_input);
}

TEST(LineEditor, TenKilobyteLineIsRejectedAndTheNextLineWorks) {
  Session s;
  const std::size_t max = s.ed.params().max_line;
  s.type(std::string(max, 'a'));
  s.type(std::string(10'000 - max, 'b'));
  EXPECT_EQ(s.term.bells, 1);  // one bell, not one per dropped byte
  EXPECT_LE(s.last_out.size(), 1u);
  EXPECT_EQ(s.term.line(), "> " + std::string(max, 'a'));
  s.type("\r");
  ASSERT_EQ(s.results.size(), 1u);
  EXPECT_EQ(s.results[0].event, LineEvent::rejected);
  EXPECT_EQ(s.results[0].why, "line longer than " + std::to_string(max) + " bytes");
  EXPECT_TRUE(s.ed.history().empty());
  s.type("ok\r");
  EXPECT_EQ(s.lines(), (Lines{"ok"}));
  // Exactly max_line bytes is still a line.
  s.type(std::string(max, 'c') + "\r");
  EXPECT_EQ(s.lines().back(), std::string(max, 'c'));
}

TEST(LineEditor, NonTextByteRejectsTheLineNamingTheFirst) {
  Session s;
  s.type("x\x10y\xffz");
  EXPECT_EQ(s.term.line(), "> xyz");  // neither byte echoed
  s.type("\r");
  ASSERT_EQ(s.results.size(), 1u);
  EXPECT_EQ(s.results[0].event, LineEvent::rejected);
  EXPECT_EQ(s.results[0].why, "line contains a non-text byte 0x10 at column 2");
  s.type("ab\xc3\xa9\r");
  EXPECT_EQ(s.results.back().why, "line contains a non-text byte 0xC3 at column 3");
  s.type("\x00\x03ok\r"sv);  // ^C clears the mark
  EXPECT_EQ(s.lines(), (Lines{"ok"}));
  EXPECT_EQ(s.ed.history().size(), 1u);
}

TEST(LineEditor, EscapeSequencesSplitAcrossFeeds) {
  Session s;
  s.type("prev\r");
  s.type("abc");
  s.type("\x1b");
  s.type("[");
  s.type("D");
  s.type("X\r");
  s.type("\x1b");
  s.type("O");
  s.type("A");
  s.type("\x1b[");
  s.type("3");
  s.type("~");  // at the end: nothing under the cursor
  s.type("\r");
  EXPECT_EQ(s.lines(), (Lines{"prev", "abXc", "abXc"}));
}

TEST(LineEditor, UnknownAndOverlongEscapesAreSwallowed) {
  Session s;
  s.type("ab\x1b[Zc\x1b[99~d\x1bOQe\x1b[1;5Cf\x1bxg\r");
  s.type("x\x1b[123456789Ay\r");  // too long: not "up"
  s.type("ab\x1b\r");             // ESC then Enter: the Enter still counts
  s.type("q\x1b[12\x1b[Dr\r");    // a new ESC abandons the old sequence
  EXPECT_EQ(s.lines(), (Lines{"abcdefg", "xy", "ab", "rq"}));
  EXPECT_TRUE(s.term.violations.empty());
}

TEST(LineEditor, RandomBinaryGarbageStaysBoundedAndSafe) {
  LineEditorParams p;
  p.max_line = 64;
  p.history = 8;
  Session s(p);
  s.ed.set_completions({"alpha", "beta", "gamma", "get", "go"});
  std::mt19937 rng(12345);
  std::uniform_int_distribution<int> byte(0, 255), chunk(1, 64), one_in(0, 199);
  // Half the blocks are uniform bytes; the other half look like typing (printable, with the
  // editing keys and escape sequences mixed in), so that valid lines, the history and the
  // redraws get exercised by the same bytes too.
  const std::string keys = "\x01\x02\x03\x04\x05\x06\x08\x09\x0b\x0c\x15\x17\x7f\x1b[O~3AB";
  std::uniform_int_distribution<std::size_t> key(0, keys.size() - 1);
  std::uniform_int_distribution<int> text(0x20, 0x7e);
  const std::size_t list = 5 * 7;  // the longest completion list, with separators
  const std::size_t per_byte = 2 * (p.max_line + 2 + 16) + list;
  std::size_t fed = 0, lines = 0, texts = 0, rejected = 0, recalled = 0;
  while (fed < (1u << 20)) {
    const bool typing = (fed / 4096) % 2 == 1;
    std::string in(static_cast<std::size_t>(chunk(rng)), '\0');
    for (char& c : in) {
      const int r = one_in(rng);
      if (r == 0) {
        c = '\r';
      } else if (typing) {
        c = r < 40 ? keys[key(rng)] : static_cast<char>(text(rng));
      } else {
        c = static_cast<char>(byte(rng));
      }
    }
    fed += in.size();
    const std::size_t before = s.results.size();
    std::string out;
    s.ed.feed(in, out, s.results);
    ASSERT_LE(out.size(), in.size() * per_byte);
    s.term.write(out);
    // What the terminal shows is what the editor holds.
    Terminal fresh;
    fresh.write(s.ed.prompt_text());
    ASSERT_EQ(s.term.line(), fresh.line());
    ASSERT_EQ(s.term.col, fresh.col);
    for (std::size_t i = before; i < s.results.size(); ++i) {
      const LineResult& r = s.results[i];
      if (r.event == LineEvent::line) {
        ++lines;
        if (!r.text.empty()) ++texts;
        ASSERT_LE(r.text.size(), p.max_line);
        for (const char c : r.text) ASSERT_TRUE(c >= 0x20 && c <= 0x7e) << int(c);
        if (std::find(s.ed.history().begin(), s.ed.history().end(), r.text) != s.ed.history().end())
          ++recalled;
      } else if (r.event == LineEvent::rejected) {
        ++rejected;
        ASSERT_EQ(r.why.rfind("line ", 0), 0u) << r.why;
      }
    }
    ASSERT_LE(s.ed.history().size(), p.history);
    for (const std::string& h : s.ed.history()) ASSERT_LE(h.size(), p.max_line);
    s.results.clear();
    if (s.term.rows.size() > 64) s.term.rows.erase(s.term.rows.begin(), s.term.rows.end() - 1);
  }
  EXPECT_GT(texts, 100u);
  EXPECT_GT(recalled, 0u);
  EXPECT_GT(rejected, 100u);
  EXPECT_TRUE(s.term.violations.empty()) << s.term.violations.front();
  // Still a working editor afterwards.
  s.type("\x03ok\r");
  EXPECT_EQ(s.lines(), (Lines{"ok"}));
}

TEST(LineEditor, FeedUntilEventStopsAfterEachLine) {
  LineEditor ed;
  std::string out;
  std::vector<LineResult> res;
  const std::string_view paste = "a\r\nb\r";
  const std::size_t used = ed.feed_until_event(paste, out, res);
  ASSERT_EQ(res.size(), 1u);
  EXPECT_EQ(res[0].text, "a");
  EXPECT_EQ(used, 2u);
  ed.feed(paste.substr(used), out, res);
  ASSERT_EQ(res.size(), 2u);  // the LF was the rest of the first line end
  EXPECT_EQ(res[1].text, "b");
}

TEST(LineEditor, PrintAboveKeepsTheLineBeingTyped) {
  Session s;
  s.type("ab\x02");
  std::string out;
  s.ed.print_above("hello\nworld", out);
  s.term.write(out);
  ASSERT_EQ(s.term.rows.size(), 3u);
  EXPECT_EQ(s.term.rows[0], "hello");
  EXPECT_EQ(s.term.rows[1], "world");
  EXPECT_EQ(s.term.rows[2], "> ab");
  EXPECT_EQ(s.term.col, 3u);
  s.type("X\r");
  EXPECT_EQ(s.lines(), (Lines{"aXb"}));
}

TEST(LineEditor, ParametersAreValidated) {
  EXPECT_THROW((LineEditor{LineEditorParams{15, 32}}), std::invalid_argument);
  EXPECT_THROW((LineEditor{LineEditorParams{4097, 32}}), std::invalid_argument);
  EXPECT_THROW((LineEditor{LineEditorParams{256, 1001}}), std::invalid_argument);
  EXPECT_NO_THROW((LineEditor{LineEditorParams{16, 1000}}));
  EXPECT_NO_THROW((LineEditor{LineEditorParams{4096, 0}}));
}
