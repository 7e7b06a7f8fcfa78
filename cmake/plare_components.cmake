# One INTERFACE target per component. Each component switch is ON (fail if its dependency is
# missing), OFF, or AUTO (build it when its dependency is found). Each component target defines
# PLARE_HAS_<X>=1, which its headers check with a one-line #error.

find_package(Eigen3 3.4 CONFIG REQUIRED)

add_library(plare_core INTERFACE)
add_library(plare::core ALIAS plare_core)
set_target_properties(plare_core PROPERTIES EXPORT_NAME core)
target_compile_features(plare_core INTERFACE cxx_std_20)
target_include_directories(plare_core INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(plare_core INTERFACE Eigen3::Eigen)
find_package(Threads REQUIRED)
target_link_libraries(plare_core INTERFACE Threads::Threads)

set(PLARE_COMPONENTS core)

# The layout rule (README, Design): every folder of include/plare belongs to one component, a
# component's headers live in its folders only, and its public names are in `plare` (core) or
# `plare::<component>` (every other). PLARE_FOLDERS_<component>: its folders; the top-level
# headers are core's (config, concepts, fwd, plare) or a component's umbrella (<component>.hpp).
# PLARE_PARTNERS_<component>: the other components its headers may also need (http's VLM
# teachers send PNGs; its Batch API keeps a label store). Checked by tests/package
# (layout.folders: the folders and namespaces; package.headers: every header compiles against
# its component's target and its partners' alone, in a consumer of the installed package).
set(PLARE_FOLDERS_core concepts core embed env eval filter label loss nn optim select teacher train vision)
set(PLARE_FOLDERS_io io)
set(PLARE_FOLDERS_xtensor xtensor)
set(PLARE_FOLDERS_image image)
set(PLARE_FOLDERS_mujoco mujoco)
set(PLARE_FOLDERS_http http)
set(PLARE_FOLDERS_npz npz)
set(PLARE_FOLDERS_hdf5 hdf5)
set(PLARE_TOP_HEADERS_core config concepts fwd plare)
set(PLARE_PARTNERS_xtensor io)
set(PLARE_PARTNERS_npz io)
set(PLARE_PARTNERS_hdf5 io)
set(PLARE_PARTNERS_http image io)
set(PLARE_ALL_COMPONENTS core io xtensor image mujoco http npz hdf5)
# PLARE_LIBRARY_HEADERS_<component>: how the includes of its libraries start (core: Eigen and the
# standard and POSIX headers only)
set(PLARE_LIBRARY_HEADERS_io nlohmann/)
set(PLARE_LIBRARY_HEADERS_xtensor xtensor/ xtl/)
set(PLARE_LIBRARY_HEADERS_image stb)
set(PLARE_LIBRARY_HEADERS_mujoco mujoco/ GL/ EGL/)
set(PLARE_LIBRARY_HEADERS_http curl/ nlohmann/)
set(PLARE_LIBRARY_HEADERS_npz zip.h)
set(PLARE_LIBRARY_HEADERS_hdf5 hdf5)

# plare_component(<name> <MACRO> <dependency probe block evaluated by the caller>)
macro(plare_component_option name default)
  string(TOUPPER ${name} _up)
  set(PLARE_WITH_${_up} ${default} CACHE STRING "Component plare::${name}: ON, OFF or AUTO")
  set_property(CACHE PLARE_WITH_${_up} PROPERTY STRINGS ON OFF AUTO)
endmacro()

function(plare_define_component name)
  cmake_parse_arguments(PC "" "" "LINKS" ${ARGN})
  string(TOUPPER ${name} _up)
  add_library(plare_${name} INTERFACE)
  add_library(plare::${name} ALIAS plare_${name})
  set_target_properties(plare_${name} PROPERTIES EXPORT_NAME ${name})
  target_link_libraries(plare_${name} INTERFACE plare::core ${PC_LINKS})
  target_compile_definitions(plare_${name} INTERFACE PLARE_HAS_${_up}=1)
  set(PLARE_COMPONENTS ${PLARE_COMPONENTS} ${name} PARENT_SCOPE)
endfunction()

macro(plare_find name)
  string(TOUPPER ${name} _up)
  if(PLARE_WITH_${_up} STREQUAL "ON")
    find_package(${ARGN} REQUIRED)
  elseif(PLARE_WITH_${_up} STREQUAL "AUTO")
    find_package(${ARGN} QUIET)
  endif()
endmacro()

# io: npy arrays (own reader/writer with field-level errors) + JSON manifests, label stores,
# checkpoints
plare_component_option(io AUTO)
if(NOT PLARE_WITH_IO STREQUAL "OFF")
  plare_find(io nlohmann_json 3.11 CONFIG)
  if(TARGET nlohmann_json::nlohmann_json)
    plare_define_component(io LINKS nlohmann_json::nlohmann_json)
  endif()
endif()

# xtensor: plare::io's npy arrays as xt::xarray (the one part of plare that needs xtensor)
plare_component_option(xtensor AUTO)
if(NOT PLARE_WITH_XTENSOR STREQUAL "OFF")
  plare_find(xtensor xtensor CONFIG)
  if(TARGET xtensor AND TARGET plare::io)
    plare_define_component(xtensor LINKS plare::io xtensor)
  elseif(PLARE_WITH_XTENSOR STREQUAL "ON")
    message(FATAL_ERROR "plare::xtensor needs libxtensor-dev and plare::io")
  endif()
endif()

# image: PNG encode/decode through Debian's libstb (implementations already compiled in)
plare_component_option(image AUTO)
if(NOT PLARE_WITH_IMAGE STREQUAL "OFF")
  find_package(PkgConfig QUIET)
  if(PkgConfig_FOUND)
    if(PLARE_WITH_IMAGE STREQUAL "ON")
      pkg_check_modules(STB REQUIRED IMPORTED_TARGET GLOBAL stb)
    else()
      pkg_check_modules(STB QUIET IMPORTED_TARGET GLOBAL stb)
    endif()
  elseif(PLARE_WITH_IMAGE STREQUAL "ON")
    message(FATAL_ERROR "plare::image needs pkg-config to find stb (apt-get install pkg-config libstb-dev)")
  endif()
  if(TARGET PkgConfig::STB)
    plare_define_component(image LINKS PkgConfig::STB)
  endif()
endif()

# mujoco: MuJoCo 2.2.2 physics + offscreen rendering (OSMesa without a GPU, EGL with one)
plare_component_option(mujoco AUTO)
if(NOT PLARE_WITH_MUJOCO STREQUAL "OFF")
  plare_find(mujoco mujoco 2.2.2 CONFIG)
  # offscreen GL: osmesa (software, needs no display or GPU) or egl (headless, a GPU where
  # there is one; Mesa's software device otherwise). MuJoCo loads GL functions at run time.
  set(PLARE_MUJOCO_GL "osmesa" CACHE STRING "plare::mujoco offscreen GL: osmesa or egl")
  set_property(CACHE PLARE_MUJOCO_GL PROPERTY STRINGS osmesa egl)
  if(PLARE_MUJOCO_GL STREQUAL "egl")
    find_library(PLARE_EGL_LIBRARY EGL)
    set(_plare_gl_library ${PLARE_EGL_LIBRARY})
  else()
    find_library(PLARE_OSMESA_LIBRARY OSMesa)
    set(_plare_gl_library ${PLARE_OSMESA_LIBRARY})
  endif()
  if(TARGET mujoco::mujoco AND _plare_gl_library)
    plare_define_component(mujoco LINKS mujoco::mujoco ${_plare_gl_library})
    if(PLARE_MUJOCO_GL STREQUAL "egl")
      target_compile_definitions(plare_mujoco INTERFACE PLARE_MUJOCO_EGL=1)
    endif()
  elseif(PLARE_WITH_MUJOCO STREQUAL "ON")
    message(FATAL_ERROR "plare::mujoco needs libmujoco-dev and libosmesa6-dev (or libegl-dev with -DPLARE_MUJOCO_GL=egl)")
  endif()
endif()

# http: VLM teachers over libcurl, JSON through nlohmann-json
plare_component_option(http AUTO)
if(NOT PLARE_WITH_HTTP STREQUAL "OFF")
  plare_find(http CURL)
  plare_find(http nlohmann_json 3.11 CONFIG)
  if(TARGET CURL::libcurl AND TARGET nlohmann_json::nlohmann_json)
    plare_define_component(http LINKS CURL::libcurl nlohmann_json::nlohmann_json)
  endif()
endif()

# plare_pkg_component(<name> <pkg-config module> <prefix> <Debian package>): a component over
# plare::io and one library found through pkg-config (PkgConfig::<prefix>), AUTO like the others:
# ON makes a missing library a configure error, AUTO leaves the component out.
function(plare_pkg_component name module prefix package)
  string(TOUPPER ${name} up)
  plare_component_option(${name} AUTO)
  if(PLARE_WITH_${up} STREQUAL "OFF")
    return()
  endif()
  find_package(PkgConfig QUIET)
  if(PkgConfig_FOUND)
    if(PLARE_WITH_${up} STREQUAL "ON")
      pkg_check_modules(${prefix} REQUIRED IMPORTED_TARGET GLOBAL ${module})
    else()
      pkg_check_modules(${prefix} QUIET IMPORTED_TARGET GLOBAL ${module})
    endif()
  endif()
  if(TARGET PkgConfig::${prefix} AND TARGET plare::io)
    plare_define_component(${name} LINKS plare::io PkgConfig::${prefix})
    set(PLARE_COMPONENTS ${PLARE_COMPONENTS} PARENT_SCOPE)
  elseif(PLARE_WITH_${up} STREQUAL "ON")
    message(FATAL_ERROR "plare::${name} needs pkg-config, ${package} and plare::io")
  endif()
endfunction()

# npz: CPL's and PLARE's segment files (np.savez_compressed zips of .npy members) through libzip.
# pkg-config, not libzip's CMake config: Debian 12's references /usr/bin/zipcmp, which only the
# libzip-tools package installs, and fails the configure without it.
plare_pkg_component(npz libzip LIBZIP libzip-dev)

# hdf5: Minari (0.4/0.5) and D4RL HDF5 datasets through the HDF5 C library. pkg-config, not
# FindHDF5: that module try-compiles C, a language this C++ project does not enable (Debian's
# libhdf5-dev ships hdf5.pc for the serial library).
plare_pkg_component(hdf5 hdf5 HDF5C libhdf5-dev)

message(STATUS "plare components: ${PLARE_COMPONENTS}")
