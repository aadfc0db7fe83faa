# The native Hertz force of openmm-granular, built against an installed OpenMM (the
# wheel's OpenMM.libs holds include/ and lib/).  openmm_granular.plugin.build() runs this.
cmake_minimum_required(VERSION 3.16)
project(GranularHertz CXX)

set(OPENMM_DIR "" CACHE PATH "OpenMM install prefix (holds include/ and lib/)")
if(NOT OPENMM_DIR)
    message(FATAL_ERROR "set -DOPENMM_DIR to the OpenMM prefix (the wheel's OpenMM.libs)")
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
    set(CMAKE_BUILD_TYPE Release)
endif()

find_library(OPENMM_LIBRARY NAMES OpenMM PATHS "${OPENMM_DIR}/lib" NO_DEFAULT_PATH REQUIRED)
add_library(GranularHertz SHARED HertzForce.cpp VerletIntegrator.cpp)
target_include_directories(GranularHertz PRIVATE "${OPENMM_DIR}/include")
target_link_libraries(GranularHertz PRIVATE "${OPENMM_LIBRARY}")
target_compile_options(GranularHertz PRIVATE -O3 -Wall -Wno-unused-function)
# Tuned for this machine's CPU (the Python side keys its cache by the CPU's flags).
option(GRANULAR_NATIVE "compile for the host CPU (-march=native)" ON)
if(GRANULAR_NATIVE)
    include(CheckCXXCompilerFlag)
    check_cxx_compiler_flag(-march=native HAVE_MARCH_NATIVE)
    if(HAVE_MARCH_NATIVE)
        target_compile_options(GranularHertz PRIVATE -march=native)
    endif()
endif()
# Threads of the pair loop (HertzForce threads > 1).
find_package(Threads REQUIRED)
target_link_libraries(GranularHertz PRIVATE Threads::Threads)
set_target_properties(GranularHertz PROPERTIES BUILD_RPATH "${OPENMM_DIR}/lib"
                      INSTALL_RPATH "${OPENMM_DIR}/lib")
