add_library(koop_tape
  arena.cpp
  tape.cpp
  custom_op.cpp
  ops_elementwise.cpp
  ops_linalg.cpp
  ops_reduce.cpp
  ops_loss.cpp
  ops_solve.cpp
  gradcheck.cpp
  gradcheck_ops.cpp
)
target_link_libraries(koop_tape PUBLIC koop_core fmt::fmt)
koop_library(koop_tape tape INTERNAL ops_detail.hpp)
