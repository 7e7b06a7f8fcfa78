// SPDX-License-Identifier: MIT
/// @file nn/mlp_policy.hpp
/// @brief The dropout MLP policy of CPL and PLARE (algorithm.md B.1): Linear -> Dropout -> ReLU
///        per hidden layer, Linear -> Tanh out, orthogonal init with zero biases.
///
/// Layout for speed (issue 4): all parameters live in one contiguous vector (each layer's weight
/// is an `Eigen::Map` into it, column-major out x in, then its bias), so an optimiser is one
/// loop; a batch is a D x N column-major matrix and each layer is one GEMM written with
/// `noalias()` or a BLAS call (nn/gemm.hpp); activations, masks and backward scratch are members
/// that are resized only when N changes, so a training step with stable shapes allocates nothing.
///
/// The training passes work on tiles of `tile_columns` columns, split over threads
/// (core/parallel.hpp): per tile, each hidden layer's GEMM is followed at once by one fused
/// pass (bias + dropout + ReLU) over the tile while it is still in L2, and the N = 4 output
/// layer reads its input tile from cache. Dropout masks drawn in `forward_train` are not
/// written out: entry i of layer l keeps iff the upper 32 bits of splitmix64(key_l, i) are at
/// least p 2^32, with one 64-bit key per layer drawn from the caller's `rng`, so each thread
/// computes its tile's mask bits in the pass (counter-based, vectorisable, the same masks for
/// any thread count). `masks()` writes them out on request. Backward needs no mask either:
/// h = relu(z m) > 0 implies m = 1/(1-p), so dz = dh / (1-p) where h > 0 and 0 elsewhere.
/// `detail`-free reference maths (plain Eigen, fixed masks) lives in tests/perf and agrees
/// with these passes to 1e-12 in double.
///
/// Mixed precision (`mlp_config::precision = bf16`, float policies): each training forward
/// pass rounds the weights to bf16 once; every product reads bf16 operands and sums in float
/// (nn/bf16.hpp). A product's float output goes to a per-thread tile (in L2), is activated or
/// differentiated there, and is written out only as bf16 (the input of the next product and of
/// the weight gradient): the N-column float `h_` and hidden `d_` are not written in bf16 mode.
/// The ReLU derivative comes from the rounded activation's sign (the same as the float's).
/// Bias gradients, in both modes, are column sums per tile while the tile is in cache, added in
/// tile order afterwards. tests/perf/fast_path_test.cpp checks the bf16 passes against a double
/// computation with the same roundings, and bounds their distance from the unrounded one.
#pragma once

#include <algorithm>
#include <cstdint>
#include <span>
#include <string>
#include <type_traits>
#include <vector>

#include "plare/concepts/policy.hpp"
#include "plare/core/error.hpp"
#include "plare/core/parallel.hpp"
#include "plare/core/rng.hpp"
#include "plare/core/types.hpp"
#include "plare/nn/bf16.hpp"
#include "plare/nn/gemm.hpp"
#include "plare/nn/init.hpp"

PLARE_BEGIN_NAMESPACE

namespace detail {
/// Upper 32 bits of splitmix64's output number i of the stream seeded with `key`: the dropout
/// draw of mask entry i (a counter-based generator, so any tile can compute its own entries).
constexpr std::uint64_t dropout_bits(std::uint64_t key, std::uint64_t i) noexcept {
  std::uint64_t z = key + (i + 1) * 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return (z ^ (z >> 31)) >> 32;
}
}  // namespace detail

/// Shape and regularisation of an `mlp_policy`.
struct mlp_config {
  index observation_dim = 0;
  index action_dim = 0;
  std::vector<index> hidden{512, 512};  ///< hidden layer widths, input to output
  double dropout = 0.0;                 ///< drop probability p in [0, 1), training mode only
  /// false: Tanh on the output (the policy's mean). true: no output squashing, and no clamp in
  /// `act` (the critics and reward models of the baselines, issue 19).
  bool linear_output = false;
  /// The training passes' products (issue 17): float, or bf16 operands with float sums
  /// (nn/bf16.hpp; float policies only). Parameters, gradients, the optimizer and `act` stay in
  /// the policy's scalar either way.
  compute_precision precision = compute_precision::fp32;

  /// @throws usage_error naming the option (`observation_dim`, `action_dim`, `hidden`, `dropout`).
  void validate() const {
    if (!(observation_dim > 0)) [[unlikely]]
      throw usage_error("observation_dim",
                        "must be positive, got " + std::to_string(observation_dim));
    if (!(action_dim > 0)) [[unlikely]]
      throw usage_error("action_dim", "must be positive, got " + std::to_string(action_dim));
    if (hidden.empty()) [[unlikely]]
      throw usage_error(
          "hidden",
          "the list of hidden layer sizes is empty (the policy needs at least one hidden layer)");
    for (index h : hidden)
      if (!(h > 0)) [[unlikely]]
        throw usage_error("hidden", "layer sizes must be positive, got " + std::to_string(h));
    if (!(dropout >= 0.0 && dropout < 1.0)) [[unlikely]]
      throw usage_error("dropout", "must lie in [0, 1), got " + std::to_string(dropout));
  }
};

/// Dropout MLP policy; models `Policy` and `DifferentiablePolicy`.
template <Real Scalar>
class mlp_policy {
 public:
  using policy_concept = policy_tag;
  using scalar_type = Scalar;
  using map = Eigen::Map<matrix<Scalar>>;
  using const_map = Eigen::Map<const matrix<Scalar>>;
  using vector_map = Eigen::Map<vector<Scalar>>;
  using const_vector_map = Eigen::Map<const vector<Scalar>>;

  /// Builds the network and initialises it from `g`: orthogonal weights (gain 1, every layer,
  /// the output layer too) and zero biases, layer by layer from the input.
  /// @throws usage_error for a bad configuration.
  mlp_policy(mlp_config config, rng& g);

  const mlp_config& config() const noexcept { return config_; }
  index observation_dim() const noexcept { return config_.observation_dim; }
  index action_dim() const noexcept { return config_.action_dim; }
  /// Number of Linear layers (hidden layers + the output layer).
  index layer_count() const noexcept { return static_cast<index>(sizes_.size()) - 1; }
  index in_dim(index l) const noexcept { return sizes_[static_cast<std::size_t>(l)]; }
  index out_dim(index l) const noexcept { return sizes_[static_cast<std::size_t>(l) + 1]; }
  index parameter_count() const noexcept { return params_.size(); }

  std::span<Scalar> parameters() noexcept {
    return {params_.data(), static_cast<std::size_t>(params_.size())};
  }
  std::span<const Scalar> parameters() const noexcept {
    return {params_.data(), static_cast<std::size_t>(params_.size())};
  }

  /// Layer l's weight (out x in) and bias (out), views into `parameters()`.
  map weight(index l) noexcept { return {params_.data() + w_off(l), out_dim(l), in_dim(l)}; }
  const_map weight(index l) const noexcept {
    return {params_.data() + w_off(l), out_dim(l), in_dim(l)};
  }
  vector_map bias(index l) noexcept { return {params_.data() + b_off(l), out_dim(l)}; }
  const_vector_map bias(index l) const noexcept { return {params_.data() + b_off(l), out_dim(l)}; }

  /// Evaluation mode (dropout off): the deterministic action mu(s), clamped to [-1, 1], for each
  /// column of the D x N `obs` into the A x N `out`. It is const and may be called concurrently;
  /// up to `act_stack_entries` hidden activations (e.g. one column of 512-wide layers, the
  /// 10 Hz controller's call) live on the stack, so that path allocates nothing.
  void act(const_matrix_ref<Scalar> obs, matrix_ref<Scalar> out) const;
  /// Hidden activations `act` keeps on the stack (two buffers of this many scalars).
  static constexpr index act_stack_entries = 2048;
  /// Columns per tile of the training passes (a 512 x 256 float tile is 512 KiB: fits in L2).
  static constexpr index tile_columns = 256;

  /// Training-mode forward pass on the D x N `x`: draws one key per hidden layer from `g` for
  /// fresh inverted-dropout masks (see the file comment), keeps what `backward` needs and
  /// returns the A x N means. `x` must stay alive and unchanged until `backward` (it is not
  /// copied).
  const matrix<Scalar>& forward_train(const_matrix_ref<Scalar> x, rng& g);

  /// The dropout masks of the last training forward pass (written out on this call) or of the
  /// next `forward_fixed_masks`: one hidden_l x N matrix of 0 or 1/(1-p) per hidden layer.
  /// Tests fix them and call `forward_fixed_masks`.
  std::vector<matrix<Scalar>>& masks() {
    if (mode_ == mask_mode::drawn && !masks_written_) {
      for (std::size_t l = 0; l < mask_.size(); ++l) {
        matrix<Scalar>& m = mask_[l];
        m.resize(h_[l].rows(), h_[l].cols());
        const auto thr = threshold();
        const Scalar keep = keep_scale();
        for (index i = 0; i < m.size(); ++i)
          m.data()[i] = detail::dropout_bits(keys_[l], static_cast<std::uint64_t>(i)) < thr
                            ? Scalar(0)
                            : keep;
      }
      masks_written_ = true;
    }
    return mask_;
  }
  /// Prepares the buffers (masks included, filled with 1/(1-p)) for batches of N columns.
  void prepare(index n) {
    ensure_shapes(n);
    if (config_.dropout > 0) {
      for (std::size_t l = 0; l < mask_.size(); ++l)
        mask_[l].setConstant(h_[l].rows(), n, keep_scale());
      mode_ = mask_mode::fixed;
    }
  }
  /// Training-mode forward pass with the current `masks()` (no randomness).
  const matrix<Scalar>& forward_fixed_masks(const_matrix_ref<Scalar> x);

  /// Backward pass of the last training forward pass: takes dLoss/dmeans (A x N) and writes
  /// dLoss/dparameters into `grad` (laid out like `parameters()`; overwritten, not added to).
  void backward(const_matrix_ref<Scalar> d_out, std::span<Scalar> grad);

  /// The means of the last training forward pass (A x N).
  const matrix<Scalar>& output() const noexcept { return y_; }

 private:
  using input_map = Eigen::Map<const matrix<Scalar>, 0, Eigen::OuterStride<>>;
  /// Where the dropout masks of the last forward pass come from.
  enum class mask_mode { none, fixed, drawn };

  std::size_t w_off(index l) const noexcept {
    return static_cast<std::size_t>(w_off_[static_cast<std::size_t>(l)]);
  }
  std::size_t b_off(index l) const noexcept {
    return static_cast<std::size_t>(b_off_[static_cast<std::size_t>(l)]);
  }
  Scalar keep_scale() const noexcept { return static_cast<Scalar>(1.0 / (1.0 - config_.dropout)); }
  /// An entry is dropped iff its 32-bit draw is below p 2^32.
  std::uint64_t threshold() const noexcept {
    return static_cast<std::uint64_t>(config_.dropout * 4294967296.0);
  }
  input_map input() const noexcept {
    return {x_data_, x_rows_, x_cols_, Eigen::OuterStride<>(x_stride_)};
  }

  void check_input(const const_matrix_ref<Scalar>& x, const char* what) const {
    if (!(x.rows() == observation_dim())) [[unlikely]]
      throw usage_error(what, "have " + std::to_string(x.rows()) +
                                  " rows, the policy's observation_dim is " +
                                  std::to_string(observation_dim()));
  }

  void ensure_shapes(index n) {
    for (std::size_t l = 0; l < h_.size(); ++l) {
      const index r = out_dim(static_cast<index>(l));
      if (h_[l].rows() != r || h_[l].cols() != n) h_[l].resize(r, n);
    }
    for (std::size_t l = 0; l < d_.size(); ++l) {
      const index r = out_dim(static_cast<index>(l));
      if (d_[l].rows() != r || d_[l].cols() != n) d_[l].resize(r, n);
    }
    if (y_.rows() != action_dim() || y_.cols() != n) y_.resize(action_dim(), n);
    if (bf16_) {
      auto fit = [](std::vector<detail::bf16>& v, index size) {
        if (v.size() != static_cast<std::size_t>(size)) v.resize(static_cast<std::size_t>(size));
      };
      fit(xb_, observation_dim() * n);
      for (std::size_t l = 0; l < hb_.size(); ++l) fit(hb_[l], out_dim(static_cast<index>(l)) * n);
      for (std::size_t l = 0; l < db_.size(); ++l) fit(db_[l], out_dim(static_cast<index>(l)) * n);
    }
    fit_scratch(n);
  }

  /// The bias partials of N columns' tiles, and for bf16 one float tile per thread that may
  /// run a tile (the thread count may change between calls: checked by every pass).
  void fit_scratch(index n) {
    const index widest = widest_hidden();
    const auto threads = static_cast<std::size_t>(detail::thread_count());
    if (bf16_ && scratch_.size() < threads * static_cast<std::size_t>(widest * tile_columns))
      scratch_.assign(threads * static_cast<std::size_t>(widest * tile_columns), Scalar(0));
    const auto biases =
        static_cast<std::size_t>((n + tile_columns - 1) / tile_columns * bias_entries());
    if (bias_part_.size() != biases) bias_part_.assign(biases, Scalar(0));
  }
  /// Where layer l's entries start in a tile's bias partials (the output sizes of the layers
  /// before it); `bias_entries()` is the whole tile's.
  index bias_offset(index l) const noexcept {
    index off = 0;
    for (index k = 0; k < l; ++k) off += out_dim(k);
    return off;
  }
  index bias_entries() const noexcept { return bias_offset(layer_count()); }
  /// The widest hidden layer (the evaluation scratch's and the bf16 tile's rows).
  index widest_hidden() const noexcept {
    return *std::max_element(config_.hidden.begin(), config_.hidden.end());
  }
  /// This thread's float tile (widest hidden x tile_columns) for the bf16 passes: a product's
  /// float output lives there while it is activated or differentiated and rounded, in L2,
  /// never written to the N-column matrices.
  Scalar* tile_scratch() noexcept {
    const index widest = widest_hidden();
#ifdef _OPENMP
    const auto t = static_cast<std::size_t>(omp_get_thread_num());
#else
    const std::size_t t = 0;
#endif
    return scratch_.data() + t * static_cast<std::size_t>(widest * tile_columns);
  }
  /// Adds the column sums of the r x w float tile `d` to tile c0's bias partials of layer l
  /// (overwritten): the bias gradient's part of this tile, summed over tiles in their order.
  void bias_partial(index l, const Scalar* d, index r, index c0, index w) noexcept {
    const index off = bias_offset(l);
    Scalar* part = bias_part_.data() + (c0 / tile_columns) * bias_entries() + off;
    for (index i = 0; i < r; ++i) part[i] = Scalar(0);
    for (index c = 0; c < w; ++c, d += r)
      for (index i = 0; i < r; ++i) part[i] += d[i];
  }

  /// bf16 views: layer l's rounded weight, and the rounded tiles of the passes.
  const detail::bf16* weight_bf16(index l) const noexcept { return wb_.data() + w_off(l); }
  /// The rounded input of layer l (the observations for l = 0), in_dim(l) x N.
  const detail::bf16* input_bf16(index l) const noexcept {
    return l == 0 ? xb_.data() : hb_[static_cast<std::size_t>(l) - 1].data();
  }
  /// Rounds `count` floats at `from` into `to`.
  static void round_to(const Scalar* from, detail::bf16* to, index count) {
    if constexpr (std::is_same_v<Scalar, float>) detail::to_bf16(from, to, count);
  }
  /// z (float, out_dim(l) x w, contiguous) = W_l times columns [c0, c0 + w) of layer l's
  /// input, both rounded.
  void gemm_bf16_forward(index l, Scalar* z, index c0, index w) const {
    if constexpr (std::is_same_v<Scalar, float>)
      detail::gemm_bf16(false, false, out_dim(l), w, in_dim(l), weight_bf16(l), out_dim(l),
                        input_bf16(l) + c0 * in_dim(l), in_dim(l), z, out_dim(l));
  }

  /// Runs `f(first_column, width)` over the tiles of N columns, tiles handed out to free threads
  /// (tiles are independent: the same result whichever thread runs which).
  template <class F>
  static void for_tiles(index n, F&& f) {
    const index tiles = (n + tile_columns - 1) / tile_columns;
    detail::parallel_items(tiles, [&](index t) {
      const index c0 = t * tile_columns;
      f(c0, std::min(tile_columns, n - c0));
    });
  }

  /// Evaluation-mode layers on caller-provided scratch (`a`, `b`: widest hidden x N each).
  void eval_layers(const const_matrix_ref<Scalar>& obs, matrix_ref<Scalar>& out, Scalar* a,
                   Scalar* b) const {
    const index n = obs.cols(), last = layer_count() - 1;
    for (index l = 0; l < last; ++l) {
      map z(b, out_dim(l), n);
      if (l == 0)
        detail::gemm_nn(z, weight(0), obs);
      else
        detail::gemm_nn(z, weight(l), const_map(a, in_dim(l), n));
      z.colwise() += bias(l);
      z = z.cwiseMax(Scalar(0));
      std::swap(a, b);
    }
    detail::gemm_nn(out, weight(last), const_map(a, in_dim(last), n));
    out.colwise() += bias(last);
    if (!config_.linear_output)
      out = out.array().tanh().cwiseMax(Scalar(-1)).cwiseMin(Scalar(1)).matrix();
  }

  const matrix<Scalar>& forward_with_masks(const_matrix_ref<Scalar> x) {
    x_data_ = x.data();
    x_rows_ = x.rows();
    x_cols_ = x.cols();
    x_stride_ = x.outerStride();
    if (config_.dropout == 0) mode_ = mask_mode::none;
    if (bf16_) {
      if constexpr (std::is_same_v<Scalar, float>)
        for (index l = 0; l < layer_count(); ++l)
          detail::to_bf16(params_.data() + w_off(l), wb_.data() + w_off(l), out_dim(l) * in_dim(l));
    }
    for_tiles(x.cols(), [&](index c0, index w) { forward_tile(c0, w); });
    return y_;
  }

  void forward_tile(index c0, index w) {
    const index last = layer_count() - 1;
    if (bf16_) {
      if constexpr (std::is_same_v<Scalar, float>) {
        const index dim = observation_dim();
        for (index c = c0; c < c0 + w; ++c)
          detail::to_bf16(x_data_ + c * x_stride_, xb_.data() + c * dim, dim);
      }
      Scalar* z = tile_scratch();
      for (index l = 0; l < last; ++l) {
        const index r = out_dim(l);
        gemm_bf16_forward(l, z, c0, w);  // z holds the tile's columns alone
        activate_at(l, z, c0, w);
        round_to(z, hb_[static_cast<std::size_t>(l)].data() + c0 * r, r * w);
      }
      gemm_bf16_forward(last, y_.data() + c0 * action_dim(), c0, w);
      auto y = y_.middleCols(c0, w);
      y.colwise() += bias(last);
      if (!config_.linear_output) y.array() = y.array().tanh();
      return;
    }
    for (index l = 0; l < last; ++l) {
      auto z = h_[static_cast<std::size_t>(l)].middleCols(c0, w);
      if (l == 0)
        detail::gemm_nn(z, weight(0), input().middleCols(c0, w));
      else
        detail::gemm_nn(z, weight(l), h_[static_cast<std::size_t>(l) - 1].middleCols(c0, w));
      activate(l, c0, w);
    }
    auto y = y_.middleCols(c0, w);
    detail::gemm_nn(y, weight(last), h_[static_cast<std::size_t>(last) - 1].middleCols(c0, w));
    y.colwise() += bias(last);
    if (!config_.linear_output) y.array() = y.array().tanh();
  }

  /// h = relu((z + b) * m) in place over columns [c0, c0 + w) of hidden layer l: one pass.
  void activate(index l, index c0, index w) {
    activate_at(l, h_[static_cast<std::size_t>(l)].data() + c0 * out_dim(l), c0, w);
  }
  /// The same on the tile at `h` (its columns [c0, c0 + w) of layer l, contiguous).
  void activate_at(index l, Scalar* h, index c0, index w) {
    const auto li = static_cast<std::size_t>(l);
    const index r = out_dim(l);
    const Scalar* b = params_.data() + b_off(l);
    if (mode_ == mask_mode::none) {
      for (index c = 0; c < w; ++c, h += r)
        for (index i = 0; i < r; ++i) h[i] = std::max(h[i] + b[i], Scalar(0));
    } else if (mode_ == mask_mode::fixed) {
      const Scalar* m = mask_[li].data() + c0 * r;
      for (index c = 0; c < w; ++c, h += r, m += r)
        for (index i = 0; i < r; ++i) h[i] = std::max((h[i] + b[i]) * m[i], Scalar(0));
    } else {
      const std::uint64_t key = keys_[li], thr = threshold();
      const Scalar keep = keep_scale();
      auto e = static_cast<std::uint64_t>(c0 * r);  // global index of the entry, column-major
      for (index c = 0; c < w; ++c, h += r, e += static_cast<std::uint64_t>(r))
        for (index i = 0; i < r; ++i) {
          const Scalar m =
              detail::dropout_bits(key, e + static_cast<std::uint64_t>(i)) < thr ? Scalar(0) : keep;
          h[i] = std::max((h[i] + b[i]) * m, Scalar(0));
        }
    }
  }

  void backward_tile(const const_matrix_ref<Scalar>& d_out, index c0, index w) {
    const index last = layer_count() - 1;
    auto dz_out = d_[static_cast<std::size_t>(last)].middleCols(c0, w);
    if (config_.linear_output)
      dz_out = d_out.middleCols(c0, w);
    else
      dz_out.array() =
          d_out.middleCols(c0, w).array() * (Scalar(1) - y_.middleCols(c0, w).array().square());
    if (bf16_) {
      backward_tile_bf16(c0, w);
      return;
    }
    bias_partial(last, dz_out.data(), action_dim(), c0, w);
    for (index l = last; l > 0; --l) {
      const auto lp = static_cast<std::size_t>(l) - 1;
      auto dh = d_[lp].middleCols(c0, w);
      detail::gemm_tn(dh, weight(l), d_[static_cast<std::size_t>(l)].middleCols(c0, w));
      relu_backward(static_cast<index>(lp), c0, w);
      // the tile is still in cache: its bias partials now, not a GEMV over N columns later
      bias_partial(static_cast<index>(lp), dh.data(), in_dim(l), c0, w);
    }
  }

  /// bf16: the output layer's dz (float, in d_) rounded; then per hidden layer, top down,
  /// dh = W^T dz (rounded operands) into this thread's float tile, the ReLU derivative from the
  /// rounded activations, the tile's bias partials, and dz rounded for the next product and the
  /// weight gradient.
  void backward_tile_bf16(index c0, index w) {
    const index last = layer_count() - 1;
    const auto ls = static_cast<std::size_t>(last);
    round_to(d_[ls].data() + c0 * action_dim(), db_[ls].data() + c0 * action_dim(),
             action_dim() * w);
    bias_partial(last, d_[ls].data() + c0 * action_dim(), action_dim(), c0, w);
    Scalar* d = tile_scratch();
    for (index l = last; l > 0; --l) {
      const auto lp = static_cast<std::size_t>(l) - 1;
      const index r = in_dim(l), count = r * w;
      if constexpr (std::is_same_v<Scalar, float>)
        detail::gemm_bf16(true, false, r, w, out_dim(l), weight_bf16(l), out_dim(l),
                          db_[static_cast<std::size_t>(l)].data() + c0 * out_dim(l), out_dim(l), d,
                          r);
      // h > 0 iff its bf16 is: sign bit clear and not zero (as int16: positive)
      const detail::bf16* h = hb_[lp].data() + c0 * r;
      auto pos = [&](index i) { return static_cast<std::int16_t>(h[i]) > 0; };
      if (mode_ == mask_mode::none) {
        for (index i = 0; i < count; ++i) d[i] *= pos(i) ? Scalar(1) : Scalar(0);
      } else if (mode_ == mask_mode::fixed) {
        const Scalar* m = mask_[lp].data() + c0 * r;
        for (index i = 0; i < count; ++i) d[i] *= (pos(i) ? Scalar(1) : Scalar(0)) * m[i];
      } else {
        const Scalar keep = keep_scale();
        for (index i = 0; i < count; ++i) d[i] *= pos(i) ? keep : Scalar(0);
      }
      bias_partial(static_cast<index>(lp), d, r, c0, w);
      round_to(d, db_[lp].data() + c0 * r, count);
    }
  }

  /// dz = dh * dh/dz of relu(z m) in place over columns [c0, c0 + w) of hidden layer l.
  void relu_backward(index l, index c0, index w) {
    const auto li = static_cast<std::size_t>(l);
    const index r = out_dim(l), count = w * r;
    Scalar* d = d_[li].data() + c0 * r;
    const Scalar* h = h_[li].data() + c0 * r;
    if (mode_ == mask_mode::none) {
      // sign(h) is the 0/1 ReLU derivative (h >= 0): branch-free and vectorised
      for (index i = 0; i < count; ++i) d[i] *= h[i] > Scalar(0) ? Scalar(1) : Scalar(0);
    } else if (mode_ == mask_mode::fixed) {
      const Scalar* m = mask_[li].data() + c0 * r;
      for (index i = 0; i < count; ++i) d[i] *= (h[i] > Scalar(0) ? Scalar(1) : Scalar(0)) * m[i];
    } else {
      // drawn masks are 0 or keep, and h > 0 only where m = keep: no mask to read
      const Scalar keep = keep_scale();
      for (index i = 0; i < count; ++i) d[i] *= h[i] > Scalar(0) ? keep : Scalar(0);
    }
  }

  /// dW_l = dz_l in^T and db_l = dz_l 1, the larger output dimension split over threads.
  template <class In>
  void weight_gradient(index l, const In& in, std::span<Scalar> grad) const {
    map dw(grad.data() + w_off(l), out_dim(l), in_dim(l));
    vector_map db(grad.data() + b_off(l), out_dim(l));
    const matrix<Scalar>& dz = d_[static_cast<std::size_t>(l)];
    const double work = static_cast<double>(out_dim(l)) * static_cast<double>(in_dim(l)) *
                        static_cast<double>(dz.cols()) * static_cast<double>(sizeof(Scalar));
    const index n = dz.cols(), ro = out_dim(l), ri = in_dim(l);
    const detail::bf16 *dzb = bf16_ ? db_[static_cast<std::size_t>(l)].data() : nullptr,
                       *inb = bf16_ ? input_bf16(l) : nullptr;
    // dW rows [b, e) = dz rows [b, e) in^T, or dW columns [b, e) = dz (in rows [b, e))^T
    auto product = [&](bool rows, index b, index e) {
      if constexpr (std::is_same_v<Scalar, float>) {
        if (bf16_) {
          if (rows)
            detail::gemm_bf16(false, true, e - b, ri, n, dzb + b, ro, inb, ri, dw.data() + b, ro);
          else
            detail::gemm_bf16(false, true, ro, e - b, n, dzb, ro, inb + b, ri, dw.data() + b * ro,
                              ro);
          return;
        }
      }
      if (rows)
        detail::gemm_nt(dw.middleRows(b, e - b), dz.middleRows(b, e - b), in);
      else
        detail::gemm_nt(dw.middleCols(b, e - b), dz, in.middleRows(b, e - b));
    };
    // the bias: the tiles' partial sums (backward_tile), added in tile order, so the sum does
    // not depend on which thread ran which tile
    const index off = bias_offset(l);
    const index tiles = (n + tile_columns - 1) / tile_columns, stride = bias_entries();
    for (index i = 0; i < ro; ++i) db[i] = Scalar(0);
    for (index t = 0; t < tiles; ++t)
      for (index i = 0; i < ro; ++i)
        db[i] += bias_part_[static_cast<std::size_t>(t * stride + off + i)];
    if (out_dim(l) >= in_dim(l))
      detail::parallel_ranges(
          out_dim(l), [&](index b, index e) { product(true, b, e); }, work);
    else
      detail::parallel_ranges(
          in_dim(l), [&](index b, index e) { product(false, b, e); }, work);
  }

  mlp_config config_;
  std::vector<index> sizes_, w_off_, b_off_;
  vector<Scalar> params_;
  std::vector<matrix<Scalar>> h_;  ///< post-activation of each hidden layer
  std::vector<matrix<Scalar>>
      mask_;  ///< fixed dropout masks, or drawn ones written out by `masks()`
  std::vector<std::uint64_t> keys_;  ///< per hidden layer: the key of the drawn masks
  mask_mode mode_ = mask_mode::none;
  bool masks_written_ = false;
  std::vector<matrix<Scalar>> d_;  ///< backward scratch per layer (dz_l)
  matrix<Scalar> y_;
  const Scalar* x_data_ = nullptr;
  index x_rows_ = 0, x_cols_ = 0, x_stride_ = 0;
  bool bf16_ = false;                          ///< config_.precision is bf16
  std::vector<detail::bf16> wb_;               ///< bf16 weights (parameters' layout)
  std::vector<detail::bf16> xb_;               ///< bf16 input of the last forward pass
  std::vector<std::vector<detail::bf16>> hb_;  ///< bf16 h_ per hidden layer
  std::vector<std::vector<detail::bf16>> db_;  ///< bf16 dz per layer
  std::vector<Scalar> scratch_;                ///< bf16: one float tile per thread
  std::vector<Scalar> bias_part_;              ///< per tile, the bias gradients' partial sums
};

// The heavy members, out of the class: not inline, so an explicit instantiation declaration
// (PLARE_EXTERN_TEMPLATES) keeps every translation unit but one from compiling them again.
template <Real Scalar>
mlp_policy<Scalar>::mlp_policy(mlp_config config, rng& g) : config_(std::move(config)) {
  config_.validate();
  if constexpr (!std::is_same_v<Scalar, float>)
    if (config_.precision == compute_precision::bf16) [[unlikely]]
      throw usage_error("precision", "bf16 training runs float policies; this one is double");
  bf16_ = config_.precision == compute_precision::bf16;
  sizes_.push_back(config_.observation_dim);
  for (index h : config_.hidden) sizes_.push_back(h);
  sizes_.push_back(config_.action_dim);
  index off = 0;
  for (index l = 0; l < layer_count(); ++l) {
    w_off_.push_back(off);
    off += out_dim(l) * in_dim(l);
    b_off_.push_back(off);
    off += out_dim(l);
  }
  params_ = vector<Scalar>::Zero(off);
  for (index l = 0; l < layer_count(); ++l)
    orthogonal_init(params_.data() + w_off_[static_cast<std::size_t>(l)], out_dim(l), in_dim(l),
                    1.0, g);
  const auto nh = config_.hidden.size();
  h_.resize(nh);
  mask_.resize(nh);
  keys_.resize(nh);
  d_.resize(nh + 1);
  if (bf16_) {
    wb_.resize(static_cast<std::size_t>(params_.size()));
    hb_.resize(nh);
    db_.resize(nh + 1);
  }
}

template <Real Scalar>
void mlp_policy<Scalar>::act(const_matrix_ref<Scalar> obs, matrix_ref<Scalar> out) const {
  check_input(obs, "observations");
  if (!(out.rows() == action_dim() && out.cols() == obs.cols())) [[unlikely]]
    throw usage_error("actions", "output is " + std::to_string(out.rows()) + "x" +
                                     std::to_string(out.cols()) + ", expected " +
                                     std::to_string(action_dim()) + "x" +
                                     std::to_string(obs.cols()));
  const index widest = widest_hidden();
  if (widest * obs.cols() <= act_stack_entries) {
    alignas(64) Scalar a[act_stack_entries], b[act_stack_entries];
    eval_layers(obs, out, a, b);
  } else {
    std::vector<Scalar> a(static_cast<std::size_t>(widest * obs.cols())), b(a.size());
    eval_layers(obs, out, a.data(), b.data());
  }
}

template <Real Scalar>
const matrix<Scalar>& mlp_policy<Scalar>::forward_train(const_matrix_ref<Scalar> x, rng& g) {
  check_input(x, "observations");
  ensure_shapes(x.cols());
  if (config_.dropout > 0) {
    for (auto& k : keys_) k = g();
    mode_ = mask_mode::drawn;
    masks_written_ = false;
  }
  return forward_with_masks(x);
}

template <Real Scalar>
const matrix<Scalar>& mlp_policy<Scalar>::forward_fixed_masks(const_matrix_ref<Scalar> x) {
  check_input(x, "observations");
  if (h_.empty() || h_[0].cols() != x.cols()) [[unlikely]]
    throw usage_error("masks",
                      "call prepare(" + std::to_string(x.cols()) + ") before forward_fixed_masks");
  if (config_.dropout > 0) {
    for (const auto& m : mask_)
      if (!(m.cols() == x.cols())) [[unlikely]]
        throw usage_error(
            "masks", "call prepare(" + std::to_string(x.cols()) + ") before forward_fixed_masks");
    mode_ = mask_mode::fixed;
  }
  return forward_with_masks(x);
}

template <Real Scalar>
void mlp_policy<Scalar>::backward(const_matrix_ref<Scalar> d_out, std::span<Scalar> grad) {
  if (!(d_out.rows() == action_dim() && d_out.cols() == y_.cols())) [[unlikely]]
    throw usage_error("d_out", "gradient is " + std::to_string(d_out.rows()) + "x" +
                                   std::to_string(d_out.cols()) + ", the last forward pass gave " +
                                   std::to_string(y_.rows()) + "x" + std::to_string(y_.cols()));
  if (!(static_cast<index>(grad.size()) == parameter_count())) [[unlikely]]
    throw usage_error("grad", "has " + std::to_string(grad.size()) + " entries, the policy has " +
                                  std::to_string(parameter_count()) + " parameters");
  fit_scratch(y_.cols());
  // 1. per tile: dz of every layer, top down (each dz tile feeds the next GEMM from cache), and
  //    each tile's column sums of dz (the bias gradients' partials)
  for_tiles(y_.cols(), [&](index c0, index w) { backward_tile(d_out, c0, w); });
  // 2. weight gradients: reductions over all N columns, one GEMM per layer with its output
  //    split over threads; the bias gradients: the tiles' partials added in tile order (so no
  //    reduction order depends on which thread ran what)
  for (index l = 0; l < layer_count(); ++l) {
    if (l == 0)
      weight_gradient(l, input(), grad);
    else
      weight_gradient(l, h_[static_cast<std::size_t>(l) - 1], grad);
  }
}

#if defined(PLARE_EXTERN_TEMPLATES)
extern template class mlp_policy<float>;
extern template class mlp_policy<double>;
#endif

static_assert(DifferentiablePolicy<mlp_policy<float>>);
static_assert(DifferentiablePolicy<mlp_policy<double>>);

PLARE_END_NAMESPACE
