#include "epc/compiler/explore/exploration.hpp"

#include "epc/compiler/explore/parallel.hpp"
#include "epc/compiler/explore/table_budget.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>
#include <stdexcept>

namespace epc::compiler {

Exploration::Exploration(DatabaseData base, TrajectorySource source,
                         std::shared_ptr<PlantFactory> plants, ExplorationSettings settings)
    : base_(std::move(base)),
      source_(std::move(source)),
      plants_(std::move(plants)),
      settings_(settings) {
  if (settings_.shard_count < 1 || settings_.shard_index < 0 ||
      settings_.shard_index >= settings_.shard_count)
    throw std::invalid_argument("shard " + std::to_string(settings_.shard_index) + "/" +
                                std::to_string(settings_.shard_count) + ": expected 0 <= I < N");
  base_.tables.clear();
  base_.statistics.clear();
  for (int i = settings_.shard_index; i < source_.count; i += settings_.shard_count)
    items_.push_back(i);
  builder_ = std::make_unique<DatabaseBuilder>(base_);
}

std::string Exploration::resume(const ExplorationState& state) {
  if (state.next < 0 || state.next > static_cast<int>(items_.size()))
    return "checkpoint: position " + std::to_string(state.next) + " outside the " +
           std::to_string(items_.size()) + " trajectories of this build";
  DatabaseData d = base_;
  d.tables = state.tables;
  const std::string bad = validate_tables(d, builder_->blocks(), builder_->layout());
  if (!bad.empty()) return "checkpoint: " + bad;
  builder_ = std::make_unique<DatabaseBuilder>(std::move(d), true);
  st_ = state;
  st_.tables.clear();
  return {};
}

bool Exploration::step(int threads, int batch, const std::atomic<bool>* cancel) {
  const int total = static_cast<int>(items_.size());
  if (st_.stopped) return false;
  if (st_.next >= total) {
    st_.stopped = true;
    st_.stop_reason = "trajectories exhausted";
    return false;
  }
  const int n = std::min(std::max(1, batch), total - st_.next);
  std::vector<FlightExperience> results;
  if (batch_flier_) {
    const std::vector<int> batch_items(items_.begin() + st_.next, items_.begin() + st_.next + n);
    if (!batch_flier_(batch_items, results) || static_cast<int>(results.size()) != n)
      return true;  // cancelled: nothing of this batch is merged
  } else {
    const int workers = std::max(1, std::min(threads, n));
    while (static_cast<int>(fliers_.size()) < workers)
      fliers_.push_back(std::make_unique<ExperienceFlier>(base_));
    std::vector<std::optional<FlightExperience>> flown(static_cast<std::size_t>(n));
    parallel_for(
        n, workers,
        [&](int j, int w) {
          const int item = items_[static_cast<std::size_t>(st_.next + j)];
          FlightExperience f = fly_item(item, *fliers_[static_cast<std::size_t>(w)], cancel);
          // A flight cut short by a signal is not merged: the batch is flown again on resume.
          if (cancel && cancel->load()) return;
          flown[static_cast<std::size_t>(j)] = std::move(f);
        },
        cancel);
    for (auto& r : flown) {
      if (!r) return true;  // cancelled: nothing of this batch is merged
      results.push_back(std::move(*r));
    }
  }

  const auto m0 = std::chrono::steady_clock::now();
  for (int j = 0; j < n && !st_.stopped; ++j) {
    merge(results[static_cast<std::size_t>(j)]);
    ++st_.next;
    const ExplorationProgress pr = progress();
    if (settings_.max_controllers > 0 && builder_->entries() >= settings_.max_controllers) {
      st_.stopped = true;
      st_.stop_reason = "database size reached";
    } else if (settings_.target_coverage > 0 && settings_.coverage_window > 0 &&
               static_cast<long>(st_.window.size()) >= settings_.coverage_window &&
               st_.next >= settings_.min_trajectories &&
               pr.window_coverage >= settings_.target_coverage) {
      st_.stopped = true;
      st_.stop_reason = "target coverage reached";
    }
  }
  merge_seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - m0).count();
  if (!st_.stopped && st_.next >= total) {
    st_.stopped = true;
    st_.stop_reason = "trajectories exhausted";
  }
  return !st_.stopped;
}

FlightExperience Exploration::fly_item(int item, ExperienceFlier& flier,
                                       const std::atomic<bool>* cancel) const {
  const std::unique_ptr<Trajectory> traj = source_.make(item);
  const std::uint64_t stream = mix_stream(settings_.seed, static_cast<std::uint64_t>(item));
  const std::unique_ptr<Plant> plant = plants_->make(stream);
  FlightOptions flight = settings_.flight;
  if (source_.adjust) source_.adjust(item, flight);
  return flier.fly(*traj, *plant, flight, stream, cancel);
}

void Exploration::merge(const FlightExperience& f) {
  std::vector<std::vector<char>> added;
  const std::string error = builder_->absorb(f.content, nullptr, &added);
  if (!error.empty()) throw std::runtime_error("exploration merge: " + error);
  // A tick is a miss when it created an entry the database did not hold yet (Alg. 3,
  // line 6), or when its QP could not be solved at all.
  std::vector<char> miss(static_cast<std::size_t>(f.ticks), 0);
  for (std::size_t t = 0; t < added.size(); ++t)
    for (std::size_t e = 0; e < added[t].size(); ++e)
      if (added[t][e] && e < f.first_tick[t].size())
        miss[static_cast<std::size_t>(f.first_tick[t][e])] = 1;
  for (int k : f.failure_ticks) miss[static_cast<std::size_t>(k)] = 1;
  for (char m : miss) {
    st_.misses += m;
    if (settings_.coverage_window > 0) {
      st_.window.push_back(m);
      st_.window_misses += m;
      if (static_cast<long>(st_.window.size()) > settings_.coverage_window) {
        st_.window_misses -= st_.window.front();
        st_.window.pop_front();
      }
    }
  }
  st_.ticks += f.ticks;
  st_.qp_failures += f.qp_failures;
  st_.qp_iterations += f.qp_iterations;
  st_.saturated_steps += f.saturated_steps;
  st_.tracking_sq_sum += f.tracking_sq_sum;
  for (int i = 0; i < 3; ++i)
    st_.max_abs_velocity[static_cast<std::size_t>(i)] =
        std::max(st_.max_abs_velocity[static_cast<std::size_t>(i)], f.max_abs_velocity(i));
  std::vector<long> per_table;
  const DatabaseData& d = builder_->data();
  for (const ControllerTableData& tb : d.tables)
    per_table.push_back(static_cast<long>(tb.entries()));
  st_.saturation.push_back(std::move(per_table));
}

ExplorationProgress Exploration::progress() const {
  ExplorationProgress p;
  p.done = st_.next;
  p.total = static_cast<int>(items_.size());
  p.ticks = st_.ticks;
  p.misses = st_.misses;
  p.controllers = builder_->entries();
  if (settings_.coverage_window > 0)
    p.window_coverage = st_.window.empty() ? 0.0
                                           : 1.0 - static_cast<double>(st_.window_misses) /
                                                       static_cast<double>(st_.window.size());
  else
    p.window_coverage =
        st_.ticks == 0 ? 0.0
                       : 1.0 - static_cast<double>(st_.misses) / static_cast<double>(st_.ticks);
  p.stopped = st_.stopped;
  p.merge_seconds = merge_seconds_;
  return p;
}

ExplorationState Exploration::state() const {
  ExplorationState s = st_;
  s.tables = builder_->finish().tables;
  return s;
}

DatabaseData Exploration::explored() const {
  return builder_->finish();
}

DatabaseData Exploration::finish() const {
  TableBudget budget;
  budget.max_per_table = settings_.max_per_table;
  BudgetedDatabase b = apply_budget(explored(), budget);
  add_statistics(b.data, b.pruned);
  return std::move(b.data);
}

void Exploration::add_statistics(DatabaseData& d, long pruned) const {
  const ExplorationProgress pr = progress();
  auto stat = [&](const std::string& k, double v) { d.statistics.emplace_back(k, v); };
  stat("exploration.trajectories", st_.next);
  stat("exploration.trajectories_available", static_cast<double>(items_.size()));
  stat("exploration.ticks", static_cast<double>(st_.ticks));
  stat("exploration.misses", static_cast<double>(st_.misses));
  stat("exploration.window_ticks", static_cast<double>(st_.window.size()));
  stat("exploration.window_coverage", pr.window_coverage);
  stat("exploration.qp_failures", static_cast<double>(st_.qp_failures));
  stat("exploration.qp_iterations", static_cast<double>(st_.qp_iterations));
  stat("exploration.saturated_steps", static_cast<double>(st_.saturated_steps));
  stat("exploration.tracking_rms_m",
       st_.ticks ? std::sqrt(st_.tracking_sq_sum / static_cast<double>(st_.ticks)) : 0.0);
  for (int i = 0; i < 3; ++i)
    stat(std::string("exploration.max_abs_v") + "xyz"[i],
         st_.max_abs_velocity[static_cast<std::size_t>(i)]);
  stat("exploration.shard_index", settings_.shard_index);
  stat("exploration.shard_count", settings_.shard_count);
  stat("exploration.seed_low32", static_cast<double>(settings_.seed & 0xffffffffu));
  stat("exploration.pruned_entries", static_cast<double>(pruned));
  stat("exploration.stopped_on_coverage", st_.stop_reason == "target coverage reached" ? 1 : 0);
  stat("exploration.stopped_on_size", st_.stop_reason == "database size reached" ? 1 : 0);
  // Saturation: entries per table after n trajectories, at up to 24 points (always the last).
  const std::size_t n = st_.saturation.size();
  for (std::size_t k = 0; k < n; ++k) {
    const bool last = k + 1 == n;
    if (!last && n > 24 && (k + 1) % ((n + 23) / 24) != 0) continue;
    for (std::size_t t = 0; t < st_.saturation[k].size(); ++t)
      stat("saturation.table" + std::to_string(t) + ".after_" + std::to_string(k + 1),
           static_cast<double>(st_.saturation[k][t]));
  }
}

}  // namespace epc::compiler
