#pragma once
// Linear least squares for identification: a streaming (blocked, "tall-skinny") QR of
// [A | b] that never holds A in memory, its rank/conditioning analysis, and a
// bound-constrained solve of the same problem through NLopt.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <nlopt.hpp>

namespace pihyst::identify {

// Accumulates rows of [A | b] in blocks and folds each block into the (p+1)x(p+1)
// triangular factor R_aug of the stacked matrix by Householder QR. At the end
// R = R_aug(0:p, 0:p), c = R_aug(0:p, p) (= Q^T b) and |R_aug(p, p)| = ||A x* - b||:
// the same factor as a QR of the whole matrix, with O(block * p) memory.
class QrAccumulator {
 public:
  explicit QrAccumulator(std::size_t p, std::size_t block = 2048)
      : p_(p), block_rows_(block), buf_(static_cast<Eigen::Index>(block + p + 1), static_cast<Eigen::Index>(p + 1)) {
    buf_.setZero();
  }
  std::size_t parameters() const { return p_; }
  std::size_t rows() const { return rows_; }

  // a has p entries.
  void add(const double* a, double b) {
    const auto i = static_cast<Eigen::Index>(p_ + 1 + fill_);
    for (std::size_t j = 0; j < p_; ++j) buf_(i, static_cast<Eigen::Index>(j)) = a[j];
    buf_(i, static_cast<Eigen::Index>(p_)) = b;
    ++fill_;
    ++rows_;
    if (fill_ == block_rows_) flush();
  }

  // The final factor (flushes the last block).
  Eigen::MatrixXd factor() {
    flush();
    const auto q = static_cast<Eigen::Index>(p_ + 1);
    return buf_.topRows(q).triangularView<Eigen::Upper>();
  }

 private:
  void flush() {
    if (fill_ == 0) return;
    const auto q = static_cast<Eigen::Index>(p_ + 1);
    const auto used = q + static_cast<Eigen::Index>(fill_);
    Eigen::HouseholderQR<Eigen::MatrixXd> qr(buf_.topRows(used));
    Eigen::MatrixXd r = qr.matrixQR().topRows(std::min(used, q)).triangularView<Eigen::Upper>();
    buf_.setZero();
    buf_.topRows(r.rows()) = r;
    fill_ = 0;
  }

  std::size_t p_;
  std::size_t block_rows_;
  std::size_t fill_ = 0;
  std::size_t rows_ = 0;
  Eigen::MatrixXd buf_;
};

// Unconstrained solution of min ||A x - b|| from R and c, with the conditioning check:
// the columns are scaled to unit norm (the conditioning of the scaled problem is what
// limits the accuracy), then an SVD of the scaled R gives the singular values. The
// problem is rank deficient when sigma_min < rank_tolerance * sigma_max.
struct LsSolution {
  Eigen::VectorXd x;
  Eigen::VectorXd column_norms;
  Eigen::VectorXd singular_values;  // of the column-scaled R, descending
  double condition_number = std::numeric_limits<double>::infinity();
  std::size_t rank = 0;
  std::size_t zero_column = std::numeric_limits<std::size_t>::max();  // a column that is all zero
  std::size_t weakest = std::numeric_limits<std::size_t>::max();  // largest entry of the null direction
  double residual_norm = 0.0;
  bool ok = false;
};

inline LsSolution solve_unconstrained(const Eigen::MatrixXd& raug, double rank_tolerance) {
  LsSolution s;
  const Eigen::Index p = raug.rows() - 1;
  const Eigen::MatrixXd r = raug.topLeftCorner(p, p);
  const Eigen::VectorXd c = raug.col(p).head(p);
  s.residual_norm = std::fabs(raug(p, p));
  s.column_norms = r.colwise().norm().transpose();
  for (Eigen::Index j = 0; j < p; ++j)
    if (!(s.column_norms(j) > 0)) {
      s.zero_column = static_cast<std::size_t>(j);
      s.condition_number = std::numeric_limits<double>::infinity();
      return s;
    }
  const Eigen::MatrixXd rs = r * s.column_norms.cwiseInverse().asDiagonal();
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(rs, Eigen::ComputeFullV);
  s.singular_values = svd.singularValues();
  const double smax = s.singular_values(0), smin = s.singular_values(p - 1);
  s.condition_number = smin > 0 ? smax / smin : std::numeric_limits<double>::infinity();
  s.rank = 0;
  for (Eigen::Index j = 0; j < p; ++j)
    if (s.singular_values(j) > rank_tolerance * smax) ++s.rank;
  if (s.rank < static_cast<std::size_t>(p)) {
    Eigen::Index idx = 0;
    svd.matrixV().col(p - 1).cwiseAbs().maxCoeff(&idx);
    s.weakest = static_cast<std::size_t>(idx);
    return s;
  }
  const Eigen::VectorXd xs = rs.triangularView<Eigen::Upper>().solve(c);
  s.x = xs.cwiseQuotient(s.column_norms);
  s.ok = s.x.allFinite();
  return s;
}

inline const char* nlopt_result_name(nlopt::result r) {
  switch (r) {
    case nlopt::FAILURE: return "FAILURE";
    case nlopt::INVALID_ARGS: return "INVALID_ARGS";
    case nlopt::OUT_OF_MEMORY: return "OUT_OF_MEMORY";
    case nlopt::ROUNDOFF_LIMITED: return "ROUNDOFF_LIMITED";
    case nlopt::FORCED_STOP: return "FORCED_STOP";
    case nlopt::SUCCESS: return "SUCCESS";
    case nlopt::STOPVAL_REACHED: return "STOPVAL_REACHED";
    case nlopt::FTOL_REACHED: return "FTOL_REACHED";
    case nlopt::XTOL_REACHED: return "XTOL_REACHED";
    case nlopt::MAXEVAL_REACHED: return "MAXEVAL_REACHED";
    case nlopt::MAXTIME_REACHED: return "MAXTIME_REACHED";
    default: return "UNKNOWN";
  }
}

struct SolverOutcome {
  nlopt::result status = nlopt::FAILURE;
  std::string message;  // "NLopt LD_SLSQP: XTOL_REACHED after 12 evaluations"
  std::size_t evaluations = 0;
  bool ok = false;  // a success code (or a round-off-limited stop at a feasible point)
};

// min ||G phi - h||^2 subject to lb <= phi <= ub (bounds are kept exactly), from phi0.
// Columns of G are scaled to unit norm inside. NLopt LD_SLSQP with the exact gradient.
inline SolverOutcome solve_bounded_ls(const Eigen::MatrixXd& g, const Eigen::VectorXd& h, const std::vector<double>& lb,
                                      const std::vector<double>& ub, std::vector<double>& phi, int max_evaluations) {
  const auto p = static_cast<std::size_t>(g.cols());
  Eigen::VectorXd s = g.colwise().norm().transpose();
  for (Eigen::Index j = 0; j < s.size(); ++j)
    if (!(s(j) > 0)) s(j) = 1.0;
  const Eigen::MatrixXd gs = g * s.cwiseInverse().asDiagonal();
  const double hn = std::max(h.squaredNorm(), std::numeric_limits<double>::min());
  struct Ctx {
    const Eigen::MatrixXd* gs;
    const Eigen::VectorXd* h;
    double scale;
    std::size_t evals;
  } ctx{&gs, &h, 1.0 / hn, 0};
  auto f = [](unsigned n, const double* x, double* grad, void* data) -> double {
    auto* c = static_cast<Ctx*>(data);
    ++c->evals;
    const Eigen::Map<const Eigen::VectorXd> xv(x, static_cast<Eigen::Index>(n));
    const Eigen::VectorXd res = (*c->gs) * xv - *c->h;
    if (grad) {
      Eigen::Map<Eigen::VectorXd> gv(grad, static_cast<Eigen::Index>(n));
      gv = 2.0 * c->scale * (c->gs->transpose() * res);
    }
    return c->scale * res.squaredNorm();
  };
  nlopt::opt opt(nlopt::LD_SLSQP, static_cast<unsigned>(p));
  std::vector<double> lbs(p), ubs(p), xs(p);
  for (std::size_t j = 0; j < p; ++j) {
    const double sj = s(static_cast<Eigen::Index>(j));
    lbs[j] = std::isfinite(lb[j]) ? lb[j] * sj : -HUGE_VAL;
    ubs[j] = std::isfinite(ub[j]) ? ub[j] * sj : HUGE_VAL;
    xs[j] = std::min(std::max(phi[j] * sj, lbs[j]), ubs[j]);
  }
  opt.set_lower_bounds(lbs);
  opt.set_upper_bounds(ubs);
  opt.set_min_objective(f, &ctx);
  opt.set_ftol_rel(1e-15);
  opt.set_xtol_rel(1e-12);
  opt.set_maxeval(max_evaluations);
  SolverOutcome out;
  double fmin = 0;
  try {
    out.status = opt.optimize(xs, fmin);
    out.ok = out.status > 0;
  } catch (const nlopt::roundoff_limited&) {
    out.status = nlopt::ROUNDOFF_LIMITED;
    out.ok = true;  // the point is feasible (bounds are exact); the objective is at round-off
  } catch (const std::exception& e) {
    out.status = nlopt::FAILURE;
    out.message = std::string("NLopt LD_SLSQP failed: ") + e.what();
  }
  out.evaluations = ctx.evals;
  if (out.message.empty())
    out.message = std::string("NLopt LD_SLSQP: ") + nlopt_result_name(out.status) + " after " +
                  std::to_string(out.evaluations) + " evaluations";
  for (std::size_t j = 0; j < p; ++j) {
    // bounds hold exactly: clamp away any round-off of the scaling
    double v = xs[j] / s(static_cast<Eigen::Index>(j));
    if (std::isfinite(lb[j])) v = std::max(v, lb[j]);
    if (std::isfinite(ub[j])) v = std::min(v, ub[j]);
    phi[j] = v;
  }
  return out;
}

}  // namespace pihyst::identify
