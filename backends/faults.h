// backends/faults.h - the test-only fault hook (docs/RELIABILITY.md): a device backend counts
// its allocations, kernel launches and host<->device transfers here and, where the open spec
// asks (fail_alloc=N, fail_launch=N, fail_transfer=N, lose_device=N), makes the N-th one
// return the error a failing driver returns, through the backend's own error path.
#pragma once

#include <array>
#include <atomic>
#include <string>
#include <vector>

namespace daa::detail {

class OpenOptions;
struct OptionSpec;

enum class FaultKind { allocation, launch, transfer };

class FaultPlan {
 public:
  /// What the backend does with the operation it is about to make.
  enum class Outcome {
    run,   ///< make the driver call
    fail,  ///< return an allocation / resource error instead (out_of_memory or device)
    lose,  ///< return the device-lost error instead (the backend marks itself lost)
  };

  FaultPlan() = default;
  /// The plan an open spec asks for (the options of fault_options(); absent = never).
  explicit FaultPlan(const OpenOptions& options);
  FaultPlan(const FaultPlan& o) { *this = o; }
  FaultPlan& operator=(const FaultPlan& o) {
    for (std::size_t i = 0; i < counts_.size(); ++i) counts_[i] = o.counts_[i].load();
    fail_at_ = o.fail_at_;
    lose_at_ = o.lose_at_;
    return *this;
  }

  /// Counts one operation of `kind` and says whether it fails. lose_device counts launches.
  Outcome next(FaultKind kind) {
    const long long n = counts_[index(kind)].fetch_add(1, std::memory_order_relaxed) + 1;
    if (kind == FaultKind::launch && n == lose_at_) return Outcome::lose;
    return n == fail_at_[index(kind)] ? Outcome::fail : Outcome::run;
  }
  /// Operations of `kind` counted since the backend opened.
  long long count(FaultKind kind) const { return counts_[index(kind)]; }

 private:
  static std::size_t index(FaultKind kind) { return static_cast<std::size_t>(kind); }
  // Atomic: a FrameStream uploads on one thread while another launches (OpenCL).
  std::array<std::atomic<long long>, 3> counts_{};
  std::array<long long, 3> fail_at_{};  // 0 = never
  long long lose_at_ = 0;
};

/// The option specs of the hook, for the option table of every backend that consults a plan.
std::vector<OptionSpec> fault_options();

/// "allocation", "launch", "transfer".
const char* to_string(FaultKind kind);

}  // namespace daa::detail
