# lanercnn_client: the C++ client library (proto and gRPC only; it never
# links the model, see docs/architecture.md); lanercnn-client: the CLI. See docs/client.md.
set(_health_proto ${CMAKE_CURRENT_SOURCE_DIR}/proto/grpc/health/v1/health.proto)
set(_health_gen ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${_health_gen})
get_target_property(_grpc_cpp_plugin gRPC::grpc_cpp_plugin LOCATION)
set(_health_out ${_health_gen}/grpc/health/v1/health)
add_custom_command(
  OUTPUT ${_health_out}.pb.cc ${_health_out}.pb.h ${_health_out}.grpc.pb.cc ${_health_out}.grpc.pb.h
  COMMAND protobuf::protoc
    --proto_path=${CMAKE_CURRENT_SOURCE_DIR}/proto
    --cpp_out=${_health_gen}
    --grpc_out=${_health_gen} --plugin=protoc-gen-grpc=${_grpc_cpp_plugin}
    ${_health_proto}
  DEPENDS ${_health_proto} protobuf::protoc
  COMMENT "protoc grpc/health/v1/health.proto")
add_library(lanercnn_health_proto STATIC ${_health_out}.pb.cc ${_health_out}.grpc.pb.cc)
target_include_directories(lanercnn_health_proto PUBLIC ${_health_gen})
target_link_libraries(lanercnn_health_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)

lanercnn_add_library(lanercnn_client ${CMAKE_CURRENT_SOURCE_DIR}
  DEPS lanercnn_proto lanercnn_health_proto lanercnn_geo gRPC::grpc++ absl::status absl::statusor
       absl::strings absl::str_format
  PRIVATE_DEPS nlohmann_json::nlohmann_json OpenSSL::Crypto ZLIB::ZLIB)

add_executable(lanercnn-client ${CMAKE_CURRENT_SOURCE_DIR}/tools/client_main.cc)
target_include_directories(lanercnn-client PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(lanercnn-client PRIVATE lanercnn_client CLI11::CLI11 nlohmann_json::nlohmann_json)
