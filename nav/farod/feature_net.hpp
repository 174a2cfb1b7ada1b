#pragma once
// FAR-OD's feature extractor (Hadsell et al. sec. 5.2): the offline-trained convolutional network
// that turns each 20x11 pyramid window into "a 240 dimension feature vector", the input of the
// online classifier. The network is an ONNX file written by tools/farod_train (export.py), run
// with OpenCV's dnn module on the CPU.
//
// A model is accepted only if it is the network this code feeds, checked in this order (the
// first failure is the std::invalid_argument, whose message names the model and what is wrong):
//  1. it parses as ONNX (onnx_graph_io.hpp; OpenCV cannot tell what shapes a file declares);
//  2. exactly one real input (initializers listed as inputs do not count) and one output;
//  3. the input is float [N|1, 3, 11, 20] and the output float [N|1, 240], N symbolic. An output
//     [N, 240, 1, 1] (a fully convolutional head) is refused: the contract is [N, 240], the one
//     tools/farod_train/export.py checks its exports against, so a model that passes there
//     passes here and the other way round; the fix is torch.flatten(x, 1) in the model;
//  4. a symbolic input batch does not come out as a fixed output batch of 1;
//  5. OpenCV imports it, and a forward of 1, 2 and max_batch windows gives [1, 240], [2, 240]
//     and [max_batch, 240], finite, and the first window's features do not depend on the
//     others. Batch 2 catches a Reshape that baked the export's batch of 1 (x.view(1, -1), or
//     x.view(x.size(0), -1), whose Shape chain OpenCV 4.6 evaluates only once), which the
//     declared shapes need not show.
//
// Threads and real time: extract() runs OpenCV dnn's forward(), which allocates its layer
// buffers and, with cv::setNumThreads(n > 1), uses OpenCV's process-wide thread pool. FAR-OD
// runs on a low-priority worker, not the real-time loop, which is why that is acceptable here;
// the rest is preallocated (the input blob at construction, the output is the caller's). This
// class never calls cv::setNumThreads: it is process-wide, the composition root's choice (it
// also changes every other OpenCV call in the process, e.g. the stereo matcher's). One
// FeatureNet is not thread-safe; use one per thread.
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>

#include "nav/farod/onnx_graph_io.hpp"

namespace nearfar {

// The window: the pyramid's default 20 columns x 11 rows (PyramidParams window_w, window_h),
// CV_8UC3 in OpenCV's BGR order.
inline constexpr int kFeatureNetRows = 11;
inline constexpr int kFeatureNetCols = 20;
inline constexpr int kFeatureNetChannels = 3;
inline constexpr int kFeatureNetOutputs = 240;  // = kFarOdFeatures (sample_ring.hpp)

// Input convention, shared with tools/farod_train/model.py (to_input): element [i][c][y][x] of
// the [n, 3, 11, 20] float input is kFeatureNetInputScale * (channel c of pixel (x, y) of window
// i), channel 0 blue, 1 green, 2 red, with no mean subtracted: raw 0..255 values. The trainer
// bakes its normalisation into the graph, so a model that wants normalised input must normalise
// itself; the firmware never needs to know the training set's statistics.
inline constexpr float kFeatureNetInputScale = 1.0f;

// 256 windows per forward: OpenCV's per-forward overhead is amortised, while its activations,
// which grow with the batch (the trainer's net holds 16 x 11 x 20 floats per window after its
// first convolution, 3.6 MB at 256), stay a few MB. A frame's ~500 windows take two forwards.
inline constexpr int kFeatureNetDefaultMaxBatch = 256;
inline constexpr int kFeatureNetMaxBatchLimit = 4096;
inline constexpr std::size_t kFeatureNetMaxModelBytes = 64u << 20;  // the trainer's are < 2 MB

class FeatureNet {
 public:
  // `model`: the bytes of an ONNX file; `name`: how messages name it (its path). Validates the
  // model as described above and allocates the input blob, [max_batch, 3, 11, 20]. Throws
  // std::invalid_argument naming `name` and the problem; max_batch must be in
  // [1, kFeatureNetMaxBatchLimit].
  FeatureNet(std::span<const std::uint8_t> model, std::string name,
             int max_batch = kFeatureNetDefaultMaxBatch);

  // Reads the file and constructs from its bytes, named by its path. std::runtime_error if it
  // cannot be read; std::invalid_argument if it is larger than kFeatureNetMaxModelBytes or
  // refused by the constructor.
  static FeatureNet from_file(const std::string& path, int max_batch = kFeatureNetDefaultMaxBatch);

  FeatureNet(FeatureNet&&) = default;
  FeatureNet& operator=(FeatureNet&&) = default;
  // A copy would share OpenCV's network (cv::dnn::Net is a shared handle) and its buffers.
  FeatureNet(const FeatureNet&) = delete;
  FeatureNet& operator=(const FeatureNet&) = delete;

  // Row i of `features` (n x 240 floats, row-major, n = windows.size()) becomes the features of
  // windows[i]. Windows are 20 x 11 CV_8UC3 (views into a larger image are fine). Runs
  // ceil(n / max_batch) forwards; n = 0 runs none. Throws std::invalid_argument, before any
  // forward, naming the first window that is empty or of another size or type, or if
  // features.size() != n * 240; std::runtime_error if OpenCV fails or returns another shape
  // (which validation makes unexpected). Allocates inside OpenCV's forward() only (see above).
  void extract(std::span<const cv::Mat> windows, std::span<float> features);
  // The same into an n x 240 CV_32F matrix, (re)allocated only if it is not that already.
  void extract(std::span<const cv::Mat> windows, cv::Mat& features);

  const std::string& name() const { return name_; }
  int max_batch() const { return max_batch_; }
  // What the model declares, e.g. for a start-up log line.
  const OnnxGraphIO& graph() const { return io_; }
  std::string summary() const;  // "model.onnx: bgr float[N,3,11,20] -> features float[N,240]"

 private:
  void check_declared() const;
  void check_forward();
  // Copies windows [first, first + m) into the blob's first m slots and runs one forward.
  cv::Mat forward(std::span<const cv::Mat> windows, std::size_t first, int m);
  [[noreturn]] void refuse(const std::string& what) const;

  std::string name_;
  int max_batch_ = kFeatureNetDefaultMaxBatch;
  OnnxGraphIO io_;
  std::string output_name_;  // OpenCV's name of the output layer
  cv::dnn::Net net_;
  cv::Mat blob_;  // max(max_batch, 2) x 3 x 11 x 20, CV_32F
};

}  // namespace nearfar
