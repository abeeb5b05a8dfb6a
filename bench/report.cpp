// bench/report.cpp - ratios to the best backend, results.json, summary.md and the plot
// (throughput against frame size per backend, floor drawn), drawn with OpenCV.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <sstream>

#include "harness.h"

namespace daa::bench {

std::string compare_key(const Record& r) {
  if (!r.compare.empty()) return r.compare;
  return r.kernel + "|" + r.type + "|" + std::to_string(r.width) + "x" + std::to_string(r.height) + "|" +
         r.params.dump();
}

namespace {

// ratio_to_best over json records: throughput / the best non-peer throughput of the key.
void ratios_json(json& records) {
  std::map<std::string, double> best;
  for (const auto& r : records)
    if (!r["peer"].get<bool>() && r["throughput"].is_number())
      best[r["compare_key"]] = std::max(best[r["compare_key"]], r["throughput"].get<double>());
  for (auto& r : records) {
    auto it = best.find(r["compare_key"]);
    r["ratio_to_best"] = it != best.end() && it->second > 0 && r["throughput"].is_number()
                             ? json(r["throughput"].get<double>() / it->second)
                             : json(nullptr);
  }
}

std::string fmt(double v, int prec = 3) {
  std::ostringstream o;
  o.precision(prec);
  o << v;
  return o.str();
}
std::string num_or_dash(const json& v, int prec = 3, double scale = 1.0) {
  return v.is_number() ? fmt(v.get<double>() * scale, prec) : "-";
}

std::string short_params(const json& r) {
  const auto& p = r["params"];
  const std::string k = r["kernel"];
  if (k == "flow") return std::string(p.value("variant", "")) + " N=" + std::to_string(p.value("iterations", 0));
  if (k == "pyramid" && p.contains("warps"))
    return "K5 " + std::string(p.value("variant", "")) + " " + std::to_string(p.value("warps", 0)) + "x" +
           std::to_string(p.value("iterations", 0));
  if (k == "pyramid")
    return "K4 " + std::string(p.value("variant", "")) + " N=" + std::to_string(p.value("iterations", 0));
  if (k == "fit" && p.contains("refine")) return "refine=" + std::to_string(p.value("refine", 0));
  if (k == "fit") return "Eigen LM";
  if (k == "stream") return std::to_string(p.value("frames", 0)) + " frames";
  if (p.contains("scene")) return p.value("scene", "");
  return "";
}

std::string summary_md(const json& doc) {
  std::ostringstream md;
  const auto& m = doc["machine"];
  md << "# daa bench results\n\n";
  md << "Machine: **" << m.value("cpu_model", "?") << "**, " << m.value("logical_cores", 0) << " logical cores, "
     << fmt(m.value("memory_bytes", 0.0) / double(1ull << 30), 3) << " GiB, " << m.value("os", "") << ", host `"
     << m.value("hostname", "") << "`; " << m.value("compiler", "") << ", build " << m.value("build_type", "")
     << "; daa " << m.value("daa_version", "") << ", OpenCV " << m.value("opencv_version", "") << "; "
     << m.value("date_utc", "") << ".\n\n";
  if (doc["bandwidth"].is_object())
    md << "Memory bandwidth (memcpy 256 MiB, read+write): " << fmt(doc["bandwidth"].value("single_thread_gbps", 0.0))
       << " GB/s one thread, " << fmt(doc["bandwidth"].value("all_threads_gbps", 0.0)) << " GB/s "
       << doc["bandwidth"].value("threads", 0) << " threads; the floor uses "
       << fmt(doc["bandwidth"].value("floor_gbps", 0.0)) << " GB/s.\n\n";
  std::set<std::string> devices;
  for (const auto& r : doc["records"])
    if (!r["peer"].get<bool>() && r["device"].is_object())
      devices.insert(r["backend"].get<std::string>() + ": " + r["device"].value("name", "") + " (" +
                     r["device"].value("driver", "") + ")");
  md << "Backends measured:";
  for (const auto& d : devices) md << "\n- " << d;
  md << "\n\nDevice = the kernel call on device-resident images; round trip = upload + call + download. "
        "Throughput from the device median. Floor % = SPEC floor bytes / device time, as a share of the "
        "measured bandwidth. Ratio = throughput / the best backend's on the same measurement (peers "
        "included). First call = the first call of the measurement (program builds land here; the "
        "context open and plan times are in results.json).\n\n";
  for (const std::string kernel : {"morph", "select", "fit", "flow", "pyramid", "pipeline", "stream"}) {
    std::vector<json> rows;
    for (const auto& r : doc["records"])
      if (r["kernel"] == kernel) rows.push_back(r);
    if (rows.empty()) continue;
    std::stable_sort(rows.begin(), rows.end(), [](const json& a, const json& b) {
      const std::string ta = a["type"].is_string() ? a["type"].get<std::string>() : "";
      const std::string tb = b["type"].is_string() ? b["type"].get<std::string>() : "";
      if (ta != tb) return ta < tb;
      if (a["megapixels"] != b["megapixels"]) return a["megapixels"].get<double>() < b["megapixels"].get<double>();
      return short_params(a) < short_params(b);
    });
    md << "## " << kernel << "\n\n";
    md << "| type | size | params | backend | device ms median [p10, p90] | round trip ms | throughput | floor % | "
          "ratio | first call ms | device peak MB | notes |\n";
    md << "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (const auto& r : rows) {
      std::string notes;
      if (r["status"] != "ok")
        notes = r["status"].get<std::string>() + ": " + r["error"].get<std::string>().substr(0, 80);
      if (r["accuracy"].is_object()) {
        const auto& a = r["accuracy"];
        if (a.contains("matches_reference")) notes += a["matches_reference"].get<bool>() ? "bit-exact" : "DIFFERS";
        if (a.contains("sigma_x_abs_px"))
          notes += "sx err " + num_or_dash(a["sigma_x_abs_px"]["median"]) + " px, s rel err " +
                   num_or_dash(a["s_rel"]["median"]);
        if (a.contains("vs_reference_jacobi"))
          notes += "vs ref max " + num_or_dash(a["vs_reference_jacobi"]["max_abs"]);
        if (a.contains("vs_reference_jacobi_shifted_1px"))
          notes += "vs ref rel L2 " + num_or_dash(a["vs_reference_jacobi_aligned"]["relative_l2"]) + " aligned, " +
                   num_or_dash(a["vs_reference_jacobi_shifted_1px"]["relative_l2"]) + " shifted 1px";
        if (a.contains("device_constant"))
          notes += std::string("device bytes ") + (a["device_constant"].get<bool>() ? "constant" : "GROW") +
                   ", RSS growth " + num_or_dash(a["rss_growth_bytes"], 3, 1e-6) + " MB";
      }
      if (r["extra"].is_object() && r["extra"].contains("k5_over_k4"))
        notes +=
            "K5/K4 " + num_or_dash(r["extra"]["k5_over_k4"]) + ", " + num_or_dash(r["extra"]["levels"], 2) + " levels";
      const auto& dm = r["device_ms"];
      std::string dev = "-";
      if (dm.is_object())
        dev = fmt(dm["median"].get<double>()) + " [" + fmt(dm["p10"].get<double>()) + ", " +
              fmt(dm["p90"].get<double>()) + "]";
      md << "| " << (r["type"].is_string() ? r["type"].get<std::string>() : "") << " | " << r["size"].get<std::string>()
         << " | " << short_params(r) << " | " << r["backend"].get<std::string>()
         << (r["peer"].get<bool>() ? " (peer)" : "") << " | " << dev << " | "
         << (r["round_trip_ms"].is_object() ? num_or_dash(r["round_trip_ms"]["median"]) : "-") << " | "
         << (r["throughput"].is_number() ? num_or_dash(r["throughput"]) + " " + r["throughput_unit"].get<std::string>()
                                         : "-")
         << " | " << num_or_dash(r["floor_fraction"], 3, 100.0) << " | " << num_or_dash(r["ratio_to_best"]) << " | "
         << (r["first_run"].is_object() ? num_or_dash(r["first_run"]["first_call_ms"]) : "-") << " | "
         << (r["memory"].is_object() && r["memory"].contains("device_peak_bytes")
                 ? num_or_dash(r["memory"]["device_peak_bytes"], 4, 1e-6)
                 : "-")
         << " | " << notes << " |\n";
    }
    md << "\n";
  }
  return md.str();
}

// ---- the plot
const cv::Scalar kPalette[] = {{200, 60, 30}, {40, 140, 40}, {30, 30, 200}, {160, 40, 160},
                               {0, 140, 200}, {120, 120, 0}, {90, 90, 90},  {200, 0, 100}};

void draw_panel(cv::Mat& img, cv::Rect area, const std::string& title, const std::vector<json>& recs, double bw_gbps,
                const std::map<std::string, int>& colour) {
  cv::rectangle(img, area, {0, 0, 0}, 1);
  cv::putText(img, title, {area.x + 8, area.y + 20}, cv::FONT_HERSHEY_SIMPLEX, 0.55, {0, 0, 0}, 1, cv::LINE_AA);
  std::map<std::string, std::vector<std::pair<double, double>>> series;
  std::vector<std::pair<double, double>> floor;
  std::string unit;
  for (const auto& r : recs) {
    if (!r["throughput"].is_number()) continue;
    const double mp = r["megapixels"], t = r["throughput"];
    series[r["backend"].get<std::string>() + (r["peer"].get<bool>() ? " (peer)" : "")].push_back({mp, t});
    unit = r["throughput_unit"];
    if (!r["peer"].get<bool>() && r["floor_bytes"].get<double>() > 0 && bw_gbps > 0)
      floor.push_back({mp, bw_gbps * 1e9 * r["work"].get<double>() / r["floor_bytes"].get<double>()});
  }
  if (series.empty()) {
    cv::putText(img, "no timed records", {area.x + 20, area.y + area.height / 2}, cv::FONT_HERSHEY_SIMPLEX, 0.5,
                {0, 0, 200}, 1, cv::LINE_AA);
    return;
  }
  std::sort(floor.begin(), floor.end());
  floor.erase(std::unique(floor.begin(), floor.end(), [](auto& a, auto& b) { return a.first == b.first; }),
              floor.end());
  double xmax = 0, ymin = 1e300, ymax = 0;
  for (auto& [n, pts] : series) {
    std::sort(pts.begin(), pts.end());
    for (auto [x, y] : pts) xmax = std::max(xmax, x), ymin = std::min(ymin, y), ymax = std::max(ymax, y);
  }
  for (auto [x, y] : floor) ymin = std::min(ymin, y), ymax = std::max(ymax, y);
  const double ly0 = std::floor(std::log10(ymin)), ly1 = std::max(ly0 + 1, std::ceil(std::log10(ymax)));
  xmax *= 1.08;
  const int L = area.x + 70, R = area.x + area.width - 15, T = area.y + 35, B = area.y + area.height - 40;
  auto P = [&](double x, double y) {
    return cv::Point(static_cast<int>(L + (R - L) * x / xmax),
                     static_cast<int>(B - (B - T) * (std::log10(y) - ly0) / (ly1 - ly0)));
  };
  for (double e = ly0; e <= ly1; e += 1) {
    const int yy = P(1, std::pow(10, e)).y;
    cv::line(img, {L, yy}, {R, yy}, {220, 220, 220}, 1);
    cv::putText(img, "1e" + fmt(e, 3), {area.x + 8, yy + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0}, 1, cv::LINE_AA);
  }
  const double step = xmax > 12 ? 4 : xmax > 4 ? 1 : xmax > 0.4 ? 0.1 : 0.01;
  for (double x = 0; x <= xmax; x += step) {
    const int xx = P(x, std::pow(10, ly0)).x;
    cv::line(img, {xx, B}, {xx, B + 4}, {0, 0, 0}, 1);
    cv::putText(img, fmt(x, 3), {xx - 8, B + 18}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0}, 1, cv::LINE_AA);
  }
  cv::line(img, {L, T}, {L, B}, {0, 0, 0}, 1);
  cv::line(img, {L, B}, {R, B}, {0, 0, 0}, 1);
  cv::putText(img, "megapixels", {(L + R) / 2 - 30, B + 34}, cv::FONT_HERSHEY_SIMPLEX, 0.42, {0, 0, 0}, 1, cv::LINE_AA);
  cv::putText(img, unit, {L + 6, T + 12}, cv::FONT_HERSHEY_SIMPLEX, 0.42, {0, 0, 0}, 1, cv::LINE_AA);
  for (std::size_t i = 0; i + 1 < floor.size() || (floor.size() == 1 && i == 0); ++i) {
    const auto a = floor[i], b = floor.size() > 1 ? floor[i + 1] : floor[i];
    cv::line(img, P(a.first, a.second), floor.size() > 1 ? P(b.first, b.second) : cv::Point(R, P(a.first, a.second).y),
             {0, 0, 0}, 3, cv::LINE_AA);
  }
  if (!floor.empty())
    cv::putText(img, "floor (bandwidth)", P(floor.front().first, floor.front().second) + cv::Point(4, -6),
                cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0}, 1, cv::LINE_AA);
  for (const auto& [name, pts] : series) {
    const cv::Scalar c = kPalette[colour.at(name) % 8];
    const bool peer = name.find("(peer)") != std::string::npos;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      const cv::Point p = P(pts[i].first, pts[i].second);
      if (peer)
        cv::rectangle(img, p - cv::Point(4, 4), p + cv::Point(4, 4), c, cv::FILLED);
      else
        cv::circle(img, p, 5, c, cv::FILLED, cv::LINE_AA);
      if (i + 1 < pts.size()) cv::line(img, p, P(pts[i + 1].first, pts[i + 1].second), c, peer ? 1 : 2, cv::LINE_AA);
    }
  }
}

void write_plot(const json& doc, const std::string& path) {
  const auto& recs = doc["records"];
  // One type per panel (u8 when measured) and one setting: K4 at its smallest iteration
  // count, jacobi; K3 without refinement (peers compared like for like are listed too).
  std::string type = "u8";
  bool have_u8 = false;
  for (const auto& r : recs) have_u8 |= r["type"] == "u8";
  if (!have_u8)
    for (const auto& r : recs)
      if (r["type"].is_string()) {
        type = r["type"];
        break;
      }
  int min_iters = 1 << 30;
  for (const auto& r : recs)
    if (r["kernel"] == "flow") min_iters = std::min(min_iters, r["params"].value("iterations", 1 << 30));
  std::map<std::string, int> colour;
  for (const auto& r : recs) {
    const std::string n = r["backend"].get<std::string>() + (r["peer"].get<bool>() ? " (peer)" : "");
    if (!colour.count(n)) colour[n] = static_cast<int>(colour.size());
  }
  cv::Mat img(980, 1500, CV_8UC3, cv::Scalar(255, 255, 255));
  const std::vector<std::pair<std::string, std::string>> panels{
      {"morph", "K1 morph " + type},
      {"select", "K2 select " + type},
      {"fit", "K3 fit " + type + " (refine 0; Eigen vs refine 10)"},
      {"flow",
       "K4 flow " + type + " jacobi N=" + (min_iters == (1 << 30) ? std::string("-") : std::to_string(min_iters))},
      {"pipeline", "pipeline K1->K2->K3 " + type}};
  const double bw = doc["bandwidth"].is_object() ? doc["bandwidth"].value("floor_gbps", 0.0) : 0.0;
  for (std::size_t i = 0; i < panels.size(); ++i) {
    std::vector<json> sel;
    for (const auto& r : recs) {
      if (r["kernel"] != panels[i].first || r["type"] != type) continue;
      if (panels[i].first == "flow" &&
          (r["params"].value("iterations", 0) != min_iters || r["params"].value("variant", "") != "jacobi"))
        continue;
      if (panels[i].first == "fit" && !r["peer"].get<bool>() && r["params"].value("refine", 0) != 0) continue;
      sel.push_back(r);
    }
    const cv::Rect area(static_cast<int>(i % 3) * 500 + 5, static_cast<int>(i / 3) * 490 + 5, 490, 480);
    draw_panel(img, area, panels[i].second, sel, bw, colour);
  }
  // legend
  int y = 520;
  cv::putText(img, "daa bench: throughput vs frame size (log scale)", {1020, y}, cv::FONT_HERSHEY_SIMPLEX, 0.5,
              {0, 0, 0}, 1, cv::LINE_AA);
  y += 22;
  cv::putText(img, doc["machine"].value("cpu_model", "").substr(0, 48), {1020, y}, cv::FONT_HERSHEY_SIMPLEX, 0.42,
              {0, 0, 0}, 1, cv::LINE_AA);
  y += 26;
  for (const auto& [name, c] : colour) {
    if (name.find("(peer)") != std::string::npos)
      cv::rectangle(img, cv::Point(1026, y - 8), cv::Point(1034, y), kPalette[c % 8], cv::FILLED);
    else
      cv::circle(img, {1030, y - 4}, 5, kPalette[c % 8], cv::FILLED, cv::LINE_AA);
    cv::putText(img, name, {1045, y}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0}, 1, cv::LINE_AA);
    y += 20;
  }
  cv::line(img, {1022, y - 4}, {1040, y - 4}, {0, 0, 0}, 3);
  cv::putText(img, "floor: SPEC bytes at measured bandwidth", {1045, y}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0}, 1,
              cv::LINE_AA);
  if (!cv::imwrite(path, img)) throw Error(ErrorCategory::io, "writing the plot " + path + " failed");
}

void write_file(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp);
    out << text;
    if (!out) throw Error(ErrorCategory::io, "writing " + tmp + " failed");
  }
  std::filesystem::rename(tmp, path);
}

}  // namespace

void write_outputs(Run& run) {
  const Options& opt = run.options();
  std::filesystem::create_directories(opt.out_dir);
  const std::string json_path = opt.out_dir + "/results.json";
  json doc;
  doc["schema"] = "daa-bench/1";
  doc["commit"] = commit_of_source();
  doc["command"] = opt.command;
  doc["load_average_before"] = run.machine()["load_average"];
  doc["load_average_after"] = load_average();
  doc["machine"] = run.machine();
  doc["bandwidth"] = run.bandwidth();
  doc["record_fields"] = record_fields();
  json records = json::array();
  std::set<std::string> fresh;  // (key, backend) of this run: they replace older records
  for (const auto& r : run.records()) {
    json j = to_json(r, run.bandwidth_gbps(), run.machine());
    j["compare_key"] = compare_key(r);
    fresh.insert(j["compare_key"].get<std::string>() + "#" + r.backend);
    records.push_back(std::move(j));
  }
  if (opt.append && std::filesystem::exists(json_path)) {
    std::ifstream in(json_path);
    const json old = json::parse(in);
    json merged = json::array();
    for (const auto& r : old.at("records"))
      if (!fresh.count(r["compare_key"].get<std::string>() + "#" + r["backend"].get<std::string>()))
        merged.push_back(r);
    for (auto& r : records) merged.push_back(r);
    records = std::move(merged);
    if (doc["bandwidth"].is_null()) doc["bandwidth"] = old["bandwidth"];
  }
  ratios_json(records);
  doc["records"] = std::move(records);
  write_file(json_path, doc.dump(1) + "\n");
  write_file(opt.out_dir + "/summary.md", summary_md(doc));
  write_plot(doc, opt.out_dir + "/throughput.png");
}

void compute_ratios(std::vector<Record>& records) {
  std::map<std::string, double> best;
  auto thr = [](const Record& r) {
    return r.timing && r.timing->device.median > 0 ? r.work / (r.timing->device.median / 1000.0) : 0.0;
  };
  for (const auto& r : records)
    if (!r.peer) best[compare_key(r)] = std::max(best[compare_key(r)], thr(r));
  for (auto& r : records) {
    const double b = best[compare_key(r)];
    if (b > 0 && thr(r) > 0) r.ratio_to_best = thr(r) / b;
  }
}

}  // namespace daa::bench
