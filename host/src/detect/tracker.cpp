// Stage 3 (Dey et al. 2011, section 4.3): targets predicted at constant velocity, candidates
// gated around the prediction, pairings scored by a log-likelihood of position and
// descriptor similarity, the assignment solved by the Hungarian algorithm; tracks are born
// from unpaired detections, coast through short gaps, are declared after a minimum length,
// and sites that never move (dead pixels, dust) are removed from further consideration.
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "daa/detect.h"
#include "daa/error.h"

namespace daa {

namespace {

// The longest windows: 8x (level 3); coarser levels' targets move in more than one step anyway.
constexpr std::size_t kMaxQuantum = 8;

void check_params(const TrackerParams& p) {
  auto bad = [](const std::string& name, double v, const std::string& range) {
    throw Error(ErrorCategory::invalid_argument,
                "TrackerParams::" + name + " = " + std::to_string(v) + ", allowed range " + range);
  };
  if (!(p.gate_px > 0)) bad("gate_px", p.gate_px, "> 0");
  if (!(p.position_sigma > 0)) bad("position_sigma", p.position_sigma, "> 0");
  if (!(p.miss_sigmas > 0)) bad("miss_sigmas", p.miss_sigmas, "> 0");
  if (!(p.descriptor_weight >= 0)) bad("descriptor_weight", p.descriptor_weight, ">= 0");
  if (p.min_track_length < 1) bad("min_track_length", p.min_track_length, ">= 1");
  if (p.max_missed < 0) bad("max_missed", p.max_missed, ">= 0");
  if (!(p.stationary_px >= 0)) bad("stationary_px", p.stationary_px, ">= 0");
  if (p.stationary_frames < 2) bad("stationary_frames", p.stationary_frames, ">= 2");
  if (p.moving_frames < 2) bad("moving_frames", p.moving_frames, ">= 2");
  if (!(p.dead_pixel_radius >= 0)) bad("dead_pixel_radius", p.dead_pixel_radius, ">= 0");
}

}  // namespace

Tracker::Tracker(const TrackerParams& params, std::vector<Point> dead_pixels)
    : params_(params), dead_(std::move(dead_pixels)) {
  check_params(params_);
}

void Tracker::drop_dead(std::vector<bool>& dropped, const std::vector<TrackInput>& d) const {
  const double r2 = params_.dead_pixel_radius * params_.dead_pixel_radius;
  for (std::size_t i = 0; i < d.size(); ++i) {
    for (const Point& p : dead_)
      if ((d[i].x - p.x) * (d[i].x - p.x) + (d[i].y - p.y) * (d[i].y - p.y) <= r2) dropped[i] = true;
    for (const auto& s : stationary_sites_)
      if ((d[i].x - s[0]) * (d[i].x - s[0]) + (d[i].y - s[1]) * (d[i].y - s[1]) <= s[2] * s[2]) dropped[i] = true;
  }
}

std::vector<TrackOutput> Tracker::update(const std::vector<TrackInput>& dets) { return update(dets, 0.0, 0.0); }

std::vector<TrackOutput> Tracker::update(const std::vector<TrackInput>& dets, double camera_dx, double camera_dy) {
  if (!std::isfinite(camera_dx) || !std::isfinite(camera_dy))
    throw Error(ErrorCategory::invalid_argument, "Tracker::update: camera motion (" + std::to_string(camera_dx) + ", " +
                                                     std::to_string(camera_dy) + ") must be finite");
  // Each target's last position carried into this frame by the background's motion.
  for (State& s : live_) s.x += camera_dx, s.y += camera_dy;
  std::vector<TrackOutput> out(dets.size());
  std::vector<bool> dropped(dets.size(), false);
  drop_dead(dropped, dets);

  // Pairing costs: -log likelihood of (position error, descriptor distance); +inf outside
  // the gate. Each target also has its own "missed" column costing what a pairing
  // miss_sigmas from the prediction costs, so a target takes a far detection (or another's)
  // only when that is cheaper overall than going unseen for a frame.
  const double inf = std::numeric_limits<double>::infinity();
  const int rows = static_cast<int>(live_.size()), cols = static_cast<int>(dets.size());
  const int wide = cols + rows;
  const double miss_cost = 0.5 * params_.miss_sigmas * params_.miss_sigmas;
  std::vector<double> cost(static_cast<std::size_t>(rows) * wide, inf);
  for (int t = 0; t < rows; ++t) {
    const State& s = live_[t];
    cost[static_cast<std::size_t>(t) * wide + cols + t] = miss_cost;
    const double px = s.x + s.vx * (s.missed + 1), py = s.y + s.vy * (s.missed + 1);
    // The gate widens while an established target coasts (its prediction gets less sure).
    const double coast = s.length >= 3 ? 1.0 + 0.25 * s.missed : 1.0;
    for (int j = 0; j < cols; ++j) {
      if (dropped[j] || (!dets[j].primary && s.length < 3)) continue;
      const double dx = dets[j].x - px, dy = dets[j].y - py;
      const double d2 = dx * dx + dy * dy;
      // A coarse level's position is good to its own step: the error and the gate grow with it.
      const double sigma = params_.position_sigma * std::max(s.quantum, dets[j].quantum);
      const double gate = std::max(params_.gate_px, params_.miss_sigmas * sigma) * coast;
      if (d2 > gate * gate) continue;
      double c = d2 / (2 * sigma * sigma);
      if (params_.descriptor_weight > 0 && !s.descriptor.empty() && s.descriptor.size() == dets[j].descriptor.size()) {
        double e = 0;
        for (std::size_t k = 0; k < s.descriptor.size(); ++k)
          e += (s.descriptor[k] - dets[j].descriptor[k]) * (s.descriptor[k] - dets[j].descriptor[k]);
        c += params_.descriptor_weight * 0.5 * e / static_cast<double>(s.descriptor.size());
      }
      if (!dets[j].primary) c += 1.0;  // prefer a detection stage 2 kept
      cost[static_cast<std::size_t>(t) * wide + j] = c;
    }
  }
  std::vector<int> match = solve_assignment(cost, rows, wide);
  for (int& m : match)
    if (m >= cols) m = -1;  // the "missed" column

  std::vector<bool> used(dets.size(), false);
  std::vector<State> next;
  next.reserve(live_.size() + dets.size());
  for (int t = 0; t < rows; ++t) {
    State s = live_[t];
    const int j = match[t];
    // A detection stage 2 rejected continues a target like a gap does: for at most max_missed
    // sightings in a row. Clutter that a track reached once cannot carry it on for ever.
    if (j >= 0 && !dets[j].primary && s.weak + 1 > params_.max_missed) {
      used[j] = true;
      continue;  // gone, like a target unseen for longer than max_missed
    }
    if (j >= 0) {
      used[j] = true;
      const TrackInput& d = dets[j];
      s.weak = d.primary ? 0 : s.weak + 1;
      const double steps = s.missed + 1.0;
      const double mvx = (d.x - s.x) / steps, mvy = (d.y - s.y) / steps;
      // Alpha-beta style smoothing of the velocity: integer K2 positions are noisy.
      s.vx = s.length == 1 ? mvx : 0.5 * s.vx + 0.5 * mvx;
      s.vy = s.length == 1 ? mvy : 0.5 * s.vy + 0.5 * mvy;
      s.x = d.x;
      s.y = d.y;
      s.missed = 0;
      ++s.length;
      s.llr += d.llr;
      if (s.descriptor.size() == d.descriptor.size())
        for (std::size_t k = 0; k < d.descriptor.size(); ++k)
          s.descriptor[k] = 0.8 * s.descriptor[k] + 0.2 * d.descriptor[k];
      s.trail.push_back({d.x, d.y});
      s.quantum = d.quantum;
      // Motion over the recent past, not since birth: a target's track that latches onto a
      // dead pixel it passes must stop counting as moving. Both windows are in sightings of
      // the frame's grid; a coarse level's positions move in steps of its quantum, so its
      // windows are that many times longer (a 0.5 px/frame target on level 2 steps every 8).
      const auto q = std::min(kMaxQuantum, static_cast<std::size_t>(std::max(1.0, std::round(d.quantum))));
      const std::size_t window = static_cast<std::size_t>(params_.stationary_frames) * q;
      double recent = 0;
      for (std::size_t i = s.trail.size() > window ? s.trail.size() - window : 0; i < s.trail.size(); ++i)
        recent = std::max(recent, std::hypot(d.x - s.trail[i][0], d.y - s.trail[i][1]));
      // "Moving": the track left the stationary_px neighbourhood of its latest position within
      // its last few sightings: as many as its own speed (net displacement over the kept trail)
      // needs to cover its position step four times (integer positions
      // jitter by one step), at least 5 and at most moving_frames, times the
      // quantum. A 0.1 px/frame aircraft far off needs ~20; a track that latched onto a dead
      // pixel it crossed at 1 px/frame stops counting as moving after 5.
      const double net = std::hypot(d.x - s.trail.front()[0], d.y - s.trail.front()[1]);
      const double speed = net / static_cast<double>(std::max<std::size_t>(1, s.trail.size() - 1));
      const double need = 4 * std::max(params_.stationary_px, static_cast<double>(q)) / std::max(speed, 1e-9);
      const std::size_t moving_window =
          static_cast<std::size_t>(std::clamp(need, static_cast<double>(std::min(5, params_.moving_frames) * q),
                                              static_cast<double>(params_.moving_frames * q)));
      double recent5 = 0;
      for (std::size_t i = s.trail.size() > moving_window ? s.trail.size() - moving_window : 0; i < s.trail.size(); ++i)
        recent5 = std::max(recent5, std::hypot(d.x - s.trail[i][0], d.y - s.trail[i][1]));
      s.max_excursion =
          s.trail.size() >= moving_window ? recent5 : std::max(s.max_excursion, std::hypot(d.x - s.x0, d.y - s.y0));
      if (!s.stationary && s.trail.size() >= window && recent <= params_.stationary_px) {
        s.stationary = true;
        stationary_sites_.push_back({d.x, d.y, std::max(2.0, 2 * params_.stationary_px)});
      }
      TrackOutput& o = out[j];
      o.track_id = s.id;
      o.track_length = s.length;
      o.declared = !s.stationary && s.length >= params_.min_track_length && s.max_excursion > params_.stationary_px;
      o.track_llr = s.llr;
      o.moving = s.max_excursion > params_.stationary_px;
    } else {
      ++s.missed;
      // Gone: an established target after max_missed frames, a tentative one at once.
      if (s.missed > (s.length >= 3 ? params_.max_missed : 0)) continue;
    }
    if (s.stationary) continue;  // removed from further consideration (its site is remembered)
    const std::size_t keep = std::max<std::size_t>(64, 2 * params_.stationary_frames * kMaxQuantum);
    if (s.trail.size() > keep) s.trail.erase(s.trail.begin(), s.trail.begin() + (s.trail.size() - keep / 2));
    next.push_back(std::move(s));
  }
  for (int j = 0; j < cols; ++j) {
    if (used[j] || dropped[j] || !dets[j].primary) continue;
    State s;
    s.id = next_id_++;
    s.x = s.x0 = dets[j].x;
    s.y = s.y0 = dets[j].y;
    s.length = 1;
    s.llr = dets[j].llr;
    s.descriptor = dets[j].descriptor;
    s.trail.push_back({s.x, s.y});
    out[j].track_id = s.id;
    out[j].track_length = 1;
    out[j].declared = false;  // a new track has not moved yet
    out[j].track_llr = s.llr;
    next.push_back(std::move(s));
  }
  live_ = std::move(next);
  return out;
}

std::vector<Tracker::Track> Tracker::tracks() const {
  std::vector<Track> r;
  for (const State& s : live_)
    r.push_back({s.id, s.trail,
                 !s.stationary && s.length >= params_.min_track_length && s.max_excursion > params_.stationary_px,
                 s.stationary});
  return r;
}

}  // namespace daa
