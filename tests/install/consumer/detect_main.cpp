// Synthesises a short scene (libdaa_synth) and solves a small assignment (libdaa_detect):
// both libraries, each linked by its own target or pkg-config file.
#include <daa/detect.h>
#include <daa/synth.h>

#include <cstdio>

int main() {
  daa::SynthConfig config;
  config.width = 96;
  config.height = 64;
  config.frames = 2;
  config.seed = 5;
  const daa::SynthScene scene = daa::synthesize(config);
  if (scene.frames.size() != 2) {
    std::printf("synthesize gave %zu frames\n", scene.frames.size());
    return 1;
  }
  // Two rows, two columns: the cheap diagonal is the assignment.
  const auto pick = daa::solve_assignment({1.0, 9.0, 9.0, 1.0}, 2, 2);
  if (pick.size() != 2 || pick[0] != 0 || pick[1] != 1) {
    std::printf("unexpected assignment\n");
    return 1;
  }
  std::printf("daa %s: %zu synthetic frames, assignment ok\n", daa::version(), scene.frames.size());
  return 0;
}
