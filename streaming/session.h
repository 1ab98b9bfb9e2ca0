// Session: the per-stream repair engine. Frames go in one at a time; repaired
// frames come out in the same order, each after the lookahead of L frames has
// arrived (L = 0 is purely causal).
//
// What it computes for a marker m missing at frame t (see engine notes in
// session.cc and the survey, ../shared/reference):
//   1. Local model (default predictor). From the window's pairwise distance
//      statistics, the K visible markers most rigidly linked to m (smallest
//      distance standard deviation, ties within noise going to the nearer
//      marker: proximity_weight) are chosen, and m is written as an affine
//      combination of them plus a normal term,
//          m = n_1 + sum_k a_k (n_k - n_1) + b * nu,  nu = (n_2-n_1) x (n_3-n_1) / |n_2-n_1|,
//      fitted by weighted ridge least squares on window frames where all are
//      seen (temporal weights centred on t), with a ridge of the size of
//      measurement noise pulling towards the rigid model on the first three
//      neighbours (so a window that saw the body only standing still yields
//      that rigid model, not one fitted to noise), and fused with the same
//      model on its first K-1, K-2, ... neighbours by inverse-variance
//      weights (nested_models). The model is invariant to
//      any rigid motion of the body, so it needs no global alignment, and is
//      exact for markers on one rigid segment (the bone-length prior of survey
//      Sec. 4.1 holds by construction); it is the distance-weighted locality
//      the PCA filler of Gloersen & Federolf relies on, pushed to its limit.
//   2. Global low-rank model (the `global` method, kept to measure the local
//      one against; it is not the local method's fallback: where no local
//      model can be fitted, the marker is carried with the rigid motion of
//      its nearest markers, which misses less). Every frame is rigidly
//      aligned to a running reference shape (weighted Kabsch over visible
//      markers), and the aligned frame is modelled as mean + U w with U a
//      3M x r orthonormal basis (survey Eq. 4, frame representation Eq. 2).
//      With the global method, U is tracked per frame on the observed
//      entries by a Grassmannian rank-one update (GROUSE, Balzano et al. 2010,
//      the same family as PETRELS) and re-anchored by a warm-started
//      soft-impute window solve (survey Eq. 21, Alg. 2, Sec. 8.2) that runs off
//      the per-frame path (WindowSolveJob). The other methods' window solve
//      computes only the pair statistics the local model ranks neighbours by.
//   3. Continuity. The offset between the last published value of m and the
//      model's value at the same frame is carried into the gap (fading with
//      offset_decay_frames while m is predicted), and, once the
//      lookahead sees m again at frame g, is bridged to the offset there so
//      the filled trajectory meets the observed one at g without a jump:
//      over a span longer than bridge_hermite_frames as the mean of an
//      Ornstein-Uhlenbeck process pinned at both ends (time constant
//      offset_decay_frames), over the last bridge_hermite_frames by a cubic
//      Hermite that also matches the step at g (bridge_step_frames). A
//      change of model mid-gap re-anchors the offset, so the output never
//      jumps.
//   4. Error estimate. A predicted marker's is the local model's fit residual
//      times the square root of its leverage at the frame (how far the
//      neighbours' configuration lies from those it was fitted on; the
//      residual alone says nothing where the model extrapolates), a bridged
//      one's the fusion's backtested miss or, if larger, the miss of the value
//      the bridge starts from, falling evenly to the return; both grow with
//      the distance to the nearest frame where the marker is known.
//
// Threading: a Session is not thread safe; one thread (or strand) owns it. The
// only work meant for another thread is WindowSolveJob::Run(), which touches
// nothing but the job. Time never comes from a clock: only from frames.
//
// Determinism: a solve prepared at frame s is adopted when frame s + D is
// processed (D = options.solve_adopt_delay_frames). A caller that runs each job
// before D more frames arrive (mend fill runs it at once) gets output that is a
// pure function of the input; a job that comes back later is adopted on
// arrival and counted in SessionCounters::solves_late.
#ifndef MEND_STREAMING_SESSION_H_
#define MEND_STREAMING_SESSION_H_

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "streaming/motion.h"
#include "streaming/status.h"

namespace mend::streaming {

enum class SessionMethod {
  kLocal,   // local model; where none can be fitted, carried with the nearest markers (default)
  kGlobal,  // global low-rank model only (for comparison)
  kHold,    // last value carried with the rigid motion of the visible markers (baseline)
};
const char* SessionMethodName(SessionMethod m);
Result<SessionMethod> ParseSessionMethod(const std::string& name);

struct SessionOptions {
  // Frames held back before a frame is published. 0 = causal.
  int lookahead_frames = 0;
  // Frames of history the models learn from. Default: 10 s at 120 Hz. A
  // local fit reads the 201 frames around the frame it fills in full and, in a
  // window longer than 400 frames, samples about 200 of the rest.
  int window_frames = 1200;
  SessionMethod method = SessionMethod::kLocal;
  // Local model: neighbours per missing marker, and the temporal weight scale
  // (frames; training frames at distance d from t weigh exp(-d / scale)).
  int neighbours = 7;
  // The local model is the fusion of nested_models nested models: on all
  // `neighbours`, and on the first neighbours - 1, ..., neighbours -
  // nested_models + 1 of them, by inverse-variance weights (each model's
  // training residual times its leverage at the frame it fills: see
  // session.cc, FuseNestedModels). More neighbours fit the poses the window
  // saw more closely, fewer extrapolate less wildly to the ones it did not;
  // the fusion keeps each where it is better. It costs a few triangular
  // solves per fit, no pass over the window. At least 1 (the model on all
  // neighbours alone); a nested model keeps at least 3 neighbours, so at
  // most neighbours - 2 are fused whatever the setting.
  // `nested_models=1,neighbours=6,training_frames=240` gives the output
  // before, to the byte. Measured on the 3 shared recordings, on the two
  // complete ones played backwards and at 60 Hz, and with every second
  // marker left out: docs/accuracy-rounds.md.
  int nested_models = 4;
  // A marker with no model (none fitted yet, or none that can be: see
  // FillMarker), or one not yet seen whose first observation the lookahead
  // holds, is carried with the rigid motion of this many of its nearest
  // visible markers. Three points fix a rigid motion; the nearest few are the
  // likeliest to sit on the marker's own segment, and every one more from the
  // next segment drags it along that segment's motion across the joint
  // (3 to 6 markers measured on the 3 shared recordings, and on the two
  // complete ones also played backwards and at 60 Hz: docs/accuracy-rounds.md).
  // At most 16.
  int carry_neighbours = 4;
  // A marker not seen yet, carried back from the lookahead's first sight of
  // it, moves with the carry_neighbours markers of its 16 nearest there (4
  // carry_neighbours if more) whose distance to it varied least over the
  // frames the lookahead saw it in, plus sight_proximity_weight times their
  // mean distance (mm per mm). With one such frame every std is 0, and the
  // nearest are taken. Heavier than proximity_weight: a few frames measure a
  // std roughly, and a carry's rotation misses in proportion to how far its
  // markers are (measured on `edge` at lookaheads 250 ms, 1 s and 10 s:
  // 0.01-0.04 better on every recording than the nearest markers;
  // docs/accuracy-rounds.md).
  double sight_proximity_weight = 0.02;
  // A marker's candidate neighbours are ranked by the standard deviation of
  // their distance to it plus proximity_weight times their mean distance (mm
  // per mm): 0.25 mm per 100 mm, at the noise level of two markers on one
  // segment (a distance std of 0.5-1 mm) and small against the tens of mm of
  // a pair across a joint, so the nearer of nearly equally rigid markers
  // ranks first (measured: docs/accuracy-rounds.md). Where the window
  // has seen the marker only while the body stood still (a stream's first
  // seconds, a T-pose), every std is noise and the ranking by std alone
  // picks markers on other limbs as readily as its own segment's. 0 = std only.
  double proximity_weight = 0.0025;
  double temporal_scale_frames = 240.0;
  // A local fit's training frames, at most (this bounds its cost): the
  // frames within training_frames / 2 of the frame it fills are read in full,
  // the rest of the window is sampled, and the best weighted are kept.
  int training_frames = 200;
  // Pose similarity: a training frame whose neighbour shape differs from the
  // current one by d (RMS of pairwise distance changes, mm) weighs
  // exp(-d^2 / (2 b q)), q the lower quartile of d^2 over the window; 0 = off.
  double pose_bandwidth = 1.0;
  // ... and b is pose_bandwidth_narrow instead where the window's frames
  // then still weigh as much as pose_min_effective_frames equal ones (their
  // effective count (sum w)^2 / sum w^2, the temporal weight included): a
  // fit more local in pose where poses near the current one are many (a
  // walk), the broader kernel where they are few (a body rolling on the
  // floor). 0 = always pose_bandwidth. Measured: docs/accuracy-rounds.md.
  double pose_bandwidth_narrow = 0.5;
  double pose_min_effective_frames = 40;
  // Refit the local model every this many frames while a gap lasts (the pose
  // moves on); 0 = only when the neighbours change. A model that still
  // applies is not refitted at all (periodically, or for a better-ranked
  // neighbour back) once the lookahead sees the marker back within this many
  // frames.
  int refit_interval_frames = 10;
  // Ridge on the local normal equations, towards the rigid model on the first
  // three neighbours (see session.cc, FitLocal): ridge times the normal
  // matrix's mean diagonal (for conditioning), plus the training weights' sum
  // times ridge_noise_mm^2, the variance a training frame's design shows from
  // measurement noise alone (0.5 mm: an optical marker's jitter). Directions
  // the frames vary in by no more than that keep the rigid model.
  // ridge_noise_mm = 0 leaves the conditioning term only.
  double ridge = 1e-6;
  double ridge_noise_mm = 0.5;
  // Compute budget of one emitted frame. A local fit (a weighted scan of the
  // window, the costly step of a fill) runs in full while fewer than
  // max_fits_per_frame fits ran this frame; after that, up to
  // max_quick_fits_per_frame more run as quick fits, on the frames within
  // quick_fit_frames of the frame being filled only (a cost in proportion:
  // 121 frames scanned against 270 at window 240, lookahead 30), refitted in
  // full on a later frame with budget to spare. Periodic refits run only
  // while fewer than max_refits_per_frame fits ran, and the markers whose
  // refit waited go first, the longest-serving model first (in the stream's
  // marker order, the last markers of a burst waited for as long as it
  // lasted). One refit per frame: where more are due (a burst of 16 markers
  // refits each every 16 frames instead of 10) its frames fit one model, not
  // two (measured on burst: 23% fewer instructions, the p99 at window 240
  // 75 -> 48 us, up to 4% more error; docs/cost-rounds.md). A marker over budget
  // keeps its current model if it applies, else it is carried with its
  // neighbours for that frame; a frame that needed a quick fit or went over
  // budget is flagged deadline_missed. Markers that vanish together (a burst)
  // then cost a few full fits per frame instead of one fit each at once, at
  // no loss of accuracy measured (see docs/cost-rounds.md).
  int max_fits_per_frame = 3;
  int max_refits_per_frame = 1;
  int max_quick_fits_per_frame = 2;
  int quick_fit_frames = 60;
  // Fits ahead: where more gaps start on one frame than it has full fits for
  // (max_fits_per_frame: markers vanishing together), the frames before it
  // fit their local models, as that frame would, while the gaps are in the
  // lookahead; each such frame up to this many fits, its own included.
  // 0 = off; no effect without lookahead.
  int fit_ahead_below = 2;
  // A gap of at most this many frames whose return the lookahead sees fits no
  // local model: the marker's current model serves if its neighbours are
  // seen on both sides, else it is carried with its nearest markers and
  // interpolated to the return. Two frames at 120 Hz: a fit costs 10-20 us
  // of a frame's budget, and across 17 ms the interpolation misses as little
  // (measured on flicker, 1-10 frame gaps: 15% fewer fits, the mean error
  // 0.02 mm more; docs/cost-rounds.md). 0 = every gap may fit.
  int bridge_without_fit_frames = 2;
  // A gap of at most this many frames whose return the lookahead sees fits
  // its model on the frames within quick_fit_frames of it only, as a quick
  // fit does, and keeps it for the gap: the bridge to the return does most
  // of the work there (measured on flicker: 466 of its 600 fits, the p99 47 ->
  // 33 us, the mean error 0.02 mm more; docs/cost-rounds.md). Where too few frames
  // near the gap have the marker and its neighbours, the whole window is
  // read. 0 = every gap fits on the whole window.
  int short_gap_fit_frames = 10;
  // The fits of a gap whose return the lookahead does not see (it is
  // predicted from the past) read the frames within this many frames of them
  // only while the gap is younger than refit_interval_frames, as a short
  // gap's fit does (the same count of frames: twice quick_fit_frames, all of
  // them before the gap): its first fit, and refits for a neighbour gone or
  // back. Its first periodic refit reads the whole window. Most such gaps are
  // over by then: at lookahead 0 every gap is one, flickering markers'
  // included. Over a prediction's first frames the marker's last
  // observations carry most of the fill, as the bridge does for a short gap
  // (measured at lookahead 0, 10 s window, flicker: 38% fewer instructions,
  // up to 5% more error; docs/cost-rounds.md). 0 = every fit reads the whole
  // window.
  int causal_gap_fit_frames = 120;
  // A marker predicted from the past only carries the model's miss at its
  // last known frame (continuity), fading towards the model alone as
  // exp(-d / offset_decay_frames) with the frames d into the gap: a miss at
  // the gap start says little about the marker a second later, when the body
  // is in another pose. The same time constant as the offline gap bridge's
  // decay_frames (0.25 s at 120 Hz). 0 = the offset never fades.
  double offset_decay_frames = 30.0;
  // A gap whose return the lookahead sees is bridged by a cubic Hermite
  // (which carries the step at both ends) over its last this many frames only;
  // before that the model's offset follows the pinned Ornstein-Uhlenbeck mean
  // (see session.cc, InterpolateResidual): a residual's step says nothing a
  // quarter second on, and the Hermite carried it across the whole span.
  // 1/8 s at 120 Hz: above the 1-10 frame runs of flicker. 0 = never Hermite
  // for a model's residual (plain interpolation always is).
  double bridge_hermite_frames = 15.0;
  // The step per frame a bridge matches at each end (the Hermite's end
  // slopes, of the marker or of its model's residual) is the slope of the
  // least-squares quadratic through this many known frames from that end
  // outwards (its published values before the gap, its observations after).
  // 2 = the one-frame difference (the output before, to the byte). 4: second
  // order, so a marker that is accelerating where it vanishes is not bridged
  // along its chord, at nearly the one-frame difference's noise (measured on
  // flicker: 85_02 1.12 -> 0.83 mm, below the cubic spline; docs/accuracy-rounds.md).
  int bridge_step_frames = 4;
  // A bridge's fusion weighs the model's bridge and plain interpolation by
  // their backtested misses on the marker's own history. Where its
  // neighbours' plain interpolation over the gap's very span misses by more
  // than the marker's did in the backtest (the body moves faster now), the
  // model's backtested miss is scaled up by that ratio too, as the plain
  // one already was: both the fill's balance and its error estimate then
  // hold for the harder span (measured at lookahead 250 ms: flicker 5-14%
  // less error on six recordings of seven, short's estimates covering 84-96%
  // of its fills instead of 68-87%; docs/accuracy-rounds.md). false gives the output
  // before, to the byte: the neighbours' miss was then measured only where
  // the lookahead held the frame after the return, so never for a gap whose
  // return is the newest frame.
  bool bridge_span_difficulty = true;
  // A bridge over more than this many frames also weighs, in its fusion, the
  // marker carried with its carry_neighbours nearest markers observed at
  // both ends (their rigid motion from the frame before the gap), its miss at
  // the return taken out evenly over the span (session.cc, CarryBridge). Its
  // weight comes from the same carry backtested on the marker's own history
  // and tried on its neighbours over this very span, scaled by the span's
  // difficulty as the model's is (CarryMiss); where the history is too short
  // to backtest a span this long, the model's weight comes from its own
  // estimate at the pose (training residual times sqrt of leverage) instead
  // of an even split between two unknowns. A marker gone for most of the
  // window has a model fitted on a few poses, and plain interpolation runs
  // straight through a travelling body: over seconds both missed by up to a
  // metre and a half (85_02 `long` at lookahead 10 s, one marker 696 mm on
  // average), the carry by centimetres. Measured at lookahead 10 s on the
  // seven recordings and variants: `long` 0.26-0.91x, `burst` 0.98-1.04x,
  // the other protocols unchanged (docs/accuracy-rounds.md). 60 frames (0.5 s
  // at 120 Hz): the 250 ms lookahead's bridges at 120 Hz and 175 Hz never
  // reach it (at 30, `short` on one recording 0.84x, but a carry's weight
  // costs a fit's instructions once per gap). 0 = never (the output before,
  // to the byte).
  int bridge_carry_frames = 60;
  // Global model.
  int max_rank = 20;
  double energy_kept = 0.999;     // rank = smallest r keeping this share of energy
  double grouse_step = 0.1;       // GROUSE step size
  // Background window solves: first after `solve_first_frames`, then every
  // `solve_interval_frames`; adopted `solve_adopt_delay_frames` after prepared.
  int solve_first_frames = 30;
  int solve_interval_frames = 120;
  int solve_adopt_delay_frames = 30;
  int solve_max_iterations = 8;
  // Coordinates beyond this magnitude are treated as missing and counted.
  double max_abs_coordinate_mm = 1.0e5;

  // OK, or InvalidArgument naming the bad field.
  Status Validate() const;
};

struct SessionCounters {
  uint64_t frames_in = 0;
  uint64_t frames_out = 0;
  uint64_t marker_observed = 0;
  uint64_t marker_filled = 0;
  uint64_t marker_predicted = 0;
  uint64_t marker_unrecoverable = 0;
  uint64_t invalid_values = 0;    // NaN, infinity or beyond max_abs_coordinate_mm: made missing
  uint64_t local_fills = 0;       // marker-frames from the local model
  uint64_t global_fills = 0;      // ... from the global low-rank model
  uint64_t hold_fills = 0;        // ... carried with the rigid motion (no model fit)
  uint64_t rejected_fills = 0;    // model fills beyond reach, or a step no body makes in a frame: carried
  uint64_t local_fits = 0;        // local models fitted (the costly step of a fill)
  uint64_t quick_fits = 0;        // ... of them quick fits, for want of budget (max_fits_per_frame)
  uint64_t fits_ahead = 0;        // ... of them fitted ahead for a gap in the lookahead (fit_ahead_below)
  uint64_t short_gap_fits = 0;    // ... of them for a short gap, on the frames near it (short_gap_fit_frames)
  uint64_t causal_gap_fits = 0;   // ... of them for a young predicted gap, on the frames before it (causal_gap_fit_frames)
  uint64_t prepared_fits = 0;       // fits Prepare made for the next frame to emit ...
  uint64_t prepared_fits_taken = 0; // ... and those its emission took instead of fitting
  uint64_t prepared_return_fits = 0;       // ... and fits Prepare made for a gap ending on the frame pushed next ...
  uint64_t prepared_return_fits_taken = 0; // ... and those taken (the others: the gap went on)
  uint64_t warms = 0;               // dry runs of the next emission (Warm)
  uint64_t local_backtests = 0;           // backtests of a local model's bridge (a bridge decided) ...
  uint64_t local_backtests_prepared = 0;  // ... of them on the terms Prepare made
  uint64_t refits_waited = 0;     // marker-frames whose refit waited for the refit budget (max_refits_per_frame)
  uint64_t longest_refit_wait = 0;  // the most frames in a row one marker's refit waited
  uint64_t solves_prepared = 0;
  uint64_t solves_adopted = 0;
  uint64_t solves_late = 0;       // adopted after their scheduled frame
  uint64_t solves_not_converged = 0;
  int current_rank = 0;  // of the global model; 0 unless the method is global
};

class Session;

// A window solve, prepared by a Session and run anywhere. Owns a snapshot of
// the window; Run() is pure computation (cost: O(W M^2) for the pair
// statistics every method ranks neighbours by, plus O(iterations * W * (3M)^2)
// for the global method's soft-impute).
class WindowSolveJob {
 public:
  virtual ~WindowSolveJob() = default;
  virtual void Run() = 0;
  virtual uint64_t adopt_at_frame() const = 0;
};

class Session {
 public:
  // Errors: InvalidArgument for bad options or an info with no markers.
  static Result<std::unique_ptr<Session>> Create(const StreamInfo& info,
                                                 const SessionOptions& options);
  virtual ~Session() = default;

  // Takes the next frame and appends to *ready every frame that can now be
  // published (0 or 1; more only after a solve). The caller guarantees frames
  // arrive in sequence order; a frame whose marker count disagrees with the
  // stream is rejected with InvalidArgument and changes nothing.
  virtual Status Push(const Frame& frame, std::vector<RepairedFrame>* ready) = 0;
  // Optional, between frames (after publishing what Push returned): makes
  // now the costliest work of the next frame's emission, the local fits it
  // will make (and the fits ahead, for gaps later in the lookahead, that the
  // last emission scheduled), so that the frame which triggers that emission
  // (the next one pushed, with a lookahead) publishes sooner. The output is the same to
  // the bit whether it is called or not: the next frame, when it is one of a
  // prepared fit's training frames (a marker back after its gap), is added to
  // that fit's sums as a fit adds it without Prepare; a prepared fit that the
  // next frame would make differently (the return it brings changes the
  // gap's neighbours) is dropped and fitted again. A window solve due at the
  // next Push is adopted here, as that Push would adopt it first thing, so
  // the fits are made with the neighbours it ranks (TakeWindowSolve before
  // that Push still returns nothing, as without Prepare). Costs
  // what it saves, plus the fits dropped (SessionCounters::prepared_fits,
  // prepared_fits_taken). Nothing to do at lookahead 0.
  virtual void Prepare() {}
  // Optional, between frames, shortly before the next one is due: runs the
  // next emission as far as it can be run now (the frames pushed so far; of
  // its local fits one is made and thrown away, the others are copied from
  // Prepare's or fail) and throws its result away, so that the frame which
  // triggers it finds the emission's code, branch history and data in this
  // core's caches. At the capture rate a frame otherwise finds them cold: the
  // 8 ms between frames is time enough for other work on the core to evict
  // them. Changes nothing the session publishes, to the bit, and no counter
  // but `warms`. Nothing to do at lookahead 0 or with the global method.
  virtual void Warm() {}
  // End of stream: publishes every held frame (their lookahead is what exists).
  virtual void Flush(std::vector<RepairedFrame>* ready) = 0;
  // Flush one frame at a time: publishes the oldest held frame, if any, and
  // returns whether frames are still held. Calling it until it returns false
  // is Flush, to the bit; a caller that publishes each frame as it comes
  // hands the first one on after one frame's work instead of the lookahead's
  // (and can time each frame's work). The default flushes all at once.
  virtual bool FlushOne(std::vector<RepairedFrame>* ready) {
    Flush(ready);
    return false;
  }
  // Forgets everything (models, window, pending frames are dropped: the caller
  // flushes first if it wants them).
  virtual void Reset() = 0;

  // Background solves. TakeWindowSolve() returns a job when one is due (at most
  // one outstanding at a time) and nullptr otherwise; it is cheap (a copy of
  // the window). Hand the job back, after Run(), with AdoptWindowSolve().
  virtual std::unique_ptr<WindowSolveJob> TakeWindowSolve() = 0;
  virtual void AdoptWindowSolve(std::unique_ptr<WindowSolveJob> job) = 0;

  virtual const SessionCounters& counters() const = 0;
  virtual const StreamInfo& info() const = 0;
  virtual const SessionOptions& options() const = 0;
  virtual int pending_frames() const = 0;
};

// The most heap memory a Session of `markers` markers with these options
// holds at once, in bytes: its window (the output ring, the solves' chunks,
// the fits' scan copy), its models and one window solve's working memory. It
// grows as M W for the window and as M^2 for the pair statistics (and, with
// the global method, as M^2 for soft-impute's Gram matrix); a daemon budgets
// its streams with it. An upper bound, within 2x of what a session was
// measured to hold (tests/streaming/session_memory_test.cc).
size_t SessionMemoryBytes(int markers, const SessionOptions& options);
// The part of it a window solve holds while it runs (the chunks of its
// window, the model it builds, its working memory): what stays in use after
// the session is dropped, until that solve finishes. At most
// SessionMemoryBytes.
size_t WindowSolveMemoryBytes(int markers, const SessionOptions& options);

// Runs a whole recording through a Session the way the daemon does, running
// each window solve synchronously (deterministic). Output has the input's
// shape; *states (optional) gets frames x markers states, *error_mm the error
// estimates.
struct StreamFillResult {
  Motion motion;
  std::vector<std::vector<MarkerState>> states;  // frames x markers
  Eigen::MatrixXf error_mm;                      // frames x markers
  SessionCounters counters;
};
Result<StreamFillResult> FillByStreaming(const Motion& input, const SessionOptions& options);

}  // namespace mend::streaming

#endif  // MEND_STREAMING_SESSION_H_
