svo_test(NAME test_pack SOURCES test_pack.c LIBS svo_octree svo_reference)
svo_test(NAME test_format_example SOURCES test_format_example.c LIBS svo_octree)
