// host/src/context_pyramid_flow.cpp - K5's public API: validates, then runs the host's one
// K5 orchestration (pyramid_flow.cpp) on the context's backend.
#include <new>

#include "context_state.h"
#include "daa/context.h"
#include "pyramid_flow.h"
#include "validate.h"

namespace daa {

using detail::fail;

PyramidFlowPlan::PyramidFlowPlan() = default;
PyramidFlowPlan::PyramidFlowPlan(PyramidFlowPlan&&) noexcept = default;
// impl_ is released before owner_ (a defaulted assignment would replace owner_ first, and
// the backend could be destroyed under impl_'s buffers).
PyramidFlowPlan& PyramidFlowPlan::operator=(PyramidFlowPlan&& other) noexcept {
  if (this == &other) return *this;
  impl_.reset();
  impl_ = std::move(other.impl_);
  owner_ = std::move(other.owner_);
  return *this;
}
PyramidFlowPlan::~PyramidFlowPlan() = default;

static const detail::PyramidFlowState& state_of(const std::unique_ptr<detail::PyramidFlowState>& impl) {
  if (!impl) fail("plan is empty (make it with Context::make_pyramid_flow_plan)");
  return *impl;
}
const PyramidFlowParams& PyramidFlowPlan::params() const { return state_of(impl_).params; }
PixelType PyramidFlowPlan::type() const { return state_of(impl_).type; }
int PyramidFlowPlan::width() const { return state_of(impl_).width; }
int PyramidFlowPlan::height() const { return state_of(impl_).height; }
int PyramidFlowPlan::levels() const { return static_cast<int>(state_of(impl_).levels.size()); }
std::size_t PyramidFlowPlan::device_bytes() const { return state_of(impl_).bytes; }

PyramidFlowPlan Context::make_pyramid_flow_plan(PixelType type, int width, int height,
                                                const PyramidFlowParams& params) {
  if (type != PixelType::u8 && type != PixelType::u16 && type != PixelType::f32)
    fail("type = " + std::to_string(static_cast<int>(type)) + " is not a pixel type (u8, u16, f32)");
  detail::check_size("width", width, "height", height);
  detail::check_params(params);
  if (!state_->backend->usable())
    throw Error(ErrorCategory::device, "context '" + state_->name + "' has lost its device; open a new context");
  const std::size_t level_bytes = 4 * static_cast<std::size_t>(width) * height;
  if (level_bytes > state_->backend->limits().max_buffer_bytes)
    throw Error(ErrorCategory::unsupported, "K5 on a " + std::to_string(width) + "x" + std::to_string(height) +
                                                " frame needs f32 buffers of " + std::to_string(level_bytes) +
                                                " bytes, above backend '" + state_->name + "' buffer limit of " +
                                                std::to_string(state_->backend->limits().max_buffer_bytes));
  PyramidFlowPlan plan;
  try {
    plan.impl_ = detail::make_pyramid_flow_state(*state_->backend, type, width, height, params);
  } catch (const std::bad_alloc&) {
    throw Error(ErrorCategory::out_of_memory,
                "allocating K5's pyramid for " + std::to_string(width) + "x" + std::to_string(height) + " failed");
  }
  plan.owner_ = state_;
  return plan;
}

FlowResult Context::horn_schunck_pyramid(const Image& i1, const Image& i2, PyramidFlowPlan& plan) {
  check_owner(i1, "i1");
  check_owner(i2, "i2");
  if (!plan.impl_) fail("plan is empty (make it with Context::make_pyramid_flow_plan)");
  if (plan.owner_ != state_) fail("plan belongs to another context");
  const detail::PyramidFlowState& s = *plan.impl_;
  for (const auto& [image, name] : {std::pair{&i1, "i1"}, std::pair{&i2, "i2"}})
    if (image->type() != s.type || image->width() != s.width || image->height() != s.height)
      fail(std::string(name) + " is " + to_string(image->type()) + " " + std::to_string(image->width()) + "x" +
           std::to_string(image->height()) + ", must match the plan (" + to_string(s.type) + " " +
           std::to_string(s.width) + "x" + std::to_string(s.height) + ")");
  FlowResult r;
  r.u = create_image(PixelType::f32, s.width, s.height);
  r.v = create_image(PixelType::f32, s.width, s.height);
  if (s.params.want_magnitude) r.magnitude = create_image(PixelType::f32, s.width, s.height);
  if (s.params.want_mask) r.mask = create_image(PixelType::u8, s.width, s.height);
  detail::run_pyramid_flow(*state_->backend, *plan.impl_, *i1.buffer_, *i2.buffer_, *r.u.buffer_, *r.v.buffer_,
                           r.magnitude.valid() ? r.magnitude.buffer_.get() : nullptr,
                           r.mask.valid() ? r.mask.buffer_.get() : nullptr);
  return r;
}

FlowResult Context::horn_schunck_pyramid(const Image& i1, const Image& i2, const PyramidFlowParams& params) {
  check_owner(i1, "i1");
  check_owner(i2, "i2");
  detail::check_params(params);
  PyramidFlowPlan plan = make_pyramid_flow_plan(i1.type(), i1.width(), i1.height(), params);
  return horn_schunck_pyramid(i1, i2, plan);
}

}  // namespace daa
