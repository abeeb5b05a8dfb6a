// host/src/detect/json_int.h - an integer field of a JSON file. nlohmann's get<int>() casts a
// float such as 5.5e21 to int, which is undefined behaviour (fuzz_detections_jsonl and
// fuzz_truth_json found it under UBSan); a number that is no int is an out_of_range error
// naming the field, which the readers report with the file and line.
#pragma once

#include <climits>
#include <cmath>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

namespace daa::detail {

inline int json_int(const nlohmann::json& v, const char* field) {
  bool ok = true;
  long long n = 0;
  if (v.is_number_float()) {
    const double d = v.get<double>();
    ok = d >= INT_MIN && d <= INT_MAX && d == std::trunc(d);
    if (ok) n = static_cast<long long>(d);
  } else if (v.is_number_unsigned()) {
    ok = v.get<std::uint64_t>() <= static_cast<std::uint64_t>(INT_MAX);
    if (ok) n = static_cast<long long>(v.get<std::uint64_t>());
  } else if (v.is_number_integer()) {
    n = v.get<std::int64_t>();
    ok = n >= INT_MIN && n <= INT_MAX;
  } else {
    return v.get<int>();  // not a number: nlohmann's type_error
  }
  if (!ok)
    throw nlohmann::json::out_of_range::create(406, std::string(field) + " = " + v.dump() + " is not an int", nullptr);
  return static_cast<int>(n);
}

/// json_int of j[field], or fallback when j has no such field.
inline int json_int_or(const nlohmann::json& j, const char* field, int fallback) {
  const auto it = j.find(field);
  return it == j.end() ? fallback : json_int(*it, field);
}

}  // namespace daa::detail
