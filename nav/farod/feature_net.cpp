#include "nav/farod/feature_net.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <initializer_list>
#include <stdexcept>
#include <utility>
#include <vector>

#include "nav/core/calibration.hpp"

namespace nearfar {
namespace {

constexpr int kWindowFloats = kFeatureNetChannels * kFeatureNetRows * kFeatureNetCols;

std::string mat_shape(const cv::Mat& m) {
  std::string s = "[";
  for (int i = 0; i < m.dims; ++i) s += (i ? " x " : "") + std::to_string(m.size[i]);
  return s + "]";
}

std::string names(const std::vector<const OnnxValueInfo*>& v) {
  std::string s;
  for (std::size_t i = 0; i < v.size() && i < 4; ++i) s += (i ? ", '" : "'") + v[i]->name + "'";
  return v.size() > 4 ? s + ", ..." : s;
}

// The first way `v` differs from a float tensor [N|1, expected...], or "" if it does not.
std::string mismatch(const OnnxValueInfo& v, std::initializer_list<std::int64_t> expected,
                     std::initializer_list<const char*> what) {
  if (v.kind != OnnxTypeKind::kTensor || !v.wrappers.empty()) return "not a dense tensor";
  if (v.elem_type != kOnnxFloat)
    return "element type " + onnx_elem_type_name(v.elem_type) + ", not float";
  if (!v.has_shape) return "no declared shape";
  if (v.dims.size() != expected.size() + 1)
    return "rank " + std::to_string(v.dims.size()) + ", not " + std::to_string(expected.size() + 1);
  const OnnxDim& batch = v.dims[0];
  if (batch.kind == OnnxDim::Kind::kValue && batch.value != 1)
    return "batch " + to_string(batch) + ", not symbolic or 1";
  std::size_t i = 1;
  auto name = what.begin();
  for (std::int64_t e : expected) {
    const OnnxDim& d = v.dims[i++];
    const char* w = *name++;
    if (d.kind != OnnxDim::Kind::kValue || d.value != e)
      return std::string(w) + " " + to_string(d) + ", not " + std::to_string(e);
  }
  return "";
}

}  // namespace

FeatureNet::FeatureNet(std::span<const std::uint8_t> model, std::string name, int max_batch)
    : name_(std::move(name)), max_batch_(max_batch) {
  if (max_batch < 1 || max_batch > kFeatureNetMaxBatchLimit)
    throw std::invalid_argument(name_ + ": FeatureNet: max_batch must be in [1, " +
                                std::to_string(kFeatureNetMaxBatchLimit) + "], got " +
                                std::to_string(max_batch));
  if (model.size() > kFeatureNetMaxModelBytes)
    refuse(std::to_string(model.size()) + " bytes, over the limit of " +
           std::to_string(kFeatureNetMaxModelBytes));
  OnnxParseResult parsed = read_onnx_graph_io(model);
  if (!parsed.ok()) {
    const std::string& m = parsed.error.message;
    const std::string prefix = "ONNX model: ";
    refuse("not a readable ONNX model: " + (m.rfind(prefix, 0) == 0 ? m.substr(prefix.size()) : m));
  }
  io_ = std::move(parsed.graph);
  check_declared();

  try {
    net_ = cv::dnn::readNetFromONNX(reinterpret_cast<const char*>(model.data()), model.size());
  } catch (const cv::Exception& e) {
    refuse("OpenCV dnn cannot import it: " + e.err);
  }
  if (net_.empty()) refuse("OpenCV dnn imported an empty network");
  // Explicit, so that a build of OpenCV with another default backend (OpenVINO, CUDA) still
  // computes what the validation and the tests saw.
  net_.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  net_.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  const std::vector<std::string> outs = net_.getUnconnectedOutLayersNames();
  if (outs.size() != 1) refuse("OpenCV sees " + std::to_string(outs.size()) + " outputs, not 1");
  output_name_ = outs[0];

  // At least 2 windows: check_forward runs a batch of 2 whatever max_batch is.
  const int sz[4] = {std::max(max_batch_, 2), kFeatureNetChannels, kFeatureNetRows,
                     kFeatureNetCols};
  blob_.create(4, sz, CV_32F);
  check_forward();
}

FeatureNet FeatureNet::from_file(const std::string& path, int max_batch) {
  // Says why, and refuses a directory, which would open as a stream of 2^63 - 1 bytes.
  require_readable(path, "FAR-OD feature model");
  std::ifstream f(path, std::ios::binary | std::ios::ate);
  if (!f) throw std::runtime_error(path + ": cannot open for reading");
  const std::streamoff size = f.tellg();
  if (size < 0) throw std::runtime_error(path + ": cannot tell its size");
  if (static_cast<std::uintmax_t>(size) > kFeatureNetMaxModelBytes)
    throw std::invalid_argument(path + ": FAR-OD feature model refused: " + std::to_string(size) +
                                " bytes, over the limit of " +
                                std::to_string(kFeatureNetMaxModelBytes));
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(size));
  f.seekg(0);
  f.read(reinterpret_cast<char*>(bytes.data()), size);
  if (!f) throw std::runtime_error(path + ": read failed");
  return FeatureNet(bytes, path, max_batch);
}

void FeatureNet::refuse(const std::string& what) const {
  throw std::invalid_argument(name_ + ": FAR-OD feature model refused: " + what);
}

void FeatureNet::check_declared() const {
  const std::vector<const OnnxValueInfo*> inputs = io_.real_inputs();
  if (inputs.size() != 1 || io_.outputs.size() != 1) {
    std::vector<const OnnxValueInfo*> outputs;
    for (const OnnxValueInfo& o : io_.outputs) outputs.push_back(&o);
    refuse(std::to_string(inputs.size()) + " inputs (" + names(inputs) + ") and " +
           std::to_string(outputs.size()) + " outputs (" + names(outputs) +
           "); expected exactly 1 input and 1 output");
  }
  const OnnxValueInfo& in = *inputs[0];
  const OnnxValueInfo& out = io_.outputs[0];
  const std::string bad_in = mismatch(in, {kFeatureNetChannels, kFeatureNetRows, kFeatureNetCols},
                                      {"channels", "rows", "columns"});
  if (!bad_in.empty())
    refuse("input '" + in.name + "' is " + describe_type(in) + " (" + bad_in +
           "); expected float[N,3,11,20]: batch N or 1, BGR windows of 11 rows x 20 columns");
  const std::string bad_out = mismatch(out, {kFeatureNetOutputs}, {"features"});
  if (!bad_out.empty())
    refuse("output '" + out.name + "' is " + describe_type(out) + " (" + bad_out +
           "); expected float[N,240]: batch N or 1, 240 features" +
           (out.dims.size() == 4 ? " (flatten in the model: torch.flatten(x, 1))" : ""));
  if (in.dims[0].kind != OnnxDim::Kind::kValue && out.dims[0].kind == OnnxDim::Kind::kValue)
    refuse("the input's batch is " + to_string(in.dims[0]) +
           " but the output's is 1: the graph fixes the batch size (torch.flatten(x, 1), not "
           "x.view(1, -1))");
}

void FeatureNet::check_forward() {
  // Raw 0..255 values that differ per window and element; window 0 is the same in every run.
  float* b = blob_.ptr<float>();
  for (int i = 0; i < blob_.size[0]; ++i)
    for (int e = 0; e < kWindowFloats; ++e)
      b[i * kWindowFloats + e] = static_cast<float>((i * 131 + e * 7) % 256);
  std::array<float, kFeatureNetOutputs> first{};
  std::vector<int> batches{1, 2};
  if (max_batch_ > 2) batches.push_back(max_batch_);
  for (int m : batches) {
    const std::string run = "a forward of " + std::to_string(m) + " window" + (m > 1 ? "s" : "");
    cv::Mat o;
    try {
      const int sz[4] = {m, kFeatureNetChannels, kFeatureNetRows, kFeatureNetCols};
      net_.setInput(cv::Mat(4, sz, CV_32F, blob_.ptr<float>()));
      o = net_.forward(output_name_);
    } catch (const cv::Exception& e) {
      refuse(run + " failed in OpenCV dnn (" + e.err +
             "); does the graph fix the batch size? (x.view(1, -1) or x.view(x.size(0), -1) "
             "rather than torch.flatten(x, 1), or a [1, C, 1, 1] constant rather than [C, 1, 1])");
    }
    if (o.dims != 2 || o.size[0] != m || o.size[1] != kFeatureNetOutputs || o.type() != CV_32F)
      refuse(run + " gave " + mat_shape(o) + (o.type() == CV_32F ? "" : " not CV_32F") + ", not [" +
             std::to_string(m) + " x 240]; does the graph fix the batch size?");
    for (int i = 0; i < m; ++i) {
      const float* row = o.ptr<float>(i);
      for (int j = 0; j < kFeatureNetOutputs; ++j)
        if (!std::isfinite(row[j]))
          refuse(run + " gave non-finite features (feature " + std::to_string(j) + " of window " +
                 std::to_string(i) + " is " + std::to_string(row[j]) + ")");
    }
    const float* row0 = o.ptr<float>(0);
    if (m == 1) std::copy(row0, row0 + kFeatureNetOutputs, first.begin());
    for (int j = 0; j < kFeatureNetOutputs; ++j)
      if (std::fabs(row0[j] - first[j]) > 1e-3f * (1.f + std::fabs(first[j])))
        refuse(run +
               ": window 0's features depend on the other windows of the batch "
               "(feature " +
               std::to_string(j) + ": " + std::to_string(row0[j]) + " vs " +
               std::to_string(first[j]) + " alone)");
  }
}

cv::Mat FeatureNet::forward(std::span<const cv::Mat> windows, std::size_t first, int m) {
  float* blob = blob_.ptr<float>();
  constexpr int plane = kFeatureNetRows * kFeatureNetCols;
  for (int i = 0; i < m; ++i) {
    const cv::Mat& w = windows[first + static_cast<std::size_t>(i)];
    float* dst = blob + i * kWindowFloats;
    for (int y = 0; y < kFeatureNetRows; ++y) {
      const std::uint8_t* row = w.ptr<std::uint8_t>(y);
      for (int x = 0; x < kFeatureNetCols; ++x)
        for (int c = 0; c < kFeatureNetChannels; ++c)
          dst[c * plane + y * kFeatureNetCols + x] =
              kFeatureNetInputScale * static_cast<float>(row[x * kFeatureNetChannels + c]);
    }
  }
  cv::Mat o;
  try {
    const int sz[4] = {m, kFeatureNetChannels, kFeatureNetRows, kFeatureNetCols};
    net_.setInput(cv::Mat(4, sz, CV_32F, blob));
    o = net_.forward(output_name_);
  } catch (const cv::Exception& e) {
    throw std::runtime_error(name_ + ": FeatureNet forward of " + std::to_string(m) +
                             " windows failed: " + e.err);
  }
  if (o.dims != 2 || o.size[0] != m || o.size[1] != kFeatureNetOutputs || o.type() != CV_32F)
    throw std::runtime_error(name_ + ": FeatureNet forward of " + std::to_string(m) +
                             " windows gave " + mat_shape(o) + ", not [" + std::to_string(m) +
                             " x 240] CV_32F");
  return o;
}

void FeatureNet::extract(std::span<const cv::Mat> windows, std::span<float> features) {
  const std::size_t n = windows.size();
  const std::string who = name_ + ": FeatureNet::extract: ";
  if (features.size() != n * kFeatureNetOutputs)
    throw std::invalid_argument(who + "features holds " + std::to_string(features.size()) +
                                " floats; expected " + std::to_string(n) +
                                " windows x 240 = " + std::to_string(n * kFeatureNetOutputs));
  for (std::size_t i = 0; i < n; ++i) {
    const cv::Mat& w = windows[i];
    if (w.dims != 2 || w.rows != kFeatureNetRows || w.cols != kFeatureNetCols ||
        w.type() != CV_8UC3)
      throw std::invalid_argument(who + "window " + std::to_string(i) + " is " +
                                  std::to_string(w.cols) + "x" + std::to_string(w.rows) + " " +
                                  cv::typeToString(w.type()) +
                                  "; expected 20x11 (columns x rows) CV_8UC3 BGR");
  }
  for (std::size_t first = 0; first < n; first += static_cast<std::size_t>(max_batch_)) {
    const int m = static_cast<int>(std::min<std::size_t>(max_batch_, n - first));
    const cv::Mat o = forward(windows, first, m);
    for (int i = 0; i < m; ++i)
      std::copy_n(o.ptr<float>(i), kFeatureNetOutputs,
                  features.begin() + static_cast<std::ptrdiff_t>((first + i) * kFeatureNetOutputs));
  }
}

void FeatureNet::extract(std::span<const cv::Mat> windows, cv::Mat& features) {
  const int n = static_cast<int>(windows.size());
  // create() keeps a matrix of the right size even if it is a non-continuous view.
  if (!features.isContinuous()) features = cv::Mat();
  features.create(n, kFeatureNetOutputs, CV_32F);
  if (n == 0) return extract(windows, std::span<float>());
  extract(windows, std::span<float>(features.ptr<float>(), features.total()));
}

std::string FeatureNet::summary() const {
  const OnnxValueInfo& in = *io_.real_inputs()[0];
  const OnnxValueInfo& out = io_.outputs[0];
  return name_ + ": " + in.name + " " + describe_type(in) + " -> " + out.name + " " +
         describe_type(out) + " (opset " + std::to_string(io_.opset) + ", " +
         (io_.producer.empty() ? std::string("no producer") : io_.producer) + ", max batch " +
         std::to_string(max_batch_) + ")";
}

}  // namespace nearfar
