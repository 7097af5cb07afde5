#include "epc/compiler/report/markov.hpp"

#include <umfpack.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace epc::compiler {

namespace {

using Long = SuiteSparse_long;

// P of one table in row-compressed form (report section 3.1: Phi-bar, Phi row-normalized),
// plus the flight ends: row j moves along Phi with probability out_j / (out_j + ends_j) and
// restarts from q with probability restart[j] = ends_j / (out_j + ends_j), where
// ends_j = max(0, visits_j - out_j) counts the ticks of j that had no successor (the last
// tick of a flight: DatabaseBuilder counts a visit for every tick and a transition for
// every tick but a flight's first). A dead end (out_j = 0) always restarts.
struct Chain {
  int n = 0;
  std::vector<int64_t> start{0};  // (n + 1)
  std::vector<int> to;
  std::vector<double> p;        // Phi part of P
  std::vector<double> restart;  // (n)
  std::vector<double> q;        // (n) restart (cold-start) distribution
  std::vector<int> support;     // q > 0, ascending
};

Chain build_chain(const ControllerTableData& tb, int n) {
  Chain c;
  c.n = n;
  const std::size_t m = std::min({tb.phi_from.size(), tb.phi_to.size(), tb.phi_count.size()});
  auto valid = [&](std::size_t k) {
    return tb.phi_from[k] >= 0 && tb.phi_from[k] < n && tb.phi_to[k] >= 0 && tb.phi_to[k] < n &&
           tb.phi_count[k] > 0;
  };
  const bool has_visits = tb.visits.size() == static_cast<std::size_t>(n);
  auto visits = [&](int i) {
    return has_visits
               ? static_cast<double>(std::max<int64_t>(0, tb.visits[static_cast<std::size_t>(i)]))
               : 0.0;
  };
  std::vector<int64_t> count(static_cast<std::size_t>(n) + 1, 0);
  std::vector<double> out(static_cast<std::size_t>(n), 0.0);
  for (std::size_t k = 0; k < m; ++k) {
    if (!valid(k)) continue;
    ++count[static_cast<std::size_t>(tb.phi_from[k]) + 1];
    out[static_cast<std::size_t>(tb.phi_from[k])] += static_cast<double>(tb.phi_count[k]);
  }
  std::partial_sum(count.begin(), count.end(), count.begin());
  c.start = count;
  c.to.resize(static_cast<std::size_t>(c.start.back()));
  c.p.resize(c.to.size());
  c.restart.assign(static_cast<std::size_t>(n), 1.0);
  std::vector<double> total(static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j) {
    const auto uj = static_cast<std::size_t>(j);
    total[uj] = std::max(out[uj], visits(j));
    if (out[uj] > 0) c.restart[uj] = (total[uj] - out[uj]) / total[uj];
  }
  std::vector<int64_t> fill(c.start.begin(), c.start.end() - 1);
  for (std::size_t k = 0; k < m; ++k) {
    if (!valid(k)) continue;
    const auto j = static_cast<std::size_t>(tb.phi_from[k]);
    const auto e = static_cast<std::size_t>(fill[j]++);
    c.to[e] = tb.phi_to[k];
    c.p[e] = static_cast<double>(tb.phi_count[k]) / total[j];
  }
  double sum = 0;
  for (int i = 0; i < n; ++i) sum += visits(i);
  c.q.assign(static_cast<std::size_t>(n), 0.0);
  for (int i = 0; i < n; ++i) {
    c.q[static_cast<std::size_t>(i)] = sum > 0 ? visits(i) / sum : 1.0 / n;
    if (c.q[static_cast<std::size_t>(i)] > 0) c.support.push_back(i);
  }
  return c;
}

// Strongly connected components of P's graph (Tarjan, iterative: tables can be large).
// Node n is a virtual restart node: a controller that can restart leads to it and it leads
// to q's support, so restarts cost O(n) edges instead of O(n^2), and reachability between
// controllers is that of P. Returns per node its component, or -1 - component where the
// component is not closed (some edge leaves it).
std::vector<int> components(const Chain& c) {
  const int N = c.n + 1;
  auto degree = [&](int v) -> int64_t {
    if (v == c.n) return static_cast<int64_t>(c.support.size());
    return c.start[v + 1] - c.start[v] + (c.restart[static_cast<std::size_t>(v)] > 0 ? 1 : 0);
  };
  auto successor = [&](int v, int64_t k) {
    if (v == c.n) return c.support[static_cast<std::size_t>(k)];
    return c.start[v] + k < c.start[v + 1] ? c.to[static_cast<std::size_t>(c.start[v] + k)] : c.n;
  };
  std::vector<int> index(static_cast<std::size_t>(N), -1), low(static_cast<std::size_t>(N));
  std::vector<int> comp(static_cast<std::size_t>(N), -1), stack;
  std::vector<char> on_stack(static_cast<std::size_t>(N), 0);
  struct Frame {
    int v;
    int64_t next;
  };
  std::vector<Frame> frames;
  int counter = 0, count = 0;
  auto open = [&](int v) {
    index[static_cast<std::size_t>(v)] = low[static_cast<std::size_t>(v)] = counter++;
    stack.push_back(v);
    on_stack[static_cast<std::size_t>(v)] = 1;
    frames.push_back({v, 0});
  };
  for (int s = 0; s < N; ++s) {
    if (index[static_cast<std::size_t>(s)] >= 0) continue;
    open(s);
    while (!frames.empty()) {
      const int v = frames.back().v;
      if (frames.back().next < degree(v)) {
        const int w = successor(v, frames.back().next++);
        if (index[static_cast<std::size_t>(w)] < 0)
          open(w);
        else if (on_stack[static_cast<std::size_t>(w)])
          low[static_cast<std::size_t>(v)] =
              std::min(low[static_cast<std::size_t>(v)], index[static_cast<std::size_t>(w)]);
        continue;
      }
      frames.pop_back();
      if (!frames.empty()) {
        const auto u = static_cast<std::size_t>(frames.back().v);
        low[u] = std::min(low[u], low[static_cast<std::size_t>(v)]);
      }
      if (low[static_cast<std::size_t>(v)] != index[static_cast<std::size_t>(v)]) continue;
      int w = -1;
      do {
        w = stack.back();
        stack.pop_back();
        on_stack[static_cast<std::size_t>(w)] = 0;
        comp[static_cast<std::size_t>(w)] = count;
      } while (w != v);
      ++count;
    }
  }
  std::vector<char> closed(static_cast<std::size_t>(count), 1);
  for (int v = 0; v < N; ++v)
    for (int64_t k = 0; k < degree(v); ++k)
      if (comp[static_cast<std::size_t>(successor(v, k))] != comp[static_cast<std::size_t>(v)])
        closed[static_cast<std::size_t>(comp[static_cast<std::size_t>(v)])] = 0;
  for (int& x : comp)
    if (!closed[static_cast<std::size_t>(x)]) x = -1 - x;
  return comp;
}

// A x = b for a square sparse A given as triplets (duplicates are summed). False when
// UMFPACK fails or finds A singular.
bool sparse_solve(Long n, const std::vector<Long>& ti, const std::vector<Long>& tj,
                  const std::vector<double>& tx, const std::vector<double>& b,
                  std::vector<double>& x) {
  const auto nz = static_cast<Long>(tx.size());
  std::vector<Long> ap(static_cast<std::size_t>(n) + 1), ai(static_cast<std::size_t>(nz));
  std::vector<double> ax(static_cast<std::size_t>(nz));
  if (umfpack_dl_triplet_to_col(n, n, nz, ti.data(), tj.data(), tx.data(), ap.data(), ai.data(),
                                ax.data(), nullptr) != UMFPACK_OK)
    return false;
  void* symbolic = nullptr;
  void* numeric = nullptr;
  bool ok = umfpack_dl_symbolic(n, n, ap.data(), ai.data(), ax.data(), &symbolic, nullptr,
                                nullptr) == UMFPACK_OK;
  ok = ok && umfpack_dl_numeric(ap.data(), ai.data(), ax.data(), symbolic, &numeric, nullptr,
                                nullptr) == UMFPACK_OK;
  x.assign(static_cast<std::size_t>(n), 0.0);
  ok = ok && umfpack_dl_solve(UMFPACK_A, ap.data(), ai.data(), ax.data(), x.data(), b.data(),
                              numeric, nullptr, nullptr) == UMFPACK_OK;
  if (symbolic) umfpack_dl_free_symbolic(&symbolic);
  if (numeric) umfpack_dl_free_numeric(&numeric);
  return ok;
}

// z = (I - Q')^-1 b over the controllers with local[i] >= 0 (numbered 0..size-1), Q the
// Phi part of P among them without the transitions into `renewal` controllers. Every system
// here has this form: expected visits until the chain renews (restarts, or returns to a
// chosen controller), which keeps the matrix as sparse as Phi, with no dense restart row
// or normalization row to fill the LU (a dense row made a 20000-controller table take
// seconds), and a nonsingular M-matrix since every controller reaches the renewal.
bool renewal_solve(const Chain& c, const std::vector<Long>& local, Long size,
                   const std::vector<char>& renewal, const std::vector<double>& b,
                   std::vector<double>& z) {
  std::vector<Long> ti, tj;
  std::vector<double> tx;
  for (int j = 0; j < c.n; ++j) {
    const Long lj = local[static_cast<std::size_t>(j)];
    if (lj < 0) continue;
    ti.push_back(lj), tj.push_back(lj), tx.push_back(1.0);
    for (int64_t e = c.start[j]; e < c.start[j + 1]; ++e) {
      const int i = c.to[static_cast<std::size_t>(e)];
      const Long li = local[static_cast<std::size_t>(i)];
      if (li >= 0 && !renewal[static_cast<std::size_t>(i)])
        ti.push_back(li), tj.push_back(lj), tx.push_back(-c.p[static_cast<std::size_t>(e)]);
    }
  }
  return sparse_solve(size, ti, tj, tx, b, z);
}

// a_C: the probability that the chain started from q ends in closed class C. With y the
// expected visits of the transient controllers before absorption, a_C = q(C) + y' P_TC 1
// + (restart flux of y) q(C). Restarts inside T only rescale y and the restart flux by a
// common factor (each restart begins the same as the start), so y is solved without them
// and a is normalized.
bool absorption(const Chain& c, const std::vector<int>& cls, int classes, std::vector<double>& a) {
  std::vector<Long> local(static_cast<std::size_t>(c.n), -1);
  Long T = 0;
  for (int i = 0; i < c.n; ++i)
    if (cls[static_cast<std::size_t>(i)] < 0) local[static_cast<std::size_t>(i)] = T++;
  std::vector<double> y, b(static_cast<std::size_t>(T));
  for (int i = 0; i < c.n; ++i)
    if (local[static_cast<std::size_t>(i)] >= 0)
      b[static_cast<std::size_t>(local[static_cast<std::size_t>(i)])] =
          c.q[static_cast<std::size_t>(i)];
  if (T > 0 &&
      !renewal_solve(c, local, T, std::vector<char>(static_cast<std::size_t>(c.n), 0), b, y))
    return false;
  a.assign(static_cast<std::size_t>(classes), 0.0);
  for (int i = 0; i < c.n; ++i) {
    const int k = cls[static_cast<std::size_t>(i)];
    if (k >= 0) a[static_cast<std::size_t>(k)] += c.q[static_cast<std::size_t>(i)];
  }
  for (int t = 0; t < c.n; ++t) {
    const Long lt = local[static_cast<std::size_t>(t)];
    if (lt < 0) continue;
    for (int64_t e = c.start[t]; e < c.start[t + 1]; ++e) {
      const int k = cls[static_cast<std::size_t>(c.to[static_cast<std::size_t>(e)])];
      if (k >= 0)
        a[static_cast<std::size_t>(k)] +=
            y[static_cast<std::size_t>(lt)] * c.p[static_cast<std::size_t>(e)];
    }
  }
  const double total = std::accumulate(a.begin(), a.end(), 0.0);
  if (!(total > 0) || !std::isfinite(total)) return false;
  for (double& v : a) v /= total;
  return true;
}

// pi on the closed classes by renewal: the class that restarts (it holds every controller
// that can restart, and q's support) counts expected visits between restarts, x = (I - Q')^-1
// q with the restart part of P left out; any other class counts visits between returns to
// its first controller r, with the transitions into r left out and b = e_r. Either count is
// proportional to the class's stationary distribution (renewal-reward); each is scaled to sum a_C.
bool stationary(const Chain& c, const std::vector<int>& cls, const std::vector<int>& first,
                const std::vector<double>& a, std::vector<double>& pi) {
  const std::size_t classes = first.size();
  std::vector<char> restarts(classes, 0);
  for (int j = 0; j < c.n; ++j)
    if (cls[static_cast<std::size_t>(j)] >= 0 && c.restart[static_cast<std::size_t>(j)] > 0)
      restarts[static_cast<std::size_t>(cls[static_cast<std::size_t>(j)])] = 1;
  std::vector<Long> local(static_cast<std::size_t>(c.n), -1);
  std::vector<char> renewal(static_cast<std::size_t>(c.n), 0);
  Long R = 0;
  for (int i = 0; i < c.n; ++i)
    if (cls[static_cast<std::size_t>(i)] >= 0) local[static_cast<std::size_t>(i)] = R++;
  std::vector<double> b(static_cast<std::size_t>(R), 0.0);
  for (int i = 0; i < c.n; ++i) {
    const int k = cls[static_cast<std::size_t>(i)];
    if (k < 0) continue;
    const auto li = static_cast<std::size_t>(local[static_cast<std::size_t>(i)]);
    if (restarts[static_cast<std::size_t>(k)]) {
      b[li] = c.q[static_cast<std::size_t>(i)];
    } else if (first[static_cast<std::size_t>(k)] == i) {
      b[li] = 1.0;
      renewal[static_cast<std::size_t>(i)] = 1;
    }
  }
  std::vector<double> x;
  if (R > 0 && !renewal_solve(c, local, R, renewal, b, x)) return false;
  std::vector<double> mass(classes, 0.0);
  for (int i = 0; i < c.n; ++i) {
    const Long li = local[static_cast<std::size_t>(i)];
    if (li < 0) continue;
    // Round-off can leave -1e-17 on a controller of tiny mass; a probability is >= 0.
    x[static_cast<std::size_t>(li)] = std::max(0.0, x[static_cast<std::size_t>(li)]);
    mass[static_cast<std::size_t>(cls[static_cast<std::size_t>(i)])] +=
        x[static_cast<std::size_t>(li)];
  }
  pi.assign(static_cast<std::size_t>(c.n), 0.0);
  for (int i = 0; i < c.n; ++i) {
    const Long li = local[static_cast<std::size_t>(i)];
    if (li < 0) continue;
    const auto k = static_cast<std::size_t>(cls[static_cast<std::size_t>(i)]);
    if (!(mass[k] > 0) || !std::isfinite(mass[k])) return false;
    pi[static_cast<std::size_t>(i)] = a[k] * x[static_cast<std::size_t>(li)] / mass[k];
  }
  return true;
}

double residual_l1(const Chain& c, const std::vector<double>& pi) {
  std::vector<double> next(static_cast<std::size_t>(c.n), 0.0);
  double restart = 0;
  for (int j = 0; j < c.n; ++j) {
    restart += pi[static_cast<std::size_t>(j)] * c.restart[static_cast<std::size_t>(j)];
    for (int64_t e = c.start[j]; e < c.start[j + 1]; ++e)
      next[static_cast<std::size_t>(c.to[static_cast<std::size_t>(e)])] +=
          pi[static_cast<std::size_t>(j)] * c.p[static_cast<std::size_t>(e)];
  }
  double r = 0;
  for (int i = 0; i < c.n; ++i)
    r += std::abs(next[static_cast<std::size_t>(i)] + restart * c.q[static_cast<std::size_t>(i)] -
                  pi[static_cast<std::size_t>(i)]);
  return r;
}

// Position of every controller in `order` read as the query reads it: first occurrences of
// valid ids count, the controllers it misses follow in id order.
std::vector<int> positions(const std::vector<int32_t>& order, int n) {
  std::vector<int> pos(static_cast<std::size_t>(n), -1);
  int next = 0;
  for (int32_t o : order)
    if (o >= 0 && o < n && pos[static_cast<std::size_t>(o)] < 0)
      pos[static_cast<std::size_t>(o)] = next++;
  for (int i = 0; i < n; ++i)
    if (pos[static_cast<std::size_t>(i)] < 0) pos[static_cast<std::size_t>(i)] = next++;
  return pos;
}

// Expected candidates per block query from pi (see markov.hpp for the rank rule).
void expected_candidates(const Chain& c, const ControllerTableData& tb,
                         const std::vector<double>& pi, TableChainAnalysis& out) {
  const int n = c.n;
  const std::vector<int> cold = positions(tb.cold_order, n);
  // Database::importance_order: decreasing importance, ties by id.
  std::vector<int32_t> by_importance(static_cast<std::size_t>(n));
  std::iota(by_importance.begin(), by_importance.end(), 0);
  if (tb.importance.size() == static_cast<std::size_t>(n))
    std::stable_sort(by_importance.begin(), by_importance.end(), [&](int x, int y) {
      return tb.importance[static_cast<std::size_t>(x)] >
             tb.importance[static_cast<std::size_t>(y)];
    });
  const std::vector<int> scan = positions(by_importance, n);
  // A restart is a flight's first tick: no previous controller, the cold order alone (for a
  // dead end, Omega(j) is empty and the query does the same).
  double q_cold = 0, q_scan = 0;
  for (int i : c.support) {
    q_cold += c.q[static_cast<std::size_t>(i)] * (cold[static_cast<std::size_t>(i)] + 1);
    q_scan += c.q[static_cast<std::size_t>(i)] * (scan[static_cast<std::size_t>(i)] + 1);
  }
  const bool omega_ok = tb.omega_offsets.size() == static_cast<std::size_t>(n) + 1 &&
                        tb.omega_offsets.front() == 0 &&
                        tb.omega_offsets.back() == static_cast<int64_t>(tb.omega.size()) &&
                        std::is_sorted(tb.omega_offsets.begin(), tb.omega_offsets.end());
  std::vector<int> in_omega(static_cast<std::size_t>(n), -1);  // rank - 1 within Omega(j)
  std::vector<int> omega_j;
  double markov = 0, scanned = 0;
  for (int j = 0; j < n; ++j) {
    const double w = pi[static_cast<std::size_t>(j)];
    if (w == 0) continue;
    omega_j.clear();
    if (omega_ok)
      for (int64_t k = tb.omega_offsets[static_cast<std::size_t>(j)];
           k < tb.omega_offsets[static_cast<std::size_t>(j) + 1]; ++k) {
        const int o = tb.omega[static_cast<std::size_t>(k)];
        if (o < 0 || o >= n || in_omega[static_cast<std::size_t>(o)] >= 0) continue;
        in_omega[static_cast<std::size_t>(o)] = static_cast<int>(omega_j.size());
        omega_j.push_back(o);
      }
    const auto k = static_cast<double>(omega_j.size());
    // Omega(j) first, then the cold order without what Omega(j) already checked.
    auto rank = [&](int i) -> double {
      const auto ui = static_cast<std::size_t>(i);
      if (in_omega[ui] >= 0) return in_omega[ui] + 1;
      int before = 0;
      for (int o : omega_j)
        if (cold[static_cast<std::size_t>(o)] < cold[ui]) ++before;
      return k + cold[ui] + 1 - before;
    };
    double m = 0, s = 0;
    for (int64_t e = c.start[j]; e < c.start[j + 1]; ++e) {
      const int i = c.to[static_cast<std::size_t>(e)];
      m += c.p[static_cast<std::size_t>(e)] * rank(i);
      s += c.p[static_cast<std::size_t>(e)] * (scan[static_cast<std::size_t>(i)] + 1);
    }
    m += c.restart[static_cast<std::size_t>(j)] * q_cold;
    s += c.restart[static_cast<std::size_t>(j)] * q_scan;
    markov += w * m;
    scanned += w * s;
    for (int o : omega_j) in_omega[static_cast<std::size_t>(o)] = -1;
  }
  out.expected_candidates_markov = markov;
  out.expected_candidates_scan = scanned;
}

TableChainAnalysis analyse_table(const ControllerTableData& tb, int t) {
  TableChainAnalysis out;
  out.table = t;
  const int n = static_cast<int>(tb.oriented());
  out.controllers = n;
  if (n <= 0) return out;
  const Chain c = build_chain(tb, n);

  std::vector<char> entered(static_cast<std::size_t>(n), 0);
  for (int j = 0; j < n; ++j)
    for (int64_t e = c.start[j]; e < c.start[j + 1]; ++e)
      if (c.to[static_cast<std::size_t>(e)] != j)
        entered[static_cast<std::size_t>(c.to[static_cast<std::size_t>(e)])] = 1;
  for (int i = 0; i < n; ++i)
    if (!entered[static_cast<std::size_t>(i)]) out.never_entered.push_back(i);

  // Closed classes, numbered by their smallest controller.
  const std::vector<int> comp = components(c);
  std::vector<int> class_of_comp(static_cast<std::size_t>(n) + 1, -1);
  std::vector<int> cls(static_cast<std::size_t>(n), -1);  // class of each controller, -1 transient
  std::vector<int> first;                                 // first controller of each class
  for (int i = 0; i < n; ++i) {
    const int k = comp[static_cast<std::size_t>(i)];
    if (k < 0) {
      out.transient.push_back(i);
      continue;
    }
    int& id = class_of_comp[static_cast<std::size_t>(k)];
    if (id < 0) {
      id = static_cast<int>(first.size());
      first.push_back(i);
      out.recurrent_classes.emplace_back();
    }
    cls[static_cast<std::size_t>(i)] = id;
    out.recurrent_classes[static_cast<std::size_t>(id)].push_back(i);
  }

  std::vector<double> a{1.0};
  const bool ok = (first.size() == 1 || absorption(c, cls, static_cast<int>(first.size()), a)) &&
                  stationary(c, cls, first, a, out.stationary);
  if (!ok) {
    out.stationary.clear();
    out.residual = std::numeric_limits<double>::infinity();
    return out;
  }
  out.residual = residual_l1(c, out.stationary);
  expected_candidates(c, tb, out.stationary, out);
  return out;
}

}  // namespace

ChainAnalysis analyse_chain(const DatabaseData& db) {
  ChainAnalysis out;
  for (std::size_t t = 0; t < db.tables.size(); ++t)
    out.tables.push_back(analyse_table(db.tables[t], static_cast<int>(t)));
  return out;
}

}  // namespace epc::compiler
