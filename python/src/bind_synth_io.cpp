// python/src/bind_synth_io.cpp - synthetic scenes (daa.synthesize, daa.Scene) and files
// (images, Middlebury .flo).
#include <cstdint>
#include <cstring>
#include <string>

#include "daa_py.h"

namespace daa::py {
namespace {

std::string path_of(nb::handle p) { return nb::cast<std::string>(nb::module_::import_("os").attr("fspath")(p)); }

HostImage host_copy(const InputImage& in) {
  HostImage h(in.view.type, in.view.width, in.view.height);
  copy_image(in.view, h.view());
  return h;
}

/// A generated scene; its frames become one (frames, height, width) array, made once.
struct PyScene {
  SynthScene scene;
  nb::object frames;
};

nb::object frames_array(SynthScene& s) {
  const std::size_t n = s.frames.size(), h = s.config.height, w = s.config.width;
  const std::size_t bytes = pixel_size(s.config.type) * h * w;
  auto* buf = new std::vector<unsigned char>(n * bytes);
  nb::capsule owner(buf, [](void* p) noexcept { delete static_cast<std::vector<unsigned char>*>(p); });
  for (std::size_t k = 0; k < n; ++k) std::memcpy(buf->data() + k * bytes, s.frames[k].data(), bytes);
  s.frames.clear();  // the array holds them now
  switch (s.config.type) {
    case PixelType::u8:
      return nb::ndarray<nb::numpy, std::uint8_t, nb::ndim<3>>(buf->data(), {n, h, w}, owner).cast();
    case PixelType::u16:
      return nb::ndarray<nb::numpy, std::uint16_t, nb::ndim<3>>(buf->data(), {n, h, w}, owner).cast();
    case PixelType::f32:
      break;
  }
  return nb::ndarray<nb::numpy, float, nb::ndim<3>>(buf->data(), {n, h, w}, owner).cast();
}

struct TruthRecord {
  double x, y, sbr, background;
  std::int32_t frame, id;
  std::uint8_t polarity;  ///< 0 bright, 1 dark
  std::uint8_t shape;     ///< 0 blob, 1 wing
  bool visible, in_frame, above_horizon;
};

nb::object truth_array(const std::vector<SynthTruth>& truth) {
  nb::list names, formats, offsets;
  auto field = [&](const char* n, const char* f, std::size_t o) {
    names.append(n), formats.append(f), offsets.append(o);
  };
  field("frame", "<i4", offsetof(TruthRecord, frame));
  field("id", "<i4", offsetof(TruthRecord, id));
  field("x", "<f8", offsetof(TruthRecord, x));
  field("y", "<f8", offsetof(TruthRecord, y));
  field("sbr", "<f8", offsetof(TruthRecord, sbr));
  field("polarity", "u1", offsetof(TruthRecord, polarity));
  field("shape", "u1", offsetof(TruthRecord, shape));
  field("visible", "?", offsetof(TruthRecord, visible));
  field("in_frame", "?", offsetof(TruthRecord, in_frame));
  field("above_horizon", "?", offsetof(TruthRecord, above_horizon));
  field("background", "<f8", offsetof(TruthRecord, background));
  const nb::object dtype = struct_dtype(names, formats, offsets, sizeof(TruthRecord));
  std::vector<TruthRecord> r(truth.size());
  for (std::size_t i = 0; i < r.size(); ++i) {
    const SynthTruth& t = truth[i];
    r[i] = {t.x,
            t.y,
            t.sbr,
            t.background,
            t.frame,
            t.id,
            static_cast<std::uint8_t>(t.polarity == Polarity::dark),
            static_cast<std::uint8_t>(t.shape == SynthTarget::Shape::wing),
            t.visible,
            t.in_frame,
            t.above_horizon};
  }
  return records_array(r.data(), r.size(), sizeof(TruthRecord), dtype);
}

}  // namespace

void bind_synth_io(nb::module_& m) {
  nb::class_<PyScene>(m, "Scene", "A synthetic sequence made by daa.synthesize().")
      .def_ro("frames", &PyScene::frames, "The frames, one array (frames, height, width) of the scene's dtype.")
      .def_prop_ro(
          "truth", [](PyScene& s) { return truth_array(s.scene.truth); },
          "Ground truth, one record per target per frame: frame, id, x, y, sbr, polarity (0 bright, 1 dark), "
          "shape (0 blob, 1 wing), visible, in_frame, above_horizon, background.")
      .def_prop_ro(
          "dead_pixels",
          [](PyScene& s) {
            nb::list l;
            for (const Point& p : s.scene.dead_pixels) l.append(nb::make_tuple(p.x, p.y));
            return l;
          },
          "Stuck pixels, a list of (x, y).")
      .def(
          "write_truth", [](PyScene& s, nb::handle path) { write_truth_json(path_of(path), s.scene); }, "path"_a,
          "Writes the ground truth JSON `daa synth` writes (what daa.evaluate reads).")
      .def(
          "sky_mask", [](PyScene& s, int frame) { return to_numpy(s.scene.sky_mask(frame)); }, "frame"_a = 0,
          "uint8 mask of frame k: 255 on sky, 0 on ground.")
      .def(
          "horizon_row", [](PyScene& s, double x, int frame) { return s.scene.horizon_row(x, frame); }, "x"_a,
          "frame"_a = 0, "The horizon row at column x of frame k.")
      .def(
          "background_flow",
          [](PyScene& s, double x, double y) {
            double u = 0, v = 0;
            s.scene.background_flow(x, y, u, v);
            return nb::make_tuple(u, v);
          },
          "x"_a, "y"_a, "True background flow (u, v) from any frame to the next at (x, y), pixels.")
      .def("__len__", [](PyScene& s) { return s.scene.config.frames; });

  const SynthConfig d;
  m.def(
      "synthesize",
      [](int width, int height, nb::handle dtype, std::uint64_t seed, int frames, int targets, double horizon,
         double horizon_tilt, double clouds, double noise, int dead_pixels, double camera_dx, double camera_dy,
         double camera_rotation) {
        SynthConfig c;
        c.width = width, c.height = height, c.type = pixel_type_of(dtype, "dtype"), c.seed = seed;
        c.frames = frames, c.targets = targets, c.horizon = horizon, c.horizon_tilt = horizon_tilt;
        c.clouds = clouds, c.noise = noise, c.dead_pixels = dead_pixels;
        c.camera_dx = camera_dx, c.camera_dy = camera_dy, c.camera_rotation = camera_rotation;
        auto s = std::make_unique<PyScene>();
        {
          nb::gil_scoped_release unlocked;
          s->scene = synthesize(c);
        }
        s->frames = frames_array(s->scene);
        return s.release();
      },
      "width"_a = d.width, "height"_a = d.height, "dtype"_a = "uint8", "seed"_a = d.seed, "frames"_a = d.frames,
      "targets"_a = d.targets, "horizon"_a = d.horizon, "horizon_tilt"_a = d.horizon_tilt, "clouds"_a = d.clouds,
      "noise"_a = d.noise, "dead_pixels"_a = d.dead_pixels, "camera_dx"_a = d.camera_dx, "camera_dy"_a = d.camera_dy,
      "camera_rotation"_a = d.camera_rotation, nb::rv_policy::take_ownership,
      "A deterministic synthetic sky sequence with small aircraft and ground truth (daa/synth.h; "
      "same as `daa synth`).");

  m.def(
      "read_flo",
      [](nb::handle path) {
        FlowField f = read_flo(path_of(path));
        return nb::make_tuple(to_numpy(std::move(f.u)), to_numpy(std::move(f.v)));
      },
      "path"_a, "Reads a Middlebury .flo file: (u, v), float32 arrays.");
  m.def(
      "write_flo",
      [](nb::handle path, nb::handle u, nb::handle v) {
        const InputImage iu = input_image(u, "u"), iv = input_image(v, "v");
        if (iu.view.type != PixelType::f32 || iv.view.type != PixelType::f32)
          throw nb::type_error("u and v must be float32 arrays");
        write_flo(path_of(path), FlowField{host_copy(iu), host_copy(iv)});
      },
      "path"_a, "u"_a, "v"_a, "Writes u, v (float32, same shape) as a Middlebury .flo file.");
  m.def(
      "read_image", [](nb::handle path) { return to_numpy(read_image(path_of(path))); }, "path"_a,
      "Reads PNG/TIFF/PGM/JPEG as a 2-D array (uint8, uint16 or float32; colour to grey, BT.601).");
  m.def(
      "read_image_info",
      [](nb::handle path) {
        const ImageInfo i = read_image_info(path_of(path));
        nb::dict d;
        d["format"] = i.format;
        d["width"] = i.width;
        d["height"] = i.height;
        d["channels"] = i.channels;
        d["bytes_per_sample"] = i.bytes_per_sample;
        return d;
      },
      "path"_a,
      "The file's header, pixels not decoded: {format, width, height, channels, bytes_per_sample} "
      "(channels: the most the decoder yields before the grey conversion).");
  m.def(
      "write_image",
      [](nb::handle path, nb::handle img) {
        const InputImage in = input_image(img, "img");
        write_image(path_of(path), in.view);
      },
      "path"_a, "img"_a, "Writes uint8/uint16 as PNG (or what the extension says), float32 as TIFF.");
}

}  // namespace daa::py
