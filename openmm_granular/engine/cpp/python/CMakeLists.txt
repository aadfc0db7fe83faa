# The plugin's Python wrapper (granularplugin.i), as OpenMM's own plugins have one: a SWIG
# module that %imports OpenMM's SWIG headers (the wheel's include/swig), so that its
# HertzForce is an openmm.Force and its integrator an openmm.Integrator.  Built into the
# folder of libGranularHertz (the module's .py and its _granularplugin extension), where
# openmm_granular.engine.law.plugin_api loads it.  Skipped, with a message, without SWIG, without
# Python's headers, or where SWIG's runtime is not of the generation of the SWIG that wrote
# openmm's _openmm (GRANULAR_OPENMM_SWIG, from openmm.py; 4.4 began runtime version 5, and
# the two modules must share one type table); the package then makes its objects through
# the public openmm.XmlSerializer.
option(GRANULAR_PYTHON "build the SWIG Python wrapper" ON)
set(GRANULAR_OPENMM_SWIG "" CACHE STRING "the SWIG version of openmm's own wrapper")
if(NOT GRANULAR_PYTHON)
    return()
endif()
find_package(SWIG 4.0 COMPONENTS python)
find_package(Python3 COMPONENTS Interpreter Development.Module)
if(NOT SWIG_FOUND)
    message(STATUS "granular: no SWIG (pip install swig): no Python wrapper")
    return()
endif()
set(GRANULAR_RUNTIME_5 OFF)  # SWIG >= 4.4: runtime version 5
set(GRANULAR_OPENMM_RUNTIME_5 OFF)
if(SWIG_VERSION VERSION_GREATER_EQUAL 4.4)
    set(GRANULAR_RUNTIME_5 ON)
endif()
if(GRANULAR_OPENMM_SWIG VERSION_GREATER_EQUAL 4.4)
    set(GRANULAR_OPENMM_RUNTIME_5 ON)
endif()
if(GRANULAR_OPENMM_SWIG AND NOT GRANULAR_RUNTIME_5 STREQUAL GRANULAR_OPENMM_RUNTIME_5)
    message(STATUS "granular: SWIG ${SWIG_VERSION}'s runtime is not that of openmm's wrapper "
                   "(SWIG ${GRANULAR_OPENMM_SWIG}): no Python wrapper")
    return()
endif()
if(NOT Python3_Development.Module_FOUND)
    message(STATUS "granular: no Python headers (Development.Module): no Python wrapper")
    return()
endif()
if(NOT EXISTS "${OPENMM_DIR}/include/swig/OpenMMSwigHeaders.i")
    message(STATUS "granular: no ${OPENMM_DIR}/include/swig/OpenMMSwigHeaders.i: no Python wrapper")
    return()
endif()
include(UseSWIG)

get_target_property(GRANULAR_OUTPUT GranularHertz LIBRARY_OUTPUT_DIRECTORY)
if(NOT GRANULAR_OUTPUT)
    get_target_property(GRANULAR_OUTPUT GranularHertz BINARY_DIR)
endif()

# SWIG reads OpenMM's .i files only; the plugin's headers (openmmapi/include) are
# #included by the C++ it writes, and reach the compiler through GranularHertz's PUBLIC
# include directories
set_property(SOURCE granularplugin.i PROPERTY CPLUSPLUS ON)
set_property(SOURCE granularplugin.i PROPERTY INCLUDE_DIRECTORIES "${OPENMM_DIR}/include")
# OpenMM's headers apply typemaps of its own module (OUTPUT) and name a few nested classes
# SWIG skips: warnings about the imported declarations, not about this module's
set_property(SOURCE granularplugin.i PROPERTY COMPILE_OPTIONS -w325,314,453)
swig_add_library(granularplugin TYPE MODULE LANGUAGE python SOURCES granularplugin.i
                 OUTPUT_DIR "${GRANULAR_OUTPUT}" OUTFILE_DIR "${CMAKE_CURRENT_BINARY_DIR}")
target_include_directories(granularplugin PRIVATE "${OPENMM_DIR}/include")
target_link_libraries(granularplugin PRIVATE GranularHertz "${OPENMM_LIBRARY}" Python3::Module)
target_compile_options(granularplugin PRIVATE -O2 -Wno-unused-function -Wno-deprecated-declarations)
# RPATH $ORIGIN only: libGranularHertz lies beside it, and `import openmm` (which the
# module's .py does first) has loaded libOpenMM, so its soname resolves
set_target_properties(granularplugin PROPERTIES
    LIBRARY_OUTPUT_DIRECTORY "${GRANULAR_OUTPUT}"
    BUILD_WITH_INSTALL_RPATH ON INSTALL_RPATH "\$ORIGIN")
message(STATUS "granular: Python wrapper with SWIG ${SWIG_VERSION} for ${Python3_EXECUTABLE}")
