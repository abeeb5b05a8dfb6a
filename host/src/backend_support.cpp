// host/src/backend_support.cpp - what every backend would otherwise write for itself: option
// values, device selectors, the SPEC order of K2 lists, the K3 device record.
#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdlib>

#include "../../backends/backend.h"
#include "validate.h"

namespace daa::detail {

namespace {
std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}
}  // namespace

std::string OpenOptions::choice(const std::string& key, std::initializer_list<const char*> allowed,
                                const std::string& fallback) const {
  const auto it = values_.find(key);
  if (it == values_.end()) return fallback;
  std::string list;
  for (const char* a : allowed) {
    if (it->second == a) return it->second;
    list += (list.empty() ? "" : ", ") + std::string(a);
  }
  fail("option " + key + " = '" + it->second + "' is unknown for backend '" + backend_ + "' (" + list + ")");
}

long long OpenOptions::integer(const std::string& key, long long lo, long long hi, long long fallback) const {
  const auto it = values_.find(key);
  if (it == values_.end()) return fallback;
  const std::string& v = it->second;
  char* end = nullptr;
  errno = 0;
  const long long n = std::strtoll(v.c_str(), &end, 10);
  if (v.empty() || *end != '\0' || errno == ERANGE || n < lo || n > hi)
    fail("option " + key + " = '" + v + "' for backend '" + backend_ + "' must be an integer in [" +
         std::to_string(lo) + ", " + std::to_string(hi) + "]");
  return n;
}

bool OpenOptions::flag(const std::string& key, bool fallback) const {
  const auto it = values_.find(key);
  if (it == values_.end()) return fallback;
  const std::string v = lower(it->second);
  if (v == "1" || v == "on" || v == "true") return true;
  if (v == "0" || v == "off" || v == "false") return false;
  fail("option " + key + " = '" + it->second + "' for backend '" + backend_ + "' must be 1/on/true or 0/off/false");
}

std::string OpenOptions::text(const std::string& key, const std::string& fallback) const {
  const auto it = values_.find(key);
  return it == values_.end() ? fallback : it->second;
}

// ---- the test-only fault hook (faults.h)

FaultPlan::FaultPlan(const OpenOptions& options) {
  constexpr long long kMost = 1LL << 40;
  fail_at_[index(FaultKind::allocation)] = options.integer("fail_alloc", 1, kMost, 0);
  fail_at_[index(FaultKind::launch)] = options.integer("fail_launch", 1, kMost, 0);
  fail_at_[index(FaultKind::transfer)] = options.integer("fail_transfer", 1, kMost, 0);
  lose_at_ = options.integer("lose_device", 1, kMost, 0);
}

std::vector<OptionSpec> fault_options() {
  return {
      {"fail_alloc", "", {}, "N (tests): the N-th device allocation fails as the driver's out of memory"},
      {"fail_launch", "", {}, "N (tests): the N-th kernel launch (Vulkan: submission) fails as out of resources"},
      {"fail_transfer", "", {}, "N (tests): the N-th host<->device transfer or copy fails as out of memory"},
      {"lose_device", "", {}, "N (tests): the N-th kernel launch reports the device lost"},
  };
}

const char* to_string(FaultKind kind) {
  switch (kind) {
    case FaultKind::allocation:
      return "allocation";
    case FaultKind::launch:
      return "launch";
    case FaultKind::transfer:
      return "transfer";
  }
  return "?";
}

std::size_t pick_device(const std::string& backend, const std::vector<std::string>& names, std::size_t preferred,
                        const std::string& selector) {
  std::string list;
  for (std::size_t i = 0; i < names.size(); ++i) list += (i ? ", " : "") + std::to_string(i) + " '" + names[i] + "'";
  if (names.empty()) throw Error(ErrorCategory::unsupported, "backend '" + backend + "' has no device");
  if (selector.empty()) return std::min(preferred, names.size() - 1);
  if (std::all_of(selector.begin(), selector.end(), [](unsigned char c) { return std::isdigit(c); })) {
    const long long i = selector.size() > 9 ? -1 : std::stoll(selector);
    if (i < 0 || i >= static_cast<long long>(names.size()))
      fail("device = '" + selector + "' is out of range [0, " + std::to_string(names.size() - 1) + "] for backend '" +
           backend + "' (devices: " + list + ")");
    return static_cast<std::size_t>(i);
  }
  for (std::size_t i = 0; i < names.size(); ++i)
    if (lower(names[i]).find(lower(selector)) != std::string::npos) return i;
  fail("device = '" + selector + "' matches no device of backend '" + backend +
       "' (an index or a name substring; devices: " + list + ")");
}

void spec_order(std::vector<RawCandidate>& candidates, int max_count) {
  auto before = [](const RawCandidate& a, const RawCandidate& b) {
    if (a.response != b.response) return a.response > b.response;
    return a.y != b.y ? a.y < b.y : a.x < b.x;
  };
  const std::size_t n = static_cast<std::size_t>(std::max(0, max_count));
  if (candidates.size() > n) {
    std::partial_sort(candidates.begin(), candidates.begin() + static_cast<std::ptrdiff_t>(n), candidates.end(),
                      before);
    candidates.resize(n);
  } else {
    std::sort(candidates.begin(), candidates.end(), before);
  }
}

Fit decode_fit_record(const float* record, Point at) {
  Fit f;
  f.x = at.x;
  f.y = at.y;
  for (int d = 0; d < kDescriptorSize; ++d) f.descriptor[d] = record[d];
  f.sse = record[19];
  f.u0 = static_cast<int>(record[20]);
  f.v0 = static_cast<int>(record[21]);
  f.sigma_x_index = static_cast<int>(record[22]);
  f.sigma_y_index = static_cast<int>(record[23]);
  return f;
}

}  // namespace daa::detail
