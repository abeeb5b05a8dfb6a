// python/src/errors.cpp - daa::Error as Python exceptions, one class per ErrorCategory, all
// subclasses of daa.Error and carrying the C++ message.
#include <Python.h>

#include "daa_py.h"

namespace daa::py {
namespace {

PyObject* g_error = nullptr;
PyObject* g_invalid = nullptr;
PyObject* g_unsupported = nullptr;
PyObject* g_device = nullptr;
PyObject* g_out_of_memory = nullptr;
PyObject* g_io = nullptr;

PyObject* new_type(const char* name, const char* doc, PyObject* base, PyObject* also = nullptr) {
  PyObject* bases = also ? PyTuple_Pack(2, base, also) : PyTuple_Pack(1, base);
  PyObject* type = PyErr_NewExceptionWithDoc(name, doc, bases, nullptr);
  Py_DECREF(bases);
  if (!type) throw nb::python_error();
  return type;
}

PyObject* type_of(ErrorCategory category) {
  switch (category) {
    case ErrorCategory::invalid_argument:
      return g_invalid;
    case ErrorCategory::unsupported:
      return g_unsupported;
    case ErrorCategory::device:
      return g_device;
    case ErrorCategory::out_of_memory:
      return g_out_of_memory;
    case ErrorCategory::io:
      return g_io;
  }
  return g_error;
}

}  // namespace

void invalid(const std::string& message) { throw Error(ErrorCategory::invalid_argument, message); }

void bind_errors(nb::module_& m) {
  g_error = new_type("daa.Error", "Every failure the C++ library reports (daa::Error); str() is its message.",
                     PyExc_RuntimeError);
  g_invalid = new_type("daa.InvalidArgument",
                       "An argument outside its allowed range; the message names it, its value and the range.", g_error,
                       PyExc_ValueError);
  g_unsupported = new_type("daa.Unsupported", "The backend, device or build cannot do this.", g_error);
  g_device = new_type("daa.DeviceError", "The device failed (build log, lost device, runtime error).", g_error);
  g_out_of_memory =
      new_type("daa.OutOfMemory", "An allocation failed; the context stays usable.", g_error, PyExc_MemoryError);
  g_io = new_type("daa.IoError", "A file could not be read or written.", g_error);
  m.attr("Error") = nb::borrow(g_error);
  m.attr("InvalidArgument") = nb::borrow(g_invalid);
  m.attr("Unsupported") = nb::borrow(g_unsupported);
  m.attr("DeviceError") = nb::borrow(g_device);
  m.attr("OutOfMemory") = nb::borrow(g_out_of_memory);
  m.attr("IoError") = nb::borrow(g_io);
  nb::register_exception_translator([](const std::exception_ptr& p, void*) {
    try {
      std::rethrow_exception(p);
    } catch (const Error& e) {
      PyErr_SetString(type_of(e.category()), e.what());
    }
  });
}

}  // namespace daa::py
