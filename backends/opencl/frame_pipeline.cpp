// backends/opencl/frame_pipeline.cpp - the K1 -> K2 -> K3 frame pipeline kept on the device:
// one upload per frame, only candidates and fits come back.
//
// The frame buffer is allocated with CL_MEM_ALLOC_HOST_PTR and filled through map/unmap, so
// unified-memory devices (PoCL, embedded GPUs) hand out the buffer itself instead of copying;
// discrete GPUs get pinned memory the driver moves at full speed. Device memory beyond the
// input: the two maps (2 bytes/pixel for u8) plus the candidate list, sized by the
// suppression bound (8 bytes per (q+1)^2 pixels: 0.125 bytes/pixel at the default q = 7, so
// within 3 bytes/pixel for u8 for q >= 2), plus per-frame fit buffers of a few KB.
#include <chrono>
#include <cstring>

#include "backends/opencl/launchers.h"

namespace daa::opencl {
namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

class ClPipeline final : public detail::PipelineImpl {
 public:
  ClPipeline(Runtime& rt, detail::MemoryCounter& memory, const PipelineConfig& cfg) : rt_(rt), memory_(memory) {
    config = cfg;
    auto image = [&](cl_mem_flags flags) {
      auto b = std::make_unique<ClBuffer>();
      b->type = cfg.type;
      b->width = cfg.width;
      b->height = cfg.height;
      if (b->bytes() > rt.max_alloc())
        throw Error(ErrorCategory::out_of_memory, "opencl: a " + std::to_string(b->bytes()) +
                                                      "-byte frame buffer exceeds the device's largest allocation of " +
                                                      std::to_string(rt.max_alloc()) + " bytes");
      b->mem = DeviceMemory(rt.context(), b->bytes(), memory, flags);
      return b;
    };
    frame_ = image(CL_MEM_READ_ONLY | CL_MEM_ALLOC_HOST_PTR);
    bright_ = image(CL_MEM_READ_WRITE);
    dark_ = image(CL_MEM_READ_WRITE);
    templates_ = detail::make_fit_templates(cfg.fit);
    plan_ = make_fit_plan(rt, templates_, memory);
    args_ = detail::make_select_args(cfg.type, cfg.select);
    // The candidate list at its bound now, so the budget is known before the first frame.
    const std::size_t q = static_cast<std::size_t>(cfg.select.radius);
    const std::size_t capacity = ((cfg.width + q) / (q + 1)) * ((cfg.height + q) / (q + 1));
    scratch_.count = DeviceMemory(rt.context(), sizeof(cl_uint), memory);
    scratch_.list = DeviceMemory(rt.context(), capacity * sizeof(cl_uint2), memory);
  }

  FrameResult run(ConstImageView frame, const detail::Buffer* mask) override {
    using clock = std::chrono::steady_clock;
    FrameResult out;
    const auto t0 = clock::now();
    upload(frame);
    out.times.upload_ms = ms_since(t0);
    auto t = clock::now();
    launch_morph(rt_, *frame_, *bright_, *dark_, config.morph.w);
    rt_.finish();
    out.times.morph_ms = ms_since(t);
    t = clock::now();
    const double scale = pixel_scale(config.type);
    const ClBuffer* m = mask ? &cl(*mask) : nullptr;
    for (Polarity pol : {Polarity::bright, Polarity::dark}) {
      if ((pol == Polarity::bright && !config.bright) || (pol == Polarity::dark && !config.dark)) continue;
      for (const auto& c : launch_select(rt_, pol == Polarity::bright ? *bright_ : *dark_, m, args_, scratch_, memory_))
        out.candidates.push_back(Candidate{c.x, c.y, c.response / scale, pol});
    }
    out.times.select_ms = ms_since(t);
    t = clock::now();
    std::vector<Point> points;
    points.reserve(out.candidates.size());
    for (const auto& c : out.candidates) points.push_back(Point{c.x, c.y});
    if (!points.empty()) out.fits = launch_fit(rt_, *frame_, points, *static_cast<const ClFitPlan*>(plan_.get()), memory_);
    out.times.fit_ms = ms_since(t);
    out.times.total_ms = ms_since(t0);
    return out;
  }

  std::size_t device_bytes_beyond_input() const override {
    return bright_->mem.bytes() + dark_->mem.bytes() + scratch_.count.bytes() + scratch_.list.bytes();
  }

 private:
  // Map, copy the caller's rows (any stride), unmap: the one transfer per frame.
  void upload(ConstImageView src) {
    cl_int err = CL_SUCCESS;
    const std::size_t row = pixel_size(src.type) * static_cast<std::size_t>(src.width);
    void* p = clEnqueueMapBuffer(rt_.queue(), frame_->mem.get(), CL_TRUE, CL_MAP_WRITE_INVALIDATE_REGION, 0,
                                 row * src.height, 0, nullptr, nullptr, &err);
    check(err, "clEnqueueMapBuffer(frame)");
    auto* dst = static_cast<unsigned char*>(p);
    const auto* s = static_cast<const unsigned char*>(src.data);
    const std::size_t pitch = pixel_size(src.type) * src.stride;
    for (int y = 0; y < src.height; ++y) std::memcpy(dst + y * row, s + y * pitch, row);
    check(clEnqueueUnmapMemObject(rt_.queue(), frame_->mem.get(), p, 0, nullptr, nullptr), "clEnqueueUnmapMemObject");
  }

  Runtime& rt_;
  detail::MemoryCounter& memory_;
  std::unique_ptr<ClBuffer> frame_, bright_, dark_;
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
