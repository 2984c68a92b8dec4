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
# libm, probed with a whole C99 program (clean under a -Werror in the flags, as check_library_exists is not)
include(CheckCSourceCompiles)
include(CMakePushCheckState)
cmake_push_check_state()
set(CMAKE_REQUIRED_LIBRARIES m)
set(CMAKE_REQUIRED_QUIET ON)
check_c_source_compiles("#include <math.h>
int main(int argc, char** argv) { (void)argv; return (int)cos((double)argc); }" CONTROL_LOOP_LINKS_LIBM)
cmake_pop_check_state()
if(CONTROL_LOOP_LINKS_LIBM)
  target_link_libraries(control_loop PRIVATE m)  # main.c calls cos and sin itself
endif()
