# Google Benchmark programs (not part of ctest).
function(cablecue_add_bench name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE cablecue_core benchmark::benchmark cablecue_options)
endfunction()
cablecue_add_bench(bench_model bench_model.cpp)
