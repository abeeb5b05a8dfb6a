// kernels/horn_schunck/horn_schunck_generator.cpp - K4 (SPEC.md), Horn-Schunck optical flow,
// as two Halide AOT generators:
//
//   hs_derivs   E = f(I); Ix, Iy, It over the 2x2x2 cube (replicate) and
//               rden = 1 / (alpha^2 + Ix^2 + Iy^2), once per frame pair
//   hs_iterate  `fused` sweeps of one variant, u/v in, u/v out:
//               ū = 1/6 [u(x±1,y) + u(x,y±1)] + 1/12 [u(x±1,y±1)]   (replicate)
//               t = (Ix ū + Iy v̄ + It) rden;  u <- ū - Ix t;  v <- v̄ - Iy t
//     jacobi        one stage per sweep, every pixel reads the previous sweep
//     gauss_seidel  four stages per sweep, colour c = (x mod 2) + 2 (y mod 2) in order 0..3,
//                   a stage updates its colour from the newest values, copies the others
//     sor           as gauss_seidel with u <- (1 - omega) u + omega u_GS
//
// Every stage reads the previous one through repeat_edge at the image bounds, so a tile's
// intermediate sweeps are clamped where the definition clamps, and nowhere else: the fused
// result is the untiled one (the halo, fused or 4*fused pixels, comes from bounds inference).
#include "../halide_gpu_schedule.h"
#include "Halide.h"

using namespace Halide;

namespace {

Expr intensity(const Expr& v) {
  const Type t = v.type();
  if (t.is_float()) return v;
  return cast<float>(v) / (t.bits() == 8 ? 255.0f : 65535.0f);  // f(I) = I / 255 or I / 65535
}

class HsDerivs : public Generator<HsDerivs> {
 public:
  Input<Buffer<void, 2>> i1{"i1"};  // i1.type = i2.type = uint8|uint16|float32
  Input<Buffer<void, 2>> i2{"i2"};
  Input<float> alpha{"alpha"};
  Output<Func> coeffs{"coeffs", 2};  // Tuple (Ix, Iy, It, rden), float32
  // GPU targets only: work-group size (kernels/halide_gpu_schedule.h).
  GeneratorParam<int> gpu_tile_x{"gpu_tile_x", 16}, gpu_tile_y{"gpu_tile_y", 8};

  Var x{"x"}, y{"y"};

  void generate() {
    // ---------------------------------------------------------------- algorithm
    Func a = BoundaryConditions::repeat_edge(i1), b = BoundaryConditions::repeat_edge(i2);
    Func e1("e1"), e2("e2");
    e1(x, y) = intensity(a(x, y));
    e2(x, y) = intensity(b(x, y));
    Expr ix = 0.25f * (e1(x + 1, y) - e1(x, y) + e1(x + 1, y + 1) - e1(x, y + 1) + e2(x + 1, y) - e2(x, y) +
                       e2(x + 1, y + 1) - e2(x, y + 1));
    Expr iy = 0.25f * (e1(x, y + 1) - e1(x, y) + e1(x + 1, y + 1) - e1(x + 1, y) + e2(x, y + 1) - e2(x, y) +
                       e2(x + 1, y + 1) - e2(x + 1, y));
    Expr it = 0.25f * (e2(x, y) - e1(x, y) + e2(x + 1, y) - e1(x + 1, y) + e2(x, y + 1) - e1(x, y + 1) +
                       e2(x + 1, y + 1) - e1(x + 1, y + 1));
    Func d("d");
    d(x, y) = Tuple(ix, iy, it);
    coeffs(x, y) = Tuple(d(x, y)[0], d(x, y)[1], d(x, y)[2],
                         1.0f / (alpha * alpha + d(x, y)[0] * d(x, y)[0] + d(x, y)[1] * d(x, y)[1]));

    // ---------------------------------------------------------------- schedule
    if (using_autoscheduler()) {
      i1.set_estimates({{0, 4096}, {0, 4096}});
      i2.set_estimates({{0, 4096}, {0, 4096}});
      alpha.set_estimate(0.02f);
      coeffs.set_estimates({{0, 4096}, {0, 4096}});
      return;
    }
    const Target t = get_target();
    if (t.has_gpu_feature()) {
      // GPU: one work-item per pixel (the 2x2x2 cube is read straight from the frames).
      Var xo, yo, xi, yi;
      coeffs.gpu_tile(x, y, xo, yo, xi, yi, gpu_tile_x, gpu_tile_y, TailStrategy::GuardWithIf);
      return;
    }
    // CPU: once per frame pair and memory bound; strips in parallel, vectorised.
    Var yo{"yo"}, yi{"yi"};
    coeffs.split(y, yo, yi, 32, TailStrategy::GuardWithIf)
        .parallel(yo)
        .vectorize(x, t.natural_vector_size<float>(), TailStrategy::GuardWithIf);
  }
};

enum class Variant { jacobi, gauss_seidel, sor };

class HsIterate : public Generator<HsIterate> {
 public:
  GeneratorParam<Variant> variant{
      "variant",
      Variant::jacobi,
      {{"jacobi", Variant::jacobi}, {"gauss_seidel", Variant::gauss_seidel}, {"sor", Variant::sor}}};
  GeneratorParam<int> fused{"fused", 1};  // sweeps per call; 1 = the untiled definition
  // GPU targets only: work-group size (kernels/halide_gpu_schedule.h).
  GeneratorParam<int> gpu_tile_x{"gpu_tile_x", 16}, gpu_tile_y{"gpu_tile_y", 8};

  Input<Buffer<float, 2>> ix{"ix"}, iy{"iy"}, it{"it"}, rden{"rden"};
  Input<Buffer<float, 2>> u_in{"u_in"}, v_in{"v_in"};
  Input<float> omega{"omega"};  // sor only
  Output<Func> flow{"flow", {Float(32), Float(32)}, 2};

  Var x{"x"}, y{"y"};
  Region image;  // the frame, [0, width) x [0, height)

  // One update of (u, v) at (x, y) from the sweep `prev` (clamped at the image bounds).
  // sor's centre pixel is read through the clamp too, though inside the image that changes
  // nothing and outside it a stage's values are never read back: read unclamped beside the
  // clamped neighbours, bounds inference nested min/max expressions stage after stage and
  // the fused sor pipeline took 18 min to compile (3.5 min now). (The copy of the other
  // colours in `generate` stays unclamped: clamped, gauss_seidel compiled in a quarter of the
  // time but ran 1.5x slower.)
  Tuple update(Func prev, bool relax) {
    Func p = BoundaryConditions::repeat_edge(prev, image);
    Func ix = coef[0], iy = coef[1], it = coef[2], rden = coef[3];
    Expr ub[2];
    for (int k = 0; k < 2; ++k) {
      Expr edges = p(x - 1, y)[k] + p(x + 1, y)[k] + p(x, y - 1)[k] + p(x, y + 1)[k];
      Expr corners = p(x - 1, y - 1)[k] + p(x + 1, y - 1)[k] + p(x - 1, y + 1)[k] + p(x + 1, y + 1)[k];
      ub[k] = edges * (1.0f / 6.0f) + corners * (1.0f / 12.0f);
    }
    Expr tt = (ix(x, y) * ub[0] + iy(x, y) * ub[1] + it(x, y)) * rden(x, y);
    Expr un = ub[0] - ix(x, y) * tt, vn = ub[1] - iy(x, y) * tt;
    if (relax) {
      un = (1.0f - omega) * p(x, y)[0] + omega * un;
      vn = (1.0f - omega) * p(x, y)[1] + omega * vn;
    }
    return Tuple(un, vn);
  }

  void generate() {
    // ---------------------------------------------------------------- algorithm
    image = {{0, u_in.width()}, {0, u_in.height()}};
    coef[0] = BoundaryConditions::repeat_edge(ix);
    coef[1] = BoundaryConditions::repeat_edge(iy);
    coef[2] = BoundaryConditions::repeat_edge(it);
    coef[3] = BoundaryConditions::repeat_edge(rden);
    Func uc = BoundaryConditions::repeat_edge(u_in), vc = BoundaryConditions::repeat_edge(v_in);
    Func f("uv0");
    f(x, y) = Tuple(uc(x, y), vc(x, y));
    const bool colour_order = variant != Variant::jacobi;
    for (int s = 0; s < int(fused); ++s) {
      if (!colour_order) {
        Func g("jacobi_" + std::to_string(s));
        g(x, y) = update(f, false);
        stages.push_back(g);
        f = g;
        continue;
      }
      Expr colour = (x & 1) + 2 * (y & 1);
      for (int c = 0; c < 4; ++c) {
        Func g("sweep" + std::to_string(s) + "_colour" + std::to_string(c));
        Tuple upd = update(f, variant == Variant::sor);
        g(x, y) = select(colour == c, upd, f(x, y));
        stages.push_back(g);
        f = g;
      }
    }
    flow(x, y) = f(x, y);
    stages.pop_back();  // the last stage is `flow` itself

    // ---------------------------------------------------------------- schedule
    if (using_autoscheduler()) {
      for (auto* b : {&ix, &iy, &it, &rden, &u_in, &v_in}) b->set_estimates({{0, 4096}, {0, 4096}});
      omega.set_estimate(1.9f);
      flow.set_estimates({{0, 4096}, {0, 4096}});
      return;
    }
    const Target t = get_target();
    if (t.has_gpu_feature()) {
      // GPU: one kernel per stage (a jacobi sweep, or one colour), each a full-frame pass in
      // device memory; `fused` sweeps are one pipeline call, with no host round trip between
      // them. (Temporal blocking as on the CPU would keep a tile's sweeps in local memory with
      // a halo that grows per stage; not done yet.)
      const int tx = gpu_tile_x, ty = gpu_tile_y;
      for (Func& g : stages) daa_gpu::root_2d(g, tx, ty, daa_gpu::alloc_multiple(t));
      Var xo, yo, xi, yi;
      flow.gpu_tile(x, y, xo, yo, xi, yi, tx, ty, TailStrategy::GuardWithIf);
      return;
    }
    const int vec = t.natural_vector_size<float>();
    Var yo{"yo"}, yi{"yi"}, xo{"xo"}, xi{"xi"}, tile{"tile"};
    if (int(fused) == 1) {
      // The untiled definition: every stage (a jacobi sweep, or one colour) is a full-image
      // pass, strips in parallel.
      for (Func& g : stages)
        g.compute_root()
            .split(y, yo, yi, 16, TailStrategy::GuardWithIf)
            .parallel(yo)
            .vectorize(x, vec, TailStrategy::GuardWithIf);
      flow.split(y, yo, yi, 16, TailStrategy::GuardWithIf).parallel(yo).vectorize(x, vec, TailStrategy::GuardWithIf);
      return;
    }
    // Temporal blocking: output tiles in parallel; every intermediate sweep of a tile (its
    // region grows by one pixel per stage towards the tile's halo) is computed into a
    // tile-sized scratch buffer that stays in L2, so a call reads the coefficients and u, v
    // from memory about once for `fused` sweeps. Tile 256 x 64 (512 x 64 and 512 x 32 were no
    // faster).
    // A stage's rows are whole vectors (TailStrategy::RoundUp): its region is rounded up at
    // the right end, so it computes up to 15 pixels more per row than the tile needs. The
    // default for these stages (ShiftInwards) moved the last vector of every row inwards, and
    // that vector's clamped loads were not partitioned away: scalarised gathers, ~2000
    // instructions per vector against ~40 in the row's interior, once per row of every stage
    // of every tile. Rounding up costs more pixels (the region of stage s needs stage s-1 one
    // pixel wider each side, rounded up again) but every vector of a tile's interior is plain.
    // Near the image edge a region reaches outside the image: the coefficients and u, v are
    // read clamped (see `coef`), and those extra values are never read back (the next stage
    // reads its input through the clamp). (GuardWithIf instead made code generation of the
    // 8-stage pipelines take > 10 min.)
    // Stage buffers: each stage's storage is bounded to the largest region a stage can have
    // (the tile plus one vector per stage in x, plus one row per stage each side in y: 368 x
    // 78 floats for 7 stages, so it has a constant size) and allocated once per chunk of 16
    // tiles (hoist_storage), the chunks in parallel. Allocated per tile, glibc handed the
    // freed buffers back to the kernel whenever the free top of its heap passed the trim
    // threshold (default 128 KiB; whether it does depends on the process's earlier
    // allocations), and every tile page-faulted ~1.3 MB again: 58 k faults and 200-300 ms of
    // system time per 16 MP call. (A frame of fewer than 17 tiles runs on one thread.)
    // Measured (bench/halide_autoschedule and a per-variant harness, 2-core Xeon shared, 16 MP,
    // 8 fused jacobi sweeps; bench/results/2026-12-13-xeon-2core-halide-schedules/): RoundUp
    // 97-131 ms = 1.0-1.4 Gpixel-it/s at load 0.7-1.9 (ShiftInwards 165-184 ms at load 1.6);
    // CPU time per call 232 ms vs 405 with ShiftInwards (glibc trimming off, load 6); with
    // trimming on, per-chunk storage 141-183 ms vs 293-355 per tile (load 1.4-1.6), level
    // with it when trimming is off.
    const int tw = 256, th = 64, ns = int(stages.size());
    Var chunk{"chunk"}, ti{"ti"};
    flow.tile(x, y, xo, yo, xi, yi, tw, th, TailStrategy::GuardWithIf)
        .fuse(xo, yo, tile)
        .split(tile, chunk, ti, 16, TailStrategy::GuardWithIf)
        .parallel(chunk)
        .vectorize(xi, vec, TailStrategy::GuardWithIf);
    for (Func& g : stages)
      g.compute_at(flow, ti)
          .vectorize(x, vec, TailStrategy::RoundUp)
          .bound_storage(x, tw + vec * ns)
          .bound_storage(y, th + 2 * ns)
          .hoist_storage(flow, chunk);
  }

 private:
  std::vector<Func> stages;
  Func coef[4];  // ix, iy, it, rden read through repeat_edge
};

}  // namespace

HALIDE_REGISTER_GENERATOR(HsDerivs, hs_derivs)
HALIDE_REGISTER_GENERATOR(HsIterate, hs_iterate)
