// Flow detector on a synthetic moving camera: the background motion fit matches the
// camera's, and the targets (moving against it) pass the temporal filter while the moving
// background does not. The scene is made here (a textured world seen by a camera that
// shifts and rotates every frame) so the true frame-to-frame mapping is known exactly.
#include <opencv2/imgproc.hpp>

#include "daa/detect.h"
#include "tests/harness.h"

namespace daa {
namespace {

struct MovingScene {
  std::vector<daa::HostImage> frames;
  std::vector<std::vector<std::array<double, 2>>> targets;  // per frame
};
MovingScene moving_scene(int w, int h, int n, double dx, double dy, double rot, int ntargets, double contrast,
                         std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  const int W = w + 400, H = h + 400;
  cv::Mat noise(H, W, CV_32F), fine(H, W, CV_32F);
  cv::RNG cr(seed);
  cr.fill(noise, cv::RNG::UNIFORM, 0, 1);
  cr.fill(fine, cv::RNG::UNIFORM, 0, 1);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 12);
  cv::GaussianBlur(fine, fine, cv::Size(0, 0), 2);
  cv::normalize(noise, noise, 0, 1, cv::NORM_MINMAX);
  cv::normalize(fine, fine, 0, 1, cv::NORM_MINMAX);
  cv::Mat world(H, W, CV_32F);
  const double horizon = 200 + 0.72 * h;  // world row
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const float cl = noise.at<float>(y, x), fi = fine.at<float>(y, x);
      world.at<float>(y, x) = y < horizon ? float(0.55 + 0.25 * y / H + 0.25 * std::max(0.0f, cl - 0.5f) + 0.03 * fi)
                                          : float(0.25 + 0.25 * fi + 0.1 * cl);
    }
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<std::array<double, 4>> tg;
  for (int i = 0; i < ntargets; ++i) {
    double sp = 1.5 + 1.5 * u(rng), hd = 2 * M_PI * u(rng);
    // Kept 30 px apart in every frame (closer, their blobs merge: a different test).
    const auto apart = [&](const std::array<double, 4>& c) {
      for (const auto& o : tg)
        for (int k = 0; k < n; ++k)
          if (std::hypot(c[0] + c[2] * k - o[0] - o[2] * k, c[1] + c[3] * k - o[1] - o[3] * k) < 30) return false;
      return true;
    };
    // Image velocity = the background's (about -d) plus 1.5-3 px/frame of its own, and at
    // least 0.75 px/frame in the image: the temporal filter's "moving" test is in image
    // coordinates (more than 1 px over 5 sightings), so a target whose motion cancels the
    // camera's is not declared, like a dead pixel (docs/DETECTORS.md; seed 757793353709617221
    // drew one at 0.32 px/frame).
    const std::array<double, 4> c{0.25 * w + 0.5 * w * u(rng), 0.15 * h + 0.35 * h * u(rng), -dx + sp * std::cos(hd),
                                  -dy + sp * std::sin(hd)};
    if (apart(c) && std::hypot(c[2], c[3]) >= 0.75)
      tg.push_back(c);
    else
      --i;
  }
  MovingScene s;
  std::normal_distribution<double> nz(0, 0.004);
  for (int k = 0; k < n; ++k) {
    // camera: image point p = R(k rot) (world - c - k d) + c ... use inverse map: world = R^-1 (p - c) + c + k d + 200
    const double a = k * rot, cx = w / 2.0, cy = h / 2.0;
    cv::Mat M = (cv::Mat_<double>(2, 3) << std::cos(a), std::sin(a), 0, -std::sin(a), std::cos(a), 0);
    M.at<double>(0, 2) = cx + 200 + k * dx - (std::cos(a) * cx + std::sin(a) * cy);
    M.at<double>(1, 2) = cy + 200 + k * dy - (-std::sin(a) * cx + std::cos(a) * cy);
    cv::Mat img;
    cv::warpAffine(world, img, M, cv::Size(w, h), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP);
    std::vector<std::array<double, 2>> pos;
    for (auto& t : tg) {
      const double tx = t[0] + t[2] * k, ty = t[1] + t[3] * k;
      pos.push_back({tx, ty});
      for (int y = int(ty) - 6; y <= int(ty) + 6; ++y)
        for (int x = int(tx) - 6; x <= int(tx) + 6; ++x)
          if (x >= 0 && y >= 0 && x < w && y < h)
            img.at<float>(y, x) -=
                float(contrast * std::exp(-((x - tx) * (x - tx) + (y - ty) * (y - ty)) / (2 * 1.5 * 1.5)));
    }
    daa::HostImage hi(daa::PixelType::u8, w, h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        hi.at<std::uint8_t>(x, y) = cv::saturate_cast<std::uint8_t>((img.at<float>(y, x) + nz(rng)) * 255);
    s.frames.push_back(std::move(hi));
    s.targets.push_back(pos);
  }
  return s;
}

// The camera of frame k maps image p to world M_k p; frame k -> k+1 is M_{k+1}^-1 M_k.
cv::Matx33d camera(int k, int w, int h, double dx, double dy, double rot) {
  const double a = k * rot, cx = w / 2.0, cy = h / 2.0;
  return cv::Matx33d(std::cos(a), std::sin(a), cx + 200 + k * dx - (std::cos(a) * cx + std::sin(a) * cy), -std::sin(a),
                     std::cos(a), cy + 200 + k * dy - (-std::sin(a) * cx + std::cos(a) * cy), 0, 0, 1);
}

TEST(DetectFlow, MovingCameraBackgroundRemovedTargetsKept) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("reference", seed));
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int w = 480, h = 360, n = 8;
  const double dx = 2.0 * u(rng), dy = 1.0 * u(rng), rot = 0.002 * u(rng);
  SCOPED_TRACE("camera dx " + std::to_string(dx) + " dy " + std::to_string(dy) + " rot " + std::to_string(rot));
  const MovingScene s = moving_scene(w, h, n, dx, dy, rot, 3, 0.25, seed);
  DAA_OPEN_OR_SKIP(ctx, "reference");
  FlowDetectorParams params;
  params.flow_method = FlowDetectorParams::Flow::single;  // K4 + host pre-warp (K5: test_detect_flow_k5.cpp)
  FlowDetector fd(ctx, params);
  int stage1_fp = 0, stage3_fp = 0;
  for (int k = 0; k < n; ++k) {
    const FrameDetections f = fd.process(s.frames[k]);
    if (k == 0) {
      EXPECT_TRUE(f.detections.empty());
      continue;
    }
    // Background motion: within 0.35 px of the camera's over the frame. Horn-Schunck smooths
    // and under-reads fine texture by a few per cent of a ~2 px motion, and RANSAC keeps
    // samples within 0.5 px: 0.35 px is what both allow together (measured up to 0.2).
    const std::vector<double> A = fd.last_background_motion();
    ASSERT_EQ(A.size(), 6u);
    const cv::Matx33d truth = camera(k, w, h, dx, dy, rot).inv() * camera(k - 1, w, h, dx, dy, rot);
    for (int y = 30; y < h; y += 100)
      for (int x = 30; x < w; x += 100) {
        const cv::Vec3d q = truth * cv::Vec3d(x, y, 1);
        EXPECT_NEAR(A[0] * x + A[1] * y + A[2], q[0], 0.35) << "frame " << k << " at " << x << "," << y;
        EXPECT_NEAR(A[3] * x + A[4] * y + A[5], q[1], 0.35) << "frame " << k << " at " << x << "," << y;
      }
    std::vector<bool> found(s.targets[k].size(), false);
    for (const Detection& d : f.detections) {
      bool on = false;
      for (std::size_t t = 0; t < s.targets[k].size(); ++t)
        if (std::hypot(d.x - s.targets[k][t][0], d.y - s.targets[k][t][1]) < 5) {
          on = true;
          if (d.stage >= 3) found[t] = true;
        }
      stage1_fp += !on;
      stage3_fp += !on && d.stage >= 3;
    }
    // The temporal filter needs 3 sightings: from frame 4 on every target is declared.
    if (k >= 4) {
      for (std::size_t t = 0; t < found.size(); ++t)
        EXPECT_TRUE(found[t]) << "target " << t << " frame " << k << " at " << s.targets[k][t][0] << ","
                              << s.targets[k][t][1];
    }
  }
  EXPECT_EQ(stage3_fp, 0);
  EXPECT_LE(stage1_fp, 8 * (n - 1)) << "residual blobs off the targets";
}

TEST(DetectFlow, FrameSizeChangeIsAnError) {
  DAA_OPEN_OR_SKIP(ctx, "reference");
  FlowDetector fd(ctx);
  const HostImage a(PixelType::u8, 64, 48), b(PixelType::u8, 64, 50);
  fd.process(a);
  try {
    fd.process(b);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("frame 1"), std::string::npos) << e.what();
  }
  FlowDetectorParams p;
  p.downscale = 3;
  EXPECT_THROW(FlowDetector(ctx, p), Error);
  p.downscale = 1;
  p.flow_method = static_cast<FlowDetectorParams::Flow>(7);
  EXPECT_THROW(FlowDetector(ctx, p), Error);
  p.flow_method = FlowDetectorParams::Flow::pyramid;
  for (const double bad : {0.5, -1.0, std::nan("")}) {
    p.max_elongation = bad;
    try {
      FlowDetector fd2(ctx, p);
      ADD_FAILURE() << "max_elongation " << bad << ": no error";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("max_elongation"), std::string::npos) << e.what();
    }
  }
  p.max_elongation = 0;  // off
  EXPECT_NO_THROW(FlowDetector(ctx, p));
  for (const auto& [ratio, px] :
       std::vector<std::pair<double, double>>{{0.5, 32}, {-1, 32}, {std::nan(""), 32}, {4, -1}, {4, std::nan("")}}) {
    p.halo_ratio = ratio;
    p.halo_px = px;
    try {
      FlowDetector fd2(ctx, p);
      ADD_FAILURE() << "halo_ratio " << ratio << ", halo_px " << px << ": no error";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(px >= 0 ? "halo_ratio" : "halo_px"), std::string::npos) << e.what();
    }
  }
  p.halo_ratio = 0;  // off
  p.halo_px = 32;
  EXPECT_NO_THROW(FlowDetector(ctx, p));
}

// Both detectors report where each frame's time went: named stages, consecutive laps of one
// clock, adding up to the frame's time (daa detect prints their means).
TEST(DetectStages, StagesAddUpToTheFrameTime) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("reference", seed));
  const MovingScene sc = moving_scene(160, 120, 3, 1.0, 0.5, 0.0, 2, 0.25, seed);
  DAA_OPEN_OR_SKIP(ctx, "reference");
  auto check = [](const FrameDetections& f, std::initializer_list<const char*> must_have) {
    double sum = 0;
    for (const auto& st : f.stages) {
      EXPECT_GE(st.ms, 0.0) << st.name;
      sum += st.ms;
    }
    EXPECT_NEAR(sum, f.ms, 1e-6 * std::max(1.0, f.ms)) << "frame " << f.frame;
    for (const char* name : must_have)
      EXPECT_TRUE(std::any_of(f.stages.begin(), f.stages.end(), [&](const StageTime& st) { return st.name == name; }))
          << name << " missing in frame " << f.frame;
  };
  for (auto method : {FlowDetectorParams::Flow::pyramid, FlowDetectorParams::Flow::single}) {
    FlowDetectorParams params;
    params.flow_method = method;
    FlowDetector fd(ctx, params);
    for (int k = 0; k < 3; ++k) {
      const FrameDetections f = fd.process(sc.frames[k]);
      if (k == 0)
        check(f, {"prepare"});
      else
        check(f, {"prepare", "gradient", "flow", "background_fit", "residual", "labelling", "persistence"});
    }
  }
  CascadeDetector cd(ctx, CascadeModel{});
  for (int k = 0; k < 3; ++k)
    check(cd.process(sc.frames[k]), {"horizon", "upload", "morph", "select", "fit", "merge", "classifier", "tracker"});
}

}  // namespace
}  // namespace daa
