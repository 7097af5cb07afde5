# The adversarial suite: hostile configs, reference CSVs, CLI options, file-system tricks and
# forged artifacts (digests recomputed) through the epc CLI. Each test_*.py here is one CTest
# entry, Adversarial.<Name>; they run in every build, the sanitizer builds included.
if(TARGET epc)
  find_package(Python3 REQUIRED COMPONENTS Interpreter)
  file(GLOB epc_adversarial_scripts CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.py)
  foreach(script IN LISTS epc_adversarial_scripts)
    get_filename_component(stem ${script} NAME_WE)
    string(REGEX REPLACE "^test_" "" stem ${stem})
    # snake_case file name -> CamelCase test name
    string(REPLACE "_" ";" words ${stem})
    set(name "")
    foreach(w IN LISTS words)
      string(SUBSTRING ${w} 0 1 first)
      string(TOUPPER ${first} first)
      string(SUBSTRING ${w} 1 -1 rest)
      string(APPEND name ${first}${rest})
    endforeach()
    add_test(NAME Adversarial.${name}
      COMMAND ${Python3_EXECUTABLE} ${script} $<TARGET_FILE:epc> ${PROJECT_SOURCE_DIR}
        ${CMAKE_CURRENT_BINARY_DIR}/${stem})
    set_tests_properties(Adversarial.${name} PROPERTIES LABELS adversarial TIMEOUT 300)
  endforeach()
endif()
