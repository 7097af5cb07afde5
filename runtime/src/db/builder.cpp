#include "epc/db/builder.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

namespace epc {

DatabaseBuilder::DatabaseBuilder(DatabaseData base, bool keep_tables) : data_(std::move(base)) {
  mpc_ = std::make_unique<CondensedMpc>(data_.problem);
  blocks_ = decompose(*mpc_);
  layout_ =
      ParameterLayout{data_.problem.nx, data_.problem.nu, data_.problem.N, mpc_->mx(), mpc_->mu()};
  for (const BlockStructure::Block& b : blocks_.blocks)
    block_qps_.emplace_back(*mpc_, b.vars, b.rows);
  const bool keep = keep_tables && validate_tables(data_, blocks_, layout_).empty();
  if (!keep) {
    data_.tables.assign(blocks_.tables.size(), ControllerTableData{});
    for (std::size_t t = 0; t < blocks_.tables.size(); ++t) {
      const auto& rep = blocks_.blocks[static_cast<std::size_t>(blocks_.tables[t].representative)];
      data_.tables[t].table_rows = static_cast<int32_t>(rep.rows.size());
      data_.tables[t].table_vars = static_cast<int32_t>(rep.vars.size());
      data_.tables[t].mirror.assign(blocks_.tables[t].mirror.begin(),
                                    blocks_.tables[t].mirror.end());
    }
  }
  index_.resize(data_.tables.size());
  phi_.resize(data_.tables.size());
  evict_mark_.assign(data_.tables.size(), 0);
  for (std::size_t t = 0; t < data_.tables.size(); ++t) {
    ControllerTableData& tb = data_.tables[t];
    for (int64_t e = 0; e < tb.entries(); ++e) {
      std::vector<int> rows(
          tb.active_rows.begin() + tb.active_offsets[static_cast<std::size_t>(e)],
          tb.active_rows.begin() + tb.active_offsets[static_cast<std::size_t>(e) + 1]);
      std::sort(rows.begin(), rows.end());
      index_[t][rows] = static_cast<int>(e);
    }
    for (std::size_t i = 0; i < tb.phi_from.size(); ++i)
      phi_[t][{tb.phi_from[i], tb.phi_to[i]}] += tb.phi_count[i];
    evict_mark_[t] = tb.entries();
  }
  previous_.assign(blocks_.blocks.size(), -1);
  row_to_local_.assign(static_cast<std::size_t>(mpc_->m()), -1);
  row_to_block_.assign(static_cast<std::size_t>(mpc_->m()), -1);
  for (std::size_t b = 0; b < blocks_.blocks.size(); ++b)
    for (std::size_t i = 0; i < blocks_.blocks[b].rows.size(); ++i) {
      row_to_local_[static_cast<std::size_t>(blocks_.blocks[b].rows[i])] = static_cast<int>(i);
      row_to_block_[static_cast<std::size_t>(blocks_.blocks[b].rows[i])] = static_cast<int>(b);
    }
}

void DatabaseBuilder::break_chain() {
  std::fill(previous_.begin(), previous_.end(), -1);
}

int DatabaseBuilder::controller_for(int b, const std::vector<int>& local_rows,
                                    const MpcParameters& p, bool* added) {
  if (added) *added = false;
  const int t = blocks_.blocks[static_cast<std::size_t>(b)].table;
  ControllerTableData& tb = data_.tables[static_cast<std::size_t>(t)];
  std::vector<int> key = local_rows;
  std::sort(key.begin(), key.end());
  bool mirrored = false;
  if (tb.symmetric()) {
    std::vector<int> mk;
    for (int r : key) mk.push_back(tb.mirror[static_cast<std::size_t>(r)]);
    std::sort(mk.begin(), mk.end());
    if (mk < key) {
      key = mk;
      mirrored = true;
    }
  }
  auto& idx = index_[static_cast<std::size_t>(t)];
  auto it = idx.find(key);
  int entry;
  if (it != idx.end()) {
    entry = it->second;
  } else {
    CompactLaw law;
    if (!law.build(block_qps_[static_cast<std::size_t>(b)], key)) return -1;
    entry = static_cast<int>(tb.entries());
    idx.emplace(key, entry);
    tb.active_rows.insert(tb.active_rows.end(), key.begin(), key.end());
    tb.active_offsets.push_back(static_cast<int64_t>(tb.active_rows.size()));
    tb.matrices.insert(tb.matrices.end(), law.M().data(), law.M().data() + law.M().size());
    tb.matrix_offsets.push_back(static_cast<int64_t>(tb.matrices.size()));
    Vec theta(layout_.theta_size()), g(layout_.bound_size());
    layout_.stack(p, theta, g);
    tb.witness_theta.insert(tb.witness_theta.end(), theta.data(), theta.data() + theta.size());
    tb.witness_bounds.insert(tb.witness_bounds.end(), g.data(), g.data() + g.size());
    tb.witness_block.push_back(b);
    tb.witness_mirrored.push_back(mirrored ? 1 : 0);
    const int per = tb.symmetric() ? 2 : 1;
    tb.visits.resize(tb.visits.size() + static_cast<std::size_t>(per), 0);
    tb.importance.resize(tb.importance.size() + static_cast<std::size_t>(per), 0.0);
    if (added) *added = true;
  }
  return tb.symmetric() ? 2 * entry + (mirrored ? 1 : 0) : entry;
}

int DatabaseBuilder::observe(const MpcParameters& p, IndexSpan active, std::vector<int>* oriented) {
  const std::size_t nb = blocks_.blocks.size();
  std::vector<std::vector<int>> local(nb);
  for (int r : active) {
    if (r < 0 || r >= mpc_->m()) continue;
    const int b = row_to_block_[static_cast<std::size_t>(r)];
    if (b >= 0)
      local[static_cast<std::size_t>(b)].push_back(row_to_local_[static_cast<std::size_t>(r)]);
  }
  if (oriented) oriented->assign(nb, -1);
  int added_count = 0;
  for (std::size_t b = 0; b < nb; ++b) {
    bool added = false;
    const int o = controller_for(static_cast<int>(b), local[b], p, &added);
    added_count += added ? 1 : 0;
    if (oriented) (*oriented)[b] = o;
    const int t = blocks_.blocks[b].table;
    ControllerTableData& tb = data_.tables[static_cast<std::size_t>(t)];
    if (o >= 0) {
      ++tb.visits[static_cast<std::size_t>(o)];
      if (previous_[b] >= 0) ++phi_[static_cast<std::size_t>(t)][{previous_[b], o}];
    }
    previous_[b] = o;
  }
  return added_count;
}

long DatabaseBuilder::entries() const {
  long n = 0;
  for (const auto& tb : data_.tables) n += static_cast<long>(tb.entries());
  return n;
}

std::vector<long> DatabaseBuilder::entries_per_table() const {
  std::vector<long> out;
  for (const auto& tb : data_.tables) out.push_back(static_cast<long>(tb.oriented()));
  return out;
}

void DatabaseBuilder::use_last_use_importance() {
  if (last_use_) return;
  last_use_ = true;
  for (ControllerTableData& tb : data_.tables) {
    int64_t most = 0;
    for (int64_t v : tb.visits) most = std::max(most, v);
    // Below 1, the earliest time of use, and in the order of the visits (Database's importance
    // order and the workspace's last-use list start from it).
    const double scale = 1.0 / (1.0 + static_cast<double>(most));
    for (std::size_t o = 0; o < tb.importance.size(); ++o)
      tb.importance[o] = static_cast<double>(tb.visits[o]) * scale;
  }
}

bool DatabaseBuilder::set_last_use(int t, int o, double time) {
  if (t < 0 || t >= static_cast<int>(data_.tables.size()) || !std::isfinite(time)) return false;
  ControllerTableData& tb = data_.tables[static_cast<std::size_t>(t)];
  if (o < 0 || o >= static_cast<int>(tb.oriented())) return false;
  double& imp = tb.importance[static_cast<std::size_t>(o)];
  imp = std::max(imp, time);
  return true;
}

DatabaseData DatabaseBuilder::finish() const {
  DatabaseData out = data_;
  for (std::size_t t = 0; t < out.tables.size(); ++t) {
    ControllerTableData& tb = out.tables[t];
    const int O = static_cast<int>(tb.oriented());
    tb.phi_from.clear();
    tb.phi_to.clear();
    tb.phi_count.clear();
    std::vector<std::vector<std::pair<int64_t, int>>> succ(static_cast<std::size_t>(O));
    for (const auto& kv : phi_[t]) {  // std::map: sorted by (from, to)
      tb.phi_from.push_back(kv.first.first);
      tb.phi_to.push_back(kv.first.second);
      tb.phi_count.push_back(kv.second);
      succ[static_cast<std::size_t>(kv.first.first)].push_back({kv.second, kv.first.second});
    }
    tb.omega.clear();
    tb.omega_offsets.assign(1, 0);
    for (auto& s : succ) {
      // Most frequent successor first; ties by id for determinism.
      std::sort(s.begin(), s.end(), [](const auto& a, const auto& b) {
        return a.first != b.first ? a.first > b.first : a.second < b.second;
      });
      for (const auto& e : s) tb.omega.push_back(e.second);
      tb.omega_offsets.push_back(static_cast<int64_t>(tb.omega.size()));
    }
    if (!last_use_)
      for (int o = 0; o < O; ++o)
        tb.importance[static_cast<std::size_t>(o)] =
            static_cast<double>(tb.visits[static_cast<std::size_t>(o)]);
    tb.cold_order.resize(static_cast<std::size_t>(O));
    std::iota(tb.cold_order.begin(), tb.cold_order.end(), 0);
    std::stable_sort(tb.cold_order.begin(), tb.cold_order.end(), [&](int a, int b) {
      return tb.visits[static_cast<std::size_t>(a)] > tb.visits[static_cast<std::size_t>(b)];
    });
  }
  return out;
}

bool DatabaseBuilder::add_visits(int t, int o, int64_t count) {
  if (t < 0 || t >= static_cast<int>(data_.tables.size()) || count <= 0) return false;
  ControllerTableData& tb = data_.tables[static_cast<std::size_t>(t)];
  if (o < 0 || o >= tb.oriented()) return false;
  tb.visits[static_cast<std::size_t>(o)] += count;
  return true;
}

bool DatabaseBuilder::add_transition(int t, int from, int to, int64_t count) {
  if (t < 0 || t >= static_cast<int>(data_.tables.size()) || count <= 0) return false;
  const int64_t O = data_.tables[static_cast<std::size_t>(t)].oriented();
  if (from < 0 || from >= O || to < 0 || to >= O) return false;
  phi_[static_cast<std::size_t>(t)][{from, to}] += count;
  return true;
}

std::size_t DatabaseBuilder::evict_to(std::size_t max_entries_per_table, bool admit_newest,
                                      const std::vector<int64_t>* keep_first) {
  std::size_t removed = 0;
  eviction_map_.assign(data_.tables.size(), {});
  for (std::size_t t = 0; t < data_.tables.size(); ++t) {
    ControllerTableData& tb = data_.tables[t];
    const int64_t E = tb.entries();
    const int64_t kept =
        keep_first && t < keep_first->size() ? std::clamp<int64_t>((*keep_first)[t], 0, E) : 0;
    const int64_t K = kept + static_cast<int64_t>(std::min<std::size_t>(
                                 max_entries_per_table, static_cast<std::size_t>(E - kept)));
    const int64_t mark = std::min(evict_mark_[t], E);
    evict_mark_[t] = K;  // whatever survives is old for the next call
    std::vector<int>& map = eviction_map_[t];
    map.resize(static_cast<std::size_t>(tb.oriented()));
    std::iota(map.begin(), map.end(), 0);
    if (E <= K) continue;
    const int per = tb.symmetric() ? 2 : 1;
    // Saturating: two orientations of a forged (or very long-lived) entry near INT64_MAX must
    // not overflow; the order among such entries is immaterial.
    auto entry_visits = [&](int64_t e) {
      int64_t v = 0;
      for (int k = 0; k < per; ++k)
        if (__builtin_add_overflow(v, tb.visits[static_cast<std::size_t>(per * e + k)], &v))
          return std::numeric_limits<int64_t>::max();
      return v;
    };
    // The most visited entry added since the previous call (ties: the newest) is admitted
    // whatever the others' visits; the rest go by fewest visits, ties the lowest id first.
    int64_t admitted = -1;
    for (int64_t e = admit_newest && !last_use_ ? mark : E; e < E; ++e)
      if (admitted < 0 || entry_visits(e) >= entry_visits(admitted)) admitted = e;
    // Alg. 1 lines 19-20: an entry's importance is the later last use of its orientations.
    auto entry_time = [&](int64_t e) {
      double v = tb.importance[static_cast<std::size_t>(per * e)];
      if (per == 2) v = std::max(v, tb.importance[static_cast<std::size_t>(per * e + 1)]);
      return v;
    };
    std::vector<int64_t> order(static_cast<std::size_t>(E));
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](int64_t a, int64_t b) {
      if ((a < kept) != (b < kept)) return b < kept;  // kept entries go last, never removed
      if ((a == admitted) != (b == admitted)) return b == admitted;
      if (last_use_) {
        const double ta = entry_time(a), tb_ = entry_time(b);
        return ta != tb_ ? ta < tb_ : a < b;
      }
      const int64_t va = entry_visits(a), vb = entry_visits(b);
      return va != vb ? va < vb : a < b;
    });
    std::vector<char> keep(static_cast<std::size_t>(E), 1);
    for (int64_t i = 0; i < E - K; ++i)
      keep[static_cast<std::size_t>(order[static_cast<std::size_t>(i)])] = 0;

    // New entry ids (survivors in their old relative order) and oriented ids.
    std::vector<int> new_entry(static_cast<std::size_t>(E), -1);
    int next = 0;
    for (int64_t e = 0; e < E; ++e)
      if (keep[static_cast<std::size_t>(e)]) new_entry[static_cast<std::size_t>(e)] = next++;
    auto new_oriented = [&](int o) {
      const int e = new_entry[static_cast<std::size_t>(o / per)];
      return e < 0 ? -1 : per * e + o % per;
    };
    for (std::size_t o = 0; o < map.size(); ++o) map[o] = new_oriented(static_cast<int>(o));

    const std::size_t ts = static_cast<std::size_t>(layout_.theta_size());
    const std::size_t gs = static_cast<std::size_t>(layout_.bound_size());
    ControllerTableData out;
    out.table_rows = tb.table_rows;
    out.table_vars = tb.table_vars;
    out.mirror = tb.mirror;
    for (int64_t e = 0; e < E; ++e) {
      const auto es = static_cast<std::size_t>(e);
      if (!keep[es]) continue;
      out.active_rows.insert(out.active_rows.end(), tb.active_rows.begin() + tb.active_offsets[es],
                             tb.active_rows.begin() + tb.active_offsets[es + 1]);
      out.active_offsets.push_back(static_cast<int64_t>(out.active_rows.size()));
      out.matrices.insert(out.matrices.end(), tb.matrices.begin() + tb.matrix_offsets[es],
                          tb.matrices.begin() + tb.matrix_offsets[es + 1]);
      out.matrix_offsets.push_back(static_cast<int64_t>(out.matrices.size()));
      out.witness_theta.insert(
          out.witness_theta.end(), tb.witness_theta.begin() + static_cast<std::ptrdiff_t>(es * ts),
          tb.witness_theta.begin() + static_cast<std::ptrdiff_t>((es + 1) * ts));
      out.witness_bounds.insert(
          out.witness_bounds.end(),
          tb.witness_bounds.begin() + static_cast<std::ptrdiff_t>(es * gs),
          tb.witness_bounds.begin() + static_cast<std::ptrdiff_t>((es + 1) * gs));
      out.witness_block.push_back(tb.witness_block[es]);
      out.witness_mirrored.push_back(tb.witness_mirrored[es]);
      for (int k = 0; k < per; ++k) {
        out.visits.push_back(tb.visits[static_cast<std::size_t>(per * e + k)]);
        out.importance.push_back(tb.importance[static_cast<std::size_t>(per * e + k)]);
      }
    }
    // Phi, Omega and the cold order are derived by finish() from phi_ and the visits.
    tb = std::move(out);

    std::map<std::pair<int, int>, int64_t> phi;
    for (const auto& kv : phi_[t]) {
      const int from = new_oriented(kv.first.first), to = new_oriented(kv.first.second);
      if (from >= 0 && to >= 0) phi[{from, to}] = kv.second;
    }
    phi_[t] = std::move(phi);

    std::map<std::vector<int>, int> index;
    for (const auto& kv : index_[t]) {
      const int e = new_entry[static_cast<std::size_t>(kv.second)];
      if (e >= 0) index.emplace(kv.first, e);
    }
    index_[t] = std::move(index);

    for (std::size_t b = 0; b < blocks_.blocks.size(); ++b)
      if (blocks_.blocks[b].table == static_cast<int>(t) && previous_[b] >= 0)
        previous_[b] = new_oriented(previous_[b]);
    removed += static_cast<std::size_t>(E - K);
  }
  return removed;
}

std::string DatabaseBuilder::absorb(const DatabaseData& other,
                                    std::vector<std::vector<int>>* oriented_map,
                                    std::vector<std::vector<char>>* added) {
  if (other.tables.size() != data_.tables.size())
    return "tables: expected " + std::to_string(data_.tables.size()) + " tables, got " +
           std::to_string(other.tables.size());
  const std::string bad = validate_tables(other, blocks_, layout_);
  if (!bad.empty()) return bad;
  for (std::size_t t = 0; t < data_.tables.size(); ++t) {
    const ControllerTableData& a = data_.tables[t];
    const ControllerTableData& b = other.tables[t];
    if (a.table_rows != b.table_rows || a.table_vars != b.table_vars || a.mirror != b.mirror)
      return "tables[" + std::to_string(t) + "]: another block structure";
  }
  // Pass 1 decides everything that can fail (the laws of entries stored in the other
  // orientation are rebuilt), so that a failure changes nothing; pass 2 commits.
  struct Plan {
    std::vector<int> key;
    bool flipped = false;
    int existing = -1;
    std::vector<double> law;  // rebuilt M_a for a new entry that is not stored canonically
  };
  std::vector<std::vector<Plan>> plans(data_.tables.size());
  for (std::size_t t = 0; t < data_.tables.size(); ++t) {
    const ControllerTableData& src = other.tables[t];
    std::map<std::vector<int>, int> fresh;  // new keys met earlier in `other`
    for (int64_t e = 0; e < src.entries(); ++e) {
      const auto es = static_cast<std::size_t>(e);
      Plan pl;
      const std::vector<int> rows(src.active_rows.begin() + src.active_offsets[es],
                                  src.active_rows.begin() + src.active_offsets[es + 1]);
      pl.key = rows;
      std::sort(pl.key.begin(), pl.key.end());
      if (src.symmetric()) {
        std::vector<int> mk;
        for (int r : pl.key) mk.push_back(src.mirror[static_cast<std::size_t>(r)]);
        std::sort(mk.begin(), mk.end());
        if (mk < pl.key) {
          pl.key = mk;
          pl.flipped = true;
        }
      }
      const auto it = index_[t].find(pl.key);
      if (it != index_[t].end()) pl.existing = it->second;
      if (pl.existing < 0 && fresh.count(pl.key))
        return "tables[" + std::to_string(t) + "] entry " + std::to_string(e) +
               ": the same active set is stored twice";
      if (pl.existing < 0) {
        fresh.emplace(pl.key, static_cast<int>(e));
        if (pl.flipped || pl.key != rows) {
          CompactLaw law;
          if (!law.build(block_qps_[static_cast<std::size_t>(src.witness_block[es])], pl.key))
            return "tables[" + std::to_string(t) + "] entry " + std::to_string(e) +
                   ": linearly dependent active rows";
          pl.law.assign(law.M().data(), law.M().data() + law.M().size());
        }
      }
      plans[t].push_back(std::move(pl));
    }
  }
  // Visits and Phi counts are summed in 64 bits. Inputs that come from builds are far below
  // the limit; a sum that does not fit (forged or damaged counts) is refused here, before
  // pass 2 changes anything, instead of wrapping.
  for (std::size_t t = 0; t < data_.tables.size(); ++t) {
    const ControllerTableData& src = other.tables[t];
    const ControllerTableData& dst = data_.tables[t];
    const int64_t per = src.symmetric() ? 2 : 1;
    auto existing = [&](int64_t o) -> int64_t {  // the oriented entry it adds to; -1: a new one
      const Plan& pl = plans[t][static_cast<std::size_t>(o / per)];
      if (pl.existing < 0) return -1;
      const int64_t k = o % per;
      return per * pl.existing + (pl.flipped ? 1 - k : k);
    };
    const std::string table = "tables/" + std::to_string(t);
    int64_t sum = 0;
    for (int64_t o = 0; o < src.oriented(); ++o) {
      const int64_t d = existing(o);
      const int64_t a = d < 0 ? 0 : dst.visits[static_cast<std::size_t>(d)];
      const int64_t b = src.visits[static_cast<std::size_t>(o)];
      if (__builtin_add_overflow(a, b, &sum))
        return table + "/visits[" + std::to_string(o) + "]: " + std::to_string(a) + " + " +
               std::to_string(b) + " visits do not fit a 64-bit count";
    }
    for (std::size_t i = 0; i < src.phi_from.size(); ++i) {
      const int64_t from = existing(src.phi_from[i]), to = existing(src.phi_to[i]);
      if (from < 0 || to < 0) continue;  // a transition from or to a new entry is new
      const auto it = phi_[t].find({static_cast<int>(from), static_cast<int>(to)});
      if (it == phi_[t].end()) continue;
      if (__builtin_add_overflow(it->second, src.phi_count[i], &sum))
        return table + "/phi_count[" + std::to_string(i) + "]: " + std::to_string(it->second) +
               " + " + std::to_string(src.phi_count[i]) + " transitions do not fit a 64-bit count";
    }
  }
  if (oriented_map) oriented_map->assign(data_.tables.size(), {});
  if (added) added->assign(data_.tables.size(), {});
  const std::size_t ts = static_cast<std::size_t>(layout_.theta_size());
  const std::size_t gs = static_cast<std::size_t>(layout_.bound_size());
  for (std::size_t t = 0; t < data_.tables.size(); ++t) {
    const ControllerTableData& src = other.tables[t];
    ControllerTableData& dst = data_.tables[t];
    const int per = src.symmetric() ? 2 : 1;
    std::vector<int> map(static_cast<std::size_t>(src.oriented()), -1);
    std::vector<char> is_new(static_cast<std::size_t>(src.entries()), 0);
    for (int64_t e = 0; e < src.entries(); ++e) {
      const auto es = static_cast<std::size_t>(e);
      Plan& pl = plans[t][es];
      int entry = pl.existing;
      if (entry < 0) {
        entry = static_cast<int>(dst.entries());
        if (pl.law.empty())  // stored the way this builder stores it: copy M_a bitwise
          dst.matrices.insert(dst.matrices.end(), src.matrices.begin() + src.matrix_offsets[es],
                              src.matrices.begin() + src.matrix_offsets[es + 1]);
        else
          dst.matrices.insert(dst.matrices.end(), pl.law.begin(), pl.law.end());
        dst.active_rows.insert(dst.active_rows.end(), pl.key.begin(), pl.key.end());
        dst.active_offsets.push_back(static_cast<int64_t>(dst.active_rows.size()));
        dst.matrix_offsets.push_back(static_cast<int64_t>(dst.matrices.size()));
        dst.witness_theta.insert(
            dst.witness_theta.end(),
            src.witness_theta.begin() + static_cast<std::ptrdiff_t>(es * ts),
            src.witness_theta.begin() + static_cast<std::ptrdiff_t>((es + 1) * ts));
        dst.witness_bounds.insert(
            dst.witness_bounds.end(),
            src.witness_bounds.begin() + static_cast<std::ptrdiff_t>(es * gs),
            src.witness_bounds.begin() + static_cast<std::ptrdiff_t>((es + 1) * gs));
        dst.witness_block.push_back(src.witness_block[es]);
        dst.witness_mirrored.push_back(
            static_cast<int8_t>((src.witness_mirrored[es] != 0) != pl.flipped ? 1 : 0));
        dst.visits.resize(dst.visits.size() + static_cast<std::size_t>(per), 0);
        dst.importance.resize(dst.importance.size() + static_cast<std::size_t>(per), 0.0);
        index_[t].emplace(std::move(pl.key), entry);
        is_new[es] = 1;
      }
      for (int k = 0; k < per; ++k)
        map[static_cast<std::size_t>(per * e + k)] = per * entry + (pl.flipped ? 1 - k : k);
    }
    for (std::size_t o = 0; o < map.size(); ++o)
      dst.visits[static_cast<std::size_t>(map[o])] += src.visits[o];
    for (std::size_t i = 0; i < src.phi_from.size(); ++i)
      phi_[t][{map[static_cast<std::size_t>(src.phi_from[i])],
               map[static_cast<std::size_t>(src.phi_to[i])]}] += src.phi_count[i];
    if (oriented_map) (*oriented_map)[t] = std::move(map);
    if (added) (*added)[t] = std::move(is_new);
  }
  return {};
}

}  // namespace epc
