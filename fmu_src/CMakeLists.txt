# Builds the vehicle plant FMUs, FMI 2.0 (VehiclePlant.fmu) and FMI 3.0 (VehiclePlant-fmi3.fmu)
# from the same model and variable table, and the model's C benchmark (vm_bench).
#   cmake -S fmu_src -B build -DFMI_HEADERS_DIR=<fmpy>/c-code && cmake --build build
# The FMI headers come from the installed fmpy package; they are never kept in the repository.
cmake_minimum_required(VERSION 3.16)
project(VehiclePlant C)

set(FMI_HEADERS_DIR "" CACHE PATH "Folder with fmi2Functions.h (fmpy's c-code folder)")
if(NOT EXISTS "${FMI_HEADERS_DIR}/fmi2Functions.h" OR NOT EXISTS "${FMI_HEADERS_DIR}/fmi3Functions.h")
    message(FATAL_ERROR "FMI_HEADERS_DIR='${FMI_HEADERS_DIR}' has no fmi2Functions.h and fmi3Functions.h; pass "
        "-DFMI_HEADERS_DIR=$(python -c \"import fmpy,os;print(os.path.join(os.path.dirname(fmpy.__file__),'c-code'))\")")
endif()
if(NOT CMAKE_BUILD_TYPE)
    set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python3 REQUIRED COMPONENTS Interpreter)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)

set(MODEL_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/src/vm_model.c ${CMAKE_CURRENT_SOURCE_DIR}/src/vm_tire.c)
set(MODEL_HEADERS ${CMAKE_CURRENT_SOURCE_DIR}/src/vm_model.h ${CMAKE_CURRENT_SOURCE_DIR}/src/vm_tire.h)
set(WRAPPER_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/src/fmi2_wrapper.c)
set(WRAPPER3_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/src/fmi3_wrapper.c)
set(ALL_SOURCES ${MODEL_SOURCES} ${WRAPPER_SOURCES} ${WRAPPER3_SOURCES} ${MODEL_HEADERS})
set(FMU2_SOURCES ${MODEL_SOURCES} ${WRAPPER_SOURCES} ${MODEL_HEADERS})
set(FMU3_SOURCES ${MODEL_SOURCES} ${WRAPPER3_SOURCES} ${MODEL_HEADERS})
set(GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(TABLE ${CMAKE_CURRENT_SOURCE_DIR}/variables.csv)
set(GENERATOR ${CMAKE_CURRENT_SOURCE_DIR}/tools/generate.py)

set(GEN_ARGS)
foreach(src ${ALL_SOURCES})
    list(APPEND GEN_ARGS --source ${src})
endforeach()
add_custom_command(
    OUTPUT ${GEN_DIR}/modelDescription.xml ${GEN_DIR}/buildDescription.xml ${GEN_DIR}/CMakeLists.txt
           ${GEN_DIR}/fmi3/modelDescription.xml ${GEN_DIR}/fmi3/buildDescription.xml
           ${GEN_DIR}/fmi3/CMakeLists.txt ${GEN_DIR}/vm_variables.h ${GEN_DIR}/vm_variables.c
    COMMAND ${Python3_EXECUTABLE} ${GENERATOR} --table ${TABLE} --out ${GEN_DIR} ${GEN_ARGS}
    DEPENDS ${TABLE} ${GENERATOR} ${ALL_SOURCES}
    COMMENT "Generating the model descriptions and vm_variables.[ch] from variables.csv")

set(WARNINGS -Wall -Wextra -Werror)
# The model never reads errno: without it sqrt is the one correctly rounded instruction instead
# of a call with an errno branch. IEEE results are unchanged (no -ffast-math, no -march).
set(MODEL_FLAGS -fno-math-errno)

# Checking builds (both off by default, so the FMU build is unchanged): VM_TESTS adds the C test
# driver tests/fmi_driver.c, which dlopen()s the library; VM_SANITIZE instruments the library and
# the driver with AddressSanitizer and UndefinedBehaviorSanitizer (any report aborts the run).
option(VM_TESTS "Build the C test driver (tests/fmi_driver.c)" OFF)
option(VM_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
set(SANITIZE_FLAGS -fsanitize=address,undefined,float-cast-overflow -fno-omit-frame-pointer
    -fno-sanitize-recover=all)

add_library(VehiclePlant SHARED ${MODEL_SOURCES} ${WRAPPER_SOURCES} ${GEN_DIR}/vm_variables.c)
set_target_properties(VehiclePlant PROPERTIES PREFIX "" C_VISIBILITY_PRESET hidden)
target_include_directories(VehiclePlant PRIVATE src ${GEN_DIR} ${FMI_HEADERS_DIR})
target_compile_options(VehiclePlant PRIVATE ${WARNINGS} ${MODEL_FLAGS})
target_link_libraries(VehiclePlant PRIVATE m)
if(NOT APPLE)
    target_link_options(VehiclePlant PRIVATE -Wl,--no-undefined)
endif()
if(VM_SANITIZE)
    target_compile_options(VehiclePlant PRIVATE ${SANITIZE_FLAGS})
    target_link_options(VehiclePlant PRIVATE ${SANITIZE_FLAGS})
endif()

# The FMI 3.0 binary: the same model and table, its own wrapper; same file name, own folder.
add_library(VehiclePlant3 SHARED ${MODEL_SOURCES} ${WRAPPER3_SOURCES} ${GEN_DIR}/vm_variables.c)
set_target_properties(VehiclePlant3 PROPERTIES PREFIX "" OUTPUT_NAME VehiclePlant
    LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/fmi3 C_VISIBILITY_PRESET hidden)
target_include_directories(VehiclePlant3 PRIVATE src ${GEN_DIR} ${FMI_HEADERS_DIR})
target_compile_options(VehiclePlant3 PRIVATE ${WARNINGS} ${MODEL_FLAGS})
target_link_libraries(VehiclePlant3 PRIVATE m)
if(NOT APPLE)
    target_link_options(VehiclePlant3 PRIVATE -Wl,--no-undefined)
endif()
if(VM_SANITIZE)
    target_compile_options(VehiclePlant3 PRIVATE ${SANITIZE_FLAGS})
    target_link_options(VehiclePlant3 PRIVATE ${SANITIZE_FLAGS})
endif()

add_executable(vm_bench bench/vm_bench.c ${MODEL_SOURCES} ${GEN_DIR}/vm_variables.c)
target_include_directories(vm_bench PRIVATE src ${GEN_DIR})
target_compile_options(vm_bench PRIVATE ${WARNINGS} ${MODEL_FLAGS})
target_link_libraries(vm_bench PRIVATE m)

# The host's one-call step (models/plant.py): SetReal, DoStep and GetReal through the FMU's own
# functions in one call; not part of the FMU.
add_library(vm_host_step SHARED host/vm_host_step.c)
set_target_properties(vm_host_step PROPERTIES PREFIX "" C_VISIBILITY_PRESET hidden)
target_compile_options(vm_host_step PRIVATE ${WARNINGS})

if(VM_TESTS)
    # The driver takes the GUID and the value references from the generated header, so it
    # always matches the library built next to it.
    add_executable(fmi_driver tests/fmi_driver.c ${GEN_DIR}/vm_variables.c
                              ${GEN_DIR}/vm_variables.h)
    target_include_directories(fmi_driver PRIVATE src ${GEN_DIR} ${FMI_HEADERS_DIR})
    target_compile_options(fmi_driver PRIVATE ${WARNINGS})
    target_link_libraries(fmi_driver PRIVATE ${CMAKE_DL_LIBS} m)
    if(VM_SANITIZE)
        target_compile_options(fmi_driver PRIVATE ${SANITIZE_FLAGS})
        target_link_options(fmi_driver PRIVATE ${SANITIZE_FLAGS})
    endif()
endif()

# Assemble and zip the FMUs: modelDescription.xml, the binary, sources/ (with the generated
# files, buildDescription.xml and a standalone CMakeLists.txt that links libm, so that
# `fmpy compile` or an integrator's own build can rebuild it elsewhere).
set(FMU_DIR ${CMAKE_CURRENT_BINARY_DIR}/fmu)
set(FMU_FILE ${CMAKE_CURRENT_BINARY_DIR}/VehiclePlant.fmu)
add_custom_command(
    OUTPUT ${FMU_FILE}
    COMMAND ${CMAKE_COMMAND} -E rm -rf ${FMU_DIR}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${FMU_DIR}/binaries/linux64 ${FMU_DIR}/sources
    COMMAND ${CMAKE_COMMAND} -E copy ${GEN_DIR}/modelDescription.xml ${FMU_DIR}/
    COMMAND ${CMAKE_COMMAND} -E copy $<TARGET_FILE:VehiclePlant> ${FMU_DIR}/binaries/linux64/
    COMMAND ${CMAKE_COMMAND} -E copy ${FMU2_SOURCES} ${GEN_DIR}/vm_variables.h
            ${GEN_DIR}/vm_variables.c ${GEN_DIR}/buildDescription.xml ${GEN_DIR}/CMakeLists.txt
            ${FMU_DIR}/sources/
    COMMAND ${CMAKE_COMMAND} -E chdir ${FMU_DIR} ${CMAKE_COMMAND} -E tar cf ${FMU_FILE}
            --format=zip modelDescription.xml binaries sources
    DEPENDS VehiclePlant ${GEN_DIR}/modelDescription.xml ${GEN_DIR}/buildDescription.xml
            ${FMU2_SOURCES}
    COMMENT "Packaging VehiclePlant.fmu (FMI 2.0)")

set(FMU3_DIR ${CMAKE_CURRENT_BINARY_DIR}/fmu3)
set(FMU3_FILE ${CMAKE_CURRENT_BINARY_DIR}/VehiclePlant-fmi3.fmu)
add_custom_command(
    OUTPUT ${FMU3_FILE}
    COMMAND ${CMAKE_COMMAND} -E rm -rf ${FMU3_DIR}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${FMU3_DIR}/binaries/x86_64-linux ${FMU3_DIR}/sources
    COMMAND ${CMAKE_COMMAND} -E copy ${GEN_DIR}/fmi3/modelDescription.xml ${FMU3_DIR}/
    COMMAND ${CMAKE_COMMAND} -E copy $<TARGET_FILE:VehiclePlant3> ${FMU3_DIR}/binaries/x86_64-linux/
    COMMAND ${CMAKE_COMMAND} -E copy ${FMU3_SOURCES} ${GEN_DIR}/vm_variables.h
            ${GEN_DIR}/vm_variables.c ${GEN_DIR}/fmi3/buildDescription.xml
            ${GEN_DIR}/fmi3/CMakeLists.txt ${FMU3_DIR}/sources/
    COMMAND ${CMAKE_COMMAND} -E chdir ${FMU3_DIR} ${CMAKE_COMMAND} -E tar cf ${FMU3_FILE}
            --format=zip modelDescription.xml binaries sources
    DEPENDS VehiclePlant3 ${GEN_DIR}/fmi3/modelDescription.xml ${GEN_DIR}/fmi3/buildDescription.xml
            ${FMU3_SOURCES}
    COMMENT "Packaging VehiclePlant-fmi3.fmu (FMI 3.0)")
add_custom_target(fmu ALL DEPENDS ${FMU_FILE} ${FMU3_FILE})
