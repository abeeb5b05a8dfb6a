// python/src/module.cpp - the extension module daa._daa: version, the backend registry,
// and the bindings of the other files. The package daa re-exports all of it.
#include "daa_py.h"

namespace daa::py {
namespace {

nb::list backends() {
  nb::list out;
  for (const BackendInfo& b : list_backends()) {
    nb::dict e;
    e["name"] = b.name, e["available"] = b.available, e["reason"] = b.reason;
    nb::list devices;
    for (const DeviceInfo& d : b.devices) {
      nb::dict dd;
      dd["name"] = d.name, dd["vendor"] = d.vendor, dd["driver"] = d.driver, dd["type"] = d.type;
      devices.append(dd);
    }
    e["devices"] = devices;
    out.append(e);
  }
  return out;
}

}  // namespace
}  // namespace daa::py

NB_MODULE(_daa, m) {
  using namespace daa::py;
  m.doc() = "daa-kernels: detect-and-avoid image kernels (K1-K4) and detectors over numpy.";
  bind_errors(m);
  m.def(
      "version", [] { return std::string(daa::version()); }, "The library version, 'MAJOR.MINOR.PATCH'.");
  m.def("backends", &backends,
        "Every backend this build knows: [{'name', 'available', 'reason', 'devices': [{'name', 'vendor', "
        "'driver', 'type'}]}].");
  m.def(
      "descriptor_names",
      [] {
        nb::list l;
        for (const char* n : daa::descriptor_names()) l.append(n);
        return l;
      },
      "Names of the 19 K3 descriptor values, in SPEC order.");
  m.attr("BRIGHT") = 0;
  m.attr("DARK") = 1;
  m.attr("MOTION") = 2;
  bind_context(m);
  bind_detect(m);
  bind_synth_io(m);
}
