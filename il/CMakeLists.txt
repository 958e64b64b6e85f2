# koop::il — imitation learning: value iteration for the pendulum expert, expert datasets, behaviour cloning; and the
# differentiable MPC (box-constrained iLQR over learned dynamics) that the Koopman policy is timed against.
add_library(koop_il value_iteration.cpp behaviour_cloning.cpp nn_dynamics.cpp box_qp.cpp ilqr.cpp ilqr_tape.cpp)
target_link_libraries(koop_il PUBLIC koop_rl)
koop_library(koop_il il)
