// bench/bench_common.h - small helpers the bench_<kernel>.cpp files share.
#pragma once

#include <cstring>

#include "harness.h"

namespace daa::bench {

/// A record with the measurement's identity filled in.
inline Record make_record(const std::string& kernel, const std::string& backend, const FrameSize& size, PixelType type,
                          const json& params) {
  Record r;
  r.kernel = kernel;
  r.backend = backend;
  r.type = to_string(type);
  r.size_label = size.label;
  r.width = size.width;
  r.height = size.height;
  r.params = params;
  return r;
}

/// A record for a backend whose context could not be opened, or whose kernel threw.
inline Record error_record(Record r, const std::string& what) {
  r.status = "error";
  r.error = what;
  r.timing.reset();
  return r;
}

/// Device and host memory around one measurement.
struct MemoryProbe {
  Context* ctx = nullptr;
  std::size_t rss_before = 0, device_before = 0;
  explicit MemoryProbe(Context* c) : ctx(c) {
    rss_before = vm_rss_bytes();
    if (ctx) {
      ctx->reset_peak_memory();
      device_before = ctx->memory_stats().current;
    }
  }
  /// Call while the measurement's images are still alive.
  json finish(std::size_t host_bytes) const {
    json m;
    m["host_harness_bytes"] = host_bytes;  // what the harness allocated for this measurement
    m["rss_before_bytes"] = rss_before;
    m["rss_after_bytes"] = vm_rss_bytes();
    m["hwm_bytes"] = vm_hwm_bytes();
    if (ctx) {
      const auto s = ctx->memory_stats();
      m["device_before_bytes"] = device_before;
      m["device_current_bytes"] = s.current;
      m["device_peak_bytes"] = s.peak;
    } else {
      m["device_before_bytes"] = nullptr;
      m["device_current_bytes"] = nullptr;
      m["device_peak_bytes"] = nullptr;
    }
    return m;
  }
};

/// True when two host images hold the same bytes.
inline bool same_pixels(const HostImage& a, const HostImage& b) {
  return a.type() == b.type() && a.width() == b.width() && a.height() == b.height() &&
         std::memcmp(a.data(), b.data(), a.size_bytes()) == 0;
}

/// The backend whose outputs the peers are checked against: reference when measured.
inline std::string truth_backend(const std::map<std::string, OpenContext>& ctxs) {
  if (ctxs.count("reference") && ctxs.at("reference").ctx) return "reference";
  for (const auto& [name, oc] : ctxs)
    if (oc.ctx) return name;
  return "";
}

/// The measured backends in a stable order, reference first (the truth for the others).
inline std::vector<std::string> ordered_backends(const std::map<std::string, OpenContext>& ctxs) {
  std::vector<std::string> out;
  if (ctxs.count("reference")) out.push_back("reference");
  for (const auto& [name, oc] : ctxs)
    if (name != "reference") out.push_back(name);
  return out;
}

/// One backend's measurement. A backend whose context did not open gives an error record;
/// otherwise r.device is filled, `body(ctx, r)` measures and fills the rest, and r is added,
/// or an error record if body throws.
template <class Body>
void measure_backend(Run& run, OpenContext& oc, Record r, const std::string& what, Body&& body) {
  run.progress(what);
  if (!oc.ctx) {
    run.add(error_record(std::move(r), oc.error));
    return;
  }
  try {
    r.device = device_json(oc.ctx->device());
    body(*oc.ctx, r);
    run.add(r);
  } catch (const std::exception& e) {
    run.add(error_record(std::move(r), e.what()));
  }
}

/// One peer's measurement: `body(r)` measures and fills r (or marks it unavailable), then r is
/// added, or an error record if body throws.
template <class Body>
void measure_peer(Run& run, Record r, const std::string& what, Body&& body) {
  run.progress(what);
  try {
    body(r);
    run.add(r);
  } catch (const std::exception& e) {
    run.add(error_record(std::move(r), e.what()));
  }
}

/// One timed flow call (K4 or K5) on the frame pair: the device time of `call(i1, i2)`, a
/// FlowResult, inside the round trip of uploading both frames and downloading u and v.
template <class Call>
Sample timed_flow(Context& ctx, const Frames& frames, Image& i1, Image& i2, HostImage& hu, HostImage& hv, Call&& call) {
  const auto t0 = clock::now();
  ctx.upload(frames.frame.view(), i1);
  ctx.upload(frames.next.view(), i2);
  const auto t1 = clock::now();
  const FlowResult fr = call(i1, i2);
  const double dev = ms_since(t1);
  ctx.download(fr.u, hu.view());
  ctx.download(fr.v, hv.view());
  return Sample{dev, ms_since(t0)};
}

inline bool wants_peer(const Options& opt, const std::string& name) {
  for (const auto& p : opt.peers)
    if (p == name) return true;
  return false;
}

/// K1 by the plain single-threaded loop (bench_morph.cpp): also makes K2's response maps.
void plain_tophat(const HostImage& in, HostImage& bright, HostImage& dark, int w);

}  // namespace daa::bench
