// WriteAuthorizer: who may write (MapService.IngestMap / DeleteMap,
// Admin.ReloadModel).
//
// A read-only server answers every write with PERMISSION_DENIED
// (ERROR_REASON_READ_ONLY), whatever the token. A server with a token needs
// the call metadata `authorization: Bearer <token>`; a missing, malformed or
// wrong one is UNAUTHENTICATED (ERROR_REASON_AUTH_REQUIRED), as
// map_service.proto specifies. The comparison takes the same time whatever
// the token's content. A server without a token accepts writes from anyone.
#ifndef LANERCNN_SERVER_SRC_AUTH_H_
#define LANERCNN_SERVER_SRC_AUTH_H_

#include <map>
#include <string>
#include <string_view>

#include "grpcpp/support/string_ref.h"
#include "errors.h"

namespace lanercnn::server {

class WriteAuthorizer {
 public:
  WriteAuthorizer(std::string token, bool read_only)
      : token_(std::move(token)), read_only_(read_only) {}

  RpcError Check(const std::multimap<grpc::string_ref, grpc::string_ref>& metadata) const;
  // The same for an `authorization` value (empty: none sent).
  RpcError CheckHeader(std::string_view authorization, bool present) const;

  bool token_required() const { return !token_.empty(); }
  bool read_only() const { return read_only_; }

 private:
  std::string token_;
  bool read_only_;
};

// Equal-time comparison of two strings (time depends only on the lengths).
bool ConstantTimeEquals(std::string_view a, std::string_view b);

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_SRC_AUTH_H_
