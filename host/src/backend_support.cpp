// host/src/backend_support.cpp - what every backend would otherwise write for itself: option
// values, device selectors, the SPEC order of K2 lists, the K3 device record.
#include <algorithm>
#include <bit>
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <type_traits>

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

namespace {
// The window test at p, ring by ring outwards (a pixel that is not a local maximum nearly
// always has a higher neighbour close by; a candidate reads the whole window either way).
// p' beats p where R(p') > R(p), or R(p') == R(p) and p' comes first in raster order.
template <class T>
bool is_candidate(ConstImageView map, int x, int y, T r, int q) {
  auto beats = [&](int xx, int yy) {
    const T v = map.row<T>(yy)[xx];
    return v > r || (v == r && (yy < y || (yy == y && xx < x)));
  };
  for (int d = 1; d <= q; ++d) {
    const int x_lo = std::max(0, x - d), x_hi = std::min(map.width - 1, x + d);
    for (int yy : {y - d, y + d}) {
      if (yy < 0 || yy >= map.height) continue;
      for (int xx = x_lo; xx <= x_hi; ++xx)
        if (beats(xx, yy)) return false;
    }
    const int y_lo = std::max(0, y - d + 1), y_hi = std::min(map.height - 1, y + d - 1);
    for (int yy = y_lo; yy <= y_hi; ++yy)
      if ((x - d >= 0 && beats(x - d, yy)) || (x + d < map.width && beats(x + d, yy))) return false;
  }
  return true;
}

template <class T>
std::vector<RawCandidate> select_in_runs_typed(ConstImageView map, const std::uint8_t* mask, const SelectArgs& args,
                                               const std::uint8_t* runs, int run_width) {
  std::vector<RawCandidate> found;
  const int run_count = (map.width + run_width - 1) / run_width;
  for (int y = 0; y < map.height; ++y) {
    const T* row = map.row<T>(y);
    const std::uint8_t* mask_row = mask ? mask + static_cast<std::size_t>(y) * map.width : nullptr;
    for (int b = 0; b < run_count; ++b) {
      if (!runs[static_cast<std::size_t>(y) * run_count + b]) continue;
      for (int x = b * run_width; x < std::min(map.width, (b + 1) * run_width); ++x) {
        const T r = row[x];
        const bool above = std::is_floating_point_v<T> ? static_cast<double>(r) > args.threshold_f32
                                                       : static_cast<std::int64_t>(r) > args.threshold_int;
        if (!above || (mask_row && !mask_row[x]) || !is_candidate(map, x, y, r, args.radius)) continue;
        found.push_back({x, y, static_cast<double>(r)});
      }
    }
  }
  return found;
}
}  // namespace

std::vector<RawCandidate> select_in_runs(ConstImageView map, const std::uint8_t* mask, const SelectArgs& args,
                                         const std::uint8_t* runs, int run_width) {
  switch (map.type) {
    case PixelType::u8:
      return select_in_runs_typed<std::uint8_t>(map, mask, args, runs, run_width);
    case PixelType::u16:
      return select_in_runs_typed<std::uint16_t>(map, mask, args, runs, run_width);
    case PixelType::f32:
      return select_in_runs_typed<float>(map, mask, args, runs, run_width);
  }
  return {};
}

namespace {
// One stripe of rows, 8 map bytes at a time (candidates are a few per window at most), a
// word's marked bytes by their lowest set bit.
template <class T>
void collect_rows(const std::uint8_t* marks, ConstImageView map, int y0, int y1, std::vector<RawCandidate>& found) {
  const auto w = static_cast<std::size_t>(map.width);
  for (int y = y0; y < y1; ++y) {
    const std::uint8_t* row = marks + static_cast<std::size_t>(y) * w;
    const T* r = map.row<T>(y);
    std::size_t x = 0;
    for (; x + 8 <= w; x += 8) {
      std::uint64_t word;
      std::memcpy(&word, row + x, 8);
      for (; word; word &= word - 1) {  // each marked byte is 0x01
        const std::size_t k = x + static_cast<std::size_t>(std::countr_zero(word)) / 8;
        found.push_back({static_cast<int>(k), y, static_cast<double>(r[k])});
      }
    }
    for (; x < w; ++x)
      if (row[x]) found.push_back({static_cast<int>(x), y, static_cast<double>(r[x])});
  }
}
}  // namespace

std::vector<RawCandidate> collect_marked(const std::uint8_t* marks, ConstImageView map, const ParallelFor& parallel) {
  constexpr int kStripeRows = 128;
  const int stripes = (map.height + kStripeRows - 1) / kStripeRows;
  std::vector<std::vector<RawCandidate>> parts(static_cast<std::size_t>(stripes));
  auto job = [&](int s) {
    const int y0 = s * kStripeRows, y1 = std::min(map.height, y0 + kStripeRows);
    auto& out = parts[static_cast<std::size_t>(s)];
    switch (map.type) {
      case PixelType::u8:
        return collect_rows<std::uint8_t>(marks, map, y0, y1, out);
      case PixelType::u16:
        return collect_rows<std::uint16_t>(marks, map, y0, y1, out);
      case PixelType::f32:
        return collect_rows<float>(marks, map, y0, y1, out);
    }
  };
  if (parallel)
    parallel(stripes, job);
  else
    for (int s = 0; s < stripes; ++s) job(s);
  std::size_t total = 0;
  for (const auto& p : parts) total += p.size();
  std::vector<RawCandidate> found;
  found.reserve(total);
  for (const auto& p : parts) found.insert(found.end(), p.begin(), p.end());
  return found;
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
