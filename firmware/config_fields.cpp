#include "firmware/config_fields.hpp"

namespace nearfar::firmware {

void num(const yaml::Node& sec, const char* key, double& v, double lo, double hi) {
  const yaml::Node* n = sec.find(key);
  if (!n || n->is_null()) return;
  const double x = n->as_double();
  if (!(x >= lo && x <= hi))
    n->fail("must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " +
            n->scalar());
  v = x;
}

void integer(const yaml::Node& sec, const char* key, int& v, int lo, int hi) {
  double d = v;
  num(sec, key, d, lo, hi);
  if (const yaml::Node* n = sec.find(key); n && d != static_cast<int>(d))
    n->fail("must be an integer");
  v = static_cast<int>(d);
}

void milliseconds(const yaml::Node& sec, const char* key, std::int64_t& ns, double lo, double hi) {
  double ms = static_cast<double>(ns) / 1e6;
  num(sec, key, ms, lo, hi);
  ns = static_cast<std::int64_t>(ms * 1e6);
}

void text(const yaml::Node& sec, const char* key, std::string& v) {
  const yaml::Node* n = sec.find(key);
  if (!n || n->is_null()) return;
  v = n->as_string();
  if (v.empty()) n->fail("must not be empty");
}

void flag(const yaml::Node& sec, const char* key, bool& v) {
  const yaml::Node* n = sec.find(key);
  if (n && !n->is_null()) v = n->as_bool();
}

}  // namespace nearfar::firmware
