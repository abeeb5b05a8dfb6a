// apps/daa/frame_source.h - the frames `daa detect`, `train` and `horizon` read: a video file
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

/// What kind of camera made a sequence's frames: it chooses the stage 2 model.
enum class Sensor { synthetic, visible, ir };
const char* to_string(Sensor sensor);
/// "synthetic", "visible", "ir"; a UsageError naming the value otherwise.
Sensor parse_sensor(const std::string& name);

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
  /// synth: scenes are synthetic; a file's first frame in colour is visible, a grey one
  /// (one channel, or three equal: thermal video) ir.
  virtual Sensor sensor() const = 0;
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
/// The default model of a sensor: $DAA_MODEL, else models/default.json (synthetic) or
/// models/visible.json, models/ir.json next to the tool (build tree) or under ../share/daa
/// (installed). Empty when none is found.
std::string default_model_path(Sensor sensor = Sensor::synthetic);
/// The cascade's model and parameters for one input: --model, else the model of --sensor or
/// of the input's sensor; --scales, else the scales the model was trained with (its
/// "stage1" entry, written by daa train), else 1.
struct ChosenModel {
  Sensor sensor = Sensor::synthetic;
  std::string path;  ///< "none": no model
  CascadeModel model;
  CascadeParams params;
};
ChosenModel choose_model(const Args& args, const FrameSource& source);

/// "-o X" -> "--output X" (the common short form; Args only knows --long options).
std::vector<std::string> expand_short_output(const std::vector<std::string>& argv);

}  // namespace daa::cli
