// The shell's parameter store: values checked by the config reader itself, the overlay file
// written atomically, read back by the same reader the firmware uses at start-up, and earlier
// overlay keys kept across stores.
#include "firmware/shell/param_store.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "firmware/robot_config.hpp"
#include "nav/core/yaml.hpp"

using namespace nearfar;
using namespace nearfar::firmware;
using namespace nearfar::firmware::shell;

namespace {

namespace fs = std::filesystem;

// A fresh directory per test and process (CTest runs tests in parallel), removed afterwards.
struct TempDir {
  explicit TempDir(const std::string& name)
      : path((fs::temp_directory_path() /
              ("nearfar_params_" + name + "_" + std::to_string(::getpid())))
                 .string()) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
  std::string sub(const std::string& s) const { return path + "/" + s; }
  std::string path;
};

void write_file(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
}

// What the config reader itself says about `text` (a file's "NAME:LINE: " prefix cut off), so
// that the store's refusal can be compared with what a bad config file gets.
std::string reader_message(const std::string& text) {
  try {
    parse_robot_config(text, "reference");
  } catch (const yaml::Error& e) {
    const std::string what = e.what();
    const std::size_t colon = what.find(": ");
    return colon == std::string::npos ? what : what.substr(colon + 2);
  }
  return "(accepted)";
}

}  // namespace

TEST(ParamStore, SetsANumberWithinItsRange) {
  ParamStore p(RobotConfig{}, "");
  EXPECT_FALSE(p.unsaved());
  const std::string before = p.get("loop.budget_ms");
  const std::string wanted = before == "250" ? "260" : "250";
  const ParamResult r = p.set("loop.budget_ms", wanted);
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_EQ(p.get("loop.budget_ms"), wanted);
  EXPECT_EQ(p.config().loop.budget_ns, std::stoll(wanted) * 1'000'000);
  EXPECT_TRUE(p.unsaved());
  EXPECT_NE(r.message.find("loop.budget_ms"), std::string::npos) << r.message;
}

TEST(ParamStore, RefusesAnOutOfRangeValueWithTheConfigReadersMessage) {
  ParamStore p(RobotConfig{}, "");
  const std::string before = p.get("loop.budget_ms");
  const ParamResult r = p.set("loop.budget_ms", "1");
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("budget_ms"), std::string::npos) << r.message;
  // The same words as a config file with that value gets (only the file name differs).
  const std::string expected = reader_message("loop:\n  budget_ms: 1\n");
  ASSERT_NE(expected, "(accepted)");
  EXPECT_NE(r.message.find(expected), std::string::npos)
      << "store: " << r.message << "\nreader: " << expected;
  EXPECT_EQ(p.get("loop.budget_ms"), before);
  EXPECT_FALSE(p.unsaved());

  const ParamResult fps = p.set("devices.camera.fps", "10.5");
  EXPECT_FALSE(fps.ok);
  EXPECT_NE(fps.message.find("fps"), std::string::npos) << fps.message;
}

TEST(ParamStore, RefusesANonNumber) {
  ParamStore p(RobotConfig{}, "");
  const std::string before = p.get("nav.plan.max_speed_mps");
  for (const char* bad : {"fast", "1.0m", "", "inf", "0x1"}) {
    const ParamResult r = p.set("nav.plan.max_speed_mps", bad);
    EXPECT_FALSE(r.ok) << "'" << bad << "' was accepted";
    EXPECT_NE(r.message.find("nav.plan.max_speed_mps"), std::string::npos) << r.message;
  }
  EXPECT_EQ(p.get("nav.plan.max_speed_mps"), before);
  EXPECT_FALSE(p.unsaved());
}

TEST(ParamStore, RefusesAnUnknownName) {
  ParamStore p(RobotConfig{}, "");
  EXPECT_EQ(p.find("loop.no_such_key"), nullptr);
  EXPECT_EQ(p.get("loop.no_such_key"), "");
  // A real config key the store does not offer is unknown to it too.
  for (const char* name : {"loop.no_such_key", "loop.poll_ms", "budget_ms", ""}) {
    const ParamResult r = p.set(name, "10");
    EXPECT_FALSE(r.ok) << name;
    EXPECT_NE(r.message.find("unknown parameter '" + std::string(name) + "'"), std::string::npos)
        << r.message;
  }
  EXPECT_FALSE(p.unsaved());
  ASSERT_FALSE(p.params().empty());
  for (const ParamInfo& i : p.params()) EXPECT_NE(p.find(i.name), nullptr) << i.name;
}

TEST(ParamStore, ATextWithSpacesAndQuotesRoundTrips) {
  TempDir tmp("text");
  const std::string path = tmp.sub("params.yaml");
  const std::string value = R"(/srv/my "left" cam's calib \ v2 #1.yaml)";
  {
    ParamStore p(RobotConfig{}, path);
    const ParamResult r = p.set("devices.camera.calibration", value);
    ASSERT_TRUE(r.ok) << r.message;
    EXPECT_EQ(p.get("devices.camera.calibration"), value);
    ASSERT_TRUE(p.save().ok);
  }
  const RobotConfig back = apply_robot_config_file(RobotConfig{}, path);
  EXPECT_EQ(back.devices.camera.calibration, value);
  // Read into a second store and written again: still the same text.
  {
    ParamStore again(back, path);
    EXPECT_EQ(again.get("devices.camera.calibration"), value);
    ASSERT_TRUE(again.set("devices.laser.path", "/dev/ttyACM 1").ok);
    ASSERT_TRUE(again.save().ok);
  }
  const RobotConfig twice = apply_robot_config_file(RobotConfig{}, path);
  EXPECT_EQ(twice.devices.camera.calibration, value);
  EXPECT_EQ(twice.devices.laser.path, "/dev/ttyACM 1");
}

TEST(ParamStore, SaveWritesTheOverlayAtomicallyAndTheReaderReproducesIt) {
  TempDir tmp("save");
  const std::string path = tmp.sub("params.yaml");
  ParamStore p(RobotConfig{}, path);
  const std::vector<std::pair<std::string, std::string>> sets = {
      {"loop.budget_ms", "240"},
      {"loop.pose_max_age_ms", "420"},
      {"nav.plan.max_speed_mps", "0.8"},
      {"nav.fastod.range_m", "7.5"},
      {"nav.fastod_width", "200"},
      {"nav.near.vfh.max_speed_mps", "0.6"},
      {"devices.camera.fps", "10"},
      {"shell.max_jog_s", "3"},
      {"nav.farod.learning_rate", "0.0002"},
      {"nav.farod.window_stride", "5"},
      {"nav.farod.trained_params", "/var/lib/nearfar/p 2.yaml"},
  };
  for (const auto& [name, value] : sets) {
    const ParamResult r = p.set(name, value);
    ASSERT_TRUE(r.ok) << name << ": " << r.message;
  }
  ASSERT_TRUE(p.unsaved());
  const ParamResult saved = p.save();
  ASSERT_TRUE(saved.ok) << saved.message;
  EXPECT_FALSE(p.unsaved());
  EXPECT_NE(saved.message.find(path), std::string::npos) << saved.message;

  EXPECT_TRUE(fs::exists(path));
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(tmp.path)) names.push_back(e.path().filename());
  EXPECT_EQ(names, std::vector<std::string>{"params.yaml"});

  const RobotConfig back = apply_robot_config_file(RobotConfig{}, path);
  const ParamStore reread(back, "");
  for (const auto& [name, value] : sets) EXPECT_EQ(reread.get(name), p.get(name)) << name;
  EXPECT_EQ(back.loop.budget_ns, p.config().loop.budget_ns);
  EXPECT_EQ(back.nav.fastod_width, p.config().nav.fastod_width);
  EXPECT_EQ(back.shell.max_jog_ns, p.config().shell.max_jog_ns);
  EXPECT_EQ(back.nav.farod.farod.pyramid.window_stride, 5);
  EXPECT_FLOAT_EQ(back.nav.farod.farod.classifier.learning_rate, 2e-4f);
  EXPECT_EQ(back.nav.farod.trained_params, "/var/lib/nearfar/p 2.yaml");
  // Keys not set keep the base config's values.
  EXPECT_EQ(back.loop.camera_max_age_ns, RobotConfig{}.loop.camera_max_age_ns);
}

TEST(ParamStore, ASecondStoreOnTheOverlayKeepsTheEarlierKeys) {
  TempDir tmp("keep");
  const std::string path = tmp.sub("params.yaml");
  {
    ParamStore first(RobotConfig{}, path);
    ASSERT_TRUE(first.set("loop.budget_ms", "240").ok);
    ASSERT_TRUE(first.save().ok);
  }
  // An admin's key the store does not offer, added by hand: it must survive a save too.
  {
    std::ifstream in(path);
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::size_t loop = text.find("loop:\n");
    ASSERT_NE(loop, std::string::npos) << text;
    text.insert(loop + 6, "  poll_ms: 7\n");
    write_file(path, text);
  }
  const RobotConfig started = apply_robot_config_file(RobotConfig{}, path);
  ASSERT_EQ(started.loop.budget_ns, 240'000'000);
  ASSERT_EQ(started.loop.poll_ns, 7'000'000);

  ParamStore second(started, path);
  EXPECT_EQ(second.get("loop.budget_ms"), "240");
  ASSERT_TRUE(second.set("nav.plan.max_speed_mps", "0.7").ok);
  ASSERT_TRUE(second.save().ok);

  const RobotConfig back = apply_robot_config_file(RobotConfig{}, path);
  EXPECT_EQ(back.loop.budget_ns, 240'000'000);
  EXPECT_DOUBLE_EQ(back.nav.steering.max_speed_mps, 0.7);
  EXPECT_EQ(back.loop.poll_ns, 7'000'000);
}

TEST(ParamStore, SaveWithoutAnOverlayPathIsRefused) {
  ParamStore p(RobotConfig{}, "");
  ASSERT_TRUE(p.set("loop.budget_ms", "250").ok);
  const ParamResult r = p.save();
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("--params"), std::string::npos) << r.message;
  EXPECT_TRUE(p.unsaved()) << "nothing was persisted";
}

TEST(ParamStore, ACorruptedOverlayThrowsNamingTheFile) {
  TempDir tmp("corrupt");
  const std::string path = tmp.sub("params.yaml");
  for (const std::string& text : {
           std::string("loop:\n  budget_ms: [250\n"),                   // not YAML
           std::string("loop:\n\tbudget_ms: 250\n"),                    // a tab
           std::string("loop:\n  budget_ms: 1\n"),                      // out of range
           std::string("loop:\n  budget_ms: 250\n  budget_ms: 260\n"),  // a duplicate
           std::string("no_such_section:\n  x: 1\n"),
       }) {
    write_file(path, text);
    try {
      apply_robot_config_file(RobotConfig{}, path);
      ADD_FAILURE() << "accepted:\n" << text;
    } catch (const yaml::Error& e) {
      EXPECT_EQ(e.file(), path) << e.what();
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
  }
  // The store reads the same file the same way.
  write_file(path, "loop:\n  budget_ms: [250\n");
  EXPECT_THROW(ParamStore(RobotConfig{}, path), yaml::Error);
}
