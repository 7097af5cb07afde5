#pragma once
// The human-readable end of `epc build` (and the evaluation part of other commands).
#include <cstdio>
#include <string>
#include <vector>

#include "epc/compiler/build/build.hpp"
#include "epc/compiler/explore/evaluate.hpp"
#include "epc/compiler/explore/table_budget.hpp"
#include "epc/db/database_data.hpp"

namespace epc::cli {

using compiler::BuildFigures;

void print_build_summary(std::FILE* out, const std::string& artifact, const DatabaseData& data,
                         const std::string& stop_reason, const BuildFigures& figures);

/// The held-out figures, the coverage with its interval `ci` (compiler::coverage_interval).
void print_evaluation(std::FILE* out, const std::string& set, const compiler::EvaluationResult& r,
                      const compiler::CoverageInterval& ci, double seconds);

/// The coverage-versus-size curve of the evaluation (compiler::size_curve).
void print_size_curve(std::FILE* out, const std::vector<compiler::SizePoint>& curve);

/// A statistic of `data` by name; NaN when absent.
double statistic(const DatabaseData& data, const std::string& name);

}  // namespace epc::cli
