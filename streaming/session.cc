#include "streaming/session.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <cmath>
#include <deque>
#include <limits>
#include <mutex>
#include <numeric>
#include <utility>
#include <cstdio>
#include <cstdlib>

#include "streaming/rigid.h"

namespace mend::streaming {
namespace {

using Eigen::MatrixXd;
using Eigen::Vector3d;
using Eigen::VectorXd;

constexpr int kMinTrainingFrames = 8;
constexpr int kMinCoObserved = 10;        // pair statistics need this many shared frames
// A marker's ranking of candidate neighbours keeps this many (8 times the
// most neighbours a model takes): a model lacks neighbours only where more
// than 84 of them are missing at once, and a ranking costs 4 bytes a marker,
// not 4 M (67 MB a model at 4096 markers).
constexpr size_t kMaxRanked = 96;

Vector3d Point(const VectorXd& p, int m) { return p.segment<3>(3 * m); }

bool Finite3(const VectorXd& p, int m, double limit) {
  for (int k = 0; k < 3; ++k) {
    const double v = p(3 * m + k);
    if (!std::isfinite(v) || std::abs(v) > limit) return false;
  }
  return true;
}

// ---------------------------------------------------------------------------
// What a background window solve produces.
struct Model {
  // Pair statistics: rankings_[m] = other markers ordered by the standard
  // deviation of their distance to m plus proximity_weight times their mean
  // distance (most rigid first, the nearer of equally rigid ones first); at
  // most kMaxRanked of them.
  std::vector<std::vector<int>> rankings;
  // Global model (aligned frame): reference shape, mean, basis.
  VectorXd reference;                // 3M
  std::vector<uint8_t> reference_known;
  VectorXd mean;                     // 3M
  MatrixXd basis;                    // 3M x r, orthonormal columns
  MatrixXd gram;                     // basis' basis (r x r), made with it: adopting costs no product
  double global_rms_mm = 0;          // fit residual of the window solve on observed entries
  bool converged = false;
  int iterations = 0;
};

// The sanitised input of consecutive frames, row per frame, in the layout a
// window solve reads. A session fills one chunk at a time and seals it when
// full or when a solve takes the window; a sealed chunk is immutable and
// shared by the session and any job that needs it, so taking a window solve
// copies pointers, not the window (the copy would land on the per-frame path).
//
// Pair sums: the sums a window solve's pair statistics add up (each
// co-observed pair's distance, squared distance, and frame count), over
// rows [lo, hi) of one chunk, for pairs a < b packed row by row (PairIndex).
struct PairSums {
  std::vector<double> sum, sum2;
  std::vector<int> count;
  void Zero(int markers) {
    const size_t pairs = static_cast<size_t>(markers) * (markers - 1) / 2;
    sum.assign(pairs, 0.0);
    sum2.assign(pairs, 0.0);
    count.assign(pairs, 0);
  }
  void Add(const PairSums& o) {
    for (size_t k = 0; k < sum.size(); ++k) {
      sum[k] += o.sum[k];
      sum2[k] += o.sum2[k];
      count[k] += o.count[k];
    }
  }
};
inline size_t PairIndex(int markers, int a, int b) {  // a < b
  return static_cast<size_t>(a) * (2 * markers - a - 1) / 2 + static_cast<size_t>(b - a - 1);
}

struct FrameChunk {
  static constexpr int kCapacity = 32;
  // A chunk keeps its pair sums (WholePairs) only up to this many markers:
  // they grow as M^2 (20 bytes a pair), its positions as M (768 bytes a
  // marker), and at 160 markers the sums are already twice the positions.
  // Beyond it every solve reads its window frame by frame, as solves did
  // before the sums were kept: more solve time on the other core instead of
  // memory the daemon's budget (SessionMemoryBytes) could not bound.
  static constexpr int kMaxPairSumMarkers = 160;
  static bool KeepsPairSums(int markers) { return markers <= kMaxPairSumMarkers; }
  int64_t first = 0;  // frame number of row 0
  int rows = 0;
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> positions;  // kCapacity x 3M
  Eigen::Matrix<uint8_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> observed;  // kCapacity x M

  // Adds rows [lo, hi)'s pair sums into `out` (sized for `markers`).
  void AccumulatePairs(int markers, int lo, int hi, PairSums* out) const {
    std::vector<int> seen;
    seen.reserve(markers);
    for (int c = lo; c < hi; ++c) {
      const double* p = positions.row(c).data();
      seen.clear();
      for (int m = 0; m < markers; ++m)
        if (observed(c, m)) seen.push_back(m);
      for (size_t i = 0; i < seen.size(); ++i) {
        const int a = seen[i];
        const double* pa = p + 3 * a;
        const size_t row = PairIndex(markers, a, a + 1);  // pair (a, b) at row + b - a - 1
        for (size_t j = i + 1; j < seen.size(); ++j) {
          const int b = seen[j];
          const double* pb = p + 3 * b;
          const double dx = pa[0] - pb[0], dy = pa[1] - pb[1], dz = pa[2] - pb[2];
          const double d = std::sqrt(dx * dx + dy * dy + dz * dz);
          const size_t k = row + static_cast<size_t>(b - a - 1);
          out->sum[k] += d;
          out->sum2[k] += d * d;
          ++out->count[k];
        }
      }
    }
  }
  // The whole chunk's pair sums, computed once by the first solve that
  // covers all of it (a sealed chunk never changes) and reused by every later
  // solve while the chunk is in the window: a solve then sums up its window's
  // chunks instead of every frame's M^2 / 2 distances.
  const PairSums& WholePairs(int markers) const {
    std::call_once(pairs_once_, [&] {
      pairs_.Zero(markers);
      AccumulatePairs(markers, 0, rows, &pairs_);
    });
    return pairs_;
  }

 private:
  mutable std::once_flag pairs_once_;
  mutable PairSums pairs_;
};

// The window snapshot a job works on: frames [first, end) of the chunks.
struct Snapshot {
  std::vector<std::shared_ptr<const FrameChunk>> chunks;
  int64_t first = 0;
  int64_t end = 0;
  int markers = 0;
  VectorXd reference;      // previous reference (may be empty)
  std::vector<uint8_t> reference_known;
  MatrixXd basis;          // warm start (may be empty)
  VectorXd mean;
  // What the session let go of since the last solve (the model a solve
  // replaced, the spent job with the last references to old chunks): freed
  // by the job on its own thread, not on the per-frame path.
  std::vector<std::shared_ptr<const void>> retired;
};

// Calls fn(r, chunk, c) for every frame of the snapshot in order: r its row
// in the window, c its row in `chunk`.
template <typename F>
void ForEachWindowRow(const Snapshot& snap, F&& fn) {
  for (const auto& chunk : snap.chunks) {
    const int64_t lo = std::max(snap.first, chunk->first);
    const int64_t hi = std::min(snap.end, chunk->first + chunk->rows);
    for (int64_t f = lo; f < hi; ++f)
      fn(static_cast<int>(f - snap.first), *chunk, static_cast<int>(f - chunk->first));
  }
}

// The snapshot's frames as a W x 3M matrix and a W x M mask.
void MaterialiseWindow(const Snapshot& snap, MatrixXd* x, Mask* obs) {
  const int rows = static_cast<int>(snap.end - snap.first);
  x->resize(rows, 3 * snap.markers);
  obs->resize(rows, snap.markers);
  ForEachWindowRow(snap, [&](int r, const FrameChunk& chunk, int c) {
    x->row(r) = chunk.positions.row(c);
    for (int m = 0; m < snap.markers; ++m) (*obs)(r, m) = chunk.observed(c, m) != 0;
  });
}

// Iterative Procrustes: aligns each frame's visible markers to a reference,
// then makes the reference the mean aligned shape. Returns per-frame transforms.
std::vector<RigidTransform> AlignWindow(const MatrixXd& x, const Mask& obs, VectorXd* reference,
                                        std::vector<uint8_t>* known, int iterations) {
  const int frames = static_cast<int>(x.rows());
  const int markers = static_cast<int>(obs.cols());
  std::vector<RigidTransform> transforms(frames);
  if (reference->size() != 3 * markers || known->size() != static_cast<size_t>(markers) ||
      std::count(known->begin(), known->end(), 1) < 3) {
    // Start from the frame that sees the most markers.
    int best = 0;
    for (int f = 1; f < frames; ++f)
      if (obs.row(f).count() > obs.row(best).count()) best = f;
    *reference = x.row(best).transpose();
    known->assign(markers, 0);
    for (int m = 0; m < markers; ++m) (*known)[m] = obs(best, m) ? 1 : 0;
  }
  for (int it = 0; it < iterations; ++it) {
    VectorXd sum = VectorXd::Zero(3 * markers);
    std::vector<int> count(markers, 0);
    for (int f = 0; f < frames; ++f) {
      std::vector<int> common;
      for (int m = 0; m < markers; ++m)
        if (obs(f, m) && (*known)[m]) common.push_back(m);
      if (common.size() < 3) {
        transforms[f] = RigidTransform();
        continue;
      }
      Eigen::Matrix3Xd from(3, common.size()), to(3, common.size());
      for (size_t i = 0; i < common.size(); ++i) {
        from.col(i) = Point(x.row(f).transpose(), common[i]);
        to.col(i) = reference->segment<3>(3 * common[i]);
      }
      transforms[f] = FitRigid(from, to);
      for (int m = 0; m < markers; ++m) {
        if (!obs(f, m)) continue;
        sum.segment<3>(3 * m) += transforms[f].Apply(x.block<1, 3>(f, 3 * m).transpose());
        ++count[m];
      }
    }
    for (int m = 0; m < markers; ++m) {
      if (count[m] > 0) {
        reference->segment<3>(3 * m) = sum.segment<3>(3 * m) / count[m];
        (*known)[m] = 1;
      }
    }
    // Keep the reference centred so its frame does not drift between solves.
    Vector3d c = Vector3d::Zero();
    int n = 0;
    for (int m = 0; m < markers; ++m)
      if ((*known)[m]) {
        c += reference->segment<3>(3 * m);
        ++n;
      }
    if (n) {
      c /= n;
      for (int m = 0; m < markers; ++m)
        if ((*known)[m]) reference->segment<3>(3 * m) -= c;
    }
  }
  return transforms;
}

// Warm-started soft-impute (survey Eq. 21 solved along a decreasing threshold
// path, Alg. 2 with the shrinkage of Eq. 40) on the aligned window.
void SoftImpute(const MatrixXd& aligned, const Eigen::Array<bool, Eigen::Dynamic, Eigen::Dynamic>& obs3,
                const SessionOptions& opt, const MatrixXd& warm_basis, const VectorXd& warm_mean,
                Model* model) {
  const int rows = static_cast<int>(aligned.rows());
  const int cols = static_cast<int>(aligned.cols());
  VectorXd mean = VectorXd::Zero(cols);
  for (int c = 0; c < cols; ++c) {
    double s = 0;
    int n = 0;
    for (int r = 0; r < rows; ++r)
      if (obs3(r, c)) {
        s += aligned(r, c);
        ++n;
      }
    mean(c) = n ? s / n : (warm_mean.size() == cols ? warm_mean(c) : 0.0);
  }
  MatrixXd y = aligned.rowwise() - mean.transpose();
  // Warm start: project each row onto the previous basis using its observed entries.
  // A row's normal matrix is the basis's Gram matrix less the outer
  // products of its missing coordinates' basis rows: most coordinates of a
  // row are seen, so this costs (missing coordinates) r^2 per row, not cols r^2.
  MatrixXd x = MatrixXd::Zero(rows, cols);
  if (warm_basis.rows() == cols && warm_basis.cols() > 0) {
    const int r = static_cast<int>(warm_basis.cols());
    MatrixXd full = warm_basis.transpose() * warm_basis;
    full.diagonal().array() += 1e-6;
    MatrixXd g(r, r);
    VectorXd h(r);
    Eigen::LDLT<MatrixXd> ldlt(r);
    for (int i = 0; i < rows; ++i) {
      g = full;
      h.setZero();
      for (int c = 0; c < cols; ++c) {
        if (obs3(i, c))
          h.noalias() += warm_basis.row(c).transpose() * y(i, c);
        else
          g.noalias() -= warm_basis.row(c).transpose() * warm_basis.row(c);
      }
      ldlt.compute(g);
      x.row(i).noalias() = (warm_basis * ldlt.solve(h)).transpose();
    }
  }
  double observed_norm2 = 0;
  for (int i = 0; i < rows; ++i)
    for (int c = 0; c < cols; ++c)
      if (obs3(i, c)) observed_norm2 += y(i, c) * y(i, c);

  // z'z through its lower triangle only (the eigensolver reads no more).
  Eigen::SelfAdjointEigenSolver<MatrixXd> eig;
  MatrixXd z(rows, cols), gram(cols, cols);
  auto eigen_of_gram = [&] {
    gram.setZero();
    gram.selfadjointView<Eigen::Lower>().rankUpdate(z.transpose());
    eig.compute(gram);
  };
  VectorXd s;
  MatrixXd v;
  double lambda_hi = -1, lambda_lo = -1;
  const int iterations = std::max(1, opt.solve_max_iterations);
  model->converged = false;
  for (int it = 0; it < iterations; ++it) {
    z = obs3.select(y, x);
    eigen_of_gram();
    s = eig.eigenvalues().cwiseMax(0.0).cwiseSqrt();  // ascending
    v = eig.eigenvectors();
    const double s1 = s(cols - 1);
    if (!(s1 > 0)) break;
    if (lambda_hi < 0) {
      lambda_hi = 0.05 * s1;
      lambda_lo = 1e-3 * s1;
    }
    const double t = iterations > 1 ? std::min(1.0, double(it) / (0.6 * (iterations - 1))) : 1.0;
    const double lambda = lambda_hi * std::pow(lambda_lo / lambda_hi, t);
    // z V diag(shrink) V' over the k components above the threshold (the
    // others shrink to 0): as (z V_k)(V_k S)' while k is small (2 rows cols k
    // against rows cols^2 for z times the cols x cols product).
    int k = 0;
    while (k < cols && s(cols - 1 - k) > lambda) ++k;
    VectorXd shrink(k);
    for (int j = 0; j < k; ++j) shrink(j) = (s(cols - k + j) - lambda) / s(cols - k + j);
    const auto vk = v.rightCols(k);
    MatrixXd next(rows, cols);
    if (k == 0)
      next.setZero();
    else if (2 * k <= cols)
      next.noalias() = (z * vk) * (vk * shrink.asDiagonal()).transpose();
    else
      next.noalias() = z * (vk * shrink.asDiagonal() * vk.transpose());
    const double change = (next - x).norm() / std::max(1e-9, x.norm());
    x.swap(next);
    model->iterations = it + 1;
    if (t >= 1.0 && change < 1e-4) {
      model->converged = true;
      break;
    }
  }
  // Rank: the smallest r keeping `energy_kept` of the completed window's energy.
  z = obs3.select(y, x);
  eigen_of_gram();
  s = eig.eigenvalues().cwiseMax(0.0);
  v = eig.eigenvectors();
  const double total = s.sum();
  int rank = 0;
  double kept = 0;
  while (rank < std::min(opt.max_rank, cols) && (total <= 0 || kept < opt.energy_kept * total)) {
    kept += s(cols - 1 - rank);
    ++rank;
  }
  rank = std::max(rank, 1);
  model->basis.resize(cols, rank);
  for (int k = 0; k < rank; ++k) model->basis.col(k) = v.col(cols - 1 - k);
  model->gram.noalias() = model->basis.transpose() * model->basis;
  model->mean = mean;
  // Fit residual on observed entries of the rank-r reconstruction.
  MatrixXd recon = z * model->basis * model->basis.transpose();
  double res = 0;
  int64_t n = 0;
  for (int i = 0; i < rows; ++i)
    for (int c = 0; c < cols; ++c)
      if (obs3(i, c)) {
        const double d = recon(i, c) - y(i, c);
        res += d * d;
        ++n;
      }
  (void)observed_norm2;
  model->global_rms_mm = n ? std::sqrt(3.0 * res / n) : 0.0;
}

class Job final : public WindowSolveJob {
 public:
  Job(Snapshot snapshot, SessionOptions options, uint64_t adopt_at)
      : snapshot_(std::move(snapshot)), options_(std::move(options)), adopt_at_(adopt_at) {}

  void Run() override {
    snapshot_.retired.clear();
    const int markers = snapshot_.markers;
    auto model = std::make_shared<Model>();

    // 1. Pair statistics: the rigidity of each pair, and the score
    // neighbours are ranked by (SessionOptions::proximity_weight). The sums
    // of the chunks wholly in the window are each chunk's own, computed once
    // (FrameChunk::WholePairs); only the rows of a chunk the window cuts are
    // read frame by frame. A solve costs O(M^2) per new frame and per chunk,
    // not O(W M^2) (up to FrameChunk::kMaxPairSumMarkers markers; beyond, it
    // reads every frame).
    PairSums pairs;
    pairs.Zero(markers);
    for (const auto& chunk : snapshot_.chunks) {
      const int64_t lo = std::max(snapshot_.first, chunk->first);
      const int64_t hi = std::min(snapshot_.end, chunk->first + chunk->rows);
      if (lo >= hi) continue;
      if (lo == chunk->first && hi == chunk->first + chunk->rows && FrameChunk::KeepsPairSums(markers))
        pairs.Add(chunk->WholePairs(markers));
      else
        chunk->AccumulatePairs(markers, static_cast<int>(lo - chunk->first),
                               static_cast<int>(hi - chunk->first), &pairs);
    }
    // Each marker's ranking straight from the pair sums, a row at a time (no
    // M x M matrix: 8 bytes a pair, 134 MB at 4096 markers), cut to the
    // kMaxRanked best: the neighbours are its first visible ones.
    model->rankings.resize(markers);
    std::vector<double> score(static_cast<size_t>(markers));
    for (int m = 0; m < markers; ++m) {
      auto& r = model->rankings[m];
      for (int o = 0; o < markers; ++o) {
        if (o == m) continue;
        const size_t k = m < o ? PairIndex(markers, m, o) : PairIndex(markers, o, m);
        const int n = pairs.count[k];
        if (n < kMinCoObserved) continue;
        const double mean = pairs.sum[k] / n;
        const double sd = std::sqrt(std::max(0.0, pairs.sum2[k] / n - mean * mean));
        if (!std::isfinite(sd)) continue;
        score[static_cast<size_t>(o)] = sd + options_.proximity_weight * mean;
        r.push_back(o);
      }
      std::sort(r.begin(), r.end(), [&](int p, int q) { return score[size_t(p)] < score[size_t(q)]; });
      if (r.size() > kMaxRanked) {
        r.resize(kMaxRanked);
        r.shrink_to_fit();
      }
    }

    // 2. Rigid normalisation and the global low-rank model, for the global
    // method only: no other method reads them (the local method ranks
    // neighbours from step 1 and fits its models per gap; where it cannot, it
    // carries the marker, see FillMarker). Soft-impute is nearly all of a
    // solve's cost (O(iterations W (3M)^2) against step 1's O(W M^2)), and
    // skipping it keeps the other core free for the per-frame path.
    model->reference = snapshot_.reference;
    model->reference_known = snapshot_.reference_known;
    if (options_.method != SessionMethod::kGlobal) {
      model->converged = true;  // nothing to iterate; the basis stays empty (rank 0)
      result_ = std::move(model);
      return;
    }
    MatrixXd x;
    Mask obs;
    MaterialiseWindow(snapshot_, &x, &obs);
    const int frames = static_cast<int>(x.rows());
    auto transforms = AlignWindow(x, obs, &model->reference, &model->reference_known, 2);
    MatrixXd aligned = MatrixXd::Zero(frames, 3 * markers);
    Eigen::Array<bool, Eigen::Dynamic, Eigen::Dynamic> obs3(frames, 3 * markers);
    for (int f = 0; f < frames; ++f) {
      int used = 0;
      for (int m = 0; m < markers; ++m) used += (obs(f, m) && model->reference_known[m]) ? 1 : 0;
      for (int m = 0; m < markers; ++m) {
        const bool ok = obs(f, m) && used >= 3;
        obs3.block<1, 3>(f, 3 * m).setConstant(ok);
        if (ok) aligned.block<1, 3>(f, 3 * m) = transforms[f].Apply(x.block<1, 3>(f, 3 * m).transpose()).transpose();
      }
    }
    SoftImpute(aligned, obs3, options_, snapshot_.basis, snapshot_.mean, model.get());
    result_ = std::move(model);
  }

  uint64_t adopt_at_frame() const override { return adopt_at_; }
  std::shared_ptr<const Model> result() const { return result_; }

 private:
  Snapshot snapshot_;
  SessionOptions options_;
  uint64_t adopt_at_;
  std::shared_ptr<const Model> result_;
};

// ---------------------------------------------------------------------------
// Design rows of the local model for positions p (3 x P block). Sizes are
// bounded by SessionOptions::neighbours <= 12, so these stay off the heap and
// their products are expanded inline rather than sent through GEMM.
constexpr int kMaxLocalParams = 12;
constexpr int kMaxCarryNeighbours = 16;  // SessionOptions::carry_neighbours' bound
constexpr int kSightOrderKept = 16;      // Track::sight_order's length, at least
using LocalDesignMatrix = Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::ColMajor, 3, kMaxLocalParams>;
using LocalNormalMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, kMaxLocalParams, kMaxLocalParams>;
using LocalNormalVector = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, kMaxLocalParams, 1>;

// (score, k) into *best, which holds the `keep` smallest pairs offered so far,
// sorted as they came: the order a partial sort of all of them gives, without
// sorting the rest (keep is a few; the pairs offered may be thousands). Of
// equal scores, the one offered first stays first. Inlined: NearestKnown
// offers every marker of a frame, for each marker it carries (left to GCC's
// heuristics, the call costs `burst` 9% more instructions per frame).
[[gnu::always_inline]] inline void KeepSmallest(std::vector<std::pair<double, int>>* best, size_t keep, double score,
                                                int k) {
  std::vector<std::pair<double, int>>& b = *best;
  if (keep == 0 || (b.size() == keep && !(score < b.back().first))) return;
  if (b.size() < keep) b.emplace_back();
  size_t j = b.size() - 1;
  for (; j > 0 && score < b[j - 1].first; --j) b[j] = b[j - 1];
  b[j] = {score, k};
}

// The Cholesky factor L (lower) of a small symmetric positive definite
// system (at most kMaxLocalParams unknowns), and the solves with its leading
// blocks, written out: at these sizes Eigen's LDLT and its triangular solves
// on dynamic blocks cost several times their arithmetic (callgrind, 85_02
// `flicker`: a local model's solve took about 27,000 instructions).
class SmallCholesky {
 public:
  // False if a is not positive definite (or not finite).
  bool Factor(const LocalNormalMatrix& a) {
    const int n = static_cast<int>(a.rows());
    l_.setZero(n, n);
    for (int j = 0; j < n; ++j) {
      double d = a(j, j);
      for (int k = 0; k < j; ++k) d -= l_(j, k) * l_(j, k);
      if (!(d > 0) || !std::isfinite(d)) return false;
      const double ljj = std::sqrt(d);
      l_(j, j) = ljj;
      for (int i = j + 1; i < n; ++i) {
        double v = a(i, j);
        for (int k = 0; k < j; ++k) v -= l_(i, k) * l_(j, k);
        l_(i, j) = v / ljj;
      }
    }
    return true;
  }
  // x := L_m^-1 x, L_m the leading m-by-m block of L (the factor of the
  // system's leading m-by-m block).
  void Forward(int m, double* x) const {
    for (int i = 0; i < m; ++i) {
      double v = x[i];
      for (int k = 0; k < i; ++k) v -= l_(i, k) * x[k];
      x[i] = v / l_(i, i);
    }
  }
  // x := L_m^-T x.
  void Backward(int m, double* x) const {
    for (int i = m - 1; i >= 0; --i) {
      double v = x[i];
      for (int k = i + 1; k < m; ++k) v -= l_(k, i) * x[k];
      x[i] = v / l_(i, i);
    }
  }
  int size() const { return static_cast<int>(l_.rows()); }

 private:
  LocalNormalMatrix l_;
};

// The local model of one marker: m = n1 + sum_k a_k (n_k - n1) + b nu.
struct LocalModel {
  std::vector<int> neighbours;
  VectorXd coef;
  double rms_mm = 0;
  bool valid = false;
  bool quick = false;  // fitted on a short span for want of budget: refit when there is
  // The Cholesky factor of the fit's ridged normal equations G + ridge I,
  // its columns in NestedOrder, and the training weights' sum over the
  // parameter count: LocalLeverage's tr(A (G + ridge I)^-1 A') is the squared
  // norm of L^-1 A' (three triangular solves, no inverse formed).
  SmallCholesky factor;
  double leverage_scale = 0;
};

// What a local fit solves (SessionImpl::FitLocalOn): the weighted normal
// equations of its training frames and the rigid prior's sums, and what a
// frame added to them later (the newest frame of the lookahead) is weighed
// with: the neighbours' squared pairwise distances at the frame filled, their
// 1 / (2 L), and the pose bandwidth h2.
struct LocalFitSums {
  LocalNormalMatrix g;
  LocalNormalVector h;
  double wsum = 0, yy = 0;
  Eigen::Matrix3d a3;  // sum w [n2 - n1, n3 - n1, nu], the rigid prior's sums
  Vector3d y_sum;
  double h2 = 1;
  std::vector<double> shape_now2, inv_2l;
  bool ok = false;  // there were enough training frames to fit
};

// Backtest's spans, at most this many.
constexpr int kBacktestSamples = 12;
// Backtest terms Prepare keeps for one emission, at most this many.
constexpr int kPreparedBacktests = 8;

// The local model's backtest of marker m at t over h-frame spans, as a
// function of its coefficients (SessionImpl::LocalBacktestTermsOf): span s
// misses by |b[s] - M[s] c|, M[s] 3 x params column-major in m[s].
// Prepare's also hold the rest of the bridge's decision that it can make
// before the emission (SessionImpl::PrepareBridgeMisses): plain
// interpolation's backtest over the same spans, and its miss for the
// neighbours over the span to the return.
struct BacktestTerms {
  int marker = -1;
  int64_t t = -1, h = 0;
  std::vector<int> neighbours;
  int params = 0;
  int spans = 0;
  double b[kBacktestSamples][3];
  double m[kBacktestSamples][3 * kMaxLocalParams];
  double plain_then = 0;         // set by PrepareBridgeMisses, which every prepared set goes through
  bool have_plain_now = false;   // ... and plain_now where it could be made
  double plain_now = 0;
};

// The design of the local model from its neighbours' points: pts[i] points
// at neighbour i's 3 coordinates.
bool LocalDesignOf(int k, const double* const* pts, LocalDesignMatrix* a, Vector3d* origin) {
  const Vector3d n1 = Eigen::Map<const Vector3d>(pts[0]);
  *origin = n1;  // also the fallback value when the design is degenerate
  const int params = (k - 1) + (k >= 3 ? 1 : 0);
  a->resize(3, params);
  for (int i = 1; i < k; ++i) a->col(i - 1) = Eigen::Map<const Vector3d>(pts[i]) - n1;
  if (k >= 3) {
    const Vector3d e1 = a->col(0), e2 = a->col(1);
    const double len = e1.norm();
    if (!(len > 1e-9)) return false;
    a->col(params - 1) = e1.cross(e2) / len;
  }
  return true;
}

// The local model's value from its neighbours' points (pts as in
// LocalDesignOf); n_1 when the design is degenerate.
// The design's columns are summed as they are formed, without the matrix
// (this runs for every predicted marker-frame and every backtest frame).
Vector3d LocalPredictOf(const LocalModel& lm, const double* const* pts) {
  const int k = static_cast<int>(lm.neighbours.size());
  const Vector3d n1 = Eigen::Map<const Vector3d>(pts[0]);
  if (k < 2) return n1;
  const double* c = lm.coef.data();
  const Vector3d e1 = Eigen::Map<const Vector3d>(pts[1]) - n1;
  Vector3d sum = c[0] * e1;
  if (k >= 3) {
    const double len = e1.norm();
    if (!(len > 1e-9)) return n1;
    const Vector3d e2 = Eigen::Map<const Vector3d>(pts[2]) - n1;
    sum += c[1] * e2;
    for (int i = 3; i < k; ++i) sum += c[i - 1] * (Eigen::Map<const Vector3d>(pts[i]) - n1);
    sum += c[k - 1] * (e1.cross(e2) / len);
  }
  return n1 + sum;
}

// Grows a scratch matrix to at least rows x cols; its contents are lost when
// it grows.
void GrowScratch(MatrixXd* m, Eigen::Index rows, Eigen::Index cols) {
  if (m->rows() < rows || m->cols() < cols) m->resize(std::max(rows, m->rows()), std::max(cols, m->cols()));
}

// The local model's columns in the order that makes every nested model's
// system a leading block (FuseNestedModels): n2 - n1, n3 - n1, the normal
// nu, then n4 - n1, ...
void NestedOrder(int params, int* order) {
  order[0] = 0;
  order[1] = 1;
  order[2] = params - 1;
  for (int i = 3; i < params; ++i) order[i] = i - 1;
}

// z[x] := L^-1 of row x of the design `a`, its columns in NestedOrder
// (`order`): the leverage's trace(A (G + ridge I)^-1 A') is the sum of their
// squares (LocalLeverage, FuseNestedModels).
void ForwardDesignRows(const SmallCholesky& chol, const LocalDesignMatrix& a, const int* order, int params,
                       double (*z)[kMaxLocalParams]) {
  for (int x = 0; x < 3; ++x) {
    for (int i = 0; i < params; ++i) z[x][i] = a(x, order[i]);
    chol.Forward(params, z[x]);
  }
}

// The leverage of the neighbours' configuration in frame `p` relative to the
// model's training frames: tr(A G^-1 A') (A the design at p, G the weighted
// normal matrix) over its weighted mean on the training frames, P / sum w.
// About 1 where the neighbours sit as they did in training; far above 1
// where the model extrapolates (a configuration it never saw the marker in),
// and its fit residual then says nothing of its miss. 1 when degenerate.
double LocalLeverage(const LocalModel& lm, const VectorXd& p) {
  const int params = static_cast<int>(lm.coef.size());
  if (!lm.valid || lm.factor.size() != params) return 1.0;
  const double* pts[kMaxLocalParams];
  for (size_t i = 0; i < lm.neighbours.size(); ++i) pts[i] = p.data() + 3 * lm.neighbours[i];
  LocalDesignMatrix a;
  Vector3d o;
  if (!LocalDesignOf(static_cast<int>(lm.neighbours.size()), pts, &a, &o)) return 1.0;
  int order[kMaxLocalParams];
  NestedOrder(params, order);
  double z[3][kMaxLocalParams];
  ForwardDesignRows(lm.factor, a, order, params, z);
  double r = 0;
  for (int x = 0; x < 3; ++x)
    for (int i = 0; i < params; ++i) r += z[x][i] * z[x][i];
  r *= lm.leverage_scale;
  return std::isfinite(r) ? r : 1.0;
}

// Weighted residual sum of squares of coefficients c from the normal
// equations: sum w |y - A c|^2 = sum w |y|^2 - 2 c'h + c'G c (G without the
// ridge), clamped at 0 against rounding.
double WeightedResidualSquares(const LocalNormalVector& c, const LocalNormalMatrix& g, const LocalNormalVector& h,
                               double yy) {
  return std::max(0.0, yy - 2.0 * c.dot(h) + c.dot(g * c));
}

// Nested model fusion (SessionOptions::nested_models). The local model on
// all K neighbours and the models on its first K-1, ..., K-s+1 neighbours
// (each with the normal term of the first three) are fused into one, by
// inverse-variance weights: a model's variance at the frame it fills is its
// weighted training residual's mean square times its leverage there (at
// least 1; LocalLeverage). Each nested model is the full one's normal
// equations restricted to its columns, ridge and rigid prior included. With
// the columns in NestedOrder, every nested system is a leading block of the
// full one, so one Cholesky factor serves them all, and the forward solves
// of the full system serve every nested one (below): a nested model costs
// one triangular solve of its size, with no pass over the window.
// The fused coefficients are one affine model of the same design: model
// averaging in the spirit of the survey's partitioned models (Sec. 6.5, Eqs.
// 24-25) on the scale of one marker. The larger models fit the poses the
// window saw more closely; the smaller ones extrapolate less wildly to poses
// it did not see (fewer coefficients for the neighbours across a joint), and
// their leverage says which is which frame by frame. `full` is the full
// model's coefficients, `chol` the factor of its ridged system G + ridge I in
// NestedOrder (`order`), `u` L^-1 of that system's right-hand side rp in the
// same order, `h`, `yy`, `wsum` its unridged sums, `now` its design at the
// frame it fills.
LocalNormalVector FuseNestedModels(int models, const LocalNormalVector& full, const SmallCholesky& chol,
                                   const int* order, const double* u, const LocalNormalVector& h, double yy,
                                   double wsum, double ridge, const LocalDesignMatrix& now) {
  const int params = static_cast<int>(full.size());
  // Forward substitution computes x_i from x_0 .. x_i alone, so the first n
  // entries of L^-1 x are L_n^-1 of x's first n: one pass over the full
  // factor serves every nested model. Running sums over i of (L^-1 A')_i^2
  // (the leverage, trace(A_n G_n^-1 A_n') = |L_n^-1 A_n'|^2) and of u_i^2
  // (u = L^-1 rp, so that c_n'rp_n = |u_n|^2).
  double z[3][kMaxLocalParams];
  ForwardDesignRows(chol, now, order, params, z);
  double lev[kMaxLocalParams + 1], uu[kMaxLocalParams + 1];
  lev[0] = uu[0] = 0;
  for (int i = 0; i < params; ++i) {
    lev[i + 1] = lev[i] + (z[0][i] * z[0][i] + z[1][i] * z[1][i] + z[2][i] * z[2][i]);
    uu[i + 1] = uu[i] + u[i] * u[i];
  }
  double w_sum = 0;
  LocalNormalVector fused = LocalNormalVector::Zero(params);
  // j = 0 is the full model itself (its coefficients as solved by the
  // caller).
  for (int j = 0; j < models; ++j) {
    const int n = params - j;  // neighbours 1 .. n, and the normal term
    if (n < 3) break;
    double cs[kMaxLocalParams];
    if (j == 0) {
      for (int i = 0; i < n; ++i) cs[i] = full(order[i]);
    } else {
      for (int i = 0; i < n; ++i) cs[i] = u[i];
      chol.Backward(n, cs);
    }
    // The residual sum w |y - A c|^2 = yy - 2 c'h + c'G_n c, where
    // (G_n + ridge I) c = rp_n makes c'G_n c = |u_n|^2 - ridge |c|^2.
    double ch = 0, cc = 0;
    bool finite = true;
    for (int i = 0; i < n; ++i) {
      finite = finite && std::isfinite(cs[i]);
      ch += cs[i] * h(order[i]);
      cc += cs[i] * cs[i];
    }
    if (!finite) continue;
    const double res = std::max(0.0, yy - 2.0 * ch + uu[n] - ridge * cc);
    double leverage = lev[n] * (wsum / n);
    if (!std::isfinite(leverage)) leverage = 1.0;
    const double w = 1.0 / (res / wsum * std::max(1.0, leverage) + 1e-9);
    for (int i = 0; i < n; ++i) fused(order[i]) += w * cs[i];
    w_sum += w;
  }
  return w_sum > 0 ? LocalNormalVector(fused / w_sum) : full;
}

enum class Predictor { kNone, kLocal, kGlobal, kHold };

struct Track {
  bool ever_seen = false;
  bool in_gap = false;
  Predictor predictor = Predictor::kNone;
  LocalModel local;
  int64_t last_seen = -1;
  int64_t decided_back = -1;  // return frame the fusion weights were measured for
  double model_miss = 0;      // backtested miss of model-guided bridging (mm)
  double plain_miss = 0;      // ... of plain interpolation (mm)
  double carry_miss = 0;      // ... of the rigid carry's bridge (mm; CarryBridge)
  double plain_now = 0;       // plain interpolation's miss for the neighbours over the span (mm)
  std::vector<int> carry_nb;  // the markers the carry's bridge moves with (CarryBridge) ...
  int64_t carry_back = -1;    // ... chosen for the return at this frame
  int64_t fitted_at = -1;     // frame the local model was last fitted at
  // A marker not yet seen is carried back from its first sight, frame
  // `sight_from`, to each frame before it (CarryBack). That frame's
  // observations do not change while it waits in the lookahead, so the
  // markers nearest to this one there, usable there, nearest first, are
  // found once (sight_order, cut to the nearest kSightOrderKept, or 4
  // carry_neighbours if more): the candidates a frame's carry neighbours are
  // chosen from. sight_from -1: none.
  int64_t sight_from = -1;
  std::vector<int> sight_order;
  // How rigidly each of sight_order's markers moved with this one over the
  // frames from sight_from on where both were seen (those frames too wait in
  // the lookahead): their distance's count, and its sums shifted by the
  // first such distance. Frames before sight_counted_to are in them.
  struct SightPair {
    int n = 0;
    double d0 = 0, s = 0, s2 = 0;
  };
  std::vector<SightPair> sight_pairs;
  int64_t sight_counted_to = -1;
  std::vector<int> failed_neighbours;  // neighbours of the last fit that failed ...
  int64_t failed_at = -1;              // ... and its frame (-1: none)
  // A model fitted ahead for the gap that starts at frame ahead_at (see
  // FitAhead); taken when that gap starts while its neighbours are usable.
  LocalModel ahead;
  int64_t ahead_at = -1;
  // First frame of the current run of frames on which the model's refit
  // waited for the refit budget (GrantRefits); -1: not waiting.
  int64_t refit_wait_since = -1;
  // Bumped whenever `local` is replaced: what ReturnSide was computed with.
  uint64_t local_version = 0;
  // The return side of the marker's bridge (BridgeWith): the residual at
  // the return `back` and its step there, for plain interpolation [0] and
  // for the local model of version `version` [1]. Both depend only on the
  // model and on observations at and after `back`, which do not change once
  // they arrived, so they are kept for the gap's later frames once the step
  // had all its frames (bridge_step_frames). back -1: nothing kept.
  struct ReturnSide {
    int64_t back = -1;
    uint64_t version = 0;
    Vector3d r1 = Vector3d::Zero(), v1 = Vector3d::Zero();
  };
  mutable ReturnSide return_side[2];
  // The published side of the bridge: the residuals the step at t - 1 read
  // (at newest, newest - 1, ...; EndStep), for the same two predictors. The
  // next frame's step reads the same frames but its newest, and published
  // values do not change, so only the newest is computed then.
  struct PublishedRun {
    int64_t newest = -1;
    uint64_t version = 0;
    int count = 0;
    Vector3d r[5];
  };
  mutable PublishedRun published_run[2];
  // A vector the local model of version `version` gave at `frame`, kept for
  // the next frame, which reads the same thing at the same frame. frame -1:
  // none.
  struct KeptAtFrame {
    int64_t frame = -1;
    uint64_t version = 0;
    Vector3d v = Vector3d::Zero();
    bool Holds(int64_t f, uint64_t ver) const { return frame == f && version == ver; }
    void Keep(int64_t f, uint64_t ver, const Vector3d& value) {
      frame = f;
      version = ver;
      v = value;
    }
  };
  // The model's residual where a prediction read it at t - 1 (FillMarker,
  // 2b): the next frame's prediction reads it again for its step, and
  // published values do not change.
  KeptAtFrame predicted_r0;
  // The model's prediction where the marker's bridge read it at t - 1
  // (BridgeWith): the next frame's bridge reads the residual there. A frame
  // being emitted counts only its observed markers as usable, so the model's
  // neighbours were all observed there, and the prediction is the same then,
  // to the bit.
  mutable KeptAtFrame bridge_point;
};

// The refit budget of one frame (GrantRefits, RefitWaits): which markers hold
// a grant, and how many grants are not yet taken.
struct RefitGrants {
  std::vector<uint8_t> granted;
  int reserved = 0;
};

// What a missing marker's frame does about its local model (PlanFit).
enum class FitStep {
  kKeepIfUsable,  // no fit: the current model serves if its neighbours are usable
  kKeep,          // no fit: the current model serves
  kWait,          // no fit: its refit waits for the refit budget, the current model serves
  kFit,           // a fit (a quick one when the full budget is spent)
  kOverBudget,    // no fit for want of budget: the current model if usable, else carried
};

struct Slot {
  Frame in;                 // sanitised input (positions and residuals moved out at emission)
  VectorXd out;             // repaired positions (after emission)
  std::vector<MarkerState> state;
  Eigen::VectorXf error_mm;
  bool emitted = false;
  bool deadline_missed = false;
  // The global model's view of this frame, computed on first use: its rigid
  // alignment to the reference shape (valid while align_version equals the
  // session's reference version, which changes when a solve is adopted) and
  // its coefficients w in the basis (valid while coef_version equals the
  // basis version, which changes every frame). One Push asks for the same
  // frame once per missing marker and per backtest span.
  mutable uint64_t align_version = 0;
  mutable bool align_ok = false;
  mutable RigidTransform global_t;
  mutable VectorXd aligned;  // 3M; observed markers aligned, 0 elsewhere
  mutable uint64_t coef_version = 0;
  mutable bool coef_ok = false;
  mutable VectorXd global_w;
};

class SessionImpl final : public Session {
 public:
  SessionImpl(StreamInfo info, SessionOptions options)
      : info_(std::move(info)),
        opt_(std::move(options)),
        markers_(info_.marker_count()),
        offset_keep_(opt_.offset_decay_frames > 0 ? std::exp(-1.0 / opt_.offset_decay_frames) : 1.0) {
    Reset();
  }

  void Reset() override {
    ring_.clear();
    ring_base_ = 0;
    chunks_.clear();
    open_chunk_.reset();
    pushed_ = 0;
    emitted_ = 0;
    model_.reset();
    ready_job_.reset();
    adopted_before_push_ = false;
    retired_.clear();
    solve_outstanding_ = false;
    next_solve_at_ = opt_.solve_first_frames;
    tracks_.assign(markers_, Track());
    gap_starts_.clear();
    refit_waiting_.clear();
    grants_.granted.assign(markers_, 0);
    grants_.reserved = 0;
    prepared_.clear();
    prepared_backtests_.resize(kPreparedBacktests);
    backtests_prepared_ = 0;
    ahead_due_frame_ = -1;
    scan_capacity_ = opt_.window_frames + opt_.lookahead_frames + 2;
    scan_pos_ = MatrixXd::Zero(3 * scan_capacity_, markers_);
    scan_words_ = (markers_ + 63) / 64;
    scan_bits_.assign(static_cast<size_t>(scan_capacity_) * scan_words_, 0);
    basis_.resize(0, 0);
    mean_.resize(0);
    gram_.resize(0, 0);
    ++basis_version_;
    ++reference_version_;
    counters_ = SessionCounters();
  }

  Status Push(const Frame& frame, std::vector<RepairedFrame>* ready) override {
    if (frame.marker_count() != markers_ || frame.position_mm.size() != 3 * markers_) {
      return Status::InvalidArgument("frame has " + std::to_string(frame.marker_count()) + " markers and " +
                                     std::to_string(frame.position_mm.size()) + " coordinates; stream '" +
                                     info_.stream_id + "' has " + std::to_string(markers_) + " markers");
    }
    if (frame.residual_mm.size() != 0 && frame.residual_mm.size() != markers_) {
      return Status::InvalidArgument("frame has " + std::to_string(frame.residual_mm.size()) +
                                     " residuals; expected 0 or " + std::to_string(markers_));
    }
    FitAheadIfDue();
    AdoptIfDue();
    adopted_before_push_ = false;
    Slot slot;
    slot.in = frame;
    for (int m = 0; m < markers_; ++m) {
      if (slot.in.observed[m] && !Finite3(slot.in.position_mm, m, opt_.max_abs_coordinate_mm)) {
        slot.in.observed[m] = 0;
        ++counters_.invalid_values;
      }
      if (!slot.in.observed[m]) slot.in.position_mm.segment<3>(3 * m).setZero();
    }
    ++counters_.frames_in;
    {
      const int c = ScanColumn(pushed_);
      uint64_t* bits = &scan_bits_[static_cast<size_t>(c) * scan_words_];
      std::fill(bits, bits + scan_words_, uint64_t{0});
      for (int m = 0; m < markers_; ++m) {
        scan_pos_.col(m).segment<3>(3 * c) = slot.in.position_mm.segment<3>(3 * m);
        if (slot.in.observed[m]) bits[m / 64] |= uint64_t{1} << (m % 64);
      }
    }
    AppendToChunk(slot.in);
    // Only the global method predicts from the tracked basis; the others leave
    // it as the last window solve left it (the solve's warm start) and spend
    // nothing on it per frame.
    if (opt_.method == SessionMethod::kGlobal) TrackGlobal(slot);
    if (!ring_.empty()) {
      const size_t first = gap_starts_.size();
      for (int m = 0; m < markers_; ++m)
        if (!slot.in.observed[m] && ring_.back().in.observed[m]) gap_starts_.push_back({pushed_, m, 0});
      for (size_t i = first; i < gap_starts_.size(); ++i)
        gap_starts_[i].together = static_cast<int>(gap_starts_.size() - first);
    }
    ring_.push_back(std::move(slot));
    ++pushed_;
    while (emitted_ + opt_.lookahead_frames < pushed_) Emit(ready);
    Trim();
    return Status::Ok();
  }

  // The fits the next frame's emission will make (PlanFit, in the order and
  // budget Emit spends them), made now on the frames pushed so far. Emit
  // takes each one whose training frames the frames pushed meanwhile did not
  // add to (FitLocal), so the output is the same to the bit whether this ran
  // or not; what it saves is the time of the frame that triggers that
  // emission. At lookahead 0 that frame is not here yet: nothing to do.
  void Prepare() override {
    FitAheadIfDue();
    // A solve due at the next Push is adopted there first thing, before that
    // frame changes anything (AdoptIfDue): adopted now, the fits are made
    // with the neighbours it ranks, not dropped and fitted again on the
    // frame's path (once per solve interval: 1 in 120 frames by default).
    if (ready_job_ && static_cast<uint64_t>(pushed_) >= ready_job_->adopt_at_frame()) {
      AdoptIfDue();
      adopted_before_push_ = true;
    }
    prepared_.clear();
    backtests_prepared_ = 0;
    const int64_t t = emitted_;
    if (t >= pushed_ || opt_.method != SessionMethod::kLocal || !model_) return;
    if (!(InRing(t - 1) && At(t - 1).emitted)) return;
    const Frame& in = At(t).in;
    prepare_waiting_ = refit_waiting_;
    prepare_grants_ = grants_;
    GrantRefits(&prepare_waiting_, &prepare_grants_);
    // The frame pushed next emits t when the lookahead is full.
    const bool next_emits = pushed_ - t == opt_.lookahead_frames;
    int fits = 0, return_fits = 0;
    for (int m = 0; m < markers_; ++m) {
      ReleaseRefitGrantAfter(m - 1, &prepare_grants_);
      const Track& tr = tracks_[m];
      if (in.observed[m] || !tr.ever_seen) continue;
      const bool gap_start = !tr.in_gap;
      const int64_t back = ReturnAfter(m, t);
      // A gap starting at t that the lookahead does not see end may end on
      // the frame pushed next, the one that emits t: a gap as long as the
      // lookahead (a short gap at the default timing, 0.25 s either) then
      // returns with the very frame that needs its fit, and that fit is of
      // other neighbours (seen at the return too) and span than the one for
      // a gap not seen to end. Prepare makes that one too, on the budget the
      // emission would spend on it, guessing that the markers seen on the
      // newest frame are seen on the next; the emission takes whichever it
      // plans (FitLocal), and the other is dropped
      // (SessionCounters::prepared_return_fits): at most one fit more per
      // gap, off the frame's path. Not inside a gap: a return there changes
      // the plan less often (the model in use is kept near a return) than
      // the guesses would cost, a fit on every frame of a long gap.
      const bool guess_return = next_emits && back < 0 && gap_start;
      if (guess_return) return_grants_ = prepare_grants_;
      std::vector<int>& nb = prepare_nb_;
      GapNeighbours(m, t, back, &prepare_usable_, &nb);
      const int fits_before = fits;
      PrepareGap(tr, m, t, back, gap_start, prepare_usable_, &prepare_grants_, &fits, &return_fits, &nb);
      if (!guess_return) continue;
      const Frame& newest = At(pushed_ - 1).in;
      return_usable_.resize(static_cast<size_t>(markers_));
      for (int k = 0; k < markers_; ++k) return_usable_[k] = in.observed[k] && newest.observed[k];
      ChooseNeighbours(m, return_usable_, &return_nb_);
      int guess_budget = fits_before;  // the emission spends its budget on one plan or the other
      PrepareGap(tr, m, t, pushed_, gap_start, return_usable_, &return_grants_, &guess_budget, &return_fits,
                 &return_nb_);
    }
  }

  // Prepare's part for marker m's gap at t, returning at `back` (-1: not seen
  // to; pushed_: the guess of a return on the frame pushed next), with the
  // markers `usable` and their ranked neighbours *nb: the fits the emission
  // of t plans (PlanFit), made now on *fits of its budget (an adopted model
  // fitted ahead is current: no fit), and the terms of its bridge's backtest.
  // A guess skips fits the gap as seen already made, and all guesses together
  // make at most the emission's budget of fits (*guess_fits).
  void PrepareGap(const Track& tr, int m, int64_t t, int64_t back, bool gap_start,
                  const std::vector<uint8_t>& usable, RefitGrants* grants, int* fits, int* guess_fits,
                  std::vector<int>* nb) {
    const bool guess = back == pushed_;
    // The neighbours of the model the emission bridges the gap with.
    const std::vector<int>* bridge_nb = nullptr;
    if (AheadUsable(tr, t, gap_start, usable)) {
      bridge_nb = &tr.ahead.neighbours;
    } else {
      const FitPlan plan = PlanFit(tr, m, t, back, gap_start, usable, *fits, grants, nb);
      if (plan.step == FitStep::kFit &&
          (!guess || *guess_fits < opt_.max_fits_per_frame + opt_.max_quick_fits_per_frame)) {
        FitAsPlanned(plan, FitSpan(tr.last_seen + 1, back, t), fits, [&](int fit_span) {
          if (guess) {
            if (const PreparedFit* p = FindPrepared(m, *nb, t, fit_span)) return p->model.valid;
            ++*guess_fits;
          }
          return PrepareFit(m, *nb, t, fit_span, back, guess);
        });
      }
      bridge_nb = plan.step == FitStep::kFit ? nb : (tr.local.valid ? &tr.local.neighbours : nullptr);
    }
    // A bridge decided at this emission (a gap's start, or its return seen
    // first) backtests its model on the marker's history: the terms of that
    // backtest, which need the model's neighbours only, are made now
    // (LocalBacktestTermsOf); the emission applies its model to them.
    if (back >= 0 && bridge_nb && (gap_start || tr.decided_back != back) &&
        backtests_prepared_ < kPreparedBacktests) {
      BacktestTerms& bt = prepared_backtests_[backtests_prepared_++];
      LocalBacktestTermsOf(m, *bridge_nb, t, back - (t - 1), &bt);
      PrepareBridgeMisses(back, &bt);
    }
  }

  void Warm() override {
    FitAheadIfDue();  // due before the next change of state in any case
    const int64_t t = emitted_;
    if (t >= pushed_ || opt_.method != SessionMethod::kLocal) return;
    // What the emission changes, kept to be put back: the tracks, the refit
    // budget, the counters and the slot it fills. While warming_ FitLocal
    // makes one fit and throws it away, and returns a copy of a prepared fit
    // that the emission would take now, else a failed fit, leaving the
    // prepared fits as they are. The caches it fills (a slot's alignment, a
    // track's bridge ends) are functions of what they are keyed on. If it
    // throws, the caller drops the session (mendd: SessionFailed).
    warm_tracks_ = tracks_;
    warm_waiting_ = refit_waiting_;
    warm_grants_ = grants_;
    warm_slot_ = At(t);
    const SessionCounters counters = counters_;
    warming_ = true;
    warm_fitted_ = false;
    warm_out_.clear();
    Emit(&warm_out_);
    warming_ = false;
    --emitted_;
    ahead_due_frame_ = -1;
    ahead_due_fits_ = 0;
    std::swap(tracks_, warm_tracks_);
    std::swap(refit_waiting_, warm_waiting_);
    std::swap(grants_, warm_grants_);
    std::swap(At(t), warm_slot_);
    counters_ = counters;
    ++counters_.warms;
  }

  void Flush(std::vector<RepairedFrame>* ready) override {
    while (FlushOne(ready)) {
    }
  }

  bool FlushOne(std::vector<RepairedFrame>* ready) override {
    if (emitted_ < pushed_) Emit(ready);
    if (emitted_ < pushed_) return true;
    Trim();
    return false;
  }

  std::unique_ptr<WindowSolveJob> TakeWindowSolve() override {
    // A solve Prepare adopted ahead of the next Push counts as still waiting
    // for it: the next one is taken when it would be without Prepare.
    if (solve_outstanding_ || ready_job_ || adopted_before_push_ || pushed_ < next_solve_at_ || ring_.size() < 2)
      return nullptr;
    Snapshot snap;
    SealChunk();
    snap.first = SolveWindowFirst();
    snap.end = pushed_;
    snap.markers = markers_;
    for (const auto& chunk : chunks_)
      if (chunk->first + chunk->rows > snap.first) snap.chunks.push_back(chunk);
    if (model_) {
      snap.reference = model_->reference;
      snap.reference_known = model_->reference_known;
    }
    snap.basis = basis_;
    snap.mean = mean_;
    snap.retired = std::move(retired_);
    retired_.clear();
    solve_outstanding_ = true;
    next_solve_at_ = pushed_ + opt_.solve_interval_frames;
    ++counters_.solves_prepared;
    return std::make_unique<Job>(std::move(snap), opt_,
                                 static_cast<uint64_t>(pushed_ + opt_.solve_adopt_delay_frames));
  }

  void AdoptWindowSolve(std::unique_ptr<WindowSolveJob> job) override {
    if (!job) return;
    FitAheadIfDue();  // on the model they were due with
    solve_outstanding_ = false;
    auto* j = dynamic_cast<Job*>(job.get());
    if (!j || !j->result()) return;
    if (static_cast<uint64_t>(pushed_) > job->adopt_at_frame()) {
      ++counters_.solves_late;
      Install(j->result());
      retired_.push_back(std::shared_ptr<const void>(std::move(job)));
    } else {
      ready_job_.reset(static_cast<Job*>(job.release()));
    }
  }

  const SessionCounters& counters() const override { return counters_; }
  const StreamInfo& info() const override { return info_; }
  const SessionOptions& options() const override { return opt_; }
  int pending_frames() const override { return static_cast<int>(pushed_ - emitted_); }

 private:
  Slot& At(int64_t n) { return ring_[n - ring_base_]; }
  const Slot& At(int64_t n) const { return ring_[n - ring_base_]; }
  bool InRing(int64_t n) const { return n >= ring_base_ && n < pushed_; }
  // Column of frame n in scan_pos_ / scan_bits_ (valid for the last
  // window + lookahead + 2 frames, all a local fit reads).
  int ScanColumn(int64_t n) const { return static_cast<int>(n % scan_capacity_); }
  bool InScan(int64_t n) const { return n >= 0 && n < pushed_ && n >= pushed_ - scan_capacity_; }
  // Marker m observed in the input of frame n (in the ring).
  bool ObservedAt(int64_t n, int m) const {
    return InScan(n) ? ScanObserved(ScanColumn(n), m) : At(n).in.observed[m] != 0;
  }
  // Marker m observed in the input of scan column c.
  bool ScanObserved(int c, int m) const {
    return (scan_bits_[static_cast<size_t>(c) * scan_words_ + m / 64] >> (m % 64)) & 1u;
  }

  // The bit set of `markers` (and of `also`, if >= 0) in scan_bits_' layout.
  void MaskOf(const std::vector<int>& markers, int also, std::vector<uint64_t>* mask) const {
    mask->assign(static_cast<size_t>(scan_words_), 0);
    for (int k : markers) (*mask)[k / 64] |= uint64_t{1} << (k % 64);
    if (also >= 0) (*mask)[also / 64] |= uint64_t{1} << (also % 64);
  }
  // Every marker of `mask` observed in the input of scan column c.
  bool AllObserved(int c, const std::vector<uint64_t>& mask) const {
    const uint64_t* bits = &scan_bits_[static_cast<size_t>(c) * scan_words_];
    for (int w = 0; w < scan_words_; ++w)
      if ((bits[w] & mask[w]) != mask[w]) return false;
    return true;
  }

  // The window solve's copy of the input (see FrameChunk): frame `in` goes
  // into the open chunk, which is sealed when full. Trim() drops the chunks
  // wholly before the window (a job still holding one keeps it alive).
  void AppendToChunk(const Frame& in) {
    if (!open_chunk_) {
      open_chunk_ = std::make_shared<FrameChunk>();
      open_chunk_->first = pushed_;
      open_chunk_->positions.resize(FrameChunk::kCapacity, 3 * markers_);
      open_chunk_->observed.resize(FrameChunk::kCapacity, markers_);
    }
    FrameChunk& c = *open_chunk_;
    c.positions.row(c.rows) = in.position_mm.transpose();
    for (int m = 0; m < markers_; ++m) c.observed(c.rows, m) = in.observed[m];
    ++c.rows;
    if (c.rows == FrameChunk::kCapacity) SealChunk();
  }
  void SealChunk() {
    if (open_chunk_ && open_chunk_->rows > 0) chunks_.push_back(std::move(open_chunk_));
    open_chunk_.reset();
  }

  void AdoptIfDue() {
    if (ready_job_ && static_cast<uint64_t>(pushed_) >= ready_job_->adopt_at_frame()) {
      Install(ready_job_->result());
      retired_.push_back(std::shared_ptr<const void>(std::move(ready_job_)));
    }
  }

  // The solve's model replaces the tracked one (the old one is retired, see
  // Snapshot::retired; its Gram matrix came with it).
  void Install(std::shared_ptr<const Model> model) {
    if (model_) retired_.push_back(std::move(model_));
    model_ = std::move(model);
    basis_ = model_->basis;
    mean_ = model_->mean;
    gram_ = model_->gram;
    ++basis_version_;
    ++reference_version_;
    ++counters_.solves_adopted;
    if (!model_->converged) ++counters_.solves_not_converged;
    counters_.current_rank = static_cast<int>(basis_.cols());
  }

  void Trim() {
    const int64_t keep = opt_.window_frames + opt_.lookahead_frames + 1;
    while (static_cast<int64_t>(ring_.size()) > keep && ring_.front().emitted) {
      ring_.pop_front();
      ++ring_base_;
    }
    const int64_t first = SolveWindowFirst();
    while (!chunks_.empty() && chunks_.front()->first + chunks_.front()->rows <= first) chunks_.pop_front();
  }

  // First frame of the window a solve taken now would cover.
  int64_t SolveWindowFirst() const { return std::max<int64_t>(ring_base_, pushed_ - opt_.window_frames); }

  // --- global model -------------------------------------------------------
  // Aligns the markers of p with mask `use` to the reference. False when fewer
  // than 3 usable markers.
  bool AlignToReference(const VectorXd& p, const std::vector<uint8_t>& use, RigidTransform* t) const {
    if (!model_) return false;
    std::vector<int> common;
    for (int m = 0; m < markers_; ++m)
      if (use[m] && model_->reference_known[m]) common.push_back(m);
    if (common.size() < 3) return false;
    Eigen::Matrix3Xd from(3, common.size()), to(3, common.size());
    for (size_t i = 0; i < common.size(); ++i) {
      from.col(i) = Point(p, common[i]);
      to.col(i) = model_->reference.segment<3>(3 * common[i]);
    }
    *t = FitRigid(from, to);
    return true;
  }

  // Coefficients of the aligned frame in the current basis from the entries in
  // `use`: w = (B_u' B_u + 1e-2 I)^-1 B_u' (x_u - mean_u). B_u' B_u is the
  // whole basis's Gram matrix (kept current, see gram_) minus the markers not
  // in `use`, so the cost grows with the missing markers, not all of them.
  bool GlobalCoefficients(const VectorXd& aligned, const std::vector<uint8_t>& use, VectorXd* w) const {
    const int r = static_cast<int>(basis_.cols());
    if (r == 0) return false;
    // Ridge: the basis columns have unit norm over 3M entries, so a frame
    // seeing a share q of the markers gives g eigenvalues around q; 1e-2
    // keeps a frame that sees few markers from extrapolating wildly.
    // Scratch members (coef_*_): this runs for every frame the model looks
    // at, and their storage is kept between calls.
    VectorXd& d = coef_d_;
    d.setZero(3 * markers_);
    std::vector<int>& missing = coef_missing_;
    missing.clear();
    for (int m = 0; m < markers_; ++m) {
      if (use[m])
        d.segment<3>(3 * m) = aligned.segment<3>(3 * m) - mean_.segment<3>(3 * m);
      else
        missing.push_back(m);
    }
    if (markers_ - static_cast<int>(missing.size()) < 3) return false;
    coef_h_.noalias() = basis_.transpose() * d;
    // The factorisation depends only on the basis and the missing markers:
    // frames of one Push that miss the same markers (the backtests visit
    // dozens of old frames, most of them complete) share it.
    CoefFactor* f = nullptr;
    for (CoefFactor& c : coef_factors_)
      if (c.basis_version == basis_version_ && c.missing == missing) f = &c;
    if (!f) {
      f = &coef_factors_[coef_next_factor_];
      coef_next_factor_ = (coef_next_factor_ + 1) % coef_factors_.size();
      MatrixXd& g = coef_g_;
      g = gram_;
      g.diagonal().array() += 1e-2;
      for (int m : missing) {
        const auto b = basis_.middleRows<3>(3 * m);
        g.noalias() -= b.transpose().lazyProduct(b);  // 3 rows: inline, not GEMM
      }
      f->ldlt.compute(g);
      f->basis_version = basis_version_;
      f->missing = missing;
    }
    *w = f->ldlt.solve(coef_h_);
    return true;
  }

  // Per-frame subspace tracking on the observed entries (GROUSE): rotate the
  // basis by a fraction of the geodesic angle that would absorb this frame's
  // residual, so the model follows the motion between window solves.
  void TrackGlobal(const Slot& s) {
    if (!GlobalView(s)) return;
    const Frame& f = s.in;
    const VectorXd& aligned = s.aligned;
    const VectorXd& w = s.global_w;  // not touched below (basis_ changes, s does not)
    VectorXd& p = track_p_;           // scratch members, kept between frames
    p.noalias() = basis_ * w;
    VectorXd& r = track_r_;
    r.setZero(3 * markers_);
    for (int m = 0; m < markers_; ++m)
      if (f.observed[m])
        r.segment<3>(3 * m) = aligned.segment<3>(3 * m) - mean_.segment<3>(3 * m) - p.segment<3>(3 * m);
    const double rn = r.norm(), pn = p.norm(), wn = w.norm();
    if (rn < 1e-9 || pn < 1e-9 || wn < 1e-12) return;
    const double theta = opt_.grouse_step * std::atan(rn / pn);
    // U' = U + a b': Gram' = Gram + (U'a) b' + b (U'a)' + (a'a) b b'.
    VectorXd& a = track_a_;
    a = (std::cos(theta) - 1.0) * p / pn + std::sin(theta) * r / rn;
    VectorXd& b = track_b_;
    b = w / wn;
    VectorXd& ua = track_ua_;
    ua.noalias() = basis_.transpose() * a;
    gram_.noalias() += ua * b.transpose() + b * ua.transpose() + a.squaredNorm() * (b * b.transpose());
    basis_.noalias() += a * b.transpose();
    ++basis_version_;
    // Follow the mean slowly on observed entries.
    const double alpha = 1.0 / std::max(1, opt_.window_frames);
    for (int m = 0; m < markers_; ++m)
      if (f.observed[m])
        mean_.segment<3>(3 * m) += alpha * (aligned.segment<3>(3 * m) - mean_.segment<3>(3 * m));
  }

  // The global model's view of slot s (see Slot::align_version): false when
  // it has none (no model, fewer than 3 markers to align or fit).
  bool GlobalView(const Slot& s) const {
    if (!model_ || basis_.cols() == 0) return false;
    if (s.align_version != reference_version_) {
      s.align_version = reference_version_;
      s.coef_version = 0;
      // Observed entries only: the input's, or (emitted, the input moved out)
      // the published values, equal to them bit for bit.
      const VectorXd& p = s.emitted ? s.out : s.in.position_mm;
      const std::vector<uint8_t>& use = s.in.observed;
      s.align_ok = AlignToReference(p, use, &s.global_t);
      if (s.align_ok) {
        s.aligned = VectorXd::Zero(3 * markers_);
        for (int k = 0; k < markers_; ++k)
          if (use[k]) s.aligned.segment<3>(3 * k) = s.global_t.Apply(Point(p, k));
      }
    }
    if (!s.align_ok) return false;
    if (s.coef_version != basis_version_) {
      s.coef_version = basis_version_;
      s.coef_ok = GlobalCoefficients(s.aligned, s.in.observed, &s.global_w);
    }
    return s.coef_ok;
  }

  // Global prediction of marker m in frame slot s from the markers seen there.
  bool GlobalPredict(const Slot& s, int m, Vector3d* out) const {
    if (!GlobalView(s)) return false;
    const Vector3d a = mean_.segment<3>(3 * m) + basis_.middleRows<3>(3 * m) * s.global_w;
    *out = s.global_t.ApplyInverse(a);
    return true;
  }

  // --- local model --------------------------------------------------------
  // The first frame after t where the lookahead sees m again (-1: none).
  int64_t ReturnAfter(int m, int64_t t) const {
    for (int64_t s = t + 1; s < pushed_; ++s)
      if (At(s).in.observed[m]) return s;
    return -1;
  }

  // A gap from frame `first` whose return the lookahead sees at `back` (-1:
  // not seen) fits no local model when it is at most
  // bridge_without_fit_frames frames long (SessionOptions).
  bool FitsNoModel(int64_t first, int64_t back) const {
    return back >= 0 && back - first <= opt_.bridge_without_fit_frames;
  }
  // The frames a fit at t for the gap [first, back) reads around t: a short
  // gap whose return the lookahead sees is fitted on the frames near it only
  // (SessionOptions::short_gap_fit_frames), and so is a gap whose return it
  // does not see, within its first refit interval (causal_gap_fit_frames);
  // 0 = the whole window.
  int FitSpan(int64_t first, int64_t back, int64_t t) const {
    if (back < 0) return t - first < std::max(1, opt_.refit_interval_frames) ? opt_.causal_gap_fit_frames : 0;
    return back - first <= opt_.short_gap_fit_frames ? opt_.quick_fit_frames : 0;
  }

  // The neighbours m is modelled from when missing at t: seen at t and where
  // it returns (back >= 0), so the model can bridge the whole gap. `usable`:
  // the markers seen at both.
  // Into *nb; both scratch vectors keep their allocations.
  void GapNeighbours(int m, int64_t t, int64_t back, std::vector<uint8_t>* usable, std::vector<int>* nb) const {
    *usable = At(t).in.observed;
    if (back >= 0) {
      const Frame& ret = At(back).in;
      for (int k = 0; k < markers_; ++k) (*usable)[k] = (*usable)[k] && ret.observed[k];
    }
    ChooseNeighbours(m, *usable, nb);
  }

  // The track's local model is of neighbours nb and fitted less than the
  // refit interval before t: it serves at t without a refit.
  bool Current(const Track& tr, const std::vector<int>& nb, int64_t t) const {
    return tr.local.valid && tr.local.neighbours == nb &&
           (opt_.refit_interval_frames <= 0 || t - tr.fitted_at < opt_.refit_interval_frames);
  }

  // The refit budget (max_refits_per_frame) goes first to the markers whose
  // refit waited for it on the frame before, the longest-serving model first:
  // as many of them as the budget holds are granted a refit on this frame,
  // and the budget those grants reserve is not spent on other markers' refits
  // (RefitWaits). In index order alone, the markers first in the stream's
  // order took the budget whenever more refits were due than it holds (a
  // burst at a short refit interval) and the last ones waited for as long.
  void GrantRefits(std::vector<int>* waiting, RefitGrants* g) const {
    std::vector<int>& w = *waiting;
    std::sort(w.begin(), w.end(), [&](int a, int b) {
      const int64_t fa = tracks_[a].fitted_at, fb = tracks_[b].fitted_at;
      return fa != fb ? fa < fb : a < b;
    });
    const size_t n = std::min(w.size(), static_cast<size_t>(std::max(0, opt_.max_refits_per_frame)));
    for (size_t i = 0; i < n; ++i) g->granted[w[i]] = 1;
    g->reserved = static_cast<int>(n);
    w.clear();
  }

  // Whether the refit of marker m, which can wait (its model still serves),
  // waits for the refit budget on this frame, `fits` fits spent so far. A
  // granted marker takes its grant; the others leave the grants not yet
  // taken to theirs.
  bool RefitWaits(int m, int fits, RefitGrants* g) const {
    const bool granted = g->granted[m] != 0;
    if (granted) {
      g->granted[m] = 0;
      --g->reserved;
    }
    return fits + (granted ? 0 : g->reserved) >= opt_.max_refits_per_frame;
  }

  // Marker m has been filled (or seen) on this frame: a grant it did not take
  // goes back to the budget.
  static void ReleaseRefitGrantAfter(int m, RefitGrants* g) {
    if (m < 0 || !g->granted[m]) return;
    g->granted[m] = 0;
    --g->reserved;
  }

  // The fits ahead of the last frame emitted, if not done yet: at the start
  // of the next Push, Emit, AdoptWindowSolve or Prepare, whichever comes
  // first, so on the same state wherever they run (nothing between the end
  // of an Emit and those changes what they read).
  void FitAheadIfDue() {
    if (ahead_due_frame_ < 0) return;
    const int64_t t = ahead_due_frame_;
    ahead_due_frame_ = -1;
    FitAhead(t, ahead_due_fits_);
  }

  // Fits ahead: while frame t has spent fewer than fit_ahead_below fits, the
  // local models of gaps that start later in the lookahead, on a frame where
  // more gaps start than it has full fits for, are fitted now, earliest
  // first, as their first frame would fit them (same neighbours, same frame,
  // with the frames the lookahead holds now). That frame then takes them
  // instead of fitting, so the fits of markers that vanish together are
  // spread over the frames before.
  void FitAhead(int64_t t, int fits) {
    while (!gap_starts_.empty() && gap_starts_.front().frame <= t) gap_starts_.pop_front();
    if (opt_.method != SessionMethod::kLocal || !model_) return;
    std::vector<uint8_t>& usable = ahead_usable_;
    while (fits < opt_.fit_ahead_below && !gap_starts_.empty()) {
      const GapStart g = gap_starts_.front();
      gap_starts_.pop_front();
      // Only where more gaps start together than their frame has full fits
      // for: a frame's own few fits cost less than fitting ahead the gaps
      // whose model would change before they start (flicker).
      if (g.together < opt_.max_fits_per_frame) continue;
      const int64_t s = g.frame;
      const int m = g.marker;
      Track& tr = tracks_[m];
      if (!tr.ever_seen || tr.ahead_at > t) continue;  // one model ahead per marker
      // Only a marker seen from t + 1 up to its gap: the model it has then is
      // the one it has now (another gap before would refit it).
      bool seen_until = true;
      for (int64_t n = t + 1; n < s && seen_until; ++n) seen_until = At(n).in.observed[m] != 0;
      if (!seen_until) continue;
      const int64_t back = ReturnAfter(m, s);
      if (FitsNoModel(s, back)) continue;
      std::vector<int>& nb = ahead_nb_;
      GapNeighbours(m, s, back, &usable, &nb);
      if (nb.size() < 3) continue;
      if (Current(tr, nb, s) && !tr.local.quick) continue;  // its first frame will reuse the model
      ++fits;
      ++counters_.local_fits;
      ++counters_.fits_ahead;
      const int span = FitSpan(s, back, s);
      if (span > 0) ++(back >= 0 ? counters_.short_gap_fits : counters_.causal_gap_fits);
      LocalModel lm = FitLocal(m, nb, s, span, back);
      if (!lm.valid) continue;
      tr.ahead = std::move(lm);
      tr.ahead_at = s;
    }
  }

  void ChooseNeighbours(int m, const std::vector<uint8_t>& visible, std::vector<int>* out) const {
    out->clear();
    if (!model_) return;
    out->reserve(static_cast<size_t>(opt_.neighbours));
    for (int o : model_->rankings[m]) {
      if (!visible[o]) continue;
      out->push_back(o);
      if (static_cast<int>(out->size()) >= opt_.neighbours) break;
    }
  }

  // The frames a fit reads (FitLocalOn): from `first`, every frame within
  // `near` of t and every stride-th one farther out, up to `end`; `next` is
  // the first frame at or after `end` it would read were `end` later.
  // Frames from `end` to `later_end` (the newest frame, with a lookahead)
  // are read after the others, and added to their sums (WithLaterSums).
  struct FitReads {
    int64_t first = 0, end = 0, near = 0, stride = 1, next = 0, later_end = 0;
    // The frame read after s.
    int64_t After(int64_t s, int64_t t) const {
      return s + (s < t - near ? std::min(stride, t - near - s) : (s > t + near ? stride : 1));
    }
  };
  FitReads ReadsOf(int64_t t, int span, int64_t back) const {
    FitReads r;
    r.first = std::max<int64_t>(ring_base_, t - (span > 0 ? span : opt_.window_frames));
    r.later_end = span > 0 ? std::min<int64_t>(pushed_, t + span + 1) : pushed_;
    // The newest frame of the lookahead (t + L) is not here when Prepare
    // fits for t's emission, and its emission is what it triggers: it is
    // added to the sums of the others afterwards (WithLaterSums), weighed as
    // they are, so the fit Prepare made serves with it. At lookahead 0 there
    // is no such frame.
    // It is read only while the lookahead holds fewer than
    // bridge_step_frames frames from the gap's return on (a return on the
    // newest frame or just before it): there the
    // frames after the return are what the fit knows least of (left out
    // where the return is the newest frame, short gaps missed by up to 15%
    // more). Beyond that, one frame more in a fit of a hundred changes little
    // (mean error within 0.1% on every protocol of 7 recordings, variants
    // included; see docs/cost-rounds.md), and without it Prepare's fit serves
    // as it is, with no solve on the frame's path (a flickering marker's).
    const int64_t newest = t + std::max(1, opt_.lookahead_frames);
    if (back >= 0 && back + opt_.bridge_step_frames <= newest) r.later_end = std::min(r.later_end, newest);
    r.end = std::min<int64_t>(r.later_end, newest);
    // A long window (the daemon's default is 10 s) is read in full only
    // within training_frames / 2 frames of t, and at every stride-th
    // frame farther out, at most about training_frames frames there, so a
    // fit costs the same whatever the window: frames 1 / rate apart are
    // nearly the same pose. A sampled frame keeps its own weight, so the far
    // part of the window weighs less than read in full (measured: better on
    // edge and short, worse on one recording's long; see docs/accuracy-rounds.md).
    // Windows up to 2 training_frames are read in full, as before.
    const int64_t max_training = opt_.training_frames;
    r.near = max_training / 2;
    const int64_t far_frames = std::max<int64_t>(0, (r.end - r.first) - (2 * r.near + 1));
    r.stride = r.end - r.first > 2 * max_training ? (far_frames + max_training - 1) / max_training : 1;
    return r;
  }

  // One of Prepare's fits; whether the model is valid. on_return: made for
  // a gap's return on the frame pushed next (Prepare).
  bool PrepareFit(int m, const std::vector<int>& nb, int64_t t, int span, int64_t back, bool on_return) {
    PreparedFit p;
    p.marker = m;
    p.t = t;
    p.span = span;
    p.on_return = on_return;
    p.neighbours = nb;
    p.reads = ReadsOf(t, span, back);
    p.model = FitLocalOn(m, nb, t, &p.reads, &p.sums);
    ++(on_return ? counters_.prepared_return_fits : counters_.prepared_fits);
    const bool valid = p.model.valid;
    prepared_.push_back(std::move(p));
    return valid;
  }

  // FitLocalOn, or the model Prepare fitted for the same marker, neighbours,
  // frame and span when the frames pushed since add none of its training
  // frames before ReadsOf's `end` (then, with the frames after it added as
  // FitLocalOn adds them, it is the same model to the bit).
  LocalModel FitLocal(int m, const std::vector<int>& neighbours, int64_t t, int span, int64_t back) {
    FitReads reads = ReadsOf(t, span, back);
    if (warming_ && !warm_fitted_) {
      // One fit per dry run, thrown away: the fits the frame makes (those
      // the frame pushed meanwhile made Prepare's useless) find the fit's
      // code and the window's columns warm.
      warm_fitted_ = true;
      FitReads thrown = reads;
      (void)FitLocalOn(m, neighbours, t, &thrown, &fit_sums_);
    }
    for (size_t i = 0; i < prepared_.size(); ++i) {
      PreparedFit& p = prepared_[i];
      if (!p.Of(m, neighbours, t, span)) continue;
      bool same = p.reads.first == reads.first && p.reads.stride == reads.stride && p.reads.end <= reads.end;
      if (same) {
        MaskOf(neighbours, m, &fit_mask_);
        int64_t s = p.reads.next;
        for (; s < reads.end && same; s = reads.After(s, t)) same = !AllObserved(ScanColumn(s), fit_mask_);
        reads.next = s;  // where the frames after `end` start
      }
      if (warming_) {
        if (!same) return LocalModel();
        LocalModel copy = p.model;
        return WithLaterFrames(m, neighbours, t, reads, p.sums, &copy);
      }
      if (!same) {
        prepared_.erase(prepared_.begin() + static_cast<std::ptrdiff_t>(i));
        break;
      }
      LocalModel lm = WithLaterFrames(m, neighbours, t, reads, p.sums, &p.model);
      ++(p.on_return ? counters_.prepared_return_fits_taken : counters_.prepared_fits_taken);
      prepared_.erase(prepared_.begin() + static_cast<std::ptrdiff_t>(i));
      return lm;
    }
    if (warming_) return LocalModel();  // as if the fit failed
    return FitLocalOn(m, neighbours, t, &reads, &fit_sums_);
  }

  // *base_model, fitted on `base`, or if any of the frames from reads.next
  // to reads.later_end (FitReads::After's order) is a training frame, the
  // fit of `base` with those frames added.
  LocalModel WithLaterFrames(int m, const std::vector<int>& neighbours, int64_t t, const FitReads& reads,
                             const LocalFitSums& base, LocalModel* base_model) {
    if (!base.ok) return std::move(*base_model);
    const LocalFitSums& sums = WithLaterSums(m, neighbours, t, reads, base);
    if (&sums == &base) return std::move(*base_model);
    return SolveLocalFit(neighbours, t, sums);
  }

  // `base`, or when any of the frames from reads.next to reads.later_end is
  // a training frame, fit_later_: `base` with those frames added, each
  // weighed as FitLocalOn weighs a frame (by its time from t and its pose
  // against the bandwidth of the others). `base` is copied at the first
  // such frame only.
  const LocalFitSums& WithLaterSums(int m, const std::vector<int>& neighbours, int64_t t, const FitReads& reads,
                                    const LocalFitSums& base) {
    LocalFitSums* sums = nullptr;
    const int k = static_cast<int>(neighbours.size());
    const int params = k;
    const int pairs = k * (k - 1) / 2;
    MaskOf(neighbours, m, &fit_mask_);
    for (int64_t s = reads.next; s < reads.later_end; s = reads.After(s, t)) {
      const int c = ScanColumn(s);
      if (!AllObserved(c, fit_mask_)) continue;
      if (sums == nullptr) {
        fit_later_ = base;
        sums = &fit_later_;
      }
      const auto point = [&](int marker) { return Vector3d(scan_pos_.col(marker).segment<3>(3 * c)); };
      double d2 = 0;
      for (int i = 0, q = 0; i < k; ++i) {
        const Vector3d a = point(neighbours[i]);
        for (int j = i + 1; j < k; ++j, ++q) {
          const double ab2 = (a - point(neighbours[j])).squaredNorm();
          const double d = (ab2 - sums->shape_now2[static_cast<size_t>(q)]) * sums->inv_2l[static_cast<size_t>(q)];
          d2 += d * d;
        }
      }
      d2 /= std::max(1, pairs);
      const double dt = double(std::llabs(s - t));
      const double pose = opt_.pose_bandwidth > 0 ? 0.5 * d2 / sums->h2 : 0.0;
      const double w = std::exp(-dt / opt_.temporal_scale_frames - pose);
      const Vector3d n1 = point(neighbours[0]);
      LocalDesignMatrix a(3, params);
      for (int i = 1; i < k; ++i) a.col(i - 1) = point(neighbours[i]) - n1;
      const double len = a.col(0).norm();
      if (!(len > 1e-9)) continue;  // degenerate (n2 on n1): weight 0
      a.col(params - 1) = a.col(0).cross(a.col(1)) / len;
      const Vector3d y = point(m) - n1;
      sums->g.noalias() += w * (a.transpose() * a);
      sums->h.noalias() += w * (a.transpose() * y);
      sums->yy += w * y.squaredNorm();
      sums->wsum += w;
      const int rigid[3] = {0, 1, params - 1};
      for (int j = 0; j < 3; ++j) sums->a3.col(j) += w * a.col(rigid[j]);
      sums->y_sum += w * y;
    }
    return sums != nullptr ? *sums : base;
  }

  // Fits the local model of m on the frames *reads holds (ReadsOf(t, span, back):
  // the window, or with span > 0 the frames within `span` of t only, for a
  // quick fit or a short gap's; the caller marks which, LocalModel::quick),
  // weighting frames near t: their sums into *sums, then the model of those
  // with the frames after reads->end added (WithLaterSums). Sets
  // reads->next (for FitLocal's check of a prepared fit).
  LocalModel FitLocalOn(int m, const std::vector<int>& neighbours, int64_t t, FitReads* reads, LocalFitSums* sums) {
    LocalModel lm;
    lm.neighbours = neighbours;
    reads->next = reads->first;
    sums->ok = false;
    if (!SumLocalFit(m, neighbours, t, reads, sums)) return lm;
    return SolveLocalFit(neighbours, t, WithLaterSums(m, neighbours, t, *reads, *sums));
  }

  // FitLocalOn's sums of the frames before reads->end; false when there are
  // too few of them (or too many neighbours) to fit.
  bool SumLocalFit(int m, const std::vector<int>& neighbours, int64_t t, FitReads* reads, LocalFitSums* sums) {
    if (neighbours.size() < 3) return false;
    // The neighbours' shape at t (their pairwise distances), to weigh
    // training frames by pose similarity as well as by time: a marker across
    // a joint from its neighbours is best modelled from frames where the
    // joint was bent the same way (nonlocal self-similarity).
    const VectorXd* now = &PositionsAt(t);
    const int k = static_cast<int>(neighbours.size());
    // The vectors below are scratch members (fit_*_), kept between fits so a
    // fit does not go to the heap.
    // Squared distances now, and 1 / (2 L) per pair: a training frame's
    // distance change |a-b| - L is taken as (|a-b|^2 - L^2) / (2 L), exact to
    // first order and free of square roots (this loop runs over the window
    // for every fit).
    std::vector<double>& shape_now2 = fit_shape_now2_;
    std::vector<double>& inv_2l = fit_inv_2l_;
    shape_now2.clear();
    inv_2l.clear();
    for (int i = 0; i < k; ++i)
      for (int j = i + 1; j < k; ++j) {
        const double l2 = (Point(*now, neighbours[i]) - Point(*now, neighbours[j])).squaredNorm();
        shape_now2.push_back(l2);
        inv_2l.push_back(l2 > 1e-18 ? 0.5 / std::sqrt(l2) : 0.0);
      }
    MaskOf(neighbours, m, &fit_mask_);
    const int64_t max_training = opt_.training_frames;
    // The frames read that saw the marker and its neighbours, and their
    // columns in the scan copy.
    std::vector<int64_t>& frames = fit_frames_;
    std::vector<int>& frame_cols = fit_frame_cols_;
    frames.clear();
    frame_cols.clear();
    int64_t s = reads->first;
    for (; s < reads->end; s = reads->After(s, t)) {
      const int c = ScanColumn(s);
      if (!AllObserved(c, fit_mask_)) continue;
      frames.push_back(s);
      frame_cols.push_back(c);
    }
    reads->next = s;
    const Eigen::Index nc = static_cast<Eigen::Index>(frames.size());
    if (nc < kMinTrainingFrames) return false;
    // Their coordinates, gathered once into columns (coordinate x of the
    // i-th neighbour in column 3 i + x, the marker's own in 3 k + x; one row
    // per frame), so that the pose distances and the normal equations below
    // run down contiguous columns over every frame at once.
    MatrixXd& soa = fit_soa_;
    GrowScratch(&soa, nc + 3, 3 * (k + 1));  // + 3: the pose distances read 4 rows at a time
    for (int i = 0; i <= k; ++i) {
      const double* src = scan_pos_.col(i < k ? neighbours[i] : m).data();
      double* dx = soa.col(3 * i).data();
      double* dy = soa.col(3 * i + 1).data();
      double* dz = soa.col(3 * i + 2).data();
      for (Eigen::Index q = 0; q < nc; ++q) {
        const double* v = src + 3 * frame_cols[static_cast<size_t>(q)];
        dx[q] = v[0];
        dy[q] = v[1];
        dz[q] = v[2];
      }
      for (Eigen::Index q = nc; q < nc + 3; ++q) dx[q] = dy[q] = dz[q] = 0.0;
    }
    // Each frame's mean squared change of the neighbours' pairwise distances.
    // Four frames at a time (two SIMD packets), so that a neighbour's
    // coordinates are loaded once for all its pairs.
    GrowScratch(&fit_pose_d2_, nc + 3, 1);
    auto pose_d2 = fit_pose_d2_.col(0).head(nc).array();
    const int pairs = k * (k - 1) / 2;
    using Block4 = Eigen::Array4d;
    for (Eigen::Index q = 0; q < nc; q += 4) {
      const auto at = [&](int col) { return Eigen::Map<const Block4>(soa.col(col).data() + q); };
      Block4 d2 = Block4::Zero();
      for (int i = 0, p = 0; i < k; ++i) {
        const Block4 xi = at(3 * i), yi = at(3 * i + 1), zi = at(3 * i + 2);
        for (int j = i + 1; j < k; ++j, ++p) {
          const Block4 ab2 = (xi - at(3 * j)).square() + (yi - at(3 * j + 1)).square() + (zi - at(3 * j + 2)).square();
          d2 += ((ab2 - shape_now2[p]) * inv_2l[p]).square();
        }
      }
      Eigen::Map<Block4>(fit_pose_d2_.col(0).data() + q) = d2 / std::max(1, pairs);
    }
    std::vector<double>& sorted = fit_sorted_;
    sorted.assign(pose_d2.data(), pose_d2.data() + nc);
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 4, sorted.end());
    const double quartile = sorted[sorted.size() / 4];
    std::vector<Candidate>& candidates = fit_candidates_;
    const auto weigh = [&](double bandwidth) {
      sums->h2 = std::max(1.0, bandwidth * quartile);
      candidates.clear();
      double sum = 0, sum2 = 0;
      for (Eigen::Index q = 0; q < nc; ++q) {
        const double dt = double(std::llabs(frames[static_cast<size_t>(q)] - t));
        const double pose = opt_.pose_bandwidth > 0 ? 0.5 * pose_d2(q) / sums->h2 : 0.0;
        const double w = std::exp(-dt / opt_.temporal_scale_frames - pose);
        candidates.push_back({w, q});
        sum += w;
        sum2 += w * w;
      }
      return sum2 > 0 ? sum * sum / sum2 : 0.0;
    };
    // The narrow kernel where it leaves enough frames (pose_bandwidth_narrow).
    const bool narrow = opt_.pose_bandwidth > 0 && opt_.pose_bandwidth_narrow > 0;
    if (!narrow || weigh(opt_.pose_bandwidth_narrow) < opt_.pose_min_effective_frames)
      weigh(opt_.pose_bandwidth);
    const MatrixXd* train = &soa;  // the training frames' columns
    if (static_cast<int64_t>(candidates.size()) > max_training) {
      std::nth_element(candidates.begin(), candidates.begin() + max_training, candidates.end(),
                       [](const Candidate& a, const Candidate& b) { return a.weight > b.weight; });
      candidates.resize(static_cast<size_t>(max_training));
      GrowScratch(&fit_train_, max_training, 3 * (k + 1));
      for (int col = 0; col < 3 * (k + 1); ++col) {
        const double* src = soa.col(col).data();
        double* dst = fit_train_.col(col).data();
        for (size_t r = 0; r < candidates.size(); ++r) dst[r] = src[candidates[r].index];
      }
      train = &fit_train_;
    }
    const int params = k;  // (K-1) differences and the normal
    if (params > kMaxLocalParams) return false;
    LocalNormalMatrix& g = sums->g;
    g.resize(params, params);
    LocalNormalVector& h = sums->h;
    h.resize(params);
    double& wsum = sums->wsum;
    double& yy = sums->yy;
    Eigen::Matrix3d& a3 = sums->a3;
    Vector3d& y_sum = sums->y_sum;
    {
      // The design, packed: column j of `pack` holds design column j (n_{j+2}
      // - n1 for j < K - 1, then the normal nu) and the last one y = m - n1,
      // each as [x; y; z] over the training frames, times sqrt(w), so that
      // the normal equations are the dot products of its columns. A frame
      // whose design is degenerate (n2 on n1) gets weight 0.
      const Eigen::Index n = static_cast<Eigen::Index>(candidates.size());
      GrowScratch(&fit_weight_, n, 2);
      auto w = fit_weight_.col(0).head(n).array();
      auto sw = fit_weight_.col(1).head(n).array();
      for (Eigen::Index r = 0; r < n; ++r) w(r) = candidates[static_cast<size_t>(r)].weight;
      const auto c = [&](int i, int x) { return train->col(3 * i + x).head(n).array(); };
      const auto e = [&](int i, int x) { return c(i, x) - c(0, x); };  // n_{i+1} - n1
      GrowScratch(&fit_len_, n, 1);
      auto inv_len = fit_len_.col(0).head(n).array();
      inv_len = (e(1, 0).square() + e(1, 1).square() + e(1, 2).square()).sqrt();
      w = (inv_len > 1e-9).select(w, 0.0);
      inv_len = (inv_len > 1e-9).select(inv_len.inverse(), 0.0);
      sw = w.sqrt();
      GrowScratch(&fit_pack_, 3 * n, params + 1);
      for (int x = 0; x < 3; ++x) {
        for (int i = 1; i < k; ++i) fit_pack_.col(i - 1).segment(x * n, n).array() = sw * e(i, x);
        const int x1 = (x + 1) % 3, x2 = (x + 2) % 3;
        fit_pack_.col(params - 1).segment(x * n, n).array() =
            sw * inv_len * (e(1, x1) * e(2, x2) - e(1, x2) * e(2, x1));
        fit_pack_.col(params).segment(x * n, n).array() = sw * e(k, x);
      }
      const auto col = [&](int j) { return fit_pack_.col(j).head(3 * n); };
      for (int j = 0; j < params; ++j) {
        for (int i = j; i < params; ++i) g(i, j) = g(j, i) = col(i).dot(col(j));
        h(j) = col(params).dot(col(j));
      }
      yy = col(params).squaredNorm();
      wsum = w.sum();
      const int rigid[3] = {0, 1, params - 1};
      for (int x = 0; x < 3; ++x) {
        for (int j = 0; j < 3; ++j) a3(x, j) = (sw * fit_pack_.col(rigid[j]).segment(x * n, n).array()).sum();
        y_sum(x) = (sw * fit_pack_.col(params).segment(x * n, n).array()).sum();
      }
    }
    sums->shape_now2 = shape_now2;
    sums->inv_2l = inv_2l;
    sums->ok = true;
    return true;
  }

  // The local model of the fit whose sums are `sums` (SumLocalFit, and
  // WithLaterSums): the ridge towards the rigid model, the nested models.
  LocalModel SolveLocalFit(const std::vector<int>& neighbours, int64_t t, const LocalFitSums& sums) const {
    LocalModel lm;
    lm.neighbours = neighbours;
    const int k = static_cast<int>(neighbours.size());
    const int params = k;
    const LocalNormalMatrix& g = sums.g;
    const LocalNormalVector& h = sums.h;
    const double wsum = sums.wsum, yy = sums.yy;
    const Eigen::Matrix3d& a3 = sums.a3;
    const Vector3d& y_sum = sums.y_sum;
    const VectorXd* now = &PositionsAt(t);
    if (!(wsum > 0)) return lm;
    const double ridge = opt_.ridge * g.trace() / params + wsum * opt_.ridge_noise_mm * opt_.ridge_noise_mm;
    // The ridge pulls the coefficients towards the rigid model, not towards
    // zero: m fixed in the frame of its first three neighbours (n1, n2 - n1,
    // the normal nu) as they sit on average over the training frames, the
    // other neighbours' coefficients 0 (the isometry of survey Sec. 4.1,
    // Eq. 11, on the most rigidly linked triangle). Its strength is that of
    // measurement noise (SessionOptions::ridge_noise_mm), so it decides only
    // the directions in which the training frames vary by noise alone. Where
    // the body moved, they are fitted as before. Where it did not (a stream's
    // first seconds standing still), the plain least-squares solution there
    // is fitted to noise: it spreads m over every neighbour, limbs across
    // joints included, and extrapolates by centimetres once the body moves.
    LocalNormalVector prior = LocalNormalVector::Zero(params);
    {
      const Eigen::FullPivLU<Eigen::Matrix3d> lu(a3);
      if (lu.isInvertible()) {
        const Vector3d x = lu.solve(y_sum);  // the sums' common factor sum w cancels
        if (x.allFinite()) {
          prior(0) = x(0);
          prior(1) = x(1);
          prior(params - 1) = x(2);
        }
      }
    }
    const LocalNormalVector rhs = h + ridge * prior;
    // The ridged system G + ridge I, in NestedOrder (FuseNestedModels), and
    // its Cholesky factor; the ridge makes it positive definite.
    int order[kMaxLocalParams];
    NestedOrder(params, order);
    LocalNormalMatrix gp(params, params);
    LocalNormalVector rp(params);
    for (int r = 0; r < params; ++r) {
      rp(r) = rhs(order[r]);
      for (int c = 0; c < params; ++c) gp(r, c) = g(order[r], order[c]);
      gp(r, r) += ridge;
    }
    SmallCholesky chol;
    if (!chol.Factor(gp)) return lm;
    double u[kMaxLocalParams], cp[kMaxLocalParams];
    for (int r = 0; r < params; ++r) u[r] = rp(r);
    chol.Forward(params, u);
    std::copy(u, u + params, cp);
    chol.Backward(params, cp);
    lm.coef.resize(params);
    for (int r = 0; r < params; ++r) lm.coef(order[r]) = cp[r];
    if (!lm.coef.allFinite()) return lm;
    if (opt_.nested_models > 1 && k > 3) {
      const double* pts[kMaxLocalParams];
      for (int i = 0; i < k; ++i) pts[i] = now->data() + 3 * neighbours[i];
      LocalDesignMatrix a_now;
      Vector3d origin;
      if (LocalDesignOf(k, pts, &a_now, &origin)) {
        const LocalNormalVector fused =
            FuseNestedModels(opt_.nested_models, lm.coef, chol, order, u, h, yy, wsum, ridge, a_now);
        if (fused.allFinite()) lm.coef = fused;
      }
    }
    const double res = WeightedResidualSquares(lm.coef, g, h, yy);
    lm.rms_mm = std::sqrt(res / wsum);
    lm.factor = chol;
    lm.leverage_scale = wsum / params;
    lm.valid = true;
    return lm;
  }

  // --- emission -----------------------------------------------------------
  void Emit(std::vector<RepairedFrame>* ready) {
    FitAheadIfDue();
    const int64_t t = emitted_;
    Slot& slot = At(t);
    const Frame& in = slot.in;
    slot.out = in.position_mm;
    slot.state.assign(markers_, MarkerState::kObserved);
    slot.error_mm = Eigen::VectorXf::Zero(markers_);
    int fits = 0;
    const bool have_prev = InRing(t - 1) && At(t - 1).emitted;
    GrantRefits(&refit_waiting_, &grants_);
    for (int m = 0; m < markers_; ++m) {
      Track& tr = tracks_[m];
      ReleaseRefitGrantAfter(m - 1, &grants_);
      if (in.observed[m]) {
        tr.ever_seen = true;
        tr.in_gap = false;
        tr.refit_wait_since = -1;
        tr.predictor = Predictor::kNone;
        tr.last_seen = t;
        ++counters_.marker_observed;
        continue;
      }
      if (!tr.ever_seen || !have_prev) {
        // Never seen so far: if the lookahead sees it, carry that observation
        // back with its neighbours; otherwise there is nothing to go on.
        // The frames between t - 1 and the first sight this track found
        // then were unobserved, and stay so: it is the first sight for t too.
        int64_t back = tr.sight_from > t ? tr.sight_from : -1;
        for (int64_t s = t + 1; s < pushed_ && back < 0; ++s)
          if (At(s).in.observed[m]) back = s;
        if (back >= 0) {
          slot.out.segment<3>(3 * m) = CarryBack(m, back, t);
          slot.state[m] = MarkerState::kFilled;
          slot.error_mm(m) = static_cast<float>(5.0 + 200.0 * double(back - t) / std::max(1.0, info_.rate_hz));
          ++counters_.marker_filled;
          ++counters_.hold_fills;
          continue;
        }
        slot.out.segment<3>(3 * m).setZero();
        slot.state[m] = MarkerState::kUnrecoverable;
        slot.error_mm(m) = 0;
        ++counters_.marker_unrecoverable;
        continue;
      }
      FillMarker(m, t, &fits, &slot);
    }
    ReleaseRefitGrantAfter(markers_ - 1, &grants_);
    // The fits ahead (for gaps later in the lookahead) are due before the
    // next change of the session's state (FitAheadIfDue); done by Prepare,
    // they leave this frame's time.
    ahead_due_frame_ = t;
    ahead_due_fits_ = fits;
    slot.emitted = true;
    ++emitted_;
    ++counters_.frames_out;
    // The input's positions and residuals go out with the frame, not copied:
    // from here on its observed values are read from slot.out, equal to them
    // bit for bit (PositionsAt, GlobalView), and the ring holds the window
    // once less.
    RepairedFrame rf;
    rf.input.sequence = in.sequence;
    rf.input.capture_time_ns = in.capture_time_ns;
    rf.input.position_mm = std::move(slot.in.position_mm);
    rf.input.observed = in.observed;
    rf.input.residual_mm = std::move(slot.in.residual_mm);
    rf.position_mm = slot.out;
    rf.state = slot.state;
    rf.error_mm = slot.error_mm;
    rf.deadline_missed = slot.deadline_missed;
    ready->push_back(std::move(rf));
  }

  // Positions and availability of frame n as the predictors see them: the
  // published values for frames already out, the raw observations after
  // (UsableIn / UsableAt: one marker at a time, no copy).
  const VectorXd& PositionsAt(int64_t n) const {
    const Slot& s = ring_[n - ring_base_];
    return s.emitted ? s.out : s.in.position_mm;
  }
  static bool UsableIn(const Slot& s, int k) {
    return s.emitted ? s.state[k] != MarkerState::kUnrecoverable : s.in.observed[k] != 0;
  }
  bool UsableAt(int64_t n, int k) const { return UsableIn(ring_[n - ring_base_], k); }

  // The neighbours' points at frame n (in ring) for LocalPredictOf, when all
  // are usable there. Where every one was observed, their values are the
  // input's, bit for bit, and the marker-major scan copy holds them close
  // together (the backtests visit dozens of old frames; their slots are
  // scattered over the heap); else the values published. False for a model
  // of no neighbours (LocalPredictOf reads pts[0]).
  bool LocalPointsAt(const std::vector<int>& nb, int64_t n, const double** pts) const {
    if (nb.empty() || nb.size() > static_cast<size_t>(kMaxLocalParams)) return false;
    if (InScan(n)) {
      const int c = ScanColumn(n);
      bool all = true;
      for (int k : nb) all = all && ScanObserved(c, k);
      if (all) {
        ScanPointsAt(nb, c, pts);
        return true;
      }
    }
    for (int k : nb)
      if (!UsableAt(n, k)) return false;
    const VectorXd& p = PositionsAt(n);
    for (size_t i = 0; i < nb.size(); ++i) pts[i] = p.data() + 3 * nb[i];
    return true;
  }

  // The scan copy's points of the markers nb at its column c (all observed
  // there: LocalPointsAt's and KnownAt's first branch).
  void ScanPointsAt(const std::vector<int>& nb, int c, const double** pts) const {
    for (size_t i = 0; i < nb.size(); ++i) pts[i] = scan_pos_.col(nb[i]).data() + 3 * c;
  }
  Vector3d ScanPointAt(int m, int c) const { return scan_pos_.col(m).segment<3>(3 * c); }

  // The value predictor `p` gives marker m at frame n. kNone predicts 0 (so
  // its residual is the trajectory itself). False when it cannot.
  bool PredictAt(Predictor p, const LocalModel& lm, int m, int64_t n, Vector3d* out) const {
    if (!InRing(n)) return false;
    if (p == Predictor::kNone) {
      out->setZero();
      return true;
    }
    switch (p) {
      case Predictor::kLocal: {
        const double* pts[kMaxLocalParams];
        if (!LocalPointsAt(lm.neighbours, n, pts)) return false;
        *out = LocalPredictOf(lm, pts);
        return true;
      }
      case Predictor::kGlobal: {
        // Only what was seen: filled values feeding the global model back
        // into itself would let errors grow from frame to frame.
        return GlobalPredict(ring_[n - ring_base_], m, out);
      }
      default:
        return false;
    }
  }

  // The value of m at frame n if m is known there (observed, or published).
  bool KnownAt(int m, int64_t n, Vector3d* out) const {
    if (!InRing(n)) return false;
    if (InScan(n) && ScanObserved(ScanColumn(n), m)) {  // observed: the input's value (see PredictAt)
      *out = ScanPointAt(m, ScanColumn(n));
      return true;
    }
    if (!UsableAt(n, m)) return false;
    *out = Point(PositionsAt(n), m);
    return true;
  }

  // Residual r(n) = x(n) - p(n) of predictor p where m is known at n.
  bool ResidualAt(Predictor p, const LocalModel& lm, int m, int64_t n, Vector3d* r) const {
    Vector3d x, q;
    if (!KnownAt(m, n, &x) || !PredictAt(p, lm, m, n, &q)) return false;
    *r = x - q;
    return true;
  }

  // Backtest of "predictor + interpolated residual" over gaps of h frames, on
  // the marker's own recent history: cut the middle of h-frame spans where it
  // was seen, interpolate the residual from the ends as the bridge does
  // (InterpolateResidual), and measure the miss.
  // Returns the mean miss (mm), or +inf without enough spans.
  // The local model's (kLocal) is LocalBacktestMiss on the terms of its
  // neighbours (LocalBacktestTermsOf; FillMarker takes Prepare's of the same
  // key instead where there are some).
  double Backtest(Predictor p, const LocalModel& lm, int m, int64_t t, int64_t h) const {
    if (p == Predictor::kLocal) {
      LocalBacktestTermsOf(m, lm.neighbours, t, h, &backtest_scratch_);
      return LocalBacktestMiss(backtest_scratch_, lm);
    }
    double sum = 0;
    int n = 0;
    ForEachBacktestSpan(m, t, h, [&](const int64_t* frames) {
      Vector3d r[5];
      for (int j = 0; j < 5; ++j)
        if (!ResidualAt(p, lm, m, frames[j], &r[j])) return false;
      const Vector3d guess = InterpolateResidual(p, r[1], r[1] - r[0], r[2], r[3] - r[2], double(h), double(h / 2));
      sum += (guess - r[4]).norm();
      ++n;
      return true;
    });
    return n >= 3 ? sum / n : std::numeric_limits<double>::infinity();
  }

  // The spans Backtest cuts, latest first: fn(frames) for each h-frame span
  // [a, a + h] where m was seen at a, a + h / 2 and a + h, with frames = {a -
  // 1, a, a + h, a + h + 1, a + h / 2}, until kBacktestSamples of them return
  // true (the span was usable).
  template <typename F>
  void ForEachBacktestSpan(int m, int64_t t, int64_t h, F&& fn) const {
    const int64_t first = std::max<int64_t>(ring_base_ + 1, t - opt_.window_frames);
    const int64_t last = t - 2 - h;  // spans [a-1, a+h+1] strictly before t-1
    if (last < first) return;
    const int64_t stride = std::max<int64_t>(1, (last - first) / kBacktestSamples);
    int n = 0;
    for (int64_t a = last; a >= first && n < kBacktestSamples; a -= stride) {
      const int64_t half = h / 2;
      if (!ObservedAt(a, m) || !ObservedAt(a + h, m) || !ObservedAt(a + half, m)) continue;
      const int64_t frames[5] = {a - 1, a, a + h, a + h + 1, a + half};
      if (fn(frames)) ++n;
    }
  }

  // The local model's backtest as a function of its coefficients c: its
  // residual at a frame is linear in them, r = (x - n_1) - A c (A the design
  // there, LocalDesignOf), and so is the interpolated residual, so each
  // span's miss is |b - M c| with b and M the span's frames' y = x - n_1 and
  // A, weighted by InterpolateResidual's weights (the same for every span).
  // They depend on the neighbours and the frames before t only: Prepare
  // makes them for the next emission's bridges, whose model it does not have
  // yet (a prepared fit takes the newest frame first).
  void LocalBacktestTermsOf(int m, const std::vector<int>& nb, int64_t t, int64_t h, BacktestTerms* out) const {
    out->marker = m;
    out->t = t;
    out->h = h;
    out->neighbours = nb;
    out->spans = 0;
    out->have_plain_now = false;
    const int k = static_cast<int>(nb.size());
    out->params = (k - 1) + (k >= 3 ? 1 : 0);
    if (k < 1 || k > kMaxLocalParams) return;
    // InterpolateResidual is linear in (r0, v0, r1, v1): its weights, from
    // unit inputs; then those of the frames a - 1, a, a + h, a + h + 1 and
    // the middle (v0 = r0 - r(a - 1), v1 = r(a + h + 1) - r1).
    const Vector3d e = Vector3d::UnitX(), z = Vector3d::Zero();
    const double hh = double(h), half = double(h / 2);
    const double wr0 = InterpolateResidual(Predictor::kLocal, e, z, z, z, hh, half)(0);
    const double wv0 = InterpolateResidual(Predictor::kLocal, z, e, z, z, hh, half)(0);
    const double wr1 = InterpolateResidual(Predictor::kLocal, z, z, e, z, hh, half)(0);
    const double wv1 = InterpolateResidual(Predictor::kLocal, z, z, z, e, hh, half)(0);
    const double w[5] = {-wv0, wr0 + wv0, wr1 - wv1, wv1, -1.0};
    MaskOf(nb, m, &backtest_mask_);
    ForEachBacktestSpan(m, t, h, [&](const int64_t* frames) {
      double* b = out->b[out->spans];
      double* mm = out->m[out->spans];
      Vector3d x[5];
      const double* pts[5][kMaxLocalParams];
      for (int j = 0; j < 5; ++j) {
        const int64_t n = frames[j];
        // Where m and nb are all observed, what KnownAt and LocalPointsAt
        // read, with one test of the mask instead of k + 1.
        if (InScan(n) && AllObserved(ScanColumn(n), backtest_mask_)) {
          x[j] = ScanPointAt(m, ScanColumn(n));
          ScanPointsAt(nb, ScanColumn(n), pts[j]);
        } else if (!KnownAt(m, n, &x[j]) || !LocalPointsAt(nb, n, pts[j])) {
          return false;
        }
      }
      // The design's columns are differences of the neighbours' points but
      // the last, so their weighted sums are differences of the points'
      // weighted sums; a frame whose design is degenerate (n_2 on n_1)
      // predicts n_1 (LocalPredictOf) and adds to b only.
      Vector3d sx = Vector3d::Zero(), s1 = Vector3d::Zero(), s1_design = Vector3d::Zero();
      Vector3d cross = Vector3d::Zero();
      Vector3d sp[kMaxLocalParams];
      for (int i = 1; i < k; ++i) sp[i].setZero();
      for (int j = 0; j < 5; ++j) {
        const double wj = w[j];
        const Eigen::Map<const Vector3d> n1(pts[j][0]);
        sx += wj * x[j];
        s1 += wj * n1;
        if (k >= 3) {
          const Vector3d e1 = Eigen::Map<const Vector3d>(pts[j][1]) - n1;
          const Vector3d e2 = Eigen::Map<const Vector3d>(pts[j][2]) - n1;
          const double len = e1.norm();
          if (!(len > 1e-9)) continue;
          cross += e1.cross(e2) * (wj / len);
        }
        s1_design += wj * n1;
        for (int i = 1; i < k; ++i) sp[i] += wj * Eigen::Map<const Vector3d>(pts[j][i]);
      }
      Eigen::Map<Vector3d> b_map(b);
      b_map = sx - s1;
      for (int i = 1; i < k; ++i) Eigen::Map<Vector3d>(mm + 3 * (i - 1)) = sp[i] - s1_design;
      if (k >= 3) Eigen::Map<Vector3d>(mm + 3 * (out->params - 1)) = cross;
      ++out->spans;
      return true;
    });
  }

  // Backtest's miss for model lm from its terms (LocalBacktestTermsOf).
  static double LocalBacktestMiss(const BacktestTerms& bt, const LocalModel& lm) {
    if (bt.spans < 3 || lm.coef.size() != bt.params) return std::numeric_limits<double>::infinity();
    const double* c = lm.coef.data();
    double sum = 0;
    for (int s = 0; s < bt.spans; ++s) {
      double e[3] = {bt.b[s][0], bt.b[s][1], bt.b[s][2]};
      for (int j = 0; j < bt.params; ++j)
        for (int d = 0; d < 3; ++d) e[d] -= bt.m[s][3 * j + d] * c[j];
      sum += std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
    }
    return sum / bt.spans;
  }

  // The plain misses of the bridge of bt's marker from bt.t - 1 to its
  // return at `back` (bt.t - 1 + bt.h), as the emission of bt.t measures them
  // with a local model of bt's neighbours (FillMarker): plain interpolation's
  // backtest, which reads the marker's own frames before bt.t only; and its
  // miss for the neighbours over the span (PlainMissNow), which also reads
  // the frame after the return, so only where that frame is already pushed
  // (not for a return on the frame pushed next, nor on the newest frame).
  void PrepareBridgeMisses(int64_t back, BacktestTerms* bt) const {
    bt->plain_then = Backtest(Predictor::kNone, LocalModel(), bt->marker, bt->t, bt->h);
    bt->have_plain_now = back + 1 < pushed_;
    if (bt->have_plain_now) bt->plain_now = PlainMissNow(bt->neighbours, bt->t, back);
  }

  const BacktestTerms* FindBacktestTerms(int m, const std::vector<int>& nb, int64_t t, int64_t h) const {
    for (int i = 0; i < backtests_prepared_; ++i) {
      const BacktestTerms& bt = prepared_backtests_[static_cast<size_t>(i)];
      if (bt.marker == m && bt.t == t && bt.h == h && bt.neighbours == nb) return &bt;
    }
    return nullptr;
  }

  // Cubic Hermite from (0: value r0, step v0) to (h: value r1, step v1),
  // evaluated s frames after 0.
  static Vector3d Hermite(const Vector3d& r0, const Vector3d& v0, const Vector3d& r1, const Vector3d& v1,
                          double h, double s) {
    const double u = s / h, u2 = u * u, u3 = u2 * u;
    return (2 * u3 - 3 * u2 + 1) * r0 + (u3 - 2 * u2 + u) * h * v0 + (-2 * u3 + 3 * u2) * r1 + (u3 - u2) * h * v1;
  }

  // sinh(x) / sinh(y) for 0 <= x <= y, y > 0, without overflow.
  static double SinhRatio(double x, double y) {
    if (y < 20.0) return std::sinh(x) / std::sinh(y);
    return std::exp(x - y) * (1.0 - std::exp(-2.0 * x)) / (1.0 - std::exp(-2.0 * y));
  }

  // The interpolated residual of predictor p, s frames after frame 0 (value
  // r0, step v0) on the way to frame h (value r1, step v1), 0 < s < h.
  // Plain interpolation (kNone, whose residual is the trajectory itself) and
  // any span of at most bridge_hermite_frames: the cubic Hermite, which
  // continues the step at both ends. A model's residual over a longer span:
  // the conditional mean of an Ornstein-Uhlenbeck process with the time
  // constant offset_decay_frames (tau) pinned at both ends,
  //   r(s) = [a sinh((h - s) / tau) + r1 sinh(s / tau)] / sinh(h / tau),
  // from a = r0 + v0 / 2 on the first frame (half the last step carried on,
  // as a predicted marker does) and from r0 beyond it. The residual's own step
  // is noise at that range: carried over a long span, as the Hermite does, it
  // drifts the fill by about 0.15 h |v0|. For h >> tau the first frame is
  // exactly the predicted path (e^{-1/tau} a), for h << tau (or tau = 0, no
  // fading) the bridge is linear, and it is Markov: re-anchored every frame on
  // the value just published, it stays on the same curve.
  Vector3d InterpolateResidual(Predictor p, const Vector3d& r0, const Vector3d& v0, const Vector3d& r1,
                               const Vector3d& v1, double h, double s) const {
    if (p == Predictor::kNone || h <= opt_.bridge_hermite_frames) return Hermite(r0, v0, r1, v1, h, s);
    const Vector3d a = s <= 1.0 ? Vector3d(r0 + 0.5 * v0) : r0;
    const double tau = opt_.offset_decay_frames;
    if (!(tau > 0)) return a + (r1 - a) * (s / h);
    return SinhRatio((h - s) / tau, h / tau) * a + SinhRatio(s / tau, h / tau) * r1;
  }

  // Predictor p's fill of m at t when the marker returns at `back`: the
  // residual x - p is interpolated (InterpolateResidual) from the published
  // trajectory at t-1 (value and step) to the observation at back (value and
  // step), so the fill meets both sides without a jump. False if p cannot
  // predict at t-1, t or back.
  // The return side (residual and step at `back`) is computed once per gap
  // and model, when its step has all its frames (Track::ReturnSide).
  bool BridgeWith(Predictor p, const LocalModel& lm, int m, int64_t t, int64_t back, Vector3d* value) const {
    Vector3d r0, r1, pt;
    const Track& tr = tracks_[m];
    const int keep = p == Predictor::kNone ? 0 : (p == Predictor::kLocal && &lm == &tr.local ? 1 : -1);
    Track::KeptAtFrame* point = keep == 1 ? &tr.bridge_point : nullptr;
    if (point && point->Holds(t - 1, tr.local_version)) {
      Vector3d x;
      if (!KnownAt(m, t - 1, &x)) return false;
      r0 = x - point->v;
    } else if (!ResidualAt(p, lm, m, t - 1, &r0)) {
      return false;
    }
    Track::ReturnSide* kept = keep >= 0 ? &tr.return_side[keep] : nullptr;
    const bool have_kept = kept && kept->back == back && (keep == 0 || kept->version == tr.local_version);
    Vector3d v1;
    bool have_v1 = true;
    if (have_kept) {
      r1 = kept->r1;
      v1 = kept->v1;
    } else {
      if (!ResidualAt(p, lm, m, back, &r1)) return false;
      int known = 0;
      have_v1 = EndStep(p, lm, m, back, +1, &v1, &r1, &known);
      if (kept && have_v1 && known == opt_.bridge_step_frames) {
        kept->back = back;
        kept->version = tr.local_version;
        kept->r1 = r1;
        kept->v1 = v1;
      }
    }
    if (!PredictAt(p, lm, m, t, &pt)) return false;
    if (point) point->Keep(t, tr.local_version, pt);
    const double h = double(back - (t - 1));
    Vector3d v0;
    Track::PublishedRun* run = keep >= 0 ? &tr.published_run[keep] : nullptr;
    if (run) {
      const int most = opt_.bridge_step_frames;  // at most 5 (Validate)
      Vector3d r[5];
      int known = 0;
      r[known++] = r0;
      if (run->newest == t - 2 && (keep == 0 || run->version == tr.local_version)) {
        for (int i = 0; i < run->count && known < most; ++i) r[known++] = run->r[i];
      } else {
        while (known < most && ResidualAt(p, lm, m, t - 1 - known, &r[known])) ++known;
      }
      run->newest = t - 1;
      run->version = tr.local_version;
      run->count = known;
      for (int i = 0; i < known; ++i) run->r[i] = r[i];
      if (!StepOf(r, known, -1, &v0)) v0 = (r1 - r0) / h;
    } else if (!EndStep(p, lm, m, t - 1, -1, &v0, &r0)) {
      v0 = (r1 - r0) / h;
    }
    if (!have_v1) v1 = (r1 - r0) / h;
    *value = pt + InterpolateResidual(p, r0, v0, r1, v1, h, 1.0);
    return true;
  }

  // The residual's step per frame at frame `end` of a bridge, from the frames
  // known beyond it (dir -1: end, end-1, ...; +1: end, end+1, ...): the slope
  // at `end` of the least-squares quadratic through bridge_step_frames of them
  // (4: second-order accurate, with a noise gain of 1.57, near the 1.41 of the
  // one-frame difference; 3, the exact quadratic, amplifies noise by 2.55).
  // Fewer frames known: the one-frame difference; none: false. `at_end`, if
  // given, is the residual at `end` (known by the caller); *known_out gets
  // the count of frames the step read.
  bool EndStep(Predictor p, const LocalModel& lm, int m, int64_t end, int dir, Vector3d* step,
               const Vector3d* at_end = nullptr, int* known_out = nullptr) const {
    Vector3d r[5];
    int known = 0;
    if (at_end) r[known++] = *at_end;
    while (known < opt_.bridge_step_frames && ResidualAt(p, lm, m, end + dir * known, &r[known])) ++known;
    if (known_out) *known_out = known;
    return StepOf(r, known, dir, step);
  }

  // EndStep's step from the residuals r[0..known) at end, end + dir, ...
  bool StepOf(const Vector3d* r, int known, int dir, Vector3d* step) const {
    // Slope weights of the least-squares quadratic through frames 0, 1, ...
    // away from `end` (row n - 2 for n frames).
    static constexpr double kWeights[4][5] = {{1.0, -1.0, 0, 0, 0},
                                              {1.5, -2.0, 0.5, 0, 0},
                                              {21.0 / 20, -13.0 / 20, -17.0 / 20, 9.0 / 20, 0},
                                              {27.0 / 35, -13.0 / 70, -4.0 / 7, -27.0 / 70, 13.0 / 35}};
    if (known < 2) return false;
    const int n = known == opt_.bridge_step_frames ? known : 2;
    const double* w = kWeights[n - 2];
    Vector3d s = w[0] * r[0];
    for (int k = 1; k < n; ++k) s += w[k] * r[k];
    *step = dir < 0 ? s : Vector3d(-s);
    return true;
  }

  // Plain Hermite interpolation's miss at mid-gap for the markers in `probe`
  // over this very span [t-1, back] (they are seen throughout): how hard the
  // current motion is to interpolate.
  double PlainMissNow(const std::vector<int>& probe, int64_t t, int64_t back) const {
    const int64_t mid = (t - 1 + back) / 2;
    if (mid <= t - 1) return 0.0;
    double sum = 0;
    int n = 0;
    for (int k : probe) {
      Vector3d a, am, b, bp, c;
      if (!KnownAt(k, t - 1, &a) || !KnownAt(k, t - 2, &am) || !KnownAt(k, back, &b) || !KnownAt(k, mid, &c))
        continue;
      // The step at the return: from the frame after it where the lookahead
      // holds one, else from the frame before it (the probes are seen
      // throughout the span). The return is usually the newest frame when
      // the lookahead first sees it, and that is when this runs.
      Vector3d step;
      if (KnownAt(k, back + 1, &bp))
        step = bp - b;
      else if (opt_.bridge_span_difficulty && KnownAt(k, back - 1, &bp))
        step = b - bp;
      else
        continue;
      sum += (Hermite(a, a - am, b, step, double(back - (t - 1)), double(mid - (t - 1))) - c).norm();
      ++n;
    }
    return n ? sum / n : 0.0;
  }

  // Point p at frame `from` moved to frame `to` with the rigid motion of the
  // markers `nb` (those of them known in both frames, `skip` left out):
  // translation only with fewer than 3, held with none.
  Vector3d CarryWith(const Vector3d& p, const std::vector<int>& nb, int skip, int64_t from, int64_t to) const {
    Vector3d x[kMaxCarryNeighbours], y[kMaxCarryNeighbours];
    int n = 0;
    for (int k : nb) {
      if (n == kMaxCarryNeighbours) break;
      if (k == skip || !KnownAt(k, from, &x[n]) || !KnownAt(k, to, &y[n])) continue;
      ++n;
    }
    return MoveRigidly(p, x, y, n);
  }

  // The marker carried with its nearest markers, bridged to its return: its
  // value at t - 1 moved with the rigid motion of the markers tr.carry_nb
  // from t - 1 to t (CarryWith), plus the share 1 / h of what the same carry
  // misses at the return `back` (h = back - (t - 1)): the carry's residual
  // interpolated linearly from 0 at t - 1 to the return. Re-anchored on the
  // value published every frame, it stays on the same line. False if the
  // marker is not known at t - 1 or at back, or has no markers to move with.
  bool CarryBridge(int m, int64_t t, int64_t back, Vector3d* value) const {
    const Track& tr = tracks_[m];
    Vector3d x0, x1;
    if (tr.carry_nb.empty() || !KnownAt(m, t - 1, &x0) || !KnownAt(m, back, &x1)) return false;
    const double h = double(back - (t - 1));
    const Vector3d miss_at_back = x1 - CarryWith(x0, tr.carry_nb, -1, t - 1, back);
    *value = CarryWith(x0, tr.carry_nb, -1, t - 1, t) + miss_at_back / h;
    return true;
  }

  // The markers m's bridge over [t-1, back] moves with (CarryBridge): its
  // carry_neighbours nearest markers observed at t - 1 and at back.
  void ChooseCarryNeighbours(int m, int64_t t, int64_t back, std::vector<int>* out) const {
    NearestKnown(m, t - 1, [&](int k) { return ObservedAt(t - 1, k) && ObservedAt(back, k); },
                 opt_.carry_neighbours, out);
  }

  // The miss at mid-span of CarryBridge with the markers `nb` over gaps of
  // h frames (the mean, mm): on m's own recent history where it has enough
  // such spans (as Backtest does for a predictor); and for the markers in
  // `probe` over this very span [t-1, back], each carried with nb but
  // itself. The larger of the two, or the second alone without a history
  // (a marker gone for most of the window); +inf without either.
  double CarryMiss(int m, const std::vector<int>& nb, const std::vector<int>& probe, int64_t t,
                   int64_t back) const {
    const int64_t h = back - (t - 1);
    double then = std::numeric_limits<double>::infinity();
    {
      const int64_t first = std::max<int64_t>(ring_base_ + 1, t - opt_.window_frames);
      const int64_t last = t - 2 - h;
      constexpr int kSamples = 12;
      const int64_t stride = std::max<int64_t>(1, (last - first) / kSamples);
      const int64_t half = h / 2;
      const double share = double(half) / double(h);
      double sum = 0;
      int n = 0;
      for (int64_t a = last; last >= first && a >= first && n < kSamples; a -= stride) {
        Vector3d x0, x1, mid;
        if (!ObservedAt(a, m) || !ObservedAt(a + h, m) || !ObservedAt(a + half, m)) continue;
        if (!KnownAt(m, a, &x0) || !KnownAt(m, a + h, &x1) || !KnownAt(m, a + half, &mid)) continue;
        const Vector3d guess = CarryWith(x0, nb, m, a, a + half) + share * (x1 - CarryWith(x0, nb, m, a, a + h));
        sum += (guess - mid).norm();
        ++n;
      }
      if (n >= 3) then = sum / n;
    }
    double now = std::numeric_limits<double>::infinity();
    const int64_t mid = (t - 1 + back) / 2;
    if (mid > t - 1) {
      const double share = double(mid - (t - 1)) / double(h);
      double sum = 0;
      int n = 0;
      for (int k : probe) {
        Vector3d a, b, c;
        if (!KnownAt(k, t - 1, &a) || !KnownAt(k, back, &b) || !KnownAt(k, mid, &c)) continue;
        const Vector3d guess = CarryWith(a, nb, k, t - 1, mid) + share * (b - CarryWith(a, nb, k, t - 1, back));
        sum += (guess - c).norm();
        ++n;
      }
      if (n) now = sum / n;
    }
    return std::isfinite(then) ? std::max(then, now) : now;
  }

  // A model fitted ahead for this very gap is taken while its neighbours are
  // usable (a solve adopted since may rank them differently; the model is as
  // good as one fitted now on the frames it had).
  static bool AheadUsable(const Track& tr, int64_t t, bool gap_start, const std::vector<uint8_t>& usable) {
    bool ahead_usable = gap_start && tr.ahead_at == t && tr.ahead.valid;
    for (int k : tr.ahead.neighbours) ahead_usable = ahead_usable && usable[k];
    return ahead_usable;
  }

  struct FitPlan {
    FitStep step = FitStep::kKeepIfUsable;
    bool current_usable = false;  // the track's model has its neighbours usable
    bool full_budget = false;     // kFit: a full fit (else a quick one)
  };

  // What marker m, missing at t (its gap returning at `back`, -1: not seen),
  // does about its local model there, `fits` fits spent on the frame so far:
  // the one place FillMarker and Prepare decide it. *nb: the neighbours to
  // fit (GapNeighbours), replaced by the model's own when too few are left
  // and those are usable. Takes a refit grant from *g when it uses one.
  FitPlan PlanFit(const Track& tr, int m, int64_t t, int64_t back, bool gap_start,
                  const std::vector<uint8_t>& usable, int fits, RefitGrants* g, std::vector<int>* nb) const {
    FitPlan plan;
    bool current_usable = tr.local.valid;
    for (int k : tr.local.neighbours) current_usable = current_usable && usable[k];
    if (nb->size() < 3 && current_usable) *nb = tr.local.neighbours;
    plan.current_usable = current_usable;
    // A gap too short to be worth a fit: the current model serves if its
    // neighbours are usable, else the marker is carried with its nearest
    // markers and interpolated to the return. So with too few neighbours
    // left to fit (then none of the current model's is usable either).
    if (FitsNoModel(tr.last_seen + 1, back) || nb->size() < 3) return plan;
    const bool same = Current(tr, *nb, t);
    // A model of the same neighbours fitted less than the refit interval
    // ago is reused, also when a new gap starts (a flickering marker).
    // A fit that failed (too few training frames) is not retried with
    // the same neighbours in the same gap before the refit interval:
    // inside a gap the training frames only grow when the lookahead
    // brings frames where the marker is back.
    const bool failed_recently = !gap_start && tr.failed_at >= 0 && tr.failed_neighbours == *nb &&
                                 (opt_.refit_interval_frames <= 0 || t - tr.failed_at < opt_.refit_interval_frames);
    // A model that is only due for its periodic refit keeps serving when
    // this frame has already spent its refit budget (the refits of markers
    // that vanished together are spread over the following frames). So
    // does one whose neighbours are all still usable but no longer the
    // first choice (a solve adopted mid-gap ranks them differently, or a
    // better-ranked marker is back): every marker of a burst would
    // otherwise refit on the frame a solve is adopted.
    // (Neighbours equal to nb are usable, so current_usable covers both.)
    // Nor is a model refitted mid-gap while it applies and the lookahead
    // sees the marker back within the refit interval: the bridge to the
    // return does most of the work there, and flickering neighbours would
    // otherwise refit it every few frames.
    const bool near_return = back >= 0 && back - t <= opt_.refit_interval_frames;
    const bool can_wait = current_usable && !gap_start && !same;
    // A quick model is refitted in full as soon as the frame has refit
    // budget left (max_refits_per_frame <= max_fits_per_frame).
    const bool refit_quick = tr.local.quick && fits < opt_.max_refits_per_frame;
    plan.full_budget = fits < opt_.max_fits_per_frame;
    const bool quick_budget = fits < opt_.max_fits_per_frame + opt_.max_quick_fits_per_frame;
    if (same && !refit_quick) {
      plan.step = FitStep::kKeep;
    } else if (near_return && current_usable && !gap_start && !refit_quick) {
      plan.step = FitStep::kKeep;
    } else if (can_wait && RefitWaits(m, fits, g)) {
      plan.step = FitStep::kWait;
    } else if (failed_recently) {
      plan.step = FitStep::kKeepIfUsable;  // keep the model we have
    } else {
      plan.step = quick_budget ? FitStep::kFit : FitStep::kOverBudget;
    }
    return plan;
  }

  // The fits a kFit plan makes, through fit(span) (true: the model is valid):
  // on the frames near the gap (`span`, FitSpan; 0 = the whole window), or
  // the quick span when the full budget is spent. A fit near its gap (a short
  // gap's, or a young predicted gap's) that found too few frames there (the
  // neighbours missing there too) falls back to the whole window. *fits
  // counts them.
  template <typename FitFn>
  void FitAsPlanned(const FitPlan& plan, int span, int* fits, FitFn&& fit) const {
    ++*fits;
    if (fit(plan.full_budget ? span : opt_.quick_fit_frames) || !plan.full_budget || span <= 0) return;
    ++*fits;
    fit(0);
  }

  void FillMarker(int m, int64_t t, int* fits, Slot* slot) {
    Track& tr = tracks_[m];
    const Frame& in = slot->in;
    const bool gap_start = !tr.in_gap;
    tr.in_gap = true;

    // 1. Choose the model for this frame: the local model of the most rigidly
    // linked visible neighbours (refitted when they change), else the global
    // low-rank model, else none.
    const int64_t back = ReturnAfter(m, t);

    Predictor choice = Predictor::kNone;
    bool deferred = false;
    bool waited = false;  // for the refit budget (RefitWaits)
    LocalModel candidate;
    if (opt_.method == SessionMethod::kLocal && model_) {
      std::vector<uint8_t>& usable = fill_usable_;
      std::vector<int>& nb = fill_nb_;
      GapNeighbours(m, t, back, &usable, &nb);
      if (AheadUsable(tr, t, gap_start, usable)) {
        nb = tr.ahead.neighbours;
        tr.local = std::move(tr.ahead);
        ++tr.local_version;
        tr.fitted_at = t;
      }
      if (tr.ahead_at <= t) tr.ahead_at = -1;
      const FitPlan plan = PlanFit(tr, m, t, back, gap_start, usable, *fits, &grants_, &nb);
      const bool current_usable = plan.current_usable;
      switch (plan.step) {
        case FitStep::kKeepIfUsable:
          if (current_usable) choice = Predictor::kLocal;
          break;
        case FitStep::kKeep:
          choice = Predictor::kLocal;
          break;
        case FitStep::kWait:
          choice = Predictor::kLocal;
          refit_waiting_.push_back(m);
          if (tr.refit_wait_since < 0) tr.refit_wait_since = t;
          waited = true;
          ++counters_.refits_waited;
          counters_.longest_refit_wait =
              std::max(counters_.longest_refit_wait, static_cast<uint64_t>(t - tr.refit_wait_since + 1));
          break;
        case FitStep::kFit: {
          const bool full_budget = plan.full_budget;
          if (!full_budget) ++counters_.quick_fits;
          const int span = FitSpan(tr.last_seen + 1, back, t);
          if (full_budget && span > 0) ++(back >= 0 ? counters_.short_gap_fits : counters_.causal_gap_fits);
          FitAsPlanned(plan, span, fits, [&](int fit_span) {
            ++counters_.local_fits;
            candidate = FitLocal(m, nb, t, fit_span, back);
            return candidate.valid;
          });
          candidate.quick = !full_budget;  // a short gap's span is not for want of budget
          if (candidate.valid) {
            choice = Predictor::kLocal;
            tr.failed_at = -1;
          } else {
            if (full_budget) {  // a quick fit may fail for want of frames a full one has
              tr.failed_neighbours = nb;
              tr.failed_at = t;
            }
            if (current_usable) choice = Predictor::kLocal;  // keep the model we have
          }
          if (!full_budget) slot->deadline_missed = true;
          break;
        }
        case FitStep::kOverBudget:
          // Over budget: the current model if it still applies, else the
          // marker is carried with its neighbours for this frame (one frame's
          // carry misses by far less than the global model; the model the
          // next frame fits takes over from the carried value).
          slot->deadline_missed = true;
          deferred = true;
          if (current_usable) choice = Predictor::kLocal;
          break;
      }
    }
    if (candidate.valid) {
      tr.local = std::move(candidate);
      ++tr.local_version;
      tr.fitted_at = t;
    }
    if (!waited) tr.refit_wait_since = -1;
    // The global model fills only when it is the method (kGlobal). It is not
    // the local method's fallback: where no local model can be fitted, a
    // marker carried with its nearest markers misses less (measured: the
    // docs/accuracy-rounds.md; aligned on what is left of a turning body, the global
    // model missed 85_02 `long` by up to 560 mm there).
    if (choice == Predictor::kNone && !deferred && opt_.method == SessionMethod::kGlobal) {
      Vector3d probe;
      if (GlobalPredict(*slot, m, &probe)) choice = Predictor::kGlobal;
    }
    const LocalModel& lm = tr.local;
    // The model must see the previous frame to continue the trajectory.
    Vector3d probe;
    if (choice != Predictor::kNone && !PredictAt(choice, lm, m, t - 1, &probe)) choice = Predictor::kNone;

    Vector3d value;
    double model_err = 0;
    if (back >= 0) {
      // 2a. Bridge the gap. Model-guided and plain interpolation (and over a
      // long span the rigid carry, CarryBridge) are fused with
      // inverse-variance weights: the model's miss comes from a backtest on
      // the marker's own history, plain interpolation's from the same
      // backtest and from how hard this span is for the neighbours, the
      // carry's from both (CarryMiss).
      Vector3d plain;
      BridgeWith(Predictor::kNone, lm, m, t, back, &plain);
      Vector3d guided;
      const bool have_guided = choice != Predictor::kNone && BridgeWith(choice, lm, m, t, back, &guided);
      // Over a long span, the marker carried with its nearest markers too
      // (CarryBridge): where the model is poor (few training frames) and the
      // body travels, it misses by far less than either.
      Vector3d carried = Vector3d::Zero();
      bool have_carried = false;
      if (opt_.bridge_carry_frames > 0 && back - (t - 1) > opt_.bridge_carry_frames) {
        if (tr.carry_back != back || gap_start) {
          ChooseCarryNeighbours(m, t, back, &tr.carry_nb);
          tr.carry_back = back;
        }
        have_carried = CarryBridge(m, t, back, &carried);
      }
      if (have_guided || have_carried) {
        const Predictor decided_for = have_guided ? choice : Predictor::kHold;
        if (tr.decided_back != back || tr.predictor != decided_for || gap_start) {
          const int64_t h = back - (t - 1);
          // Prepare's backtest terms of this bridge, and its plain misses
          // (PrepareBridgeMisses), where it made them.
          const BacktestTerms* kept = nullptr;
          if (have_guided && choice == Predictor::kLocal) {
            ++counters_.local_backtests;
            kept = FindBacktestTerms(m, lm.neighbours, t, h);
            if (kept) ++counters_.local_backtests_prepared;
          }
          tr.model_miss = !have_guided ? std::numeric_limits<double>::infinity()
                          : kept       ? LocalBacktestMiss(*kept, lm)
                                       : Backtest(choice, lm, m, t, h);
          std::vector<int> probe_markers;
          if (have_guided && choice == Predictor::kLocal)
            probe_markers = lm.neighbours;
          else
            NearestKnown(m, t - 1, [&](int k) { return in.observed[k] != 0; }, opt_.neighbours, &probe_markers);
          const double plain_then =
              kept ? kept->plain_then : Backtest(Predictor::kNone, lm, m, t, h);
          const double plain_now =
              kept && kept->have_plain_now ? kept->plain_now : PlainMissNow(probe_markers, t, back);
          tr.plain_miss = std::max(plain_then, plain_now);
          tr.plain_now = plain_now;
          // A span harder to interpolate than the marker's own history
          // (its neighbours' plain miss over this very span above the
          // marker's backtested one: the body moves faster now) is harder
          // for the model's bridge too, by the same ratio: the backtest
          // measured both on easier spans. Scaling both keeps the fusion's
          // balance where it was measured; without it the span's difficulty
          // raised the plain miss alone and pushed the fusion towards the
          // model exactly where the model's miss was most understated.
          if (opt_.bridge_span_difficulty && std::isfinite(plain_then) && plain_then > 0 &&
              std::isfinite(tr.model_miss) && plain_now > plain_then)
            tr.model_miss *= plain_now / plain_then;
          if (have_carried) {
            // Scaled by the span's difficulty as the model's miss is (above):
            // its backtest, too, was measured on easier spans.
            tr.carry_miss = CarryMiss(m, tr.carry_nb, probe_markers, t, back);
            if (opt_.bridge_span_difficulty && std::isfinite(plain_then) && plain_then > 0 &&
                std::isfinite(tr.carry_miss) && plain_now > plain_then)
              tr.carry_miss *= plain_now / plain_then;
          } else {
            tr.carry_miss = std::numeric_limits<double>::infinity();
          }
          tr.decided_back = back;
        }
        double em = std::isfinite(tr.model_miss) ? tr.model_miss : 1e3;
        double ep = std::isfinite(tr.plain_miss) ? tr.plain_miss : 1e3;
        if (have_carried) {
          // A span too long for the marker's history to backtest: the local
          // model's own estimate at this pose (its training residual scaled
          // by the square root of its leverage, as a prediction's), and plain
          // interpolation's miss for the neighbours over this span, instead
          // of an even split between two unknowns.
          if (!std::isfinite(tr.model_miss) && have_guided && choice == Predictor::kLocal)
            em = lm.rms_mm * std::sqrt(std::max(1.0, LocalLeverage(lm, PositionsAt(t))));
          if (!std::isfinite(tr.plain_miss) && std::isfinite(tr.plain_now) && tr.plain_now > 0) ep = tr.plain_now;
        }
        const double wm = have_guided ? 1.0 / (em * em + 1e-6) : 0.0, wp = 1.0 / (ep * ep + 1e-6);
        const double wc =
            have_carried && std::isfinite(tr.carry_miss) ? 1.0 / (tr.carry_miss * tr.carry_miss + 1e-6) : 0.0;
        value = wm * (have_guided ? guided : plain) + wp * plain;
        if (wc > 0) value += wc * carried;
        value /= wm + wp + wc;
        model_err = 1.0 / std::sqrt(wm + wp + wc);
        if (have_guided)
          (choice == Predictor::kLocal ? counters_.local_fills : counters_.global_fills)++;
        else
          ++counters_.hold_fills;
        if (!have_guided) choice = Predictor::kHold;
      } else {
        value = plain;
        model_err = -1;
        ++counters_.hold_fills;
      }
      slot->state[m] = MarkerState::kFilled;
      ++counters_.marker_filled;
    } else {
      // 2b. Predict: the model's residual at t-1 is carried on with its step
      // halving every frame and fading towards the model with the time
      // constant offset_decay_frames; with no model the marker moves rigidly
      // with its nearest neighbours.
      Vector3d r0, r0m, pt;
      if (choice != Predictor::kNone && ResidualAt(choice, lm, m, t - 1, &r0) && PredictAt(choice, lm, m, t, &pt)) {
        // The local model's residual at t - 2 is the one the last frame's
        // prediction read at its t - 1, where it did so with this model.
        Track::KeptAtFrame& kept = tr.predicted_r0;
        const bool have_kept = choice == Predictor::kLocal && kept.Holds(t - 2, tr.local_version);
        if (have_kept) r0m = kept.v;
        const Vector3d v0 =
            have_kept || ResidualAt(choice, lm, m, t - 2, &r0m) ? Vector3d(r0 - r0m) : Vector3d::Zero();
        if (choice == Predictor::kLocal) kept.Keep(t - 1, tr.local_version, r0);
        value = pt + offset_keep_ * (r0 + 0.5 * v0);
        // The local model's residual, scaled by how far it extrapolates: a
        // miss grows with the distance (sqrt of the leverage) from the
        // configurations it was fitted on.
        model_err = choice == Predictor::kLocal
                        ? lm.rms_mm * std::sqrt(std::max(1.0, LocalLeverage(lm, PositionsAt(t))))
                        : (model_ ? model_->global_rms_mm : 10.0);
        (choice == Predictor::kLocal ? counters_.local_fills : counters_.global_fills)++;
      } else {
        choice = Predictor::kNone;
        value = HoldPredict(m, t);
        model_err = -1;
        ++counters_.hold_fills;
      }
      slot->state[m] = MarkerState::kPredicted;
      ++counters_.marker_predicted;
    }
    // A fill farther from the marker's last known position than a body part
    // can travel (5 m/s plus 0.5 m), or a step from the value published at
    // t - 1 no marker on a body makes in one frame (20 m/s plus 50 mm: a model
    // switched to mid-gap that fails, e.g. the global one aligned on a few
    // markers of the upper body when a whole leg is gone), is a model failure:
    // carry it instead. The next frames go on from the carried value (their
    // model's offset is taken at the value published).
    {
      Vector3d last;
      const double rate_hz = info_.rate_hz > 0 ? info_.rate_hz : 120.0;
      const double reach_mm = 500.0 + 5000.0 * double(t - tr.last_seen) / rate_hz;
      const double step_mm = 50.0 + 20000.0 / rate_hz;
      const bool jump = InRing(t - 1) && At(t - 1).emitted && value.allFinite() &&
                        (value - Point(At(t - 1).out, m)).norm() > step_mm;
      if (jump || (KnownAt(m, t - 1, &last) && (!value.allFinite() || (value - last).norm() > reach_mm))) {
        value = HoldPredict(m, t);
        model_err = -1;
        ++counters_.rejected_fills;
      }
    }
    tr.predictor = choice;
    slot->out.segment<3>(3 * m) = value;

    // 3. Error estimate: the model's (or fusion's) miss, growing with the
    // distance to the nearest frame where the marker is known.
    const double rate = info_.rate_hz > 0 ? info_.rate_hz : 120.0;
    double d_frames = double(t - tr.last_seen);
    if (back >= 0) d_frames = std::min(d_frames, double(back - t));
    const double d_s = d_frames / rate;
    double err = model_err < 0 ? 2.0 + (back >= 0 ? 600.0 * d_s * d_s : 400.0 * d_s)
                               : (model_err + 1.0) * (1.0 + 2.0 * d_s);
    // A bridge starts from the value published at t - 1, and so starts with
    // its miss, which it takes out evenly over the frames to the return.
    if (back > t && InRing(t - 1) && At(t - 1).emitted && !At(t - 1).in.observed[m])
      err = std::max(err, double(At(t - 1).error_mm(m)) * double(back - t) / double(back - t + 1));
    slot->error_mm(m) = static_cast<float>(err);
  }

  // The `count` markers nearest to m in frame n (published values), usable
  // there and where also(k) holds, nearest first, into *out.
  template <typename Also>
  void NearestKnown(int m, int64_t n, Also&& also, int count, std::vector<int>* out) const {
    const Slot& slot = At(n);
    const VectorXd& pos = PositionsAt(n);
    std::vector<std::pair<double, int>>& d = near_scratch_;
    d.clear();
    const Vector3d pm = Point(pos, m);
    // Markers come in index order, so of equal distances the lower index is
    // kept first (KeepSmallest).
    const size_t keep = count > 0 ? static_cast<size_t>(count) : 0;
    // UsableIn(slot, k), read from the one vector the slot's state decides.
    const MarkerState* state = slot.emitted ? slot.state.data() : nullptr;
    const uint8_t* seen = slot.in.observed.data();
    const double* p = pos.data();
    for (int k = 0; k < markers_ && keep > 0; ++k) {
      if (k == m || !(state ? state[k] != MarkerState::kUnrecoverable : seen[k] != 0) || !also(k)) continue;
      KeepSmallest(&d, keep, (Eigen::Map<const Vector3d>(p + 3 * static_cast<ptrdiff_t>(k)) - pm).squaredNorm(), k);
    }
    out->clear();
    for (const auto& e : d) out->push_back(e.second);
  }

  // m's value at `from` carried to frame `to` with the rigid motion of its
  // carry_neighbours nearest markers known in both frames (translation only
  // with fewer than 3; held with none).
  Vector3d CarryRigidly(int m, int64_t from, int64_t to) const {
    const Slot& at_to = At(to);
    std::vector<int>& nb = carry_scratch_;
    NearestKnown(m, from, [&](int k) { return UsableIn(at_to, k); }, opt_.carry_neighbours, &nb);
    return CarryWith(m, from, to, nb);
  }

  // A marker not yet seen, carried back from its first sight `from` (a
  // frame still in the lookahead) to `to`, with the rigid motion of the
  // carry_neighbours markers usable in both frames that moved most rigidly
  // with it while the lookahead saw it: of its nearest markers at `from`
  // (Track::sight_order), those whose distance to it varied least over the
  // frames from `from` on where both were seen, plus sight_proximity_weight
  // times that distance's mean (the window's rankings score a pair so, with
  // proximity_weight), the nearer first on a tie. Seen in one frame only,
  // the nearest. Those frames wait in the lookahead and do not change, so
  // each is counted once (Track::sight_pairs). Where fewer of them are
  // usable at `to`, the nearest of every marker (CarryRigidly).
  Vector3d CarryBack(int m, int64_t from, int64_t to) {
    Track& tr = tracks_[m];
    const int count = opt_.carry_neighbours;
    const int kept = std::max(kSightOrderKept, 4 * count);
    if (tr.sight_from != from) {
      NearestKnown(m, from, [](int) { return true; }, kept, &tr.sight_order);
      tr.sight_from = from;
      tr.sight_pairs.assign(tr.sight_order.size(), Track::SightPair());
      tr.sight_counted_to = from;
    }
    for (; tr.sight_counted_to < pushed_; ++tr.sight_counted_to) {
      const Slot& s = At(tr.sight_counted_to);
      if (!s.in.observed[m]) continue;
      const Vector3d pm = Point(s.in.position_mm, m);
      for (size_t i = 0; i < tr.sight_order.size(); ++i) {
        const int k = tr.sight_order[i];
        if (!s.in.observed[k]) continue;
        const double d = (Point(s.in.position_mm, k) - pm).norm();
        Track::SightPair& sp = tr.sight_pairs[i];
        if (sp.n == 0) sp.d0 = d;
        ++sp.n;
        sp.s += d - sp.d0;
        sp.s2 += (d - sp.d0) * (d - sp.d0);
      }
    }
    const Slot& at_to = At(to);
    std::vector<std::pair<double, int>>& best = near_scratch_;
    best.clear();
    for (size_t i = 0; i < tr.sight_order.size(); ++i) {
      const int k = tr.sight_order[i];
      const Track::SightPair& sp = tr.sight_pairs[i];
      if (sp.n == 0 || !UsableIn(at_to, k)) continue;
      const double shift = sp.s / sp.n;
      const double sd = std::sqrt(std::max(0.0, sp.s2 / sp.n - shift * shift));
      KeepSmallest(&best, static_cast<size_t>(count), sd + opt_.sight_proximity_weight * (sp.d0 + shift), k);
    }
    std::vector<int>& nb = carry_scratch_;
    nb.clear();
    for (const auto& e : best) nb.push_back(e.second);
    const bool whole = static_cast<int>(tr.sight_order.size()) < kept;  // every usable marker at `from`
    if (static_cast<int>(nb.size()) < count && !whole) return CarryRigidly(m, from, to);
    return CarryWith(m, from, to, nb);
  }

  // m's value at `from` carried to `to` with the rigid motion of markers nb.
  Vector3d CarryWith(int m, int64_t from, int64_t to, const std::vector<int>& nb) const {
    const VectorXd& pf = PositionsAt(from);
    const VectorXd& pt = PositionsAt(to);
    Vector3d x[kMaxCarryNeighbours], y[kMaxCarryNeighbours];
    const int n = static_cast<int>(nb.size());
    for (int i = 0; i < n; ++i) {
      x[i] = Point(pf, nb[i]);
      y[i] = Point(pt, nb[i]);
    }
    return MoveRigidly(Point(pf, m), x, y, n);
  }

  // Point p moved with the rigid motion that takes x[0..n) onto y[0..n)
  // (FitRigid: translation only with fewer than 3 points; held with none).
  Vector3d MoveRigidly(const Vector3d& p, const Vector3d* x, const Vector3d* y, int n) const {
    if (n == 0) return p;
    Eigen::Matrix3Xd& a = carry_from_;
    Eigen::Matrix3Xd& b = carry_to_;
    a.resize(3, n);  // allocates only when the count changes
    b.resize(3, n);
    for (int i = 0; i < n; ++i) {
      a.col(i) = x[i];
      b.col(i) = y[i];
    }
    return FitRigid(a, b).Apply(p);
  }


  Vector3d HoldPredict(int m, int64_t t) const { return CarryRigidly(m, t - 1, t); }

  StreamInfo info_;
  SessionOptions opt_;
  int markers_;
  double offset_keep_;  // per-frame factor of the carried offset (offset_decay_frames)
  std::deque<Slot> ring_;
  int64_t ring_base_ = 0;
  std::deque<std::shared_ptr<const FrameChunk>> chunks_;  // sealed, oldest first
  std::shared_ptr<FrameChunk> open_chunk_;                // being filled
  int64_t pushed_ = 0;
  int64_t emitted_ = 0;
  std::shared_ptr<const Model> model_;
  MatrixXd basis_;
  VectorXd mean_;
  MatrixXd gram_;                 // basis_' basis_, updated with it
  mutable MatrixXd coef_g_;       // GlobalCoefficients' scratch
  mutable VectorXd coef_d_, coef_h_;
  mutable std::vector<int> coef_missing_;
  // GlobalCoefficients' recent factorisations, by basis version and missing markers.
  struct CoefFactor {
    uint64_t basis_version = 0;
    std::vector<int> missing;
    Eigen::LDLT<MatrixXd> ldlt;
  };
  mutable std::array<CoefFactor, 4> coef_factors_;
  mutable size_t coef_next_factor_ = 0;
  VectorXd track_p_, track_r_, track_a_, track_b_, track_ua_;  // TrackGlobal's scratch
  // FitLocal's scratch.
  struct Candidate {
    double weight;       // the larger weights are kept
    Eigen::Index index;  // its row in fit_soa_
  };
  std::vector<double> fit_shape_now2_, fit_inv_2l_, fit_sorted_;
  LocalFitSums fit_sums_, fit_later_;
  std::vector<Candidate> fit_candidates_;
  std::vector<int64_t> fit_frames_;
  std::vector<int> fit_frame_cols_;
  mutable std::vector<std::pair<double, int>> near_scratch_;  // NearestKnown's
  mutable std::vector<int> carry_scratch_;                    // CarryRigidly's neighbours
  mutable Eigen::Matrix3Xd carry_from_, carry_to_;            // ... and their points
  // Grown, never shrunk, and read through head() blocks: a fit does not go to
  // the heap once they have their size (Eigen reallocates on any resize).
  MatrixXd fit_soa_, fit_train_, fit_pose_d2_, fit_weight_, fit_len_, fit_pack_;
  uint64_t basis_version_ = 1;     // bumped whenever basis_ or mean_ changes
  uint64_t reference_version_ = 1; // bumped whenever model_ (its reference shape) changes
  std::unique_ptr<Job> ready_job_;
  bool adopted_before_push_ = false;  // Prepare adopted ready_job_ for the next Push
  std::vector<std::shared_ptr<const void>> retired_;  // for the next job to free (Snapshot::retired)
  bool solve_outstanding_ = false;
  int64_t next_solve_at_ = 0;
  std::vector<Track> tracks_;
  // Every gap start in the frames not yet emitted, in frame order (see
  // FitAhead): its frame, its marker, and how many gaps start on that frame.
  struct GapStart {
    int64_t frame;
    int marker;
    int together;
  };
  std::deque<GapStart> gap_starts_;
  std::vector<uint8_t> ahead_usable_;  // FitAhead's scratch
  // The refit budget's queue (GrantRefits): the markers whose refit waited
  // for it this frame, and the grants of this frame (one flag per marker,
  // and how many are not yet taken).
  std::vector<int> refit_waiting_;
  RefitGrants grants_;
  // The fits Prepare made for the next frame to emit (FitLocal takes them),
  // and its scratch.
  struct PreparedFit {
    int marker = -1;
    int64_t t = -1;
    int span = 0;
    std::vector<int> neighbours;
    FitReads reads;
    LocalModel model;
    LocalFitSums sums;  // the model's (FitLocal adds the frames after reads.end)
    bool on_return = false;  // PrepareFit
    bool Of(int m, const std::vector<int>& nb, int64_t at, int fit_span) const {
      return marker == m && t == at && span == fit_span && neighbours == nb;
    }
  };
  const PreparedFit* FindPrepared(int m, const std::vector<int>& nb, int64_t t, int span) const {
    for (const PreparedFit& p : prepared_)
      if (p.Of(m, nb, t, span)) return &p;
    return nullptr;
  }
  std::vector<PreparedFit> prepared_;
  // Backtest terms Prepare made for the next emission's bridges
  // (LocalBacktestTermsOf): the first backtests_prepared_ of them.
  std::vector<BacktestTerms> prepared_backtests_;
  int backtests_prepared_ = 0;
  mutable BacktestTerms backtest_scratch_;
  mutable std::vector<uint64_t> backtest_mask_;  // LocalBacktestTermsOf's: the marker and its neighbours
  int64_t ahead_due_frame_ = -1;  // FitAheadIfDue: the frame whose fits ahead are not done yet ...
  int ahead_due_fits_ = 0;        // ... and the fits that frame made
  std::vector<int> prepare_waiting_;
  // Warm's copies of what the dry emission changes, and its output; kept
  // between calls for their allocations.
  bool warming_ = false;
  bool warm_fitted_ = false;  // Warm has made its one fit (FitLocal)
  std::vector<Track> warm_tracks_;
  std::vector<int> warm_waiting_;
  RefitGrants warm_grants_;
  Slot warm_slot_;
  std::vector<RepairedFrame> warm_out_;
  RefitGrants prepare_grants_;
  std::vector<uint8_t> prepare_usable_;
  std::vector<int> prepare_nb_, return_nb_;  // Prepare's neighbours, for the gap as seen and for its return
  std::vector<int> ahead_nb_;                // FitAhead's
  std::vector<uint8_t> fill_usable_;         // FillMarker's ...
  std::vector<int> fill_nb_;                 // ... (scratch, for their allocations)
  RefitGrants return_grants_;           // Prepare's, for a gap's return on the frame pushed next ...
  std::vector<uint8_t> return_usable_;  // ... and the markers it guesses usable then
  SessionCounters counters_;
  // The sanitised input of the recent frames again, marker-major (3 capacity x
  // M), for the window scans of the local fits: a fit reads its K + 1
  // markers' columns, not every frame's whole row. Which markers each frame
  // saw: scan_words_ 64-bit words per column, so a fit tests its K + 1
  // markers at a frame with one AND per word.
  int scan_capacity_ = 1;
  MatrixXd scan_pos_;
  int scan_words_ = 1;
  std::vector<uint64_t> scan_bits_;
  std::vector<uint64_t> fit_mask_;  // FitLocal's scratch
};

}  // namespace

const char* SessionMethodName(SessionMethod m) {
  switch (m) {
    case SessionMethod::kLocal: return "local";
    case SessionMethod::kGlobal: return "global";
    case SessionMethod::kHold: return "hold";
  }
  return "unknown";
}

Result<SessionMethod> ParseSessionMethod(const std::string& name) {
  for (auto m : {SessionMethod::kLocal, SessionMethod::kGlobal, SessionMethod::kHold})
    if (name == SessionMethodName(m)) return m;
  return Status::InvalidArgument("unknown session method '" + name + "' (expected local, global or hold)");
}

Status SessionOptions::Validate() const {
  auto bad = [](const std::string& field, const std::string& why) {
    return Status::InvalidArgument("session option " + field + " " + why);
  };
  if (lookahead_frames < 0) return bad("lookahead_frames", "must be >= 0");
  if (bridge_carry_frames < 0) return bad("bridge_carry_frames", "must be >= 0");
  if (window_frames < 16) return bad("window_frames", "must be >= 16");
  if (lookahead_frames > window_frames) return bad("lookahead_frames", "must not exceed window_frames");
  if (!(offset_decay_frames >= 0)) return bad("offset_decay_frames", "must be >= 0 (0 = never fades)");
  if (!(bridge_hermite_frames >= 0)) return bad("bridge_hermite_frames", "must be >= 0");
  if (neighbours < 3 || neighbours > 12) return bad("neighbours", "must be in [3, 12]");
  if (carry_neighbours < 1 || carry_neighbours > kMaxCarryNeighbours)
    return bad("carry_neighbours", "must be in [1, " + std::to_string(kMaxCarryNeighbours) + "]");
  if (nested_models < 1) return bad("nested_models", "must be >= 1");
  if (bridge_step_frames < 2 || bridge_step_frames > 5) return bad("bridge_step_frames", "must be in [2, 5]");
  if (!(proximity_weight >= 0) || !std::isfinite(proximity_weight))
    return bad("proximity_weight", "must be finite and >= 0");
  if (!(sight_proximity_weight >= 0) || !std::isfinite(sight_proximity_weight))
    return bad("sight_proximity_weight", "must be finite and >= 0");
  if (!(pose_bandwidth_narrow >= 0) || !std::isfinite(pose_bandwidth_narrow))
    return bad("pose_bandwidth_narrow", "must be finite and >= 0");
  if (!(pose_min_effective_frames >= 0) || !std::isfinite(pose_min_effective_frames))
    return bad("pose_min_effective_frames", "must be finite and >= 0");
  if (!(temporal_scale_frames > 0)) return bad("temporal_scale_frames", "must be > 0");
  if (training_frames < kMinTrainingFrames) return bad("training_frames", "must be >= 8");
  if (!(ridge >= 0)) return bad("ridge", "must be >= 0");
  if (!(ridge_noise_mm >= 0) || !std::isfinite(ridge_noise_mm)) return bad("ridge_noise_mm", "must be >= 0");
  if (max_fits_per_frame < 1) return bad("max_fits_per_frame", "must be >= 1");
  if (max_quick_fits_per_frame < 0) return bad("max_quick_fits_per_frame", "must be >= 0");
  if (quick_fit_frames < 4) return bad("quick_fit_frames", "must be >= 4");
  if (fit_ahead_below < 0) return bad("fit_ahead_below", "must be >= 0");
  if (bridge_without_fit_frames < 0) return bad("bridge_without_fit_frames", "must be >= 0");
  if (short_gap_fit_frames < 0) return bad("short_gap_fit_frames", "must be >= 0");
  if (causal_gap_fit_frames < 0) return bad("causal_gap_fit_frames", "must be >= 0");
  if (max_refits_per_frame < 0 || max_refits_per_frame > max_fits_per_frame)
    return bad("max_refits_per_frame", "must be in [0, max_fits_per_frame]");
  if (max_rank < 1) return bad("max_rank", "must be >= 1");
  if (!(energy_kept > 0 && energy_kept <= 1)) return bad("energy_kept", "must be in (0, 1]");
  if (!(grouse_step >= 0 && grouse_step <= 1)) return bad("grouse_step", "must be in [0, 1]");
  if (solve_first_frames < 1) return bad("solve_first_frames", "must be >= 1");
  if (solve_interval_frames < 1) return bad("solve_interval_frames", "must be >= 1");
  if (solve_adopt_delay_frames < 0) return bad("solve_adopt_delay_frames", "must be >= 0");
  if (solve_max_iterations < 1) return bad("solve_max_iterations", "must be >= 1");
  if (!(max_abs_coordinate_mm > 0)) return bad("max_abs_coordinate_mm", "must be > 0");
  return Status::Ok();
}

namespace {

// The terms of SessionMemoryBytes a window solve holds, in bytes (doubles: no
// overflow for any marker count the decoder accepts). `heap`: a heap block's
// header and rounding, per allocation.
struct SolveMemoryTerms {
  double chunk = 0;  // one chunk of the window, allocated at full capacity, with its pair sums where it keeps them
  double model = 0;  // one model: its rankings, reference, mean and (global) basis
  double job = 0;    // a solve's working memory
};
constexpr double kHeapBytes = 32;

SolveMemoryTerms SolveMemoryOf(int markers, const SessionOptions& o) {
  const double m = std::max(1, markers), w = std::max(1, o.window_frames);
  const double heap = kHeapBytes;
  const bool global = o.method == SessionMethod::kGlobal;
  const double rank = global ? std::max(1, o.max_rank) : 0;
  const double pairs = m * (m - 1) / 2;
  SolveMemoryTerms t;
  t.chunk = sizeof(FrameChunk) + FrameChunk::kCapacity * (24 * m + m) + 4 * heap;
  if (FrameChunk::KeepsPairSums(markers)) t.chunk += 20 * pairs + 3 * heap;
  const double ranked = std::min<double>(m - 1, static_cast<double>(kMaxRanked));
  t.model = sizeof(Model) + m * (4 * ranked + 24 + heap) + 49 * m + 24 * m * rank + 8 * rank * rank + 8 * heap;
  // The window's pair sums (and a ranking's candidates, while it is sorted:
  // 4 M); for the global method also the window, its alignment and mask,
  // soft-impute's iterates (W x 3M each) and its 3M x 3M Gram eigenproblem.
  t.job = 20 * pairs + 12 * m + 4 * heap;
  if (global) t.job += 6 * w * 24 * m + 4 * w * m + 3 * 9 * m * m * 8;
  return t;
}

// The allocator's slack: fragmentation, and the top of the heap it keeps
// (glibc's trim threshold and top pad, 128 KiB each).
size_t WithAllocatorSlack(double bytes) {
  return static_cast<size_t>(std::min(1.05 * bytes + 256.0 * 1024, 1e18));
}

}  // namespace

size_t SessionMemoryBytes(int markers, const SessionOptions& o) {
  // Each term is what SessionImpl and its Job hold at most.
  const double m = std::max(1, markers), w = std::max(1, o.window_frames), l = std::max(0, o.lookahead_frames);
  const double k = std::max(1, o.neighbours), heap = kHeapBytes;
  const bool global = o.method == SessionMethod::kGlobal;
  const double rank = global ? std::max(1, o.max_rank) : 0;
  const double interval = std::max(1, o.solve_interval_frames);
  const double ring = w + l + 2;  // slots Trim keeps, and the one being pushed
  const SolveMemoryTerms solve = SolveMemoryOf(markers, o);
  // Ring: every slot's output, states, errors and observed flags (the
  // global method's cached alignment and coefficients too); the slots not yet
  // emitted also hold their input's positions and residuals.
  double slot = sizeof(Slot) + 24 * m + m + 4 * m + m + 4 * heap;
  if (global) slot += 24 * m + 8 * rank + 2 * heap;
  double bytes = ring * slot + (l + 2) * (24 * m + 8 * m + 2 * heap);
  // Chunks: the window's, the partly filled ones each solve seals, and the
  // ones a running solve still holds after the session let them go.
  const double chunks = std::ceil((w + l + interval) / FrameChunk::kCapacity) + std::ceil((w + l) / interval) + 2;
  bytes += chunks * solve.chunk;
  // The scan copy (marker-major positions and observed bits).
  bytes += ring * (24 * m + 8 * std::ceil(m / 64));
  // Tracks: two local models each (neighbours, coefficients).
  bytes += m * (sizeof(Track) + 2 * (12 * k + 2 * heap) + 4 * k + heap);
  // Models: the one in use, one solved and waiting to be adopted, and one
  // being solved. The session keeps its own copy of the basis, which it
  // tracks per frame.
  bytes += 3 * solve.model + 24 * m * rank + 8 * rank * rank;
  bytes += solve.job;
  // A local fit's scratch (its frames' columns, weights, candidates), the
  // gap starts in the lookahead, and the global coefficients' factorisations.
  bytes += ring * (24 * (k + 1) + 80) + std::max(1, o.training_frames) * 24 * (k + 1) + (l + 1) * m * 16;
  if (global) bytes += 4 * (8 * rank * rank + 4 * m) + 4 * 24 * m;
  // Prepare's fits (at most a frame's budget, and a fallback, for the gaps
  // as the lookahead sees them, and as many for gaps ending on the frame
  // pushed next) with their sums, its copies of the refit queue and grants,
  // and the two sums a fit works in (FitLocal's, and with the later frames
  // added).
  const double prepared = 2.0 * (std::max(0, o.max_fits_per_frame) + std::max(0, o.max_quick_fits_per_frame) + 1);
  const double sums = sizeof(LocalFitSums) + 2 * (4 * k * (k - 1) + heap);
  bytes += prepared * (sizeof(LocalModel) + sums + 96 + 2 * (4 * k + heap)) + 2 * (6 * m + 3 * heap) + 2 * sums;
  // Prepare's backtest terms, and the one a backtest works in.
  bytes += (kPreparedBacktests + 1) * (sizeof(BacktestTerms) + 4 * k + heap);
  // Warm's copies of the tracks, of the slot it fills (with its input), of
  // the refit queue and grants, and its scratch output (one frame).
  bytes += m * (sizeof(Track) + 2 * (12 * k + 2 * heap) + 4 * k + heap);
  bytes += slot + 24 * m + 8 * m + 2 * heap + 6 * m + 3 * heap;
  bytes += sizeof(RepairedFrame) + 24 * m + m + 8 * m + 24 * m + m + 4 * m + 6 * heap;
  return WithAllocatorSlack(bytes);
}

size_t WindowSolveMemoryBytes(int markers, const SessionOptions& o) {
  // A running solve holds the chunks of the window it was given (the window
  // and the lookahead, the chunk at each end cut), the model it builds and
  // its working memory.
  const double w = std::max(1, o.window_frames), l = std::max(0, o.lookahead_frames);
  const SolveMemoryTerms solve = SolveMemoryOf(markers, o);
  // Each term is one of SessionMemoryBytes's, or less, so this is at most it.
  const double chunks = std::ceil((w + l) / FrameChunk::kCapacity) + 2;
  return WithAllocatorSlack(chunks * solve.chunk + solve.model + solve.job);
}

Result<std::unique_ptr<Session>> Session::Create(const StreamInfo& info, const SessionOptions& options) {
  Status s = options.Validate();
  if (!s.ok()) return s;
  if (info.marker_count() < 1) return Status::InvalidArgument("stream '" + info.stream_id + "' has no markers");
  return std::unique_ptr<Session>(new SessionImpl(info, options));
}

Result<StreamFillResult> FillByStreaming(const Motion& input, const SessionOptions& options) {
  StreamInfo info;
  info.stream_id = "fill";
  info.labels = input.labels;
  info.rate_hz = input.rate_hz;
  info.skeleton = input.skeleton;
  auto created = Session::Create(info, options);
  if (!created.ok()) return created.status();
  Session& session = **created;
  StreamFillResult result;
  result.motion = input;
  const int frames = input.frame_count();
  const int markers = input.marker_count();
  result.states.assign(frames, std::vector<MarkerState>(markers, MarkerState::kObserved));
  result.error_mm = Eigen::MatrixXf::Zero(frames, markers);
  std::vector<RepairedFrame> ready;
  int64_t next_out = 0;
  auto take = [&]() {
    for (auto& rf : ready) {
      const int64_t f = next_out++;
      result.motion.position_mm.row(f) = rf.position_mm.transpose();
      for (int m = 0; m < markers; ++m) {
        result.motion.observed(f, m) = rf.state[m] != MarkerState::kUnrecoverable;
        result.states[f][m] = rf.state[m];
        result.error_mm(f, m) = rf.error_mm(m);
      }
    }
    ready.clear();
  };
  for (int f = 0; f < frames; ++f) {
    Status s = session.Push(input.FrameAt(f), &ready);
    if (!s.ok()) return s;
    take();
    if (auto job = session.TakeWindowSolve()) {
      job->Run();
      session.AdoptWindowSolve(std::move(job));
    }
  }
  session.Flush(&ready);
  take();
  result.counters = session.counters();
  return result;
}

}  // namespace mend::streaming
