#include "harness.h"

#include "backends/backend.h"
#include "host/src/access.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <map>
#include <sstream>

namespace daa::test {

std::vector<std::string> all_backends() {
  std::vector<std::string> names;
  for (const auto& b : list_backends()) names.push_back(b.name);
  return names;
}

std::vector<std::string> backends_and_variants(const std::string& kernel) {
  std::vector<std::string> specs = all_backends();
  for (const auto& entry : detail::registry())
    for (const auto& option : entry.options)
      if (option.kernel == kernel)
        for (const auto& value : option.variants) specs.push_back(entry.name + "," + option.key + "=" + value);
  return specs;
}

std::string backend_of_spec(const std::string& spec) { return spec.substr(0, spec.find_first_of(":,")); }

std::string backend_test_name(const ::testing::TestParamInfo<std::string>& info) {
  std::string name = info.param;
  for (char& c : name)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return name;
}

std::vector<std::string> required_backends() {
  std::vector<std::string> names;
  const char* env = std::getenv("DAA_REQUIRE_BACKENDS");
  if (!env) return names;
  std::stringstream s(env);
  std::string item;
  while (std::getline(s, item, ','))
    if (!item.empty()) names.push_back(item);
  return names;
}

bool required(const std::string& backend) {
  const auto names = required_backends();
  return std::find(names.begin(), names.end(), backend) != names.end();
}

namespace {
std::map<std::string, std::string>& default_options() {
  static std::map<std::string, std::string> options;
  return options;
}
}  // namespace

void add_default_options(const std::string& backend, const std::string& options) {
  std::string& o = default_options()[backend];
  o += (o.empty() ? "" : ",") + options;
}

Context open(const std::string& spec) {
  const std::string name = backend_of_spec(spec);
  const auto it = default_options().find(name);
  return Context::open(it == default_options().end() ? spec : spec + "," + it->second);
}

void open_or_skip(const std::string& backend, std::optional<Context>& out) {
  try {
    out.emplace(open(backend));
  } catch (const Error& e) {
    if (required(backend_of_spec(backend))) {
      ADD_FAILURE() << "backend '" << backend << "' is listed in DAA_REQUIRE_BACKENDS but cannot run: " << e.what();
      return;
    }
    GTEST_SKIP() << "backend '" << backend << "' unavailable: " << e.what();
  }
}

std::uint64_t fresh_seed() {
  if (const char* env = std::getenv("DAA_TEST_SEED")) return std::strtoull(env, nullptr, 10);
  std::random_device rd;
  return (static_cast<std::uint64_t>(rd()) << 32) ^ rd();
}

HostImage random_image(PixelType type, int width, int height, std::mt19937_64& rng, int levels) {
  HostImage img(type, width, height);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      double v = unit(rng);
      if (levels > 0) v = std::floor(v * levels) / std::max(1, levels - 1);
      v = std::min(v, 1.0);
      switch (type) {
        case PixelType::u8:
          img.at<std::uint8_t>(x, y) = static_cast<std::uint8_t>(std::lround(v * 255));
          break;
        case PixelType::u16:
          img.at<std::uint16_t>(x, y) = static_cast<std::uint16_t>(std::lround(v * 65535));
          break;
        case PixelType::f32:
          img.at<float>(x, y) = static_cast<float>(levels > 0 ? v : v * 2.0 - 0.5);
          break;
      }
    }
  return img;
}

HostImage spotty_image(PixelType type, int width, int height, std::mt19937_64& rng) {
  std::vector<double> f(static_cast<std::size_t>(width) * height);
  std::normal_distribution<double> noise(0.0, 0.01);
  for (auto& v : f) v = 0.5 + noise(rng);
  std::uniform_real_distribution<double> ux(0, width), uy(0, height), us(0.7, 2.5), ua(0.1, 0.35);
  const int spots = std::max(1, width * height / 4000);
  for (int k = 0; k < spots; ++k) {
    const double cx = ux(rng), cy = uy(rng), s = us(rng), a = (k % 2 ? -1 : 1) * ua(rng);
    for (int y = std::max(0, int(cy - 4 * s)); y < std::min(height, int(cy + 4 * s) + 1); ++y)
      for (int x = std::max(0, int(cx - 4 * s)); x < std::min(width, int(cx + 4 * s) + 1); ++x)
        f[static_cast<std::size_t>(y) * width + x] +=
            a * std::exp(-((x - cx) * (x - cx) + (y - cy) * (y - cy)) / (2 * s * s));
  }
  HostImage img(type, width, height);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const double v = std::clamp(f[static_cast<std::size_t>(y) * width + x], 0.0, 1.0);
      switch (type) {
        case PixelType::u8:
          img.at<std::uint8_t>(x, y) = static_cast<std::uint8_t>(std::lround(v * 255));
          break;
        case PixelType::u16:
          img.at<std::uint16_t>(x, y) = static_cast<std::uint16_t>(std::lround(v * 65535));
          break;
        case PixelType::f32:
          img.at<float>(x, y) = static_cast<float>(v);
          break;
      }
    }
  return img;
}

Image poisoned(Context& ctx, PixelType type, int width, int height) {
  HostImage host(type, width, height);
  if (type == PixelType::f32) {
    float* p = static_cast<float*>(host.data());
    for (std::size_t i = 0; i < static_cast<std::size_t>(width) * height; ++i) p[i] = std::nanf("");
  } else {
    std::memset(host.data(), 0xA5, host.size_bytes());
  }
  Image img = ctx.create_image(type, width, height);
  // Poison bypasses upload's finiteness check on purpose: go through the backend directly.
  detail::backend_of(ctx).upload(host.view(), detail::buffer_of(img));
  return img;
}

std::string bit_difference(const HostImage& a, const HostImage& b) {
  if (a.type() != b.type() || a.width() != b.width() || a.height() != b.height()) return "shapes differ";
  const std::size_t ps = pixel_size(a.type());
  std::size_t count = 0;
  std::string first;
  for (int y = 0; y < a.height(); ++y)
    for (int x = 0; x < a.width(); ++x) {
      const auto* pa = a.row<unsigned char>(0) + (static_cast<std::size_t>(y) * a.width() + x) * ps;
      const auto* pb = b.row<unsigned char>(0) + (static_cast<std::size_t>(y) * b.width() + x) * ps;
      if (std::memcmp(pa, pb, ps) != 0) {
        if (count == 0) {
          std::ostringstream s;
          s << "first difference at (" << x << ", " << y << "): ";
          switch (a.type()) {
            case PixelType::u8:
              s << int(*pa) << " vs " << int(*pb);
              break;
            case PixelType::u16:
              s << *reinterpret_cast<const std::uint16_t*>(pa) << " vs " << *reinterpret_cast<const std::uint16_t*>(pb);
              break;
            case PixelType::f32:
              s << *reinterpret_cast<const float*>(pa) << " vs " << *reinterpret_cast<const float*>(pb);
              break;
          }
          first = s.str();
        }
        ++count;
      }
    }
  return count == 0 ? "" : first + " (" + std::to_string(count) + " pixels differ)";
}

std::string trace(const std::string& backend, std::uint64_t seed, const std::string& what) {
  return "backend=" + backend + " seed=" + std::to_string(seed) + " (replay: DAA_TEST_SEED=" + std::to_string(seed) +
         ")" + (what.empty() ? "" : " " + what);
}

std::vector<std::pair<int, int>> odd_sizes() {
  return {{1, 1}, {1, 37}, {53, 1}, {2, 2}, {5, 3}, {17, 13}, {64, 64}, {127, 61}, {257, 131}};
}

}  // namespace daa::test
