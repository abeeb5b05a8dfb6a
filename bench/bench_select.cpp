// bench/bench_select.cpp - K2 on every backend, on the M+ map of a synthetic sky (made by
// the plain K1 loop, bit-exact to the reference). Floor: read the map once.
#include "bench_common.h"

namespace daa::bench {

void bench_select(Run& run, std::map<std::string, OpenContext>& ctxs, const FrameSize& size, PixelType type,
                  const Frames& frames) {
  const Options& opt = run.options();
  const SelectParams sp{};
  const double px = double(size.width) * size.height;
  // Plain variables, not a structured binding: the lambdas below capture them.
  for (const auto& scene_frame : {std::pair{"sky", &frames.frame}, std::pair{"textured", &frames.textured}}) {
    const char* scene = scene_frame.first;
    const HostImage* frame = scene_frame.second;
    const json params{{"threshold", sp.threshold},
                      {"radius", sp.radius},
                      {"max_count", sp.max_count},
                      {"map", "M+"},
                      {"scene", scene}};
    HostImage bright(type, size.width, size.height), dark(type, size.width, size.height);
    plain_tophat(*frame, bright, dark, MorphParams{}.w);
    const std::string truth = truth_backend(ctxs);
    std::optional<std::vector<Candidate>> ref;

    for (const auto& name : ordered_backends(ctxs)) {
      auto& oc = ctxs.at(name);
      Record r = make_record("select", name, size, type, params);
      r.work = px / 1e6;
      r.work_unit = "Mpixel";
      r.floor_bytes = px * double(pixel_size(type));
      const std::string what = "select " + name + " " + to_string(type) + " " + size.label + " " + scene;
      measure_backend(run, oc, r, what, [&](Context& ctx, Record& r) {
        MemoryProbe probe(&ctx);
        Image map = ctx.create_image(type, size.width, size.height);
        std::vector<Candidate> got;
        const Timing t = measure(opt, [&] {
          const auto t0 = clock::now();
          ctx.upload(bright.view(), map);
          const auto t1 = clock::now();
          got = ctx.select(map, Polarity::bright, sp);  // the candidate list is the download
          const double dev = ms_since(t1);
          return Sample{dev, ms_since(t0)};
        });
        r.timing = t;
        r.first_run = first_run_json(oc, std::nullopt, t.first_call_ms);
        r.memory = probe.finish(bytes_of(bright) + got.size() * sizeof(Candidate));
        r.extra = {{"candidates", got.size()}};
        if (name == truth)
          ref = got;
        else if (ref)
          r.accuracy = {{"matches_reference", *ref == got}};
      });
    }
  }
}

}  // namespace daa::bench
