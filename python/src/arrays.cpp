// python/src/arrays.cpp - numpy arrays in and out: inputs viewed in place where a
// ConstImageView can describe them (contiguous rows, any row stride), else copied once;
// never a dtype conversion. Outputs own the C++ image they came from.
#include <algorithm>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>

#include "daa_py.h"

namespace daa::py {
namespace {

/// str(obj), as Python prints it.
std::string str_of(nb::handle obj) {
  PyObject* s = PyObject_Str(obj.ptr());
  if (!s) throw nb::python_error();
  return nb::cast<std::string>(nb::steal<nb::str>(s));
}

std::string type_name_of(nb::handle obj) {
  if (nb::hasattr(obj, "dtype")) return str_of(obj.attr("dtype"));
  return str_of(nb::handle(reinterpret_cast<PyObject*>(Py_TYPE(obj.ptr()))).attr("__name__"));
}

[[noreturn]] void wrong_dtype(const char* argument, const std::string& got) {
  throw nb::type_error((std::string(argument) + " has dtype " + got +
                        "; allowed: uint8, uint16, float32 (convert explicitly, e.g. a.astype(np.float32))")
                           .c_str());
}

}  // namespace

PixelType pixel_type_of(nb::handle dtype_like, const char* argument) {
  const nb::object dtype = nb::module_::import_("numpy").attr("dtype")(dtype_like);
  const std::string name = nb::cast<std::string>(dtype.attr("name"));
  if (name == "uint8") return PixelType::u8;
  if (name == "uint16") return PixelType::u16;
  if (name == "float32") return PixelType::f32;
  wrong_dtype(argument, name);
}

nb::object numpy_dtype(PixelType type) {
  return nb::module_::import_("numpy").attr("dtype")(type == PixelType::u8    ? "uint8"
                                                     : type == PixelType::u16 ? "uint16"
                                                                              : "float32");
}

InputImage input_image(nb::handle obj, const char* argument) {
  using Array = nb::ndarray<nb::ro, nb::device::cpu>;
  Array a;
  if (!nb::try_cast(obj, a, false))
    throw nb::type_error(
        (std::string(argument) + " must be a 2-D numpy array of uint8, uint16 or float32, got " + type_name_of(obj))
            .c_str());
  PixelType type;
  if (a.dtype() == nb::dtype<std::uint8_t>())
    type = PixelType::u8;
  else if (a.dtype() == nb::dtype<std::uint16_t>())
    type = PixelType::u16;
  else if (a.dtype() == nb::dtype<float>())
    type = PixelType::f32;
  else
    wrong_dtype(argument, type_name_of(obj));
  if (a.ndim() != 2) {
    std::string shape = "(";
    for (std::size_t i = 0; i < a.ndim(); ++i) shape += (i ? ", " : "") + std::to_string(a.shape(i));
    invalid(std::string(argument) + " has shape " + shape + (a.ndim() == 1 ? ",)" : ")") +
            "; a 2-D array (height, width) is required");
  }
  const std::size_t h = a.shape(0), w = a.shape(1);
  constexpr std::size_t kMax = std::numeric_limits<int>::max();
  if (h > kMax || w > kMax)
    invalid(std::string(argument) + " is too large: " + std::to_string(h) + " x " + std::to_string(w));
  InputImage in;
  in.keep = nb::borrow(obj);
  const std::size_t size = pixel_size(type);
  const bool aligned = reinterpret_cast<std::uintptr_t>(a.data()) % size == 0;
  // ConstImageView: unit column stride, non-negative row stride of at least a row.
  if (aligned && (w <= 1 || a.stride(1) == 1) && a.stride(0) >= static_cast<std::int64_t>(w)) {
    in.view =
        ConstImageView(a.data(), type, static_cast<int>(w), static_cast<int>(h), static_cast<std::size_t>(a.stride(0)));
    return in;
  }
  if (h == 0 || w == 0) {  // nothing to copy; the library names the bad size
    in.view = ConstImageView(a.data(), type, static_cast<int>(w), static_cast<int>(h), w ? w : 1);
    return in;
  }
  in.copy = HostImage(type, static_cast<int>(w), static_cast<int>(h));
  const auto* src = static_cast<const unsigned char*>(a.data());
  auto* dst = static_cast<unsigned char*>(in.copy.data());
  for (std::size_t y = 0; y < h; ++y)
    for (std::size_t x = 0; x < w; ++x)
      std::memcpy(dst + (y * w + x) * size,
                  src + (static_cast<std::int64_t>(y) * a.stride(0) + static_cast<std::int64_t>(x) * a.stride(1)) *
                            static_cast<std::int64_t>(size),
                  size);
  in.view = in.copy.view();
  return in;
}

nb::object to_numpy(HostImage&& image) {
  auto* owned = new HostImage(std::move(image));
  nb::capsule owner(owned, [](void* p) noexcept { delete static_cast<HostImage*>(p); });
  const std::size_t h = owned->height(), w = owned->width();
  switch (owned->type()) {
    case PixelType::u8:
      return nb::ndarray<nb::numpy, std::uint8_t, nb::ndim<2>>(owned->data(), {h, w}, owner).cast();
    case PixelType::u16:
      return nb::ndarray<nb::numpy, std::uint16_t, nb::ndim<2>>(owned->data(), {h, w}, owner).cast();
    case PixelType::f32:
      break;
  }
  return nb::ndarray<nb::numpy, float, nb::ndim<2>>(owned->data(), {h, w}, owner).cast();
}

nb::object new_array(PixelType type, int width, int height, ImageView& view) {
  const std::size_t h = height > 0 ? height : 0, w = width > 0 ? width : 0;
  auto* buf = new unsigned char[std::max<std::size_t>(1, pixel_size(type) * w * h)];  // the download fills it
  nb::capsule owner(buf, [](void* p) noexcept { delete[] static_cast<unsigned char*>(p); });
  view = ImageView(buf, type, width, height, std::max<std::size_t>(1, w));
  switch (type) {
    case PixelType::u8:
      return nb::ndarray<nb::numpy, std::uint8_t, nb::ndim<2>>(buf, {h, w}, owner).cast();
    case PixelType::u16:
      return nb::ndarray<nb::numpy, std::uint16_t, nb::ndim<2>>(buf, {h, w}, owner).cast();
    case PixelType::f32:
      break;
  }
  return nb::ndarray<nb::numpy, float, nb::ndim<2>>(buf, {h, w}, owner).cast();
}

nb::object struct_dtype(nb::list names, nb::list formats, nb::list offsets, std::size_t itemsize) {
  nb::dict spec;
  spec["names"] = names;
  spec["formats"] = formats;
  spec["offsets"] = offsets;
  spec["itemsize"] = itemsize;
  return nb::module_::import_("numpy").attr("dtype")(spec);
}

nb::object records_array(const void* data, std::size_t count, std::size_t itemsize, nb::handle dtype) {
  const nb::module_ np = nb::module_::import_("numpy");
  const nb::bytes bytes(data, count * itemsize);
  return np.attr("frombuffer")(bytes, "dtype"_a = dtype).attr("copy")();
}

namespace {

// Record layouts: the numpy dtypes below take their offsets from these structs.
struct CandidateRecord {
  std::int32_t x, y;
  double response;
};
struct CandidatePolarityRecord {
  std::int32_t x, y;
  double response;
  std::uint8_t polarity;  ///< 0 bright, 1 dark
};
struct FitRecord {
  std::int32_t x, y;
  double descriptor[kDescriptorSize];
  double sse;
  std::int32_t u0, v0, sigma_x_index, sigma_y_index;
};

nb::object candidate_dtype(bool with_polarity) {
  nb::list names, formats, offsets;
  auto field = [&](const char* n, const char* f, std::size_t o) {
    names.append(n), formats.append(f), offsets.append(o);
  };
  if (with_polarity) {
    field("x", "<i4", offsetof(CandidatePolarityRecord, x));
    field("y", "<i4", offsetof(CandidatePolarityRecord, y));
    field("response", "<f8", offsetof(CandidatePolarityRecord, response));
    field("polarity", "u1", offsetof(CandidatePolarityRecord, polarity));
    return struct_dtype(names, formats, offsets, sizeof(CandidatePolarityRecord));
  }
  field("x", "<i4", offsetof(CandidateRecord, x));
  field("y", "<i4", offsetof(CandidateRecord, y));
  field("response", "<f8", offsetof(CandidateRecord, response));
  return struct_dtype(names, formats, offsets, sizeof(CandidateRecord));
}

}  // namespace

nb::object candidates_array(const std::vector<Candidate>& candidates, bool with_polarity) {
  const nb::object dtype = candidate_dtype(with_polarity);
  if (with_polarity) {
    std::vector<CandidatePolarityRecord> r(candidates.size());
    for (std::size_t i = 0; i < r.size(); ++i) {
      const Candidate& c = candidates[i];
      r[i] = {c.x, c.y, c.response, static_cast<std::uint8_t>(c.polarity == Polarity::dark)};
    }
    return records_array(r.data(), r.size(), sizeof(CandidatePolarityRecord), dtype);
  }
  std::vector<CandidateRecord> r(candidates.size());
  for (std::size_t i = 0; i < r.size(); ++i) r[i] = {candidates[i].x, candidates[i].y, candidates[i].response};
  return records_array(r.data(), r.size(), sizeof(CandidateRecord), dtype);
}

nb::object fits_array(const std::vector<Fit>& fits) {
  nb::list names, formats, offsets;
  auto field = [&](const char* n, nb::object f, std::size_t o) {
    names.append(n), formats.append(f), offsets.append(o);
  };
  field("x", nb::str("<i4"), offsetof(FitRecord, x));
  field("y", nb::str("<i4"), offsetof(FitRecord, y));
  field("descriptor", nb::make_tuple("<f8", nb::make_tuple(kDescriptorSize)), offsetof(FitRecord, descriptor));
  field("sse", nb::str("<f8"), offsetof(FitRecord, sse));
  field("u0", nb::str("<i4"), offsetof(FitRecord, u0));
  field("v0", nb::str("<i4"), offsetof(FitRecord, v0));
  field("sigma_x_index", nb::str("<i4"), offsetof(FitRecord, sigma_x_index));
  field("sigma_y_index", nb::str("<i4"), offsetof(FitRecord, sigma_y_index));
  const nb::object dtype = struct_dtype(names, formats, offsets, sizeof(FitRecord));
  std::vector<FitRecord> r(fits.size());
  for (std::size_t i = 0; i < r.size(); ++i) {
    const Fit& f = fits[i];
    r[i].x = f.x, r[i].y = f.y, r[i].sse = f.sse, r[i].u0 = f.u0, r[i].v0 = f.v0;
    r[i].sigma_x_index = f.sigma_x_index, r[i].sigma_y_index = f.sigma_y_index;
    std::memcpy(r[i].descriptor, f.descriptor.data(), sizeof(r[i].descriptor));
  }
  return records_array(r.data(), r.size(), sizeof(FitRecord), dtype);
}

std::vector<Point> points_of(nb::handle obj) {
  const nb::module_ np = nb::module_::import_("numpy");
  const nb::object a = np.attr("asarray")(obj);
  if (nb::cast<std::size_t>(a.attr("size")) == 0) return {};
  const nb::object names = a.attr("dtype").attr("names");
  nb::object xs, ys;
  if (!names.is_none()) {
    auto has = [&](const char* f) { return nb::cast<bool>(names.attr("__contains__")(f)); };
    if (!has("x") || !has("y")) invalid("at is a structured array without fields x and y (has " + str_of(names) + ")");
    xs = a["x"], ys = a["y"];
  } else {
    const nb::tuple shape = nb::borrow<nb::tuple>(a.attr("shape"));
    if (shape.size() != 2 || nb::cast<std::size_t>(shape[1]) != 2)
      invalid("at has shape " + str_of(shape) +
              "; positions are an (n, 2) array of (x, y) or a structured array with fields x and y");
    const nb::object t = a.attr("T");
    xs = t[0], ys = t[1];
  }
  const std::string kind = nb::cast<std::string>(xs.attr("dtype").attr("kind"));
  if ((kind != "i" && kind != "u") || nb::cast<std::string>(ys.attr("dtype").attr("kind")) != kind)
    throw nb::type_error(
        ("at holds positions of dtype " + str_of(xs.attr("dtype")) + "; integer pixel positions are required").c_str());
  using Column = nb::ndarray<const std::int64_t, nb::ndim<1>, nb::c_contig>;
  const nb::object x64 = np.attr("ascontiguousarray")(xs, "dtype"_a = "int64");
  const nb::object y64 = np.attr("ascontiguousarray")(ys, "dtype"_a = "int64");
  const Column cx = nb::cast<Column>(x64), cy = nb::cast<Column>(y64);
  std::vector<Point> pts(cx.shape(0));
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const std::int64_t x = cx(i), y = cy(i);
    if (x < std::numeric_limits<int>::min() || x > std::numeric_limits<int>::max() ||
        y < std::numeric_limits<int>::min() || y > std::numeric_limits<int>::max())
      invalid("at[" + std::to_string(i) + "] = (" + std::to_string(x) + ", " + std::to_string(y) +
              ") is outside the int range");
    pts[i] = {static_cast<int>(x), static_cast<int>(y)};
  }
  return pts;
}

}  // namespace daa::py
