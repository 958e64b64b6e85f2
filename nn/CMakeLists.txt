add_library(koop_nn init.cpp activation.cpp linear.cpp params.cpp archive.cpp atomic_write.cpp optim.cpp
            gradcheck_nn.cpp)
add_library(koop::nn ALIAS koop_nn)
target_link_libraries(koop_nn PUBLIC koop::tape)
koop_target(koop_nn)
