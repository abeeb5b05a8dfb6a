#include "frame_source.h"

#include <glob.h>
#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <random>
#include <sstream>

#include "cli_util.h"

namespace daa::cli {

const char* kSynthSpecHelp =
    "  synth:KEY=VALUE,...  a generated sky sequence with ground truth. Keys (defaults):\n"
    "    frames (30), seed (1), width (640), height (480), type (u8|u16), targets (4),\n"
    "    sbr (random, or every target at this SBR), sigma (1.5), polarity (mixed|dark|bright),\n"
    "    horizon (0.8), tilt (0), clouds (0.5), noise (0.004), dead (8), dx, dy, rot (camera\n"
    "    motion per frame: px, px, rad; 0)\n";

const char* to_string(Sensor sensor) {
  switch (sensor) {
    case Sensor::synthetic:
      return "synthetic";
    case Sensor::visible:
      return "visible";
    case Sensor::ir:
      return "ir";
  }
  return "?";
}

Sensor parse_sensor(const std::string& name) {
  for (const Sensor s : {Sensor::synthetic, Sensor::visible, Sensor::ir})
    if (name == to_string(s)) return s;
  throw UsageError("--sensor = '" + name + "' is not one of synthetic, visible, ir");
}

namespace {

HostImage to_grey(const cv::Mat& m) {
  cv::Mat g;
  if (m.channels() == 3)
    cv::cvtColor(m, g, cv::COLOR_BGR2GRAY);
  else if (m.channels() == 4)
    cv::cvtColor(m, g, cv::COLOR_BGRA2GRAY);
  else
    g = m;
  if (g.depth() != CV_8U && g.depth() != CV_16U) g.convertTo(g, CV_8U);
  HostImage h(g.depth() == CV_16U ? PixelType::u16 : PixelType::u8, g.cols, g.rows);
  const std::size_t row = static_cast<std::size_t>(g.cols) * g.elemSize();
  for (int y = 0; y < g.rows; ++y) std::memcpy(static_cast<unsigned char*>(h.data()) + y * row, g.ptr(y), row);
  return h;
}

// Colour, not grey in three channels: thermal video is stored as three equal channels, so a
// frame is colour when its channels differ by more than codec noise (mean largest difference
// over a sparse grid above 3 grey levels).
bool is_colour(const cv::Mat& m) {
  if (m.channels() < 3 || m.depth() != CV_8U) return false;
  double sum = 0;
  long n = 0;
  for (int y = 0; y < m.rows; y += 4)
    for (int x = 0; x < m.cols; x += 4) {
      const unsigned char* p = m.ptr<unsigned char>(y) + static_cast<std::size_t>(x) * m.channels();
      sum += std::max({std::abs(p[0] - p[1]), std::abs(p[1] - p[2]), std::abs(p[0] - p[2])});
      ++n;
    }
  return n > 0 && sum / static_cast<double>(n) > 3.0;
}

class VideoSource : public FrameSource {
 public:
  explicit VideoSource(const std::string& path) {
    name_ = path;
    std::error_code ec;
    if (!std::filesystem::exists(path, ec))
      throw Error(ErrorCategory::io, "cannot open video '" + path + "': no such file");
    // OpenCV would probe every capture backend on a folder (GStreamer, then camera drivers).
    if (!std::filesystem::is_regular_file(path, ec))
      throw Error(ErrorCategory::io, "cannot open video '" + path + "': not a file");
    // Only the backends that read files: with CAP_ANY OpenCV also asks camera drivers, and
    // gphoto2 lists every USB device looking for a camera and keeps the lists (LeakSanitizer
    // under the cli_args fuzzer: 2,505 of them in 12,494 runs).
    for (const int api : {cv::CAP_FFMPEG, cv::CAP_OPENCV_MJPEG, cv::CAP_GSTREAMER})
      if (cap_.open(path, api)) break;
    if (!cap_.isOpened()) throw Error(ErrorCategory::io, "cannot open video '" + path + "' (OpenCV VideoCapture)");
    const double n = cap_.get(cv::CAP_PROP_FRAME_COUNT);
    count_ = n > 0 && n < 1e9 ? static_cast<int>(n) : 0;
    // The first frame is read now, for sensor(); next() hands it out (or reports it missing).
    if (!cap_.read(first_)) first_.release();
    colour_ = !first_.empty() && is_colour(first_);
  }
  bool next(HostImage& frame) override {
    cv::Mat m;
    if (pos_ == 0 && !first_.empty())
      m = std::move(first_);
    else if (pos_ == 0 || !cap_.read(m))
      m.release();
    if (m.empty()) {
      if (count_ > 0 && pos_ < count_)
        throw Error(ErrorCategory::io, "video '" + name_ + "' ended early: frame " + std::to_string(pos_) +
                                           " cannot be read, the file announces " + std::to_string(count_) + " frames");
      return false;
    }
    frame = to_grey(m);
    ++pos_;
    return true;
  }
  int frame_count() const override { return count_; }
  int position() const override { return pos_; }
  Sensor sensor() const override { return colour_ ? Sensor::visible : Sensor::ir; }

 private:
  cv::VideoCapture cap_;
  cv::Mat first_;
  bool colour_ = false;
  int count_ = 0, pos_ = 0;
};

class SequenceSource : public FrameSource {
 public:
  SequenceSource(const std::string& pattern, std::vector<std::string> files) : files_(std::move(files)) {
    name_ = pattern;
    if (files_.empty()) throw Error(ErrorCategory::io, "image sequence '" + pattern + "' matches no file");
    // Only a file read_image takes (format and size, from its header) reaches a decoder;
    // anything else: next() says so, naming the frame.
    cv::Mat first;
    try {
      check_image_file(files_[0]);
      first = cv::imread(files_[0], cv::IMREAD_UNCHANGED);
    } catch (const Error&) {
    }
    colour_ = !first.empty() && is_colour(first);
  }
  bool next(HostImage& frame) override {
    if (pos_ >= static_cast<int>(files_.size())) return false;
    try {
      frame = read_image(files_[pos_]);
    } catch (const Error& e) {
      throw Error(e.category(), "image sequence '" + name_ + "' frame " + std::to_string(pos_) + ": " + e.what());
    }
    ++pos_;
    return true;
  }
  int frame_count() const override { return static_cast<int>(files_.size()); }
  int position() const override { return pos_; }
  Sensor sensor() const override { return colour_ ? Sensor::visible : Sensor::ir; }

 private:
  std::vector<std::string> files_;
  bool colour_ = false;
  int pos_ = 0;
};

// Renders each frame when it is asked for: holding the scene's frames would keep one frame's
// bytes per frame read (1.3 GB of RSS for 1,000 frames of 1280x1024).
class SynthSource : public FrameSource {
 public:
  explicit SynthSource(const std::string& spec) : scene_(plan_synth(parse_synth_spec(spec))) { name_ = spec; }
  bool next(HostImage& frame) override {
    if (pos_ >= scene_.config.frames) return false;
    frame = scene_.render_frame(pos_++);
    return true;
  }
  int frame_count() const override { return scene_.config.frames; }
  int position() const override { return pos_; }
  const SynthScene* scene() const override { return &scene_; }
  Sensor sensor() const override { return Sensor::synthetic; }

 private:
  SynthScene scene_;  // planned only: targets, truth, dead pixels; no frames
  int pos_ = 0;
};

// A sequence pattern holds exactly one integer conversion, %d or %0Nd (and %% for a literal
// percent): anything else would hand snprintf a format the int argument does not match (the
// fuzzer found %s reading through a bad pointer).
bool one_int_conversion(const std::string& pattern) {
  int conversions = 0;
  for (std::size_t i = 0; i < pattern.size(); ++i) {
    if (pattern[i] != '%') continue;
    if (i + 1 < pattern.size() && pattern[i + 1] == '%') {
      ++i;
      continue;
    }
    std::size_t j = i + 1;
    while (j < pattern.size() && std::isdigit(static_cast<unsigned char>(pattern[j])) && j - i <= 3) ++j;
    if (j >= pattern.size() || pattern[j] != 'd') return false;
    ++conversions;
    i = j;
  }
  return conversions == 1;
}

std::vector<std::string> printf_files(const std::string& pattern) {
  std::vector<std::string> files;
  if (!one_int_conversion(pattern)) return files;
  auto name = [&](int i) {
    char buf[4096];
    std::snprintf(buf, sizeof buf, pattern.c_str(), i);
    return std::string(buf);
  };
  int start = -1;
  for (int i = 0; i < 10000 && start < 0; ++i)
    if (std::filesystem::exists(name(i))) start = i;
  if (start < 0) return files;
  for (int i = start; std::filesystem::exists(name(i)); ++i) files.push_back(name(i));
  return files;
}

std::vector<std::string> glob_files(const std::string& pattern) {
  std::vector<std::string> files;
  glob_t g{};
  if (::glob(pattern.c_str(), 0, nullptr, &g) == 0)
    for (std::size_t i = 0; i < g.gl_pathc; ++i) files.emplace_back(g.gl_pathv[i]);
  ::globfree(&g);
  std::sort(files.begin(), files.end());
  return files;
}

}  // namespace

std::unique_ptr<FrameSource> FrameSource::open(const std::string& input) {
  if (input.rfind("synth:", 0) == 0) return std::make_unique<SynthSource>(input);
  if (input.find('%') != std::string::npos) return std::make_unique<SequenceSource>(input, printf_files(input));
  if (input.find_first_of("*?[") != std::string::npos)
    return std::make_unique<SequenceSource>(input, glob_files(input));
  const std::string ext = std::filesystem::path(input).extension().string();
  for (const char* e : {".png", ".tif", ".tiff", ".pgm", ".ppm", ".jpg", ".jpeg"})
    if (ext == e) return std::make_unique<SequenceSource>(input, std::vector<std::string>{input});
  return std::make_unique<VideoSource>(input);
}

SynthConfig parse_synth_spec(const std::string& spec) {
  SynthConfig c;
  c.width = 640;
  c.height = 480;
  c.frames = 30;
  c.targets = 4;
  double sbr = 0, sigma = 1.5;
  std::string polarity = "mixed";
  std::stringstream ss(spec.substr(6));
  std::string item;
  auto bad = [&](const std::string& why) {
    throw Error(ErrorCategory::invalid_argument, "input '" + spec + "': " + why);
  };
  while (std::getline(ss, item, ',')) {
    if (item.empty()) continue;
    const auto eq = item.find('=');
    if (eq == std::string::npos) bad("'" + item + "' is not KEY=VALUE");
    const std::string k = item.substr(0, eq), v = item.substr(eq + 1);
    auto num = [&]() { return parse_double("synth " + k, v); };
    auto integer = [&]() { return parse_int("synth " + k, v); };
    auto seed = [&]() {  // strict: std::stoull would take "-1", "7x" and throw its own errors
      errno = 0;
      char* end = nullptr;
      const unsigned long long s = std::strtoull(v.c_str(), &end, 10);
      if (v.empty() || !std::isdigit(static_cast<unsigned char>(v[0])) || *end != '\0' || errno == ERANGE)
        bad("seed = '" + v + "' is not an unsigned 64-bit integer [0, 18446744073709551615]");
      return static_cast<std::uint64_t>(s);
    };
    if (k == "frames")
      c.frames = integer();
    else if (k == "seed")
      c.seed = seed();
    else if (k == "width")
      c.width = integer();
    else if (k == "height")
      c.height = integer();
    else if (k == "type")
      c.type = v == "u16" ? PixelType::u16 : v == "u8" ? PixelType::u8 : (bad("type must be u8 or u16"), PixelType::u8);
    else if (k == "targets")
      c.targets = integer();
    else if (k == "sbr")
      sbr = num();
    else if (k == "sigma")
      sigma = num();
    else if (k == "polarity")
      polarity = v;
    else if (k == "horizon")
      c.horizon = num();
    else if (k == "tilt")
      c.horizon_tilt = num();
    else if (k == "clouds")
      c.clouds = num();
    else if (k == "noise")
      c.noise = num();
    else if (k == "dead")
      c.dead_pixels = integer();
    else if (k == "dx")
      c.camera_dx = num();
    else if (k == "dy")
      c.camera_dy = num();
    else if (k == "rot")
      c.camera_rotation = num();
    else
      bad("unknown key '" + k + "'");
  }
  if (polarity != "mixed" && polarity != "dark" && polarity != "bright") bad("polarity must be mixed, dark or bright");
  if (sbr > 0 || polarity != "mixed" || sigma != 1.5) {
    // Explicit targets: in the sky, moving 0.5-3 px per frame, staying inside the sky box.
    if (c.targets < 0 || c.targets > 1000) bad("targets must be in [0, 1000]");
    std::mt19937_64 rng(c.seed * 7919 + 17);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const double top = 0.08 * c.height, bottom = std::min(c.horizon, 1.0) * c.height - 0.1 * c.height;
    const double left = 0.06 * c.width, right = 0.94 * c.width;
    if (bottom <= top + 10) bad("no room for targets above the horizon");
    for (int i = 0; i < c.targets; ++i) {
      SynthTarget t;
      t.polarity = polarity == "dark"     ? Polarity::dark
                   : polarity == "bright" ? Polarity::bright
                                          : (i % 2 ? Polarity::bright : Polarity::dark);
      t.sigma = sigma;
      t.sbr = sbr > 0 ? sbr : 1.15 + 0.5 * u(rng);
      for (int tries = 0; tries < 100; ++tries) {
        const double speed = 0.5 + 2.5 * u(rng), heading = 2 * M_PI * u(rng);
        t.vx = speed * std::cos(heading);
        t.vy = speed * std::sin(heading);
        t.x = left + (right - left) * u(rng);
        t.y = top + (bottom - top) * u(rng);
        const double ex = t.x + t.vx * (c.frames - 1), ey = t.y + t.vy * (c.frames - 1);
        if (ex > left && ex < right && ey > top && ey < bottom) break;
        if (tries == 99) t.vx = t.vy = 0.0;
      }
      c.target_list.push_back(t);
    }
  }
  return c;
}

GroundTruth truth_of(const SynthScene& scene) {
  GroundTruth g;
  g.frames = scene.config.frames;
  g.width = scene.config.width;
  g.height = scene.config.height;
  for (const SynthTruth& t : scene.truth) {
    if (!t.visible) continue;
    TruthEntry e;
    e.frame = t.frame;
    e.id = t.id;
    e.x = t.x;
    e.y = t.y;
    e.sbr = t.sbr;
    g.truth.push_back(e);
  }
  return g;
}

std::vector<std::string> expand_short_output(const std::vector<std::string>& argv) {
  std::vector<std::string> r;
  for (const auto& a : argv) r.push_back(a == "-o" ? "--output" : a);
  return r;
}

}  // namespace daa::cli
