# wetgran: LAMMPS plugin with pair style hertz/capillary
#
# Builds wetgranplugin.so against the headers and library of the LAMMPS
# PyPI wheel in the active Python environment.  The wheel's own
# LAMMPSConfig.cmake computes a wrong prefix, so we ask Python instead.
#
#   cmake -S . -B build -DPython3_EXECUTABLE=.venv/bin/python
#   cmake --build build
cmake_minimum_required(VERSION 3.16)
project(wetgran VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python3 REQUIRED COMPONENTS Interpreter)

# where the wheel keeps liblammps.so, its headers, and the MPICH headers
execute_process(
  COMMAND ${Python3_EXECUTABLE} -c
  "import importlib.util, os, sys; s = importlib.util.find_spec('lammps'); d = os.path.dirname(s.origin); print(d); print(sys.prefix)"
  OUTPUT_VARIABLE _wg_out RESULT_VARIABLE _wg_rc OUTPUT_STRIP_TRAILING_WHITESPACE)
if(NOT _wg_rc EQUAL 0)
  message(FATAL_ERROR "The 'lammps' Python package is not importable by ${Python3_EXECUTABLE}: "
                      "install it with 'pip install \"lammps[mpi]\"' or run 'make build'")
endif()
string(REPLACE "\n" ";" _wg_out "${_wg_out}")
list(GET _wg_out 0 LAMMPS_PYDIR)
list(GET _wg_out 1 PYTHON_PREFIX)

# LAMMPS version string as LAMMPS prints it ("22 Jul 2025"), from the wheel version
execute_process(
  COMMAND ${Python3_EXECUTABLE} -c
  "import importlib.metadata as m, datetime; v = m.version('lammps').split('.'); print(datetime.date(int(v[0]), int(v[1]), int(v[2])).strftime('%-d %b %Y'))"
  OUTPUT_VARIABLE LAMMPS_VERSION_STRING OUTPUT_STRIP_TRAILING_WHITESPACE)

set(LAMMPS_INCLUDE_DIR "${LAMMPS_PYDIR}/include/lammps")
find_library(LAMMPS_LIBRARY NAMES lammps PATHS "${LAMMPS_PYDIR}" NO_DEFAULT_PATH REQUIRED)
find_path(MPI_INCLUDE_DIR mpi.h PATHS "${PYTHON_PREFIX}/include" NO_DEFAULT_PATH)
if(NOT EXISTS "${LAMMPS_INCLUDE_DIR}/pair.h")
  message(FATAL_ERROR "No LAMMPS headers in ${LAMMPS_INCLUDE_DIR}")
endif()
if(NOT MPI_INCLUDE_DIR)
  message(FATAL_ERROR "No mpi.h in ${PYTHON_PREFIX}/include: install the 'mpich' wheel "
                      "('pip install \"lammps[mpi]\"')")
endif()
message(STATUS "LAMMPS ${LAMMPS_VERSION_STRING}: ${LAMMPS_LIBRARY}")
message(STATUS "MPI headers: ${MPI_INCLUDE_DIR}")

add_library(wetgranplugin MODULE
  lammps_plugin/hertz_capillary_plugin.cpp
  lammps_plugin/pair_hertz_capillary.cpp
  lammps_plugin/fix_bridge_store.cpp
  lammps_plugin/fix_flip_remap.cpp)
target_include_directories(wetgranplugin PRIVATE lammps_plugin "${LAMMPS_INCLUDE_DIR}" "${MPI_INCLUDE_DIR}")
target_compile_definitions(wetgranplugin PRIVATE
  LAMMPS_SMALLBIG LMP_PLUGIN
  WETGRAN_VERSION="${PROJECT_VERSION}"
  WETGRAN_LAMMPS_VERSION="${LAMMPS_VERSION_STRING}")
target_compile_options(wetgranplugin PRIVATE -Wall -Wextra -Wno-unused-parameter)
# LAMMPS and MPI symbols resolve against the liblammps.so the host has loaded
target_link_libraries(wetgranplugin PRIVATE "${LAMMPS_LIBRARY}")
set_target_properties(wetgranplugin PROPERTIES PREFIX "" SUFFIX ".so" OUTPUT_NAME wetgranplugin)
if(APPLE)
  target_link_options(wetgranplugin PRIVATE -undefined dynamic_lookup)
endif()

# install next to the Python package so wetgran.plugin_path() and the
# lammps.plugins entry point find it
set(WETGRAN_PLUGIN_DEST "${CMAKE_CURRENT_SOURCE_DIR}/workflow/wetgran/_plugin" CACHE PATH
    "directory that receives wetgranplugin.so")
add_custom_command(TARGET wetgranplugin POST_BUILD
  COMMAND ${CMAKE_COMMAND} -E make_directory "${WETGRAN_PLUGIN_DEST}"
  COMMAND ${CMAKE_COMMAND} -E copy "$<TARGET_FILE:wetgranplugin>" "${WETGRAN_PLUGIN_DEST}/"
  COMMENT "Copying wetgranplugin.so to ${WETGRAN_PLUGIN_DEST}")
