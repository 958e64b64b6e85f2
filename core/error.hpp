#pragma once
// koop's one exception type: every user-facing failure (bad shapes, stale handles, bad files) throws it.

#include <stdexcept>
#include <string>

namespace koop {

/// An error caused by how koop was called; the message names the operation and the offending values.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace koop
