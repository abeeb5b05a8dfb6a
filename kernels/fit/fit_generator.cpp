// kernels/fit/fit_generator.cpp - K3 (SPEC.md), the template grid search and the 19-value
// descriptor, as a Halide AOT generator. One output column per candidate:
//   out(j, i), j = 0..18 the descriptor in SPEC order, 19 SSE, 20 u0, 21 v0, 22/23 the grid
//   cell (sigma_x, sigma_y index).
//
// Algorithm (float32):
//   V(u,v) = f(Ĩ(cx+u, cy+v)), u,v in [-r, r];  mu = mean V;  Vc = V - mu
//   (u0, v0) = argmax |Vc| (first in raster order)
//   gx_k(u) = exp(-(u-u0)^2 / (2 sigma_k^2)): a slice of the host's 1-D template row k
//   P(k, v) = sum_u gx_k(u) Vc(u, v);  Q(kx, ky) = sum_v gy_ky(v) P(kx, v)  (two small
//   matrix-vector passes: T is separable, no 2-D template is ever formed)
//   S1_k = sum gx_k, S2_k = sum gx_k^2 (and the same along v)
// With c = 1 / (2 pi sx sy) and T = c gx gy, the 2x2 normal equations on the centred window
// ([N, ST; ST, STT] [b'; s] = [0; STV], since sum Vc = 0) give
//   D = N S2x S2y - (S1x S1y)^2,  s = N Q / (c D),  b' = -S1x S1y Q / D,  b = b' + mu,
//   SSE = sum Vc^2 - N Q^2 / D:  the cell with the largest N Q^2 / D wins (ties: the first in
//   sigma_x-major order, as SPEC says). The winner's SSE and region sums are then summed from
//   its residuals D(u,v) = b' + s c gx gy - Vc (not from the expanded formula, which cancels).
#include <cmath>

#include "../halide_gpu_schedule.h"
#include "Halide.h"

using namespace Halide;

namespace {

class Fit : public Generator<Fit> {
 public:
  Input<Buffer<void, 2>> frame{"frame"};           // frame.type = uint8|uint16|float32
  Input<Buffer<int32_t, 2>> points{"points"};      // (0, i) = x, (1, i) = y, inside the frame
  Input<Buffer<float, 2>> templates{"templates"};  // (t + 2r, k) = exp(-t^2 / (2 sigma_k^2))
  Input<Buffer<float, 1>> sigmas{"sigmas"};        // the grid, K values
  Input<int> r{"r", 7, 1, 32};
  Output<Buffer<float, 2>> out{"out"};
  // GPU targets only: work-items per work-group gpu_tile_x * gpu_tile_y
  // (kernels/halide_gpu_schedule.h).
  GeneratorParam<int> gpu_tile_x{"gpu_tile_x", 16}, gpu_tile_y{"gpu_tile_y", 8};

  Var j{"j"}, i{"i"}, u{"u"}, v{"v"}, k{"k"}, k2{"k2"};

  void generate() {
    // ---------------------------------------------------------------- algorithm
    Expr K = sigmas.width();
    Expr n = 2 * r + 1;
    Expr N = cast<float>(n * n);
    const Type t = frame.type();
    auto f = [&](Expr e) {
      if (t.is_float()) return e;
      return cast<float>(e) / (t.bits() == 8 ? 255.0f : 65535.0f);
    };
    // ic = i for every real candidate; the clamp lets the schedule compute whole vectors of
    // candidates past the last one (their columns are never stored).
    Expr ic = clamp(i, 0, points.height() - 1);
    // The window's clamped columns and rows once per candidate (repeat_edge), not per pixel.
    col(u, i) = clamp(points(0, ic) + u, frame.dim(0).min(), frame.dim(0).max());
    row(v, i) = clamp(points(1, ic) + v, frame.dim(1).min(), frame.dim(1).max());
    Expr pixel = frame(unsafe_promise_clamped(col(u, i), frame.dim(0).min(), frame.dim(0).max()),
                       unsafe_promise_clamped(row(v, i), frame.dim(1).min(), frame.dim(1).max()));
    V(u, v, i) = f(pixel);
    RDom w(-r, n, -r, n, "w");
    // The mean and the centring are exact where they can be, so a flat window centres to
    // exactly zero (float32 V - mu would leave rounding noise that the grid then "fits"), and
    // the centre's ties go to the first pixel as SPEC says, not to rounding: integer frames
    // use |N I - sum I| and (N I - sum I) / (scale N) from exact integer sums; f32 frames sum
    // in float64 (exact: N <= 65^2 floats of 24-bit mantissa).
    Expr nn = n * n;
    if (t.is_float()) {
      mud(i) = sum(cast<double>(V(w.x, w.y, i))) / cast<double>(nn);
      centre(i) = argmax(w, abs(cast<double>(V(w.x, w.y, i)) - mud(i)));  // first max in raster order
      Vc(u, v, i) = cast<float>(cast<double>(V(u, v, i)) - mud(i));
    } else {
      Vi(u, v, i) = cast<int>(pixel);
      isum(i) = sum(Vi(w.x, w.y, i));
      const Expr scale = Expr(t.bits() == 8 ? 255.0 : 65535.0);
      mud(i) = cast<double>(isum(i)) / (cast<double>(nn) * scale);
      centre(i) = argmax(w, abs(nn * Vi(w.x, w.y, i) - isum(i)));  // first max in raster order
      if (t.bits() == 8)  // |N I - sum I| < 2^24: exact in float32, one float division
        Vc(u, v, i) = cast<float>(nn * Vi(u, v, i) - isum(i)) / cast<float>(nn * 255);
      else
        Vc(u, v, i) = cast<float>(cast<double>(nn * Vi(u, v, i) - isum(i)) / (cast<double>(nn) * scale));
    }
    mu(i) = cast<float>(mud(i));
    Expr u0 = centre(i)[0], v0 = centre(i)[1];
    q0(i) = sum(Vc(w.x, w.y, i) * Vc(w.x, w.y, i));

    // Template slices at this centre (u - u0 is in [-2r, 2r]; the clamp only tells bounds
    // inference so). Tails below 1e-15 read as 0: the narrow rows of the grid end in float32
    // denormals (exp(-98) at sigma 0.5, |u - u0| = 7), and every multiply that makes or reads
    // one takes a microcode assist (measured: the whole fit 3x slower unflushed). 1e-15 keeps
    // gx gy and gx^2 normal too (11% faster than 1e-30); a term below 1e-15 |Vc| is 8 orders
    // below the float32 rounding of any sum the peak (1) enters.
    auto tpl = [&](Expr t) {
      Expr g = templates(clamp(t + 2 * r, 0, 4 * r), k);
      return select(g < 1e-15f, 0.0f, g);
    };
    gx(k, u, i) = tpl(u - u0);
    gy(k, v, i) = tpl(v - v0);
    RDom a(-r, n, "a");
    Pacc(k, v, i) = 0.0f;
    Pacc(k, v, i) += gx(k, a, i) * Vc(a, v, i);
    P(k, v, i) = Pacc(k, v, i);
    Qacc(k, k2, i) = 0.0f;  // k: sigma_x index, k2: sigma_y index
    Qacc(k, k2, i) += gy(k2, a, i) * P(k, a, i);
    Q(k, k2, i) = Qacc(k, k2, i);
    s1x(k, i) = sum(gx(k, a, i));
    s2x(k, i) = sum(gx(k, a, i) * gx(k, a, i));
    s1y(k, i) = sum(gy(k, a, i));
    s2y(k, i) = sum(gy(k, a, i) * gy(k, a, i));
    Expr Dk = N * s2x(k, i) * s2y(k2, i) - s1x(k, i) * s1x(k, i) * s1y(k2, i) * s1y(k2, i);
    det(k, k2, i) = Dk;
    gain(k, k2, i) = select(Dk > 0, N * Q(k, k2, i) * Q(k, k2, i) / Dk, 0.0f);

    RDom g(0, K, 0, K, "g");  // g.x = sigma_y index (inner), g.y = sigma_x index: sigma_x-major
    best(i) = argmax(g, gain(g.y, g.x, i));
    Expr kx = clamp(best(i)[1], 0, K - 1), ky = clamp(best(i)[0], 0, K - 1);
    Expr Qb = Q(kx, ky, i), Db = det(kx, ky, i);
    Expr sx = sigmas(kx), sy = sigmas(ky);
    Expr c = 1.0f / (2.0f * float(M_PI) * sx * sy);
    Expr ok = Db > 0;
    Expr s_amp = select(ok, N * Qb / (c * Db), 0.0f);
    Expr b_rel = select(ok, -s1x(kx, i) * s1y(ky, i) * Qb / Db, 0.0f);
    fit_params(i) = Tuple(b_rel, s_amp, kx, ky);

    // Residuals of the winner and their half-sign sums per region.
    // The winner's amplitude s c and template rows once per candidate (the same products in
    // the same order as evaluating them per pixel, so the residuals are unchanged).
    Expr kxw = fit_params(i)[2], kyw = fit_params(i)[3];
    amp(i) = fit_params(i)[1] * (1.0f / (2.0f * float(M_PI) * sigmas(kxw) * sigmas(kyw)));
    gxw(u, i) = gx(kxw, u, i);
    gyw(v, i) = gy(kyw, v, i);
    Expr model = fit_params(i)[0] + amp(i) * gxw(u, i) * gyw(v, i);
    resid(u, v, i) = model - Vc(u, v, i);
    // SSE over the window; each region's half-sign sums over its own pixels, in raster order
    // (the same additions as testing every window pixel for the region, less the zeros).
    Expr d = resid(w.x, w.y, i);
    sse(i) = 0.0f;
    sse(i) += d * d;
    Expr hr = r / 2;
    const RDom regions[5] = {RDom(-r, r, -r, r, "ul"), RDom(1, r, -r, r, "ur"), RDom(-r, r, 1, r, "ll"),
                             RDom(1, r, 1, r, "lr"), RDom(-hr, 2 * hr + 1, -hr, 2 * hr + 1, "c")};
    std::vector<Expr> sum_exprs = {sse(i)};
    for (int q = 0; q < 5; ++q) {
      Expr dq = resid(regions[q].x, regions[q].y, i);
      half[q](i) = Tuple(0.0f, 0.0f);
      half[q](i) = Tuple(half[q](i)[0] + max(dq, 0.0f), half[q](i)[1] + max(-dq, 0.0f));
    }
    for (int q = 0; q < 5; ++q) sum_exprs.push_back(half[q](i)[0]);
    for (int q = 0; q < 5; ++q) sum_exprs.push_back(half[q](i)[1]);
    sums(i) = Tuple(sum_exprs);

    // The descriptor from the stored winner (each column would otherwise gather Q, det, s1x,
    // s1y again).
    Expr b = fit_params(i)[0] + mu(i);
    Expr s_w = fit_params(i)[1];
    Expr sxw = sigmas(kxw), syw = sigmas(kyw);
    Expr cw = 1.0f / (2.0f * float(M_PI) * sxw * syw);
    const float eps = 1e-6f;
    Expr bb = max(abs(b), eps);
    auto lg = [&](Expr S) { return log(max(S, eps) / bb); };
    Expr sp[5], sm[5];
    for (int q = 0; q < 5; ++q) sp[q] = sums(i)[1 + q], sm[q] = sums(i)[6 + q];
    Expr spmin = sp[0], spmax = sp[0], smmin = sm[0], smmax = sm[0];
    for (int q = 1; q < 5; ++q) {
      spmin = min(spmin, sp[q]), spmax = max(spmax, sp[q]);
      smmin = min(smmin, sm[q]), smmax = max(smmax, sm[q]);
    }
    Expr sbr = (bb + abs(s_w) * cw) / bb;
    std::vector<Expr> cols = {b,
                              s_w,
                              sxw,
                              syw,
                              sbr,
                              lg(spmin),
                              lg(spmax),
                              lg(smmin),
                              lg(smmax),
                              lg(sp[0]),
                              lg(sp[1]),
                              lg(sp[2]),
                              lg(sp[3]),
                              lg(sp[4]),
                              lg(sm[0]),
                              lg(sm[1]),
                              lg(sm[2]),
                              lg(sm[3]),
                              lg(sm[4]),
                              sums(i)[0],
                              cast<float>(u0),
                              cast<float>(v0),
                              cast<float>(kxw),
                              cast<float>(kyw)};
    out(j, i) = mux(j, cols);

    // ---------------------------------------------------------------- schedule
    if (using_autoscheduler()) {
      frame.set_estimates({{0, 4096}, {0, 4096}});
      points.set_estimates({{0, 2}, {0, 4096}});
      templates.set_estimates({{0, 29}, {0, 15}});
      sigmas.set_estimates({{0, 15}});
      r.set_estimate(7);
      out.set_estimates({{0, 24}, {0, 4096}});
      return;
    }
    if (get_target().has_gpu_feature()) {
      // GPU: every stage a batch pass in device memory with one work-item per point of it
      // (window pixel, sigma cell, candidate); the sums over the window and the arg-maxima run
      // inside a work-item. A candidate's stages cannot live in one work-group's local memory
      // without bounding r at build time (their sizes are (2r+1)^2 and K x (2r+1)).
      const int threads = int(gpu_tile_x) * int(gpu_tile_y);
      const int align = daa_gpu::alloc_multiple(get_target());  // the candidate index: clamped (ic)
      for (Func fn : {mud, centre, Vc, Pacc, Qacc, s1x, s2x, s1y, s2y, best, fit_params, sse, half[0], half[1], half[2],
                      half[3], half[4]})
        daa_gpu::root_flat(fn, threads, align);
      if (!frame.type().is_float()) daa_gpu::root_flat(isum, threads, align);
      Var io, ii;
      out.bound(j, 0, 24).unroll(j).gpu_tile(i, io, ii, threads, TailStrategy::GuardWithIf);
      return;
    }
    // CPU: vec candidates per vector op (16 on AVX2 and AVX-512). Candidates are grouped by vec, groups
    // run in parallel, and every stage of a group is computed with the candidate index i
    // innermost in its loops and in memory, so each multiply-add, each sum and each argmax
    // works on vec windows at once with contiguous loads; only the window and template reads
    // (data-dependent positions) are gathers. The two matrix passes keep blocks of sums in
    // registers over the tap loop (below). Per window the old schedule (vectorised along the
    // 15 sigmas, scalar around them) ran 3x slower at the same flushed templates.
    // 2-core EPYC (AVX2), 16 MP u8, 1000 fits of 15 x 15 in cache: 0.87 -> 0.53 ms with the register
    // blocks, the region sums over their own pixels and the descriptor from the stored winner
    // (the same sums, though the last bits may differ: SSE within 4e-7 relative).
    const Target tg = get_target();
    // Two vectors per op below AVX-512: each sum's chain then carries two independent
    // multiply-adds, and the loops half the overhead (AVX2, 1000 fits in cache: 0.54 -> 0.49
    // ms; four vectors spill, 1.01 ms). AVX-512 keeps one (16 lanes), as measured on a Xeon.
    const int natural = tg.natural_vector_size<float>();
    const int vec = natural < 16 ? 2 * natural : natural;
    Var io{"io"}, ii{"ii"};
    out.bound(j, 0, 24)
        .split(i, io, ii, vec, TailStrategy::GuardWithIf)
        .reorder(ii, j, io)
        .unroll(j)
        .vectorize(ii)
        .parallel(io);
    auto across = [&](Func fn) {  // i innermost in memory and loops, vectorised
      fn.compute_at(out, io);
      std::vector<VarOrRVar> order = {i};
      std::vector<Var> storage = {i};
      for (const Var& d : fn.args()) {
        if (d.name() == i.name()) continue;
        order.push_back(d);
        storage.push_back(d);
      }
      if (storage.size() > 1) fn.reorder_storage(storage).reorder(order);
      fn.vectorize(i, vec, TailStrategy::RoundUp);  // ic keeps the extra lanes in bounds
      for (int s = 0; s < fn.num_update_definitions(); ++s) {
        std::vector<VarOrRVar> u_order = {i};
        for (const auto& d : fn.update(s).get_schedule().dims()) {
          if (d.var == i.name() || d.var == Var::outermost().name()) continue;
          if (d.is_rvar())
            u_order.push_back(RVar(d.var));
          else
            u_order.push_back(Var(d.var));
        }
        fn.update(s).reorder(u_order).vectorize(i, vec, TailStrategy::RoundUp);
      }
    };
    std::vector<Func> stages = {resid, sse, half[0], half[1], half[2], half[3], half[4], col,        row,  mu, q0,
                                s1x,   s2x, s1y,     s2y,     mud,     centre,  best,    fit_params, sums, V,  Vc,
                                gx,    gy,  P,       Q,       det,     gain,    amp,     gxw,        gyw};
    if (!frame.type().is_float()) {
      stages.push_back(isum);
      stages.push_back(Vi);
    }
    for (Func fn : stages) across(fn);
    // The window read column by column: one column of 2r + 1 rows of vec windows is that many
    // independent cache misses at once (a frame just uploaded is in L3 at best), where row by
    // row each row's misses come alone. 1000 fits after a 16 MP upload: 0.63 -> 0.58 ms.
    (frame.type().is_float() ? V : Vi).reorder(i, v, u);
    // The matrix passes in register blocks: kBlock sums of one vector each stay in registers
    // over the whole tap loop (one load of the other operand per tap and sum), instead of a
    // load and a store of every sum per tap.
    constexpr int kBlock = 5;
    Var ko{"ko"}, ki{"ki"};
    P.split(k, ko, ki, kBlock, TailStrategy::GuardWithIf).reorder(i, ki, ko, v);
    // A block's sums on the stack (a constant size; the guarded last block is smaller): on
    // the heap they cost a malloc and a memset per block (45 per pass and group).
    Pacc.compute_at(P, ko)
        .reorder_storage(i, k, v)
        .vectorize(i)
        .bound_storage(k, kBlock)
        .bound_storage(i, vec)
        .store_in(MemoryType::Stack);
    Pacc.update().reorder(i, k, a).vectorize(i).unroll(k);
    Q.split(k2, ko, ki, kBlock, TailStrategy::GuardWithIf).reorder(i, ki, k, ko);
    Qacc.compute_at(Q, k)
        .reorder_storage(i, k2, k)
        .vectorize(i)
        .bound_storage(k2, kBlock)
        .bound_storage(i, vec)
        .store_in(MemoryType::Stack);
    Qacc.update().reorder(i, k2, a).vectorize(i).unroll(k2);
  }

 private:
  Func Vi{"Vi"}, isum{"isum"}, mud{"mud"};
  Func sse{"sse"}, half[5] = {Func("half_ul"), Func("half_ur"), Func("half_ll"), Func("half_lr"), Func("half_c")};
  Func col{"col"}, row{"row"}, Pacc{"Pacc"}, Qacc{"Qacc"};
  Func V{"V"}, mu{"mu"}, centre{"centre"}, Vc{"Vc"}, q0{"q0"}, gx{"gx"}, gy{"gy"}, P{"P"}, Q{"Q"};
  Func s1x{"s1x"}, s2x{"s2x"}, s1y{"s1y"}, s2y{"s2y"}, det{"det"}, gain{"gain"}, best{"best"};
  Func fit_params{"fit_params"}, amp{"amp"}, gxw{"gxw"}, gyw{"gyw"}, resid{"resid"}, sums{"sums"};
};

}  // namespace

HALIDE_REGISTER_GENERATOR(Fit, fit)
