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
add_library(GranularHertz SHARED HertzForce.cpp VerletIntegrator.cpp ContactPass.cpp ReportRows.cpp)
# the contact sums round every product on its own, as the Python path does; their square
# roots go to SIMD lanes only without errno (ContactPass.cpp); the reports' per-grain
# arithmetic rounds alike wherever it is called from (ReportRows.cpp)
set_source_files_properties(ContactPass.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off;-fno-math-errno")
set_source_files_properties(ReportRows.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
target_include_directories(GranularHertz PRIVATE "${OPENMM_DIR}/include")
target_link_libraries(GranularHertz PRIVATE "${OPENMM_LIBRARY}")
# -fopenmp-simd: the `omp simd` reductions of the currents (no OpenMP runtime).
target_compile_options(GranularHertz PRIVATE -O3 -fopenmp-simd -Wall -Wno-unused-function)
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

# Device kernels (HertzKernels.h): one library per GPU platform of this OpenMM whose
# platform library and headers are here; each is optional and skipped with a message.
set(GRANULAR_DEVICE_RPATH "\$ORIGIN;${OPENMM_DIR}/lib;${OPENMM_DIR}/lib/plugins")
function(granular_device_library platform define openmm_lib)
    find_library(OPENMM_${platform}_LIBRARY NAMES ${openmm_lib} PATHS "${OPENMM_DIR}/lib/plugins"
                 NO_DEFAULT_PATH)
    if(NOT OPENMM_${platform}_LIBRARY)
        message(STATUS "granular: no ${openmm_lib} in ${OPENMM_DIR}/lib/plugins: no ${platform} kernel")
        return()
    endif()
    add_library(GranularHertz${platform} SHARED CommonHertzKernel.cpp HertzDeviceFactory.cpp)
    target_compile_definitions(GranularHertz${platform} PRIVATE ${define})
    target_include_directories(GranularHertz${platform} PRIVATE "${OPENMM_DIR}/include" ${ARGN})
    target_link_libraries(GranularHertz${platform} PRIVATE GranularHertz "${OPENMM_${platform}_LIBRARY}"
                          "${OPENMM_LIBRARY}")
    target_compile_options(GranularHertz${platform} PRIVATE -O2 -Wall -Wno-unused-function
                           -Wno-ignored-attributes -Wno-deprecated-declarations -Wno-sign-compare)
    set_target_properties(GranularHertz${platform} PROPERTIES BUILD_RPATH "${GRANULAR_DEVICE_RPATH}"
                          INSTALL_RPATH "${GRANULAR_DEVICE_RPATH}")
    message(STATUS "granular: ${platform} kernel with ${OPENMM_${platform}_LIBRARY}")
endfunction()

option(GRANULAR_DEVICE "build the GPU platforms' device kernels" ON)
if(GRANULAR_DEVICE)
    find_path(OPENCL_INCLUDE_DIR CL/opencl.h)
    if(OPENCL_INCLUDE_DIR)
        granular_device_library(OpenCL GRANULAR_DEVICE_OPENCL OpenMMOpenCL "${OPENCL_INCLUDE_DIR}")
    else()
        message(STATUS "granular: no CL/opencl.h (apt install opencl-c-headers): no OpenCL kernel")
    endif()
    find_path(CUDA_INCLUDE_DIR cuda.h PATHS "$ENV{CUDA_HOME}/include" /usr/local/cuda/include)
    if(CUDA_INCLUDE_DIR)
        granular_device_library(CUDA GRANULAR_DEVICE_CUDA OpenMMCUDA "${CUDA_INCLUDE_DIR}")
    else()
        message(STATUS "granular: no cuda.h (a CUDA toolkit): no CUDA kernel")
    endif()
    find_path(HIP_INCLUDE_DIR hip/hip_runtime.h PATHS "$ENV{ROCM_PATH}/include" /opt/rocm/include)
    if(HIP_INCLUDE_DIR)
        granular_device_library(HIP GRANULAR_DEVICE_HIP OpenMMHIP "${HIP_INCLUDE_DIR}")
    else()
        message(STATUS "granular: no hip/hip_runtime.h (ROCm): no HIP kernel")
    endif()
endif()

add_subdirectory(python)  # the Python wrapper: optional (GRANULAR_PYTHON), needs SWIG
