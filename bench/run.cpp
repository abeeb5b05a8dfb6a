// bench/run.cpp - the order of a run: machine and bandwidth first, then per frame size the
// frames once, every kernel on every backend with its peers, then the outputs.
#include <algorithm>
#include <cstdlib>
#include <iostream>

#include "harness.h"

namespace daa::bench {

std::vector<std::string> backends_to_run(const Options& opt, Run& run) {
  const auto all = list_backends();
  std::vector<std::string> out;
  if (opt.backends.empty()) {
    for (const auto& b : all)
      if (b.available) out.push_back(b.name);
  } else {
    out = opt.backends;
  }
  // Backends the build knows but this machine cannot run are reported, not silently dropped.
  for (const auto& b : all) {
    const bool asked =
        opt.backends.empty() || std::find(opt.backends.begin(), opt.backends.end(), b.name) != opt.backends.end();
    if (!b.available && asked) {
      Record r;
      r.kernel = "backend";
      r.backend = b.name;
      r.status = "unavailable";
      r.error = b.reason;
      run.add(r);
      out.erase(std::remove(out.begin(), out.end(), b.name), out.end());
    }
  }
  return out;
}

std::string default_python() {
  const char* env = std::getenv("DAA_BENCH_PYTHON");
  if (env && *env) return env;
#ifdef DAA_BENCH_DEFAULT_PYTHON
  return DAA_BENCH_DEFAULT_PYTHON;
#else
  return "python3";
#endif
}

std::string default_out_dir() {
  const json m = machine_description();
  const std::string date = m.value("date_utc", std::string("unknown")).substr(0, 10);
#ifdef DAA_BENCH_SOURCE_DIR
  const std::string root = DAA_BENCH_SOURCE_DIR;
#else
  const std::string root = "bench";
#endif
  return root + "/results/" + date + "-" + m.value("hostname", std::string("host"));
}

int run_all(const Options& options) {
  Run run(options);
  const Options& opt = run.options();
  bench_bandwidth(run);
  const auto names = backends_to_run(opt, run);
  auto wants = [&](const std::string& k) {
    return std::find(opt.kernels.begin(), opt.kernels.end(), k) != opt.kernels.end();
  };
  // A fresh context per kernel and backend: its open and its first call are first-run costs.
  std::map<std::string, std::map<std::string, OpenContext>> ctxs;
  for (const std::string k : {"morph", "select", "fit", "flow", "pyramid", "pipeline"})
    if (wants(k))
      for (const auto& n : names) {
        run.progress("open " + n + " for " + k);
        ctxs[k].emplace(n, open_context(n));
      }

  const FrameSize* smallest = nullptr;
  for (const auto& s : opt.sizes)
    if (!smallest || s.megapixels() < smallest->megapixels()) smallest = &s;

  for (const auto& size : opt.sizes) {
    for (PixelType type : opt.types) {
      run.progress("frames " + std::string(to_string(type)) + " " + size.label + " (" + std::to_string(size.width) +
                   "x" + std::to_string(size.height) + ")");
      const Frames frames = make_frames(type, size.width, size.height, 0xDAA0u + size.width * 31u + unsigned(type));
      if (wants("morph")) bench_morph(run, ctxs["morph"], size, type, frames);
      if (wants("select")) bench_select(run, ctxs["select"], size, type, frames);
      if (wants("fit")) bench_fit(run, ctxs["fit"], size, type);
      if (wants("flow")) bench_flow(run, ctxs["flow"], size, type, frames);
      if (wants("pyramid")) bench_pyramid(run, ctxs["pyramid"], size, type, frames);
      if (wants("pipeline")) {
        bench_pipeline(run, ctxs["pipeline"], size, type, frames);
        if (&size == smallest && type == opt.types.front()) bench_stream(run, ctxs["pipeline"], size, type, frames);
      }
    }
  }
  write_outputs(run);
  int errors = 0;
  for (const auto& r : run.records()) errors += r.status == "error";
  std::cerr << "daa bench: " << run.records().size() << " records (" << errors << " errors) in " << opt.out_dir << "\n";
  return errors;
}

}  // namespace daa::bench
