add_library(koop_koopman riccati.cpp koopman_lqr.cpp residual.cpp gradcheck_koopman.cpp)
add_library(koop::koopman ALIAS koop_koopman)
target_link_libraries(koop_koopman PUBLIC koop::nn)
koop_target(koop_koopman)
