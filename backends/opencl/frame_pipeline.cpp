// backends/opencl/frame_pipeline.cpp - the K1 -> K2 -> K3 frame pipeline kept on the device:
// one upload per frame (per row band when the frame exceeds the allocation limit), only
// candidates and fits come back.
//
// The frame buffer is allocated with CL_MEM_ALLOC_HOST_PTR and filled through map/unmap, so
// unified-memory devices (PoCL, embedded GPUs) hand out the buffer itself instead of copying;
// discrete GPUs get pinned memory the driver moves at full speed. Device memory beyond the
// input: the two maps (2 bytes/pixel for u8) plus the candidate list, sized by the
// suppression bound (8 bytes per (q+1)^2 pixels: 0.125 bytes/pixel at the default q = 7, so
// within 3 bytes/pixel for u8 for q >= 2), plus per-frame fit buffers of a few KB. A
// FrameStream adds a second input frame buffer (double-buffered input, made at the first
// submit and kept: nothing grows from frame to frame).
#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <mutex>
#include <thread>

#include "backends/opencl/launchers.h"

namespace daa::opencl {
namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// Frames larger than the device's largest allocation (CL_DEVICE_MAX_MEM_ALLOC_SIZE, or the
// test knob DAA_OPENCL_MAX_ALLOC_BYTES) are cut into row bands. A band holds its core rows
// plus a halo of max(q + 2w, r) rows on each cut side: K1 is exact 2w rows inside the band,
// K2's suppression window of a core pixel reaches q rows further, K3's window r rows; at the
// frame's own top and bottom the band edge is the image edge, so the replicate border is the
// same. Each band keeps its top-n core candidates per polarity with their fits; the bands'
// lists are merged in SPEC order and cut to n, so the result equals the untiled one.
class ClPipeline final : public detail::PipelineImpl {
 public:
  ClPipeline(Runtime& rt, detail::MemoryCounter& memory, const PipelineConfig& cfg) : rt_(rt), memory_(memory) {
    config = cfg;
    const std::size_t row = pixel_size(cfg.type) * static_cast<std::size_t>(cfg.width);
    if (row * cfg.height <= rt.max_alloc()) {
      band_rows_ = cfg.height;
      halo_ = 0;
    } else {
      halo_ = std::max(cfg.select.radius + 2 * cfg.morph.w, cfg.fit.r);
      const long long fit_rows = static_cast<long long>(rt.max_alloc() / row);
      band_rows_ = static_cast<int>(std::min<long long>(fit_rows - 2LL * halo_, cfg.height));
      if (band_rows_ < 1)
        throw Error(ErrorCategory::out_of_memory, "opencl: even one frame row plus the " + std::to_string(2 * halo_) +
                                                      "-row halo (" + std::to_string(row * (1 + 2 * halo_)) +
                                                      " bytes) exceeds the device's largest allocation of " +
                                                      std::to_string(rt.max_alloc()) + " bytes");
    }
    const int alloc_rows = std::min(cfg.height, band_rows_ + 2 * halo_);
    auto image = [&](PixelType type, cl_mem_flags flags) {
      auto b = std::make_unique<ClBuffer>();
      b->type = type;
      b->width = cfg.width;
      b->height = alloc_rows;
      b->mem = DeviceMemory(rt.context(), b->bytes(), memory, flags);
      return b;
    };
    slots_[0] = image(cfg.type, CL_MEM_READ_ONLY | CL_MEM_ALLOC_HOST_PTR);
    bright_ = image(cfg.type, CL_MEM_READ_WRITE);
    dark_ = image(cfg.type, CL_MEM_READ_WRITE);
    templates_ = detail::make_fit_templates(cfg.fit);
    plan_ = make_fit_plan(rt, templates_, memory);
    args_ = detail::make_select_args(cfg.type, cfg.select);
    // The candidate list at its bound now, so the budget is known before the first frame.
    const std::size_t q = static_cast<std::size_t>(cfg.select.radius);
    const std::size_t capacity = ((cfg.width + q) / (q + 1)) * ((alloc_rows + q) / (q + 1));
    scratch_.count = DeviceMemory(rt.context(), sizeof(cl_uint), memory);
    scratch_.list = DeviceMemory(rt.context(), capacity * sizeof(cl_uint2), memory);
    if (alloc_rows < cfg.height) band_mask_ = image(PixelType::u8, CL_MEM_READ_ONLY);
  }

  ~ClPipeline() override {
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

  // Asynchronous frames (FrameStream), two stages on two threads and two in-order queues:
  // the uploader maps the free one of two frame buffers on the transfer queue, copies frame
  // N+1 in and unmaps it, while the computer runs frame N's K1 -> K2 -> K3 on the compute
  // queue from the other buffer; a buffer is handed back when its frame's compute is done
  // (every kernel reading it has completed: the launchers wait for their results). Results
  // come out in submission order. A banded frame (above the allocation limit) is uploaded
  // band by band inside its compute, as in run(). The caller keeps each frame alive and
  // unchanged until its future is ready (API contract).
  std::future<FrameResult> submit(ConstImageView frame, const detail::Buffer* mask) override {
    Task task;
    task.frame = frame;
    task.mask = mask;
    std::future<FrameResult> f = task.promise.get_future();
    {
      std::lock_guard<std::mutex> lock(queue_mutex_);
      if (!uploader_.joinable()) {
        if (band_rows_ >= config.height && !slots_[1]) slots_[1] = frame_image(config.height);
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

  FrameResult run(ConstImageView frame, const detail::Buffer* mask) override {
    // slots_[0] is also a stream's buffer: the API forbids run() while frames are in flight;
    // taking the buffer first makes a misuse wait for it instead of corrupting a frame.
    {
      std::unique_lock<std::mutex> lock(queue_mutex_);
      slot_cv_.wait(lock, [this] { return !slot_busy_[0]; });
      slot_busy_[0] = true;
    }
    struct Release {
      ClPipeline* p;
      ~Release() { p->release(0); }
    } release_slot{this};
    std::lock_guard<std::mutex> lock(exec_mutex_);  // never alongside a streamed frame's compute
    return run_now(frame, mask);
  }

 private:
  struct Task {
    ConstImageView frame;
    const detail::Buffer* mask = nullptr;
    std::promise<FrameResult> promise;
    int slot = -1;  // the frame buffer it was uploaded to (-1: banded, uploaded in compute)
    double upload_ms = 0;
  };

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
      if (band_rows_ >= config.height) {
        std::unique_lock<std::mutex> lock(queue_mutex_);
        slot_cv_.wait(lock, [&] { return !slot_busy_[next]; });
        slot_busy_[next] = true;
        lock.unlock();
        task.slot = next;
        try {
          const auto t = std::chrono::steady_clock::now();
          upload(task.frame, 0, config.height, *slots_[next], rt_.transfer_queue());
          check(clFinish(rt_.transfer_queue()), "clFinish(transfers)");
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
          FrameResult r = compute_frame(*slots_[task.slot], task.mask);
          r.times.upload_ms = task.upload_ms;
          r.times.total_ms += task.upload_ms;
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

  // A frame buffer of `rows` rows the host fills by map/unmap.
  std::unique_ptr<ClBuffer> frame_image(int rows) {
    auto b = std::make_unique<ClBuffer>();
    b->type = config.type;
    b->width = config.width;
    b->height = rows;
    b->mem = DeviceMemory(rt_.context(), b->bytes(), memory_, CL_MEM_READ_ONLY | CL_MEM_ALLOC_HOST_PTR);
    return b;
  }

 public:
  struct Found {
    detail::RawCandidate c;
    Fit fit;
  };

  // One frame through the compute queue, band by band (one band when it fits).
  FrameResult run_now(ConstImageView frame, const detail::Buffer* mask) {
    FrameResult out;
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<Found> found[2];  // bright, dark
    for (int y0 = 0; y0 < config.height; y0 += band_rows_) {
      const int y1 = std::min(config.height, y0 + band_rows_);
      const int b0 = std::max(0, y0 - halo_), b1 = std::min(config.height, y1 + halo_);
      const auto t = std::chrono::steady_clock::now();
      slots_[0]->height = b1 - b0;
      upload(frame, b0, b1, *slots_[0], rt_.queue());
      out.times.upload_ms += ms_since(t);
      process_band(*slots_[0], mask, y0, y1, b0, b1, found, out.times);
    }
    merge(found, out);
    out.times.total_ms = ms_since(t0);
    return out;
  }

  // A whole frame already in `frame` (a stream's buffer).
  FrameResult compute_frame(ClBuffer& frame, const detail::Buffer* mask) {
    FrameResult out;
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<Found> found[2];
    process_band(frame, mask, 0, config.height, 0, config.height, found, out.times);
    merge(found, out);
    out.times.total_ms = ms_since(t0);
    return out;
  }

  // K1 -> K2 -> K3 on rows [b0, b1) held in `frame`, keeping the candidates of core rows
  // [y0, y1) (the band's top n per polarity) with their fits.
  void process_band(ClBuffer& frame, const detail::Buffer* mask, int y0, int y1, int b0, int b1,
                    std::vector<Found> (&found)[2], StageTimes& times) {
    using clock = std::chrono::steady_clock;
    const bool banded = band_rows_ < config.height;
    for (ClBuffer* b : {&frame, bright_.get(), dark_.get()}) b->height = b1 - b0;
    auto t = clock::now();
    launch_morph(rt_, frame, *bright_, *dark_, config.morph.w);
    rt_.finish();
    times.morph_ms += ms_since(t);
    t = clock::now();
    const ClBuffer* m = mask ? &cl(*mask) : nullptr;
    if (m && banded) {
      band_mask_->height = b1 - b0;
      copy_rows(rt_, *m, b0, b1, *band_mask_, 0);  // the mask may itself be banded
      m = band_mask_.get();
    }
    detail::SelectArgs args = args_;
    if (banded) args.max_count = 1 << 30;  // all of them: halo rows are dropped before the cut
    std::vector<Point> points;
    std::vector<std::pair<int, detail::RawCandidate>> band_found;
    for (int pol = 0; pol < 2; ++pol) {
      if ((pol == 0 && !config.bright) || (pol == 1 && !config.dark)) continue;
      int kept = 0;
      for (auto c : launch_select(rt_, pol == 0 ? *bright_ : *dark_, m, args, scratch_, memory_)) {
        if (c.y + b0 < y0 || c.y + b0 >= y1 || kept == args_.max_count) continue;
        ++kept;
        points.push_back(Point{c.x, c.y});
        c.y += b0;
        band_found.emplace_back(pol, c);
      }
    }
    times.select_ms += ms_since(t);
    t = clock::now();
    if (!points.empty()) {
      auto fits = launch_fit(rt_, frame, points, *static_cast<const ClFitPlan*>(plan_.get()), memory_);
      for (std::size_t i = 0; i < fits.size(); ++i) {
        fits[i].y += b0;
        found[band_found[i].first].push_back({band_found[i].second, fits[i]});
      }
    }
    times.fit_ms += ms_since(t);
  }

  // Merges the bands in SPEC order (R descending, then y, then x) and keeps n per polarity.
  void merge(std::vector<Found> (&found)[2], FrameResult& out) const {
    const double scale = pixel_scale(config.type);
    for (int pol = 0; pol < 2; ++pol) {
      auto& f = found[pol];
      if (band_rows_ < config.height)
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

  std::size_t device_bytes_beyond_input() const override {
    return bright_->mem.bytes() + dark_->mem.bytes() + scratch_.count.bytes() + scratch_.list.bytes() +
           (band_mask_ ? band_mask_->mem.bytes() : 0);
  }

 private:
  // Map, copy the caller's rows [b0, b1) (any stride), unmap: the one transfer per band.
  void upload(ConstImageView src, int b0, int b1, ClBuffer& dst, cl_command_queue queue) {
    cl_int err = CL_SUCCESS;
    const std::size_t row = pixel_size(src.type) * static_cast<std::size_t>(src.width);
    void* p = clEnqueueMapBuffer(queue, dst.mem.get(), CL_TRUE, CL_MAP_WRITE_INVALIDATE_REGION, 0, row * (b1 - b0), 0,
                                 nullptr, nullptr, &err);
    check(err, "clEnqueueMapBuffer(frame)");
    auto* d = static_cast<unsigned char*>(p);
    const auto* s = static_cast<const unsigned char*>(src.data);
    const std::size_t pitch = pixel_size(src.type) * src.stride;
    for (int y = b0; y < b1; ++y) std::memcpy(d + (y - b0) * row, s + y * pitch, row);
    check(clEnqueueUnmapMemObject(queue, dst.mem.get(), p, 0, nullptr, nullptr), "clEnqueueUnmapMemObject");
  }

  Runtime& rt_;
  detail::MemoryCounter& memory_;
  std::mutex exec_mutex_, queue_mutex_;
  std::condition_variable queue_cv_, done_cv_, slot_cv_;
  std::deque<Task> queue_, ready_;  // submitted; uploaded and waiting for the compute stage
  int pending_ = 0;
  bool stop_ = false, uploads_done_ = false;
  bool slot_busy_[2] = {false, false};
  std::thread uploader_, computer_;
  int band_rows_ = 0, halo_ = 0;
  // slots_[0]: run()'s frame buffer (one band when banded); slots_[1]: a stream's second one.
  std::unique_ptr<ClBuffer> slots_[2], bright_, dark_, band_mask_;
  std::shared_ptr<const detail::FitTemplates> templates_;
  std::shared_ptr<const void> plan_;
  detail::SelectArgs args_;
  SelectScratch scratch_;
};

}  // namespace

std::unique_ptr<detail::PipelineImpl> make_frame_pipeline(Runtime& rt, detail::MemoryCounter& memory,
                                                          const PipelineConfig& config) {
  return std::make_unique<ClPipeline>(rt, memory, config);
}

}  // namespace daa::opencl
