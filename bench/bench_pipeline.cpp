// bench/bench_pipeline.cpp - the whole K1 -> K2 -> K3 frame pipeline on a synthetic sky with
// candidates, and the long-stream check: 50 frames through a FrameStream, device bytes and
// RSS followed frame by frame (nothing may grow).
#include "bench_common.h"

namespace daa::bench {

namespace {
PipelineConfig config_for(const FrameSize& size, PixelType type) {
  PipelineConfig cfg;
  cfg.width = size.width;
  cfg.height = size.height;
  cfg.type = type;
  return cfg;
}

json pipeline_params(const PipelineConfig& c) {
  return {{"w", c.morph.w},
          {"threshold", c.select.threshold},
          {"radius", c.select.radius},
          {"max_count", c.select.max_count},
          {"r", c.fit.r},
          {"refine", c.fit.refine},
          {"bright", c.bright},
          {"dark", c.dark}};
}
}  // namespace

void bench_pipeline(Run& run, std::map<std::string, OpenContext>& ctxs, const FrameSize& size, PixelType type,
                    const Frames& frames) {
  const Options& opt = run.options();
  const PipelineConfig cfg = config_for(size, type);
  const double px = double(size.width) * size.height, ps = double(pixel_size(type));
  const double window = double((2 * cfg.fit.r + 1) * (2 * cfg.fit.r + 1));
  // Plain variables, not a structured binding: the lambdas below capture them.
  for (const auto& scene_frame : {std::pair{"sky", &frames.frame}, std::pair{"textured", &frames.textured}}) {
    const char* scene = scene_frame.first;
    const HostImage* frame = scene_frame.second;
    std::optional<std::size_t> ref_count;
    json params = pipeline_params(cfg);
    params["scene"] = scene;
    for (const auto& name : ordered_backends(ctxs)) {
      auto& oc = ctxs.at(name);
      Record r = make_record("pipeline", name, size, type, params);
      r.work = px / 1e6;
      r.work_unit = "Mpixel";
      const std::string what = "pipeline " + name + " " + to_string(type) + " " + size.label + " " + scene;
      measure_backend(run, oc, r, what, [&](Context& ctx, Record& r) {
        MemoryProbe probe(&ctx);
        const auto tp = clock::now();
        FramePipeline pipe = ctx.make_pipeline(cfg);
        const double plan_ms = ms_since(tp);
        FrameResult last;
        std::vector<double> upload, morph, select, fit;
        const Timing t = measure(opt, [&] {
          const auto t0 = clock::now();
          last = pipe.run(frame->view());
          const double wall = ms_since(t0);
          upload.push_back(last.times.upload_ms);
          morph.push_back(last.times.morph_ms);
          select.push_back(last.times.select_ms);
          fit.push_back(last.times.fit_ms);
          // device time: what the pipeline reports for its stages after the upload
          return Sample{last.times.morph_ms + last.times.select_ms + last.times.fit_ms, wall};
        });
        r.timing = t;
        r.first_run = first_run_json(oc, plan_ms, t.first_call_ms);
        r.memory = probe.finish(last.candidates.size() * sizeof(Candidate) + last.fits.size() * sizeof(Fit));
        r.memory["pipeline_device_bytes_beyond_input"] = pipe.device_bytes_beyond_input();
        // floor: K1 (read I, write M+ and M-), K2 on both maps (read each), K3 (read each window)
        r.floor_bytes = px * ps * 5.0 + double(last.fits.size()) * window * ps;
        r.extra = {{"candidates", last.candidates.size()},
                   {"frames_per_s", t.round_trip.median > 0 ? 1000.0 / t.round_trip.median : 0.0},
                   {"stage_median_ms",
                    {{"upload", stats_of(upload).median},
                     {"morph", stats_of(morph).median},
                     {"select", stats_of(select).median},
                     {"fit", stats_of(fit).median}}},
                   {"frame_source", frames.source}};
        if (!ref_count)
          ref_count = last.candidates.size();
        else
          r.accuracy = {{"same_candidate_count_as_first_backend", *ref_count == last.candidates.size()}};
      });
    }
  }
}

void bench_stream(Run& run, std::map<std::string, OpenContext>& ctxs, const FrameSize& size, PixelType type,
                  const Frames& frames) {
  const Options& opt = run.options();
  if (opt.stream_frames <= 0) return;
  const PipelineConfig cfg = config_for(size, type);
  for (const auto& name : ordered_backends(ctxs)) {
    auto& oc = ctxs.at(name);
    json params = pipeline_params(cfg);
    params["frames"] = opt.stream_frames;
    Record r = make_record("stream", name, size, type, params);
    r.work = double(size.width) * size.height / 1e6;
    r.work_unit = "Mpixel";
    const std::string what =
        "stream " + name + " " + std::to_string(opt.stream_frames) + " frames " + to_string(type) + " " + size.label;
    measure_backend(run, oc, r, what, [&](Context& ctx, Record& r) {
      MemoryProbe probe(&ctx);
      FramePipeline pipe = ctx.make_pipeline(cfg);
      std::vector<std::size_t> dev, rss;
      std::vector<double> per_frame;
      {
        FrameStream stream(pipe);
        std::vector<std::future<FrameResult>> pending;
        auto t_last = clock::now();
        auto pop_one = [&] {
          pending.front().get();
          pending.erase(pending.begin());
          per_frame.push_back(ms_since(t_last));
          t_last = clock::now();
          dev.push_back(ctx.memory_stats().current);
          rss.push_back(vm_rss_bytes());
        };
        // Two frames in flight at most (submit N+1 while N computes), alternating images.
        for (int i = 0; i < opt.stream_frames; ++i) {
          pending.push_back(stream.submit((i % 2 ? frames.next : frames.frame).view()));
          if (pending.size() == 2) pop_one();
        }
        while (!pending.empty()) pop_one();
        stream.finish();
      }
      Timing t;
      t.first_call_ms = per_frame.front();
      std::vector<double> steady(per_frame.begin() + (per_frame.size() > 1 ? 1 : 0), per_frame.end());
      t.device = stats_of(steady);
      t.repetitions = static_cast<int>(steady.size());
      r.timing = t;
      r.first_run = first_run_json(oc, std::nullopt, t.first_call_ms);
      r.memory = probe.finish(0);
      const auto [dmin, dmax] = std::minmax_element(dev.begin(), dev.end());
      // RSS after the first few frames (allocator warm) to the end: a leak of a frame's worth
      // of bytes per frame would show as tens of MB here.
      const std::size_t settle = std::min<std::size_t>(3, rss.size() - 1);
      const long long growth = static_cast<long long>(rss.back()) - static_cast<long long>(rss[settle]);
      r.accuracy = {{"frames", dev.size()},
                    {"device_current_min_bytes", *dmin},
                    {"device_current_max_bytes", *dmax},
                    {"device_constant", *dmin == *dmax},
                    {"rss_after_frame_3_bytes", rss[settle]},
                    {"rss_last_bytes", rss.back()},
                    {"rss_max_bytes", *std::max_element(rss.begin(), rss.end())},
                    {"rss_growth_bytes", growth},
                    {"frame_bytes", frames.frame.size_bytes()},
                    {"rss_stable", growth < static_cast<long long>(frames.frame.size_bytes())}};
    });
  }
}

}  // namespace daa::bench
