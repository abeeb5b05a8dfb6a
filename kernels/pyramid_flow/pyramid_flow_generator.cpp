// kernels/pyramid_flow/pyramid_flow_generator.cpp - K5's device steps (docs/SPEC.md, K5) as
// Halide AOT generators, one per step; the host runs the pyramid on them
// (host/src/pyramid_flow.cpp) and the sweeps are K4's own hs_iterate on the warp's Ix, Iy, It.
//
//   pf_range      per row y: min and max of the raw pixel values of both frames (the host
//                 combines the rows and applies f(I) in float64)
//   pf_normalise  (f(I) - lo) / range
//   pf_blur       one pass of the separable blur, along x (columns=false) or y; weights g[0..2r]
//   pf_reduce     the 2x2 mean onto the output's (ceil(W/2) x ceil(H/2)) grid
//   pf_prolong    fine = 2 * bilinear(coarse, (x - 1/2) / 2, (y - 1/2) / 2)
//   pf_gradient   central differences (Bx, By)
//   pf_warp       bicubic (Keys, a = -0.5) B, Bx, By at (x + u, y + v): Ix, Iy and
//                 It = B(x + u, y + v) - A - Ix u - Iy v
//   pf_rden       1 / (alpha^2 + Ix^2 + Iy^2), the coefficient hs_iterate takes
//
// Every read goes through the replicate border, as in pyramid_flow.cl; the arithmetic is in
// the same order as that kernel's. Two schedules: on the host CPU strips of rows in
// parallel, vectorised along x; on a GPU target one kernel per step, gpu_tile blocks of
// gpu_tile_x x gpu_tile_y work-items (kernels/halide_gpu_schedule.h). No step has an
// intermediate in device memory (the blur's sum is per work-item), so Vulkan's 64-byte
// rule concerns only the buffers the backend passes in.
#include "../halide_gpu_schedule.h"
#include "../halide_intensity.h"
#include "Halide.h"

using namespace Halide;

namespace {

using daa_hl::intensity;

// Every step's generator parameters: the work-group size of the GPU schedule.
template <class G>
class Step : public Generator<G> {
 public:
  GeneratorParam<int> gpu_tile_x{"gpu_tile_x", 16}, gpu_tile_y{"gpu_tile_y", 8};

 protected:
  // A 2-D image stage: on a GPU gpu_tile blocks; on the CPU strips of 16 rows in parallel,
  // vectorised along x.
  void image_2d(Func f, const Var& x, const Var& y) {
    const Target t = this->get_target();
    if (t.has_gpu_feature()) {
      daa_gpu::tile_2d(f, x, y, gpu_tile_x, gpu_tile_y);
      return;
    }
    Var yo{"yo"}, yi{"yi"};
    f.split(y, yo, yi, 16, TailStrategy::GuardWithIf)
        .parallel(yo)
        .vectorize(x, t.natural_vector_size<float>(), TailStrategy::GuardWithIf);
  }
};

class PfRange : public Step<PfRange> {
 public:
  Input<Buffer<void, 2>> a{"a"}, b{"b"};  // a.type = b.type = uint8|uint16|float32
  // (min, max) of row y, raw values, in a 1 x height image (x is 0: the backend's buffers
  // are 2-D).
  Output<Func> rows{"rows", {Float(32), Float(32)}, 2};
  Var x{"x"}, y{"y"};
  void generate() {
    RDom r(0, a.width());
    Expr fa = cast<float>(a(r, y)), fb = cast<float>(b(r, y));
    Func acc("acc");  // the row's running (min, max), per thread: no device intermediate
    acc(x, y) = Tuple(cast<float>(a(0, y)), cast<float>(a(0, y)));
    acc(x, y) = Tuple(min(acc(x, y)[0], min(fa, fb)), max(acc(x, y)[1], max(fa, fb)));
    rows(x, y) = Tuple(acc(x, y)[0], acc(x, y)[1]);
    Var yo{"yo"}, yi{"yi"};
    if (get_target().has_gpu_feature()) {
      // One work-item per row: a few thousand rows fill an embedded GPU.
      const int tx = gpu_tile_x, ty = gpu_tile_y;
      rows.gpu_tile(y, yo, yi, tx * ty, TailStrategy::GuardWithIf);
    } else {
      rows.split(y, yo, yi, 8, TailStrategy::GuardWithIf).parallel(yo);
    }
    acc.compute_at(rows, yi);
  }
};

class PfNormalise : public Step<PfNormalise> {
 public:
  Input<Buffer<void, 2>> in{"in"};  // in.type = uint8|uint16|float32
  Input<float> lo{"lo"}, range{"range"};
  Output<Buffer<float, 2>> out{"out"};
  Var x{"x"}, y{"y"};
  void generate() {
    out(x, y) = (intensity(in(x, y)) - lo) / range;
    image_2d(out, x, y);
  }
};

class PfBlur : public Step<PfBlur> {
 public:
  GeneratorParam<bool> columns{"columns", false};
  Input<Buffer<float, 2>> in{"in"};
  Input<Buffer<float, 2>> g{"g"};  // (2r + 1) x 1 weights, the centre in the middle
  Output<Buffer<float, 2>> out{"out"};
  Var x{"x"}, y{"y"};
  void generate() {
    Func c = BoundaryConditions::repeat_edge(in);
    const Expr r = g.dim(0).extent() / 2;
    RDom t(0, g.dim(0).extent());
    Func sum("sum");
    sum(x, y) = 0.0f;
    if (columns)
      sum(x, y) += g(t, 0) * c(x, y + t - r);
    else
      sum(x, y) += g(t, 0) * c(x + t - r, y);
    out(x, y) = sum(x, y);
    if (get_target().has_gpu_feature()) {
      const int tx = gpu_tile_x, ty = gpu_tile_y;
      Var xo{"xo"}, yo{"yo"}, xi{"xi"}, yi{"yi"};
      out.gpu_tile(x, y, xo, yo, xi, yi, tx, ty, TailStrategy::GuardWithIf);
      sum.compute_at(out, xi);  // per work-item: no device intermediate
    } else {
      image_2d(out, x, y);
      sum.compute_at(out, x).vectorize(x);
      sum.update().vectorize(x);
    }
  }
};

class PfReduce : public Step<PfReduce> {
 public:
  Input<Buffer<float, 2>> in{"in"};
  Output<Buffer<float, 2>> out{"out"};
  Var x{"x"}, y{"y"};
  void generate() {
    Func c = BoundaryConditions::repeat_edge(in);
    out(x, y) = 0.25f * (((c(2 * x, 2 * y) + c(2 * x + 1, 2 * y)) + c(2 * x, 2 * y + 1)) + c(2 * x + 1, 2 * y + 1));
    image_2d(out, x, y);
  }
};

class PfProlong : public Step<PfProlong> {
 public:
  Input<Buffer<float, 2>> coarse{"coarse"};
  Output<Buffer<float, 2>> fine{"fine"};
  Var x{"x"}, y{"y"};
  void generate() {
    Func c = BoundaryConditions::repeat_edge(coarse);
    Expr px = (cast<float>(x) - 0.5f) * 0.5f, py = (cast<float>(y) - 0.5f) * 0.5f;
    Expr x0 = floor(px), y0 = floor(py), fx = px - x0, fy = py - y0;
    Expr ix = cast<int>(x0), iy = cast<int>(y0);
    Expr top = (1.0f - fx) * c(ix, iy) + fx * c(ix + 1, iy);
    Expr bot = (1.0f - fx) * c(ix, iy + 1) + fx * c(ix + 1, iy + 1);
    fine(x, y) = 2.0f * ((1.0f - fy) * top + fy * bot);
    image_2d(fine, x, y);
  }
};

class PfGradient : public Step<PfGradient> {
 public:
  Input<Buffer<float, 2>> b{"b"};
  Output<Func> grad{"grad", {Float(32), Float(32)}, 2};  // (Bx, By)
  Var x{"x"}, y{"y"};
  void generate() {
    Func c = BoundaryConditions::repeat_edge(b);
    grad(x, y) = Tuple(0.5f * (c(x + 1, y) - c(x - 1, y)), 0.5f * (c(x, y + 1) - c(x, y - 1)));
    image_2d(grad, x, y);
  }
};

class PfWarp : public Step<PfWarp> {
 public:
  Input<Buffer<float, 2>> a{"a"}, b{"b"}, bx{"bx"}, by{"by"}, u{"u"}, v{"v"};
  Output<Func> lin{"lin", {Float(32), Float(32), Float(32)}, 2};  // (Ix, Iy, It)
  Var x{"x"}, y{"y"};

  // Keys' cubic convolution weight (a = -0.5) of tap i in -1..2 at fraction t.
  static Expr keys(int i, const Expr& t) {
    Expr t2 = t * t, t3 = t2 * t;
    switch (i) {
      case 0:
        return -0.5f * t3 + t2 - 0.5f * t;
      case 1:
        return 1.5f * t3 - 2.5f * t2 + 1.0f;
      case 2:
        return -1.5f * t3 + 2.0f * t2 + 0.5f * t;
      default:
        return 0.5f * t3 - 0.5f * t2;
    }
  }

  void generate() {
    const Expr w = a.width(), h = a.height();
    Expr uu = u(x, y), vv = v(x, y);
    // Far outside the frame every tap is the replicated corner; clamp first so the int
    // conversion stays defined for any flow.
    Expr px = clamp(cast<float>(x) + uu, -4.0f, cast<float>(w) + 4.0f);
    Expr py = clamp(cast<float>(y) + vv, -4.0f, cast<float>(h) + 4.0f);
    Expr x0 = floor(px), y0 = floor(py);
    Expr ix0 = cast<int>(x0), iy0 = cast<int>(y0);
    // One Func per warped image: each tap's index and weight arithmetic is repeated three
    // times, but a vector of one image's 16 taps fits the registers where all 48 do not.
    auto bicubic = [&](const Input<Buffer<float, 2>>& img, const char* name) {
      Expr s = 0.0f;
      for (int j = 0; j < 4; ++j) {
        Expr cy = clamp(iy0 - 1 + j, 0, h - 1);
        Expr r = 0.0f;
        for (int i = 0; i < 4; ++i) r = r + keys(i, px - x0) * img(clamp(ix0 - 1 + i, 0, w - 1), cy);
        s = s + keys(j, py - y0) * r;
      }
      Func f(name);
      f(x, y) = s;
      return f;
    };
    Func wb = bicubic(b, "wb"), wx = bicubic(bx, "wx"), wy = bicubic(by, "wy");
    lin(x, y) = Tuple(wx(x, y), wy(x, y), ((wb(x, y) - a(x, y)) - wx(x, y) * uu) - wy(x, y) * vv);
    if (get_target().has_gpu_feature()) {
      image_2d(lin, x, y);  // the three inlined: per work-item registers
      return;
    }
    // CPU: each image's taps one vector at a time (its gathers are scalar loads: 48 at once
    // spilled; 2048x2048 at 2 cores: 190 -> 110 ms a warp).
    const int vec = get_target().natural_vector_size<float>();
    Var xo{"xo"}, xi{"xi"}, yo{"yo"}, yi{"yi"};
    lin.split(y, yo, yi, 16, TailStrategy::GuardWithIf)
        .parallel(yo)
        .split(x, xo, xi, vec, TailStrategy::GuardWithIf)
        .vectorize(xi);
    for (Func f : {wb, wx, wy}) f.compute_at(lin, xo).vectorize(x, vec, TailStrategy::GuardWithIf);
  }
};

class PfRden : public Step<PfRden> {
 public:
  Input<Buffer<float, 2>> ix{"ix"}, iy{"iy"};
  Input<float> alpha{"alpha"};
  Output<Buffer<float, 2>> rden{"rden"};
  Var x{"x"}, y{"y"};
  void generate() {
    rden(x, y) = 1.0f / (alpha * alpha + ix(x, y) * ix(x, y) + iy(x, y) * iy(x, y));  // as hs_derivs
    image_2d(rden, x, y);
  }
};

}  // namespace

HALIDE_REGISTER_GENERATOR(PfRange, pf_range)
HALIDE_REGISTER_GENERATOR(PfNormalise, pf_normalise)
HALIDE_REGISTER_GENERATOR(PfBlur, pf_blur)
HALIDE_REGISTER_GENERATOR(PfReduce, pf_reduce)
HALIDE_REGISTER_GENERATOR(PfProlong, pf_prolong)
HALIDE_REGISTER_GENERATOR(PfGradient, pf_gradient)
HALIDE_REGISTER_GENERATOR(PfWarp, pf_warp)
HALIDE_REGISTER_GENERATOR(PfRden, pf_rden)
