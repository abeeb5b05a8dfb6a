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
#include "../halide_gpu_schedule.h"
#include "Halide.h"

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
    // CPU (x86, ARM): strips of full-width rows in parallel, the vertical chain as a sliding
    // window down the strip. Per output row y the strip computes one new row of the vertical
    // erosion/dilation (ed_v, which reads the input rows y..y+2w once each; earlier rows are
    // kept), then one row of every other stage, and writes both map rows. So the input is read
    // from memory once (plus a 4w-row halo per strip), each output written once, in long
    // sequential rows the prefetchers follow; the autoscheduled tiles (512-wide columns, and
    // the old 256 x 32 hand tiles) touch 40+ short row pieces per tile and stall on memory.
    // The whole pipeline is specialised on w = 2 (the paper's), not only each stage's taps
    // (unrolled): with w a constant every buffer has a constant row size and ed_v's window
    // folds into a ring of 8 rows (2w + 1 rounded up) instead of the strip's rows + 4w. Other
    // w run the same loops with a tap loop and an unfolded ed_v. The row buffers are allocated
    // once per strip (hoist_storage: no malloc per row).
    // f32 rows are 16 KB at 4096 wide, so a row of oc_v, ed_h and oc_h (two maps each) does
    // not stay in L1: they are computed per 128-pixel piece of the output row instead
    // (512 B per map, halo 2w per piece), and the strips are 128 rows tall, so a 16 MP frame
    // makes 32 strips and as many allocations of the 256 KB ed_v ring. (Allocations per
    // strip matter here: freed blocks of this size go back to the kernel and come back as
    // page faults, 39 k per frame with the old 16-row f32 strips.)
    // Measured (bench/halide_autoschedule, 2-core Xeon shared, 16 MP, w = 2; details in
    // bench/results/2026-12-13-xeon-2core-halide-schedules/): f32 22.8 ms vs Adams2019 26.5 at
    // load 3.7 (the previous 16-row full-width strips 53.6); u8 16.5 ms, u16 14.5 at load 3.8
    // (without the pipeline specialisation 26.0 and 28.1). Strip height for 1- and 2-byte
    // pixels: 32 rows (16, 64, 128 within noise).
    const bool f32_rows = input.type().bytes() == 4;
    const int rows = f32_rows ? 128 : 32;
    Var yo{"yo"}, yi{"yi"}, xo{"xo"}, xi{"xi"};
    maps.split(y, yo, yi, rows, TailStrategy::GuardWithIf).parallel(yo);
    if (f32_rows)
      maps.split(x, xo, xi, 128, TailStrategy::GuardWithIf).vectorize(xi, vec, TailStrategy::GuardWithIf);
    else
      maps.vectorize(x, vec, TailStrategy::GuardWithIf);
    ed_v.store_at(maps, yo).compute_at(maps, yi).vectorize(x, vec);  // sliding window in y
    ed_v.update().vectorize(x, vec);
    for (Func f : {oc_v, ed_h, oc_h}) {
      f.compute_at(maps, f32_rows ? xo : yi).hoist_storage(maps, yo).vectorize(x, vec);
      f.update().vectorize(x, vec);
    }
    maps.specialize(w == 2);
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
