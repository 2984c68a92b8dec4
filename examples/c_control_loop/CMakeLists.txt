# A fixed-rate control loop in C on the generated diffdrive library, found as a CMake package.
#   cmake -S generated/diffdrive -B build/diffdrive && cmake --build build/diffdrive
#   cmake --install build/diffdrive --prefix $HOME/.local
#   cmake -S examples/c_control_loop -B build/loop -DCMAKE_PREFIX_PATH=$HOME/.local
#   cmake --build build/loop && build/loop/control_loop [t_end]
cmake_minimum_required(VERSION 3.13)
project(c_control_loop LANGUAGES C)

find_package(diffdrive CONFIG REQUIRED)

add_executable(control_loop main.c)
set_target_properties(control_loop PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_link_libraries(control_loop PRIVATE diffdrive::diffdrive)
# libm where there is one (found, not probed by compiling: a -Werror in the flags cannot hide it)
find_library(CONTROL_LOOP_LIBM m)
if(CONTROL_LOOP_LIBM)
  target_link_libraries(control_loop PRIVATE ${CONTROL_LOOP_LIBM})  # main.c calls cos and sin itself
endif()
