// daa train [--backend B] -o MODEL.json [--truth T.json ...] [--every N] SEQ [SEQ ...]
// Closed-loop training as in Dey et al. 2011 (4.2.2): stage 1 runs on labelled sequences;
// candidates on a target are the positives, stage 1's false positives the negatives.
#include <cmath>
#include <iostream>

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
                        "runs on every N-th frame (default 1); candidates within R px (default 3) of a\n"
                        "target are positives, all others (stage 1's false positives) negatives. Writes\n"
                        "MODEL.json and MODEL.svm.yml. The default model is made by scripts/train_default_model.\n\n") +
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
      int negatives_here = 0;
      for (std::size_t i = 0; i < f.detections.size(); ++i) {
        const Detection& d = f.detections[i];
        bool on = false;
        for (const TruthEntry* t : by_frame[k]) {
          const bool in_box = t->box.w > 0 && d.x >= t->box.x && d.x <= t->box.x + t->box.w && d.y >= t->box.y &&
                              d.y <= t->box.y + t->box.h;
          on = on || in_box || std::hypot(d.x - t->x, d.y - t->y) <= radius;
        }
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
  model.save(args.str("output", ""));
  std::cout << "daa train: model -> " << args.str("output", "") << " (LUT bandwidth " << model.lut().bandwidth()
            << ", LLR " << model.lut().table().front() << " .. " << model.lut().table().back() << ")\n";
  return 0;
}

}  // namespace daa::cli
