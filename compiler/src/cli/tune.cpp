// `epc tune CONFIG.yaml --kp KP --kd KD`: gain tuning of the MPC weights against PD gains
// (report section 2.5.1, Alg. 2). Forms the PD law as a state feedback K_des on the config's
// discretized model, fits the diagonal weights Q, R whose finite-horizon LQR gain K_0 (the
// unconstrained MPC's first-input gain) matches it (eq. 2.45, tune/gain_fit.hpp), prints the
// gains and weights, and with -o writes the problem config with the fitted `weights` block.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

#include "commands.hpp"
#include "epc/compiler/config.hpp"
#include "epc/compiler/tune/gain_fit.hpp"
#include "epc/io/output_file.hpp"
#include "options.hpp"

namespace epc::cli {
namespace {

using compiler::DiagonalWeights;

struct TuneOptions {
  std::string config;
  std::string kp;
  std::string kd;
  std::string axes;
  std::string output;
  int horizon = 0;
  int starts = 4;
  double eps = 1e-6;
};
TuneOptions g_tune;

// Axis names per model: axis a is input a and the states a (coordinate) and nu + a (rate).
std::vector<std::string> axis_names(const std::string& model) {
  if (model == "outer_loop") return {"x", "y", "z"};
  if (model == "inner_loop") return {"roll", "pitch", "yaw"};
  return {};
}
std::vector<std::string> input_names(const std::string& model, int nu) {
  if (model == "outer_loop") return {"ax", "ay", "az"};
  if (model == "inner_loop") return {"tau_x", "tau_y", "tau_z"};
  std::vector<std::string> names;
  for (int i = 0; i < nu; ++i) names.push_back("u" + std::to_string(i));
  return names;
}

std::string join(const std::vector<std::string>& items, const char* sep = ", ") {
  std::string s;
  for (const std::string& i : items) s += (s.empty() ? "" : sep) + i;
  return s;
}

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> parts;
  std::string item;
  std::istringstream in(s);
  while (std::getline(in, item, ',')) parts.push_back(item);
  if (!s.empty() && s.back() == ',') parts.emplace_back();
  return parts;
}

// %.10g: ten significant digits round-trip the fit far below its residual and stay readable.
std::string num(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}
std::string list(const Vec& v) {
  std::string s = "[";
  for (Index i = 0; i < v.size(); ++i) s += (i ? ", " : "") + num(v(i));
  return s + "]";
}
// The value written to the file, read back: the residual reported is that of the file.
Vec rounded(const Vec& v) {
  Vec r(v.size());
  for (Index i = 0; i < v.size(); ++i) r(i) = std::strtod(num(v(i)).c_str(), nullptr);
  return r;
}

// One positive (kp) or non-negative (kd) number for every axis, or one per axis.
bool parse_gains(const std::string& option, const std::string& text, std::size_t count,
                 bool allow_zero, const std::vector<std::string>& axes, Vec& out) {
  const std::vector<std::string> parts = split(text);
  bool ok = parts.size() == 1 || parts.size() == count;
  std::vector<double> values;
  for (const std::string& p : parts) {
    char* end = nullptr;
    const double v = std::strtod(p.c_str(), &end);
    if (p.empty() || end != p.c_str() + p.size() || !std::isfinite(v) ||
        !(allow_zero ? v >= 0 : v > 0))
      ok = false;
    values.push_back(v);
  }
  if (!ok) {
    std::fprintf(stderr,
                 "epc tune: %s '%s': expected one %s number for every axis or %zu comma-separated "
                 "ones (one per axis: %s)\n",
                 option.c_str(), text.c_str(), allow_zero ? "non-negative" : "positive", count,
                 join(axes).c_str());
    return false;
  }
  out.resize(static_cast<Index>(count));
  for (std::size_t a = 0; a < count; ++a)
    out(static_cast<Index>(a)) = values.size() == 1 ? values[0] : values[a];
  return true;
}

void print_matrix_rows(const char* label, const Mat& K, const std::vector<std::string>& rows,
                       const std::vector<bool>& row_used) {
  for (Index i = 0; i < K.rows(); ++i) {
    if (!row_used[static_cast<std::size_t>(i)]) continue;
    std::printf("  %-8s %-6s", label, rows[static_cast<std::size_t>(i)].c_str());
    for (Index c = 0; c < K.cols(); ++c) std::printf(" %11.5g", K(i, c) == 0.0 ? 0.0 : K(i, c));
    std::printf("\n");
  }
}

void print_weights(const char* label, const Vec& v) {
  std::printf("  %-15s", label);
  for (Index i = 0; i < v.size(); ++i) std::printf(" %11.5g", v(i));
  std::printf("\n");
}

// The problem config's text with its top-level `weights` block replaced; error non-empty
// when the block is not found in a form this rewrite understands.
std::string rewrite_weights(const std::string& text, const DiagonalWeights& w, std::string& error) {
  std::vector<std::string> lines;
  {
    std::istringstream in(text);
    std::string line;
    while (std::getline(in, line)) lines.push_back(line);
  }
  auto indented = [](const std::string& l) { return !l.empty() && (l[0] == ' ' || l[0] == '\t'); };
  auto filler = [](const std::string& l) {  // blank or a comment: belongs where it leads
    const std::size_t p = l.find_first_not_of(" \t\r");
    return p == std::string::npos || l[p] == '#';
  };
  std::size_t begin = lines.size();
  for (std::size_t i = 0; i < lines.size(); ++i)
    if (lines[i].rfind("weights:", 0) == 0) {
      if (begin != lines.size()) {
        error = "more than one top-level 'weights' key";
        return {};
      }
      begin = i;
    }
  if (begin == lines.size()) {
    error = "no top-level 'weights:' line";
    return {};
  }
  const std::string rest = lines[begin].substr(8);
  const std::size_t first = rest.find_first_not_of(" \t");
  std::string head_comment;
  std::size_t end = begin + 1;
  std::string indent = "  ";
  struct Carried {
    std::string state, input, terminal;
  } comments;
  if (first == std::string::npos || rest[first] == '#') {
    if (first != std::string::npos) head_comment = "  " + rest.substr(first);
    // The block: indented lines, and blank or comment lines followed by more of them.
    for (std::size_t i = begin + 1; i < lines.size(); ++i) {
      if (indented(lines[i]) && !filler(lines[i])) {
        end = i + 1;
      } else if (!filler(lines[i])) {
        break;
      }
    }
    bool indent_set = false;
    for (std::size_t i = begin + 1; i < end; ++i) {
      const std::string& l = lines[i];
      if (filler(l)) continue;
      const std::size_t p = l.find_first_not_of(" \t");
      if (!indent_set) {
        indent = l.substr(0, p);
        indent_set = true;
      }
      const std::string body = l.substr(p);
      const std::size_t close = body.rfind(']');
      const std::size_t hash = body.find('#', close == std::string::npos ? 0 : close);
      // The comment after a one-line list, with its original spacing.
      const std::string comment =
          close != std::string::npos && hash != std::string::npos ? body.substr(close + 1) : "";
      if (body.rfind("state:", 0) == 0) comments.state = comment;
      if (body.rfind("input:", 0) == 0) comments.input = comment;
      if (body.rfind("terminal_state:", 0) == 0) comments.terminal = comment;
    }
  } else if (rest[first] == '{') {
    if (rest.find('}') == std::string::npos) {
      error = "'weights' is a flow mapping over several lines; write it as a block";
      return {};
    }
    const std::size_t hash = rest.find('#', rest.rfind('}'));
    if (hash != std::string::npos) head_comment = "  " + rest.substr(hash);
  } else {
    error = "'weights' is neither a block nor a one-line flow mapping";
    return {};
  }

  std::vector<std::string> block;
  block.push_back("weights:" + head_comment);
  block.push_back(indent + "state: " + list(w.state) + comments.state);
  block.push_back(indent + "input: " + list(w.input) + comments.input);
  if (w.terminal.size() > 0)
    block.push_back(indent + "terminal_state: " + list(w.terminal) + comments.terminal);
  std::string out;
  for (std::size_t i = 0; i < begin; ++i) out += lines[i] + "\n";
  for (const std::string& l : block) out += l + "\n";
  for (std::size_t i = end; i < lines.size(); ++i) out += lines[i] + "\n";
  return out;
}

bool same(const Vec& a, const Vec& b) {
  return a.size() == b.size() && a == b;
}

// Everything but the weights must be the same problem: dynamics, horizon and constraints.
std::string same_problem(const MpcProblem& a, const MpcProblem& b) {
  if (a.nx != b.nx || a.nu != b.nu || a.N != b.N || a.dt != b.dt) return "sizes or step";
  if (a.A != b.A || a.B != b.B) return "dynamics";
  for (int k = 0; k < a.N; ++k) {
    if (a.Gx[k].rows() != b.Gx[k].rows() || a.Gu[k].rows() != b.Gu[k].rows() ||
        a.Gx[k] != b.Gx[k] || a.Gu[k] != b.Gu[k] || a.gx[k] != b.gx[k] || a.gu[k] != b.gu[k])
      return "constraints at step " + std::to_string(k);
  }
  return {};
}

int run_tune(const TuneOptions& o) {
  using namespace epc::compiler;
  if (!o.output.empty())
    if (const std::string bad = io::check_output_path(o.output, {o.config}); !bad.empty()) {
      std::fprintf(stderr, "epc tune: -o %s; nothing written\n", bad.c_str());
      return 2;
    }
  const ProjectConfig project = load_project_config(o.config);
  if (!o.output.empty()) {
    // Rewriting the problem config in place is the usual wish, and fine: it is read
    // completely before the new file replaces it. The vehicle and the build config are not.
    const std::string bad = io::check_output_path(o.output, {o.config, project.vehicle_file});
    if (!bad.empty()) {
      std::fprintf(stderr, "epc tune: -o %s; nothing written\n", bad.c_str());
      return 2;
    }
  }
  const ProblemConfig& problem = project.problem;
  const std::vector<std::string> axes = axis_names(problem.model);
  if (axes.empty()) {
    std::fprintf(stderr,
                 "epc tune: %s: model '%s' is not a chain of double integrators per axis, so PD "
                 "gains have no state-feedback form; expected a config of model outer_loop or "
                 "inner_loop (tune the full-state weights by hand, report section 2.5.2)\n",
                 problem.file.c_str(), problem.model.c_str());
    return 2;
  }
  const std::size_t naxes = axes.size();

  std::vector<bool> selected(naxes, o.axes.empty());
  std::vector<std::string> chosen;
  if (!o.axes.empty()) {
    for (const std::string& name : split(o.axes)) {
      std::size_t a = 0;
      while (a < naxes && axes[a] != name) ++a;
      if (a == naxes || selected[a]) {
        std::fprintf(stderr,
                     "epc tune: --axes '%s': %s axis '%s'; expected a comma-separated subset of "
                     "%s\n",
                     o.axes.c_str(), a == naxes ? "unknown" : "repeated", name.c_str(),
                     join(axes).c_str());
        return 2;
      }
      selected[a] = true;
    }
  }
  for (std::size_t a = 0; a < naxes; ++a)
    if (selected[a]) chosen.push_back(axes[a]);
  Vec kp_sel, kd_sel;
  if (!parse_gains("--kp", o.kp, chosen.size(), false, chosen, kp_sel) ||
      !parse_gains("--kd", o.kd, chosen.size(), true, chosen, kd_sel))
    return 2;

  const MpcProblem p = build_problem(problem, project.vehicle.params, o.horizon);
  if (p.nu != static_cast<int>(naxes)) {
    std::fprintf(stderr, "epc tune: %s: model '%s' has %d inputs, expected %zu axes\n",
                 problem.file.c_str(), problem.model.c_str(), p.nu, naxes);
    return 2;
  }
  // Gains of the axes not tuned are 0 in K_des; the mask keeps them out of the fit.
  Vec kp = Vec::Zero(p.nu), kd = Vec::Zero(p.nu);
  GainFitOptions fit;
  fit.starts = o.starts;
  fit.eps_relative = o.eps;
  fit.mask = Mat::Zero(p.nu, p.nx);
  fit.free_state.assign(static_cast<std::size_t>(p.nx), false);
  fit.free_input.assign(static_cast<std::size_t>(p.nu), false);
  for (std::size_t a = 0, s = 0; a < naxes; ++a) {
    if (!selected[a]) continue;
    const Index ai = static_cast<Index>(a);
    kp(ai) = kp_sel(static_cast<Index>(s));
    kd(ai) = kd_sel(static_cast<Index>(s));
    ++s;
    fit.free_state[a] = fit.free_state[a + naxes] = true;
    fit.free_input[a] = true;
    for (std::size_t b = 0; b < naxes; ++b)
      if (selected[b]) {
        fit.mask(static_cast<Index>(b), ai) = 1.0;
        fit.mask(static_cast<Index>(b), ai + p.nu) = 1.0;
      }
  }
  const PdFeedback pd = pd_state_feedback(p, kp, kd);
  if (!pd.ok()) {
    std::fprintf(stderr, "epc tune: %s: model '%s': %s\n", problem.file.c_str(),
                 problem.model.c_str(), pd.error.c_str());
    return 2;
  }
  const DiagonalWeights initial{problem.state_weight, problem.input_weight,
                                problem.terminal_state_weight};
  const GainFitResult r = fit_gains(p.A, p.B, p.N, pd.K, initial, fit);
  if (!r.error.empty()) {
    std::fprintf(stderr, "epc tune: %s: %s\n", problem.file.c_str(), r.error.c_str());
    return 2;
  }

  // What is reported and written: the weights as printed to the file.
  DiagonalWeights written{rounded(r.weights.state), rounded(r.weights.input),
                          r.weights.terminal.size() > 0 ? rounded(r.weights.terminal) : Vec()};
  const Mat K = lqr_of_weights(p.A, p.B, p.N, written).K[0];
  const Mat diff = (K - pd.K).cwiseProduct(fit.mask);
  const double max_err = diff.cwiseAbs().maxCoeff();
  double cost = 0;
  for (Index i = 0; i < diff.size(); ++i)
    cost += std::sqrt(diff(i) * diff(i) + r.eps * r.eps) - r.eps;

  const std::vector<std::string> states = state_names(problem.model);
  const std::vector<std::string> inputs = input_names(problem.model, p.nu);
  std::vector<bool> rows(static_cast<std::size_t>(p.nu));
  for (std::size_t a = 0; a < naxes; ++a) rows[a] = selected[a];
  auto gains_text = [&](const Vec& g) {
    std::string s = "[";
    for (std::size_t a = 0, i = 0; a < naxes; ++a)
      if (selected[a]) s += (i++ ? ", " : "") + num(g(static_cast<Index>(a)));
    return s + "]";
  };
  std::printf("epc tune: %s, problem %s (model %s, horizon %d, dt %g s)\n", o.config.c_str(),
              std::filesystem::path(problem.file).lexically_normal().string().c_str(),
              problem.model.c_str(), p.N, p.dt);
  std::printf("  PD gains on axes %s: kp = %s, kd = %s\n", join(chosen).c_str(),
              gains_text(kp).c_str(), gains_text(kd).c_str());
  std::printf("\n  gains u = K x    ");
  for (const std::string& s : states) std::printf(" %11s", s.c_str());
  std::printf("\n");
  print_matrix_rows("desired", pd.K, inputs, rows);
  print_matrix_rows("fitted", K, inputs, rows);
  std::printf("\n  weights        ");
  for (const std::string& s : states) std::printf(" %11s", s.c_str());
  std::printf("\n");
  print_weights("state (was)", initial.state);
  print_weights("state (fitted)", written.state);
  if (initial.terminal.size() > 0) {
    print_weights("terminal (was)", initial.terminal);
    print_weights("terminal (fit)", written.terminal);
  }
  std::printf("                 ");
  for (const std::string& s : inputs) std::printf(" %11s", s.c_str());
  std::printf("\n");
  print_weights("input (was)", initial.input);
  print_weights("input (fitted)", written.input);
  std::vector<std::string> held;
  for (const FitVariable& v : r.normalisation)
    held.push_back(inputs[static_cast<std::size_t>(v.index)]);
  std::printf("  held fixed (the scale of each decoupled subsystem): input weight of %s\n",
              held.empty() ? "none" : join(held).c_str());
  if (!r.at_bound.empty()) {
    std::vector<std::string> names;
    for (const FitVariable& v : r.at_bound) {
      const std::size_t i = static_cast<std::size_t>(v.index);
      names.push_back(v.kind == FitVariable::Kind::kInput      ? "input " + inputs[i]
                      : v.kind == FitVariable::Kind::kTerminal ? "terminal " + states[i]
                                                               : states[i]);
    }
    std::printf(
        "  at the edge      %s\n"
        "                   (driven to the end of the allowed range, 1e-6..1e6 of the held "
        "weight:\n                   no weights in it reproduce these gains more closely)\n",
        join(names).c_str());
  }
  std::printf("\n  residual         max |K - K_des| = %.3g (%.3g of max |K_des|), J = %.6g\n",
              max_err, max_err / r.scale, cost);
  std::printf(
      "  at the start     max |K - K_des| = %.3g, J = %.6g   (eq. 2.45, pseudo-Huber eps %.3g)\n",
      r.initial_max_abs_error, r.initial_cost, r.eps);
  int iterations = 0;
  for (const GainFitStart& s : r.starts) iterations += s.iterations;
  std::printf("  Ipopt            %s (best of %zu start%s, %d iterations in all)\n",
              r.message.c_str(), r.starts.size(), r.starts.size() == 1 ? "" : "s", iterations);
  if (o.horizon > 0 && o.horizon != problem.horizon)
    std::printf("  note: fitted at horizon %d; the problem config's MPC horizon is %d\n", p.N,
                problem.horizon);
  if (!r.success) {
    std::fprintf(stderr, "epc tune: the fit did not converge (%s); nothing written\n",
                 r.message.c_str());
    return 1;
  }
  if (o.output.empty()) return 0;

  // The file: the problem config's own text with the weights block replaced, checked by
  // loading it back before it replaces OUT.
  std::string original;
  {
    std::ifstream in(problem.file, std::ios::binary);
    std::ostringstream ss;
    ss << in.rdbuf();
    original = ss.str();
    if (!in && !in.eof()) {
      std::fprintf(stderr, "epc tune: %s: cannot read the problem config\n", problem.file.c_str());
      return 2;
    }
  }
  std::string error;
  const std::string body = rewrite_weights(original, written, error);
  if (!error.empty()) {
    std::fprintf(stderr, "epc tune: %s: cannot rewrite the weights: %s\n", problem.file.c_str(),
                 error.c_str());
    return 2;
  }
  std::string command = "epc tune " + o.config + " --kp " + o.kp + " --kd " + o.kd;
  if (!o.axes.empty()) command += " --axes " + o.axes;
  if (o.horizon > 0) command += " --horizon " + std::to_string(o.horizon);
  if (o.starts != 4) command += " --starts " + std::to_string(o.starts);
  if (o.eps != 1e-6) command += " --eps " + num(o.eps);
  command += " -o " + o.output;
  std::ostringstream head;
  head << "# Weights fitted by `epc tune` (report section 2.5.1, eq. 2.45) to the PD gains\n"
       << "#   kp = " << gains_text(kp) << ", kd = " << gains_text(kd) << " on axes "
       << join(chosen) << ":\n"
       << "# the unconstrained MPC's first-input gain K_0 (horizon " << p.N
       << ") against K_des = -G^-1 [kp kd]\n"
       << "# has max |K_0 - K_des| = " << num(max_err) << " (" << num(max_err / r.scale)
       << " of max |K_des|),\n# J = " << num(cost) << " (pseudo-Huber eps " << num(r.eps) << ").\n";
  if (o.horizon > 0 && o.horizon != problem.horizon)
    head << "# Fitted at horizon " << p.N << "; this file's MPC horizon is " << problem.horizon
         << ".\n";
  head << "# command: " << command << "\n";

  auto give_up = [&](const std::string& why, int code) {
    std::fprintf(stderr, "epc tune: -o %s: %s; nothing written\n", o.output.c_str(), why.c_str());
    return code;
  };
  io::OutputFile out(o.output);  // removes its temporary on every early return
  if (std::string e = out.open(); !e.empty()) return give_up(e, 2);
  if (std::string e = out.write(head.str() + body); !e.empty()) return give_up(e, 1);
  try {
    ProblemConfig back = load_problem_config(out.temp_path());
    back.file = problem.file;  // messages of build_problem name the original
    const bool weights_equal = same(back.state_weight, written.state) &&
                               same(back.input_weight, written.input) &&
                               same(back.terminal_state_weight, written.terminal);
    const std::string differs =
        same_problem(build_problem(back, project.vehicle.params, o.horizon), p);
    if (!weights_equal || !differs.empty())
      return give_up(
          "internal error: the rewritten config does not read back as the same "
          "problem with the fitted weights (" +
              (weights_equal ? differs : std::string("weights")) + ")",
          1);
  } catch (const ConfigError& e) {
    return give_up(std::string("internal error: the rewritten config does not load: ") + e.what(),
                   1);
  }
  if (std::string e = out.commit(); !e.empty()) return give_up(e, 1);
  std::printf("  wrote            %s\n", o.output.c_str());
  return 0;
}

}  // namespace

void register_tune(CLI::App& app) {
  CLI::App* sub = app.add_subcommand(
      "tune", "Fit the MPC weights to PD gains (finite-horizon LQR gain matching, eq. 2.45)");
  sub->add_option("config", g_tune.config, "Build or project config (vehicle and problem)")
      ->required()
      ->check(CLI::ExistingFile);
  sub->add_option("--kp", g_tune.kp,
                  "Proportional gain: one number for every axis, or one per axis (4,4,6)")
      ->required();
  sub->add_option("--kd", g_tune.kd,
                  "Derivative gain: one number for every axis, or one per axis (3,3,4)")
      ->required();
  sub->add_option("--axes", g_tune.axes,
                  "Axes to tune, comma-separated (outer_loop: x,y,z; inner_loop: roll,pitch,yaw); "
                  "the others keep their weights (default: all)");
  sub->add_option("-o,--output", g_tune.output,
                  "Problem config to write: the config's problem file with the fitted weights");
  sub->add_option("--horizon", g_tune.horizon, "Horizon N of the fit (default: the problem's)")
      ->check(IntegerIn(1, 200));
  sub->add_option("--starts", g_tune.starts, "Starting points of the multistart")
      ->check(IntegerIn(1, 100))
      ->capture_default_str();
  sub->add_option("--eps", g_tune.eps, "Smoothing of |d| (pseudo-Huber), relative to max |K_des|")
      ->check(FiniteNumber(1e-12, 1.0))
      ->capture_default_str();
  sub->callback([] { set_command([] { return run_tune(g_tune); }); });
}

}  // namespace epc::cli
