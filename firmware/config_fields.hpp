#pragma once
// Reading one optional field of a config section with its range checked: a value outside
// [lo, hi] fails with FILE:LINE: KEY: must be in [lo, hi], got X. Absent or null keeps `v`.
#include <cstdint>
#include <string>

#include "nav/core/yaml.hpp"

namespace nearfar::firmware {

void num(const yaml::Node& sec, const char* key, double& v, double lo, double hi);
void integer(const yaml::Node& sec, const char* key, int& v, int lo, int hi);
void milliseconds(const yaml::Node& sec, const char* key, std::int64_t& ns, double lo, double hi);
void text(const yaml::Node& sec, const char* key, std::string& v);
void flag(const yaml::Node& sec, const char* key, bool& v);

}  // namespace nearfar::firmware
