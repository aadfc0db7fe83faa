# The plugin's Python wrapper (granularplugin.i), as OpenMM's own plugins have one: a SWIG
# module that %imports OpenMM's SWIG headers (the wheel's include/swig), so that its
# HertzForce is an openmm.Force and its integrator an openmm.Integrator.  Built into the
# folder of libGranularHertz (the module's .py and its _granularplugin extension), where
# openmm_granular.engine.plugin loads it; skipped, with a message, without SWIG >= 4.2 (its
# runtime must be the one of openmm's _openmm, version 5) or Python's headers, and then the
# package makes its objects through the public XmlSerializer.deserialize.
option(GRANULAR_PYTHON "build the SWIG Python wrapper" ON)
if(NOT GRANULAR_PYTHON)
    return()
endif()
find_package(SWIG 4.2 COMPONENTS python)
find_package(Python3 COMPONENTS Interpreter Development.Module)
if(NOT SWIG_FOUND)
    message(STATUS "granular: no SWIG >= 4.2 (pip install swig): no Python wrapper")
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

set_property(SOURCE granularplugin.i PROPERTY CPLUSPLUS ON)
set_property(SOURCE granularplugin.i PROPERTY INCLUDE_DIRECTORIES "${OPENMM_DIR}/include"
             "${CMAKE_CURRENT_SOURCE_DIR}/..")
# OpenMM's headers apply typemaps of its own module (OUTPUT) and name a few nested classes
# SWIG skips: warnings about the imported declarations, not about this module's
set_property(SOURCE granularplugin.i PROPERTY COMPILE_OPTIONS -w325,314,453)
swig_add_library(granularplugin TYPE MODULE LANGUAGE python SOURCES granularplugin.i
                 OUTPUT_DIR "${GRANULAR_OUTPUT}" OUTFILE_DIR "${CMAKE_CURRENT_BINARY_DIR}")
target_include_directories(granularplugin PRIVATE "${OPENMM_DIR}/include" "${CMAKE_CURRENT_SOURCE_DIR}/..")
target_link_libraries(granularplugin PRIVATE GranularHertz "${OPENMM_LIBRARY}" Python3::Module)
target_compile_options(granularplugin PRIVATE -O2 -Wno-unused-function -Wno-deprecated-declarations)
set_target_properties(granularplugin PROPERTIES
    LIBRARY_OUTPUT_DIRECTORY "${GRANULAR_OUTPUT}"
    BUILD_RPATH "\$ORIGIN;${OPENMM_DIR}/lib" INSTALL_RPATH "\$ORIGIN;${OPENMM_DIR}/lib")
message(STATUS "granular: Python wrapper with SWIG ${SWIG_VERSION} for ${Python3_EXECUTABLE}")
