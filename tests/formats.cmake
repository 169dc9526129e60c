# The formats test suite: .svol and .svo round trips and corruption, the structural
# validator and decoders, the transform's decomposition and usability, atomic output.
# Fixtures are made in code (svo_build for trees).
svo_test(NAME formats_volume_file SOURCES test_volume_file.c LIBS svo_formats ZLIB::ZLIB TIMEOUT 120 LABELS formats)
svo_test(NAME formats_packed_file SOURCES test_packed_file.c LIBS svo_octree ZLIB::ZLIB TIMEOUT 120 LABELS formats)
svo_test(NAME formats_transform SOURCES test_transform.c LIBS svo_octree ZLIB::ZLIB TIMEOUT 60 LABELS formats)
svo_test(NAME formats_atomic SOURCES test_atomic.c LIBS svo_octree TIMEOUT 60 LABELS formats)
svo_test(NAME test_parallel_deflate SOURCES test_parallel_deflate.c LIBS svo_formats ZLIB::ZLIB LABELS formats)
svo_test(NAME formats_claims SOURCES test_format_claims.c LIBS svo_octree ZLIB::ZLIB TIMEOUT 60 LABELS formats)
