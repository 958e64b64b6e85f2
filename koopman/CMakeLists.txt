add_library(koop_koopman riccati.cpp riccati_blocks.cpp block_diagonal.cpp fit_mse.cpp koopman_lqr.cpp residual.cpp
  gradcheck_koopman.cpp)
target_link_libraries(koop_koopman PUBLIC koop_nn)
koop_library(koop_koopman koopman INTERNAL riccati_fixed.hpp riccati_record.hpp)
