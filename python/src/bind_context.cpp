// python/src/bind_context.cpp - daa.Context (K1-K4 on numpy arrays) and daa.Pipeline
// (the K1 -> K2 -> K3 frame plan). Every kernel call releases the GIL and holds the
// context's mutex instead.
#include <optional>
#include <string>

#include "daa_py.h"

namespace daa::py {
namespace {

Polarity parse_polarity(const std::string& name) {
  if (name == "bright") return Polarity::bright;
  if (name == "dark") return Polarity::dark;
  invalid("polarity = '" + name + "' is not 'bright' or 'dark'");
}

nb::dict device_dict(const DeviceInfo& d) {
  nb::dict r;
  r["name"] = d.name, r["vendor"] = d.vendor, r["driver"] = d.driver, r["type"] = d.type;
  return r;
}

FitParams fit_params(int r, int refine, double sigma_min, double sigma_step, int sigma_count) {
  FitParams p;
  p.r = r, p.refine = refine, p.sigma_min = sigma_min, p.sigma_step = sigma_step, p.sigma_count = sigma_count;
  return p;
}

/// A frame plan and the context it belongs to (kept alive by the Python reference). It is
/// released under the context's mutex: another thread may be running on that context.
struct PyPipeline {
  PyPipeline(nb::object o, PyContext* c, FramePipeline p) : owner(std::move(o)), context(c), pipeline(std::move(p)) {}
  PyPipeline(PyPipeline&&) = default;
  ~PyPipeline() {
    const std::lock_guard<std::mutex> lock(context->mutex);
    pipeline = FramePipeline();
  }
  nb::object owner;
  PyContext* context;
  FramePipeline pipeline;
};

/// What Pipeline.run returns.
struct PyFrameResult {
  nb::object candidates, fits;
  nb::dict times;
};

PyFrameResult run_pipeline(PyPipeline& self, nb::handle frame, nb::handle mask) {
  const InputImage in = input_image(frame, "frame");
  std::optional<InputImage> m;
  if (!mask.is_none()) m = input_image(mask, "mask");
  FrameResult r;
  {
    nb::gil_scoped_release unlocked;
    const std::lock_guard<std::mutex> lock(self.context->mutex);
    Image mask_image;
    if (m) mask_image = self.context->ctx.upload(m->view);
    r = self.pipeline.run(in.view, m ? &mask_image : nullptr);
  }
  PyFrameResult out;
  out.candidates = candidates_array(r.candidates, true);
  out.fits = fits_array(r.fits);
  out.times["upload_ms"] = r.times.upload_ms, out.times["morph_ms"] = r.times.morph_ms;
  out.times["select_ms"] = r.times.select_ms, out.times["fit_ms"] = r.times.fit_ms;
  out.times["merge_ms"] = r.times.merge_ms;
  out.times["total_ms"] = r.times.total_ms;
  return out;
}

}  // namespace

void bind_context(nb::module_& m) {
  nb::class_<PyContext>(m, "Context",
                        "One backend on one device (daa::Context). Kernels take 2-D numpy arrays of uint8, uint16 "
                        "or float32 and return new arrays; a call releases the GIL, so contexts on different "
                        "threads run in parallel (calls on one context are serialised).")
      .def(
          "__init__",
          [](PyContext* self, const std::string& spec) {
            std::optional<Context> c;
            {
              nb::gil_scoped_release unlocked;
              c.emplace(Context::open(spec));
            }
            new (self) PyContext(std::move(*c));
          },
          "spec"_a = "auto",
          "Opens a backend by name: 'reference', 'halide', 'opencl', 'opencl:1', 'vulkan:llvmpipe', ...; "
          "'auto' picks $DAA_BACKEND when set, else the fastest available backend.")
      .def_prop_ro(
          "backend", [](PyContext& self) { return self.ctx.backend_name(); }, "The backend's registry name.")
      .def_prop_ro(
          "device", [](PyContext& self) { return self.ctx.device().name; },
          "The device's name, as `daa info` shows it.")
      .def_prop_ro(
          "device_info", [](PyContext& self) { return device_dict(self.ctx.device()); },
          "The device as a dict: name, vendor, driver, type.")
      .def_prop_ro(
          "usable", [](PyContext& self) { return self.ctx.usable(); },
          "False once the device has been lost (every later call raises daa.DeviceError).")
      .def_prop_ro(
          "memory",
          [](PyContext& self) {
            const MemoryStats s = self.ctx.memory_stats();
            nb::dict d;
            d["current"] = s.current, d["peak"] = s.peak;
            return d;
          },
          "Device bytes held now and at peak: {'current', 'peak'}.")
      .def(
          "free_scratch",
          [](PyContext& self) {
            nb::gil_scoped_release unlocked;
            const std::lock_guard<std::mutex> lock(self.mutex);
            self.free_scratch();
          },
          "Releases the device images the context keeps between calls (the inputs and K1 outputs of "
          "the last shape used; a repeated call then allocates no device memory).")
      .def("__repr__",
           [](PyContext& self) {
             return "daa.Context('" + self.ctx.backend_name() + "', device='" + self.ctx.device().name + "')";
           })
      .def(
          "morph",
          [](PyContext& self, nb::handle img, int w) {
            const InputImage in = input_image(img, "img");
            ImageView bv, dv;
            nb::object bright = new_array(in.view.type, in.view.width, in.view.height, bv);
            nb::object dark = new_array(in.view.type, in.view.width, in.view.height, dv);
            {
              nb::gil_scoped_release unlocked;
              const std::lock_guard<std::mutex> lock(self.mutex);
              const Image& dev = self.upload_scratch(0, in.view);
              Image& b = self.scratch(1, in.view.type, in.view.width, in.view.height);
              Image& d = self.scratch(2, in.view.type, in.view.width, in.view.height);
              self.ctx.morph(dev, b, d, MorphParams{w});
              self.ctx.download(b, bv), self.ctx.download(d, dv);
            }
            return nb::make_tuple(bright, dark);
          },
          "img"_a, "w"_a = MorphParams{}.w,
          "K1: the bright-on-dark map M+ and the dark-on-bright map M- of img (window 2w+1), "
          "each of img's dtype. Returns (bright, dark).")
      .def(
          "select",
          [](PyContext& self, nb::handle response, const std::string& polarity, double threshold, int radius,
             int max_count, nb::handle mask) {
            const Polarity pol = parse_polarity(polarity);
            const InputImage in = input_image(response, "response");
            std::optional<InputImage> mk;
            if (!mask.is_none()) mk = input_image(mask, "mask");
            std::vector<Candidate> c;
            {
              nb::gil_scoped_release unlocked;
              const std::lock_guard<std::mutex> lock(self.mutex);
              const Image& dev = self.upload_scratch(0, in.view);
              Image mask_image;
              if (mk) mask_image = self.ctx.upload(mk->view);
              c = self.ctx.select(dev, pol, SelectParams{threshold, radius, max_count}, mk ? &mask_image : nullptr);
            }
            return candidates_array(c, false);
          },
          "response"_a, "polarity"_a = "bright", "threshold"_a = SelectParams{}.threshold,
          "radius"_a = SelectParams{}.radius, "max_count"_a = SelectParams{}.max_count, "mask"_a = nb::none(),
          "K2: candidates of one response map in SPEC order (at most max_count), as a structured array "
          "with fields x, y (int32) and response (float64, f(R)). mask: optional uint8 array, 0 = never a "
          "candidate.")
      .def(
          "fit",
          [](PyContext& self, nb::handle img, nb::handle at, int r, int refine, double sigma_min, double sigma_step,
             int sigma_count) {
            const InputImage in = input_image(img, "img");
            const std::vector<Point> pts = points_of(at);
            const FitParams p = fit_params(r, refine, sigma_min, sigma_step, sigma_count);
            std::vector<Fit> fits;
            {
              nb::gil_scoped_release unlocked;
              const std::lock_guard<std::mutex> lock(self.mutex);
              const Image& dev = self.upload_scratch(0, in.view);
              fits = self.ctx.fit(dev, pts, p);
            }
            return fits_array(fits);
          },
          "img"_a, "at"_a, "r"_a = FitParams{}.r, "refine"_a = FitParams{}.refine,
          "sigma_min"_a = FitParams{}.sigma_min, "sigma_step"_a = FitParams{}.sigma_step,
          "sigma_count"_a = FitParams{}.sigma_count,
          "K3: a Gaussian fit of the (2r+1)^2 window around each position. `at` is select()'s result (any "
          "structured array with integer fields x, y) or an (n, 2) integer array of (x, y). Returns a "
          "structured array: x, y, descriptor (19 float64, SPEC order, see daa.descriptor_names()), sse, u0, "
          "v0, sigma_x_index, sigma_y_index.")
      .def(
          "horn_schunck",
          [](PyContext& self, nb::handle i1, nb::handle i2, double alpha, int iterations, const std::string& variant,
             double omega, nb::handle init_u, nb::handle init_v) {
            FlowParams p;
            p.alpha = alpha, p.iterations = iterations, p.variant = parse_flow_variant(variant), p.omega = omega;
            const InputImage a = input_image(i1, "i1"), b = input_image(i2, "i2");
            if (init_u.is_none() != init_v.is_none()) invalid("init_u and init_v must be given together");
            std::optional<InputImage> iu, iv;
            if (!init_u.is_none()) iu = input_image(init_u, "init_u"), iv = input_image(init_v, "init_v");
            HostImage u, v;
            {
              nb::gil_scoped_release unlocked;
              const std::lock_guard<std::mutex> lock(self.mutex);
              const Image& d1 = self.upload_scratch(0, a.view);
              const Image& d2 = self.upload_scratch(1, b.view);
              Image du, dv;
              if (iu) du = self.ctx.upload(iu->view), dv = self.ctx.upload(iv->view);
              const FlowResult f = self.ctx.horn_schunck(d1, d2, p, iu ? &du : nullptr, iv ? &dv : nullptr);
              u = self.ctx.download(f.u), v = self.ctx.download(f.v);
            }
            return nb::make_tuple(to_numpy(std::move(u)), to_numpy(std::move(v)));
          },
          "i1"_a, "i2"_a, "alpha"_a = FlowParams{}.alpha, "iterations"_a = FlowParams{}.iterations,
          "variant"_a = "gauss_seidel", "omega"_a = FlowParams{}.omega, "init_u"_a = nb::none(),
          "init_v"_a = nb::none(),
          "K4: Horn-Schunck flow from i1 to i2 (same shape and dtype). variant: 'jacobi', 'gauss_seidel', "
          "'sor' (omega) or 'gauss_seidel_lex' (reference only). init_u/init_v: optional float32 initial "
          "flow. Returns (u, v), float32, pixels per frame.")
      .def(
          "horn_schunck_pyramid",
          [](PyContext& self, nb::handle i1, nb::handle i2, double alpha, int warps, int iterations,
             const std::string& variant, double omega, int levels, double presmooth) {
            PyramidFlowParams p;
            p.alpha = alpha, p.warps = warps, p.iterations = iterations, p.variant = parse_flow_variant(variant);
            p.omega = omega, p.levels = levels, p.presmooth = presmooth;
            const InputImage a = input_image(i1, "i1"), b = input_image(i2, "i2");
            HostImage u, v;
            {
              nb::gil_scoped_release unlocked;
              const std::lock_guard<std::mutex> lock(self.mutex);
              const Image& d1 = self.upload_scratch(0, a.view);
              const Image& d2 = self.upload_scratch(1, b.view);
              const FlowResult f = self.ctx.horn_schunck_pyramid(d1, d2, p);
              u = self.ctx.download(f.u), v = self.ctx.download(f.v);
            }
            return nb::make_tuple(to_numpy(std::move(u)), to_numpy(std::move(v)));
          },
          "i1"_a, "i2"_a, "alpha"_a = PyramidFlowParams{}.alpha, "warps"_a = PyramidFlowParams{}.warps,
          "iterations"_a = PyramidFlowParams{}.iterations, "variant"_a = "gauss_seidel",
          "omega"_a = PyramidFlowParams{}.omega, "levels"_a = PyramidFlowParams{}.levels,
          "presmooth"_a = PyramidFlowParams{}.presmooth,
          "K5: coarse-to-fine Horn-Schunck with warping (SPEC K5) from i1 to i2 (same shape and dtype): "
          "`warps` linearisations per level of `iterations` K4 sweeps each; levels = 0 uses as many as fit. "
          "Returns (u, v), float32, pixels per frame. Backends without K5 raise daa.Unsupported.")
      .def(
          "pipeline",
          [](nb::handle self_obj, int width, int height, nb::handle dtype, int w, bool bright, bool dark,
             double threshold, int radius, int max_count, int r, int refine, double sigma_min, double sigma_step,
             int sigma_count) {
            PyContext& self = nb::cast<PyContext&>(self_obj);
            PipelineConfig c;
            c.width = width, c.height = height, c.type = pixel_type_of(dtype, "dtype");
            c.morph = MorphParams{w}, c.bright = bright, c.dark = dark;
            c.select = SelectParams{threshold, radius, max_count};
            c.fit = fit_params(r, refine, sigma_min, sigma_step, sigma_count);
            std::optional<FramePipeline> plan;
            {
              nb::gil_scoped_release unlocked;
              const std::lock_guard<std::mutex> lock(self.mutex);
              plan.emplace(self.ctx.make_pipeline(c));
            }
            return PyPipeline{nb::borrow(self_obj), &self, std::move(*plan)};
          },
          "width"_a, "height"_a, "dtype"_a = "uint8", "w"_a = MorphParams{}.w, "bright"_a = true, "dark"_a = true,
          "threshold"_a = SelectParams{}.threshold, "radius"_a = SelectParams{}.radius,
          "max_count"_a = SelectParams{}.max_count, "r"_a = FitParams{}.r, "refine"_a = FitParams{}.refine,
          "sigma_min"_a = FitParams{}.sigma_min, "sigma_step"_a = FitParams{}.sigma_step,
          "sigma_count"_a = FitParams{}.sigma_count,
          "A K1 -> K2 -> K3 plan for frames of one size and dtype (buffers and templates made once). "
          "bright/dark: select on M+ / M-.");

  nb::class_<PyFrameResult>(m, "PipelineResult", "What Pipeline.run returns.")
      .def_ro("candidates", &PyFrameResult::candidates,
              "Structured array x, y, response, polarity (0 bright, 1 dark): bright ones first, each in K2 order.")
      .def_ro("fits", &PyFrameResult::fits,
              "Structured array as Context.fit returns; fits[i] belongs to candidates[i].")
      .def_ro("times", &PyFrameResult::times, "Per-stage wall-clock times, ms: upload, morph, select, fit, total.")
      .def("__len__", [](PyFrameResult& r) { return nb::len(r.candidates); })
      .def("__repr__", [](PyFrameResult& r) {
        return "daa.PipelineResult(" + std::to_string(nb::len(r.candidates)) + " candidates)";
      });

  nb::class_<PyPipeline>(m, "Pipeline", "A K1 -> K2 -> K3 frame plan made by Context.pipeline().")
      .def("run", &run_pipeline, "frame"_a, "mask"_a = nb::none(),
           "Runs one frame (shape and dtype as planned). mask: optional uint8 array, 0 = never a candidate.")
      .def_prop_ro("width", [](PyPipeline& p) { return p.pipeline.config().width; })
      .def_prop_ro("height", [](PyPipeline& p) { return p.pipeline.config().height; })
      .def_prop_ro("dtype", [](PyPipeline& p) { return numpy_dtype(p.pipeline.config().type); });
}

}  // namespace daa::py
