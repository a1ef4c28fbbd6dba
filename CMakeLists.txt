# wetgran: LAMMPS plugin with pair style hertz/capillary and fix nve/gear
#
# Built by the Python build backend (scikit-build-core): `pip install .`,
# `pip install -e .`, `python -m build` and `make` all come through here.  The
# plugin is compiled against the headers and library of the `lammps` wheel
# that pyproject.toml pins exactly (the plugin ABI follows the LAMMPS
# version) and installed as wetgran/_plugin/wetgranplugin.so inside the
# Python package.  The wheel's own LAMMPSConfig.cmake computes a wrong
# prefix, so cmake/lammps_wheel.py asks the package metadata instead.
#
# Without pip, against the lammps wheel of an environment:
#   cmake -S . -B build/plain -DPython3_EXECUTABLE=.venv/bin/python
#   cmake --build build/plain && cmake --install build/plain --prefix workflow
cmake_minimum_required(VERSION 3.16)
# C++ is enabled after the checks of the lammps wheel, so that they fail fast
project(wetgran VERSION 0.1.0 LANGUAGES NONE)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

# One line, no CMake re-wrapping (an indented message is printed as it is).
function(wetgran_fail text)
  message(FATAL_ERROR " wetgran: ${text}")
endfunction()

find_package(Python3 REQUIRED COMPONENTS Interpreter)

# the exact lammps pin of pyproject.toml ([build-system] and [project] alike)
file(READ "${CMAKE_CURRENT_SOURCE_DIR}/pyproject.toml" _wg_pyproject)
string(REGEX MATCHALL "\"lammps\\[mpi\\][^\"]*\"" _wg_pins "${_wg_pyproject}")
string(REPLACE "\"" "" _wg_pins "${_wg_pins}")
list(REMOVE_DUPLICATES _wg_pins)
list(LENGTH _wg_pins _wg_npins)
if(NOT _wg_npins EQUAL 1 OR NOT _wg_pins MATCHES "==")
  wetgran_fail("pyproject.toml must pin lammps exactly, the same in [build-system] requires and [project] dependencies (\"lammps[mpi]==X\"); found: ${_wg_pins}")
endif()
string(REGEX REPLACE ".*==[ ]*([^ ]+)[ ]*$" "\\1" WETGRAN_LAMMPS_PIN "${_wg_pins}")

# the lammps wheel of the build's Python: version, its package dir, mpi.h of mpich
# (plain variables, not cache entries: a new build environment is looked up anew)
execute_process(
  COMMAND "${Python3_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/cmake/lammps_wheel.py"
  OUTPUT_VARIABLE _wg_wheel RESULT_VARIABLE _wg_rc OUTPUT_STRIP_TRAILING_WHITESPACE)
if(NOT _wg_rc EQUAL 0)
  wetgran_fail("no lammps wheel found by ${Python3_EXECUTABLE}, but the plugin must be built against lammps ${WETGRAN_LAMMPS_PIN} (pinned in pyproject.toml): build with 'pip install .' (it fetches the pinned wheel), or install 'lammps[mpi]==${WETGRAN_LAMMPS_PIN}' first for --no-build-isolation")
endif()
list(GET _wg_wheel 0 LAMMPS_WHEEL_VERSION)
list(GET _wg_wheel 1 LAMMPS_VERSION_STRING)
list(GET _wg_wheel 2 LAMMPS_PYDIR)
list(GET _wg_wheel 3 MPI_INCLUDE_DIR)
if(NOT LAMMPS_WHEEL_VERSION STREQUAL WETGRAN_LAMMPS_PIN)
  wetgran_fail("the lammps wheel found by ${Python3_EXECUTABLE} is ${LAMMPS_WHEEL_VERSION}, but the plugin must be built against lammps ${WETGRAN_LAMMPS_PIN} (pinned in pyproject.toml; the plugin ABI follows the LAMMPS version): install 'lammps[mpi]==${WETGRAN_LAMMPS_PIN}' or build with 'pip install .'")
endif()

set(LAMMPS_INCLUDE_DIR "${LAMMPS_PYDIR}/include/lammps")
set(LAMMPS_LIBRARY "${LAMMPS_PYDIR}/liblammps.so")
if(NOT EXISTS "${LAMMPS_INCLUDE_DIR}/pair.h" OR NOT EXISTS "${LAMMPS_LIBRARY}")
  wetgran_fail("the lammps wheel in ${LAMMPS_PYDIR} has no headers (include/lammps/pair.h) or no liblammps.so: reinstall 'lammps[mpi]==${WETGRAN_LAMMPS_PIN}'")
endif()
if(NOT MPI_INCLUDE_DIR)
  wetgran_fail("no mpi.h of the 'mpich' wheel found by ${Python3_EXECUTABLE}: install 'lammps[mpi]==${WETGRAN_LAMMPS_PIN}' (with the mpi extra)")
endif()
message(STATUS "LAMMPS ${LAMMPS_VERSION_STRING} (wheel ${LAMMPS_WHEEL_VERSION}): ${LAMMPS_LIBRARY}")
message(STATUS "MPI headers: ${MPI_INCLUDE_DIR}")

enable_language(CXX)

add_library(wetgranplugin MODULE
  lammps_plugin/hertz_capillary_plugin.cpp
  lammps_plugin/pair_hertz_capillary.cpp
  lammps_plugin/fix_bridge_store.cpp
  lammps_plugin/fix_flip_remap.cpp
  lammps_plugin/fix_nve_gear.cpp)
target_include_directories(wetgranplugin PRIVATE lammps_plugin "${LAMMPS_INCLUDE_DIR}" "${MPI_INCLUDE_DIR}")
target_compile_definitions(wetgranplugin PRIVATE
  LAMMPS_SMALLBIG LMP_PLUGIN
  WETGRAN_VERSION="${PROJECT_VERSION}"
  WETGRAN_LAMMPS_VERSION="${LAMMPS_VERSION_STRING}")
target_compile_options(wetgranplugin PRIVATE -Wall -Wextra -Wno-unused-parameter)
# std::sqrt without the errno branch (the pair loop never takes the root of a
# negative number, and nothing reads errno): no IEEE semantics change
target_compile_options(wetgranplugin PRIVATE -fno-math-errno)
# no fused multiply-add: the hot loops have a baseline and an x86-64-v3 copy
# (lammps_plugin/kernel_isa.h), and both must give the same results to the
# bit; with FMA contraction the v3 copy would round differently
target_compile_options(wetgranplugin PRIVATE -ffp-contract=off)
# calls within the plugin go direct and may be inlined (a shared object
# built with -fPIC otherwise calls its own functions through the PLT)
target_compile_options(wetgranplugin PRIVATE -fno-semantic-interposition)
# LAMMPS and MPI symbols resolve against the liblammps.so the host has loaded
target_link_libraries(wetgranplugin PRIVATE "${LAMMPS_LIBRARY}")
set_target_properties(wetgranplugin PROPERTIES PREFIX "" SUFFIX ".so" OUTPUT_NAME wetgranplugin)
if(APPLE)
  target_link_options(wetgranplugin PRIVATE -undefined dynamic_lookup)
endif()

# into the Python package: wetgran/_plugin/wetgranplugin.so in the wheel (the
# install prefix of scikit-build-core is the wheel's site-packages), where
# wetgran.plugin_path() and the lammps.plugins entry point look for it
install(TARGETS wetgranplugin LIBRARY DESTINATION wetgran/_plugin)
# the input decks go with the package too (wetgran.decks.deck_dir() looks in
# wetgran/inputs when there is no source tree)
install(DIRECTORY inputs/ DESTINATION wetgran/inputs FILES_MATCHING PATTERN "*.lmp")
