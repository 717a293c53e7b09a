#include "lanercnn/server/auth.h"

#include <cctype>

namespace lanercnn::server {

bool ConstantTimeEquals(std::string_view a, std::string_view b) {
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  const size_t n = std::max(a.size(), b.size());
  for (size_t i = 0; i < n; ++i) {
    const unsigned char x = i < a.size() ? static_cast<unsigned char>(a[i]) : 0;
    const unsigned char y = i < b.size() ? static_cast<unsigned char>(b[i]) : 0;
    diff |= static_cast<unsigned char>(x ^ y);
  }
  return diff == 0;
}

RpcError WriteAuthorizer::CheckHeader(std::string_view value, bool present) const {
  if (read_only_) return ReadOnly();
  if (token_.empty()) return RpcError{};
  if (!present) {
    return Unauthenticated(
        "this call writes and needs the metadata 'authorization: Bearer <token>'");
  }
  constexpr std::string_view kScheme = "bearer ";
  bool scheme = value.size() > kScheme.size();
  for (size_t i = 0; scheme && i < kScheme.size(); ++i) {
    scheme = std::tolower(static_cast<unsigned char>(value[i])) == kScheme[i];
  }
  if (!scheme) {
    return Unauthenticated("malformed authorization metadata: expected 'Bearer <token>'");
  }
  std::string_view token = value.substr(kScheme.size());
  while (!token.empty() && token.front() == ' ') token.remove_prefix(1);
  while (!token.empty() && token.back() == ' ') token.remove_suffix(1);
  if (!ConstantTimeEquals(token, token_)) return Unauthenticated("wrong bearer token");
  return RpcError{};
}

RpcError WriteAuthorizer::Check(
    const std::multimap<grpc::string_ref, grpc::string_ref>& metadata) const {
  const auto it = metadata.find("authorization");
  if (it == metadata.end()) return CheckHeader({}, false);
  return CheckHeader(std::string_view(it->second.data(), it->second.size()), true);
}

}  // namespace lanercnn::server
