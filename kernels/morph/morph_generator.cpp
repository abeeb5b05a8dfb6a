// kernels/morph/morph_generator.cpp - K1 (SPEC.md): directional line openings/closings and
// the two top-hat maps, as a Halide AOT generator.
//
//   O_h(x,y) = max_{|i|<=w} min_{|j|<=w} Ĩ(x+i+j, y)     C_h: min/max swapped; _v along y
//   M+ = I - max(O_h, O_v)      M- = min(C_h, C_v) - I
//
// Ĩ is the input through repeat_edge: the inner min (an erosion) is evaluated on the
// unbounded domain of Ĩ, so the outer max reads the erosion at x+i beyond the image without
// clamping it again; that is exactly "pad once, read Ĩ at the summed offset". min/max and
// the final subtraction are exact in every type, so the maps are bit-exact.
#include "Halide.h"
#include "../halide_gpu_schedule.h"

using namespace Halide;

namespace {

class Morph : public Generator<Morph> {
 public:
  Input<Buffer<void, 2>> input{"input"};  // type set by the build: input.type=uint8|uint16|float32
  Input<int> w{"w", 2, 1, 64};
  Output<Func> maps{"maps", 2};  // Tuple (M+, M-): two output buffers of the input's type
  // GPU targets only: work-group size (kernels/halide_gpu_schedule.h).
  GeneratorParam<int> gpu_tile_x{"gpu_tile_x", 16}, gpu_tile_y{"gpu_tile_y", 8};

  Var x{"x"}, y{"y"};

  void generate() {
    // ---------------------------------------------------------------- algorithm
    in = BoundaryConditions::repeat_edge(input);
    // Running min and max over 2w+1 taps, as a pure first tap plus an update over the rest,
    // so the schedule can vectorise both along x.
    RDom r(-w + 1, 2 * w, "r");
    // Horizontal erosion/dilation (Tuple: min, max) and their outer max/min.
    ed_h(x, y) = Tuple(in(x - w, y), in(x - w, y));
    ed_h(x, y) = Tuple(min(ed_h(x, y)[0], in(x + r, y)), max(ed_h(x, y)[1], in(x + r, y)));
    oc_h(x, y) = Tuple(ed_h(x - w, y)[0], ed_h(x - w, y)[1]);
    oc_h(x, y) = Tuple(max(oc_h(x, y)[0], ed_h(x + r, y)[0]), min(oc_h(x, y)[1], ed_h(x + r, y)[1]));
    // Vertical.
    ed_v(x, y) = Tuple(in(x, y - w), in(x, y - w));
    ed_v(x, y) = Tuple(min(ed_v(x, y)[0], in(x, y + r)), max(ed_v(x, y)[1], in(x, y + r)));
    oc_v(x, y) = Tuple(ed_v(x, y - w)[0], ed_v(x, y - w)[1]);
    oc_v(x, y) = Tuple(max(oc_v(x, y)[0], ed_v(x, y + r)[0]), min(oc_v(x, y)[1], ed_v(x, y + r)[1]));

    Expr I = input(x, y);
    // An opening never exceeds I and a closing is never below it: both maps are >= 0.
    maps(x, y) = Tuple(I - max(oc_h(x, y)[0], oc_v(x, y)[0]), min(oc_h(x, y)[1], oc_v(x, y)[1]) - I);

    // ---------------------------------------------------------------- schedule
    if (using_autoscheduler()) {
      input.set_estimates({{0, 4096}, {0, 4096}});
      w.set_estimate(2);
      maps.set_estimates({{0, 4096}, {0, 4096}});
      return;
    }
    const Target t = get_target();
    if (t.has_gpu_feature()) {
      // GPU (OpenCL, Vulkan, CUDA): the erosion/dilation pairs along y and along x are
      // full-frame passes in device memory (one kernel each); the outer max/min of each
      // direction and the maps are a third kernel, one work-item per pixel reading its 2w+1
      // neighbours of each pass. Every stage's size is the frame's (no w-dependent local
      // memory, which Vulkan would need as specialisation constants).
      const int tx = gpu_tile_x, ty = gpu_tile_y;
      daa_gpu::root_2d(ed_v, tx, ty, daa_gpu::alloc_multiple(t));
      daa_gpu::root_2d(ed_h, tx, ty, daa_gpu::alloc_multiple(t));
      Var xo, yo, xi, yi;
      maps.gpu_tile(x, y, xo, yo, xi, yi, tx, ty, TailStrategy::GuardWithIf);
      oc_h.compute_at(maps, xi);
      oc_v.compute_at(maps, xi);
      return;
    }
    const int vec = t.natural_vector_size(input.type());
    if (t.has_feature(Target::HVX)) {
      // Hexagon HVX (128-byte vectors; a build check only, nothing here runs it): 256 x 32
      // tiles, every stage per tile. The strip schedule below makes Halide 21's Hexagon LLVM
      // backend assert ("Couldn't find the register class").
      Var xo{"xo"}, yo{"yo"}, xi{"xi"}, yi{"yi"};
      maps.tile(x, y, xo, yo, xi, yi, 256, 32, TailStrategy::GuardWithIf)
          .parallel(yo)
          .vectorize(xi, vec, TailStrategy::GuardWithIf);
      in.compute_at(maps, xo).vectorize(in.args()[0], vec);
      for (Func f : {ed_v, oc_v, ed_h, oc_h}) {
        f.compute_at(maps, xo).vectorize(x, vec);
        f.update().vectorize(x, vec);
      }
      return;
    }
    // CPU (x86, ARM): strips of full-width rows in
    // parallel, the vertical chain as a sliding window down the strip. Per output row y
    // the strip computes one new row of the vertical erosion/dilation (ed_v, which reads the
    // input rows y..y+2w once each; earlier rows are kept), then one row of every other
    // stage, each a row buffer in L1, and writes both map rows. So the input is read from
    // memory once (plus a 4w-row halo per strip), each output written once, in long
    // sequential rows the prefetchers follow; the autoscheduled tiles (512-wide columns, and
    // the old 256 x 32 hand tiles) touch 40+ short row pieces per tile and stall on memory.
    // The row buffers are allocated once per strip (hoist_storage: no malloc per row); w = 2
    // (the paper's) is specialised with its four taps unrolled, other w run the same loops
    // with a tap loop. (Splitting x into 4096-wide columns as well made it 7x slower.)
    // Measured (bench/halide_autoschedule, 2-core Xeon, 16 MP u8, w = 2): 6.8-6.9 ms = 0.9x
    // the one-thread memcpy floor at load 1.6 (Adams2019 11.2-11.4, Mullapudi2016 12.4-12.8);
    // 16.1-17.2 ms = 1.7-2.0x at load 4.5 (Adams2019 22.6-27.5); the old 256 x 32 tiles 14.5
    // vs Adams2019 9.8 at load 3. f32: 29.0-29.1 ms, level with Adams2019's 24.8-28.9 (16
    // lanes: 4x u8's work per pixel).
    // Strip height: the unfolded ed_v strip ((rows + 2w) x width x 2 maps) stays in L2 at
    // 4096-wide frames: 32 rows of u8, 16 of u16 and f32 (f32 at 32 rows: 1.7x slower).
    const int rows = input.type().bytes() == 1 ? 32 : 16;
    Var yo{"yo"}, yi{"yi"};
    maps.split(y, yo, yi, rows, TailStrategy::GuardWithIf)
        .parallel(yo)
        .vectorize(x, vec, TailStrategy::GuardWithIf);
    ed_v.store_at(maps, yo).compute_at(maps, yi).vectorize(x, vec);  // sliding window in y
    ed_v.update().vectorize(x, vec);
    for (Func f : {oc_v, ed_h, oc_h}) {
      f.compute_at(maps, yi).hoist_storage(maps, yo).vectorize(x, vec);
      f.update().vectorize(x, vec);
    }
    for (Func f : {ed_v, oc_v, ed_h, oc_h}) {
      f.specialize(w == 2);
      f.update().specialize(w == 2).unroll(r.x);
    }
  }

 private:
  Func in, ed_h{"ed_h"}, oc_h{"oc_h"}, ed_v{"ed_v"}, oc_v{"oc_v"};
};

}  // namespace

HALIDE_REGISTER_GENERATOR(Morph, morph)
