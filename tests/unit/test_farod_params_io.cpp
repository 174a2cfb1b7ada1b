// FAR-OD classifier parameter files (nav/farod/farod_params_io.hpp): the --save-params file
// round trip, the trainer's farod_defaults.yaml in the exact layout tools/farod_train/export.py
// writes, and the refusal of each kind of bad file with a message naming it.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include "nav/farod/farod_params_io.hpp"

using namespace nearfar;

namespace {

std::string temp_path(const std::string& name) {
  return ::testing::TempDir() + "nearfar_farod_params_" + name;
}

void write_text(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

FarOdWeights random_weights(unsigned seed) {
  std::mt19937 rng(seed);
  // Wide exponents too: %.9g must carry tiny and large floats exactly.
  std::uniform_real_distribution<float> mant(-1.f, 1.f);
  std::uniform_int_distribution<int> ex(-30, 10);
  FarOdWeights w;
  for (int c = 0; c < kFarOdClasses; ++c)
    for (int k = 0; k <= kFarOdFeatures; ++k) w(c, k) = std::ldexp(mant(rng), ex(rng));
  return w;
}

std::string row_text(const FarOdWeights& w, int c, int n) {
  std::string s = "[";
  char buf[32];
  for (int k = 0; k < n; ++k) {
    std::snprintf(buf, sizeof buf, "%s%.9g", k ? ", " : "", static_cast<double>(w(c, k % 241)));
    s += buf;
  }
  return s + "]";
}

// farod_defaults.yaml as tools/farod_train/export.py write_defaults lays it out.
std::string trainer_defaults(const FarOdWeights& w) {
  return "# FAR-OD online classifier defaults, written by tools/farod_train (README.md there).\n"
         "# Class c's logit is weights.c[0:240] . features + weights.c[240]; p = "
         "softmax(logits).\n"
         "# Valid only with the model.onnx whose sha256 is model_sha256.\n"
         "format: nearfar-farod-defaults-1\n"
         "model_sha256: 55c64f4a83d1df341eba01c01ff45e1cfa05c8981b880bb18d0c2634f64f6a8d\n"
         "features: 240\n"
         "classes: [ground, obstacle, blocked]\n"
         "weights:\n"
         "  ground: " +
         row_text(w, 0, 241) + "\n  obstacle: " + row_text(w, 1, 241) +
         "\n  blocked: " + row_text(w, 2, 241) +
         "\nprovenance:  # informational\n"
         "  date: 2026-12-13T00:01:02+00:00\n"
         "  best_epoch: 2\n"
         "  val_error: 0.000000\n"
         "  train_windows: 8000\n";
}

// The message of the std::runtime_error f throws ("" if it throws none or another type).
template <class F>
std::string refusal(F&& f) {
  try {
    f();
  } catch (const std::runtime_error& e) {
    return e.what();
  } catch (...) {
    return "(another exception type)";
  }
  return "";
}

}  // namespace

TEST(FarodParamsIo, WrittenParametersReadBackBitExactWithTheirProvenance) {
  FarOdParamsFile f;
  f.weights = random_weights(1);
  f.model_sha256 = "abc123";
  f.provenance = {{"produced_by", "nearfard --mode far --save-params a.yaml # not a comment"},
                  {"frames", "412"},
                  {"quote", "say \"hi\": \\ back"}};
  const std::string path = temp_path("roundtrip.yaml");
  write_farod_params(path, f);
  const FarOdParamsFile g = read_farod_params(path);
  for (int c = 0; c < kFarOdClasses; ++c)
    for (int k = 0; k <= kFarOdFeatures; ++k)
      ASSERT_EQ(g.weights(c, k), f.weights(c, k)) << c << "," << k;
  EXPECT_EQ(g.model_sha256, "abc123");
  EXPECT_EQ(g.provenance, f.provenance);
  EXPECT_EQ(g.provenance_of("frames"), "412");
  EXPECT_EQ(g.provenance_of("absent"), "");
  // The temporary file is gone: the rename happened.
  EXPECT_FALSE(std::ifstream(path + ".tmp").good());
  std::remove(path.c_str());
}

TEST(FarodParamsIo, TheTrainersDefaultsFileIsReadInItsOwnLayout) {
  const FarOdWeights w = random_weights(2);
  const std::string path = temp_path("defaults.yaml");
  write_text(path, trainer_defaults(w));
  const FarOdParamsFile d = read_farod_defaults(path);
  EXPECT_TRUE(d.weights == w);
  EXPECT_EQ(d.model_sha256.size(), 64u);
  EXPECT_EQ(d.provenance_of("best_epoch"), "2");
  EXPECT_EQ(d.provenance_of("date"), "2026-12-13T00:01:02+00:00");
  // A defaults file is not a parameters file, nor the other way round.
  EXPECT_NE(refusal([&] { read_farod_params(path); }).find("nearfar-farod-params-1"),
            std::string::npos);
  FarOdParamsFile p;
  const std::string ppath = temp_path("not_defaults.yaml");
  write_farod_params(ppath, p);
  EXPECT_NE(refusal([&] { read_farod_defaults(ppath); }).find("nearfar-farod-defaults-1"),
            std::string::npos);
  std::remove(path.c_str());
  std::remove(ppath.c_str());
}

struct BadCase {
  const char* what;
  std::string text;
  const char* expect;  // part of the message
};

TEST(FarodParamsIo, EachKindOfBadFileIsRefusedNamingTheFileAndTheProblem) {
  FarOdParamsFile good;
  good.weights = random_weights(3);
  const std::string ok = format_farod_params(good);
  ASSERT_NO_THROW(parse_farod_params(ok, "ok.yaml"));
  auto replace = [&](const std::string& from, const std::string& to) {
    std::string s = ok;
    const auto at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return at == std::string::npos ? s : s.replace(at, from.size(), to);
  };
  const auto row_start = ok.find("  blocked: [");
  const std::string blocked_line = ok.substr(row_start, ok.find('\n', row_start) + 1 - row_start);
  const FarOdWeights& w = good.weights;
  const BadCase cases[] = {
      {"wrong format tag", replace("nearfar-farod-params-1", "nearfar-farod-params-2"),
       "nearfar-farod-params-2"},
      {"no format tag", replace("format: nearfar-farod-params-1\n", ""), "no format tag"},
      {"a row missing", replace(blocked_line, ""), "weights.blocked is missing"},
      {"a fourth row", replace(blocked_line, blocked_line + "  extra: [1]\n"), "extra"},
      {"a short row", replace(blocked_line, "  blocked: " + row_text(w, 2, 240) + "\n"),
       "has 240 values"},
      {"a long row", replace(blocked_line, "  blocked: " + row_text(w, 2, 242) + "\n"),
       "has 242 values"},
      {"a NaN", replace(blocked_line, "  blocked: [.nan, " + row_text(w, 2, 240).substr(1) + "\n"),
       "weights.blocked[0] is not finite"},
      {"an infinity",
       replace(blocked_line, "  blocked: [1, -.inf, " + row_text(w, 2, 239).substr(1) + "\n"),
       "weights.blocked[1] is not finite"},
      {"a float overflow",
       replace(blocked_line, "  blocked: [1, 2, 1e39, " + row_text(w, 2, 238).substr(1) + "\n"),
       "weights.blocked[2] is not finite"},
      {"a word among the numbers",
       replace(blocked_line, "  blocked: [1, x, " + row_text(w, 2, 239).substr(1) + "\n"),
       "expected a number"},
      {"other features", replace("features: 240", "features: 128"), "features is 128"},
      {"other classes", replace("[ground, obstacle, blocked]", "[obstacle, ground, blocked]"),
       "classes must be"},
      {"truncated mid-row", ok.substr(0, row_start + 40), "FAR-OD parameters"},
      {"truncated before the weights", ok.substr(0, ok.find("weights:")), "missing key 'weights'"},
      {"empty", "", "not a YAML mapping"},
      {"not YAML", "\x01\x02 binary: [", "FAR-OD parameters"},
  };
  for (const BadCase& c : cases) {
    const std::string path = temp_path("bad.yaml");
    write_text(path, c.text);
    const std::string msg = refusal([&] { read_farod_params(path); });
    EXPECT_NE(msg.find(path), std::string::npos) << c.what << ": " << msg;
    EXPECT_NE(msg.find(c.expect), std::string::npos) << c.what << ": " << msg;
    std::remove(path.c_str());
  }
  const std::string missing = temp_path("does_not_exist.yaml");
  const std::string msg = refusal([&] { read_farod_params(missing); });
  EXPECT_NE(msg.find(missing), std::string::npos) << msg;
  EXPECT_NE(msg.find("cannot open"), std::string::npos) << msg;
}

TEST(FarodParamsIo, WritingRefusesWhatReadingWouldRefuseAndUnwritablePaths) {
  FarOdParamsFile f;
  f.weights(1, 7) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(format_farod_params(f), std::invalid_argument);
  f.weights.setZero();
  f.provenance = {{"bad key", "x"}};
  EXPECT_THROW(format_farod_params(f), std::invalid_argument);
  f.provenance.clear();
  const std::string path = "/nonexistent_dir_nearfar/p.yaml";
  const std::string msg = refusal([&] { write_farod_params(path, f); });
  EXPECT_NE(msg.find(path), std::string::npos) << msg;
}
