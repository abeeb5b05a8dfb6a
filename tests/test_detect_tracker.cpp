// Stage 3 tracker on scripted detections: gaps, crossings, clutter, dead pixels, dust.
#include <array>
#include <cmath>

#include "daa/detect.h"
#include "tests/harness.h"

namespace daa {
namespace {

struct Scripted {
  double x0, y0, vx, vy;
  double at_x(int k) const { return x0 + vx * k; }
  double at_y(int k) const { return y0 + vy * k; }
};

TEST(DetectTracker, KeepsIdentitiesThroughGapsAndCrossings) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("host", seed));
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> jitter(0.0, 0.4);
  std::uniform_real_distribution<double> anywhere(0.0, 600.0), unit(0.0, 1.0);
  // Two targets cross at frame 10 (same point), a third flies apart; all have gaps.
  const std::vector<Scripted> targets = {{100, 100, 3, 2}, {160, 100, -3, 2}, {400, 300, -1.5, -1}};
  TrackerParams p;
  p.descriptor_weight = 0;  // position only: the crossing must be solved by motion
  Tracker tracker(p);
  std::vector<int> id_of(targets.size(), -1);
  int declared_frames = 0, declared_clutter = 0, switches = 0;
  for (int k = 0; k < 40; ++k) {
    std::vector<TrackInput> in;
    std::vector<int> who;
    for (std::size_t t = 0; t < targets.size(); ++t) {
      // Gaps: target t is missed in frames where (k + 3t) % 7 == 0, and target 0 from 24 to 26.
      if ((k + 3 * static_cast<int>(t)) % 7 == 0 || (t == 0 && k >= 24 && k <= 26)) continue;
      in.push_back({targets[t].at_x(k) + jitter(rng), targets[t].at_y(k) + jitter(rng), {}, 1.0});
      who.push_back(static_cast<int>(t));
    }
    for (int c = 0; c < 3;) {  // intermittent clutter, never in the same place twice, off the targets' gates
      const double x = anywhere(rng), y = anywhere(rng);
      bool near = false;
      for (const auto& t : targets) near = near || std::hypot(x - t.at_x(k), y - t.at_y(k)) < 60;
      if (near) continue;
      in.push_back({x, y, {}, 0.0});
      who.push_back(-1);
      ++c;
    }
    const auto out = tracker.update(in);
    ASSERT_EQ(out.size(), in.size());
    for (std::size_t i = 0; i < in.size(); ++i) {
      if (who[i] < 0) {
        declared_clutter += out[i].declared;
        continue;
      }
      ASSERT_GE(out[i].track_id, 0);
      int& id = id_of[who[i]];
      // A tentative track (< 3 frames) dies at its first gap: identities count from frame 3.
      // At frame 10 targets 0 and 1 are at one point: which is which is undecidable there,
      // so that frame is skipped; identities must be the same before and after it.
      if (k == 10) continue;
      if (k >= 3 && id >= 0 && id != out[i].track_id) ++switches;
      id = out[i].track_id;
      if (k >= 15) declared_frames += out[i].declared;
    }
  }
  EXPECT_EQ(switches, 0) << "identity switches";
  EXPECT_NE(id_of[0], id_of[1]);
  EXPECT_EQ(declared_clutter, 0);
  // Every target observation after frame 15 belongs to a declared track (tracks are long
  // enough by then: 10 hits within the first 15 frames even with the gaps).
  int observed = 0;
  for (int k = 15; k < 40; ++k)
    for (int t = 0; t < 3; ++t) observed += !((k + 3 * t) % 7 == 0 || (t == 0 && k >= 24 && k <= 26));
  EXPECT_EQ(declared_frames, observed);
}

TEST(DetectTracker, DeclaresOnlyAfterMinimumLength) {
  TrackerParams p;
  p.min_track_length = 10;
  Tracker tracker(p);
  for (int k = 0; k < 12; ++k) {
    const auto out = tracker.update({{50.0 + 2 * k, 60.0 + k, {}, 1.0}});
    EXPECT_EQ(out[0].track_length, k + 1);
    EXPECT_EQ(out[0].declared, k + 1 >= 10) << "frame " << k;
  }
}

TEST(DetectTracker, RemovesDeadPixelsAndStationaryDust) {
  TrackerParams p;
  p.stationary_frames = 20;
  Tracker tracker(p, {Point{10, 10}});
  int dust_declared = 0, dead_kept = 0, mover_declared = 0;
  for (int k = 0; k < 60; ++k) {
    const auto out = tracker.update({{10.0, 11.0, {}, 1.0},              // at a listed dead pixel
                                     {200.0, 200.0 + (k % 2), {}, 1.0},  // dust: never moves
                                     {300.0 + k, 100.0, {}, 1.0}});      // a real target
    dead_kept += out[0].track_id >= 0;
    dust_declared += out[1].declared;
    if (k >= 20) mover_declared += out[2].declared;
    if (k >= 25) {
      EXPECT_EQ(out[1].track_id, -1) << "dust still tracked at frame " << k;
    }
  }
  EXPECT_EQ(dead_kept, 0);
  EXPECT_EQ(dust_declared, 0);
  EXPECT_EQ(mover_declared, 40);
}

TEST(DetectTracker, MovingWindowFollowsTheTracksOwnSpeed) {
  // Integer positions, as K2 gives them: a far aircraft at 0.15 px/frame steps once in six or
  // seven sightings, and must still be declared (a fixed 5-sighting window never sees it move
  // more than 1 px; at 0.1 px/frame the stationary test takes it for dust); a 1 px/frame target whose track latches
  // onto a fixed point (a dead pixel it crosses) must stop being declared within 5 sightings, long before the
  // stationary test (20) removes the site.
  Tracker tracker;
  int slow_declared = 0, latched_declared_late = 0;
  for (int k = 0; k < 60; ++k) {
    const double slow_x = std::round(100.0 + 0.15 * k);
    const double fast_x = k < 30 ? 300.0 + k : 329.0;  // stops at frame 30
    const auto out = tracker.update({{slow_x, 50.0, {}, 1.0}, {fast_x, 200.0, {}, 1.0}});
    if (k >= 30) slow_declared += out[0].declared;
    if (k >= 35) latched_declared_late += out[1].declared;
  }
  EXPECT_EQ(slow_declared, 30);
  EXPECT_EQ(latched_declared_late, 0);
}

TEST(DetectTracker, StageTwoRejectsCarryATrackOnlyAsLongAsAGap) {
  // Established on stage-2 detections, then only rejected ones (clutter beside the target, or
  // the target below threshold): they continue the track for max_missed sightings in a row,
  // then the track ends, as if the target had gone unseen that long.
  TrackerParams p;
  p.max_missed = 5;
  Tracker tracker(p);
  int id = -1;
  for (int k = 0; k < 25; ++k) {
    TrackInput in{100.0 + 2 * k, 80.0, {}, 1.0};
    in.primary = k < 15;
    const auto out = tracker.update({in});
    if (k == 14) {
      EXPECT_TRUE(out[0].declared);
      id = out[0].track_id;
    }
    if (k >= 15 && k < 20) {
      EXPECT_EQ(out[0].track_id, id) << "frame " << k;
    }
    if (k >= 20) {
      EXPECT_EQ(out[0].track_id, -1) << "frame " << k;
      EXPECT_FALSE(out[0].declared) << "frame " << k;
    }
  }
}

TEST(DetectTracker, DescriptorSimilaritySeparatesNeighbours) {
  // Two targets side by side on parallel paths 4 px apart; their predicted positions are
  // equally close to both detections after a jump, only the descriptors tell them apart.
  TrackerParams p;
  p.position_sigma = 10.0;
  p.descriptor_weight = 4.0;
  Tracker tracker(p);
  const std::vector<double> da(19, 1.0), db(19, -1.0);
  std::vector<TrackOutput> out;
  for (int k = 0; k < 15; ++k) {
    // Order swaps every frame so index order carries no information.
    if (k % 2)
      out = tracker.update({{100.0 + k, 100.0, da, 1.0}, {100.0 + k, 104.0, db, 1.0}});
    else
      out = tracker.update({{100.0 + k, 104.0, db, 1.0}, {100.0 + k, 100.0, da, 1.0}});
  }
  const int a_id = out[1].track_id, b_id = out[0].track_id;  // k = 14: even order
  // Now both jump to the midline: only descriptors decide.
  out = tracker.update({{115.0, 102.0, db, 1.0}, {115.0, 102.5, da, 1.0}});
  EXPECT_EQ(out[0].track_id, b_id);
  EXPECT_EQ(out[1].track_id, a_id);
}

// A camera that shakes: every detection moves by the frame's shake, up to 12 px, on top of
// the targets' own 1-2 px/frame. Given the shake, one track per target all the way and every
// target declared; without it (the control) the same input breaks tracks, so the camera's
// motion is what holds them.
TEST(DetectTracker, CameraMotionHoldsTracksThroughAShake) {
  const std::uint64_t seed = test::fresh_seed();
  SCOPED_TRACE(test::trace("host", seed));
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> jitter(0.0, 0.4);
  std::uniform_real_distribution<double> shake(-12.0, 12.0), speed(-2.0, 2.0);
  std::vector<Scripted> targets;
  for (int t = 0; t < 3; ++t) targets.push_back({100.0 + 150 * t, 200.0 + 40 * t, speed(rng), speed(rng)});
  std::vector<std::array<double, 2>> camera(40);  // the scene's offset in the image per frame
  for (std::size_t k = 1; k < camera.size(); ++k) camera[k] = {shake(rng), shake(rng)};
  auto run = [&](bool with_camera, int& switches, int& declared) {
    Tracker tracker;
    std::vector<int> id_of(targets.size(), -1);
    switches = declared = 0;
    for (std::size_t k = 0; k < camera.size(); ++k) {
      std::vector<TrackInput> in;
      for (const auto& t : targets)
        in.push_back({t.at_x(static_cast<int>(k)) + camera[k][0] + jitter(rng),
                      t.at_y(static_cast<int>(k)) + camera[k][1] + jitter(rng),
                      {},
                      1.0});
      const double dx = k ? camera[k][0] - camera[k - 1][0] : 0.0, dy = k ? camera[k][1] - camera[k - 1][1] : 0.0;
      const auto out = with_camera ? tracker.update(in, dx, dy) : tracker.update(in);
      for (std::size_t t = 0; t < targets.size(); ++t) {
        if (id_of[t] >= 0 && id_of[t] != out[t].track_id) ++switches;
        id_of[t] = out[t].track_id;
        declared += k + 1 == camera.size() && out[t].declared;
      }
    }
  };
  int switches = 0, declared = 0;
  run(true, switches, declared);
  EXPECT_EQ(switches, 0) << "identity switches with the camera's motion";
  EXPECT_EQ(declared, 3);
  run(false, switches, declared);
  EXPECT_GT(switches, 0) << "the control: without the camera's motion the shake should break tracks";
}

TEST(DetectTracker, CameraMotionMustBeFinite) {
  Tracker tracker;
  EXPECT_THROW(tracker.update({{1.0, 1.0, {}, 1.0}}, NAN, 0.0), Error);
  EXPECT_THROW(tracker.update({{1.0, 1.0, {}, 1.0}}, 0.0, INFINITY), Error);
}

TEST(DetectTracker, RejectsBadParameters) {
  TrackerParams p;
  p.gate_px = 0;
  EXPECT_THROW(Tracker{p}, Error);
  p = {};
  p.min_track_length = 0;
  EXPECT_THROW(Tracker{p}, Error);
}

}  // namespace
}  // namespace daa
