#include "mpi_build.hpp"

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <optional>
#include <thread>
#include <vector>

#include "epc/compiler/explore/flight_wire.hpp"
#include "epc/compiler/explore/parallel.hpp"

#ifdef EPC_WITH_MPI
// Every call goes through the profiling names (PMPI_*), which only the MPI library defines:
// the sequential MUMPS under Ipopt exports stand-ins for a few MPI_* symbols (MPI_Init,
// MPI_Comm_rank, MPI_Finalize, MPI_Wtime, all of one process) that would otherwise answer
// in MPI's place, every rank then being rank 0.
#include <mpi.h>
#endif

namespace epc::cli {

bool launched_as_ranks() {
  // The job's size as OpenMPI, MPICH/PMI and Slurm launchers set it.
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE", "SLURM_NTASKS"})
    if (const char* s = std::getenv(v); s && std::atoi(s) > 1) return true;
  return false;
}

#ifdef EPC_WITH_MPI

bool built_with_mpi() {
  return true;
}

namespace {

// Message tags. Rank 0 -> ranks: kWork (trajectory items; none: the build is over),
// kRestart (restart flights), kDatabase (the database of the replays that follow),
// kReplay (trajectories of a replay set), kStop (answer and fly nothing more). Ranks ->
// rank 0: kResult (the items' bytes), kAlive (the answer to kStop, or sent unasked once a
// signal reached the rank).
constexpr int kWork = 1, kResult = 2, kRestart = 3, kDatabase = 4, kReplay = 5, kStop = 6,
              kAlive = 7;

// A result message: header, then per item its bytes, each behind its length.
struct ResultHeader {
  std::int32_t count = 0;
  std::int32_t cancelled = 0;
  double busy_seconds = 0.0;
};

// The head of a kDatabase message (the database's bytes follow) and a kReplay message.
struct ReplayHead {
  std::int32_t set = 0, generation = 0, first = 0, count = 0;
};

void put(std::string& out, const void* p, std::size_t n) {
  out.append(static_cast<const char*>(p), n);
}

bool take(const std::string& in, std::size_t& at, void* p, std::size_t n) {
  if (in.size() - at < n) return false;
  std::memcpy(p, in.data() + at, n);
  at += n;
  return true;
}

void send_bytes(int to, int tag, const void* p, std::size_t n) {
  PMPI_Send(const_cast<void*>(p), static_cast<int>(n), MPI_BYTE, to, tag, MPI_COMM_WORLD);
}

void send_items(int to, const std::vector<std::int32_t>& items) {
  send_bytes(to, kWork, items.data(), items.size() * sizeof(std::int32_t));
}

// A message waiting from `from` (MPI_ANY_SOURCE) with `tag` (MPI_ANY_TAG), received whole.
bool receive(int from, int tag, std::string& msg, MPI_Status& st) {
  int ready = 0;
  PMPI_Iprobe(from, tag, MPI_COMM_WORLD, &ready, &st);
  if (!ready) return false;
  int bytes = 0;
  PMPI_Get_count(&st, MPI_BYTE, &bytes);
  msg.assign(static_cast<std::size_t>(bytes), '\0');
  PMPI_Recv(msg.data(), bytes, MPI_BYTE, st.MPI_SOURCE, st.MPI_TAG, MPI_COMM_WORLD,
            MPI_STATUS_IGNORE);
  return true;
}

void pause_briefly() {
  std::this_thread::sleep_for(std::chrono::milliseconds(1));
}

std::string rank_list(const std::vector<int>& ranks) {
  std::string s;
  for (std::size_t i = 0; i < ranks.size(); ++i)
    s += (i == 0 ? "" : i + 1 == ranks.size() ? " and " : ", ") + std::to_string(ranks[i]);
  return s;
}

}  // namespace

RankSession::RankSession() {
  int provided = 0;
  PMPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
  PMPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  PMPI_Comm_size(MPI_COMM_WORLD, &size_);
  // A rank that is gone makes a send fail instead of ending this one: rank 0 then still
  // names it and leaves the checkpoint (account_for_ranks).
  PMPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_RETURN);
  busy_.assign(static_cast<std::size_t>(size_), 0.0);
  bytes_.assign(static_cast<std::size_t>(size_), 0.0);
  generation_sent_.assign(static_cast<std::size_t>(size_), -1);
}

RankSession::~RankSession() {
  // A job one of whose ranks failed (died, was killed or interrupted) ends here, all of it:
  // rank 0 has printed the error and written the checkpoint, and the other ranks, still in a
  // flight or gone, would keep MPI_Finalize waiting.
  if (rank_ == 0 && size_ > 1 && !failure_.empty()) PMPI_Abort(MPI_COMM_WORLD, 1);
  if (rank_ == 0) release_workers();
  PMPI_Finalize();
}

void RankSession::release_workers() {
  if (released_ || rank_ != 0) return;
  released_ = true;
  for (int w = 1; w < size_; ++w) send_items(w, {});
}

std::string RankSession::account_for_ranks(bool signalled_here, double grace_s) {
  if (rank_ != 0 || size_ <= 1 || accounted_) return failure_;
  accounted_ = true;
  const char stop = 0;
  for (int w = 1; w < size_; ++w) {
    MPI_Request req;
    PMPI_Isend(&stop, 1, MPI_BYTE, w, kStop, MPI_COMM_WORLD, &req);
    PMPI_Request_free(&req);
  }
  std::vector<char> answered(static_cast<std::size_t>(size_), 0);
  std::vector<int> interrupted;
  int waiting = size_ - 1;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(grace_s);
  std::string msg;
  while (waiting > 0 && std::chrono::steady_clock::now() < deadline) {
    MPI_Status st;
    if (!receive(MPI_ANY_SOURCE, MPI_ANY_TAG, msg, st)) {
      pause_briefly();
      continue;
    }
    // Any message shows the rank alive; results in flight are of no use any more.
    char& a = answered[static_cast<std::size_t>(st.MPI_SOURCE)];
    if (!a) --waiting;
    a = 1;
    if (st.MPI_TAG == kAlive && !msg.empty() && msg[0] != 0 &&
        std::find(interrupted.begin(), interrupted.end(), st.MPI_SOURCE) == interrupted.end())
      interrupted.push_back(st.MPI_SOURCE);
  }
  std::vector<int> silent;
  for (int w = 1; w < size_; ++w)
    if (!answered[static_cast<std::size_t>(w)]) silent.push_back(w);
  if (!silent.empty()) {
    failure_ = std::string(silent.size() > 1 ? "ranks " : "rank ") + rank_list(silent) + " of " +
               std::to_string(size_) + " stopped answering: " +
               (silent.size() > 1 ? "they died or were killed" : "it died or was killed") +
               " (the launcher then ends the job)";
  } else if (signalled_here) {
    // The signal reached the whole job (the ranks' interrupted batches follow from it).
    failure_.clear();
  } else if (failure_.empty() && !interrupted.empty()) {
    std::sort(interrupted.begin(), interrupted.end());
    failure_ = std::string(interrupted.size() > 1 ? "ranks " : "rank ") + rank_list(interrupted) +
               " of " + std::to_string(size_) + " received a signal";
  }
  return failure_;
}

bool RankSession::spread(int n, int chunk, const std::function<void(int, int, int)>& send,
                         const std::function<bool(int, const std::string&)>& accept,
                         std::atomic<bool>* cancel, double* received) {
  const auto t0 = std::chrono::steady_clock::now();
  struct Waited {  // rank 0's time in here, however it returns
    std::chrono::steady_clock::time_point t0;
    double& total;
    ~Waited() {
      total += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
  } waited{t0, wait_seconds_};
  // Positions of what each rank is flying now.
  std::vector<std::vector<int>> given(static_cast<std::size_t>(size_));
  int next = 0, outstanding = 0;
  bool failed = false;
  auto hand_out = [&](int w) {
    if (next >= n || failed || (cancel && cancel->load())) return;
    auto& g = given[static_cast<std::size_t>(w)];
    g.clear();
    const int count = std::min(chunk, n - next);
    for (int k = 0; k < count; ++k) g.push_back(next + k);
    send(w, next, count);
    next += count;
    ++outstanding;
  };
  for (int w = 1; w < size_; ++w) hand_out(w);
  std::string msg;
  while (outstanding > 0) {
    MPI_Status st;
    // Polled, so that a signal on this rank is seen while the others fly: the answers still
    // out are then left to account_for_ranks().
    if (!receive(MPI_ANY_SOURCE, kResult, msg, st)) {
      if (cancel && cancel->load()) return false;
      pause_briefly();
      continue;
    }
    --outstanding;
    const int w = st.MPI_SOURCE;
    const auto& g = given[static_cast<std::size_t>(w)];
    bytes_[static_cast<std::size_t>(w)] += static_cast<double>(msg.size());
    if (received) *received += static_cast<double>(msg.size());
    std::size_t at = 0;
    ResultHeader h;
    bool ok =
        take(msg, at, &h, sizeof h) && h.cancelled == 0 && h.count == static_cast<int>(g.size());
    busy_[static_cast<std::size_t>(w)] += h.busy_seconds;
    for (int k = 0; ok && k < h.count; ++k) {
      std::uint64_t len = 0;
      ok = take(msg, at, &len, sizeof len) && len <= msg.size() - at &&
           accept(g[static_cast<std::size_t>(k)], msg.substr(at, len));
      at += len;
    }
    if (!ok && !failed) {
      failed = true;
      if (failure_.empty())
        failure_ = "rank " + std::to_string(w) + " of " + std::to_string(size_) +
                   (h.cancelled ? " was interrupted" : " sent results that do not decode") +
                   "; nothing of its batch is merged";
      // The build stops as on a signal: its checkpoint, then the failure (build.cpp).
      if (cancel) cancel->store(true);
    }
    hand_out(w);
  }
  return !failed && !(cancel && cancel->load());
}

compiler::BatchFlier RankSession::coordinator(const DatabaseData& base, int chunk,
                                              std::atomic<bool>* cancel) {
  return [this, base, chunk, cancel](const std::vector<int>& items,
                                     std::vector<compiler::FlightExperience>& out) {
    auto send = [&](int w, int first, int count) {
      std::vector<std::int32_t> msg(items.begin() + first, items.begin() + first + count);
      send_items(w, msg);
    };
    std::vector<std::optional<compiler::FlightExperience>> got(items.size());
    auto accept = [&](int pos, const std::string& bytes) {
      compiler::FlightExperience f;
      if (!compiler::decode_flight(bytes, base, f)) return false;
      got[static_cast<std::size_t>(pos)] = std::move(f);
      return true;
    };
    if (!spread(static_cast<int>(items.size()), chunk, send, accept, cancel)) return false;
    out.clear();
    for (auto& f : got) out.push_back(std::move(*f));
    return true;
  };
}

compiler::RestartBatchFlier RankSession::restart_coordinator(const DatabaseData& base, int chunk,
                                                             std::atomic<bool>* cancel) {
  return [this, base, chunk, cancel](const std::vector<compiler::RestartFlight>& flights,
                                     std::vector<compiler::FlightExperience>& out) {
    auto send = [&](int w, int first, int count) {
      send_bytes(w, kRestart, flights.data() + first,
                 static_cast<std::size_t>(count) * sizeof(compiler::RestartFlight));
    };
    std::vector<std::optional<compiler::FlightExperience>> got(flights.size());
    auto accept = [&](int pos, const std::string& bytes) {
      compiler::FlightExperience f;
      if (!compiler::decode_flight(bytes, base, f)) return false;
      got[static_cast<std::size_t>(pos)] = std::move(f);
      return true;
    };
    if (!spread(static_cast<int>(flights.size()), chunk, send, accept, cancel)) return false;
    out.clear();
    for (auto& f : got) out.push_back(std::move(*f));
    return true;
  };
}

compiler::RemoteReplay RankSession::replay_coordinator(ReplaySetId set, int count, int chunk,
                                                       std::atomic<bool>* cancel) {
  return [this, set, count, chunk, cancel](const DatabaseData& db,
                                           std::vector<compiler::FlightSummary>& out) {
    const int generation = ++generation_;
    // The database goes once to each rank, before the first trajectories it flies under it.
    std::string head_and_db;
    ReplayHead head;
    head.set = set;
    head.generation = generation;
    put(head_and_db, &head, sizeof head);
    head_and_db += compiler::encode_database(db);
    auto send = [&](int w, int first, int n) {
      int& sent = generation_sent_[static_cast<std::size_t>(w)];
      if (sent != generation) {
        send_bytes(w, kDatabase, head_and_db.data(), head_and_db.size());
        traffic_.database_bytes += static_cast<double>(head_and_db.size());
        sent = generation;
      }
      ReplayHead r = head;
      r.first = first;
      r.count = n;
      send_bytes(w, kReplay, &r, sizeof r);
    };
    std::vector<std::optional<compiler::FlightSummary>> got(static_cast<std::size_t>(count));
    auto accept = [&](int pos, const std::string& bytes) {
      compiler::FlightSummary f;
      if (!compiler::decode_summary(bytes, f)) return false;
      got[static_cast<std::size_t>(pos)] = std::move(f);
      return true;
    };
    ++traffic_.replays;
    if (!spread(count, chunk, send, accept, cancel, &traffic_.figure_bytes)) return false;
    traffic_.flights += count;
    out.clear();
    for (auto& f : got) out.push_back(std::move(*f));
    return true;
  };
}

int RankSession::serve(const compiler::Exploration& ex, const compiler::RestartFlier* restarts,
                       const std::vector<const compiler::ReplaySet*>& sets,
                       const DatabaseData& base, int threads, const std::atomic<bool>* cancel) {
  std::vector<std::unique_ptr<compiler::ExperienceFlier>> fliers;
  // The database of the replays, as rank 0 sent it last.
  std::unique_ptr<Database> db;
  int db_set = -1, db_generation = -1;
  // Flights stop at their next tick once this is set: a signal here, or kStop from rank 0.
  std::atomic<bool> stop{false};
  bool said_alive = false;
  auto alive = [&](bool interrupted) {
    if (said_alive) return;
    said_alive = true;
    const char flag = interrupted ? 1 : 0;
    send_bytes(0, kAlive, &flag, 1);
  };
  auto on_stop = [&]() {
    char c = 0;
    PMPI_Recv(&c, 1, MPI_BYTE, 0, kStop, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    stop.store(true);
    alive(cancel && cancel->load());
  };
  // While flights run, on this (the MPI) thread: signals and kStop.
  auto watch = [&]() {
    if (cancel && cancel->load()) {
      stop.store(true);
      alive(true);
    }
    int ready = 0;
    MPI_Status st;
    PMPI_Iprobe(0, kStop, MPI_COMM_WORLD, &ready, &st);
    if (ready) on_stop();
  };
  std::string in;
  for (;;) {
    MPI_Status st;
    if (cancel && cancel->load()) {
      stop.store(true);
      alive(true);
    }
    // Polled rather than a blocking probe, which would spin a core while rank 0 works alone.
    int ready = 0;
    PMPI_Iprobe(0, MPI_ANY_TAG, MPI_COMM_WORLD, &ready, &st);
    if (!ready) {
      pause_briefly();
      continue;
    }
    if (st.MPI_TAG == kStop) {
      on_stop();
      continue;
    }
    receive(0, st.MPI_TAG, in, st);
    const int tag = st.MPI_TAG;
    if (tag == kDatabase) {
      ReplayHead h;
      std::size_t at = 0;
      DatabaseData data;
      std::string error = "it does not decode";
      if (take(in, at, &h, sizeof h) && compiler::decode_database(in.substr(at), base, data)) {
        db = Database::create(data, &error);
        db_set = h.set;
        db_generation = h.generation;
      } else {
        db.reset();
      }
      if (!db) {
        std::fprintf(stderr, "epc build: rank %d: the database of a replay does not load: %s\n",
                     rank_, error.c_str());
        return 1;
      }
      continue;
    }
    ReplayHead replay;
    const compiler::ReplaySet* set = nullptr;
    if (tag == kReplay) {
      std::size_t at = 0;
      if (!take(in, at, &replay, sizeof replay) || replay.set < 0 ||
          replay.set >= static_cast<int>(sets.size()) ||
          !(set = sets[static_cast<std::size_t>(replay.set)]) || replay.set != db_set ||
          replay.generation != db_generation || replay.first < 0 || replay.count < 0 ||
          replay.first > set->source.count - replay.count) {
        std::fprintf(stderr,
                     "epc build: rank %d: a replay of a set this rank does not have, or "
                     "without its database\n",
                     rank_);
        return 1;
      }
    }
    const bool restart = tag == kRestart;
    const std::size_t unit = restart ? sizeof(compiler::RestartFlight) : sizeof(std::int32_t);
    const int n = tag == kReplay ? replay.count : static_cast<int>(in.size() / unit);
    if (tag == kWork && n == 0) return 0;
    if (restart && !restarts) {
      std::fprintf(stderr, "epc build: rank %d: restart flights without a refinement\n", rank_);
      return 1;
    }
    const auto t0 = std::chrono::steady_clock::now();
    const int workers = std::max(1, std::min(threads, n));
    while (tag != kReplay && static_cast<int>(fliers.size()) < workers)
      fliers.push_back(std::make_unique<compiler::ExperienceFlier>(base));
    std::vector<std::string> encoded(static_cast<std::size_t>(n));
    std::exception_ptr error;
    // The flights on threads of their own; this thread keeps watching for kStop.
    std::atomic<bool> done{false};
    std::thread flying([&]() {
      try {
        if (tag == kReplay) {
          const std::vector<compiler::FlightSummary> flown =
              compiler::fly_summaries(*db, *set, replay.first, replay.count, threads);
          for (int k = 0; k < n; ++k)
            encoded[static_cast<std::size_t>(k)] =
                compiler::encode_summary(flown[static_cast<std::size_t>(k)]);
        } else {
          compiler::parallel_for(n, workers, [&](int k, int w) {
            compiler::ExperienceFlier& flier = *fliers[static_cast<std::size_t>(w)];
            if (restart) {
              compiler::RestartFlight r;
              std::memcpy(&r, in.data() + static_cast<std::size_t>(k) * unit, unit);
              encoded[static_cast<std::size_t>(k)] =
                  compiler::encode_flight(restarts->fly(r, flier, &stop));
            } else {
              std::int32_t item = 0;
              std::memcpy(&item, in.data() + static_cast<std::size_t>(k) * unit, unit);
              encoded[static_cast<std::size_t>(k)] =
                  compiler::encode_flight(ex.fly_item(item, flier, &stop));
            }
          });
        }
      } catch (...) {
        error = std::current_exception();
      }
      done.store(true);
    });
    while (!done.load()) {
      watch();
      pause_briefly();
    }
    flying.join();
    if (error) std::rethrow_exception(error);
    ResultHeader h;
    h.count = n;
    // A replay is complete even when stopped (it has no stopping point).
    h.cancelled = tag != kReplay && stop.load() ? 1 : 0;
    h.busy_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::string msg;
    put(msg, &h, sizeof h);
    for (const std::string& e : encoded) {
      const std::uint64_t len = e.size();
      put(msg, &len, sizeof len);
      msg += e;
    }
    send_bytes(0, kResult, msg.data(), msg.size());
  }
}

#else  // EPC_WITH_MPI

bool built_with_mpi() {
  return false;
}
RankSession::RankSession() = default;
RankSession::~RankSession() = default;
void RankSession::release_workers() {}
compiler::BatchFlier RankSession::coordinator(const DatabaseData&, int, std::atomic<bool>*) {
  return {};
}
compiler::RestartBatchFlier RankSession::restart_coordinator(const DatabaseData&, int,
                                                             std::atomic<bool>*) {
  return {};
}
compiler::RemoteReplay RankSession::replay_coordinator(ReplaySetId, int, int, std::atomic<bool>*) {
  return {};
}
std::string RankSession::account_for_ranks(bool, double) {
  return {};
}
bool RankSession::spread(int, int, const std::function<void(int, int, int)>&,
                         const std::function<bool(int, const std::string&)>&, std::atomic<bool>*,
                         double*) {
  return false;
}
int RankSession::serve(const compiler::Exploration&, const compiler::RestartFlier*,
                       const std::vector<const compiler::ReplaySet*>&, const DatabaseData&, int,
                       const std::atomic<bool>*) {
  return 1;
}

#endif  // EPC_WITH_MPI

}  // namespace epc::cli
