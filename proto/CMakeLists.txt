# Generates C++ for the public API. Generated headers land in the build tree
# and are included as "lanercnn/v1/<file>.pb.h".
file(GLOB _protos CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/lanercnn/v1/*.proto)
set(_gen_dir ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${_gen_dir})
get_target_property(_grpc_cpp_plugin gRPC::grpc_cpp_plugin LOCATION)
set(_srcs)
foreach(_proto ${_protos})
  get_filename_component(_base ${_proto} NAME_WE)
  set(_out ${_gen_dir}/lanercnn/v1/${_base})
  add_custom_command(
    OUTPUT ${_out}.pb.cc ${_out}.pb.h ${_out}.grpc.pb.cc ${_out}.grpc.pb.h
    COMMAND protobuf::protoc
      --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
      --cpp_out=${_gen_dir}
      --grpc_out=${_gen_dir}
      --plugin=protoc-gen-grpc=${_grpc_cpp_plugin}
      ${_proto}
    DEPENDS ${_proto} protobuf::protoc
    COMMENT "protoc ${_base}.proto")
  list(APPEND _srcs ${_out}.pb.cc ${_out}.grpc.pb.cc)
endforeach()
if(NOT _srcs)
  return()
endif()
add_library(lanercnn_proto STATIC ${_srcs})
target_include_directories(lanercnn_proto PUBLIC ${_gen_dir})
target_link_libraries(lanercnn_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
