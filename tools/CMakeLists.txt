add_library(svo_toolutil STATIC common/tool_util.c common/progress.c)
target_include_directories(svo_toolutil PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/common)
target_link_libraries(svo_toolutil PUBLIC svo_formats)

foreach(tool svo-gen svo-pack svo-info)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${tool}/CMakeLists.txt)
    add_subdirectory(${tool})
  endif()
endforeach()
