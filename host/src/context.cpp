// host/src/context.cpp - the public API: validates every argument once, then hands valid,
// device-resident work to the backend.
#include "daa/context.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <new>

#include "../../backends/reference/reference.h"
#include "access.h"
#include "bands.h"
#include "context_state.h"
#include "validate.h"

namespace daa {

using detail::fail;

const char* version() { return DAA_VERSION_STRING; }

PixelType Image::type() const { return buffer_ ? buffer_->type : PixelType::u8; }
int Image::width() const { return buffer_ ? buffer_->width : 0; }
int Image::height() const { return buffer_ ? buffer_->height : 0; }

std::vector<BackendInfo> list_backends() {
  std::vector<BackendInfo> out;
  for (const auto& entry : detail::registry()) {
    BackendInfo info;
    info.name = entry.name;
    for (const auto& o : entry.options) info.options.push_back(o.key + ": " + o.help);
    try {
      info.devices = entry.probe();
      info.available = !info.devices.empty();
      if (!info.available) info.reason = "no device found";
    } catch (const std::exception& e) {
      info.available = false;
      info.reason = e.what();
    }
    out.push_back(std::move(info));
  }
  return out;
}

Context::Context(Context&&) noexcept = default;
Context& Context::operator=(Context&&) noexcept = default;
Context::~Context() = default;

Context Context::open(std::string_view spec_in) {
  std::string spec(spec_in);
  if (spec.empty() || spec == "auto") {
    const char* env = std::getenv("DAA_BACKEND");
    spec = (env && *env) ? env : "auto";
  }
  // "name[:device][,key=value]...": the options after the first comma.
  const std::string head = spec.substr(0, spec.find(','));
  const std::string tail = spec.find(',') == std::string::npos ? "" : spec.substr(spec.find(',') + 1);
  const std::string name = head.substr(0, head.find(':'));
  const std::string selector = head.find(':') == std::string::npos ? "" : head.substr(head.find(':') + 1);
  const auto& reg = detail::registry();
  std::string known;
  for (const auto& e : reg) known += (known.empty() ? "" : ", ") + e.name;

  const detail::BackendEntry* chosen = nullptr;
  if (name == "auto") {
    if (!tail.empty()) fail("backend 'auto' takes no options ('" + tail + "'); name the backend");
    for (const auto& e : reg) {
      try {
        if (e.probe().empty()) continue;
      } catch (const Error&) {
        continue;
      }
      if (!chosen || e.priority > chosen->priority) chosen = &e;
    }
    if (!chosen) throw Error(ErrorCategory::unsupported, "backend 'auto': no backend can run here");
  } else {
    for (const auto& e : reg)
      if (e.name == name) chosen = &e;
    if (!chosen) fail("backend = '" + name + "' is unknown (auto, " + known + ")");
  }
  detail::OpenOptions options(chosen->name);
  for (std::size_t at = 0; !tail.empty() && at != std::string::npos;) {
    const std::size_t next = tail.find(',', at);
    const std::string item = tail.substr(at, next == std::string::npos ? std::string::npos : next - at);
    at = next == std::string::npos ? next : next + 1;
    const std::size_t eq = item.find('=');
    const std::string key = item.substr(0, eq);
    std::string declared;
    bool found = false;
    for (const auto& o : chosen->options) {
      declared += (declared.empty() ? "" : ", ") + o.key;
      found = found || o.key == key;
    }
    if (eq == std::string::npos || key.empty())
      fail("option '" + item + "' of backend '" + chosen->name + "' is not key=value");
    if (!found)
      fail("option '" + key + "' is unknown for backend '" + chosen->name + "' (" +
           (declared.empty() ? std::string("it takes none") : "it takes " + declared) + ")");
    options.set(key, item.substr(eq + 1));
  }
  if (name != "auto") {
    std::vector<DeviceInfo> devices;
    try {
      devices = chosen->probe();
    } catch (const Error& e) {
      throw Error(ErrorCategory::unsupported, "backend '" + name + "' cannot run here: " + e.what());
    }
    if (devices.empty()) throw Error(ErrorCategory::unsupported, "backend '" + name + "' cannot run here: no device");
  }
  Context ctx;
  ctx.state_ = std::make_shared<detail::ContextState>();
  ctx.state_->backend = chosen->open(selector, options);
  ctx.state_->name = chosen->name;
  return ctx;
}

std::string Context::backend_name() const { return state_->name; }
DeviceInfo Context::device() const { return state_->backend->device(); }
bool Context::usable() const { return state_->backend->usable(); }
MemoryStats Context::memory_stats() const { return state_->backend->memory(); }
void Context::reset_peak_memory() { state_->backend->reset_peak_memory(); }

void Context::check_owner(const Image& image, const char* argument) const {
  if (!image.valid()) fail(std::string(argument) + " is an empty image");
  if (image.owner_ != state_)
    fail(std::string(argument) + " belongs to another context (images are not copied between contexts)");
  state_->check_usable();
}

Image Context::create_image(PixelType type, int width, int height) {
  if (type != PixelType::u8 && type != PixelType::u16 && type != PixelType::f32)
    fail("type = " + std::to_string(static_cast<int>(type)) + " is not a pixel type (u8, u16, f32)");
  detail::check_size("width", width, "height", height);
  state_->check_usable();
  const std::size_t bytes = pixel_size(type) * static_cast<std::size_t>(width) * height;
  if (bytes > state_->backend->limits().max_buffer_bytes)
    throw Error(ErrorCategory::unsupported, "image of " + std::to_string(bytes) + " bytes exceeds backend '" +
                                                state_->name + "' buffer limit of " +
                                                std::to_string(state_->backend->limits().max_buffer_bytes));
  Image img;
  try {
    img.buffer_ = state_->backend->allocate(type, width, height);
  } catch (const std::bad_alloc&) {
    throw Error(ErrorCategory::out_of_memory, "allocating a " + std::string(to_string(type)) + " " +
                                                  std::to_string(width) + "x" + std::to_string(height) +
                                                  " image failed");
  }
  img.owner_ = state_;
  return img;
}

Image Context::upload(ConstImageView src) {
  detail::check_view("src", src);
  detail::check_finite("src", src);
  Image img = create_image(src.type, src.width, src.height);
  state_->backend->upload(src, *img.buffer_);
  return img;
}

void Context::upload(ConstImageView src, Image& dst) {
  detail::check_view("src", src);
  check_owner(dst, "dst");
  if (src.type != dst.type() || src.width != dst.width() || src.height != dst.height())
    fail("src is " + detail::describe(src) + ", must match dst (" + to_string(dst.type()) + " " +
         std::to_string(dst.width()) + "x" + std::to_string(dst.height()) + ")");
  detail::check_finite("src", src);
  state_->backend->upload(src, *dst.buffer_);
}

void Context::download(const Image& src, ImageView dst) {
  check_owner(src, "src");
  detail::check_view("dst", dst);
  if (dst.type != src.type() || dst.width != src.width() || dst.height != src.height())
    fail("dst is " + detail::describe(dst) + ", must match src (" + to_string(src.type()) + " " +
         std::to_string(src.width()) + "x" + std::to_string(src.height()) + ")");
  state_->backend->download(*src.buffer_, dst);
}

HostImage Context::download(const Image& src) {
  check_owner(src, "src");
  HostImage out(src.type(), src.width(), src.height());
  state_->backend->download(*src.buffer_, out.view());
  return out;
}

static void check_same_shape(const Image& a, const char* an, const Image& b, const char* bn) {
  if (a.type() != b.type() || a.width() != b.width() || a.height() != b.height())
    fail(std::string(bn) + " is " + to_string(b.type()) + " " + std::to_string(b.width()) + "x" +
         std::to_string(b.height()) + ", must match " + an + " (" + to_string(a.type()) + " " +
         std::to_string(a.width()) + "x" + std::to_string(a.height()) + ")");
}

MorphMaps Context::morph(const Image& in, const MorphParams& params) {
  check_owner(in, "in");
  detail::check_params(params);
  MorphMaps maps{create_image(in.type(), in.width(), in.height()), create_image(in.type(), in.width(), in.height())};
  detail::banded_morph(*state_->backend, *in.buffer_, *maps.bright.buffer_, *maps.dark.buffer_, params);
  return maps;
}

void Context::morph(const Image& in, Image& bright, Image& dark, const MorphParams& params) {
  check_owner(in, "in");
  check_owner(bright, "bright");
  check_owner(dark, "dark");
  check_same_shape(in, "in", bright, "bright");
  check_same_shape(in, "in", dark, "dark");
  if (bright.buffer_ == in.buffer_ || dark.buffer_ == in.buffer_ || bright.buffer_ == dark.buffer_)
    fail("morph: in, bright and dark must be three different images");
  detail::check_params(params);
  detail::banded_morph(*state_->backend, *in.buffer_, *bright.buffer_, *dark.buffer_, params);
}

static void check_mask(const Image* mask, const Image& like) {
  if (!mask) return;
  if (mask->type() != PixelType::u8 || mask->width() != like.width() || mask->height() != like.height())
    fail("mask is " + std::string(to_string(mask->type())) + " " + std::to_string(mask->width()) + "x" +
         std::to_string(mask->height()) + ", must be u8 " + std::to_string(like.width()) + "x" +
         std::to_string(like.height()));
}

std::vector<Candidate> Context::select(const Image& response, Polarity polarity, const SelectParams& params,
                                       const Image* mask) {
  check_owner(response, "response");
  if (mask) check_owner(*mask, "mask");
  check_mask(mask, response);
  detail::check_params(params);
  if (polarity != Polarity::bright && polarity != Polarity::dark)
    fail("polarity = " + std::to_string(static_cast<int>(polarity)) + " is unknown (bright, dark)");
  const auto raw = detail::banded_select(*state_->backend, *response.buffer_, mask ? mask->buffer_.get() : nullptr,
                                         detail::make_select_args(response.type(), params));
  std::vector<Candidate> out;
  out.reserve(raw.size());
  const double scale = pixel_scale(response.type());
  for (const auto& c : raw) out.push_back(Candidate{c.x, c.y, c.response / scale, polarity});
  return out;
}

FitPlan Context::make_fit_plan(const FitParams& params) {
  detail::check_params(params);
  state_->check_usable();
  FitPlan plan;
  plan.params_ = params;
  auto templates = detail::make_fit_templates(params);
  auto backend_plan = state_->backend->make_fit_plan(templates);
  // Keep both alive: the host templates and whatever the backend made of them.
  plan.impl_ = std::make_shared<std::pair<std::shared_ptr<const detail::FitTemplates>, std::shared_ptr<const void>>>(
      templates, backend_plan);
  plan.owner_ = state_;
  return plan;
}

std::vector<Fit> Context::fit(const Image& frame, std::span<const Point> at, const FitPlan& plan) {
  check_owner(frame, "frame");
  if (!plan.impl_) fail("plan is empty (make it with Context::make_fit_plan)");
  if (plan.owner_ != state_) fail("plan belongs to another context");
  for (std::size_t i = 0; i < at.size(); ++i)
    if (at[i].x < 0 || at[i].x >= frame.width() || at[i].y < 0 || at[i].y >= frame.height())
      fail("at[" + std::to_string(i) + "] = (" + std::to_string(at[i].x) + ", " + std::to_string(at[i].y) +
           ") is outside the frame [0, " + std::to_string(frame.width() - 1) + "] x [0, " +
           std::to_string(frame.height() - 1) + "]");
  if (at.empty()) return {};
  const auto& pair =
      *static_cast<const std::pair<std::shared_ptr<const detail::FitTemplates>, std::shared_ptr<const void>>*>(
          plan.impl_.get());
  std::vector<Fit> fits = detail::banded_fit(*state_->backend, *frame.buffer_, at, *pair.first, pair.second.get());
  // The float64 end of K3 (refine > 0) is the host's, for every backend: from the grid cell
  // in a host copy of the frame (near the optimum LM resolves SSE differences below float32's
  // rounding, where a float32 LM stalls).
  if (pair.first->params.refine > 0 && !state_->backend->refines_fits()) {
    const HostImage host = download(frame);
    reference::refine_fits(host.view(), fits, *pair.first);
  }
  return fits;
}

std::vector<Fit> Context::fit(const Image& frame, std::span<const Point> at, const FitParams& params) {
  return fit(frame, at, make_fit_plan(params));
}

std::vector<Fit> Context::fit(const Image& frame, std::span<const Candidate> at, const FitPlan& plan) {
  std::vector<Point> points;
  points.reserve(at.size());
  for (const auto& c : at) points.push_back(Point{c.x, c.y});
  return fit(frame, points, plan);
}

FlowResult Context::horn_schunck(const Image& i1, const Image& i2, const FlowParams& params, const Image* init_u,
                                 const Image* init_v) {
  check_owner(i1, "i1");
  check_owner(i2, "i2");
  check_same_shape(i1, "i1", i2, "i2");
  detail::check_params(params);
  if (!state_->backend->runs(params.variant)) {
    std::string runs;
    for (FlowVariant v :
         {FlowVariant::jacobi, FlowVariant::gauss_seidel, FlowVariant::sor, FlowVariant::gauss_seidel_lex})
      if (state_->backend->runs(v)) runs += (runs.empty() ? "" : ", ") + std::string(to_string(v));
    throw Error(ErrorCategory::unsupported, "variant = " + std::string(to_string(params.variant)) +
                                                " is not run by backend '" + state_->name + "' (it runs " + runs +
                                                (params.variant == FlowVariant::gauss_seidel_lex
                                                     ? "; raster order is sequential: the reference runs it)"
                                                     : ")"));
  }
  if ((init_u == nullptr) != (init_v == nullptr)) fail("init_u and init_v must be given together");
  FlowResult r;
  r.u = create_image(PixelType::f32, i1.width(), i1.height());
  r.v = create_image(PixelType::f32, i1.width(), i1.height());
  if (init_u) {
    check_owner(*init_u, "init_u");
    check_owner(*init_v, "init_v");
    check_same_shape(r.u, "a f32 flow field of the frames' size", *init_u, "init_u");
    check_same_shape(r.u, "a f32 flow field of the frames' size", *init_v, "init_v");
    // The backend updates u, v in place; copy so the caller's initial flow is kept.
    HostImage hu = download(*init_u), hv = download(*init_v);
    state_->backend->upload(hu.view(), *r.u.buffer_);
    state_->backend->upload(hv.view(), *r.v.buffer_);
  } else {
    HostImage zero(PixelType::f32, i1.width(), i1.height());
    state_->backend->upload(zero.view(), *r.u.buffer_);
    state_->backend->upload(zero.view(), *r.v.buffer_);
  }
  detail::FlowArgs args{params};
  if (params.want_magnitude) {
    r.magnitude = create_image(PixelType::f32, i1.width(), i1.height());
    args.magnitude = r.magnitude.buffer_.get();
  }
  if (params.want_mask) {
    r.mask = create_image(PixelType::u8, i1.width(), i1.height());
    args.mask = r.mask.buffer_.get();
  }
  detail::banded_horn_schunck(*state_->backend, *i1.buffer_, *i2.buffer_, *r.u.buffer_, *r.v.buffer_, args);
  return r;
}

}  // namespace daa

namespace daa::detail {

Backend& Access::backend(Context& context) { return *context.state_->backend; }

Buffer& Access::buffer(const Image& image) {
  if (!image.buffer_) fail("image is empty");
  return *image.buffer_;
}

SelectArgs make_select_args(PixelType type, const SelectParams& params) {
  SelectArgs a;
  a.radius = params.radius;
  a.max_count = params.max_count;
  const double raw = params.threshold * pixel_scale(type);
  // Integer maps: the largest k with k / scale <= T in double arithmetic, so that R > k
  // <=> R / scale > T exactly as the host would compute f(R) (T * scale alone can round
  // across an integer). Clamped to the range where the int64 conversion is defined.
  const double scale = pixel_scale(type);
  std::int64_t k = static_cast<std::int64_t>(std::floor(std::clamp(raw, -1e6, 1e6)));
  while (static_cast<double>(k + 1) / scale <= params.threshold && k < 1000000) ++k;
  while (static_cast<double>(k) / scale > params.threshold && k > -1000000) --k;
  a.threshold_int = k;
  // f32 maps: the largest float <= raw gives the same test for every float R.
  float f = static_cast<float>(std::clamp(raw, -3.0e38, 3.0e38));
  if (static_cast<double>(f) > raw) f = std::nextafter(f, -INFINITY);
  a.threshold_f32 = f;
  return a;
}

std::shared_ptr<const FitTemplates> make_fit_templates(const FitParams& params) {
  auto t = std::make_shared<FitTemplates>();
  t->params = params;
  const int r = params.r, span = 4 * r + 1;
  t->sigmas.resize(params.sigma_count);
  t->g.resize(static_cast<std::size_t>(params.sigma_count) * span);
  for (int k = 0; k < params.sigma_count; ++k) {
    const double s = params.sigma_min + k * params.sigma_step;
    t->sigmas[k] = s;
    for (int i = 0; i < span; ++i) {
      const double d = i - 2 * r;
      t->g[static_cast<std::size_t>(k) * span + i] = std::exp(-d * d / (2.0 * s * s));
    }
  }
  return t;
}

}  // namespace daa::detail
