# Settings shared by every koop target: warnings (errors with KOOP_WERROR), the flags that fix the ABI, include
# roots that make the layering of docs/design.md §2 real, and the install rules of the library folders.
include(GNUInstallDirs)

if(KOOP_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# The flags that decide how Eigen lays out its types. They travel with koop::core as usage requirements (and in
# koop.pc), and core/abi_config.hpp records what they give, so a program built otherwise is refused at compile time.
set(KOOP_ABI_FLAGS "")
if(KOOP_NATIVE)
  # Every vector extension the machine has, AVX-512 included: on a core with 512-bit units Eigen's float products
  # run 1.8x faster than with AVX2 (docs/results.md, "AVX-512").
  set(KOOP_ABI_FLAGS -march=native)
endif()

# Eigen takes a product's packing blocks from the stack up to EIGEN_STACK_ALLOCATION_LIMIT bytes and from the heap
# above (128 KB by default, less than a batch of 256 through a 256-unit layer needs). At 1 MB the products of SAC's
# locomotion settings stay on the stack, so its updates allocate nothing there either. The setting travels with
# koop::core and koop.pc like the ABI flags, so that every translation unit of a program instantiates Eigen's
# products alike.
set(KOOP_EIGEN_DEFINITIONS EIGEN_STACK_ALLOCATION_LIMIT=1048576)

# koop_target(<target>): koop's warnings on a target of ours.
function(koop_target target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic)
  if(KOOP_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  # core/x86_intrinsics.hpp before anything else, so that no header reaches the intrinsics outside its pragma.
  target_compile_options(${target} PRIVATE -include ${PROJECT_SOURCE_DIR}/core/x86_intrinsics.hpp)
  if(KOOP_NATIVE)
    # GCC 12 misreads Eigen's 256-bit loads of small fixed-size vectors as out of bounds.
    target_compile_options(${target} PRIVATE -Wno-array-bounds)
  endif()
  if(KOOP_UNITY)
    # One translation unit per target: its sources share one parse of Eigen, fmt, CLI11 and the standard library,
    # and one instantiation of the templates they all use. In a unity file every source is an included file, so
    # GCC's -Wsubobject-linkage (meant for anonymous-namespace types in headers) would flag each source's own.
    set_target_properties(${target} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
    target_compile_options(${target} PRIVATE -Wno-subobject-linkage)
  endif()
  if(KOOP_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    # Under -fsanitize, GCC 12 reports std::regex's own std::function members as maybe-uninitialized (inside
    # libstdc++), which -Werror would turn into a failed build; the Release build keeps the warning.
    target_compile_options(${target} PRIVATE -Wno-maybe-uninitialized)
  endif()
endfunction()

# koop_include_root(<target> <folder> <PUBLIC|PRIVATE>): makes a library folder's "koop/folder/x.hpp" (tools/:
# "tools/x.hpp") includable by the target (and, PUBLIC, by what links it) through a directory that holds that one
# folder, so a target sees only the folders it links. The koop/ prefix is the installed layout's too: a program
# includes <koop/tape/ops.hpp>, never a bare "tape/ops.hpp" that another library's headers could shadow.
function(koop_include_root target folder scope)
  if(folder STREQUAL "tools")
    set(root ${PROJECT_BINARY_DIR}/include-roots/tools)
    set(link ${root}/tools)
  else()
    set(root ${PROJECT_BINARY_DIR}/include-roots/koop-${folder})
    set(link ${root}/koop/${folder})
  endif()
  if(NOT EXISTS ${link})
    get_filename_component(parent ${link} DIRECTORY)
    file(MAKE_DIRECTORY ${parent})
    file(CREATE_LINK ${PROJECT_SOURCE_DIR}/${folder} ${link} SYMBOLIC)
  endif()
  target_include_directories(${target} ${scope} $<BUILD_INTERFACE:${root}>)
endfunction()

# koop_library(<target> <folder> [INTERNAL <header>...]): a library folder of koop: warnings, its include root, and
# its install rules (the library, its headers under include/koop/<folder> but the INTERNAL ones — which include
# third-party headers or serve only the folder's sources, and which no installed header includes — and its place in
# the exported koop:: targets).
function(koop_library target folder)
  cmake_parse_arguments(L "" "" "INTERNAL" ${ARGN})
  koop_target(${target})
  koop_include_root(${target} ${folder} PUBLIC)
  target_include_directories(${target} PUBLIC $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  add_library(koop::${folder} ALIAS ${target})
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${folder})
  install(TARGETS ${target} EXPORT koopTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  set(internal)
  foreach(header IN LISTS L_INTERNAL)
    list(APPEND internal PATTERN ${header} EXCLUDE)
  endforeach()
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/${folder}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/koop/${folder}
          FILES_MATCHING PATTERN "*.hpp" ${internal})
endfunction()
