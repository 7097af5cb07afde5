#pragma once
// Build progress on stderr: a bar redrawn in place on a terminal (trajectories, controllers,
// coverage of the last window, ETA); on anything else a plain line every 10 % or 30 s, so
// CI logs stay readable; nothing with --quiet.
#include <chrono>
#include <cstdio>

#include "epc/compiler/explore/exploration.hpp"

namespace epc::cli {

class Progress {
 public:
  Progress(bool quiet, bool terminal) : quiet_(quiet), terminal_(terminal) {}

  void update(const compiler::ExplorationProgress& p, bool force = false) {
    if (quiet_) return;
    const auto now = std::chrono::steady_clock::now();
    const double since = std::chrono::duration<double>(now - last_).count();
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    const int decile = p.total > 0 ? 10 * p.done / p.total : 10;
    if (terminal_) {
      if (!force && since < 0.1) return;
    } else if (!force && decile == last_decile_ && since < 30.0) {
      return;
    }
    last_ = now;
    last_decile_ = decile;
    const int done_here = p.done - first_done_;
    const double eta = done_here > 0 && p.total > p.done
                           ? elapsed / done_here * static_cast<double>(p.total - p.done)
                           : 0.0;
    char eta_s[32];
    std::snprintf(eta_s, sizeof eta_s, "%d:%02d", static_cast<int>(eta) / 60,
                  static_cast<int>(eta) % 60);
    if (terminal_) {
      constexpr int kWidth = 24;
      const int filled = p.total > 0 ? kWidth * p.done / p.total : kWidth;
      char bar[kWidth + 1];
      for (int i = 0; i < kWidth; ++i) bar[i] = i < filled ? '#' : '.';
      bar[kWidth] = '\0';
      std::fprintf(stderr, "\r[%s] %d/%d trajectories  %ld controllers  coverage %.2f%%  ETA %s  ",
                   bar, p.done, p.total, p.controllers, 100.0 * p.window_coverage,
                   p.stopped ? "0:00" : eta_s);
    } else {
      std::fprintf(stderr,
                   "epc build: %d/%d trajectories, %ld controllers, coverage %.2f%%, %.0f s, "
                   "ETA %s\n",
                   p.done, p.total, p.controllers, 100.0 * p.window_coverage, elapsed, eta_s);
    }
    std::fflush(stderr);
  }

  /// Call once before the first update, with the trajectories already done (resume).
  void start(int already_done) {
    first_done_ = already_done;
    start_ = last_ = std::chrono::steady_clock::now();
  }

  void end() {
    if (!quiet_ && terminal_) std::fprintf(stderr, "\n");
  }

 private:
  bool quiet_, terminal_;
  int first_done_ = 0;
  int last_decile_ = -1;
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now(), last_ = start_;
};

}  // namespace epc::cli
