// SPDX-License-Identifier: MIT
/// @file nn/mlp_policy.hpp
/// @brief The dropout MLP policy of CPL and PLARE (algorithm.md B.1): Linear -> Dropout -> ReLU
///        per hidden layer, Linear -> Tanh out, orthogonal init with zero biases.
///
/// Layout for speed (issue 4): all parameters live in one contiguous vector (each layer's weight
/// is an `Eigen::Map` into it, column-major out x in, then its bias), so an optimiser is one
/// loop; a batch is a D x N column-major matrix and each layer is one GEMM written with
/// `noalias()`; activations, masks and backward scratch are members that are resized only when
/// N changes, so a training step with stable shapes allocates nothing.
#pragma once

#include <algorithm>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "plare/concepts/policy.hpp"
#include "plare/core/error.hpp"
#include "plare/core/rng.hpp"
#include "plare/core/types.hpp"
#include "plare/nn/init.hpp"

PLARE_BEGIN_NAMESPACE

/// Shape and regularisation of an `mlp_policy`.
struct mlp_config {
  index observation_dim = 0;
  index action_dim = 0;
  std::vector<index> hidden{512, 512};  ///< hidden layer widths, input to output
  double dropout = 0.0;                 ///< drop probability p in [0, 1), training mode only

  /// @throws config_error naming the option (`observation_dim`, `action_dim`, `hidden`, `dropout`).
  void validate() const {
    if (!(observation_dim > 0)) [[unlikely]]
      throw config_error("observation_dim", "must be positive, got " + std::to_string(observation_dim));
    if (!(action_dim > 0)) [[unlikely]]
      throw config_error("action_dim", "must be positive, got " + std::to_string(action_dim));
    if (!(!hidden.empty())) [[unlikely]]
      throw config_error("hidden", "the list of hidden layer sizes is empty (the policy needs at least one hidden layer)");
    for (index h : hidden)
      if (!(h > 0)) [[unlikely]]
        throw config_error("hidden", "layer sizes must be positive, got " + std::to_string(h));
    if (!(dropout >= 0.0 && dropout < 1.0)) [[unlikely]]
      throw config_error("dropout", "must lie in [0, 1), got " + std::to_string(dropout));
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
  /// @throws config_error for a bad configuration.
  mlp_policy(mlp_config config, rng& g) : config_(std::move(config)) {
    config_.validate();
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
      orthogonal_init(params_.data() + w_off_[static_cast<std::size_t>(l)], out_dim(l), in_dim(l), 1.0, g);
    const auto nh = config_.hidden.size();
    h_.resize(nh);
    mask_.resize(nh);
    d_.resize(nh + 1);
  }

  const mlp_config& config() const noexcept { return config_; }
  index observation_dim() const noexcept { return config_.observation_dim; }
  index action_dim() const noexcept { return config_.action_dim; }
  /// Number of Linear layers (hidden layers + the output layer).
  index layer_count() const noexcept { return static_cast<index>(sizes_.size()) - 1; }
  index in_dim(index l) const noexcept { return sizes_[static_cast<std::size_t>(l)]; }
  index out_dim(index l) const noexcept { return sizes_[static_cast<std::size_t>(l) + 1]; }
  index parameter_count() const noexcept { return params_.size(); }

  std::span<Scalar> parameters() noexcept { return {params_.data(), static_cast<std::size_t>(params_.size())}; }
  std::span<const Scalar> parameters() const noexcept {
    return {params_.data(), static_cast<std::size_t>(params_.size())};
  }

  /// Layer l's weight (out x in) and bias (out), views into `parameters()`.
  map weight(index l) noexcept { return {params_.data() + w_off(l), out_dim(l), in_dim(l)}; }
  const_map weight(index l) const noexcept { return {params_.data() + w_off(l), out_dim(l), in_dim(l)}; }
  vector_map bias(index l) noexcept { return {params_.data() + b_off(l), out_dim(l)}; }
  const_vector_map bias(index l) const noexcept { return {params_.data() + b_off(l), out_dim(l)}; }

  /// Evaluation mode (dropout off): the deterministic action mu(s), clamped to [-1, 1], for each
  /// column of the D x N `obs` into the A x N `out`. Allocates its own scratch (it is const and
  /// may be called concurrently); training never calls it.
  void act(const_matrix_ref<Scalar> obs, matrix_ref<Scalar> out) const {
    check_input(obs, "observations");
    if (!(out.rows() == action_dim() && out.cols() == obs.cols())) [[unlikely]]
      throw config_error("actions", "output is " + std::to_string(out.rows()) + "x" + std::to_string(out.cols()) + ", expected " +
          std::to_string(action_dim()) + "x" + std::to_string(obs.cols()));
    matrix<Scalar> a = obs, b;
    for (index l = 0; l + 1 < layer_count(); ++l) {
      b.resize(out_dim(l), obs.cols());
      b.noalias() = weight(l) * a;
      b.colwise() += bias(l);
      a = b.cwiseMax(Scalar(0));
    }
    const index last = layer_count() - 1;
    out.noalias() = weight(last) * a;
    out.colwise() += bias(last);
    out = out.array().tanh().cwiseMax(Scalar(-1)).cwiseMin(Scalar(1)).matrix();
  }

  /// Training-mode forward pass on the D x N `x`: draws fresh inverted-dropout masks from `g`
  /// (in bulk, into preallocated buffers), keeps what `backward` needs and returns the A x N
  /// means. `x` must stay alive and unchanged until `backward` (it is not copied).
  const matrix<Scalar>& forward_train(const_matrix_ref<Scalar> x, rng& g) {
    check_input(x, "observations");
    ensure_shapes(x.cols());
    if (config_.dropout > 0)
      for (auto& m : mask_) fill_mask(m, g);
    return forward_with_masks(x);
  }

  /// The dropout masks of the last (or next) training forward pass, one hidden_l x N matrix of
  /// 0 or 1/(1-p) per hidden layer. Tests fix them and call `forward_fixed_masks`.
  std::vector<matrix<Scalar>>& masks() noexcept { return mask_; }
  /// Prepares the buffers (masks included, filled with 1/(1-p)) for batches of N columns.
  void prepare(index n) {
    ensure_shapes(n);
    if (config_.dropout > 0)
      for (auto& m : mask_) m.setConstant(keep_scale());
  }
  /// Training-mode forward pass with the current `masks()` (no randomness).
  const matrix<Scalar>& forward_fixed_masks(const_matrix_ref<Scalar> x) {
    check_input(x, "observations");
    if (!(!h_.empty() && h_[0].cols() == x.cols())) [[unlikely]]
      throw config_error("masks", "call prepare(" + std::to_string(x.cols()) + ") before forward_fixed_masks");
    return forward_with_masks(x);
  }

  /// Backward pass of the last training forward pass: takes dLoss/dmeans (A x N) and writes
  /// dLoss/dparameters into `grad` (laid out like `parameters()`; overwritten, not added to).
  void backward(const_matrix_ref<Scalar> d_out, std::span<Scalar> grad) {
    if (!(d_out.rows() == action_dim() && d_out.cols() == y_.cols())) [[unlikely]]
      throw config_error("d_out", "gradient is " + std::to_string(d_out.rows()) + "x" + std::to_string(d_out.cols()) +
          ", the last forward pass gave " + std::to_string(y_.rows()) + "x" + std::to_string(y_.cols()));
    if (!(static_cast<index>(grad.size()) == parameter_count())) [[unlikely]]
      throw config_error("grad", "has " + std::to_string(grad.size()) + " entries, the policy has " +
          std::to_string(parameter_count()) + " parameters");
    const index last = layer_count() - 1;
    matrix<Scalar>& dz_out = d_[static_cast<std::size_t>(last)];
    dz_out.array() = d_out.array() * (Scalar(1) - y_.array().square());
    for (index l = last; l >= 0; --l) {
      matrix<Scalar>& dz = d_[static_cast<std::size_t>(l)];
      if (l < last) {
        // dz_l = dh_l * mask where the ReLU was active. h = relu(z * m) >= 0, so sign(h) is the
        // 0/1 ReLU derivative: branch-free and vectorised (a select with a compare mispredicts)
        const matrix<Scalar>& h = h_[static_cast<std::size_t>(l)];
        if (config_.dropout > 0)
          dz.array() *= h.array().sign() * mask_[static_cast<std::size_t>(l)].array();
        else
          dz.array() *= h.array().sign();
      }
      map dw(grad.data() + w_off(l), out_dim(l), in_dim(l));
      vector_map db(grad.data() + b_off(l), out_dim(l));
      if (l == 0)
        dw.noalias() = dz * input().transpose();
      else
        dw.noalias() = dz * h_[static_cast<std::size_t>(l) - 1].transpose();
      db.noalias() = dz * ones_;  // a GEMV: Eigen's rowwise().sum() over columns is strided and slow
      if (l > 0) d_[static_cast<std::size_t>(l) - 1].noalias() = weight(l).transpose() * dz;
    }
  }

  /// The means of the last training forward pass (A x N).
  const matrix<Scalar>& output() const noexcept { return y_; }

 private:
  using input_map = Eigen::Map<const matrix<Scalar>, 0, Eigen::OuterStride<>>;

  std::size_t w_off(index l) const noexcept { return static_cast<std::size_t>(w_off_[static_cast<std::size_t>(l)]); }
  std::size_t b_off(index l) const noexcept { return static_cast<std::size_t>(b_off_[static_cast<std::size_t>(l)]); }
  Scalar keep_scale() const noexcept { return static_cast<Scalar>(1.0 / (1.0 - config_.dropout)); }
  input_map input() const noexcept { return {x_data_, x_rows_, x_cols_, Eigen::OuterStride<>(x_stride_)}; }

  void check_input(const const_matrix_ref<Scalar>& x, const char* what) const {
    if (!(x.rows() == observation_dim())) [[unlikely]]
      throw config_error(what, "have " + std::to_string(x.rows()) + " rows, the policy's observation_dim is " +
          std::to_string(observation_dim()));
  }

  void ensure_shapes(index n) {
    for (std::size_t l = 0; l < h_.size(); ++l) {
      const index r = out_dim(static_cast<index>(l));
      if (h_[l].rows() != r || h_[l].cols() != n) h_[l].resize(r, n);
      if (config_.dropout > 0 && (mask_[l].rows() != r || mask_[l].cols() != n)) mask_[l].resize(r, n);
    }
    for (std::size_t l = 0; l < d_.size(); ++l) {
      const index r = out_dim(static_cast<index>(l));
      if (d_[l].rows() != r || d_[l].cols() != n) d_[l].resize(r, n);
    }
    if (y_.rows() != action_dim() || y_.cols() != n) y_.resize(action_dim(), n);
    if (ones_.size() != n) ones_ = vector<Scalar>::Ones(n);
  }

  /// Inverted dropout: each entry is 0 with probability p, else 1/(1-p). One 64-bit draw gives
  /// two entries (32-bit thresholds), in column-major order: deterministic given `g`.
  void fill_mask(matrix<Scalar>& m, rng& g) const {
    const auto threshold = static_cast<std::uint64_t>(config_.dropout * 4294967296.0);
    const Scalar keep = keep_scale();
    Scalar* p = m.data();
    const index n = m.size();
    index i = 0;
    for (; i + 1 < n; i += 2) {
      const std::uint64_t u = g();
      p[i] = (u & 0xFFFFFFFFull) < threshold ? Scalar(0) : keep;
      p[i + 1] = (u >> 32) < threshold ? Scalar(0) : keep;
    }
    if (i < n) p[i] = (g() & 0xFFFFFFFFull) < threshold ? Scalar(0) : keep;
  }

  const matrix<Scalar>& forward_with_masks(const_matrix_ref<Scalar> x) {
    x_data_ = x.data();
    x_rows_ = x.rows();
    x_cols_ = x.cols();
    x_stride_ = x.outerStride();
    const index last = layer_count() - 1;
    for (index l = 0; l < last; ++l) {
      matrix<Scalar>& h = h_[static_cast<std::size_t>(l)];
      if (l == 0)
        h.noalias() = weight(0) * input();
      else
        h.noalias() = weight(l) * h_[static_cast<std::size_t>(l) - 1];
      h.colwise() += bias(l);
      if (config_.dropout > 0)
        h.array() = (h.array() * mask_[static_cast<std::size_t>(l)].array()).max(Scalar(0));
      else
        h.array() = h.array().max(Scalar(0));
    }
    y_.noalias() = weight(last) * h_[static_cast<std::size_t>(last) - 1];
    y_.colwise() += bias(last);
    y_.array() = y_.array().tanh();
    return y_;
  }

  mlp_config config_;
  std::vector<index> sizes_, w_off_, b_off_;
  vector<Scalar> params_;
  std::vector<matrix<Scalar>> h_;     ///< post-activation of each hidden layer
  std::vector<matrix<Scalar>> mask_;  ///< dropout masks (empty when p = 0)
  std::vector<matrix<Scalar>> d_;     ///< backward scratch per layer (dz_l)
  matrix<Scalar> y_;
  vector<Scalar> ones_;  ///< N ones: bias gradients as one GEMV
  const Scalar* x_data_ = nullptr;
  index x_rows_ = 0, x_cols_ = 0, x_stride_ = 0;
};

static_assert(DifferentiablePolicy<mlp_policy<float>>);
static_assert(DifferentiablePolicy<mlp_policy<double>>);

PLARE_END_NAMESPACE
