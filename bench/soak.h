// bench/soak.h - the soak (`daa bench --soak`, not a test): a long stream of frames through
// FrameStream and through both detectors on every available backend, with the process's
// RSS, device memory, open files and threads sampled after every frame. See
// docs/RELIABILITY.md for what it reports and bench/results/*-soak/ for runs.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "daa/daa.h"

namespace daa::bench {

/// Reads the next frame into its argument; false at the end.
using FrameReader = std::function<bool(HostImage&)>;

struct SoakOptions {
  std::vector<std::string> backends;  ///< empty: every available backend
  int frames = 1000;                  ///< frames per pass
  int settle_frames = 10;             ///< slopes are fitted from this frame on
  int replay_frames = 50;             ///< detector passes: frames replayed on a fresh detector
  std::string model_path;             ///< the cascade's stage 2 model ("" or "none": untrained)
  std::string input;                  ///< what the frames are (recorded)
  std::string command;                ///< the exact command line (recorded)
  std::string out_dir;                ///< results.json goes here
  /// A fresh reader over the same frames, from the first (the frame source of the input).
  std::function<FrameReader()> open_frames;
};

/// Runs the three passes (stream, cascade, flow) on each backend and writes
/// out_dir/results.json. Returns the number of passes that failed a check (results differ
/// from the single-frame runs, RSS or device memory slope >= 1 KiB/frame, open files or
/// threads growing) or threw.
int run_soak(const SoakOptions& options);

/// bench/results/<date>-soak/ of this source tree.
std::string default_soak_dir();

}  // namespace daa::bench
