# The four processes of the networked instrument: thin adapters of libs/ to transport/.
# Only afm-tuner runs the model doctor; the others read and write recordings (afm_recording).
foreach(svc plant controller scan tuner)
  add_executable(afm-${svc} ${svc}/main.cpp)
  target_link_libraries(afm-${svc} PRIVATE afm_transport afm_jobs afm_scan afm_recording afm_control afm_core)
endforeach()
target_link_libraries(afm-tuner PRIVATE afm_doctor afm_tune)
