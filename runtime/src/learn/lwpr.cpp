#include "epc/learn/lwpr.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace epc {

namespace {

// The reference implementation's floor for a weight sum and a data count: a new statistic
// starts at this instead of 0 so that the first ratio is defined.
constexpr double kLwprFloor = 1e-10;

bool finite_positive(double v) {
  return v > 0.0 && std::isfinite(v);
}

bool in_unit(double v, bool open_low, bool open_high) {
  const bool low = open_low ? v > 0.0 : v >= 0.0;
  const bool high = open_high ? v < 1.0 : v <= 1.0;
  return low && high;
}

std::string expected(const char* field, const char* what) {
  return std::string("lwpr.") + field + ": expected " + what;
}

}  // namespace

std::string LwprConfig::validate() const {
  if (input_size < 1) return expected("input_size", "a positive integer");
  if (output_size < 1) return expected("output_size", "a positive integer");
  if (input_scale.size() != 0 && input_scale.size() != input_size)
    return "lwpr.input_scale: expected " + std::to_string(input_size) +
           " entries (or none for ones), got " + std::to_string(input_scale.size());
  for (Index i = 0; i < input_scale.size(); ++i)
    if (!finite_positive(input_scale(i)))
      return "lwpr.input_scale[" + std::to_string(i) + "]: expected a positive finite value";
  if (!finite_positive(init_d)) return expected("init_d", "a positive value");
  if (!(alpha >= 0.0 && std::isfinite(alpha))) return expected("alpha", "a non-negative value");
  if (!(gamma >= 0.0 && std::isfinite(gamma))) return expected("gamma", "a non-negative value");
  if (!in_unit(w_gen, true, true)) return expected("w_gen", "a value in (0, 1)");
  if (!in_unit(w_prune, true, false)) return expected("w_prune", "a value in (0, 1]");
  if (!(activation_cutoff >= 0.0 && activation_cutoff < w_gen))
    return expected("activation_cutoff", "a value in [0, w_gen)");
  if (!in_unit(init_lambda, true, false)) return expected("init_lambda", "a value in (0, 1]");
  if (!(final_lambda >= init_lambda && final_lambda <= 1.0))
    return expected("final_lambda", "a value in [init_lambda, 1]");
  if (!in_unit(tau_lambda, false, false)) return expected("tau_lambda", "a value in [0, 1]");
  if (!in_unit(add_threshold, true, true)) return expected("add_threshold", "a value in (0, 1)");
  if (!finite_positive(init_s2)) return expected("init_s2", "a positive value");
  if (max_fields < 1) return expected("max_fields", "a positive integer");
  if (max_projections < 0 || max_projections > input_size)
    return expected("max_projections", "an integer in [0, input_size] (0: input_size)");
  if (init_projections < 1) return expected("init_projections", "a positive integer");
  return {};
}

Lwpr::Lwpr(const LwprConfig& config) : config_(config) {
  const std::string problem = config.validate();
  if (!problem.empty()) throw std::invalid_argument(problem);
  allocate();
}

void Lwpr::allocate() {
  LwprConfig& c = config_;
  if (c.input_scale.size() == 0) c.input_scale = Vec::Ones(c.input_size);
  if (c.max_projections == 0) c.max_projections = c.input_size;
  c.init_projections = std::min(c.init_projections, c.max_projections);
  const Index n = c.input_size;
  const Index R = c.max_projections;

  subs_.assign(static_cast<std::size_t>(c.output_size), Submodel{});
  for (Submodel& sub : subs_) {
    sub.pool.resize(static_cast<std::size_t>(c.max_fields));
    sub.order.resize(static_cast<std::size_t>(c.max_fields));
    for (int k = 0; k < c.max_fields; ++k) sub.order[static_cast<std::size_t>(k)] = k;
    sub.count = 0;
    for (Field& f : sub.pool) {
      f.c = Vec::Zero(n);
      f.M = Mat::Zero(n, n);
      f.D = Mat::Zero(n, n);
      f.alpha = Mat::Zero(n, n);
      f.mean_x = Vec::Zero(n);
      for (Mat* m : {&f.U, &f.P, &f.SXresYres, &f.SSXres}) *m = Mat::Zero(n, R);
      for (Vec* v :
           {&f.beta, &f.SSs2, &f.SSYres, &f.H, &f.r, &f.sum_w, &f.sum_e_cv2, &f.n_data, &f.lambda})
        *v = Vec::Zero(R);
    }
  }
  Scratch& s = scratch_;
  for (Vec* v : {&s.x, &s.xmz, &s.dx, &s.Mdx}) *v = Vec::Zero(n);
  s.xres = Mat::Zero(n, R);
  for (Vec* v : {&s.s, &s.e_cv, &s.ytarget}) *v = Vec::Zero(R);
  s.dJdM = Mat::Zero(n, n);
}

int Lwpr::field_count(int output) const {
  return subs_[static_cast<std::size_t>(output)].count;
}

int Lwpr::projection_count(int output, int k) const {
  const Submodel& sub = subs_[static_cast<std::size_t>(output)];
  return sub.pool[static_cast<std::size_t>(sub.order[static_cast<std::size_t>(k)])].n_reg;
}

void Lwpr::reset() {
  for (Submodel& sub : subs_) sub.count = 0;
  updates_ = 0;
  refused_ = 0;
  pruned_ = 0;
}

// --- prediction (eq. 4.1, 4.2) -----------------------------------------------------------

double Lwpr::activation(const Field& f) const {
  // w_j = exp(-q/2), q = (x - c_j)' D_j (x - c_j) (eq. 4.2).
  Scratch& s = scratch_;
  s.dx = s.x - f.c;
  double q = 0.0;
  const Index n = s.dx.size();
  if (config_.diagonal_metric) {
    for (Index i = 0; i < n; ++i) q += f.D(i, i) * s.dx(i) * s.dx(i);
  } else {
    // q = |M dx|^2 with M upper triangular; M dx is kept for the metric's gradient.
    for (Index i = 0; i < n; ++i) {
      double row = 0.0;
      for (Index j = i; j < n; ++j) row += f.M(i, j) * s.dx(j);
      s.Mdx(i) = row;
      q += row * row;
    }
  }
  return std::exp(-0.5 * q);
}

void Lwpr::project(const Field& f) const {
  // s_r = u_r' x_r, x_{r+1} = x_r - p_r s_r from x_1 = x - m_j (eq. 4.1); x_r is kept in
  // xres for the statistics of the update.
  Scratch& s = scratch_;
  s.xres.col(0) = s.xmz;
  for (int r = 0; r < f.n_reg; ++r) {
    s.s(r) = f.U.col(r).dot(s.xres.col(r));
    if (r + 1 < f.n_reg) s.xres.col(r + 1) = s.xres.col(r) - s.s(r) * f.P.col(r);
  }
}

double Lwpr::field_prediction(const Field& f) const {
  Scratch& s = scratch_;
  s.xmz = s.x - f.mean_x;
  project(f);
  const int last = f.n_reg - 1;
  // A projection added recently has too little data to be trusted; it does not contribute.
  if (f.n_data(last) <= 2.0 * config_.input_size) s.s(last) = 0.0;
  return f.beta0 + f.beta.head(f.n_reg).dot(s.s.head(f.n_reg));
}

void Lwpr::predict(ConstVecRef z, VecRef out) const {
  out.setZero();
  if (subs_.empty() || z.size() != config_.input_size || out.size() != config_.output_size ||
      !z.allFinite())
    return;
  scratch_.x = z.cwiseQuotient(config_.input_scale);
  for (std::size_t i = 0; i < subs_.size(); ++i) {
    const Submodel& sub = subs_[i];
    double weighted = 0.0, weight = 0.0;
    for (int k = 0; k < sub.count; ++k) {
      const Field& f = sub.pool[static_cast<std::size_t>(sub.order[static_cast<std::size_t>(k)])];
      if (!f.trustworthy) continue;
      const double w = activation(f);
      if (!(w > config_.activation_cutoff)) continue;
      weighted += w * field_prediction(f);
      weight += w;
    }
    const double p = weight > 0.0 ? weighted / weight : 0.0;  // eq. 4.2
    out(static_cast<Index>(i)) = std::isfinite(p) ? p : 0.0;
  }
}

// --- learning ----------------------------------------------------------------------------

void Lwpr::update(ConstVecRef z, ConstVecRef p) {
  if (subs_.empty() || z.size() != config_.input_size || p.size() != config_.output_size ||
      !z.allFinite() || !p.allFinite())
    return;
  scratch_.x = z.cwiseQuotient(config_.input_scale);
  for (std::size_t i = 0; i < subs_.size(); ++i) update_output(subs_[i], p(static_cast<Index>(i)));
  ++updates_;
}

void Lwpr::update_output(Submodel& sub, double y) {
  // The two highest activations before this observation (for creating and pruning).
  double w_first = 0.0, w_second = 0.0;
  int first = -1, second = -1;
  for (int k = 0; k < sub.count; ++k) {
    const int slot = sub.order[static_cast<std::size_t>(k)];
    Field& f = sub.pool[static_cast<std::size_t>(slot)];
    const double w = activation(f);
    if (w > w_first) {
      w_second = w_first;
      second = first;
      w_first = w;
      first = slot;
    } else if (w > w_second) {
      w_second = w;
      second = slot;
    }
    if (!(w > config_.activation_cutoff)) continue;
    const double ymz = update_means(f, y, w);
    double e_cv = 0.0, e = 0.0;
    update_regression(f, ymz, w, e_cv, e);
    if (config_.alpha > 0.0) update_metric(f, w, e_cv, e);
    maybe_add_projection(f);
    update_counts(f, w, config_);
  }

  if (w_first <= config_.w_gen) {
    if (sub.count < config_.max_fields) {
      const Field* nearest = first >= 0 ? &sub.pool[static_cast<std::size_t>(first)] : nullptr;
      const bool copy_metric =
          nearest != nullptr && w_first > 0.1 * config_.w_gen && nearest->trustworthy;
      const int slot = sub.order[static_cast<std::size_t>(sub.count)];
      init_field(sub.pool[static_cast<std::size_t>(slot)], copy_metric ? nearest : nullptr, y);
      ++sub.count;
    } else {
      ++refused_;
    }
  }
  if (w_second > config_.w_prune) prune_one(sub, first, second);
}

void Lwpr::init_field(Field& f, const Field* metric_from, double y) const {
  const LwprConfig& c = config_;
  f.c = scratch_.x;
  if (metric_from != nullptr) {
    f.M = metric_from->M;
    f.D = metric_from->D;
    f.alpha = metric_from->alpha;
  } else {
    f.M.setIdentity();
    f.M *= std::sqrt(c.init_d);
    f.D.setIdentity();
    f.D *= c.init_d;
    f.alpha.setConstant(c.alpha);
  }
  f.mean_x = scratch_.x;
  f.beta0 = y;
  f.sum_e2 = 0.0;
  f.n_reg = c.init_projections;
  f.trustworthy = 0;
  f.U.setIdentity();
  f.P.setIdentity();
  f.SXresYres.setZero();
  f.SSXres.setZero();
  f.beta.setZero();
  f.SSs2.setConstant(c.init_s2);
  f.SSYres.setZero();
  f.H.setZero();
  f.r.setZero();
  f.sum_w.setConstant(kLwprFloor);
  f.sum_e_cv2.setZero();
  f.n_data.setConstant(kLwprFloor);
  f.lambda.setConstant(c.init_lambda);
}

double Lwpr::update_means(Field& f, double y, double w) const {
  // Discounted weighted means of x (the local model's origin m_j) and y (beta_0).
  Scratch& s = scratch_;
  const double old = f.sum_w(0) * f.lambda(0);
  const double total = old + w;
  f.mean_x = (old * f.mean_x + w * s.x) / total;
  f.beta0 = (old * f.beta0 + w * y) / total;
  s.xmz = s.x - f.mean_x;
  return y - f.beta0;
}

void Lwpr::update_regression(Field& f, double ymz, double w, double& e_cv, double& e) {
  Scratch& s = scratch_;
  const int R = f.n_reg;
  project(f);  // with the old directions: s and the residual inputs xres

  // The residual of y after each projection, before this update: the leave-one-out error
  // of every stage, and the regression target of the next one.
  double fit = 0.0;
  for (int r = 0; r < R; ++r) {
    fit += f.beta(r) * s.s(r);
    s.e_cv(r) = ymz - fit;
    s.ytarget(r) = r == 0 ? ymz : s.e_cv(r - 1);
  }

  // Projection directions u_r ~ sum w x_r y_r, with a slower forgetting factor.
  bool directions_ok = true;
  for (int r = 0; r < R; ++r) {
    const double slow = 0.9 + 0.1 * f.lambda(r);
    f.SXresYres.col(r) = slow * f.SXresYres.col(r) + (w * s.ytarget(r)) * s.xres.col(r);
    if (!(f.SXresYres.col(r).norm() > 1e-12)) directions_ok = false;
  }
  if (directions_ok)
    for (int r = 0; r < R; ++r) f.U.col(r) = f.SXresYres.col(r) / f.SXresYres.col(r).norm();

  // Univariate regressions of the target and of the residual input on s_r.
  for (int r = 0; r < R; ++r) {
    const double lam = f.lambda(r);
    f.SSs2(r) = lam * f.SSs2(r) + w * s.s(r) * s.s(r);
    f.SSYres(r) = lam * f.SSYres(r) + w * s.ytarget(r) * s.s(r);
    f.SSXres.col(r) = lam * f.SSXres.col(r) + (w * s.s(r)) * s.xres.col(r);
    f.beta(r) = f.SSYres(r) / f.SSs2(r);
    f.P.col(r) = f.SSXres.col(r) / f.SSs2(r);
  }

  // The fit after the update.
  project(f);
  const int last = R - 1;
  if (f.n_data(last) <= 2.0 * config_.input_size) s.s(last) = 0.0;
  e = ymz - f.beta.head(R).dot(s.s.head(R));

  if (f.n_data(0) * (1.0 - f.lambda(0)) > 0.1) {
    for (int r = 0; r < R; ++r)
      f.sum_e_cv2(r) = f.lambda(r) * f.sum_e_cv2(r) + w * s.e_cv(r) * s.e_cv(r);
    f.sum_e2 = f.sum_e2 * f.lambda(last) + w * e * e;
  }
  e_cv = s.e_cv(last);
  if (f.n_data(0) > 2.0 * config_.input_size) f.trustworthy = 1;
}

void Lwpr::update_metric(Field& f, double w, double e_cv, double e) {
  // One gradient step on M of the penalised leave-one-out cost (paper section 2.2 and its
  // appendix): dJ/dM = dJ1/dw dw/dM + w/W dJ2/dM with the approximated dJ1/dw.
  const LwprConfig& c = config_;
  Scratch& s = scratch_;
  const int R = f.n_reg;
  const Index n = c.input_size;
  // A projection takes part once it has data worth 0.1 of its forgetting horizon.
  auto supported = [&f](int r) { return f.n_data(r) * (1.0 - f.lambda(r)) > 0.1; };
  if (!supported(0)) return;

  double h = 0.0;
  for (int r = 0; r < R; ++r)
    if (supported(r)) h += s.s(r) * s.s(r) / f.SSs2(r);
  h *= w;
  if (!(h < 1.0)) return;  // the leave-one-out correction 1/(1 - h) would not be defined
  const double W = f.sum_w(0) * f.lambda(0) + w;
  const double E = f.sum_e_cv2(R - 1);
  const double damping = std::min(1.0, std::pow(f.sum_e2 / (E + kLwprFloor), 4));

  double trace_terms = 0.0;
  for (int r = 0; r < R; ++r) {
    if (!supported(r)) continue;
    const double ps = s.s(r) / f.SSs2(r);
    trace_terms += 2.0 * ps * e * f.H(r) + 2.0 * ps * ps * f.r(r);
  }
  const double dJ1dw = -E / (W * W) + (e_cv * e_cv - trace_terms) / W;
  const double dwdq = -0.5 * w;  // Gaussian kernel w = exp(-q/2)
  const double penalty = 4.0 * c.gamma / static_cast<double>(n);

  // dw/dM_nm = dw/dq * 2 (M dx)_n dx_m, dJ2/dM_nm = 4 gamma/n (M D)_nm (upper triangle).
  double largest = 0.0;
  if (c.diagonal_metric) {
    for (Index i = 0; i < n; ++i) {
      const double m = f.M(i, i);
      s.dJdM(i, i) = dwdq * 2.0 * m * s.dx(i) * s.dx(i) * dJ1dw + w / W * penalty * m * f.D(i, i);
      largest = std::max(largest, std::abs(m));
    }
  } else {
    for (Index i = 0; i < n; ++i) {
      for (Index j = i; j < n; ++j) {
        double md = 0.0;
        for (Index k = i; k < n; ++k) md += f.M(i, k) * f.D(k, j);
        s.dJdM(i, j) = dwdq * 2.0 * s.Mdx(i) * s.dx(j) * dJ1dw + w / W * penalty * md;
        largest = std::max(largest, std::abs(f.M(i, j)));
      }
    }
  }

  // The step, with the reference implementation's guard: an entry whose step exceeds a
  // tenth of M's largest entry halves its rate and skips this step.
  bool changed = false;
  for (Index i = 0; i < n; ++i) {
    const Index j_end = c.diagonal_metric ? i + 1 : n;
    for (Index j = i; j < j_end; ++j) {
      const double step = f.alpha(i, j) * s.dJdM(i, j) * damping;
      if (!std::isfinite(step)) continue;
      if (std::abs(step) > 0.1 * largest) {
        f.alpha(i, j) *= 0.5;
      } else if (step != 0.0) {
        f.M(i, j) -= step;
        changed = true;
      }
    }
  }
  if (changed) {
    if (c.diagonal_metric) {
      for (Index i = 0; i < n; ++i) f.D(i, i) = f.M(i, i) * f.M(i, i);
    } else {
      // D = M'M for upper triangular M.
      for (Index i = 0; i < n; ++i)
        for (Index j = i; j < n; ++j) {
          double d = 0.0;
          for (Index k = 0; k <= i; ++k) d += f.M(k, i) * f.M(k, j);
          f.D(i, j) = d;
          f.D(j, i) = d;
        }
    }
  }

  // The traces H and r of the leave-one-out derivative, after the step.
  for (int r = 0; r < R; ++r) {
    if (!supported(r)) continue;
    f.H(r) = f.lambda(r) * f.H(r) + w / (1.0 - h) * s.s(r) * e_cv * damping;
    f.r(r) = f.lambda(r) * f.r(r) + w * w * e_cv * e_cv / (1.0 - h) * s.s(r) * s.s(r) * damping;
  }
}

void Lwpr::maybe_add_projection(Field& f) const {
  const LwprConfig& c = config_;
  const int R = f.n_reg;
  // With one projection there is no earlier error to compare with.
  if (R >= c.max_projections || R < 2) return;
  const double mse_last = f.sum_e_cv2(R - 1) / f.sum_w(R - 1) + kLwprFloor;
  const double mse_before = f.sum_e_cv2(R - 2) / f.sum_w(R - 2) + kLwprFloor;
  // The last projection must have reduced the error enough, on nearly all of the field's
  // data and on half its forgetting horizon.
  if (!(mse_last / mse_before < c.add_threshold && f.n_data(R - 1) / f.n_data(0) > 0.99 &&
        f.n_data(R - 1) * (1.0 - f.lambda(R - 1)) > 0.5))
    return;
  f.beta(R) = 0.0;
  f.SXresYres.col(R).setZero();
  f.SSs2(R) = c.init_s2;
  f.SSYres(R) = 0.0;
  f.SSXres.col(R).setZero();
  f.U.col(R).setZero();
  f.U(R, R) = 1.0;
  f.P.col(R).setZero();
  f.P(R, R) = 1.0;
  f.H(R) = 0.0;
  f.r(R) = 0.0;
  f.sum_w(R) = kLwprFloor;
  f.sum_e_cv2(R) = 0.0;
  f.n_data(R) = 0.0;
  f.lambda(R) = c.init_lambda;
  f.n_reg = R + 1;
}

void Lwpr::update_counts(Field& f, double w, const LwprConfig& c) {
  for (int r = 0; r < f.n_reg; ++r) {
    f.sum_w(r) = f.sum_w(r) * f.lambda(r) + w;
    f.n_data(r) = f.n_data(r) * f.lambda(r) + 1.0;
    f.lambda(r) = c.tau_lambda * f.lambda(r) + c.final_lambda * (1.0 - c.tau_lambda);
  }
}

double Lwpr::error_estimate(const Field& f) {
  // The leave-one-out MSE of the deepest projection that has one; NaN while there is none.
  for (int r = f.n_reg - 1; r >= 0; --r)
    if (f.sum_e_cv2(r) > 0.0) return f.sum_e_cv2(r) / f.sum_w(r);
  return std::numeric_limits<double>::quiet_NaN();
}

void Lwpr::prune_one(Submodel& sub, int slot_a, int slot_b) {
  const Field& a = sub.pool[static_cast<std::size_t>(slot_a)];
  const Field& b = sub.pool[static_cast<std::size_t>(slot_b)];
  const double ea = error_estimate(a), eb = error_estimate(b);
  int victim;
  if (std::isfinite(ea) && std::isfinite(eb) && ea != eb)
    victim = ea > eb ? slot_a : slot_b;  // keep the one with the smaller error
  else
    victim = a.D.trace() > b.D.trace() ? slot_a : slot_b;  // keep the wider one
  for (int k = 0; k < sub.count; ++k) {
    if (sub.order[static_cast<std::size_t>(k)] != victim) continue;
    std::swap(sub.order[static_cast<std::size_t>(k)],
              sub.order[static_cast<std::size_t>(sub.count - 1)]);
    --sub.count;
    ++pruned_;
    return;
  }
}

// --- consistency -------------------------------------------------------------------------

std::string Lwpr::check_field(const Field& f) const {
  const Index n = config_.input_size;
  const Index R = config_.max_projections;
  auto vec_ok = [](const Vec& v, Index size) { return v.size() == size && v.allFinite(); };
  auto mat_ok = [](const Mat& m, Index rows, Index cols) {
    return m.rows() == rows && m.cols() == cols && m.allFinite();
  };
  if (!vec_ok(f.c, n) || !vec_ok(f.mean_x, n)) return "centre or mean: wrong size or non-finite";
  if (!mat_ok(f.M, n, n) || !mat_ok(f.D, n, n) || !mat_ok(f.alpha, n, n))
    return "distance metric: wrong size or non-finite";
  if (!mat_ok(f.U, n, R) || !mat_ok(f.P, n, R) || !mat_ok(f.SXresYres, n, R) ||
      !mat_ok(f.SSXres, n, R))
    return "projections: wrong size or non-finite";
  for (const Vec* v :
       {&f.beta, &f.SSs2, &f.SSYres, &f.H, &f.r, &f.sum_w, &f.sum_e_cv2, &f.n_data, &f.lambda})
    if (!vec_ok(*v, R)) return "projection statistics: wrong size or non-finite";
  if (!std::isfinite(f.beta0) || !std::isfinite(f.sum_e2)) return "offset: non-finite";
  if (f.n_reg < 1 || f.n_reg > R) return "projection count outside [1, max_projections]";
  if (f.trustworthy != 0 && f.trustworthy != 1) return "trustworthy flag: not 0 or 1";
  for (int r = 0; r < f.n_reg; ++r) {
    if (!(f.SSs2(r) > 0.0)) return "projection variance: not positive";
    if (!(f.sum_w(r) > 0.0) || !(f.n_data(r) >= 0.0)) return "weight sums: not positive";
    if (!(f.lambda(r) > 0.0 && f.lambda(r) <= 1.0)) return "forgetting factor outside (0, 1]";
  }
  return {};
}

std::string Lwpr::check() const {
  const std::string problem = config_.validate();
  if (!problem.empty()) return problem;
  const LwprConfig& c = config_;
  if (c.input_scale.size() != c.input_size) return "input_scale: not resolved";
  if (c.max_projections < 1 || c.init_projections > c.max_projections)
    return "max_projections: not resolved";
  if (subs_.size() != static_cast<std::size_t>(c.output_size)) return "fields: not allocated";
  const std::size_t capacity = static_cast<std::size_t>(c.max_fields);
  for (std::size_t i = 0; i < subs_.size(); ++i) {
    const Submodel& sub = subs_[i];
    const std::string where = "output " + std::to_string(i) + ": ";
    if (sub.pool.size() != capacity || sub.order.size() != capacity)
      return where + "field pool of the wrong size";
    if (sub.count < 0 || sub.count > c.max_fields) return where + "field count out of range";
    std::vector<char> seen(capacity, 0);
    for (int slot : sub.order) {
      if (slot < 0 || static_cast<std::size_t>(slot) >= capacity ||
          seen[static_cast<std::size_t>(slot)])
        return where + "field order is not a permutation";
      seen[static_cast<std::size_t>(slot)] = 1;
    }
    for (int k = 0; k < sub.count; ++k) {
      const std::string bad =
          check_field(sub.pool[static_cast<std::size_t>(sub.order[static_cast<std::size_t>(k)])]);
      if (!bad.empty()) return where + "field " + std::to_string(k) + ": " + bad;
    }
  }
  const Scratch& s = scratch_;
  if (s.x.size() != c.input_size || s.xres.cols() != c.max_projections)
    return "scratch: not allocated";
  if (updates_ < 0 || refused_ < 0 || pruned_ < 0) return "counters: negative";
  return {};
}

}  // namespace epc
