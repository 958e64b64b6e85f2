#pragma once
// Checked views of a custom op's matrices (tape/custom_op.hpp). An Eigen map checks sizes and indices only with
// assertions, which release builds compile out: a forward that assigns a 3x3 result to a 2x2 output writes past
// the node. These views check in every build and throw koop::Error naming the op.
//
//   ReadView   an input's value, the output's value or its adjoint: an Eigen map (every read expression works)
//              whose element, row, column and block access is bounds-checked.
//   WriteView  the output (forward) or an input's adjoint (backward): assignments and updates from any Eigen
//              matrix or array expression, element access and blocks, each checked; raw() is the unchecked map.

#include <type_traits>

#include "koop/tape/tape.hpp"

namespace koop {

namespace detail {
/// Which matrix of a custom op a view shows, for error messages.
struct ViewName {
  const char* op;      ///< the op's name
  const char* matrix;  ///< "output", "output adjoint", "input", "input adjoint"
  int input;           ///< the input's index, or -1
};
/// Throws koop::Error: `name`: a rows x cols result `what` ("assigned to", ...) a view of another shape.
[[noreturn]] void throw_shape_error(const ViewName& name, const char* what, Index rows, Index cols, Index view_rows,
                                    Index view_cols);
/// Throws koop::Error: `name`: index or block outside the view.
[[noreturn]] void throw_index_error(const ViewName& name, Index row, Index col, Index rows, Index cols,
                                    Index view_rows, Index view_cols);
}  // namespace detail

/// Read access to a custom op's matrix: an Eigen map with checked element, row, column and block access.
template <class S>
class ReadView : public ConstMatMap<S> {
 public:
  using Base = ConstMatMap<S>;
  /// A view of `m` named `name` in errors.
  ReadView(const Base& m, detail::ViewName name) : Base(m.data(), m.rows(), m.cols()), name_(name) {}

  /// Element (i, j).
  S operator()(Index i, Index j) const {
    check(i, j, 1, 1);
    return Base::operator()(i, j);
  }
  /// Element i in column-major order.
  S operator()(Index i) const {
    if (i < 0 || i >= this->size()) detail::throw_index_error(name_, i, 0, 1, 1, this->size(), 1);
    return Base::operator()(i);
  }
  /// Element i in column-major order.
  S operator[](Index i) const { return (*this)(i); }
  /// Column j.
  auto col(Index j) const {
    check(0, j, this->rows(), 1);
    return Base::col(j);
  }
  /// Row i.
  auto row(Index i) const {
    check(i, 0, 1, this->cols());
    return Base::row(i);
  }
  /// The rows x cols block at (i, j).
  auto block(Index i, Index j, Index rows, Index cols) const {
    check(i, j, rows, cols);
    return Base::block(i, j, rows, cols);
  }

 private:
  void check(Index i, Index j, Index rows, Index cols) const {
    if (i < 0 || j < 0 || rows < 0 || cols < 0 || i + rows > this->rows() || j + cols > this->cols())
      detail::throw_index_error(name_, i, j, rows, cols, this->rows(), this->cols());
  }
  detail::ViewName name_;
};

/// Write access to a custom op's output or an input's adjoint. Every write checks the shape or index in every
/// build; array() and matrix() return the view itself, so `v.array() += expr` is checked too.
template <class S, class M = MatMap<S>>
class WriteView {
 public:
  /// A view of `m` named `name` in errors.
  WriteView(M m, detail::ViewName name) : map_(m), name_(name) {}
  /// Another view of the same matrix.
  WriteView(const WriteView&) = default;

  /// Number of rows.
  Index rows() const { return map_.rows(); }
  /// Number of columns.
  Index cols() const { return map_.cols(); }
  /// Number of elements.
  Index size() const { return map_.size(); }

  /// Assigns a matrix or array expression of the view's shape.
  template <class E>
  WriteView& operator=(const Eigen::DenseBase<E>& e) {
    fits(e, "assigned to");
    apply(e, [](auto& dst, const auto& src) { dst = src; });
    return *this;
  }
  /// Assigns the contents of another view of the same shape.
  WriteView& operator=(const WriteView& other) { return *this = other.map_; }
  /// Adds a matrix or array expression of the view's shape.
  template <class E>
  WriteView& operator+=(const Eigen::DenseBase<E>& e) {
    fits(e, "added to");
    apply(e, [](auto& dst, const auto& src) { dst += src; });
    return *this;
  }
  /// Subtracts a matrix or array expression of the view's shape.
  template <class E>
  WriteView& operator-=(const Eigen::DenseBase<E>& e) {
    fits(e, "subtracted from");
    apply(e, [](auto& dst, const auto& src) { dst -= src; });
    return *this;
  }
  /// Multiplies every element by s.
  WriteView& operator*=(S s) {
    map_ *= s;
    return *this;
  }
  /// Divides every element by s.
  WriteView& operator/=(S s) {
    map_ /= s;
    return *this;
  }
  /// Sets every element to zero.
  void setZero() { map_.setZero(); }
  /// Sets every element to v.
  void setConstant(S v) { map_.setConstant(v); }
  /// Sets the view to the identity (ones on the diagonal).
  void setIdentity() { map_.setIdentity(); }

  /// The view itself, so that array-style updates read as with Eigen.
  WriteView& array() { return *this; }
  /// The view itself.
  WriteView& matrix() { return *this; }

  /// Element (i, j).
  S& operator()(Index i, Index j) {
    check(i, j, 1, 1);
    return map_(i, j);
  }
  /// Element i in column-major order.
  S& operator()(Index i) {
    if (i < 0 || i >= size()) detail::throw_index_error(name_, i, 0, 1, 1, size(), 1);
    return map_(i % map_.rows(), i / map_.rows());
  }

  /// The rows x cols block at (i, j), as a checked view.
  auto block(Index i, Index j, Index rows, Index cols) {
    check(i, j, rows, cols);
    using Stride = Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>;
    using Strided = Eigen::Map<Matrix<S>, Eigen::Unaligned, Stride>;
    S* first = map_.data() + i * map_.innerStride() + j * map_.outerStride();
    return WriteView<S, Strided>(Strided(first, rows, cols, Stride(map_.outerStride(), map_.innerStride())), name_);
  }
  /// Column j, as a checked view.
  auto col(Index j) { return block(0, j, rows(), 1); }
  /// Row i, as a checked view.
  auto row(Index i) { return block(i, 0, 1, cols()); }

  /// Assignments that skip Eigen's temporary for products (as Eigen's noalias()), checked like the others.
  class NoAlias {
   public:
    explicit NoAlias(WriteView& v) : v_(v) {}
    /// view = e without a temporary.
    template <class E>
    WriteView& operator=(const Eigen::MatrixBase<E>& e) {
      v_.fits(e, "assigned to");
      v_.map_.noalias() = e.derived();
      return v_;
    }
    /// view += e without a temporary.
    template <class E>
    WriteView& operator+=(const Eigen::MatrixBase<E>& e) {
      v_.fits(e, "added to");
      v_.map_.noalias() += e.derived();
      return v_;
    }
    /// view -= e without a temporary.
    template <class E>
    WriteView& operator-=(const Eigen::MatrixBase<E>& e) {
      v_.fits(e, "subtracted from");
      v_.map_.noalias() -= e.derived();
      return v_;
    }

   private:
    WriteView& v_;
  };
  /// See NoAlias.
  NoAlias noalias() { return NoAlias(*this); }

  /// The current contents, for reading.
  const M& value() const { return map_; }
  /// The unchecked Eigen map, for what the view does not offer; sizes and indices are then the caller's to check.
  M raw() const { return map_; }

 private:
  template <class E>
  void fits(const Eigen::DenseBase<E>& e, const char* what) const {
    if (e.rows() != map_.rows() || e.cols() != map_.cols())
      detail::throw_shape_error(name_, what, e.rows(), e.cols(), map_.rows(), map_.cols());
  }
  /// Calls op(destination, source) with the map as an array for array expressions, as a matrix otherwise.
  template <class E, class Op>
  void apply(const Eigen::DenseBase<E>& e, Op op) {
    if constexpr (std::is_base_of_v<Eigen::ArrayBase<E>, E>) {
      auto dst = map_.array();
      op(dst, e.derived());
    } else {
      op(map_, e.derived());
    }
  }
  void check(Index i, Index j, Index rows, Index cols) const {
    if (i < 0 || j < 0 || rows < 0 || cols < 0 || i + rows > map_.rows() || j + cols > map_.cols())
      detail::throw_index_error(name_, i, j, rows, cols, map_.rows(), map_.cols());
  }
  M map_;
  detail::ViewName name_;
};

}  // namespace koop
