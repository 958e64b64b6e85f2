# Settings shared by every koop target: warnings as errors for our own code, optional sanitizers.

if(KOOP_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

if(KOOP_NATIVE)
  # AVX2/FMA where the machine has them. AVX-512 is left out: GCC 12 reports false maybe-uninitialized warnings
  # inside its AVX-512 intrinsics as Eigen uses them, and 256-bit vectors already take most of the gain. GCC 12
  # also misreads Eigen's 256-bit loads of small fixed-size vectors as out of bounds (-Warray-bounds).
  add_compile_options(-march=native -mno-avx512f -Wno-array-bounds)
endif()

# koop_target(<target>): warnings as errors and the repository root on the include path.
function(koop_target target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Werror)
  get_target_property(type ${target} TYPE)
  if(type STREQUAL "INTERFACE_LIBRARY")
    target_include_directories(${target} INTERFACE ${PROJECT_SOURCE_DIR})
  else()
    target_include_directories(${target} PUBLIC ${PROJECT_SOURCE_DIR})
  endif()
endfunction()
