# koop::il — imitation learning: value iteration for the pendulum expert, expert datasets, behaviour cloning.
add_library(koop_il value_iteration.cpp behaviour_cloning.cpp)
target_link_libraries(koop_il PUBLIC koop_rl)
koop_library(koop_il il)
