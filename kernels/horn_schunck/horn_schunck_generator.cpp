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
//                   a stage updates its colour from the newest values of the others; the
//                   colours are held as four deinterleaved planes (update_colour)
//     sor           as gauss_seidel with u <- (1 - omega) u + omega u_GS
//
// Every stage reads the previous one clamped at the image bounds (repeat_edge, or its plane
// form in `neighbour`), so a tile's intermediate sweeps are clamped where the definition
// clamps, and nowhere else: the fused result is the untiled one (the halo, fused or 4*fused
// pixels, comes from bounds inference).
#include <array>

#include "../halide_gpu_schedule.h"
#include "../halide_intensity.h"
#include "Halide.h"

using namespace Halide;

namespace {

using daa_hl::intensity;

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
  // false: the `fused` sweeps as full-image passes (every stage at root), no tiles. The colour
  // orders then keep their four planes between a call's sweeps instead of interleaving u, v
  // after every sweep and deinterleaving them for the next (the launchers' small frames).
  GeneratorParam<bool> tiled{"tiled", true};
  // GPU targets only: work-group size (kernels/halide_gpu_schedule.h).
  GeneratorParam<int> gpu_tile_x{"gpu_tile_x", 16}, gpu_tile_y{"gpu_tile_y", 8};

  Input<Buffer<float, 2>> ix{"ix"}, iy{"iy"}, it{"it"}, rden{"rden"};
  Input<Buffer<float, 2>> u_in{"u_in"}, v_in{"v_in"};
  Input<float> omega{"omega"};  // sor only
  Output<Func> flow{"flow", {Float(32), Float(32)}, 2};

  Var x{"x"}, y{"y"};  // a pixel; in a colour plane, the plane's column and row
  Region image;        // the frame, [0, width) x [0, height)

  // One update of (u, v) at (x, y) from the sweep `prev` (clamped at the image bounds).
  Tuple update(Func prev) {
    Func p = BoundaryConditions::repeat_edge(prev, image);
    Expr ub[2];
    for (int k = 0; k < 2; ++k) {
      Expr edges = p(x - 1, y)[k] + p(x + 1, y)[k] + p(x, y - 1)[k] + p(x, y + 1)[k];
      Expr corners = p(x - 1, y - 1)[k] + p(x + 1, y - 1)[k] + p(x - 1, y + 1)[k] + p(x + 1, y + 1)[k];
      ub[k] = edges * (1.0f / 6.0f) + corners * (1.0f / 12.0f);
    }
    return solve(ub, x, y);
  }

  // t = (Ix ū + Iy v̄ + It) rden; (ū - Ix t, v̄ - Iy t), with the coefficients of pixel (px, py).
  Tuple solve(const Expr ub[2], const Expr& px, const Expr& py) {
    Func ix = coef[0], iy = coef[1], it = coef[2], rden = coef[3];
    Expr tt = (ix(px, py) * ub[0] + iy(px, py) * ub[1] + it(px, py)) * rden(px, py);
    return Tuple(ub[0] - ix(px, py) * tt, ub[1] - iy(px, py) * tt);
  }

  // The colour orders on deinterleaved planes: plane[a][b](x, y) holds pixel (2x + a, 2y + b),
  // colour a + 2b. All eight neighbours of a pixel have the other colours, so a colour stage
  // computes only its own plane (a quarter of the pixels) from the newest versions of the
  // other three, with no per-pixel select: a sweep costs one jacobi sweep's arithmetic
  // (computing every pixel and selecting a colour cost four).
  using Planes = std::array<std::array<Func, 2>, 2>;

  // One axis of a neighbour read: the neighbour of plane coordinate c (pixel 2c + a) at
  // offset d is the other parity's plane at c + floor((a + d) / 2); where it lies outside
  // the image (n pixels), repeat_edge clamps it onto the pixel itself (own plane, own c).
  struct Axis {
    int parity;
    Expr index;
    Expr outside;  // undefined: never
  };
  static Axis along(int a, int d, const Expr& c, const Expr& n) {
    if (d == 0) return {a, c, Expr()};
    const int other = 1 - a, shift = (a + d) < 0 ? -1 : (a + d) / 2;
    Expr outside = d < 0 ? 2 * c + a + d < 0 : 2 * c + a + d >= n;
    return {other, c + shift, outside};
  }

  // Component k of the full-resolution neighbour (dx, dy) of plane (a, b)'s pixel (x, y),
  // clamped as repeat_edge clamps; the steady state (inside the image) marked `likely` so
  // that loop partitioning leaves the interior without selects.
  Expr neighbour(const Planes& s, int a, int b, int dx, int dy, int k) {
    const Axis ax = along(a, dx, x, image[0].extent), ay = along(b, dy, y, image[1].extent);
    Expr inside = s[ax.parity][ay.parity](ax.index, ay.index)[k];
    if (ax.outside.defined() && ay.outside.defined()) {
      Expr own_x = s[a][ay.parity](x, ay.index)[k], own_y = s[ax.parity][b](ax.index, y)[k];
      Expr own = s[a][b](x, y)[k];
      return select(ax.outside && ay.outside, own, ax.outside, own_x, ay.outside, own_y, likely(inside));
    }
    if (ax.outside.defined()) return select(ax.outside, s[a][ay.parity](x, ay.index)[k], likely(inside));
    if (ay.outside.defined()) return select(ay.outside, s[ax.parity][b](ax.index, y)[k], likely(inside));
    return inside;
  }

  // The update of colour plane (a, b) from the planes `s`: as `update`, term for term in the
  // same order (the same floats as the interleaved definition).
  Tuple update_colour(const Planes& s, int a, int b, bool relax) {
    Expr ub[2];
    for (int k = 0; k < 2; ++k) {
      auto n = [&](int dx, int dy) { return neighbour(s, a, b, dx, dy, k); };
      Expr edges = n(-1, 0) + n(1, 0) + n(0, -1) + n(0, 1);
      Expr corners = n(-1, -1) + n(1, -1) + n(-1, 1) + n(1, 1);
      ub[k] = edges * (1.0f / 6.0f) + corners * (1.0f / 12.0f);
    }
    Tuple uv = solve(ub, 2 * x + a, 2 * y + b);
    if (!relax) return uv;
    return Tuple((1.0f - omega) * s[a][b](x, y)[0] + omega * uv[0], (1.0f - omega) * s[a][b](x, y)[1] + omega * uv[1]);
  }

  void generate() {
    // ---------------------------------------------------------------- algorithm
    image = {{0, u_in.width()}, {0, u_in.height()}};
    coef[0] = BoundaryConditions::repeat_edge(ix);
    coef[1] = BoundaryConditions::repeat_edge(iy);
    coef[2] = BoundaryConditions::repeat_edge(it);
    coef[3] = BoundaryConditions::repeat_edge(rden);
    Func uc = BoundaryConditions::repeat_edge(u_in), vc = BoundaryConditions::repeat_edge(v_in);
    if (variant == Variant::jacobi) {
      Func f("uv0");
      f(x, y) = Tuple(uc(x, y), vc(x, y));
      for (int s = 0; s < int(fused); ++s) {
        Func g("jacobi_" + std::to_string(s));
        g(x, y) = update(f);
        stages.push_back(g);
        f = g;
      }
      flow(x, y) = f(x, y);
      stages.pop_back();  // the last stage is `flow` itself
    } else {
      Planes s;
      for (int a = 0; a < 2; ++a)
        for (int b = 0; b < 2; ++b) {
          s[a][b] = Func("uv0_plane" + std::to_string(a + 2 * b));
          s[a][b](x, y) = Tuple(uc(2 * x + a, 2 * y + b), vc(2 * x + a, 2 * y + b));
        }
      for (int k = 0; k < int(fused); ++k)
        for (int c = 0; c < 4; ++c) {
          const int a = c & 1, b = c >> 1;
          Func g("sweep" + std::to_string(k) + "_colour" + std::to_string(c));
          g(x, y) = update_colour(s, a, b, variant == Variant::sor);
          stages.push_back(g);
          s[a][b] = g;
        }
      // Interleaved again; the schedule makes x and y's parities constants of the loop.
      Expr px = x % 2, py = y % 2, hx = x / 2, hy = y / 2;
      Expr out[2];
      for (int k = 0; k < 2; ++k)
        out[k] = select(py == 0, select(px == 0, s[0][0](hx, hy)[k], s[1][0](hx, hy)[k]),
                        select(px == 0, s[0][1](hx, hy)[k], s[1][1](hx, hy)[k]));
      flow(x, y) = Tuple(out[0], out[1]);
    }

    // ---------------------------------------------------------------- schedule
    if (using_autoscheduler()) {
      for (auto* b : {&ix, &iy, &it, &rden, &u_in, &v_in}) b->set_estimates({{0, 4096}, {0, 4096}});
      omega.set_estimate(1.9f);
      flow.set_estimates({{0, 4096}, {0, 4096}});
      return;
    }
    const bool colour_order = variant != Variant::jacobi;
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
    if (colour_order) {
      // Every image the launchers pass starts at (0, 0): x and y are then even at even loop
      // positions, and the output's parities below are constants.
      Func(flow).output_buffers()[0].dim(0).set_min(0).dim(1).set_min(0);
    }
    const int vec = t.natural_vector_size<float>();
    Var yo{"yo"}, yi{"yi"}, xo{"xo"}, xi{"xi"}, tile{"tile"};
    if (int(fused) == 1 || !tiled) {
      // The untiled definition (and `tiled=false`): every stage (a jacobi sweep, or one colour)
      // is a full-image pass, strips in parallel.
      // (The colour planes' rows are whole vectors, as in the tiles below: guarded, their
      // clamped loads made the generator 3x slower.)
      const TailStrategy rows = colour_order ? TailStrategy::RoundUp : TailStrategy::GuardWithIf;
      for (Func& g : stages)
        g.compute_root().split(y, yo, yi, 16, TailStrategy::GuardWithIf).parallel(yo).vectorize(x, vec, rows);
      if (!colour_order) {
        flow.split(y, yo, yi, 16, TailStrategy::GuardWithIf).parallel(yo).vectorize(x, vec, TailStrategy::GuardWithIf);
        return;
      }
      Var yh{"yh"};
      interleave(flow, x, y, yh, vec);
      flow.split(yh, yo, yi, 8, TailStrategy::GuardWithIf).parallel(yo);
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
    // The colour orders' stages are planes of half the tile's width and height.
    const int tw = 256, th = 64, ns = int(stages.size()), pw = colour_order ? tw / 2 : tw,
              ph = colour_order ? th / 2 : th;
    Var chunk{"chunk"}, ti{"ti"};
    flow.tile(x, y, xo, yo, xi, yi, tw, th, TailStrategy::GuardWithIf)
        .fuse(xo, yo, tile)
        .split(tile, chunk, ti, 16, TailStrategy::GuardWithIf)
        .parallel(chunk);
    if (colour_order)
      interleave(flow, xi, yi, Var("yh"), vec);
    else
      flow.vectorize(xi, vec, TailStrategy::GuardWithIf);
    for (Func& g : stages)
      g.compute_at(flow, ti)
          .vectorize(x, vec, TailStrategy::RoundUp)
          .bound_storage(x, pw + vec * ns)
          .bound_storage(y, ph + 2 * ns)
          .hoist_storage(flow, chunk);
  }

  // The colour orders' output, from the planes: each of the four parities its own unrolled
  // loop (a constant plane, no select), the plane's columns in vectors.
  static void interleave(Func flow, const Var& x, const Var& y, const Var& yh, int vec) {
    Var xh{"xh"}, xp{"xp"}, yp{"yp"};
    flow.split(x, xh, xp, 2, TailStrategy::GuardWithIf)
        .split(y, yh, yp, 2, TailStrategy::GuardWithIf)
        .reorder(xh, xp, yp, yh)
        .unroll(xp)
        .unroll(yp)
        .vectorize(xh, vec, TailStrategy::GuardWithIf);
  }

 private:
  std::vector<Func> stages;
  Func coef[4];  // ix, iy, it, rden read through repeat_edge
};

}  // namespace

HALIDE_REGISTER_GENERATOR(HsDerivs, hs_derivs)
HALIDE_REGISTER_GENERATOR(HsIterate, hs_iterate)
