// host/src/pipeline.cpp - the K1 -> K2 -> K3 frame pipeline and the frame stream.
#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <optional>
#include <thread>

#include "../../backends/reference/reference.h"
#include "context_state.h"
#include "daa/context.h"
#include "validate.h"

namespace daa {

namespace {
double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// The one K1 -> K2 -> K3 pipeline, on every backend. Every buffer is made when the plan is
// made (K2's candidate list at its bound, so the budget is known before the first frame; a
// stream's second frame buffer at its first frame); per frame only K3's small buffers come and
// go, and only candidates and fits come back.
//
// A frame above the backend's largest kernel buffer (Limits::max_window_bytes) is run in row
// bands: a band holds its core rows plus a halo of max(q + 2w, r) rows on each cut side (K1 is
// exact 2w rows inside the band, K2's window of a core pixel reaches q rows further, K3's
// window r rows; at the frame's own top and bottom the band edge is the image edge). Each band
// keeps its top-n core candidates per polarity with their fits; the bands' lists are merged in
// SPEC order and cut to n, so the result equals the unbanded one.
//
// Streams: where the backend uploads on a second queue (Backend::uploads_concurrently), two
// threads: the uploader copies frame N+1 into the free one of two frame buffers while the
// computer runs frame N from the other; results in submission order. Elsewhere each frame is
// completed inside submit().
class HostPipeline final : public detail::PipelineImpl {
  using clock = std::chrono::steady_clock;
  struct Found {
    detail::RawCandidate c;
    Fit fit;
  };
  struct Task {
    ConstImageView frame;
    const detail::Buffer* mask = nullptr;
    std::promise<FrameResult> promise;
    int slot = -1;  // the frame buffer it was uploaded to (-1: banded, uploaded in compute)
    double upload_ms = 0;
  };

 public:
  HostPipeline(detail::Backend& backend, const PipelineConfig& cfg) : be_(backend) {
    config = cfg;
    templates_ = detail::make_fit_templates(cfg.fit);
    plan_ = be_.make_fit_plan(templates_);  // a few KB, not per pixel: outside the budget
    const std::size_t before = be_.memory().current;
    const std::size_t row = be_.row_pitch(cfg.type, cfg.width);
    const int q = cfg.select.radius;
    const long long list_rows = be_.select_max_rows(cfg.width, q);
    band_rows_ = cfg.height;
    if (row * cfg.height > be_.limits().max_window_bytes || list_rows < cfg.height) {
      halo_ = std::max(q + 2 * cfg.morph.w, cfg.fit.r);
      const long long fit_rows = std::min(static_cast<long long>(be_.limits().max_window_bytes / row), list_rows);
      band_rows_ = static_cast<int>(std::min<long long>(fit_rows - 2LL * halo_, cfg.height));
      if (band_rows_ < 1)
        throw Error(be_.limits().window_error, be_.name() + ": a pipeline band of one " + std::to_string(cfg.width) +
                                                   "-pixel row plus the " + std::to_string(2 * halo_) + "-row halo (" +
                                                   std::to_string(row * (1 + 2 * halo_)) +
                                                   " bytes) exceeds the device's " + be_.limits().window_limit +
                                                   " of " + std::to_string(be_.limits().max_window_bytes) + " bytes");
    }
    alloc_rows_ = std::min(cfg.height, band_rows_ + 2 * halo_);
    slots_[0] = be_.allocate(cfg.type, cfg.width, alloc_rows_);
    bright_ = be_.allocate(cfg.type, cfg.width, alloc_rows_);
    dark_ = be_.allocate(cfg.type, cfg.width, alloc_rows_);
    if (banded()) band_mask_ = be_.allocate(PixelType::u8, cfg.width, alloc_rows_);
    args_ = detail::make_select_args(cfg.type, cfg.select);
    be_.reserve_select(cfg.width, alloc_rows_, q);
    beyond_ = be_.memory().current - before - slots_[0]->bytes();
  }

  ~HostPipeline() override {
    {
      std::lock_guard<std::mutex> lock(queue_mutex_);
      stop_ = true;
    }
    queue_cv_.notify_all();
    // Both stages run what is queued, then stop: the uploader first, then the computer.
    if (uploader_.joinable()) uploader_.join();
    {
      std::lock_guard<std::mutex> lock(queue_mutex_);
      uploads_done_ = true;
    }
    queue_cv_.notify_all();
    if (computer_.joinable()) computer_.join();
  }

  FrameResult run(ConstImageView frame, const detail::Buffer* mask) override {
    // slots_[0] is also a stream's buffer: taking it first makes a run() among streamed frames
    // wait for it instead of corrupting a frame.
    {
      std::unique_lock<std::mutex> lock(queue_mutex_);
      slot_cv_.wait(lock, [this] { return !slot_busy_[0]; });
      slot_busy_[0] = true;
    }
    struct Release {
      HostPipeline* p;
      ~Release() { p->release(0); }
    } release_slot{this};
    std::lock_guard<std::mutex> lock(exec_mutex_);
    return run_now(frame, mask);
  }

  std::future<FrameResult> submit(ConstImageView frame, const detail::Buffer* mask) override {
    if (!be_.uploads_concurrently()) return PipelineImpl::submit(frame, mask);
    Task task;
    task.frame = frame;
    task.mask = mask;
    std::future<FrameResult> f = task.promise.get_future();
    {
      std::lock_guard<std::mutex> lock(queue_mutex_);
      if (!uploader_.joinable()) {
        if (!banded() && !slots_[1]) slots_[1] = be_.allocate(config.type, config.width, config.height);
        uploader_ = std::thread([this] { upload_stage(); });
        computer_ = std::thread([this] { compute_stage(); });
      }
      queue_.push_back(std::move(task));
      ++pending_;
    }
    queue_cv_.notify_all();
    return f;
  }

  void finish() override {
    std::unique_lock<std::mutex> lock(queue_mutex_);
    done_cv_.wait(lock, [this] { return pending_ == 0; });
  }

  std::size_t device_bytes_beyond_input() const override { return beyond_; }

 private:
  bool banded() const { return band_rows_ < config.height; }

  static ConstImageView rows_of(ConstImageView v, int b0, int b1) {
    return ConstImageView(static_cast<const unsigned char*>(v.data) + pixel_size(v.type) * v.stride * b0, v.type,
                          v.width, b1 - b0, v.stride);
  }

  // Consecutive stage times on one clock: each lap starts where the last one ended, so the
  // stages add up to the total (nothing between two stages goes unmeasured).
  class Laps {
   public:
    double next() {
      const auto now = clock::now();
      const double ms = std::chrono::duration<double, std::milli>(now - last_).count();
      last_ = now;
      return ms;
    }

   private:
    clock::time_point last_ = clock::now();
  };

  // One frame, band by band (one band when it fits).
  FrameResult run_now(ConstImageView frame, const detail::Buffer* mask) {
    FrameResult out;
    Laps laps;
    std::vector<Found> found[2];  // bright, dark
    for (int y0 = 0; y0 < config.height; y0 += band_rows_) {
      const int y1 = std::min(config.height, y0 + band_rows_);
      const int b0 = std::max(0, y0 - halo_), b1 = std::min(config.height, y1 + halo_);
      slots_[0]->height = b1 - b0;
      be_.upload(rows_of(frame, b0, b1), *slots_[0]);
      out.times.upload_ms += laps.next();
      process_band(*slots_[0], mask, y0, y1, b0, b1, found, out.times, laps);
    }
    merge(found, out);
    out.times.merge_ms += laps.next();
    out.times.total_ms =
        out.times.upload_ms + out.times.morph_ms + out.times.select_ms + out.times.fit_ms + out.times.merge_ms;
    return out;
  }

  // K1 -> K2 -> K3 on rows [b0, b1) held in `frame`, keeping the candidates of core rows
  // [y0, y1) (the band's top n per polarity) with their fits.
  void process_band(detail::Buffer& frame, const detail::Buffer* mask, int y0, int y1, int b0, int b1,
                    std::vector<Found> (&found)[2], StageTimes& times, Laps& laps) {
    bright_->height = dark_->height = b1 - b0;
    be_.morph(frame, *bright_, *dark_, config.morph);
    times.morph_ms += laps.next();
    const detail::Buffer* m = mask;
    if (m && banded()) {
      band_mask_->height = b1 - b0;
      be_.copy_rows(*mask, b0, b1, *band_mask_, 0);  // the mask may itself be banded
      m = band_mask_.get();
    }
    detail::SelectArgs args = args_;
    if (banded()) args.max_count = 1 << 30;  // all of them: halo rows are dropped before the cut
    std::vector<Point> points;
    std::vector<std::pair<int, detail::RawCandidate>> band_found;
    for (int pol = 0; pol < 2; ++pol) {
      if ((pol == 0 && !config.bright) || (pol == 1 && !config.dark)) continue;
      int kept = 0;
      const detail::Buffer& map = pol == 0 ? *bright_ : *dark_;
      for (auto c : banded() ? be_.select(map, m, args) : select_top(map, m, pol)) {
        if (c.y + b0 < y0 || c.y + b0 >= y1 || kept == args_.max_count) continue;
        ++kept;
        points.push_back(Point{c.x, c.y});
        c.y += b0;
        band_found.emplace_back(pol, c);
      }
    }
    times.select_ms += laps.next();
    if (!points.empty()) {
      std::vector<Fit> fits = be_.fit(frame, points, *templates_, plan_.get());
      for (std::size_t i = 0; i < fits.size(); ++i) {
        fits[i].y += b0;
        found[band_found[i].first].push_back({band_found[i].second, fits[i]});
      }
    }
    times.fit_ms += laps.next();
  }

  // K2's first n candidates of a whole frame (SPEC order), tried first with T raised 7/8 of
  // the way to the n-th response this polarity had in the last frame: most pixels then fail
  // the threshold, and the window test and the collection run only where one passes (16 MP
  // textured, n = 1000: 22 ms at T, 16 ms halfway, 5.4 ms at 7/8; a frame that falls back
  // pays the raised try, ~1/4 of a full one, on top). The window test does not depend on T, so the candidates above T'
  // >= T are exactly T's candidates above T'; when there are n of them they are T's first n (the list is exact), and
  // when there are fewer the frame runs again with T.
  std::vector<detail::RawCandidate> select_top(const detail::Buffer& map, const detail::Buffer* mask, int pol) {
    const auto n = static_cast<std::size_t>(args_.max_count);
    detail::SelectArgs raised = args_;
    bool tried = false;
    if (last_nth_[pol]) {
      const double nth = *last_nth_[pol];
      if (config.type == PixelType::f32) {
        const float t = static_cast<float>(args_.threshold_f32 + (nth - args_.threshold_f32) * 7 / 8);
        tried = t > args_.threshold_f32;
        raised.threshold_f32 = t;
      } else {
        const std::int64_t t = args_.threshold_int + (static_cast<std::int64_t>(nth) - args_.threshold_int) * 7 / 8;
        tried = t > args_.threshold_int;
        raised.threshold_int = t;
      }
    }
    std::vector<detail::RawCandidate> list;
    if (tried) list = be_.select(map, mask, raised);
    if (!tried || list.size() < n) list = be_.select(map, mask, args_);
    last_nth_[pol] = list.size() == n && n > 0 ? std::optional<double>(list.back().response) : std::nullopt;
    return list;
  }

  // The bands merged in SPEC order, n per polarity.
  void merge(std::vector<Found> (&found)[2], FrameResult& out) const {
    const double scale = pixel_scale(config.type);
    for (int pol = 0; pol < 2; ++pol) {
      auto& f = found[pol];
      if (banded())
        std::stable_sort(f.begin(), f.end(), [](const Found& a, const Found& b) {
          if (a.c.response != b.c.response) return a.c.response > b.c.response;
          return a.c.y != b.c.y ? a.c.y < b.c.y : a.c.x < b.c.x;
        });
      if (f.size() > static_cast<std::size_t>(args_.max_count)) f.resize(args_.max_count);
      for (const auto& x : f) {
        out.candidates.push_back(
            Candidate{x.c.x, x.c.y, x.c.response / scale, pol == 0 ? Polarity::bright : Polarity::dark});
        out.fits.push_back(x.fit);
      }
    }
  }

  void upload_stage() {
    for (int next = 0;; next ^= 1) {
      Task task;
      {
        std::unique_lock<std::mutex> lock(queue_mutex_);
        queue_cv_.wait(lock, [this] { return stop_ || !queue_.empty(); });
        if (queue_.empty()) return;  // stop_ and nothing left
        task = std::move(queue_.front());
        queue_.pop_front();
      }
      if (!banded()) {
        std::unique_lock<std::mutex> lock(queue_mutex_);
        slot_cv_.wait(lock, [&] { return !slot_busy_[next]; });
        slot_busy_[next] = true;
        lock.unlock();
        task.slot = next;
        try {
          const auto t = clock::now();
          slots_[next]->height = config.height;
          be_.upload_concurrently(task.frame, *slots_[next]);
          task.upload_ms = ms_since(t);
        } catch (...) {
          task.promise.set_exception(std::current_exception());
          release(next);
          frame_done();
          continue;
        }
      }
      {
        std::lock_guard<std::mutex> lock(queue_mutex_);
        ready_.push_back(std::move(task));
      }
      queue_cv_.notify_all();
    }
  }

  void compute_stage() {
    for (;;) {
      Task task;
      {
        std::unique_lock<std::mutex> lock(queue_mutex_);
        queue_cv_.wait(lock, [this] { return !ready_.empty() || uploads_done_; });
        if (ready_.empty()) return;  // the uploader has stopped and nothing is left
        task = std::move(ready_.front());
        ready_.pop_front();
      }
      try {
        std::lock_guard<std::mutex> lock(exec_mutex_);
        if (task.slot < 0) {
          task.promise.set_value(run_now(task.frame, task.mask));
        } else {
          FrameResult r;
          Laps laps;
          std::vector<Found> found[2];
          process_band(*slots_[task.slot], task.mask, 0, config.height, 0, config.height, found, r.times, laps);
          merge(found, r);
          r.times.merge_ms = laps.next();
          r.times.upload_ms = task.upload_ms;  // on the upload thread, before this frame's compute
          r.times.total_ms =
              r.times.upload_ms + r.times.morph_ms + r.times.select_ms + r.times.fit_ms + r.times.merge_ms;
          release(task.slot);
          task.promise.set_value(std::move(r));
        }
      } catch (...) {
        if (task.slot >= 0) release(task.slot);
        task.promise.set_exception(std::current_exception());
      }
      frame_done();
    }
  }

  void release(int slot) {
    {
      std::lock_guard<std::mutex> lock(queue_mutex_);
      slot_busy_[slot] = false;
    }
    slot_cv_.notify_all();
  }

  void frame_done() {
    {
      std::lock_guard<std::mutex> lock(queue_mutex_);
      --pending_;
    }
    done_cv_.notify_all();
  }

  detail::Backend& be_;
  int band_rows_ = 0, halo_ = 0, alloc_rows_ = 0;
  std::size_t beyond_ = 0;
  // slots_[0]: run()'s frame buffer (one band when banded); slots_[1]: a stream's second one.
  std::unique_ptr<detail::Buffer> slots_[2], bright_, dark_, band_mask_;
  std::shared_ptr<const detail::FitTemplates> templates_;
  std::shared_ptr<const void> plan_;
  detail::SelectArgs args_;
  std::optional<double> last_nth_[2];  ///< the n-th response of the last whole frame, map units
  std::mutex exec_mutex_, queue_mutex_;
  std::condition_variable queue_cv_, done_cv_, slot_cv_;
  std::deque<Task> queue_, ready_;  // submitted; uploaded and waiting for the compute stage
  int pending_ = 0;
  bool stop_ = false, uploads_done_ = false;
  bool slot_busy_[2] = {false, false};
  std::thread uploader_, computer_;
};
}  // namespace

namespace detail {
std::unique_ptr<PipelineImpl> make_pipeline(Backend& backend, const PipelineConfig& config) {
  return std::make_unique<HostPipeline>(backend, config);
}
void Backend::copy_rows(const Buffer& src, int, int, Buffer&, int) {
  throw Error(ErrorCategory::unsupported,
              "backend '" + name() + "' holds no banded " + to_string(src.type) + " images and copies no rows");
}
}  // namespace detail

FramePipeline::FramePipeline() = default;
FramePipeline::FramePipeline(FramePipeline&&) noexcept = default;
// impl_ is released before owner_ (a defaulted assignment would replace owner_ first, and
// the backend could be destroyed under impl_'s buffers).
FramePipeline& FramePipeline::operator=(FramePipeline&& other) noexcept {
  if (this == &other) return *this;
  impl_.reset();
  impl_ = std::move(other.impl_);
  owner_ = std::move(other.owner_);
  return *this;
}
FramePipeline::~FramePipeline() = default;

const PipelineConfig& FramePipeline::config() const {
  if (!impl_) detail::fail("pipeline is empty (make it with Context::make_pipeline)");
  return impl_->config;
}

const detail::Buffer* FramePipeline::check_frame(ConstImageView frame, const Image* mask) const {
  const PipelineConfig& cfg = config();
  detail::check_view("frame", frame);
  if (frame.type != cfg.type || frame.width != cfg.width || frame.height != cfg.height)
    detail::fail("frame is " + detail::describe(frame) + ", the pipeline was planned for " + to_string(cfg.type) + " " +
                 std::to_string(cfg.width) + "x" + std::to_string(cfg.height));
  detail::check_finite("frame", frame);
  if (mask) {
    if (!mask->valid()) detail::fail("mask is an empty image");
    if (mask->owner_ != owner_) detail::fail("mask belongs to another context");
    if (mask->type() != PixelType::u8 || mask->width() != cfg.width || mask->height() != cfg.height)
      detail::fail("mask is " + std::string(to_string(mask->type())) + " " + std::to_string(mask->width()) + "x" +
                   std::to_string(mask->height()) + ", must be u8 " + std::to_string(cfg.width) + "x" +
                   std::to_string(cfg.height));
  }
  owner_->check_usable();
  return mask ? mask->buffer_.get() : nullptr;
}

namespace {
// The float64 end of K3 (refine > 0), the host's for every backend that does not refine:
// from the grid cells, on the caller's frame. Its time is part of the fit stage.
void finish_fits(const detail::PipelineImpl& impl, ConstImageView frame, FrameResult& r) {
  if (!impl.refine_templates || r.fits.empty()) return;
  const auto t = std::chrono::steady_clock::now();
  reference::refine_fits(frame, r.fits, *impl.refine_templates);
  const double ms = ms_since(t);
  r.times.fit_ms += ms;
  r.times.total_ms += ms;
}
}  // namespace

FrameResult FramePipeline::run(ConstImageView frame, const Image* mask) {
  const detail::Buffer* m = check_frame(frame, mask);
  FrameResult r = impl_->run(frame, m);
  finish_fits(*impl_, frame, r);
  return r;
}

std::size_t FramePipeline::device_bytes_beyond_input() const {
  config();
  return impl_->device_bytes_beyond_input();
}

FramePipeline Context::make_pipeline(const PipelineConfig& config) {
  detail::check_size("config.width", config.width, "config.height", config.height);
  if (config.type != PixelType::u8 && config.type != PixelType::u16 && config.type != PixelType::f32)
    detail::fail("config.type = " + std::to_string(static_cast<int>(config.type)) + " is not a pixel type");
  detail::check_params(config.morph);
  detail::check_params(config.select);
  detail::check_params(config.fit);
  if (!config.bright && !config.dark) detail::fail("config: at least one of bright and dark must be selected");
  state_->check_usable();
  FramePipeline p;
  p.impl_ = detail::make_pipeline(*state_->backend, config);
  if (config.fit.refine > 0 && !state_->backend->refines_fits())
    p.impl_->refine_templates = detail::make_fit_templates(config.fit);
  p.owner_ = state_;
  return p;
}

FrameStream::FrameStream(FramePipeline& pipeline, const Image* mask) : pipeline_(pipeline), mask_(mask) {
  pipeline_.config();
}

FrameStream::~FrameStream() {
  try {
    finish();
  } catch (...) {
    // Results nobody collected are dropped with the stream; their errors too.
  }
}

std::future<FrameResult> FrameStream::submit(ConstImageView frame) {
  // Bad input is reported at once; what the device does with the frame arrives through
  // the future, in submission order.
  const detail::Buffer* m = pipeline_.check_frame(frame, mask_);
  std::future<FrameResult> f = pipeline_.impl_->submit(frame, m);
  if (!pipeline_.impl_->refine_templates) return f;
  // Finished where the result is taken (the caller keeps the frame until then).
  const detail::PipelineImpl* impl = pipeline_.impl_.get();
  return std::async(std::launch::deferred, [impl, frame, f = std::move(f)]() mutable {
    FrameResult r = f.get();
    finish_fits(*impl, frame, r);
    return r;
  });
}

void FrameStream::finish() { pipeline_.impl_->finish(); }

}  // namespace daa
