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
add_library(koop::tape ALIAS koop_tape)
target_link_libraries(koop_tape PUBLIC Eigen3::Eigen fmt::fmt)
koop_target(koop_tape)
