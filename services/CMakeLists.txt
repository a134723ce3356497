# The four processes of the networked instrument: thin adapters of libs/ to transport/.
foreach(svc plant controller scan tuner)
  add_executable(afm-${svc} ${svc}/main.cpp)
  target_link_libraries(afm-${svc} PRIVATE afm_transport afm_jobs afm_scan afm_doctor afm_control afm_core)
endforeach()
