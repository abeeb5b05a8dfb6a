// python/src/daa_py.h - shared pieces of the nanobind extension daa._daa: how numpy arrays
// become image views, how results become numpy arrays, and the Python-side context.
#pragma once

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <array>
#include <cstddef>
#include <mutex>
#include <vector>

#include "daa/daa.h"
#include "daa/detect.h"

namespace daa::py {

namespace nb = nanobind;
using namespace nanobind::literals;

/// A 2-D numpy input seen as a ConstImageView: the caller's memory itself when its rows
/// are contiguous (any row stride), else one contiguous copy. `keep` holds the array alive.
struct InputImage {
  ConstImageView view;
  HostImage copy;  ///< used only when the memory could not be viewed
  nb::object keep;
};

/// Views `obj` (argument name `argument` for messages). TypeError for a dtype other than
/// uint8 / uint16 / float32 (never a silent conversion); daa.InvalidArgument unless 2-D.
InputImage input_image(nb::handle obj, const char* argument);
/// uint8 / uint16 / float32 (anything np.dtype() takes) as a PixelType; TypeError otherwise.
PixelType pixel_type_of(nb::handle dtype_like, const char* argument);
/// The numpy dtype of a pixel type.
nb::object numpy_dtype(PixelType type);
/// A numpy array that owns `image` (no copy).
nb::object to_numpy(HostImage&& image);

/// K2 candidates as a structured array (x, y, response[, polarity]).
nb::object candidates_array(const std::vector<Candidate>& candidates, bool with_polarity);
/// K3 fits as a structured array (x, y, descriptor (19,), sse, u0, v0, sigma indices).
nb::object fits_array(const std::vector<Fit>& fits);
/// Positions from a structured array with fields x and y, or an (n, 2) integer array.
std::vector<Point> points_of(nb::handle obj);
/// A structured array of `count` records laid out as `dtype` describes (copies them).
nb::object records_array(const void* data, std::size_t count, std::size_t itemsize, nb::handle dtype);
/// np.dtype({'names', 'formats', 'offsets', 'itemsize'}).
nb::object struct_dtype(nb::list names, nb::list formats, nb::list offsets, std::size_t itemsize);
/// daa::Error(invalid_argument) with `message`.
[[noreturn]] void invalid(const std::string& message);

/// A new, uninitialised numpy array of one image's size, and a view of its memory for a
/// download to fill (made with the GIL held, filled without it).
nb::object new_array(PixelType type, int width, int height, ImageView& view);

/// A context as Python holds it: kernels run with the GIL released, so the mutex keeps one
/// Python thread at a time on it (the C++ contract: one thread per context).
struct PyContext {
  explicit PyContext(Context c) : ctx(std::move(c)) {}
  Context ctx;
  std::mutex mutex;

  /// A device image kept for one argument slot and reused while calls repeat its type and
  /// size, so a repeated call allocates no device memory (as a C++ caller keeps its images).
  /// Call with the mutex held.
  Image& scratch(std::size_t slot, PixelType type, int width, int height) {
    Image& im = scratch_.at(slot);
    if (!im.valid() || im.type() != type || im.width() != width || im.height() != height) {
      im = Image();  // release the old one first: peak memory is one image, not two
      im = ctx.create_image(type, width, height);
    }
    return im;
  }
  /// Uploads `src` into slot's image.
  Image& upload_scratch(std::size_t slot, ConstImageView src) {
    Image& im = scratch(slot, src.type, src.width, src.height);
    ctx.upload(src, im);
    return im;
  }
  void free_scratch() { scratch_ = {}; }

 private:
  std::array<Image, 4> scratch_;
};

void bind_errors(nb::module_& m);
void bind_context(nb::module_& m);
void bind_detect(nb::module_& m);
void bind_synth_io(nb::module_& m);

}  // namespace daa::py
