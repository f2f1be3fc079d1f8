# handdyn-native: the RK4 loop of handdyn.simulate over Pinocchio's C++ ABA.
# Built against the Pinocchio of the Python environment it is installed into (the pin wheel
# ships its headers and libraries under site-packages/cmeel.prefix), so that the model handed
# over from Python, serialised by that Pinocchio, is read back by the same code.
cmake_minimum_required(VERSION 3.18)
project(handdyn_native LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c "import cmeel, os; print(os.path.join(os.path.dirname(cmeel.__path__[0]), 'cmeel.prefix'))"
  OUTPUT_VARIABLE CMEEL_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
if(NOT EXISTS "${CMEEL_PREFIX}/include/pinocchio/algorithm/aba.hpp")
  message(FATAL_ERROR "Pinocchio's headers are not in ${CMEEL_PREFIX}: install 'pin' first")
endif()
if(NOT EXISTS "${CMEEL_PREFIX}/include/eigen3/Eigen/Core")
  message(FATAL_ERROR "Eigen's headers are not in ${CMEEL_PREFIX}: install 'cmeel-eigen' first")
endif()

execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_VARIABLE nanobind_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
find_package(nanobind CONFIG REQUIRED)

nanobind_add_module(handdyn_native NB_STATIC NOMINSIZE src/rk4.cpp)
target_include_directories(handdyn_native SYSTEM PRIVATE "${CMEEL_PREFIX}/include" "${CMEEL_PREFIX}/include/eigen3")
# Pinocchio's own compile definitions (its CMake export lists them).
target_compile_definitions(handdyn_native PRIVATE
  BOOST_MPL_LIMIT_LIST_SIZE=30 BOOST_MPL_LIMIT_VECTOR_SIZE=30 BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS
  BOOST_FUSION_INVOKE_MAX_ARITY=12)
# Built where it runs (make install), so by default for this machine's instruction set: the
# ABA is about a quarter faster with it. -DHANDDYN_MARCH=OFF builds a portable module.
option(HANDDYN_MARCH "compile for the building machine's CPU (-march=native)" ON)
if(HANDDYN_MARCH)
  target_compile_options(handdyn_native PRIVATE -march=native)
endif()
find_library(BOOST_SERIALIZATION boost_serialization PATHS "${CMEEL_PREFIX}/lib" NO_DEFAULT_PATH REQUIRED)
target_link_libraries(handdyn_native PRIVATE "${BOOST_SERIALIZATION}")
find_package(Threads REQUIRED)
target_link_libraries(handdyn_native PRIVATE Threads::Threads)
# Found at run time where the pin wheel keeps it: site-packages/cmeel.prefix/lib.
set_target_properties(handdyn_native PROPERTIES INSTALL_RPATH "$ORIGIN/cmeel.prefix/lib")
install(TARGETS handdyn_native LIBRARY DESTINATION .)
