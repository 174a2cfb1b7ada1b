// FAR-OD's feature extractor (nav/farod/feature_net.hpp) on the models of tests/data/farod, made
// by make_test_models.py there: the good one against torch's own outputs, each wrong one refused
// with a message that names the file and what is wrong, and batching that does not change a
// window's features.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "nav/farod/feature_net.hpp"
#include "nav/farod/sample_ring.hpp"

using namespace nearfar;

namespace {

const std::string kData = std::string(NEARFAR_SOURCE_DIR) + "/tests/data/farod/";
const std::string kGood = kData + "good.onnx";

std::vector<std::uint8_t> read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) ADD_FAILURE() << "cannot read " << path;
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

// good_reference.bin (README.md there): windows and torch's features for them.
struct Reference {
  std::vector<std::uint8_t> windows;  // n x 11 x 20 x 3
  std::vector<float> features;        // n x 240
  int n = 0;
  cv::Mat window(int i) {
    return cv::Mat(kFeatureNetRows, kFeatureNetCols, CV_8UC3,
                   windows.data() + static_cast<std::size_t>(i) * 660);
  }
};

Reference read_reference() {
  const std::vector<std::uint8_t> b = read_file(kData + "good_reference.bin");
  Reference r;
  std::uint32_t h[7] = {};
  if (b.size() < 36 || std::memcmp(b.data(), "FARODREF", 8) != 0) {
    ADD_FAILURE() << "good_reference.bin: no FARODREF header";
    return r;
  }
  std::memcpy(h, b.data() + 8, sizeof h);
  EXPECT_EQ(h[0], 1u);  // version
  EXPECT_TRUE(h[2] == 11 && h[3] == 20 && h[4] == 3 && h[5] == 240) << "window/feature sizes";
  r.n = static_cast<int>(h[1]);
  const std::size_t nw = r.n * 660u, nf = r.n * 240u, np = r.n * h[6];
  if (b.size() != 36 + nw + 4 * nf + 4 * np + r.n) {
    ADD_FAILURE() << "good_reference.bin: " << b.size() << " bytes, inconsistent header";
    r.n = 0;
    return r;
  }
  r.windows.assign(b.begin() + 36, b.begin() + 36 + static_cast<std::ptrdiff_t>(nw));
  r.features.resize(nf);
  std::memcpy(r.features.data(), b.data() + 36 + nw, 4 * nf);
  return r;
}

std::vector<cv::Mat> random_windows(int n, std::uint64_t seed) {
  cv::RNG rng(seed);
  std::vector<cv::Mat> w(static_cast<std::size_t>(n));
  for (cv::Mat& m : w) {
    m.create(kFeatureNetRows, kFeatureNetCols, CV_8UC3);
    rng.fill(m, cv::RNG::UNIFORM, 0, 256);
  }
  return w;
}

// The refusal message for a model, or "" if it is accepted.
std::string refusal(const std::vector<std::uint8_t>& bytes, const std::string& name) {
  try {
    FeatureNet net(bytes, name, 8);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

// The same for a model file that cannot be read at all (a runtime_error, not a refusal).
std::string read_failure(const std::string& path) {
  try {
    FeatureNet::from_file(path);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

void expect_rows_near(const cv::Mat& a, const cv::Mat& b, float tol) {
  ASSERT_EQ(a.rows, b.rows);
  ASSERT_EQ(a.cols, b.cols);
  for (int i = 0; i < a.rows; ++i)
    for (int j = 0; j < a.cols; ++j)
      ASSERT_NEAR(a.at<float>(i, j), b.at<float>(i, j), tol * (1.f + std::fabs(b.at<float>(i, j))))
          << "window " << i << " feature " << j;
}

TEST(FarodFeatureNet, GoodModelMatchesTorch) {
  Reference ref = read_reference();
  ASSERT_GE(ref.n, 8);
  std::vector<cv::Mat> windows;
  for (int i = 0; i < ref.n; ++i) windows.push_back(ref.window(i));
  // max batch 5: the reference windows go through in several forwards, the last one short.
  for (const char* file : {"good.onnx", "good_initializers_as_inputs.onnx"}) {
    for (int max_batch : {5, kFeatureNetDefaultMaxBatch}) {
      SCOPED_TRACE(std::string(file) + " max_batch " + std::to_string(max_batch));
      FeatureNet net = FeatureNet::from_file(kData + file, max_batch);
      std::vector<float> out(ref.features.size(), NAN);
      net.extract(windows, out);
      float worst = 0.f, scale = 0.f;
      for (std::size_t k = 0; k < out.size(); ++k) {
        worst = std::max(worst, std::fabs(out[k] - ref.features[k]));
        scale = std::max(scale, std::fabs(ref.features[k]));
      }
      EXPECT_LT(worst, 1e-4f) << "max |OpenCV - torch|";
      EXPECT_GT(scale, 0.5f) << "the reference features are not trivially small";
    }
  }
}

TEST(FarodFeatureNet, BytesConstructorAndDeclaredGraph) {
  const std::vector<std::uint8_t> bytes = read_file(kGood);
  FeatureNet a(bytes, "in-memory model", 16);
  FeatureNet b = FeatureNet::from_file(kGood, 16);
  EXPECT_EQ(a.name(), "in-memory model");
  EXPECT_EQ(b.name(), kGood);
  EXPECT_EQ(a.max_batch(), 16);
  ASSERT_EQ(a.graph().real_inputs().size(), 1u);
  EXPECT_EQ(a.graph().real_inputs()[0]->name, "bgr");
  EXPECT_NE(b.summary().find(kGood), std::string::npos) << b.summary();
  EXPECT_NE(b.summary().find("float[N,3,11,20]"), std::string::npos) << b.summary();
  const std::vector<cv::Mat> w = random_windows(9, 3);
  cv::Mat fa, fb;
  a.extract(w, fa);
  FeatureNet moved = std::move(b);
  moved.extract(w, fb);
  expect_rows_near(fa, fb, 0.f);
  static_assert(kFeatureNetOutputs == kFarOdFeatures);
}

TEST(FarodFeatureNet, EachWrongModelIsRefusedSayingWhy) {
  struct Case {
    const char* file;
    std::vector<const char*> says;
  };
  const std::vector<Case> cases = {
      {"wrong_input_22x40.onnx", {"input 'bgr' is float[N,3,22,40]", "rows 22, not 11"}},
      {"wrong_channels_1.onnx", {"input 'bgr'", "channels 1, not 3"}},
      {"wrong_output_128.onnx", {"output 'features' is float[N,128]", "features 128, not 240"}},
      {"two_outputs.onnx", {"2 outputs ('features', 'flat')", "exactly 1 input and 1 output"}},
      {"fully_conv_240x1x1.onnx", {"float[N,240,1,1]", "rank 4, not 2", "torch.flatten"}},
      {"baked_batch_view_size.onnx", {"a forward of 2 windows", "batch size"}},
      {"baked_batch_reshape_1.onnx", {"a forward of 2 windows", "batch size"}},
      // A [1, 3, 1, 1] Mul constant: OpenCV 4.6 binds its Scale layer to batch 1.
      {"baked_batch_affine_1x3x1x1.onnx", {"a forward of 2 windows", "[1, C, 1, 1] constant"}},
      {"wrong_dtype_double.onnx", {"element type double, not float"}},
      {"nonfinite_output.onnx", {"non-finite features"}},
  };
  for (const Case& c : cases) {
    const std::string path = kData + c.file;
    std::string msg;
    try {
      FeatureNet net = FeatureNet::from_file(path, 8);
    } catch (const std::invalid_argument& e) {
      msg = e.what();
    }
    ASSERT_FALSE(msg.empty()) << c.file << " was accepted";
    EXPECT_EQ(msg.rfind(path + ": FAR-OD feature model refused: ", 0), 0u) << msg;
    for (const char* s : c.says) EXPECT_NE(msg.find(s), std::string::npos) << msg;
  }
}

TEST(FarodFeatureNet, NotOnnxIsRefused) {
  const std::vector<std::uint8_t> good = read_file(kGood);
  std::mt19937 rng(7);
  std::vector<std::uint8_t> noise(5000);
  for (auto& b : noise) b = static_cast<std::uint8_t>(rng());
  const std::string text = "name: not a model\n";
  const std::vector<std::pair<std::vector<std::uint8_t>, const char*>> cases = {
      {noise, "not a readable ONNX model"},
      {{text.begin(), text.end()}, "not a readable ONNX model"},
      {{}, "no graph"},
      {{0x08, 0x07}, "no graph"},  // ir_version 7 and nothing else
      {{good.begin(), good.begin() + static_cast<std::ptrdiff_t>(good.size() / 2)}, "truncated"},
  };
  for (const auto& [bytes, says] : cases) {
    const std::string msg = refusal(bytes, "/models/bad.onnx");
    EXPECT_EQ(msg.rfind("/models/bad.onnx: FAR-OD feature model refused: ", 0), 0u) << msg;
    EXPECT_NE(msg.find(says), std::string::npos) << msg;
  }
  // A truncated file read from disk: the same refusal, naming the path.
  const std::string path = testing::TempDir() + "feature_net_truncated.onnx";
  {
    std::ofstream f(path, std::ios::binary);
    f.write(reinterpret_cast<const char*>(good.data()), static_cast<std::streamsize>(1000));
  }
  try {
    FeatureNet::from_file(path);
    ADD_FAILURE() << "a truncated file was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(path + ": FAR-OD feature model refused: not a readable"),
              std::string::npos)
        << e.what();
  }
  std::remove(path.c_str());
  const std::string absent = kData + "no_such_model.onnx";
  EXPECT_EQ(read_failure(absent), "FAR-OD feature model " + absent +
                                      ": cannot open for reading (No such file or directory)");
  // A directory is refused as one, not as a model of 2^63 - 1 bytes.
  EXPECT_EQ(read_failure(testing::TempDir()), "FAR-OD feature model " + testing::TempDir() +
                                                  ": cannot open for reading (Is a directory)");
}

TEST(FarodFeatureNet, MaxBatchIsChecked) {
  const std::vector<std::uint8_t> good = read_file(kGood);
  for (int bad : {0, -1, kFeatureNetMaxBatchLimit + 1}) {
    try {
      FeatureNet net(good, "m.onnx", bad);
      ADD_FAILURE() << "max_batch " << bad << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("max_batch"), std::string::npos) << e.what();
    }
  }
  EXPECT_NO_THROW(FeatureNet(good, "m.onnx", 1));
}

TEST(FarodFeatureNet, BatchesGiveTheSameRowsAsOneByOne) {
  FeatureNet net = FeatureNet::from_file(kGood, 256);
  const std::vector<cv::Mat> all = random_windows(600, 11);
  // One by one, the reference.
  cv::Mat single(600, kFeatureNetOutputs, CV_32F);
  for (int i = 0; i < 600; ++i) {
    std::span<const cv::Mat> one(&all[static_cast<std::size_t>(i)], 1);
    net.extract(one, std::span<float>(single.ptr<float>(i), kFeatureNetOutputs));
  }
  for (int n : {0, 1, 7, 600}) {  // 600 = forwards of 256, 256 and 88
    SCOPED_TRACE("n = " + std::to_string(n));
    cv::Mat out;
    net.extract(std::span<const cv::Mat>(all.data(), static_cast<std::size_t>(n)), out);
    EXPECT_EQ(out.rows, n);
    EXPECT_EQ(out.type(), CV_32F);
    if (n > 0) expect_rows_near(out, single.rowRange(0, n), 1e-5f);
  }
  // Different windows give different features (the comparison above is not vacuous).
  EXPECT_GT(cv::norm(single.row(0), single.row(1), cv::NORM_INF), 1e-3);
}

TEST(FarodFeatureNet, WindowViewsAreRead) {
  FeatureNet net = FeatureNet::from_file(kGood, 4);
  cv::Mat image(40, 60, CV_8UC3);
  cv::RNG(5).fill(image, cv::RNG::UNIFORM, 0, 256);
  std::vector<cv::Mat> views, copies;
  for (int k = 0; k < 6; ++k) {
    views.push_back(image(cv::Rect(3 * k + 1, 2 * k, kFeatureNetCols, kFeatureNetRows)));
    copies.push_back(views.back().clone());
  }
  ASSERT_FALSE(views[0].isContinuous());
  cv::Mat a, b;
  net.extract(views, a);
  net.extract(copies, b);
  expect_rows_near(a, b, 0.f);
  // A non-continuous output of the right size is replaced rather than written through.
  cv::Mat big(6, 2 * kFeatureNetOutputs, CV_32F, cv::Scalar(-7));
  cv::Mat view = big.colRange(0, kFeatureNetOutputs);
  net.extract(copies, view);
  expect_rows_near(view, b, 0.f);
  EXPECT_EQ(big.at<float>(1, 0), -7.f);
}

TEST(FarodFeatureNet, BadWindowsAndBuffersAreRefusedBeforeAnyWork) {
  FeatureNet net = FeatureNet::from_file(kGood, 4);
  const cv::Mat good = random_windows(1, 1)[0];
  const std::vector<cv::Mat> bad = {
      cv::Mat(kFeatureNetRows, kFeatureNetCols, CV_8UC1, cv::Scalar(0)),
      cv::Mat(kFeatureNetCols, kFeatureNetRows, CV_8UC3, cv::Scalar(0)),  // transposed
      cv::Mat(12, kFeatureNetCols, CV_8UC3, cv::Scalar(0)),
      cv::Mat(kFeatureNetRows, kFeatureNetCols, CV_16UC3, cv::Scalar(0)),
      cv::Mat(kFeatureNetRows, kFeatureNetCols, CV_32FC3, cv::Scalar(0)),
      cv::Mat(),
  };
  for (const cv::Mat& b : bad) {
    const std::vector<cv::Mat> windows = {good, good, b, good};
    std::vector<float> out(4 * kFeatureNetOutputs, -3.f);
    try {
      net.extract(windows, out);
      ADD_FAILURE() << "a " << b.cols << "x" << b.rows << " type " << b.type() << " window passed";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("window 2 is"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("CV_8UC3"), std::string::npos) << e.what();
    }
    for (float v : out) ASSERT_EQ(v, -3.f) << "written before the refusal";
  }
  std::vector<float> short_out(2 * kFeatureNetOutputs - 1);
  const std::vector<cv::Mat> two = {good, good};
  try {
    net.extract(two, short_out);
    ADD_FAILURE() << "a short output buffer passed";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("features holds 479 floats"), std::string::npos)
        << e.what();
  }
}

}  // namespace
