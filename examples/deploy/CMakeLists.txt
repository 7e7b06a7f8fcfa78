# A policy deployed as a robot controller would run it: a program of its own, built against the
# installed plare package (cmake --install BUILD --prefix PREFIX, then
# cmake -S examples/deploy -B build-deploy -DCMAKE_PREFIX_PATH=PREFIX). tests/package builds and
# runs it (package.deploy).
cmake_minimum_required(VERSION 3.25)
project(plare_deploy LANGUAGES CXX)
find_package(plare 0.1 CONFIG REQUIRED COMPONENTS core io mujoco)
add_executable(deploy deploy.cpp)
target_link_libraries(deploy PRIVATE plare::core plare::io plare::mujoco)
