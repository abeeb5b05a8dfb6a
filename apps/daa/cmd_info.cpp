// daa info [--json]: version, backends, devices, and why a backend cannot run here.
#include <iostream>
#include <nlohmann/json.hpp>

#include "cli_util.h"

namespace daa::cli {

int cmd_info(const std::vector<std::string>& argv) {
  Args args(argv, {{"json", false}, {"backend", true}},
            "usage: daa info [--json] [--backend SPEC]\n\nPrints the library version and every backend of this build: "
            "whether it\ncan run here, its devices, its options, and if not, why. --backend SPEC opens that\n"
            "spec (e.g. vulkan,loader=/opt/libvulkan.so.1) and says on which device, or why not (exit 1).\n");
  args.expect_positional(0, "no positional arguments");
  if (args.has("backend")) {
    const std::string spec = args.str("backend", "auto");
    try {
      const Context ctx = Context::open(spec);
      std::cout << spec << ": opens on " << ctx.device().name << "\n";
      return 0;
    } catch (const Error& e) {
      std::cout << spec << ": cannot open (" << e.what() << ")\n";
      return 1;
    }
  }
  const auto backends = list_backends();
  if (args.has("json")) {
    nlohmann::json j;
    j["version"] = version();
    j["backends"] = nlohmann::json::array();
    for (const auto& b : backends) {
      nlohmann::json jb{{"name", b.name}, {"available", b.available}, {"reason", b.reason}};
      jb["options"] = b.options;
      jb["devices"] = nlohmann::json::array();
      for (const auto& d : b.devices)
        jb["devices"].push_back({{"name", d.name}, {"vendor", d.vendor}, {"driver", d.driver}, {"type", d.type}});
      j["backends"].push_back(jb);
    }
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::cout << "daa " << version() << "\nbackends:\n";
  for (const auto& b : backends) {
    std::cout << "  " << b.name << ": " << (b.available ? "available" : "unavailable (" + b.reason + ")") << "\n";
    for (std::size_t i = 0; i < b.devices.size(); ++i)
      std::cout << "    [" << i << "] " << b.devices[i].name << " (" << b.devices[i].type
                << (b.devices[i].driver.empty() ? "" : ", " + b.devices[i].driver) << ")\n";
    for (const auto& o : b.options) std::cout << "    option " << o << "\n";
  }
  return 0;
}

}  // namespace daa::cli
