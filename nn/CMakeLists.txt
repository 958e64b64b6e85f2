add_library(koop_nn init.cpp activation.cpp linear.cpp params.cpp archive.cpp optim.cpp
            gradcheck_nn.cpp)
target_link_libraries(koop_nn PUBLIC koop_tape)
koop_library(koop_nn nn)
