# Generates C++ for the public API. Generated headers land in the build tree
# and are included as "lanercnn/v1/<file>.pb.h" (services also as
# "lanercnn/v1/<file>.grpc.pb.h") and "google/rpc/<file>.pb.h".
#
# proto/google/rpc holds the project's own minimal, wire-compatible
# definitions of google.rpc.Status and its error details (Debian ships no
# googleapis protos); they get message code only.
file(GLOB _api_protos CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/lanercnn/v1/*.proto)
file(GLOB _rpc_protos CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/google/rpc/*.proto)
set(_all_protos ${_rpc_protos} ${_api_protos})
set(_gen_dir ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${_gen_dir})
get_target_property(_grpc_cpp_plugin gRPC::grpc_cpp_plugin LOCATION)
set(_srcs)
foreach(_proto ${_all_protos})
  file(RELATIVE_PATH _rel ${CMAKE_CURRENT_SOURCE_DIR} ${_proto})
  get_filename_component(_rel_dir ${_rel} DIRECTORY)
  get_filename_component(_base ${_proto} NAME_WE)
  set(_out ${_gen_dir}/${_rel_dir}/${_base})
  if(_proto IN_LIST _api_protos)
    set(_outputs ${_out}.pb.cc ${_out}.pb.h ${_out}.grpc.pb.cc ${_out}.grpc.pb.h)
    set(_grpc_args --grpc_out=${_gen_dir} --plugin=protoc-gen-grpc=${_grpc_cpp_plugin})
  else()
    set(_outputs ${_out}.pb.cc ${_out}.pb.h)
    set(_grpc_args)
  endif()
  # Depends on every proto: generated code for a file also reflects the
  # definitions it imports.
  add_custom_command(
    OUTPUT ${_outputs}
    COMMAND protobuf::protoc
      --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
      --cpp_out=${_gen_dir}
      ${_grpc_args}
      ${_proto}
    DEPENDS ${_all_protos} protobuf::protoc
    COMMENT "protoc ${_rel}")
  list(FILTER _outputs INCLUDE REGEX "\\.cc$")
  list(APPEND _srcs ${_outputs})
endforeach()
if(NOT _api_protos)
  return()
endif()

# The whole API as one FileDescriptorSet with comments (source info) and
# imports: for grpcurl/grpc_cli (-protoset) and for the contract test, which
# checks that every element is documented.
set(LANERCNN_API_PROTOSET ${CMAKE_CURRENT_BINARY_DIR}/lanercnn_api.protoset)
add_custom_command(
  OUTPUT ${LANERCNN_API_PROTOSET}
  COMMAND protobuf::protoc
    --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
    --include_imports --include_source_info
    --descriptor_set_out=${LANERCNN_API_PROTOSET}
    ${_all_protos}
  DEPENDS ${_all_protos} protobuf::protoc
  COMMENT "protoc lanercnn_api.protoset")
add_custom_target(lanercnn_api_protoset DEPENDS ${LANERCNN_API_PROTOSET})

add_library(lanercnn_proto STATIC ${_srcs})
add_dependencies(lanercnn_proto lanercnn_api_protoset)
target_include_directories(lanercnn_proto PUBLIC ${_gen_dir})
target_link_libraries(lanercnn_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
# Path of the descriptor set, for tests and tools that link the API.
target_compile_definitions(lanercnn_proto INTERFACE
  LANERCNN_API_PROTOSET="${LANERCNN_API_PROTOSET}")
