# The ros-jazzy-* wheels' exported *__rosidl_generator_pyExport.cmake files name the wheel
# builder's Python and numpy include directories (/opt/python/cp312-cp312/...). CMake refuses to
# generate with include directories that do not exist, so at the end of configuring (deferred:
# the imported targets exist only after find_package) every imported target's
# INTERFACE_INCLUDE_DIRECTORIES is pointed at this machine's. Passed to colcon as
# -DCMAKE_PROJECT_INCLUDE=this-file with SEXTANT_PY_INCLUDE and SEXTANT_NUMPY_INCLUDE set.
function(sextant_fix_wheel_includes)
  get_property(targets DIRECTORY "${CMAKE_SOURCE_DIR}" PROPERTY IMPORTED_TARGETS)
  foreach(t IN LISTS targets)
    get_target_property(dirs ${t} INTERFACE_INCLUDE_DIRECTORIES)
    if(dirs AND "${dirs}" MATCHES "/opt/python/cp312-cp312")
      string(REPLACE "/opt/python/cp312-cp312/include/python3.12" "${SEXTANT_PY_INCLUDE}" dirs "${dirs}")
      string(REPLACE "/opt/python/cp312-cp312/lib/python3.12/site-packages/numpy/_core/include"
        "${SEXTANT_NUMPY_INCLUDE}" dirs "${dirs}")
      set_target_properties(${t} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${dirs}")
    endif()
  endforeach()
endfunction()
cmake_language(DEFER DIRECTORY "${CMAKE_SOURCE_DIR}" CALL sextant_fix_wheel_includes)
