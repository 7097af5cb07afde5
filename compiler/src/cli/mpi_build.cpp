#include "mpi_build.hpp"

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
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

constexpr int kWork = 1, kResult = 2, kRestart = 3;

// A result message: header, then per flight its position in the chunk and its bytes.
struct ResultHeader {
  std::int32_t count = 0;
  std::int32_t cancelled = 0;
  double busy_seconds = 0.0;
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

void send_items(int to, const std::vector<std::int32_t>& items) {
  PMPI_Send(items.data(), static_cast<int>(items.size() * sizeof(std::int32_t)), MPI_BYTE, to,
            kWork, MPI_COMM_WORLD);
}

}  // namespace

RankSession::RankSession() {
  int provided = 0;
  PMPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
  PMPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  PMPI_Comm_size(MPI_COMM_WORLD, &size_);
  busy_.assign(static_cast<std::size_t>(size_), 0.0);
  bytes_.assign(static_cast<std::size_t>(size_), 0.0);
}

RankSession::~RankSession() {
  if (rank_ == 0) release_workers();
  PMPI_Finalize();
}

void RankSession::release_workers() {
  if (released_ || rank_ != 0) return;
  released_ = true;
  for (int w = 1; w < size_; ++w) send_items(w, {});
}

bool RankSession::spread(int n, int chunk, const std::function<void(int, int, int)>& send,
                         const DatabaseData& base, std::vector<compiler::FlightExperience>& out,
                         const std::atomic<bool>* cancel) {
  std::vector<std::optional<compiler::FlightExperience>> got(static_cast<std::size_t>(n));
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
  while (outstanding > 0) {
    MPI_Status st;
    int ready = 0;
    // Polled, so that a signal on this rank is seen while the others fly.
    while (!ready) {
      PMPI_Iprobe(MPI_ANY_SOURCE, kResult, MPI_COMM_WORLD, &ready, &st);
      if (!ready) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    int bytes = 0;
    PMPI_Get_count(&st, MPI_BYTE, &bytes);
    std::string msg(static_cast<std::size_t>(bytes), '\0');
    PMPI_Recv(msg.data(), bytes, MPI_BYTE, st.MPI_SOURCE, kResult, MPI_COMM_WORLD,
              MPI_STATUS_IGNORE);
    --outstanding;
    const int w = st.MPI_SOURCE;
    const auto& g = given[static_cast<std::size_t>(w)];
    bytes_[static_cast<std::size_t>(w)] += bytes;
    std::size_t at = 0;
    ResultHeader h;
    bool ok =
        take(msg, at, &h, sizeof h) && h.cancelled == 0 && h.count == static_cast<int>(g.size());
    busy_[static_cast<std::size_t>(w)] += h.busy_seconds;
    for (int k = 0; ok && k < h.count; ++k) {
      std::uint64_t len = 0;
      ok = take(msg, at, &len, sizeof len) && len <= msg.size() - at;
      if (!ok) break;
      compiler::FlightExperience f;
      ok = compiler::decode_flight(msg.substr(at, len), base, f);
      at += len;
      got[static_cast<std::size_t>(g[static_cast<std::size_t>(k)])] = std::move(f);
    }
    if (!ok) {
      if (!failed)
        std::fprintf(stderr, "epc build: rank %d %s; nothing of this batch is merged\n", w,
                     h.cancelled ? "was interrupted" : "sent experience that does not decode");
      failed = true;
    }
    hand_out(w);
  }
  if (failed || (cancel && cancel->load())) return false;
  out.clear();
  for (auto& f : got) out.push_back(std::move(*f));
  return true;
}

compiler::BatchFlier RankSession::coordinator(const DatabaseData& base, int chunk,
                                              const std::atomic<bool>* cancel) {
  return [this, base, chunk, cancel](const std::vector<int>& items,
                                     std::vector<compiler::FlightExperience>& out) {
    auto send = [&](int w, int first, int count) {
      std::vector<std::int32_t> msg(items.begin() + first, items.begin() + first + count);
      send_items(w, msg);
    };
    return spread(static_cast<int>(items.size()), chunk, send, base, out, cancel);
  };
}

compiler::RestartBatchFlier RankSession::restart_coordinator(const DatabaseData& base, int chunk,
                                                             const std::atomic<bool>* cancel) {
  return [this, base, chunk, cancel](const std::vector<compiler::RestartFlight>& flights,
                                     std::vector<compiler::FlightExperience>& out) {
    auto send = [&](int w, int first, int count) {
      PMPI_Send(flights.data() + first, count * static_cast<int>(sizeof(compiler::RestartFlight)),
                MPI_BYTE, w, kRestart, MPI_COMM_WORLD);
    };
    return spread(static_cast<int>(flights.size()), chunk, send, base, out, cancel);
  };
}

int RankSession::serve(const compiler::Exploration& ex, const compiler::RestartFlier* restarts,
                       const DatabaseData& base, int threads, const std::atomic<bool>* cancel) {
  std::vector<std::unique_ptr<compiler::ExperienceFlier>> fliers;
  for (;;) {
    MPI_Status st;
    PMPI_Probe(0, MPI_ANY_TAG, MPI_COMM_WORLD, &st);
    int bytes = 0;
    PMPI_Get_count(&st, MPI_BYTE, &bytes);
    std::vector<char> in(static_cast<std::size_t>(bytes));
    PMPI_Recv(in.data(), bytes, MPI_BYTE, 0, st.MPI_TAG, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    const bool restart = st.MPI_TAG == kRestart;
    const std::size_t unit = restart ? sizeof(compiler::RestartFlight) : sizeof(std::int32_t);
    const int n = static_cast<int>(in.size() / unit);
    if (n == 0) return 0;
    if (restart && !restarts) {
      std::fprintf(stderr, "epc build: rank %d: restart flights without a refinement\n", rank_);
      return 1;
    }
    const auto t0 = std::chrono::steady_clock::now();
    const int workers = std::max(1, std::min(threads, n));
    while (static_cast<int>(fliers.size()) < workers)
      fliers.push_back(std::make_unique<compiler::ExperienceFlier>(base));
    std::vector<std::string> encoded(static_cast<std::size_t>(n));
    compiler::parallel_for(n, workers, [&](int k, int w) {
      compiler::ExperienceFlier& flier = *fliers[static_cast<std::size_t>(w)];
      if (restart) {
        compiler::RestartFlight r;
        std::memcpy(&r, in.data() + static_cast<std::size_t>(k) * unit, unit);
        encoded[static_cast<std::size_t>(k)] =
            compiler::encode_flight(restarts->fly(r, flier, cancel));
      } else {
        std::int32_t item = 0;
        std::memcpy(&item, in.data() + static_cast<std::size_t>(k) * unit, unit);
        encoded[static_cast<std::size_t>(k)] =
            compiler::encode_flight(ex.fly_item(item, flier, cancel));
      }
    });
    ResultHeader h;
    h.count = n;
    h.cancelled = cancel && cancel->load() ? 1 : 0;
    h.busy_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::string msg;
    put(msg, &h, sizeof h);
    for (const std::string& e : encoded) {
      const std::uint64_t len = e.size();
      put(msg, &len, sizeof len);
      msg += e;
    }
    PMPI_Send(msg.data(), static_cast<int>(msg.size()), MPI_BYTE, 0, kResult, MPI_COMM_WORLD);
  }
}

#else  // EPC_WITH_MPI

bool built_with_mpi() {
  return false;
}
RankSession::RankSession() = default;
RankSession::~RankSession() = default;
void RankSession::release_workers() {}
compiler::BatchFlier RankSession::coordinator(const DatabaseData&, int, const std::atomic<bool>*) {
  return {};
}
compiler::RestartBatchFlier RankSession::restart_coordinator(const DatabaseData&, int,
                                                             const std::atomic<bool>*) {
  return {};
}
bool RankSession::spread(int, int, const std::function<void(int, int, int)>&, const DatabaseData&,
                         std::vector<compiler::FlightExperience>&, const std::atomic<bool>*) {
  return false;
}
int RankSession::serve(const compiler::Exploration&, const compiler::RestartFlier*,
                       const DatabaseData&, int, const std::atomic<bool>*) {
  return 1;
}

#endif  // EPC_WITH_MPI

}  // namespace epc::cli
