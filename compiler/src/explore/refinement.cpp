#include "epc/compiler/explore/refinement.hpp"

#include <algorithm>
#include <optional>
#include <stdexcept>

#include "epc/compiler/explore/build_config.hpp"
#include "epc/compiler/explore/flight.hpp"
#include "epc/compiler/explore/parallel.hpp"
#include "epc/compiler/trajectory_window.hpp"
#include "epc/db/builder.hpp"
#include "epc/db/query.hpp"

namespace epc::compiler {
namespace {

// Restart flights draw from streams of their own, apart from the exploration's and the
// evaluation's (which use mix_stream(seed, i) directly).
constexpr std::uint64_t kRefinementStream = 0x5265666E65ull;  // "Refne"

long entries(const DatabaseData& d) {
  long e = 0;
  for (const ControllerTableData& t : d.tables) e += static_cast<long>(t.entries());
  return e;
}

}  // namespace

std::vector<RestartPoint> restart_points(const std::vector<TrajectoryLog>& logs, double spacing,
                                         int max_points) {
  std::vector<FlightSummary> flights(logs.size());
  for (std::size_t i = 0; i < logs.size(); ++i) collect_misses(logs[i], spacing, flights[i]);
  return restart_points(flights, max_points);
}

std::vector<RestartPoint> restart_points(const std::vector<FlightSummary>& flights,
                                         int max_points) {
  std::vector<RestartPoint> all;
  for (std::size_t i = 0; i < flights.size(); ++i) {
    const FlightSummary& f = flights[i];
    for (std::size_t k = 0; k < f.miss_t.size(); ++k)
      all.push_back({static_cast<int>(i), f.miss_t[k], f.miss_p[k], f.miss_v[k]});
  }
  if (max_points <= 0 || static_cast<int>(all.size()) <= max_points) return all;
  std::vector<RestartPoint> thinned;
  thinned.reserve(static_cast<std::size_t>(max_points));
  const std::size_t n = all.size();
  for (int j = 0; j < max_points; ++j)
    thinned.push_back(all[static_cast<std::size_t>(j) * n / static_cast<std::size_t>(max_points)]);
  return thinned;
}

ReplaySet validation_set(const RefinementSettings& settings, const PlantFactory& plants,
                         const FlightOptions& flight) {
  ReplaySet set;
  set.source = interleave(settings.validation);
  set.plants = &plants;
  set.options.flight = settings.validation_flight;
  set.options.flight.feedforward = flight.feedforward;
  set.options.seed = settings.validation_seed;
  set.miss_spacing = settings.restart_spacing;
  return set;
}

RestartFlier::RestartFlier(const RefinementSettings& settings, const PlantFactory& plants,
                           const FlightOptions& flight)
    : plants_(plants), restart_(flight), duration_(settings.restart_duration) {
  const TrajectorySource source = interleave(settings.validation);
  for (int i = 0; i < source.count; ++i) refs_.push_back(source.make(i));
  restart_.settle_time = 0.0;
  restart_.max_duration = settings.restart_duration;
  restart_.initial_position_offset = 0.0;
  restart_.initial_velocity_offset = 0.0;
  restart_.kick_interval = 0.0;
  restart_.has_start = true;
}

FlightExperience RestartFlier::fly(const RestartFlight& r, ExperienceFlier& flier,
                                   const std::atomic<bool>* cancel) const {
  if (r.trajectory < 0 || r.trajectory >= static_cast<int>(refs_.size()))
    throw std::invalid_argument("restart flight: no validation reference " +
                                std::to_string(r.trajectory));
  FlightOptions fo = restart_;
  fo.start_position = Vec3(r.p[0], r.p[1], r.p[2]);
  fo.start_velocity = Vec3(r.v[0], r.v[1], r.v[2]);
  const TrajectoryWindow traj(refs_[static_cast<std::size_t>(r.trajectory)], r.t, duration_,
                              r.scale);
  const std::unique_ptr<Plant> plant = plants_.make(r.stream);
  return flier.fly(traj, *plant, fo, r.stream, cancel);
}

RefinementResult refine(const DatabaseData& base, DatabaseData explored,
                        const RefinementSettings& settings, const TableBudget& budget,
                        const PlantFactory& plants, const FlightOptions& flight, std::uint64_t seed,
                        int threads, const std::atomic<bool>* cancel,
                        const RefinementProgress& progress, const RestartBatchFlier& remote,
                        const RemoteReplay& remote_replay) {
  RefinementResult out;
  const ReplaySet validation = validation_set(settings, plants, flight);
  const RestartFlier restarts(settings, plants, flight);

  std::vector<std::unique_ptr<ExperienceFlier>> fliers;
  for (int round = 0;; ++round) {
    out.final = apply_budget(explored, budget);
    std::vector<FlightSummary> replayed;
    if (remote_replay) {
      if (!remote_replay(out.final.data, replayed) ||
          static_cast<int>(replayed.size()) != validation.source.count) {
        out.cancelled = true;
        out.explored = std::move(explored);
        return out;
      }
    } else {
      std::string error;
      const std::unique_ptr<Database> db = Database::create(out.final.data, &error);
      if (!db) throw std::runtime_error("refinement: the database does not load: " + error);
      replayed = fly_summaries(*db, validation, 0, validation.source.count, threads);
    }
    RefinementRound r;
    for (const FlightSummary& f : replayed) {
      r.ticks += f.evaluation.queries;
      r.hits += f.evaluation.hits;
      r.missed_trajectories += f.evaluation.hits < f.evaluation.queries ? 1 : 0;
    }
    out.target_met = r.coverage() >= settings.target_coverage;
    const std::vector<RestartPoint> points = out.target_met || round >= settings.max_rounds
                                                 ? std::vector<RestartPoint>{}
                                                 : restart_points(replayed, settings.max_restarts);
    if (progress) progress(r, round, false);
    if (points.empty()) {
      out.rounds.push_back(r);
      break;
    }

    // Restart flights: point j, perturbation m (m = 0 flies the miss state itself), each a
    // pure function of the round's seed and its index.
    const int per = std::max(1, settings.perturbations);
    const int n = static_cast<int>(points.size()) * per;
    const std::uint64_t round_seed =
        mix_stream(seed ^ kRefinementStream, static_cast<std::uint64_t>(round));
    std::vector<RestartFlight> specs(static_cast<std::size_t>(n));
    for (int item = 0; item < n; ++item) {
      const RestartPoint& pt = points[static_cast<std::size_t>(item / per)];
      RestartFlight& f = specs[static_cast<std::size_t>(item)];
      f.trajectory = pt.trajectory;
      f.t = pt.t;
      f.stream = mix_stream(round_seed, static_cast<std::uint64_t>(item));
      for (int i = 0; i < 3; ++i) {
        f.p[i] = pt.p(i);
        f.v[i] = pt.v(i);
      }
      if (item % per > 0) {
        std::uint64_t s = f.stream;
        for (double& x : f.p) x += settings.position_perturbation * (2 * uniform01(s) - 1);
        for (double& x : f.v) x += settings.velocity_perturbation * (2 * uniform01(s) - 1);
        f.scale = 1.0 + settings.speed_perturbation * (2 * uniform01(s) - 1);
        f.stream = s;
      }
    }
    std::vector<FlightExperience> flown;
    bool complete = true;
    if (remote) {
      complete = remote(specs, flown) && static_cast<int>(flown.size()) == n;
    } else {
      const int workers = std::max(1, std::min(threads, n));
      while (static_cast<int>(fliers.size()) < workers)
        fliers.push_back(std::make_unique<ExperienceFlier>(base));
      std::vector<std::optional<FlightExperience>> local(static_cast<std::size_t>(n));
      parallel_for(
          n, workers,
          [&](int item, int w) {
            FlightExperience f = restarts.fly(specs[static_cast<std::size_t>(item)],
                                              *fliers[static_cast<std::size_t>(w)], cancel);
            if (cancel && cancel->load()) return;
            local[static_cast<std::size_t>(item)] = std::move(f);
          },
          cancel);
      for (auto& f : local) {
        if (!f) {
          complete = false;
          break;
        }
        flown.push_back(std::move(*f));
      }
    }
    if (!complete) {
      out.cancelled = true;
      out.rounds.push_back(r);
      out.explored = std::move(explored);
      return out;
    }
    const long before = entries(explored);
    {
      DatabaseBuilder grow(std::move(explored), true);
      for (const auto& f : flown) {
        const std::string bad = grow.absorb(f.content);
        if (!bad.empty()) throw std::runtime_error("refinement merge: " + bad);
      }
      explored = grow.finish();
    }
    r.restarts = static_cast<int>(points.size());
    r.flights = n;
    r.added = entries(explored) - before;
    out.rounds.push_back(r);
    if (progress) progress(r, round, true);
  }
  out.explored = std::move(explored);
  return out;
}

void record_refinement(const RefinementSettings& settings, const RefinementResult& result,
                       DatabaseData& data) {
  auto stat = [&](const std::string& k, double v) { data.statistics.emplace_back(k, v); };
  long flights = 0, added = 0;
  int restarts = 0;
  for (const RefinementRound& r : result.rounds) {
    flights += r.flights;
    added += r.added;
    restarts += r.restarts;
  }
  stat("refinement.target_coverage", settings.target_coverage);
  stat("refinement.rounds", static_cast<double>(result.rounds.size()) - 1);
  stat(
      "refinement.validation_trajectories",
      static_cast<double>(settings.validation.empty() ? 0 : interleave(settings.validation).count));
  if (!result.rounds.empty()) {
    stat("refinement.validation_coverage_before", result.rounds.front().coverage());
    stat("refinement.validation_coverage", result.rounds.back().coverage());
    stat("refinement.validation_ticks", static_cast<double>(result.rounds.back().ticks));
  }
  stat("refinement.restart_points", restarts);
  stat("refinement.flights", static_cast<double>(flights));
  stat("refinement.added_controllers", static_cast<double>(added));
  stat("refinement.target_met", result.target_met ? 1.0 : 0.0);
}

}  // namespace epc::compiler
