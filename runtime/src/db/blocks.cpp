#include "epc/db/blocks.hpp"

#include <algorithm>
#include <numeric>

namespace epc {
namespace {

int find(std::vector<int>& parent, int i) {
  while (parent[static_cast<std::size_t>(i)] != i) {
    parent[static_cast<std::size_t>(i)] =
        parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(i)])];
    i = parent[static_cast<std::size_t>(i)];
  }
  return i;
}

void unite(std::vector<int>& parent, int a, int b) {
  a = find(parent, a);
  b = find(parent, b);
  if (a != b) parent[static_cast<std::size_t>(std::max(a, b))] = std::min(a, b);
}

bool close(double a, double b, double tol, double scale) {
  return std::abs(a - b) <= tol * scale;
}

Mat local_h(const CondensedMpc& mpc, const std::vector<int>& vars) {
  const Index n = static_cast<Index>(vars.size());
  Mat H(n, n);
  for (Index i = 0; i < n; ++i)
    for (Index j = 0; j < n; ++j) H(i, j) = mpc.H()(vars[i], vars[j]);
  return H;
}

Mat local_gamma(const CondensedMpc& mpc, const BlockStructure::Block& b) {
  const Index m = static_cast<Index>(b.rows.size()), n = static_cast<Index>(b.vars.size());
  Mat G(m, n);
  for (Index i = 0; i < m; ++i)
    for (Index j = 0; j < n; ++j) G(i, j) = mpc.Gamma()(b.rows[i], b.vars[j]);
  return G;
}

bool same(const Mat& a, const Mat& b, double tol) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) return false;
  if (a.size() == 0) return true;
  const double scale = std::max(1.0, std::max(a.cwiseAbs().maxCoeff(), b.cwiseAbs().maxCoeff()));
  for (Index i = 0; i < a.size(); ++i)
    if (!close(a.data()[i], b.data()[i], tol, scale)) return false;
  return true;
}

// local row -> row with the negated coefficients, or empty when some row has none.
std::vector<int> mirror_map(const Mat& G, double tol) {
  const Index m = G.rows();
  std::vector<int> mirror(static_cast<std::size_t>(m), -1);
  const double scale = G.size() ? std::max(1.0, G.cwiseAbs().maxCoeff()) : 1.0;
  for (Index i = 0; i < m; ++i) {
    if (mirror[static_cast<std::size_t>(i)] >= 0) continue;
    for (Index j = i + 1; j < m; ++j) {
      if (mirror[static_cast<std::size_t>(j)] >= 0) continue;
      bool neg = true;
      for (Index c = 0; c < G.cols() && neg; ++c) neg = close(G(i, c), -G(j, c), tol, scale);
      if (neg) {
        mirror[static_cast<std::size_t>(i)] = static_cast<int>(j);
        mirror[static_cast<std::size_t>(j)] = static_cast<int>(i);
        break;
      }
    }
    if (mirror[static_cast<std::size_t>(i)] < 0) return {};
  }
  return mirror;
}

}  // namespace

BlockStructure decompose(const CondensedMpc& mpc, double tol) {
  const int n = mpc.n(), m = mpc.m();
  std::vector<int> parent(static_cast<std::size_t>(n));
  std::iota(parent.begin(), parent.end(), 0);
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j)
      if (mpc.H()(i, j) != 0.0 || mpc.H()(j, i) != 0.0) unite(parent, i, j);
  BlockStructure out;
  std::vector<int> row_root(static_cast<std::size_t>(m), -1);
  for (int r = 0; r < m; ++r) {
    int first = -1;
    for (int j = 0; j < n; ++j) {
      if (mpc.Gamma()(r, j) == 0.0) continue;
      if (first < 0)
        first = j;
      else
        unite(parent, first, j);
    }
    row_root[static_cast<std::size_t>(r)] = first;
    if (first < 0) out.constant_rows.push_back(r);
  }
  std::vector<int> block_of_root(static_cast<std::size_t>(n), -1);
  for (int j = 0; j < n; ++j) {
    const int root = find(parent, j);
    int& b = block_of_root[static_cast<std::size_t>(root)];
    if (b < 0) {
      b = static_cast<int>(out.blocks.size());
      out.blocks.emplace_back();
    }
    out.blocks[static_cast<std::size_t>(b)].vars.push_back(j);
  }
  for (int r = 0; r < m; ++r) {
    const int first = row_root[static_cast<std::size_t>(r)];
    if (first < 0) continue;
    out.blocks[static_cast<std::size_t>(
                   block_of_root[static_cast<std::size_t>(find(parent, first))])]
        .rows.push_back(r);
  }
  // Classes of identical blocks.
  std::vector<Mat> hs, gs;
  for (BlockStructure::Block& b : out.blocks) {
    const Mat H = local_h(mpc, b.vars), G = local_gamma(mpc, b);
    int table = -1;
    for (std::size_t t = 0; t < out.tables.size() && table < 0; ++t)
      if (same(H, hs[t], tol) && same(G, gs[t], tol)) table = static_cast<int>(t);
    if (table < 0) {
      table = static_cast<int>(out.tables.size());
      BlockStructure::Table tb;
      tb.representative = static_cast<int>(&b - out.blocks.data());
      tb.mirror = mirror_map(G, tol);
      out.tables.push_back(std::move(tb));
      hs.push_back(H);
      gs.push_back(G);
    }
    b.table = table;
  }
  return out;
}

}  // namespace epc
