// backends/vulkan/launch_pipeline.cpp - the K1 -> K2 -> K3 frame pipeline kept on the device.
// Per frame: one command buffer uploads (staging copy where memory is separate), runs K1
// into the two maps and K2 on each; the host reads back only the compact candidate lists,
// puts them in SPEC order and keeps the first n (the sort is the one step on the host);
// a second command buffer runs K3 on those and only the fits come back. Every buffer is
// made when the pipeline is made; nothing is allocated per frame.
#include <chrono>
#include <cstring>

#include "../reference/reference.h"
#include "vulkan_internal.h"

namespace daa::vulkan {

namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

class VulkanPipeline final : public detail::PipelineImpl {
 public:
  VulkanPipeline(VulkanBackend& backend, const PipelineConfig& cfg) : b_(backend) {
    config = cfg;
    frame_ = backend.allocate(cfg.type, cfg.width, cfg.height);
    bright_ = backend.allocate(cfg.type, cfg.width, cfg.height);
    dark_ = backend.allocate(cfg.type, cfg.width, cfg.height);
    templates_ = detail::make_fit_templates(cfg.fit);
    plan_ = backend.make_fit_plan(templates_);
    args_ = detail::make_select_args(cfg.type, cfg.select);
    capacity_ = VulkanBackend::select_capacity(cfg.width, cfg.height, cfg.select.radius);
    for (auto& s : lists_) s = backend.dev().allocate(8 + 8 * static_cast<std::size_t>(capacity_));
    const std::size_t fits = 2 * static_cast<std::size_t>(std::min<std::uint32_t>(capacity_, cfg.select.max_count));
    points_ = backend.dev().allocate(8 * fits);
    fits_ = backend.dev().allocate(4 * 24 * fits);
    if (!backend.dev().unified()) staging_ = backend.dev().allocate(image(*frame_).device_bytes(), true);
  }

  FrameResult run(ConstImageView frame, const detail::Buffer* mask) override {
    using clock = std::chrono::steady_clock;
    FrameResult out;
    const auto t0 = clock::now();
    ImageBuffer& f = image(*frame_);
    // Host rows into the device layout (rows padded to 16 pixels).
    const std::size_t ps = pixel_size(frame.type), row = ps * frame.width, drow = ps * f.stride;
    unsigned char* dst = static_cast<unsigned char*>(staging_ ? staging_->mapped : f.mem->mapped);
    for (int y = 0; y < frame.height; ++y)
      std::memcpy(dst + y * drow, static_cast<const unsigned char*>(frame.data) + y * frame.stride * ps, row);
    out.times.upload_ms = ms_since(t0);

    auto t = clock::now();
    Batch batch(b_.dev());
    if (staging_) {
      batch.copy(*staging_, *f.mem, f.device_bytes());
      batch.barrier();
    }
    b_.record_morph(batch, f, image(*bright_), image(*dark_), config.morph.w);
    batch.barrier();
    const ImageBuffer* m = mask ? &image(*mask) : nullptr;
    if (config.bright) b_.record_select(batch, image(*bright_), m, args_, *lists_[0], capacity_);
    if (config.dark) b_.record_select(batch, image(*dark_), m, args_, *lists_[1], capacity_);
    batch.submit();
    out.times.morph_ms = ms_since(t);  // K1 and K2 on the device, one command buffer

    t = clock::now();
    const double scale = pixel_scale(config.type);
    for (int pol = 0; pol < 2; ++pol) {
      if ((pol == 0 && !config.bright) || (pol == 1 && !config.dark)) continue;
      std::uint32_t head[2];
      b_.read(*lists_[pol], sizeof head, head);
      if (head[0] > capacity_) throw Error(ErrorCategory::device, "vulkan: K2 list overflow (a bug)");
      std::vector<std::uint32_t> items(2 + 2 * static_cast<std::size_t>(head[0]));
      b_.read(*lists_[pol], items.size() * 4, items.data());
      for (const auto& c :
           VulkanBackend::finish_select(items.data() + 2, head[0], config.width, config.type, config.select.max_count))
        out.candidates.push_back(Candidate{c.x, c.y, c.response / scale, pol == 0 ? Polarity::bright : Polarity::dark});
    }
    out.times.select_ms = ms_since(t);  // read back and order the lists

    t = clock::now();
    if (!out.candidates.empty()) {
      std::vector<Point> at;
      std::vector<std::int32_t> xy;
      for (const auto& c : out.candidates) {
        at.push_back({c.x, c.y});
        xy.push_back(c.x);
        xy.push_back(c.y);
      }
      b_.write(*points_, xy.data(), xy.size() * 4);
      Batch fit_batch(b_.dev());
      b_.record_fit(fit_batch, f, *points_, static_cast<std::uint32_t>(at.size()),
                    *static_cast<const FitPlanImpl*>(plan_.get()), *fits_);
      fit_batch.submit();
      std::vector<float> rec(24 * at.size());
      b_.read(*fits_, rec.size() * 4, rec.data());
      out.fits = VulkanBackend::decode_fits(rec.data(), at);
      // Refinement on the host, from the caller's frame (see VulkanBackend::fit).
      if (config.fit.refine > 0) reference::refine_fits(frame, out.fits, *templates_);
    }
    out.times.fit_ms = ms_since(t);
    out.times.total_ms = ms_since(t0);
    return out;
  }

  std::size_t device_bytes_beyond_input() const override {
    std::size_t n = image(*bright_).mem->reserved + image(*dark_).mem->reserved + points_->reserved + fits_->reserved;
    for (const auto& s : lists_) n += s->reserved;
    const auto* plan = static_cast<const FitPlanImpl*>(plan_.get());
    n += plan->templates->reserved;
    if (staging_) n += staging_->reserved;
    return n;
  }

 private:
  VulkanBackend& b_;
  std::unique_ptr<detail::Buffer> frame_, bright_, dark_;
  std::shared_ptr<const detail::FitTemplates> templates_;
  std::shared_ptr<const void> plan_;
  detail::SelectArgs args_;
  std::uint32_t capacity_ = 0;
  std::unique_ptr<Allocation> lists_[2], points_, fits_, staging_;
};

}  // namespace

std::unique_ptr<detail::PipelineImpl> VulkanBackend::make_pipeline(const PipelineConfig& config) {
  return std::make_unique<VulkanPipeline>(*this, config);
}

}  // namespace daa::vulkan
