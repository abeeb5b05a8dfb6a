// backends/vulkan/vulkan_internal.h - the backend class, shared by the launchers
// (launch_<kernel>.cpp, one per kernel) and vulkan_backend.cpp.
#pragma once

#include <memory>

#include "vk_device.h"
#include "vulkan_backend.h"

namespace daa::vulkan {

/// Pixels per row on the device are padded to a multiple of this, so a run of 16 pixels of
/// one row covers whole 32-bit words for u8 and u16 (the kernels store packed words and
/// need no 8-bit or 16-bit storage feature).
inline constexpr int kRowAlign = 16;

/// Spec-constant code of a pixel type (the kernels' PIXEL constant).
inline std::int32_t pixel_code(PixelType t) { return t == PixelType::u8 ? 0 : t == PixelType::u16 ? 1 : 2; }

/// A device image: one storage buffer, rows `stride` elements apart. One larger than a
/// descriptor binds (maxStorageBufferRange) is banded: kernels never bind it, the host runs
/// them on windows it copies rows into (host/src/bands.cpp).
struct ImageBuffer final : detail::Buffer {
  std::unique_ptr<Allocation> mem;
  int stride = 0;
  bool over_range = false;
  bool banded() const override { return over_range; }
  std::size_t device_bytes() const { return pixel_size(type) * static_cast<std::size_t>(stride) * height; }
};

/// K3 plan: the templates on the device (fit.comp's Templates block).
struct FitPlanImpl {
  std::shared_ptr<Allocation> templates;
  int r = 0;
  int sigma_count = 0;
};

inline const ImageBuffer& image(const detail::Buffer& b) { return static_cast<const ImageBuffer&>(b); }
inline ImageBuffer& image(detail::Buffer& b) { return static_cast<ImageBuffer&>(b); }

class VulkanBackend final : public detail::Backend {
 public:
  VulkanBackend(const std::string& selector, Tuning tuning);
  ~VulkanBackend() override;

  std::string name() const override { return "vulkan"; }
  DeviceInfo device() const override { return dev_.info(); }
  detail::Limits limits() const override;
  bool usable() const override { return !dev_.lost(); }
  detail::FaultPlan* faults() override { return &dev_.faults(); }

  std::unique_ptr<detail::Buffer> allocate(PixelType type, int width, int height) override;
  std::size_t row_pitch(PixelType type, int width) const override {
    return pixel_size(type) * static_cast<std::size_t>((width + kRowAlign - 1) / kRowAlign * kRowAlign);
  }
  void copy_rows(const detail::Buffer& src, int y0, int y1, detail::Buffer& dst, int dst_y) override;
  long long select_max_rows(int width, int radius) const override;
  void upload(ConstImageView src, detail::Buffer& dst) override;
  void download(const detail::Buffer& src, ImageView dst) override;

  void morph(const detail::Buffer& in, detail::Buffer& bright, detail::Buffer& dark, const MorphParams& p) override;
  std::vector<detail::RawCandidate> select(const detail::Buffer& response, const detail::Buffer* mask,
                                           const detail::SelectArgs& args) override;
  std::shared_ptr<const void> make_fit_plan(std::shared_ptr<const detail::FitTemplates> t) override;
  std::vector<Fit> fit(const detail::Buffer& frame, std::span<const Point> at, const detail::FitTemplates& t,
                       const void* plan) override;
  void horn_schunck(const detail::Buffer& i1, const detail::Buffer& i2, detail::Buffer& u, detail::Buffer& v,
                    const detail::FlowArgs& args) override;

  void reserve_select(int width, int rows, int radius) override;

  Device& dev() { return dev_; }

  /// Writes `bytes` into `a` from offset 0 (through a staging copy where memory is separate).
  void write(const Allocation& a, const void* src, std::size_t bytes);
  /// Reads `bytes` of `a` from offset 0 (through a staging copy where memory is separate).
  void read(const Allocation& a, std::size_t bytes, void* dst);

  // ---- K5 primitives (backend.h; pyramid_flow.cpp)
  std::pair<double, double> pyramid_range(const detail::Buffer& i1, const detail::Buffer& i2) override;
  void pyramid_normalise(const detail::Buffer& in, detail::Buffer& out, double lo, double hi) override;
  void pyramid_blur(const detail::Buffer& in, detail::Buffer& tmp, detail::Buffer& out,
                    std::span<const double> weights) override;
  void pyramid_reduce(const detail::Buffer& in, detail::Buffer& out) override;
  void pyramid_prolong(const detail::Buffer& coarse, detail::Buffer& fine) override;
  void pyramid_gradient(const detail::Buffer& b, detail::Buffer& bx, detail::Buffer& by) override;
  void pyramid_warp(const detail::Buffer& a, const detail::Buffer& b, const detail::Buffer& bx,
                    const detail::Buffer& by, const detail::Buffer& u, const detail::Buffer& v, detail::Buffer& ix,
                    detail::Buffer& iy, detail::Buffer& it) override;
  void pyramid_sweeps(const detail::Buffer& ix, const detail::Buffer& iy, const detail::Buffer& it, detail::Buffer& u,
                      detail::Buffer& v, detail::Buffer* next_u, detail::Buffer* next_v, const FlowParams& p) override;
  void pyramid_magnitude(const detail::Buffer& u, const detail::Buffer& v, detail::Buffer* magnitude,
                         detail::Buffer* mask, double tau) override;

 private:
  Device dev_;  // first: destroyed last
  Kernel morph_k_, select_k_, fit_k_;
  Kernel hs_derivatives_k_, hs_step_k_, hs_jacobi_k_, hs_fused_k_, hs_finish_k_;
  std::unique_ptr<Allocation> select_out_;  // reused between K2 calls
  // K5 (pyramid_flow.cpp): its shader, made on first use; the range result and the
  // blur weights of the last few sigmas, kept between calls.
  /// A copy through mapped memory: counted by the test hook (faults.h) as a transfer, and
  /// failed where the hook says, as the staging path's submission would fail.
  void mapped_transfer(const char* what);
  Kernel& pyramid_kernel();
  void pyramid_dispatch(std::int32_t op, std::int32_t pixel, std::initializer_list<Binding> buffers, const void* push,
                        std::uint32_t invocations);
  std::unique_ptr<Kernel> pf_k_;
  std::unique_ptr<Allocation> pf_range_;
  std::vector<std::pair<std::vector<double>, std::unique_ptr<Allocation>>> pf_weights_;
};

}  // namespace daa::vulkan
