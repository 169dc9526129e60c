add_executable(svo-info main.c)
target_link_libraries(svo-info PRIVATE svo_toolutil svo_formats)
if(TARGET svo_vdb)
  target_link_libraries(svo-info PRIVATE svo_vdb)
  target_compile_definitions(svo-info PRIVATE SVO_HAVE_VDB=1)
endif()

install(TARGETS svo-info RUNTIME DESTINATION bin)
