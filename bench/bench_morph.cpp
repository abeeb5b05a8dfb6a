// bench/bench_morph.cpp - K1 on every backend, and its peers: OpenCV erode/dilate with line
// kernels on the image padded by 2w replicated pixels (CPU, and OpenCL through cv::UMat),
// and a plain single-threaded separable loop. Floor: read the frame once, write both maps once.
#include <cstdlib>
#include <opencv2/core.hpp>
#include <opencv2/core/ocl.hpp>
#include <opencv2/imgproc.hpp>

#include "bench_common.h"

namespace daa::bench {

namespace {

int cv_type(PixelType t) {
  switch (t) {
    case PixelType::u8:
      return CV_8U;
    case PixelType::u16:
      return CV_16U;
    case PixelType::f32:
      return CV_32F;
  }
  return CV_8U;
}

cv::Mat as_mat(const HostImage& im) {
  return cv::Mat(im.height(), im.width(), cv_type(im.type()), const_cast<void*>(im.data()));
}

// SPEC's cross-check, as OpenCV users would write it: pad once by 2w (replicate), line
// openings and closings with 1 x (2w+1) and (2w+1) x 1 kernels, crop, combine.
template <class M>
void opencv_tophat(const M& src, M& bright, M& dark, int w) {
  M pad, t, oh, ov, ch, cv_, open, close, oc, cc;
  cv::copyMakeBorder(src, pad, 2 * w, 2 * w, 2 * w, 2 * w, cv::BORDER_REPLICATE);
  const cv::Mat kh = cv::Mat::ones(1, 2 * w + 1, CV_8U), kv = cv::Mat::ones(2 * w + 1, 1, CV_8U);
  cv::erode(pad, t, kh);
  cv::dilate(t, oh, kh);
  cv::erode(pad, t, kv);
  cv::dilate(t, ov, kv);
  cv::dilate(pad, t, kh);
  cv::erode(t, ch, kh);
  cv::dilate(pad, t, kv);
  cv::erode(t, cv_, kv);
  const cv::Rect crop(2 * w, 2 * w, src.cols, src.rows);
  cv::max(oh(crop), ov(crop), open);
  cv::min(ch(crop), cv_(crop), close);
  cv::subtract(src, open, bright);
  cv::subtract(close, src, dark);
}

// The plain loop: per row and per column a window min then a window max (and the reverse),
// reading the once-padded image; single thread, no tricks.
template <class T>
void plain_morph(const HostImage& in, HostImage& bright, HostImage& dark, int w) {
  const int W = in.width(), H = in.height();
  std::vector<T> open(std::size_t(W) * H), close(open.size());
  std::vector<T> p(W + 4 * w), mn(W + 2 * w), mx(W + 2 * w);
  for (int y = 0; y < H; ++y) {  // rows
    const T* row = in.row<T>(y);
    for (int k = 0; k < W + 4 * w; ++k) p[k] = row[std::clamp(k - 2 * w, 0, W - 1)];
    for (int k = 0; k < W + 2 * w; ++k) {
      T a = p[k], b = p[k];
      for (int j = 1; j <= 2 * w; ++j) a = std::min(a, p[k + j]), b = std::max(b, p[k + j]);
      mn[k] = a, mx[k] = b;
    }
    for (int x = 0; x < W; ++x) {
      T a = mn[x], b = mx[x];
      for (int i = 1; i <= 2 * w; ++i) a = std::max(a, mn[x + i]), b = std::min(b, mx[x + i]);
      open[std::size_t(y) * W + x] = a, close[std::size_t(y) * W + x] = b;
    }
  }
  // columns: the same on rows of rows, r in [-w, H-1+w] for the inner window
  std::vector<T> vmn(std::size_t(W) * (H + 2 * w)), vmx(vmn.size());
  for (int r = 0; r < H + 2 * w; ++r) {
    T* a = &vmn[std::size_t(r) * W];
    T* b = &vmx[std::size_t(r) * W];
    const T* first = in.row<T>(std::clamp(r - 2 * w, 0, H - 1));
    for (int x = 0; x < W; ++x) a[x] = b[x] = first[x];
    for (int j = 1; j <= 2 * w; ++j) {
      const T* src = in.row<T>(std::clamp(r - 2 * w + j, 0, H - 1));
      for (int x = 0; x < W; ++x) a[x] = std::min(a[x], src[x]), b[x] = std::max(b[x], src[x]);
    }
  }
  for (int y = 0; y < H; ++y) {
    const T* I = in.row<T>(y);
    T* ob = bright.row<T>(y);
    T* od = dark.row<T>(y);
    for (int x = 0; x < W; ++x) {
      T ov = vmn[std::size_t(y) * W + x], cv = vmx[std::size_t(y) * W + x];
      for (int i = 1; i <= 2 * w; ++i)
        ov = std::max(ov, vmn[std::size_t(y + i) * W + x]), cv = std::min(cv, vmx[std::size_t(y + i) * W + x]);
      const T o = std::max(open[std::size_t(y) * W + x], ov);
      const T c = std::min(close[std::size_t(y) * W + x], cv);
      ob[x] = static_cast<T>(I[x] - o);
      od[x] = static_cast<T>(c - I[x]);
    }
  }
}

// OpenCV's default OpenCL device filter asks for a GPU; on a CPU-only OpenCL platform (PoCL)
// it then makes no context and cv::UMat silently runs its CPU code. Unless the user chose a
// device (OPENCV_OPENCL_DEVICE), ask for the CPU device when no platform has a GPU: the same
// PoCL device our opencl backend uses. Must run before OpenCV first touches OpenCL.
void choose_opencv_ocl_device() {
  static bool done = false;
  if (done) return;
  done = true;
  if (std::getenv("OPENCV_OPENCL_DEVICE") || !cv::ocl::haveOpenCL()) return;
  std::vector<cv::ocl::PlatformInfo> platforms;
  cv::ocl::getPlatfomsInfo(platforms);
  bool gpu = false;
  for (auto& p : platforms)
    for (int i = 0; i < p.deviceNumber(); ++i) {
      cv::ocl::Device d;
      p.getDevice(d, i);
      gpu |= d.type() == cv::ocl::Device::TYPE_GPU || d.type() == cv::ocl::Device::TYPE_DGPU ||
             d.type() == cv::ocl::Device::TYPE_IGPU;
    }
  if (!gpu) setenv("OPENCV_OPENCL_DEVICE", ":CPU:", 0);
}

}  // namespace

void plain_tophat(const HostImage& in, HostImage& b, HostImage& d, int w) {
  switch (in.type()) {
    case PixelType::u8:
      return plain_morph<std::uint8_t>(in, b, d, w);
    case PixelType::u16:
      return plain_morph<std::uint16_t>(in, b, d, w);
    case PixelType::f32:
      return plain_morph<float>(in, b, d, w);
  }
}

namespace {
json match_json(bool have_truth, bool same) { return have_truth ? json{{"matches_reference", same}} : json(nullptr); }

}  // namespace

void bench_morph(Run& run, std::map<std::string, OpenContext>& ctxs, const FrameSize& size, PixelType type,
                 const Frames& frames) {
  const Options& opt = run.options();
  choose_opencv_ocl_device();
  const MorphParams mp{};
  const json params{{"w", mp.w}};
  const double px = double(size.width) * size.height;
  const double floor = 3.0 * px * double(pixel_size(type));  // read I once, write M+ and M- once
  const std::string truth = truth_backend(ctxs);
  HostImage ref_b, ref_d;  // the truth backend's maps (checks for the others and the peers)

  for (const auto& name : ordered_backends(ctxs)) {
    auto& oc = ctxs.at(name);
    Record r = make_record("morph", name, size, type, params);
    r.work = px / 1e6;
    r.work_unit = "Mpixel";
    r.floor_bytes = floor;
    const std::string what = "morph " + name + " " + to_string(type) + " " + size.label;
    measure_backend(run, oc, r, what, [&](Context& ctx, Record& r) {
      MemoryProbe probe(&ctx);
      HostImage hb(type, size.width, size.height), hd(type, size.width, size.height);
      Image in = ctx.create_image(type, size.width, size.height);
      Image b = ctx.create_image(type, size.width, size.height);
      Image d = ctx.create_image(type, size.width, size.height);
      const Timing t = measure(opt, [&] {
        const auto t0 = clock::now();
        ctx.upload(frames.frame.view(), in);
        const auto t1 = clock::now();
        ctx.morph(in, b, d, mp);
        const double dev = ms_since(t1);
        ctx.download(b, hb.view());
        ctx.download(d, hd.view());
        return Sample{dev, ms_since(t0)};
      });
      r.timing = t;
      r.first_run = first_run_json(oc, std::nullopt, t.first_call_ms);
      r.memory = probe.finish(bytes_of(hb) + bytes_of(hd));
      if (name == truth) {
        ref_b = std::move(hb);
        ref_d = std::move(hd);
      } else {
        r.accuracy = match_json(!ref_b.empty(), !ref_b.empty() && same_pixels(ref_b, hb) && same_pixels(ref_d, hd));
      }
    });
  }

  // ---- peers
  const bool have_truth = !ref_b.empty();
  if (wants_peer(opt, "opencv")) {
    Record r = make_record("morph", "opencv-cpu", size, type, params);
    r.peer = true;
    r.work = px / 1e6;
    r.work_unit = "Mpixel";
    r.floor_bytes = floor;
    r.device = {{"name", "OpenCV " CV_VERSION " CPU (" + std::to_string(cv::getNumThreads()) + " threads)"},
                {"vendor", "OpenCV"},
                {"driver", CV_VERSION},
                {"type", "cpu"}};
    const std::string what = "morph peer opencv-cpu " + std::string(to_string(type)) + " " + size.label;
    measure_peer(run, r, what, [&](Record& r) {
      MemoryProbe probe(nullptr);
      const cv::Mat src = as_mat(frames.frame);
      cv::Mat b, d;
      const Timing t = measure(opt, [&] {
        const auto t0 = clock::now();
        opencv_tophat(src, b, d, mp.w);
        const double ms = ms_since(t0);
        return Sample{ms, ms};
      });
      r.timing = t;
      r.first_run = {{"context_open_ms", nullptr}, {"plan_ms", nullptr}, {"first_call_ms", t.first_call_ms}};
      r.memory = probe.finish(b.total() * b.elemSize() * 2);
      bool same = have_truth;
      if (have_truth)
        same = cv::norm(b, as_mat(ref_b), cv::NORM_INF) == 0 && cv::norm(d, as_mat(ref_d), cv::NORM_INF) == 0;
      r.accuracy = match_json(have_truth, same);
    });
  }
  if (wants_peer(opt, "opencv-ocl")) {
    Record r = make_record("morph", "opencv-ocl", size, type, params);
    r.peer = true;
    r.work = px / 1e6;
    r.work_unit = "Mpixel";
    r.floor_bytes = floor;
    const std::string what = "morph peer opencv-ocl " + std::string(to_string(type)) + " " + size.label;
    measure_peer(run, r, what, [&](Record& r) {
      if (cv::ocl::haveOpenCL()) cv::ocl::setUseOpenCL(true);
      if (!cv::ocl::haveOpenCL()) {
        r.status = "unavailable";
        r.error = "cv::ocl::haveOpenCL() is false (no OpenCL platform for OpenCV)";
      } else if (!cv::ocl::useOpenCL() || cv::ocl::Context::getDefault().ndevices() == 0) {
        // without a context cv::UMat runs the CPU code: that is no OpenCL measurement
        const char* env = std::getenv("OPENCV_OPENCL_DEVICE");
        r.status = "unavailable";
        r.error = "OpenCV made no OpenCL context (OPENCV_OPENCL_DEVICE='" + std::string(env ? env : "") + "')";
      } else {
        const cv::ocl::Device& dev = cv::ocl::Device::getDefault();
        r.device = {{"name", dev.name()},
                    {"vendor", dev.vendorName()},
                    {"driver", dev.driverVersion()},
                    {"type", dev.isNVidia() || dev.type() == cv::ocl::Device::TYPE_GPU ? "gpu" : "cpu"}};
        MemoryProbe probe(nullptr);
        const cv::Mat src = as_mat(frames.frame);
        cv::UMat usrc, ub, ud;
        cv::Mat b, d;
        const Timing t = measure(opt, [&] {
          const auto t0 = clock::now();
          src.copyTo(usrc);
          cv::ocl::finish();
          const auto t1 = clock::now();
          opencv_tophat(usrc, ub, ud, mp.w);
          cv::ocl::finish();  // OpenCV queues asynchronously: the device time ends here
          const double devms = ms_since(t1);
          ub.copyTo(b);
          ud.copyTo(d);
          return Sample{devms, ms_since(t0)};
        });
        r.timing = t;
        r.first_run = {{"context_open_ms", nullptr}, {"plan_ms", nullptr}, {"first_call_ms", t.first_call_ms}};
        r.memory = probe.finish(b.total() * b.elemSize() * 2);
        bool same = have_truth;
        if (have_truth)
          same = cv::norm(b, as_mat(ref_b), cv::NORM_INF) == 0 && cv::norm(d, as_mat(ref_d), cv::NORM_INF) == 0;
        r.accuracy = match_json(have_truth, same);
      }
    });
  }
  if (wants_peer(opt, "loop")) {
    Record r = make_record("morph", "plain-loop", size, type, params);
    r.peer = true;
    r.work = px / 1e6;
    r.work_unit = "Mpixel";
    r.floor_bytes = floor;
    r.device = {{"name", "single-threaded separable C++ loop"}, {"vendor", ""}, {"driver", ""}, {"type", "cpu"}};
    const std::string what = "morph peer plain-loop " + std::string(to_string(type)) + " " + size.label;
    measure_peer(run, r, what, [&](Record& r) {
      MemoryProbe probe(nullptr);
      HostImage b(type, size.width, size.height), d(type, size.width, size.height);
      const Timing t = measure(opt, [&] {
        const auto t0 = clock::now();
        plain_tophat(frames.frame, b, d, mp.w);
        const double ms = ms_since(t0);
        return Sample{ms, ms};
      });
      r.timing = t;
      r.first_run = {{"context_open_ms", nullptr}, {"plan_ms", nullptr}, {"first_call_ms", t.first_call_ms}};
      r.memory = probe.finish(bytes_of(b) + bytes_of(d));
      r.accuracy = match_json(have_truth, have_truth && same_pixels(b, ref_b) && same_pixels(d, ref_d));
    });
  }
}

}  // namespace daa::bench
