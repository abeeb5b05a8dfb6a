// kernels/select/select_generator.cpp - the per-pixel part of K2 (SPEC.md) as a Halide AOT
// generator: a u8 map, 1 where p is a candidate, 0 elsewhere. The host collects the marked
// pixels in raster order and sorts them (R descending, then y, then x), so the list is the
// reference's.
//
// p is a candidate iff mask(p) != 0, R(p) > T, and every other p' of the (2q+1)^2 window
// inside the image has R(p') < R(p), or R(p') == R(p) with p' after p in raster order.
// Split the window at p: the pixels before p (rows above, and the left part of p's row) must
// be strictly lower, the pixels after p (rows below, the right part) lower or equal. Outside
// the image reads a value below every pixel (-1 for integer maps widened to int32, -inf for
// f32: the host rejects non-finite input), so it never suppresses anything.
#include <limits>

#include "Halide.h"
#include "../halide_gpu_schedule.h"

using namespace Halide;

namespace {

class Select : public Generator<Select> {
 public:
  Input<Buffer<void, 2>> response{"response"};  // response.type=uint8|uint16|float32
  Input<Buffer<uint8_t, 2>> mask{"mask"};       // any size >= 1x1 when has_mask is false
  Input<bool> has_mask{"has_mask"};
  Input<int> threshold_int{"threshold_int"};    // integer maps: R > threshold_int
  Input<float> threshold_f32{"threshold_f32"};  // f32 maps: R > threshold_f32
  Input<int> q{"q", 7, 1, 256};
  Output<Buffer<uint8_t, 2>> candidates{"candidates"};
  // GPU targets only: work-group size (kernels/halide_gpu_schedule.h).
  GeneratorParam<int> gpu_tile_x{"gpu_tile_x", 16}, gpu_tile_y{"gpu_tile_y", 8};

  Var x{"x"}, y{"y"};

  void generate() {
    // ---------------------------------------------------------------- algorithm
    const bool fp = response.type().is_float();
    const Type wide = fp ? Float(32) : Int(32);
    Expr below_all = fp ? Expr(-std::numeric_limits<float>::infinity()) : Expr(-1);
    Func R("R");
    R(x, y) = cast(wide, response(x, y));
    Rx = BoundaryConditions::constant_exterior(R, below_all, {{0, response.width()}, {0, response.height()}});

    // Row maximum over |dx| <= q, then the half windows built from it.
    RDom d(1, q, "d");
    row_max(x, y) = Rx(x, y);
    row_max(x, y) = max(row_max(x, y), max(Rx(x - d, y), Rx(x + d, y)));
    before(x, y) = Rx(x - 1, y);  // left part of p's row, then the rows above
    before(x, y) = max(before(x, y), max(Rx(x - d, y), row_max(x, y - d)));
    after(x, y) = Rx(x + 1, y);
    after(x, y) = max(after(x, y), max(Rx(x + d, y), row_max(x, y + d)));

    Expr c = R(x, y);
    Expr thr = fp ? Expr(threshold_f32) : Expr(threshold_int);
    Expr m = mask(clamp(x, 0, mask.width() - 1), clamp(y, 0, mask.height() - 1));
    Expr pass = (!has_mask || m != 0) && c > thr && before(x, y) < c && after(x, y) <= c;
    candidates(x, y) = select(pass, cast<uint8_t>(1), cast<uint8_t>(0));

    // ---------------------------------------------------------------- schedule
    if (using_autoscheduler()) {
      response.set_estimates({{0, 4096}, {0, 4096}});
      mask.set_estimates({{0, 4096}, {0, 4096}});
      q.set_estimate(7);
      has_mask.set_estimate(false);
      threshold_int.set_estimate(5);
      threshold_f32.set_estimate(0.02f);
      candidates.set_estimates({{0, 4096}, {0, 4096}});
      return;
    }
    const Target t = get_target();
    if (t.has_gpu_feature()) {
      // GPU: the row maxima are a full-frame pass in device memory; the half windows and the
      // decision are one work-item per pixel (2q + 1 reads of the row maxima and of R each).
      const int tx = gpu_tile_x, ty = gpu_tile_y;
      daa_gpu::root_2d(row_max, tx, ty);
      Var xo, yo, xi, yi;
      candidates.gpu_tile(x, y, xo, yo, xi, yi, tx, ty, TailStrategy::GuardWithIf);
      before.compute_at(candidates, xi);
      after.compute_at(candidates, xi);
      return;
    }
    // CPU: 256 x 32 output tiles, rows of tiles in parallel; the row maxima of a tile (plus
    // the q-row halo) and the half windows are computed per tile in L1/L2, vectorised along
    // x in 32-bit lanes (the same shape that made K1 3-4x faster than full-width strips).
    // Measured (2-core AVX-512 Xeon, shared, load ~9), 16 MP u8 q = 7, map only: the first
    // strip schedule 719 ms, 2-D tiles 434 ms, with Rx per tile 89-98 ms; Adams2019 65-103 ms.
    const int vec = t.natural_vector_size(wide);
    Var xo{"xo"}, yo{"yo"}, xi{"xi"}, yi{"yi"};
    candidates.tile(x, y, xo, yo, xi, yi, 256, 32, TailStrategy::GuardWithIf)
        .parallel(yo)
        .vectorize(xi, vec, TailStrategy::GuardWithIf);
    // The widened map with its exterior, once per tile: the 4q + 2 taps per pixel then
    // read a plain buffer instead of each evaluating the boundary select.
    Rx.compute_at(candidates, xo).vectorize(x, vec);
    for (Func f : {row_max, before, after}) {
      f.compute_at(candidates, xo).vectorize(x, vec);
      f.update().vectorize(x, vec);
    }
  }

 private:
  Func Rx, row_max{"row_max"}, before{"before"}, after{"after"};
};

}  // namespace

HALIDE_REGISTER_GENERATOR(Select, select)
