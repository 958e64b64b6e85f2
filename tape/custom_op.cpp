// The errors of custom ops and their checked views, kept out of the headers.

#include "koop/tape/custom_op.hpp"

#include <fmt/format.h>

namespace koop::detail {

namespace {

std::string describe(const ViewName& name) {
  return name.input < 0 ? std::string(name.matrix) : fmt::format("{} {}", name.matrix, name.input);
}

}  // namespace

void throw_shape_error(const ViewName& name, const char* what, Index rows, Index cols, Index view_rows,
                       Index view_cols) {
  throw Error(fmt::format("{}: a {}x{} result {} the {}x{} {}", name.op, rows, cols, what, view_rows, view_cols,
                          describe(name)));
}

void throw_index_error(const ViewName& name, Index row, Index col, Index rows, Index cols, Index view_rows,
                       Index view_cols) {
  if (rows == 1 && cols == 1)
    throw Error(fmt::format("{}: element ({}, {}) is outside the {}x{} {}", name.op, row, col, view_rows, view_cols,
                            describe(name)));
  throw Error(fmt::format("{}: the {}x{} block at ({}, {}) is outside the {}x{} {}", name.op, rows, cols, row, col,
                          view_rows, view_cols, describe(name)));
}

void throw_input_error(const char* op, std::uint32_t i, std::uint32_t n) {
  throw Error(fmt::format("{}: input {} requested, the op has {} input{}", op, i, n, n == 1 ? "" : "s"));
}

void throw_custom_shape_error(const char* op, Index rows, Index cols) {
  throw Error(fmt::format("custom_op '{}': negative output shape {}x{}", op, rows, cols));
}

}  // namespace koop::detail
