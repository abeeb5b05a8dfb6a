// backends/vulkan/launch_pipeline.cpp - the K1 -> K2 -> K3 frame pipeline kept on the device.
// Per frame: one command buffer uploads (staging copy where memory is separate), runs K1
// into the two maps and K2 on each; the host reads back only the compact candidate lists,
// puts them in SPEC order and keeps the first n (the sort is the one step on the host);
// a second command buffer runs K3 on those and only the fits come back. Every buffer is
// made when the pipeline is made (a stream's second set on its first frame); nothing is
// allocated per frame.
#include <chrono>
#include <cstring>
#include <deque>
#include <future>

#include "vulkan_internal.h"

namespace daa::vulkan {

namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

class VulkanPipeline final : public detail::PipelineImpl {
  using clock = std::chrono::steady_clock;

  // What a stream frame's future delivers, filled when the frame is completed.
  struct FrameState {
    bool done = false;
    FrameResult result;
    std::exception_ptr error;
  };

  // Everything one frame in flight needs: run() uses slot 0; a FrameStream alternates two
  // (the second made on its first use), so frame N+1's upload and recording overlap frame
  // N's K1 + K2 on the device. Futures are deferred: waiting on one completes it (and
  // every older frame) in the waiting thread; use a stream and its futures from one thread.
  struct Slot {
    std::unique_ptr<detail::Buffer> frame, bright, dark;
    std::unique_ptr<Allocation> lists[2], points, fits, staging;
    std::unique_ptr<Batch> batch;
    // The frame in flight: its view (the caller keeps it alive), result so far, and the
    // state its future reads.
    bool pending = false;
    ConstImageView view;
    FrameResult out;
    clock::time_point t0, t_device;
    std::shared_ptr<FrameState> state;
  };

 public:
  VulkanPipeline(VulkanBackend& backend, const PipelineConfig& cfg) : b_(backend) {
    config = cfg;
    templates_ = detail::make_fit_templates(cfg.fit);
    plan_ = backend.make_fit_plan(templates_);
    args_ = detail::make_select_args(cfg.type, cfg.select);
    capacity_ = VulkanBackend::select_capacity(cfg.width, cfg.height, cfg.select.radius);
    make_slot(slots_[0]);
  }

  ~VulkanPipeline() override {
    try {
      finish();
    } catch (...) {
      // a frame's error that nobody collected goes with its future
    }
  }

  FrameResult run(ConstImageView frame, const detail::Buffer* mask) override {
    finish();  // a stream's frames first: they use the slots
    Slot& s = slots_[0];
    start(s, frame, mask);
    return complete(s);
  }

  std::future<FrameResult> submit(ConstImageView frame, const detail::Buffer* mask) override {
    Slot& s = slots_[next_];
    if (!s.frame) make_slot(s);
    // The slot's previous frame (two submissions ago) is completed first, and with it
    // every earlier one: results arrive in submission order.
    while (!order_.empty() && s.pending) settle(*order_.front());
    auto state = std::make_shared<FrameState>();
    s.state = state;
    try {
      start(s, frame, mask);
      order_.push_back(&s);
      next_ ^= 1;
    } catch (...) {
      state->error = std::current_exception();
      state->done = true;
    }
    // Completed on demand, in the thread that waits: get() completes every older frame in
    // order, then this one (a later submit or finish() may have done so already). The
    // pipeline completes every frame before it goes, so `this` is only used while alive.
    return std::async(std::launch::deferred, [this, state] {
      while (!state->done) settle(*order_.front());
      if (state->error) std::rethrow_exception(state->error);
      return std::move(state->result);
    });
  }

  void finish() override {
    while (!order_.empty()) settle(*order_.front());
  }

  std::size_t device_bytes_beyond_input() const override {
    // One slot's buffers (a stream holds a second copy while it runs), plus the templates.
    const Slot& s = slots_[0];
    std::size_t n =
        image(*s.bright).mem->reserved + image(*s.dark).mem->reserved + s.points->reserved + s.fits->reserved;
    for (const auto& l : s.lists) n += l->reserved;
    const auto* plan = static_cast<const FitPlanImpl*>(plan_.get());
    n += plan->templates->reserved;
    if (s.staging) n += s.staging->reserved;
    return n;
  }

 private:
  void make_slot(Slot& s) {
    s.frame = b_.allocate(config.type, config.width, config.height);
    s.bright = b_.allocate(config.type, config.width, config.height);
    s.dark = b_.allocate(config.type, config.width, config.height);
    for (auto& l : s.lists) l = b_.dev().allocate(8 + 8 * static_cast<std::size_t>(capacity_));
    const std::size_t fits = 2 * static_cast<std::size_t>(std::min<std::uint32_t>(capacity_, config.select.max_count));
    s.points = b_.dev().allocate(8 * fits);
    s.fits = b_.dev().allocate(4 * 24 * fits);
    if (!b_.dev().unified()) s.staging = b_.dev().allocate(image(*s.frame).device_bytes(), true);
    s.batch = std::make_unique<Batch>(b_.dev());
  }

  // Uploads the frame and submits K1 + K2 (one command buffer); does not wait.
  void start(Slot& s, ConstImageView frame, const detail::Buffer* mask) {
    s.out = FrameResult{};
    s.view = frame;
    s.t0 = clock::now();
    ImageBuffer& f = image(*s.frame);
    // Host rows into the device layout (rows padded to 16 pixels).
    const std::size_t ps = pixel_size(frame.type), row = ps * frame.width, drow = ps * f.stride;
    unsigned char* dst = static_cast<unsigned char*>(s.staging ? s.staging->mapped : f.mem->mapped);
    for (int y = 0; y < frame.height; ++y)
      std::memcpy(dst + y * drow, static_cast<const unsigned char*>(frame.data) + y * frame.stride * ps, row);
    s.out.times.upload_ms = ms_since(s.t0);

    s.t_device = clock::now();
    Batch& batch = *s.batch;
    if (s.staging) {
      batch.copy(*s.staging, *f.mem, f.device_bytes());
      batch.barrier();
    }
    b_.record_morph(batch, f, image(*s.bright), image(*s.dark), config.morph.w);
    batch.barrier();
    const ImageBuffer* m = mask ? &image(*mask) : nullptr;
    if (config.bright) b_.record_select(batch, image(*s.bright), m, args_, *s.lists[0], capacity_);
    if (config.dark) b_.record_select(batch, image(*s.dark), m, args_, *s.lists[1], capacity_);
    batch.submit_async();
    s.pending = true;
  }

  // Waits for K1 + K2, orders the lists, runs K3 (a second command buffer, waited on).
  FrameResult complete(Slot& s) {
    s.pending = false;
    FrameResult& out = s.out;
    if (!s.batch->alive()) throw Error(ErrorCategory::device, "vulkan: the context went before the frame completed");
    s.batch->wait();
    out.times.morph_ms = ms_since(s.t_device);  // K1 and K2 on the device (and what queued before)

    auto t = clock::now();
    const double scale = pixel_scale(config.type);
    for (int pol = 0; pol < 2; ++pol) {
      if ((pol == 0 && !config.bright) || (pol == 1 && !config.dark)) continue;
      std::uint32_t head[2];
      b_.read(*s.lists[pol], sizeof head, head);
      if (head[0] > capacity_) throw Error(ErrorCategory::device, "vulkan: K2 list overflow (a bug)");
      std::vector<std::uint32_t> items(2 + 2 * static_cast<std::size_t>(head[0]));
      b_.read(*s.lists[pol], items.size() * 4, items.data());
      for (const auto& c :
           VulkanBackend::finish_select(items.data() + 2, head[0], config.width, config.type, config.select.max_count))
        out.candidates.push_back(Candidate{c.x, c.y, c.response / scale, pol == 0 ? Polarity::bright : Polarity::dark});
    }
    out.times.select_ms = ms_since(t);  // read back and order the lists

    t = clock::now();
    if (!out.candidates.empty()) {
      std::vector<Point> at;
      for (const auto& c : out.candidates) at.push_back({c.x, c.y});
      Batch& fit_batch = *s.batch;
      const auto order = b_.record_fit(fit_batch, image(*s.frame), at, *s.points,
                                       *static_cast<const FitPlanImpl*>(plan_.get()), *s.fits);
      fit_batch.submit();
      std::vector<float> rec(24 * at.size());
      b_.read(*s.fits, rec.size() * 4, rec.data());
      out.fits = VulkanBackend::decode_fits(rec.data(), at, order);  // refined by the host
    }
    out.times.fit_ms = ms_since(t);
    out.times.total_ms = ms_since(s.t0);
    return std::move(out);
  }

  // Completes the oldest stream frame into its state.
  void settle(Slot& s) {
    order_.pop_front();
    try {
      s.state->result = complete(s);
    } catch (...) {
      s.pending = false;
      s.state->error = std::current_exception();
    }
    s.state->done = true;
  }

  VulkanBackend& b_;
  std::shared_ptr<const detail::FitTemplates> templates_;
  std::shared_ptr<const void> plan_;
  detail::SelectArgs args_;
  std::uint32_t capacity_ = 0;
  Slot slots_[2];
  std::deque<Slot*> order_;  // stream frames in flight, oldest first
  int next_ = 0;
};

}  // namespace

std::unique_ptr<detail::PipelineImpl> VulkanBackend::make_pipeline(const PipelineConfig& config) {
  return std::make_unique<VulkanPipeline>(*this, config);
}

}  // namespace daa::vulkan
