// kernels/select/select_generator.cpp - the per-pixel part of K2 (SPEC.md) as a Halide AOT
// generator: a u8 map, 1 where p is a candidate, 0 elsewhere. The host collects the marked
// pixels in raster order and sorts them (R descending, then y, then x), so the list is the
// reference's.
//
// p is a candidate iff mask(p) != 0, R(p) > T, and every other p' of the (2q+1)^2 window
// inside the image has R(p') < R(p), or R(p') == R(p) with p' after p in raster order.
// Split the window at p: the pixels before p (rows above, and the left part of p's row) must
// be strictly lower, the pixels after p (rows below, the right part) lower or equal. Outside
// the image never suppresses anything: f32 maps read -inf there (the host rejects non-finite
// input). Integer maps stay in their own type (u8: 32 lanes per AVX2 vector, where a value
// below 0 would need int16 and half the lanes) and read 0 there, which is below every p with
// R(p) > 0; a p with R(p) == 0 (only when T < 0) passes the strict half only where that half
// has no pixel inside the image, i.e. at (0, 0), which the test says explicitly.
#include <limits>

#include "../halide_gpu_schedule.h"
#include "Halide.h"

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
    // GPU targets widen integer maps (8-bit arithmetic gave wrong maps on halide-vulkan).
    const Type map_type = fp || !get_target().has_gpu_feature() ? response.type()
                          : response.type().bits() == 8         ? Int(16)
                                                                : Int(32);
    // Below every pixel: -inf, -1 where the type is widened, else 0 (see the header).
    const bool zero_below = map_type.is_uint();
    Expr below_all = fp ? Expr(-std::numeric_limits<float>::infinity()) : cast(map_type, zero_below ? 0 : -1);
    Func R("R");
    R(x, y) = cast(map_type, response(x, y));
    // The exterior as a per-row test on y around a per-pixel test on x that loop partitioning
    // lifts out of the interior (BoundaryConditions::constant_exterior's one combined test
    // left a clamped, gathered load in every vector).
    Expr W = response.width(), H = response.height();
    Rx(x, y) = select(
        y >= 0 && y < H,
        select(likely(x >= 0 && x < W), cast(map_type, response(clamp(x, 0, W - 1), clamp(y, 0, H - 1))), below_all),
        below_all);

    // q-wide running maxima along x and y; every window of the test is two of them:
    //   Hq(x, y) = max Rx(x .. x+q-1, y)        Vq(x, y) = max row_max(x, y .. y+q-1)
    //   row_max  = max Rx(x-q .. x+q) = max(Hq(x), Hq(x-q), Hq(x+1))
    //   before   = max(Rx(x-q .. x-1), row_max(y-q .. y-1)) = max(Hq(x-q), Vq(y-q))
    //   after    = max(Rx(x+1 .. x+q), row_max(y+1 .. y+q)) = max(Hq(x+1), Vq(y+1))
    // (max is exact in any order: 4q taps per pixel become 2q).
    RDom k(1, q - 1, "k");
    Hq(x, y) = Rx(x, y);
    Hq(x, y) = max(Hq(x, y), Rx(x + k, y));
    row_max(x, y) = Hq(x, y);
    row_max(x, y) = max(row_max(x, y), max(Hq(x - q, y), Hq(x + 1, y)));
    Vq(x, y) = row_max(x, y);
    Vq(x, y) = max(Vq(x, y), row_max(x, y + k));
    before(x, y) = max(Hq(x - q, y), Vq(x, y - q));  // left part of p's row, then the rows above
    after(x, y) = max(Hq(x + 1, y), Vq(x, y + 1));

    Expr c = R(x, y);
    // The mask's edge clamps tagged likely (repeat_edge), so that the steady state of a mask
    // of the map's size loads it densely; without a mask the schedule specialises it away.
    Expr m = BoundaryConditions::repeat_edge(mask)(x, y);
    Expr above, strictly_highest = before(x, y) < c;
    if (fp) {
      above = c > threshold_f32;
    } else if (!zero_below) {
      above = c > threshold_int;  // widened: in int32
    } else {
      // R > T in the map's type (R >= 0): T < 0 passes every pixel, T >= the maximum none.
      above = threshold_int < 0 || c > cast(map_type, clamp(threshold_int, 0, map_type.max()));
      strictly_highest = strictly_highest || (c == 0 && x == 0 && y == 0);
    }
    Expr pass = (!has_mask || m != 0) && above && strictly_highest && after(x, y) <= c;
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
      daa_gpu::root_2d(row_max, tx, ty, daa_gpu::alloc_multiple(t));
      Var xo, yo, xi, yi;
      candidates.gpu_tile(x, y, xo, yo, xi, yi, tx, ty, TailStrategy::GuardWithIf);
      before.compute_at(candidates, xi);
      after.compute_at(candidates, xi);
      candidates.specialize(has_mask);
      return;
    }
    // CPU: 256 x 64 output tiles, rows of tiles in parallel; the exterior-padded map, the
    // two running maxima and the row maxima of a tile (plus its q-pixel halo) are computed
    // per tile in L1/L2, vectorised along x (64 lanes per AVX-512 vector for 8-bit
    // maps). A full-width row-by-row sliding window (K1's shape) measured 3-5x slower here:
    // Rx did not slide behind Hq and was recomputed for every row.
    // Measured (daa bench, 2-core AMD EPYC AVX2, 16 MP u8 textured, q = 7): the map 6.6-15 ms;
    // 17.5 with int16 lanes, 22-27 with the mask's clamped (gathered) load in every vector.
    const int vec = t.natural_vector_size(map_type);
    Var xo{"xo"}, yo{"yo"}, xi{"xi"}, yi{"yi"};
    candidates.tile(x, y, xo, yo, xi, yi, 256, 64, TailStrategy::GuardWithIf)
        .parallel(yo)
        .vectorize(xi, vec, TailStrategy::GuardWithIf);
    Rx.compute_at(candidates, xo).vectorize(x, vec);
    for (Func f : {Hq, row_max, Vq}) {
      f.compute_at(candidates, xo).vectorize(x, vec);
      f.update().vectorize(x, vec);
    }
    candidates.specialize(has_mask);
  }

 private:
  Func Rx{"Rx"}, Hq{"Hq"}, row_max{"row_max"}, Vq{"Vq"}, before{"before"}, after{"after"};
};

// K2's threshold pass for the CPU (the launcher's sparse path): runs(b, y) = 1 where some
// pixel x of row y in [kRun * b, kRun * b + kRun) has mask(x, y) != 0 and R(x, y) > T, else 0.
// On a sky map nearly no pixel passes, so reading the map once here and testing the window
// on the host only inside the marked runs costs about one pass over memory, where the full
// per-pixel test (Select above) does 2q + 6 operations on every pixel.
constexpr int kRun = 64;
constexpr int kLanes = 16;  // pixels per vector load; the map and the mask are >= 16 wide

class SelectRuns : public Generator<SelectRuns> {
 public:
  Input<Buffer<void, 2>> response{"response"};  // response.type=uint8|uint16|float32, width >= 16
  Input<Buffer<uint8_t, 2>> mask{"mask"};       // width >= 16 (a 16 x 1 dummy when has_mask is false)
  Input<bool> has_mask{"has_mask"};
  Input<int> threshold_int{"threshold_int"};    // integer maps: R > threshold_int
  Input<float> threshold_f32{"threshold_f32"};  // f32 maps: R > threshold_f32
  Output<Buffer<uint8_t, 2>> runs{"runs"};      // ceil(W / 64) x H

  Var b{"b"}, y{"y"}, l{"l"};

  void generate() {
    // ---------------------------------------------------------------- algorithm
    const bool fp = response.type().is_float();
    Expr W = response.width();
    // Each run as 16-pixel vectors; a vector past the end of the row starts at W - 16 instead
    // (it repeats pixels of this run or of the one before: a superset, so no pass is missed,
    // and the host tests only the run's own pixels). One clamp per vector, not per lane:
    // dense loads, no gathers.
    RDom k(0, kRun / kLanes, "k");
    Expr x = min(b * kRun + k * kLanes, W - kLanes) + l;
    Expr mx = min(b * kRun + k * kLanes, mask.width() - kLanes) + l;
    Expr my = min(y, mask.height() - 1);
    Expr r = response(x, y);
    Expr above;
    if (fp) {
      above = r > threshold_f32;
    } else {
      // In the map's own type (R >= 0): T < 0 passes every pixel, T >= the maximum none.
      const Type t = response.type();
      above = threshold_int < 0 || r > cast(t, clamp(threshold_int, 0, t.max()));
    }
    Expr pass = select(above && (!has_mask || mask(mx, my) != 0), cast<uint8_t>(1), cast<uint8_t>(0));
    part(l, b, y) = cast<uint8_t>(0);
    part(l, b, y) = max(part(l, b, y), pass);
    RDom across(0, kLanes, "across");
    runs(b, y) = cast<uint8_t>(0);
    runs(b, y) = max(runs(b, y), part(across, b, y));

    // ---------------------------------------------------------------- schedule
    if (using_autoscheduler()) {
      response.set_estimates({{0, 4096}, {0, 4096}});
      mask.set_estimates({{0, 4096}, {0, 4096}});
      has_mask.set_estimate(false);
      threshold_int.set_estimate(5);
      threshold_f32.set_estimate(0.02f);
      runs.set_estimates({{0, 64}, {0, 4096}});
      return;
    }
    // Rows in parallel, 16 at a time; a run's lane maxima in one vector register, reduced
    // across lanes by a vector reduction.
    Var yo{"yo"}, yi{"yi"};
    runs.split(y, yo, yi, 16, TailStrategy::GuardWithIf).parallel(yo);
    runs.update().split(y, yo, yi, 16, TailStrategy::GuardWithIf).parallel(yo).atomic().vectorize(across);
    part.compute_at(runs, b).vectorize(l);
    part.update().vectorize(l);
  }

 private:
  Func part{"part"};
};

}  // namespace

HALIDE_REGISTER_GENERATOR(Select, select)
HALIDE_REGISTER_GENERATOR(SelectRuns, select_runs)
