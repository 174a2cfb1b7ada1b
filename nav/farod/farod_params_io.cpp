#include "nav/farod/farod_params_io.hpp"

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <stdexcept>

#include "nav/core/yaml.hpp"

namespace nearfar {
namespace {

// The trainer's order (tools/farod_train/dataset.py CLASSES) and index_of(FarOdLabel).
constexpr std::string_view kClassNames[kFarOdClasses] = {"ground", "obstacle", "blocked"};

bool plain_key(const std::string& k) {
  if (k.empty()) return false;
  for (const char c : k)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_')) return false;
  return true;
}

[[noreturn]] void refuse(const std::string& name, const std::string& what) {
  throw std::runtime_error("FAR-OD parameters " + name + ": " + what);
}

FarOdParamsFile parse(std::string_view text, const std::string& name, std::string_view format,
                      bool need_sha) {
  FarOdParamsFile f;
  try {
    const yaml::Node root = yaml::parse(text, name);
    if (!root.is_mapping()) refuse(name, "not a YAML mapping (empty or truncated file?)");
    root.expect_keys({"format", "model_sha256", "features", "classes", "weights", "provenance"});
    const yaml::Node* fmt = root.find("format");
    if (!fmt) refuse(name, "no format tag (want 'format: " + std::string(format) + "')");
    if (fmt->as_string() != format)
      refuse(name, "format is '" + fmt->as_string() + "', want '" + std::string(format) + "'");
    if (const yaml::Node* sha = root.find("model_sha256")) {
      f.model_sha256 = sha->is_null() ? "" : sha->as_string();
    } else if (need_sha) {
      refuse(name, "no model_sha256");
    }
    if (const std::int64_t nf = root.at("features").as_int(); nf != kFarOdFeatures)
      refuse(name,
             "features is " + std::to_string(nf) + ", want " + std::to_string(kFarOdFeatures));
    const yaml::Node& classes = root.at("classes");
    bool classes_ok = classes.is_sequence() && classes.size() == kFarOdClasses;
    for (std::size_t c = 0; classes_ok && c < kFarOdClasses; ++c)
      classes_ok = classes[c].is_scalar() && classes[c].scalar() == kClassNames[c];
    if (!classes_ok) refuse(name, "classes must be [ground, obstacle, blocked] in that order");
    const yaml::Node& weights = root.at("weights");
    if (!weights.is_mapping()) refuse(name, "weights is not a mapping of 3 rows");
    weights.expect_keys({kClassNames[0], kClassNames[1], kClassNames[2]});
    for (int c = 0; c < kFarOdClasses; ++c) {
      const std::string row_name(kClassNames[c]);
      const yaml::Node* row = weights.find(row_name);
      if (!row) refuse(name, "weights." + row_name + " is missing (3 rows needed; truncated?)");
      if (!row->is_sequence() || row->size() != kFarOdFeatures + 1)
        refuse(name, "weights." + row_name + " has " + std::to_string(row->size()) +
                         " values, want " + std::to_string(kFarOdFeatures + 1) +
                         " (240 weights and the bias)");
      for (int k = 0; k <= kFarOdFeatures; ++k) {
        const double v = (*row)[static_cast<std::size_t>(k)].as_double();
        const auto fv = static_cast<float>(v);
        if (!std::isfinite(fv))
          refuse(name, "weights." + row_name + "[" + std::to_string(k) + "] is not finite (" +
                           (*row)[static_cast<std::size_t>(k)].scalar() + ")");
        f.weights(c, k) = fv;
      }
    }
    if (const yaml::Node* prov = root.find("provenance"); prov && !prov->is_null()) {
      if (!prov->is_mapping()) refuse(name, "provenance is not a mapping");
      for (const auto& [k, v] : prov->entries())
        if (v.is_scalar()) f.provenance.emplace_back(k, v.scalar());
    }
  } catch (const yaml::Error& e) {
    // "FILE:LINE: PATH: MESSAGE": the file and line already, with what this reader refused.
    throw std::runtime_error(std::string("FAR-OD parameters: ") + e.what());
  }
  return f;
}

std::string read_all(const std::string& path) {
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(path.c_str(), "rb"), &std::fclose);
  if (!f) refuse(path, std::string("cannot open: ") + std::strerror(errno));
  std::string text;
  char buf[1 << 14];
  std::size_t got = 0;
  while ((got = std::fread(buf, 1, sizeof buf, f.get())) > 0) text.append(buf, got);
  if (std::ferror(f.get())) refuse(path, std::string("cannot read: ") + std::strerror(errno));
  return text;
}

}  // namespace

std::string FarOdParamsFile::provenance_of(std::string_view key) const {
  for (const auto& [k, v] : provenance)
    if (k == key) return v;
  return "";
}

std::string format_farod_params(const FarOdParamsFile& f) {
  if (!f.weights.allFinite())
    throw std::invalid_argument("format_farod_params: every weight must be finite");
  std::string s =
      "# FAR-OD online classifier parameters, written by nearfar (nav/farod/farod_params_io).\n"
      "# Class c's logit is weights.c[0:240] . features + weights.c[240]; p = softmax(logits).\n";
  s += "format: " + std::string(kFarOdParamsFormat) + "\n";
  s += "model_sha256: " + yaml::quoted(f.model_sha256) + "\n";
  s += "features: " + std::to_string(kFarOdFeatures) + "\n";
  s += "classes: [ground, obstacle, blocked]\n";
  s += "weights:\n";
  char num[32];
  for (int c = 0; c < kFarOdClasses; ++c) {
    s += "  " + std::string(kClassNames[c]) + ": [";
    for (int k = 0; k <= kFarOdFeatures; ++k) {
      std::snprintf(num, sizeof num, "%s%.9g", k ? ", " : "", static_cast<double>(f.weights(c, k)));
      s += num;
    }
    s += "]\n";
  }
  s += "provenance:\n";
  for (const auto& [k, v] : f.provenance) {
    if (!plain_key(k))
      throw std::invalid_argument("format_farod_params: provenance key '" + k +
                                  "' must be letters, digits and '_'");
    s += "  " + k + ": " + yaml::quoted(v) + "\n";
  }
  return s;
}

void write_farod_params(const std::string& path, const FarOdParamsFile& f) {
  const std::string text = format_farod_params(f);
  const std::string tmp = path + ".tmp";
  std::FILE* out = std::fopen(tmp.c_str(), "wb");
  if (!out) refuse(path, "cannot write " + tmp + ": " + std::strerror(errno));
  const bool wrote = std::fwrite(text.data(), 1, text.size(), out) == text.size();
  const int err = errno;
  if (std::fclose(out) != 0 || !wrote) {
    std::remove(tmp.c_str());
    refuse(path, "cannot write " + tmp + ": " + std::strerror(wrote ? errno : err));
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int e = errno;
    std::remove(tmp.c_str());
    refuse(path, "cannot rename " + tmp + " to it: " + std::strerror(e));
  }
}

FarOdParamsFile parse_farod_params(std::string_view text, const std::string& name) {
  return parse(text, name, kFarOdParamsFormat, false);
}

FarOdParamsFile read_farod_params(const std::string& path) {
  return parse_farod_params(read_all(path), path);
}

FarOdParamsFile parse_farod_defaults(std::string_view text, const std::string& name) {
  return parse(text, name, kFarOdDefaultsFormat, true);
}

FarOdParamsFile read_farod_defaults(const std::string& path) {
  return parse_farod_defaults(read_all(path), path);
}

}  // namespace nearfar
