#pragma once
// Files of the FAR-OD online classifier's 3 x 241 parameters (online_classifier.hpp):
//  - the parameters file, written by --save-params after a warm-up drive and read back for
//    --mode far-trained (format nearfar-farod-params-1);
//  - the defaults file that tools/farod_train writes next to its model.onnx (format
//    nearfar-farod-defaults-1, tools/farod_train/export.py write_defaults), the decay target.
// Both share one layout, so either can be read where the other is expected by its own
// function only (the format tag decides, and a mismatch is refused: a warm-up's parameters are
// not the trainer's defaults, and the provenance fields differ):
//
//   format: nearfar-farod-params-1
//   model_sha256: <hex>        # the model.onnx the weights belong to; "" when unknown
//   features: 240
//   classes: [ground, obstacle, blocked]
//   weights:
//     ground: [241 floats]     # 240 weights, then the bias; p = softmax(W [x; 1])
//     obstacle: [...]
//     blocked: [...]
//   provenance:                # informational mapping of scalars
//     produced_by: ...
//
// Reading refuses, with a std::runtime_error whose message names the file and what is wrong:
// an unreadable or truncated file, YAML this reader does not take, a missing or other format
// tag, features other than 240, classes other than ground, obstacle, blocked in that order,
// rows missing, extra or not of 241 numbers, and non-finite values. Floats are written with
// 9 significant digits, which round-trips every float exactly.
//
// This is file I/O in nav/: the documented exception for functions whose job is to read (and
// here, write) one file, as FeatureNet::from_file reads its model. Not for the real-time path.
#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "nav/farod/online_classifier.hpp"

namespace nearfar {

inline constexpr std::string_view kFarOdParamsFormat = "nearfar-farod-params-1";
inline constexpr std::string_view kFarOdDefaultsFormat = "nearfar-farod-defaults-1";

struct FarOdParamsFile {
  FarOdWeights weights = FarOdWeights::Zero();
  std::string model_sha256;  // "" when unknown
  // What produced the weights, e.g. {"produced_by", "nearfard --mode far --save-params ..."},
  // {"frames", "412"}, {"world", "train3"}: written as given, read back as text, in order.
  std::vector<std::pair<std::string, std::string>> provenance;
  // The provenance entry of that key, or "" if absent.
  std::string provenance_of(std::string_view key) const;
};

// The parameters file's text. Keys of provenance must be non-empty and made of letters,
// digits and '_' (else std::invalid_argument); values are quoted and escaped as needed.
// std::invalid_argument if a weight is not finite (a file that would be refused on reading).
std::string format_farod_params(const FarOdParamsFile& f);

// Writes format_farod_params(f) to path through path + ".tmp" and a rename, so a reader never
// sees half a file. std::runtime_error naming the file if it cannot be written.
void write_farod_params(const std::string& path, const FarOdParamsFile& f);

// Reads a parameters file (nearfar-farod-params-1). `name` in parse_* is how messages name the
// text (its path). std::runtime_error as above.
FarOdParamsFile read_farod_params(const std::string& path);
FarOdParamsFile parse_farod_params(std::string_view text, const std::string& name);

// Reads tools/farod_train's farod_defaults.yaml (nearfar-farod-defaults-1); the provenance
// holds its informational entries (date, best_epoch, val_error, ...).
FarOdParamsFile read_farod_defaults(const std::string& path);
FarOdParamsFile parse_farod_defaults(std::string_view text, const std::string& name);

}  // namespace nearfar
