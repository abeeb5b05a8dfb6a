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
      daa_gpu::root_2d(ed_v, tx, ty);
      daa_gpu::root_2d(ed_h, tx, ty);
      Var xo, yo, xi, yi;
      maps.gpu_tile(x, y, xo, yo, xi, yi, tx, ty, TailStrategy::GuardWithIf);
      oc_h.compute_at(maps, xi);
      oc_v.compute_at(maps, xi);
      return;
    }
    // CPU (x86, ARM; HVX uses the same shape with 128-byte vectors): 256 x 32 output tiles,
    // rows of tiles in parallel; every stage (vertical erosion/dilation with its 2w-row halo,
    // then the outer max/min, then the horizontal pair) is computed per tile and stays in
    // L1/L2; each input pixel is read from memory about once, each output written once.
    // Measured (2-core AVX-512 Xeon, shared with other builds, load ~9), 16 MP u8, w = 2,
    // median of 7: this schedule 14.5 ms (f32 49-159 ms, noisy; Adams2019 26 ms); without
    // materialising Ĩ per tile 30-36 ms; the first one (full-width strips of 32 rows, the
    // update loops reordered tap-outermost) 100-120 ms; Adams2019 9.8 ms, Mullapudi2016
    // 12 ms (bench/halide_autoschedule). Tiles 512 x 16 and 128 x 64: 42 vs 36 ms.
    const int vec = t.natural_vector_size(input.type());
    Var xo{"xo"}, yo{"yo"}, xi{"xi"}, yi{"yi"};
    maps.tile(x, y, xo, yo, xi, yi, 256, 32, TailStrategy::GuardWithIf)
        .parallel(yo)
        .vectorize(xi, vec, TailStrategy::GuardWithIf);
    // Ĩ (the clamped input) once per tile: the 8w + 4 taps per pixel read a plain buffer.
    in.compute_at(maps, xo).vectorize(in.args()[0], vec);
    for (Func f : {ed_v, oc_v, ed_h, oc_h}) {
      f.compute_at(maps, xo).vectorize(x, vec);
      f.update().vectorize(x, vec);
    }
  }

 private:
  Func in, ed_h{"ed_h"}, oc_h{"oc_h"}, ed_v{"ed_v"}, oc_v{"oc_v"};
};

}  // namespace

HALIDE_REGISTER_GENERATOR(Morph, morph)
