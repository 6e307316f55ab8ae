cmake_minimum_required(VERSION 3.16)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(rosidl_default_generators REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES builtin_interfaces geometry_msgs
)

# The message wheels from PyPI export their *__rosidl_generator_py targets with the include
# directories of the machine that built them (a manylinux Python under /opt/python), which do
# not exist here and make CMake refuse to generate. Replace every missing include directory of
# those imported targets by this Python's and numpy's (the ones the generated extension is
# compiled against anyway).
find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
get_directory_property(_imported IMPORTED_TARGETS)
foreach(_target IN LISTS _imported)
  if(_target MATCHES "__rosidl_generator_py$")
    get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(_dirs)
      set(_kept)
      set(_missing FALSE)
      foreach(_dir IN LISTS _dirs)
        if(EXISTS "${_dir}")
          list(APPEND _kept "${_dir}")
        else()
          set(_missing TRUE)
        endif()
      endforeach()
      if(_missing)
        list(APPEND _kept ${Python3_INCLUDE_DIRS} ${Python3_NumPy_INCLUDE_DIRS})
        list(REMOVE_DUPLICATES _kept)
        set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
      endif()
    endif()
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
