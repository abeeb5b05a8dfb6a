// host/cli/frame_source.h - the frames `daa detect`, `train` and `horizon` read: a video file
// (OpenCV VideoCapture), an image sequence (a printf pattern such as frame_%04d.png, or a
// glob such as 'dir/*.png'), or a generated scene `synth:key=value,...`.
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "daa/daa.h"
#include "daa/detect.h"

namespace daa::cli {

class FrameSource {
 public:
  /// Opens INPUT; daa::Error naming it when it cannot be opened.
  static std::unique_ptr<FrameSource> open(const std::string& input);
  virtual ~FrameSource() = default;
  /// The next frame, or false at the end. A video that ends before its announced frame
  /// count, or a frame that cannot be read, is a daa::Error naming the file and frame.
  virtual bool next(HostImage& frame) = 0;
  /// Frames announced (0 when unknown).
  virtual int frame_count() const = 0;
  /// Index of the frame next() returns next.
  virtual int position() const = 0;
  /// The ground truth, when the source knows it (synth:).
  virtual const SynthScene* scene() const { return nullptr; }
  const std::string& name() const { return name_; }

 protected:
  std::string name_;
};

/// Parses "synth:frames=N,seed=S,width=W,height=H,..." into a configuration (see --help).
SynthConfig parse_synth_spec(const std::string& spec);
/// Help text for the synth: keys.
extern const char* kSynthSpecHelp;

/// Ground truth of a generated scene (visible targets only).
GroundTruth truth_of(const SynthScene& scene);

class Args;
/// The detector options `detect` and `train` share, and their help text.
void add_detector_options(std::map<std::string, bool>& spec);
extern const char* kDetectorOptionsHelp;
CascadeParams cascade_params(const Args& args);
FlowDetectorParams flow_params(const Args& args);
/// The default model: $DAA_MODEL, else models/default.json next to the tool (build tree) or
/// under ../share/daa (installed). Empty when none is found.
std::string default_model_path();

/// "-o X" -> "--output X" (the common short form; Args only knows --long options).
std::vector<std::string> expand_short_output(const std::vector<std::string>& argv);

}  // namespace daa::cli
