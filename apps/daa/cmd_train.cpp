// daa train [--backend B] -o MODEL.json [--truth T.json ...] [--every N] SEQ [SEQ ...]
// Closed-loop training as in Dey et al. 2011 (4.2.2): stage 1 runs on labelled sequences;
// candidates on a target are the positives, stage 1's false positives the negatives.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>

#include "cli_util.h"
#include "frame_source.h"

namespace daa::cli {

int cmd_train(const std::vector<std::string>& argv) {
  std::map<std::string, bool> spec = {{"backend", true},
                                      {"output", true},
                                      {"truth", true},
                                      {"every", true},
                                      {"radius", true},
                                      {"seed", true},
                                      {"max-negatives-per-frame", true}};
  add_detector_options(spec);
  Args args(expand_short_output(argv), spec,
            std::string("usage: daa train [--backend B] -o MODEL.json [--truth T.json ...] [--every N]\n"
                        "                 [--radius R] [--seed S] SEQ [SEQ ...]\n\n"
                        "Builds the stage 2 model (RBF SVM + LLR look-up table) from labelled sequences.\n"
                        "Each SEQ is a synth: scene (its own truth) or a video / image sequence, paired in\n"
                        "order with a --truth file. Stage 1 (K1 + K2 with the horizon mask, K3 descriptors)\n"
                        "runs on every N-th frame (default 1); a target's strongest candidate within R px\n"
                        "(default 3) or inside its box is a positive, candidates on no target (stage 1's\n"
                        "false positives) negatives. Writes MODEL.json and MODEL.svm.yml (with the stage 1\n"
                        "settings, which daa detect then uses with this model). The default model is made by "
                        "scripts/train_default_model.\n\n") +
                kSynthSpecHelp + "\n" + kDetectorOptionsHelp);
  if (args.positional().empty()) throw UsageError("needs at least one SEQ");
  if (!args.has("output")) throw UsageError("-o MODEL.json is required");
  const int every = args.integer("every", 1);
  if (every < 1) throw UsageError("--every must be >= 1");
  const double radius = args.number("radius", 3.0);
  const int max_neg = args.integer("max-negatives-per-frame", 40);
  const auto& truths = args.all("truth");
  std::size_t next_truth = 0;
  Context ctx = open_context(args);
  std::vector<std::array<double, kDescriptorSize>> desc;
  std::vector<bool> labels;
  for (const std::string& seq : args.positional()) {
    auto source = FrameSource::open(seq);
    GroundTruth truth;
    std::string truth_name = seq;
    if (source->scene()) {
      truth = truth_of(*source->scene());
    } else {
      if (next_truth >= truths.size()) throw UsageError("SEQ '" + seq + "' needs a --truth file (none left)");
      truth_name = truths[next_truth++];
      truth = read_ground_truth(truth_name);
    }
    std::vector<std::vector<const TruthEntry*>> by_frame(truth.frames);
    for (const auto& t : truth.truth)
      if (t.frame >= 0 && t.frame < truth.frames) by_frame[t.frame].push_back(&t);
    CascadeParams cp = cascade_params(args);
    CascadeDetector stage1(ctx, CascadeModel{}, cp);
    HostImage frame;
    int pos = 0, neg = 0;
    while (source->next(frame)) {
      const int k = source->position() - 1;
      if (k >= truth.frames)
        throw Error(ErrorCategory::invalid_argument, "labels '" + truth_name + "' do not match '" + seq + "': frame " +
                                                         std::to_string(k) + " is past their " +
                                                         std::to_string(truth.frames) + " frames");
      if (truth.width && (frame.width() != truth.width || frame.height() != truth.height))
        throw Error(ErrorCategory::invalid_argument,
                    "labels '" + truth_name + "' do not match '" + seq + "': frame " + std::to_string(k) + " is " +
                        std::to_string(frame.width()) + "x" + std::to_string(frame.height()) + ", the labels say " +
                        std::to_string(truth.width) + "x" + std::to_string(truth.height));
      const FrameDetections f = stage1.process(frame);
      if (k % every) continue;
      const FrameResult& s1 = stage1.last_stage1();
      // Each target gives one positive, its strongest detection (a large target carries
      // several: the scale pyramid's finer levels see its parts); its other detections are
      // neither class. Every detection on no target is a negative.
      std::vector<int> target_of(f.detections.size(), -1);
      std::vector<std::size_t> strongest(by_frame[k].size(), f.detections.size());
      for (std::size_t i = 0; i < f.detections.size(); ++i) {
        const Detection& d = f.detections[i];
        for (std::size_t t = 0; t < by_frame[k].size() && target_of[i] < 0; ++t) {
          const TruthEntry& e = *by_frame[k][t];
          const bool in_box =
              e.box.w > 0 && d.x >= e.box.x && d.x <= e.box.x + e.box.w && d.y >= e.box.y && d.y <= e.box.y + e.box.h;
          if (in_box || std::hypot(d.x - e.x, d.y - e.y) <= radius) target_of[i] = static_cast<int>(t);
        }
        // Detections come in K2 order, strongest first within a polarity.
        const int t = target_of[i];
        if (t >= 0 && (strongest[t] == f.detections.size() || d.response > f.detections[strongest[t]].response))
          strongest[t] = i;
      }
      int negatives_here = 0;
      for (std::size_t i = 0; i < f.detections.size(); ++i) {
        const bool on = target_of[i] >= 0;
        if (on && strongest[target_of[i]] != i) continue;
        if (!on && negatives_here >= max_neg) continue;  // K2 order: the strongest clutter first
        desc.push_back(s1.fits[i].descriptor);
        labels.push_back(on);
        (on ? pos : neg)++;
        negatives_here += !on;
      }
    }
    std::cerr << "daa train: " << seq << ": " << source->position() << " frames, " << pos << " positives, " << neg
              << " negatives\n";
  }
  const CascadeModel model = CascadeModel::train(desc, labels, static_cast<std::uint64_t>(args.integer("seed", 1)));
  const std::string path = args.str("output", "");
  model.save(path);
  // The stage 1 the descriptors came from, so that daa detect runs the model on the same one.
  {
    std::ifstream in(path);
    nlohmann::json j = nlohmann::json::parse(in);
    const CascadeParams cp = cascade_params(args);
    j["stage1"] = {{"scales", cp.scales},
                   {"w", cp.morph.w},
                   {"threshold", cp.select.threshold},
                   {"radius", cp.select.radius},
                   {"max", cp.select.max_count},
                   {"every", every}};
    j["trained_on"] = args.positional();
    const std::string tmp = path + ".tmp";
    std::ofstream out(tmp);
    out << j.dump(1) << "\n";
    out.close();
    if (!out || std::rename(tmp.c_str(), path.c_str()) != 0)
      throw Error(ErrorCategory::io, "cannot write model '" + path + "'");
  }
  std::cout << "daa train: model -> " << args.str("output", "") << " (LUT bandwidth " << model.lut().bandwidth()
            << ", LLR " << model.lut().table().front() << " .. " << model.lut().table().back() << ")\n";
  return 0;
}

}  // namespace daa::cli
